"""No import circles in brdfz: every module's imports (module-level and inside functions, relative and
absolute) form a graph in which no module reaches itself.

A circle works only while each side imports the other lazily or late; the next edit that moves an
import to the top breaks it at import time, and a reader cannot tell which module is the lower one.
"""

import ast
import os

import brdfz

PACKAGE_DIR = os.path.dirname(os.path.abspath(brdfz.__file__))


def package_modules(root: str = PACKAGE_DIR, package: str = "brdfz") -> dict[str, str]:
    """{dotted module name: file path} of every .py file under ``root`` (packages by their __init__)."""
    mods = {}
    for folder, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        rel = os.path.relpath(folder, root)
        prefix = package if rel == "." else package + "." + rel.replace(os.sep, ".")
        for f in sorted(files):
            if f.endswith(".py"):
                stem = f[:-3]
                mods[prefix if stem == "__init__" else f"{prefix}.{stem}"] = os.path.join(folder, f)
    return mods


def imported_modules(name: str, path: str, known: set[str]) -> set[str]:
    """The modules of ``known`` that module ``name`` imports anywhere in its file (``from X import y``
    counts as importing X.y when that is a module, else X)."""
    is_package = os.path.basename(path) == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    with open(path, encoding="utf-8") as fh:
        tree = ast.parse(fh.read(), path)
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            for a in node.names:
                sub = f"{target}.{a.name}"
                out.add(sub if sub in known else target)
    return {m for m in out if m in known and m != name}


def import_graph() -> dict[str, set[str]]:
    mods = package_modules()
    known = set(mods)
    return {name: imported_modules(name, path, known) for name, path in mods.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle as [a, b, ..., a], or None (depth-first search, deterministic order)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_no_module_of_brdfz_imports_itself_through_others():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_the_graph_sees_relative_lazy_and_submodule_imports(tmp_path):
    # a toy package with one circle made of a function-level relative import and `from . import x`
    pkg = tmp_path / "toy"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from . import b\n")
    (pkg / "b.py").write_text("def f():\n    from .c import g\n    return g\n")
    (pkg / "c.py").write_text("import toy.a\nfrom toy import d\n")
    (pkg / "d.py").write_text("X = 1\n")
    mods = package_modules(str(pkg), "toy")
    graph = {n: imported_modules(n, p, set(mods)) for n, p in mods.items()}
    assert graph["toy.a"] == {"toy.b"}
    assert graph["toy.b"] == {"toy.c"}
    assert graph["toy.c"] == {"toy.a", "toy.d"}
    assert find_cycle(graph) == ["toy.a", "toy.b", "toy.c", "toy.a"]
    (pkg / "c.py").write_text("from toy import d\n")
    graph = {n: imported_modules(n, p, set(mods)) for n, p in mods.items()}
    assert find_cycle(graph) is None


def test_every_module_of_brdfz_is_in_the_graph():
    graph = import_graph()
    assert "brdfz.archive.v1" in graph and "brdfz.edit.mix" in graph
    assert "brdfz.archive.v1" in graph["brdfz.archive.container"]
