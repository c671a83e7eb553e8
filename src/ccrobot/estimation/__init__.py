"""Contact perception: contact force, contact location with a confidence, and shape, from
cable tensions, cable travel and the proximal F/T sensor (docs/perception.md).

* :class:`ContactEstimator` - the online estimator (``method="weighted"``, the default, or
  ``"paper"``, the paper's two-step method): ``update(frame)`` -> :class:`ContactEstimate`,
  ``run(recording)`` for a session; ``force_only(frame)`` -> :class:`ForceEstimate`, the
  force at the full F/T rate between updates.
* :class:`NoiseModel` - the sensor noise and model error it weights residuals by.
* :class:`EstimateStatus` - the status codes of an estimate.
* :class:`ShapeStage` - the shape from the tensions (a :class:`ccrobot.frames.Stage`).
* :mod:`~ccrobot.estimation.scoring` - estimates against a session's truth (metrics).
"""

from ccrobot.estimation.contact import METHODS, ContactEstimator
from ccrobot.estimation.force_only import ForceEstimate
from ccrobot.estimation.noise import NoiseModel
from ccrobot.estimation.result import ESTIMATE_REASONS, ContactEstimate, EstimateStatus
from ccrobot.estimation.shape import ShapeResult, ShapeStage

__all__ = [
    "ESTIMATE_REASONS",
    "METHODS",
    "ContactEstimate",
    "ContactEstimator",
    "EstimateStatus",
    "ForceEstimate",
    "NoiseModel",
    "ShapeResult",
    "ShapeStage",
]
