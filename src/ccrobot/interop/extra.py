"""The optional ``interop`` extra: one check, one error, one line for the user.

The MCAP, ROS 2 and Foxglove libraries are not dependencies of ccrobot; they come with
``pip install 'ccrobot[interop]'``. Every entry point of :mod:`ccrobot.interop` that needs
one calls :func:`require` first, which raises :class:`MissingExtraError` (an ImportError)
naming the missing module and the install line; the command line maps it to its own exit
code (4, docs/files-and-errors.md).

>>> [m.__name__ for m in require("json")]  # modules that are there: imported
['json']
>>> try:
...     require("no_such_module_xyz")
... except MissingExtraError as e:
...     print(e)
the optional 'interop' extra is not installed (no module 'no_such_module_xyz'): pip install 'ccrobot[interop]'
"""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["EXTRA", "MissingExtraError", "require"]

EXTRA = "interop"


class MissingExtraError(ImportError):
    """A module of an optional extra is not installed (the message says which and how)."""

    def __init__(self, module: str, extra: str = EXTRA):
        super().__init__(
            f"the optional {extra!r} extra is not installed (no module {module!r}): "
            f"pip install 'ccrobot[{extra}]'"
        )
        self.module = module
        self.extra = extra


def require(*modules: str, extra: str = EXTRA) -> list[ModuleType]:
    """Import ``modules``; the first missing one raises :class:`MissingExtraError`."""
    out = []
    for name in modules:
        try:
            out.append(importlib.import_module(name))
        except ImportError:
            raise MissingExtraError(name, extra) from None
    return out
