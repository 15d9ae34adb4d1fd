"""Module boundaries: which modules may import which, and what planning loads."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import swarmplan

SRC = Path(swarmplan.__file__).parent

# The planning core: it must run without the io layer or the report.
CORE = ["scenario.py", "plan.py", "problem.py", "constraints.py", "geometry.py", "timeline.py", "limits.py",
        "mission.py"]


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, at any depth (function-level imports count too)."""
    this = _module_name(path)
    package = this if path.name == "__init__.py" else this.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)  # `from pkg import module`
    return out


def _under(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def test_the_import_helper_sees_relative_and_function_level_imports(tmp_path):
    # The checks below are only as good as this parser: prove it on the real files.
    assert "swarmplan.cli" in _imports(SRC / "__main__.py")  # relative, inside a function
    assert "swarmplan.io.geo" in _imports(SRC / "planner.py")  # imported inside a function
    assert "swarmplan.files" in _imports(SRC / "plan.py")


def test_io_modules_import_each_other_without_a_cycle():
    files = sorted((SRC / "io").glob("*.py"))
    names = {_module_name(f): f for f in files}
    graph = {n: {m for m in _imports(f) if m in names and m != n} for n, f in names.items()}
    assert "swarmplan.io.resolve" in graph["swarmplan.io._common"]  # the graph is not empty
    state: dict[str, int] = {}  # 1 visiting, 2 done

    def visit(node, stack):
        state[node] = 1
        for nxt in graph[node]:
            assert state.get(nxt) != 1, "import cycle: " + " -> ".join(stack + [node, nxt])
            if nxt not in state:
                visit(nxt, stack + [node])
        state[node] = 2

    for n in graph:
        if n not in state:
            visit(n, [])


def test_core_and_solvers_do_not_import_io_or_report():
    files = [SRC / f for f in CORE] + sorted((SRC / "solvers").glob("*.py"))
    for f in files:
        bad = {m for m in _imports(f) if _under(m, "swarmplan.io") or _under(m, "swarmplan.report")}
        assert not bad, f"{f.name} imports {sorted(bad)}"
    for f in sorted((SRC / "solvers").glob("*.py")):
        outside = {m for m in _imports(f) if _under(m, "swarmplan") and not _under(m, "swarmplan.solvers")}
        assert not outside, f"solvers/{f.name} imports {sorted(outside)}"


def test_exports_and_report_take_kinds_and_limits_from_the_mission():
    # The domain kind is settled once (Scenario, then Mission.vehicles), never from names or
    # dicts again; the report never validates a scenario of its own.
    for f in sorted((SRC / "io").glob("*.py")) + sorted((SRC / "report").glob("*.py")):
        text = f.read_text(encoding="utf-8")
        assert "default_kind" not in text, f"{f.name} derives a domain kind from a name"
        assert "model_validate" not in text and "pair_limits(" not in text, f"{f.name} re-derives the scenario"
    for f in ("plan.py", "planner.py", "decompose.py", "problem.py"):
        text = (SRC / f).read_text(encoding="utf-8")
        assert "isnan(problem.safe" not in text and "np.isinf(rng)" not in text, f"{f} encodes 'no limit' itself"


_PROBE = """
import json, sys
import swarmplan
loaded = {"import": [m for m in ("pyproj", "pyogrio") if m in sys.modules]}
swarmplan.plan(swarmplan.load_scenario(None), generations=2, population=8)
swarmplan.plan(json.loads(sys.argv[1]), generations=1, population=8)
loaded["plan"] = [m for m in ("pyproj", "pyogrio") if m in sys.modules]
import swarmplan.io
swarmplan.io.import_qgc_fences  # a geographic feature, to show the probe can see the import
loaded["geo"] = [m for m in ("pyproj", "pyogrio") if m in sys.modules]
print(json.dumps(loaded))
"""


def test_planning_a_local_scenario_loads_neither_pyproj_nor_pyogrio(minimal_dict):
    res = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(minimal_dict)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    loaded = json.loads(res.stdout.strip().splitlines()[-1])
    assert loaded["import"] == [] and loaded["plan"] == []
    assert loaded["geo"] == ["pyproj", "pyogrio"]


#: What a plan of a local-metre scenario never needs: figures, charts and projections,
#: the old graph library, the study stack, and (outside the CLI) its terminal toolkit.
UNUSED_BY_A_PLAN = ("matplotlib", "plotly", "PIL", "pyproj", "pyogrio", "networkx", "pandas", "dask",
                    "distributed", "pyarrow", "simplekml")

_START_PATH_PROBE = """
import json, runpy, sys
watched = json.loads(sys.argv[1])
def loaded(names):
    return sorted(n for n in names if n in sys.modules)
if sys.argv[2] == "api":
    import swarmplan
    seen = {"import": loaded(watched + ["rich", "typer", "scipy.sparse"])}
    swarmplan.plan(None, max_evaluations=300)
    seen["plan"] = loaded(watched + ["rich", "typer"])
else:
    sys.argv = ["swarmplan", "plan", "-q", "-o", sys.argv[3], "--max-evaluations", "300"]
    try:
        runpy.run_module("swarmplan.cli", run_name="__main__")
    except SystemExit:
        pass
    seen = {"cli": loaded(watched)}
print(json.dumps(seen))
"""


def _start_path(*args) -> dict:
    res = subprocess.run([sys.executable, "-c", _START_PATH_PROBE, json.dumps(list(UNUSED_BY_A_PLAN)), *args],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_a_plan_keeps_unused_libraries_off_its_start_path(tmp_path):
    api = _start_path("api")
    assert api["import"] == []  # not even scipy.sparse: `import swarmplan` stays light
    assert api["plan"] == []  # rich and typer belong to the CLI
    assert _start_path("cli", str(tmp_path / "plan.json"))["cli"] == []
    assert (tmp_path / "plan.json").exists()  # the probe did plan
