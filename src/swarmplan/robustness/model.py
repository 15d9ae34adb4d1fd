"""The error model of the rollouts: speed errors, departure delays, current and wind.

Each rollout draws, for every vehicle independently,

- a relative speed error ``e ~ Normal(0, speed_sd)``: the vehicle moves through the
  water (air) at ``(1 + e)`` times its ``speed_mps``;
- a departure delay ``d ~ Uniform(0, delay_max_s)`` seconds after its scheduled
  departure (the schedule is the plan's, eq. 14, made for the nominal speeds);

and applies a steady **current** to the vehicles of surface domains and a steady
**wind** to those of air domains.  A flow is ``(speed m/s, direction deg)``: the
direction the flow goes *toward*, degrees clockwise from north (+y), so ``0.5,90`` is
a 0.5 m/s current setting east (+x).  (For wind this is the opposite of the
meteorological "wind from": ``--wind 5,270`` blows toward the west.)

A vehicle holds its planned track: on a leg of unit direction ``u`` it heads so that its
velocity through the medium (size ``v``) plus the flow ``w`` points along ``u``, which
gives the ground speed ``g = u.w + sqrt(v^2 - (u x w)^2)``.  A leg where the cross-flow
is at least ``v`` (no heading holds the track) or where ``g <= 0`` (the vehicle cannot
make headway) is **unflyable**: the rollout fails with that reason.  On a flown turn arc
each sampled piece is flown at the ground speed of its chord.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ScenarioError
from ..scenario import flow_vector

FLOW_CONVENTION = ("(speed m/s, direction deg): the direction the flow goes toward, clockwise from north (+y); "
                   "current acts on surface domains, wind on air domains")


@dataclass(frozen=True)
class Flow:
    """A steady flow: speed (m/s) and the direction it goes toward (degrees clockwise
    from north, +y)."""

    speed_mps: float = 0.0
    toward_deg: float = 0.0

    def vector(self) -> np.ndarray:
        """(2,) m/s, ``(east, north)``."""
        return flow_vector(self.speed_mps, self.toward_deg)


def parse_flow(text: str | tuple | Flow | None, option: str = "--current") -> Flow:
    """A flow from ``"SPEED,DIRECTION"`` (or a pair, or a Flow); None is no flow.

    Raises
    ------
    ScenarioError
        One line naming ``option``: not two numbers, not finite, negative speed.
    """
    if text is None:
        return Flow()
    if isinstance(text, Flow):
        parts = [text.speed_mps, text.toward_deg]
    elif isinstance(text, str):
        parts = text.split(",")
    else:
        parts = list(text)
    try:
        if len(parts) != 2:
            raise ValueError
        speed, toward = (float(v) for v in parts)
    except (TypeError, ValueError):
        raise ScenarioError(f"{option}: expected SPEED,DIRECTION (m/s, degrees toward, clockwise from north), "
                            f"got {text!r}") from None
    if not (math.isfinite(speed) and math.isfinite(toward)):
        raise ScenarioError(f"{option}: speed and direction must be finite, got {text!r}")
    if speed < 0:
        raise ScenarioError(f"{option}: speed must be >= 0 m/s, got {speed:g}")
    return Flow(speed, toward % 360.0)


@dataclass(frozen=True)
class ErrorModel:
    """What goes wrong in execution (see the module docstring)."""

    speed_sd: float = 0.03
    delay_max_s: float = 10.0
    current: Flow = field(default_factory=Flow)
    wind: Flow = field(default_factory=Flow)

    def __post_init__(self):
        for name, option in (("speed_sd", "--speed-sd"), ("delay_max_s", "--delay-max")):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ScenarioError(f"{option}: must be a finite number, got {value!r}")
            if value < 0:
                raise ScenarioError(f"{option}: must be >= 0, got {value:g}")

    def flows(self, surface: np.ndarray) -> np.ndarray:
        """(n, 2) m/s: the current on surface vehicles, the wind on air vehicles."""
        return np.where(np.asarray(surface, dtype=bool)[:, None], self.current.vector(), self.wind.vector())

    def to_dict(self) -> dict:
        return {"speed_sd": self.speed_sd, "delay_max_s": self.delay_max_s,
                "current": {"speed_mps": self.current.speed_mps, "toward_deg": self.current.toward_deg},
                "wind": {"speed_mps": self.wind.speed_mps, "toward_deg": self.wind.toward_deg},
                "flow_convention": FLOW_CONVENTION}
