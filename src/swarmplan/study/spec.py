"""The study file: what it may say, validated (``docs/study.md``).

A study names scenarios, seeds, options shared by every run and a grid of options
whose cartesian product gives the *cells*; every refusal is one line naming the field.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from ..errors import ScenarioError
from ..files import read_mapping
from ..options import PlanOptions
from ..validation import FieldError, one_line

#: Scenario entry meaning the built-in example (the paper lake).
BUILTIN = "builtin"
#: Options a study may set: every planning option but the seed (``seeds`` gives those),
#: plus ``flyable`` (true = ``constraint_mode: flyable``) and ``paper`` (the paper's
#: method exactly, as ``swarmplan plan --paper``).
STUDY_OPTIONS = tuple(f for f in PlanOptions.model_fields if f != "seed") + ("flyable", "paper")
#: The most runs (scenarios x cells x seeds) one study may have: each run writes two
#: files, and the whole study is listed and keyed before the first run starts.
RUNS_MAX = 100_000


class StudySpec(BaseModel):
    """A study file, validated (see ``docs/study.md``).

    Attributes
    ----------
    name : title of the summary and the figure
    scenarios : scenario files, relative to the study file, or ``"builtin"``
    seeds : the seeds of every cell; an integer ``n`` means seeds ``1 .. n``
    options : planning options of every run (:data:`STUDY_OPTIONS`)
    grid : option -> list of values; every combination is a cell
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    name: str = "study"
    scenarios: list[str] = Field(min_length=1)
    seeds: Any
    options: dict[str, Any] = Field(default_factory=dict)
    grid: dict[str, list[Any]] = Field(default_factory=dict)

    @field_validator("scenarios")
    @classmethod
    def _scenarios(cls, v: list[str]) -> list[str]:
        seen = set()
        for i, s in enumerate(v):
            if not s.strip():
                raise FieldError(f"scenarios[{i}]", "must not be empty")
            if s in seen:
                raise FieldError(f"scenarios[{i}]", f"{s!r} is listed twice")
            seen.add(s)
        return v

    @field_validator("seeds", mode="before")
    @classmethod
    def _seeds(cls, v: Any) -> list[int]:
        if isinstance(v, int) and not isinstance(v, bool):
            if v < 1:
                raise FieldError("seeds", f"a count of seeds must be >= 1, got {v}")
            _at_most_runs("seeds", v, f"{v:,} seeds")  # before a list of them is made
            return list(range(1, v + 1))
        if not isinstance(v, list) or not v:
            raise FieldError("seeds", "must be a non-empty list of seeds or a count (got "
                              f"{'an empty list' if isinstance(v, list) else type(v).__name__})")
        _at_most_runs("seeds", len(v), f"{len(v):,} seeds")
        seen = set()
        for i, s in enumerate(v):
            if not isinstance(s, int) or isinstance(s, bool) or s < 0:
                raise FieldError(f"seeds[{i}]", f"must be a whole number >= 0 (got {s!r})")
            if s in seen:
                raise FieldError(f"seeds[{i}]", f"seed {s} is listed twice")
            seen.add(s)
        return v

    @field_validator("options", "grid")
    @classmethod
    def _known(cls, v: dict, info) -> dict:
        for name in v:
            if name == "seed":
                raise FieldError(f"{info.field_name}.seed", "give the seeds in 'seeds', not as an option")
            if name not in STUDY_OPTIONS:
                raise FieldError(f"{info.field_name}.{name}",
                                  f"is not a planning option (options: {', '.join(STUDY_OPTIONS)})")
        return v

    @field_validator("grid")
    @classmethod
    def _grid_lists(cls, v: dict[str, list]) -> dict[str, list]:
        for name, values in v.items():
            if not values:
                raise FieldError(f"grid.{name}", "needs at least one value")
            _at_most_runs(f"grid.{name}", len(values), f"{len(values):,} values")
            seen = set()
            for i, x in enumerate(values):
                text = canonical(x)
                if text in seen:
                    raise FieldError(f"grid.{name}[{i}]", f"{values[i]!r} is listed twice")
                seen.add(text)
        return v

    @model_validator(mode="after")
    def _disjoint(self) -> "StudySpec":
        both = sorted(set(self.options) & set(self.grid))
        if both:
            raise FieldError(f"grid.{both[0]}", "also given in 'options'; give it in one place")
        given = set(self.options) | set(self.grid)
        if {"flyable", "constraint_mode"} <= given:
            raise FieldError("flyable", "the same choice as constraint_mode; give one of them")
        where = "seeds" if len(self.seeds) >= self.cells else "grid"  # the factor to cut first
        n = len(self.scenarios)
        _at_most_runs(where, self.runs, f"{n} scenario{'s' * (n != 1)} x {self.cells:,} cells x "
                                        f"{len(self.seeds):,} seeds = {self.runs:,} runs")
        return self

    @property
    def cells(self) -> int:
        """Cells of the grid: the product of its lists' lengths (1 without a grid)."""
        return math.prod(len(values) for values in self.grid.values())

    @property
    def runs(self) -> int:
        """Runs of the study: scenarios x cells x seeds."""
        return len(self.scenarios) * self.cells * len(self.seeds)


def _at_most_runs(field: str, count: int, what: str) -> None:
    if count > RUNS_MAX:
        raise FieldError(field, f"{what}; a study has at most {RUNS_MAX:,} runs (split it into several "
                                f"studies)")


def load_study(source: str | Path | dict | StudySpec) -> tuple[StudySpec, Path]:
    """Read and validate a study.

    Parameters
    ----------
    source : path of a YAML/JSON study file, a dict in the same form, or a StudySpec
        (relative scenario paths of a dict or StudySpec start from the current folder)

    Returns
    -------
    (StudySpec, Path), the study and the folder its scenario paths start from.

    Raises
    ------
    ScenarioError
        One line naming the field and the problem.
    """
    if isinstance(source, StudySpec):
        return source, Path.cwd()
    if isinstance(source, dict):
        raw, base = source, Path.cwd()
    else:
        raw, base = read_mapping(source, what="study"), Path(source).parent
    try:
        return StudySpec.model_validate(raw), base
    except ValidationError as err:
        raise ScenarioError(one_line(err, model=StudySpec)) from None



def canonical(obj) -> str:
    """The canonical JSON text of ``obj`` (sorted keys, no spaces): what keys hash."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)
