"""``ccrobot estimate`` and ``ccrobot experiment perception`` end to end on short sessions."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ccrobot.cli import EXIT_USAGE, main
from ccrobot.estimation.scoring import METRIC_KEYS
from ccrobot.frames import read_recording


@pytest.fixture(scope="module")
def probe_file(tmp_path_factory, pytestconfig):
    from ccrobot.twin import run_probe, write_session
    from shared_sessions import shared_recording

    rec = shared_recording(  # the interop tests' session (tests/shared_sessions.py)
        pytestconfig, "probe-seed0-quick-3", lambda: run_probe(seed=0, quick=True, n_presses=3)
    )
    path = tmp_path_factory.mktemp("probe") / "probe.h5"
    write_session(rec, path)
    return path


@pytest.fixture(scope="module")
def estimated(probe_file, tmp_path_factory):
    """``ccrobot estimate`` of the probe session at ``--every 10`` (each estimate from the mean
    of its 10 frames, the default), run once for the two tests that read it: (exit code,
    output folder)."""
    out = tmp_path_factory.mktemp("estimated") / "est"
    return main(["estimate", str(probe_file), "--out", str(out), "--every", "10"]), out


def test_estimate_writes_estimates_metrics_and_figure(probe_file, estimated, tmp_path, capsys):
    code, out = estimated
    assert code == 0
    m = json.loads((out / "metrics.json").read_text())
    assert set(m) == set(METRIC_KEYS)
    assert m["n_frames"] > 100 and 0 <= m["observable_fraction"] <= 1
    rec = read_recording(out / "estimates.h5")
    e = rec["estimate"]
    assert e["force"].shape == (m["n_frames"], 3) and e["contact"].dtype == bool
    assert "truth" in rec.streams and (out / "perception.png").stat().st_size > 1000
    # no phantom force: frames called no contact carry zero force, the step-1 force beside
    free = e["valid"] & ~e["contact"]
    assert free.any() and np.all(e["force"][free] == 0.0)
    assert np.all(np.isfinite(e["residual_force"][free]))
    assert np.all(np.linalg.norm(e["residual_force"][free], axis=1) > 0)
    assert e["force_cov"].shape == (m["n_frames"], 3, 3)
    # an existing output needs --force; the session itself is never an output
    assert main(["estimate", str(probe_file), "--out", str(out), "--every", "10"]) == EXIT_USAGE
    assert "force" in capsys.readouterr().err
    assert (
        main(["estimate", str(probe_file), "--out", str(tmp_path / "x"), "--every", "0"])
        == EXIT_USAGE
    )


def test_estimate_names_a_bad_session(tmp_path, capsys):
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    assert main(["estimate", str(bad), "--out", str(tmp_path / "o")]) == EXIT_USAGE
    assert "bad.h5" in capsys.readouterr().err


def test_experiment_perception_quick(tmp_path, capsys, monkeypatch, pytestconfig):
    """Both protocols, both methods, one CSV row each (every 25th frame: a smoke run), on
    the quick sessions of seed 5: the experiment's calls of the twin's ``run_protocol`` and
    ``run_probe`` go through the run's shared session files (tests/shared_sessions.py: the
    same arguments, the same recordings), which tests/bench/test_perception_docs.py reads
    too, so one of the two files simulates them."""
    import ccrobot.twin
    from shared_sessions import twin_session

    asked = []

    def run_protocol(name, **kw):
        asked.append((name, {k: v for k, v in kw.items() if k != "progress"}))
        return twin_session(pytestconfig, name, **kw)

    def run_probe(**kw):
        return run_protocol("probe", **kw)

    monkeypatch.setattr(ccrobot.twin, "run_protocol", run_protocol)
    monkeypatch.setattr(ccrobot.twin, "run_probe", run_probe)
    out = tmp_path / "perc"
    assert (
        main(
            [
                "experiment",
                "perception",
                "--out",
                str(out),
                "--quick",
                "--seed",
                "5",
                "--every",
                "25",
            ]
        )
        == 0
    )
    assert asked == [
        ("contact", {"seed": 5, "quick": True}),
        ("probe", {"seed": 5, "quick": True, "n_presses": 4}),
    ]
    lines = (out / "perception.csv").read_text().splitlines()
    assert lines[0].startswith("protocol,method,seed,force_error_mean_mN")
    rows = [r.split(",") for r in lines[1:]]
    assert [(r[0], r[1]) for r in rows] == [
        ("contact", "weighted"),
        ("contact", "weighted-gravity"),
        ("contact", "paper"),
        ("probe", "weighted"),
        ("probe", "paper"),
    ]
    # the paper's method reports no interval: its coverage is empty (nan)
    head = lines[0].split(",")
    cov = head.index("coverage_95")
    assert all(math.isnan(float(r[cov])) for r in rows if r[1] == "paper")
    assert all(np.isfinite(float(r[head.index("force_error_mean_mN")])) for r in rows)


@pytest.mark.parametrize("bad", ["up", "1,2", "0,0,0", "1,nan,0", "1,2,x"])
def test_estimate_names_a_bad_load_direction(tmp_path, capsys, bad):
    """--load-direction is checked before the session is read: a usage error naming it."""
    args = ["estimate", str(tmp_path / "none.h5"), "--out", str(tmp_path / "o")]
    assert main([*args, "--load-direction", bad]) == EXIT_USAGE
    assert "--load-direction" in capsys.readouterr().err


@pytest.mark.parametrize(
    "extra", [["--load-site", "side"], ["--load-site", "TIP"], ["--load-site", "tip",
                                                                "--method", "paper"]]
)  # fmt: skip
def test_estimate_names_a_bad_load_site(tmp_path, capsys, extra):
    """--load-site takes "tip" with the weighted method alone, checked before the session
    is read: a usage error naming it."""
    args = ["estimate", str(tmp_path / "none.h5"), "--out", str(tmp_path / "o")]
    assert main([*args, *extra]) == EXIT_USAGE
    assert "--load-site" in capsys.readouterr().err


def test_estimate_no_average_gives_the_decimated_frames_alone(
    probe_file, estimated, tmp_path, capsys
):
    """--no-average: the estimates of every n-th frame alone, at those frames' times (the
    default averages the n frames up to each, stamped at their mean time: 4.5 ms earlier
    at --every 10 on 1 kHz frames); without --every n > 1 it is a usage error naming it."""
    code, avg = estimated  # the default (the mean of the 10 frames up to each)
    assert code == 0
    outs = {"avg": read_recording(avg / "estimates.h5")["estimate"]}
    for name, extra in (("one", ["--no-average"]),):
        out = tmp_path / name
        args = ["estimate", str(probe_file), "--out", str(out), "--every", "10", *extra]
        assert main(args) == 0
        outs[name] = read_recording(out / "estimates.h5")["estimate"]
    capsys.readouterr()
    t_avg, t_one = outs["avg"].time, outs["one"].time
    tared = outs["one"]["status"] != 2  # (UNTARED: the tare's frames, one at a time)
    assert tared.sum() > 100
    np.testing.assert_allclose(t_one[tared][1:] - t_avg[tared][1:], 4.5e-3, atol=1e-9)
    bad = ["estimate", str(probe_file), "--out", str(tmp_path / "x"), "--no-average"]
    assert main(bad) == EXIT_USAGE
    assert "--no-average" in capsys.readouterr().err
