"""Beckhoff EL3164 analog input terminal: counts, volts and the per-channel status word.

The EL3164 is a 4-channel, single-ended 0...10 V input terminal with a 16-bit signed process
value. In the terminal's standard (non-extended) range, 0 V reads 0x0000 and +10 V reads
0x7FFF (32767); values outside the range are clipped to the range end and flagged in the
status word. Two terminals carry the eight gauge channels of the drive unit.

Status word bits used here (Beckhoff EL30xx/EL31xx process-data documentation, "Status word"
and "Input data" pages, index 0x60n0 subindices 01, 02, 03, 05, 07, 0F, 10):

=====  ==========  ===========================================================
bit    name        meaning
=====  ==========  ===========================================================
0      Underrange  value below the measuring range
1      Overrange   value above the measuring range
2-3    Limit 1     user limit monitoring: 0 off, 1 exceeded, 2 undershot
4-5    Limit 2     user limit monitoring: 0 off, 1 exceeded, 2 undershot
6      Error       process value invalid (wire break, over- or underrange)
14     TxPDO State 1 = process data of this TxPDO invalid
15     TxPDO Toggle toggled by the terminal each time the data are updated
=====  ==========  ===========================================================

Limit bits are user-configured thresholds, not faults, so they never invalidate a sample.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Process value at +10 V (0x7FFF).
COUNTS_FULL_SCALE = 0x7FFF
#: Voltage at the full-scale process value, V.
VOLTS_FULL_SCALE = 10.0

STATUS_UNDERRANGE = 1 << 0
STATUS_OVERRANGE = 1 << 1
STATUS_LIMIT1_MASK = 0b11 << 2
STATUS_LIMIT2_MASK = 0b11 << 4
STATUS_ERROR = 1 << 6
STATUS_TXPDO_STATE = 1 << 14
STATUS_TXPDO_TOGGLE = 1 << 15
#: Status bits that make a sample unusable.
STATUS_FAULT_MASK = STATUS_UNDERRANGE | STATUS_OVERRANGE | STATUS_ERROR | STATUS_TXPDO_STATE

# Per-sample quality flags used throughout ccrobot.sensing (bit mask, uint8).
FLAG_NAN = 1 << 0  #: counts missing (NaN in the file)
FLAG_SATURATED = 1 << 1  #: counts at 0x7FFF (full scale) or below 0
FLAG_UNDERRANGE = 1 << 2  #: status bit 0
FLAG_OVERRANGE = 1 << 3  #: status bit 1
FLAG_ERROR = 1 << 4  #: status bit 6
FLAG_INVALID_PDO = 1 << 5  #: status bit 14
FLAG_STALE = 1 << 6  #: toggle bit did not change since the previous sample
FLAG_NAMES = {
    FLAG_NAN: "nan",
    FLAG_SATURATED: "saturated",
    FLAG_UNDERRANGE: "underrange",
    FLAG_OVERRANGE: "overrange",
    FLAG_ERROR: "error",
    FLAG_INVALID_PDO: "invalid_pdo",
    FLAG_STALE: "stale",
}


def counts_from_voltage(voltage: ArrayLike) -> tuple[NDArray[np.int16], NDArray[np.uint16]]:
    """Digitise voltages the way the EL3164 does, with the status word per sample.

    Parameters
    ----------
    voltage : array_like, shape (n_samples, n_channels)
        Input voltage at the terminal, V. Samples run along axis 0 (the toggle bit alternates
        along it).

    Returns
    -------
    counts : ndarray of int16, shape (n_samples, n_channels)
        ``round(voltage / 10 V * 0x7FFF)`` clipped to ``[0, 0x7FFF]``.
    status : ndarray of uint16, shape (n_samples, n_channels)
        Underrange (bit 0) and Error (bit 6) below 0 V, Overrange (bit 1) and Error above
        10 V; TxPDO Toggle (bit 15) alternates from sample to sample.

    Examples
    --------
    >>> c, s = counts_from_voltage([[0.0, 5.0, 10.0, 11.0]])
    >>> c.tolist(), [hex(v) for v in s[0]]
    ([[0, 16384, 32767, 32767]], ['0x0', '0x0', '0x0', '0x42'])
    """
    v = np.asarray(voltage, dtype=float)
    if v.ndim != 2:
        raise ValueError(f"voltage must have shape (n_samples, n_channels), got {v.shape}")
    raw = np.rint(v / VOLTS_FULL_SCALE * COUNTS_FULL_SCALE)
    under = ~(raw >= 0.0)  # NaN counts as underrange (open input)
    over = raw > COUNTS_FULL_SCALE
    counts = np.clip(np.nan_to_num(raw, nan=0.0), 0, COUNTS_FULL_SCALE).astype(np.int16)
    status = np.zeros(v.shape, dtype=np.uint16)
    status[under] |= STATUS_UNDERRANGE | STATUS_ERROR
    status[over] |= STATUS_OVERRANGE | STATUS_ERROR
    toggle = (np.arange(v.shape[0]) % 2 == 1)[:, None]
    status = np.where(toggle, status | STATUS_TXPDO_TOGGLE, status).astype(np.uint16)
    return counts, status


def voltage_from_counts(counts: ArrayLike) -> NDArray[np.float64]:
    """Terminal voltage from process values, V (``counts * 10 V / 0x7FFF``), any shape."""
    return np.asarray(counts, dtype=float) * (VOLTS_FULL_SCALE / COUNTS_FULL_SCALE)


def flags_from_counts(
    counts: ArrayLike, status: ArrayLike | None = None, *, check_toggle: bool = True
) -> NDArray[np.uint8]:
    """Quality flags per sample and channel (bit mask of the ``FLAG_*`` constants).

    Parameters
    ----------
    counts : array_like, shape (n_samples, n_channels)
        Process values; NaN where a value is missing.
    status : array_like, shape (n_samples, n_channels), optional
        EL3164 status words. Without them only NaN and saturation are detected.
    check_toggle : bool
        Flag a sample as stale when its TxPDO Toggle bit equals the previous sample's. Only
        applied to channels whose toggle bit changes at least once (a recording that does
        not log the toggle keeps it at 0).

    Returns
    -------
    flags : ndarray of uint8, shape (n_samples, n_channels)
        0 where the sample is usable.
    """
    c = np.asarray(counts, dtype=float)
    if c.ndim != 2:
        raise ValueError(f"counts must have shape (n_samples, n_channels), got {c.shape}")
    flags = np.zeros(c.shape, dtype=np.uint8)
    nan = np.isnan(c)
    flags[nan] |= FLAG_NAN
    with np.errstate(invalid="ignore"):
        flags[(c >= COUNTS_FULL_SCALE) | (c < 0)] |= FLAG_SATURATED
    if status is None:
        return flags
    s = np.asarray(status)
    if s.shape != c.shape:
        raise ValueError(f"status shape {s.shape} does not match counts shape {c.shape}")
    s = s.astype(np.int64) & 0xFFFF
    flags[(s & STATUS_UNDERRANGE) != 0] |= FLAG_UNDERRANGE
    flags[(s & STATUS_OVERRANGE) != 0] |= FLAG_OVERRANGE
    flags[(s & STATUS_ERROR) != 0] |= FLAG_ERROR
    flags[(s & STATUS_TXPDO_STATE) != 0] |= FLAG_INVALID_PDO
    if check_toggle and s.shape[0] > 1:
        toggle = (s & STATUS_TXPDO_TOGGLE) != 0
        used = np.any(toggle != toggle[:1], axis=0)
        stale = np.zeros(s.shape, dtype=bool)
        stale[1:] = (toggle[1:] == toggle[:-1]) & used[None, :]
        flags[stale] |= FLAG_STALE
    return flags


def describe_flags(flags: int) -> str:
    """Comma-separated names of the flags set in one flag value, e.g. ``'saturated,error'``."""
    names = [name for bit, name in FLAG_NAMES.items() if int(flags) & bit]
    return ",".join(names) if names else "ok"
