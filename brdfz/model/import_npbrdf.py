"""Convert the paper's released NP model (``npbrdf_reference.npz``) into a brdfz model folder.

The released weights (Zheng et al. 2021, repository Rendering-at-ZJU/NPs-BRDF, MIT licence) are
plain dense layers ``y = relu(x @ w + b)``. The graphs are built with the same ``onnx.helper``
code and node names as ``brdfz export-model`` (so ``brdfz train --init-from`` reads them back),
and the model's conventions (feature map, value mapping, encoder input, RGL convention), its
trait directions and its provenance go into ``model.json`` as data. Needs ``numpy`` and ``onnx``.
"""

from __future__ import annotations

import hashlib
import json
import os

import numpy as np

from ..conventions import RELEASED_NPBRDF
from ..errors import BrdfzError
from .export import _mlp_nodes, _model, _write

SOURCE = {
    "repository": "https://github.com/Rendering-at-ZJU/NPs-BRDF",
    "commit": "c471c99f",
    "paper": "Zheng, Zheng, Zhou, Ren: A Compact Representation of Measured BRDFs Using Neural "
             "Processes. ACM TOG 41(2), 2021",
    "licence": "MIT (LICENSE-NPs-BRDF.txt in this folder)",
    "converted_from": "npbrdf_reference.npz (the released Keras h5 weights as numpy arrays)",
}
LICENCE_FILE = "LICENSE-NPs-BRDF.txt"
REQUIRED = ([f"dec.{i}.{p}" for i in range(7) for p in "wb"] + [f"enc.{i}.{p}" for i in range(3) for p in "wb"]
            + [f"agg.{i}.{p}" for i in range(3) for p in "wb"]
            + ["agg.mu.w", "agg.mu.b", "agg.logvar.w", "agg.logvar.b"])


def load_released(path: str) -> dict:
    try:
        with np.load(path) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as e:
        raise BrdfzError(f"not a readable npz ({e})", path) from None
    missing = [k for k in REQUIRED if k not in arrays]
    if missing:
        raise BrdfzError(f"not the released NP model: missing arrays {', '.join(missing[:4])}", path)
    for k in REQUIRED:
        if not np.all(np.isfinite(arrays[k])):
            raise BrdfzError(f"array {k} holds NaN or infinite values", path)
    if arrays["dec.0.w"].shape[0] != 4 + arrays["agg.mu.w"].shape[1]:
        raise BrdfzError("decoder input width is not 4 features + latent size", path)
    return arrays


def _layers(a: dict, prefix: str, n: int):
    return [(a[f"{prefix}.{i}.w"], a[f"{prefix}.{i}.b"]) for i in range(n)]


def decoder_graph(a: dict) -> bytes:
    """x [N, 4], z [1, d] -> y [N, 3]: z's share of the first layer is computed once per call."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    w0, b0 = a["dec.0.w"], a["dec.0.b"]
    d = w0.shape[0] - 4
    inits = [numpy_helper.from_array(np.ascontiguousarray(w0[:4], np.float32), "g_in.wx"),
             numpy_helper.from_array(np.ascontiguousarray(w0[4:], np.float32), "g_in.wz"),
             numpy_helper.from_array(np.ascontiguousarray(b0, np.float32), "g_in.b")]
    nodes = [helper.make_node("MatMul", ["z", "g_in.wz"], ["zb"]),
             helper.make_node("Add", ["zb", "g_in.b"], ["bias0"]),
             helper.make_node("MatMul", ["x", "g_in.wx"], ["xw"]),
             helper.make_node("Add", ["xw", "bias0"], ["h0"]),
             helper.make_node("Relu", ["h0"], ["h0r"])]
    out = _mlp_nodes(helper, numpy_helper, "g", "h0r", [(a[f"dec.{i}.w"], a[f"dec.{i}.b"]) for i in range(1, 7)],
                     True, inits, nodes)
    nodes.append(helper.make_node("Identity", [out], ["y"]))
    graph = helper.make_graph(
        nodes, "npbrdf_decoder",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["N", 4]),
         helper.make_tensor_value_info("z", TensorProto.FLOAT, [1, d])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["N", 3])], inits)
    onnx.checker.check_graph(graph)
    return _model(helper, graph, "released NP decoder g(x, z) -> mapped RGB (Zheng et al. 2021)")


def encoder_graph(a: dict) -> bytes:
    """obs [N, 7] = [x, y] -> rsum [1, 64]: the sum of h over the points (the caller divides)."""
    from onnx import TensorProto, helper, numpy_helper

    inits, nodes = [], []
    out = _mlp_nodes(helper, numpy_helper, "h", "obs", _layers(a, "enc", 3), True, inits, nodes)
    inits.append(numpy_helper.from_array(np.array([0], np.int64), "axis0"))
    nodes.append(helper.make_node("ReduceSum", [out, "axis0"], ["rsum"], keepdims=1))
    r = a["enc.2.w"].shape[1]
    graph = helper.make_graph(
        nodes, "npbrdf_encoder", [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", 7])],
        [helper.make_tensor_value_info("rsum", TensorProto.FLOAT, [1, r])], inits)
    return _model(helper, graph, "released NP encoder: sum over points of h([x, y])")


def aggregator_graph(a: dict) -> bytes:
    from onnx import TensorProto, helper, numpy_helper

    inits, nodes = [], []
    s = _mlp_nodes(helper, numpy_helper, "a", "r", _layers(a, "agg", 3), True, inits, nodes)
    mu = _mlp_nodes(helper, numpy_helper, "mu", s, [(a["agg.mu.w"], a["agg.mu.b"])], False, inits, nodes)
    lv = _mlp_nodes(helper, numpy_helper, "logvar", s, [(a["agg.logvar.w"], a["agg.logvar.b"])], False, inits, nodes)
    nodes += [helper.make_node("Identity", [mu], ["mu"]), helper.make_node("Identity", [lv], ["logvar"])]
    r, d = a["agg.0.w"].shape[0], a["agg.mu.w"].shape[1]
    graph = helper.make_graph(
        nodes, "npbrdf_aggregator", [helper.make_tensor_value_info("r", TensorProto.FLOAT, [1, r])],
        [helper.make_tensor_value_info("mu", TensorProto.FLOAT, [1, d]),
         helper.make_tensor_value_info("logvar", TensorProto.FLOAT, [1, d])], inits)
    return _model(helper, graph, "released NP aggregator a(mean r) -> (mu, log sigma^2)")


def config_of(a: dict) -> dict:
    """The architecture in brdfz's NPConfig terms (so training code can rebuild it)."""
    return {
        "latent_dim": int(a["agg.mu.w"].shape[1]),
        "enc_widths": [int(a[f"enc.{i}.w"].shape[1]) for i in range(3)],
        "agg_widths": [int(a[f"agg.{i}.w"].shape[1]) for i in range(3)],
        "dec_widths": [int(a[f"dec.{i}.w"].shape[1]) for i in range(6)],
        "n_features": 4, "n_channels": 3, "sigma_err": 0.2, "output_bias_init": 1.0,
    }


# Full-table decodes evaluate every 4th phi_d bin and interpolate: as good as all bins, at a
# quarter of the time (benchmarks/latent_decode.py; int8 graphs lost 0.5-7 dB instead).
PHI_D_STRIDE = 4


def convert(npz_path: str, out_dir: str, name: str = "npbrdf-zheng2021", force: bool = False,
            int8: bool = False) -> dict:
    """Write the model folder; returns its manifest. Deterministic: same npz, same bytes.

    ``int8``: also write ``decoder_int8.onnx`` (dynamic int8, first and last 400-wide layers in
    fp32) for measurement; the manifest keeps fp32 table decodes (``table_precision``).
    """
    a = load_released(npz_path)
    if os.path.exists(os.path.join(out_dir, "model.json")) and not force:
        raise BrdfzError("model folder exists (use -f to overwrite)", out_dir)
    os.makedirs(out_dir, exist_ok=True)
    graphs = {"decoder": decoder_graph(a), "encoder": encoder_graph(a), "aggregator": aggregator_graph(a)}
    for key, data in graphs.items():
        _write(os.path.join(out_dir, f"{key}.onnx"), data)
    manifest = {
        "format": "brdfz-model/1",
        "name": name,
        "config": config_of(a),
        "conventions": RELEASED_NPBRDF,
        "decoder_sha256": hashlib.sha256(graphs["decoder"]).hexdigest(),
        "files": {k: f"{k}.onnx" for k in graphs},
        "source": SOURCE,
        # The released below-horizon encoder sum: the encoder's h(x, 0) summed over every grid
        # entry below the horizon, so a full-grid mean can be formed from the valid entries alone.
        "full_grid": below_horizon_rsum(a),
        "table_decode": {"phi_d_stride": PHI_D_STRIDE},
        "table_precision": "fp32",
    }
    if int8:
        manifest["files"]["decoder_int8"] = "decoder_int8.onnx"
    if "latents" in a:
        lat = np.asarray(a["latents"], np.float64)[:, 0]
        manifest["latent_stats"] = {"mean": [float(v) for v in lat.mean(0)], "std": [float(v) for v in lat.std(0)],
                                    "count": int(lat.shape[0]),
                                    "source": "the released latents of the 151 training materials"}
    if "traits" in a and "trait_names" in a:
        manifest["traits"] = {
            "names": [str(n) for n in a["trait_names"]],
            "vectors": [[float(v) for v in row] for row in np.asarray(a["traits"], np.float32)],
            "source": "released with the model (npbrdf_reference.npz `traits`): normals of linear SVM "
                      "hyperplanes separating materials by perceptual trait (paper §7.2)",
        }
    previous = _previous_manifest(out_dir)
    if previous.get("mainnet", {}).get("decoder_sha256") == manifest["decoder_sha256"] and \
            "hypernet" in previous.get("files", {}):  # a hyperNet distilled from this very decoder stays
        manifest["mainnet"] = previous["mainnet"]
        manifest["files"]["hypernet"] = previous["files"]["hypernet"]
    if int8:
        _write(os.path.join(out_dir, "decoder_int8.onnx"), int8_decoder(graphs["decoder"]))
    notice = os.path.join(os.path.dirname(os.path.abspath(npz_path)), LICENCE_FILE)
    if os.path.isfile(notice):  # the MIT notice travels with the weights
        with open(notice, "rb") as f:
            _write(os.path.join(out_dir, LICENCE_FILE), f.read())
    _write(os.path.join(out_dir, "model.json"), (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode())
    return manifest


def _previous_manifest(out_dir: str) -> dict:
    try:
        with open(os.path.join(out_dir, "model.json")) as f:
            return json.load(f)
    except (OSError, ValueError):
        return {}


def int8_decoder(decoder: bytes, keep_fp32=("g.0.mm", "g.5.mm")) -> bytes:
    """Dynamic int8 quantization (per-channel weights) of the decoder, some layers kept in fp32."""
    import tempfile

    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic

    m = onnx.load_from_string(decoder)
    for n in m.graph.node:  # quantize_dynamic selects nodes by name
        n.name = n.output[0]
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = os.path.join(tmp, "d.onnx"), os.path.join(tmp, "q.onnx")
        onnx.save(m, src)
        quantize_dynamic(src, dst, weight_type=QuantType.QInt8, per_channel=True,
                         nodes_to_exclude=["xw", "zb", *keep_fp32])
        with open(dst, "rb") as f:
            return f.read()


def below_horizon_rsum(a: dict) -> dict:
    """Sum of h([x, 0]) over the MERL grid entries below the horizon, and the grid counts."""
    from ..brdf import merl_geometric_mask, merl_grid_angles
    from ..conventions import Conventions

    conv = Conventions.from_manifest({"conventions": RELEASED_NPBRDF})
    mask = merl_geometric_mask()
    th, td, pd = (g[~mask] for g in merl_grid_angles())
    x = conv.angle_features(th, td, pd).astype(np.float64)
    h = np.concatenate([x, np.zeros((x.shape[0], 3))], axis=1)
    for i in range(3):
        h = np.maximum(h @ a[f"enc.{i}.w"].astype(np.float64) + a[f"enc.{i}.b"], 0)
    return {"grid_entries": int(mask.size), "below_horizon_entries": int((~mask).sum()),
            "below_horizon_rsum": [float(v) for v in h.sum(axis=0)]}
