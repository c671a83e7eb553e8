"""Optional dependencies: the extras of ``pip install 'ccrobot[EXTRA]'`` and one clear error
when a command needs one that is not installed.

The core install runs the model, the CLI, the simulated bench, perception and the runtime;
these extras add what only some commands need (docs/cli.md, "Optional extras"):

>>> sorted(EXTRAS)
['cluster', 'fit', 'hardware', 'interop', 'viz']
>>> import math
>>> require("math", "fit", "this") is math
True
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["EXTRAS", "MissingExtraError", "require"]

#: extra -> (the packages it installs, what needs it)
EXTRAS = {
    "fit": ("scikit-learn", "the polynomial and network calibration fits (ccrobot calibrate fit)"),
    "cluster": ("dask[distributed]", "Dask clusters (ccrobot sweep, identify --starts N)"),
    "hardware": ("pyads", "the TwinCAT ADS backend (ccrobot run --rig)"),
    "viz": ("viser", "the live 3D view (ccrobot run --view)"),
    "interop": (
        "mcap, mcap-ros2-support, rosbags, foxglove-sdk",
        "MCAP / ROS 2 export and import, live Foxglove (ccrobot export | import, run --foxglove)",
    ),
}


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra that installs it
    (the CLI prints it as one line and exits with code 6)."""


def require(module: str, extra: str, what: str) -> ModuleType:
    """Import ``module`` or raise :class:`MissingExtraError` naming ``extra``.

    Parameters
    ----------
    module : str
        The module to import (``"sklearn"``, ``"distributed"``).
    extra : str
        The extra of :data:`EXTRAS` that installs it.
    what : str
        What needs it, for the message (``"ccrobot sweep"``).
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        packages = EXTRAS[extra][0]
        raise MissingExtraError(
            f"{what} needs the optional extra '{extra}' ({packages}), which is not installed: "
            f"pip install 'ccrobot[{extra}]'"
        ) from exc
