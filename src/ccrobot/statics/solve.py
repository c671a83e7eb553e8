"""Transitional: the names this module held before the statics split, re-exported.

New code imports from :mod:`ccrobot.statics` (``Contact``, ``StaticsResult``, ``solve``,
``Solver``). This module goes once no package imports ``ccrobot.statics.solve``.

Examples
--------
>>> import ccrobot
>>> from ccrobot.statics.solve import solve
>>> bool(solve(ccrobot.load_robot("single-linear"), {"C1": 5.0}).converged)
True
"""

from ccrobot.statics.loads import Contact, external_loads, validate_tensions
from ccrobot.statics.result import StaticsResult
from ccrobot.statics.solver import solve

__all__ = ["Contact", "StaticsResult", "external_loads", "solve", "validate_tensions"]
