"""Which gauge channel sits on which bracket, and which cables load that bracket.

The drive unit has four motors, each on its own bracket, each driving one docking capstan that
carries an antagonistic cable pair: capstan k (k = 1..4) winds cable C_k on its upper post and
C_{k+4} on its lower post. Each bracket carries two gauges, one per lateral face:

=========  =====================  ==========================
bracket k  gauge channels         cables (tension columns)
=========  =====================  ==========================
1          gauge1 (+y face), 2    C1 (upper post), C5 (lower)
2          gauge3, gauge4         C2, C6
3          gauge5, gauge6         C3, C7
4          gauge7, gauge8         C4, C8
=========  =====================  ==========================

A rig that calibrates fewer brackets records the first ``n_brackets`` of them; tensions are
always listed in ascending cable number (C1..C8 for the full unit).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Number of motor brackets (capstans) on the drive unit.
N_BRACKETS_MAX = 4


@dataclass(frozen=True)
class ChannelLayout:
    """Gauge channels and cables of ``n_brackets`` brackets.

    Parameters
    ----------
    n_brackets : int
        Number of brackets recorded, 1..4; there are ``2 * n_brackets`` gauge channels and as
        many cables.
    """

    n_brackets: int = N_BRACKETS_MAX

    def __post_init__(self) -> None:
        if not isinstance(self.n_brackets, int) or not 1 <= self.n_brackets <= N_BRACKETS_MAX:
            raise ValueError(
                f"n_brackets must be an integer in 1..{N_BRACKETS_MAX}, got {self.n_brackets!r}"
            )

    @property
    def n_channels(self) -> int:
        """Number of gauge channels (= number of cables)."""
        return 2 * self.n_brackets

    @property
    def cables(self) -> tuple[int, ...]:
        """Cable numbers in tension-array order (ascending), e.g. (1, 2, ..., 8)."""
        return tuple(sorted(c for pair in self.bracket_cables for c in pair))

    @property
    def bracket_cables(self) -> tuple[tuple[int, int], ...]:
        """(upper-post cable, lower-post cable) of each bracket, e.g. ((1, 5), (2, 6), ...)."""
        return tuple((k + 1, k + 1 + N_BRACKETS_MAX) for k in range(self.n_brackets))

    @property
    def bracket_gauges(self) -> tuple[tuple[int, int], ...]:
        """0-based gauge channel indices of each bracket, e.g. ((0, 1), (2, 3), ...)."""
        return tuple((2 * k, 2 * k + 1) for k in range(self.n_brackets))

    @property
    def bracket_tension_index(self) -> tuple[tuple[int, int], ...]:
        """0-based positions in the tension array of each bracket's (upper, lower) cable."""
        order = self.cables
        return tuple((order.index(a), order.index(b)) for a, b in self.bracket_cables)

    @property
    def gauge_columns(self) -> tuple[str, ...]:
        """CSV/HDF5 column names of the gauge counts: gauge1_counts, ..."""
        return tuple(f"gauge{i + 1}_counts" for i in range(self.n_channels))

    @property
    def status_columns(self) -> tuple[str, ...]:
        """Column names of the EL3164 status words: gauge1_status, ..."""
        return tuple(f"gauge{i + 1}_status" for i in range(self.n_channels))

    @property
    def tension_ref_columns(self) -> tuple[str, ...]:
        """Column names of the reference tensions: tension_ref_C1_N, ..."""
        return tuple(f"tension_ref_C{c}_N" for c in self.cables)

    @property
    def tension_true_columns(self) -> tuple[str, ...]:
        """Column names of the simulator's true tensions (simulated files only)."""
        return tuple(f"tension_true_C{c}_N" for c in self.cables)


def layout_from_n_channels(n_channels: int) -> ChannelLayout:
    """The layout with ``n_channels`` gauge channels (2, 4, 6 or 8)."""
    if n_channels not in (2, 4, 6, 8):
        raise ValueError(f"number of gauge channels must be 2, 4, 6 or 8, got {n_channels}")
    return ChannelLayout(n_channels // 2)
