"""Seeded generator of U-shaped trap worlds, and the trap benchmark (its rows are
[`swarmfield.studies.rows`][]).

A trap is a U of interior ``depth`` by ``width`` with walls ``thickness`` thick, opening toward
one of the four axis directions, drawn as a row of overlapping circles, as three rectangles or
as one polygon. The leader's goal lies behind the closed side, so the straight way to it runs
into the U; the formation starts either inside the U or in front of its opening, heading in.
World ``k`` of seed ``S`` is the same on every machine.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from swarmfield.errors import ScenarioError
from swarmfield.model.scenario import apply_overrides, scenario_from_dict
from swarmfield.studies.rows import Prepared, run_batches, validated

CONSTRUCTIONS = ("circles", "rectangles", "polygon")
OPENINGS = {"left": 0.0, "down": 90.0, "right": 180.0, "up": 270.0}
V_OFFSETS = np.array([[0, 0], [1, -1], [1, 1], [2, -2], [2, 2]], dtype=float)
CENTER = np.array([10.0, 10.0])

#: The scenario settings shared by every trap: paper 4.3's parameters and the step cap, the
#: paper's method unfiltered (``--set 'planner.safety={}'`` puts the filter under it).
BASE: dict[str, Any] = {
    "sim": {"dt": 2e-4, "t_max": 2.0, "tol": 0.01, "max_step": 0.5},
    "planner": {
        "name": "dsa-aapf",
        "safety": None,
        "k_att0": 3,
        "k_rep": 3,
        "rho0": 3,
        "alpha": 0.2,
        "b": 0.9,
        "rho_g": 0.2,
        "h": [40, 4, 4, 4, 4],
        "tau": [27, 4, 4, 4, 4],
        "controller": {"s": "sat", "phi": "fixed-time"},
        "escape": {"t0": 10, "beta": 0.99, "c": 1.28, "theta0": 80},
    },
}


@dataclass(frozen=True)
class TrapSpec:
    """The drawn parameters of one trap world."""

    index: int
    construction: str
    opening: str
    depth: float
    width: float
    thickness: float
    start: str
    goal_distance: float


def _shown(spec: TrapSpec) -> str:
    """The drawn parameters as one readable line: ``construction=rectangles, opening=up,
    depth=4.67, ...`` (numbers to three significant digits)."""
    values = asdict(spec)
    del values["index"]
    return ", ".join(
        f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items()
    )


def _rotation(degrees: float) -> np.ndarray:
    a = np.radians(degrees)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def _walls(depth: float, width: float, t: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The three walls as (low, high) corners in the U's frame (opening toward -x)."""
    h = width / 2
    return [
        (np.array([0.0, -h - t]), np.array([depth + t, -h])),
        (np.array([0.0, h]), np.array([depth + t, h + t])),
        (np.array([depth, -h]), np.array([depth + t, h])),
    ]


def _obstacles(spec: TrapSpec, to_world: Callable[[np.ndarray], np.ndarray]) -> list[dict]:
    d, w, t = spec.depth, spec.width, spec.thickness
    if spec.construction == "rectangles":
        out = []
        for lo, hi in _walls(d, w, t):
            corners = to_world(np.array([lo, hi]))
            out.append(
                {"box": {"min": corners.min(axis=0).tolist(), "max": corners.max(axis=0).tolist()}}
            )
        return out
    if spec.construction == "polygon":
        h = w / 2
        outline = np.array(
            [
                [0, -h - t],
                [d + t, -h - t],
                [d + t, h + t],
                [0, h + t],
                [0, h],
                [d, h],
                [d, -h],
                [0, -h],
            ],
            dtype=float,
        )
        return [{"polygon": {"vertices": to_world(outline).round(6).tolist()}}]
    r = t / 2  # circles along the wall centre lines, overlapping
    h = w / 2 + r
    lines = [((r, -h), (d + r, -h)), (((d + r), -h), (d + r, h)), ((d + r, h), (r, h))]
    centres = []
    for a, b in lines:
        a, b = np.array(a), np.array(b)
        count = int(np.ceil(np.linalg.norm(b - a) / (1.6 * r)))
        centres += [a + (b - a) * k / count for k in range(count + 1)]
    unique = np.unique(np.round(to_world(np.array(centres)), 6), axis=0)
    return [{"circle": {"center": c.tolist(), "radius": r}} for c in unique]


def trap_world(seed: int, index: int, n_uavs: int = 5) -> tuple[TrapSpec, dict[str, Any]]:
    """Trap world ``index`` of ``seed``: its parameters and a scenario (raw data).

    Draws are repeated until the scenario is valid (no UAV or slot inside a wall).
    """
    rng = np.random.default_rng([seed, index])
    while True:
        spec = TrapSpec(
            index=index,
            construction=str(rng.choice(CONSTRUCTIONS)),
            opening=str(rng.choice(list(OPENINGS))),
            depth=float(rng.uniform(3.0, 6.0)),
            width=float(rng.uniform(3.0, 7.0)),
            thickness=float(rng.uniform(0.3, 1.0)),
            start=str(rng.choice(["inside", "outside"])),
            goal_distance=float(rng.uniform(3.0, 8.0)),
        )
        rot = _rotation(OPENINGS[spec.opening])
        centre = np.array([(spec.depth + spec.thickness) / 2, 0.0])

        def to_world(p: np.ndarray, rot: np.ndarray = rot, centre: np.ndarray = centre):
            return (p - centre) @ rot.T + CENTER

        lateral = rng.uniform(-0.3, 0.3) * spec.width
        goal = np.array([spec.depth + spec.thickness + spec.goal_distance, lateral])
        if spec.start == "inside":
            leader = np.array(
                [rng.uniform(0.3, 0.7) * spec.depth, rng.uniform(-0.2, 0.2) * spec.width]
            )
        else:
            leader = np.array([-rng.uniform(2.0, 6.0), rng.uniform(-0.3, 0.3) * spec.width])
        heading = np.arctan2(*(goal - leader)[::-1])
        scale = min(1.0, spec.width / 6.0)
        offsets = (V_OFFSETS[:n_uavs] * scale) @ _rotation(np.degrees(heading)).T
        start = leader - offsets
        data = {
            "name": f"trap-{seed}-{index}",
            "description": f"generated trap world {index} of seed {seed}: {_shown(spec)}",
            "uavs": {"start": to_world(start).tolist(), "gamma": [1, 3, 5, 3, 3][:n_uavs]},
            "formation": {
                "goal": to_world(goal[None])[0].tolist(),
                "offsets": (offsets @ rot.T).tolist(),
                "edges": [
                    e for e in ([1, 2], [1, 4], [1, 5], [2, 3], [3, 4], [4, 5]) if max(e) <= n_uavs
                ],
            },
            "obstacles": _obstacles(spec, to_world),
            "seed": index,
            **{k: dict(v) for k, v in BASE.items()},
        }
        data["planner"]["h"] = BASE["planner"]["h"][:n_uavs]
        data["planner"]["tau"] = BASE["planner"]["tau"][:n_uavs]
        try:
            scenario_from_dict(data)
        except ScenarioError:
            continue
        return spec, data


def _prepare_one(job: tuple[int, int, int, str, tuple[str, ...]]) -> Prepared:
    """One run's head (world spec, seed, planner) and its scenario; a world the overrides
    make invalid (a body radius larger than a start's clearance, say) gives the row of a
    refused run, not the end of a batch."""
    seed, index, n_uavs, planner, sets = job
    spec, data = trap_world(seed, index, n_uavs)
    head = {**asdict(spec), "seed": seed, "planner": planner}
    return head, validated(data, [*sets, f"planner.name={planner}"], spec_name(spec))


def spec_name(spec: TrapSpec) -> str:
    """How a generated world is named in messages."""
    return f"trap world {spec.index}"


def check_overrides(sets: list[str], n_uavs: int = 5) -> None:
    """Validate ``--set`` overrides against world 0 of seed 0, so a typo fails before a batch
    starts; raises [`ScenarioError`][swarmfield.errors.ScenarioError]."""
    _, data = trap_world(0, 0, n_uavs)
    scenario_from_dict(apply_overrides(data, sets), source="--set")


def run_bench(
    planners: list[str],
    count: int,
    seed: int,
    n_uavs: int = 5,
    jobs: int | None = None,
    sets: list[str] | None = None,
) -> Iterator[dict[str, Any]]:
    """Run every planner on trap worlds ``0 .. count-1`` of ``seed``; yields one row per run.

    ``sets`` are ``key.path=value`` overrides applied to every world (e.g. ``sim.dt=1e-4``);
    runs go through [`run_batches`][].
    """
    extra = tuple(sets or ())
    work = [(seed, i, n_uavs, p, extra) for i in range(count) for p in planners]
    yield from run_batches(_prepare_one, work, jobs)
