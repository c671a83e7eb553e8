"""The flat-buffer layout of the compiled solver: the one definition of every block.

A call from Python into numba pays type dispatch per argument, so the entry points of
:mod:`ccrobot.statics._kernel` take a handful of flat float64/int64 buffers; inside, the
kernel views them as named tuples (``Model``, ``Loads``, ``Outputs``). The blocks and their
sizes are defined here only: :func:`pack_model` writes a header into the integer model
buffer with the offset of every model block and the per-element offsets of every input and
output block, and the kernel reads those offsets (at the header slots ``H_*``) instead of
recomputing them.

Per-element buffers (*fin*, *fout*) hold each quantity as one contiguous block of shape
(B, ...), in the order of ``INPUT_NAMES`` / ``OUTPUT_NAMES``, so Python reads each output as a
reshaped view without copying.
"""

from __future__ import annotations

import math
import os
import time
from functools import lru_cache

import numpy as np

MAX_CONTACTS = 4  # point contacts per load case
# external load slots per load case: MAX_CONTACTS contacts, then the tip load
N_EXTERNAL = MAX_CONTACTS + 1

# model blocks, in buffer order
MODEL_INT_NAMES = ("node_ring", "n_nodes", "cross")
MODEL_FLOAT_NAMES = ("mu", "material", "T_base_sensor", "straight_lengths", "beam", "ring_pre",
                     "node_local", "entry_directions", "ft_mode")
# per-element input and output blocks, in buffer order (the kernel's block numbers below)
# ``unloading`` holds the friction mode: FRICTION_LOADING, FRICTION_UNLOADING (the paper's two
# laws) or FRICTION_MEMORY (Coulomb friction with memory of ``T_prev``); ``ext_xi`` the
# fraction along its beam of a contact on a beam (0: the load is fixed in ring ``ext_ring``)
INPUT_NAMES = ("tensions", "unloading", "ext_ring", "ext_local", "ext_force", "ext_xi", "T_prev",
               "x0")
(I_TENSIONS, I_UNLOADING, I_EXT_RING, I_EXT_LOCAL, I_EXT_FORCE, I_EXT_XI, I_T_PREV,
 I_X0) = range(8)
FRICTION_LOADING, FRICTION_UNLOADING, FRICTION_MEMORY = 0.0, 1.0, 2.0
OUTPUT_NAMES = ("state", "T_base_beam_base", "T_base_beam_tip", "tip_pose", "cable_points",
                "span_tensions", "cable_lengths", "base_wrench", "peak_strain", "beam_loads",
                "residual", "load_fraction", "sensed_wrench", "ring_gap", "rim_force")
(O_STATE, O_BEAM_BASE, O_BEAM_TIP, O_TIP_POSE, O_CABLE_POINTS, O_SPAN_TENSIONS,
 O_CABLE_LENGTHS, O_BASE_WRENCH, O_PEAK_STRAIN, O_BEAM_LOADS, O_RESIDUAL,
 O_LOAD_FRACTION, O_SENSED_WRENCH, O_RING_GAP, O_RIM_FORCE) = range(15)
HEAVY_OUTPUTS = ("T_base_beam_base", "T_base_beam_tip", "cable_points", "span_tensions")

# header slots of the integer model buffer
H_N, H_J, H_NC, H_NEXT = range(4)
H_INT = 4                                   # offsets of MODEL_INT_NAMES blocks
H_FLOAT = H_INT + len(MODEL_INT_NAMES)      # offsets of MODEL_FLOAT_NAMES blocks
H_IN = H_FLOAT + len(MODEL_FLOAT_NAMES)     # per-element input offsets (+ end)
H_OUT_FULL = H_IN + len(INPUT_NAMES) + 1    # per-element output offsets, full output (+ end)
H_OUT_LIGHT = H_OUT_FULL + len(OUTPUT_NAMES) + 1  # the same for a light output buffer
N_HEADER = H_OUT_LIGHT + len(OUTPUT_NAMES) + 1

# option slots of the ``opts`` buffer
(OPT_VARIANT, OPT_TOL, OPT_MAX_ITER, OPT_ANDERSON, OPT_MAX_ANGLE, OPT_CONTINUATION,
 OPT_FULL_OUTPUT) = range(7)
N_OPTS = 7


@lru_cache(maxsize=64)
def input_shapes(n: int, nc: int, J: int) -> tuple[tuple[str, tuple[int, ...]], ...]:
    """Per-element (name, shape) of the input blocks, in order (cached: every solve packs
    its inputs by it)."""
    shapes = {"tensions": (nc,), "unloading": (1,), "ext_ring": (N_EXTERNAL,),
              "ext_local": (N_EXTERNAL, 3), "ext_force": (N_EXTERNAL, 3),
              "ext_xi": (N_EXTERNAL,), "T_prev": (nc, J - 1), "x0": (n, 3)}
    return tuple((name, shapes[name]) for name in INPUT_NAMES)


@lru_cache(maxsize=64)
def output_shapes(n: int, J: int, nc: int,
                  full: bool = True) -> tuple[tuple[str, tuple[int, ...], int], ...]:
    """Per-element (name, shape, size) of the output blocks, in order; a light buffer
    (``full=False``) leaves out the ``HEAVY_OUTPUTS``."""
    shapes = {"state": (n, 3), "T_base_beam_base": (n, 4, 4), "T_base_beam_tip": (n, 4, 4),
              "tip_pose": (4, 4), "cable_points": (nc, J, 3), "span_tensions": (nc, J - 1),
              "cable_lengths": (nc, 2), "base_wrench": (6,), "peak_strain": (n,),
              "beam_loads": (n, 3), "residual": (), "load_fraction": (), "sensed_wrench": (6,),
              "ring_gap": (n,), "rim_force": (n,)}
    return tuple((name, shapes[name], math.prod(shapes[name])) for name in OUTPUT_NAMES
                 if full or name not in HEAVY_OUTPUTS)


def _offsets(sizes) -> list[int]:
    out = [0]
    for size in sizes:
        out.append(out[-1] + size)
    return out


def pack_model(model) -> tuple[np.ndarray, np.ndarray]:
    """(fmodel, imodel): the arrays of a :class:`~ccrobot.statics.model.ModelArrays` as two
    flat buffers, the integer one starting with the layout header (slots ``H_*``)."""
    n = model.beam.shape[0]
    nc, J = model.node_ring.shape
    ints = [np.ravel(getattr(model, name)) for name in MODEL_INT_NAMES]
    floats = [np.ravel(getattr(model, name)) for name in MODEL_FLOAT_NAMES]
    header = np.zeros(N_HEADER, dtype=np.int64)
    header[[H_N, H_J, H_NC, H_NEXT]] = (n, J, nc, N_EXTERNAL)
    header[H_INT:H_FLOAT] = np.add(_offsets(a.size for a in ints)[:-1], N_HEADER)
    header[H_FLOAT:H_IN] = _offsets(a.size for a in floats)[:-1]
    header[H_IN:H_OUT_FULL] = _offsets(math.prod(s) for _, s in input_shapes(n, nc, J))
    for h, full in ((H_OUT_FULL, True), (H_OUT_LIGHT, False)):
        sizes = {name: size for name, _, size in output_shapes(n, J, nc, full)}
        header[h:h + len(OUTPUT_NAMES) + 1] = _offsets(sizes.get(name, 0)
                                                       for name in OUTPUT_NAMES)
    imodel = np.concatenate([header, *ints]).astype(np.int64)
    fmodel = np.concatenate(floats).astype(np.float64)
    return fmodel, imodel


def pack_inputs(B: int, n: int, J: int, tensions: np.ndarray, friction: np.ndarray | float,
                external: tuple, T_prev: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """Block-layout input buffer for B load cases.

    ``external`` is (ext_ring, ext_local, ext_force, ext_xi); each array has either B rows or
    one row (broadcast to all cases); ``friction`` (a ``FRICTION_*`` mode) may be a number;
    ``T_prev`` is (B, nc, J - 1) or (nc, J - 1); ``x0`` is (B, n, 3) or (n, 3).
    """
    nc = tensions.shape[-1]
    parts = (tensions, friction, *external, T_prev, x0)
    if B == 1:  # one case: a plain concatenation is the cheapest layout
        return np.concatenate([np.ravel(part) for part in parts]).astype(np.float64, copy=False)
    sizes = _input_sizes(n, nc, J)
    fin = np.empty(B * sum(sizes))
    o = 0
    for part, size in zip(parts, sizes, strict=True):
        fin[o:o + B * size].reshape(B, size)[...] = np.reshape(part, (-1, size))
        o += B * size
    return fin


@lru_cache(maxsize=64)
def _input_sizes(n: int, nc: int, J: int) -> tuple[int, ...]:
    return tuple(math.prod(shape) for _, shape in input_shapes(n, nc, J))


@lru_cache(maxsize=64)
def _case_bytes(n: int, J: int, nc: int, full: bool) -> int:
    """Bytes of one load case's input and output buffers."""
    return 8 * (_output_size(n, J, nc, full) + sum(_input_sizes(n, nc, J)) + 2)


@lru_cache(maxsize=64)
def _output_size(n: int, J: int, nc: int, full: bool) -> int:
    return sum(size for _, _, size in output_shapes(n, J, nc, full))


def output_buffer(B: int, n: int, J: int, nc: int, full: bool = True) -> np.ndarray:
    """An uninitialised output buffer for B load cases."""
    return np.empty(B * _output_size(n, J, nc, full))


@lru_cache(maxsize=256)
def output_slices(batch_shape: tuple, n: int, J: int, nc: int, full: bool) -> tuple:
    """(name, start, stop, shape) of every output view of a batch buffer, in order."""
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
           for name, a, b, shape in output_slices(batch_shape, n, J, nc, full)}
    if not full:
        out.update(dict.fromkeys(HEAVY_OUTPUTS))
    return out


#: Share of the memory available when a batch is solved that its buffers may take (the
#: default memory budget of a Solver).
MEMORY_FRACTION = 0.5


#: How long a reading of the available memory is reused [s]: an online estimator solves
#: small batches a thousand times a second, and reading /proc/meminfo each time cost it
#: about a tenth of its update.
MEMORY_READ_INTERVAL = 0.25
_memory_read = [-math.inf, math.inf]  # (monotonic time of the last reading, its value)


def available_memory_bytes() -> float:
    """Physical memory available now [bytes] (``MemAvailable`` of /proc/meminfo, else the
    free pages; a reading at most ``MEMORY_READ_INTERVAL`` old); inf where neither can be
    read."""
    now = time.monotonic()
    if now - _memory_read[0] < MEMORY_READ_INTERVAL:
        return _memory_read[1]
    _memory_read[0], _memory_read[1] = now, _read_available_memory()
    return _memory_read[1]


def _read_available_memory() -> float:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return math.inf


def check_batch_memory(B: int, n: int, J: int, nc: int, full: bool,
                       budget: float | None) -> None:
    """ValueError if the input and output buffers of B load cases exceed ``budget`` [bytes]
    (None: ``MEMORY_FRACTION`` of :func:`available_memory_bytes`), before anything is
    allocated: a batch too large for the machine is refused, never swapped."""
    per_case = _case_bytes(n, J, nc, full)
    need = B * per_case
    available = None
    if budget is None:
        available = available_memory_bytes()
        budget = MEMORY_FRACTION * available
    if need > budget:
        what = ("Solver(memory_budget=...)" if available is None
                else f"{MEMORY_FRACTION:.0%} of the {available / 1e9:.1f} GB available")
        light = _case_bytes(n, J, nc, False)
        hint = (f"; full_output=False needs {light / 1e3:.1f} kB per case"
                if full else "")
        raise ValueError(
            f"batch of {B:,} load cases: its buffers need {need / 1e9:.3g} GB "
            f"({per_case / 1e3:.1f} kB per case, full_output={full}), more than the memory "
            f"budget of {budget / 1e9:.3g} GB ({what}): solve it in chunks{hint}, or raise "
            "Solver(memory_budget=...) [bytes]")
