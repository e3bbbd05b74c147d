"""Fitting standalone per-BRDF mainNets (the network itself, its features, evaluation and sizes:
:mod:`brdfz.mainnet`), one idea per module:

- :mod:`.sampling`: random angles / features over the MERL domain, a source's own interpolant, the
  input's observations;
- :mod:`.teacher`: a latent's decoder as targets at mainNet features;
- :mod:`.quantization`: storage rounding (float32, float16, int8, mixed, mixed8), exact and for QAT;
- :mod:`.finetune`: Adam fine-tuning (numpy; torch as a check), quantization-aware final steps;
- :mod:`.quantized`: the int8 dtypes' continuation of the float16 fit, checkpoints chosen by renders;
- :mod:`.threads`: keeping those tiny products on one thread;
- :mod:`.encode`: hyperNet -> fine-tune on the samples -> stored network;
- :mod:`.table_fit`: a mainNet fitted to a dense table (the highlight objective);
- :mod:`.input_fit`: the candidates of ``brdfz encode --mode mainnet`` and the levels, chosen by CHECK;
- :mod:`.resize`: a start of another topology;
- :mod:`.convert`: latent entries -> mainnet entries (``brdfz convert``);
- :mod:`.decode`: ONNX Runtime evaluation and the dense MERL table decode.

The names below are importable from ``brdfz.runtime.mainnet`` itself.
"""

from .decode import TABLE_CHUNK, decode_mainnet_table, mainnet_eval_onnx, mainnet_graph_path
from .encode import (
    EVAL_POINTS, EXTRAPOLATION_MARGIN, FALLBACK_PRIOR_POINTS, FINETUNE_POINTS, INTERPOLANT_POINTS,
    PRIOR_POINTS, PRIOR_WEIGHT, hypernet_layers, mainnet_from_latent, mainnet_widths,
)
from .finetune import (
    ADAM_BETAS, ADAM_EPS, BATCH, LR, MIN_LR_RATIO, QAT_FRACTION, QAT_FRACTIONS, WARMUP, finetune_layers,
    loss_and_grads, lr_at, mapped_rmse, qat_fraction,
)
from .quantization import qat_round, qat_round_torch, quantize_layers
from .sampling import interpolant_points, uniform_angles, uniform_features
from .threads import SingleThreaded, torch_available

__all__ = [
    "TABLE_CHUNK", "decode_mainnet_table", "mainnet_eval_onnx", "mainnet_graph_path", "EVAL_POINTS",
    "EXTRAPOLATION_MARGIN", "FALLBACK_PRIOR_POINTS", "FINETUNE_POINTS", "INTERPOLANT_POINTS",
    "PRIOR_POINTS", "PRIOR_WEIGHT", "hypernet_layers", "mainnet_from_latent", "mainnet_widths",
    "ADAM_BETAS", "ADAM_EPS", "BATCH", "LR", "MIN_LR_RATIO", "QAT_FRACTION", "QAT_FRACTIONS", "WARMUP",
    "finetune_layers", "loss_and_grads", "lr_at", "mapped_rmse", "qat_fraction", "qat_round", "qat_round_torch",
    "quantize_layers", "interpolant_points", "uniform_angles", "uniform_features", "SingleThreaded",
    "torch_available",
]
