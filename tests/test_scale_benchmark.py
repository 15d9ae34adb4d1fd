"""The scaling benchmark's bookkeeping (benchmarks/scale.py): re-runs merged into a results file."""

from __future__ import annotations

import importlib.util
from pathlib import Path

_PATH = Path(__file__).parents[1] / "benchmarks" / "scale.py"
_spec = importlib.util.spec_from_file_location("scale_benchmark", _PATH)
scale = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(scale)


def _row(n, seed, wall, method="default"):
    return {"n": n, "seed": seed, "method": method, "wall_s": wall}


def test_a_re_run_replaces_only_its_own_rows_and_is_listed_under_the_table():
    data = {"command": "python benchmarks/scale.py --sizes 32,64", "rows": [_row(32, 1, 5.0), _row(64, 1, 9.0),
                                                                           _row(64, 1, 8.0, "lshade")]}
    new = {"command": "python benchmarks/scale.py --sizes 64 --out /tmp/x", "started": "2026-12-25 01:00:00",
           "rows": [_row(64, 1, 7.0), _row(128, 1, 30.0)]}
    out = scale.merged(data, new)
    assert [(r["n"], r["method"], r["wall_s"]) for r in out["rows"]] == [
        (32, "default", 5.0), (64, "default", 7.0), (64, "lshade", 8.0), (128, "default", 30.0)]
    assert out["command"] == data["command"] and data["rows"][1]["wall_s"] == 9.0  # the input is not changed
    assert out["reruns"] == [{"command": new["command"], "started": new["started"],
                              "rows": [[64, 1, "default"], [128, 1, "default"]]}]
    again = scale.merged(out, {"command": "c", "rows": [_row(32, 1, 4.0)]})
    assert len(again["reruns"]) == 2 and again["rows"][0]["wall_s"] == 4.0
    # another plan seed of the same scenario is another run, not a re-run of it
    other = scale.merged(again, {"command": "c", "rows": [{**_row(32, 1, 6.0), "plan_seed": 2}]})
    assert [(r["n"], r.get("plan_seed", r["seed"]), r["wall_s"]) for r in other["rows"]][:1] == [(32, 1, 4.0)]
    assert other["rows"][-1]["wall_s"] == 6.0 and other["reruns"][-1]["rows"] == [[32, 1, "default", 2]]


def test_a_sweep_over_plan_seeds_writes_its_own_files():
    assert scale.results_stem(False, "mirror", "strait", "0,0", "none") == "scale-strait-tol0,0"
    assert scale.results_stem(False, "mirror", "strait", "0,0", "none", plan_seeds=True) == "scale-strait-tol0,0-plans"
    assert scale.results_stem(False, "local", "swarm", "default", "none", window="300") == "scale-local-win300"
    assert scale.scenario(8, 1, window="120")["arrival_window_s"] == 120.0
    assert "arrival_window_s" not in scale.scenario(8, 1)
