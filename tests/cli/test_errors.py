"""Exit codes and error messages of the CLI (docs/files-and-errors.md): 0 done, 1 not
converged, 2 bad input or usage, 3 I/O error, 70 internal error, 130 interrupted; outputs
are never replaced without --force and never one of the inputs."""

import errno
import os

import pytest

import ccrobot.cli.solve as solve_module
from ccrobot.cli import EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_IO, EXIT_USAGE, main

SOLVE = ["solve", "--robot", "single-linear", "--tension", "C1=2"]


def _err(capsys):
    out, err = capsys.readouterr()
    assert "Traceback" not in err and "Traceback" not in out
    return out, err


@pytest.mark.parametrize(
    "argv, match",
    [
        (["solve", "--robot", "/dev/zero"], "'/dev/zero' is not a regular file"),
        (["solve", "--robot", "{tmp}"], "is a folder, not a file"),
        (["solve", "--robot", "{tmp}/none.toml"], "none.toml': no such file, and not a preset"),
        (["solve", "--contact-s-mm", "30"], "--contact-s-mm given without --contact-force-N"),
        (["solve", "--contact-theta-deg", "30"], "--contact-theta-deg given without"),
        (["solve", "--contact-radius-mm", "3"], "--contact-radius-mm given without"),
        (["solve", "--contact-force-N", "0,0.1,0"], "needs --contact-s-mm"),
        (["solve", "--tension", "C1=3", "--tension", "c1=0"], "--tension C1 given twice"),
        (["bench", "speed", "--robot", "/dev/zero"], "not a regular file"),
        (["calibrate", "apply", "{tmp}/c.json", "{tmp}/x.csv", "-o", "{tmp}/x.csv"],
         "x.csv' is also an input"),
        (["calibrate", "apply", "{tmp}/c.json", "{tmp}/x.csv", "-o", "{tmp}/c.json", "--force"],
         "c.json' is also an input"),
        (["calibrate", "apply", "{tmp}/nope.json", "{tmp}/x.csv"], "nope.json"),
        (["calibrate", "apply", "/dev/zero", "{tmp}/x.csv"], "'/dev/zero' is not a regular"),
        (["calibrate", "fit", "{tmp}/x.csv", "-o", "{tmp}/x.csv"], "x.csv' is also an input"),
        (["calibrate", "fit", "{tmp}/x.csv", "-o", "{tmp}/new.json"], "x.csv: no completion mark"),
        (["calibrate", "fit", "{tmp}/s.h5", "-o", "{tmp}/new.json"], "s.h5': not an HDF5 file"),
        (["experiment", "run", "A-0g", "-o", "{tmp}/x.csv"], "must end in .h5"),
        (["experiment", "run", "A-0g", "-o", "{tmp}/s.h5"], "s.h5' exists: pass --force"),
    ],
)
def test_bad_input_is_exit_2_naming_the_file_or_flag(tmp_path, capsys, argv, match):
    (tmp_path / "x.csv").write_text("time_s,gauge1_counts,gauge2_counts\n0,1,2\n")
    (tmp_path / "c.json").write_text("{}")
    (tmp_path / "s.h5").write_text("not really")
    before = (tmp_path / "x.csv").read_bytes()
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == EXIT_USAGE
    _, err = _err(capsys)
    assert match in err and len(err.splitlines()) == 1
    assert (tmp_path / "x.csv").read_bytes() == before  # an input is never overwritten


def test_usage_error_is_exit_2():
    with pytest.raises(SystemExit) as e:
        main(["solve", "--no-such-flag"])
    assert e.value.code == EXIT_USAGE


def test_plot_needs_force_to_replace(tmp_path, capsys):
    png = tmp_path / "s.png"
    assert main([*SOLVE, "--plot", str(png)]) == 0
    first = png.read_bytes()
    assert main([*SOLVE, "--plot", str(png)]) == EXIT_USAGE
    out, err = _err(capsys)
    assert f"'{png}' exists: pass --force" in err
    assert png.read_bytes() == first
    assert main([*SOLVE, "--plot", str(png), "--force"]) == 0


@pytest.mark.parametrize(
    "target", ["{tmp}/file.txt/s.png", "/proc/ccrobot-nowhere/s.png", "{tmp}"]
)
def test_plot_to_an_unwritable_place_is_exit_3(tmp_path, capsys, target):
    (tmp_path / "file.txt").write_text("x")
    target = target.replace("{tmp}", str(tmp_path))
    assert main([*SOLVE, "--plot", target, "--force"]) == EXIT_IO
    out, err = _err(capsys)
    assert "wrote" not in out
    assert f"I/O error: cannot write '{target}'" in err


def test_plot_to_a_full_disk_is_exit_3(tmp_path, capsys, monkeypatch):
    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    png = tmp_path / "s.png"
    assert main([*SOLVE, "--plot", str(png)]) == EXIT_IO
    out, err = _err(capsys)
    assert "wrote" not in out and "No space left on device" in err and str(png) in err
    assert not png.exists() and list(tmp_path.iterdir()) == []


def test_demo_refuses_existing_outputs(tmp_path, capsys):
    (tmp_path / "shape.png").write_text("an older figure")
    assert main(["demo", "--out", str(tmp_path)]) == EXIT_USAGE
    assert "shape.png' exists: pass --force" in _err(capsys)[1]
    assert (tmp_path / "shape.png").read_text() == "an older figure"
    (tmp_path / "f").write_text("x")
    assert main(["demo", "--out", str(tmp_path / "f")]) == EXIT_IO
    assert "is a file, not a folder" in _err(capsys)[1]


def test_compare_and_table2_refuse_existing_outputs_before_running(tmp_path, capsys):
    (tmp_path / "compare.md").write_text("old")
    assert main(["compare", "--quick", "--out", str(tmp_path)]) == EXIT_USAGE
    assert "compare.md' exists" in _err(capsys)[1]
    (tmp_path / "table2.md").write_text("old")
    assert main(["experiment", "table2", "--quick", "--out", str(tmp_path)]) == EXIT_USAGE
    assert "table2.md' exists" in _err(capsys)[1]


def test_simulate_refuses_to_replace_sessions(tmp_path, capsys):
    argv = ["calibrate", "simulate", "-o", str(tmp_path), "--sessions", "1", "--duration-s",
            "12", "--rate-Hz", "50"]  # fmt: skip
    assert main(argv) == 0
    first = sorted(p.name for p in tmp_path.iterdir())
    assert main(argv) == EXIT_USAGE
    assert "exists: pass --force" in _err(capsys)[1]
    assert main([*argv, "--force"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == first  # no temporary files left


def test_internal_error_is_one_line_and_a_hint(monkeypatch, capsys):
    def bug(args):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(solve_module, "cmd_solve", bug)
    assert main(["solve"]) == EXIT_INTERNAL
    out, err = _err(capsys)
    assert "internal error: ZeroDivisionError: division by zero" in err
    assert "this is a bug; please report it" in err and "--debug" in err
    assert main(["--debug", "solve"]) == EXIT_INTERNAL
    assert "Traceback" in capsys.readouterr().err
    monkeypatch.setenv("CCROBOT_DEBUG", "1")
    assert main(["solve"]) == EXIT_INTERNAL
    assert "Traceback" in capsys.readouterr().err


def test_interrupt_is_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(solve_module, "cmd_solve", interrupted)
    assert main(["solve"]) == EXIT_INTERRUPTED
    assert "interrupted" in _err(capsys)[1]


def test_long_messages_are_cut(monkeypatch, capsys):
    def huge(args):
        raise ValueError("bad values: " + "1.0, " * 100_000)

    monkeypatch.setattr(solve_module, "cmd_solve", huge)
    assert main(["solve"]) == EXIT_USAGE
    err = _err(capsys)[1]
    assert len(err) < 1200 and "more characters" in err


def test_a_closed_pipe_is_not_an_error(tmp_path):
    """``ccrobot solve ... | head``: the reader went away before the output; exit 0, no
    message (it was "I/O error", exit 3)."""
    import subprocess
    import sys

    env = dict(os.environ)
    p = subprocess.Popen(
        [sys.executable, "-m", "ccrobot", *SOLVE, "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    p.stdout.close()  # the reader is gone before a byte was written
    err = p.stderr.read().decode()
    assert p.wait(timeout=600) == 0, err
    assert err == ""


def test_numpy_floating_point_warnings_do_not_reach_the_user(capsys, monkeypatch):
    import warnings

    import numpy as np

    import ccrobot.cli as cli

    real = solve_module.cmd_solve

    def noisy(args):
        np.array([0.0]) / np.array([0.0])  # "invalid value encountered in divide"
        return real(args)

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    sub.choices["solve"].set_defaults(func=noisy)
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    with warnings.catch_warnings():
        warnings.simplefilter("always")  # as a user's environment may set
        assert main(SOLVE) == 0
    assert "RuntimeWarning" not in capsys.readouterr().err
