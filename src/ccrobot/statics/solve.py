"""Public static solve: validation, batching, and the result type.

``solve(robot, tensions)`` takes cable tensions of shape ``(..., 8)`` (C1..C8, newtons) and
returns a :class:`StaticsResult` whose arrays have leading shape ``...``; a single solve is
the ``()`` case. All inputs and outputs are SI, in the robot base frame unless stated.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numba
import numpy as np

from ccrobot.beams.tbcm import VARIANTS
from ccrobot.robot.description import CABLE_NAMES, N_CABLES, Robot
from ccrobot.statics import kernel, layout
from ccrobot.statics.kernel import STATUS_NAMES
from ccrobot.statics.layout import MAX_CONTACTS, N_EXTERNAL
from ccrobot.statics.model import ModelArrays, model_arrays_from_robot


@dataclass(frozen=True)
class Contact:
    """An external point force on the robot (a contact, or a weight).

    Parameters
    ----------
    force : array_like, shape (..., 3)
        Force applied *to* the robot, in the base frame [N] (a dead load: its direction does
        not follow the robot). Broadcasts against the tensions' batch shape.
    s : float
        Arc length of the contact point along the undeformed backbone from the base plane [m],
        in [0, robot length]. A point on a flexible beam attaches to the nearer ring.
    theta : float
        Material angle of the contact point about the backbone from the C1 side [rad].
    radius : float or None
        Distance of the point from the backbone [m]; None puts it on the tube surface
        (outer_diameter / 2); 0 puts it on the backbone (a tip weight).
    """

    force: Any
    s: float
    theta: float = 0.0
    radius: float | None = None

    def __post_init__(self) -> None:
        f = np.asarray(self.force, dtype=float)
        if f.ndim == 0 or f.shape[-1] != 3:
            raise ValueError(f"contact.force has shape {f.shape}: must be (..., 3) newtons")
        if not np.all(np.isfinite(f)):
            raise ValueError(f"contact.force = {f.tolist()}: must be finite")
        for name in ("s", "theta"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"contact.{name} = {v!r}: must be a finite number")
        if self.radius is not None and not (math.isfinite(self.radius) and self.radius >= 0):
            raise ValueError(f"contact.radius = {self.radius!r}: must be None or a number >= 0")


@dataclass(frozen=True, eq=False)
class StaticsResult:
    """Result of :func:`solve`; every array has the batch shape ``...`` in front.

    Attributes
    ----------
    state : (..., N, 3)
        Per beam tip (r, z, theta) in its bending frame [m, m, rad] (warm-start input).
    T_base_beam_base, T_base_beam_tip : (..., N, 4, 4)
        Pose of each beam's base face and tip face (ring frames) in the base frame [m].
    tip_pose : (..., 4, 4)
        Pose of the tip frame (distal face of the tip cap) in the base frame [m].
    cable_points : (..., 8, J, 3)
        Cable path nodes in the base frame [m], NaN past each cable's last node.
    span_tensions : (..., 8, J - 1)
        Tension in each cable span [N], NaN past the last span. The frames, ``cable_points``
        and ``span_tensions`` are None when solved with ``full_output=False``.
    cable_lengths, cable_length_change : (..., 8)
        Cable path length from the base entry to the anchor, and its change from the
        straight robot (negative: shorter) [m].
    base_wrench : (..., 6)
        Wrench [Fx, Fy, Fz, Mx, My, Mz] the robot exerts on its base, in the F/T sensor frame
        about its origin [N, N m].
    peak_strain : (..., N)
        Peak surface bending strain of each beam [-].
    beam_loads : (..., N, 3)
        Cut-section loads at each beam tip in its bending frame: F_r, F_z [N], M [N m].
    status : (...,) int
        0 converged, 1 max_iterations, 2 non_finite, 3 diverged (see ``STATUS_NAMES``).
    iterations : (...,) int
        Fixed-point map evaluations.
    residual : (...,) float
        max |g(x) - x| at the returned state (theta in rad, r and z over the beam length).
    """

    state: np.ndarray
    T_base_beam_base: np.ndarray | None
    T_base_beam_tip: np.ndarray | None
    tip_pose: np.ndarray
    cable_points: np.ndarray | None
    span_tensions: np.ndarray | None
    cable_lengths: np.ndarray
    cable_length_change: np.ndarray
    base_wrench: np.ndarray
    peak_strain: np.ndarray
    beam_loads: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def converged(self) -> np.ndarray:
        """Boolean array (...,): status == converged."""
        return self.status == kernel.CONVERGED

    @property
    def tip_position(self) -> np.ndarray:
        """(..., 3) tip position in the base frame [m]."""
        return self.tip_pose[..., :3, 3]

    @property
    def status_names(self) -> np.ndarray:
        """Status codes as names, shape (...,)."""
        return np.vectorize(STATUS_NAMES.get, otypes=[object])(self.status)

    def raise_for_status(self) -> StaticsResult:
        """Raise ``RuntimeError`` if any element did not converge; return self otherwise."""
        bad = ~self.converged
        if np.any(bad):
            idx = np.argwhere(np.atleast_1d(bad))
            codes = np.atleast_1d(self.status)[np.atleast_1d(bad)]
            names = sorted({STATUS_NAMES[int(c)] for c in codes})
            raise RuntimeError(
                f"{int(bad.sum())} of {bad.size} load case(s) did not converge ({', '.join(names)});"
                f" first at index {tuple(idx[0])}"
            )
        return self


_MODEL_CACHE: dict[int, tuple[weakref.ref, ModelArrays]] = {}


def model_arrays(robot: Robot) -> ModelArrays:
    """The solver arrays of ``robot``, computed once per robot object and cached."""
    entry = _MODEL_CACHE.get(id(robot))
    if entry is not None and entry[0]() is robot:
        return entry[1]
    model = model_arrays_from_robot(robot)
    key = id(robot)
    _MODEL_CACHE[key] = (weakref.ref(robot, lambda _ref: _MODEL_CACHE.pop(key, None)), model)
    return model


def tensions_from_mapping(tensions: dict[str, float]) -> np.ndarray:
    """(8,) tensions from a mapping like ``{"C1": 5.0, "C3": 2.0}`` (missing cables: 0 N)."""
    out = np.zeros(N_CABLES)
    for key, value in tensions.items():
        name = str(key).upper()
        if name not in CABLE_NAMES:
            raise ValueError(f"unknown cable name {key!r}: cables are {', '.join(CABLE_NAMES)}")
        out[CABLE_NAMES.index(name)] = value
    return out


def validate_tensions(tensions: Any) -> np.ndarray:
    """Tensions as a float array of shape (..., 8), checked finite and >= 0 [N]."""
    if isinstance(tensions, dict):
        tensions = tensions_from_mapping(tensions)
    t = np.asarray(tensions, dtype=float)
    if t.ndim == 0 or t.shape[-1] != N_CABLES:
        raise ValueError(
            f"tensions have shape {t.shape}: the last axis must hold the {N_CABLES} cables C1..C8"
        )
    if t.ndim == 1:  # one case: Python floats beat two numpy reductions on 8 values
        if all(0.0 <= v < math.inf for v in t.tolist()):  # NaN fails every comparison
            return t
    elif t.min() >= 0.0 and math.isfinite(t.max()):  # NaN fails the first test
        return t
    if not np.all(np.isfinite(t)):
        where = tuple(int(i) for i in np.argwhere(~np.isfinite(t))[0])
        raise ValueError(f"tensions{list(where)} = {t[where]} (cable {CABLE_NAMES[where[-1]]}): "
                         "must be finite (newtons)")
    if np.any(t < 0):
        where = tuple(int(i) for i in np.argwhere(t < 0)[0])
        raise ValueError(
            f"tensions{list(where)} = {t[where]} N: cable tension must be >= 0 "
            f"(cable {CABLE_NAMES[where[-1]]} cannot push)"
        )
    return t


def contact_ring_and_point(model: ModelArrays, robot: Robot, s: float, theta: float,
                           radius: float | None) -> tuple[int, np.ndarray]:
    """Ring index and position in that ring's frame [m] of a point at arc length ``s`` [m] and
    material angle ``theta`` [rad] (model.md section 2: a point on a beam goes to the nearer
    ring)."""
    length = model.length
    if not (0.0 <= s <= length * (1 + 1e-12)):
        raise ValueError(
            f"contact.s = {s * 1e3:.6g} mm: outside the robot, must lie in [0, {length * 1e3:.6g}] mm"
        )
    r = robot.outer_diameter / 2 if radius is None else radius
    n = model.n_beams
    k_found, offset = n, min(s - model.ring_start[n], model.ring_length[n])
    for k in range(n + 1):
        start, end = model.ring_start[k], model.ring_start[k] + model.ring_length[k]
        if start <= s <= end:
            k_found, offset = k, s - start
            break
        if k < n and end < s < model.ring_start[k + 1]:  # on beam k (0-based)
            if s - end <= model.ring_start[k + 1] - s:
                k_found, offset = k, model.ring_length[k]
            else:
                k_found, offset = k + 1, 0.0
            break
    local_angle = theta - model.ring_frame_twist[k_found]
    return k_found, np.array([r * math.cos(local_angle), r * math.sin(local_angle), offset])


_NO_EXTERNAL = (-np.ones((1, N_EXTERNAL)), np.zeros((1, N_EXTERNAL, 3)),
                np.zeros((1, N_EXTERNAL, 3)))


def external_loads(robot: Robot, model: ModelArrays, batch_shape: tuple,
                   contact: Contact | Sequence[Contact] | None, tip_force: Any):
    """(ext_ring, ext_local, ext_force) of the load slots (``MAX_CONTACTS`` contacts, then
    the tip load), with B rows, or one row when there is no external load."""
    if contact is None and tip_force is None:
        return _NO_EXTERNAL
    contacts = () if contact is None else (
        (contact,) if isinstance(contact, Contact) else tuple(contact))
    if len(contacts) > MAX_CONTACTS:
        raise ValueError(f"{len(contacts)} contacts given: at most {MAX_CONTACTS} per solve")
    B = math.prod(batch_shape)
    ext_ring = -np.ones((B, N_EXTERNAL), dtype=np.int64)
    ext_local = np.zeros((B, N_EXTERNAL, 3))
    ext_force = np.zeros((B, N_EXTERNAL, 3))
    for slot, c in enumerate(contacts):
        if not isinstance(c, Contact):
            raise ValueError(f"contact = {c!r}: must be a ccrobot.Contact")
        k, p = contact_ring_and_point(model, robot, c.s, c.theta, c.radius)
        ext_ring[:, slot] = k
        ext_local[:, slot] = p
        ext_force[:, slot] = _broadcast_force(c.force, batch_shape, "contact.force")
    if tip_force is not None:
        f = np.asarray(tip_force, dtype=float)
        if not np.all(np.isfinite(f)):
            raise ValueError(f"tip_force = {f.tolist()}: must be finite (newtons)")
        ext_ring[:, MAX_CONTACTS] = model.n_beams
        ext_local[:, MAX_CONTACTS] = (0.0, 0.0, model.ring_length[model.n_beams])
        ext_force[:, MAX_CONTACTS] = _broadcast_force(f, batch_shape, "tip_force")
    return ext_ring, ext_local, ext_force


def _broadcast_force(force: Any, batch_shape: tuple, name: str) -> np.ndarray:
    f = np.asarray(force, dtype=float)
    try:
        return np.broadcast_to(f, (*batch_shape, 3)).reshape(-1, 3)
    except ValueError:
        raise ValueError(
            f"{name} has shape {f.shape}: must broadcast to (*batch, 3) = {(*batch_shape, 3)}"
        ) from None


@lru_cache(maxsize=64)
def _options_buffer(beam: str, tol: float, max_iter: int, anderson: int, max_beam_angle: float,
                    continuation: bool, method: str, full_output: bool) -> np.ndarray:
    """Validated solver options as the kernels' option buffer (cached per combination:
    solve() is called in tight loops)."""
    variant = _beam_variant(beam)
    if isinstance(tol, bool) or not isinstance(tol, int | float) or not (
            math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol = {tol!r}: must be a number > 0")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 1:
        raise ValueError(f"max_iter = {max_iter!r}: must be an integer >= 1")
    if isinstance(anderson, bool) or not isinstance(anderson, int) or not 0 <= anderson <= 20:
        raise ValueError(f"anderson = {anderson!r}: must be an integer in [0, 20]")
    if isinstance(max_beam_angle, bool) or not isinstance(max_beam_angle, int | float) or not (
            0 < max_beam_angle <= math.pi):
        raise ValueError(f"max_beam_angle = {max_beam_angle!r}: must lie in (0, pi] rad")
    if method not in ("fast", "loop"):
        raise ValueError(f"method = {method!r}: must be 'fast' or 'loop'")
    opts = np.empty(kernel.N_OPTS)
    opts[kernel.OPT_VARIANT] = variant
    opts[kernel.OPT_TOL] = tol
    opts[kernel.OPT_MAX_ITER] = max_iter
    opts[kernel.OPT_ANDERSON] = anderson
    opts[kernel.OPT_MAX_ANGLE] = max_beam_angle
    opts[kernel.OPT_CONTINUATION] = 1.0 if continuation else 0.0
    opts[kernel.OPT_FULL_OUTPUT] = 1.0 if full_output else 0.0
    opts.flags.writeable = False
    return opts


def _beam_variant(beam: str) -> int:
    try:
        return VARIANTS[beam]
    except KeyError:
        raise ValueError(f"beam = {beam!r}: must be one of {', '.join(VARIANTS)}") from None


def _result(fout: np.ndarray, iout: np.ndarray, model: ModelArrays, batch_shape: tuple,
            info: dict, full: bool) -> StaticsResult:
    nc, J = model.node_ring.shape
    out = layout.unpack_outputs(fout, batch_shape, model.n_beams, J, nc, full)
    lengths = out.pop("cable_lengths")
    out["cable_lengths"] = lengths[..., 0]
    out["cable_length_change"] = lengths[..., 1]
    out["status"] = iout[:, 0].reshape(batch_shape)
    out["iterations"] = iout[:, 1].reshape(batch_shape)
    out["info"] = info
    # The fields come straight from the kernel buffers: skip the frozen dataclass's per-field
    # object.__setattr__ (about 5 us of a 50 us solve). The instance is the same as
    # StaticsResult(**out) would build.
    result = object.__new__(StaticsResult)
    result.__dict__.update(out)
    return result


def _initial_state(x0: Any, model: ModelArrays, batch_shape: tuple) -> np.ndarray:
    """Initial states, shape (B, N, 3) or (N, 3) for all (straight by default)."""
    n = model.n_beams
    if x0 is None:
        return model.straight_state
    if isinstance(x0, StaticsResult):
        x0 = x0.state
    x = np.asarray(x0, dtype=float)
    try:
        x = np.broadcast_to(x, (*batch_shape, n, 3)).reshape(-1, n, 3)
        if x.shape[0] == 1:
            x = x[0]
    except ValueError:
        raise ValueError(
            f"x0 has shape {x.shape}: must broadcast to (*batch, N, 3) = {(*batch_shape, n, 3)}"
        ) from None
    if not np.all(np.isfinite(x)):
        raise ValueError("x0 contains non-finite values")
    return x


def solve(
    robot: Robot,
    tensions: Any,
    *,
    contact: Contact | Sequence[Contact] | None = None,
    tip_force: Any = None,
    unloading: Any = False,
    beam: str = "tbcm",
    method: str = "fast",
    x0: Any = None,
    tol: float = 1e-10,
    max_iter: int = 200,
    anderson: int = 3,
    max_beam_angle: float = 1.0,
    continuation: bool = True,
    full_output: bool = True,
    parallel: bool | None = None,
) -> StaticsResult:
    """Static shape of the robot under cable tensions (and an optional contact / tip load).

    Parameters
    ----------
    robot : Robot
        From :func:`ccrobot.load_robot`.
    tensions : array_like, shape (..., 8), or dict
        Proximal tension T_{C_a,0} of cables C1..C8 at the base entry [N], >= 0; a dict like
        ``{"C1": 5.0}`` gives one load case (missing cables 0 N).
    contact : Contact or sequence of Contact, optional
        External point force(s) at arc length ``s`` and material angle ``theta`` (at most
        ``MAX_CONTACTS`` = 4); each loads only the beams proximal to its point.
    tip_force : array_like, shape (..., 3), optional
        Dead force at the tip frame origin, base frame [N] (e.g. a tip weight).
    unloading : bool or array_like of bool, shape (...)
        Friction direction: False for loading (cables being pulled in, tension decays
        distally, T0 exp(-mu S)); True for unloading (T0 exp(+mu S)).
    beam : {"tbcm", "tbcm_h", "tbcm_e", "bcm", "eb"}
        Beam model: TBCM (Haringx/Reissner-consistent shear, default), TBCM with Engesser
        shear, Awtar's BCM (no shear) or the linear Euler-Bernoulli beam.
    method : {"fast", "loop"}
        "fast": the compiled group-parallel solver; "loop": the per-beam Python reference of
        the same algorithm (the paper's "NG", slow; for checks and timing comparisons).
    x0 : StaticsResult or array_like (..., N, 3), optional
        Warm start (a previous result or its ``state``); default straight.
    tol : float
        Stop when max |g(x) - x| < tol (theta in rad; r and z over the beam length).
    max_iter : int
        Cap on fixed-point map evaluations per attempt (a direct attempt, then at most 24
        load steps when ``continuation`` is on); ``iterations`` reports them all.
    anderson : int
        Anderson acceleration depth (0: plain fixed-point iteration).
    max_beam_angle : float
        A beam rotation beyond this [rad] is reported as ``diverged`` (the beam model is far
        outside its validity there).
    continuation : bool
        When the direct solve fails, apply the load in steps (scaled by lambda in (0, 1]),
        each warm-started from the previous equilibrium; the status is that of the full load.
    full_output : bool
        False leaves out the memory-heavy outputs (``T_base_beam_base``, ``T_base_beam_tip``,
        ``cable_points``, ``span_tensions`` are then None): ~14 kB less per load case, for
        large batches where only the tip, cable lengths, wrench and state are wanted.
    parallel : bool, optional
        Spread a batch over the cores (default: when the batch has more than 8 cases).

    Returns
    -------
    StaticsResult
        Never raises for a load case that did not converge: check ``status`` /
        ``converged`` or call ``raise_for_status()``.

    Examples
    --------
    >>> import ccrobot
    >>> robot = ccrobot.load_robot("single-linear")
    >>> res = ccrobot.solve(robot, {"C1": 5.0})
    >>> bool(res.converged), res.tip_position[0] > 0   # C1 (at +x) bends the robot toward +x
    (True, np.True_)
    """
    opts = _options_buffer(beam, tol, max_iter, anderson, max_beam_angle, continuation, method,
                           bool(full_output))
    variant = int(opts[kernel.OPT_VARIANT])
    t = validate_tensions(tensions)
    if contact is not None and not isinstance(contact, Contact | list | tuple):
        raise ValueError(f"contact = {contact!r}: must be a ccrobot.Contact, a sequence of "
                         "them, or None")
    model = model_arrays(robot)
    batch_shape = t.shape[:-1]
    B = math.prod(batch_shape)
    tb = t.reshape(B, N_CABLES)
    if isinstance(unloading, bool | np.bool_):
        unl = bool(unloading)
    else:
        try:
            unl = np.broadcast_to(np.asarray(unloading, dtype=bool), batch_shape).reshape(B)
        except ValueError:
            raise ValueError(
                f"unloading has shape {np.shape(unloading)}: must broadcast to {batch_shape}"
            ) from None
    ext_ring, ext_local, ext_force = external_loads(robot, model, batch_shape, contact,
                                                     tip_force)
    fmodel, imodel = model.packed
    if B == 1 and x0 is None and ext_ring is _NO_EXTERNAL[0] and unl is False:
        fin = model.single_input_template.copy()  # straight start, no external load
        fin[:N_CABLES] = tb[0]
        x = None
    else:
        x = _initial_state(x0, model, batch_shape)
        fin = layout.pack_inputs(B, model.n_beams, tb, unl, ext_ring, ext_local, ext_force, x)
    nc, J = model.node_ring.shape
    fout = layout.output_buffer(B, model.n_beams, J, nc, bool(full_output))
    iout = np.empty((B, 2), dtype=np.int64)
    info = {"robot": robot.name, "beam": beam, "method": method, "tol": tol}
    if method == "loop":
        from ccrobot.statics.loop import solve_loop

        if x is None:
            x = model.straight_state
        states = np.empty((B, model.n_beams, 3))
        codes = np.empty((B, 2), dtype=np.int64)
        unl_b = np.broadcast_to(unl, (B,))
        x_b = np.broadcast_to(x, (B, model.n_beams, 3))
        ext_b = [np.broadcast_to(e, (B, *e.shape[1:])) for e in (ext_ring, ext_local, ext_force)]
        for b in range(B):
            states[b], codes[b, 0], codes[b, 1] = solve_loop(
                model, tb[b], bool(unl_b[b]), ext_b[0][b].astype(np.int64), ext_b[1][b],
                ext_b[2][b], x_b[b], model.mu, variant, tol, max_iter, anderson,
                max_beam_angle, continuation)
        fin = layout.pack_inputs(B, model.n_beams, tb, unl, ext_ring, ext_local, ext_force,
                                 states)
        kernel.run_serial(fin, fmodel, imodel, opts, fout, iout, True)
        return _result(fout, codes, model, batch_shape, info, bool(full_output))
    if parallel is None:
        parallel = B > 8
    if parallel and B > 1:
        kernel.run_parallel(min(B, 8 * numba.get_num_threads()), fin, fmodel, imodel, opts,
                            fout, iout)
    else:
        kernel.run_serial(fin, fmodel, imodel, opts, fout, iout, False)
    return _result(fout, iout, model, batch_shape, info, bool(full_output))
