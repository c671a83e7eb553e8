"""ccrobot: statics, sensing and perception for capstan-driven notched continuum robots.

>>> import ccrobot
>>> robot = ccrobot.load_robot("dual")
>>> result = ccrobot.solve(robot, {"C1": 4.0})
>>> bool(result.converged)
True
"""

from ccrobot import _numba_cache

# first: numba binds each kernel's cache folder when it is decorated (see _numba_cache)
_numba_cache.configure()

from ccrobot.robot import Robot, load_robot  # noqa: E402
from ccrobot.statics import Contact, Solver, StaticsResult, Status, solve  # noqa: E402

__version__ = "0.1.0"
__all__ = ["Contact", "Robot", "Solver", "StaticsResult", "Status", "__version__", "load_robot",
           "solve"]
