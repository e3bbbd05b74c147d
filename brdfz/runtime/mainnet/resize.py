"""Another topology's start from a mainNet: wider layers that compute the same function, or
narrower ones that keep the units carrying the most."""

from __future__ import annotations

import numpy as np


def resize_layers(layers, widths, x, seed: int = 0):
    """A network of the same depth and the given hidden ``widths`` that starts from ``layers`` (the
    hyperNet's default mainNet), or None when the depth or the input/output sizes differ.

    A wider hidden layer keeps the old units, which get nothing from the new ones (zero rows), and
    adds units with random He-normal inputs that feed nothing yet (zero outgoing rows): with every
    layer at least as wide, the start computes exactly what ``layers`` computes and fine-tuning can
    only add to it. A narrower hidden layer keeps the units that carry the most (mean activation on
    the features ``x`` times the norm of their outgoing weights) and moves the dropped units' mean
    contribution into the next layer's biases. Either way the start already has the hyperNet's
    highlight: from a random start a small budget of steps does not find sharp peaks
    (docs/size-knob.md)."""
    old = (int(layers[0][0].shape[0]),) + tuple(int(W.shape[1]) for W, _ in layers)
    widths = tuple(int(w) for w in widths)
    if len(widths) != len(old) or widths[0] != old[0] or widths[-1] != old[-1]:
        return None
    rng = np.random.default_rng([seed, 4343])
    Ws = [np.array(W, np.float32) for W, _ in layers]
    bs = [np.array(b, np.float32) for _, b in layers]
    h = np.asarray(x, np.float32)
    for i in range(len(Ws) - 1):  # hidden layer i: the output of Ws[i], the input of Ws[i + 1]
        h = np.maximum(h @ Ws[i] + bs[i], 0)
        o, n = Ws[i].shape[1], widths[i + 1]
        if n < o:
            carry = h.mean(axis=0) * np.linalg.norm(Ws[i + 1], axis=1)
            keep = np.sort(np.argsort(-carry, kind="stable")[:n])
            drop = np.setdiff1d(np.arange(o), keep)
            bs[i + 1] = bs[i + 1] + h[:, drop].mean(axis=0) @ Ws[i + 1][drop]
            Ws[i], bs[i], Ws[i + 1] = Ws[i][:, keep], bs[i][keep], Ws[i + 1][keep]
            h = h[:, keep]
        elif n > o:
            a = Ws[i].shape[0]
            new_in = rng.normal(0.0, np.sqrt(2.0 / a), (a, n - o)).astype(np.float32)
            Ws[i] = np.concatenate([Ws[i], new_in], axis=1)
            bs[i] = np.concatenate([bs[i], np.full(n - o, 0.01, np.float32)])
            Ws[i + 1] = np.concatenate([Ws[i + 1], np.zeros((n - o, Ws[i + 1].shape[1]), np.float32)])
            # the new units feed nothing (zero rows above), so their activations do not matter here
            h = np.concatenate([h, np.zeros((h.shape[0], n - o), np.float32)], axis=1)
    return [(W, b) for W, b in zip(Ws, bs)]
