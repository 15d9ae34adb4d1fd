"""``workers=2`` / ``--workers 2``: the parallel kernel runs, and nothing changes."""

from __future__ import annotations

import numba
import numpy as np
import pytest

import swarmplan
from builders import notched, straight_x
from swarmplan import constraints
from swarmplan.problem import Problem

pytestmark = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs two numba threads")


@pytest.fixture
def spy(monkeypatch):
    """Count the calls of the parallel kernel (the real one still runs)."""
    calls = []
    real = constraints._measure_parallel

    def counting(*args):
        calls.append(args[0].shape[0])
        return real(*args)

    monkeypatch.setattr(constraints, "_measure_parallel", counting)
    return calls


@pytest.mark.parametrize("flyable", [False, True])
@pytest.mark.parametrize("time_check", ["continuous", "discrete"])
def test_parallel_measure_equals_serial(spy, time_check, flyable):
    sc = swarmplan.load_scenario(notched())
    mode = "flyable" if flyable else "polyline"
    serial = Problem(sc, time_check=time_check, constraint_mode=mode, workers=1)
    parallel = Problem(sc, time_check=time_check, constraint_mode=mode, workers=2)
    rng = np.random.default_rng(7)
    base = straight_x(serial)
    X = np.vstack([rng.uniform(serial.lower, serial.upper, size=(40, serial.dim)),
                   base + rng.normal(0.0, 300.0, size=(40, serial.dim))])
    assert len(X) >= 64  # measure only goes parallel from 32 candidates per thread
    a = serial.evaluate(X)
    assert spy == []
    b = parallel.evaluate(X)
    assert spy == [len(X)]
    for name, x, y in zip(a.raw._fields, a.raw, b.raw):
        np.testing.assert_array_equal(x, y, err_msg=name)
    np.testing.assert_array_equal(a.f, b.f)
    np.testing.assert_array_equal(a.cv, b.cv)
    assert a.feasible.any() or (a.cv > 0).all()  # a real mix was measured, not constants
    assert len(np.unique(a.cv)) > 10


def test_small_populations_stay_serial(spy):
    sc = swarmplan.load_scenario(notched())
    p = Problem(sc, workers=2)
    p.evaluate(np.tile(straight_x(p), (63, 1)))
    assert spy == []
    p.evaluate(np.tile(straight_x(p), (64, 1)))
    assert spy == [64]


def test_plan_with_two_workers_equals_one(spy):
    kw = dict(seed=3, generations=6, population=80, algorithm="sade")
    one = swarmplan.plan(notched(), workers=1, **kw)
    assert spy == []
    two = swarmplan.plan(notched(), workers=2, **kw)
    assert spy and min(spy) >= 64  # the planner's population went through the parallel kernel
    assert two.solver["workers"] == 2
    a, b = one.to_dict(), two.to_dict()
    for d in (a, b):
        d["solver"] = {k: v for k, v in d["solver"].items() if k not in ("wall_s", "workers")}
    assert a["platforms"] == b["platforms"]
    assert a["att_s"] == b["att_s"] and a["feasible"] == b["feasible"]
    assert a["history"] == b["history"]


def test_cli_workers_two_gives_the_same_plan_file(cli, tmp_path):
    import json

    args = ["plan", "-q", "--algorithm", "sade", "--population", "64", "--generations", "3", "--seed", "2"]
    r1 = cli(*args, "--workers", "1", "-o", tmp_path / "one.json")
    r2 = cli(*args, "--workers", "2", "-o", tmp_path / "two.json")
    assert r1.returncode in (0, 1) and r2.returncode == r1.returncode, r2.stderr
    one, two = (json.loads((tmp_path / f).read_text()) for f in ("one.json", "two.json"))
    assert one["platforms"] == two["platforms"] and one["att_s"] == two["att_s"]
