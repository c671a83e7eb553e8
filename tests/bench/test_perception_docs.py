"""The quick-protocol figures of docs/perception.md section 4, pinned: one quick probe
session (4 presses drawn for seed 5, about 15 s to simulate) estimated every 10th F/T frame
from the mean of its 10 frames with the weighted method and with the paper's (the weighted
also from every 10th frame alone), against the session's truth. The table row
of each method is written from the figures here and must stand in the docs as written. The
full-protocol figures of that section are measurements (the command that makes them is
named there)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ccrobot.bench.perception import estimate_session
from shared_sessions import twin_session

DOC = Path(__file__).resolve().parents[2] / "docs" / "perception.md"

#: metric: (weighted, paper); force [mN], location [mm], fractions [-]; each estimate from
#: the mean of its 10 frames (``average``, the default)
PINNED = {
    "force_error_mean_mN": (3.59, 16.4),
    "force_error_max_mN": (21.0, 42.6),
    "force_magnitude_error_mean_mN": (1.01, 3.52),
    "force_coverage_95": (0.971, 0.971),
    "location_error_mean_mm": (0.33, 3.88),
    "location_error_p95_mm": (0.90, 16.11),
    "location_error_max_mm": (3.90, 38.9),
    "location_error_p95_mm_all": (1.29, 16.11),
    "coverage_95": (0.963, None),
    "false_contact_rate": (0.000, 1.000),
    "missed_contact_rate": (0.014, 0.000),
}
#: the weighted method from every 10th frame alone (``average=False``): metric: value
PINNED_NO_AVERAGE = {
    "force_error_mean_mN": 6.73,
    "force_error_max_mN": 51.8,
    "location_error_mean_mm": 0.55,
    "missed_contact_rate": 0.018,
}


@pytest.fixture(scope="module")
def metrics(pytestconfig):
    # simulated once per test run: tests/cli/test_estimate.py's experiment runs on it too
    rec = twin_session(pytestconfig, "probe", seed=5, quick=True, n_presses=4)
    out = {m: estimate_session(rec, m, every=10)[1] for m in ("weighted", "paper")}
    out["weighted, no average"] = estimate_session(rec, every=10, average=False)[1]
    return out


def _row(method: str, k: int) -> str:
    p = {name: v[k] for name, v in PINNED.items()}
    cov = "-" if p["coverage_95"] is None else f"{p['coverage_95']:.3f}"
    return (
        f"| probe, quick, seed 5 | {method} | {p['force_error_mean_mN']:.3g} / "
        f"{p['force_error_max_mN']:.3g} | {p['force_magnitude_error_mean_mN']:.3g} | "
        f"{p['force_coverage_95']:.3f} | {p['location_error_mean_mm']:.2f} / "
        f"{p['location_error_p95_mm']:.2f} / {p['location_error_max_mm']:.3g} | "
        f"{p['location_error_p95_mm_all']:.2f} | {cov} | "
        f"{p['false_contact_rate']:.3f} / {p['missed_contact_rate']:.3f} |"
    )


@pytest.mark.parametrize("k, method", [(0, "weighted"), (1, "paper")])
def test_quick_probe_figures_of_the_docs(metrics, k, method):
    m = metrics[method]
    for name, v in PINNED.items():
        want = v[k]
        if want is None:
            continue
        if name.endswith("_rate") or name.endswith("_95"):
            assert m[name] == pytest.approx(want, abs=0.006), name  # fraction of frames
        else:
            assert m[name] == pytest.approx(want, rel=0.03), name  # mN or mm
    assert _row(method, k) in DOC.read_text(), _row(method, k)


def test_quick_probe_without_averaging_of_the_docs(metrics):
    m = metrics["weighted, no average"]
    for name, want in PINNED_NO_AVERAGE.items():
        tol = dict(abs=0.006) if name.endswith("_rate") else dict(rel=0.03)  # - | mN, mm
        assert m[name] == pytest.approx(want, **tol), name
    p = PINNED_NO_AVERAGE
    text = (
        f"from every 10th frame alone (`--no-average`): {p['force_error_mean_mN']:.3g} / "
        f"{p['force_error_max_mN']:.3g} mN, location {p['location_error_mean_mm']:.2f} mm, "
        f"missed {p['missed_contact_rate']:.3f}"
    )
    assert text in " ".join(DOC.read_text().split()), text


#: the quick tip-weight session of seed 5 (free direction), the friction-cone prior against
#: the Gaussian prior it replaced: metric: (cone, Gaussian); force [mN], location [mm]
PINNED_PRIOR = {
    "force_error_mean_mN": (11.2, 12.1),
    "force_error_max_mN": (36.3, 36.8),
    "force_coverage_95": (0.980, 0.914),
    "location_error_mean_mm": (0.0790, 0.222),
    "coverage_95": (0.999, 0.969),
}


@pytest.fixture(scope="module")
def prior_metrics(pytestconfig):
    import dataclasses

    import ccrobot.bench.perception as bp

    # simulated once per test run: tests/cli/test_estimate.py's experiment runs on it too
    rec = twin_session(pytestconfig, "contact", seed=5, quick=True)
    cone = bp.noise_for_session(rec)
    out = {"cone": bp.estimate_session(rec, every=10)[1]}
    gauss = dataclasses.replace(cone, friction_coefficient=0.0)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(bp, "noise_for_session", lambda _rec: gauss)
        out["gauss"] = bp.estimate_session(rec, every=10)[1]
    return out


def test_tip_weight_figures_of_the_friction_cone(prior_metrics):
    for name, (cone, gauss) in PINNED_PRIOR.items():
        for key, want in (("cone", cone), ("gauss", gauss)):
            got = prior_metrics[key][name]
            if name.endswith("_95"):
                assert got == pytest.approx(want, abs=0.006), (key, name)  # fraction
            else:
                assert got == pytest.approx(want, rel=0.03), (key, name)  # mN or mm


def test_tip_weight_row_of_the_docs():
    """The pinned figures stand in docs/perception.md as written."""
    p = PINNED_PRIOR
    row = (
        f"| contact, quick | 5 | {p['force_error_mean_mN'][1]:.3g} / "
        f"{p['force_error_max_mN'][1]:.3g} -> {p['force_error_mean_mN'][0]:.3g} / "
        f"{p['force_error_max_mN'][0]:.3g} | {p['force_coverage_95'][1]:.3f} -> "
        f"{p['force_coverage_95'][0]:.3f} | {p['location_error_mean_mm'][1]:.2f} -> "
        f"{p['location_error_mean_mm'][0]:.2f} | {p['coverage_95'][1]:.3f} -> "
        f"{p['coverage_95'][0]:.3f} |"
    )
    assert row in DOC.read_text(), row
