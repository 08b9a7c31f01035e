"""Planners side by side on the worlds users fly: an open field, crossing paths, a moving
obstacle, and the generated U-shaped traps.

Every variant of `VARIANTS` flies every world with the same bodies, speed bounds and
gains, so the only difference is the planner. The first three worlds are the shipped
``example-open``, ``example-crossing`` and ``example-moving`` scenarios (physical units, bodies
of 0.2 m, 4 m/s, 8 m/s^2); the traps are [`swarmfield.studies.traps.trap_world`][] at the paper's
scale with `TRAP_SETTINGS` added, so ORCA has its speed bound and every UAV a body. Every
variant flies with the safety filter and guidance (`COMMON`; the traps without guidance,
`TRAP_SETTINGS`) and without the simulator's step guard; ``+cruise`` is the ``+sep`` variant
under the ``cruise`` controller.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from swarmfield.io.yamlio import read_yaml
from swarmfield.studies.reproduce import scenario_path
from swarmfield.studies.rows import Prepared, run_batches, validated
from swarmfield.studies.traps import trap_world

#: The shipped worlds, by name (``scenarios/example-NAME.yaml``); the traps come after them.
SHIPPED = ("open", "crossing", "moving")

#: The compared variants: a label and the overrides that make it. Without ``+sep`` a field
#: planner flies without UAV-UAV separation (the paper's model); ``+sep`` keeps the world's own
#: ``planner.separation``. ORCA avoids the other UAVs by itself.
VARIANTS: dict[str, tuple[str, ...]] = {
    "apf": ("planner.name=apf", "planner.separation=null"),
    "aapf": ("planner.name=aapf", "planner.separation=null"),
    "dsa-aapf": ("planner.name=dsa-aapf", "planner.separation=null"),
    "dsa-aapf+sep": ("planner.name=dsa-aapf",),
    "dsa-aapf+cruise": ("planner.name=dsa-aapf", "planner.controller.mode=cruise"),
    "orca": ("planner.name=orca",),
}

#: Added to every world of every variant: the safety filter under the planner
#: ([`swarmfield.method.safety`][]), so no variant leans on the simulator, and guidance
#: ([`swarmfield.method.guidance`][]), the route every planner's targets follow.
COMMON = ("planner.safety={}", "planner.guidance={}")

#: Added to every trap world: bodies, a speed bound above the field planners' median speed
#: there (about 110 units/s), the separation of the ``+sep`` variant, a barrier rate for
#: the paper's scale, where a run lasts a fraction of a second (the default 5 per second,
#: meant for metres and seconds, holds every UAV back there: docs/safety.md), and no
#: guidance: the traps are the paper's 4.3, its escape's test (with guidance's defaults,
#: whose stall window of 2 s is the whole run there, ``dsa-aapf`` reached 30 of 38).
TRAP_SETTINGS = (
    "uavs.radius=0.15",
    "uavs.v_max=200",
    "planner.separation={radius: 0.4, gain: 2}",
    "planner.safety={gamma: 100}",
    "planner.guidance=null",
)


def world_data(world: str, index: int, seed: int) -> tuple[str, dict[str, Any]]:
    """The name and raw scenario of ``world`` (trap world ``index`` of ``seed`` for
    ``traps``)."""
    if world == "traps":
        spec, data = trap_world(seed, index)
        return f"trap world {spec.index}", data
    return f"example-{world}", read_yaml(scenario_path(f"example-{world}.yaml"))


def _prepare_one(job: tuple[str, int, int, str]) -> Prepared:
    world, index, seed, variant = job
    name, data = world_data(world, index, seed)
    sets = [*TRAP_SETTINGS] if world == "traps" else []
    head = {"world": world, "index": index, "seed": seed, "variant": variant}
    return head, validated(data, [*COMMON, *sets, *VARIANTS[variant]], name)


def run_compare(
    traps: int, seed: int = 0, jobs: int | None = None, variants: list[str] | None = None
) -> Iterator[dict[str, Any]]:
    """Every variant on the shipped worlds and on ``traps`` trap worlds of ``seed``; yields one
    row per run (world, index and variant, then [`swarmfield.studies.rows.batch_rows`][]'
    figures)."""
    names = list(VARIANTS) if variants is None else variants
    work = [(w, 0, seed, v) for w in SHIPPED for v in names]
    work += [("traps", i, seed, v) for i in range(traps) for v in names]
    yield from run_batches(_prepare_one, work, jobs)


def markdown_table(summary: list[dict[str, Any]]) -> str:
    """Per-world, per-variant figures of [`swarmfield.studies.rows.bench_table`][] as Markdown."""

    def f(v: float | None) -> str:
        return "-" if v is None else f"{v:.3g}"

    lines = [
        "| world | variant | reached | obstacle collisions | UAV collisions | t_end median (s) "
        "| leader path ratio | worst UAV's ratio |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for t in summary:
        lines.append(
            f"| {t['world']} | {t['variant']} | {t['reached']}/{t['runs']} | {t['collisions']} "
            f"| {t['uav_collisions']} | {f(t['t_end_median'])} | {f(t['ratio_median'])} "
            f"| {f(t['worst_ratio_median'])} |"
        )
    return "\n".join(lines) + "\n"
