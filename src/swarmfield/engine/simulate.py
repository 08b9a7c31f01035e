"""Which engine runs a scenario: [`simulate`][] for one, [`simulate_batch`][] for many.

The numpy loop ([`swarmfield.engine.loop`][]) is the specification; the compiled engine
([`swarmfield.engine.compiled`][]) takes the steps it covers to the same result.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from swarmfield.engine.loop import simulate_numpy
from swarmfield.model import registry
from swarmfield.model.scenario import Scenario
from swarmfield.results.result import Result


def simulate(scenario: Scenario, progress: Callable[[float], None] | None = None) -> Result:
    """Run a scenario to its stop, in the engine ``sim.engine`` names.

    ``numpy`` is [`swarmfield.engine.loop`][], the specification; ``compiled`` is
    [`swarmfield.engine.compiled`][] (the same steps, compiled; refused for what it does not
    cover); ``auto`` takes the compiled engine when it covers the scenario and numba is
    installed, else numpy. ``Result.engine`` says which ran.

    Parameters
    ----------
    scenario
        A validated scenario ([`swarmfield.model.scenario.load_scenario`][]).
    progress
        Called with the simulated time at every 1/200 of ``t_max`` (for progress bars).

    Returns
    -------
    Result
        The recorded run; identical for the same scenario and seed.
    """
    from swarmfield.engine.compiled import loop as compiled  # numba, only when a run needs it

    if compiled.chosen(scenario):
        return compiled.simulate_compiled(scenario, progress)
    return simulate_numpy(scenario, progress)


def simulate_batch(
    scenarios: Sequence[Scenario],
    on_result: Callable[[int, Result], None] | None = None,
) -> list[Result]:
    """Run many scenarios, each to the same [`Result`][] [`simulate`][] gives it.

    Those the compiled engine runs ([`swarmfield.engine.compiled.loop.chosen`][]) go together into
    one compiled batch ([`swarmfield.engine.compiled.loop.simulate_batch`][], spread over the
    threads), the others one by one in numpy. ``on_result(i, result)`` is called as each result is
    ready: the batch's when it ends, then each numpy run's; the returned list is in input order.
    """
    from swarmfield.engine.compiled import loop as compiled  # numba, only when a run needs it

    results: list[Result | None] = [None] * len(scenarios)
    batch = [i for i, sc in enumerate(scenarios) if compiled.chosen(sc)]
    if batch:
        for i, result in zip(
            batch, compiled.simulate_batch([scenarios[i] for i in batch]), strict=True
        ):
            results[i] = result
            if on_result is not None:
                on_result(i, result)
    for i, sc in enumerate(scenarios):
        if results[i] is None:
            results[i] = simulate_numpy(sc)
            if on_result is not None:
                on_result(i, results[i])
    return results  # type: ignore[return-value]


def _check_compiled(scenario: Scenario) -> None:
    """The compiled engine's check ([`swarmfield.engine.compiled.loop.check`][]), imported
    only for a scenario that asks for that engine."""
    from swarmfield.engine.compiled import loop as compiled

    compiled.check(scenario)


registry.register_engine("compiled", _check_compiled)
