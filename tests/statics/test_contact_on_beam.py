"""A contact at its true arc length on a beam (issue 9 part 1; docs/model.md section 3).

References: the Euler-Bernoulli closed form of a cantilever with a force at an interior point
(the ``eb`` variant must reproduce it to round-off), the Reissner shooting oracle on the
proximal part plus a rigid distal part (TBCM, with shear: exact in the linear range),
continuity of every output in ``s`` across a beam and a ring boundary, fast == loop.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import ccrobot
from ccrobot.statics import model_arrays
from ccrobot.statics.model import B_DL, B_E, B_EI, B_H, B_PHI
from oracles.reissner import solve_cantilever
from statics.cases import tensions

THETAS = (0.0, 1.0, math.pi / 2, 3.0)  # [rad] material angles of the contact


def _beam0_case(robot, xi, force, beam):
    """Robot without cable tension, a force on the backbone at fraction xi of beam 1: only
    beam 1 is loaded (everything distal is unloaded and straight)."""
    model = model_arrays(robot)
    start = model.ring_start[0] + model.ring_length[0]
    s = start + xi * (model.ring_start[1] - start)
    res = ccrobot.solve(robot, np.zeros(8), beam=beam, tol=1e-13,
                        contact=ccrobot.Contact([force, 0.0, 0.0], s=s, radius=0.0))
    assert res.converged
    return res.state[0], model


@pytest.mark.parametrize("xi", [0.2, 0.5, 0.8])
def test_euler_bernoulli_interior_force_is_exact(single_linear, xi):
    """``eb``: tip deflection F a^3/(3 EI) + (h - a) F a^2/(2 EI), rotation F a^2/(2 EI) for
    a force F at a = xi h (the work-consistent tip load is exact for the cubic beam)."""
    F = 20.0  # [N]
    x, model = _beam0_case(single_linear, xi, F, "eb")
    h, EI = model.beam[0, B_H], model.beam[0, B_EI]
    a = xi * h
    th = F * a * a / (2 * EI)
    np.testing.assert_allclose(x[2], th, rtol=1e-10)  # [rad]
    np.testing.assert_allclose(x[0], F * a**3 / (3 * EI) + (h - a) * th, rtol=1e-10)  # [m]


@pytest.mark.parametrize("xi", [0.25, 0.5, 0.75])
def test_tbcm_interior_force_against_reissner(single_linear, xi):
    """TBCM (shear included) against the geometrically exact Reissner cantilever of length a
    = xi h under the force, continued rigidly to the tip: exact in the linear range (5 N:
    below 3e-6 relative); at 1.2-2.7 deg (200 N on the stiff linear beam) within 0.3 %."""
    model = model_arrays(single_linear)
    h, EI, Phi, e = (model.beam[0, c] for c in (B_H, B_EI, B_PHI, B_E))
    kGA, EA = 12 * EI / (Phi * h * h), EI / (e * h * h)
    for F, rtol in ((5.0, 3e-6), (200.0, 3e-3)):
        x, _ = _beam0_case(single_linear, xi, F, "tbcm")
        a = xi * h
        ur, uz, th = solve_cantilever(a, EI, kGA, EA, F, 0.0, 0.0)
        ref = (ur + (h - a) * math.sin(th), th)
        np.testing.assert_allclose((x[0], x[2]), ref, rtol=rtol)


@pytest.mark.parametrize("k", [3, 15], ids=["segment A beam 4", "segment B beam 4"])
def test_outputs_are_continuous_in_s_across_a_beam(dual, k):
    """0.25 N swept in 401 steps from inside ring k across beam k + 1 into ring k + 1, at
    several material angles: tip position, sensed moment and cable lengths change by at most
    1.6x their median rate over any step (no jump; the old nearer-ring rule jumped by up to
    0.72 mm at the tip), all converged."""
    model = model_arrays(dual)
    solver = ccrobot.Solver(dual)
    end, start = model.ring_start[k] + model.ring_length[k], model.ring_start[k + 1]
    s = np.linspace(end - 0.3e-3, start + 0.3e-3, 401)
    t = tensions(C1=2.0, C2=1.0)
    for theta in THETAS:
        force = [0.25 * math.sin(theta + 1.0), 0.25 * math.cos(theta + 1.0), 0.0]  # [N]
        res = solver.solve(t, contacts=ccrobot.Contact(force, s=s, theta=theta))
        assert res.converged.all()
        for out in (res.tip_position, res.cable_lengths, res.sensed_wrench[:, 3:]):
            rate = np.linalg.norm(np.diff(out, axis=0), axis=1) / np.diff(s)
            assert rate.max() <= 1.6 * np.median(rate) + 1e-12, (theta, rate.max())


def test_contact_at_the_beam_ends_equals_the_ring_faces(single):
    """xi -> 0 and xi -> 1 reproduce the contact on the ring faces to solver tolerance."""
    model = model_arrays(single)
    t = tensions(C1=3.0)
    end, start = model.ring_start[5] + model.ring_length[5], model.ring_start[6]
    for s_face, s_in in ((end, end + 1e-12), (start, start - 1e-12)):
        a = ccrobot.solve(single, t, contact=ccrobot.Contact([0.1, 0.2, 0.0], s=s_face, theta=0.4))
        b = ccrobot.solve(single, t, contact=ccrobot.Contact([0.1, 0.2, 0.0], s=s_in, theta=0.4))
        np.testing.assert_allclose(a.tip_pose, b.tip_pose, atol=1e-9)  # [m]


@pytest.mark.parametrize("beam", ["tbcm", "bcm"])
def test_contact_on_a_beam_fast_equals_loop(dual, beam):
    """A contact inside beam 16 (segment B) and one inside beam 5: fast == loop to 1e-9."""
    model = model_arrays(dual)
    s1 = model.ring_start[4] + model.ring_length[4] + 0.3e-3
    s2 = model.ring_start[15] + model.ring_length[15] + 0.5e-3
    kw = dict(contact=[ccrobot.Contact([0.0, 0.25, 0.0], s=s1, theta=1.0),
                       ccrobot.Contact([0.2, 0.0, 0.1], s=s2, theta=2.5)],
              beam=beam, tol=1e-12)
    fast = ccrobot.solve(dual, tensions(C1=2.0, C2=1.5), **kw)
    loop = ccrobot.solve(dual, tensions(C1=2.0, C2=1.5), method="loop", **kw)
    assert fast.converged and loop.converged
    np.testing.assert_allclose(fast.state, loop.state, atol=1e-9)  # [m, rad]
    np.testing.assert_allclose(fast.tip_pose, loop.tip_pose, atol=1e-9)  # [m]


# ---- a beam with a root length (dual, segment A: dL = 0.21 mm, notch 0.7 mm, model beam
# h + 2 dL = 1.12 mm): references that do not come from the contact code


@pytest.mark.parametrize("beam", ["eb", "tbcm"])
def test_mid_notch_force_with_root_length_matches_the_cantilever_closed_form(dual, beam):
    """The middle of the notch is the middle of the model beam (a = (h + 2 dL) / 2 from its
    root), so a 1 mN side force there (linear range: 3e-6 rad) must give the cantilever's
    closed form: rotation F a^2 / (2 EI), deflection F a^3 / (3 EI) + F a / kGA (tbcm: the
    shear of Phi; eb: none) + (L - a) theta, to 1e-7 relative."""
    x, model = _beam0_case(dual, 0.5, 1e-3, beam)
    L, EI, Phi, dL = (model.beam[0, c] for c in (B_H, B_EI, B_PHI, B_DL))
    assert dL > 0.2e-3  # the property under test needs a root length
    a = 0.5 * L
    shear = 0.0 if beam == "eb" else Phi * L * L / (12 * EI)  # 1/kGA [1/N]
    th = 1e-3 * a * a / (2 * EI)
    np.testing.assert_allclose(x[2], th, rtol=1e-7)  # [rad]
    np.testing.assert_allclose(x[0], 1e-3 * (a**3 / (3 * EI) + a * shear) + (L - a) * th,
                               rtol=1e-7)  # [m]  # fmt: skip


def test_a_force_on_a_notch_turns_its_tip_toward_the_force_more_the_further_out(dual):
    """A side force F at a from a cantilever's root turns its tip by the integral of
    F (a - s) / EI over [0, a] = F a^2 / (2 EI): > 0 for every a > 0 and growing with a.
    dual, 1 mN on beam 1 from xi = 0.05 to the distal ring face: the beam's rotation is
    positive and strictly increasing in xi (a moment arm short by 2 dL turned it backward
    near the proximal face: -0.0002 F L^2 / EI at xi = 0.1)."""
    th = [_beam0_case(dual, xi, 1e-3, "tbcm")[0][2]
          for xi in (0.05, 0.1, 0.2, 0.35, 0.5, 0.65, 0.8, 0.9, 1.0)]  # fmt: skip
    assert th[0] > 0 and np.all(np.diff(th) > 0), th  # [rad]
