"""The house rules that can be checked by reading the code: the tests reach the benchmarks'
helpers through testsupport, never by importing ``benchmarks``."""

from __future__ import annotations

import ast
import subprocess
import sys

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


# ---------------------------------------------------------------------------- the figures
def _tree(root, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def _function(name: str, lines: int) -> str:
    """A function of exactly ``lines`` lines, its ``def`` line included."""
    return f"def {name}():\n" + "    x = 0\n" * (lines - 2) + "    return x\n"


CLEAN = {
    "estimator/__init__.py": "from estimator.a import f\n",
    "estimator/a.py": _function("f", 80),  # at the limit: no finding
    "estimator/b.py": "from . import a\nfrom estimator.a import f\n",
    "app/__init__.py": "",
    "app/robots.py": "import estimator.a\n",
    "app/sim/__init__.py": "",
    "app/sim/run.py": "from app import robots\n",
    "app/live/__init__.py": "",
    "app/live/x.py": "from app.sim import run\nfrom ..robots import *\n",
    "app/__main__.py": "from app.live import x\n",
}


def _house(root):
    """``python -m benchmarks.house --root root``: run as its command, as the checker is
    used (and so that no test imports ``benchmarks``)."""
    return subprocess.run([sys.executable, "-m", "benchmarks.house", "--root", str(root)],
                          cwd=REPO, capture_output=True, text=True, timeout=60)


def test_house_finds_nothing_in_a_clean_tree(tmp_path):
    _tree(tmp_path, CLEAN)
    r = _house(tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines()[1:] == [
        "functions over 80 lines: 0",
        "classes over 450 lines: 0",
        "files over 700 lines: 0",
        "import circles: 0",
        "imports from a lower floor to a higher one: 0",
        "modules on no floor: 0",
        "findings: 0",
    ]
    assert "(estimator/, app/: 10 files)" in r.stdout.splitlines()[0]


def test_house_finds_the_planted_circle_long_function_and_upward_import(tmp_path):
    _tree(tmp_path, {
        **CLEAN,
        # a circle: c imports d at the top, d imports c inside a function
        "estimator/c.py": "import estimator.d\n",
        "estimator/d.py": "def g():\n    from estimator import c\n    return c\n",
        # 81 lines: one over the limit, nested in a class (its qualified name)
        "estimator/e.py": "class K:\n" + "".join("    " + ln + "\n" for ln in
                                                  _function("long", 81).splitlines()),
        # the subsystem floor reaching up into app.live, lazily; and a typing-only one
        "app/sim/run.py": ("from typing import TYPE_CHECKING\n"
                           "if TYPE_CHECKING:\n    from app.live import x as typing_only\n"
                           "def up():\n    from app.live import x\n    return x\n"),
        "app/live/x.py": "from ..robots import *\n",  # (importing app.sim.run: a circle too)
        "app/extra.py": "",  # on no floor
    })
    r = _house(tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    assert r.stdout.splitlines()[1:] == [
        "functions over 80 lines: 1",
        "  estimator/e.py:2 K.long 81",
        "classes over 450 lines: 0",
        "files over 700 lines: 0",
        "import circles: 1",
        "  estimator.c -> estimator.d -> estimator.c",
        "imports from a lower floor to a higher one: 1",
        "  app/sim/run.py:5 app.sim.run (app subsystems) imports app.live.x (app.live)",
        "modules on no floor: 1",
        "  app.extra",
        "findings: 4",
    ]


def test_house_refuses_a_root_without_the_packages_in_one_line(tmp_path):
    r = _house(tmp_path)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "has no estimator/, app/" in r.stderr


def test_this_checkout_keeps_the_house_rules():
    """Issue 21's figures of the repository itself: no function over 80 lines, no class over
    450, no file over 700, no import circle, no import from a lower floor to a higher one,
    every module on a floor (printed: pytest -s or -rP shows them)."""
    r = _house(REPO)
    print("\n" + r.stdout + r.stderr)
    assert r.returncode == 0 and r.stdout.splitlines()[-1] == "findings: 0", r.stdout + r.stderr
