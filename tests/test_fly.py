"""swarmplan fly without SITL: items, parameter files, the timing model, progress, and whole
flights against fake vehicles on loopback UDP (tests/fake_vehicle.py)."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pymavlink")

import swarmplan  # noqa: E402
from fake_vehicle import FakeVehicle  # noqa: E402
from swarmplan.dynamics import (corner_speeds, dynamics_for, extra_seconds, leg_durations,  # noqa: E402
                                passing_times, waypoint_speeds)
from swarmplan.errors import ScenarioError  # noqa: E402
from swarmplan.fly.items import FENCE, MISSION, Item, differences, fence_items, mission_items  # noqa: E402
from swarmplan.fly.link import Link, LinkError  # noqa: E402
from swarmplan.fly.progress import Route, progress, project  # noqa: E402
from swarmplan.fly.session import parse_connections  # noqa: E402
from swarmplan.io.params import (check_air_temp, equivalent_airspeed, param_file_text, read_param_file,  # noqa: E402
                                 vehicle_parameters)

SCENARIO = {
    "name": "fly-test", "crs": "EPSG:4326", "time_step_s": 5.0,
    "domains": {"sea": {"keep_in": {"type": "polygon", "points": [[174.10, -35.28], [174.13, -35.28],
                                                                  [174.13, -35.26], [174.10, -35.26]]},
                        "keep_out": []}},
    "communication_range_m": {"sea-sea": 8000},
    "platforms": [
        {"id": "S1", "domain": "sea", "start": [174.105, -35.275], "finish": [174.124, -35.266], "speed_mps": 10.0,
         "min_turn_radius_m": 40, "safety_radius_m": 20, "waypoints": 1},
        {"id": "S2", "domain": "sea", "start": [174.106, -35.265], "finish": [174.125, -35.274], "speed_mps": 12.0,
         "min_turn_radius_m": 40, "safety_radius_m": 20, "waypoints": 1}],
}


# ------------------------------------------------------------------ the timing model

def test_a_straight_leg_costs_one_ramp_up_and_one_down():
    dyn = dynamics_for("boat")  # ATC_ACCEL_MAX 1 m/s^2, jerk 1 m/s^3
    extra = extra_seconds([[0, 0], [5000, 0]], 10.0, dyn)
    # each ramp of 10 m/s takes v/a + a/j = 11 s at half the speed: 5.5 s lost at each end
    assert extra == pytest.approx([11.0], abs=1e-6)
    plane = dynamics_for("plane")  # airborne at its speed, flies on at the finish
    assert extra_seconds([[0, 0], [5000, 0]], 25.0, plane) == pytest.approx([0.0], abs=1e-9)


def test_sharper_corners_cost_more_and_short_legs_never_reach_cruise():
    dyn = dynamics_for("boat")
    times = [leg_durations([[0, 0], [2000, 0], [2000 + 2000 * math.cos(a), 2000 * math.sin(a)]], 10.0, dyn).sum()
             for a in np.radians([10, 45, 60, 90, 150])]
    assert times[0] == pytest.approx(times[1])  # gentle corners are taken at full speed
    assert times[1] < times[2] < times[3] < times[4]
    # 2 m inside the waypoint at 0.6 g: a 90 degree corner is taken at sqrt(5.88 * 2 / (sqrt 2 - 1)) m/s
    assert corner_speeds([np.pi / 2], 10.0, dyn)[0] == pytest.approx(math.sqrt(0.6 * 9.80665 * 2 / (2 ** 0.5 - 1)))
    short = leg_durations([[0, 0], [20, 0]], 10.0, dyn)[0]
    assert short > 20 / 10.0 * 2  # far below cruise on a 20 m leg
    t = passing_times([[0, 0], [100, 0], [200, 0]], 10.0, dyn, departure_s=5.0)
    assert t[0] == 5.0 and np.all(np.diff(t) > 0)


@pytest.mark.parametrize("chords", [4, 16, 64])
def test_a_turn_sampled_by_chords_is_taken_at_its_arcs_speed_however_fine_the_samples(chords):
    # Each chord corner alone is gentle (a huge radius 2 m inside it): a flown turn of 20 m
    # radius was timed at full speed, faster the finer its samples, where the boat's 0.6 g
    # allows sqrt(5.88 * 20) = 10.8 m/s.
    dyn = dynamics_for("boat")
    r = 20.0
    phi = np.linspace(0.0, np.pi / 2, chords + 1)
    arc = np.column_stack([r * np.sin(phi), r - r * np.cos(phi)]) + [500.0, 0.0]
    pts = np.vstack([[0.0, 0.0], arc, arc[-1] + [0.0, 500.0]])
    u = waypoint_speeds(pts, 15.0, dyn)
    on_arc = u[2:-2]  # the samples inside the turn
    limit = math.sqrt(0.6 * 9.80665 * r)
    assert on_arc.max() <= limit * (1 + 1e-9)
    assert on_arc.min() >= 0.9 * limit  # a chord's radius is within its sagitta of r


def test_dynamics_overrides_are_checked_and_applied():
    slow = dynamics_for("boat", overrides={"accel_mps2": 0.5, "decel_mps2": 0.5})
    assert extra_seconds([[0, 0], [5000, 0]], 10.0, slow)[0] > extra_seconds([[0, 0], [5000, 0]], 10.0,
                                                                            dynamics_for("boat"))[0]
    with pytest.raises(ValueError, match=r"dynamics\.accel_mps2: must be a number > 0"):
        dynamics_for("boat", overrides={"accel_mps2": -1.0})
    with pytest.raises(ValueError, match=r"dynamics\.warp: not one of"):
        dynamics_for("boat", overrides={"warp": 9})
    sc = json.loads(json.dumps(SCENARIO))
    sc["platforms"][0]["dynamics"] = {"accel_mps2": 0}
    with pytest.raises(ScenarioError, match=r"platforms\[0\]\.dynamics\.accel_mps2"):
        swarmplan.load_scenario(sc)


# ------------------------------------------------------------------ parameter files, items

def test_parameter_files_say_what_the_mission_assumes_and_read_back():
    boat = {p.name: p.value for p in vehicle_parameters("ardupilot", "boat", 10.0, 16.0, 2.0)}
    assert boat == {"WP_SPEED": 10.0, "WP_RADIUS": 2.0, "FENCE_ENABLE": 1, "FENCE_TYPE": 4, "FENCE_ACTION": 2,
                    "FENCE_MARGIN": 2.0}
    copter = {p.name: p.value for p in vehicle_parameters("ardupilot", "copter", 12.5, 0.5, 2.0)}
    assert copter["WPNAV_SPEED"] == 1250.0 and copter["WPNAV_RADIUS"] == 200.0 and copter["FENCE_MARGIN"] == 0.5
    assert copter["AUTO_OPTIONS"] == 2  # takeoff in AUTO with no pilot on the throttle
    plane = {p.name: p.value for p in vehicle_parameters("ardupilot", "plane", 20.0, 3.0, 2.0, 25.0)}
    assert "AIRSPEED_MAX" not in plane and plane["FENCE_ACTION"] == 1  # 20 m/s is within the default 22
    assert plane["AIRSPEED_CRUISE"] == 20.0 and plane["BARO_GND_TEMP"] == 25.0  # the air it was converted for
    px4 = {p.name for p in vehicle_parameters("px4", "copter", 12.0, 3.0, 2.0)}
    assert px4 == {"NAV_ACC_RAD", "MPC_XY_CRUISE", "GF_ACTION"}
    # PX4's speed caps (FW_AIRSPD_MAX 20, MPC_XY_VEL_MAX 12 by default) are raised above a faster plan.
    fast = {p.name: p.value for p in vehicle_parameters("px4", "plane", 24.6, 3.0, 2.0)}
    assert fast["FW_AIRSPD_TRIM"] == 24.6 and fast["FW_AIRSPD_MAX"] == 27
    fast = [(p.name, p.value) for p in vehicle_parameters("px4", "copter", 15.0, 3.0, 2.0)]
    names = [n for n, _ in fast]  # the cap before the cruise speed, which PX4 would clamp to it
    assert dict(fast)["MPC_XY_VEL_MAX"] == 16 and names.index("MPC_XY_VEL_MAX") < names.index("MPC_XY_CRUISE")
    params = vehicle_parameters("ardupilot", "boat", 10.0, 16.0, 2.0)
    text = param_file_text(params, ["a header"])
    assert text.startswith("# a header\n") and read_param_file(text) == {p.name: float(p.value) for p in params}
    with pytest.raises(ScenarioError, match=r"parameter file line 2: must be NAME VALUE"):
        read_param_file("WP_SPEED 3\nWP_RADIUS two\n")


def test_aircraft_are_told_the_equivalent_airspeed_of_their_true_airspeed():
    # Independently: ArduPilot SITL's own conversion (AP_HAL_SITL/sitl_airspeed.cpp) at 25 C,
    # with the standard atmosphere's pressure at the altitude.
    for h in (0.0, 100.0, 1500.0):
        p = 101325.0 * (1 - 2.25577e-5 * h) ** 5.25588
        eas2tas = math.sqrt(1.225 / (p / (287.053 * (298.15 - 0.0065 * h))))
        assert equivalent_airspeed(22.0, h, 25.0) == pytest.approx(22.0 / eas2tas, rel=1e-4)
    assert equivalent_airspeed(22.0, 0.0) == pytest.approx(22.0, rel=1e-4)  # standard air at sea level
    # SITL's 25 C air at 100 m: told 22 m/s, a plane flies 3 % fast (seen on SITL before this conversion)
    assert 1.02 < 22.0 / equivalent_airspeed(22.0, 100.0, 25.0) < 1.03
    assert equivalent_airspeed(22.0, 100.0, 35.0) < equivalent_airspeed(22.0, 100.0, 5.0)  # hot air is thin
    for bad in (float("nan"), 80.0, -100.0, "15", True):
        with pytest.raises(ScenarioError, match=r"^--air-temp: must be a sea-level air temperature"):
            check_air_temp(bad)


def _doc():
    return {"mission": {"plannedHomePosition": [-35.27, 174.1, 0.0], "items": [
        {"command": 16, "frame": 3, "params": [0, 2.0, 0, None, -35.27, 174.1, 0.0], "autoContinue": True},
        {"command": 178, "frame": 2, "params": [1, 10.0, -1, 0, 0, 0, 0], "autoContinue": True},
        {"command": 93, "frame": 2, "params": [30.0, -1, -1, -1, 0, 0, 0], "autoContinue": True},
        {"command": 16, "frame": 3, "params": [0, 2.0, 0, None, -35.26, 174.12, 0.0], "autoContinue": True}]},
        "geoFence": {"polygons": [{"inclusion": True, "polygon": [[-35.28, 174.1], [-35.28, 174.13],
                                                                  [-35.26, 174.13]]}],
                     "circles": [{"inclusion": False, "circle": {"center": [-35.27, 174.11], "radius": 50.0}}]},
        "rallyPoints": {"points": []}}


def test_items_put_home_first_on_ardupilot_and_spell_fences_vertex_by_vertex():
    doc = _doc()
    ap, px = mission_items(doc, "ardupilot"), mission_items(doc, "px4")
    assert [i.command for i in ap] == [16, 16, 178, 93, 16] and [i.command for i in px] == [16, 178, 93, 16]
    assert ap[4].x == -352600000 and ap[4].y == 1741200000 and ap[2].x == 0  # a DO item has no position
    fence = fence_items(doc)
    assert [i.command for i in fence] == [5001, 5001, 5001, 5004] and fence[0].params[0] == 3.0
    assert fence[3].params[0] == 50.0
    assert differences(ap, list(ap)) == []
    moved = list(ap)
    moved[4] = Item(16, 3, moved[4].params, moved[4].x + 5, moved[4].y, 0.0)
    assert differences(ap, moved) == [f"mission[4]: position -35.2599995, 174.1200000, 0.00 read back, "
                                      f"-35.2600000, 174.1200000, 0.00 sent"]
    slow = list(ap)
    slow[2] = Item(178, 2, (1.0, 5.0, -1.0, 0.0), 0, 0, 0.0)
    assert differences(ap, slow) == ["mission[2]: param2 5 read back, 10 sent"]
    assert differences(ap, ap[:-1]) == ["mission: 4 items read back, 5 sent"]
    # ArduPilot keeps no altitude of a fence item: a breach return point reads back at 0.
    doc["geoFence"]["breachReturn"] = [-35.26, 174.12, 60.0]
    sent = fence_items(doc)
    got = [Item(i.command, i.frame, i.params, i.x, i.y, 0.0) for i in sent]
    assert sent[-1].z == 60.0 and differences(sent, got, "fence") == []


class _Conn:
    """A MAVLink connection that records what is sent and echoes parameters and acks."""

    def __init__(self, modes):
        self.modes, self.sent, self.mav = modes, [], self
        self.queue = []

    def mode_mapping(self):
        return self.modes

    def command_long_send(self, *args):
        self.sent.append(("command", args))
        self.queue.append(types_ns(get_type=lambda: "COMMAND_ACK", command=args[2], result=0))

    def param_set_send(self, target_system, target_component, name, value, kind):
        self.sent.append(("param", name.decode(), value, kind))
        self.queue.append(types_ns(get_type=lambda: "PARAM_VALUE", param_id=name.decode(), param_value=value,
                                   param_type=kind))

    def recv_match(self, blocking=False, timeout=None):
        return self.queue.pop(0) if self.queue else None


def types_ns(**kw):
    import types

    return types.SimpleNamespace(get_srcSystem=lambda: 1, **kw)


def test_px4_modes_and_integer_parameters_are_sent_as_px4_reads_them():
    import struct

    from pymavlink import mavutil

    link = Link.__new__(Link)
    link.vid, link.timeout_s, link.tlog, link.target = "V1", 1.0, None, (1, 1)
    link.state = type(Link("x", "udpout:127.0.0.1:9").state)()
    link.conn = _Conn(mavutil.px4_map)
    link.set_mode("MISSION", retry_s=0.0)
    _, args = link.conn.sent[-1]
    assert args[2] == 176 and args[4:7] == tuple(float(v) for v in mavutil.px4_map["MISSION"])
    assert link.set_params({"GF_ACTION": 2, "NAV_ACC_RAD": 2.5}, frozenset({"GF_ACTION"})) == []
    (_, _, wire, kind), (_, _, value, real) = [s for s in link.conn.sent if s[0] == "param"]
    assert kind == 6 and struct.unpack("<i", struct.pack("<f", wire))[0] == 2  # the int's four bytes
    assert real == 9 and value == 2.5
    link.conn = _Conn({"AUTO": 10})  # ArduPilot: one custom mode number
    link.set_mode("AUTO", retry_s=0.0)
    assert link.conn.sent[-1][1][4:6] == (1, 10)


# ------------------------------------------------------------------ progress against the plan

def test_progress_follows_the_route_and_judges_the_envelope():
    route = Route(np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0]]), 10.0, 20.0, 10.0, 3.0)
    assert project(route.xy, [500.0, 3.0]) == pytest.approx((500.0, 3.0))
    # the route passes near itself only through its corner; progress never jumps back
    assert project(route.xy, [990.0, 5.0], from_along=1004.0)[0] >= 1004.0
    # a vehicle drifting a little back (holding its start in a tide) stays where it was, not on a later leg
    assert project(route.xy, [1.0, 0.0], from_along=2.0) == pytest.approx((2.0, 1.0))
    on = progress(route, [500.0, 0.0], 20.0 + 50.0)
    assert on.status == "on plan" and on.lag_s == pytest.approx(0.0)
    late = progress(route, [500.0, 0.0], 20.0 + 50.0 + 12.0)  # 12 s late: 10 s delay + 3 % of 50 s = 11.5 s
    assert late.status == "late" and late.lag_s == pytest.approx(12.0)
    assert progress(route, [500.0, 0.0], 20.0 + 50.0 + 11.0).status == "on plan"
    assert progress(route, [500.0, 0.0], 20.0 + 47.0).status == "early"  # earlier than 50 / 1.03 s
    assert progress(route, [500.0, 40.0], 70.0).status == "off route"
    assert progress(route, [0.0, 0.0], 5.0).status == "waiting"
    assert progress(route, [1000.0, 999.0], 230.0).status == "arrived"
    # at the route's end 65 m to the side: a boat is off route, a plane swinging onto the
    # circle it loiters on at its finish has arrived; farther out it is off route too
    assert progress(route, [1065.0, 998.0], 230.0, from_along=1995.0).status == "off route"
    assert progress(route, [1065.0, 998.0], 230.0, from_along=1995.0, finish_radius_m=85.0).status == "arrived"
    assert progress(route, [1100.0, 998.0], 230.0, from_along=1995.0, finish_radius_m=85.0).status == "off route"


def test_connections_are_checked_before_anything_is_sent():
    assert parse_connections(["S1=udpout:127.0.0.1:1", "S2=tcp:h:2"], ["S1", "S2"]) == {
        "S1": "udpout:127.0.0.1:1", "S2": "tcp:h:2"}
    for specs, match in ((["S1"], r"--connect 'S1': must be ID=URL"),
                         (["S9=tcp:h:1", "S1=tcp:h:2"], r"--connect 'S9': no such vehicle"),
                         (["S1=a", "S1=b"], r"--connect 'S1': given twice"),
                         (["S1=tcp:h:1"], r"--connect: no connection for S2")):
        with pytest.raises(ScenarioError, match=match):
            parse_connections(specs, ["S1", "S2"])


# ------------------------------------------------------------------ against fake vehicles

@pytest.fixture
def fake():
    """A fake vehicle (its refusals set by the test) and a link to it."""
    made = []

    def make(no_space: int):
        v = FakeVehicle(-35.27, 174.1, no_space=no_space)
        v.start()
        link = Link("S1", v.url, timeout_s=3.0)
        made.append((v, link))
        link.wait_heartbeat()
        return v, link

    yield make
    for v, link in made:
        link.close()
        v.stop()


def test_upload_retries_the_after_boot_refusal_and_reads_back(fake):
    v, link = fake(no_space=2)
    link.wait_position(5.0)
    items = mission_items(_doc(), "ardupilot")
    link.upload(items, MISSION, retry_s=30.0)
    assert v.refusals == 2 and [i.command for i in v.lists[MISSION]] == [16, 16, 178, 93, 16]
    assert differences(items, link.download(MISSION)) == []
    link.upload(fence_items(_doc()), FENCE)
    assert differences(fence_items(_doc()), link.download(FENCE), "fence") == []
    assert link.set_params({"WP_SPEED": 10.0, "FENCE_TYPE": 4}) == []
    assert v.params["WP_SPEED"] == 10.0


def test_a_refusal_that_lasts_is_one_line(fake):
    _, link = fake(no_space=1000)
    with pytest.raises(LinkError, match=r"^S1: mission upload refused \(MAV_MISSION_RESULT 4\)$"):
        link.upload(mission_items(_doc(), "ardupilot"), MISSION, retry_s=0.5)


ROOT = Path(__file__).resolve().parents[1]


def _cli(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "swarmplan", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


@pytest.fixture(scope="module")
def tiny_plan(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fly")
    (folder / "scenario.json").write_text(json.dumps(SCENARIO))
    plan = swarmplan.plan(swarmplan.load_scenario(folder / "scenario.json"), seed=1, max_evaluations=800)
    assert plan.feasible
    plan.write(folder / "plan.json")
    return folder


def test_the_monitor_judges_each_vehicle_by_the_checked_schedule_and_its_window(tmp_path):
    """A plan timed by the dynamics model: fly's planned times and envelope windows are the
    check's (waypoints.csv), not the route's length over its speed."""
    from swarmplan.fly.session import flight_missions
    from swarmplan.io.loader import raw_scenario
    from swarmplan.io.schedule import envelope_times
    from swarmplan.planner import checked_mission

    (tmp_path / "scenario.json").write_text(json.dumps({**SCENARIO, "timing": "dynamics"}))
    plan = swarmplan.plan(swarmplan.load_scenario(tmp_path / "scenario.json"), seed=1, max_evaluations=300)
    plan.write(tmp_path / "plan.json")
    mission = checked_mission(tmp_path / "scenario.json", tmp_path / "plan.json")
    raw, base = raw_scenario(tmp_path / "scenario.json")
    crafts, missions, _ = flight_missions(mission, raw, base)
    for c, m in zip(crafts, missions):
        along = c.route.along
        np.testing.assert_allclose(c.route.planned_time(along), m.route.arrival_s, atol=1e-9)
        constant = c.route.departure_s + along / c.route.speed_mps
        assert c.route.planned_time(along)[-1] > constant[-1] + 5  # the ramps and the stop cost seconds
        for got, want in zip(c.route.window(along), envelope_times(m.route, mission.tolerance)):
            np.testing.assert_allclose(got, want, atol=1e-9)
        # half-way along a leg the window lies between its ends' windows
        mid = 0.5 * (along[0] + along[1])
        early, late = c.route.window(mid)
        assert c.route.window(along[0])[0] <= early <= c.route.window(along[1])[0] and early < late


def test_fly_uploads_starts_together_watches_and_reports(tiny_plan, tmp_path):
    plan = json.loads((tiny_plan / "plan.json").read_text())
    starts = {p["id"]: p["path_lonlat"][0] for p in plan["platforms"]}
    fakes = {vid: FakeVehicle(lat=lonlat[1], lon=lonlat[0], speedup=25.0, no_space=1) for vid, lonlat in starts.items()}
    for f in fakes.values():
        f.start()
    try:
        res = _cli("fly", tiny_plan / "plan.json", *sum((["--connect", f"{k}={f.url}"] for k, f in fakes.items()), []),
                   "-o", tmp_path / "flight", "--timeout", "3", "--max-time", "60")
    finally:
        for f in fakes.values():
            f.stop()
    assert res.returncode == 0, res.stderr[-2000:]
    assert "uploaded and read back identical" in res.stderr and "every vehicle arrived" in res.stdout
    for k, f in fakes.items():
        assert f.params["WP_SPEED"] == {"S1": 10.0, "S2": 12.0}[k] and f.params["FENCE_TYPE"] == 4
        assert [i.command for i in f.lists[MISSION]][:4] == [16, 16, 178, 93]  # home, start, speed, wait
    record = json.loads((tmp_path / "flight" / "flight.json").read_text())
    assert [v["id"] for v in record["vehicles"]] == ["S1", "S2"] and all(v["start_boot_s"] is not None
                                                                         for v in record["vehicles"])
    assert all((tmp_path / "flight" / v["tlog"]).stat().st_size > 0 for v in record["vehicles"])
    rep = _cli("report", tiny_plan / "plan.json", "--flown", tmp_path / "flight", "-o", tmp_path / "rep")
    assert rep.returncode == 0, rep.stderr[-2000:]
    rows = list(csv.DictReader((tmp_path / "rep" / "flown.csv").open()))
    assert [(r["id"], r["k"]) for r in rows] == [("S1", "0"), ("S1", "1"), ("S1", "2"), ("S2", "0"), ("S2", "1"),
                                                 ("S2", "2")]
    # the fake flies at constant speed: it passes every point within a few of its position reports of the plan
    assert max(abs(float(r["late_s"])) for r in rows) < 3.0
    assert (tmp_path / "rep" / "flown.png").stat().st_size > 10_000
    # Flying again into the same folder would truncate these logs under the old record: refused.
    logs = {p.name: p.read_bytes() for p in (tmp_path / "flight").iterdir()}
    again = _cli("fly", tiny_plan / "plan.json", *sum((["--connect", f"{k}=udpout:127.0.0.1:9"] for k in fakes), []),
                 "-o", tmp_path / "flight")
    assert again.returncode == 2 and "holds an earlier flight's S1.tlog, S2.tlog, flight.json" in again.stderr
    assert {p.name: p.read_bytes() for p in (tmp_path / "flight").iterdir()} == logs
    # A flight record that is not one is refused in one line.
    bad = tmp_path / "bad_flight"
    bad.mkdir()
    (bad / "flight.json").write_text(json.dumps({**record, "vehicles": None}))
    rep = _cli("report", tiny_plan / "plan.json", "--flown", bad, "-o", tmp_path / "rep2")
    assert rep.returncode == 2 and "vehicles: must be a list" in rep.stderr, rep.stderr
    assert len(rep.stderr.strip().splitlines()) == 1 and not (tmp_path / "rep2").exists()


def test_fly_refuses_bad_input_in_one_line(tiny_plan, tmp_path):
    for args, match in (([], "--connect: no connection for S1, S2"),
                        (["--connect", "S1"], "--connect 'S1': must be ID=URL"),
                        (["--connect", "S1=udpout:127.0.0.1:9", "--connect", "S2=udpout:127.0.0.1:9",
                          "--start-time", "soon"], "--start-time: 'soon' is not an ISO 8601")):
        res = _cli("fly", tiny_plan / "plan.json", *args, "-o", tmp_path / "f")
        assert res.returncode == 2 and match in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert not (tmp_path / "f" / "flight.json").exists()


def test_a_read_back_that_differs_stops_before_any_start(tiny_plan, tmp_path):
    plan = json.loads((tiny_plan / "plan.json").read_text())
    fakes = [FakeVehicle(lat=p["path_lonlat"][0][1], lon=p["path_lonlat"][0][0], corrupt_readback=(k == 1))
             for k, p in enumerate(plan["platforms"])]
    for f in fakes:
        f.start()
    try:
        res = _cli("fly", tiny_plan / "plan.json", "--connect", f"S1={fakes[0].url}", "--connect",
                   f"S2={fakes[1].url}", "-o", tmp_path / "f", "--timeout", "3")
    finally:
        for f in fakes:
            f.stop()
    assert res.returncode == 1 and "S2: read back differs: mission[1]: position" in res.stderr
    assert "no vehicle was started" in res.stderr and not any(f.armed for f in fakes)


def test_passing_times_interpolate_between_fixes_and_pairs_meet_at_equal_mission_times():
    from swarmplan.fly.flown import Track, closest_approach, passing_times as flown_passing

    route = Route(np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]]), 10.0, 0.0)
    t = np.arange(0.0, 25.0, 3.0)  # a fix every 3 s at 10 m/s along the route, leaving at t = 1
    along = np.clip((t - 1.0) * 10.0, 0.0, 200.0)
    xy = np.column_stack([np.minimum(along, 100.0), np.maximum(along - 100.0, 0.0)])
    track = Track("a", t, xy, xy, np.zeros(len(t)))
    got = flown_passing(track, route, reach_m=2.0)
    # departs (10 m along) at 1.5 s between the fixes at 0 and 3 s; passes 98 m at 10.8 s and 198 m at 20.8 s
    assert got == pytest.approx([1.5, 10.8, 20.8])
    other = Track("b", t, xy, xy + [0.0, 30.0], np.zeros(len(t)))
    assert closest_approach(track, other)[0] == pytest.approx(30.0)


def test_a_start_that_fails_half_way_disarms_who_has_not_moved_and_records_who_has(tiny_plan, tmp_path,
                                                                                   monkeypatch):
    from typer.testing import CliRunner

    from swarmplan.cli import app

    real = Link.set_mode
    monkeypatch.setattr(Link, "set_mode", lambda self, name, retry_s=60.0: real(self, name, retry_s=0.5))
    plan = json.loads((tiny_plan / "plan.json").read_text())
    starts = {p["id"]: p["path_lonlat"][0] for p in plan["platforms"]}
    fakes = {vid: FakeVehicle(lat=ll[1], lon=ll[0], speedup=25.0, refuse_auto=vid == "S2") for vid, ll in starts.items()}
    for f in fakes.values():
        f.start()
    try:
        res = CliRunner().invoke(app, ["fly", str(tiny_plan / "plan.json"),
                                       *sum((["--connect", f"{k}={f.url}"] for k, f in fakes.items()), []),
                                       "-o", str(tmp_path / "flight"), "--timeout", "3", "--max-time", "5"])
    finally:
        for f in fakes.values():
            f.stop()
    assert res.exit_code == 1, res.output
    assert "start called off: S1 started, S2 disarmed" in res.stderr
    assert "vehicles already started go on with their missions" in res.stderr
    assert fakes["S1"].armed and not fakes["S2"].armed
    record = json.loads((tmp_path / "flight" / "flight.json").read_text())
    boots = {v["id"]: v["start_boot_s"] for v in record["vehicles"]}
    assert boots["S1"] is not None and boots["S2"] is None and "the start failed" in record["warnings"][0]
    # The record reads back: S1's flight is drawn and compared, S2 was never flown.
    rep = _cli("report", tiny_plan / "plan.json", "--flown", tmp_path / "flight", "-o", tmp_path / "rep")
    assert rep.returncode == 0, rep.stderr[-2000:]
    rows = list(csv.DictReader((tmp_path / "rep" / "flown.csv").open()))
    assert {r["id"] for r in rows} == {"S1", "S2"}
    assert all(r["flown_s"] == "" for r in rows if r["id"] == "S2")


def test_a_schedule_timed_by_ardupilots_model_is_not_sent_to_a_px4_copter(tmp_path):
    # The check times legs with ArduPilot's defaults; PX4's copter ramps and corners
    # otherwise (MPC_ACC_HOR 3 m/s^2), so its missions were sent a schedule nobody checked.
    from swarmplan.errors import ScenarioError
    from swarmplan.io import export_qgc_plans

    air = {"keep_in": SCENARIO["domains"]["sea"]["keep_in"], "keep_out": [], "kind": "air", "altitude_m": 60}
    drones = [{**p, "id": "A" + p["id"][1:], "domain": "air", "vehicle_type": "copter"}
              for p in SCENARIO["platforms"]]
    raw = {**SCENARIO, "timing": "dynamics", "domains": {"air": air}, "communication_range_m": {"air-air": 8000},
           "platforms": drones}
    plan = swarmplan.plan(raw, seed=1, max_evaluations=300, tolerance=(0, 0))
    assert plan.feasible
    with pytest.raises(ScenarioError, match=r"^A1: its schedule is timed by ArduPilot's copter model .*PX4's differs "
                                            r"\(accel_mps2 3, .*lateral_accel_mps2 3\)"):
        export_qgc_plans(raw, plan, tmp_path / "px4", firmware="px4")
    assert not (tmp_path / "px4").exists()
    assert export_qgc_plans(raw, plan, tmp_path / "ap", firmware="ardupilot")
    # the platforms timed with PX4's values: the same model on both firmwares
    from swarmplan.dynamics import dynamics_for

    px4 = {k: v for k, v in vars(dynamics_for("copter", "px4")).items() if k != "sources"}
    timed = {**raw, "platforms": [{**p, "dynamics": px4} for p in drones]}
    plan = swarmplan.plan(timed, seed=1, max_evaluations=300, tolerance=(0, 0))
    assert export_qgc_plans(timed, plan, tmp_path / "px4", firmware="px4")


def test_an_aircraft_that_cannot_climb_by_its_departure_is_said_to_leave_late(tmp_path):
    # Every mission starts at t = 0 with its takeoff: the slowest copter departs at 0 and
    # climbs 60 m at 2.5 m/s first (WPNAV_SPEED_UP), 24 s late; fly's release cannot help.
    from swarmplan.io import export_qgc_plans
    from swarmplan.io.qgc import takeoff_note

    assert takeoff_note("A1", "copter", "ardupilot", 60.0, 0.0, 10.0).startswith(
        "A1 departs 0 s after the start, and its takeoff to 60 m takes at least 24 s at ArduPilot's climb rate "
        "(WPNAV_SPEED_UP 2.5 m/s): it leaves about 24 s late, more than the envelope's 10 s")
    assert takeoff_note("A1", "copter", "ardupilot", 60.0, 20.0, 10.0) is None  # 4 s late: inside
    assert takeoff_note("A1", "plane", "px4", 500.0, 0.0, 10.0).startswith("A1 departs 0 s after the start, and "
                                                                           "its takeoff to 500 m takes at least 100 s")
    assert takeoff_note("S1", "boat", "ardupilot", 0.0, 0.0, 0.0) is None
    air = {"keep_in": SCENARIO["domains"]["sea"]["keep_in"], "keep_out": [], "kind": "air", "altitude_m": 60}
    drones = [{**p, "id": "A" + p["id"][1:], "domain": "air", "vehicle_type": "copter"} for p in SCENARIO["platforms"]]
    raw = {**SCENARIO, "domains": {"air": air}, "communication_range_m": {"air-air": 8000}, "platforms": drones}
    plan = swarmplan.plan(raw, seed=1, max_evaluations=300)
    first = min(plan.platforms, key=lambda p: p["departure_s"])
    assert first["departure_s"] == 0.0 and max(p["departure_s"] for p in plan.platforms) > 24.0
    # exported, a wait in seconds counts from reaching the start: every copter is late
    report: list = []
    export_qgc_plans(raw, plan, tmp_path / "out", report=report)
    said = [r for r in report if " to 60 m takes at least 24 s" in r]
    assert sorted(r[6:8] for r in said) == ["A1", "A2"]
    assert all("waits for its departure from when it reaches its start" in r for r in said)
    # flown by swarmplan fly, which ends each wait at its departure: only the first
    from swarmplan.fly.session import flight_missions
    from swarmplan.io.loader import raw_scenario
    from swarmplan.planner import checked_mission

    (tmp_path / "drones.json").write_text(json.dumps(raw))
    plan.write(tmp_path / "plan.json")
    mission = checked_mission(tmp_path / "drones.json", tmp_path / "plan.json")
    raw_sc, base = raw_scenario(tmp_path / "drones.json")
    _, missions, _ = flight_missions(mission, raw_sc, base)
    notes = {m.id: [n for n in m.notes if " takeoff to " in n] for m in missions}
    assert len(notes[first["id"]]) == 1 and notes[first["id"]][0].startswith(f"{first['id']} departs 0 s after")
    assert sum(map(len, notes.values())) == 1
