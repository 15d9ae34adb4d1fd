"""A study made concrete: its scenarios loaded and hashed, its cells, its runs and keys.

Every run is keyed by a hash of the scenario's content (the validated contract form,
so chart files count by what they resolve to) and the run's options, seed included.
"""

from __future__ import annotations

import hashlib
import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from ..errors import ScenarioError
from ..io.loader import load_scenario
from ..options import PlanOptions
from .progress import REPORT_EVERY
from .spec import BUILTIN, StudySpec, canonical, load_study

#: Options that do not change a plan, left out of the run key.
NOT_IN_KEY = ("workers",)
#: Hex digits of a run key (64 bits: no collision in any study that fits on disk).
KEY_DIGITS = 16


@dataclass(frozen=True)
class StudyScenario:
    """One scenario of a study: as written, its label, content and content hash."""

    entry: str  # as written in the study ("builtin" or a path)
    label: str  # the scenario's name (with the entry when two share a name)
    content: dict  # validated contract form (self-contained: what workers receive)
    digest: str  # sha256 of the canonical JSON of ``content``


@dataclass(frozen=True)
class Run:
    """One planning run of a study."""

    key: str
    scenario: int  # index into the study's scenarios
    cell: dict  # grid option -> value
    seed: int
    options: dict  # every PlanOptions field (JSON form), as the worker rebuilds them


@dataclass
class Expanded:
    """A study made concrete: its scenarios, cells and runs (in study order)."""

    spec: StudySpec
    scenarios: list[StudyScenario]
    cells: list[dict]
    runs: list[Run] = field(default_factory=list)



def run_options(given: dict, seed: int) -> PlanOptions:
    """PlanOptions of one run from study options (``flyable`` and ``paper`` translated)."""
    given = dict(given)
    if "flyable" in given:
        flyable = given.pop("flyable")
        if not isinstance(flyable, bool):
            raise ScenarioError(f"flyable: must be true or false, got {flyable!r}")
        given["constraint_mode"] = "flyable" if flyable else "polyline"
    paper = given.pop("paper", False)
    if not isinstance(paper, bool):
        raise ScenarioError(f"paper: must be true or false, got {paper!r}")
    return PlanOptions.of(paper=paper, seed=seed, **given)


def _reword(exc: ScenarioError, where: str, name: str) -> ScenarioError:
    """``<where>: <problem>``, without saying the option's name twice."""
    return ScenarioError(f"{where}: {str(exc).removeprefix(name + ': ')}")


def _study_scenarios(spec: StudySpec, base: Path) -> list[StudyScenario]:
    """Load and hash every scenario; refuse one listed twice under two names."""
    scenarios = []
    for i, entry in enumerate(spec.scenarios):
        try:
            sc = load_scenario(None if entry == BUILTIN else base / entry)
        except ScenarioError as exc:
            raise ScenarioError(f"scenarios[{i}]: {exc}") from None
        content = sc.to_dict()
        digest = hashlib.sha256(canonical(content).encode()).hexdigest()
        for k, other in enumerate(scenarios):
            if other.digest == digest:
                raise ScenarioError(f"scenarios[{i}]: {entry!r} has the same content as scenarios[{k}] "
                                    f"({other.entry!r}); list it once")
        scenarios.append(StudyScenario(entry, sc.name, content, digest))
    names = [s.label for s in scenarios]
    return [s if names.count(s.label) == 1 else StudyScenario(s.entry, f"{s.label} ({s.entry})", s.content, s.digest)
            for s in scenarios]


def expand(source: str | Path | dict | StudySpec,
           progress: Callable[[int, int], None] | None = None) -> Expanded:
    """Load the study's scenarios and list its runs; every refusal happens here.

    Each grid value is checked alone (on top of ``options``) against every scenario,
    then every cell, so a bad value is named where it is written.  ``progress`` is
    called with (runs listed, runs) every :data:`~swarmplan.study.progress.REPORT_EVERY`
    runs and at the end.

    Raises
    ------
    ScenarioError
        A bad study file, scenario or option combination (one line).
    """
    spec, base = load_study(source)
    scenarios = _study_scenarios(spec, base)
    loaded = [load_scenario(s.content) for s in scenarios]
    seed = spec.seeds[0]
    for sc in loaded:
        try:
            run_options(spec.options, seed).resolve(sc)
        except ScenarioError as exc:
            raise ScenarioError(f"options.{exc}") from None
    for name, values in spec.grid.items():
        for i, value in enumerate(values):
            for sc in loaded:
                try:
                    run_options({**spec.options, name: value}, seed).resolve(sc)
                except ScenarioError as exc:
                    raise _reword(exc, f"grid.{name}[{i}]", name) from None
    names = list(spec.grid)
    cells = [dict(zip(names, combo)) for combo in itertools.product(*spec.grid.values())]
    out = Expanded(spec, scenarios, cells)
    seen: dict[str, Run] = {}
    for s, (entry, sc) in enumerate(zip(scenarios, loaded)):
        for cell in cells:
            try:
                run_options({**spec.options, **cell}, seed).resolve(sc)
            except ScenarioError as exc:
                raise ScenarioError(f"grid cell {cell_label(cell)} on scenarios[{s}]: {exc}") from None
            for seed_ in spec.seeds:
                opts = run_options({**spec.options, **cell}, seed_).model_dump(mode="json")
                keyed = {k: v for k, v in opts.items() if k not in NOT_IN_KEY}
                key = hashlib.sha256(canonical({"scenario": entry.digest, "options": keyed}).encode()
                                     ).hexdigest()[:KEY_DIGITS]
                if key in seen:  # two cells that mean the same run (e.g. paper: true and its values)
                    first = seen[key]
                    raise ScenarioError(f"grid: cells {cell_label(first.cell)} and {cell_label(cell)} give the "
                                        f"same runs; list one of them")
                seen[key] = run = Run(key, s, cell, seed_, opts)
                out.runs.append(run)
                if progress is not None and len(out.runs) % REPORT_EVERY == 0:
                    progress(len(out.runs), spec.runs)
    if progress is not None:
        progress(len(out.runs), spec.runs)
    return out


def cell_label(cell: dict) -> str:
    """``algorithm=lshade, max_evaluations=4000``; a one-option grid shows the value alone."""
    if not cell:
        return "all runs"
    if len(cell) == 1:
        return show(next(iter(cell.values())))
    return ", ".join(f"{k}={show(v)}" for k, v in cell.items())


def show(v) -> str:
    return canonical(v) if isinstance(v, (dict, list)) or v is None else str(v)
