"""``swarmplan study``: many runs on a real Dask cluster (two worker processes), resumed,
with a worker killed mid-study and a run that raises; bad study files refused."""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import pandas as pd
import pytest
import yaml

import swarmplan
from builders import minimal
from swarmplan.cluster import connect
from swarmplan.errors import ScenarioError
from swarmplan.report.study import study_figure
from swarmplan.study import expand

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    """The local default with two worker processes (``--local-workers 2``)."""
    with connect(local_workers=2) as client:
        yield client.scheduler.address, client


def small_study(tmp_path, file="study.yaml", **change) -> dict:
    """Built-in lake + a two-platform scenario, 2 seeds x 2 algorithms, tiny budgets."""
    (tmp_path / "minimal.json").write_text(json.dumps(minimal()))
    spec = {"name": "test study", "scenarios": ["builtin", "minimal.json"], "seeds": [1, 2],
            "options": {"max_evaluations": 400}, "grid": {"algorithm": ["lshade", "sade"]}}
    spec.update(change)
    path = tmp_path / file
    path.write_text(yaml.safe_dump(spec))
    return path


def row_files(out):
    return {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.parquet")}


def test_a_small_study_gives_one_row_per_run_and_resuming_runs_nothing_new(tmp_path, cluster):
    study_file, out = small_study(tmp_path), tmp_path / "out"
    frame = swarmplan.study(study_file, out, scheduler=cluster[0])
    assert len(frame) == 8 and frame["key"].is_unique and frame.attrs["ran"] == 8
    assert (frame["status"] == "ok").all(), frame["error"].tolist()
    assert sorted(zip(frame["scenario"], frame["algorithm"], frame["seed"])) == sorted(
        (s, a, seed) for s in ("paper-lake", "minimal") for a in ("lshade", "sade") for seed in (1, 2))
    assert set(frame["worker"]) <= set(cluster[1].scheduler_info()["workers"])
    for row in frame.itertuples():
        plan = json.loads((out / row.plan_file).read_text())
        assert plan["scenario"] == row.scenario and plan["solver"]["seed"] == row.seed
        assert plan["solver"]["algorithm"] == row.algorithm and plan["att_s"] == row.att_s
        assert plan["feasible"] == row.feasible and plan["solver"]["evaluations"] == row.evaluations
        assert row.bound_s == plan["bound"]["att_lower_bound_s"]
    # The worker's run is the run this process would make (scenario and options rebuilt there).
    here = swarmplan.plan(None, seed=2, algorithm="lshade", max_evaluations=400)
    there = frame[(frame.scenario == "paper-lake") & (frame.algorithm == "lshade") & (frame.seed == 2)]
    assert there["att_s"].item() == here.att_s
    dataset = pd.read_parquet(out / "runs")
    assert sorted(dataset["key"]) == sorted(frame["key"])
    assert pd.read_parquet(out / "results.parquet")["key"].tolist() == frame["key"].tolist()
    summary = (out / "summary.md").read_text()
    assert summary.count("| paper-lake |") == 2 and summary.count("| minimal |") == 2
    assert (out / "study.png").stat().st_size > 10_000
    fig = study_figure(frame, list(frame["algorithm"]))  # what study.png shows: every ATT, a panel per scenario
    shown = [line for ax in fig.axes for line in ax.lines if (line.get_gid() or "").startswith(("att:", "infeasible:"))]
    assert len(fig.axes) == 2 and sum(len(line.get_xdata()) for line in shown) == frame["att_s"].notna().sum() == 8

    before = row_files(out)
    with pytest.raises(ScenarioError, match="--local-workers: not used with --scheduler"):
        swarmplan.study(study_file, out, scheduler=cluster[0], local_workers=2)  # refused, nothing to run or not
    again = swarmplan.study(study_file, out, scheduler=cluster[0])
    assert again.attrs["ran"] == 0 and again.attrs["resumed"] == 8
    assert row_files(out) == before  # nothing rewritten
    pd.testing.assert_frame_equal(again, frame)

    lost = frame["key"].iloc[5]
    (out / "runs" / f"{lost}.parquet").unlink()
    third = swarmplan.study(study_file, out, scheduler=cluster[0])
    assert third.attrs["ran"] == 1 and third.attrs["resumed"] == 7
    after = row_files(out)
    assert {k: v for k, v in after.items() if k != f"{lost}.parquet"} == \
        {k: v for k, v in before.items() if k != f"{lost}.parquet"}
    assert third.loc[third.key == lost, "att_s"].item() == frame.loc[frame.key == lost, "att_s"].item()


def test_a_run_that_raises_is_recorded_failed_and_the_others_complete(tmp_path, cluster):
    class FailSeedTwo(distributed.WorkerPlugin):
        """On every worker: planning with seed 2 raises (the real planner otherwise)."""

        def setup(self, worker):
            import swarmplan.planner as planner

            self.real = planner.plan

            def plan(scenario, options=None, **kw):
                if options.seed == 2:
                    raise RuntimeError("injected failure\nsecond line")
                return self.real(scenario, options, **kw)

            planner.plan = plan

        def teardown(self, worker):
            import swarmplan.planner as planner

            planner.plan = self.real

    client = cluster[1]
    client.register_plugin(FailSeedTwo(), name="fail-seed-two")
    try:
        frame = swarmplan.study(small_study(tmp_path), tmp_path / "out", scheduler=cluster[0])
    finally:
        client.unregister_worker_plugin("fail-seed-two")
    failed = frame[frame.status == "failed"]
    assert sorted(failed["seed"]) == [2, 2, 2, 2] and (frame.loc[frame.seed == 1, "status"] == "ok").all()
    assert (failed["error"] == "RuntimeError: injected failure second line").all()
    assert failed["plan_file"].isna().all() and failed["att_s"].isna().all()
    assert len(list((tmp_path / "out" / "plans").glob("*.json"))) == 4
    assert "## Failed runs" in (tmp_path / "out" / "summary.md").read_text()


def test_a_worker_killed_mid_study_loses_no_row_and_duplicates_none(tmp_path, cluster):
    address, client = cluster
    client.wait_for_workers(2, timeout=60)
    pids = client.run(os.getpid)
    study_file = small_study(tmp_path, scenarios=["builtin"], seeds=list(range(1, 11)),
                             options={"max_evaluations": 3000}, grid={"algorithm": ["lshade"]})
    out, result = tmp_path / "out", {}
    thread = threading.Thread(target=lambda: result.update(frame=swarmplan.study(study_file, out, scheduler=address)))
    thread.start()
    victim = running = None
    deadline = time.monotonic() + 30
    while victim is None and time.monotonic() < deadline:
        busy = {w: keys for w, keys in client.processing().items() if keys and w in pids}
        if busy and len(row_files(out) if (out / "runs").exists() else {}) >= 1:
            victim, keys = next(iter(busy.items()))
            running = keys[0].removeprefix("swarmplan-run-")
            os.kill(pids[victim], signal.SIGKILL)
        time.sleep(0.02)
    thread.join(timeout=120)
    assert victim is not None, "no run was in progress to interrupt"
    frame = result["frame"]
    assert len(frame) == 10 and frame["key"].is_unique and (frame["status"] == "ok").all()
    assert len(row_files(out)) == 10
    assert len(pd.read_parquet(out / "runs")) == 10  # every row file holds one row
    # The run the killed worker had in hand was done again, elsewhere, once.
    assert frame.loc[frame.key == running, "worker"].item() != victim


@pytest.mark.parametrize("change, message", [
    ({"grid": {"algorithm": ["lshade", "nope"]}}, "grid.algorithm[1]: unknown algorithm 'nope'"),
    ({"grid": {"speed": [1]}}, "grid.speed: is not a planning option"),
    ({"seeds": [1, 2, 1]}, "seeds[2]: seed 1 is listed twice"),
    ({"seeds": "three"}, "seeds: must be a non-empty list of seeds or a count"),
    ({"scenarios": ["builtin", "missing.json"]}, "scenarios[1]: "),
    ({"options": {"max_evaluations": 0}}, "options.max_evaluations: "),
    ({"options": {"algorithm": "sade"}, "grid": {"algorithm": ["sade"]}}, "grid.algorithm: also given in 'options'"),
    ({"options": {"algorithm": "sade"}, "grid": {"max_evaluations": [6000, 100]}},
     "grid.max_evaluations[1]: must be >= the population (200) for SaDE"),
    ({"options": {}, "grid": {"algorithm": ["lshade", "sade"], "max_evaluations": [100]}},
     "grid cell algorithm=sade, max_evaluations=100 on scenarios[0]: max_evaluations: must be >= the population"),
    ({"extra": 1}, "extra: is not a known field"),
    ({"seeds": 100_000_000}, "seeds: 100,000,000 seeds; a study has at most 100,000 runs"),
    ({"seeds": [1, 2], "grid": {"population": list(range(10, 310)), "generations": list(range(1, 201))}},
     "grid: 2 scenarios x 60,000 cells x 2 seeds = 240,000 runs; a study has at most 100,000 runs"),
])
def test_a_bad_study_is_refused_in_one_line_naming_the_field(tmp_path, change, message):
    with pytest.raises(ScenarioError) as err:
        expand(small_study(tmp_path, **change))
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_the_command_line_runs_a_study_and_refuses_bad_input(tmp_path, cluster, cli):
    study_file = small_study(tmp_path, scenarios=["minimal.json"], seeds=2)
    res = cli("study", study_file, "-o", tmp_path / "out", "--scheduler", cluster[0])
    assert res.returncode == 0, res.stderr
    assert "4 runs ran, 0 resumed, 0 failed" in res.stdout and "minimal" in res.stdout
    assert len(row_files(tmp_path / "out")) == 4

    bad = small_study(tmp_path, "bad.yaml", grid={"algorithm": ["lshade", "nope"]})
    res = cli("study", bad, "-o", tmp_path / "bad-out")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines() == [res.stderr.strip()] and "grid.algorithm[1]" in res.stderr
    assert not (tmp_path / "bad-out").exists()


def test_an_output_that_is_not_a_folder_is_refused_before_any_run(tmp_path):
    (tmp_path / "a-file").write_text("x")
    with pytest.raises(ScenarioError, match="is a file, not a folder"):
        swarmplan.study(small_study(tmp_path), tmp_path / "a-file")
    (tmp_path / "out" / "summary.md").mkdir(parents=True)
    with pytest.raises(ScenarioError, match="summary.md: is a directory"):
        swarmplan.study(small_study(tmp_path), tmp_path / "out")
    assert not (tmp_path / "out" / "runs").exists()


def test_a_study_of_too_many_runs_is_refused_at_once(tmp_path, cli):
    """``seeds: 100000000`` used to list (and key) every run first: minutes of silence."""
    res = cli("study", small_study(tmp_path, seeds=100_000_000), "-o", tmp_path / "out", timeout=60)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip().splitlines() == [res.stderr.strip()]
    assert "seeds: 100,000,000 seeds; a study has at most 100,000 runs" in res.stderr
    assert not (tmp_path / "out").exists()


def test_listing_a_large_study_reports_its_progress(tmp_path):
    calls = []
    ex = expand(small_study(tmp_path, scenarios=["builtin"], seeds=2500, grid={}),
                progress=lambda done, total: calls.append((done, total)))
    assert len(ex.runs) == 2500 and len({r.key for r in ex.runs}) == 2500
    assert calls[0] == (1000, 2500) and calls[-1] == (2500, 2500)
    assert [d for d, _ in calls] == sorted(d for d, _ in calls)


def test_a_scheduler_without_workers_is_said_not_waited_on_silently(monkeypatch):
    """Dask queues the tasks for ever (no-workers-timeout: none) with no word: the user is
    told, naming it (an adaptive cluster may still add workers once the tasks queue)."""
    import swarmplan.cluster as cl
    from swarmplan.errors import ScenarioWarning

    monkeypatch.setattr(cl, "WORKERS_WAIT_S", 0.5)
    with distributed.LocalCluster(n_workers=0, dashboard_address=None) as empty:
        with pytest.warns(ScenarioWarning, match=r"--scheduler: .* has no workers"):
            with connect(scheduler=empty.scheduler_address):
                pass


def test_tasks_the_cluster_cancels_are_an_error_not_results(cluster):
    """A scheduler that restarts or a dropped connection cancels the tasks: that is no
    result of theirs (a study would keep a 'failed' row for each, and never run them again
    on resume); the run stops with a one-line error after what did finish."""
    from swarmplan.cluster import ClusterLost, run_tasks

    client = cluster[1]
    keys = [f"swarmplan-test-cancel-{k}" for k in range(3)]
    done = []

    def on_done(f):
        done.append((f.index, f.error))
        client.cancel([distributed.Future(k, client) for k in keys[1:]])

    with pytest.raises(ClusterLost, match="cancelled the tasks.*2 of 3 not done"):
        run_tasks(client, time.sleep, [(0.0,), (5.0,), (5.0,)], on_done, keys=keys)
    assert done == [(0, None)]


def test_a_value_many_tasks_share_goes_to_the_cluster_once(cluster, monkeypatch):
    # A study sent its scenario with every run of it (a chart scenario: megabytes a task).
    import operator

    from swarmplan.cluster import run_tasks

    client = cluster[1]
    a, b = {1: "x", 2: "y"}, {3: "z"}
    sent = []
    real = client.scatter

    def counting(data, *args, **kwargs):
        sent.append(data)
        # on every worker: data scattered to one is lost with it, and its tasks cancelled
        assert kwargs.get("broadcast") is True
        return real(data, *args, **kwargs)

    monkeypatch.setattr(client, "scatter", counting)
    got = {}
    run_tasks(client, operator.getitem, [(a, 1), (a, 2), (b, 3)], lambda f: got.update({f.index: f.result}),
              once=(0,))
    assert got == {0: "x", 1: "y", 2: "z"}
    assert sent == [[a, b]]  # each distinct value once, in a list (a dict alone would name futures)
    for _ in range(50):  # released on the cluster (the scheduler hears of it a moment later)
        if not [k for k in client.who_has() if str(k).startswith(("dict-", "getitem-"))]:
            break
        time.sleep(0.1)
    assert not [k for k in client.who_has() if str(k).startswith(("dict-", "getitem-"))]
