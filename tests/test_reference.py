"""The scenario reference (``docs/scenario.md``) is generated from the models and up to date:
every key has a unit and a meaning, and the page lists exactly the keys the models accept."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import typing
from pathlib import Path
from typing import Any

import pytest
from pydantic import BaseModel

from swarmfield.method.planners import PLANNERS
from swarmfield.model import reference
from swarmfield.model.reference import scenario_reference
from swarmfield.model.scenario import Scenario
from swarmfield.model.sections import MAX_UAVS, EscapeSpec, PlannerSpec, Section, SimSettings

ROOT = Path(__file__).parent.parent
PAGE = ROOT / "docs" / "scenario.md"
REGENERATE = "python -m swarmfield.model.reference > docs/scenario.md"


def sections_in(tp: Any, listed: bool = False) -> list[tuple[type[BaseModel], bool]]:
    """The models named anywhere in an annotation, and whether each sits in a list."""
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [(tp, listed)]
    inner = listed or typing.get_origin(tp) is list
    return [found for arg in typing.get_args(tp) for found in sections_in(arg, inner)]


def models(model: type[BaseModel] = Scenario, path: str = "") -> dict[str, type[BaseModel]]:
    """Every section reachable from ``model`` by its path (``obstacles[k].circle``), found
    through ``model_fields`` and the annotations, independently of the reference's own walk."""
    found = {path: model}
    for key, field in model.model_fields.items():
        for inner, listed in sections_in(field.annotation):
            found |= models(inner, f"{path}.{key}{'[k]' * listed}".lstrip("."))
    return found


def tables(page: str) -> dict[str, dict[str, list[str]]]:
    """The page's tables: section path (``""`` for the top level) -> key -> the other cells."""
    out: dict[str, dict[str, list[str]]] = {}
    rows: dict[str, list[str]] = {}
    for line in page.splitlines():
        if line.startswith("## "):
            title = line[3:].strip()
            rows = out.setdefault("" if title == "Top level" else title.strip("`"), {})
        elif line.startswith("| `"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
            rows[cells[0].strip("`")] = cells[1:]
    return out


@pytest.fixture(scope="module")
def page() -> dict[str, dict[str, list[str]]]:
    return tables(scenario_reference())


def test_docs_page_is_the_generated_reference():
    assert PAGE.read_text(encoding="utf-8") == scenario_reference(), (
        f"docs/scenario.md is out of date with the models; regenerate it with `{REGENERATE}`"
    )


def test_every_field_has_a_description_with_a_unit():
    bad = [
        f"{path}.{key}".lstrip(".")
        for path, model in models().items()
        for key, field in model.model_fields.items()
        if not re.fullmatch(r"\[[^\]\s][^\]]*\] \S.*", field.description or "", re.DOTALL)
        or re.search(r":[a-z]+:`", field.description or "")  # Markdown, not reST roles
    ]
    assert not bad, f"fields without a '[unit] meaning' docstring: {bad}"


def test_a_field_without_a_description_is_refused():
    class Bare(Section):
        x: float = 1.0

    with pytest.raises(ValueError, match=r"bare\.x: no description"):
        reference.unit_and_meaning(Bare.model_fields["x"], "bare.x")


def test_the_reference_lists_exactly_the_model_keys(page):
    expected = {path: list(model.model_fields) for path, model in models().items()}
    assert {path: list(rows) for path, rows in page.items()} == expected
    assert {"sim", "obstacles[k].sphere", "obstacles[k].motion", "planner.orca"} <= set(page)


def test_spot_check_types_defaults_and_units(page):
    dt = SimSettings.model_fields["dt"]
    gt = next(m.gt for m in dt.metadata if hasattr(m, "gt"))
    assert page["sim"]["dt"][:3] == [f"number > {gt:g}", f"`{SimSettings().dt!r}`", "s"]
    assert page["sim"]["dt"][1] == "`0.0005`"

    beta = EscapeSpec.model_fields["beta"]
    low, high = (next(getattr(m, k) for m in beta.metadata if hasattr(m, k)) for k in ("gt", "lt"))
    assert page["planner.escape"]["beta"][0] == f"number in ({low:g}, {high:g})"

    detection = page["planner.escape"]["detection"]
    choices = typing.get_args(EscapeSpec.model_fields["detection"].annotation)
    assert detection[0] == "one of " + ", ".join(f"`{c}`" for c in choices)
    assert detection[1] == f"`{EscapeSpec().detection}`"
    assert page["planner.escape"]["theta0"][2] == "deg"
    assert page["planner.escape"]["start_turns"][1] == f"`{EscapeSpec().start_turns}`"

    assert page["uavs"]["start"][:3] == [f"list of 1 to {MAX_UAVS:,} points", "required", "m"]
    v_max = page["uavs"]["v_max"]
    assert v_max[:3] == ["number > 0 or list (one per UAV), or `null`", "`null`", "m/s"]
    assert page["planner"]["h"][:2] == ["number > 0 or list (one per UAV)", f"`{PlannerSpec().h}`"]
    assert page["planner"]["escape"][:2] == ["section", "`{}`"]
    assert page["planner"]["separation"][:2] == ["section or `null`", "`null`"]
    assert page["obstacles[k].polygon"]["vertices"][0] == "list of at least 3 points"
    assert page[""]["seed"][0] == "integer in [0, 2^63)"
    assert page[""]["description"][1] == '`""`'


def test_planner_name_names_every_planner(page):
    meaning = page["planner"]["name"][3]
    assert all(f"``{name}``" in meaning for name in PLANNERS), meaning


def test_module_runs_and_imports_only_the_model():
    done = subprocess.run(
        [sys.executable, "-m", "swarmfield.model.reference"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    assert done.stdout == scenario_reference()
    tree = ast.parse(Path(reference.__file__).read_text(encoding="utf-8"))
    names = [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
    names += [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module]
    for name in names:
        top = name.split(".")[0]
        allowed = top in ("pydantic", "__future__") or top in sys.stdlib_module_names
        assert name.startswith("swarmfield.model") or allowed, name
