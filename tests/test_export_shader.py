"""brdfz export-shader: the generated GLSL runs in WebGL2 (headless Chromium), the generated C is
compiled by gcc, and both agree with the float64 reference on golden and real mainNet entries."""

import glob
import os
import re
import shutil

import numpy as np
import pytest

from brdfz.archive import Archive, MainnetEntry, read_archive, write_archive
from brdfz.export import c_source, float32_literal, glsl_source
from brdfz.export.check import (
    CProgram, WebGLEvaluator, all_pairs, c_compiler, direction_pairs, eval_c, reference_eval, relative_error,
    webgl_unavailable,
)
from helpers import need_shared, run_main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GOLDEN = sorted(glob.glob(os.path.join(ROOT, "spec", "vectors", "golden", "*mainnet*.brdfz")))
DTYPES = ("float32", "float16", "int8", "mixed", "mixed8")
# Relative errors |got - ref| / max(|ref|, 1e-3 1/sr) (a white Lambertian is 0.318 1/sr): where f_r
# is tiny the mapped output y is tiny too, and one float32 ulp of a feature, which no float32
# implementation of the spec avoids, moves f_r by up to ~1e-7 1/sr; so below 1e-3 1/sr the
# tolerances act as absolute errors of 1e-6 (GLSL) and 1e-7 (C) 1/sr.
FLOOR = 1e-3
GLSL_TOLERANCE = 1e-3  # against the spec's reference (float32 network)
C_TOLERANCE = 1e-4     # against the float64 network (the C code accumulates in double)


def run(args):
    """(exit code, stdout text, stderr text) of ``brdfz ARGS`` run in-process."""
    r = run_main(*args)
    return r.returncode, r.stdout, r.stderr


def golden_entries():
    out = [e for f in GOLDEN for e in read_archive(f).entries if e.kind == "mainnet"]
    assert sorted(e.dtype for e in out) == sorted(DTYPES)  # every dtype has a golden vector
    return out


@pytest.fixture(scope="module")
def pairs():
    groups = direction_pairs()
    return groups, all_pairs(groups)


@pytest.fixture(scope="module")
def real_entries(tmp_path_factory):
    """mainNets fitted to 2 RGL measurements and 2 NBRDF MERL tables, each stored in every dtype
    (the fitted float32 layers re-quantized), written to a library file and read back."""
    from brdfz.corpus.nbrdf import NbrdfFits, materialize_nbrdf

    rgl = [need_shared("data", "rgl", f) for f in ("cardboard_rgb.bsdf", "satin_purple_rgb.bsdf")]
    fits = NbrdfFits(need_shared("data", "nbrdf", "merl_nbrdf_shared.npz"))
    d = tmp_path_factory.mktemp("real")
    merl = [path for _, path, _ in materialize_nbrdf(str(d), ["ss440", "yellow-matte-plastic"], fits)]
    fitted = []
    for src in rgl + merl:
        out = d / (os.path.basename(src).split(".")[0] + ".brdfz")
        fast = ["--fraction", "0.05"] if src.endswith(".binary") else []  # 1.5M MERL bins: a sample is plenty
        code, _, err = run(["encode", src, "-o", out, "--mode", "mainnet", "--dtype", "float32",
                            "--finetune-steps", "100", "--iterations", "1", "-q", *fast])
        assert code == 0, err
        fitted += read_archive(str(out)).entries
    lib = d / "real.brdfz"
    write_archive(Archive([MainnetEntry(f"{e.name}-{dt}", e.layers, dt) for e in fitted for dt in DTYPES]), str(lib))
    return read_archive(str(lib)).entries


def odd_literal_entry():
    """A small net whose weights need every kind of literal: integers, -0, 1e-05, subnormals, large."""
    rng = np.random.default_rng(3)
    W1 = rng.normal(0, 0.5, (4, 5)).astype(np.float32)
    W1.flat[:5] = [3.0, -0.0, 1e-05, 2.0 ** -149, 1.1754944e-38]
    W1[2, 4] = 1e30  # its neuron feeds nothing: W2's row 4 is zero
    b1 = np.array([0.5, 0.0, 0.25, -1.0, 2.0], np.float32)
    W2 = rng.normal(0, 0.5, (5, 3)).astype(np.float32)
    W2[4] = [0.0, -0.0, 0.0]
    W2[0, 0] = 1e-30
    return MainnetEntry("odd literals \"*/ \u00e9", [(W1, b1), (W2, np.array([1.0, 0.5, 1.5], np.float32))])


def worst_by_group(groups, got, ref, floor):
    err = relative_error(got, ref, floor)
    out, start = {}, 0
    for name, (wi, _) in groups.items():
        out[name] = float(err[start:start + len(wi)].max())
        start += len(wi)
    return out


def check_agreement(groups, got, ref, tolerance, floor, label):
    worst = worst_by_group(groups, got, ref, floor)
    assert max(worst.values()) <= tolerance, f"{label}: worst relative error per group {worst}"
    below = slice(len(all_pairs(groups)[0]) - len(groups["below the horizon"][0]), None)
    assert np.all(got[below] == 0), f"{label}: f_r must be exactly 0 below the horizon"
    assert np.all(np.isfinite(got)) and np.all(got >= 0)


# --- literals ------------------------------------------------------------------------------------

def test_every_float32_literal_reads_back_exactly():
    rng = np.random.default_rng(0)
    bits = rng.integers(0, 2 ** 32, 200_000, dtype=np.uint64).astype(np.uint32)
    vals = bits.view(np.float32)
    vals = np.concatenate([vals[np.isfinite(vals)], np.array(
        [0.0, -0.0, 1.0, 3.0, 1e-05, 2.0 ** -149, 1.1754942e-38, 3.4028235e38, -65504.0], np.float32)])
    for lang in ("glsl", "c"):
        lits = [float32_literal(v, lang) for v in vals]
        assert all(("." in s or "e" in s) and (s.endswith("f") == (lang == "c")) for s in lits)
        back = np.array([float(s.rstrip("f")) for s in lits]).astype(np.float32)
        assert np.array_equal(back.view(np.uint32), vals.view(np.uint32))


@pytest.mark.skipif(c_compiler() is None, reason="needs a C compiler (gcc or cc)")
def test_c_arrays_hold_the_stored_weights_bit_for_bit(tmp_path):
    """The compiler's own parse of every literal: a C program prints the arrays' bits."""
    entry = read_archive(GOLDEN[-1]).entries[0]
    src = c_source(entry, prefix="w")
    names = re.findall(r"static const float (w_[WB]\d+)\[(\d+)\]", src)
    printer = "\n".join(f'    for (i = 0; i < {n}; ++i) {{ memcpy(&u, &{name}[i], 4); printf("%u\\n", u); }}'
                        for name, n in names)
    (tmp_path / "dump.c").write_text(src + "#include <stdio.h>\n#include <string.h>\nint main(void)\n{\n"
                                     "    unsigned int u;\n    int i;\n" + printer + "\n    return 0;\n}\n")
    import subprocess

    subprocess.run([c_compiler(), "-std=c99", "-O2", "-Wno-unused-function", "-o", str(tmp_path / "dump"),
                    str(tmp_path / "dump.c"), "-lm"], check=True)
    got = np.array(subprocess.run([str(tmp_path / "dump")], capture_output=True, text=True, check=True)
                   .stdout.split(), dtype=np.uint64).astype(np.uint32)
    want = np.concatenate([t.ravel() for W, b in entry.stored_layers() for t in (W, b)]).view(np.uint32)
    assert [n for n, _ in names] == [f"w_{k}{i}" for i in range(1, len(entry.widths)) for k in "WB"]
    assert np.array_equal(got, want)


# --- C ---------------------------------------------------------------------------------------------

@pytest.mark.skipif(c_compiler() is None, reason="needs a C compiler (gcc or cc)")
def test_c_matches_the_reference_on_golden_entries(pairs):
    groups, (wi, wo) = pairs
    entries = golden_entries() + [odd_literal_entry()]
    results = eval_c({f"m{k}": c_source(e, f"m{k}") for k, e in enumerate(entries)}, wi, wo)
    for e, got in zip(entries, results):
        check_agreement(groups, got, reference_eval(e, wi, wo, "float64"), C_TOLERANCE, FLOOR, f"C {e!r}")
        check_agreement(groups, got, reference_eval(e, wi, wo), GLSL_TOLERANCE, FLOOR, f"C {e!r} vs float32 network")


@pytest.mark.slow  # four mainNet fits
@pytest.mark.skipif(c_compiler() is None, reason="needs a C compiler (gcc or cc)")
def test_c_matches_the_reference_on_real_entries_in_every_dtype(pairs, real_entries):
    groups, (wi, wo) = pairs
    results = eval_c({f"m{k}": c_source(e, f"m{k}") for k, e in enumerate(real_entries)}, wi, wo)
    assert sorted({e.dtype for e in real_entries}) == sorted(DTYPES) and len(real_entries) == 20
    for e, got in zip(real_entries, results):
        check_agreement(groups, got, reference_eval(e, wi, wo, "float64"), C_TOLERANCE, FLOOR, f"C {e!r}")


@pytest.mark.skipif(c_compiler() is None, reason="needs a C compiler (gcc or cc)")
def test_two_prefixed_c_materials_share_one_translation_unit(tmp_path, pairs):
    groups, (wi, wo) = pairs
    a, b = golden_entries()[:2]
    for name, e in (("a", a), ("b", b)):
        code, _, err = run(["export-shader", _archive_of(tmp_path, e), "--entry", e.name, "--lang", "c",
                            "--prefix", f"mat_{name}", "-o", tmp_path / f"{name}.c"])
        assert code == 0, err
    both = (tmp_path / "a.c").read_text() + (tmp_path / "b.c").read_text()
    prog = CProgram({"both": both}, str(tmp_path / "build"), prefixes=["mat_a", "mat_b"])
    for k, e in enumerate((a, b)):
        check_agreement(groups, prog.eval(k, wi, wo), reference_eval(e, wi, wo, "float64"), C_TOLERANCE, FLOOR, f"C {e!r}")


def _archive_of(tmp_path, entry):
    path = tmp_path / f"{entry.dtype}-{len(entry.widths)}.brdfz"
    if not path.exists():
        write_archive(Archive([entry]), str(path))
    return path


# --- GLSL in WebGL2 --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def webgl():
    why = webgl_unavailable()
    if why:
        pytest.skip(f"GLSL check {why}")
    with WebGLEvaluator() as ev:
        why = ev.unavailable()
        if why:
            pytest.skip(f"GLSL check: {why}")
        yield ev


@pytest.mark.slow  # a browser
def test_glsl_matches_the_reference_in_webgl2(webgl, pairs, real_entries):
    """Golden entries (every dtype), a net of odd literals, and the real fits: every dtype and
    every material once (dtype k from material k mod 4; one compilation takes seconds here)."""
    groups, (wi, wo) = pairs
    real = [real_entries[(k % 4) * len(DTYPES) + k] for k in range(len(DTYPES))]
    assert [e.dtype for e in real] == list(DTYPES) and len({e.name.rsplit("-", 1)[0] for e in real}) == 4
    for e in golden_entries() + [odd_literal_entry()] + real:
        got = webgl.eval({"m": glsl_source(e, "m")}, wi, wo)[0]
        check_agreement(groups, got, reference_eval(e, wi, wo), GLSL_TOLERANCE, FLOOR, f"GLSL {e!r}")


@pytest.mark.slow  # a browser
def test_two_prefixed_glsl_materials_compile_in_one_shader(webgl, pairs, tmp_path):
    groups, (wi, wo) = pairs
    a, b = golden_entries()[1:3]
    sources = {}
    for prefix, e in (("mat_a", a), ("mat_b", b)):
        code, out, err = run(["export-shader", _archive_of(tmp_path, e), "--entry", e.name, "--lang", "glsl",
                              "--prefix", prefix])
        assert code == 0, err
        sources[prefix] = out
    results = webgl.eval(sources, wi, wo)  # one fragment shader holding both
    for e, got in zip((a, b), results):
        check_agreement(groups, got, reference_eval(e, wi, wo), GLSL_TOLERANCE, FLOOR, f"GLSL {e!r}")
    assert not np.array_equal(results[0], results[1])


@pytest.mark.slow  # a browser
def test_glsl_that_does_not_compile_is_reported(webgl, pairs):
    _, (wi, wo) = pairs
    with pytest.raises(RuntimeError, match="compile"):
        webgl.eval({"m": glsl_source(golden_entries()[0], "m").replace("max(a, vec4(0.0))", "max(a, 0)")},
                   wi[:4], wo[:4])


@pytest.mark.skipif(shutil.which("glslangValidator") is None, reason="needs glslangValidator (apt-get install glslang-tools)")
@pytest.mark.parametrize("version", ["330 core", "300 es"])
def test_glsl_is_valid_desktop_330_and_es_300(version, tmp_path):
    """The Khronos reference compiler accepts the code as desktop GLSL 3.30 and GLSL ES 3.00 (the
    browser test runs ES 3.00 only), two prefixed materials in one shader; a broken one it rejects."""
    import subprocess

    a, b = golden_entries()[2:4]
    head = f"#version {version}\n" + ("precision highp float;\n" if "es" in version else "") + "out vec4 o_color;\n"
    main_fn = "void main() { o_color = vec4(mat_a_eval(vec3(0.0, 0.6, 0.8), vec3(0.0, -0.6, 0.8))" \
              " + mat_b_eval(vec3(0.6, 0.0, 0.8), vec3(0.0, 0.0, 1.0)), 1.0); }\n"
    good = head + glsl_source(a, "mat_a") + glsl_source(b, "mat_b") + main_fn
    for name, text, ok in (("good", good, True), ("bad", good.replace("= mat_a_features(", "= mat_a_featurez("), False)):
        path = tmp_path / f"{name}.frag"
        path.write_text(text)
        r = subprocess.run(["glslangValidator", str(path)], capture_output=True, text=True)
        assert (r.returncode == 0) == ok, r.stdout + r.stderr


# --- the command -----------------------------------------------------------------------------------

def test_stdout_output_file_and_force(tmp_path):
    lib = GOLDEN[0]
    entry = read_archive(lib).entries[0]
    code, out, err = run(["export-shader", lib, "--entry", entry.name, "--lang", "glsl"])
    assert code == 0 and err == "" and out == glsl_source(entry)
    assert "vec3 brdfz_eval(vec3 wi, vec3 wo)" in out
    target = tmp_path / "m.c"
    code, out, _ = run(["export-shader", lib, "--entry", entry.name, "--lang", "c", "-o", target])
    assert code == 0 and out == "" and target.read_text() == c_source(entry)
    target.write_text("mine")
    code, _, err = run(["export-shader", lib, "--entry", entry.name, "--lang", "c", "-o", target])
    assert code == 1 and "already exists" in err and str(target) in err and target.read_text() == "mine"
    code, _, _ = run(["export-shader", lib, "--entry", entry.name, "--lang", "c", "-o", target, "-f",
                      "--prefix", "gold"])
    assert code == 0 and target.read_text() == c_source(entry, prefix="gold")
    assert not [p for p in os.listdir(tmp_path) if p != "m.c"]  # no temporary file left behind


def test_prefix_renames_every_global_symbol():
    entry = golden_entries()[2]
    for lang, src in (("glsl", glsl_source(entry, "car_paint")), ("c", c_source(entry, "car_paint"))):
        defined = re.findall(r"^(?:static )?(?:const )?(?:float|vec3|vec4|void|mat4) (\w+)", src, re.M)
        assert defined and all(n.startswith("car_paint_") for n in defined), (lang, defined)
        assert "brdfz_" not in src


@pytest.mark.parametrize("args, message", [
    (["--entry", "nope", "--lang", "glsl"], "entry 'nope' not found"),
    (["--entry", "gold-metallic-paint", "--lang", "c"], "is a latent entry; convert it to a mainnet entry first "
                                                        "(brdfz convert"),
    (["--entry", "brdfz-np-7d-v1", "--lang", "c"], "is a model entry, not a mainnet entry"),
    (["--entry", "blue-acrylic.mlp", "--lang", "c", "--prefix", "2x"], "invalid prefix '2x'"),
    (["--entry", "blue-acrylic.mlp", "--lang", "c", "--prefix", "gl_x"], "invalid prefix 'gl_x'"),
    (["--entry", "blue-acrylic.mlp", "--lang", "glsl", "--prefix", "a__b"], "invalid prefix 'a__b'"),
    (["--entry", "blue-acrylic.mlp", "--lang", "c", "--prefix", "_x"], "invalid prefix '_x'"),
])
def test_errors_are_one_line(args, message, tmp_path):
    lib = os.path.join(ROOT, "spec", "vectors", "golden", "library.brdfz")
    code, out, err = run(["export-shader", lib, *args, "-o", tmp_path / "x.glsl"])
    assert code == 1 and out == "" and message in err and lib in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not os.listdir(tmp_path)


def test_a_bad_archive_is_one_line(tmp_path):
    bad = tmp_path / "bad.brdfz"
    bad.write_bytes(open(GOLDEN[0], "rb").read()[:-7])  # truncated
    for path in (bad, os.path.join(ROOT, "spec", "vectors", "malformed", "bad-magic-text.brdfz"), tmp_path / "none"):
        code, out, err = run(["export-shader", path, "--entry", "m", "--lang", "glsl", "-o", tmp_path / "x.glsl"])
        assert code == 1 and out == "" and str(path) in err and err.count("\n") == 1, err
    assert sorted(os.listdir(tmp_path)) == ["bad.brdfz"]
