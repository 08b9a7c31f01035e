"""The layout keeps its promises (``docs/architecture.md``): every import points down the
layers, no modules import one another in a circle (imports inside functions included), and no
package or file outgrows its room."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parent.parent / "src" / "swarmfield"

#: The layers, lowest first; a module may import its own layer's modules and those below.
LAYERS = (
    "errors", "io", "model", "method", "results", "engine", "plot", "export", "flight", "studies",
    "cli",
)  # fmt: skip


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


MODULES = _modules()


def _type_only(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(name: str) -> list[tuple[str, bool, int]]:
    """``(imported module, type only, line)`` for every import of a swarmfield module in
    ``name``, at any depth; ``from a import b`` names ``a.b`` where that is a module (and ``a``,
    whose ``__init__`` runs first)."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: list[tuple[str, bool, int]] = []

    def visit(node: ast.AST, type_only: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _type_only(child):
                for sub in child.body:
                    visit_one(sub, True)
                for sub in child.orelse:
                    visit_one(sub, type_only)
                continue
            visit_one(child, type_only)

    def visit_one(node: ast.AST, type_only: bool) -> None:
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target in MODULES:
                found.append((target, type_only, node.lineno))
            for alias in node.names:
                if f"{target}.{alias.name}" in MODULES:
                    found.append((f"{target}.{alias.name}", type_only, node.lineno))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in MODULES:
                    found.append((alias.name, type_only, node.lineno))
        visit(node, type_only)

    visit(ast.parse(path.read_text(encoding="utf-8")), False)
    return [(target, t, line) for target, t, line in found if target != name]


def _layer(name: str) -> int:
    parts = name.split(".")
    if len(parts) == 1:
        return len(LAYERS)  # the package itself: the public API, above everything
    if parts[1] == "__main__":
        return len(LAYERS)
    return LAYERS.index(parts[1])


def test_every_module_belongs_to_a_layer():
    known = {*LAYERS, "__main__"}
    stray = [m for m in MODULES if m.count(".") >= 1 and m.split(".")[1] not in known]
    assert not stray, f"modules outside the layers of docs/architecture.md: {stray}"


def test_every_import_points_down_the_layers():
    upward = []
    for name in MODULES:
        for target, type_only, line in _imports(name):
            if target == "swarmfield" and name.startswith("swarmfield.cli"):
                continue  # the command prints the package's __version__
            if _layer(target) > _layer(name):
                kind = "type-only import" if type_only else "import"
                upward.append(f"{MODULES[name].relative_to(PACKAGE)}:{line}: {kind} of {target}")
    assert not upward, "imports pointing up the layers:\n" + "\n".join(upward)


def test_no_import_cycle_between_modules():
    graph = {name: {t for t, type_only, _ in _imports(name) if not type_only} for name in MODULES}
    state: dict[str, int] = {}
    stack: list[str] = []

    def walk(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (cycle := walk(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for name in MODULES:
        if name not in state and (cycle := walk(name)):
            pytest.fail("import cycle: " + " -> ".join(cycle))


def _fake_package(tmp_path, monkeypatch, files: dict[str, str]) -> None:
    """Point the tests at a made-up package of ``files`` (paths under ``swarmfield/``)."""
    root = tmp_path / "swarmfield"
    for rel, text in {"__init__.py": "", **files}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", root)
    monkeypatch.setattr(sys.modules[__name__], "MODULES", _modules())


def test_the_checks_can_fail(tmp_path, monkeypatch):
    """Two model modules importing each other inside functions, one of them importing the
    engine under TYPE_CHECKING: a cycle and an upward import."""
    _fake_package(tmp_path, monkeypatch, {
        "model/__init__.py": "",
        "engine/__init__.py": "",
        "model/a.py": "def f():\n    from swarmfield.model import b\n",
        "model/b.py": (
            "from typing import TYPE_CHECKING\n"
            "if TYPE_CHECKING:\n    from swarmfield import engine\n"
            "def g():\n    from swarmfield.model.a import f\n"
        ),
    })  # fmt: skip
    with pytest.raises(pytest.fail.Exception, match="import cycle"):
        test_no_import_cycle_between_modules()
    upward = r"model/b\.py:3: type-only import of swarmfield\.engine"
    with pytest.raises(AssertionError, match=upward):
        test_every_import_points_down_the_layers()


def test_every_folder_of_code_is_a_package():
    """A folder without ``__init__.py`` imports (as a namespace package) but is left out of a
    wheel (setuptools' ``find_packages``) and of the API reference."""
    bare = [
        str(d.relative_to(PACKAGE))
        for d in {p.parent for p in PACKAGE.rglob("*.py")}
        if not (d / "__init__.py").exists()
    ]
    assert not bare, f"folders of modules without __init__.py: {bare}"


def test_packages_and_files_stay_small():
    top = [p.name for p in PACKAGE.glob("*.py")]
    assert len(top) <= 15, f"{len(top)} modules directly in swarmfield/: {top}"
    long = {
        str(p.relative_to(PACKAGE)): n
        for p in PACKAGE.rglob("*.py")
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > 800
    }
    assert not long, f"source files over 800 lines: {long}"


def test_validation_has_the_planners_and_engines_whatever_is_imported_first():
    """The model asks the planners through the registry they fill on import; importing the
    model alone (``import swarmfield.model.scenario``) still validates against them."""
    code = (
        "from swarmfield.model.scenario import scenario_from_dict\n"
        "from swarmfield.errors import ScenarioError\n"
        "data = {'uavs': {'start': [[0, 0]]}, 'formation': {'goal': [1, 0]},"
        " 'planner': {'name': 'orca'}}\n"
        "try:\n"
        "    scenario_from_dict(data)\n"
        "except ScenarioError as err:\n"
        "    print(err)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "uavs.v_max: planner orca needs a speed bound" in done.stdout
