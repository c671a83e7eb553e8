"""Display markers of a session: the backbone, the contact arrows, the location interval and
the model's cable paths.

Positions along the robot are taken on the backbone polyline (the truth's ring points, or the
live estimate's): arc length ``s`` is measured along the chords from the base point, which
for the short beams of a notched robot is within a fraction of a per cent of the true arc.
An arrow ends at the contact point and points along the force on the robot, with a length of
:data:`ARROW_M_PER_N` per newton.

>>> import numpy as np
>>> pts = np.array([[0.0, 0, 0], [0, 0, 0.01], [0, 0, 0.02]])
>>> point_at_arc_length(pts, 0.015).tolist()
[0.0, 0.0, 0.015]
>>> polyline_between(pts, 0.005, 0.012).tolist()
[[0.0, 0.0, 0.005], [0.0, 0.0, 0.01], [0.0, 0.0, 0.012]]
"""

from __future__ import annotations

import math

import numpy as np

from ccrobot.interop.messages import MARKER_ARROW, MARKER_LINE_STRIP, Builders
from ccrobot.interop.topics import BASE_FRAME

__all__ = ["ARROW_M_PER_N", "backbone_marker", "cable_markers", "contact_arrow",
           "estimate_markers", "point_at_arc_length", "polyline_between",
           "truth_markers"]  # fmt: skip

#: Arrow length per newton of contact force [m/N] (0.5 N: a 25 mm arrow).
ARROW_M_PER_N = 0.05
_BACKBONE_RGBA = (0.85, 0.85, 0.9, 1.0)
_TRUTH_RGBA = (0.1, 0.8, 0.2, 1.0)
_EST_RGBA = (1.0, 0.45, 0.0, 1.0)
_INTERVAL_RGBA = (1.0, 0.45, 0.0, 0.5)
_CABLE_RGBA = (0.2, 0.5, 1.0, 1.0)


def _arc(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def point_at_arc_length(points, s: float) -> np.ndarray:
    """The point (3,) [m] at arc length ``s`` [m] along the polyline ``points`` (k, 3),
    clipped to its ends."""
    points = np.asarray(points, dtype=float)
    c = _arc(points)
    s = min(max(float(s), 0.0), c[-1])
    return np.array([np.interp(s, c, points[:, i]) for i in range(3)])


def polyline_between(points, s0: float, s1: float) -> np.ndarray:
    """The part (m, 3) of the polyline ``points`` between arc lengths ``s0`` <= ``s1``."""
    points = np.asarray(points, dtype=float)
    c = _arc(points)
    inner = points[(c > s0) & (c < s1)]
    return np.vstack([point_at_arc_length(points, s0), inner, point_at_arc_length(points, s1)])


def _arrow(b: Builders, ns: int, namespace: str, points, s, force, rgba):
    if points is None or not (math.isfinite(s) and np.all(np.isfinite(force))):
        return b.delete_marker(ns, BASE_FRAME, namespace, 0)
    tip = point_at_arc_length(points, s)
    tail = tip - ARROW_M_PER_N * np.asarray(force, dtype=float)
    return b.marker(ns, BASE_FRAME, namespace, 0, MARKER_ARROW, (tail, tip),
                    (0.0008, 0.0016, 0.002), rgba)  # fmt: skip


def backbone_marker(b: Builders, ns: int, points, ident: int = 0):
    """The backbone through ``points`` (k, 3) [m] as a LINE_STRIP (namespace ``backbone``;
    ``ident`` numbers the pieces of a backbone sent in parts)."""
    return b.marker(ns, BASE_FRAME, "backbone", ident, MARKER_LINE_STRIP, points,
                    (0.0006, 0, 0), _BACKBONE_RGBA)  # fmt: skip


def contact_arrow(b: Builders, ns: int, namespace: str, points, s, force):
    """The contact arrow at arc length ``s`` on the backbone (or its DELETE without one)."""
    rgba = _TRUTH_RGBA if namespace == "contact_truth" else _EST_RGBA
    return _arrow(b, ns, namespace, points, s, force, rgba)


def truth_markers(b: Builders, ns: int, points, contact_s=math.nan, contact_force=None):
    """MarkerArray: the backbone (LINE_STRIP) and the true contact arrow (or its DELETE)."""
    out = [backbone_marker(b, ns, points)]
    if contact_force is not None:
        out.append(contact_arrow(b, ns, "contact_truth", points, contact_s, contact_force))
    return b.MarkerArray(out)


def estimate_markers(b: Builders, ns: int, points, s, s_low, s_high, force):
    """MarkerArray: the estimated contact arrow at ``s`` and the interval [s_low, s_high] as
    a LINE_STRIP on the backbone ``points`` (DELETE markers where there is none)."""
    arrow = _arrow(b, ns, "contact_estimate", points, s, force, _EST_RGBA)
    if points is not None and math.isfinite(s_low) and math.isfinite(s_high):
        iv = b.marker(ns, BASE_FRAME, "contact_interval", 0, MARKER_LINE_STRIP,
                      polyline_between(points, s_low, s_high), (0.0015, 0, 0), _INTERVAL_RGBA)  # fmt: skip
    else:
        iv = b.delete_marker(ns, BASE_FRAME, "contact_interval", 0)
    return b.MarkerArray([arrow, iv])


def cable_markers(b: Builders, ns: int, cable_points):
    """MarkerArray: one LINE_STRIP per cable (namespace ``cables_model``, id k for cable
    C<k+1>) through its points (8, J, 3) [m] from the capstan side's base entry to its anchor;
    the rows past a cable's anchor (NaN) are left out."""
    out = []
    for k, pts in enumerate(np.asarray(cable_points, dtype=float)):
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        out.append(b.marker(ns, BASE_FRAME, "cables_model", k, MARKER_LINE_STRIP, pts,
                            (0.0002, 0, 0), _CABLE_RGBA))  # fmt: skip
    return b.MarkerArray(out)
