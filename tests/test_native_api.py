"""The shape of libbrdfz: libbrdfz.so exports exactly the BRDFZ_API functions of brdfz.h; the
library's version macros and calls agree; the file's format version under both names; the
sources' dependency graph (includes, and symbols between object files) has no cycle, with the
public entry points of archive.c on top of the version readers."""

from __future__ import annotations

import ctypes
import glob
import os
import re
import shutil
import subprocess

import pytest

from native_support import NATIVE, VECTORS, build_native, compiler

HEADER = os.path.join(NATIVE, "include", "brdfz.h")
SRC = os.path.join(NATIVE, "src")


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    return build_native(tmp_path_factory)


def _header_code() -> str:
    """brdfz.h without comments and preprocessor lines."""
    text = re.sub(r"/\*.*?\*/", "", open(HEADER).read(), flags=re.S)
    return "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))


def _declared() -> dict[str, str]:
    """{function name: what precedes it} of every function prototype in brdfz.h (prototypes start
    in column 0; struct members and function-pointer fields are indented)."""
    return {m.group(2): m.group(1) for m in re.finditer(r"(?m)^([A-Za-z_][\w \*]*?)\b(brdfz_\w+)\s*\(", _header_code())}


def _version_macros() -> tuple[int, int, int]:
    text = open(HEADER).read()
    return tuple(int(re.search(rf"#define BRDFZ_VERSION_{k} (\d+)", text).group(1)) for k in ("MAJOR", "MINOR", "PATCH"))


def test_every_public_function_is_marked_brdfz_api():
    declared = _declared()
    assert len(declared) >= 27 and "brdfz_open_memory" in declared and "brdfz_version_string" in declared
    unmarked = sorted(name for name, before in declared.items() if not before.startswith("BRDFZ_API "))
    assert unmarked == []


def test_shared_library_exports_only_the_public_api(native):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm")
    r = subprocess.run([nm, "-D", "--defined-only", native.shared], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    exported = {line.split()[-1] for line in r.stdout.splitlines() if line.strip()}
    assert not any(name.startswith("bz_") for name in exported), sorted(exported)
    assert exported == set(_declared())


def test_version_macros_and_calls_agree(native):
    major, minor, patch = _version_macros()
    lib = native.lib.c
    lib.brdfz_version_number.restype = ctypes.c_uint
    lib.brdfz_version_number.argtypes = []
    lib.brdfz_version_string.restype = ctypes.c_char_p
    lib.brdfz_version_string.argtypes = []
    assert lib.brdfz_version_number() == major * 10000 + minor * 100 + patch
    assert lib.brdfz_version_string().decode() == f"{major}.{minor}.{patch}"
    r = subprocess.run([native.brdfzc, "--version"], capture_output=True, text=True)
    assert (r.returncode, r.stderr) == (0, "")
    assert r.stdout == f"brdfzc {major}.{minor}.{patch} (libbrdfz {major}.{minor}.{patch})\n"


PROGRAM = r"""
#include <stdio.h>
#include <string.h>
#include "brdfz.h"

#if BRDFZ_VERSION_NUMBER != BRDFZ_VERSION_MAJOR * 10000 + BRDFZ_VERSION_MINOR * 100 + BRDFZ_VERSION_PATCH
#error "BRDFZ_VERSION_NUMBER"
#endif

int main(int argc, char **argv)
{
    int i;
    if (brdfz_version_number() != BRDFZ_VERSION_NUMBER || strcmp(brdfz_version_string(), BRDFZ_VERSION_STRING) != 0)
        return 3;
    printf("%s %u\n", BRDFZ_VERSION_STRING, (unsigned)BRDFZ_VERSION_NUMBER);
    for (i = 1; i < argc; i++) {
        brdfz_archive *arc;
        brdfz_error err;
        int a = -1, b = -1, c = -1, d = -1;
        if (brdfz_open_file(argv[i], NULL, &arc, &err) != BRDFZ_OK)
            return 4;
        brdfz_format_version(arc, &a, &b);
        brdfz_version(arc, &c, &d);
        printf("%d.%d %d.%d\n", a, b, c, d);
        brdfz_close(arc);
    }
    brdfz_format_version(NULL, &i, NULL);
    return i;
}
"""


def test_a_program_sees_the_library_and_format_versions(native, tmp_path):
    src = tmp_path / "versions.c"
    src.write_text(PROGRAM)
    exe = str(tmp_path / "versions")
    r = subprocess.run([compiler(), "-std=c99", "-Wall", "-Werror", f"-I{os.path.join(NATIVE, 'include')}", str(src),
                        native.static, "-lzstd", "-lm", "-o", exe], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    files = [os.path.join(VECTORS, "golden", f) for f in ("minor-version.brdfz", "mainnet-float32.brdfz",
                                                          "v2-library.brdfz")]
    r = subprocess.run([exe, *files], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    major, minor, patch = _version_macros()
    assert r.stdout.splitlines() == [f"{major}.{minor}.{patch} {major * 10000 + minor * 100 + patch}",
                                     "1.9 1.9", "1.0 1.0", "2.0 2.0"]


# ------------------------------------------------------------------------------ dependency graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the directed graph as a list of nodes, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def _includes() -> dict[str, set[str]]:
    graph = {}
    for path in glob.glob(os.path.join(SRC, "*.[ch]")):
        graph[os.path.basename(path)] = set(re.findall(r'(?m)^#include "([^"]+)"', open(path).read())) - {"brdfz.h"}
    return graph


def test_the_include_graph_is_a_dag_with_the_readers_below_archive_c():
    graph = _includes()
    assert _cycle(graph) is None, _cycle(graph)
    # the readers' entry points are declared apart from what they share, and only their caller and
    # the readers themselves include that declaration
    users = sorted(name for name, inc in graph.items() if "decode.h" in inc)
    assert users == ["archive.c", "decode_v1.c", "decode_v2.c"]
    code = {name: open(os.path.join(SRC, name)).read() for name in graph}
    assert [name for name, text in code.items() if re.search(r"\bbz_decode_v[12]\s*\(", text) and name.endswith(".h")] == [
        "decode.h"]
    for reader in ("decode_v1.c", "decode_v2.c", "archive_body.c"):
        assert "archive.h" not in graph[reader]


def test_no_object_depends_on_the_public_entry_points(native):
    """Symbols: object A uses object B when A references a symbol B defines. That graph is a DAG,
    archive.o uses the readers, and nothing in the library uses archive.o."""
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm")
    objects = sorted(glob.glob(os.path.join(native.folder, "obj", "*.o")))
    assert len(objects) >= 15
    defined, undefined = {}, {}
    for obj in objects:
        name = os.path.basename(obj)
        out = subprocess.run([nm, obj], capture_output=True, text=True, check=True).stdout
        defined[name] = {line.split()[-1] for line in out.splitlines() if re.match(r"^[0-9a-f]+ [TDBR] ", line)}
        undefined[name] = {line.split()[-1] for line in out.splitlines() if re.match(r"^\s+U ", line)}
    uses = {a: {b for b in defined if b != a and undefined[a] & defined[b]} for a in defined}
    assert _cycle(uses) is None, _cycle(uses)
    assert {"decode_v1.o", "decode_v2.o"} <= uses["archive.o"]
    assert [a for a, used in uses.items() if "archive.o" in used] == []
    assert "archive_body.o" in uses["decode_v1.o"] and "archive_body.o" in uses["decode_v2.o"]
