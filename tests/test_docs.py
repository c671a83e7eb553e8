"""Docs that run: the README's Python example and the docstring examples of every module."""

from __future__ import annotations

import doctest
import importlib
import pkgutil
import re
from pathlib import Path

import pytest

import ccrobot

ROOT = Path(__file__).resolve().parents[1]

# every module's examples run; these must have some
ALL_MODULES = sorted(m.name for m in pkgutil.walk_packages(ccrobot.__path__, "ccrobot.")
                     if not m.name.endswith(".__main__"))  # those run the CLI on import
MODULES_WITH_EXAMPLES = [
    "ccrobot",
    "ccrobot.robot.loading",
    "ccrobot.beams.material",
    "ccrobot.beams.tbcm",
    "ccrobot.statics.solver",
    "ccrobot.frames",
    "ccrobot.metrics",
]


def test_readme_python_example_runs():
    text = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has no Python example"
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102
    # the example's claims hold: converged cases, batch shape
    assert bool(namespace["res2"].converged)
    assert namespace["batch"].tip_position.shape == (1000, 3)
    # the inverse example reaches its target (the status its comment points at)
    inv = namespace["inv"]
    assert inv.status == 0 and float(inv.error_mm) <= 0.05, (inv.status, inv.reason)


def test_readme_stays_short():
    """The README is for users: at most 250 lines, the details in docs/."""
    assert len((ROOT / "README.md").read_text().splitlines()) <= 250


@pytest.mark.parametrize("name", ["ccrobot", *ALL_MODULES])
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
    if name in MODULES_WITH_EXAMPLES:
        assert result.attempted > 0, f"{name} has no doctest examples"


def test_modules_with_examples_exist():
    assert set(MODULES_WITH_EXAMPLES) - {"ccrobot"} <= set(ALL_MODULES)


def test_readme_robot_file_loads(tmp_path):
    """The README's "Your own robot" file is a valid robot file as written (eight cables)."""
    text = (ROOT / "README.md").read_text()
    (block,) = re.findall(r"```toml\n(.*?)```", text, flags=re.S)
    path = tmp_path / "my-robot.toml"
    path.write_text(block)
    robot = ccrobot.load_robot(str(path))
    assert robot.name == "my-robot" and len(robot.segments) == 1
    assert len(robot.cables.angles) == 8
