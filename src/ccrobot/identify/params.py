"""The parameters :func:`ccrobot.identify.identify` can fit, each a robot-file key with bounds.

A parameter is named ``KIND`` (robot-wide) or ``KIND:SEGMENT`` (one segment, by name); a
``KIND`` of a per-segment kind given without a segment means one parameter per segment.

==============  ===============================  ==========================  ===============
kind            robot-file key                   fit variable (bounds)       default prior
==============  ===============================  ==========================  ===============
beam_depth      [[segment]] beam_depth_mm        b / b0 in [0.5, 2]          the robot's
root_length     [[segment]] root_length_mm       dL / w in [0, 1]            the robot's
thickness       [[segment]] beam_thickness_      one factor per beam in      1, regularised:
                factors                          [0.85, 1.15]                N(1, 2 %) each
thickness_odd   [[segment]] beam_thickness_      one factor on the odd       1
                factors (beams 1, 3, ...)        beams (local x-z plane),
                                                 [0.85, 1.15]
thickness_even  the same, beams 2, 4, ...        the even beams (y-z plane)  1
E               [material] E_GPa                 E / E0 in [0.5, 2]          the robot's
E_m             [material] E_m_GPa               E_m / E_m0 in [0.2, 5]      the robot's
eps_onset       [material] eps_onset             eps / eps0 in [0.3, 3]      the robot's
mu              [cables] mu                      mu in [0, 1]                the robot's
==============  ===============================  ==========================  ===============

Every fit variable is dimensionless and of order 1 (so one finite-difference step and one
trust region fit them all); a ``thickness`` factor carries a prior N(1, ``sigma``) that enters
the least squares as one residual (f - 1) / sigma per beam (the regulariser).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ccrobot.robot.description import Robot

__all__ = ["KINDS", "Parameter", "apply_parameters", "parameters_from_names"]

SEGMENT_KINDS = ("beam_depth", "root_length", "thickness", "thickness_odd", "thickness_even")
ROBOT_KINDS = ("E", "E_m", "eps_onset", "mu")
KINDS = SEGMENT_KINDS + ROBOT_KINDS
#: Prior RMS of a per-beam thickness factor (the twin's manufacturing spread is 2 %).
THICKNESS_PRIOR_SIGMA = 0.02


@dataclass(frozen=True)
class Parameter:
    """One fit variable.

    Attributes
    ----------
    name : str
        ``"beam_depth:A"``, ``"E_m"``, ``"thickness:A[3]"``, ...
    kind : str
        One of :data:`KINDS`.
    segment : int or None
        Segment index for the per-segment kinds.
    beam : int or None
        Beam index within the segment (``thickness`` only).
    prior : float
        The fit variable's value on the starting robot (dimensionless).
    lower, upper : float
        Bounds of the fit variable.
    step : float
        Finite-difference step of the fit variable.
    prior_sigma : float or None
        RMS of a Gaussian prior around ``prior`` (a regularising residual); None: no prior.
    key : str
        The robot-file key it sets (for the provenance comments).
    """

    name: str
    kind: str
    segment: int | None
    beam: int | None
    prior: float
    lower: float
    upper: float
    step: float
    prior_sigma: float | None
    key: str

    def physical(self, robot: Robot, x: float) -> tuple[float, str]:
        """(value in file units, unit) of fit variable ``x`` on ``robot`` (the prior robot)."""
        seg = robot.segments[self.segment] if self.segment is not None else None
        if self.kind == "beam_depth":
            return x * seg.beam_depth * 1e3, "mm"
        if self.kind == "root_length":
            return x * seg.beam_thickness * 1e3, "mm"
        if self.kind.startswith("thickness"):
            return x, ""
        if self.kind == "E":
            return x * robot.material.E / 1e9, "GPa"
        if self.kind == "E_m":
            return x * robot.material.E_m / 1e9, "GPa"
        if self.kind == "eps_onset":
            return x * robot.material.eps_onset, ""
        return x, ""  # mu


def _segment_index(robot: Robot, name: str, where: str) -> int:
    names = [s.name for s in robot.segments]
    if name not in names:
        raise ValueError(
            f"{where}: segment {name!r}: the robot {robot.name!r} has segments {', '.join(names)}"
        )
    return names.index(name)


def parameters_from_names(robot: Robot, names) -> list[Parameter]:
    """The fit variables for parameter names like ``["beam_depth", "root_length:A", "E_m"]``
    on the starting robot ``robot`` (ValueError naming an unknown kind or segment, or a
    material parameter the robot's law does not have)."""
    out: list[Parameter] = []
    for raw in names:
        text = str(raw).strip()
        kind, _, seg_name = text.partition(":")
        where = f"parameter {text!r}"
        if kind not in KINDS:
            raise ValueError(f"{where}: unknown kind {kind!r}; allowed: {', '.join(KINDS)}")
        if kind in ROBOT_KINDS:
            if seg_name:
                raise ValueError(f"{where}: {kind} is one value for the robot (no ':SEGMENT')")
            out.append(_robot_parameter(robot, kind, where))
            continue
        segs = [_segment_index(robot, seg_name, where)] if seg_name else range(len(robot.segments))
        for k in segs:
            out += _segment_parameters(robot, kind, k)
    seen = set()
    for p in out:
        if p.name in seen:
            raise ValueError(f"parameter {p.name!r} is named twice")
        seen.add(p.name)
    if not out:
        raise ValueError("no parameters to fit: name at least one of " + ", ".join(KINDS))
    return out


def _robot_parameter(robot: Robot, kind: str, where: str) -> Parameter:
    m = robot.material
    if kind in ("E_m", "eps_onset") and m.model != "superelastic":
        raise ValueError(
            f"{where}: the robot {robot.name!r} has a {m.model} material: "
            f"{kind} exists only for model = 'superelastic'"
        )
    if kind == "mu":
        return Parameter(
            "mu", "mu", None, None, robot.cables.mu, 0.0, 1.0, 1e-3, None, "[cables] mu"
        )
    bounds = {"E": (0.5, 2.0), "E_m": (0.2, 5.0), "eps_onset": (0.3, 3.0)}[kind]
    key = {"E": "E_GPa", "E_m": "E_m_GPa", "eps_onset": "eps_onset"}[kind]
    return Parameter(kind, kind, None, None, 1.0, *bounds, 1e-3, None, f"[material] {key}")


def _segment_parameters(robot: Robot, kind: str, k: int) -> list[Parameter]:
    seg = robot.segments[k]
    tag = f"{kind}:{seg.name}"
    key = f"[[segment]] {seg.name} "
    if kind == "beam_depth":
        return [Parameter(tag, kind, k, None, 1.0, 0.5, 2.0, 1e-3, None, key + "beam_depth_mm")]
    if kind == "root_length":
        r = seg.root_length / seg.beam_thickness
        return [Parameter(tag, kind, k, None, r, 0.0, 1.0, 2e-3, None, key + "root_length_mm")]
    if kind in ("thickness_odd", "thickness_even"):
        first = 1 if kind == "thickness_odd" else 2
        return [
            Parameter(
                tag,
                kind,
                k,
                None,
                1.0,
                0.85,
                1.15,
                1e-3,
                None,
                key + f"beam_thickness_factors[{first - 1}::2] (x this factor)",
            )
        ]
    f = seg.beam_thickness_factors or (1.0,) * seg.n_beams
    return [
        Parameter(
            f"{tag}[{i}]",
            kind,
            k,
            i,
            float(f[i]),
            0.85,
            1.15,
            1e-3,
            THICKNESS_PRIOR_SIGMA,
            key + f"beam_thickness_factors[{i}]",
        )
        for i in range(seg.n_beams)
    ]


def apply_parameters(robot: Robot, params, x) -> Robot:
    """``robot`` with the fit variables ``x`` (one per parameter of ``params``) set
    (ValueError if a value is outside its bounds or not finite)."""
    x = np.asarray(x, dtype=float)
    if x.shape != (len(params),):
        raise ValueError(f"x has shape {x.shape}: must be ({len(params)},), one per parameter")
    segs = [dict() for _ in robot.segments]
    factors = [list(s.beam_thickness_factors or (1.0,) * s.n_beams) for s in robot.segments]
    touched = [False] * len(robot.segments)
    group = [[1.0, 1.0] for _ in robot.segments]  # odd, even beam factors
    mat: dict = {}
    cab: dict = {}
    m = robot.material
    for p, v in zip(params, x, strict=True):
        v = float(v)
        if not (math.isfinite(v) and p.lower - 1e-12 <= v <= p.upper + 1e-12):
            raise ValueError(f"{p.name} = {v!r}: must lie in [{p.lower}, {p.upper}]")
        if p.kind == "beam_depth":
            segs[p.segment]["beam_depth"] = v * robot.segments[p.segment].beam_depth
        elif p.kind == "root_length":
            segs[p.segment]["root_length"] = v * robot.segments[p.segment].beam_thickness
        elif p.kind == "thickness":
            factors[p.segment][p.beam] = v
            touched[p.segment] = True
        elif p.kind in ("thickness_odd", "thickness_even"):
            group[p.segment][0 if p.kind == "thickness_odd" else 1] = v
            touched[p.segment] = True
        elif p.kind == "E":
            mat["E"] = v * m.E
        elif p.kind == "E_m":
            mat["E_m"] = v * m.E_m
        elif p.kind == "eps_onset":
            mat["eps_onset"] = v * m.eps_onset
        else:
            cab["mu"] = v
    for k in range(len(segs)):
        if touched[k]:
            f = [v * group[k][i % 2] for i, v in enumerate(factors[k])]
            if not all(0.5 < v < 1.5 for v in f):
                raise ValueError(
                    f"segment {robot.segments[k].name}: beam thickness factors "
                    f"{min(f):.3f}..{max(f):.3f}: must lie in (0.5, 1.5)"
                )
            segs[k]["beam_thickness_factors"] = tuple(f)
    material = replace(m, **mat) if mat else m
    if material.model == "superelastic" and material.E_m >= material.E:
        raise ValueError(
            f"E_m = {material.E_m:.4g} Pa reaches E = {material.E:.4g} Pa: the "
            "post-transformation slope must stay below E"
        )
    return replace(
        robot,
        segments=tuple(
            replace(s, **d) if d else s for s, d in zip(robot.segments, segs, strict=True)
        ),
        material=material,
        cables=replace(robot.cables, **cab) if cab else robot.cables,
    )
