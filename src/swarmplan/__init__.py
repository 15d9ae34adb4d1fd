"""swarmplan: safe routes and a departure schedule for mixed USV/UAV swarms.

>>> import swarmplan
>>> sc = swarmplan.load_scenario(None)            # the built-in paper lake
>>> p = swarmplan.plan(sc, seed=1, generations=50)  # doctest: +SKIP
>>> p.feasible, p.att_s                              # doctest: +SKIP
"""

from .errors import ScenarioError
from .io.loader import load_scenario
from .plan import Plan
from .planner import check, plan
from .scenario import Scenario

__all__ = ["Plan", "Scenario", "ScenarioError", "check", "load_scenario", "plan"]
__version__ = "0.1.0"
