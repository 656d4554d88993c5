"""Issue 21, estimator part: the package's shape, read from its source (ast): no import
circle, no private member used across modules, the size bounds (ContactEstimator <= 400
lines, a file <= 700, a function <= 80, a class <= 450), the results in their own module
and the reason codes an enum carrying its sentence."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from conftest import REPO

PACKAGE = REPO / "estimator"
MODULES = {p.stem: ast.parse(p.read_text()) for p in sorted(PACKAGE.glob("*.py"))}


def _imports(tree: ast.Module) -> set[str]:
    """The package's modules a module imports (``from . import x``, ``from .x import y``)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                out.add(node.module.split(".")[0])
            else:
                out |= {a.name for a in node.names if a.name in MODULES}
    return out


def test_no_import_circle_inside_the_estimator():
    graph = {m: _imports(t) - {"__init__"} for m, t in MODULES.items() if m != "__init__"}
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for n in sorted(graph.get(m, ())):
            assert state.get(n) != 1, f"import circle: {' -> '.join([*path, n])}"
            if n not in state:
                visit(n, [*path, n])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])


def test_no_private_member_is_used_across_modules():
    """``x._name`` where x is another module of the package, or an object handed across
    (``est``, ``tracker``, ``judge``): every ``a._b`` in a module must be on ``self``/``cls``
    or a name of that module's own."""
    bad = []
    for m, tree in MODULES.items():
        own = {n.name for n in ast.walk(tree)
               if isinstance(n, (ast.FunctionDef, ast.ClassDef)) and n.name.startswith("_")}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                    and not node.attr.startswith("__")
                    and not (isinstance(node.value, ast.Name)
                             and node.value.id in ("self", "cls"))
                    and node.attr not in own):
                bad.append(f"{m}.py:{node.lineno} .{node.attr}")
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                bad += [f"{m}.py:{node.lineno} imports {a.name}" for a in node.names
                        if a.name.startswith("_") and a.name != "__future__"]
    # Enum's own ``_value_`` (set in ReasonCode.__new__) is the enum API, not our member.
    assert [b for b in bad if not b.endswith("._value_")] == []


def _length(node: ast.AST) -> int:
    return node.end_lineno - node.lineno + 1


@pytest.mark.parametrize("path", sorted(PACKAGE.glob("*.py")), ids=lambda p: p.name)
def test_size_bounds(path: Path):
    text = path.read_text()
    assert text.count("\n") <= 700, f"{path.name}: {text.count(chr(10))} lines"
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            assert _length(node) <= 80, f"{path.name}: {node.name} {_length(node)} lines"
        if isinstance(node, ast.ClassDef):
            bound = 400 if node.name == "ContactEstimator" else 450
            assert _length(node) <= bound, f"{path.name}: {node.name} {_length(node)} lines"


def test_results_and_reason_codes_live_in_their_own_module():
    import estimator
    from estimator import results

    for name in ("ContactEstimate", "Contact", "Candidate", "Reason", "ReasonCode",
                 "Landscape", "PairLandscape"):
        assert getattr(estimator, name) is getattr(results, name), name
    assert _imports(MODULES["results"]) == set()  # the lowest floor: numpy only
    codes = list(results.ReasonCode)
    assert tuple(codes) == estimator.REASON_CODES  # str enum: equal to the plain codes
    assert all(isinstance(c, str) and c == c.value and str(c) == c.value for c in codes)
    assert all(len(c.sentence) > 20 for c in codes)
    # One rule module, called by the one-contact (judge, tracker) and two-contact paths.
    assert {"judge", "tracker", "multi"} <= {m for m, t in MODULES.items()
                                             if "reasons" in _imports(t)}
