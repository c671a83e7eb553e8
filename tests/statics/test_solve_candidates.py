"""``Solver.solve_candidates`` (one contact at B candidate arc lengths, packed straight into the
kernel's buffers: the contact estimator's lean path) must give exactly what ``Solver.solve``
gives with a ``Contact`` per candidate, cold, warm-started and with friction memory, on a ring,
on a beam and at the tip; wrong shapes and bad values are refused."""

from __future__ import annotations

import numpy as np
import pytest

import ccrobot

FIELDS = (
    "state",
    "tip_pose",
    "base_wrench",
    "sensed_wrench",
    "cable_length_change",
    "span_tensions",
    "T_base_beam_tip",
    "T_base_beam_base",
    "status",
    "iterations",
)


@pytest.fixture(scope="module")
def setup():
    robot = ccrobot.load_robot("dual")
    solver = ccrobot.Solver(robot, max_iter=60)
    t = np.zeros(8)
    t[0], t[1], t[4] = 2.5, 0.8, 0.3
    L = solver.model.length
    # spread over both segments, onto rings and beams, and the tip itself
    s = np.array([0.05, 0.31, 0.5, 0.62, 0.83, 0.97, 1.0]) * L
    return solver, t, s


@pytest.mark.parametrize("warm", ["cold", "x0", "x0+previous"])
@pytest.mark.parametrize("theta", [0.0, 1.1])
def test_equals_solve(setup, warm, theta):
    solver, t, s = setup
    force = np.array([0.04, -0.12, 0.03])
    kw = {}
    if warm != "cold":
        prev = solver.solve(t * 0.95, contacts=ccrobot.Contact(force * 0.9, s=s[-1]))
        kw["x0"] = np.asarray(prev.state)
        if warm == "x0+previous":
            kw["previous"] = np.asarray(prev.span_tensions)
    ref = solver.solve(t, contacts=ccrobot.Contact(force, s=s, theta=theta), parallel=False, **kw)
    got = solver.solve_candidates(t, force, s, theta=theta, **kw)
    assert got.status.shape == (s.size,) and bool(np.all(got.converged))
    for name in FIELDS:  # bit for bit: the same input buffer goes to the same kernel
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
    one = solver.solve_candidates(t, force, s[2:3], theta=theta, **kw)  # B = 1
    np.testing.assert_array_equal(one.state[0], ref.state[2])


def test_bad_inputs_are_refused(setup):
    solver, t, s = setup
    f = np.array([0.0, 0.1, 0.0])
    with pytest.raises(ValueError, match="tensions"):
        solver.solve_candidates(t[:7], f, s)
    with pytest.raises(ValueError, match="tensions"):
        solver.solve_candidates(-t, f, s)
    with pytest.raises(ValueError, match="force"):
        solver.solve_candidates(t, np.array([np.nan, 0, 0]), s)
    with pytest.raises(ValueError, match=r"\(B,\)"):
        solver.solve_candidates(t, f, s.reshape(1, -1))
    with pytest.raises(ValueError, match="x0"):
        solver.solve_candidates(t, f, s, x0=np.zeros((3, 3)))
    with pytest.raises(ValueError, match="previous"):
        solver.solve_candidates(t, f, s, previous=np.zeros((8, 2)))


def test_packed_buffer_equals_the_python_packing(setup):
    """The compiled packer (``statics._candidates.pack_candidates``) writes, bit for bit, the
    buffer the Python packing builds from ``loads.site_parts`` and ``_layout.pack_inputs``:
    sites on rings, on beams (alpha-turned), at a beam's end (xi rounding to 1), at the tip
    and past it within the rounding tolerance; two angles, surface and backbone radius, both
    friction modes; s off the robot and bad values are reported, not packed."""
    from ccrobot.statics import _layout
    from ccrobot.statics._candidates import pack_candidates
    from ccrobot.statics.loads import site_parts

    solver, t, _ = setup
    m = solver.model
    n, (nc, J) = m.n_beams, m.node_ring.shape
    L = m.length
    k = 5
    end = m.ring_start[k] + m.ring_length[k]
    s = np.array([0.0, 0.3 * m.ring_length[0], end + 1e-5, np.nextafter(m.ring_start[k + 1], 0.0),
                  m.ring_start[k + 1], 0.5 * L, L, L * (1 + 1e-13)])  # fmt: skip
    rng = np.random.default_rng(3)
    force = np.array([0.04, -0.12, 0.03])
    prev = rng.uniform(0.0, 2.0, (nc, J - 1))
    x0 = rng.normal(0.0, 1e-3, (n, 3))
    for theta, r, mode, T_prev in ((0.0, 0.6e-3, 0.0, solver._no_memory), (1.1, 0.0, 2.0, prev)):
        sites = [site_parts(m, float(v), theta, r) for v in s]
        ring = np.full((s.size, _layout.N_EXTERNAL), -1.0)
        local = np.zeros((s.size, _layout.N_EXTERNAL, 3))
        fext = np.zeros((s.size, _layout.N_EXTERNAL, 3))
        xi = np.zeros((s.size, _layout.N_EXTERNAL))
        ring[:, 0] = [c[0] for c in sites]
        local[:, 0] = [c[1:4] for c in sites]
        xi[:, 0] = [c[4] for c in sites]
        fext[:, 0] = force
        ref = _layout.pack_inputs(s.size, n, J, t, mode, (ring, local, fext, xi), T_prev, x0)
        got, bad = pack_candidates(t, mode, force, s, theta, r, np.ascontiguousarray(T_prev),
                                   x0, m.ring_start, m.ring_length, m.ring_frame_twist, m.beam,
                                   float(L))  # fmt: skip
        assert bad == -1
        np.testing.assert_array_equal(got, ref)
    assert any(c[4] > 0 for c in sites) and any(c[0] == k + 1 and c[4] == 0 for c in sites)
    args = (solver._no_memory, x0, m.ring_start, m.ring_length, m.ring_frame_twist, m.beam, L)
    assert pack_candidates(t, 0.0, force, np.array([0.1 * L, -1e-6]), 0.0, 0.6e-3, *args)[1] == 1
    assert pack_candidates(t, 0.0, force, np.array([L * 1.01]), 0.0, 0.6e-3, *args)[1] == 0
    assert pack_candidates(-t, 0.0, force, s, 0.0, 0.6e-3, *args)[1] == -2
    with pytest.raises(ValueError, match="outside the robot"):
        solver.solve_candidates(t, force, np.array([0.5 * L, 1.2 * L]))
