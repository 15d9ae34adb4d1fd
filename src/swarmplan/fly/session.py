"""A flight: every vehicle's mission, fence, rally points and parameters uploaded and read
back, the vehicles started together, then watched against the plan.

The missions are the export's (:func:`swarmplan.io.qgc.vehicle_missions`), with waits
in seconds (no ``--start-time``): each wait counts from the moment a vehicle reaches
it, and all vehicles start at the same moment, so no UTC wait can roll over to the
next day when a vehicle comes to it late. The session also releases each vehicle
from its wait at the planned departure on its own clock (``MISSION_SET_CURRENT`` to
the first leg): an aircraft whose takeoff took longer than planned still leaves on
time, and if the link is lost the vehicle's own wait still ends.

Mission time is each vehicle's own clock (``GLOBAL_POSITION_INT.time_boot_ms``) since
its AUTO was accepted: wall time on a real vehicle, simulated time on SITL at any
speed-up. A flight folder holds ``<id>.tlog`` per vehicle and ``flight.json`` (the
plan, each vehicle's connection, firmware, start on its clock and the epoch), which
:mod:`swarmplan.fly.flown` reads.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from swarmplan.dynamics import dynamics_for, passing_times
from swarmplan.errors import ScenarioError
from swarmplan.files import write_text_atomic
from swarmplan.io.geo import from_geographic
from swarmplan.io.params import PLANE_LOITER_RADIUS_M, PX4_INT32
from swarmplan.io.qgc import plan_file_names, qgc_plan_dict
from swarmplan.io.schedule import envelope_times

from .items import FENCE, MISSION, RALLY, differences, fence_items, mission_items, rally_items, route_seqs
from .link import Link, LinkError
from .progress import Progress, Route, progress

#: What ``flight.json`` says it is.
FLIGHT_FORMAT = "swarmplan-flight/1"
#: Radius an ArduPlane circles its finish at (the finish loiter's radius 0: WP_LOITER_RAD,
#: default 60 m); within it, and 25 m more, a plane at the end of its route has arrived
#: (on SITL planes swung 65-67 m off the route's end onto that circle: "off route").
FINISH_LOITER_M = PLANE_LOITER_RADIUS_M


@dataclass
class Craft:
    """One vehicle of a flight: what it is sent and what it is checked against.

    Attributes
    ----------
    id, domain, vehicle_type, firmware : str
    doc : dict, its ``.plan`` document (:func:`swarmplan.io.qgc.qgc_plan_dict`)
    params : dict, name -> value (:mod:`swarmplan.io.params`)
    route : Route, its exported route in local metres with the plan's schedule, the
        envelope, and the timing model's passing times
    seqs : dict, where the wait, the first leg and the route's waypoints are in the
        uploaded mission (:func:`swarmplan.fly.items.route_seqs`)
    """

    id: str
    domain: str
    vehicle_type: str
    firmware: str
    doc: dict
    params: dict
    route: Route
    seqs: dict

    def lists(self) -> dict[int, list]:
        """MAVLink items by list type (mission, fence, rally)."""
        return {MISSION: mission_items(self.doc, self.firmware), FENCE: fence_items(self.doc),
                RALLY: rally_items(self.doc)}


def flight_missions(mission, raw_scenario: dict, base_dir, firmware: str = "ardupilot", finish: str = "loiter",
                    air_temp_c: float = 15.0):
    """(crafts, exported missions, geo block) of a checked mission: the export's missions
    with waits in seconds (:func:`swarmplan.io.qgc.vehicle_missions`, ``air_temp_c`` as
    there), and :func:`prepare`."""
    from swarmplan.io import export_inputs, vehicle_missions

    basic, _, geo = export_inputs(raw_scenario, mission, base_dir, None, "fly")
    missions = vehicle_missions(basic, mission, geo, firmware=firmware, finish=finish, air_temp_c=air_temp_c,
                                released=True)
    return prepare(missions, mission, geo, mission.name), missions, geo


def prepare(missions, mission, geo: dict, scenario_name: str | None = None) -> list[Craft]:
    """The crafts of a flight from the export's missions and the checked mission."""
    out = []
    platforms = {p.id: p for p in mission.scenario.platforms}
    delay_s, speed_pct = mission.tolerance
    for m in missions:
        doc = qgc_plan_dict(m, geo, scenario_name=scenario_name)
        over = platforms[m.id].dynamics
        dyn = dynamics_for(m.vehicle_type, m.limits.firmware, over.model_dump() if over is not None else None)
        xy = np.asarray(m.route.xy, dtype=float)
        speed, dep = float(m.route.speed_mps), float(m.route.departure_s)
        # planned times and windows as the check computes them (flows, timing model), as in waypoints.csv
        earliest, latest = envelope_times(m.route, (delay_s, speed_pct))
        route = Route(xy, speed, dep, float(delay_s), float(speed_pct), passing_times(xy, speed, dyn, dep),
                      np.asarray(m.route.arrival_s, dtype=float), earliest, latest)
        out.append(Craft(m.id, m.domain, m.vehicle_type, m.limits.firmware, doc, {p.name: float(p.value) for p in m.params},
                         route, route_seqs(doc, m.limits.firmware)))
    return out


def parse_connections(specs: list[str], ids: list[str]) -> dict[str, str]:
    """``ID=URL`` options -> {id: url}, every vehicle of the plan once.

    Raises
    ------
    ScenarioError
        A spec without ``=``, an id not in the plan, one given twice, a vehicle without one.
    """
    out: dict[str, str] = {}
    for spec in specs:
        vid, sep, url = spec.partition("=")
        if not sep or not vid or not url:
            raise ScenarioError(f"--connect {spec[:60]!r}: must be ID=URL (e.g. S1=tcp:127.0.0.1:5760)")
        if vid not in ids:
            raise ScenarioError(f"--connect {vid[:40]!r}: no such vehicle in the plan ({', '.join(ids)})")
        if vid in out:
            raise ScenarioError(f"--connect {vid!r}: given twice")
        out[vid] = url
    missing = [i for i in ids if i not in out]
    if missing:
        raise ScenarioError(f"--connect: no connection for {', '.join(missing)} (every vehicle of the plan flies)")
    return out


@dataclass
class Watch:
    """What the monitor knows of one vehicle in flight."""

    craft: Craft
    link: Link
    start_boot_s: float = math.nan
    along_m: float = 0.0
    progress: Progress | None = None
    released: bool = False
    status: str = "ready"
    arrived_s: float = math.nan  # mission time it came within 5 m of its finish
    track: list = field(default_factory=list)  # (t, x, y)

    @property
    def mission_time_s(self) -> float:
        return self.link.state.time_boot_s - self.start_boot_s


class Flight:
    """The vehicles of one flight, their links and logs.

    Parameters
    ----------
    crafts : list of Craft
    urls : dict, id -> pymavlink connection string
    folder : Path, where the tlogs and ``flight.json`` go (created)
    geo : dict, the scenario's ``geo`` block (lon/lat <-> local metres)
    plan_path : str, recorded in ``flight.json``
    timeout_s : float, per MAVLink exchange
    say : callable(str), progress messages
    """

    def __init__(self, crafts: list[Craft], urls: dict[str, str], folder, geo: dict, plan_path: str = "",
                 timeout_s: float = 10.0, say=print):
        self.crafts, self.urls, self.geo, self.say = crafts, urls, geo, say
        self.folder = Path(folder)
        self.plan_path, self.timeout_s = plan_path, timeout_s
        self.watches: list[Watch] = []
        self.started = False
        self.epoch_utc: str | None = None
        self.warnings: list[str] = []
        self.tlog_names = {c.id: n[:-5] + ".tlog" for c, n in zip(crafts, plan_file_names(c.id for c in crafts))}

    # ------------------------------------------------------------------ before the start

    def connect(self) -> None:
        """Open every link and wait for each vehicle's heartbeat."""
        self.folder.mkdir(parents=True, exist_ok=True)
        for c in self.crafts:
            link = Link(c.id, self.urls[c.id], self.folder / self.tlog_names[c.id], self.timeout_s)
            self.watches.append(Watch(c, link))
            link.wait_heartbeat()
            self.say(f"{c.id}: connected ({self.urls[c.id]}), mode {link.state.mode}")

    def upload(self, position_timeout_s: float = 120.0) -> None:
        """Wait for each vehicle's position, then set its parameters and upload its lists,
        reading everything back. Raises LinkError on the first difference."""
        for w in self.watches:
            c, link = w.craft, w.link
            link.wait_position(position_timeout_s)
            bad = link.set_params(c.params, PX4_INT32 if c.firmware == "px4" else frozenset())
            if bad:
                raise LinkError(f"{c.id}: parameters not set: {', '.join(bad)}")
            for kind, items in c.lists().items():
                link.upload(items, kind)
                diff = differences(items, link.download(kind), {MISSION: "mission", FENCE: "fence",
                                                                 RALLY: "rally"}[kind])
                if diff:
                    raise LinkError(f"{c.id}: read back differs: {diff[0]}"
                                    + (f" (and {len(diff) - 1} more)" if len(diff) > 1 else ""))
            counts = {k: len(v) for k, v in c.lists().items()}
            self.say(f"{c.id}: {len(c.params)} parameters, mission {counts[MISSION]}, fence {counts[FENCE]}, "
                     f"rally {counts[RALLY]} items uploaded and read back identical")

    def start(self, epoch: float | None = None) -> None:
        """Arm every vehicle, then switch all to AUTO back to back, at ``epoch`` (Unix time; None: now)."""
        if epoch is not None:
            while time.time() < epoch:
                for w in self.watches:
                    w.link.heartbeat()
                    w.link.pump(min(0.2, max(0.0, epoch - time.time())))
        armed: list[Watch] = []  # armed, or asked to arm (an ACK lost: it may be)
        try:
            for w in self.watches:
                w.link.set_current(1 if w.craft.firmware == "ardupilot" else 0)
                armed.append(w)
                w.link.arm()
            for w in self.watches:
                w.link.set_mode("AUTO" if w.craft.firmware == "ardupilot" else "MISSION")  # PX4's mission mode
                w.start_boot_s = w.link.state.time_boot_s
                self.started = True
        except LinkError as exc:
            self._called_off(armed, exc)
            raise
        self.epoch_utc = datetime.now(timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")
        self.write_record()
        self.say(f"started {len(self.watches)} vehicles at {self.epoch_utc}")

    def _called_off(self, armed: list, exc: Exception) -> None:
        """A start that failed half-way: the vehicles armed but not started are disarmed
        (they have not moved), those already started go on (the record says which, for
        ``report --flown``), and the failure names both."""
        going = [w for w in armed if not math.isnan(w.start_boot_s)]
        disarmed, stuck = [], []
        for w in armed:
            if w not in going:
                try:
                    w.link.disarm()
                    disarmed.append(w.craft.id)
                except LinkError as err:
                    stuck.append(w.craft.id)
                    self.say(f"{w.craft.id}: could not disarm ({err}); disarm it from a ground station")
        if going:
            self.epoch_utc = datetime.now(timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")
            self.warnings.append(f"the start failed ({exc}); started: {', '.join(w.craft.id for w in going)}")
            try:
                self.write_record()
            except ScenarioError as err:  # a full disk: the flight goes on, unrecorded
                self.say(f"flight.json not written: {err}")
        self.say(f"start called off: {', '.join(w.craft.id for w in going) or 'no vehicle'} started, "
                 f"{', '.join(disarmed) or 'none'} disarmed"
                 + (f", {', '.join(stuck)} perhaps still armed" if stuck else ""))

    def write_record(self) -> Path:
        """``flight.json``: the plan, each vehicle's connection, tlog, firmware and start on its clock."""
        doc = {"format": FLIGHT_FORMAT, "plan": self.plan_path, "epoch_utc": self.epoch_utc,
               "vehicles": [{"id": w.craft.id, "url": self.urls[w.craft.id], "tlog": self.tlog_names[w.craft.id],
                             "firmware": w.craft.firmware, "vehicle_type": w.craft.vehicle_type,
                             "start_boot_s": None if math.isnan(w.start_boot_s) else w.start_boot_s,
                             "departure_s": w.craft.route.departure_s,
                             "waypoint_seqs": w.craft.seqs["waypoints"]} for w in self.watches],
               "warnings": self.warnings}
        return write_text_atomic(self.folder / "flight.json", json.dumps(doc, indent=2) + "\n")

    # ------------------------------------------------------------------ in flight

    def step(self, seconds: float = 0.25) -> None:
        """Read every link for about ``seconds``, update each vehicle against its plan,
        release waits at their departure, note warnings."""
        per = seconds / max(len(self.watches), 1)
        for w in self.watches:
            link, c = w.link, w.craft
            link.heartbeat()
            link.pump(per)
            s = link.state
            if math.isnan(s.lat) or math.isnan(w.start_boot_s):
                continue
            t = w.mission_time_s
            xy = from_geographic(np.array([[s.lon, s.lat]]), self.geo)[0]
            w.track.append((t, float(xy[0]), float(xy[1])))
            p = progress(c.route, xy, t, from_along=w.along_m,
                         finish_radius_m=FINISH_LOITER_M + 25.0 if c.vehicle_type in ("plane", "vtol") else None)
            w.along_m = max(w.along_m, p.along_m)
            # No deviation warnings once it has arrived (a loiter circles its finish), nor
            # for an aircraft before its release (it takes off and circles its start).
            settled = w.status == "arrived" or (not w.released and c.vehicle_type in ("plane", "copter", "vtol"))
            if p.status != w.status and p.status in ("early", "late", "off route") and not settled:
                msg = (f"{c.id}: {p.status} at t = {t:.1f} s ({p.lag_s:+.1f} s against the plan, "
                       f"{p.cross_m:.1f} m off the route)")
                self.warnings.append(msg)
                self.say("warning: " + msg)
            w.progress = p
            if w.status != "arrived" and p.status == "arrived":
                w.arrived_s = t
            w.status = "arrived" if w.status == "arrived" else p.status  # then it loiters, or holds
            if not w.released and s.seq == c.seqs["wait"] and t >= c.route.departure_s:
                link.set_current(c.seqs["first_leg"])  # the vehicle's own wait may still be running
                w.released = True
            elif s.seq > c.seqs["wait"]:
                w.released = True

    def watch(self, max_time_s: float = 600.0, on_step=None) -> None:
        """Step until every vehicle is done, or ``max_time_s`` mission seconds after the last
        planned arrival; ``on_step(flight)`` after each step (a live table)."""
        end = max(float(c.route.planned_time(c.route.along[-1])) for c in self.crafts) + max_time_s
        while not self.done() and min(w.mission_time_s for w in self.watches) < end:
            self.step()
            if on_step is not None:
                on_step(self)

    #: Mission seconds watched after a vehicle's arrival: its logs hold its stop at the finish.
    SETTLE_S = 20.0

    def done(self) -> bool:
        """Every vehicle has arrived :attr:`SETTLE_S` ago (or disarmed after its start)."""
        return bool(self.watches) and all(
            (w.status == "arrived" and w.mission_time_s - w.arrived_s >= self.SETTLE_S)
            or (self.started and not w.link.state.armed and w.mission_time_s > 5) for w in self.watches)

    def rows(self) -> list[dict]:
        """The monitor's table: one row per vehicle (strings)."""
        out = []
        for w in self.watches:
            s, p, c = w.link.state, w.progress, w.craft
            wps = c.seqs["waypoints"]
            passed = sum(1 for q in wps[1:] if s.seq > q)
            out.append({"id": c.id, "mode": s.mode, "armed": "yes" if s.armed else "no",
                        "t s": "" if math.isnan(w.start_boot_s) else f"{w.mission_time_s:.1f}",
                        "wp": f"{passed}/{len(wps) - 1}", "speed m/s": f"{s.ground_speed_mps:.1f}",
                        "plan m/s": f"{c.route.speed_mps:g}",
                        "lag s": "" if p is None else f"{p.lag_s:+.1f}",
                        "vs model s": "" if p is None else f"{p.model_lag_s:+.1f}",
                        "off m": "" if p is None else f"{p.cross_m:.1f}",
                        "status": w.status})
        return out

    def close(self) -> None:
        if self.started:
            self.write_record()
        for w in self.watches:
            w.link.close()


def status_table(flight: Flight, title: str = "swarmplan fly"):
    """A rich Table of :meth:`Flight.rows` (red: late, early or off route)."""
    from rich import box
    from rich.table import Table

    table = Table(title=title, title_justify="left", box=box.SIMPLE_HEAD)
    rows = flight.rows()
    for col in (rows[0] if rows else {"id": ""}):
        table.add_column(col, justify="left" if col in ("id", "mode", "status") else "right")
    for r in rows:
        style = "red" if r["status"] in ("late", "early", "off route") else None
        table.add_row(*r.values(), style=style)
    return table
