"""Seeded world families: generated scenarios for studies (``swarmfield sweep``).

World ``index`` of family ``F`` with seed ``S`` and parameters ``P`` is the same scenario on
every machine (its draws come from ``numpy.random.default_rng([S, index])``), and always a
valid one: draws that would put an obstacle on a start or a slot are repeated.

``traps``
    [`swarmfield.studies.traps.trap_world`][]: one U-shaped trap at the paper's scale (1 to 5 UAVs).
``forest`` / ``forest3d``
    Random circles (spheres) between the start and the goal; ``density`` obstacles per
    100 m^2 (per 1,000 m^3 in 3D).
``corridor``
    ``walls`` walls across the way, each with one gap ``gap`` wide at a random height.
``polygons``
    ``count`` random polygons, a fraction ``concave`` of them star-shaped (concave), the rest
    convex.
``moving``
    ``count`` circles crossing the way at ``speed``, timed to meet the formation.

Every family but ``traps`` flies in physical units (metres, seconds: bodies of 0.2 m, 4 m/s,
8 m/s^2, like ``example-moving``) from ``(0, width / 2)`` to ``(length, width / 2)`` in a
formation of ``uavs`` UAVs (1 to 100) shaped ``line`` (abreast), ``v``, ``grid`` or ``ring``
with ``spacing`` between neighbours.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError

from swarmfield.errors import ScenarioError
from swarmfield.model.scenario import scenario_from_dict
from swarmfield.model.sections import Section, validation_message

#: Body radius, speed and acceleration bounds of every generated UAV (not ``traps``).
BODY = {"radius": 0.2, "v_max": 4.0, "a_max": 8.0}
#: Settings shared by every family but ``traps``; ``t_max`` is set from the world's length.
BASE: dict[str, Any] = {
    "sim": {"dt": 0.01, "tol": 0.05},
    "planner": {
        "name": "dsa-aapf",
        "safety": {},
        "guidance": {},
        "k_att0": 2,
        "k_rep": 20,
        "rho0": 4,
        "h": 2,
        "tau": 4,
        "controller": {"s": "sat", "phi": "linear", "mode": "cruise"},
        "escape": {"window": 1.0, "stall_distance": 0.5, "step": 0.5, "max_length": 60},
    },
}
#: Least distance from an obstacle's surface to any start or slot.
FREE_RADIUS = 1.0
#: Most redraws of one obstacle before the world is declared too crowded.
MAX_DRAWS = 1000

Length = Annotated[float, Field(gt=0, le=10_000)]
Span = Annotated[list[Length], Field(min_length=2, max_length=2)]


class FamilyParams(Section):
    """Parameters every family but ``traps`` shares: the formation and the scene."""

    uavs: Annotated[int, Field(ge=1, le=100)] = 5
    shape: Literal["line", "v", "grid", "ring"] = "v"
    spacing: Length = 1.5
    length: Length = 40.0
    width: Length = 20.0


class ForestParams(FamilyParams):
    """``forest``: circles of radius in ``radius`` (low, high)."""

    density: Annotated[float, Field(ge=0, le=50)] = 1.0
    radius: Span = Field(default_factory=lambda: [0.5, 1.5])


class Forest3dParams(ForestParams):
    """``forest3d``: spheres in a ``height``-high box; ``density`` per 1,000 m^3."""

    height: Length = 20.0


class CorridorParams(FamilyParams):
    """``corridor``: walls ``thickness`` thick with one ``gap`` each."""

    walls: Annotated[int, Field(ge=1, le=20)] = 2
    gap: Length = 5.0
    thickness: Length = 1.0


class PolygonParams(FamilyParams):
    """``polygons``: polygons of circumradius in ``size`` (low, high)."""

    count: Annotated[int, Field(ge=0, le=200)] = 8
    concave: Annotated[float, Field(ge=0, le=1)] = 0.5
    size: Span = Field(default_factory=lambda: [1.0, 2.5])


class MovingParams(FamilyParams):
    """``moving``: ``count`` circles of ``radius`` crossing at ``speed``."""

    count: Annotated[int, Field(ge=0, le=50)] = 3
    speed: Annotated[float, Field(gt=0, le=100)] = 2.0
    radius: Length = 1.5


class TrapParams(Section):
    """``traps``: formation size only (the paper's five-UAV V, cut to ``uavs``)."""

    uavs: Annotated[int, Field(ge=1, le=5)] = 5


def formation(shape: str, n: int, spacing: float, d: int = 2) -> tuple[np.ndarray, list]:
    """Offsets ``D_i`` (eq. 2, leader first and zero, ``x`` toward the goal) and 1-based links
    of a formation: each UAV is linked to the nearest UAV before it, so the graph is a tree
    and connected."""
    k = np.arange(1, n)
    if shape == "line":
        rank = (k + 1) // 2
        slots = np.stack([np.zeros(n - 1), np.where(k % 2, -rank, rank)], axis=1)
    elif shape == "v":
        rank = (k + 1) // 2
        arm = rank / math.sqrt(2)  # neighbours along an arm one spacing apart
        slots = np.stack([-arm, np.where(k % 2, -arm, arm)], axis=1)
    elif shape == "ring":
        r = max(1.0, (n - 1) / (2 * math.pi))
        a = 2 * math.pi * (k - 1) / max(n - 1, 1)
        slots = r * np.stack([np.cos(a), np.sin(a)], axis=1)
    else:  # grid: rows behind the leader's, the leader in the middle of the first
        cols = math.ceil(math.sqrt(n))
        i = np.arange(n)
        grid = np.stack([-(i // cols), i % cols - (cols - 1) / 2], axis=1).astype(float)
        lead = int(np.argmin(np.abs(grid[:cols, 1])))
        slots = np.delete(grid, lead, axis=0) - grid[lead]
    slots = np.vstack([np.zeros((1, 2)), slots * spacing])
    # D_i = P_1 - P_i, rounded so a ring's zeros are zeros; + 0.0 turns -0.0 into 0.0
    offsets = np.round(np.hstack([-slots, np.zeros((n, d - 2))]), 9) + 0.0
    edges = []
    for i in range(1, n):
        j = int(np.argmin(np.linalg.norm(slots[:i] - slots[i], axis=1)))
        edges.append([j + 1, i + 1])
    return offsets, edges


class _Scene:
    """A formation flying along +x and the obstacles drawn so far, keeping starts and slots
    free."""

    def __init__(self, p: FamilyParams, d: int, rng: np.random.Generator) -> None:
        self.p, self.d, self.rng = p, d, rng
        self.offsets, self.edges = formation(p.shape, p.uavs, p.spacing, d)
        mid = [p.width / 2] + ([getattr(p, "height", 0.0) / 2] if d == 3 else [])
        self.leader = np.array([0.0, *mid])
        self.goal = np.array([p.length, *mid])
        self.keep = np.vstack([self.leader - self.offsets, self.goal - self.offsets])
        self.obstacles: list[dict[str, Any]] = []

    def clear(self, obstacle: dict[str, Any]) -> bool:
        """Whether ``obstacle`` (raw data) stays `FREE_RADIUS` plus a body clear of every
        start and slot (a polygon is taken as its circumscribed circle)."""
        if "box" in obstacle:
            low, high = np.array(obstacle["box"]["min"]), np.array(obstacle["box"]["max"])
            gap = np.linalg.norm(self.keep - np.clip(self.keep, low, high), axis=1).min()
        elif "polygon" in obstacle:
            v = np.array(obstacle["polygon"]["vertices"])
            centre = v.mean(axis=0)
            reach = np.linalg.norm(v - centre, axis=1).max()
            gap = np.linalg.norm(self.keep - centre, axis=1).min() - reach
        else:
            shape = obstacle.get("circle") or obstacle["sphere"]
            gap = np.linalg.norm(self.keep - shape["center"], axis=1).min() - shape["radius"]
        return bool(gap > FREE_RADIUS + BODY["radius"])

    def draw(self, make: Callable[[], list[dict[str, Any]]]) -> None:
        """Add the first obstacles ``make()`` draws that are all [`clear`][]."""
        for _ in range(MAX_DRAWS):
            obstacles = make()
            if all(self.clear(o) for o in obstacles):
                self.obstacles += obstacles
                return
        raise ScenarioError(
            f"family: no room for obstacle {len(self.obstacles) + 1} clear of the starts and "
            f"slots after {MAX_DRAWS} draws; lower the obstacle count or size, or the formation"
        )

    def inside(self, margin: float) -> np.ndarray:
        """A uniform point of the scene, ``margin`` from its start and goal ends."""
        p = self.p
        hi = [p.length - margin, p.width] + ([getattr(p, "height", 0.0)] if self.d == 3 else [])
        return self.rng.uniform([margin] + [0.0] * (self.d - 1), hi)

    def scenario(self, name: str, description: str) -> dict[str, Any]:
        p = self.p
        data = {
            "name": name,
            "description": description,
            "sim": {**BASE["sim"], "t_max": round(3 * p.length / BODY["v_max"] + 10, 6)},
            "uavs": {"start": (self.leader - self.offsets).tolist(), "gamma": 1, **BODY},
            "formation": {
                "goal": self.goal.tolist(),
                "offsets": self.offsets.tolist(),
                "edges": self.edges,
            },
            "obstacles": self.obstacles,
            "planner": {**BASE["planner"], "escape": dict(BASE["planner"]["escape"])},
            "seed": 0,
        }
        if p.uavs > 1:
            data["planner"]["separation"] = {"radius": 1.0, "gain": 10}
        return data


def _round(v: np.ndarray | list[float]) -> list[float]:
    return np.round(v, 6).tolist()


def _forest(scene: _Scene, p: ForestParams) -> None:
    d = scene.d
    volume = p.length * p.width * (getattr(p, "height", 10.0) if d == 3 else 1.0)
    count = round(p.density * volume / (1000.0 if d == 3 else 100.0))
    key = "sphere" if d == 3 else "circle"
    lo, hi = sorted(p.radius)

    def make() -> list[dict[str, Any]]:
        r = float(scene.rng.uniform(lo, hi))
        return [{key: {"center": _round(scene.inside(2.0)), "radius": round(r, 6)}}]

    for _ in range(count):
        scene.draw(make)


def _corridor(scene: _Scene, p: CorridorParams) -> None:
    for k in range(p.walls):
        x = p.length * (k + 1) / (p.walls + 1)

        def make(x: float = x) -> list[dict[str, Any]]:
            y = float(scene.rng.uniform(0.25, 0.75) * p.width)
            half = p.thickness / 2
            spans = ((-p.width, y - p.gap / 2), (y + p.gap / 2, 2 * p.width))
            return [
                {"box": {"min": _round([x - half, lo]), "max": _round([x + half, hi])}}
                for lo, hi in spans
            ]

        scene.draw(make)


def _polygons(scene: _Scene, p: PolygonParams) -> None:
    lo, hi = sorted(p.size)

    def make() -> list[dict[str, Any]]:
        rng = scene.rng
        size = float(rng.uniform(lo, hi))
        c = scene.inside(2.0)
        concave = rng.random() < p.concave
        k = int(rng.integers(7, 11) if concave else rng.integers(5, 9))
        angles = np.sort(rng.uniform(0, 2 * np.pi, k))
        # keep the corners apart so no edge is degenerate
        angles = np.linspace(0, 2 * np.pi, k, endpoint=False) + 0.5 * (angles - angles.mean()) / k
        dents = rng.uniform(0.35, 0.6, k) if concave else np.ones(k)
        radii = size * np.where(np.arange(k) % 2, dents, 1.0)
        vertices = c + radii[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        return [{"polygon": {"vertices": np.round(vertices, 6).tolist()}}]

    for _ in range(p.count):
        scene.draw(make)


def _moving(scene: _Scene, p: MovingParams) -> None:
    cruise = 0.8 * BODY["v_max"]
    for k in range(p.count):
        x = p.length * (k + 1) / (p.count + 1)

        def make(x: float = x) -> list[dict[str, Any]]:
            side = 1.0 if scene.rng.random() < 0.5 else -1.0
            meet = x / cruise * float(scene.rng.uniform(0.8, 1.2))
            centre = np.array([x, p.width / 2 + side * p.speed * meet])
            return [
                {
                    "circle": {"center": _round(centre), "radius": p.radius},
                    "motion": {"velocity": [0.0, -side * p.speed]},
                }
            ]

        scene.draw(make)


_DRAWERS: dict[str, tuple[type[FamilyParams], int, Callable[..., None]]] = {
    "forest": (ForestParams, 2, _forest),
    "forest3d": (Forest3dParams, 3, _forest),
    "corridor": (CorridorParams, 2, _corridor),
    "polygons": (PolygonParams, 2, _polygons),
    "moving": (MovingParams, 2, _moving),
}
#: Every family and its parameter model.
FAMILIES: dict[str, type[Section]] = {
    "traps": TrapParams,
    **{name: model for name, (model, _, _) in _DRAWERS.items()},
}


def family_params(family: str, params: dict[str, Any] | None = None) -> Section:
    """The validated parameters of ``family``; a one-line [`ScenarioError`][] naming
    ``family.<key>`` otherwise."""
    if family not in FAMILIES:
        raise ScenarioError(f"family: unknown {family!r}, expected one of {list(FAMILIES)}")
    try:
        return FAMILIES[family].model_validate(params or {})
    except ValidationError as err:
        text = validation_message(err, root="")
        raise ScenarioError(f"family{'' if text.startswith(':') else '.'}{text}") from None


def generate(family: str, seed: int, index: int, params: dict[str, Any] | None = None) -> dict:
    """World ``index`` of ``family`` and ``seed`` with ``params`` (see the module docstring):
    raw scenario data, already validated."""
    p = family_params(family, params)
    if family == "traps":
        from swarmfield.studies.traps import trap_world

        return trap_world(seed, index, p.uavs)[1]
    _, d, draw = _DRAWERS[family]
    scene = _Scene(p, d, np.random.default_rng([seed, index]))
    draw(scene, p)
    shown = ", ".join(f"{k}={v}" for k, v in p.model_dump().items())
    data = scene.scenario(f"{family}-{seed}-{index}", f"generated {family} world: {shown}")
    scenario_from_dict(data, source=f"{family} world {index} of seed {seed}")
    return data
