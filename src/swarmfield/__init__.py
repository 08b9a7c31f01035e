"""swarmfield: multi-UAV formation flight with obstacle avoidance by artificial potential fields.

The three hops from a scenario file to a result:

```python
from swarmfield import load_scenario, simulate

result = simulate(load_scenario("scenarios/paper-4.1-group3.yaml"))
result.save("runs/demo")
```

Each of these names is imported from its module the first time it is used, so that
``import swarmfield`` (and the command line's start: ``swarmfield --help``) does not load numpy,
scipy or pydantic. The planners and the engines, which add their checks to every scenario's
validation ([`swarmfield.model.registry`][]), are imported before the first scenario is
validated, whichever module is imported first.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from swarmfield.errors import ScenarioError, SwarmfieldError
from swarmfield.model import registry

if TYPE_CHECKING:
    from swarmfield.engine.simulate import simulate, simulate_batch
    from swarmfield.method.planners import PLANNERS, Planner
    from swarmfield.model.scenario import Scenario, load_scenario, scenario_from_dict
    from swarmfield.results.result import Result, Status

__version__ = "0.1.0"

#: The module each public name is imported from on first use.
_SOURCES = {
    "PLANNERS": "swarmfield.method.planners",
    "Planner": "swarmfield.method.planners",
    "Result": "swarmfield.results.result",
    "Scenario": "swarmfield.model.scenario",
    "Status": "swarmfield.results.result",
    "load_scenario": "swarmfield.model.scenario",
    "scenario_from_dict": "swarmfield.model.scenario",
    "simulate": "swarmfield.engine.simulate",
    "simulate_batch": "swarmfield.engine.simulate",
}

__all__ = [
    "PLANNERS",
    "Planner",
    "Result",
    "Scenario",
    "ScenarioError",
    "Status",
    "SwarmfieldError",
    "__version__",
    "load_scenario",
    "scenario_from_dict",
    "simulate",
    "simulate_batch",
]


def __getattr__(name: str) -> Any:
    """A public name not imported yet: imported from its module and kept (PEP 562).

    Parameters
    ----------
    name
        The attribute asked for.

    Returns
    -------
    Any
        The object ``name`` names in its module (`_SOURCES`).

    Raises
    ------
    AttributeError
        For any name that is not one of the public names.
    """
    if name not in _SOURCES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(_SOURCES[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    """The module's names, the public ones not imported yet included.

    Returns
    -------
    list of str
        Sorted names.
    """
    return sorted({*globals(), *_SOURCES})


def _import_the_checks() -> None:
    """Import the planners and the engines: they register their checks with validation."""
    importlib.import_module("swarmfield.method.planners")
    importlib.import_module("swarmfield.engine.simulate")


registry.import_the_checks_with(_import_the_checks)
