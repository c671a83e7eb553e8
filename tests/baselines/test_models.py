"""The model registry, small-load agreement of all models, and ``ccrobot compare``."""

from __future__ import annotations

import csv
import itertools

import numpy as np
import pytest

from ccrobot.baselines import MODELS, solve_model
from ccrobot.baselines.compare import Case, compare_models, default_cases, write_comparison
from ccrobot.cli import main


def test_default_cases_cover_planes_loads_directions():
    names = {c.name for c in default_cases()}
    assert len(names) == 12
    assert {"A-0g-load", "B-25g-unload", "C-25g-load"} <= names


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
    # and the two core models without shear agree to 0.1 % (moment-dominated loading)
    assert np.linalg.norm(tips["tbcm"] - tips["bcm_sm"]) < 1e-3 * defl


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
        solve_model("crm", single, {"C1": 1.0}, anderson=2)
    with pytest.raises(ValueError):
        solve_model("crm_sm", single, {"C1": np.nan})


def test_cross_warm_start(single):
    rod = solve_model("crm_sm", single, {"C1": 3.0})
    core = solve_model("tbcm", single, {"C1": 3.1}, x0=rod)  # rod state warm-starts the core
    back = solve_model("crm_sm", single, {"C1": 3.1}, x0=core)  # and the core the rod
    assert core.converged and back.converged


def test_compare_writes_tables(tmp_path):
    cases = [Case("A-25g-unload", "single", (2.0, 0, 0, 0, 0, 0, 0, 0), (-0.245, 0, 0), True)]
    runs = compare_models(("tbcm", "crm_sm"), cases, steps=2)
    paths = write_comparison(runs, tmp_path, figures=False)
    rows = list(csv.DictReader(paths["csv"].open()))
    assert len(rows) == 2 and {"model", "case", "rate_hz"} <= set(rows[0])
    assert all(float(r["rate_hz"]) > 0 and r["n_converged"] == "2" for r in rows)
    assert (tmp_path / "compare_pairs.csv").exists()


def test_cli_compare_quick(tmp_path, capsys):
    rc = main(["compare", "--quick", "--models", "tbcm,crm", "--out", str(tmp_path)])
    assert rc == 0
    assert (tmp_path / "compare.csv").exists() and (tmp_path / "compare-planeA.png").exists()
    assert "median rate" in capsys.readouterr().out


def test_cli_compare_bad_model(tmp_path):
    assert main(["compare", "--models", "tbcm,nope", "--out", str(tmp_path)]) == 2
