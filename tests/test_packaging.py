"""The wheel: built from this tree, installed into a fresh virtual environment (without its
dependencies: they come from the running environment, so no network is needed), it carries
its licence, type marker, presets and metadata, and its `ccrobot` command runs."""

from __future__ import annotations

import json
import os
import site
import subprocess
import sys
from pathlib import Path

import pytest

import ccrobot

ROOT = Path(__file__).resolve().parents[1]

CHECK = r"""
import importlib.metadata as md, importlib.resources as res, json, sys
import ccrobot
meta = md.metadata("ccrobot")
dist = md.distribution("ccrobot")
print(json.dumps({
    "file": ccrobot.__file__,
    "version": md.version("ccrobot"),
    "license": meta["License-Expression"],
    "license_files": [str(f) for f in dist.files if f.name == "LICENSE"],
    "requires": meta.get_all("Requires-Dist"),
    "urls": meta.get_all("Project-URL"),
    "py_typed": res.files("ccrobot").joinpath("py.typed").is_file(),
    "presets_readme": res.files("ccrobot.robot").joinpath("presets/README.md").is_file(),
    "dual_beams": sum(s.n_beams for s in ccrobot.load_robot("dual").segments),
}))
"""


def _run(cmd, env, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300, **kw)


def test_the_wheel_installs_into_a_fresh_venv_and_runs(tmp_path):
    pytest.importorskip("setuptools", minversion="77")  # the dev extra installs it
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PIP_NO_INDEX="1")
    wheels = tmp_path / "wheels"
    built = _run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "--quiet",
            "-w",
            str(wheels),
            str(ROOT),
        ],
        env,
    )
    assert built.returncode == 0, built.stderr
    (wheel,) = wheels.glob("ccrobot-*.whl")
    venv = tmp_path / "venv"
    made = _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], env)
    assert made.returncode == 0, made.stderr
    py = venv / "bin" / "python"
    inst = _run(
        [
            sys.executable,
            "-m",
            "pip",
            "--python",
            str(py),
            "install",
            "--no-deps",
            "--no-compile",  # the commands below compile what they import (0.6 s of CPU less)
            "--quiet",
            str(wheel),
        ],
        env,
    )
    assert inst.returncode == 0, inst.stderr
    # the dependencies from the running environment, after the venv's own site-packages
    # (a path line in a .pth file: the running environment's editable ccrobot is not loaded)
    purelib = _run(
        [str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], env
    ).stdout.strip()
    Path(purelib, "_running_env.pth").write_text("\n".join(site.getsitepackages()) + "\n")

    version = _run([str(venv / "bin" / "ccrobot"), "--version"], env)
    assert version.returncode == 0 and version.stdout == f"ccrobot {ccrobot.__version__}\n"
    info = json.loads(_run([str(py), "-c", CHECK], env, cwd=tmp_path).stdout)
    assert Path(info["file"]).is_relative_to(venv)  # the wheel's copy, not this tree
    assert info["version"] == ccrobot.__version__
    assert info["license"] == "BSD-3-Clause" and info["license_files"]
    assert info["py_typed"] and info["presets_readme"] and info["dual_beams"] == 24
    core = [r for r in info["requires"] if "extra ==" not in r]
    assert not any(r.startswith(("scikit-learn", "dask")) for r in core), core
    assert any(r.startswith("scikit-learn") and 'extra == "fit"' in r for r in info["requires"])
    assert any(u.startswith("Source, https://github.com/") for u in info["urls"])
    # a cheap command through the whole CLI (a bad robot: exit 2, one line, no compile)
    bad = _run([str(venv / "bin" / "ccrobot"), "solve", "--robot", "no-such", "--quiet"], env)
    assert bad.returncode == 2 and len(bad.stderr.splitlines()) == 1, bad.stderr
