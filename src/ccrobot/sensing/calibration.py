"""A fitted tension calibration and its versioned JSON file (weights and metadata, no pickle).

The file (``format: ccrobot.sensing.tension_calibration``, ``format_version: 1``) holds:

* ``n_channels``, ``n_brackets``, ``gauge_columns``, ``tension_columns``, ``bracket_cables``:
  which gauges feed which cables (see :mod:`ccrobot.sensing.channels`);
* ``input``: the model input is the EL3164 process value in volts (``counts * 10 V / 32767``)
  minus the session's zero offset (V);
* ``features``: the feature definition (:class:`~ccrobot.sensing.features.FeatureSpec`):
  ``play_widths_V``, ``creep_time_constants_s``, ``prefilter_cutoff_Hz``, ``names``;
* ``model``: ``kind``, ``activation``, ``hidden_layer_sizes`` and per bracket the input
  scaling (``input_mean_V``, ``input_scale_V``), ``poly_powers``, ``layers`` (``weights``
  n_in x n_out, ``biases``) and output scaling (``output_mean_N``, ``output_scale_N``);
* ``tare``: ``reference_V`` (gauge voltage at the known state that the model was trained
  with), ``known_state_tension_N`` (cable tensions at the known state), ``tare_duration_s``;
* ``sessions``: ids used for ``train``, ``validation`` and ``test``;
* ``selection`` (candidate models and their validation errors) and ``metrics`` (held-out);
* ``checksum``: ``sha256`` over the canonical JSON (sorted keys, no spaces) of the keys in
  ``over`` (:data:`CHECKSUM_KEYS`: everything that determines the tensions, not the
  free-form ``sessions``, ``selection``, ``metrics``, ``provenance``).

Loading refuses unknown keys, a file over :data:`MAX_CALIBRATION_BYTES`, a missing or wrong
checksum, output scales outside (0, 1000] N and negative known-state tensions.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ccrobot.files import check_regular_file, write_text
from ccrobot.sensing.channels import ChannelLayout
from ccrobot.sensing.el3164 import COUNTS_FULL_SCALE, VOLTS_FULL_SCALE
from ccrobot.sensing.features import FeatureSpec
from ccrobot.sensing.network import ACTIVATIONS, Network

FORMAT_NAME = "ccrobot.sensing.tension_calibration"
#: Version of the calibration file layout written and read by this module.
FORMAT_VERSION = 1
MODEL_KINDS = ("linear", "poly3", "linear_hyst", "quad_hyst", "mlp")
#: The candidates a fit compares by default (``quad_hyst`` on request: docs/sensing.md).
DEFAULT_CANDIDATES = ("linear", "poly3", "linear_hyst", "mlp")


#: Largest calibration file read, bytes (an 8-channel MLP calibration is ~100 kB).
MAX_CALIBRATION_BYTES = 16 * 2**20
#: Bound on tensions a calibration may state or produce as its scale, N (the drive's cables
#: carry tens of newtons; a kilonewton is a unit slip or a tampered file).
MAX_TENSION_N = 1000.0
#: The parts of the document that determine the tensions; the checksum covers exactly these.
CHECKSUM_KEYS = (
    "format", "format_version", "n_channels", "n_brackets", "gauge_columns",
    "tension_columns", "bracket_cables", "input", "output", "features", "model", "tare",
    "sample_rate_Hz",
)  # fmt: skip
_TOP_KEYS = (*CHECKSUM_KEYS, "sessions", "selection", "metrics", "provenance", "checksum")


def _first_bad(a: NDArray, bad: NDArray) -> str:
    """'; first at index i: v (k of n)' for the True entries of ``bad`` (never the array)."""
    idx = np.argwhere(bad)
    if idx.size == 0:
        return ""
    i = tuple(int(k) for k in idx[0])
    where = i[0] if len(i) == 1 else i
    return f"; first at index {where}: {a[i].item()!r} ({len(idx)} of {a.size} values)"


def _check_tension_range(name: str, a: NDArray) -> None:
    bad = (a < 0) | (a > MAX_TENSION_N)
    if np.any(bad):
        raise ValueError(
            f"{name} must lie in [0, {MAX_TENSION_N:g}] N (a cable cannot push)"
            + _first_bad(a, bad)
        )


def checksum_of(doc: dict[str, Any]) -> str:
    """SHA-256 (hex) over the canonical JSON of the ``CHECKSUM_KEYS`` part of ``doc``."""
    import hashlib

    part = {k: doc.get(k) for k in CHECKSUM_KEYS}
    text = json.dumps(part, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True, eq=False)
class Calibration:
    """A fitted mapping from gauge counts to cable tensions.

    Parameters
    ----------
    layout : ChannelLayout
    features : FeatureSpec
    network : Network
    model_kind : str
        One of ``MODEL_KINDS``.
    tare_reference : ndarray, shape (n_channels,)
        Gauge voltage at the known state in the (aligned) training sessions, V.
    known_state_tension : ndarray, shape (n_channels,)
        Cable tensions at the known state, N, ascending cable order.
    tare_duration : float
        Length of the rest window at the start of a session, s.
    sample_rate : float
        Sample rate of the training data, Hz.
    sessions : dict of str to tuple of str
        Session ids under ``train``, ``validation`` and ``test``.
    selection, metrics, provenance : dict
        Model comparison, held-out metrics, and where it came from (JSON-compatible).
    """

    layout: ChannelLayout
    features: FeatureSpec
    network: Network
    model_kind: str
    tare_reference: NDArray[np.float64]
    known_state_tension: NDArray[np.float64]
    tare_duration: float
    sample_rate: float
    sessions: dict[str, tuple[str, ...]] = field(default_factory=dict)
    selection: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n_ch = self.layout.n_channels
        for name in ("tare_reference", "known_state_tension"):
            a = np.array(getattr(self, name), dtype=float)
            if a.shape != (n_ch,) or not np.all(np.isfinite(a)):
                raise ValueError(
                    f"Calibration.{name} must be {n_ch} finite numbers, got shape {a.shape}"
                    + _first_bad(a, ~np.isfinite(a))
                )
            if name == "known_state_tension":
                _check_tension_range("Calibration.known_state_tension", a)
            a.flags.writeable = False
            object.__setattr__(self, name, a)
        if self.model_kind not in MODEL_KINDS:
            raise ValueError(
                f"Calibration.model_kind must be one of {MODEL_KINDS}, got {self.model_kind!r}"
            )
        if self.network.n_brackets != self.layout.n_brackets:
            raise ValueError(
                f"Calibration: network has {self.network.n_brackets} brackets, layout has "
                f"{self.layout.n_brackets}"
            )
        if self.network.n_features != self.features.n_features:
            raise ValueError(
                f"Calibration: network takes {self.network.n_features} features, the feature "
                f"spec defines {self.features.n_features}"
            )
        for name in ("tare_duration", "sample_rate"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"Calibration.{name} must be > 0, got {v!r}")
        object.__setattr__(self, "sessions", {k: tuple(v) for k, v in dict(self.sessions).items()})

    @property
    def n_channels(self) -> int:
        return self.layout.n_channels


def to_jsonable(obj: Any) -> Any:
    """``obj`` with numpy arrays and scalars turned into lists and Python numbers (NaN -> None)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.integer | np.bool_):
        return obj.item()
    if isinstance(obj, float | np.floating):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def calibration_to_dict(cal: Calibration) -> dict[str, Any]:
    """The JSON document of a calibration (plain lists, floats and strings)."""
    net = cal.network
    layout = cal.layout
    brackets = []
    for b in range(net.n_brackets):
        brackets.append(
            {
                "gauges": [f"gauge{g + 1}" for g in layout.bracket_gauges[b]],
                "cables": [f"C{c}" for c in layout.bracket_cables[b]],
                "input_mean_V": net.input_mean[b],
                "input_scale_V": net.input_scale[b],
                "poly_powers": net.powers,
                "layers": [
                    {"weights": w[b], "biases": bias[b]}
                    for w, bias in zip(net.weights, net.biases, strict=True)
                ],
                "output_mean_N": net.output_mean[b],
                "output_scale_N": net.output_scale[b],
            }
        )
    doc = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "n_channels": layout.n_channels,
        "n_brackets": layout.n_brackets,
        "gauge_columns": list(layout.gauge_columns),
        "tension_columns": [f"tension_C{c}_N" for c in layout.cables],
        "bracket_cables": [list(p) for p in layout.bracket_cables],
        "input": {
            "quantity": "EL3164 process value in volts minus the session zero offset",
            "conversion": f"volts = counts * {VOLTS_FULL_SCALE} V / {COUNTS_FULL_SCALE}",
            "units": "V",
        },
        "output": {"quantity": "cable tension, ascending cable number", "units": "N"},
        "features": {
            "play_widths_V": list(cal.features.play_widths),
            "creep_time_constants_s": list(cal.features.creep_time_constants),
            "prefilter_cutoff_Hz": cal.features.prefilter_cutoff,
            "dahl_closures_V": list(cal.features.dahl_closures),
            "dahl_deadband_V": cal.features.dahl_deadband,
            "names": cal.features.names(),
            "definition": "see ccrobot.sensing.features (per bracket: zeroed signals, play "
            "operator outputs, signal minus moving average, Dahl operators)",
        },
        "model": {
            "kind": cal.model_kind,
            "activation": net.activation,
            "hidden_layer_sizes": list(net.hidden_sizes),
            "formula": "z=(f-input_mean)/input_scale; z=prod(z**poly_powers); hidden: "
            "z=act(z@W+b); last: y=z@W+b; tension=y*output_scale+output_mean",
            "brackets": brackets,
        },
        "tare": {
            "reference_V": cal.tare_reference,
            "known_state_tension_N": cal.known_state_tension,
            "tare_duration_s": cal.tare_duration,
        },
        "sample_rate_Hz": cal.sample_rate,
        "sessions": {k: list(v) for k, v in cal.sessions.items()},
        "selection": cal.selection,
        "metrics": cal.metrics,
        "provenance": cal.provenance,
    }
    doc = to_jsonable(doc)
    doc["checksum"] = {"sha256": checksum_of(doc), "over": list(CHECKSUM_KEYS)}
    return doc


def save_calibration(cal: Calibration, path: str | Path) -> Path:
    """Write the calibration as JSON (atomically, with its checksum); returns the path."""
    return write_text(path, json.dumps(calibration_to_dict(cal), indent=1) + "\n")


def _get(doc: dict, key: str, where: str) -> Any:
    if key not in doc:
        raise ValueError(f"{where}: missing key {key!r}")
    return doc[key]


def _no_unknown(d: Any, allowed: tuple[str, ...], where: str) -> None:
    if not isinstance(d, dict):
        raise ValueError(f"{where}: must be a JSON object, got {type(d).__name__}")
    unknown = [k for k in d if k not in allowed]
    if unknown:
        raise ValueError(
            f"{where}: unknown key(s) {unknown} (allowed: {', '.join(allowed)}); a misspelt or "
            "foreign field is refused rather than ignored"
        )


def _check_checksum(doc: dict[str, Any], source: str) -> None:
    ck = doc.get("checksum")
    if not isinstance(ck, dict) or not isinstance(ck.get("sha256"), str):
        raise ValueError(
            f"{source}: no checksum (key checksum.sha256): refused; a calibration written by "
            "ccrobot always has one (refit it with `ccrobot calibrate fit`)"
        )
    if list(ck.get("over", CHECKSUM_KEYS)) != list(CHECKSUM_KEYS) or set(ck) - {"sha256", "over"}:
        raise ValueError(f"{source}: checksum must be {{sha256, over: {list(CHECKSUM_KEYS)}}}")
    want = checksum_of(doc)
    if ck["sha256"] != want:
        raise ValueError(
            f"{source}: checksum mismatch (file says {ck['sha256'][:12]}..., the content gives "
            f"{want[:12]}...): the weights, scales, tare or feature definition were changed "
            "after fitting; refusing the file"
        )


def calibration_from_dict(doc: dict[str, Any], *, source: str = "<dict>") -> Calibration:
    """Rebuild and validate a calibration from its JSON document."""
    if not isinstance(doc, dict) or doc.get("format") != FORMAT_NAME:
        raise ValueError(f"{source}: not a ccrobot tension calibration (format != {FORMAT_NAME!r})")
    version = doc.get("format_version")
    if version != FORMAT_VERSION:
        raise ValueError(
            f"{source}: calibration format_version {version!r} is not supported; this "
            f"ccrobot reads format_version {FORMAT_VERSION}"
        )
    _no_unknown(doc, _TOP_KEYS, source)
    n_ch = _get(doc, "n_channels", source)
    if n_ch not in (2, 4, 6, 8):
        raise ValueError(f"{source}: n_channels must be 2, 4, 6 or 8, got {n_ch!r}")
    layout = ChannelLayout(n_ch // 2)
    if _get(doc, "n_brackets", source) != layout.n_brackets:
        raise ValueError(f"{source}: n_brackets {doc['n_brackets']} != n_channels / 2")
    if list(_get(doc, "gauge_columns", source)) != list(layout.gauge_columns):
        raise ValueError(f"{source}: gauge_columns {doc['gauge_columns']} do not match n_channels")
    if list(_get(doc, "tension_columns", source)) != [f"tension_C{c}_N" for c in layout.cables]:
        raise ValueError(f"{source}: tension_columns do not match n_channels {n_ch}")
    if [list(p) for p in _get(doc, "bracket_cables", source)] != [
        list(p) for p in layout.bracket_cables
    ]:
        raise ValueError(f"{source}: bracket_cables do not match n_channels {n_ch}")
    for key in ("input", "output"):
        if not isinstance(_get(doc, key, source), dict):
            raise ValueError(f"{source}: {key} must be an object")
        _no_unknown(doc[key], ("quantity", "conversion", "units"), f"{source}: {key}")
    if doc["input"].get("units") != "V" or doc["output"].get("units") != "N":
        raise ValueError(f"{source}: input.units must be 'V' and output.units 'N'")
    feat = _get(doc, "features", source)
    _no_unknown(
        feat,
        ("play_widths_V", "creep_time_constants_s", "prefilter_cutoff_Hz", "dahl_closures_V",
         "dahl_deadband_V", "names", "definition"),
        f"{source}: features",
    )  # fmt: skip
    spec = FeatureSpec(
        play_widths=tuple(_get(feat, "play_widths_V", source + ": features")),
        creep_time_constants=tuple(_get(feat, "creep_time_constants_s", source + ": features")),
        prefilter_cutoff=float(_get(feat, "prefilter_cutoff_Hz", source + ": features")),
        dahl_closures=tuple(feat.get("dahl_closures_V", ())),  # absent in files before them
        dahl_deadband=float(feat.get("dahl_deadband_V", FeatureSpec.dahl_deadband)),
    )
    if "names" in feat and list(feat["names"]) != list(spec.names()):
        raise ValueError(f"{source}: features.names do not match the feature definition")
    model = _get(doc, "model", source)
    _no_unknown(
        model,
        ("kind", "activation", "hidden_layer_sizes", "formula", "brackets"),
        f"{source}: model",
    )
    kind = _get(model, "kind", source + ": model")
    activation = _get(model, "activation", source + ": model")
    if activation not in ACTIVATIONS:
        raise ValueError(
            f"{source}: model.activation must be one of {ACTIVATIONS}, got {activation!r}"
        )
    brackets = _get(model, "brackets", source + ": model")
    if len(brackets) != layout.n_brackets:
        raise ValueError(
            f"{source}: model has {len(brackets)} brackets, n_channels {n_ch} needs "
            f"{layout.n_brackets}"
        )
    bracket_keys = ("gauges", "cables", "input_mean_V", "input_scale_V", "poly_powers",
                    "layers", "output_mean_N", "output_scale_N")  # fmt: skip
    for b, entry in enumerate(brackets):
        if not isinstance(entry, dict):
            raise ValueError(f"{source}: model.brackets[{b}] must be an object")
        _no_unknown(entry, bracket_keys, f"{source}: model.brackets[{b}]")
        for i, layer in enumerate(entry.get("layers", [])):
            if not isinstance(layer, dict):
                raise ValueError(f"{source}: model.brackets[{b}].layers[{i}] must be an object")
            _no_unknown(layer, ("weights", "biases"), f"{source}: model.brackets[{b}].layers[{i}]")
    try:
        n_layers = len(brackets[0]["layers"])
        if any(len(b["layers"]) != n_layers for b in brackets):
            raise ValueError(f"{source}: all brackets must have {n_layers} layers")
        net = Network(
            input_mean=np.array([b["input_mean_V"] for b in brackets], dtype=float),
            input_scale=np.array([b["input_scale_V"] for b in brackets], dtype=float),
            powers=np.array(brackets[0]["poly_powers"], dtype=np.int64),
            weights=tuple(
                np.array([b["layers"][i]["weights"] for b in brackets], dtype=float)
                for i in range(n_layers)
            ),
            biases=tuple(
                np.array([b["layers"][i]["biases"] for b in brackets], dtype=float)
                for i in range(n_layers)
            ),
            activation=activation,
            output_mean=np.array([b["output_mean_N"] for b in brackets], dtype=float),
            output_scale=np.array([b["output_scale_N"] for b in brackets], dtype=float),
        )
        if any(not np.array_equal(b["poly_powers"], brackets[0]["poly_powers"]) for b in brackets):
            raise ValueError(f"{source}: all brackets must share poly_powers")
    except KeyError as exc:
        raise ValueError(f"{source}: model bracket entry lacks key {exc}") from exc
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: invalid model weights: {exc}") from exc
    if list(model.get("hidden_layer_sizes", net.hidden_sizes)) != list(net.hidden_sizes):
        raise ValueError(
            f"{source}: model.hidden_layer_sizes {model['hidden_layer_sizes']} do not match the "
            f"layers ({list(net.hidden_sizes)})"
        )
    for name, a in (("output_scale_N", net.output_scale), ("output_mean_N", net.output_mean)):
        lo = 0.0 if name == "output_scale_N" else -MAX_TENSION_N
        bad = ~((a > lo) & (a <= MAX_TENSION_N)) if lo == 0.0 else np.abs(a) > MAX_TENSION_N
        if np.any(bad):
            raise ValueError(
                f"{source}: model.brackets[].{name} must lie in ({lo:g}, {MAX_TENSION_N:g}] N"
                + _first_bad(a, bad)
            )
    tare = _get(doc, "tare", source)
    _no_unknown(tare, ("reference_V", "known_state_tension_N", "tare_duration_s"), f"{source}: tare")
    sessions = doc.get("sessions", {})
    cal = Calibration(
        layout=layout,
        features=spec,
        network=net,
        model_kind=kind,
        tare_reference=np.array(_get(tare, "reference_V", source + ": tare"), dtype=float),
        known_state_tension=np.array(
            _get(tare, "known_state_tension_N", source + ": tare"), dtype=float
        ),
        tare_duration=float(_get(tare, "tare_duration_s", source + ": tare")),
        sample_rate=float(_get(doc, "sample_rate_Hz", source)),
        sessions={k: tuple(v) for k, v in sessions.items()},
        selection=doc.get("selection", {}),
        metrics=doc.get("metrics", {}),
        provenance=doc.get("provenance", {}),
    )
    _check_checksum(doc, source)  # last: a structural error is the clearer message
    return cal


def load_calibration(path: str | Path) -> Calibration:
    """Read and validate a calibration JSON file.

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If it is not a regular file of at most ``MAX_CALIBRATION_BYTES``, not valid JSON, not a
        calibration, another format_version, has an unknown key, is inconsistent, or its
        checksum does not match (a weight, scale or tare edited after fitting).
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"calibration file not found: {path}")
    check_regular_file(path, max_bytes=MAX_CALIBRATION_BYTES, what="calibration file")
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from exc
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text (UTF-8 JSON) file ({exc.reason})") from None
    return calibration_from_dict(doc, source=str(path))
