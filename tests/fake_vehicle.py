"""A fake ArduPilot vehicle on a loopback UDP socket, for the fly tests (no SITL).

It speaks the MAVLink the fly module uses (pymavlink on both ends): heartbeats, a 3D
fix, positions on its own clock (``speedup`` times the wall clock), the mission
protocol for the mission, fence and rally lists (optionally refusing the first
uploads with MAV_MISSION_NO_SPACE, as ArduPilot does after boot), parameters, arming,
modes and MISSION_SET_CURRENT. In AUTO and armed it flies its mission in straight
lines at the speed of its last DO_CHANGE_SPEED (WP_SPEED before), waits NAV_DELAY
seconds and LOITER_TIME seconds, holds at a LOITER_UNLIM.
"""

from __future__ import annotations

import math
import os
import socket
import threading
import time

os.environ.setdefault("MAVLINK20", "1")  # as swarmplan.fly.link: mission_type needs MAVLink 2
from pymavlink import mavutil  # noqa: E402

M_PER_DEG = 111_319.49
ROVER_MODES = {"MANUAL": 0, "HOLD": 4, "AUTO": 10}


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FakeVehicle(threading.Thread):
    def __init__(self, lat: float, lon: float, *, speedup: float = 20.0, no_space: int = 0,
                 mav_type: int = 11, corrupt_readback: bool = False, refuse_auto: bool = False):
        super().__init__(daemon=True)
        self.port = free_udp_port()
        self.url = f"udpout:127.0.0.1:{self.port}"
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{self.port}", source_system=1,
                                               source_component=1)
        self.lat, self.lon, self.alt = lat, lon, 0.0
        self.speedup, self.no_space, self.mav_type = speedup, no_space, mav_type
        self.corrupt_readback = corrupt_readback
        self.refuse_auto = refuse_auto  # every mode change refused (a vehicle that will not start)
        self.lists = {0: [], 1: [], 2: []}
        self.params = {"WP_SPEED": 2.0}
        self.armed, self.mode = False, ROVER_MODES["HOLD"]
        self.current = 0
        self.speed = None
        self.item_started = None
        self.sim_s = 0.0
        self.receiving = None  # (mission_type, count, items)
        self.stop_flag = threading.Event()
        self.refusals = 0

    # -------------------------------------------------------------- protocol
    def _handle(self, msg) -> None:
        t, mav = msg.get_type(), self.conn.mav
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if t == "MISSION_COUNT":
            if self.no_space > 0:
                self.no_space -= 1
                self.refusals += 1
                mav.mission_ack_send(*src, 4, msg.mission_type)
                return
            self.receiving = (msg.mission_type, msg.count, [])
            if msg.count == 0:
                self.lists[msg.mission_type] = []
                self.receiving = None
                mav.mission_ack_send(*src, 0, msg.mission_type)
            else:
                mav.mission_request_int_send(*src, 0, msg.mission_type)
        elif t == "MISSION_ITEM_INT" and self.receiving and msg.mission_type == self.receiving[0]:
            kind, count, items = self.receiving
            if msg.seq == len(items):
                items.append(msg)
            if len(items) < count:
                mav.mission_request_int_send(*src, len(items), kind)
            else:
                self.lists[kind] = items
                self.receiving = None
                mav.mission_ack_send(*src, 0, kind)
        elif t == "MISSION_REQUEST_LIST":
            mav.mission_count_send(*src, len(self.lists[msg.mission_type]), msg.mission_type)
        elif t == "MISSION_REQUEST_INT":
            it = self.lists[msg.mission_type][msg.seq]
            x = it.x + (1000 if self.corrupt_readback and msg.seq == 1 else 0)
            mav.mission_item_int_send(*src, it.seq, it.frame, it.command, 0, it.autocontinue, it.param1,
                                      it.param2, it.param3, it.param4, x, it.y, it.z, msg.mission_type)
        elif t == "MISSION_ACK":
            pass
        elif t == "PARAM_SET":
            name = msg.param_id
            self.params[name] = msg.param_value
            mav.param_value_send(name.encode(), msg.param_value, 9, len(self.params), 0)
        elif t == "COMMAND_LONG":
            if msg.command == 400:
                self.armed = msg.param1 == 1
            elif msg.command == 176:
                if self.refuse_auto:
                    mav.command_ack_send(msg.command, 4)  # MAV_RESULT_FAILED
                    return
                self.mode = int(msg.param2)
                self.item_started = None
            mav.command_ack_send(msg.command, 0)
        elif t == "MISSION_SET_CURRENT":
            self.current, self.item_started = msg.seq, None

    # -------------------------------------------------------------- motion
    def _go(self, lat, lon, dt) -> bool:
        dy = (lat - self.lat) * M_PER_DEG
        dx = (lon - self.lon) * M_PER_DEG * math.cos(math.radians(self.lat))
        d = math.hypot(dx, dy)
        step = (self.speed or self.params.get("WP_SPEED", 2.0)) * dt
        if d <= max(step, 1e-6):
            self.lat, self.lon = lat, lon
            return True
        self.lat += dy / d * step / M_PER_DEG
        self.lon += dx / d * step / (M_PER_DEG * math.cos(math.radians(self.lat)))
        return False

    def _fly(self, dt: float) -> None:
        items = self.lists[0]
        if not (self.armed and self.mode == ROVER_MODES["AUTO"]) or self.current >= len(items):
            return
        it = items[self.current]
        if self.item_started is None:
            self.item_started = self.sim_s
        cmd, done = it.command, False
        if cmd == 178:
            self.speed, done = it.param2, True
        elif cmd == 22:
            self.alt, done = it.z, True
        elif cmd == 93:
            done = self.sim_s - self.item_started >= it.param1
        elif cmd in (16, 19, 17):
            arrived = self._go(it.x / 1e7, it.y / 1e7, dt)
            done = arrived and (cmd == 16 or (cmd == 19 and self.sim_s - self.item_started >= it.param1))
        else:
            done = True
        if done:
            self.current, self.item_started = self.current + 1, None
            if self.current >= len(items):
                self.mode = ROVER_MODES["HOLD"]

    def run(self) -> None:
        mav = self.conn.mav
        last = time.monotonic()
        next_hb = next_pos = 0.0
        while not self.stop_flag.is_set():
            msg = self.conn.recv_match(blocking=True, timeout=0.005)
            while msg is not None:
                self._handle(msg)
                msg = self.conn.recv_match(blocking=False)
            now = time.monotonic()
            dt = (now - last) * self.speedup
            last = now
            self.sim_s += dt
            self._fly(dt)
            if not getattr(self.conn, "clients", None):
                continue  # nobody to talk to yet (udpin learns its peer from the first packet)
            if now >= next_hb:
                next_hb = now + 0.2
                mav.heartbeat_send(self.mav_type, 3, 1 | (128 if self.armed else 0), self.mode, 4)
                mav.gps_raw_int_send(int(self.sim_s * 1e6), 3, int(self.lat * 1e7), int(self.lon * 1e7), 0,
                                     100, 100, 0, 0, 10)
            if now >= next_pos:
                next_pos = now + 0.02
                ms = int(self.sim_s * 1000)
                mav.global_position_int_send(ms, int(round(self.lat * 1e7)), int(round(self.lon * 1e7)),
                                             int(self.alt * 1000), int(self.alt * 1000), 0, 0, 0, 0)
                mav.mission_current_send(self.current)

    def stop(self) -> None:
        self.stop_flag.set()
        self.join(timeout=2)
        self.conn.close()
