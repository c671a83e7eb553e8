"""Scoring reproduces known errors on a constructed case; the CLI writes the table."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import ccrobot
from ccrobot.bench.table2 import COLUMNS, score_model, targets
from ccrobot.cli import main
from ccrobot.twin.sessions import make_session


def _streams(rec):
    """A recording's streams as plain dicts (``time`` included), to edit in a test."""
    return {g: {"time": s.time, **s.data} for g, s in rec.streams.items()}


def test_score_on_constructed_case(quick_session):
    """Tracker = the model's own prediction, shifted by 0.5 mm and tilted by 2 deg on half of
    the frames: mean errors 0.25 mm / 1 deg, max 0.5 mm / 2 deg."""
    robot = ccrobot.load_robot("single")
    s = quick_session
    n = 40
    t = np.arange(n) * 0.05
    tens = np.zeros((n, 8))
    tens[:, 0] = np.linspace(0.3, 3.0, n)
    res = ccrobot.solve(robot, tens)
    T = res.tip_pose.copy()
    T[::2, 0, 3] += 0.5e-3
    R = Rotation.from_rotvec([np.radians(2.0), 0, 0]).as_matrix()
    T[::2, :3, :3] = T[::2, :3, :3] @ R  # about the tip's own x axis: its z tilts by 2 deg
    streams = _streams(s)
    streams["gauges"] = {"time": t, "tension": tens, "known_state": t < 0}
    streams["tracker"] = {"time": t, "T_base_tip": T}
    streams["command"] = {
        "time": t,
        "capstan_travel": np.zeros((n, 4)),
        "travel": np.zeros(n),
        "direction": np.ones(n, dtype=np.int8),
    }
    meta = dict(s.meta, tip_force_N=[0.0, 0.0, 0.0])
    sc = score_model("tbcm", make_session(meta, streams), robot)
    row = sc.row()
    assert row["pos_max_mm"] == pytest.approx(0.5, abs=1e-6)  # mm
    assert row["pos_mean_mm"] == pytest.approx(0.25, abs=1e-6)
    assert row["angle_max_deg"] == pytest.approx(2.0, abs=1e-6)  # deg
    assert row["angle_mean_deg"] == pytest.approx(1.0, abs=1e-6)
    assert row["n_failed"] == 0 and row["rate_hz"] > 0


def test_targets():
    rows = [
        {"case": "A-0g", "model": "tbcm", "pos_mean_mm": 0.4, "rate_hz": 1e4},
        {"case": "A-0g", "model": "crm_sm", "pos_mean_mm": 0.35, "rate_hz": 100.0},
    ]
    (t,) = targets(rows)
    assert t["accuracy_met"] and t["rate_met"] and t["rate_ratio"] == pytest.approx(100)


def test_cli_table2_quick(tmp_path, capsys):
    rc = main(
        [
            "experiment",
            "table2",
            "--quick",
            "--cases",
            "A-0g",
            "--models",
            "tbcm",
            "--no-noise-free",
            "--out",
            str(tmp_path),
        ]
    )
    assert rc == 0
    with (tmp_path / "table2.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == COLUMNS and rows[0]["model"] == "tbcm"
    assert (tmp_path / "table2.md").exists() and (tmp_path / "twin-shapes.png").exists()
    assert (tmp_path / "sessions" / "A-0g.h5").exists()


def test_cli_bad_case(tmp_path, capsys):
    rc = main(["experiment", "table2", "--cases", "Z-0g", "--out", str(tmp_path)])
    assert rc == 2
    assert "Z-0g" in capsys.readouterr().err


def test_frames_from_a_failed_truth_knot_are_not_scored(quick_session):
    from ccrobot.bench.table2 import truth_valid

    streams = _streams(quick_session)
    status = streams["truth"]["status"].copy()
    status[3] = 1
    streams["truth"]["status"] = status
    s = make_session(quick_session.meta, streams)
    tk = s["truth"].time
    ok = truth_valid(s, [tk[2] - 1e-3, tk[2] + 1e-3, tk[3], tk[4] - 1e-3, tk[4] + 1e-3])
    np.testing.assert_array_equal(ok, [True, False, False, False, True])


def test_cli_experiment_run(tmp_path, capsys):
    out = tmp_path / "s.h5"
    assert main(["experiment", "run", "B-0g", "--quick", "-o", str(out)]) == 0
    from ccrobot.twin.sessions import load_session

    assert load_session(out).meta["case"] == "B-0g"
    assert "wrote" in capsys.readouterr().out


def test_model_inputs_are_the_tracker_clocked_frames(quick_session):
    """Table 2 feeds each model what a live loop sees at each tracker frame: the latest gauge
    sample at or before it (sample-and-hold, ccrobot.frames.Recording.frames)."""
    from ccrobot.bench.table2 import model_inputs

    tens, _, travel, T_ref = model_inputs(quick_session)
    frames = list(quick_session.frames(clock="tracker"))
    assert len(frames) == len(tens)
    for k, f in enumerate(frames):
        np.testing.assert_array_equal(tens[k], np.nan_to_num(np.clip(f.tension, 0.0, None)))
        np.testing.assert_array_equal(T_ref[k], f.T_base_tip)
        assert f.stamps["gauges"] <= f.time and f.stamps["command"] <= f.time


def test_friction_memory_equals_the_loading_law_on_a_pull_in_stroke(quick_session):
    """Table 2's models solve each frame with memory of the previous one (as the truth). On a
    stroke that only pulls in, every span slips toward the drive at every frame, so memory is
    the paper's loading law: the two scorings agree to the solver tolerance (1e-8 rad and
    h / 1e8 on the state: < 1e-5 mm at the tip); an unknown law is refused."""
    robot = ccrobot.load_robot("single")
    s = quick_session
    n = 12
    t = np.arange(n) * 0.05
    tens = np.zeros((n, 8))
    tens[:, 0] = np.linspace(0.3, 6.0, n)
    streams = _streams(s)
    streams["gauges"] = {"time": t, "tension": tens, "known_state": t < 0}
    streams["tracker"] = {"time": t, "T_base_tip": ccrobot.solve(robot, tens).tip_pose}
    streams["command"] = {"time": t, "capstan_travel": np.zeros((n, 4)), "travel": np.zeros(n),
                          "direction": np.ones(n, dtype=np.int8)}
    session = make_session(dict(s.meta, tip_force_N=[0.0, 0.0, 0.0]), streams)
    memory = score_model("tbcm", session, robot, friction="memory")
    paper = score_model("tbcm", session, robot, friction="paper")
    np.testing.assert_allclose(memory.tip_model[:, :3, 3], paper.tip_model[:, :3, 3],
                               atol=1e-8)  # [m]
    with pytest.raises(ValueError, match="friction"):
        score_model("tbcm", session, robot, friction="coulomb")


def test_cli_table2_identify_adds_the_identified_row(tmp_path, capsys):
    """--identify: the row tbcm_identified, from a robot identified on the same case recorded
    with another seed (named in its provenance), its robot file loads, its targets table."""
    import json

    from ccrobot.robot import load_robot

    args = ["experiment", "table2", "--quick", "--cases", "A-25g", "--models", "tbcm",
            "--no-noise-free", "--identify", "--out", str(tmp_path)]
    assert main(args) == 0
    with (tmp_path / "table2.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["model"] for r in rows] == ["tbcm", "tbcm_identified"]
    assert "This (identified)" in (tmp_path / "table2.md").read_text()
    robot = load_robot(tmp_path / "identified" / "single-identified.toml")
    assert robot.name == "single-identified"
    doc = json.loads((tmp_path / "identified" / "single" / "identify.json").read_text())
    assert doc["sessions"] == ["A-25g (seed 1)"]  # trained on seed 1, scored on seed 0
    assert doc["heldout"][0]["role"] == "held-out"
    with (tmp_path / "identify_targets.csv").open() as fh:
        (t,) = list(csv.DictReader(fh))
    assert t["case"] == "A-25g" and t["scoring"] == "sensors"
    capsys.readouterr()
    assert main([*args[:-1], str(tmp_path / "x"), "--identify-seed", "0"]) == 2
    assert "--identify-seed" in capsys.readouterr().err


def test_error_budget_parts(quick_session):
    """The budget's parts on a session: the tracker floor is the tracker's noise (0.16 mm
    mean for 0.1 mm RMS per axis, to sampling error), and with ideal sensors every part but
    the model error vanishes."""
    from ccrobot.bench.table2 import error_budget
    from ccrobot.twin.protocols import run_protocol

    b = error_budget(quick_session, ccrobot.load_robot("single"))
    assert 0.12 < b["tracker_floor_mm"] < 0.20
    assert b["full_mm"] > b["model_mm"] > 0
    ideal = run_protocol("A-0g", seed=3, quick=True, noise=False)
    b0 = error_budget(ideal, ccrobot.load_robot("single"))
    assert b0["tracker_floor_mm"] < 0.02  # interpolation between truth knots only
    assert b0["measured_tensions_mm"] == pytest.approx(b0["model_mm"], abs=0.02)
