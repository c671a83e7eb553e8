"""``ccrobot solve --target-mm``: the inverse statics from the command line (exit 0 reached,
1 not reached, 2 bad input)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ccrobot
from ccrobot.cli import main


def test_a_reachable_target_is_met_and_printed(capsys):
    robot = ccrobot.load_robot("dual")
    tip = ccrobot.solve(robot, {"C1": 3.0, "C2": 1.0}).tip_position * 1e3  # [mm]
    target = ",".join(f"{v:.4f}" for v in tip)
    rc = main(["solve", "--target-mm", target, "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert s["status"] == "ok" and s["reached"] is True and s["error_mm"] <= 0.05
    T = np.array(list(s["tensions_N"].values()))
    np.testing.assert_allclose(ccrobot.solve(robot, T).tip_position * 1e3, tip, atol=0.05)
    assert set(s["tensions_N"]) == {f"C{a}" for a in range(1, 9)}
    assert np.all(T >= 0.3) and np.all(T <= 10.0)


def test_the_text_output_names_target_tip_error_and_tensions(capsys):
    rc = main(["solve", "--robot", "single-linear", "--target-mm", "2,0,19.9", "--tension", "C1=2"])
    out = capsys.readouterr()
    assert "target [mm]" in out.out and "achieved [mm]" in out.out
    assert "tensions [N]: C1" in out.out and "error" in out.out
    assert rc in (0, 1)
    assert (rc == 1) == ("target not reached" in out.err)


def test_an_unreachable_target_exits_1_with_the_nearest_pose(capsys):
    rc = main(["solve", "--target-mm", "0,0,60", "--json"])
    captured = capsys.readouterr()
    s = json.loads(captured.out)
    assert rc == 1
    assert s["status"] == "unreachable" and s["reached"] is False
    assert s["error_mm"] > 15.0  # [mm]: the robot is 40 mm long, the target 60 mm up
    assert "target not reached (unreachable)" in captured.err


def test_a_rotation_target(capsys):
    """The pose of the forward model at C1 2 N, C2 0.8 N, C3 1 N as --target-mm and
    --target-rpy-deg (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    pose = ccrobot.solve(ccrobot.load_robot("dual"), {"C1": 2.0, "C2": 0.8, "C3": 1.0}).tip_pose
    R = pose[:3, :3]
    rpy = np.degrees(
        [np.arctan2(R[2, 1], R[2, 2]), -np.arcsin(R[2, 0]), np.arctan2(R[1, 0], R[0, 0])]
    )
    # a value with a leading minus is given with "=" (argparse would read it as a flag)
    rc = main(
        [
            "solve",
            "--target-mm=" + ",".join(f"{v:.5f}" for v in pose[:3, 3] * 1e3),
            "--target-rpy-deg=" + ",".join(f"{v:.5f}" for v in rpy),
            "--json",
        ]
    )
    s = json.loads(capsys.readouterr().out)
    assert rc == 0 and s["status"] == "ok", s["reason"]
    assert s["rotation_error_deg"] <= 0.1 and s["error_mm"] <= 0.05
    np.testing.assert_allclose(s["target_rpy_deg"], rpy, atol=1e-5)


@pytest.mark.parametrize(
    "args, match",
    [
        (["--target-mm", "nan,0,40"], "--target-mm nan,0,40: must be three finite numbers"),
        (["--target-mm", "0,0,40", "--limit-N", "0.2"], "--limit-N 0.2: must exceed"),
        (["--target-mm", "0,0,40", "--pretension-N", "-1"], "--pretension-N"),
        (["--target-mm", "0,0,40", "--tol-mm", "0"], "--tol-mm"),
        (["--target-rpy-deg", "0,0,0"], "--target-rpy-deg needs --target-mm"),
        (
            ["--target-mm", "0,0,40", "--contact-force-N", "0,0.1,0", "--contact-s-mm", "10"],
            "cannot be combined with --target-mm",
        ),
        (["--target-mm", "0,0,40", "--tension", "C1=1", "--tension", "c1=2"], "given twice"),
    ],
)
def test_bad_input_exits_2_naming_the_flag(capsys, args, match):
    rc = main(["solve", *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert match in err
    assert "Traceback" not in err


def test_a_malformed_target_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["solve", "--target-mm", "1,2"])
    assert exc.value.code == 2
    assert "expected three numbers" in capsys.readouterr().err
