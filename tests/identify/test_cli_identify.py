"""``ccrobot identify``: a fit end to end on quick simulated sessions, the report and the robot
file it writes (which loads back), and every refusal: exit 2 (bad input, nothing written) and
exit 1 (a fit that did not converge, nothing written)."""

from __future__ import annotations

import json

import pytest

from ccrobot.cli import main
from ccrobot.frames import Recording, write_recording
from ccrobot.robot import load_robot
from ccrobot.twin.protocols import run_protocol
from ccrobot.twin.sessions import write_session


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("identify")
    out = {}
    for name, case, seed in (("train", "A-25g", 3), ("held", "A-25g", 4), ("dual", "C-0g", 3)):
        out[name] = write_session(run_protocol(case, seed=seed, quick=True), d / f"{name}.h5")
    s = run_protocol("A-0g", seed=5, quick=True)
    streams = {k: v for k, v in s.streams.items() if k != "tracker"}
    out["no_tracker"] = write_recording(
        Recording("twin_session", streams, s.meta), d / "no_tracker.h5"
    )
    return out


def test_identify_writes_a_robot_file_and_report(files, tmp_path, capsys):
    robot, rep = tmp_path / "my.toml", tmp_path / "rep"
    code = main(
        [
            "identify",
            str(files["train"]),
            "-o",
            str(robot),
            "--report",
            str(rep),
            "--params",
            "root_length,thickness_odd",
            "--validate",
            str(files["held"]),
            "--quiet",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0, out
    r = load_robot(robot)
    text = robot.read_text()
    assert text.startswith("# Identified by `ccrobot identify`")
    assert "root_length:A" in text and "train" in text  # provenance: params, sessions
    doc = json.loads((rep / "identify.json").read_text())
    assert doc["converged"] and doc["sessions"] == ["train"]
    fitted = {p["name"]: p for p in doc["parameters"]}
    assert fitted["root_length:A"]["fitted"]
    # the file carries the fitted value (file units, mm)
    assert r.segments[0].root_length * 1e3 == pytest.approx(
        fitted["root_length:A"]["value"], rel=1e-9
    )
    assert doc["heldout"][0]["role"] == "held-out" and doc["heldout"][0]["session"] == "held"
    for name in ("heldout.csv", "heldout.md", "tip-error-before-after.png", "parameters.png"):
        assert (rep / name).stat().st_size > 0
    # on the fitted session the identified robot is no worse than the prior
    st = doc["residuals"]
    assert st["after"]["pos_mean_mm"] <= st["before"]["pos_mean_mm"] + 1e-9
    # a second run refuses to overwrite without --force
    code = main(
        [
            "identify",
            str(files["train"]),
            "-o",
            str(robot),
            "--report",
            str(rep),
            "--params",
            "root_length",
            "--quiet",
        ]
    )
    assert code == 2
    assert "--force" in capsys.readouterr().err


@pytest.mark.parametrize(
    "case, args, code, msg",
    [
        ("other robot", ["train", "dual"], 2, "more than one robot"),
        ("robot mismatch", ["dual", "--robot", "single"], 2, "recorded on robot 'dual'"),
        ("missing stream", ["no_tracker"], 2, "missing stream /tracker"),
        ("bad parameter", ["train", "--params", "stiffness"], 2, "unknown kind"),
        ("output exists", ["train", "-o", "@existing"], 2, "pass --force"),
        (
            "not converged",
            ["train", "--params", "E_m", "--max-evaluations", "2"],
            1,
            "did not converge",
        ),
    ],
)
def test_identify_refusals_write_nothing(files, tmp_path, capsys, case, args, code, msg):
    argv = ["identify"]
    out = tmp_path / "r.toml"
    for a in args:
        argv.append(str(files[a]) if a in files else a)
    if "-o" in argv:
        k = argv.index("-o")
        argv[k + 1] = str(files["train"].with_suffix(".toml"))
        files["train"].with_suffix(".toml").write_text("x")  # an existing file: refused
    else:
        argv += ["-o", str(out)]
    argv += ["--report", str(tmp_path / "rep"), "--quiet"]
    assert main(argv) == code
    err = capsys.readouterr().err
    if msg:
        assert msg in err
    assert "Traceback" not in err
    assert not out.exists() and not (tmp_path / "rep" / "identify.json").exists()


def test_angle_sigma_must_be_positive(files, tmp_path, capsys):
    assert (
        main(
            [
                "identify",
                str(files["train"]),
                "-o",
                str(tmp_path / "a.toml"),
                "--report",
                str(tmp_path / "r"),
                "--angle-sigma-deg",
                "0",
            ]
        )
        == 2
    )
    assert "--angle-sigma-deg" in capsys.readouterr().err


def test_identify_from_several_starts(files, tmp_path, capsys):
    """``--starts 2 --workers 0``: a line per start, the starts' table in identify.json, the
    robot file carrying the best start's value; bad --starts / --workers: exit 2, nothing
    written."""
    robot, rep = tmp_path / "my.toml", tmp_path / "rep"
    argv = ["identify", str(files["train"]), "-o", str(robot), "--report", str(rep)]
    argv += ["--params", "root_length", "--quiet", "--starts", "2", "--workers", "0"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "start 0: cost" in out and "start 1: cost" in out
    doc = json.loads((rep / "identify.json").read_text())
    assert [s["start"] for s in doc["starts"]] == [0, 1]
    assert sum(s["best"] for s in doc["starts"]) == 1
    best = next(s for s in doc["starts"] if s["best"])
    assert doc["fit_variables"]["root_length:A"]["value"] == pytest.approx(best["root_length:A"])
    assert load_robot(robot).segments[0].root_length > 0
    assert "# Multi-start: the best of 2 starts (seed 0): start " in robot.read_text()
    for bad in (
        ["--starts", "0"],
        ["--workers", "-1", "--starts", "2"],
        ["--workers", "3"],
        ["--seed", "1"],
    ):
        argv = ["identify", str(files["train"]), "-o", str(tmp_path / "x.toml"), "--report"]
        argv += [str(tmp_path / "xr"), "--quiet", *bad]
        assert main(argv) == 2, bad
        assert "error" in capsys.readouterr().err
        assert not (tmp_path / "x.toml").exists() and not (tmp_path / "xr").exists()
