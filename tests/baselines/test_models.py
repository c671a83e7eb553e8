"""The model registry and the small-load agreement of all models."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from ccrobot.baselines import MODELS, solve_model


@pytest.mark.parametrize("name", list(MODELS))
def test_every_model_converges(single, name):
    res = solve_model(name, single, {"C1": 3.0})
    assert res.converged and res.info["model"] == name
    assert res.tip_position[0] > 0  # C1 at +x bends toward +x


def test_small_load_agreement(single):
    """At 0.5 N on C1 (below the superelastic onset, 2 deg of bend) every pair of models
    agrees within 2 % of the tip deflection. Derivation (docs/baselines.md): shear changes a
    moment-loaded chain by < 0.1 %, load stiffening by < 0.1 % at this load, and the rod's
    finite out-of-plane stiffness of the even beams adds EI_in / EI_out = 1 / 78 = 1.3 % of
    the rotation; the core has none (rigid out of plane)."""
    tips = {m: solve_model(m, single, {"C1": 0.5}).tip_position for m in MODELS}
    defl = tips["tbcm"][0]
    for a, b in itertools.combinations(MODELS, 2):
        assert np.linalg.norm(tips[a] - tips[b]) < 0.02 * defl, (a, b)
    # the core models among themselves: shear (bcm_sm) < 0.1 % (measured 7.5e-6 of the
    # deflection), no load stiffening (eb_sm) < 0.2 % (measured 0.11 %); the rods against
    # every core model: above half and below the out-of-plane share EI_in / EI_out = 1 / 78
    # (measured 1.10-1.21 %: only the even beams bend about their stiff axis)
    rel = {(a, b): np.linalg.norm(tips[a] - tips[b]) / defl
           for a, b in itertools.combinations(MODELS, 2)}
    core, rods = ("tbcm", "tbcm_ng", "bcm_sm", "eb_sm"), ("crm", "crm_sm")
    assert rel[("tbcm", "tbcm_ng")] < 1e-9
    assert rel[("tbcm", "bcm_sm")] < 1e-4
    assert 5e-4 < rel[("tbcm", "eb_sm")] < 2e-3
    for a in core:
        for b in rods:
            assert 0.5 / 78 < rel[(a, b)] < 1.6 / 78, (a, b)
    assert rel[("crm", "crm_sm")] < 1e-12  # below the onset the two rods are one


def test_shear_matters_under_contact_not_cable_loading(single_linear):
    """Shear (tbcm vs bcm) moves the tip by 0.0015 % under cable loading (5 N on C1) and by
    0.1 % under a 1 N lateral contact force at mid-length (measured: 1.5e-5 and 9.8e-4 of the
    lateral tip deflection): 60x more under force-type loading, small either way."""
    import ccrobot

    cab_t = solve_model("tbcm", single_linear, {"C1": 5.0}).tip_position
    cab_b = solve_model("bcm_sm", single_linear, {"C1": 5.0}).tip_position
    c = ccrobot.Contact(force=(1.0, 0, 0), s=10e-3)
    con_t = solve_model("tbcm", single_linear, np.zeros(8), contact=c).tip_position
    con_b = solve_model("bcm_sm", single_linear, np.zeros(8), contact=c).tip_position
    cable = np.linalg.norm(cab_t - cab_b) / np.linalg.norm(cab_t[:2])
    contact = np.linalg.norm(con_t - con_b) / np.linalg.norm(con_t[:2])
    assert cable < 1e-4 and 5e-4 < contact < 2e-3 and contact > 20 * cable


def test_registry_errors(single):
    with pytest.raises(ValueError, match="must be one of"):
        solve_model("fem", single, {"C1": 1.0})
    with pytest.raises(ValueError, match="does not take"):
        solve_model("tbcm", single, {"C1": 1.0}, steps_per_beam=4)
    with pytest.raises(ValueError, match="does not take"):
        solve_model("crm", single, {"C1": 1.0}, method="loop")
    with pytest.raises(ValueError):
        solve_model("crm_sm", single, {"C1": np.nan})


def test_cross_warm_start(single):
    rod = solve_model("crm_sm", single, {"C1": 3.0})
    core = solve_model("tbcm", single, {"C1": 3.1}, x0=rod)  # rod state warm-starts the core
    back = solve_model("crm_sm", single, {"C1": 3.1}, x0=core)  # and the core the rod
    assert core.converged and back.converged
