"""The scenario-file reference, generated from the pydantic models so it cannot go stale.

Every key of every section is read from `Scenario` and the sections it nests: its type and
limits from the annotation, its default from the field, and its unit and meaning from the
field's docstring, which begins with the unit in brackets (``[s]``, ``[m]``, ``[-]`` ...).
``docs/scenario.md`` is this page; regenerate it with
``python -m swarmfield.model.reference > docs/scenario.md``.
"""

from __future__ import annotations

import inspect
import json
import re
import sys
import types
import typing
from collections.abc import Iterator
from typing import Any

from pydantic import BaseModel
from pydantic.fields import FieldInfo

from swarmfield.model import sections
from swarmfield.model.scenario import Scenario

#: A field description: the unit in brackets, then the meaning.
UNIT = re.compile(r"\[([^\]]+)\]\s+(.+)", re.DOTALL)
#: Bounds every number has (the caps of `swarmfield.model.sections`), left out of the tables.
CAPS = (sections.MAX_MAGNITUDE, sections.MAX_COORDINATE)
INTRO = f"""\
# Scenario reference

Every key of a scenario file, generated from the models of `swarmfield.model.sections` and
`swarmfield.model.scenario` (`python -m swarmfield.model.reference > docs/scenario.md`). A key
left out takes its default; any other key is refused with a "did you mean" hint. The checks
across keys (one dimension for all points, one value or one per UAV, a connected graph, starts
clear of the obstacles, the caps on run size) are in the [user guide](guide.md), the equations
in [the paper's equations](equations.md), the escape settings in [escaping traps](escape.md).

Units: lengths in metres (the paper's scene units), times in seconds, angles in degrees; `-` is
a dimensionless number, a text or a choice. Types are strict (no text or boolean for a number,
no number for a text) and numbers finite, at most {int(sections.MAX_MAGNITUDE):,} in magnitude
({int(sections.MAX_COORDINATE):,} for a coordinate; the type column leaves these caps out). A
key "one per UAV" takes one value for all or a list of one per UAV, in the order of `uavs.start`.
"""


def _split(tp: Any) -> tuple[Any, list[Any]]:
    """``tp`` without its ``Annotated`` layer, and that layer's constraints (flattened)."""
    meta: list[Any] = []
    if typing.get_origin(tp) is typing.Annotated:
        for m in tp.__metadata__:
            meta.extend(m.metadata if isinstance(m, FieldInfo) else [m])
        tp = typing.get_args(tp)[0]
    return tp, meta


def _bound(meta: list[Any], name: str) -> Any:
    """The constraint ``name`` (``gt``, ``min_length`` ...) in ``meta``, or ``None``."""
    return next((getattr(m, name) for m in meta if getattr(m, name, None) is not None), None)


def _num(value: float) -> str:
    """A bound as text: ``2^63`` for a large power of two, ``1e+09`` style for caps."""
    if isinstance(value, int) and value >= 2**32 and value & (value - 1) == 0:
        return f"2^{value.bit_length() - 1}"
    return f"{value:g}"


def _number(word: str, meta: list[Any]) -> str:
    """``number``/``integer`` with its bounds, the caps left out: ``number in (0, 1)``."""
    low, high = (
        [(k, v) for k in keys if (v := _bound(meta, k)) is not None and abs(v) not in CAPS]
        for keys in (("gt", "ge"), ("lt", "le"))
    )
    if low and high:
        (a, x), (b, y) = low[0], high[0]
        opens, closes = "[" if a == "ge" else "(", "]" if b == "le" else ")"
        return f"{word} in {opens}{_num(x)}, {_num(y)}{closes}"
    signs = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
    return " ".join([word, *(f"{signs[k]} {_num(v)}" for k, v in low + high)])


def _count(meta: list[Any]) -> str:
    """A list's length constraint as words: ``2``, ``2 or 3``, ``1 to 8``, ``at least 3``."""
    a, b = _bound(meta, "min_length"), _bound(meta, "max_length")
    if a is not None and b is not None:
        return f"{a:,} " if a == b else f"{a:,} or {b:,} " if b == a + 1 else f"{a:,} to {b:,} "
    return f"at least {a:,} " if a else (f"at most {b:,} " if b else "")


def _is_point(tp: Any, meta: list[Any]) -> bool:
    """A list of 2 or 3 coordinates."""
    item, item_meta = _split(typing.get_args(tp)[0])
    bounds = {abs(_bound(item_meta, k) or 0) for k in ("ge", "le")}
    sizes = (_bound(meta, "min_length"), _bound(meta, "max_length"))
    return item is float and bounds == {sections.MAX_COORDINATE} and sizes == (2, 3)


def type_text(tp: Any, meta: list[Any] | None = None) -> str:
    """The type cell of a field, such as ``number > 0``, ``list of points`` or ``one of ...``.

    Parameters
    ----------
    tp
        The field's annotation (``FieldInfo.annotation``).
    meta
        Its top-level constraints (``FieldInfo.metadata``).
    """
    tp, more = _split(tp)
    meta = [*(meta or []), *more]
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        inner = type_text(rest[0], meta) if len(rest) == 1 else " or ".join(map(type_text, rest))
        return f"{inner}{',' if ' or ' in inner else ''} or `null`"
    if any(getattr(m, "func", None) is sections._as_list for m in meta):
        return f"{type_text(args[0])} or list (one per UAV)"
    if origin is list:
        if _is_point(tp, meta):
            return "point"
        item = type_text(args[0])
        first, _, rest = item.partition(" ")  # number > 0 -> numbers > 0
        return f"list of {_count(meta)}{first}s {rest}".strip()
    if origin is typing.Literal:
        return "one of " + ", ".join(f"`{a}`" for a in args)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return "section"
    if tp is bool:
        return "`true` or `false`"
    if tp in (int, float):
        return _number("integer" if tp is int else "number", meta)
    return {str: "text"}.get(tp, str(tp))


def yaml_text(value: Any) -> str:
    """``value`` as YAML would show it in flow style: ``null``, ``true``, ``[0.0, 45.0]``."""
    if value is None or isinstance(value, bool):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(map(yaml_text, value)) + "]"
    if isinstance(value, str):
        return value if re.fullmatch(r"[A-Za-z][\w.-]*", value) else json.dumps(value)
    return repr(value)


def default_text(field: FieldInfo) -> str:
    """The default cell: the default as YAML in a code span, or ``required``."""
    if field.is_required():
        return "required"
    factory = field.default_factory
    if isinstance(factory, type) and issubclass(factory, BaseModel):
        return "`{}`"  # a section of defaults, listed in its own table
    return f"`{yaml_text(factory() if factory else field.default)}`"  # type: ignore[call-arg]


def unit_and_meaning(field: FieldInfo, where: str) -> tuple[str, str]:
    """The unit and the meaning of a field's description ``"[unit] meaning"``.

    Raises
    ------
    ValueError
        When the field has no description or it does not begin with a unit in brackets.
    """
    found = UNIT.fullmatch(field.description or "")
    if found is None:
        raise ValueError(f"{where}: no description beginning with a [unit] (write a docstring)")
    return found[1], " ".join(found[2].split())


def section_models(
    model: type[BaseModel] = Scenario, path: str = ""
) -> Iterator[tuple[str, type[BaseModel]]]:
    """``(path, model)`` for ``model`` and every section nested in it, depth first; a list
    of sections is ``key[k]``, the top level is ``""``."""
    yield path, model
    for key, field in model.model_fields.items():
        tp, suffix = _split(field.annotation)[0], ""
        if typing.get_origin(tp) in (typing.Union, types.UnionType):
            tp = next(a for a in typing.get_args(tp) if a is not type(None))
        if typing.get_origin(tp) is list:
            tp, suffix = _split(typing.get_args(tp)[0])[0], "[k]"
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            yield from section_models(tp, f"{path}.{key}{suffix}".lstrip("."))


def _summary(model: type[BaseModel]) -> str:
    """The first paragraph of a model's docstring on one line, with its reST roles and
    cross-references (``[`x`][]``) as plain code spans."""
    first = " ".join(inspect.cleandoc(model.__doc__ or "").split("\n\n")[0].split())
    return re.sub(r"\[(`[^`]+`)\]\[[^\]]*\]", r"\1", re.sub(r":[a-z]+:`~?([^`]+)`", r"`\1`", first))


def _table(path: str, model: type[BaseModel]) -> str:
    rows = ["| key | type | default | unit | meaning |", "|---|---|---|---|---|"]
    for key, field in model.model_fields.items():
        unit, meaning = unit_and_meaning(field, f"{path}.{key}".lstrip("."))
        cells = (f"`{key}`", type_text(field.annotation, field.metadata), default_text(field),
                 unit, meaning)  # fmt: skip
        rows.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    title = f"`{path}`" if path else "Top level"
    return f"## {title}\n\n{_summary(model)}\n\n" + "\n".join(rows) + "\n"


def scenario_reference() -> str:
    """The scenario reference as a Markdown page: an introduction, then one table per section
    (key, type, default, unit, meaning), the top level first.

    Raises
    ------
    ValueError
        When a field has no description with a unit in brackets.
    """
    return "\n".join([INTRO, *(_table(p, m) for p, m in section_models())])


if __name__ == "__main__":
    sys.stdout.write(scenario_reference())
