"""Hostile input, cause by cause: read limits, write failures, magnitude limits, strict
plan files, CRS sanity.  Each refusal is one line naming the file or field."""

from __future__ import annotations

import copy
import errno
import json
import os
import time
from pathlib import Path

import pytest
import yaml

import swarmplan
from builders import minimal
from swarmplan import Plan, ScenarioError, load_scenario
from swarmplan import files
from swarmplan.files import atomic_path, read_mapping, write_text_atomic


def _refused(call, *needles) -> str:
    with pytest.raises(ScenarioError) as info:
        call()
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 400, msg
    for n in needles:
        assert n in msg, (n, msg)
    return msg


# -- reading: what a file may hold -----------------------------------------------------


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_a_device_is_not_read_at_all():
    _refused(lambda: read_mapping("/dev/zero"), "/dev/zero: is not a regular file")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_input_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "scenario.json"
    os.mkfifo(fifo)  # opening it for reading would wait for a writer forever
    _refused(lambda: read_mapping(fifo), "is not a regular file")


def test_a_file_over_the_size_limit_is_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(files, "MAX_INPUT_BYTES", 1000)
    f = tmp_path / "big.json"
    f.write_text(json.dumps({"name": "x" * 2000}))
    _refused(lambda: read_mapping(f), "big.json: larger than", "1,000 bytes")
    f.write_text(json.dumps({"name": "x" * 900}))
    assert read_mapping(f)["name"] == "x" * 900


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
@pytest.mark.parametrize("depth", [100, 100_000])
def test_deep_nesting_is_refused(tmp_path, suffix, depth):
    f = tmp_path / f"deep{suffix}"
    f.write_text('{"a": ' + "[" * depth + "]" * depth + "}")  # JSON is YAML too
    _refused(lambda: read_mapping(f), f"deep{suffix}: nested more than {files.MAX_DEPTH} levels deep")


def test_usual_nesting_still_loads(tmp_path):
    f = tmp_path / "ok.json"
    f.write_text('{"a": ' + "[" * (files.MAX_DEPTH - 1) + "]" * (files.MAX_DEPTH - 1) + "}")
    assert isinstance(read_mapping(f)["a"], list)


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_a_number_with_thousands_of_digits_is_refused(tmp_path, suffix):
    f = tmp_path / f"digits{suffix}"
    f.write_text('{\n"name": "x",\n"time_step_s": ' + "9" * 5000 + "\n}")
    _refused(lambda: read_mapping(f), f"digits{suffix}", "too many digits", "line 3")


def _alias_bomb(levels: int = 9) -> str:
    text = 'a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n'
    for k in range(1, levels + 1):
        text += f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]\n"
    return text + f"time_step_s: *a{levels}\n"


def test_a_yaml_alias_bomb_is_refused_quickly(tmp_path):
    f = tmp_path / "bomb.yaml"
    f.write_text(_alias_bomb())
    t0 = time.monotonic()
    _refused(lambda: load_scenario(f), "bomb.yaml", "aliases")
    assert time.monotonic() - t0 < 5.0


def test_yaml_anchors_and_merge_keys_still_load(tmp_path):
    d = minimal()
    common = {k: v for k, v in d["platforms"][0].items() if k not in ("id", "domain", "start", "finish")}
    text = yaml.safe_dump({"x-common": common}).replace("x-common:", "x-common: &common", 1)
    body = {k: v for k, v in d.items() if k != "platforms"}
    text += yaml.safe_dump(body)
    text += "platforms:\n"
    for p in d["platforms"]:
        text += f"- <<: *common\n  id: {p['id']}\n  domain: {p['domain']}\n  start: {p['start']}\n" \
                f"  finish: {p['finish']}\n"
    f = tmp_path / "anchors.yaml"
    f.write_text(text)
    raw = read_mapping(f)
    assert raw["platforms"][1]["speed_mps"] == d["platforms"][0]["speed_mps"]


def test_messages_quote_huge_values_briefly(tmp_path):
    d = minimal()
    d["crs"] = "EPSG:" + "9" * 100_000
    _refused(lambda: load_scenario(d), "crs: unknown CRS")
    d = minimal()
    d["crs"] = "EPSG:4326"
    d["platforms"][0]["start"] = list(range(200_000))
    _refused(lambda: load_scenario(d), "platforms[0].start: must be [x, y]")


def test_an_alias_bomb_quoted_in_a_message_does_not_hang(tmp_path):
    # under the expansion limit for the reader, but a naive repr() would still print 10**6 items
    inner = ["x"] * 100
    value = [[inner] * 100] * 100
    d = minimal()
    d["crs"] = "EPSG:4326"
    d["platforms"][0]["start"] = value
    t0 = time.monotonic()
    _refused(lambda: load_scenario(d), "platforms[0].start")
    assert time.monotonic() - t0 < 2.0


# -- writing: OSError is one line, and nothing is left half-written ---------------------


def test_disk_full_while_writing_is_one_line_and_leaves_nothing(tmp_path, monkeypatch):
    target = tmp_path / "plan.json"
    target.write_text("old\n")

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, "write_text", full)
    _refused(lambda: write_text_atomic(target, "new"), "plan.json: cannot write", "No space left on device")
    monkeypatch.undo()
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"]


def test_a_folder_that_refuses_new_files_is_one_line(tmp_path, monkeypatch):
    def readonly(*a, **k):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(files.tempfile, "mkstemp", readonly)
    _refused(lambda: write_text_atomic(tmp_path / "x.json", "new"), "x.json: cannot write", "Read-only file system")
    assert not (tmp_path / "x.json").exists()


def test_a_failed_replace_removes_the_temporary(tmp_path, monkeypatch):
    def fails(src, dst):
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    monkeypatch.setattr(files.os, "replace", fails)
    _refused(lambda: write_text_atomic(tmp_path / "x.json", "new"), "x.json: cannot write")
    assert list(tmp_path.iterdir()) == []


def test_other_errors_inside_an_atomic_write_pass_through(tmp_path):
    with pytest.raises(ZeroDivisionError):
        with atomic_path(tmp_path / "x.json"):
            1 / 0
    assert list(tmp_path.iterdir()) == []


def test_an_atomic_write_keeps_the_mode_of_the_file_it_replaces_and_syncs_it(tmp_path, monkeypatch):
    # A plan kept private (0600) became readable by all (0666 less the umask) when replaced.
    target = tmp_path / "plan.json"
    target.write_text("old")
    os.chmod(target, 0o600)
    synced = []
    real = os.fsync
    monkeypatch.setattr(files.os, "fsync", lambda fd: (synced.append(fd), real(fd)))
    write_text_atomic(target, "new")
    assert target.read_text() == "new" and (os.stat(target).st_mode & 0o777) == 0o600 and synced
    fresh = tmp_path / "fresh.json"
    write_text_atomic(fresh, "x")
    assert (os.stat(fresh).st_mode & 0o777) == 0o666 & ~files._umask()


# -- magnitudes: values outside the documented ranges are refused, the field named -----


def _with(change) -> dict:
    d = minimal()
    change(d)
    return d


def _p0(**kw):
    return lambda d: d["platforms"][0].update(**kw)


MAGNITUDES = [
    ("waypoints-1e7", _p0(waypoints=10**7), "platforms[0].waypoints: must be <= 500"),
    ("waypoints-1e32", _p0(waypoints=10**32), "platforms[0].waypoints: must be <= 500"),
    ("speed-denormal", _p0(speed_mps=1e-320), "platforms[0].speed_mps: must be >= 0.001"),
    ("speed-huge", _p0(speed_mps=1e5), "platforms[0].speed_mps: must be <= 10,000"),
    ("speed-huge-int", _p0(speed_mps=10**400), "platforms[0].speed_mps: must be a number (got a number too large)"),
    ("turn-radius-huge", _p0(min_turn_radius_m=1e308), "platforms[0].min_turn_radius_m: must be <= 10,000,000"),
    ("safety-radius-huge", _p0(safety_radius_m=1e13), "platforms[0].safety_radius_m: must be <= 10,000,000"),
    ("start-far", _p0(start=[-1e13, 100]), "platforms[0].start[0]: must be >= -10,000,000"),
    ("keep-in-far", lambda d: d["domains"]["sea"]["keep_in"].update(points=[[0, 0], [1e13, 0], [1e13, 1e13], [0, 1e13]]),
     "domains.sea.keep_in.points[1][0]: must be <= 10,000,000"),
    ("circle-radius-huge", lambda d: d["domains"]["air"]["keep_in"].update(radius=1e308),
     "domains.air.keep_in.radius: must be <= 10,000,000"),
    ("circle-centre-far", lambda d: d["domains"]["sea"]["keep_out"][0].update(center=[500, 1e308]),
     "domains.sea.keep_out[0].center[1]: must be <= 10,000,000"),
    ("range-huge", lambda d: d["communication_range_m"].update({"sea-sea": 1e308}),
     "communication_range_m.sea-sea: must be <= 10,000,000"),
    ("override-huge", lambda d: d.update(communication_overrides=[{"between": ["S1", "A1"], "range_m": 1e300}]),
     "communication_overrides[0].range_m: must be <= 10,000,000"),
    ("altitude-huge", lambda d: d["domains"]["air"].update(altitude_m=1e300), "domains.air.altitude_m: must be <= 100,000"),
    ("time-step-tiny", lambda d: d.update(time_step_s=1e-300), "time_step_s: must be >= 0.001"),
    ("time-step-huge", lambda d: d.update(time_step_s=1e300), "time_step_s: must be <= 100,000"),
    ("population-huge", lambda d: d.update(solver={"population": 10**9}), "solver.population: must be <= 100,000"),
    ("generations-huge", lambda d: d.update(solver={"generations": 10**12}), "solver.generations: must be <= 1,000,000"),
    ("penalty-huge", lambda d: d.update(solver={"penalty_M": 1e300}), "solver.penalty_M: must be <= 1e+12"),
    ("F0-huge", lambda d: d.update(solver={"F0": 1e300}), "solver.F0: must be <= 2"),
    ("algorithm-long", lambda d: d.update(solver={"algorithm": "x" * 100_000}),
     "solver.algorithm: must have at most 40 characters"),
    ("id-long", _p0(id="U" * 100_000), "platforms[0].id: must have at most 200 characters"),
    ("id-escape", _p0(id="\x1b[2J\x1b[31mU1"), r"platforms[0].id: must not contain control characters (found '\x1b')"),
    ("id-newline", _p0(id="U1\nerror: fake"), r"platforms[0].id: must not contain control characters (found '\n')"),
    ("id-bidi", _p0(id="U1\u202e"), r"platforms[0].id: must not contain control characters (found '\u202e')"),
    ("name-escape", lambda d: d.update(name="lake\x07"), r"name: must not contain control characters (found '\x07')"),
    ("domain-named-polygon", lambda d: d["domains"].update(polygon={**d["domains"]["air"], "altitude_m": -5}),
     "domains.polygon.altitude_m: must be >= 0"),  # a name, not the tag pydantic puts after keep_in
    ("domain-name-escape", lambda d: d.update(domains={**d["domains"], "\x1bsea": d["domains"]["sea"]}),
     r"domains.'\x1bsea': must not contain control characters (found '\x1b')"),
]


@pytest.mark.parametrize("change, message", [m[1:] for m in MAGNITUDES], ids=[m[0] for m in MAGNITUDES])
def test_magnitudes_outside_the_documented_ranges_are_refused(change, message):
    t0 = time.monotonic()
    assert _refused(lambda: load_scenario(_with(change))) == message
    assert time.monotonic() - t0 < 2.0


def test_the_range_limits_themselves_are_accepted():
    d = minimal()
    d["platforms"][0].update(speed_mps=1e-3 * 1000, min_turn_radius_m=1e7, safety_radius_m=1e7, waypoints=500)
    d["platforms"][1].update(speed_mps=1e4)
    d["communication_range_m"]["sea-sea"] = 1e7
    d["time_step_s"] = 1e5
    d["domains"]["air"]["keep_in"].update(center=[0, 0], radius=1e7)
    sc = load_scenario(d)
    assert sc.platforms[0].waypoints == 500 and sc.domains["air"].keep_in.radius == 1e7
    d = minimal()
    d["domains"]["air"]["keep_in"] = {"type": "polygon", "points": [[-1e7, -1e7], [1e7, -1e7], [1e7, 1e7], [-1e7, 1e7]]}
    d["platforms"][1].update(start=[-1e7, -1e7], finish=[1e7, 1e7])
    assert load_scenario(d).platforms[1].finish == (1e7, 1e7)


# -- plan files are input too ------------------------------------------------------------


@pytest.fixture(scope="module")
def good_plan() -> dict:
    return swarmplan.plan(load_scenario(minimal()), max_evaluations=60).to_dict()


def _plan_with(plan: dict, change) -> dict:
    d = copy.deepcopy(plan)
    change(d)
    return d


def _pl(k, **kw):
    return lambda d: d["platforms"][k].update(**kw)


def _dup(d):
    d["platforms"].append(copy.deepcopy(d["platforms"][0]))


PLAN_REFUSALS = [
    ("time-check", lambda d: d.update(time_check="sometimes"),
     "plan.time_check: must be 'continuous' or 'discrete' (got 'sometimes')"),
    ("constraint-mode", lambda d: d.update(constraint_mode=3),
     "plan.constraint_mode: must be 'polyline' or 'flyable' (got a number)"),
    ("penalty", lambda d: d.update(penalty=None), "plan.penalty: must be 'feasibility' or 'paper' (got null)"),
    ("feasible-string", lambda d: d.update(feasible="yes"), "plan.feasible: must be true or false (got 'yes')"),
    ("feasible-number", lambda d: d.update(feasible=1), "plan.feasible: must be true or false (got a number)"),
    ("att-string", lambda d: d.update(att_s="fast"), "plan.att_s: must be a number (got 'fast')"),
    ("att-huge-int", lambda d: d.update(att_s=10**400), "plan.att_s: must be a number (got a number too large)"),
    ("duplicate-id", _dup, "plan.platforms[2].id: duplicate platform id 'S1' (also plan.platforms[0])"),
    ("no-platforms", lambda d: d.update(platforms=[]), "plan.platforms: must not be empty"),
    ("platforms-mapping", lambda d: d.update(platforms={"S1": {}}), "plan.platforms: must be a list (got a mapping)"),
    ("platform-number", lambda d: d["platforms"].__setitem__(0, 7), "plan.platforms[0]: must be a mapping (got a number)"),
    ("no-id", lambda d: d["platforms"][0].pop("id"), "plan.platforms[0].id: is required"),
    ("id-escape", _pl(0, id="S1\x1b[2J"), r"plan.platforms[0].id: must not contain control characters (found '\x1b')"),
    ("no-path", lambda d: d["platforms"][1].pop("path"), "plan.platforms[1].path: is required"),
    ("path-one-point", _pl(0, path=[[100, 100]]), "plan.platforms[0].path: needs at least 2 items"),
    ("path-nan", lambda d: d["platforms"][0]["path"][1].__setitem__(0, float("nan")),
     "plan.platforms[0].path[1][0]: must be a finite number (not NaN or Infinity)"),
    ("path-far", lambda d: d["platforms"][0]["path"][1].__setitem__(1, 1e13),
     "plan.platforms[0].path[1][1]: must be <= 10,000,000"),
    ("path-three-values", lambda d: d["platforms"][0]["path"].__setitem__(1, [1, 2, 3]),
     "plan.platforms[0].path[1]: must have 2 items, has 3"),
    ("lonlat-infinite", _pl(0, path_lonlat=[[174.1, -35.2], [float("inf"), -35.2]]),
     "plan.platforms[0].path_lonlat[1][0]: must be a finite number (not NaN or Infinity)"),
    ("lon-out-of-range", _pl(0, path_lonlat=[[174.1, -35.2], [200.0, -35.2]]),
     "plan.platforms[0].path_lonlat[1][0]: must be <= 180"),
    ("lat-out-of-range", _pl(1, path_lonlat=[[174.1, -95.0], [174.2, -35.2]]),
     "plan.platforms[1].path_lonlat[0][1]: must be >= -90"),
    ("departure-string", _pl(0, departure_s="soon"), "plan.platforms[0].departure_s: must be a number (got 'soon')"),
    ("constraint-string", lambda d: d["platforms"][0]["constraints"].update(geofence="yes"),
     "plan.platforms[0].constraints.geofence: must be true or false (got 'yes')"),
    ("constraint-unknown", lambda d: d["platforms"][0]["constraints"].update(speeding=True),
     "plan.platforms[0].constraints.speeding: must be 'geofence', 'turning', 'collision' or 'communication' "
     "(got 'speeding')"),
    ("flown-nan", lambda d: d["platforms"][0]["flown_path"][0].__setitem__(0, float("nan")),
     "plan.platforms[0].flown_path[0][0]: must be a finite number (not NaN or Infinity)"),
    ("pair-between", lambda d: d["pairs"][0].update(between=["S1"]), "plan.pairs[0].between: needs at least 2 items"),
    ("failure-message", lambda d: d.update(failures=[{"constraint": "collision", "message": 5}]),
     "plan.failures[0].message: must be a string (got a number)"),
    ("history-nfev", lambda d: d["history"].update(nfev=["x"]), "plan.history.nfev[0]: must be a number (got 'x')"),
    ("history-first", lambda d: d["history"].update(first_feasible_generation=-1),
     "plan.history.first_feasible_generation: must be >= 0"),
    ("solver-evaluations", lambda d: d["solver"].update(evaluations="many"),
     "plan.solver.evaluations: must be a whole number (got 'many')"),
    ("geo-crs", lambda d: d.update(geo={"crs": "EPSG:4326", "local_crs": 5}),
     "plan.geo.local_crs: must be a string (got a number)"),
    ("pairs-listed", lambda d: d.update(pairs_listed="some"),
     "plan.pairs_listed: must be 'all' or 'near limits' (got 'some')"),
]


@pytest.mark.parametrize("change, message", [r[1:] for r in PLAN_REFUSALS], ids=[r[0] for r in PLAN_REFUSALS])
def test_plan_files_are_validated_like_scenarios(good_plan, change, message):
    assert _refused(lambda: Plan.from_dict(_plan_with(good_plan, change))) == message


def test_every_plan_we_write_reads_back_the_same(good_plan, tmp_path):
    plan = Plan.from_dict(good_plan)
    assert plan.to_dict() == good_plan
    path = Plan.from_dict(good_plan).write(tmp_path / "p.json")
    assert Plan.read(path).to_dict() == good_plan
    # the basic fields of the contract alone are a plan too; later fields may be added
    basic = {k: good_plan[k] for k in ("scenario", "feasible", "att_s", "fitness", "platforms")}
    basic["platforms"] = [{k: p[k] for k in ("id", "domain", "path", "departure_s")} for p in basic["platforms"]]
    assert Plan.from_dict({**basic, "made_by": {"tool": "x"}}).platforms[0]["id"] == "S1"


def test_a_duplicate_unsafe_entry_no_longer_passes_check(good_plan):
    d = _plan_with(good_plan, _dup)
    d["platforms"][2]["path"][1] = [500.0, 500.0]  # through the keep-out, listed after the good one
    _refused(lambda: swarmplan.check(minimal(), d), "duplicate platform id 'S1'")


def _crowd(n: int) -> dict:
    """``minimal()`` with ``n`` sea platforms on a grid (start and finish in the open)."""
    d = minimal()
    spots = [(50.0 + 20 * (k % 21), 50.0 + 20 * (k // 21)) for k in range(n)]
    d["platforms"] = [{**d["platforms"][0], "id": f"S{k}", "start": list(xy), "finish": [xy[0] + 500, xy[1]]}
                      for k, xy in enumerate(spots)]
    return d


def test_many_link_overrides_validate_in_linear_time():
    d = _crowd(200)
    ids = [p["id"] for p in d["platforms"]]
    d["communication_overrides"] = [{"between": [a, b], "range_m": None}
                                    for i, a in enumerate(ids) for b in ids[i + 1:]]  # 19,900 pairs
    t0 = time.monotonic()
    assert len(load_scenario(d).communication_overrides) == 19_900
    assert time.monotonic() - t0 < 5.0
    d["communication_overrides"].append({"between": [ids[7], ids[3]], "range_m": 10.0})
    assert _refused(lambda: load_scenario(d)) == (
        "communication_overrides[19900].between: pair S7-S3 already has an override (communication_overrides[597]); "
        "give one range per pair")


def test_a_swarm_beyond_the_platform_limit_is_refused_quickly():
    d = minimal()
    d["platforms"] = d["platforms"][:1] * 100_000
    t0 = time.monotonic()
    assert _refused(lambda: load_scenario(d)) == "platforms: must have at most 5,000 items, has 100,000"
    assert time.monotonic() - t0 < 5.0
