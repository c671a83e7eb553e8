"""Flat buffers exchanged with the compiled kernels (:mod:`ccrobot.statics.kernel`).

A buffer in *block layout* holds each quantity as one contiguous block of shape (B, ...), in a
fixed order, so Python reads each output as a reshaped view without copying. The order and
sizes here mirror ``kernel._run_element`` and ``kernel.model_views``; ``test_statics``
checks that a round trip through them reproduces the named arrays.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ccrobot.statics.model import ModelArrays

MAX_CONTACTS = 4  # point contacts per load case
# external load slots per load case: MAX_CONTACTS contacts, then the tip load
N_EXTERNAL = MAX_CONTACTS + 1


def pack_model(model: ModelArrays) -> tuple[np.ndarray, np.ndarray]:
    """(fmodel, imodel): the model's float and integer arrays as two flat buffers."""
    n = model.n_beams
    nc, J = model.node_ring.shape
    imodel = np.concatenate([
        [n, J, nc], model.node_ring.ravel(), model.n_nodes, model.cross.ravel(), [N_EXTERNAL],
    ]).astype(np.int64)
    fmodel = np.concatenate([
        [model.mu], model.material, model.T_base_sensor.ravel(), model.straight_lengths,
        model.beam.ravel(), model.ring_pre.ravel(), model.node_local.ravel(),
    ]).astype(np.float64)
    return fmodel, imodel


def input_sizes(n: int, nc: int) -> list[tuple[str, int]]:
    """Per-element sizes of the input blocks, in order."""
    return [("tensions", nc), ("unloading", 1), ("ext_ring", N_EXTERNAL),
            ("ext_local", 3 * N_EXTERNAL), ("ext_force", 3 * N_EXTERNAL), ("x0", 3 * n)]


def pack_inputs(B: int, n: int, tensions: np.ndarray, unloading: np.ndarray | bool,
                ext_ring: np.ndarray, ext_local: np.ndarray, ext_force: np.ndarray,
                x0: np.ndarray) -> np.ndarray:
    """Block-layout input buffer for B load cases.

    Each argument has either B rows or one row (broadcast to all cases); ``unloading`` may be
    a bool; ``x0`` is (B, n, 3) or (n, 3).
    """
    nc = tensions.shape[-1]
    parts = (tensions, unloading, ext_ring, ext_local, ext_force, x0)
    if B == 1:  # one case: a plain concatenation is the cheapest layout
        return np.concatenate([np.ravel(part) for part in parts]).astype(np.float64, copy=False)
    sizes = input_sizes(n, nc)
    fin = np.empty(B * sum(size for _, size in sizes))
    o = 0
    for part, (_, size) in zip(parts, sizes, strict=True):
        fin[o:o + B * size].reshape(B, size)[...] = np.reshape(part, (-1, size))
        o += B * size
    return fin


HEAVY_OUTPUTS = ("T_base_beam_base", "T_base_beam_tip", "cable_points", "span_tensions")


@lru_cache(maxsize=64)
def output_shapes(n: int, J: int, nc: int,
                  full: bool = True) -> tuple[tuple[str, tuple[int, ...], int], ...]:
    """Per-element (name, shape, size) of the output blocks, in order; a light buffer
    (``full=False``) leaves out the ``HEAVY_OUTPUTS``."""
    shapes = [
        ("state", (n, 3)),
        ("T_base_beam_base", (n, 4, 4)),
        ("T_base_beam_tip", (n, 4, 4)),
        ("tip_pose", (4, 4)),
        ("cable_points", (nc, J, 3)),
        ("span_tensions", (nc, J - 1)),
        ("cable_lengths", (nc, 2)),
        ("base_wrench", (6,)),
        ("peak_strain", (n,)),
        ("beam_loads", (n, 3)),
        ("residual", ()),
    ]
    return tuple((name, shape, math.prod(shape)) for name, shape in shapes
                 if full or name not in HEAVY_OUTPUTS)


@lru_cache(maxsize=64)
def _output_size(n: int, J: int, nc: int, full: bool) -> int:
    return sum(size for _, _, size in output_shapes(n, J, nc, full))


def output_buffer(B: int, n: int, J: int, nc: int, full: bool = True) -> np.ndarray:
    return np.empty(B * _output_size(n, J, nc, full))


@lru_cache(maxsize=256)
def _output_slices(batch_shape: tuple, n: int, J: int, nc: int, full: bool) -> tuple:
    B = math.prod(batch_shape)
    slices = []
    o = 0
    for name, shape, size in output_shapes(n, J, nc, full):
        slices.append((name, o, o + B * size, (*batch_shape, *shape)))
        o += B * size
    return tuple(slices)


def unpack_outputs(fout: np.ndarray, batch_shape: tuple, n: int, J: int, nc: int,
                   full: bool = True) -> dict[str, np.ndarray | None]:
    """Named views (leading shape ``batch_shape``) of a block-layout output buffer; the
    outputs a light buffer leaves out are None."""
    out = {name: fout[a:b].reshape(shape)
           for name, a, b, shape in _output_slices(batch_shape, n, J, nc, full)}
    if not full:
        out.update(dict.fromkeys(HEAVY_OUTPUTS))
    return out
