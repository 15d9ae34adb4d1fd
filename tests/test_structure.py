"""Module boundaries: which modules may import which (as docs/architecture.md says), and
what planning loads."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import swarmplan

SRC = Path(swarmplan.__file__).parent
ARCHITECTURE = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"  # the repository, not the installed package

#: ``"package.module:function"``: a module reached through a string (make_callable targets).
_TARGET = re.compile(r"^(swarmplan(?:\.\w+)*):\w+$")


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


#: Every module of the package: name -> file.
MODULES = {_module_name(f): f for f in sorted(SRC.rglob("*.py"))}


def _is_import_module(node: ast.AST) -> bool:
    f = node.func if isinstance(node, ast.Call) else None
    return (isinstance(f, ast.Attribute) and f.attr == "import_module") or (
        isinstance(f, ast.Name) and f.id == "import_module")


def _imports(path: Path, this: str | None = None) -> set[str]:
    """Every module ``path`` (the module ``this``, default its name under ``SRC``) imports,
    at any depth (function-level imports count too), and through strings:
    ``importlib.import_module`` with a literal name, and ``"module:function"`` strings
    naming a swarmplan module."""
    this = this or _module_name(path)
    package = this if path.name == "__init__.py" else this.rpartition(".")[0]

    def absolute(name: str, level: int) -> str:
        if not level:
            return name
        anchor = package.split(".")
        anchor = anchor[: len(anchor) - level + 1]
        return ".".join(anchor + ([name] if name else []))

    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = absolute(node.module or "", node.level)
            names = {f"{base}.{a.name}" for a in node.names}  # `from pkg import module`
            out.update(names)
            if not names <= set(MODULES):  # `from pkg import module` alone uses only the module
                out.add(base)
        elif _is_import_module(node) and node.args and isinstance(node.args[0], ast.Constant):
            name = node.args[0].value
            level = len(name) - len(name.lstrip("."))
            out.add(absolute(name.lstrip("."), level))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and _TARGET.match(node.value):
            out.add(_TARGET.match(node.value).group(1))
    return out


def _computed_imports(path: Path) -> int:
    """How many ``import_module`` calls of ``path`` take a name that is not a literal."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return sum(1 for node in ast.walk(tree)
               if _is_import_module(node) and not (node.args and isinstance(node.args[0], ast.Constant)))


def _under(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def _edges(path: Path) -> set[str]:
    """The package's modules that ``path`` imports (a name below a module is that module)."""
    out = set()
    for name in _imports(path):
        parts = name.split(".") if _under(name, "swarmplan") else []
        while parts and ".".join(parts) not in MODULES:
            parts.pop()
        if parts:
            out.add(".".join(parts))
    return out - {_module_name(path)}


def _layers() -> dict[str, int]:
    """Module -> layer, from the table under "## Layers" in docs/architecture.md."""
    text = ARCHITECTURE.read_text(encoding="utf-8")
    section = text.split("## Layers", 1)[1].split("\n## ", 1)[0]
    out: dict[str, int] = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 2 or not cells[0].isdigit():
            continue
        for entry in re.findall(r"`([^`]+)`", cells[1]):
            if entry.endswith("/*"):
                names = [m for m in MODULES if _under(m, "swarmplan." + entry[:-2].replace("/", "."))]
            else:
                names = ["swarmplan" if entry == "__init__" else "swarmplan." + entry.replace("/", ".")]
            for name in names:
                assert name in MODULES, f"docs/architecture.md lists {entry!r}, which is no module"
                assert name not in out, f"docs/architecture.md lists {name} twice"
                out[name] = int(cells[0])
    return out


def _doc_rules() -> list[str]:
    """The bullets under "## Further rules" in docs/architecture.md."""
    section = ARCHITECTURE.read_text(encoding="utf-8").split("## Further rules", 1)[1].split("\n## ", 1)[0]
    return [line[2:].strip() for line in section.splitlines() if line.startswith("- ")]


def test_the_import_helper_sees_relative_function_level_and_string_imports(tmp_path):
    # The checks below are only as good as this parser: prove it on the real files.
    assert "swarmplan.cli" in _imports(SRC / "__main__.py")  # relative, inside a function
    assert "swarmplan.io.geo" in _imports(SRC / "planner.py")  # imported inside a function
    assert "swarmplan.files" in _imports(SRC / "plan.py")
    assert "swarmplan.planner" in _edges(SRC / "__init__.py")  # a "module:function" string
    assert "swarmplan.report.style" in _edges(SRC / "report" / "figures.py")  # `from . import style`
    assert "swarmplan.report" not in _edges(SRC / "report" / "figures.py")
    probe = tmp_path / "probe.py"
    probe.write_text("import importlib\nimportlib.import_module('swarmplan.cli')\n"
                     "importlib.import_module('.planner', __package__)\n"
                     "make_callable(__name__, 'swarmplan.study:study')\n")
    assert {"swarmplan.cli", "swarmplan.planner", "swarmplan.study"} <= _imports(probe, "swarmplan.probe")


def test_every_module_has_a_layer_and_imports_only_down_the_table():
    layer = _layers()
    assert set(layer) == set(MODULES), (f"docs/architecture.md: no layer for {sorted(set(MODULES) - set(layer))}"
                                        if set(MODULES) - set(layer) else "")
    bad = [f"{m} (layer {layer[m]}) imports {d} (layer {layer[d]})"
           for m, f in MODULES.items() for d in sorted(_edges(f)) if layer[d] > layer[m]]
    assert not bad, "imports up the layers of docs/architecture.md:\n" + "\n".join(bad)


def test_the_further_rules_are_those_the_tests_check():
    assert sorted(_doc_rules()) == sorted(RULES), "docs/architecture.md's further rules and RULES differ"


def _no_cycle():
    graph = {n: _edges(f) for n, f in MODULES.items()}
    assert "swarmplan.io.resolve" in graph["swarmplan.io._common"]  # the graph is not empty
    state: dict[str, int] = {}  # 1 visiting, 2 done

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph[node]):
            assert state.get(nxt) != 1, "import cycle: " + " -> ".join(stack + [node, nxt])
            if nxt not in state:
                visit(nxt, stack + [node])
        state[node] = 2

    for n in graph:
        if n not in state:
            visit(n, [])


def _solvers_alone():
    for f in sorted((SRC / "solvers").glob("*.py")):
        outside = {m for m in _edges(f) if not _under(m, "swarmplan.solvers")}
        assert not outside, f"solvers/{f.name} imports {sorted(outside)}"


def _string_imports_count():
    # _imports reads strings: the layer and cycle checks see them (proved in the helper test).
    assert "swarmplan.planner" in _imports(SRC / "__init__.py")


def _computed_only_in_lazy_loaders():
    loaders = {"swarmplan", "swarmplan.io", "swarmplan._callable"}
    computed = {m for m, f in MODULES.items() if _computed_imports(f)}
    assert computed <= loaders, f"import through a computed name in {sorted(computed - loaders)}"
    assert computed, "the lazy loaders import through computed names: the check sees none"


#: The further rules of docs/architecture.md, word for word, and their checks.
RULES = {
    "There is no import cycle between modules, within a layer either.": _no_cycle,
    "The solvers import nothing of swarmplan outside `solvers/`.": _solvers_alone,
    "Imports through strings count as imports: `importlib.import_module` with a literal name, and a "
    '`"module:function"` string naming a swarmplan module.': _string_imports_count,
    "Only the lazy loaders `__init__`, `io/__init__` and `_callable` import through a computed name.":
        _computed_only_in_lazy_loaders,
}


@pytest.mark.parametrize("rule", sorted(RULES))
def test_further_rule(rule):
    RULES[rule]()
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


def _all_modules() -> dict[str, Path]:
    return {_module_name(f): f for f in sorted(SRC.rglob("*.py"))}


#: The parts of the robustness and study packages, and the parts of their own package
#: each may import (others: none).  A new module must be placed here.
PACKAGE_PARTS = {
    "swarmplan.robustness": {"model": set(), "rollouts": {"model"}, "certified": {"rollouts"},
                             "summary": {"model", "rollouts", "certified"}},
    "swarmplan.study": {"spec": set(), "progress": set(), "worker": set(), "expansion": {"spec", "progress"},
                        "summary": {"expansion"}, "rows": {"expansion", "progress", "spec", "summary", "worker"}},
}


def test_the_robustness_and_study_parts_import_down_only():
    for package, parts in PACKAGE_PARTS.items():
        folder = SRC / package.split(".")[1]
        assert sorted(f.stem for f in folder.glob("*.py") if f.stem != "__init__") == sorted(parts), package
        for part, allowed in parts.items():
            mine = {m.removeprefix(package + ".").split(".")[0] for m in _imports(folder / f"{part}.py")
                    if m.startswith(package + ".")}
            assert mine <= allowed, f"{package}.{part} imports {sorted(mine - allowed)}"


def test_figures_live_in_report_and_the_core_imports_no_dask_layer():
    for name, f in _all_modules().items():
        drawn = {m for m in _imports(f) if _under(m, "matplotlib") or _under(m, "plotly")}
        assert not drawn or _under(name, "swarmplan.report"), f"{name} imports {sorted(drawn)}"
    core = ["scenario.py", "plan.py", "problem.py", "constraints.py", "geometry.py", "timeline.py", "fences.py"]
    for f in [SRC / c for c in core]:
        bad = {m for m in _imports(f) if any(_under(m, f"swarmplan.{p}") for p in ("robustness", "study", "cluster"))}
        assert not bad, f"{f.name} imports {sorted(bad)}"


def test_no_private_name_is_imported_from_another_module():
    # A name another module needs is public (e.g. swarmplan.validation); "_x" stays home.
    for name, f in _all_modules().items():
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                private = [a.name for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
                assert not private, f"{name} imports {private} from {node.module}"


def test_callable_modules_name_their_function_not_a_string():
    # A module name in a string is an import no tool sees (plan.py's went with issue 17:
    # the package makes swarmplan.plan callable).
    strings = {}
    for name, f in _all_modules().items():
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "make_callable":
                if isinstance(node.args[1], ast.Constant):
                    strings[name] = node.args[1].value
    assert strings == {}
    assert callable(swarmplan.robustness) and callable(swarmplan.study)
    assert swarmplan.robustness.__wrapped__ is swarmplan.robustness.robustness
