"""Export a trained model to the ONNX graphs the runtime uses (needs the ``onnx`` package).

The graphs are built directly from the weights with ``onnx.helper`` rather than traced: they are
plain MLPs, the bytes are deterministic for given weights, and the structure is chosen for speed:
the decoder computes z's contribution to its first layer once per call (z @ Wz + b), which is
exactly "folding the latent into the first layer's bias".

Graphs (opset 17, float32):
  decoder.onnx     x [N, 4], z [1, d]  -> y [N, 3]             (mapped values, >= 0)
  encoder.onnx     obs [N, 7] = [x, y] -> rsum [1, R]          (sum of h over the N points)
  aggregator.onnx  r [1, R] (mean of h) -> mu [1, d], logvar [1, d]
  hypernet.onnx    z [1, d]            -> params [1, P]        (mainNet weights, flat)
  mainnet_L.onnx   x [N, 4], W0, b0, ..., W{L-1}, b{L-1} -> y   (weights as inputs: any widths)
"""

from __future__ import annotations

import numpy as np


def _mlp_nodes(helper, numpy_helper, prefix, inp, layers, final_relu, inits, nodes):
    """Dense layers y = relu(x @ W + b); returns the output name."""
    cur = inp
    for i, (w, b) in enumerate(layers):
        wn, bn = f"{prefix}.{i}.w", f"{prefix}.{i}.b"
        inits += [numpy_helper.from_array(np.ascontiguousarray(w, np.float32), wn),
                  numpy_helper.from_array(np.ascontiguousarray(b, np.float32), bn)]
        mm, add = f"{prefix}.{i}.mm", f"{prefix}.{i}.add"
        nodes += [helper.make_node("MatMul", [cur, wn], [mm]), helper.make_node("Add", [mm, bn], [add])]
        cur = add
        if i < len(layers) - 1 or final_relu:
            nodes.append(helper.make_node("Relu", [add], [f"{prefix}.{i}.relu"]))
            cur = f"{prefix}.{i}.relu"
    return cur


def _model(helper, graph, doc: str) -> bytes:
    model = helper.make_model(graph, producer_name="brdfz", opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    model.doc_string = doc
    return model.SerializeToString()


def _linear(module):
    return module.weight.detach().float().numpy().T, module.bias.detach().float().numpy()


def decoder_onnx(model) -> bytes:
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    cfg = model.cfg
    inits, nodes = [], []
    wx, b0 = _linear(model.g_x)
    wz = model.g_z.weight.detach().float().numpy().T
    inits += [numpy_helper.from_array(wx.astype(np.float32), "g_in.wx"),
              numpy_helper.from_array(wz.astype(np.float32), "g_in.wz"),
              numpy_helper.from_array(b0.astype(np.float32), "g_in.b")]
    nodes += [helper.make_node("MatMul", ["z", "g_in.wz"], ["zb"]),
              helper.make_node("Add", ["zb", "g_in.b"], ["bias0"]),  # once per call: the folded bias
              helper.make_node("MatMul", ["x", "g_in.wx"], ["xw"]),
              helper.make_node("Add", ["xw", "bias0"], ["h0"]),
              helper.make_node("Relu", ["h0"], ["h0r"])]
    layers = [_linear(m) for m in model.g if isinstance(m, onnx_linear_type())]
    out = _mlp_nodes(helper, numpy_helper, "g", "h0r", layers, True, inits, nodes)
    nodes.append(helper.make_node("Identity", [out], ["y"]))
    graph = helper.make_graph(
        nodes, "brdfz_decoder",
        [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["N", cfg.n_features]),
         helper.make_tensor_value_info("z", TensorProto.FLOAT, [1, cfg.latent_dim])],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["N", cfg.n_channels])], inits)
    onnx.checker.check_graph(graph)
    return _model(helper, graph, "brdfz NP decoder g(x, z) -> mapped RGB")


def encoder_onnx(model) -> bytes:
    from onnx import TensorProto, helper, numpy_helper

    cfg = model.cfg
    inits, nodes = [], []
    layers = [_linear(m) for m in model.h if isinstance(m, onnx_linear_type())]
    out = _mlp_nodes(helper, numpy_helper, "h", "obs", layers, True, inits, nodes)
    inits.append(numpy_helper.from_array(np.array([0], np.int64), "axis0"))
    nodes.append(helper.make_node("ReduceSum", [out, "axis0"], ["rsum"], keepdims=1))
    graph = helper.make_graph(
        nodes, "brdfz_encoder",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", cfg.n_features + cfg.n_channels])],
        [helper.make_tensor_value_info("rsum", TensorProto.FLOAT, [1, cfg.enc_widths[-1]])], inits)
    return _model(helper, graph, "brdfz NP encoder: sum over points of h([x, y])")


def aggregator_onnx(model) -> bytes:
    from onnx import TensorProto, helper, numpy_helper

    cfg = model.cfg
    inits, nodes = [], []
    layers = [_linear(m) for m in model.a if isinstance(m, onnx_linear_type())]
    s = _mlp_nodes(helper, numpy_helper, "a", "r", layers, True, inits, nodes)
    mu = _mlp_nodes(helper, numpy_helper, "mu", s, [_linear(model.mu)], False, inits, nodes)
    lv = _mlp_nodes(helper, numpy_helper, "logvar", s, [_linear(model.logvar)], False, inits, nodes)
    nodes += [helper.make_node("Identity", [mu], ["mu"]), helper.make_node("Identity", [lv], ["logvar"])]
    graph = helper.make_graph(
        nodes, "brdfz_aggregator",
        [helper.make_tensor_value_info("r", TensorProto.FLOAT, [1, cfg.enc_widths[-1]])],
        [helper.make_tensor_value_info("mu", TensorProto.FLOAT, [1, cfg.latent_dim]),
         helper.make_tensor_value_info("logvar", TensorProto.FLOAT, [1, cfg.latent_dim])], inits)
    return _model(helper, graph, "brdfz NP aggregator a(mean r) -> (mu, log sigma^2)")


def mlp_onnx(layers, name: str, in_name: str, out_name: str, final_relu: bool, doc: str) -> bytes:
    """A plain MLP graph from (W (in, out), b) pairs: used for the hyperNet."""
    from onnx import TensorProto, helper, numpy_helper

    inits, nodes = [], []
    out = _mlp_nodes(helper, numpy_helper, name, in_name, layers, final_relu, inits, nodes)
    nodes.append(helper.make_node("Identity", [out], [out_name]))
    graph = helper.make_graph(
        nodes, name,
        [helper.make_tensor_value_info(in_name, TensorProto.FLOAT, [1, layers[0][0].shape[0]])],
        [helper.make_tensor_value_info(out_name, TensorProto.FLOAT, [1, layers[-1][0].shape[1]])], inits)
    return _model(helper, graph, doc)


def mainnet_onnx(n_layers: int) -> bytes:
    """mainNet evaluation with the weights as graph inputs, so one graph serves every entry."""
    from onnx import TensorProto, helper

    nodes, inputs = [], [helper.make_tensor_value_info("x", TensorProto.FLOAT, ["N", 4])]
    cur = "x"
    for i in range(n_layers):
        inputs += [helper.make_tensor_value_info(f"W{i}", TensorProto.FLOAT, [f"i{i}", f"o{i}"]),
                   helper.make_tensor_value_info(f"b{i}", TensorProto.FLOAT, [f"o{i}"])]
        nodes += [helper.make_node("MatMul", [cur, f"W{i}"], [f"m{i}"]),
                  helper.make_node("Add", [f"m{i}", f"b{i}"], [f"a{i}"]),
                  helper.make_node("Relu", [f"a{i}"], [f"r{i}"] if i < n_layers - 1 else ["y"])]
        cur = f"r{i}"
    graph = helper.make_graph(nodes, f"brdfz_mainnet_{n_layers}", inputs,
                              [helper.make_tensor_value_info("y", TensorProto.FLOAT, ["N", 3])])
    return _model(helper, graph, f"brdfz mainNet with {n_layers} ReLU layers; weights are inputs")


def onnx_linear_type():
    import torch

    return torch.nn.Linear


def export_model(model, out_dir: str, name: str, extra: dict | None = None, conventions: dict | None = None) -> dict:
    """Write the ONNX graphs and ``model.json`` of a trained NeuralProcess into ``out_dir``.

    ``conventions`` (brdfz.conventions; None = brdfz's own) are recorded; for a full-grid encoder
    the sum of its outputs over the grid entries below the horizon is recomputed from the weights.
    """
    import hashlib
    import json
    import os

    os.makedirs(out_dir, exist_ok=True)
    model = model.eval()
    graphs = {"decoder": decoder_onnx(model), "encoder": encoder_onnx(model),
              "aggregator": aggregator_onnx(model)}
    files = {}
    for key, data in graphs.items():
        files[key] = f"{key}.onnx"
        _write(os.path.join(out_dir, files[key]), data)
    manifest_path = os.path.join(out_dir, "model.json")
    manifest = {}
    if os.path.exists(manifest_path):  # keep what post-training (the hyperNet) added
        with open(manifest_path) as f:
            manifest = json.load(f)
    manifest.update({
        "format": "brdfz-model/1",
        "name": name,
        "config": model.cfg.to_dict(),
        "decoder_sha256": hashlib.sha256(graphs["decoder"]).hexdigest(),
    })
    if conventions is not None:
        manifest["conventions"] = conventions
        if conventions.get("encoder_input") == "full-grid":
            manifest["full_grid"] = _below_horizon_sum(model, conventions)
    else:
        manifest.update(features="x = (sqrt(theta_h/(pi/2)), theta_d/(pi/2), sin 2phi_d, cos 2phi_d)",
                        value_mapping="y = log1p^4(f_r) / 0.15")
    manifest.setdefault("files", {}).update(files)
    if extra:
        manifest.update(extra)
    _write(manifest_path, (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode())
    return manifest


def _below_horizon_sum(model, conventions: dict) -> dict:
    import torch

    from ..brdf import merl_geometric_mask, merl_grid_angles
    from ..conventions import Conventions

    conv = Conventions.from_manifest({"conventions": conventions})
    mask = merl_geometric_mask()
    x = conv.angle_features(*(g[~mask] for g in merl_grid_angles()))
    obs = torch.from_numpy(np.concatenate([x, np.zeros((x.shape[0], 3), np.float32)], axis=1))
    with torch.no_grad():
        h = model.h(obs).double().sum(0).numpy()
    return {"grid_entries": int(mask.size), "below_horizon_entries": int((~mask).sum()),
            "below_horizon_rsum": [float(v) for v in h]}


def model_from_folder(model_dir: str):
    """Rebuild the torch NeuralProcess from an exported model folder (the inverse of export_model).

    Lets a run start from a shipped model's weights (``brdfz train --init-from``), e.g. to go on
    training it or to adapt it to one's own measurements.
    """
    import json
    import os

    import onnx
    import torch
    from onnx import numpy_helper

    from ..errors import BrdfzError
    from .np import NeuralProcess, NPConfig

    try:
        with open(os.path.join(model_dir, "model.json")) as f:
            manifest = json.load(f)
        inits = {}
        for key in ("decoder", "encoder", "aggregator"):
            graph = onnx.load(os.path.join(model_dir, manifest["files"][key])).graph
            inits.update({t.name: numpy_helper.to_array(t) for t in graph.initializer})
        model = NeuralProcess(NPConfig.from_dict(manifest["config"]))
    except Exception as e:  # a foreign or damaged file: json, protobuf and onnx raise many types
        raise BrdfzError(f"not a readable model folder ({type(e).__name__}: {e})", model_dir) from None

    def put(module, w, b=None):
        module.weight.data.copy_(torch.from_numpy(np.ascontiguousarray(w.T)))
        if b is not None:
            module.bias.data.copy_(torch.from_numpy(np.array(b)))

    try:
        put(model.g_x, inits["g_in.wx"], inits["g_in.b"])
        put(model.g_z, inits["g_in.wz"])
        for prefix, seq in (("g", model.g), ("h", model.h), ("a", model.a)):
            for i, lin in enumerate(m for m in seq if isinstance(m, torch.nn.Linear)):
                put(lin, inits[f"{prefix}.{i}.w"], inits[f"{prefix}.{i}.b"])
        put(model.mu, inits["mu.0.w"], inits["mu.0.b"])
        put(model.logvar, inits["logvar.0.w"], inits["logvar.0.b"])
    except (KeyError, RuntimeError) as e:
        raise BrdfzError(f"model graphs do not match model.json ({e})", model_dir) from None
    return model.eval()


def _write(path: str, data: bytes) -> None:
    from ..fileio import write_bytes_atomic

    write_bytes_atomic(path, data, force=True)


def quantize_decoder(out_dir: str) -> str:
    """Write ``decoder_int8.onnx``: the decoder with int8 weights (dynamic activation quantization).

    The fp32 ``decoder.onnx`` stays the model's definition and identity; the int8 graph is a
    faster way to evaluate it on CPUs with int8 dot-product instructions (VNNI/AMX), used for
    full-table decodes when its error is within budget (see the model card).
    """
    import json
    import os
    import tempfile

    from onnxruntime.quantization import QuantType, quantize_dynamic

    src = os.path.join(out_dir, "decoder.onnx")
    with tempfile.TemporaryDirectory() as tmp:
        dst = os.path.join(tmp, "decoder_int8.onnx")
        quantize_dynamic(src, dst, weight_type=QuantType.QInt8, per_channel=True)
        with open(dst, "rb") as f:
            data = f.read()
    _write(os.path.join(out_dir, "decoder_int8.onnx"), data)
    manifest_path = os.path.join(out_dir, "model.json")
    with open(manifest_path) as f:
        manifest = json.load(f)
    manifest["files"]["decoder_int8"] = "decoder_int8.onnx"
    _write(manifest_path, (json.dumps(manifest, indent=2, sort_keys=True) + "\n").encode())
    return os.path.join(out_dir, "decoder_int8.onnx")
