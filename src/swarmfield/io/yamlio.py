"""Reading YAML strictly: the only way swarmfield turns user text into data.

[`parse_yaml`][] is ``yaml.safe_load`` (no Python tags) with these refusals, each raised as
one [`ScenarioError`][swarmfield.errors.ScenarioError] line:

* text that is not UTF-8, or a file over `MAX_FILE_BYTES`;
* a key given twice in one mapping (YAML would keep the last one silently);
* nesting deeper than `MAX_DEPTH`, or more than `MAX_NODES` values once anchors
  and aliases are expanded;
* integers of more than `MAX_INT_DIGITS` digits.

Scalars are resolved by the YAML 1.2 core schema, not YAML 1.1: ``1:30`` is the text
``"1:30"`` (not 90), ``1e-4`` is a number (1.1 wants ``1.0e-4``), ``010`` is ten, only
``true``/``false`` are booleans and dates stay text.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, ClassVar

import yaml

from swarmfield.errors import ScenarioError

#: Largest scenario or run-folder YAML file read.
MAX_FILE_BYTES = 4_000_000
#: Deepest nesting of mappings and lists accepted (a scenario needs 4).
MAX_DEPTH = 32
#: Most values (after expanding aliases) one document may hold.
MAX_NODES = 1_000_000
#: Longest integer accepted, in digits.
MAX_INT_DIGITS = 30

_INT = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT = re.compile(
    r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
)
_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_DROPPED = {"tag:yaml.org,2002:int", "tag:yaml.org,2002:float", "tag:yaml.org,2002:bool",
            "tag:yaml.org,2002:timestamp"}  # fmt: skip


class StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with YAML 1.2 core scalars and duplicate keys refused."""

    yaml_implicit_resolvers: ClassVar[dict] = {
        first: [(tag, rx) for tag, rx in resolvers if tag not in _DROPPED]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        """Build a mapping, refusing a key given twice (merge keys ``<<`` may override)."""
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:
                raise yaml.constructor.ConstructorError(
                    None, None, "a mapping key must be a plain value", key_node.start_mark
                ) from None
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} given twice", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node: yaml.ScalarNode) -> int:
        """YAML 1.2 integers: decimal, ``0o`` octal, ``0x`` hex; at most
        `MAX_INT_DIGITS` digits."""
        text = self.construct_scalar(node)
        if len(text) > MAX_INT_DIGITS + 2:
            raise yaml.constructor.ConstructorError(
                None, None, f"integer of {len(text)} digits is too long", node.start_mark
            )
        if text[:2] in ("0o", "0x"):
            return int(text[2:], 8 if text[1] == "o" else 16)
        return int(text, 10)

    def construct_yaml_float(self, node: yaml.ScalarNode) -> float:
        """YAML 1.2 floats, ``.inf`` and ``.nan`` included (validation refuses those)."""
        text = self.construct_scalar(node).lower()
        return float(text.replace(".inf", "inf").replace(".nan", "nan"))


StrictLoader.add_implicit_resolver("tag:yaml.org,2002:int", _INT, list("-+0123456789"))
StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+.0123456789"))
StrictLoader.add_implicit_resolver("tag:yaml.org,2002:bool", _BOOL, list("tTfF"))
StrictLoader.add_constructor("tag:yaml.org,2002:int", StrictLoader.construct_yaml_int)
StrictLoader.add_constructor("tag:yaml.org,2002:float", StrictLoader.construct_yaml_float)


class StrictDumper(yaml.SafeDumper):
    """``yaml.SafeDumper`` that quotes text by the same rules [`StrictLoader`][] reads."""

    yaml_implicit_resolvers: ClassVar[dict] = StrictLoader.yaml_implicit_resolvers


def dump_yaml(data: Any) -> str:
    """YAML text that [`parse_yaml`][] reads back as ``data`` (keys in the given order)."""
    return yaml.dump(data, Dumper=StrictDumper, sort_keys=False, allow_unicode=True)


def _check_depth(text: str) -> None:
    """Refuse nesting beyond `MAX_DEPTH` before the (recursive) composer sees it."""
    depth = 0
    for event in yaml.parse(text, Loader=StrictLoader):
        if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                line = event.start_mark.line + 1
                raise ScenarioError(f"line {line}: nested more than {MAX_DEPTH} levels deep")
        elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
            depth -= 1


def check_size(data: Any, where: str) -> None:
    """Refuse data nested deeper than `MAX_DEPTH` or holding more than
    `MAX_NODES` values (shared sub-lists count every time they appear)."""
    stack = [(data, 0)]
    count = 0
    while stack:
        value, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            raise ScenarioError(f"{where}: more than {MAX_NODES:,} values (aliases expanded)")
        if isinstance(value, (dict, list, tuple)):
            if depth >= MAX_DEPTH:
                raise ScenarioError(f"{where}: nested more than {MAX_DEPTH} levels deep")
            items = value.values() if isinstance(value, dict) else value
            stack.extend((item, depth + 1) for item in items)


def parse_yaml(text: str, where: str) -> Any:
    """Parse one YAML document strictly (see the module docstring).

    Raises
    ------
    ScenarioError
        ``"<where>: line N: <problem>"``.
    """
    try:
        _check_depth(text)
        data = yaml.load(text, Loader=StrictLoader)  # a SafeLoader: no Python tags
    except ScenarioError as err:
        raise ScenarioError(f"{where}: {err}") from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f" line {mark.line + 1}:" if mark is not None else ""
        problem = getattr(err, "problem", None) or getattr(err, "reason", None) or "invalid YAML"
        raise ScenarioError(f"{where}:{line} {problem}") from None
    check_size(data, where)
    return data


def read_yaml(path: str | Path) -> Any:
    """Read a YAML file strictly; a missing, oversized, non-UTF-8 or malformed file is a
    [`ScenarioError`][] naming the file."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as err:
        raise ScenarioError(f"{path}: cannot read ({err.strerror or err})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError(f"{path}: larger than {MAX_FILE_BYTES:,} bytes; not a scenario")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(
            f"{path}: not UTF-8 text (byte 0x{raw[err.start]:02x} at offset {err.start})"
        ) from None
    return parse_yaml(text, str(path))
