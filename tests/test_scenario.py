"""Scenario loading: every refusal names the field, in one line; the CLI exits 2 and writes nothing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

import swarmplan
from builders import minimal
from swarmplan import ScenarioError, load_scenario
from swarmplan.cli import app

FINITE = "must be a finite number (not NaN or Infinity)"


def _set(path, value):
    def apply(d):
        *parents, last = path
        for key in parents:
            d = d[key]
        d[last] = value
    return apply


def _del(path):
    def apply(d):
        *parents, last = path
        for key in parents:
            d = d[key]
        del d[last]
    return apply


P0, P1 = ("platforms", 0), ("platforms", 1)
SEA = ("domains", "sea")

#: (test id, change to the valid minimal scenario, the exact one-line message)
REFUSALS = [
    ("missing-field", _del((*P1, "speed_mps")), "platforms[1].speed_mps: is required"),
    ("missing-top-field", _del(("time_step_s",)), "time_step_s: is required"),
    ("missing-keep-in", _del((*SEA, "keep_in")), "domains.sea.keep_in: is required"),
    ("wrong-type-string", _set((*P1, "speed_mps"), "fast"), "platforms[1].speed_mps: must be a number (got 'fast')"),
    ("wrong-type-list", _set((*P0, "min_turn_radius_m"), [50]),
     "platforms[0].min_turn_radius_m: must be a number (got a list)"),
    ("wrong-type-bool", _set((*P0, "waypoints"), True), "platforms[0].waypoints: must be a number, not true"),
    ("wrong-type-fraction", _set((*P0, "waypoints"), 1.5), "platforms[0].waypoints: must be a whole number"),
    ("wrong-type-id", _set((*P0, "id"), 7), "platforms[0].id: must be a string (got a number)"),
    ("wrong-type-platforms", _set(("platforms",), {"S1": {}}), "platforms: must be a list (got a mapping)"),
    ("wrong-type-point", _set((*P0, "start"), [1, 2, 3]), "platforms[0].start: must have 2 items, has 3"),
    ("extra-field", _set((*P0, "colour"), "red"), "platforms[0].colour: is not a known field"),
    ("extra-fence-field", _set((*SEA, "keep_out", 0, "height"), 3), "domains.sea.keep_out[0].height: is not a known field"),
    ("speed-zero", _set((*P1, "speed_mps"), 0), "platforms[1].speed_mps: must be > 0"),
    ("speed-negative", _set((*P1, "speed_mps"), -3.5), "platforms[1].speed_mps: must be > 0"),
    ("turn-radius-zero", _set((*P0, "min_turn_radius_m"), 0), "platforms[0].min_turn_radius_m: must be > 0"),
    ("safety-radius-negative", _set((*P0, "safety_radius_m"), -1), "platforms[0].safety_radius_m: must be > 0"),
    ("range-zero", _set(("communication_range_m", "sea-sea"), 0), "communication_range_m.sea-sea: must be > 0"),
    ("range-negative", _set(("communication_range_m", "air-sea"), -10), "communication_range_m.air-sea: must be > 0"),
    ("override-range-zero", _set(("communication_overrides",), [{"between": ["S1", "A1"], "range_m": 0}]),
     "communication_overrides[0].range_m: must be > 0"),
    ("time-step-zero", _set(("time_step_s",), 0), "time_step_s: must be > 0"),
    ("time-step-negative", _set(("time_step_s",), -5), "time_step_s: must be > 0"),
    ("waypoints-negative", _set((*P1, "waypoints"), -1), "platforms[1].waypoints: must be >= 0"),
    ("polygon-two-points", _set((*SEA, "keep_out", 1, "points"), [[700, 700], [800, 700]]),
     "domains.sea.keep_out[1].points: needs at least 3 items"),
    ("polygon-self-intersecting", _set((*SEA, "keep_out", 1, "points"), [[700, 700], [800, 800], [800, 700], [700, 800]]),
     "domains.sea.keep_out[1].points: polygon is self-intersecting"),
    ("keep-in-self-intersecting", _set((*SEA, "keep_in", "points"), [[0, 0], [1000, 1000], [1000, 0], [0, 1000]]),
     "domains.sea.keep_in.points: polygon is self-intersecting"),
    ("circle-radius-zero", _set((*SEA, "keep_out", 0, "radius"), 0), "domains.sea.keep_out[0].radius: must be > 0"),
    ("circle-radius-negative", _set((*SEA, "keep_out", 0, "radius"), -100), "domains.sea.keep_out[0].radius: must be > 0"),
    ("circle-keep-in-radius-zero", _set(("domains", "air", "keep_in", "radius"), 0), "domains.air.keep_in.radius: must be > 0"),
    ("nan-start", _set((*P0, "start"), [float("nan"), 100]), f"platforms[0].start[0]: {FINITE}"),
    ("infinite-vertex", _set((*SEA, "keep_out", 1, "points"), [[700, 700], [float("inf"), 700], [800, 800]]),
     f"domains.sea.keep_out[1].points[1][0]: {FINITE}"),
    ("infinite-centre", _set((*SEA, "keep_out", 0, "center"), [500, float("-inf")]), f"domains.sea.keep_out[0].center[1]: {FINITE}"),
    ("nan-speed", _set((*P0, "speed_mps"), float("nan")), f"platforms[0].speed_mps: {FINITE}"),
    ("infinite-range", _set(("communication_range_m", "air-air"), float("inf")), f"communication_range_m.air-air: {FINITE}"),
    ("duplicate-id", _set((*P1, "id"), "S1"), "platforms[1].id: duplicate platform id 'S1' (also platforms[0])"),
    ("undefined-domain", _set((*P1, "domain"), "land"), "platforms[1].domain: domain 'land' is not defined in 'domains'"),
    ("start-outside-keep-in", _set((*P0, "start"), [1100, 100]), "platforms[0].start: (1100.0, 100.0) is outside the sea keep-in"),
    ("start-outside-circle-keep-in", _set((*P1, "start"), [5000, 100]),
     "platforms[1].start: (5000.0, 100.0) is outside the air keep-in"),
    ("finish-inside-circle-keep-out", _set((*P0, "finish"), [500, 520]),
     "platforms[0].finish: (500.0, 520.0) is inside sea keep_out[0]"),
    ("finish-inside-polygon-keep-out", _set((*P0, "finish"), [790, 720]),
     "platforms[0].finish: (790.0, 720.0) is inside sea keep_out[1]"),
    ("empty-platforms", _set(("platforms",), []), "platforms: must not be empty"),
    ("unknown-fence-type", _set((*SEA, "keep_out", 0, "type"), "ellipse"),
     "domains.sea.keep_out[0]: unknown fence type 'ellipse' (expected 'polygon' or 'circle')"),
    ("missing-range", _del(("communication_range_m", "air-sea")),
     "communication_range_m: no range for 'sea-air' (needed by S1-A1; use null for no link)"),
    ("override-unknown-platform", _set(("communication_overrides",), [{"between": ["S1", "X9"], "range_m": 5}]),
     "communication_overrides[0].between: unknown platform id 'X9'"),
]


def _broken(change) -> dict:
    d = minimal()
    change(d)
    return d


def test_the_base_scenario_is_valid():
    sc = load_scenario(minimal())
    assert [p.id for p in sc.platforms] == ["S1", "A1"]


@pytest.mark.parametrize("change, message", [r[1:] for r in REFUSALS], ids=[r[0] for r in REFUSALS])
def test_refusal_names_the_field(change, message):
    with pytest.raises(ScenarioError) as info:
        load_scenario(_broken(change))
    assert str(info.value) == message
    assert "\n" not in str(info.value)


runner = CliRunner()


def _plan_cli(tmp_path: Path, scenario: Path):
    out = tmp_path / "out.json"
    result = runner.invoke(app, ["plan", str(scenario), "-o", str(out), "--quiet"])
    return result, out


def _assert_refused(result, out: Path, message: str):
    assert result.exit_code == 2, result.output
    assert result.stderr == f"error: {message}\n"
    assert "Traceback" not in result.output
    assert not out.exists()


@pytest.mark.parametrize("change, message", [r[1:] for r in REFUSALS], ids=[r[0] for r in REFUSALS])
def test_cli_refuses_with_exit_2_and_one_line(tmp_path, change, message):
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(_broken(change)))  # NaN / Infinity become JSON literals
    _assert_refused(*_plan_cli(tmp_path, f), message)


def test_json_nan_and_infinity_literals(tmp_path):
    text = json.dumps(minimal()).replace('"start": [100, 100]', '"start": [NaN, 100]')
    assert "NaN" in text
    f = tmp_path / "nan.json"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=r"^platforms\[0\]\.start\[0\]: must be a finite number"):
        load_scenario(f)
    f.write_text(json.dumps(minimal()).replace('"radius": 100', '"radius": Infinity'))
    with pytest.raises(ScenarioError, match=r"^domains\.sea\.keep_out\[0\]\.radius: must be a finite number"):
        load_scenario(f)


@pytest.mark.parametrize("literal, field", [(".nan", "platforms[0].start[1]"), (".inf", "platforms[0].start[1]"),
                                            ("-.inf", "platforms[0].start[1]"), (".NaN", "platforms[0].start[1]")])
def test_yaml_nan_and_infinity(tmp_path, literal, field):
    text = yaml.safe_dump(minimal(), sort_keys=False).replace("- 100\n  - 100\n", f"- 100\n  - {literal}\n", 1)
    assert literal in text
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    assert str(info.value) == f"{field}: {FINITE}"
    _assert_refused(*_plan_cli(tmp_path, f), f"{field}: {FINITE}")


def test_yaml_loads_like_json(tmp_path):
    d = minimal()
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(d))
    (tmp_path / "s.yml").write_text(yaml.safe_dump(d, default_flow_style=True))
    (tmp_path / "s.json").write_text(json.dumps(d))
    loaded = [load_scenario(tmp_path / n) for n in ("s.yaml", "s.yml", "s.json")]
    assert loaded[0] == loaded[1] == loaded[2] == load_scenario(d)


def test_paper_lake_round_trips_through_yaml(tmp_path, lake):
    f = tmp_path / "lake.yaml"
    f.write_text(yaml.safe_dump(lake.to_dict()))
    assert load_scenario(f) == lake


def test_a_scenario_with_a_link_not_needed_round_trips():
    # to_dict dropped an override's null range, and the dump could not be loaded again
    # ("communication_overrides[0].range_m: is required"): studies load scenarios so.
    d = minimal()
    d["communication_overrides"] = [{"between": ["S1", "A1"], "range_m": None}]
    d["communication_range_m"]["sea-sea"] = None
    sc = load_scenario(d)
    assert sc.to_dict()["communication_overrides"] == [{"between": ["S1", "A1"], "range_m": None}]
    assert load_scenario(sc.to_dict()) == sc
    # and its hash is what it was (the null range was left out of it): its plans stay valid
    body = sc.to_dict()
    body["communication_overrides"] = [{"between": ["S1", "A1"]}]
    for key in ("name", "description", "solver", "tolerance", "arrival_window_s"):
        body.pop(key, None)
    body["platforms"] = [{k: v for k, v in p.items() if k not in ("waypoints", "altitude_m")} for p in body["platforms"]]
    import hashlib

    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    assert sc.content_hash() == "sha256:" + hashlib.sha256(text.encode()).hexdigest()


# -- unreadable and truncated files -------------------------------------------------


def _unreadable_cases(tmp_path: Path):
    good = json.dumps(minimal(), indent=1)
    garbage = tmp_path / "garbage.json"
    garbage.write_bytes(bytes(range(128, 256)) * 4)
    truncated = tmp_path / "truncated.json"
    truncated.write_text(good[: len(good) // 2])
    empty = tmp_path / "empty.json"
    empty.write_text("  \n")
    listed = tmp_path / "list.json"
    listed.write_text("[1, 2]")
    flow_yaml = tmp_path / "truncated.yaml"
    flow_yaml.write_text(yaml.safe_dump(minimal(), default_flow_style=True)[:200])
    (tmp_path / "folder.json").mkdir()
    return [
        (tmp_path / "missing.json", "file not found"),
        (tmp_path / "folder.json", "is a directory, not a scenario file"),
        (garbage, "not a text file (not UTF-8)"),
        (truncated, "not valid JSON (line "),
        (empty, "file is empty"),
        (listed, "the top level must be a mapping"),
        (flow_yaml, "not valid YAML at line "),
    ]


def test_unreadable_files_are_refused(tmp_path):
    for path, problem in _unreadable_cases(tmp_path):
        with pytest.raises(ScenarioError) as info:
            load_scenario(path)
        assert str(info.value).startswith(f"{path}: {problem}"), str(info.value)
        result, out = _plan_cli(tmp_path, path)
        assert result.exit_code == 2 and result.stderr.startswith(f"error: {path}: {problem}")
        assert result.stderr.count("\n") == 1 and not out.exists()


def test_truncated_block_yaml_is_refused(tmp_path):
    # Cut in the middle of a block-style file, YAML may still parse: the lost fields are then named.
    text = yaml.safe_dump(minimal(), sort_keys=False)
    cut = text[: text.index("speed_mps: 20")]
    f = tmp_path / "cut.yaml"
    f.write_text(cut)
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    assert str(info.value) == "platforms[1].speed_mps: is required"
    f.write_text(text[: text.index("finish:", text.index("id: A1"))] + "finish: [900, ")
    with pytest.raises(ScenarioError, match=r"not valid YAML at line \d+"):
        load_scenario(f)


def test_user_text_in_messages_is_not_markup(tmp_path):
    d = minimal()
    d["platforms"][0]["id"] = d["platforms"][1]["id"] = "[bold]U1"
    f = tmp_path / "ids.json"
    f.write_text(json.dumps(d))
    _assert_refused(*_plan_cli(tmp_path, f), "platforms[1].id: duplicate platform id '[bold]U1' (also platforms[0])")


def test_refusal_in_a_fresh_process(tmp_path, cli):
    """The real entry point: exit 2, one line on stderr, no traceback, no plan file."""
    d = minimal()
    d["platforms"][1]["speed_mps"] = 0
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    out = tmp_path / "out.json"
    proc = cli("plan", bad, "-o", out)
    assert proc.returncode == 2
    assert proc.stderr == "error: platforms[1].speed_mps: must be > 0\n"
    assert "Traceback" not in proc.stdout + proc.stderr
    assert not out.exists()
    proc = cli("check", bad, tmp_path / "plan.json")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1


def test_loading_other_sources():
    assert load_scenario(None).name == "paper-lake"
    sc = load_scenario(minimal())
    assert load_scenario(sc) is sc
    assert swarmplan.load_scenario(sc.to_dict()) == sc


def test_duplicate_link_override_for_one_pair_is_refused():
    from builders import minimal

    d = minimal()
    d["communication_overrides"] = [{"between": ["S1", "A1"], "range_m": 100},
                                    {"between": ["A1", "S1"], "range_m": None}]
    with pytest.raises(ScenarioError) as exc:
        swarmplan.load_scenario(d)
    assert str(exc.value) == ("communication_overrides[1].between: pair A1-S1 already has an override "
                              "(communication_overrides[0]); give one range per pair")


def test_a_range_given_for_both_orders_of_a_domain_pair_is_refused():
    d = minimal()
    d["communication_range_m"] = {"sea-sea": 5000, "air-air": 5000, "air-sea": 1000, "sea-air": 5000}
    with pytest.raises(ScenarioError) as exc:
        swarmplan.load_scenario(d)
    assert str(exc.value) == ("communication_range_m.air-sea: 'sea-air' gives the same pair of domains; "
                              "give one range per pair")


def test_pair_limits_apply_the_same_rules_as_link_range_and_safe_distance():
    d = minimal()
    d["platforms"].append({**d["platforms"][0], "id": "S2", "start": [150, 150], "finish": [850, 850]})
    d["communication_overrides"] = [{"between": ["S2", "A1"], "range_m": 777}, {"between": ["S1", "S2"],
                                                                                "range_m": None}]
    sc = swarmplan.load_scenario(d)
    pair_i, pair_j, safe, link = sc.pair_limits()
    assert list(zip(pair_i.tolist(), pair_j.tolist())) == sc.pairs()
    for q, (i, j) in enumerate(sc.pairs()):
        assert (None if np.isnan(safe[q]) else safe[q]) == sc.safe_distance(i, j)
        assert (None if np.isinf(link[q]) else link[q]) == sc.link_range(i, j)
    assert sc.link_range(1, 2) == 777 and sc.link_range(0, 2) is None
