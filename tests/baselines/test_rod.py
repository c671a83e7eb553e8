"""The Cosserat rod baseline against closed forms, physical identities, the core, PyElastica."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import ccrobot
from ccrobot.baselines.cantilever import solve_cantilever
from ccrobot.baselines.rod import (
    section_stiffness,
    shear_coefficient,
    solve_rod,
)
from ccrobot.beams.material import SUPERELASTIC, curvature_from_moment

E, NU = 47.05e9, 0.30
B, W = 0.7e-3, 0.6e-3  # section depth, thickness [m]
EI = E * B * W**3 / 12


def arc_error(steps, theta=math.pi / 3, theory="reissner"):
    """Tip error [m] of a 10 mm rod bent by a pure moment into an arc of angle ``theta``."""
    L = 10e-3
    kappa = theta / L
    res = solve_cantilever(
        L, E=E, nu=NU, b=B, w=W, tip_moment=(0, EI * kappa, 0), steps=steps, theory=theory
    )
    exact = np.array([(1 - math.cos(theta)) / kappa, 0.0, math.sin(theta) / kappa])
    assert res.status == 0
    return np.linalg.norm(res.tip_position - exact)


def test_pure_moment_arc_converges_at_fourth_order():
    errs = [arc_error(n) for n in (1, 2, 4, 8, 16)]
    L = 10e-3
    assert errs[-1] < 2e-7 * L  # 16 RK4 steps for 60 deg: within 2e-7 of the length [m]
    orders = [math.log2(errs[k] / errs[k + 1]) for k in range(3)]
    assert all(3.5 < p < 4.5 for p in orders), orders  # classical RK4


def test_pure_moment_arc_kirchhoff_equals_reissner():
    # no internal force: shear and extension vanish, so both theories give the arc
    assert arc_error(8, theory="kirchhoff") == pytest.approx(arc_error(8), abs=1e-15)


def test_euler_bernoulli_cantilever_tip_force():
    L, F = 20e-3, 1e-3  # small load: geometric nonlinearity O((F L^2 / EI)^2) ~ 1e-6
    res = solve_cantilever(
        L, E=E, nu=NU, b=B, w=W, tip_force=(F, 0, 0), steps=8, theory="kirchhoff"
    )
    exact = F * L**3 / (3 * EI)
    assert res.tip_position[0] == pytest.approx(exact, rel=2e-6)
    # the tip rotation: F L^2 / (2 EI)
    assert math.asin(res.tip_rotation[0, 2]) == pytest.approx(F * L**2 / (2 * EI), rel=2e-6)


def test_timoshenko_short_thick_beam():
    L, F = 0.7e-3, 0.05  # one notch beam: L/w = 1.17
    st = section_stiffness(E, NU, B, W, 0.0)
    res = solve_cantilever(L, E=E, nu=NU, b=B, w=W, tip_force=(F, 0, 0), steps=4)
    # the reference from first principles, not from section_stiffness: G = E / (2 (1 + nu)),
    # Cowper's shear coefficient of a rectangle kappa = 10 (1 + nu) / (12 + 11 nu)
    G = E / (2 * (1 + NU))
    kappa = 10 * (1 + NU) / (12 + 11 * NU)
    assert st["kGA"] == pytest.approx(kappa * G * B * W, rel=1e-12)  # [N]
    assert st["EA"] == pytest.approx(E * B * W, rel=1e-12) and st["EI_in"] == pytest.approx(EI)
    bending, shear = F * L**3 / (3 * EI), F * L / (kappa * G * B * W)
    assert shear / bending > 0.3  # shear is a third of the deflection for this beam
    assert res.tip_position[0] == pytest.approx(bending + shear, rel=1e-5)
    # k_s of the core's TBCM (model.md 3) is EI / (kappa G A h^2) with the same kappa
    ks = (12 + 11 * NU) / (10 + 10 * NU) * (1 + NU) * W**2 / (6 * L**2)
    assert EI / (shear_coefficient(NU) * E / (2 * (1 + NU)) * B * W * L**2) == pytest.approx(ks)


def test_superelastic_pure_moment():
    L, Em, eps = 0.7e-3, 3.764e9, 0.01
    M = 3.0 * E * EI / E * 2 * eps / W  # three times the onset moment [N m]
    res = solve_cantilever(
        L, E=E, nu=NU, b=B, w=W, tip_moment=(0, M, 0), steps=8, law=(SUPERELASTIC, Em, eps)
    )
    kappa = curvature_from_moment(M, E, Em, eps, B, W, SUPERELASTIC)
    assert math.atan2(res.tip_rotation[0, 2], res.tip_rotation[2, 2]) == pytest.approx(
        kappa * L, rel=1e-6
    )  # RK4 on the rotation, 8 steps


def test_rod_vs_core_small_load_rigid_out_of_plane(single_linear):
    # with the out-of-plane and torsional stiffness made huge (webs at 1 m) the rod and the
    # core's TBCM are the same linear Timoshenko chain under the same cable loads
    a = ccrobot.solve(single_linear, {"C1": 1.0})
    b = solve_rod(single_linear, {"C1": 1.0}, web_radius=1.0)
    assert b.converged
    assert np.max(np.abs(b.tip_position - a.tip_position)) < 1e-5 * a.tip_position[0]


def test_rod_vs_core_small_load_out_of_plane_compliance(single_linear):
    # with the webs at their real radius the even beams bend about their stiff axis under
    # the same moment: + EI_in / EI_out ~ 1/78 of the rotation (derived in docs/baselines.md)
    a = ccrobot.solve(single_linear, {"C1": 1.0})
    b = solve_rod(single_linear, {"C1": 1.0})
    rel = b.tip_position[0] / a.tip_position[0] - 1
    # measured 1.08 %: below the full share 1 / 78 = 1.28 % (only the even beams bend about
    # their stiff axis, and the tip's x is not rotation alone), above half of it
    assert rel == pytest.approx(0.0108, abs=0.0005)
    assert 0.5 / 78 < rel < 1 / 78


def test_equilibrium_base_cut(single):
    # the rod's internal force at the base of beam 1 equals the spans that cross that cut
    # pulling back along themselves, plus the tip load [N]
    tf = np.array([0.1, -0.05, 0.0])
    res = solve_rod(single, {"C1": 4.0, "C4": 1.0}, tip_force=tf)
    from ccrobot.statics import model_arrays

    m = model_arrays(single)
    F = tf.copy()
    for a in range(8):
        j = m.cross[a, 0]
        p = res.cable_points[a]
        u = (p[j + 1] - p[j]) / np.linalg.norm(p[j + 1] - p[j])
        F -= res.span_tensions[a, j] * u
    assert np.allclose(res.info["base_unknowns"][:3], F, atol=1e-9)


def test_batch_equals_single_and_unloading(single):
    T = np.array([[3.0, 0, 0, 0, 0, 0, 0, 0], [0, 0, 5.0, 0, 0, 0, 0, 0]])
    batch = solve_rod(single, T, unloading=[False, True])
    for k in range(2):
        one = solve_rod(single, T[k], unloading=bool(k))
        assert np.allclose(batch.tip_pose[k], one.tip_pose, atol=1e-12)
    # unloading: tension grows distally, so it bends more
    load = solve_rod(single, T[1])
    assert np.linalg.norm(batch.tip_position[1, :2]) > np.linalg.norm(load.tip_position[:2])
    assert np.nanmax(batch.span_tensions[1, 2]) > 5.0


def _tip_angle(res):
    return math.atan2(res.tip_pose[0, 2], res.tip_pose[2, 2])


def test_memory_extremes_are_the_papers_laws(single):
    # previous tensions below every loading edge: the loading law; above every unloading
    # edge: the unloading law, to the last bit (spans_with_memory sums like cable_spans)
    up = solve_rod(single, {"C1": 5.0})
    down = solve_rod(single, {"C1": 5.0}, unloading=True)
    low = solve_rod(single, {"C1": 5.0}, previous=np.zeros_like(up.span_tensions))
    high = solve_rod(single, {"C1": 5.0}, previous=np.full_like(up.span_tensions, 1e3))
    assert np.array_equal(low.tip_pose, up.tip_pose)
    assert np.array_equal(high.tip_pose, down.tip_pose)
    assert low.info["memory"] and not up.info["memory"]


def test_memory_small_reversal_sticks(single):
    # pulled in to 5 N, then paid out by 0.1 N: the distal spans stick at their loaded
    # tensions, so the robot bends more than the loading law and less than the unloading
    # law at 4.9 N (the start of a hysteresis loop)
    up = solve_rod(single, {"C1": 5.0})
    mem = solve_rod(single, {"C1": 4.9}, previous=up, x0=up)
    load = solve_rod(single, {"C1": 4.9}, x0=up)
    unload = solve_rod(single, {"C1": 4.9}, unloading=True, x0=up)
    assert mem.converged
    assert _tip_angle(load) < _tip_angle(mem) < _tip_angle(unload)
    last = int(np.sum(np.isfinite(up.span_tensions[0]))) - 1
    assert mem.span_tensions[0, last] == pytest.approx(up.span_tensions[0, last], rel=1e-6)
    assert mem.span_tensions[0, 0] == pytest.approx(4.9, rel=1e-12)  # span 0 slipped
    # batch == single with memory; the previous span tensions as an array work the same
    T = np.array([[0, 0, 0, 0, 0, 0, 0, 0], [4.9, 0, 0, 0, 0, 0, 0, 0]], dtype=float)
    T[0, 0] = 4.9
    batch = solve_rod(single, T, previous=up.span_tensions, x0=up)
    assert np.allclose(batch.tip_pose[1], mem.tip_pose, atol=1e-12)
    with pytest.raises(ValueError, match="previous"):
        solve_rod(single, {"C1": 4.9}, previous=np.zeros((3, 2)))


def test_status_reported_not_hidden(single):
    res = solve_rod(single, {"C1": 7.0}, max_iter=1, continuation=False)
    assert res.status == 1 and not res.converged
    with pytest.raises(RuntimeError):
        res.raise_for_status()


@pytest.mark.parametrize(
    "kw",
    [
        {"theory": "timoshenko"},
        {"steps_per_beam": 0},
        {"material": "steel"},
        {"tol": -1.0},
        {"web_radius": -1.0},
    ],
)
def test_bad_options(single, kw):
    with pytest.raises(ValueError):
        solve_rod(single, {"C1": 1.0}, **kw)


def test_bad_tensions(single):
    with pytest.raises(ValueError, match="cannot push"):
        solve_rod(single, [-1.0, 0, 0, 0, 0, 0, 0, 0])


# PyElastica's damped dynamics to steady state, in a process of its own: there numba compiles
# PyElastica's kernels (~35 s CPU, most of this test) at LLVM optimisation level 1 instead of
# 3, about a third less compile for the same tips, bit for bit at 8 s (level 0 compiles less
# still but integrates 10x slower), and without LLVM's loop and SLP vectorizers: the same tips
# bit for bit, 7-10 % less CPU in that process (side by side: 18.9 s instead of 20.4 s at
# load 4, 24.5 s instead of 27.4 s at load 11-15; the integration no slower). The package's own
# kernels are not compiled there. The
# damping (14 /s, about critical for the first bending mode, 7 rad/s) leaves the steady state
# unchanged and reaches it in 2 s of simulated time: the tips within 1.3e-6 m (force) and
# 2.5e-7 m (couple) of 8 s at the damping of 8 /s, where 2 s at 8 /s was 6.8e-5 m short and
# 4 s cost 1.4x the CPU (PyElastica 1.0, 40 elements, dt 6.25e-5 s; 20 elements, dt 1.25e-4
# s, are 1.2 % of L from the shooting solver: outside the test's 1 %, 40 elements are 0.6 %).
# Two more savings in that process, the same tips bit for bit (its whole output the same):
# numba's message for a slice assignment whose shapes differ (PyElastica's kernels assign
# `a[:] = b` throughout) is string formatting that numba compiles with them, 3.9 s of the
# process's compile (per-function compile times, numba's compile events); the process takes
# the constant message numba has for its generic target instead (only the error path of a
# shape mismatch differs). And Python's cyclic garbage collector, which numba's compiler
# keeps busy, is off in that short process (it frees everything at exit; 340 MB at most
# instead of 300). Cold cache, alternated in one sitting at load 10-12: 16.3 and 17.8 s of CPU
# instead of 20.8 and 21.9 s.
_PYELASTICA = """
import gc, json, sys
gc.disable()
import numpy as np
import numba.np.arrayobj as arrayobj
arrayobj.ol_raise_with_shape_context_cpu.__code__ = (
    arrayobj.ol_raise_with_shape_context_generic.__code__
)
import elastica as ea

class Sim(ea.BaseSystemCollection, ea.Constraints, ea.Forcing, ea.Damping):
    pass

class TipCouple(ea.NoForces):
    def __init__(self, torque):
        self.torque = np.asarray(torque)

    def apply_torques(self, system, time=0.0):
        system.external_torques[:, -1] += self.torque

L, r, Emod, rho, n_el, t_end = 0.5, 0.01, 1e7, 1000.0, 40, 2.0
out = {}
for load in ("force", "couple"):
    sim = Sim()
    rod = ea.CosseratRod.straight_rod(
        n_el, np.zeros(3), np.array([0, 0, 1.0]), np.array([1.0, 0, 0]), L, r, rho,
        youngs_modulus=Emod, shear_modulus=Emod / 3,
    )
    sim.append(rod)
    sim.constrain(rod).using(
        ea.OneEndFixedBC, constrained_position_idx=(0,), constrained_director_idx=(0,)
    )
    EIr = rod.bend_matrix[1, 1, 0]
    if load == "force":
        F = np.array([0.5 * EIr / L**2, 0, 0])
        sim.add_forcing_to(rod).using(ea.EndpointForces, np.zeros(3), F, ramp_up_time=0.5)
    else:
        sim.add_forcing_to(rod).using(TipCouple, np.array([0, 0.5 * EIr / L, 0]))
    dt = 6.25e-5  # stable for 40 elements (1e-4 is not)
    sim.dampen(rod).using(ea.AnalyticalLinearDamper, uniform_damping_constant=14.0, time_step=dt)
    sim.finalize()
    ea.integrate(ea.PositionVerlet(), sim, t_end, int(round(t_end / dt)), progress_bar=False)
    out[load] = {
        "L": L,
        "tip": rod.position_collection[:, -1].tolist(),
        "EA": rod.shear_matrix[2, 2, 0],
        "kGA": rod.shear_matrix[0, 0, 0],
        "EI_in": EIr,
        "EI_out": rod.bend_matrix[0, 0, 0],
        "GJ": rod.bend_matrix[2, 2, 0],
    }
print(json.dumps(out))
"""


@pytest.mark.slow
def test_against_pyelastica():
    """Steady state of PyElastica's Cosserat rod (damped dynamics) on a cantilever under a
    dead tip force and under a tip couple in the rod's material frame (a tendon anchored at
    the tip and routed along the backbone: a follower moment), against our shooting solver
    with PyElastica's own section stiffnesses."""
    pytest.importorskip("elastica")
    env = dict(os.environ, NUMBA_OPT="1", NUMBA_LOOP_VECTORIZE="0", NUMBA_SLP_VECTORIZE="0")
    run = subprocess.run(
        [sys.executable, "-c", _PYELASTICA], env=env, capture_output=True, text=True, timeout=1800
    )
    assert run.returncode == 0, run.stderr[-2000:]
    sims = json.loads(run.stdout.splitlines()[-1])
    for load, sim in sims.items():
        L, EIr = sim["L"], sim["EI_in"]
        st = {k: sim[k] for k in ("EA", "kGA", "EI_in", "EI_out", "GJ")}
        kw = (
            {"tip_force": (0.5 * EIr / L**2, 0, 0)}
            if load == "force"
            else {"tip_moment": (0, 0.5 * EIr / L, 0)}
        )
        ours = solve_cantilever(L, E=1.0, nu=0.3, b=1.0, w=1.0, steps=64, stiffness=st, **kw)
        tip = np.asarray(sim["tip"])
        # PyElastica (40 elements) is itself 2.5 % off the closed-form arc: 1 % of L [m]
        assert np.linalg.norm(tip - ours.tip_position) < 1e-2 * L, (load, tip, ours)
    assert set(sims) == {"force", "couple"}


def _sensed_base_frame(robot, res):
    """The rod's sensed force [N] rotated from the F/T sensor frame to the base frame."""
    w = (
        res.sensed_wrench
        if getattr(res, "sensed_wrench", None) is not None
        else (res.info["sensed_wrench"])
    )
    R = np.asarray(robot.T_base_sensor)[:3, :3]
    return R @ np.asarray(w)[:3]


def test_sensed_wrench_is_the_contact_force_equation(dual):
    from ccrobot.baselines._rod_result import entry_directions
    from ccrobot.baselines.rod import rod_model

    T = np.array([3.0, 1.0, 2.0, 0, 0, 0, 0.5, 0])
    # The identity is checked at 1e-9 EI/h^2 of beam 1 (1.5e-7 N) on solves at tol = 1e-11.
    # The stopping rule bounds the last step (tip wrench on held cable loads, shape change),
    # not the equilibrium error itself: at the default tol = 1e-9 this case stops with the
    # identity off by 1.06e-6 N (x), at 1e-11 by 1.5e-9 N, so the rod is solved tighter here.
    atol = 1e-9 * rod_model(dual).scale[0]  # 1.5e-7 N
    d = entry_directions(dual)
    assert np.allclose(d, [0, 0, -1])  # axial entries (the core's helper)
    free = solve_rod(dual, T, tol=1e-11)
    # no contact: F_s = sum_a T_a d_a (to the solver's tolerance on the tip wrench) [N]
    assert np.allclose(_sensed_base_frame(dual, free), T @ d, rtol=0, atol=atol)
    # a contact on a ring: F_s - sum_a T_a d_a = F_c [N]
    Fc = np.array([0.2, -0.1, 0.05])
    c = ccrobot.Contact(force=Fc, s=0.6 * dual.length, theta=0.3)
    hit = solve_rod(dual, T, contact=c, tol=1e-11)
    assert hit.converged
    assert np.allclose(_sensed_base_frame(dual, hit) - T @ d, Fc, rtol=0, atol=atol)
    # the robot's base wrench misses the entry guides' reaction
    assert np.linalg.norm(np.asarray(hit.base_wrench[:3]) - _sensed_base_frame(dual, hit)) > 0.01
