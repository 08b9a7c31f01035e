"""Scenario files: a validated description of one formation flight.

A scenario is YAML (read strictly, [`swarmfield.io.yamlio`][]) with the sections of
[`swarmfield.model.sections`][]: ``name``, ``description``, ``sim``, ``uavs``, ``formation``,
``obstacles``, ``planner`` and ``seed``; every key with its type, default, unit and meaning is
in the scenario reference (``docs/scenario.md``, generated from those models). Every key not
listed is rejected with a "did you mean" hint, and every problem is reported as one line naming
the field. [`Scenario`][] adds the checks across fields (one dimension for every point, one
value or one per UAV, a connected graph, simple polygons, starts and slots clear of the
obstacles, caps on the work of a run) and, through [`swarmfield.model.registry`][], the
planner's and the engine's own; [`load_scenario`][] and [`scenario_from_dict`][] are the ways
in.
"""

from __future__ import annotations

import copy
from functools import cached_property
from itertools import groupby
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field, ValidationError
from scipy.spatial import cKDTree
from shapely.geometry import Polygon as ShapelyPolygon
from shapely.validation import explain_validity

from swarmfield.errors import ScenarioError
from swarmfield.io.yamlio import MAX_DEPTH, check_size, parse_yaml, read_yaml
from swarmfield.model import registry, topology
from swarmfield.model.bodies import BodyContacts
from swarmfield.model.formation import Formation
from swarmfield.model.geometry import Boxes, Circles, Polygon, Shape, World
from swarmfield.model.motion import Motion, Track
from swarmfield.model.sections import (
    MAX_PAIRS,
    MAX_RECORDED_VALUES,
    MAX_STEPS,
    MAX_UAV_STEPS,
    MAX_UAVS,
    BoxSpec,
    CircleSpec,
    FormationSpec,
    MotionSpec,
    ObstacleSpec,
    PlannerSpec,
    PolygonSpec,
    Section,
    SimSettings,
    UAVs,
    validation_message,
)


class Scenario(Section):
    """A whole scenario; build one with [`load_scenario`][] or [`scenario_from_dict`][]."""

    name: str = "scenario"
    """[-] the scenario's name, shown in progress bars, summaries and the replay's title."""
    description: str = ""
    """[-] free text about the scenario; the simulation does not read it."""
    sim: SimSettings = Field(default_factory=SimSettings)
    """[-] integration and stopping."""
    uavs: UAVs
    """[-] the UAVs: starts, controller gains, bodies and limits."""
    formation: FormationSpec
    """[-] the formation: the leader's goal, the offsets `D_i` and the communication links."""
    obstacles: list[ObstacleSpec] = Field(default_factory=list)
    """[-] the obstacles, each one shape, still or moving; none by default."""
    planner: PlannerSpec = Field(default_factory=PlannerSpec)
    """[-] the planner and its field, controller and escape parameters."""
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    """[-] seed of the random generator given to the planner (the annealing's draws)."""

    @property
    def n(self) -> int:
        """Number of UAVs."""
        return len(self.uavs.start)

    @property
    def dim(self) -> int:
        """Space dimension, 2 or 3."""
        return len(self.uavs.start[0])

    @property
    def field_elements(self) -> int:
        """Obstacle elements each UAV is compared with per step (a polygon counts per edge)."""
        return sum(len(o.polygon.vertices) if o.polygon is not None else 1 for o in self.obstacles)

    @cached_property
    def start(self) -> np.ndarray:
        """``(n, d)`` start positions."""
        return np.array(self.uavs.start, dtype=float)

    @cached_property
    def gamma(self) -> np.ndarray:
        """``(n,)`` controller gains."""
        return _per_uav(self.uavs.gamma, self.n)

    @cached_property
    def radius(self) -> np.ndarray:
        """``(n,)`` body radii (0: the paper's points)."""
        return _per_uav(self.uavs.radius, self.n)

    def limit(self, name: str) -> np.ndarray | None:
        """``uavs.v_max`` or ``uavs.a_max`` as ``(n,)``, or ``None`` when unlimited."""
        value = getattr(self.uavs, name)
        return None if value is None else _per_uav(value, self.n)

    @cached_property
    def formation_model(self) -> Formation:
        """The formation: goal, offsets ``D_i`` and graph, 0-based."""
        f = self.formation
        offsets = np.zeros((self.n, self.dim)) if f.offsets is None else np.array(f.offsets)
        edges = np.array(f.edges, dtype=np.intp).reshape(-1, 2) - 1
        return Formation(np.array(f.goal, dtype=float), offsets.astype(float), edges)

    @cached_property
    def world(self) -> World:
        """The obstacles as geometry, placed as at ``t = 0`` and moving as their ``motion``
        says; consecutive circles (or boxes) share one vectorized shape, so obstacle numbers
        stay those of the scenario."""
        shapes = self._shapes(self.obstacles)
        moving = [(k, o.motion) for k, o in enumerate(self.obstacles) if o.motion is not None]
        if not moving:
            return World(shapes, self.dim)
        velocity = np.zeros((len(self.obstacles), self.dim))
        tracks = []
        for k, motion in moving:
            if motion.velocity is not None:
                velocity[k] = motion.velocity
            else:
                w = np.array(motion.waypoints, dtype=float)
                tracks.append(Track(k, w[:, 0], w[:, 1:]))
        # Waypoints place the reference point; move each such obstacle to its place at t = 0.
        start = np.zeros_like(velocity)
        for track in tracks:
            start[track.obstacle] = track.position(0.0) - _reference_point(
                self.obstacles[track.obstacle].shape
            )
        placed = World(shapes, self.dim).translated(start)
        return World(placed.shapes, self.dim, Motion(velocity, tuple(tracks)))

    @cached_property
    def static_world(self) -> World:
        """Only the obstacles that do not move (for shortest paths and the final slots)."""
        return World(self._shapes([o for o in self.obstacles if o.motion is None]), self.dim)

    def _shapes(self, obstacles: list[ObstacleSpec]) -> list[Shape]:
        shapes: list[Shape] = []
        for kind, group in groupby((spec.shape for spec in obstacles), key=type):
            specs = list(group)
            if kind is CircleSpec:
                shapes.append(
                    Circles(
                        np.array([c.center for c in specs]), np.array([c.radius for c in specs])
                    )
                )
            elif kind is BoxSpec:
                shapes.append(
                    Boxes(np.array([b.min for b in specs]), np.array([b.max for b in specs]))
                )
            else:
                field = self.planner.polygon_field
                shapes += [Polygon(np.array(p.vertices, dtype=float), field) for p in specs]
        return shapes

    def extent(self, until: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box ``(lo, hi)`` of the starts, the final slots ``X_g1 - D_i`` and the
        obstacles wherever they move before ``until`` (default ``sim.t_max``)."""
        f = self.formation_model
        points = np.vstack([self.start, f.goal - f.offsets])
        lo, hi = points.min(axis=0), points.max(axis=0)
        bounds = self.world.swept_bounds(self.sim.t_max if until is None else until)
        if bounds is not None:
            lo, hi = np.minimum(lo, bounds[0]), np.maximum(hi, bounds[1])
        return lo, hi

    def per_uav(self, field: str) -> np.ndarray:
        """A per-UAV planner parameter (``h`` or ``tau``) as an ``(n,)`` array."""
        return _per_uav(getattr(self.planner, field), self.n)


def _reference_point(shape: CircleSpec | BoxSpec | PolygonSpec) -> np.ndarray:
    """The point a moving obstacle's waypoints place: a circle's or box's centre, the mean of a
    polygon's vertices."""
    if isinstance(shape, CircleSpec):
        return np.array(shape.center, dtype=float)
    if isinstance(shape, BoxSpec):
        return (np.array(shape.min, dtype=float) + np.array(shape.max, dtype=float)) / 2
    return np.array(shape.vertices, dtype=float).mean(axis=0)


def _per_uav(values: list[float], n: int) -> np.ndarray:
    """``values`` (one, or one per UAV) as an ``(n,)`` array."""
    if len(values) == n:
        return np.array(values, dtype=float)
    return np.broadcast_to(np.array(values, dtype=float), (n,)).copy()


def _check_work(sc: Scenario) -> None:
    """Refuse runs whose step count, recording or stall window exceed the documented caps."""
    sim, n, d = sc.sim, sc.n, sc.dim
    if sim.dt > sim.t_max:
        raise ScenarioError(f"sim.dt: {sim.dt:g} is longer than sim.t_max ({sim.t_max:g})")
    steps = sim.t_max / sim.dt
    if steps > MAX_STEPS:
        raise ScenarioError(
            f"sim: t_max / dt = {steps:.3g} steps, over the limit of {MAX_STEPS:,}; "
            "raise sim.dt or lower sim.t_max"
        )
    if steps * n > MAX_UAV_STEPS:
        raise ScenarioError(
            f"sim: {steps:.3g} steps x {n} UAVs = {steps * n:.3g} UAV-steps, over the limit of "
            f"{MAX_UAV_STEPS:,}; raise sim.dt or lower sim.t_max"
        )
    values = (steps // sim.record_every + 2) * n * d
    if values > MAX_RECORDED_VALUES:
        least = int(np.ceil(steps / max(MAX_RECORDED_VALUES // (n * d) - 2, 1)))
        raise ScenarioError(
            f"sim.record_every: {values:.3g} recorded values (frames x UAVs x axes), over the "
            f"limit of {MAX_RECORDED_VALUES:,}; set it to {least} or more"
        )
    edges = sum(len(o.polygon.vertices) for o in sc.obstacles if o.polygon is not None)
    if n * edges > MAX_PAIRS:
        raise ScenarioError(
            f"obstacles: {n} UAVs x {edges} polygon edges = "
            f"{n * edges:,} pairs per step, over the limit of {MAX_PAIRS:,}"
        )
    window = sc.planner.escape.stall_window(sim.dt, sc.limit("v_max")) / sim.dt
    if "escape" in registry.planner(sc.planner.name).uses and window * n * d > MAX_RECORDED_VALUES:
        raise ScenarioError(
            f"planner.escape.window: {window:.3g} steps of sim.dt x {n} UAVs x {d} axes is over "
            f"the limit of {MAX_RECORDED_VALUES:,} values; shorten the window or raise sim.dt"
        )


def _check(sc: Scenario) -> None:
    """Cross-field checks pydantic cannot express per field; raises [`ScenarioError`][]."""
    n, d = sc.n, sc.dim
    if d not in (2, 3):
        raise ScenarioError(f"uavs.start[0]: points need 2 or 3 coordinates, got {d}")

    def same_dim(point: list[float], where: str) -> None:
        if len(point) != d:
            raise ScenarioError(
                f"{where}: has {len(point)} coordinates but the scenario is {d}D "
                f"(uavs.start[0] has {d}); do not mix 2D and 3D"
            )

    for i, p in enumerate(sc.uavs.start):
        same_dim(p, f"uavs.start[{i}]")
    same_dim(sc.formation.goal, "formation.goal")
    for name, value in (
        ("uavs.gamma", sc.uavs.gamma),
        ("uavs.radius", sc.uavs.radius),
        ("uavs.v_max", sc.uavs.v_max or [0]),
        ("uavs.a_max", sc.uavs.a_max or [0]),
        ("planner.h", sc.planner.h),
        ("planner.tau", sc.planner.tau),
    ):
        if len(value) not in (1, n):
            raise ScenarioError(
                f"{name}: has {len(value)} values but there are {n} UAVs (uavs.start); "
                "give one per UAV or a single value"
            )
    offsets = sc.formation.offsets
    if offsets is not None:
        if len(offsets) != n:
            raise ScenarioError(
                f"formation.offsets: has {len(offsets)} entries but there are {n} UAVs"
            )
        for i, p in enumerate(offsets):
            same_dim(p, f"formation.offsets[{i}]")
        if any(offsets[0]):
            raise ScenarioError("formation.offsets[0]: the leader's offset D_1 must be zero")
    seen: set[tuple[int, int]] = set()
    for k, (i, j) in enumerate(sc.formation.edges):
        where = f"formation.edges[{k}]"
        if not (1 <= i <= n and 1 <= j <= n):
            raise ScenarioError(f"{where}: UAV numbers are 1-based and at most {n}, got [{i}, {j}]")
        if i == j:
            raise ScenarioError(f"{where}: a UAV cannot link to itself ([{i}, {j}])")
        key = (min(i, j), max(i, j))
        if key in seen:
            raise ScenarioError(f"{where}: duplicate link [{i}, {j}]")
        seen.add(key)
    if n > 1 and not topology.is_connected(sc.formation_model.adjacency):
        raise ScenarioError(
            "formation.edges: the communication graph is disconnected; every UAV must be "
            "reachable from the leader"
        )
    for k, spec in enumerate(sc.obstacles):
        if spec.motion is not None:
            _check_motion(spec.motion, d, f"obstacles[{k}].motion")
        shape = spec.shape
        if isinstance(shape, CircleSpec):
            same_dim(shape.center, f"obstacles[{k}].center")
            continue
        if isinstance(shape, BoxSpec):
            same_dim(shape.min, f"obstacles[{k}].box.min")
            same_dim(shape.max, f"obstacles[{k}].box.max")
            if not all(hi > lo for lo, hi in zip(shape.min, shape.max, strict=True)):
                raise ScenarioError(f"obstacles[{k}].box: max must exceed min on every axis")
            continue
        where = f"obstacles[{k}].polygon"
        if d != 2:
            raise ScenarioError(f"{where}: polygons are 2D only; this scenario is {d}D")
        for v, p in enumerate(shape.vertices):
            if len(p) != 2:
                raise ScenarioError(f"{where}.vertices[{v}]: needs 2 coordinates, got {len(p)}")
        _check_corners(np.array(shape.vertices, dtype=float), where)
        poly = ShapelyPolygon(shape.vertices)
        if not poly.is_valid:
            raise ScenarioError(f"{where}: not a simple polygon ({explain_validity(poly)})")
    safety = sc.planner.safety
    if safety is not None and safety.gamma * sc.sim.dt > 1.0:
        raise ScenarioError(
            f"planner.safety.gamma: gamma * sim.dt = {safety.gamma * sc.sim.dt:.3g}, over 1 (a "
            f"step could then cross a barrier); lower gamma to at most {1 / sc.sim.dt:.6g}"
        )
    if sc.planner.controller.mode == "cruise" and sc.uavs.v_max is None:
        raise ScenarioError("planner.controller.mode: cruise needs uavs.v_max (its cruise speed)")
    _check_work(sc)
    _check_outside_obstacles(sc)
    registry.planner(sc.planner.name).check(sc)
    registry.check_engine(sc)


def _check_motion(motion: MotionSpec, d: int, where: str) -> None:
    """Velocities and waypoints in the scenario's dimension; waypoint times from 0 upwards."""
    if motion.velocity is not None:
        if len(motion.velocity) != d:
            raise ScenarioError(
                f"{where}.velocity: has {len(motion.velocity)} components but the scenario is {d}D"
            )
        return
    waypoints = motion.waypoints or []
    for w, point in enumerate(waypoints):
        if len(point) != d + 1:
            raise ScenarioError(
                f"{where}.waypoints[{w}]: needs [t, {', '.join('xyz'[:d])}] ({d + 1} numbers) "
                f"in a {d}D scenario, got {len(point)}"
            )
    times = [point[0] for point in waypoints]
    if times[0] < 0:
        raise ScenarioError(f"{where}.waypoints[0]: time must be 0 or later, got {times[0]:g}")
    for w in range(1, len(times)):
        if not times[w] > times[w - 1]:
            raise ScenarioError(
                f"{where}.waypoints[{w}]: times must increase, got {times[w]:g} after "
                f"{times[w - 1]:g}"
            )


def _check_corners(v: np.ndarray, where: str) -> None:
    """Refuse repeated vertices (a closed ring's last point included) and vertices on the
    straight line through their neighbours: their zero-length or zero-angle edges have no
    normal, so the distance and the repulsion would be undefined there."""
    scale = float(np.ptp(v, axis=0).max()) or 1.0
    same = cKDTree(v).query_pairs(1e-9 * scale, output_type="ndarray")  # pairs i < j
    if same.size:
        i, j = same[np.lexsort((same[:, 1], same[:, 0]))[0]]
        raise ScenarioError(
            f"{where}.vertices[{j}]: repeats vertices[{i}] {v[i].tolist()}; give each corner "
            "once (the ring closes itself)"
        )
    before, after = np.roll(v, 1, axis=0) - v, np.roll(v, -1, axis=0) - v
    cross = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
    flat = np.abs(cross) <= 1e-9 * np.linalg.norm(before, axis=1) * np.linalg.norm(after, axis=1)
    if flat.any():
        m = int(np.argmax(flat))
        raise ScenarioError(
            f"{where}.vertices[{m}]: {v[m].tolist()} is on the straight line through its "
            "neighbours; remove it"
        )


def _check_outside_obstacles(sc: Scenario) -> None:
    """No two bodies overlapping at the start; every start, the goal and every final slot
    clear of the obstacles by the UAV's body radius (0: outside)."""
    f, radius = sc.formation_model, sc.radius
    starts = [(f"uavs.start[{i}] (UAV {i + 1})", p, radius[i]) for i, p in enumerate(sc.start)]
    slots = [("formation.goal", f.goal, radius[0])]
    slots += [
        (
            f"formation.offsets[{i}]: UAV {i + 1}'s final slot X_g1 - D_{i + 1}",
            f.goal - f.offsets[i],
            radius[i],
        )
        for i in range(1, sc.n)
    ]
    _, pair = BodyContacts(radius).update(sc.start)
    if pair is not None:
        i, j = pair
        gap = float(np.linalg.norm(sc.start[i] - sc.start[j]))
        raise ScenarioError(
            f"uavs.start[{j}] (UAV {j + 1}): {gap:.3g} from UAV {i + 1}'s start, closer than "
            f"their body radii {radius[i]:g} + {radius[j]:g} (uavs.radius); the bodies overlap"
        )
    # Starts against every obstacle at t = 0; slots against those that stay (a moving
    # obstacle may pass over a slot before the formation arrives).
    static = np.flatnonzero([o.motion is None for o in sc.obstacles])
    for world, named, number in ((sc.world, starts, None), (sc.static_world, slots, static)):
        if world.n_obstacles:
            _check_clear(world, named, number)


def _check_clear(
    world: World, named: list[tuple[str, np.ndarray, float]], number: np.ndarray | None
) -> None:
    """Each named point clear of ``world`` by its radius; ``number`` maps the world's obstacles
    to the scenario's numbers (``None``: the same)."""
    which, rho = world.nearest_obstacle(np.array([p for _, p, _ in named]))
    radius = np.array([r for _, _, r in named])
    bad = np.flatnonzero(rho <= radius)
    if bad.size:
        (where, point, r), k, dist = named[bad[0]], int(which[bad[0]]), float(rho[bad[0]])
        j = k if number is None else int(number[k])
        if dist <= 0:
            raise ScenarioError(f"{where}: {point.tolist()} is inside obstacles[{j}]")
        raise ScenarioError(
            f"{where}: {point.tolist()} is {dist:.3g} from obstacles[{j}], within the "
            f"body radius {r:g} (uavs.radius)"
        )


def scenario_from_dict(data: Any, source: str = "scenario") -> Scenario:
    """Validate a scenario given as plain data.

    Raises
    ------
    ScenarioError
        With one line ``"<source>: <field>: <problem>"``.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: expected a mapping of sections, got {type(data).__name__}")
    check_size(data, source)
    try:
        sc = Scenario.model_validate(data)
        _check(sc)
    except ValidationError as err:
        raise ScenarioError(f"{source}: {validation_message(err)}") from None
    except ScenarioError as err:
        raise ScenarioError(f"{source}: {err}") from None
    return sc


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``key.path=value`` overrides to raw scenario data (a deep copy is returned).

    Values are parsed as YAML scalars or lists ([`parse_yaml`][swarmfield.io.yamlio.parse_yaml]),
    never evaluated, then set by [`set_values`][]. The result is validated like a file.
    """
    return set_values(data, parse_assignments(overrides))


def parse_assignments(
    items: list[str], option: str = "--set", form: str = "key.path=value"
) -> list[tuple[str, Any]]:
    """``key=value`` texts as ``(key, value)`` pairs, values parsed as YAML scalars or lists
    ([`parse_yaml`][swarmfield.io.yamlio.parse_yaml]); errors name ``option`` and the expected
    ``form``."""
    values = []
    for item in items:
        path, sep, text = item.partition("=")
        if not sep or not path.strip():
            raise ScenarioError(f"{option} {item!r}: expected {form}")
        values.append((path.strip(), parse_yaml(text, f"{option} {path}")))
    return values


def set_values(data: dict[str, Any], values: list[tuple[str, Any]]) -> dict[str, Any]:
    """Set ``(key.path, value)`` pairs in a deep copy of raw scenario data.

    Integer path parts (ASCII digits) index lists (``uavs.start.0``); missing sections are
    created. Errors name the path as ``--set`` does.
    """
    out = copy.deepcopy(data)
    for path, value in values:
        node: Any = out
        parts = path.strip().split(".")
        if len(parts) > MAX_DEPTH:
            raise ScenarioError(f"--set {path[:40]}...: more than {MAX_DEPTH} parts")
        for depth, part in enumerate(parts):
            last = depth == len(parts) - 1
            where = ".".join(parts[: depth + 1])
            if isinstance(node, list):
                if not (part.isascii() and part.isdigit()) or int(part) >= len(node):
                    raise ScenarioError(f"--set {path}: {where} is not an index of the list")
                if last:
                    node[int(part)] = value
                else:
                    node = node[int(part)]
            elif isinstance(node, dict):
                if last:
                    node[part] = value
                else:
                    node = node.setdefault(part, {})
            else:
                parent = ".".join(parts[:depth])
                raise ScenarioError(f"--set {path}: {parent} is a value, not a section")
    return out


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> Scenario:
    """Read, override and validate a scenario file.

    A file with more than `MAX_UAVS` starts is refused at the first start over the cap, before
    the rest of it is read.

    Parameters
    ----------
    path
        YAML file.
    overrides
        ``key.path=value`` strings, applied before validation (see [`apply_overrides`][]).
    """
    data = read_yaml(path, {("uavs", "start"): MAX_UAVS})
    if overrides:
        if not isinstance(data, dict):
            raise ScenarioError(f"{path}: expected a mapping of sections")
        data = apply_overrides(data, overrides)
    return scenario_from_dict(data, source=str(path))
