"""Flat-buffer entry points of the compiled solver (what Python calls).

A call from Python pays numba's type dispatch per argument (and a namedtuple argument takes
the slow path), so the batch entry points take six flat float64/int64 buffers; every block's
offset comes from the header that :func:`ccrobot.statics._layout.pack_model` writes into
``imodel`` (one layout definition). Each element's views are then bundled into the kernel's
named tuples (:mod:`ccrobot.statics._kernel`).

Compile time: numba compiles every function as a module of its own and re-optimises and
emits the machine code of all its callees again in each caller, so every level of the call
tree costs about as much as the whole tree below it. Python calls :func:`solve_range`
directly (no wrapper level above it) and ``solve_one`` is inlined into it at numba's IR
level; the bundling helpers (:func:`model_views`, the element inputs and outputs) are
inlined too. Solving and evaluating are separate entry points, so a process that only solves
never compiles the evaluation path.

A batch is solved by :func:`solve_range` (a range of elements), the one compiled function
that a serial solve calls from Python (the range ``0 .. B``) and a parallel one from each of
its threads per chunk (:mod:`ccrobot.statics._parallel`; compiled ``nogil``), so the two run
the same machine code. It builds the model views, the options and
every scratch array once for its range and reuses them from one element to the next (about
3 us per element saved against building them per element).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ccrobot.numerics.jit import inner
from ccrobot.statics._kernel import (
    Loads,
    Model,
    Options,
    Outputs,
    _accel_arrays,
    _work_arrays,
    evaluate_one,
    solve_one,
)
from ccrobot.statics._layout import (
    H_FLOAT,
    H_IN,
    H_INT,
    H_J,
    H_N,
    H_NC,
    H_NEXT,
    H_OUT_FULL,
    H_OUT_LIGHT,
    I_EXT_FORCE,
    I_EXT_LOCAL,
    I_EXT_RING,
    I_EXT_XI,
    I_T_PREV,
    I_TENSIONS,
    I_UNLOADING,
    I_X0,
    O_BASE_WRENCH,
    O_BEAM_BASE,
    O_BEAM_LOADS,
    O_BEAM_TIP,
    O_CABLE_LENGTHS,
    O_CABLE_POINTS,
    O_LOAD_FRACTION,
    O_PEAK_STRAIN,
    O_RESIDUAL,
    O_RIM_FORCE,
    O_RING_GAP,
    O_SENSED_WRENCH,
    O_SPAN_TENSIONS,
    O_STATE,
    O_TIP_POSE,
    OPT_ANDERSON,
    OPT_CONTINUATION,
    OPT_FULL_OUTPUT,
    OPT_MAX_ANGLE,
    OPT_MAX_ITER,
    OPT_TOL,
    OPT_VARIANT,
)
from ccrobot.statics.model import N_BEAM_COLUMNS

_INLINE = dict(cache=True, error_model="numpy", inline="always")
# the slicing helpers (_fblock, _iblock, _block) are compiled once each, every header slot and
# size a run-time int64 (a literal would compile one specialisation per block number), and
# LLVM inlines them at each call site; inlined at numba's IR level instead, numba ran its
# untyped pipeline over them at every one of some 35 call sites (about 1 s of compile)


@inner
def _fblock(fmodel, imodel, slot, size):
    """The model float block whose offset sits at header slot ``slot`` (``H_FLOAT + k``)."""
    o = imodel[slot]
    return fmodel[o:o + size]


@inner
def _iblock(imodel, slot, size):
    """The model int block whose offset sits at header slot ``slot`` (``H_INT + k``)."""
    o = imodel[slot]
    return imodel[o:o + size]


@njit(**_INLINE)
def model_views(fmodel, imodel):
    """The :class:`~ccrobot.statics._kernel.Model` tuple of views into the flat model
    buffers (block order: ``_layout.MODEL_INT_NAMES``, ``_layout.MODEL_FLOAT_NAMES``)."""
    n = imodel[H_N]
    J = imodel[H_J]
    nc = imodel[H_NC]
    return Model(
        beam=_fblock(fmodel, imodel, H_FLOAT + 4, N_BEAM_COLUMNS * n).reshape((n, N_BEAM_COLUMNS)),
        ring_pre=_fblock(fmodel, imodel, H_FLOAT + 5, 16 * (n + 1)).reshape((n + 1, 4, 4)),
        node_ring=_iblock(imodel, H_INT + 0, nc * J).reshape((nc, J)),
        node_local=_fblock(fmodel, imodel, H_FLOAT + 6, 3 * nc * J).reshape((nc, J, 3)),
        n_nodes=_iblock(imodel, H_INT + 1, nc),
        cross=_iblock(imodel, H_INT + 2, nc * n).reshape((nc, n)),
        material=_fblock(fmodel, imodel, H_FLOAT + 1, np.int64(4)),
        mu=fmodel[imodel[H_FLOAT]],
        T_base_sensor=_fblock(fmodel, imodel, H_FLOAT + 2, np.int64(16)).reshape((4, 4)),
        straight_lengths=_fblock(fmodel, imodel, H_FLOAT + 3, nc),
        entry_directions=_fblock(fmodel, imodel, H_FLOAT + 7, 3 * nc).reshape((nc, 3)),
        ft_mode=_fblock(fmodel, imodel, H_FLOAT + 8, np.int64(1)),
    )


@inner
def _block(buf, imodel, slot, B, b):
    """Element b's slice of the per-element block of a batch buffer whose offset sits at
    header slot ``slot`` (``h + k``: block k of the offsets at ``h``)."""
    size = imodel[slot + 1] - imodel[slot]
    o = imodel[slot] * B + b * size
    return buf[o:o + size]


@njit(**_INLINE)
def _element_inputs(fin, imodel, B, b, ext_ring):
    """(Loads, x0) of element b (friction mode 2.0 in the ``unloading`` block: memory);
    ``ext_ring`` (E,) int64 receives the element's external-load rings."""
    n = imodel[H_N]
    n_ext = imodel[H_NEXT]
    nc = imodel[H_NC]
    J = imodel[H_J]
    mode = _block(fin, imodel, H_IN + I_UNLOADING, B, b)[0]
    er = _block(fin, imodel, H_IN + I_EXT_RING, B, b)
    for e in range(n_ext):
        ext_ring[e] = int(er[e])
    loads = Loads(_block(fin, imodel, H_IN + I_TENSIONS, B, b),
                  mode == 1.0,
                  ext_ring,
                  _block(fin, imodel, H_IN + I_EXT_LOCAL, B, b).reshape((n_ext, 3)),
                  _block(fin, imodel, H_IN + I_EXT_FORCE, B, b).reshape((n_ext, 3)),
                  _block(fin, imodel, H_IN + I_EXT_XI, B, b),
                  _block(fin, imodel, H_IN + I_T_PREV, B, b).reshape((nc, J - 1)),
                  mode == 2.0)
    return loads, _block(fin, imodel, H_IN + I_X0, B, b).reshape((n, 3))


@njit(**_INLINE)
def _heavy_scratch(imodel):
    """Scratch for the heavy output blocks (frames, cable points, span tensions) of a light
    output buffer, which has none: they are computed there and dropped."""
    n = imodel[H_N]
    J = imodel[H_J]
    nc = imodel[H_NC]
    return (np.empty((n, 4, 4)), np.empty((n, 4, 4)), np.empty((nc, J, 3)),
            np.empty((nc, J - 1)))


@njit(**_INLINE)
def _element_outputs(fout, imodel, full, B, b, heavy):
    """(Outputs tuple, residual slot, load-fraction slot) of element b; a light buffer's
    heavy blocks (frames, cable points, span tensions) go to the scratch ``heavy``
    (:func:`_heavy_scratch`) and are dropped."""
    n = imodel[H_N]
    J = imodel[H_J]
    nc = imodel[H_NC]
    h = H_OUT_FULL if full else H_OUT_LIGHT
    if full:
        T_beam_base = _block(fout, imodel, h + O_BEAM_BASE, B, b).reshape((n, 4, 4))
        T_beam_tip = _block(fout, imodel, h + O_BEAM_TIP, B, b).reshape((n, 4, 4))
        cable_points = _block(fout, imodel, h + O_CABLE_POINTS, B, b).reshape((nc, J, 3))
        span_tensions = _block(fout, imodel, h + O_SPAN_TENSIONS, B, b).reshape((nc, J - 1))
    else:
        T_beam_base, T_beam_tip, cable_points, span_tensions = heavy
    out = Outputs(
        _block(fout, imodel, h + O_STATE, B, b).reshape((n, 3)), T_beam_base, T_beam_tip,
        _block(fout, imodel, h + O_TIP_POSE, B, b).reshape((4, 4)), cable_points, span_tensions,
        _block(fout, imodel, h + O_CABLE_LENGTHS, B, b).reshape((nc, 2)),
        _block(fout, imodel, h + O_BASE_WRENCH, B, b),
        _block(fout, imodel, h + O_PEAK_STRAIN, B, b),
        _block(fout, imodel, h + O_BEAM_LOADS, B, b).reshape((n, 3)),
        _block(fout, imodel, h + O_SENSED_WRENCH, B, b),
        _block(fout, imodel, h + O_RING_GAP, B, b),
        _block(fout, imodel, h + O_RIM_FORCE, B, b))
    return (out, _block(fout, imodel, h + O_RESIDUAL, B, b),
            _block(fout, imodel, h + O_LOAD_FRACTION, B, b))


@njit(**_INLINE)
def _options(opts):
    return Options(int(opts[OPT_VARIANT]), opts[OPT_TOL], int(opts[OPT_MAX_ITER]),
                   int(opts[OPT_ANDERSON]), opts[OPT_MAX_ANGLE], opts[OPT_CONTINUATION] != 0.0)


@njit(cache=True, error_model="numpy", nogil=True)
def solve_range(lo, hi, fin, fmodel, imodel, opts, fout, iout):
    """Solve elements lo .. hi - 1 of a batch in this thread, with one set of scratch arrays
    (see the module docstring). ``lo`` and ``hi`` are int64 (a Python int from Python; never
    a literal from a compiled caller, which would compile a second specialisation)."""
    B = iout.shape[0]
    model = model_views(fmodel, imodel)
    options = _options(opts)
    full = opts[OPT_FULL_OUTPUT] != 0.0
    n = model.beam.shape[0]
    n_ext = imodel[H_NEXT]
    work = _work_arrays(n, model.node_ring.shape[0], model.node_ring.shape[1], n_ext,
                        model.beam, options.variant)
    acc = _accel_arrays(3 * n, options.m_aa)
    x = np.empty((n, 3))
    ext_ring = np.empty(n_ext, dtype=np.int64)
    heavy = _heavy_scratch(imodel)
    for b in range(lo, hi):
        loads, x0 = _element_inputs(fin, imodel, B, b, ext_ring)
        out, residual, fraction = _element_outputs(fout, imodel, full, B, b, heavy)
        st, it, res, lam = solve_one(loads, x0, model, options, out, work, acc, x)
        iout[b, 0] = st
        iout[b, 1] = it
        residual[0] = res
        fraction[0] = lam


@njit(cache=True, error_model="numpy")
def evaluate_serial(fin, fmodel, imodel, opts, fout, iout):
    """Only evaluate every element of a batch at its ``x0`` block (0 iterations: see
    ``_kernel.evaluate_one``), in this thread."""
    B = iout.shape[0]
    model = model_views(fmodel, imodel)
    ext_ring = np.empty(imodel[H_NEXT], dtype=np.int64)
    heavy = _heavy_scratch(imodel)
    for b in range(B):
        loads, x0 = _element_inputs(fin, imodel, B, b, ext_ring)
        out, residual, fraction = _element_outputs(fout, imodel, opts[OPT_FULL_OUTPUT] != 0.0,
                                                   B, b, heavy)
        st, res = evaluate_one(loads, x0, model, int(opts[OPT_VARIANT]), opts[OPT_TOL], out)
        residual[0] = res
        fraction[0] = 1.0
        iout[b, 0] = st
        iout[b, 1] = 0
