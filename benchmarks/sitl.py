"""Every Bay of Islands vehicle flown by ArduPilot SITL: planned against flown (issue 20).

``SWARMPLAN_SITL_BIN=.../ardupilot/build/sitl/bin python benchmarks/sitl.py [--plan PLAN]
[--speedup 10] [--out benchmarks/results/sitl.md] [--work DIR]``

1. Plans ``examples/bay_of_islands/scenario.json`` (seed 1, default options) unless
   ``--plan`` gives a plan of it.
2. Builds each vehicle's mission, fence, rally points and parameters as ``swarmplan
   fly`` does (ArduPilot, waits in seconds, ``--finish loiter``), starts one SITL
   instance per vehicle at its start (boats: Rover's motorboat with its wind, tide
   and waves; aircraft: Plane), uploads and reads everything back, starts all
   together and watches them (``swarmplan.fly.session.Flight``) until all arrived.
3. Writes, per vehicle and route point, the planned passing time, the timing model's
   (:mod:`swarmplan.dynamics`, firmware defaults) and the flown one; the arrival
   spread; the closest approach of each same-domain pair's flown tracks (against the
   planned closest approach and the pair's separation); each flown track's least
   clearance from its exported fences (against the route's); the load average and how
   fast each vehicle's simulated clock ran.

Times are each vehicle's own clock since its start (its simulated time): a vehicle
whose simulator ran slower than ``--speedup`` on a busy machine is still timed right,
and pairs are compared at equal mission times.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import swarmplan  # noqa: E402
from swarmplan.fly import sitl  # noqa: E402
from swarmplan.fly.flown import compare, read_flight  # noqa: E402
from swarmplan.fly.session import Flight, flight_missions  # noqa: E402

#: The air SITL simulates: its airspeed sensor converts true to equivalent airspeed at
#: 25 degrees C (AP_HAL_SITL/sitl_airspeed.cpp), so the missions are converted alike.
SITL_AIR_TEMP_C = 25.0
from swarmplan.io.loader import raw_scenario  # noqa: E402
from swarmplan.planner import checked_mission  # noqa: E402

#: Planned with the vehicle-dynamics timing model (``"timing": "dynamics"``); ``--scenario``
#: ``examples/bay_of_islands/scenario.json`` flies the constant-speed schedule instead.
SCENARIO = ROOT / "examples/bay_of_islands/scenario_dynamics.json"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=SCENARIO,
                    help="a Bay of Islands scenario (default: scenario_dynamics.json, timed by the dynamics model)")
    ap.add_argument("--plan", type=Path, help="a plan of the scenario (default: plan it, seed 1)")
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/sitl.md")
    ap.add_argument("--work", type=Path, help="folder for SITL instances and the flight logs (default: temporary)")
    ap.add_argument("--max-time", type=float, default=400.0, help="mission seconds to wait past the planned arrival")
    ap.add_argument("--air-temp", type=float, default=SITL_AIR_TEMP_C,
                    help="air temperature the aircraft's airspeeds are converted with (default: SITL's simulated 25 C)")
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="swarmplan-sitl-"))
    work.mkdir(parents=True, exist_ok=True)
    plan_path = args.plan
    if plan_path is None:
        plan_path = work / "plan.json"
        print(f"planning {args.scenario.name} (seed 1)...", flush=True)
        swarmplan.plan(swarmplan.load_scenario(args.scenario), seed=1).write(plan_path)
    mission = checked_mission(args.scenario, plan_path)
    raw, base = raw_scenario(args.scenario)
    crafts, missions, geo = flight_missions(mission, raw, base, "ardupilot", "loiter", args.air_temp)
    skipped = {c.id: sitl.missing([c.vehicle_type]) for c in crafts}  # vehicles without a SITL binary here
    skipped = {k: v for k, v in skipped.items() if v}
    crafts = [c for c in crafts if c.id not in skipped]
    if not crafts:
        print(f"cannot fly: {'; '.join(sorted(set(skipped.values())))}", file=sys.stderr)
        return 2
    load0 = os.getloadavg()
    wall0 = time.monotonic()
    instances = sitl.start_for(crafts, work / "sitl", speedup=args.speedup)
    said = []

    def say(msg):
        said.append(msg)
        print(msg, flush=True)

    try:
        flight = Flight(crafts, {i.vid: i.url for i in instances}, work / "flight", geo, str(plan_path),
                        timeout_s=15.0, say=say)
        flight.connect()
        flight.upload(position_timeout_s=300.0)
        flight.start()
        wall_start = time.monotonic()
        flight.watch(args.max_time, on_step=None)
        wall_flight = time.monotonic() - wall_start
        clocks = {w.craft.id: w.mission_time_s for w in flight.watches}
        statuses = {w.craft.id: w.status for w in flight.watches}
        flight.close()
    finally:
        for i in instances:
            i.stop()
    load1 = os.getloadavg()
    _, tracks = read_flight(work / "flight", geo)
    fences = {m.id: (m.fences.keep_in, m.fences.keep_out) for m in missions}
    result = compare(crafts, tracks, fences)
    speeds = {}
    for c in crafts:  # median ground speed between the departure and the arrival, m/s
        tr = tracks[c.id]
        v = np.hypot(*np.diff(tr.xy, axis=0).T) / np.maximum(np.diff(tr.t), 1e-3)
        dep, arr = result.waypoints[[r["id"] for r in result.waypoints].index(c.id)]["flown_s"], max(tr.t)
        sel = v[(tr.t[1:] > dep + 30) & (tr.t[1:] < min(arr, result.arrivals[c.id][1] if not math.isnan(
            result.arrivals[c.id][1]) else arr) - 30)]
        speeds[c.id] = float(np.median(sel)) if len(sel) else math.nan
    text = report(mission, crafts, missions, result, statuses, clocks, wall_flight, load0, load1, args, said,
                  time.monotonic() - wall0, skipped, speeds)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(text)
    tmp.replace(args.out)
    print(text)
    print(f"wrote {args.out}; logs in {work / 'flight'}")
    return 0


def _f(x, nd=1):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{nd}f}"


def report(mission, crafts, missions, result, statuses, clocks, wall_flight, load0, load1, args, said,
           wall_total, skipped, speeds) -> str:
    ids = mission.ids
    lines = ["# Bay of Islands on ArduPilot SITL: planned against flown", "",
             f"`python benchmarks/sitl.py --speedup {args.speedup:g}` (issue 20). Every vehicle of "
             "`examples/bay_of_islands` (plan: seed 1, default options) on its own SITL instance: the four boats "
             "on Rover 4.5.7 (FRAME_CLASS 2, motorboat.parm; the motorboat model with its 3 m/s wind, 0.5 m/s tide "
             "and waves, or, for a boat planned above 9 m/s, the rover model: the motorboat's hull cannot pass "
             "10 m/s), the three aircraft on Plane (same source tree, `models/plane.parm`) where its binary was built. Missions, fences, "
             "rally points and parameters as `swarmplan fly` sends them (ArduPilot, waits in seconds, finish "
             "loiter; DO_CHANGE_SPEED after the first NAV item; FENCE_TYPE 4), uploaded and read back, all "
             "vehicles started together, watched by `swarmplan.fly.session.Flight`.", "",
             f"Load average {load0[0]:.1f} / {load0[1]:.1f} / {load0[2]:.1f} (1/5/15 min) at the start and "
             f"{load1[0]:.1f} / {load1[1]:.1f} / {load1[2]:.1f} at the end, on a shared 2-core machine; the "
             f"flight took {wall_flight:.0f} s of wall time ({wall_total:.0f} s with boots and uploads). Each "
             "vehicle's simulated clock ran at: "
             + ", ".join(f"{k} {clocks[k] / wall_flight:.1f}x" for k in ids if k in clocks)
             + f" (asked {args.speedup:g}x). Times below are each vehicle's own clock since its start.", "",
             (f"**The plan's schedule is the vehicle-dynamics model's** (`{args.scenario.name}`, `timing: "
              "dynamics`: the firmware's default acceleration, jerk and cornering limits, `swarmplan.dynamics`)."
              if mission.scenario.timing == "dynamics" else
              f"**The plan's schedule is constant-speed** (`{args.scenario.name}`, `timing: constant`).")
             + " The model column is what that model predicts for each route point on its own (the plan's "
             f"schedule spreads the ramps' loss over each leg); the window is the plan's execution envelope "
             f"({mission.tolerance[0]:g} s, +-{mission.tolerance[1]:g} %) at the point, as `waypoints.csv` gives it.",
             ""]
    if skipped:
        lines += ["**Not flown**: " + ", ".join(f"{k} ({v})" for k, v in skipped.items()) + ".", ""]
    lines += ["## Uploads", ""] + [f"- {s}" for s in said if "uploaded" in s] + [""]
    lines += ["## Arrivals", "", "Speed: the planned speed and the flown median ground speed between departure "
              "and arrival (30 s off each end).", "",
              "| id | type | status | planned m/s | flown m/s | planned s | model s | flown s | flown - planned s | "
              "flown - model s |", "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    final = {r["id"]: r for r in result.waypoints if r["k"] == max(q["k"] for q in result.waypoints
                                                                   if q["id"] == r["id"])}
    for c in crafts:
        r = final[c.id]
        lines.append(f"| {c.id} | {c.vehicle_type} | {statuses.get(c.id, '-')} | {c.route.speed_mps:g} | "
                     f"{_f(speeds.get(c.id), 2)} | {_f(r['planned_s'])} | "
                     f"{_f(r['model_s'])} | {_f(r['flown_s'])} | {_f(r['late_s'], 1)} | {_f(r['vs_model_s'], 1)} |")
    planned_spread, flown_spread = result.arrival_spread_s()
    lines += ["", f"Arrival spread: planned {_f(planned_spread, 2)} s, flown {_f(flown_spread, 1)} s.", ""]
    by_kind = {}
    for c in crafts:
        r = final[c.id]
        by_kind.setdefault(c.vehicle_type, []).append(r)
    for kind, rows in by_kind.items():
        late = [r["late_s"] for r in rows]
        vs = [r["vs_model_s"] for r in rows]
        lines.append(f"- {kind}: flown - planned {_f(np.nanmin(late))} to {_f(np.nanmax(late))} s, flown - model "
                     f"{_f(np.nanmin(vs))} to {_f(np.nanmax(vs))} s at the finish")
    aircraft = {c.id for c in crafts if c.vehicle_type not in ("boat", "rover")}
    lines += ["", "## Per route point", "", "Point 0 is the departure (the track's progress along the route reaches "
              "10 m); a point is passed when the progress comes within 2 m of it.", "",
              "| id | point | planned s | model s | flown s | flown - planned | flown - model | window s | inside |",
              "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |"]
    for r in result.waypoints:
        lines.append(f"| {r['id']} | {r['k']} | {_f(r['planned_s'])} | {_f(r['model_s'])} | {_f(r['flown_s'])} | "
                     f"{_f(r['late_s'])} | {_f(r['vs_model_s'])} | {_f(r['earliest_s'])}-{_f(r['latest_s'])} | "
                     f"{'yes' if r['inside'] else '**no**'} |")
    # point 0 of an aircraft is its takeoff, hours before its departure: judged from point 1 on
    judged = [r for r in result.waypoints if r["k"] > 0 or r["id"] not in aircraft]
    outside = [f"{r['id']} point {r['k']}" for r in judged if not r["inside"]]
    lines += ["", f"Inside the envelope window: {len(judged) - len(outside)} of {len(judged)} route points"
              + (f"; outside: {', '.join(outside)}." if outside else ".")
              + " An aircraft's point 0 is left out: it is reached at its takeoff and left at its departure."]
    lim = mission.limits
    planned_min = {}
    for k, (i, j) in enumerate(zip(lim.pair_i, lim.pair_j)):
        planned_min[(ids[i], ids[j])] = (float(mission.min_distance_m[k]), float(lim.separation[k]))
    lines += ["", "## Closest approach of the flown tracks (same domain, horizontal)", "",
              "| pair | flown min m | at s | planned min m | separation m |", "| --- | ---: | ---: | ---: | ---: |"]
    for p in result.pairs:
        pm, sep = planned_min.get((p["a"], p["b"]), (math.nan, math.nan))
        lines.append(f"| {p['a']}-{p['b']} | {_f(p['flown_min_m'])} | {_f(p['at_s'])} | {_f(pm)} | {_f(sep)} |")
    lines += ["", "## Fence clearance", "", "| id | flown least m | fence | route least m (planned) |",
              "| --- | ---: | --- | ---: |"]
    route_clear = {m.id: m.fences.clearance_m for m in missions}
    for c in crafts:
        clear, name = result.fences.get(c.id, (math.nan, ""))
        lines.append(f"| {c.id} | {_f(clear, 2)} | {name} | {_f(route_clear[c.id], 2)} |")
    warnings = [s for s in said if s.startswith("warning")]
    lines += ["", "## Monitor warnings", ""] + ([f"- {w}" for w in warnings] or ["none"]) + [""]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
