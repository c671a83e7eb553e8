"""ccrobot: statics, sensing and perception for capstan-driven notched continuum robots.

>>> import ccrobot
>>> robot = ccrobot.load_robot("dual")
>>> result = ccrobot.solve(robot, {"C1": 4.0})
>>> bool(result.converged)
True
"""

from ccrobot.robot import Robot, load_robot
from ccrobot.statics import Contact, Solver, StaticsResult, Status, solve

__version__ = "0.1.0"
__all__ = ["Contact", "Robot", "Solver", "StaticsResult", "Status", "__version__", "load_robot",
           "solve"]
