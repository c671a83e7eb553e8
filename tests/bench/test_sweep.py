"""Design sweeps: spec checks, the per-point metrics against physics (a deeper web is
stiffer and strains less at the same tension), Dask on a two-worker LocalCluster == in
process, ``ccrobot sweep`` end to end and its refusals."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from ccrobot.bench.sweep import (
    design_points,
    design_values,
    evaluate_design,
    run_sweep,
    spec_from_dict,
    summarize,
)
from ccrobot.cli import main

SPEC = {
    "robot": "single",
    "sample": "grid",
    "keys": {"segment.A.beam_depth_mm": [0.20, 0.25], "cables.pitch_diameter_mm": [2.4, 2.6]},
    "evaluate": {"levels": 1, "max_tension_N": 3.0},
}


def test_grid_and_random_points():
    spec = spec_from_dict(SPEC)
    vals = design_values(spec)
    assert len(vals) == 4 and vals[0] == {
        "segment.A.beam_depth_mm": 0.2,
        "cables.pitch_diameter_mm": 2.4,
    }
    pts = design_points(spec)
    assert pts[3][1].segments[0].beam_depth == pytest.approx(0.25e-3, rel=1e-12)
    assert pts[3][1].cables.pitch_radius == pytest.approx(1.3e-3, rel=1e-12)
    r = spec_from_dict(
        {
            **SPEC,
            "sample": "random",
            "points": 7,
            "seed": 3,
            "keys": {"segment.*.n_beams": [8, 14], "cables.mu": [0.1, 0.3]},
        }
    )
    vals = design_values(r)
    assert len(vals) == 7
    assert all(
        isinstance(v["segment.*.n_beams"], int) and 8 <= v["segment.*.n_beams"] <= 14 for v in vals
    )
    assert design_values(r) == vals  # seeded


def test_normal_sample_is_seeded_with_the_given_mean_and_spread():
    """Monte Carlo over a manufacturing spread: 4000 draws of N(0.225, 0.005) mm web depth
    (mean within 4 standard errors, sd within 5 %) and of an integer key (rounded)."""
    doc = {**SPEC, "sample": "normal", "points": 4000, "seed": 2}
    doc["keys"] = {"segment.*.beam_depth_mm": [0.225, 0.005], "segment.*.n_beams": [12, 1]}
    spec = spec_from_dict(doc)
    vals = design_values(spec)
    d = np.array([v["segment.*.beam_depth_mm"] for v in vals])
    assert abs(d.mean() - 0.225) < 4 * 0.005 / np.sqrt(d.size)
    assert d.std(ddof=1) == pytest.approx(0.005, rel=0.05)
    n = [v["segment.*.n_beams"] for v in vals]
    assert all(isinstance(x, int) for x in n) and abs(np.mean(n) - 12) < 0.1
    assert design_values(spec) == vals  # seeded
    assert design_values(spec_from_dict({**doc, "seed": 3})) != vals


def test_summary_of_the_metrics_over_valid_points():
    rows = [{"reach_mm": float(v), "error": ""} for v in range(1, 101)]
    rows += [{"error": "pitch circle outside the tube"}, {"reach_mm": float("nan"), "error": ""}]
    s = summarize(rows)["reach_mm"]
    assert s["n"] == 100 and s["mean"] == 50.5 and s["min"] == 1 and s["max"] == 100
    assert s["p50"] == 50.5 and s["p5"] == pytest.approx(5.95) and s["p95"] == pytest.approx(95.05)
    assert s["std"] == pytest.approx(np.std(np.arange(1, 101), ddof=1))
    assert summarize(rows)["peak_strain"] is None  # no point has it


def test_monte_carlo_stiffness_follows_the_web_depth():
    """A spread of web depth b (N(0.22, 0.01) mm, 12 points) gives the same relative spread
    of lateral tip stiffness: the beams' EI = E b w^3 / 12 and GA are linear in b, so
    log k against log b has slope 1 (measured 1.003; +-0.02)."""
    doc = {**SPEC, "sample": "normal", "points": 12, "seed": 1}
    doc["keys"] = {"segment.A.beam_depth_mm": [0.22, 0.01]}
    rows = run_sweep(spec_from_dict(doc), workers=0)
    assert not any(r["error"] for r in rows)
    d = np.array([r["segment.A.beam_depth_mm"] for r in rows])
    k = np.array([r["stiffness_x_N_per_mm"] for r in rows])
    slope = np.polyfit(np.log(d), np.log(k), 1)[0]
    assert slope == pytest.approx(1.0, abs=0.02)
    s = summarize(rows)["stiffness_x_N_per_mm"]
    assert s["n"] == 12
    assert s["std"] / s["mean"] == pytest.approx(d.std(ddof=1) / d.mean(), rel=0.05)


def test_invalid_design_is_kept_with_its_reason():
    spec = spec_from_dict({**SPEC, "keys": {"cables.pitch_diameter_mm": [2.6, 3.6]}})
    pts = design_points(spec)
    assert not isinstance(pts[0][1], str)
    assert isinstance(pts[1][1], str) and "pitch_radius" in pts[1][1]
    rows = run_sweep(spec, workers=0)
    assert rows[1]["error"] and "reach_mm" not in rows[1]


@pytest.mark.parametrize(
    "doc, msg",
    [
        ({**SPEC, "sample": "latin"}, "sample"),
        ({**SPEC, "keys": {}}, "at least one"),
        ({**SPEC, "keys": {"segment.Z.beam_depth_mm": [0.2]}}, "no segment named 'Z'"),
        ({**SPEC, "keys": {"segment.A.web_mm": [0.2]}}, "unknown key"),
        ({**SPEC, "sample": "random", "keys": {"cables.mu": [0.3, 0.1]}}, "[low, high]"),
        ({**SPEC, "evaluate": {"levels": 0}}, "evaluate.levels"),
        ({**SPEC, "sample": "normal", "keys": {"cables.mu": [0.2, 0.0]}}, "standard deviation"),
        ({**SPEC, "sample": "normal", "keys": {"cables.mu": [0.2]}}, "[mean, standard"),
        ({**SPEC, "sample": "normal", "points": 0}, "points"),
        ({**SPEC, "colour": 1}, "unknown key"),
    ],
)
def test_bad_specs_are_refused(doc, msg):
    with pytest.raises(ValueError, match=msg.replace("[", r"\[").replace("]", r"\]")):
        spec_from_dict(doc)


def test_metrics_follow_the_physics(single):
    """A 25 % deeper web (stiffer beams) gives a higher tip stiffness, a smaller reach and a
    lower peak strain at the same tensions. Lateral tip stiffness: odd beams bend in x, even
    beams in y, each beam's rotation giving a tip offset ~ its arm to the tip, so for a small
    tip force k_y / k_x = sum over odd beams of arm^2 / the same over even beams (1.26 here)."""
    pts = design_points(spec_from_dict(SPEC))
    soft = evaluate_design(pts[0][1], SPEC["evaluate"])  # b = 0.20 mm
    stiff = evaluate_design(pts[2][1], SPEC["evaluate"])  # b = 0.25 mm
    seg = single.segments[0]
    k = np.arange(seg.n_beams)
    s = seg.gap + seg.ring_length + k * (seg.beam_height + seg.ring_length) + seg.beam_height / 2
    arm2 = (single.length - s) ** 2
    ratio = arm2[0::2].sum() / arm2[1::2].sum()
    assert 1.2 < ratio < 1.3
    for r in (soft, stiff):
        assert r["n_failed"] == 0
        measured = r["stiffness_y_N_per_mm"] / r["stiffness_x_N_per_mm"]
        assert measured == pytest.approx(ratio, rel=0.05)
    assert stiff["stiffness_x_N_per_mm"] > 1.1 * soft["stiffness_x_N_per_mm"]
    assert stiff["reach_mm"] < soft["reach_mm"]
    assert stiff["peak_strain"] < soft["peak_strain"]
    assert 0 < soft["workspace_area_mm2"] < np.pi * soft["reach_mm"] ** 2


def test_two_worker_local_cluster_equals_in_process():
    """The same rows from a two-worker LocalCluster (robots pickled as their SI description,
    solvers cached per worker) as in this process; bounded by a timeout so CI cannot hang.
    The workers are forked from a forkserver that imported the sweep once
    (tests/cluster_workers.py)."""
    pytest.importorskip("distributed")
    from cluster_workers import forked_workers

    spec = spec_from_dict(SPEC)
    here = run_sweep(spec, workers=0)
    seen = []
    with forked_workers():
        there = run_sweep(spec, workers=2, timeout=120,
                          progress=lambda d, n: seen.append((d, n)))  # fmt: skip
    assert seen[-1] == (4, 4)
    for a, b in zip(here, there, strict=True):
        for k in ("reach_mm", "peak_strain", "stiffness_x_N_per_mm", "workspace_area_mm2"):
            assert a[k] == pytest.approx(b[k], rel=1e-9), k


def test_cli_sweep_writes_table_and_figure(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text(
        'robot = "single"\nsample = "grid"\n[keys]\n'
        '"segment.A.beam_depth_mm" = [0.2, 0.25]\n[evaluate]\nlevels = 1\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "0", "--quiet"]) == 0
    with (out / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 and float(rows[1]["stiffness_x_N_per_mm"]) > float(
        rows[0]["stiffness_x_N_per_mm"]
    )
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["spec"]["points"] == 2 and doc["n_invalid"] == 0
    k = [float(r["stiffness_x_N_per_mm"]) for r in rows]
    assert doc["summary"]["stiffness_x_N_per_mm"]["max"] == pytest.approx(max(k), rel=1e-5)
    assert (out / "sweep.png").stat().st_size > 0
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "0"]) == 2  # exists
    assert "--force" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text('sample = "grid"\n[keys]\n"segment.A.colour" = [1]\n')
    assert main(["sweep", str(bad), "--out", str(tmp_path / "o2"), "--workers", "0"]) == 2
    err = capsys.readouterr().err
    assert "unknown key" in err and "Traceback" not in err
    assert not (tmp_path / "o2" / "sweep.csv").exists()
