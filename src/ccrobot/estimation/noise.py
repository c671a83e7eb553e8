"""What the contact estimator knows about its sensors: noise levels and the model's error.

Every number is SI. Each term is white (independent from one 1 kHz frame to the next: it
averages out over a block of frames) or slow (it does not): ``ft_force``, ``ft_torque`` and
``tension_white`` are white, every other term is slow; ``frames`` says how many frames the
estimator's input averages (docs/perception.md section 3). The defaults are the simulated bench's sensor specifications
(``ccrobot.twin.sensors``: Nano17 SI-12-0.12, 1.02 um encoder counts) and the tension error
measured on its gauge chain (docs/perception.md); a real rig passes its own.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["NoiseModel", "bend_lever", "bend_turn"]


def _check(name: str, value: float, lo: float, hi: float) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not (math.isfinite(value) and lo <= value <= hi)
    ):
        raise ValueError(f"NoiseModel.{name} = {value!r}: must be a number in [{lo}, {hi}]")
    return float(value)


@dataclass(frozen=True)
class NoiseModel:
    """Sensor noise and model error, as standard deviations (SI).

    Attributes
    ----------
    ft_force, ft_torque : float
        White noise of one F/T sample per axis [N], [N m] (the Nano17's one count of noise
        and the rounding to a count, 1/sqrt(12) of one, together).
    ft_drift_force, ft_drift_torque : float
        RMS rate of the F/T bias drift after the tare [N/s], [N m/s]: the bias error grows
        as rate x (time since the tare).
    tension_floor, tension_rel : float
        Tension error of one cable: tension_floor + tension_rel x |T - T_rest| [N, -]
        (calibration, hysteresis and creep grow with the load away from the tared rest).
    encoder : float
        Cable travel per encoder count [m] (uniform quantisation: count / sqrt(12)).
    cable_length_model : float
        Model error of a cable's path length change [m] (the static model against the real
        robot; stretch and drive compliance corrections).
    position_model : float
        Model error of the backbone position at the contact that does not grow along the
        robot [m]: the model's backbone at the base ring (under 0.01 mm there on the
        simulated bench); it turns into a moment error |F| x the position error
        (:meth:`position_std`, which adds the bends' and the friction's lever to it).
    position_model_rel : float
        The part of that error that grows with the arc length s as a fixed angle error at
        the base would: position_model_rel x s [-] (in quadrature; 0 by default: the
        model is pinned at the base).
    position_bend_rel : float
        Relative error of each notch's bend angle [-] (the material law's, the friction
        memory's and the tensions' errors move a notch's angle in proportion to its bend):
        the backbone at s moves by position_bend_rel x the bend lever sum_j |theta_j|
        (s - s_j) over the notches proximal to s (:func:`bend_lever`), in quadrature.
    tangent_model : float
        Model error of the backbone's direction at the contact [rad]: a normal contact's
        force may lean this far from the model's normal plane.
    tension_common : float
        Common-mode part of the tension errors: one shared relative error of standard
        deviation tension_common on every cable's |T_a - T_rest| [-] (a gain error common to
        the brackets; it adds up in the cables' axial force).
    tension_memory : float
        Fraction of the peak load since the tare that the tension error keeps when the
        cable returns toward its rest tension [-] (hysteresis, creep).
    compliance_rel : float
        Relative error of the drive compliance the encoders' travel is corrected with [-]
        (a rig constant, identified to about this): a cable length error of
        compliance_rel x compliance x |T - T_rest|.
    contact_friction : float
        Standard deviation of a side contact's tangential force over its magnitude [-]
        for the Gaussian prior (``friction_coefficient`` 0): a probe on the tube's side
        pushes along the surface normal but for friction (a coefficient of about 0.17,
        uniform over +-that: 0.1); it adds to ``tangent_model`` in quadrature.
    friction_coefficient : float
        Coulomb friction coefficient mu of a side contact [-] (a steel probe tip on the
        nitinol tube: 0.17): its tangential force along the backbone is uniform over the
        friction cone, |t . F| <= mu |F| / sqrt(1 + mu^2), seen through ``tangent_model``
        (:mod:`ccrobot.estimation.friction_cone`). 0: the Gaussian prior of
        ``contact_friction`` instead.
    tension_pair_correlation : float
        Correlation of the own tension errors of the two cables one bracket measures
        (``tension_pairs``) [-]: a bracket's two gauges see both of its cables, so an error
        of its calibration moves the two tensions apart (negative: they cancel in the
        cables' axial sum and add up in the moment of an antagonistic pair).
    tension_drift : float
        Growth of each cable's own tension error with the time since the tare [N/s]
        (offsets, creep and the hysteresis memory accumulating): it adds drift x elapsed
        in quadrature.
    tension_pairs : tuple of (int, int)
        The cables (0-based) that share a bracket (the bench's drive: C_k with C_k+4).
    tension_white : float
        The white part of each cable's own tension error per gauge sample [N] (the bridges'
        noise through the calibration: independent from one sample to the next), a part of
        :meth:`tension_std`'s per-sample error, never more than it (min of the two). The
        rest of the tension error (calibration and hysteresis residual, creep, drift, the
        common part) is slow. The bench's value: half the mean squared step between
        consecutive held-out calibration errors (1 ms apart), less the reference's own
        white noise (:func:`ccrobot.twin.tension_noise.tension_noise_of_calibration`). 0: all slow.
    frames : int
        Frames averaged into each input of an estimate [-] (1: one frame; the estimator
        sets it per update, :meth:`averaged`): the white parts of the averaged input have
        1 / ``frames`` of their per-frame variance, the slow parts (the F/T drift, the
        tension error beyond ``tension_white``, ``tension_common``, ``tension_drift``, the
        encoder's quantisation and the model errors) all of theirs.
    """

    # one count of white noise and the rounding to a count: sqrt(1 + 1/12) counts
    ft_force: float = math.sqrt(13.0 / 12.0) / 320.0
    ft_torque: float = math.sqrt(13.0 / 12.0) / 64.0 * 1e-3
    ft_drift_force: float = 2e-4
    ft_drift_torque: float = 1e-6
    tension_floor: float = 0.01
    tension_rel: float = 0.025
    encoder: float = 1.02e-6
    cable_length_model: float = 80e-6
    # the backbone-position prior (docs/perception.md section 4, "The location's confidence"):
    # 0.01 mm at the base (the backbone's own error there), 3 % of each notch's bend
    position_model: float = 0.01e-3
    position_model_rel: float = 0.0
    position_bend_rel: float = 0.03
    tangent_model: float = 0.03
    tension_common: float = 0.035
    tension_memory: float = 0.7
    compliance_rel: float = 0.1
    contact_friction: float = 0.1
    friction_coefficient: float = 0.17
    tension_pair_correlation: float = 0.0
    tension_pairs: tuple = ((0, 4), (1, 5), (2, 6), (3, 7))
    tension_drift: float = 0.0
    tension_white: float = 0.0
    frames: int = 1

    def __post_init__(self) -> None:
        for name, hi in (
            ("ft_force", 10.0),
            ("ft_torque", 1.0),
            ("ft_drift_force", 1.0),
            ("ft_drift_torque", 1.0),
            ("tension_floor", 10.0),
            ("tension_rel", 1.0),
            ("encoder", 1e-3),
            ("cable_length_model", 1e-2),
            ("position_model", 1e-2),
            ("position_model_rel", 1.0),
            ("position_bend_rel", 1.0),
            ("tangent_model", 1.0),
            ("tension_common", 1.0),
            ("tension_memory", 1.0),
            ("compliance_rel", 10.0),
            ("contact_friction", 1.0),
            ("friction_coefficient", 2.0),
            ("tension_drift", 1.0),
            ("tension_white", 10.0),
        ):
            _check(name, getattr(self, name), 0.0, hi)
        n = self.frames
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 100_000:
            raise ValueError(
                f"NoiseModel.frames = {n!r}: must be an integer in [1, 100000] (frames "
                "averaged into each input)"
            )
        _check("tension_pair_correlation", self.tension_pair_correlation, -1.0, 1.0)
        try:
            pairs = tuple(tuple(int(i) for i in p) for p in self.tension_pairs)
        except (TypeError, ValueError):
            pairs = ((-1,),)  # not pairs of integers: refused below
        flat = [i for p in pairs for i in p]
        if (
            any(len(p) != 2 for p in pairs)
            or len(set(flat)) != len(flat)
            or not all(0 <= i < 8 for i in flat)
        ):
            raise ValueError(
                f"NoiseModel.tension_pairs = {self.tension_pairs!r}: must be pairs of distinct "
                "cable indices in 0..7, each cable in at most one pair"
            )
        object.__setattr__(self, "tension_pairs", pairs)

    def position_std(
        self,
        s: np.ndarray,
        lever: np.ndarray | float = 0.0,
        turn: np.ndarray | float = 0.0,
        radius: float = 0.0,
    ) -> np.ndarray:
        """(B,) standard deviation of the model's backbone position at the arc lengths ``s``
        (B,) [m] whose bend levers (:func:`bend_lever`) are ``lever`` (B,) [m rad]: the base
        term, the base-angle term and the notches' bend-angle term in quadrature [m]. Pinned
        at the base (``position_model`` alone there), it grows along the robot through the
        angle errors each notch adds to everything distal of it.

        ``turn`` (B,) [rad] (:func:`bend_turn`) and ``radius`` [m] (the tube's outer radius;
        0: left out) add the friction's lever on the tube's surface: a side contact's
        tangential force t . F acts on the surface point, ``radius`` off the backbone, and
        moves the moments by ``radius`` x (t . F) along t x F, as a backbone position error
        of ``radius`` (t . F) / |F| along the tangent would. A probe that sticks keeps its
        push direction while the surface turns under it, so t . F / |F| is at most the angle
        the tangent turned, and at most the friction cone's edge (:meth:`tangential_cone`);
        uniform below that bound, its standard deviation is radius x min(cone, turn) /
        sqrt(3), in quadrature."""
        s = np.asarray(s, dtype=float)
        var = (
            self.position_model**2
            + (self.position_model_rel * s) ** 2
            + (self.position_bend_rel * np.asarray(lever, dtype=float)) ** 2
        )
        if radius > 0.0:
            slip = np.minimum(self.tangential_cone(), np.asarray(turn, dtype=float))
            var = var + (radius * slip) ** 2 / 3.0
        return np.sqrt(var)

    def position_std_of_shapes(
        self, s: np.ndarray, theta: np.ndarray, beam_mid: np.ndarray, radius: float
    ) -> np.ndarray:
        """(B,) :meth:`position_std` of B solved shapes at the arc lengths ``s`` (B,) [m]:
        ``theta`` (B, N) their notches' bend angles [rad], ``beam_mid`` (N,) the notches'
        mid arc lengths [m] (their :func:`bend_lever` and :func:`bend_turn`), ``radius`` the
        tube's outer radius [m] (the friction's lever)."""
        return self.position_std(
            s, bend_lever(s, theta, beam_mid), bend_turn(s, theta, beam_mid), radius
        )

    def averaged(self, frames: int) -> NoiseModel:
        """This model for an input that averages ``frames`` frames (``frames`` replaced)."""
        return self if frames == self.frames else dataclasses.replace(self, frames=frames)

    def ft_white(self) -> tuple[float, float]:
        """White noise of the input's F/T wrench per axis, force [N] and torque [N m]: one
        sample's (``ft_force``, ``ft_torque``) over sqrt(``frames``)."""
        if self.frames == 1:
            return self.ft_force, self.ft_torque
        k = math.sqrt(self.frames)
        return self.ft_force / k, self.ft_torque / k

    def tangential_std(self) -> float:
        """Standard deviation of the Gaussian part of a side contact's tangential force per
        newton of force [-]: the shape's angle error, and with no friction cone
        (``friction_coefficient`` 0) the contact's friction in quadrature."""
        if self.friction_coefficient > 0.0:
            return self.tangent_model
        return math.hypot(self.tangent_model, self.contact_friction)

    def tangential_prior(
        self, face: np.ndarray, f: float, turn: np.ndarray | float = np.inf
    ) -> tuple[np.ndarray, np.ndarray]:
        """The prior of a contact force's component along the backbone tangent at B
        candidates, ``face`` (B,) bool where a candidate is the tip's end face, for a force of
        about ``f`` [N]: (Gaussian standard deviation (B,) [N], inf: free; uniform half-width
        (B,) [N], 0: none) for :func:`~ccrobot.estimation.locate.weighted_scores_of_frames`.
        A side contact: the friction cone, uniform over +-min(:meth:`tangential_cone`,
        ``turn``) f, seen through the shape's angle error (``turn`` (B,) or a number [rad]:
        the angle the surface turned under the contact since it touched down, at most
        :func:`bend_turn` of the shape's change since; a probe that sticks keeps its push
        while the surface turns under it, so its tangential part is at most that angle, and
        at most the cone's edge where it slips; inf: the cone alone). The tip's end face: a
        load of any direction, isotropic, whose component along an axis is uniform over +-f
        (Archimedes' hat-box theorem), seen through the angle error. ``friction_coefficient``
        0: the Gaussian side prior and a free end face."""
        face = np.asarray(face, dtype=bool)
        side_sd = self.tangential_std() * f + 1e-6
        if self.friction_coefficient == 0.0:
            return np.where(face, np.inf, side_sd), np.zeros(face.shape)
        face_sd = self.tangent_model * f + 1e-6
        return (
            np.where(face, face_sd, side_sd),
            np.where(face, f, np.minimum(self.tangential_cone(), turn) * f),
        )

    def tangential_cone(self) -> float:
        """Half-width of the friction cone's uniform prior on a side contact's tangential
        force per newton of force [-]: mu / sqrt(1 + mu^2) (the most |t . F| / |F| can be
        with |t . F| <= mu F_n and F_n^2 + (t . F)^2 <= |F|^2); 0 without a cone."""
        mu = self.friction_coefficient
        return mu / math.sqrt(1.0 + mu * mu)

    def wrench_covariance(self, elapsed: float) -> np.ndarray:
        """(6, 6) covariance of the input's tared F/T wrench ``elapsed`` s after the tare
        [N^2, N^2 m^2]: white noise (:meth:`ft_white`) plus the drifted bias (diagonal)."""
        t = max(float(elapsed), 0.0)
        wf, wm = self.ft_white()
        f = wf**2 + (self.ft_drift_force * t) ** 2
        m = wm**2 + (self.ft_drift_torque * t) ** 2
        return np.diag([f, f, f, m, m, m])

    def tension_load(
        self, tension: np.ndarray, rest: np.ndarray, peak: np.ndarray | None = None
    ) -> np.ndarray:
        """(8,) the load each tension error grows with [N]: |T - T_rest|, or the remembered
        part ``tension_memory`` x the peak |T - T_rest| since the tare when larger
        (hysteresis and creep: a gauge does not return to its tared reading)."""
        d = np.abs(tension - rest)
        return d if peak is None else np.maximum(d, self.tension_memory * peak)

    def tension_std(
        self,
        tension: np.ndarray,
        rest: np.ndarray,
        peak: np.ndarray | None = None,
        elapsed: float = 0.0,
    ) -> np.ndarray:
        """(8,) standard deviation of each measured tension of the input [N], ``elapsed`` s
        after the tare: one sample's, less (1 - 1 / ``frames``) of its white part's
        variance (``tension_white``, at most the sample's error)."""
        sd = self.tension_floor + self.tension_rel * self.tension_load(tension, rest, peak)
        if self.tension_drift != 0.0:
            sd = np.hypot(sd, self.tension_drift * max(float(elapsed), 0.0))
        if self.frames == 1 or self.tension_white == 0.0:
            return sd
        w2 = np.minimum(self.tension_white, sd) ** 2
        return np.sqrt(sd**2 - w2 * (1.0 - 1.0 / self.frames))

    def tension_covariance(
        self,
        tension: np.ndarray,
        rest: np.ndarray,
        peak: np.ndarray | None = None,
        elapsed: float = 0.0,
    ) -> np.ndarray:
        """(8, 8) covariance of the measured tensions [N^2]: each cable's own error
        (:meth:`tension_std`), correlated ``tension_pair_correlation`` between the two
        cables of a bracket, plus the common-mode part."""
        sd = self.tension_std(tension, rest, peak, elapsed)
        g = self.tension_common * self.tension_load(tension, rest, peak)
        C = np.diag(sd**2) + np.outer(g, g)
        r = self.tension_pair_correlation
        if r != 0.0:
            for a, b in self.tension_pairs:
                C[a, b] += r * sd[a] * sd[b]
                C[b, a] += r * sd[a] * sd[b]
        return C

    def cable_length_std(
        self, compliance: float, tension_std: np.ndarray, tension_change=0.0
    ) -> np.ndarray:
        """(8,) standard deviation of each measured cable path length change [m]:
        quantisation, the compliance correction's tension error and the compliance's own
        error over ``tension_change`` (8,) |T - T_rest| [N], model error."""
        stretch = self.compliance_rel * compliance * np.abs(tension_change)
        return np.sqrt(
            self.encoder**2 / 12.0
            + (compliance * tension_std) ** 2
            + stretch**2
            + self.cable_length_model**2
        )


def bend_lever(s: np.ndarray, theta: np.ndarray, beam_mid: np.ndarray) -> np.ndarray:
    """(B,) the bend lever sum_j |theta_j| max(s - s_j, 0) [m rad] of B solved shapes at the
    arc lengths ``s`` (B,) [m]: ``theta`` (B, N) each notch's bend angle [rad] (the solve's
    ``state[..., 2]``), ``beam_mid`` (N,) the notches' mid arc lengths s_j [m].

    A small error d theta_j of notch j turns everything distal of it about the notch: the
    backbone at s moves by d theta_j x (p(s) - p_j), of length at most |d theta_j| (s - s_j)
    (the chord is never longer than the arc). With each notch's error a fixed fraction e of
    its bend, the displacement at s is at most e x this lever, and e x the lever to second
    order in the bend for a planar bend of one sign (a uniformly bent beam of curvature k:
    the lever k s^2 / 2, the curvature error's displacement e k s^2 / 2 (1 - (k s)^2 / 36 ...)).
    The base ring (s below its end) has no notch proximal of it: the lever is 0 there."""
    s = np.asarray(s, dtype=float).reshape(-1, 1)
    arm = np.maximum(s - np.asarray(beam_mid, dtype=float), 0.0)
    return np.einsum("bj,bj->b", np.abs(np.asarray(theta, dtype=float)), arm)


def bend_turn(s: np.ndarray, theta: np.ndarray, beam_mid: np.ndarray) -> np.ndarray:
    """(B,) the angle sum_j |theta_j| over the notches proximal to the arc lengths ``s`` (B,)
    [m] of B solved shapes [rad] (``theta`` (B, N), ``beam_mid`` (N,) as in
    :func:`bend_lever`): at most the angle the backbone's tangent at s has turned from the
    base's (exactly that for a planar bend of one sign); 0 on the base ring."""
    s = np.asarray(s, dtype=float).reshape(-1, 1)
    beyond = (s > np.asarray(beam_mid, dtype=float)).astype(float)
    return np.einsum("bj,bj->b", np.abs(np.asarray(theta, dtype=float)), beyond)
