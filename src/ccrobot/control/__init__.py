"""Control: commanding the tip instead of the cables (docs/control.md).

* :func:`inverse` - inverse statics: tensions for a tip position (and orientation) target,
  within the pretension floor, the cable limits and the strain limit, with the friction
  memory of the current state.
* :class:`InverseResult`, :class:`InverseStatus` - its result and status codes.
"""

from ccrobot.control.inverse_statics import DEFAULT_LIMIT, DEFAULT_PRETENSION, inverse
from ccrobot.control.result import INVERSE_REASONS, InverseResult, InverseStatus

__all__ = [
    "DEFAULT_LIMIT",
    "DEFAULT_PRETENSION",
    "INVERSE_REASONS",
    "InverseResult",
    "InverseStatus",
    "inverse",
]
