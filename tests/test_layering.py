"""Dependencies point one way, bus at the ground (DESIGN.md, "Layout").

Every import in every non-test module (function-level and ``TYPE_CHECKING`` ones too) is
read with ``ast``; a failure lists each module that imports a package it may not, and what.
"""

from __future__ import annotations

import ast
from collections.abc import Callable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
TOP = frozenset({"bench", "tabletalk"})  # may import anything
ALLOWED: dict[str, frozenset[str]] = {
    "bus": frozenset(),
    "language": frozenset(),  # the shared text encoder, at the ground like bus
    "sim_host": frozenset({"bus"}),
    "profiles": frozenset({"bus", "language"}),
    "tui": frozenset({"bus"}),  # the assistant over the bus, never by import
    "tasks": frozenset({"sim_host", "bus"}),
    "model_host": frozenset({"tasks", "sim_host", "bus", "language"}),
    "agents": frozenset({"tasks", "sim_host", "bus", "language"}),
}
TEST_ALLOWED: dict[str, frozenset[str]] = {  # test modules may import anything but these
    "model_host": frozenset({"tabletalk"}),
}
TESTS_DIR = "tests"


def project_packages(repo: Path = REPO) -> set[str]:
    return {p.parent.name for p in repo.glob("*/__init__.py")}


def imported_modules(path: Path) -> list[tuple[int, str]]:
    """(line, module) for every absolute import in ``path``, wherever it sits in the file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
    return found


def modules_of(package: str, tests: bool, repo: Path = REPO) -> list[Path]:
    """The package's modules: its non-test ones, or (``tests``) those under a tests/ folder."""
    paths = sorted((repo / package).rglob("*.py"))
    return [p for p in paths if (TESTS_DIR in p.relative_to(repo).parts[1:-1]) == tests]


def violations(
    package: str, may_import: Callable[[str], bool], tests: bool = False, repo: Path = REPO
) -> list[str]:
    """'path:line imports module' for each import of a project package ``may_import``
    refuses."""
    project = project_packages(repo)
    bad = []
    for path in modules_of(package, tests, repo):
        for line, module in imported_modules(path):
            root = module.split(".")[0]
            if root in project and root != package and not may_import(root):
                bad.append(f"{path.relative_to(repo)}:{line} imports {module}")
    return bad


def test_every_package_has_a_layer():
    known = set(ALLOWED) | TOP | {TESTS_DIR}
    assert project_packages() <= known, (
        f"packages with no layer in tests/test_layering.py: {sorted(project_packages() - known)}"
    )


@pytest.mark.parametrize("package", sorted(ALLOWED))
def test_package_imports_only_the_layers_below(package):
    allowed = ALLOWED[package]
    bad = violations(package, lambda root: root in allowed)
    below = ", ".join(sorted(allowed)) or "no project package"
    assert not bad, f"{package} may import {below}; these do not:\n" + "\n".join(bad)


@pytest.mark.parametrize("package", sorted(TEST_ALLOWED))
def test_test_modules_import_no_forbidden_layer(package):
    forbidden = TEST_ALLOWED[package]
    bad = violations(package, lambda root: root not in forbidden, tests=True)
    names = ", ".join(sorted(forbidden))
    assert not bad, f"{package}'s tests may not import {names}:\n" + "\n".join(bad)


def test_the_checker_sees_function_level_imports_and_spares_tests(tmp_path):
    for package in ("bus", "tui"):
        (tmp_path / package / TESTS_DIR).mkdir(parents=True)
        (tmp_path / package / "__init__.py").write_text("")
    (tmp_path / "bus" / "late.py").write_text("import json\n\ndef f():\n    import tui.app\n")
    (tmp_path / "bus" / TESTS_DIR / "test_late.py").write_text("import tui\n")
    refuse_all = lambda _root: False  # noqa: E731
    assert violations("bus", refuse_all, repo=tmp_path) == ["bus/late.py:4 imports tui.app"]
    tests = violations("bus", refuse_all, tests=True, repo=tmp_path)
    assert tests == ["bus/tests/test_late.py:1 imports tui"]
