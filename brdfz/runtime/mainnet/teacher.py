"""A latent's decoder as a teacher for a mainNet: its f_r at mainNet features, in brdfz's mapping.

The decoder model may use other features and another value mapping (its conventions); a mainNet
fitted to its output needs the decoder's values at the mainNet's own features, mapped as the
mainNet maps them.
"""

from __future__ import annotations

import numpy as np

from ...mainnet import mainnet_angles, map_values


def decoder_teacher(runtime, x: np.ndarray, z, mean_cos_input: bool = False) -> np.ndarray:
    """brdfz-mapped f_r (N, 3) of latent ``z`` through ``runtime``'s decoder at mainNet features x."""
    return map_values(runtime.decode_fr(z, *mainnet_angles(x), mean_cos_input))
