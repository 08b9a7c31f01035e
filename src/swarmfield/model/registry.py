"""What the layers above the model add to the validation of every scenario.

The model checks everything a scenario says on its own (keys, types, shapes, the graph, the
starts). Whether a planner can fly it, and whether an engine can run it, only the planner and
the engine can say; they register their checks here when they are imported, so the model asks
them without importing them and the dependencies point one way. ``import swarmfield`` hands
the registry a function that imports both ([`import_the_checks_with`][]), called before the
first question, so a scenario is never validated without them and a program that validates
none (``swarmfield --help``) does not load them:

* [`swarmfield.method.planners`][] registers every planner of its table by name;
* [`swarmfield.engine.simulate`][] registers the compiled engine's check.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario


class PlannerChecks(Protocol):
    """What validation needs of a planner class ([`swarmfield.method.contract.Planner`][])."""

    #: The scenario parameters the planner reads (``"escape"`` for one that escapes).
    uses: tuple[str, ...]

    @classmethod
    def check(cls, scenario: Scenario) -> None:
        """Raise [`ScenarioError`][swarmfield.errors.ScenarioError] for a scenario it cannot fly."""


_PLANNERS: dict[str, PlannerChecks] = {}
_ENGINES: dict[str, Callable[[Scenario], None]] = {}
#: The importers of the modules that register here, not called yet.
_pending: list[Callable[[], None]] = []


def import_the_checks_with(importer: Callable[[], None]) -> None:
    """Call ``importer``, which imports the modules that register their checks, before the
    first question is asked of the registry.

    Parameters
    ----------
    importer
        Imports the planners and the engines (the package ``swarmfield`` gives it).
    """
    _pending.append(importer)


def _checks() -> None:
    """Make sure the modules that register their checks have been imported."""
    while _pending:
        _pending.pop()()


def register_planner(name: str, planner: PlannerChecks) -> None:
    """Make ``planner.name: <name>`` valid, checked by ``planner``."""
    _PLANNERS[name] = planner


def register_engine(name: str, check: Callable[[Scenario], None]) -> None:
    """Run ``check`` on every scenario with ``sim.engine: <name>``."""
    _ENGINES[name] = check


def planner_names() -> list[str]:
    """The registered planners' names, in registration order."""
    _checks()
    return list(_PLANNERS)


def planner(name: str) -> PlannerChecks:
    """The registered planner ``name`` (validation has refused any other name)."""
    _checks()
    return _PLANNERS[name]


def check_engine(scenario: Scenario) -> None:
    """The check of the engine ``sim.engine`` names, where one is registered."""
    _checks()
    check = _ENGINES.get(scenario.sim.engine)
    if check is not None:
        check(scenario)
