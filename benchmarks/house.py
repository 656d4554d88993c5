"""The house figures: sizes and imports of the library code, read from the source (nothing is
imported or run).

    python -m benchmarks.house                   # this checkout: app/ and estimator/
    python -m benchmarks.house --root OTHER_TREE # any tree with app/ and estimator/ packages

Printed, for the ``.py`` files under ``estimator/`` and ``app/`` (tests/, benchmarks/ and
testsupport/ are not counted):

- every function (method, nested function) over 80 lines, every class over 450, every file
  over 700: a function or class from its ``def`` / ``class`` line to its last line, a file
  every line;
- every import circle: modules that import each other, directly or around a ring (an
  import inside a function counts, one under ``if TYPE_CHECKING:`` does not; ``from P import
  m`` of a submodule ``m`` is an import of ``P.m``, not of the package ``P``);
- every import from a lower floor to a higher one. The floors, low to high: ``estimator``;
  the app's shared modules (``app``, ``app.robots``, ``app.truth``, ``app.metrics``,
  ``app.snapping``, ``app.argtypes``); its subsystems (``app.sim``, ``app.analyze``,
  ``app.recording``, ``app.franka``, ``app.experiments``, ``app.ros``); ``app.live``;
  ``app.__main__``. A module may import its own floor and those below: so ``app.live`` is
  imported by nothing but ``app.__main__`` (and itself). A module of ``app/`` on no floor is
  a finding too (the table above is then to be extended).

Exit status 1 when anything is printed under a heading, else 0.
"""

from __future__ import annotations

import argparse
import ast
import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("estimator", "app")
"""The folders measured, each a top-level package."""
MAX_FUNCTION = 80
"""[lines] A function over this is a finding."""
MAX_CLASS = 450
"""[lines] A class over this is a finding."""
MAX_FILE = 700
"""[lines] A file over this is a finding."""
FLOORS = (
    ("estimator", ("estimator.",), ()),
    ("app shared", (), ("app", "app.robots", "app.truth", "app.metrics", "app.snapping",
                        "app.argtypes")),
    ("app subsystems", ("app.sim.", "app.analyze.", "app.recording.", "app.franka.",
                        "app.experiments.", "app.ros."), ()),
    ("app.live", ("app.live.",), ()),
    ("app.__main__", (), ("app.__main__",)),
)
"""(name, prefixes (a module is on the floor when ``module + '.'`` starts with one), exact
module names), lowest floor first."""


@dataclass(frozen=True)
class Long:
    """A function, class or file over its limit."""

    path: str
    """Relative to the root, with '/'."""
    line: int
    """Its first line (1 for a file)."""
    name: str
    """Qualified name (``Class.method``, ``outer.inner``); the module for a file."""
    lines: int
    """[lines] Its length."""


@dataclass(frozen=True)
class Upward:
    """An import from a lower floor to a higher one."""

    path: str
    line: int
    module: str
    floor: int
    """Index into FLOORS of the importing module."""
    imported: str
    imported_floor: int


@dataclass(frozen=True)
class Figures:
    """What ``measure`` found under one root."""

    files: int
    """Python files read."""
    functions: tuple[Long, ...]
    classes: tuple[Long, ...]
    big_files: tuple[Long, ...]
    circles: tuple[tuple[str, ...], ...]
    """Each a ring of modules: the first imports the second, ..., the last the first."""
    upward: tuple[Upward, ...]
    unplaced: tuple[str, ...]
    """Modules of app/ on no floor."""

    @property
    def findings(self) -> int:
        return (len(self.functions) + len(self.classes) + len(self.big_files)
                + len(self.circles) + len(self.upward) + len(self.unplaced))


def floor_of(module: str) -> int | None:
    """Index into FLOORS of a module's floor, or None (a module outside every floor)."""
    for i, (_, prefixes, exact) in enumerate(FLOORS):
        if module in exact or any((module + ".").startswith(p) for p in prefixes):
            return i
    return None


def _module_name(rel: Path) -> str:
    parts = list(rel.with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _sources(root: Path) -> dict[str, Path]:
    """module name -> file, for every .py file of the measured packages under root."""
    out = {}
    for pkg in PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            out[_module_name(path.relative_to(root))] = path
    return out


class _Walker(ast.NodeVisitor):
    """Long functions and classes, and the imports (with their line), of one module."""

    def __init__(self, module: str, is_package: bool, known: set[str]):
        self.module, self.known = module, known
        self.package = module if is_package else module.rpartition(".")[0]
        self.scope: list[str] = []
        self.functions: list[tuple[int, str, int]] = []
        self.classes: list[tuple[int, str, int]] = []
        self.imports: list[tuple[int, str]] = []

    def _sized(self, node, into) -> None:
        name = ".".join([*self.scope, node.name])
        into.append((node.lineno, name, node.end_lineno - node.lineno + 1))
        self.scope.append(node.name)
        self.generic_visit(node)
        self.scope.pop()

    def visit_FunctionDef(self, node) -> None:
        self._sized(node, self.functions)

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_ClassDef(self, node) -> None:
        self._sized(node, self.classes)

    def visit_If(self, node) -> None:
        test = node.test
        name = test.id if isinstance(test, ast.Name) else getattr(test, "attr", None)
        if name == "TYPE_CHECKING":  # typing only: no import at run time
            for child in node.orelse:
                self.visit(child)
            return
        self.generic_visit(node)

    def _known_prefix(self, name: str) -> str | None:
        parts = name.split(".")
        for k in range(len(parts), 0, -1):
            if ".".join(parts[:k]) in self.known:
                return ".".join(parts[:k])
        return None

    def visit_Import(self, node) -> None:
        for alias in node.names:
            target = self._known_prefix(alias.name)
            if target:
                self.imports.append((node.lineno, target))

    def visit_ImportFrom(self, node) -> None:
        if node.level:
            base = self.package.split(".") if self.package else []
            base = base[: len(base) - (node.level - 1)]
            source = ".".join(base + ([node.module] if node.module else []))
        else:
            source = node.module or ""
        for alias in node.names:
            sub = f"{source}.{alias.name}"
            target = sub if sub in self.known else self._known_prefix(source)
            if target:
                self.imports.append((node.lineno, target))


def _circles(graph: dict[str, set[str]]) -> list[tuple[str, ...]]:
    """One ring per strongly connected component of more than one module (Tarjan's
    algorithm, iterative), each the shortest ring through the component's first module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    comps.append(sorted(comp))
    rings = []
    for comp in sorted(comps):
        members, first = set(comp), comp[0]
        # breadth-first from the first member back to it, inside the component
        prev: dict[str, str] = {}
        frontier = [first]
        found = None
        while frontier and found is None:
            nxt = []
            for v in frontier:
                for w in sorted(graph[v] & members):
                    if w == first:
                        found = v
                        break
                    if w not in prev:
                        prev[w] = v
                        nxt.append(w)
                if found is not None:
                    break
            frontier = nxt
        ring = [found]
        while ring[-1] != first:
            ring.append(prev[ring[-1]])
        rings.append(tuple(reversed(ring)))
    return rings


def measure(root: Path = REPO) -> Figures:
    """The figures of the estimator/ and app/ packages under ``root``."""
    root = Path(root)
    sources = _sources(root)
    known = set(sources)
    functions, classes, big, upward, unplaced = [], [], [], [], []
    graph: dict[str, set[str]] = {m: set() for m in sources}
    for module, path in sources.items():
        rel = path.relative_to(root).as_posix()
        text = path.read_text(encoding="utf-8")
        n_lines = len(text.splitlines())
        if n_lines > MAX_FILE:
            big.append(Long(rel, 1, module, n_lines))
        walker = _Walker(module, path.name == "__init__.py", known)
        walker.visit(ast.parse(text, filename=str(path)))
        functions += [Long(rel, ln, name, n) for ln, name, n in walker.functions
                      if n > MAX_FUNCTION]
        classes += [Long(rel, ln, name, n) for ln, name, n in walker.classes if n > MAX_CLASS]
        floor = floor_of(module)
        if floor is None:
            unplaced.append(module)
        seen = set()
        for line, target in walker.imports:
            if target == module:
                continue
            graph[module].add(target)
            other = floor_of(target)
            if floor is not None and other is not None and other > floor and target not in seen:
                seen.add(target)
                upward.append(Upward(rel, line, module, floor, target, other))
    return Figures(len(sources), tuple(functions), tuple(classes), tuple(big),
                   tuple(_circles(graph)), tuple(upward), tuple(unplaced))


def report(f: Figures, root: Path) -> str:
    """The figures as printed lines."""
    out = [f"house figures of {root} ({', '.join(p + '/' for p in PACKAGES)}: {f.files} files)"]

    def section(title: str, rows: list[str]) -> None:
        out.append(f"{title}: {len(rows)}")
        out.extend("  " + r for r in rows)

    section(f"functions over {MAX_FUNCTION} lines",
            [f"{x.path}:{x.line} {x.name} {x.lines}" for x in f.functions])
    section(f"classes over {MAX_CLASS} lines",
            [f"{x.path}:{x.line} {x.name} {x.lines}" for x in f.classes])
    section(f"files over {MAX_FILE} lines", [f"{x.path} {x.lines}" for x in f.big_files])
    section("import circles", [" -> ".join((*ring, ring[0])) for ring in f.circles])
    section("imports from a lower floor to a higher one",
            [f"{u.path}:{u.line} {u.module} ({FLOORS[u.floor][0]}) imports {u.imported} "
             f"({FLOORS[u.imported_floor][0]})" for u in f.upward])
    section("modules on no floor", list(f.unplaced))
    out.append(f"findings: {f.findings}")
    return "\n".join(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 2)[2])
    p.add_argument("--root", type=Path, default=REPO,
                   help="the tree whose estimator/ and app/ are read (default: this checkout)")
    args = p.parse_args(argv)
    missing = [pkg for pkg in PACKAGES if not (args.root / pkg).is_dir()]
    if missing:
        print(f"house: {args.root} has no {', '.join(m + '/' for m in missing)} "
              f"(expected the packages {', '.join(PACKAGES)} under --root)", file=sys.stderr)
        return 2
    try:
        figures = measure(args.root)
    except (SyntaxError, UnicodeDecodeError) as e:
        print(f"house: cannot read {getattr(e, 'filename', '') or args.root}: {e}",
              file=sys.stderr)
        return 2
    print(report(figures, args.root))
    return 1 if figures.findings else 0


if __name__ == "__main__":
    sys.exit(main())
