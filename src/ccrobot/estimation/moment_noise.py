"""The re-tared moments' noise as the frames without a contact measure it, by its two sources.

After the moments' re-tare (:class:`~ccrobot.estimation.retare.MomentRetare`) their
covariance has two parts of different physics: the F/T's (its torque noise and drift, a
sensor specification, alike about every axis) and the cables' (the tension errors' change
since the re-tare's frames through the cables' moment arms, W_M C_r W_M'). The cables pull
along the base axis, so their part lies across the robot: it has no twist about the axis.
The model keeps each cable's per-sample floor after the re-tare although the mean takes the
floor's slow part off, so its cables' part is too wide by a factor it cannot know, while the
F/T's is the sensor's. One scale for the whole block (the mean chi^2 per component, as the
estimator measured it before) takes the twist's F/T noise, which the no-contact frames show
at about 0.8-1 of the model, into the scale of the across moments, which they show at
0.06-0.2 of it on the bench's drive units 1-3: the across moments, which locate a press near
the base, came out 2-6 times too wide in variance, the twist 2-3 times too narrow.

:class:`MomentNoiseLevel` measures the two parts' scales together, k_F for the F/T's part
C_F and k_T for the cables' part C_T: the re-tared moments m of a no-contact frame against
the model's covariance C = C_F + C_T give, with P = C^-1,

    q_i = m' P C_i P m,   E[q_i] = sum_j k_j tr(P C_i P C_j)   (i, j over F, T),

linear in the scales; the sums over the last ``window`` such frames give two equations,
solved for them (the variance components' scoring step from (1, 1): a method of moments,
unbiased whatever the scales); where the frames cannot tell the two parts apart (no cables'
part, or one proportional to the F/T's) one common scale. Each is clipped to [``low``,
``high``] (1/16-4: a standard deviation a quarter to twice the model's). The measured
covariance of a frame is k_F C_F + k_T C_T in the moments' block, the force-moment block
(the cables': the same tension errors move the axial force) k_T of the model's, the force
block untouched (:meth:`MomentNoiseLevel.measured`). The mean chi^2 per component, clipped
to 0.25-4, is kept as ``common`` (diagnostics: the single scale).
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

__all__ = ["MomentNoiseLevel"]


class MomentNoiseLevel:
    """The scales (k_F, k_T) of the re-tared moments' F/T and cables' parts over the last
    ``window`` frames without a contact, once ``min_frames`` are in ((1, 1) before).

    :meth:`observe` takes the running frame's re-tared moments (3,) [N m], their model
    covariance (3, 3) [N^2 m^2] and its cables' part (3, 3); :meth:`add` counts the observed frame as a no-contact one;
    :meth:`measured` gives a (6, 6) covariance with the moments as measured."""

    def __init__(
        self,
        window: int = 64,
        min_frames: int = 16,
        low: float = 1.0 / 16.0,
        high: float = 4.0,
        margin: float = 2.0,
    ) -> None:
        if not 1.0 <= margin < 1e6:
            raise ValueError(f"MomentNoiseLevel.margin = {margin!r}: must be in [1, 1e6)")
        self.window, self.min_frames = int(window), int(min_frames)
        self.low, self.high, self.margin = float(low), float(high), float(margin)
        self.reset()

    def reset(self) -> None:
        self._stats: deque = deque(maxlen=self.window)
        self._frame: np.ndarray | None = None  # the running frame's (q (2,), I (2, 2)) flat
        self._part: np.ndarray | None = None  # its cables' part of the moments' covariance
        self.scales = (1.0, 1.0)  # (k_F, k_T)
        self.common = 1.0  # the mean chi^2 per component, clipped to 0.25-4 (diagnostics)

    def observe(self, moment, cov_mm, cables_mm) -> float:
        """Take the running frame's re-tared moments ``moment`` (3,), their model covariance
        ``cov_mm`` (3, 3) and its cables' part ``cables_mm`` (3, 3): their chi^2 against
        ``cov_mm``."""
        m = np.asarray(moment, dtype=float)
        C = np.asarray(cov_mm, dtype=float)
        CT = np.asarray(cables_mm, dtype=float)
        P = np.linalg.inv(C)
        pm = P @ m
        PT = P @ CT
        PF = np.eye(3) - PT  # P C_F, C_F = C - C_T
        qT = float(pm @ CT @ pm)
        chi2 = float(m @ pm)
        iFT = float(np.sum(PF * PT.T))
        self._frame = np.array(
            [chi2 - qT, qT, float(np.sum(PF * PF.T)), iFT, iFT, float(np.sum(PT * PT.T))]
        )
        self._part = CT
        return chi2

    def skip(self) -> None:
        """Forget the frame :meth:`observe` took last (a frame that is not re-tared)."""
        self._frame = None

    def add(self) -> None:
        """Count the frame :meth:`observe` took last as a frame without a contact (nothing
        when none was observed since the last call)."""
        if self._frame is None:
            return
        self._stats.append(self._frame)
        self._frame = None
        n = len(self._stats)
        if n < self.min_frames:
            return
        qF, qT, iFF, iFT, _, iTT = np.sum(self._stats, axis=0)
        self.common = float(np.clip((qF + qT) / (3.0 * n), 0.25, 4.0))
        det = iFF * iTT - iFT * iFT
        if det > 1e-6 * iFF * iTT:  # the two parts told apart
            k = ((iTT * qF - iFT * qT) / det, (iFF * qT - iFT * qF) / det)
        else:  # one common scale: sum_ij tr(P C_i P C_j) = 3 per frame
            k = ((qF + qT) / (3.0 * n),) * 2
        self.scales = tuple(float(np.clip(x, self.low, self.high)) for x in k)

    def contact_scales(self) -> tuple[float, float]:
        """(k_F, k_T) for a frame with a contact: the cables' scale ``margin`` times the
        measured one, at most the model's (1) where it measured below it (a press's own load
        changes the tension errors after the frames the re-tare measured: the presses' across
        moments erred up to 1.9 times the no-contact frames' level on the development
        probes, as the axial force's error ran 1.2-2.7 times, :mod:`~ccrobot.estimation.
        axial_level`); the F/T's part as measured."""
        kF, kT = self.scales
        return kF, (min(self.margin * kT, 1.0) if kT < 1.0 else kT)

    def measured_common(self, cov: np.ndarray) -> np.ndarray:
        """``cov`` (6, 6) [force then moment] with the moments' block scaled by ``common``
        and the force-moment block by its square root (a congruence: still positive
        definite), the force block as it was: the null of the moments' contact test
        (:mod:`ccrobot.estimation.calling`). One scale for the whole block, not the two
        parts: a part measured at its lower clip on quiet free frames (the cables' at 1/16
        of the model's) leaves the test too little room for the tension errors' change the
        next free frames bring, and the test calls contacts where there are none."""
        if self.common == 1.0:
            return cov
        k = np.r_[1.0, 1.0, 1.0, np.full(3, math.sqrt(self.common))]
        return cov * np.outer(k, k)

    def measured(self, cov: np.ndarray, contact: bool = False) -> np.ndarray:
        """``cov`` (6, 6) [force then moment] with the moments as measured (``contact``: for
        a frame with a contact, :meth:`contact_scales`; else the no-contact frames' own, as
        the moments' contact test takes them: its null): the moments'
        block k_F (block - C_T) + k_T C_T (C_T the cables' part :meth:`observe` took last),
        the force-moment block min(k_T, sqrt(k_T)) of the model's (the force's covariance
        with the moments is the cables': the same tension errors, k_T of the model's in
        variance, move the axial force and the moments; the F/T's force and torque errors
        are independent with the sensor at the base origin), the force block as it was;
        ``cov`` itself at the model's scales (1, 1) or before any frame was observed. Where
        the force block is too narrow for that (not positive definite: a force variance
        measured below k_T of the model's), the force-moment block is mapped with the
        moments instead (the moments' block's Cholesky factor, new over old: a congruence)."""
        kF, kT = self.contact_scales() if contact else self.scales
        if (kF == 1.0 and kT == 1.0) or self._part is None:
            return cov
        CT = self._part
        old = cov[3:, 3:]
        new = kF * (old - CT) + kT * CT
        out = cov.copy()
        out[3:, 3:] = new
        out[:3, 3:] = cov[:3, 3:] * min(kT, math.sqrt(kT))
        out[3:, :3] = out[:3, 3:].T
        try:
            np.linalg.cholesky(out)
        except np.linalg.LinAlgError:
            G = np.linalg.cholesky(new) @ np.linalg.inv(np.linalg.cholesky(old))
            out[:3, 3:] = cov[:3, 3:] @ G.T
            out[3:, :3] = out[:3, 3:].T
        return out
