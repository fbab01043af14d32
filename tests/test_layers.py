"""The package's layers: every import in phforce/, derive/ and codegen/ points down the stack.

Ranks (a module may import packages of its own rank or a lower one; derive/ and codegen/ on one
side and the reference on the other never import each other, so that the reference shares no code
with the CasADi path):

0. ``phforce.core``, ``phforce.tasks`` (and the root package's ``__version__``)
1. ``phforce.derive``, ``phforce.reference``
2. ``phforce.codegen``
3. ``phforce.toolchain``, ``phforce.binding``
4. ``phforce.sim``
5. ``phforce.check``
6. ``phforce.apps``
7. ``phforce.api``, ``phforce.__main__``

One exception, named in phforce/tasks/__init__.py: a task kind's CasADi chart, NumPy chart and
MuJoCo environment live in its module and import derive/, the reference and the plant inside the
functions that need them (never at module level). Imports under ``if TYPE_CHECKING:`` are types
only and are not counted.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from phforce.core.paths import REPO_ROOT

RANK = {
    "phforce": 0,
    "phforce.core": 0,
    "phforce.tasks": 0,
    "phforce.derive": 1,
    "phforce.reference": 1,
    "phforce.codegen": 2,
    "phforce.toolchain": 3,
    "phforce.binding": 3,
    "phforce.sim": 4,
    "phforce.check": 5,
    "phforce.apps": 6,
    "phforce.api": 7,
    "phforce.__main__": 7,
}
#: packages that must not import each other, whatever their ranks
INDEPENDENT = {
    "phforce.reference": {"phforce.derive", "phforce.codegen"},
    "phforce.derive": {"phforce.reference"},
    "phforce.codegen": {"phforce.reference"},
}
#: packages whose functions may import these higher layers (the task kinds' charts)
LAZY_ALLOWED = {"phforce.tasks": {"phforce.derive", "phforce.reference", "phforce.sim"}}
SOURCE_DIRS = {"phforce": "phforce", "phforce.derive": "derive", "phforce.codegen": "codegen"}


def module_files() -> dict[str, Path]:
    """Every Python module of the package, by its installed dotted name."""
    out: dict[str, Path] = {}
    for package, folder in SOURCE_DIRS.items():
        for path in sorted((REPO_ROOT / folder).rglob("*.py")):
            rel = path.relative_to(REPO_ROOT / folder).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            name = ".".join([package, *parts])
            if name.startswith("phforce.robots"):
                continue
            out[name] = path
    return out


MODULES = module_files()


def layer(name: str) -> str:
    """The longest key of RANK that ``name`` is or lies inside."""
    best = "phforce"
    for key in RANK:
        if (name == key or name.startswith(key + ".")) and len(key) > len(best):
            best = key
    return best


class _Imports(ast.NodeVisitor):
    """(target module, line, lazy) of every phforce import outside ``if TYPE_CHECKING:``."""

    def __init__(self, module: str, is_package: bool) -> None:
        self.module, self.is_package = module, is_package
        self.depth = 0
        self.found: list[tuple[str, int, bool]] = []

    def visit_If(self, node: ast.If) -> None:  # noqa: N802 (ast's visitor protocol)
        if isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for child in node.orelse:
                self.visit(child)
            return
        self.generic_visit(node)

    def _function(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = _function  # noqa: N815

    def visit_Import(self, node: ast.Import) -> None:  # noqa: N802
        for alias in node.names:
            if alias.name.split(".")[0] == "phforce":
                self.found.append((alias.name, node.lineno, self.depth > 0))

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:  # noqa: N802
        if node.level:
            base = self.module.split(".")
            base = base if self.is_package else base[:-1]
            base = base[: len(base) - node.level + 1]
            source = ".".join(base + ([node.module] if node.module else []))
        else:
            source = node.module or ""
        if source.split(".")[0] != "phforce":
            return
        for alias in node.names:
            full = f"{source}.{alias.name}"
            target = full if full in MODULES else source
            self.found.append((target, node.lineno, self.depth > 0))


def imports_of(name: str) -> list[tuple[str, int, bool]]:
    path = MODULES[name]
    visitor = _Imports(name, path.name == "__init__.py")
    visitor.visit(ast.parse(path.read_text(), str(path)))
    return visitor.found


def test_every_module_has_a_layer():
    unplaced = [n for n in MODULES if layer(n) == "phforce" and n != "phforce"]
    assert not unplaced, f"modules outside every layer of RANK: {unplaced}"


def test_every_subpackage_says_what_it_is_for():
    for name, path in MODULES.items():
        if path.name == "__init__.py" and name in RANK:
            doc = ast.get_docstring(ast.parse(path.read_text()))
            assert doc and len(doc) > 80, f"{path.relative_to(REPO_ROOT)} has no docstring"


def violations(name: str) -> list[str]:
    """The imports of module ``name`` that point up (or sideways) in the layers."""
    src = layer(name)
    bad = []
    for target, line, lazy in imports_of(name):
        dst = layer(target)
        if dst in INDEPENDENT.get(src, ()):
            pass
        elif dst == src or target == "phforce" or RANK[dst] <= RANK[src]:
            continue
        if lazy and dst in LAZY_ALLOWED.get(src, ()):
            continue
        path = MODULES[name]
        shown = path.relative_to(REPO_ROOT) if path.is_relative_to(REPO_ROOT) else path
        bad.append(f"{shown}:{line} imports {target} ({dst})")
    return bad


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_point_down(name):
    bad = violations(name)
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    ("module", "source", "flagged"),
    [
        ("phforce.reference.fake", "from phforce.sim.plant import Plant\n", True),
        ("phforce.reference.fake", "def f():\n    import phforce.derive.task\n", True),
        ("phforce.tasks.fake", "def f():\n    from phforce.sim import plant\n", False),
        ("phforce.tasks.fake", "from phforce.sim import plant\n", True),
        (
            "phforce.sim.fake",
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
            "    from phforce.check.verify import run_verify\n",
            False,
        ),  # fmt: skip
        ("phforce.check.fake", "from phforce.reference.model import Reference\n", False),
        ("phforce.codegen.fake", "from phforce.reference.model import Reference\n", True),
        ("phforce.reference.fake", "from phforce.derive.task import rotation_vector\n", True),
        ("phforce.core.fake", "from phforce.tasks import base\n", False),
    ],
)
def test_the_rule_on_made_up_modules(tmp_path, module, source, flagged):
    MODULES[module] = tmp_path / "fake.py"
    MODULES[module].write_text(source)
    try:
        bad = violations(module)
    finally:
        del MODULES[module]
    assert bool(bad) is flagged, bad
