"""Robot description: frozen dataclasses in SI units (m, rad, Pa, N).

Designer units (mm, deg, GPa) appear only in the TOML robot files; :mod:`ccrobot.robot.loading`
converts them once. Every field is validated in ``__post_init__`` with a ``ValueError`` naming
the field, the value and the allowed range.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, fields

import numpy as np

N_CABLES = 8
CABLE_NAMES = tuple(f"C{a + 1}" for a in range(N_CABLES))
#: Default recoverable surface strain of the beams [-]: superelastic NiTi recovers about 6-8 %
#: (model.md section 5); results flag beams strained beyond it.
DEFAULT_STRAIN_LIMIT = 0.08
# what the F/T sensor carries (Robot.ft_sensor_carries)
FT_SENSOR_CARRIES = ("robot_and_guides", "robot")


def _check_positive(owner: str, name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ValueError(f"{owner}.{name} = {value!r}: must be a finite number > 0")


def _check_nonnegative(owner: str, name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
        raise ValueError(f"{owner}.{name} = {value!r}: must be a finite number >= 0")


def _check_angle(owner: str, name: str, value: float) -> None:
    """A finite angle within one turn either way [rad] (booleans refused)."""
    if isinstance(value, bool | np.bool_) or not (
        isinstance(value, numbers.Real) and abs(value) <= 2 * math.pi + 1e-12
    ):
        raise ValueError(
            f"{owner}.{name} = {value!r} rad: must be a number in [-2 pi, 2 pi] (one turn)"
        )


def _check_finite(owner: str, name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value)):
        raise ValueError(f"{owner}.{name} = {value!r}: must be a finite number")


@dataclass(frozen=True)
class Material:
    """Beam material.

    Attributes
    ----------
    model : {"linear", "superelastic"}
        ``"linear"``: sigma = E eps. ``"superelastic"``: bilinear loading curve,
        sigma = E eps up to the transformation onset strain ``eps_onset``, slope ``E_m`` beyond
        (symmetric in tension and compression), integrated exactly over the beam section.
    E : float
        Young's modulus of the austenite [Pa].
    nu : float
        Poisson ratio [-], used by the Timoshenko shear coefficient.
    E_m : float
        Post-transformation slope [Pa] (superelastic only; ignored for linear).
    eps_onset : float
        Transformation onset strain [-] (superelastic only).
    strain_limit : float
        Largest surface strain the beams recover from [-] (dimensionless, also in the robot
        file), in (0, 0.5]; default 0.08, the upper end of superelastic NiTi's 6-8 %. It does
        not change the solution: results report ``strain_limit_exceeded`` where the peak
        strain of a beam goes beyond it.
    """

    model: str = "linear"
    E: float = 47.05e9
    nu: float = 0.30
    E_m: float = 0.0
    eps_onset: float = 0.0
    strain_limit: float = DEFAULT_STRAIN_LIMIT

    def __post_init__(self) -> None:
        if self.model not in ("linear", "superelastic"):
            raise ValueError(
                f"material.model = {self.model!r}: must be 'linear' or 'superelastic'"
            )
        _check_positive("material", "E", self.E)
        _check_finite("material", "nu", self.nu)
        if not -1.0 < self.nu < 0.5:
            raise ValueError(f"material.nu = {self.nu!r}: must lie in (-1, 0.5)")
        _check_positive("material", "strain_limit", self.strain_limit)
        if self.strain_limit > 0.5:
            raise ValueError(
                f"material.strain_limit = {self.strain_limit!r}: must lie in (0, 0.5] "
                "(a fraction, not a percentage: 8 % is 0.08)"
            )
        if self.model == "superelastic":
            _check_positive("material", "E_m", self.E_m)
            if self.E_m >= self.E:
                raise ValueError(
                    f"material.E_m = {self.E_m!r} Pa: must be below material.E = {self.E!r} Pa"
                )
            _check_positive("material", "eps_onset", self.eps_onset)
            if self.eps_onset >= 0.2:
                raise ValueError(
                    f"material.eps_onset = {self.eps_onset!r}: must lie in (0, 0.2)"
                )


@dataclass(frozen=True)
class Segment:
    """One segment: ``n_beams`` notch beams separated by rigid rings.

    The ring *before* the segment's first beam has length ``gap + ring_length``; the segment's
    frame is rotated by ``twist`` about the backbone after the first ``gap`` of that ring
    (model.md section 1: T_t0(2) = T_t12(1) tz(s_e1) rz(-pi/4), then tz(s_2)).

    Attributes
    ----------
    name : str
    n_beams : int
        Number of beams (odd beams bend in the segment's local x-z plane, even beams in y-z).
    beam_height : float
        Beam length h along the backbone [m].
    beam_thickness : float
        Beam thickness w in the bending direction [m].
    beam_depth : float
        Section depth b perpendicular to the bending plane (both webs together) [m].
    ring_length : float
        Rigid ring length between consecutive beams of this segment (s_m) [m].
    gap : float
        Extra length of the ring before this segment (s_e of the previous segment) [m].
    twist : float
        Rotation of this segment's frame about the backbone [rad].
    root_length : float
        Effective extra beam length dL per root for the ring compliance where a beam meets a
        ring (model.md section 6); the beam is modelled with length h + 2 dL [m]. 0 reproduces
        the paper's model.
    beam_thickness_factors : tuple of float
        Optional per-beam multipliers of ``beam_thickness`` (length ``n_beams``, each in
        (0.5, 1.5)), for a measured or simulated manufacturing spread; empty: all 1.
    rim_radius : float or None
        Radius of the ring rims that meet when a notch closes [m]; None: the tube's outer
        radius (``Robot.outer_diameter / 2``).
    notch_gap : float or None
        Axial gap between the rims of consecutive rings of the straight robot [m]; None: the
        beam height (the notch is as tall as its beam). A notch closes when the rim gap on
        its inner side reaches 0 (about notch_gap / rim_radius rad of beam rotation).
    """

    name: str
    n_beams: int
    beam_height: float
    beam_thickness: float
    beam_depth: float
    ring_length: float
    gap: float = 0.0
    twist: float = 0.0
    root_length: float = 0.0
    beam_thickness_factors: tuple[float, ...] = ()
    rim_radius: float | None = None
    notch_gap: float | None = None

    def __post_init__(self) -> None:
        owner = f"segment[{self.name}]"
        for name in ("rim_radius", "notch_gap"):
            if getattr(self, name) is not None:
                _check_positive(owner, name, getattr(self, name))
        if self.beam_thickness_factors:
            if len(self.beam_thickness_factors) != self.n_beams:
                raise ValueError(
                    f"{owner}.beam_thickness_factors has {len(self.beam_thickness_factors)} "
                    f"entries: must have n_beams = {self.n_beams}")
            for i, f in enumerate(self.beam_thickness_factors):
                if isinstance(f, bool) or not (isinstance(f, int | float) and 0.5 < f < 1.5):
                    raise ValueError(
                        f"{owner}.beam_thickness_factors[{i}] = {f!r}: must lie in (0.5, 1.5)")
        if not (isinstance(self.n_beams, int) and 1 <= self.n_beams <= 200):
            raise ValueError(f"{owner}.n_beams = {self.n_beams!r}: must be an integer in [1, 200]")
        for name in ("beam_height", "beam_thickness", "beam_depth", "ring_length"):
            _check_positive(owner, name, getattr(self, name))
        _check_nonnegative(owner, "gap", self.gap)
        _check_angle(owner, "twist", self.twist)
        _check_nonnegative(owner, "root_length", self.root_length)


@dataclass(frozen=True)
class Cables:
    """Cable layout (eight cables C1..C8).

    Attributes
    ----------
    angles : tuple of 8 float
        Material angle phi_a of each cable about the backbone, from the C1 side [rad].
    pitch_radius : float
        Radius of the cable circle, d_c / 2 [m].
    channel_bottom : float
        Distance d_1 from a ring's proximal face to the bottom of its channels [m].
    channel_height : float
        Channel height D_c along the backbone [m].
    channel_parity : tuple of 8 int
        0: the cable runs in the rings before odd beams of each segment it crosses (rings
        k0, k0+2, ...); 1: in the rings after odd beams (k0+1, k0+3, ...).
    end_segment : tuple of 8 int
        Index (0-based) of the segment in whose last ring the cable is anchored.
    mu : float
        Capstan friction coefficient between cable and channels [-].
    drive_compliance : float
        Cable stretch between the capstan and the robot's base entry per newton of tension
        [m/N] (motor bracket, capstan, rope bedding-in and the free length / EA): the
        contact estimator turns the encoders' travel into the cable's path length change
        with it (0: not known, the raw travel). A rig constant: ``ccrobot identify`` fits it.
    """

    angles: tuple[float, ...]
    pitch_radius: float
    channel_bottom: float
    channel_height: float
    channel_parity: tuple[int, ...]
    end_segment: tuple[int, ...]
    mu: float
    drive_compliance: float = 0.0

    def __post_init__(self) -> None:
        for name in ("angles", "channel_parity", "end_segment"):
            value = getattr(self, name)
            if len(value) != N_CABLES:
                raise ValueError(f"cables.{name} has {len(value)} entries: must have {N_CABLES}")
        for a, phi in enumerate(self.angles):
            _check_angle("cables", f"angles[{a}]", phi)
        for a, par in enumerate(self.channel_parity):
            if isinstance(par, bool) or par not in (0, 1):
                raise ValueError(f"cables.channel_parity[{a}] = {par!r}: must be 0 or 1")
        _check_positive("cables", "pitch_radius", self.pitch_radius)
        _check_nonnegative("cables", "channel_bottom", self.channel_bottom)
        _check_positive("cables", "channel_height", self.channel_height)
        _check_nonnegative("cables", "mu", self.mu)
        if self.mu > 2.0:
            raise ValueError(f"cables.mu = {self.mu!r}: must lie in [0, 2]")
        _check_nonnegative("cables", "drive_compliance", self.drive_compliance)
        if self.drive_compliance > 0.1:
            raise ValueError(
                f"cables.drive_compliance = {self.drive_compliance!r} m/N: must lie in [0, 0.1]"
            )


@dataclass(frozen=True)
class Robot:
    """A notched continuum robot, in SI units.

    Attributes
    ----------
    name : str
    outer_diameter : float
        Tube outer diameter D_o [m] (contact points on the surface lie at D_o / 2).
    segments : tuple of Segment
    cables : Cables
    material : Material
    tip_cap_length : float
        Length of the last ring after the last beam; the tip frame sits at its distal face [m].
    T_base_sensor : tuple
        4x4 pose of the six-axis F/T sensor frame in the robot base frame (row-major nested
        tuples, metres); the base wrench is reported in this frame, about its origin.
    ft_sensor_carries : {"robot_and_guides", "robot"}
        What the F/T sensor carries (where it sits relative to the cable entries):
        "robot_and_guides" (default): it sits proximal of the cable entry guides and carries
        the robot, the guides and each cable's pull T_a d_a toward its drive
        (``sensed_wrench`` = contact wrench + sum_a T_a d_a); "robot": it sits between the
        entries and the robot (``sensed_wrench`` = ``base_wrench``).
    """

    name: str
    outer_diameter: float
    segments: tuple[Segment, ...]
    cables: Cables
    material: Material
    tip_cap_length: float
    T_base_sensor: tuple = field(default_factory=lambda: tuple(map(tuple, np.eye(4))))
    description: str = ""
    ft_sensor_carries: str = "robot_and_guides"

    def __post_init__(self) -> None:
        if self.ft_sensor_carries not in FT_SENSOR_CARRIES:
            raise ValueError(f"robot.ft_sensor_carries = {self.ft_sensor_carries!r}: must be "
                             f"one of {', '.join(FT_SENSOR_CARRIES)}")
        _check_positive("robot", "outer_diameter", self.outer_diameter)
        _check_positive("robot", "tip_cap_length", self.tip_cap_length)
        if not self.segments:
            raise ValueError("robot.segments is empty: at least one [[segment]] is required")
        for a, end in enumerate(self.cables.end_segment):
            if not (isinstance(end, int) and 0 <= end < len(self.segments)):
                raise ValueError(
                    f"cables.end_segment[{a}] = {end!r}: must be a segment index in "
                    f"[0, {len(self.segments) - 1}]"
                )
        if self.cables.pitch_radius >= self.outer_diameter / 2:
            raise ValueError(
                f"cables.pitch_radius = {self.cables.pitch_radius!r} m: must be inside the tube "
                f"(< outer_diameter / 2 = {self.outer_diameter / 2!r} m)"
            )
        for seg in self.segments:
            widest = seg.beam_thickness * max(seg.beam_thickness_factors or (1.0,))
            for name, v in (("beam_thickness", widest), ("beam_depth", seg.beam_depth)):
                if v >= self.outer_diameter:
                    raise ValueError(
                        f"segment[{seg.name}].{name} = {v!r} m: must be < outer_diameter = "
                        f"{self.outer_diameter!r} m (a web cut from the tube is narrower "
                        "than the tube)"
                    )
            need = self.cables.channel_bottom + self.cables.channel_height
            if need > seg.ring_length + 1e-15:
                raise ValueError(
                    f"cables.channel_bottom + channel_height = {need!r} m does not fit in "
                    f"segment[{seg.name}].ring_length = {seg.ring_length!r} m"
                )
        T = np.asarray(self.T_base_sensor, dtype=float)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError("robot.T_base_sensor must be a finite 4x4 matrix")
        R = T[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or not np.allclose(T[3], [0, 0, 0, 1]):
            raise ValueError("robot.T_base_sensor is not a rigid transform")

    def __hash__(self) -> int:
        """Hash of the field values (as the dataclass's own), computed once: a Robot keys the
        cache of ``ccrobot.solve``'s Solvers, hashed on every call."""
        h = self.__dict__.get("_hash")
        if h is None:
            h = hash(tuple(getattr(self, f.name) for f in fields(self)))
            object.__setattr__(self, "_hash", h)
        return h

    @property
    def n_beams(self) -> int:
        """Total number of beams."""
        return sum(s.n_beams for s in self.segments)

    @property
    def length(self) -> float:
        """Undeformed backbone length from the base plane to the tip frame [m]."""
        total = self.tip_cap_length
        for seg in self.segments:
            total += seg.gap + seg.n_beams * (seg.ring_length + seg.beam_height)
        return total
