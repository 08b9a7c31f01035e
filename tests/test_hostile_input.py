"""Hostile input: every malformed file, value or override is one ScenarioError line, never
another exception, a hang or a silent reinterpretation."""

from __future__ import annotations

import copy
import itertools
import tracemalloc

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import PAPER_41, SCENARIOS
from swarmfield.engine.simulate import simulate
from swarmfield.errors import ScenarioError
from swarmfield.io import yamlio
from swarmfield.io.yamlio import MAX_DEPTH, dump_yaml, parse_yaml, read_yaml
from swarmfield.model.scenario import apply_overrides, load_scenario, scenario_from_dict
from swarmfield.model.sections import MAX_STEPS, MAX_UAVS

GROUP1 = SCENARIOS / "paper-4.1-group1.yaml"


@pytest.mark.parametrize(
    ("raw", "expected"),
    [
        (b"name: caf\xe9\n", "not UTF-8 text (byte 0xe9 at offset 9)"),
        (b"\x1f\x8b\x08\x00\x00", "not UTF-8 text (byte 0x8b at offset 1)"),
        ("name: x\n".encode("utf-16"), "not UTF-8 text (byte 0xff at offset 0)"),
        (b"name: a\x00b\n", "special characters are not allowed"),
        (b"a: " + b"[" * 1000 + b"]" * 1000, f"nested more than {MAX_DEPTH} levels deep"),
        (b"seed: " + b"9" * 5000, "integer of 5000 digits is too long"),
        (b"sim: {dt: 1}\nsim: {dt: 2}\n", "line 2: key 'sim' given twice"),
        (b"x: !!python/object/apply:os.system [ls]", "could not determine a constructor"),
    ],
)
def test_unreadable_files_are_one_line_errors(tmp_path, raw, expected):
    path = tmp_path / "bad.yaml"
    path.write_bytes(raw)
    with pytest.raises(ScenarioError) as err:
        read_yaml(path)
    assert expected in str(err.value) and "\n" not in str(err.value)
    assert str(err.value).startswith(str(path))


def test_an_alias_bomb_is_refused_not_expanded():
    levels = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    levels += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 9)]
    with pytest.raises(ScenarioError, match="more than 1,000,000 values"):
        parse_yaml("\n".join(levels), "bomb.yaml")


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("1:30", "1:30"),  # YAML 1.1 would read 90
        ("1e-4", 1e-4),  # YAML 1.1 would read the text "1e-4"
        ("010", 10),  # YAML 1.1 would read octal 8
        ("yes", "yes"),
        ("2026-12-14", "2026-12-14"),
        ("0x1f", 31),
        ("-.inf", -np.inf),
    ],
)
def test_scalars_follow_yaml_1_2(text, value):
    assert parse_yaml(f"v: {text}", "f") == {"v": value}


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("sim.t_max=true", "sim.t_max: Input should be a valid number (got True)"),
        ('sim.t_max="1.5"', "sim.t_max: Input should be a valid number (got '1.5')"),
        ("sim.t_max=1:30", "sim.t_max: Input should be a valid number (got '1:30')"),
        ("seed=-1", "seed: Input should be greater than or equal to 0"),
        ("seed=1.0", "seed: Input should be a valid integer"),
        ("name=12", "name: Input should be a valid string (got 12)"),
        ("sim.dt=5", "sim.dt: 5 is longer than sim.t_max (3)"),
        ("sim.dt=5e-324", "sim: t_max / dt = inf steps, over the limit of 2,000,000"),
        ("sim.dt=1e-7", "sim: t_max / dt = 3e+07 steps, over the limit of 2,000,000"),
        ("uavs.start.²=[1, 2]", "uavs.start.² is not an index of the list"),
        ("uavs.start.\u0661=[1, 2]", "uavs.start.\u0661 is not an index of the list"),
        ("planner.escape.lookahead=1e9", "lookahead / step = 3.33e+09 steps"),
    ],
)
def test_values_are_strict(override, expected):
    with pytest.raises(ScenarioError) as err:
        load_scenario(GROUP1, [override])
    assert expected in str(err.value), str(err.value)


def test_a_stall_window_is_capped_only_where_an_escape_keeps_one():
    window = "planner.escape.window=1e4"
    with pytest.raises(ScenarioError, match=r"planner.escape.window: 2e\+07 steps of sim.dt x 5"):
        load_scenario(GROUP1, ["planner.name=dsa-aapf", window])
    assert load_scenario(GROUP1, [window]).planner.name == "aapf"  # no escape, no window


def test_the_step_cap_names_the_numbers_and_the_fix():
    with pytest.raises(ScenarioError, match=r"raise sim\.dt or lower sim\.t_max"):
        load_scenario(GROUP1, [f"sim.t_max={2 * MAX_STEPS * 5e-4}"])


def test_recording_is_capped_and_record_every_lifts_it():
    sets = ["sim.dt=1e-6", "sim.t_max=1.5"]
    with pytest.raises(ScenarioError, match=r"sim\.record_every: .* set it to 2 or more"):
        load_scenario(GROUP1, sets)
    assert load_scenario(GROUP1, [*sets, "sim.record_every=2"]).sim.record_every == 2


def _polygon_world(vertices):
    data = copy.deepcopy(PAPER_41)
    data["obstacles"] = [{"polygon": {"vertices": vertices}}]
    return data


@pytest.mark.parametrize(
    ("vertices", "expected"),
    [
        (
            [[20, 5], [30, 5], [30, 8], [20, 8], [20, 5]],
            "obstacles[0].polygon.vertices[4]: repeats vertices[0] [20.0, 5.0]",
        ),
        (
            [[20, 5], [25, 5], [30, 5], [30, 8], [20, 8]],
            "obstacles[0].polygon.vertices[1]: [25.0, 5.0] is on the straight line",
        ),
        ([[20, 5], [30, 5], [40, 5]], "is on the straight line"),
    ],
)
def test_degenerate_polygons_are_refused(vertices, expected):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_polygon_world(vertices))
    assert expected in str(err.value)


def test_a_start_inside_a_polygon_is_refused():
    with pytest.raises(ScenarioError, match=r"uavs.start\[0\] \(UAV 1\).*inside obstacles\[0\]"):
        scenario_from_dict(_polygon_world([[0, 9], [3, 9], [3, 13], [0, 13]]))


def test_too_many_uavs_or_pairs_are_refused():
    data = copy.deepcopy(PAPER_41)
    data["uavs"]["start"] = [[float(i), -5.0] for i in range(100_001)]
    with pytest.raises(ScenarioError, match=r"uavs\.start: List should have at most 100000 items"):
        scenario_from_dict(data)
    n = 5000
    data = copy.deepcopy(PAPER_41)
    data["uavs"] = {"start": [[float(i % 50), -5.0 - i // 50] for i in range(n)]}
    data["formation"] = {"goal": [50, 11], "edges": [[i, i + 1] for i in range(1, n)]}
    data["planner"].update(h=[1.0], tau=[1.0])
    data["sim"]["t_max"] = 0.05
    square = [[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]
    data["obstacles"] = [
        {"polygon": {"vertices": [[60.0 + i % 20 + x, 20.0 + i // 20 + y] for x, y in square]}}
        for i in range(101)
    ]
    with pytest.raises(ScenarioError, match=r"5000 UAVs x 404 polygon edges .* over the limit"):
        scenario_from_dict(data)


def test_a_culled_query_with_too_many_contacts_stops_with_an_error(monkeypatch):
    """Circles are culled, so their count is not capped; a reach that takes in too many
    pairs is refused before their memory is spent."""
    from swarmfield.model import geometry

    monkeypatch.setattr(geometry, "MAX_CONTACTS", 1000)
    world = geometry.World([geometry.Circles(np.zeros((50, 2)) + 0.5, np.full(50, 0.1))], 2)
    X = np.zeros((100, 2)) + 5.0
    assert world.query(X, 1.0).uav.size == 0
    with pytest.raises(ScenarioError, match=r"planner.rho0: 5,000 UAV-obstacle pairs .*1,000"):
        world.query(X, 10.0)


# --- property-based: random damage to a real scenario -----------------------------------

#: The 4.1 scenario cut short, so that every accepted mutation can also be run.
SHORT = apply_overrides(PAPER_41, ["sim.t_max=0.01", "sim.dt=1e-3"])

hostile = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    st.lists(st.lists(st.integers(-3, 60), max_size=3), max_size=6),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
)


def _leaves(node, path=()):
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _leaves(value, (*path, i))
    yield path


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_any_damaged_scenario_is_a_scenario_error_or_runs(data):
    scenario = copy.deepcopy(SHORT)
    paths = [p for p in _leaves(scenario) if p]
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(paths))
        node = scenario
        for part in path[:-1]:  # an earlier mutation may have replaced part of the path
            try:
                node = node[part]
            except (KeyError, IndexError, TypeError):
                node = None
                break
        last = path[-1]
        if isinstance(node, dict) or (
            isinstance(node, list) and isinstance(last, int) and last < len(node)
        ):
            node[last] = data.draw(hostile)
    try:
        sc = scenario_from_dict(scenario)
    except ScenarioError as err:
        assert "\n" not in str(err)
        return
    result = simulate(sc)
    assert result.status.value in {"goal_reached", "stalled", "timeout", "collision", "diverged"}
    assert np.isfinite(result.t).all()


@settings(max_examples=150, deadline=None)
@given(key=st.text(max_size=20), value=st.text(max_size=20))
def test_any_override_is_a_scenario_error_or_valid(key, value):
    try:
        scenario_from_dict(apply_overrides(SHORT, [f"{key}={value}"]))
    except ScenarioError as err:
        assert "\n" not in str(err)


@settings(max_examples=100, deadline=None)
@given(raw=st.binary(max_size=200))
def test_any_bytes_are_a_scenario_error_or_valid(tmp_path_factory, raw):
    path = tmp_path_factory.mktemp("fuzz") / "f.yaml"
    path.write_bytes(raw)
    try:
        load_scenario(path)
    except ScenarioError as err:
        assert "\n" not in str(err)


# --- libyaml, and PyYAML's pure-Python parser and emitter where it is missing -------------

BOMB = "\n".join(
    ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    + [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 9)]
).encode()

#: Hostile files and the one line each is refused with, after the file's name.
REFUSED = [
    (b"sim: {dt: 1}\nsim: {dt: 2}\n", "line 2: key 'sim' given twice"),
    (b"a: " + b"[" * 1000 + b"]" * 1000, f"line 1: nested more than {MAX_DEPTH} levels deep"),
    (b"- " * 40 + b"x\n", f"line 1: nested more than {MAX_DEPTH} levels deep"),
    (b"a: &a " + b"[" * 20 + b"]" * 20 + b"\nb: " + b"[" * 12 + b"*a" + b"]" * 12,
     f"line 2: nested more than {MAX_DEPTH} levels deep"),
    (b"a: &a [*a]\n", f"line 1: nested more than {MAX_DEPTH} levels deep"),
    (BOMB, "line 6: more than 1,000,000 values (aliases expanded)"),  # a5 holds 1,111,111
    (b"seed: " + b"9" * 5000, "line 1: integer of 5000 digits is too long"),
    (b"seed: !!int 0b11\n", "line 1: '0b11' is not an integer"),
    (b"name: caf\xe9\n", "not UTF-8 text (byte 0xe9 at offset 9)"),
    (b"name: a\n  b: \x00\n", "line 2: special characters are not allowed (#x0000)"),
    (b"x: !!python/object/apply:os.system [ls]",
     "line 1: could not determine a constructor for the tag "
     "'tag:yaml.org,2002:python/object/apply:os.system'"),
    (b"x: !!binary aGVsbG8=", "line 1: could not determine a constructor for the tag "
     "'tag:yaml.org,2002:binary'"),
    (b"a: *b\n", "line 1: found undefined alias 'b'"),
    (b"a: &x 1\nb: &x 2\n", "line 2: anchor 'x' given twice"),
    (b"a: 1\n---\nb: 2\n", "line 2: but found another document"),
    (b"? [1]\n: 2\n", "line 1: a mapping key must be a plain value"),
    (b"c: {<<: 1}", "line 1: expected a mapping or list of mappings for merging, but found scalar"),
    (b"a: =\n", "line 1: could not determine a constructor for the tag 'tag:yaml.org,2002:value'"),
]  # fmt: skip
#: Files and the data they hold.
READ = [
    (b"v: 1:30", {"v": "1:30"}),
    (b"v: 010", {"v": 10}),
    (b"v: [1e-4, .5, -.inf, 0x1f, 0o17, +1, 1_000, 0x_1]",
     {"v": [1e-4, 0.5, -np.inf, 31, 15, 1, "1_000", "0x_1"]}),
    (b"v: [yes, no, on, true, False, ~, null, '', 2026-12-14, '12']",
     {"v": ["yes", "no", "on", True, False, None, None, "", "2026-12-14", "12"]}),
    (b"v: [!!str 12, !!float 1, ! 12, !!int '7']", {"v": ["12", 1.0, 12, 7]}),
    (b"b: &b {x: 1, y: 2}\nc: {<<: [*b, {z: 3}], y: 4}\nd: [*b, *b]\n",
     {"b": {"x": 1, "y": 2}, "c": {"x": 1, "z": 3, "y": 4}, "d": [{"x": 1, "y": 2}] * 2}),
    (b"text: |\n  two\n  lines\nfolded: >\n  one\n  line\n",
     {"text": "two\nlines\n", "folded": "one line\n"}),
    (b"\xef\xbb\xbfname: caf\xc3\xa9 \xe2\x80\xae\n", {"name": "caf\u00e9 \u202e"}),
    (b"", None),
]  # fmt: skip


#: The tests that compare libyaml's parser and emitter with PyYAML's pure-Python ones.
both = pytest.mark.skipif(not yaml.__with_libyaml__, reason="PyYAML is built without libyaml")


def _both_parsers(monkeypatch, tmp_path, raw: bytes) -> list:
    """What `read_yaml` makes of ``raw`` with libyaml's parser and with the pure-Python one:
    the data, or the error without the file's name."""
    path = tmp_path / "f.yaml"
    path.write_bytes(raw)
    out = []
    for loader in (yaml.CSafeLoader, yaml.SafeLoader):
        monkeypatch.setattr(yamlio, "LOADER", loader)
        try:
            out.append(read_yaml(path))
        except ScenarioError as err:
            assert str(err).startswith(f"{path}: ") and "\n" not in str(err)
            out.append(str(err).removeprefix(f"{path}: "))
    return out


@both
@pytest.mark.parametrize(("raw", "expected"), REFUSED + READ)
def test_libyaml_and_the_fallback_read_and_refuse_alike(monkeypatch, tmp_path, raw, expected):
    assert (yamlio.LOADER, yamlio.DUMPER) == (yaml.CSafeLoader, yaml.CSafeDumper)
    assert _both_parsers(monkeypatch, tmp_path, raw) == [expected, expected]


@both
def test_the_shipped_scenarios_read_alike_and_as_yaml_safe_load_reads_them(monkeypatch, tmp_path):
    for path in sorted(SCENARIOS.glob("*.yaml")):
        raw = path.read_bytes()
        assert _both_parsers(monkeypatch, tmp_path, raw) == [yaml.safe_load(raw)] * 2, path.name


@both
def test_both_emitters_write_the_same_text_that_reads_back(monkeypatch):
    awkward = (
        "1:30 010 1e-4 true yes null <<  = a:_b -_x #x _lead trail_ 'q' \"d\" [x] \u00e9\u202e"
    )
    awkward = [text.replace("_", " ") for text in awkward.split(" ")]
    awkward += ["two\nlines", "next\x85line", "\u2028\u2029"]
    shipped = {p.stem: load_scenario(p).model_dump(mode="json") for p in SCENARIOS.glob("*.yaml")}
    datas = list(shipped.values())
    keys = {text: text for text in awkward if text}
    datas.append({"texts": awkward, "keys": keys, "n": [1e300, 1e-7]})
    datas.append({"": 1})  # an empty key: written differently by each
    for data in datas:
        texts = []
        for dumper in (yaml.CSafeDumper, yaml.SafeDumper):
            monkeypatch.setattr(yamlio, "DUMPER", dumper)
            texts.append(dump_yaml(data))
        assert texts[0] == texts[1] or data is datas[-1]
        for loader, text in itertools.product((yaml.CSafeLoader, yaml.SafeLoader), texts):
            monkeypatch.setattr(yamlio, "LOADER", loader)
            assert parse_yaml(text, "dumped") == data
    group1 = dump_yaml(shipped["paper-4.1-group1"])  # lists in flow style, as in the file
    assert "\n  start: [[1.0, 11.0], [1.0, 16.0], [1.0, 4.0], [1.0, 21.0], [1.0, 1.0]]\n" in group1


@both
def test_a_list_over_its_limit_is_refused_at_the_first_item_over(monkeypatch):
    text = "a:\n  b: [[0], [1], [2], [3]]\n  c: [0, 1, 2, 3, 4, 5]\n"
    for loader in (yaml.CSafeLoader, yaml.SafeLoader):
        monkeypatch.setattr(yamlio, "LOADER", loader)
        assert parse_yaml(text, "f", {("a", "b"): 4, ("a", "c"): 6})["a"]["c"][-1] == 5
        with pytest.raises(ScenarioError, match=r"^f: line 2: a\.b: more than 3 items$"):
            parse_yaml(text, "f", {("a", "b"): 3})


def test_too_many_uavs_are_refused_before_the_rest_of_the_file_is_read(monkeypatch, tmp_path):
    n = MAX_UAVS + 1
    lines = ["uavs:", "  start:", *(f"  - [{i}, 0]" for i in range(n))]
    lines += [
        "formation:",
        "  goal: [0, 1]",
        "  edges:",
        *(f"  - [{i}, {i + 1}]" for i in range(1, n)),
    ]
    path = tmp_path / "many.yaml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    read = []

    class Counting(yamlio.LOADER):
        def get_event(self):
            read.append(None)
            return super().get_event()

    monkeypatch.setattr(yamlio, "LOADER", Counting)
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert str(err.value) == f"{path}: line {n + 2}: uavs.start: more than {MAX_UAVS:,} items"
    # Seven events lead to the list, four make each start: the links (as many events again)
    # are never read.
    assert len(read) == 7 + 4 * n


def test_a_large_polygon_is_checked_without_quadratic_memory():
    angle = np.linspace(0, 2 * np.pi, 5000, endpoint=False)
    ring = np.column_stack([500 + 100 * np.cos(angle), 500 + 100 * np.sin(angle)]).tolist()
    tracemalloc.start()
    try:
        assert len(scenario_from_dict(_polygon_world(ring)).obstacles[0].polygon.vertices) == 5000
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50e6  # one array of all vertex pairs is 5,000 x 5,000 x 8 bytes = 200 MB
    ring[4000] = ring[10]
    with pytest.raises(ScenarioError, match=r"polygon\.vertices\[4000\]: repeats vertices\[10\]"):
        scenario_from_dict(_polygon_world(ring))
