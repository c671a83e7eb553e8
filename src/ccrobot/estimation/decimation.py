"""How a recording's frames reach the contact estimator: :class:`FrameBlocks`, the
``run(recording, every=n)`` loop of :class:`~ccrobot.estimation.ContactEstimator`."""

from __future__ import annotations

from collections.abc import Callable, Iterator

from ccrobot.estimation.result import ContactEstimate
from ccrobot.frames import Recording

__all__ = ["FrameBlocks"]


class FrameBlocks:
    """The session loop of the contact estimator (a mixin: it needs ``update(frame)`` and
    ``tared``)."""

    def run(
        self,
        recording: Recording,
        *,
        clock: str = "ft",
        progress: Callable[[int, int], None] | None = None,
        every: int = 1,
    ) -> Iterator[ContactEstimate]:
        """Estimates for every ``every``-th frame of ``recording`` (one per sample of the
        ``clock`` stream); ValueError naming the streams a session lacks."""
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
        n = recording[clock].time.size
        for k, frame in enumerate(recording.frames(clock=clock)):
            if not self.tared or k % every == 0:
                est = self.update(frame)
                if k % every == 0:
                    yield est
            if progress is not None:
                progress(k + 1, n)
