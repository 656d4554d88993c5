"""The house rules that can be checked by reading the code: the tests reach the benchmarks'
helpers through testsupport, never by importing ``benchmarks``."""

from __future__ import annotations

import ast

from conftest import REPO


def _imported_modules(path) -> set[str]:
    """Every module an import statement of the file names (absolute imports)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
    return out


def test_no_test_and_no_conftest_imports_benchmarks():
    offenders = {
        path.name: sorted(m for m in _imported_modules(path) if m.split(".")[0] == "benchmarks")
        for path in sorted((REPO / "tests").glob("*.py"))
    }
    offenders = {name: mods for name, mods in offenders.items() if mods}
    assert not offenders, f"tests import benchmarks (use testsupport): {offenders}"


def test_testsupport_is_imported_by_no_library_module():
    """estimator/ and app/ never depend on the test helpers."""
    for folder in ("estimator", "app"):
        for path in sorted((REPO / folder).rglob("*.py")):
            mods = {m for m in _imported_modules(path) if m.split(".")[0] == "testsupport"}
            assert not mods, f"{path.relative_to(REPO)} imports {sorted(mods)}"
