"""One vehicle's MAVLink connection (pymavlink): missions both ways, parameters, commands.

Everything waits with a timeout and raises :class:`LinkError` with one line naming the
vehicle and what failed. Uploads follow the mission protocol (``MISSION_COUNT``, the
vehicle's ``MISSION_REQUEST_INT``/``MISSION_REQUEST`` per item, ``MISSION_ACK``);
an upload the vehicle refuses with ``MAV_MISSION_NO_SPACE`` right after boot (ArduPilot
before its EKF has a position, seen on SITL) is retried until ``retry_s`` has passed.
Every message received goes to the vehicle's tlog (pymavlink's log format: a 64-bit
microsecond timestamp before each message).
"""

from __future__ import annotations

import math
import os
import struct
import time
from dataclasses import dataclass, field

from .items import Item, LIST_NAMES

MAV_RESULT_ACCEPTED = 0
MAV_MISSION_ACCEPTED, MAV_MISSION_NO_SPACE = 0, 4
MAV_PARAM_TYPE_REAL32 = 9
MAV_PARAM_TYPE_INT32 = 6
MAV_CMD_COMPONENT_ARM_DISARM = 400
#: MAV_STATE values before which a vehicle is not ready (uninit, boot, calibrating).
_GCS_SYSTEM = 255


class LinkError(RuntimeError):
    """A vehicle did not answer, or refused, within its timeout (one line)."""


def mavutil():
    """pymavlink's mavutil, speaking MAVLink 2 (the fence and rally lists need its mission_type)."""
    os.environ.setdefault("MAVLINK20", "1")  # read when mavutil is first imported
    from pymavlink import mavutil as m  # imported here: only fly needs it

    return m


@dataclass
class State:
    """What was last heard from a vehicle.

    ``time_boot_s`` is the vehicle's own clock (sim time on SITL, whatever its speed-up).
    """

    lat: float = math.nan
    lon: float = math.nan
    alt_m: float = math.nan
    ground_speed_mps: float = math.nan
    time_boot_s: float = math.nan
    seq: int = -1
    mode: str = "?"
    armed: bool = False
    messages: list = field(default_factory=list)
    fix: bool = False


class Link:
    """A MAVLink connection to one vehicle.

    Parameters
    ----------
    vid : str
        The vehicle's id (for messages).
    url : str
        pymavlink connection string (``tcp:127.0.0.1:5760``, ``udpin:0.0.0.0:14550``,
        ``/dev/ttyUSB0,57600``, ...).
    tlog : path, optional
        Where every message received is logged.
    timeout_s : float
        How long to wait for an answer (each step).
    """

    def __init__(self, vid: str, url: str, tlog=None, timeout_s: float = 10.0):
        self.vid, self.url, self.timeout_s = vid, url, timeout_s
        self.state = State()
        try:
            self.conn = mavutil().mavlink_connection(url, source_system=_GCS_SYSTEM, autoreconnect=True)
        except Exception as exc:  # pymavlink raises whatever the transport raises
            raise LinkError(f"{vid}: cannot open {url!r}: {exc}") from None
        # written here, not by pymavlink's setup_logfile (its UDP links do not log)
        self.tlog = open(tlog, "wb") if tlog is not None else None
        self.target = (1, 1)

    # ------------------------------------------------------------------ receiving

    def _note(self, msg) -> None:
        t = msg.get_type()
        if t == "BAD_DATA":
            return
        if self.tlog is not None:
            self.tlog.write(struct.pack(">Q", int(time.time() * 1e6)) + msg.get_msgbuf())
        s = self.state
        if t == "GLOBAL_POSITION_INT":
            s.lat, s.lon, s.alt_m = msg.lat / 1e7, msg.lon / 1e7, msg.relative_alt / 1000.0
            s.ground_speed_mps = math.hypot(msg.vx, msg.vy) / 100.0
            s.time_boot_s = msg.time_boot_ms / 1000.0
        elif t == "GPS_RAW_INT":
            s.fix = msg.fix_type >= 3
        elif t == "MISSION_CURRENT":
            s.seq = msg.seq
        elif t == "HEARTBEAT" and msg.get_srcSystem() == self.target[0] and msg.type != 6:  # 6: a GCS
            s.mode = self.conn.flightmode
            s.armed = bool(msg.base_mode & 128)
        elif t == "STATUSTEXT":
            s.messages.append(msg.text)
            del s.messages[:-20]

    def recv(self, types=None, timeout_s: float | None = None, condition=None):
        """The next message of ``types`` (any: None) meeting ``condition``, or None on timeout."""
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            msg = self.conn.recv_match(blocking=True, timeout=min(left, 0.2))
            if msg is None:
                continue
            self._note(msg)
            if (types is None or msg.get_type() in types) and (condition is None or condition(msg)):
                return msg

    def pump(self, seconds: float = 0.0) -> None:
        """Read what has arrived (for ``seconds`` at least)."""
        end = time.monotonic() + seconds
        while True:
            msg = self.conn.recv_match(blocking=False)
            if msg is not None:
                self._note(msg)
                continue
            if time.monotonic() >= end:
                return
            time.sleep(0.01)

    def heartbeat(self) -> None:
        """Send the ground station's heartbeat (vehicles want one a second)."""
        self.conn.mav.heartbeat_send(6, 8, 0, 0, 0)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID

    def wait_heartbeat(self) -> None:
        """Wait for the vehicle's heartbeat; take its system and component ids."""
        msg, end = None, time.monotonic() + self.timeout_s
        while msg is None and time.monotonic() < end:  # ours once a second: a udpin peer learns us from it
            self.heartbeat()
            msg = self.recv(["HEARTBEAT"], timeout_s=min(1.0, max(end - time.monotonic(), 0.01)),
                            condition=lambda m: m.type != 6)
        if msg is None:
            raise LinkError(f"{self.vid}: no heartbeat from {self.url!r} within {self.timeout_s:g} s")
        self.target = (msg.get_srcSystem(), msg.get_srcComponent())
        self.conn.target_system, self.conn.target_component = self.target
        self._note(msg)

    def request_streams(self, rate_hz: int = 4) -> None:
        """Ask for positions at ``rate_hz`` and status (fix, mission item) at half that, vehicle time.

        Only these: on SITL at a speed-up every stream comes that many times faster, and all
        of them from several vehicles is more than one Python process parses.
        """
        mav = self.conn.mav
        mav.request_data_stream_send(*self.target, 0, 0, 0)  # MAV_DATA_STREAM_ALL off
        mav.request_data_stream_send(*self.target, 6, rate_hz, 1)  # POSITION: GLOBAL_POSITION_INT
        mav.request_data_stream_send(*self.target, 2, max(1, rate_hz // 2), 1)  # EXTENDED_STATUS: GPS, MISSION_CURRENT

    # ------------------------------------------------------------------ mission protocol

    def upload(self, items: list[Item], mission_type: int, retry_s: float = 60.0) -> None:
        """Send one list (mission, fence or rally) with the mission protocol.

        Raises
        ------
        LinkError
            The vehicle refused the list, asked for an item that does not exist, or
            went quiet; ``NO_SPACE`` is retried for ``retry_s`` (the after-boot refusal).
        """
        what = LIST_NAMES[mission_type]
        give_up = time.monotonic() + retry_s
        while True:
            result = self._upload_once(items, mission_type)
            if result == MAV_MISSION_ACCEPTED:
                return
            if result == MAV_MISSION_NO_SPACE and time.monotonic() < give_up:
                self.pump(2.0)  # ArduPilot refuses until its EKF has a position
                continue
            raise LinkError(f"{self.vid}: {what} upload refused (MAV_MISSION_RESULT {result})")

    def _upload_once(self, items: list[Item], mission_type: int) -> int:
        mav, what = self.conn.mav, LIST_NAMES[mission_type]
        mav.mission_count_send(*self.target, len(items), mission_type)
        while True:
            msg = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"],
                            condition=lambda m: getattr(m, "mission_type", 0) == mission_type)
            if msg is None:
                raise LinkError(f"{self.vid}: {what} upload: no answer within {self.timeout_s:g} s")
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            if not 0 <= msg.seq < len(items):
                raise LinkError(f"{self.vid}: {what} upload: the vehicle asked for item {msg.seq} of {len(items)}")
            it = items[msg.seq]
            mav.mission_item_int_send(*self.target, msg.seq, it.frame, it.command, 0, it.autocontinue,
                                      *it.params, it.x, it.y, it.z, mission_type)

    def download(self, mission_type: int) -> list[Item]:
        """Read one list back from the vehicle."""
        mav, what = self.conn.mav, LIST_NAMES[mission_type]
        mav.mission_request_list_send(*self.target, mission_type)
        msg = self.recv(["MISSION_COUNT"], condition=lambda m: getattr(m, "mission_type", 0) == mission_type)
        if msg is None:
            raise LinkError(f"{self.vid}: {what} download: no MISSION_COUNT within {self.timeout_s:g} s")
        out = []
        for seq in range(msg.count):
            for _ in range(3):
                mav.mission_request_int_send(*self.target, seq, mission_type)
                it = self.recv(["MISSION_ITEM_INT"], timeout_s=self.timeout_s / 3,
                               condition=lambda m: m.seq == seq and getattr(m, "mission_type", 0) == mission_type)
                if it is not None:
                    break
            else:
                raise LinkError(f"{self.vid}: {what} download: item {seq} not received")
            out.append(Item(it.command, it.frame, (it.param1, it.param2, it.param3, it.param4), it.x, it.y,
                            float(it.z), it.autocontinue))
        mav.mission_ack_send(*self.target, MAV_MISSION_ACCEPTED, mission_type)
        return out

    # ------------------------------------------------------------------ parameters, commands

    def set_params(self, params: dict[str, float], ints: frozenset = frozenset()) -> list[str]:
        """Set parameters and read each back; the names not confirmed (empty: all set).

        Those in ``ints`` are INT32 parameters of a PX4 vehicle: PX4 reads the four bytes
        of PARAM_SET's float as the integer (its bytewise encoding; ArduPilot casts, and
        takes every value as a float)."""
        bad = []
        for name, value in params.items():
            ok = False
            wire, kind = (_int_bytes(int(value)), MAV_PARAM_TYPE_INT32) if name in ints else \
                (float(value), MAV_PARAM_TYPE_REAL32)
            for _ in range(3):
                self.conn.mav.param_set_send(*self.target, name.encode(), wire, kind)
                msg = self.recv(["PARAM_VALUE"], timeout_s=self.timeout_s / 3,
                                condition=lambda m: m.param_id == name)
                got = None if msg is None else (_bytes_int(msg.param_value) if name in ints else msg.param_value)
                if got is not None and abs(got - float(value)) <= 1e-3 * max(1.0, abs(float(value))):
                    ok = True
                    break
            if not ok:
                bad.append(name)
        return bad

    def command(self, cmd: int, *params: float, what: str = "command") -> None:
        """Send a COMMAND_LONG and wait for its accepted COMMAND_ACK."""
        p = list(params) + [0.0] * (7 - len(params))
        for _ in range(3):
            self.conn.mav.command_long_send(*self.target, cmd, 0, *p)
            ack = self.recv(["COMMAND_ACK"], timeout_s=self.timeout_s / 3, condition=lambda m: m.command == cmd)
            if ack is not None:
                if ack.result != MAV_RESULT_ACCEPTED:
                    recent = "; ".join(self.state.messages[-2:])
                    raise LinkError(f"{self.vid}: {what} refused (MAV_RESULT {ack.result})"
                                    + (f": {recent}" if recent else ""))
                return
        raise LinkError(f"{self.vid}: {what}: no COMMAND_ACK within {self.timeout_s:g} s")

    def _retried(self, retry_s: float, cmd: int, *params: float, what: str) -> None:
        """A command refused while the vehicle is not yet ready (pre-arm checks, an EKF without
        a position after boot) is sent again every second for ``retry_s``."""
        give_up = time.monotonic() + retry_s
        while True:
            try:
                return self.command(cmd, *params, what=what)
            except LinkError:
                if time.monotonic() >= give_up:
                    raise
                self.heartbeat()
                self.pump(1.0)

    def arm(self, retry_s: float = 60.0) -> None:
        self._retried(retry_s, MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arming")

    def set_mode(self, name: str, retry_s: float = 60.0) -> None:
        """Switch to a flight mode by name (``AUTO``, ``HOLD``, ``LOITER``, ...), retried as :meth:`arm`."""
        modes = self.conn.mode_mapping() or {}
        if name not in modes:
            raise LinkError(f"{self.vid}: no mode {name!r} on this vehicle ({', '.join(sorted(modes)) or 'none'})")
        mode = modes[name]
        # MAV_CMD_DO_SET_MODE: ArduPilot's modes are one custom mode number; PX4's (pymavlink's
        # px4_map) are (base mode, main mode, sub mode).
        params = (1, mode) if isinstance(mode, int) else tuple(mode)
        self._retried(retry_s, 176, *params, what=f"mode {name}")

    def disarm(self) -> None:
        """Disarm (a vehicle that has not moved: the start was called off)."""
        self.command(MAV_CMD_COMPONENT_ARM_DISARM, 0, what="disarming")

    def set_current(self, seq: int) -> None:
        """Make mission item ``seq`` the current one (MISSION_SET_CURRENT)."""
        self.conn.mav.mission_set_current_send(*self.target, seq)

    def wait_position(self, timeout_s: float) -> None:
        """Wait until the vehicle reports a 3D fix and a position."""
        self.request_streams()
        ok = self.recv(["GLOBAL_POSITION_INT"], timeout_s=timeout_s,
                       condition=lambda m: self.state.fix and (m.lat != 0 or m.lon != 0))
        if ok is None:
            raise LinkError(f"{self.vid}: no position (3D fix) within {timeout_s:g} s")

    def close(self) -> None:
        """Close the tlog (all of it written) and the connection."""
        if self.tlog is not None:
            self.tlog.close()
            self.tlog = None
        try:
            self.conn.close()
        except OSError:  # closing a dead transport: nothing left to do
            pass


def _int_bytes(value: int) -> float:
    """The float whose four bytes are the INT32 ``value`` (PX4's bytewise parameter encoding)."""
    return struct.unpack("<f", struct.pack("<i", value))[0]


def _bytes_int(value: float) -> int:
    """The INT32 in the four bytes of a PARAM_VALUE's float (:func:`_int_bytes` reversed)."""
    return struct.unpack("<i", struct.pack("<f", value))[0]
