"""Reading and writing YAML strictly: the only way swarmfield turns user text into data.

[`parse_yaml`][] reads one document as ``yaml.safe_load`` would, but builds the data from the
parser's events in a single pass and refuses as it reads, each problem one
[`ScenarioError`][swarmfield.errors.ScenarioError] line with the line it is on:

* text that is not UTF-8, or a file over `MAX_FILE_BYTES` (before parsing), or a character
  YAML does not allow;
* a key given twice in one mapping (YAML would keep the last one silently; keys merged in
  with ``<<`` may be overridden), or an anchor given twice;
* nesting deeper than `MAX_DEPTH`, or more than `MAX_NODES` values once anchors and aliases
  are expanded;
* integers of more than `MAX_INT_DIGITS` digits;
* a list longer than the caller's limit for its key path (``limits``: the most UAVs of a
  scenario), at the first item over it;
* tags outside the YAML 1.2 core schema (``!!str``, ``!!int``, ``!!float``, ``!!bool``,
  ``!!null``, ``!!seq``, ``!!map``): no Python objects, sets, binary data or dates.

Scalars are resolved by the YAML 1.2 core schema, not YAML 1.1: ``1:30`` is the text
``"1:30"`` (not 90), ``1e-4`` is a number (1.1 wants ``1.0e-4``), ``010`` is ten, only
``true``/``false`` are booleans and dates stay text.

The events come from libyaml's parser (``yaml.CSafeLoader``, which PyYAML ships with), and
[`dump_yaml`][] writes through libyaml's emitter (``yaml.CSafeDumper``). Only where PyYAML was
built without libyaml are its pure-Python parser and emitter used instead (`LOADER`,
`DUMPER`), over ten times slower: the data and the refusals are the same, but each parser
words a syntax error (and at times places it on a line) its own way, and each emitter quotes
unusual text its own way.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError
from yaml.error import Mark
from yaml.events import (
    DocumentEndEvent,
    DocumentStartEvent,
    Event,
    MappingEndEvent,
    MappingStartEvent,
    ScalarEvent,
    SequenceEndEvent,
    SequenceStartEvent,
    StreamEndEvent,
    StreamStartEvent,
)

from swarmfield.errors import ScenarioError

#: Largest scenario or run-folder YAML file read.
MAX_FILE_BYTES = 4_000_000
#: Deepest nesting of mappings and lists accepted (a scenario needs 4).
MAX_DEPTH = 32
#: Most values (after expanding aliases) one document may hold.
MAX_NODES = 1_000_000
#: Longest integer accepted, in digits.
MAX_INT_DIGITS = 30

#: The parser and the emitter: libyaml's where PyYAML has it, else PyYAML's pure-Python ones.
LOADER, DUMPER = (
    (yaml.CSafeLoader, yaml.CSafeDumper)
    if yaml.__with_libyaml__
    else (yaml.SafeLoader, yaml.SafeDumper)
)

STR, INT, FLOAT, BOOL, NULL, SEQ, MAP, MERGE, VALUE = (
    f"tag:yaml.org,2002:{name}"
    for name in ("str", "int", "float", "bool", "null", "seq", "map", "merge", "value")
)
_INT = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT = re.compile(
    r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
)
_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_NULL = re.compile(r"^(?:~|null|Null|NULL|)$")
_NON_PRINTABLE = yaml.reader.Reader.NON_PRINTABLE


def _implicit() -> dict[str, list[tuple[str, re.Pattern[str]]]]:
    """The tags a plain scalar may resolve to, by its first character, in the order tried:
    those of the YAML 1.2 core schema and, as in PyYAML, ``<<`` (a merge key) and ``=``
    (YAML 1.1's value key, which nothing constructs)."""
    table: dict[str, list[tuple[str, re.Pattern[str]]]] = {}
    for tag, rx, first in (
        (NULL, _NULL, ["~", "n", "N", ""]),
        (MERGE, re.compile(r"^<<$"), ["<"]),
        (VALUE, re.compile(r"^=$"), ["="]),
        (INT, _INT, "-+0123456789"),
        (FLOAT, _FLOAT, "-+.0123456789"),
        (BOOL, _BOOL, "tTfF"),
    ):
        for char in first:
            table.setdefault(char, []).append((tag, rx))
    return table


_IMPLICIT = _implicit()


def _resolve(text: str) -> str:
    """The tag of a plain scalar."""
    for tag, rx in _IMPLICIT.get(text[:1], ()):
        if rx.match(text):
            return tag
    return STR


def _error(problem: str, mark: Mark) -> ConstructorError:
    """A refusal at ``mark``, which [`parse_yaml`][] reports as one line."""
    return ConstructorError(None, None, problem, mark)


def _no_constructor(tag: str, mark: Mark) -> ConstructorError:
    return _error(f"could not determine a constructor for the tag {tag!r}", mark)


def _int(text: str, mark: Mark) -> int:
    """YAML 1.2 integers: decimal, ``0o`` octal, ``0x`` hex; at most `MAX_INT_DIGITS` digits."""
    if len(text) > MAX_INT_DIGITS + 2:
        raise _error(f"integer of {len(text)} digits is too long", mark)
    if not _INT.match(text):
        raise _error(f"{text!r} is not an integer", mark)
    if text[:2] in ("0o", "0x"):
        return int(text[2:], 8 if text[1] == "o" else 16)
    return int(text, 10)


def _float(text: str, mark: Mark) -> float:
    """YAML 1.2 floats, ``.inf`` and ``.nan`` included (validation refuses those)."""
    if not _FLOAT.match(text):
        raise _error(f"{text!r} is not a number", mark)
    return float(text.lower().replace(".inf", "inf").replace(".nan", "nan"))


def _bool(text: str, mark: Mark) -> bool:
    if not _BOOL.match(text):
        raise _error(f"{text!r} is not true or false", mark)
    return text[0] in "tT"


def _null(text: str, mark: Mark) -> None:
    if not _NULL.match(text):
        raise _error(f"{text!r} is not null", mark)


_SCALARS: dict[str, Callable[[str, Mark], Any]] = {
    STR: lambda text, mark: text, INT: _int, FLOAT: _float, BOOL: _bool, NULL: _null
}  # fmt: skip
#: Stand-ins: no key read yet, a merge key ``<<``, a plain scalar not seen before.
_NO_KEY, _MERGE, _UNSEEN = object(), object(), object()


def _scalar(event: ScalarEvent) -> Any:
    """The value of a scalar, or `_MERGE` for ``<<``."""
    text, tag = event.value, event.tag
    if tag is None or tag == "!":
        tag = _resolve(text) if event.implicit[0] else STR
    if tag == MERGE:
        return _MERGE
    convert = _SCALARS.get(tag)
    if convert is None:
        raise _no_constructor(tag, event.start_mark)
    return convert(text, event.start_mark)


class _Open:
    """A list or mapping being read, and what is known of it so far."""

    __slots__ = ("anchor", "height", "key", "limit", "merges", "path", "start_mark", "value",
                 "values")  # fmt: skip

    def __init__(self, value: list | dict, event: Event, path: tuple | None) -> None:
        self.value = value
        self.start_mark = event.start_mark
        self.anchor = event.anchor
        self.path = path  # the keys from the top, while only mappings lead here
        self.limit: int | None = None  # the most items of a list
        self.values = 1  # values inside, itself included, aliases expanded
        self.height = 1  # levels of nesting, itself included
        self.key: Any = _NO_KEY  # a mapping's key waiting for its value
        self.merges: list[dict] = []  # a mapping's merged mappings, the last one winning


def _build(next_event: Callable[[], Event], limits: Mapping[tuple, int]) -> Any:
    """The document of an event stream, refusing as it goes (see the module docstring)."""
    next_event()  # the stream's start
    if type(next_event()) is StreamEndEvent:
        return None
    anchors: dict[str, tuple[Any, int | None, int]] = {}  # value, values (None: open), height
    plain: dict[str, Any] = {}  # the value of each plain scalar text met
    stack: list[_Open] = []
    total = 0  # values read so far, aliases expanded
    while True:
        at = event = next_event()  # ``at``: where the value read starts
        kind = type(event)
        if kind is ScalarEvent:
            untagged = event.tag is None and event.implicit[0]
            value = plain.get(event.value, _UNSEEN) if untagged else _UNSEEN
            if value is _UNSEEN:
                value = _scalar(event)
                if value is _MERGE:
                    if stack and stack[-1].key is _NO_KEY and type(stack[-1].value) is dict:
                        stack[-1].key = _MERGE
                        continue
                    raise _no_constructor(MERGE, event.start_mark)
                if untagged:
                    plain[event.value] = value
            values, height = 1, 0
            if event.anchor is not None:
                _anchor(anchors, event, (value, 1, 0))
        elif kind is SequenceStartEvent or kind is MappingStartEvent:
            sequence = kind is SequenceStartEvent
            if event.tag not in (None, "!", SEQ if sequence else MAP):
                raise _no_constructor(event.tag, event.start_mark)
            if len(stack) == MAX_DEPTH:
                raise _error(f"nested more than {MAX_DEPTH} levels deep", event.start_mark)
            frame = _Open([] if sequence else {}, event, _path(stack) if limits else None)
            if sequence and frame.path is not None:
                frame.limit = limits.get(frame.path)
            if event.anchor is not None:
                _anchor(anchors, event, (frame.value, None, 0))
            stack.append(frame)
            total += 1
            if total > MAX_NODES:
                raise _too_many(event.start_mark)
            continue
        elif kind is SequenceEndEvent or kind is MappingEndEvent:
            at = done = stack.pop()
            value, values, height = done.value, done.values, done.height
            if done.merges:
                merged = {k: v for other in done.merges for k, v in other.items()}
                merged.update(value)
                value.clear()
                value.update(merged)
            if done.anchor is not None:
                anchors[done.anchor] = (value, values, height)
        else:  # an alias
            if event.anchor not in anchors:
                raise _error(f"found undefined alias {event.anchor!r}", event.start_mark)
            value, values, height = anchors[event.anchor]
            if values is None or len(stack) + height > MAX_DEPTH:
                raise _error(f"nested more than {MAX_DEPTH} levels deep", event.start_mark)
        if not stack:
            return _single(next_event, value)
        parent = stack[-1]
        container = parent.value
        if type(container) is list:
            if len(container) == parent.limit:
                where = ".".join(map(str, parent.path))
                raise _error(f"{where}: more than {parent.limit:,} items", at.start_mark)
            container.append(value)
        elif parent.key is _NO_KEY:
            try:
                given = value in container
            except TypeError:
                raise _error("a mapping key must be a plain value", at.start_mark) from None
            if given:
                raise _error(f"key {value!r} given twice", at.start_mark)
            parent.key = value
            continue
        else:
            if parent.key is _MERGE:
                parent.merges += _merged(value, at.start_mark)
            else:
                container[parent.key] = value
            parent.key = _NO_KEY
        if at is event:  # a list or mapping counted itself as it opened, its items as read
            total += values
            if total > MAX_NODES:
                raise _too_many(event.start_mark)
        parent.values += values
        if height >= parent.height:
            parent.height = height + 1


def _anchor(anchors: dict, event: Event, entry: tuple) -> None:
    if event.anchor in anchors:
        raise _error(f"anchor {event.anchor!r} given twice", event.start_mark)
    anchors[event.anchor] = entry


def _path(stack: list[_Open]) -> tuple | None:
    """The keys from the top to what opens now, while only mappings lead there."""
    if not stack:
        return ()
    parent = stack[-1]
    if parent.path is None or type(parent.value) is not dict or parent.key in (_NO_KEY, _MERGE):
        return None
    return (*parent.path, parent.key)


def _merged(value: Any, mark: Mark) -> list[dict]:
    """The mappings a merge key's value brings in, the one that wins last."""
    if type(value) is dict:
        return [value]
    if type(value) is not list:
        raise _error("expected a mapping or list of mappings for merging, but found scalar", mark)
    for item in value:
        if type(item) is not dict:
            found = "sequence" if type(item) is list else "scalar"
            raise _error(f"expected a mapping for merging, but found {found}", mark)
    return value[::-1]


def _single(next_event: Callable[[], Event], value: Any) -> Any:
    """``value``, once the stream is seen to hold no other document."""
    next_event()  # the document's end
    event = next_event()
    if type(event) is not StreamEndEvent:
        raise ComposerError(None, None, "but found another document", event.start_mark)
    return value


def _too_many(mark: Mark) -> ConstructorError:
    return _error(f"more than {MAX_NODES:,} values (aliases expanded)", mark)


def parse_yaml(text: str, where: str, limits: Mapping[tuple, int] | None = None) -> Any:
    """Parse one YAML document strictly (see the module docstring).

    Parameters
    ----------
    text
        The document.
    where
        What the text is (a file name), to begin every error with.
    limits
        The most items the list at a key path may hold (``{("uavs", "start"): 100_000}``);
        reading stops at the first item over.

    Raises
    ------
    ScenarioError
        ``"<where>: line N: <problem>"``.
    """
    bad = _NON_PRINTABLE.search(text)
    if bad:
        line = text.count("\n", 0, bad.start()) + 1
        raise ScenarioError(
            f"{where}: line {line}: special characters are not allowed (#x{ord(bad.group()):04x})"
        )
    parser = LOADER(text)
    try:
        return _build(parser.get_event, limits or {})
    except yaml.YAMLError as err:
        mark, line = getattr(err, "problem_mark", None), ""
        if mark is not None:  # libyaml ends a text without a final newline on a line of its own
            last = text.count("\n")
            line = f" line {min(mark.line, last) + 1}:"
        problem = getattr(err, "problem", None) or getattr(err, "reason", None) or "invalid YAML"
        if problem == "exceeded maximum nesting depth":  # libyaml's scanner: 1,000 levels
            problem = f"nested more than {MAX_DEPTH} levels deep"
        raise ScenarioError(f"{where}:{line} {problem}") from None
    finally:
        parser.dispose()


def read_yaml(path: str | Path, limits: Mapping[tuple, int] | None = None) -> Any:
    """Read a YAML file strictly ([`parse_yaml`][], with its ``limits``); a missing,
    oversized, non-UTF-8 or malformed file is a [`ScenarioError`][] naming the file."""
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
    return parse_yaml(text, str(path), limits)


def check_size(data: Any, where: str) -> None:
    """Refuse data nested deeper than `MAX_DEPTH` or holding more than
    `MAX_NODES` values (shared sub-lists count every time they appear)."""
    level, count, depth = [data], 1, 0
    while level:
        inner: list = []
        for value in level:
            if isinstance(value, (dict, list, tuple)):
                if depth >= MAX_DEPTH:
                    raise ScenarioError(f"{where}: nested more than {MAX_DEPTH} levels deep")
                inner.extend(value.values() if isinstance(value, dict) else value)
                if count + len(inner) > MAX_NODES:
                    raise ScenarioError(
                        f"{where}: more than {MAX_NODES:,} values (aliases expanded)"
                    )
        level, count, depth = inner, count + len(inner), depth + 1


def _float_text(value: float) -> str:
    """A float as PyYAML's representer writes it (``1.0e-05``, ``.inf``, ``.nan``)."""
    if math.isnan(value):
        return ".nan"
    if math.isinf(value):
        return ".inf" if value > 0 else "-.inf"
    text = repr(value).lower()
    return text.replace("e", ".0e", 1) if "." not in text and "e" in text else text


#: Line breaks of YAML 1.1 that PyYAML's emitter leaves in single-quoted text, where they read
#: back as spaces; text holding one is written double-quoted, escaped.
_BREAKS = re.compile("[\x85\u2028\u2029]")
#: How each type of scalar other than text is written: its tag and its text.
_WRITE: dict[type, tuple[str, Callable[[Any], str]]] = {
    bool: (BOOL, lambda value: "true" if value else "false"),
    int: (INT, str),
    float: (FLOAT, _float_text),
    type(None): (NULL, lambda value: "null"),
}


def _emit(emit: Callable[[Event], None], value: Any, flow: bool) -> None:
    """The events of ``value``: mappings in block style unless inside a flow list, lists in
    flow style unless they hold a mapping."""
    kind = type(value)
    if kind is dict:
        emit(MappingStartEvent(None, MAP, True, flow_style=flow))
        for key, item in value.items():
            _emit(emit, key, flow)
            _emit(emit, item, flow)
        emit(MappingEndEvent())
    elif kind is list:
        flow = flow or not any(type(item) is dict for item in value)
        emit(SequenceStartEvent(None, SEQ, True, flow_style=flow))
        for item in value:
            _emit(emit, item, flow)
        emit(SequenceEndEvent())
    elif kind is str:  # plain where it reads back as text, else quoted (escaped: see _BREAKS)
        style = '"' if _BREAKS.search(value) else None
        emit(ScalarEvent(None, STR, (_resolve(value) == STR, True), value, style=style))
    elif kind in _WRITE:
        tag, text = _WRITE[kind]
        emit(ScalarEvent(None, tag, (True, False), text(value)))
    else:
        raise yaml.representer.RepresenterError("cannot represent an object", value)


def dump_yaml(data: Any) -> str:
    """YAML text that [`parse_yaml`][] reads back as ``data`` (keys in the given order).

    Mappings are written in block style and lists that hold no mapping in flow style
    (``start: [[1.0, 11.0], [1.0, 16.0]]``), as in the shipped scenarios. ``data`` holds
    mappings, lists, text, numbers, booleans and ``None`` only (a list met twice is written
    twice, not as an alias).
    """
    stream = io.StringIO()
    emitter = DUMPER(stream, allow_unicode=True)
    emitter.emit(StreamStartEvent())
    emitter.emit(DocumentStartEvent())
    _emit(emitter.emit, data, False)
    emitter.emit(DocumentEndEvent())
    emitter.emit(StreamEndEvent())
    return stream.getvalue()
