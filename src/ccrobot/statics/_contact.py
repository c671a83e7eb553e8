"""Compiled pieces of the map that statics v2 adds (docs/model.md sections 2, 3): a contact
at its true arc length on a beam, the rims of a closing notch, and cable friction with memory.

- :func:`external_points`: the point of every external load slot at the current state; a
  contact on a beam sits on the beam's deformed centreline (a cubic Hermite curve between the
  beam's end faces, the shape of a two-node beam) plus its radius at the material angle.
- :func:`beam_contact_load`: what a force at fraction xi of a beam adds to that beam's tip
  load: the work-consistent (Hermite) tip load, which gives the linear Timoshenko beam's exact
  tip displacement and rotation for a force at an interior point, plus the geometric part of
  the statically exact moment arm, weighted by the force's shape function.
- :func:`beam_with_rims`: the beam response with the rims of its notch as a unilateral
  contact: if the inner rim gap would close, a rim force N >= 0 (normal to the proximal face,
  at the rim point) holds the gap at 0.
- :func:`memory_tensions`: the span tensions of every cable under Coulomb friction with
  memory (:func:`ccrobot.cables.spans_with_memory`).
"""

from __future__ import annotations

import math

from numba import njit

from ccrobot.beams.material import secant_stiffness
from ccrobot.beams.moment import mean_bending_moment
from ccrobot.beams.tbcm import VARIANT_BCM, VARIANT_EB, beam_coefficients, beam_response
from ccrobot.cables import spans_with_memory
from ccrobot.numerics.jit import inner

_FAST = {"nsz"}
_HALF_PI = 0.5 * math.pi
#: A state whose rim gap is below this fraction of the straight notch gap counts as (nearly)
#: closed: a buckling open response is then solved with the rims.
NEAR_CLOSED = 0.1

# beam_with_rims return codes
RIM_OK = 0
RIM_BUCKLED = 1
RIM_FAILED = 2


@inner(fastmath=_FAST)
def _section(xi, r_t, z_t, th_t, dL):
    """(r, z, theta) of the beam's centreline at fraction xi, in its bending frame: a cubic
    Hermite curve from the proximal ring's end face (0, dL, 0) to the distal ring's start face
    (the beam tip shifted back by dL), with the end rotations 0 and theta_t."""
    d_r = r_t - dL * math.sin(th_t)
    d_z = z_t - dL * math.cos(th_t) - dL
    x2 = xi * xi
    x3 = x2 * xi
    r = d_r * (3.0 * x2 - 2.0 * x3) + d_z * th_t * (x3 - x2)
    z = dL + xi * d_z
    th = th_t * (3.0 * x2 - 2.0 * xi) + 6.0 * xi * (1.0 - xi) * d_r / d_z
    return r, z, th


@inner(fastmath=_FAST)
def external_points(x, loads_in, model, R_ring, p_ring, R_B, p_b, q_ext, c_ext):
    """q_ext (E, 3): the point of each external load slot in the base frame at state ``x``;
    c_ext (E, 3): the centreline point of its section (a contact on a beam) or q itself."""
    beam = model.beam
    ext_ring = loads_in.ext_ring
    ext_local = loads_in.ext_local
    for e in range(ext_ring.shape[0]):
        k = ext_ring[e]
        if k < 0:
            continue
        xi = loads_in.ext_xi[e]
        lx = ext_local[e, 0]
        ly = ext_local[e, 1]
        lz = ext_local[e, 2]
        if xi > 0.0:
            r, z, th = _section(xi, x[k, 0], x[k, 1], x[k, 2], beam[k, 4])
            ct = math.cos(th)
            st = math.sin(th)
            ox = lx * ct + lz * st
            oz = -lx * st + lz * ct
            for c in range(3):
                o = p_b[k, c] - beam[k, 4] * R_B[k, c, 2]  # bending frame origin
                cc = o + R_B[k, c, 0] * r + R_B[k, c, 2] * z
                c_ext[e, c] = cc
                q_ext[e, c] = cc + R_B[k, c, 0] * ox + R_B[k, c, 1] * ly + R_B[k, c, 2] * oz
        else:
            for c in range(3):
                q = (p_ring[k, c] + R_ring[k, c, 0] * lx + R_ring[k, c, 1] * ly
                     + R_ring[k, c, 2] * lz)
                q_ext[e, c] = q
                c_ext[e, c] = q


@inner(fastmath=_FAST)
def beam_contact_load(i, e, loads_in, model, variant, R_B, P_tip, q_ext, c_ext):
    """(dFr, dFz, dM): what the force of slot e at fraction xi of beam i adds to the beam's
    tip load, in its bending frame (docs/model.md section 3).

    A force (F_r, F_z) and moment M_c about the centreline at fraction xi of a cantilever of
    length h give, for a linear Timoshenko beam, y = F_r h^3/EI (xi^2 (3 - xi)/6 + k_s xi) +
    M_c h^2/EI xi (1 - xi/2) and theta = F_r h^2/EI xi^2/2 + M_c h/EI xi; the tip load with
    the same response is [f; m] = G [y; theta] (exact for the linear beam, EI cancels). It
    goes to xi = 1 as the load itself and to 0 at xi = 0. The difference between the exact
    moment about the tip at the deformed state and its linear value is added with the force's
    shape function 3 xi^2 - 2 xi^3, so that both ends stay exact at any deflection; the axial
    part loads the proximal fraction xi of the beam (xi F_z). h is the model beam (notch plus
    2 dL) throughout: the linear moment arm h (1 - xi) is the one of the response at xi, so the
    weighted difference also moves the force to its place on the notch, dL + xi (h - 2 dL)
    (exact at mid-notch, where the two coincide).
    """
    beam = model.beam
    xi = loads_in.ext_xi[e]
    f0 = loads_in.ext_force[e, 0]
    f1 = loads_in.ext_force[e, 1]
    f2 = loads_in.ext_force[e, 2]
    Fr = R_B[i, 0, 0] * f0 + R_B[i, 1, 0] * f1 + R_B[i, 2, 0] * f2
    Fz = R_B[i, 0, 2] * f0 + R_B[i, 1, 2] * f1 + R_B[i, 2, 2] * f2
    # moment about the centreline point and about the tip, y components in the bending frame
    a0 = q_ext[e, 0] - c_ext[e, 0]
    a1 = q_ext[e, 1] - c_ext[e, 1]
    a2 = q_ext[e, 2] - c_ext[e, 2]
    Mc = (R_B[i, 0, 1] * (a1 * f2 - a2 * f1) + R_B[i, 1, 1] * (a2 * f0 - a0 * f2)
          + R_B[i, 2, 1] * (a0 * f1 - a1 * f0))
    b0 = q_ext[e, 0] - P_tip[i, 0]
    b1 = q_ext[e, 1] - P_tip[i, 1]
    b2 = q_ext[e, 2] - P_tip[i, 2]
    Mtip = (R_B[i, 0, 1] * (b1 * f2 - b2 * f1) + R_B[i, 1, 1] * (b2 * f0 - b0 * f2)
            + R_B[i, 2, 1] * (b0 * f1 - b1 * f0))
    h = beam[i, 1]
    phi = 0.0 if (variant == VARIANT_BCM or variant == VARIANT_EB) else beam[i, 5]
    g = beam_coefficients(phi, variant)
    x2 = xi * xi
    # normalised response with EI = 1: f = Fr h^2, m = Mc h
    f = Fr * h * h
    m = Mc * h
    y = f * (x2 * (3.0 - xi) / 6.0 + phi / 12.0 * xi) + m * xi * (1.0 - 0.5 * xi)
    th = f * 0.5 * x2 + m * xi
    Fr_eq = (g[0] * y + g[1] * th) / (h * h)
    M_eq = (g[1] * y + g[2] * th) / h
    M_lin = Mc - Fr * h * (1.0 - xi)
    w = 3.0 * x2 - 2.0 * x2 * xi
    return Fr_eq, xi * Fz, M_eq + w * (Mtip - M_lin)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def _response(Fr, Fz, Mb, state, N, side, bm, material, variant):
    """Beam response to tip loads plus a rim force N at rim ``side`` (+1 / -1 in the bending
    frame's x): (y, theta, x, ok, EI, gap) with gap the rim gap on that side [m]. ``state``
    (r, z, theta) gives the rim force's lever arm and the mean moment's arms."""
    th_lever = state[2]
    h = bm[1]
    dL = bm[4]
    rho = bm[8]
    Fz_t = Fz
    Mb_t = Mb
    if N != 0.0:  # (the common open-notch call needs no lever)
        Fz_t = Fz + N
        Mb_t = Mb - (side * rho * math.cos(th_lever) - dL * math.sin(th_lever)) * N
    EI = secant_stiffness(mean_bending_moment(Fr, Fz_t, Mb_t, state[0], state[1], th_lever),
                          material[1], material[2], material[3], bm[3], bm[2], int(material[0]))
    f = Fr * h * h / EI
    p = Fz_t * h * h / EI
    m = Mb_t * h / EI
    ea = bm[7] * EI / bm[6]
    y, th, xa, ok = beam_response(f, p, m, ea, bm[5], variant)
    if not ok:
        return y, th, xa, False, EI, 0.0
    if N == 0.0:  # the caller checks the open notch itself
        return y, th, xa, True, EI, 0.0
    return y, th, xa, True, EI, rim_gap(h * (1.0 + xa), th, side, bm)


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def rim_gap(z, th, side, bm):
    """Axial gap [m] between the rims of the rings at the two ends of a beam with tip height z
    and rotation th, on rim ``side`` (+1: the bending frame's +x, closing for th > 0)."""
    return rim_gap_from_cos_sin(z, math.cos(th), math.sin(th), side, bm)


@njit(cache=True, fastmath=_FAST, error_model="numpy", inline="always")
def rim_gap_from_cos_sin(z, ct, st, side, bm):
    """:func:`rim_gap` with cos th and sin th given (the frame chain's, for the outputs)."""
    dL = bm[4]
    return z - side * bm[8] * st - dL * ct - dL - (bm[1] - 2.0 * dL) + bm[9]


@njit(cache=True, fastmath=_FAST, error_model="numpy")
def beam_with_rims(Fr, Fz, Mb, state, bm, material, variant):
    """Beam response with the rims of its notch as a unilateral contact.

    Returns (y, theta, x, EI, N, code): N >= 0 [N] the rim force (0: the notch is open),
    ``code`` RIM_OK, RIM_BUCKLED (the tip loads buckle the beam: the axial load is halved
    until it is stable, as the map does without rims) or RIM_FAILED (no rim force holds the
    gap at 0: the 1-D solve did not bracket or converge). The rim force acts on the distal
    ring along the bending frame's +z at the rim point, its lever arm taken at the ``state``'s
    rotation, the mean moment's arms at its (r, z, theta) (equal to the response's at a fixed
    point).
    """
    h = bm[1]
    y, th, xa, ok, EI, _ = _response(Fr, Fz, Mb, state, 0.0, 1.0, bm, material, variant)
    if not ok:
        # The open beam would buckle under this compression. With its notch closed (or
        # nearly) in the state, the rims share the compression: solve the rim force on the
        # state's side, from a gap of minus the notch gap at N = 0 (a placeholder: the open
        # beam has no response there). Else, or if that fails, the safeguarded step.
        side = 1.0 if state[2] >= 0.0 else -1.0
        if state[2] != 0.0 and rim_gap(state[1], state[2], side, bm) <= NEAR_CLOSED * bm[9]:
            r = _rim_force(Fr, Fz, Mb, state, side, -bm[9], EI, bm, material, variant)
            if r[5] == RIM_OK:
                return r
        p = Fz * h * h / EI
        f = Fr * h * h / EI
        m = Mb * h / EI
        ea = bm[7] * EI / bm[6]
        for _ in range(60):
            p *= 0.5
            y, th, xa, ok = beam_response(f, p, m, ea, bm[5], variant)
            if ok:
                break
        return y, th, xa, EI, 0.0, RIM_BUCKLED
    z = h * (1.0 + xa)
    # |sin th| <= |th| and -dL (1 + cos th) >= -2 dL: a notch this far open needs no trig
    if z - h + bm[9] - bm[8] * abs(th) > 0.0:
        return y, th, xa, EI, 0.0, RIM_OK
    side = 1.0 if th >= 0.0 else -1.0
    g0 = rim_gap(z, th, side, bm)
    if not (g0 < 0.0):  # open, or not finite (the map reports that as NON_FINITE)
        return y, th, xa, EI, 0.0, RIM_OK
    return _rim_force(Fr, Fz, Mb, state, side, g0, EI, bm, material, variant)


@inner(fastmath=_FAST)
def _rim_force(Fr, Fz, Mb, state, side, g0, EI, bm, material, variant):
    """The rim force N >= 0 on rim ``side`` that holds the gap at 0, from the gap g0 < 0 at
    N = 0 and the secant stiffness EI there; returns beam_with_rims' tuple."""
    h = bm[1]
    # bracket the rim force: the gap opens as N grows (an opening moment and tension). A
    # response bent past pi/2 is outside the beam model (near buckling on the plateau's soft
    # secant stiffness; its gap wraps with sin theta): bent that far open, the root lies below
    # (halve toward n_lo); that far closed, above (double, as for a buckled response). A
    # response the load-stiffness polynomial cannot give under tension (p^2 Q at a large
    # rim force) also lies above the root.
    tol = 1e-13 * h
    n_lo = 0.0
    g_lo = g0
    n_hi = -g0 * EI / (bm[8] * bm[8] * h)
    g_hi = -1.0
    y = th = xa = 0.0
    for _ in range(60):
        y, th, xa, ok, EI, g_hi = _response(Fr, Fz, Mb, state, n_hi, side, bm, material,
                                            variant)
        valid = ok and abs(th) <= _HALF_PI
        if (not ok and Fz + n_hi > 0.0) or (ok and not valid and side * th < 0.0):
            n_hi = 0.5 * (n_lo + n_hi)
            g_hi = -1.0
            continue
        if valid and g_hi >= 0.0:
            break
        n_lo = n_hi if valid else n_lo
        g_lo = g_hi if valid else g_lo
        n_hi *= 2.0
    if not (g_hi >= 0.0):
        return y, th, xa, EI, 0.0, RIM_FAILED
    # Illinois regula falsi on g(N) = 0
    keep = 0
    n = n_hi
    for _ in range(100):
        n = n_hi - g_hi * (n_hi - n_lo) / (g_hi - g_lo)
        y, th, xa, ok, EI, g = _response(Fr, Fz, Mb, state, n, side, bm, material, variant)
        if not ok:
            if Fz + n >= 0.0:
                return y, th, xa, EI, n, RIM_FAILED
            # the web buckles under the compression the rims leave it at this N: the root,
            # where they take more, lies above (the interpolant can land here when the lower
            # end of the bracket is the placeholder gap at N = 0, where the open beam buckles)
            n_lo = n
            continue
        if abs(g) < tol:
            return y, th, xa, EI, n, RIM_OK
        if g > 0.0:
            n_hi = n
            g_hi = g
            if keep == 1:
                g_lo *= 0.5
            keep = 1
        else:
            n_lo = n
            g_lo = g
            if keep == -1:
                g_hi *= 0.5
            keep = -1
    return y, th, xa, EI, n, RIM_FAILED


@inner
def memory_tensions(tensions, T_prev, n_nodes, S_span, mu, dphi, T_span):
    """Span tensions of every cable under friction with memory (into ``T_span``), from the
    accumulated deflections ``S_span``; returns the number of spans that slipped."""
    slipped = 0
    for a in range(n_nodes.shape[0]):
        ns = n_nodes[a] - 1
        prev = 0.0
        for j in range(ns):
            dphi[j] = S_span[a, j] - prev
            prev = S_span[a, j]
        slipped += spans_with_memory(tensions[a], dphi[:ns], T_prev[a, :ns], mu,
                                     T_span[a, :ns])
    return slipped
