"""The calibrate commands end to end on tiny simulated data."""

import argparse
import json

import numpy as np
import pytest

from ccrobot.cli.calibrate import add_calibrate_parser


def _run(argv):
    parser = argparse.ArgumentParser(prog="ccrobot")
    sub = parser.add_subparsers(dest="command")
    add_calibrate_parser(sub)
    args = parser.parse_args(argv)
    return args.func(args)


def test_simulate_fit_apply(tmp_path, capsys):
    sessions = tmp_path / "sessions"
    rc = _run(
        ["calibrate", "simulate", "-o", str(sessions), "--sessions", "4", "--duration-s", "12",
         "--rate-Hz", "100", "--format", "hdf5"]
    )  # fmt: skip
    assert rc == 0 and len(list(sessions.glob("*.h5"))) == 4
    cal = tmp_path / "cal.json"
    report = tmp_path / "report"
    rc = _run(
        ["calibrate", "fit", str(sessions), "-o", str(cal), "--report", str(report),
         "--candidates", "linear", "linear_hyst"]
    )  # fmt: skip
    assert rc == 0 and cal.is_file()
    metrics = json.loads((report / "metrics.json").read_text())
    for key in ("mean_abs_error_N", "max_abs_error_N", "rmse_N"):
        assert metrics[key] > 0
        assert metrics["per_channel"]["C8"][key] > 0
    assert metrics["test_sessions"] == ["session03", "session04"]
    for name in ("predicted_vs_reference", "error_histogram", "error_vs_tension"):
        assert (report / f"{name}.png").stat().st_size > 1000
    out = tmp_path / "tensions.csv"
    rc = _run(["calibrate", "apply", str(cal), str(sessions / "session04.h5"), "-o", str(out)])
    assert rc == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[:2] == ["time_s", "tension_C1_N"] and header[-1] == "flags_C8"
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (1200, 17) and np.all(np.isfinite(data))
    assert "against the session's reference tensions" in capsys.readouterr().out


def test_apply_refuses_mismatched_session(tmp_path):
    sessions = tmp_path / "s"
    _run(["calibrate", "simulate", "-o", str(sessions), "--sessions", "3", "--duration-s", "8",
          "--rate-Hz", "50"])  # fmt: skip
    _run(
        [
            "calibrate",
            "fit",
            str(sessions),
            "-o",
            str(tmp_path / "c.json"),
            "--candidates",
            "linear",
        ]
    )
    text = (sessions / "session01.csv").read_text().splitlines()
    keep = [
        i
        for i, name in enumerate(text[2].split(","))
        if not name.startswith(("gauge5", "gauge6", "gauge7", "gauge8", "tension"))
    ]
    rows = [",".join(line.split(",")[i] for i in keep) for line in text[2:]
            if not line.startswith("#")]
    rows.append(f"# end: {len(rows) - 1} rows")  # the completion mark
    (tmp_path / "four.csv").write_text("\n".join(rows) + "\n")
    with pytest.raises(ValueError, match="has 4 gauge channels but calibration"):
        _run(["calibrate", "apply", str(tmp_path / "c.json"), str(tmp_path / "four.csv")])
    with pytest.raises(ValueError, match="needs 8 values"):
        _run(["calibrate", "apply", str(tmp_path / "c.json"), str(sessions / "session01.csv"),
              "--known-tension-N", "1", "2"])  # fmt: skip
    with pytest.raises(FileNotFoundError):
        _run(["calibrate", "fit", str(tmp_path / "nothing"), "-o", str(tmp_path / "x.json")])
