"""The command-line interface: ``ccrobot.cli.main([...])`` with captured output."""

from __future__ import annotations

import json

import numpy as np
import pytest

import ccrobot
from ccrobot.cli import main

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_solve_json_reports_the_library_result_in_mm(capsys):
    rc = main(["solve", "--tension", "C1=5", "--json"])
    out = capsys.readouterr().out
    summary = json.loads(out)
    assert rc == 0
    res = ccrobot.solve(ccrobot.load_robot("dual"), {"C1": 5.0})  # the default robot
    np.testing.assert_allclose(
        summary["tip_position_mm"], res.tip_position * 1e3, atol=1e-6
    )  # [mm] printed to 6 decimals
    assert summary["robot"] == "dual" and summary["converged"] is True
    assert summary["status"] == "converged"
    assert summary["tip_position_mm"][0] > 1.0  # [mm] C1 bends toward +x
    assert set(summary["cable_length_change_mm"]) == {f"C{a}" for a in range(1, 9)}
    np.testing.assert_allclose(summary["base_force_N"], res.base_wrench[:3], atol=1e-6)


def test_solve_options_reach_the_solver(capsys):
    args = [
        "solve",
        "--robot",
        "single-linear",
        "--tension",
        "C1=3",
        "--tension",
        "c2=1",
        "--unloading",
        "--beam",
        "bcm",
        "--tip-force-N",
        "0,0.05,0",
        "--contact-force-N",
        "0.1,0,0",
        "--contact-s-mm",
        "10",
        "--json",
    ]
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    robot = ccrobot.load_robot("single-linear")
    res = ccrobot.solve(
        robot,
        {"C1": 3.0, "C2": 1.0},
        unloading=True,
        beam="bcm",
        tip_force=[0, 0.05, 0],
        contact=ccrobot.Contact([0.1, 0, 0], s=0.01),
    )
    np.testing.assert_allclose(summary["tip_position_mm"], res.tip_position * 1e3, atol=1e-6)


def test_solve_prints_a_readable_summary(capsys):
    assert main(["solve", "--robot", "single-linear", "--tension", "C3=2"]) == 0
    out = capsys.readouterr().out
    assert "converged" in out and "tip position [mm]" in out and "base wrench" in out


def test_unknown_cable_is_a_clear_error(capsys):
    rc = main(["solve", "--tension", "C9=1"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "C9" in err and "unknown cable" in err


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["solve", "--robot", "no/such/robot.toml"], "no such file"),
        (["solve", "--tension", "C1=-1"], "must be >= 0"),
        (["solve", "--tension", "C1=1", "--contact-force-N", "1,0,0"], "--contact-s-mm"),
        (
            ["solve", "--tension", "C1=1", "--contact-force-N", "1,0,0", "--contact-s-mm", "99"],
            "contact.s",
        ),
    ],
)
def test_bad_inputs_exit_with_code_2_and_a_message(capsys, args, needle):
    assert main(args) == 2
    assert needle in capsys.readouterr().err


def test_malformed_flag_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["solve", "--tension", "C1"])
    assert info.value.code == 2
    assert "NAME=NEWTONS" in capsys.readouterr().err


def test_a_non_converged_solve_exits_with_code_1(capsys):
    rc = main(["solve", "--robot", "single", "--tension", "C1=9", "--max-iter", "2", "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert rc == 1
    assert summary["converged"] is False and summary["status"] != "converged"


def test_solve_plot_writes_a_png(tmp_path, capsys):
    path = tmp_path / "shape.png"
    assert (
        main(["solve", "--robot", "single-linear", "--tension", "C1=5", "--plot", str(path)]) == 0
    )
    assert path.read_bytes()[:8] == PNG_MAGIC
    assert "wrote" in capsys.readouterr().out


def test_demo_writes_a_figure_and_the_result(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out)]) == 0
    assert (out / "shape.png").read_bytes()[:8] == PNG_MAGIC
    summary = json.loads((out / "result.json").read_text())
    assert summary["converged"] is True and len(summary["tip_position_mm"]) == 3
    assert "demo" in capsys.readouterr().out


def test_python_dash_m_runs_the_cli():
    """``python -m ccrobot`` and ``python -m ccrobot.cli`` are the ``ccrobot`` command."""
    import subprocess
    import sys

    for module in ("ccrobot", "ccrobot.cli"):
        proc = subprocess.run([sys.executable, "-m", module, "solve", "--robot", "single-linear",
                               "--tension", "C1=5", "--json"], capture_output=True, text=True,
                              timeout=300)
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["converged"] is True
