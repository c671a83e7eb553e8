"""The optional ``interop`` extra: the MCAP, ROS 2 and Foxglove libraries.

They are not dependencies of ccrobot; they come with ``pip install 'ccrobot[interop]'``.
Every entry point of :mod:`ccrobot.interop` that needs one calls :func:`require` first, which
raises :class:`ccrobot.extras.MissingExtraError` (the project's one error for a missing extra)
naming the extra and the install line; the command line prints it in one line and exits with
code 6 (docs/files-and-errors.md).

>>> [m.__name__ for m in require("json")]  # modules that are there: imported
['json']
>>> try:
...     require("no_such_module_xyz", what="this")
... except MissingExtraError as e:
...     print(e)
this needs the optional extra 'interop' (mcap, mcap-ros2-support, rosbags, foxglove-sdk), which is not installed: pip install 'ccrobot[interop]'
"""

from __future__ import annotations

from types import ModuleType

from ccrobot import extras
from ccrobot.extras import MissingExtraError

__all__ = ["EXTRA", "MissingExtraError", "require"]

EXTRA = "interop"


def require(*modules: str, what: str = "this command") -> list[ModuleType]:
    """Import ``modules``; the first missing one raises :class:`MissingExtraError`."""
    return [extras.require(name, EXTRA, what) for name in modules]
