"""The sensing-chain model: analytic references, physical identities and its limits."""

from dataclasses import replace

import numpy as np
import pytest

from ccrobot.sensing.el3164 import FLAG_OVERRANGE, counts_from_voltage, flags_from_counts
from ccrobot.twin.bracket import (
    REFERENCE_TEMPERATURE,
    BracketParams,
    DriftParams,
    SessionConditions,
    compliance_from_params,
    full_scale_strain,
    make_drive_unit,
    strain_from_tension,
    voltage_from_strain,
    voltage_per_newton,
)

P = BracketParams()
IDEAL = P.ideal()


def test_compliance_matches_lever_rule_and_cantilever_formula():
    S = compliance_from_params(P)
    bending = 6.0 / (P.youngs_modulus * P.face_width * P.face_thickness**2)
    # The two faces together carry each cable's whole load (lever rule).
    np.testing.assert_allclose(
        S.sum(axis=0), bending * np.array([P.lever_arm_upper, P.lever_arm_lower]), rtol=1e-12
    )
    share_near = (P.face_half_spacing + P.capstan_radius) / (2 * P.face_half_spacing)
    np.testing.assert_allclose(S[0, 0], bending * share_near * P.lever_arm_upper, rtol=1e-12)
    # Each cable loads the face on its own side more: both tensions are observable.
    assert S[0, 0] > S[1, 0] and S[1, 1] > S[0, 1]
    assert np.linalg.cond(S) < 5.0


def test_mirror_symmetry_with_equal_lever_arms():
    p = replace(P, lever_arm_lower=P.lever_arm_upper)
    S = compliance_from_params(p)
    np.testing.assert_allclose(S[0, 0], S[1, 1], rtol=1e-12)
    np.testing.assert_allclose(S[0, 1], S[1, 0], rtol=1e-12)


def test_only_net_load_observable_when_cables_leave_on_the_axis():
    # Limit: cable tangent points on the shaft axis -> both faces see only T_a l_a + T_b l_b.
    p = replace(P, capstan_radius=1e-12, lever_arm_lower=P.lever_arm_upper)
    assert np.linalg.cond(compliance_from_params(p)) > 1e9


def test_ideal_chain_is_the_closed_form_bridge():
    t = np.linspace(0, 1, 50)
    tension = np.column_stack([9.0 * t, 4.0 * (1 - t)])
    strain = strain_from_tension(IDEAL, tension, t)
    np.testing.assert_allclose(strain, tension @ compliance_from_params(IDEAL).T, rtol=1e-12)
    v = voltage_from_strain(IDEAL, strain)
    gf = IDEAL.gauge_factor
    bridge = IDEAL.excitation_voltage / 4 * gf * strain / (1 + gf * strain / 2)
    np.testing.assert_allclose(v, IDEAL.output_offset_voltage + IDEAL.amplifier_gain * bridge)
    # Small-signal sensitivity (bridge nonlinearity < 0.2 % at 1 N).
    dv = voltage_from_strain(IDEAL, strain_from_tension(IDEAL, [[1.0, 0.0]], [0.0])) - 1.5
    np.testing.assert_allclose(dv[0], voltage_per_newton(IDEAL)[:, 0], rtol=2e-3)


def test_zero_tension_reads_the_output_offset_and_cables_cannot_push():
    v = voltage_from_strain(IDEAL, strain_from_tension(IDEAL, [[0.0, 0.0], [-3.0, -1.0]], [0, 1]))
    np.testing.assert_allclose(v, IDEAL.output_offset_voltage, atol=1e-15)


def test_nonlinearity_at_full_scale():
    p = replace(IDEAL, nonlinearity=-0.03)
    s_lin = strain_from_tension(IDEAL, [[P.full_scale_tension, 0.0]], [0.0])
    s_nl = strain_from_tension(p, [[P.full_scale_tension, 0.0]], [0.0])
    np.testing.assert_allclose(s_nl[0, 0] / s_lin[0, 0], 0.97, rtol=1e-12)


def test_hysteresis_depends_on_direction_and_saturates_at_twice_h_max():
    p = replace(IDEAL, hysteresis=0.01)
    t = np.linspace(0.0, 2.0, 4001)
    tension = np.column_stack([10.0 * (1.0 - np.abs(1.0 - t)), np.zeros_like(t)])  # up, down
    strain = strain_from_tension(p, tension, t)
    elastic = strain_from_tension(IDEAL, tension, t)
    h = strain - elastic
    mid_up, mid_down = 1000, 3000  # both at 5 N
    np.testing.assert_allclose(tension[mid_up, 0], tension[mid_down, 0])
    width = h[mid_up, 0] - h[mid_down, 0]
    h_max = 0.01 * full_scale_strain(p)
    # Loop half-width approaches h_max once the strain has travelled >> the closure strain.
    np.testing.assert_allclose(width, 2 * h_max, rtol=0.02)
    assert np.all(np.abs(h) <= h_max * (1 + 1e-12))


def test_hysteresis_is_rate_independent():
    p = replace(IDEAL, hysteresis=0.01)
    tension = np.column_stack([np.linspace(0, 8, 200), np.zeros(200)])
    slow = strain_from_tension(p, tension, np.linspace(0, 100, 200))
    fast = strain_from_tension(p, tension, np.linspace(0, 1, 200))
    np.testing.assert_allclose(slow, fast, rtol=1e-12)


def test_creep_step_response_has_its_time_constant():
    p = replace(IDEAL, creep=0.02, creep_time_constant=5.0)
    t = np.linspace(0.0, 40.0, 40001)
    tension = np.column_stack([np.where(t > 0.0, 5.0, 0.0), np.zeros_like(t)])
    strain = strain_from_tension(p, tension, t)
    elastic = strain_from_tension(IDEAL, tension, t)[:, 0]
    creep = strain[:, 0] - elastic
    i_tau = np.searchsorted(t, 5.0 + t[1])
    # Exponential approach to creep * elastic, 63 % after one time constant (dt = 1 ms).
    np.testing.assert_allclose(creep[-1], 0.02 * elastic[-1], rtol=1e-3)
    np.testing.assert_allclose(creep[i_tau] / creep[-1], 1 - np.exp(-1), atol=2e-3)


def test_temperature_gives_apparent_strain_and_sensitivity_change():
    p = replace(IDEAL, thermal_apparent_strain=3e-6, thermal_sensitivity=3e-3)
    warm = SessionConditions(ambient_temperature=REFERENCE_TEMPERATURE + 2.0)
    s0 = strain_from_tension(p, [[0.0, 0.0], [5.0, 0.0]], [0, 1], warm)
    np.testing.assert_allclose(s0[0], 6e-6, rtol=1e-12)
    ref = strain_from_tension(IDEAL, [[5.0, 0.0]], [0])[0]
    np.testing.assert_allclose(s0[1] - 6e-6, ref * 1.006, rtol=1e-12)


def test_session_offset_and_linear_drift():
    cond = SessionConditions(offset_strain=(1e-5, -2e-5), drift_rate=(1e-7, 0.0))
    s = strain_from_tension(IDEAL, np.zeros((3, 2)), [0.0, 10.0, 20.0], cond)
    np.testing.assert_allclose(s[:, 0], [1.0e-5, 1.1e-5, 1.2e-5], rtol=1e-12)  # 1e-7 /s * 10 s
    np.testing.assert_allclose(s[:, 1], -2e-5, rtol=1e-12)


def test_large_tension_saturates_the_terminal_and_is_flagged():
    v = voltage_from_strain(P, strain_from_tension(P, [[1.0, 0.0], [40.0, 40.0]], [0, 1]))
    counts, status = counts_from_voltage(v)
    assert counts[1].tolist() == [0x7FFF, 0x7FFF]
    assert np.all(flags_from_counts(counts, status, check_toggle=False)[1] & FLAG_OVERRANGE)
    assert not flags_from_counts(counts, status, check_toggle=False)[0].any()


def test_noise_level_and_seeding():
    e = np.zeros((20000, 2))
    a = voltage_from_strain(P, e, np.random.default_rng(3))
    b = voltage_from_strain(P, e, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a.std(), P.noise_voltage_rms, rtol=0.03)


def test_drive_unit_scatter_is_seeded_and_bounded():
    u1, u2 = make_drive_unit(seed=4), make_drive_unit(seed=4)
    assert u1 == u2
    assert len({b.lever_arm_upper for b in u1.brackets}) == 4
    assert make_drive_unit(variation=0.0).brackets[0] == BracketParams()


def test_drift_scaling():
    d = DriftParams().scaled(4.0)
    assert d.session_offset_strain_rms == pytest.approx(4 * DriftParams().session_offset_strain_rms)
    assert d.session_gain_rms == DriftParams().session_gain_rms


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"capstan_radius": 0.02}, "capstan_radius must be < face_half_spacing"),
        ({"face_thickness": 0.0}, "face_thickness must be finite and > 0"),
        ({"hysteresis": 0.9}, "hysteresis must be in"),
        ({"output_offset_voltage": 12.0}, "output_offset_voltage must be in"),
        ({"thermal_sensitivity": np.nan}, "thermal_sensitivity must be finite"),
    ],
)
def test_invalid_bracket_params(kwargs, match):
    with pytest.raises(ValueError, match=match):
        BracketParams(**kwargs)


def test_invalid_inputs():
    with pytest.raises(ValueError, match="strictly increasing"):
        strain_from_tension(P, np.zeros((3, 2)), [0.0, 0.0, 1.0])
    with pytest.raises(ValueError, match=r"shape \(n, 2\)"):
        strain_from_tension(P, np.zeros((3, 3)), [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="gain must be > 0"):
        SessionConditions(gain=(1.0, -1.0))
    with pytest.raises(ValueError, match="session_offset_strain_rms"):
        DriftParams(session_offset_strain_rms=-1.0)
