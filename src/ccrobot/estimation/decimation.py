"""How a recording's frames reach the contact estimator: one frame per estimate, or the mean
of every frame since the last estimate (decimation with averaging).

:meth:`FrameBlocks.observe` takes a frame between estimates: its inputs are checked
(:func:`~ccrobot.estimation.inputs.frame_inputs`) and summed (:class:`~ccrobot.estimation.
inputs.FrameBlock`: a few array additions, no solve). The next ``update(frame)`` adds its own
frame and estimates from the block's mean tensions, encoder travel and F/T wrench, with the
noise of a mean of that many frames (:meth:`ccrobot.estimation.NoiseModel.averaged`: the white
parts shrink by 1 / frames in variance, the slow parts do not).

* Time: the estimate carries the mean time of the frames in its mean, the block's centre
  ((n - 1) / 2 frames before its last frame when none was left out): the estimate describes
  the block's centre and is available at its last frame, (n - 1) / 2 frame periods later
  (4.5 ms at ``every=10`` on 1 kHz frames).
* A flagged frame (NaN, missing, stale, saturated or beyond the F/T range, an implausible
  tension) is left out of the mean (``dropped_frames`` counts them); when no frame of the
  block can be used, the estimate is flagged with the last frame's status and detail.
* The tare: until the estimator is tared every frame, observed or updated, goes to the tare
  window as ``update`` takes it (the tare reads its window in full); a block starts after
  the tare. ``reset()`` and ``set_tare()`` empty the block.
* A press's onset or release inside a block: the block's mean force is the mean of its
  frames' forces, as at its centre for a force linear in time.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

from ccrobot.estimation.inputs import frame_inputs
from ccrobot.estimation.result import ContactEstimate
from ccrobot.frames import Frame, Recording

__all__ = ["FrameBlocks"]


class FrameBlocks:
    """The frames between estimates and the session loop of the contact estimator (a mixin
    of :class:`~ccrobot.estimation.ContactEstimator`: it needs ``update(frame)``,
    ``tared``, ``noise``, ``max_age``, ``wrench_range`` and the ``_block`` that ``reset()``
    makes)."""

    def observe(self, frame: Frame) -> None:
        """Take a frame between estimates: its inputs join the mean the next ``update``
        estimates from (O(1): the checks and a few array additions, no solve). Before the
        tare the frame goes to the tare window instead (``update(frame)``, its estimate
        not kept). Never raises for a bad sample: a flagged frame is left out of the mean."""
        if not self.tared:
            self.update(frame)
            return
        self._block.add(frame_inputs(frame, self.max_age, self.wrench_range), frame.time)

    def _block_inputs(self, got, time: float):
        """(inputs, time, frames) of the block with this update's frame's ``got``
        (:func:`~ccrobot.estimation.inputs.frame_inputs`) at ``time`` added; the frame's own
        (got, time, 1) when no frame of the block can be used."""
        self._block.add(got, time)
        self.dropped_frames += self._block.dropped
        inputs, t, n = self._block.take()
        return (got, time, 1) if n == 0 else (inputs, t, n)

    def _noise_of(self, frames: int):
        """The noise model of an input that averages ``frames`` frames (kept per count)."""
        if frames == 1:
            return self.noise
        cache = self.__dict__.setdefault("_averaged_noise", {})
        base, nz = cache.get(frames, (None, None))
        if base is not self.noise:  # (a noise model assigned since: made anew)
            nz = self.noise.averaged(frames)
            cache[frames] = (self.noise, nz)
        return nz

    def run(
        self,
        recording: Recording,
        *,
        clock: str = "ft",
        progress: Callable[[int, int], None] | None = None,
        every: int = 1,
        average: bool | None = None,
    ) -> Iterator[ContactEstimate]:
        """Estimates for every ``every``-th frame of ``recording`` (one per sample of the
        ``clock`` stream); ValueError naming the streams a session lacks or a bad value.

        ``average`` (default: on when ``every`` > 1): each estimate is made from the mean of
        the ``every`` frames up to its own (the frames in between observed, module notes);
        False: from its own frame alone, the others only read for the tare (decimation
        without averaging)."""
        need = {"ft": ("wrench",), "gauges": ("tension",)}  # (encoders: optional)
        missing = [
            f"/{st}/{n}"
            for st, names in need.items()
            for n in names
            if st not in recording.streams or n not in recording[st].data
        ]
        if missing:
            raise ValueError(
                f"session lacks {', '.join(missing)}: the contact estimator "
                "needs the F/T wrench and the cable tensions (and uses the encoders)"
            )
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"every = {every!r}: must be an integer >= 1")
        if average is None:
            average = every > 1
        if not isinstance(average, bool):
            raise ValueError(f"average = {average!r}: must be True, False or None")
        n = recording[clock].time.size
        for k, frame in enumerate(recording.frames(clock=clock)):
            if k % every == 0:
                yield self.update(frame)
            elif average:
                self.observe(frame)
            elif not self.tared:
                self.update(frame)
            if progress is not None:
                progress(k + 1, n)
