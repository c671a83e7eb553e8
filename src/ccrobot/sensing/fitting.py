"""Fit a tension calibration from sessions: split by session, compare models, keep the one
the data support, score it on held-out sessions.

Method
------
1. **Split by session, never by sample.** Test sessions are held out entirely (default: the
   last third of the sorted session ids); one more session (default: the last remaining)
   is the validation session for model selection.
2. **Align the zeros.** Each training session's gauge voltages are shifted so that their
   mean over the session's rest window (:func:`ccrobot.sensing.drift.tare_window`) equals
   the mean over all training sessions (``tare_reference_V``): the session-to-session zero
   offset is removed before fitting, as the tare removes it at run time.
3. **Candidates**, in order of complexity, each one model per bracket (2 gauges -> 2 cables):
   ``linear`` (zeroed signals), ``poly3`` (cubic polynomial of the zeroed signals),
   ``linear_hyst`` (linear on signals plus hysteresis and creep features), ``quad_hyst``
   (the same plus the square of each zeroed signal: the gauge's quadratic nonlinearity,
   inverted to second order; on request) and ``mlp``
   (scikit-learn ``MLPRegressor`` on the same features; tanh, L-BFGS). Inputs and outputs
   are standardised. Training uses every ``decimation``-th sample (features are computed at
   the full rate first).
4. **Selection.** Each candidate is scored on the validation session(s) exactly as it will
   be used (tare at the start, mean absolute error over 0-9.5 N); the simplest candidate
   within ``selection_tolerance`` (relative) of the best is kept and refitted on training +
   validation sessions.
5. **Held-out metrics** on the test sessions with each drift mode (none, tare, track).
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ccrobot.extras import require
from ccrobot.sensing.calibration import DEFAULT_CANDIDATES, MODEL_KINDS, Calibration
from ccrobot.sensing.channels import ChannelLayout
from ccrobot.sensing.drift import DRIFT_MODES, ZeroTrackingParams, apply_calibration, tare_window
from ccrobot.sensing.el3164 import flags_from_counts, voltage_from_counts
from ccrobot.sensing.features import FeatureSpec, features_from_volts
from ccrobot.sensing.least_squares import LinearPipeline
from ccrobot.sensing.metrics import PAPER_RANGE_MAX, error_metrics, pooled_metrics
from ccrobot.sensing.network import Network
from ccrobot.sensing.sessions import Session


@dataclass(frozen=True)
class FitOptions:
    """How to fit and select a calibration.

    Parameters
    ----------
    test_sessions, validation_sessions : tuple of str, optional
        Session ids to hold out; defaults in the module docstring.
    candidates : tuple of str
        Model kinds to compare, from ``MODEL_KINDS``.
    features : FeatureSpec
        Features of the ``linear_hyst``, ``quad_hyst`` and ``mlp`` candidates.
    hidden_layer_sizes : tuple of int
        MLP hidden layers.
    activation : str
        MLP activation, ``tanh`` or ``relu``.
    alpha : float
        MLP L2 penalty.
    max_iter : int
        MLP L-BFGS iterations.
    decimation : int
        Keep every n-th sample for training.
    tare_duration : float
        Rest window at the start of a session, s (used when no known-state column exists).
    selection_tolerance : float
        Relative margin within which a simpler model is preferred.
    seed : int
        Seed of the MLP initialisation.
    """

    test_sessions: tuple[str, ...] | None = None
    validation_sessions: tuple[str, ...] | None = None
    candidates: tuple[str, ...] = DEFAULT_CANDIDATES
    features: FeatureSpec = FeatureSpec()
    hidden_layer_sizes: tuple[int, ...] = (16, 16)
    activation: str = "tanh"
    alpha: float = 1.0e-4
    max_iter: int = 300
    decimation: int = 20
    tare_duration: float = 2.0
    selection_tolerance: float = 0.05
    seed: int = 0

    def __post_init__(self) -> None:
        unknown = [c for c in self.candidates if c not in MODEL_KINDS]
        if not self.candidates or unknown:
            raise ValueError(
                f"FitOptions.candidates must be from {MODEL_KINDS}, got {self.candidates}"
            )
        if self.activation not in ("tanh", "relu"):
            raise ValueError(
                f"FitOptions.activation must be 'tanh' or 'relu', got {self.activation!r}"
            )
        if not self.hidden_layer_sizes or min(self.hidden_layer_sizes) < 1:
            raise ValueError(
                f"FitOptions.hidden_layer_sizes must be positive, got {self.hidden_layer_sizes}"
            )
        for name in ("max_iter", "decimation"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1:
                raise ValueError(f"FitOptions.{name} must be an integer >= 1, got {v!r}")
        for name in ("alpha", "tare_duration", "selection_tolerance"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"FitOptions.{name} must be >= 0, got {v!r}")


@dataclass(frozen=True, eq=False)
class BracketFit:
    """The fitted model of one bracket (scikit-learn's, or :class:`LinearPipeline` for the
    linear kinds), with its output scaling.

    ``predict_tension(X)`` is the fitted model's own ``predict`` un-standardised to newtons:
    the oracle that the exported network is tested against.
    """

    pipeline: Any
    output_mean: NDArray[np.float64]
    output_scale: NDArray[np.float64]

    def predict_tension(self, features: NDArray) -> NDArray[np.float64]:
        """(upper, lower) tension, N, shape (n, 2), from features of shape (n, n_features)."""
        return self.pipeline.predict(features) * self.output_scale + self.output_mean


@dataclass(frozen=True, eq=False)
class FitResult:
    """Result of :func:`fit_calibration`.

    Parameters
    ----------
    calibration : Calibration
        The selected, refitted calibration (with held-out metrics in ``metrics``).
    bracket_fits : tuple of BracketFit
        Its scikit-learn models, per bracket.
    test_predictions : dict of str to dict of str to ndarray
        ``{mode: {session_id: tension (n, n_channels)}}`` on the test sessions, N.
    """

    calibration: Calibration
    bracket_fits: tuple[BracketFit, ...]
    test_predictions: dict[str, dict[str, NDArray[np.float64]]] = field(default_factory=dict)


def _resolve_ids(chosen, ids: list[str], name: str) -> tuple[str, ...] | None:
    """Session ids as given, or by number: ``4`` or ``04`` is the one id that ends in that
    number (``session04``)."""
    if not chosen:
        return None
    out = []
    for s in chosen:
        s = str(s).strip()
        if s not in ids and s.isdigit():
            hits = [i for i in ids if re.fullmatch(rf"\D*0*{int(s)}", i)]
            s = hits[0] if len(hits) == 1 else s
        if s not in ids:
            raise ValueError(
                f"{name} session {s!r} is not among the sessions {ids}: give an id as listed "
                f"or its number (4 for session04)"
            )
        out.append(s)
    return tuple(out)


def split_sessions(
    ids: list[str],
    test: tuple[str, ...] | None = None,
    validation: tuple[str, ...] | None = None,
) -> dict[str, tuple[str, ...]]:
    """Train / validation / test session ids (defaults in the module docstring)."""
    ids = sorted(ids)
    if len(ids) < 3:
        raise ValueError(
            f"need at least 3 sessions to split by session (train, validation, test), got {len(ids)}"
        )
    test = _resolve_ids(test, ids, "test")
    validation = _resolve_ids(validation, ids, "validation")
    test = tuple(test) if test else tuple(ids[-math.ceil(len(ids) / 3) :])
    rest = [s for s in ids if s not in test]
    validation = tuple(validation) if validation else tuple(rest[-1:])
    if set(validation) & set(test):
        raise ValueError(
            f"sessions {sorted(set(validation) & set(test))} are both validation and test"
        )
    train = tuple(s for s in rest if s not in validation)
    if not train:
        raise ValueError("no training sessions left after the validation and test split")
    return {"train": train, "validation": validation, "test": test}


def _usable(session: Session) -> NDArray[np.bool_]:
    return flags_from_counts(session.counts, session.status) == 0


def _rest_mean(session: Session, tare_duration: float) -> NDArray[np.float64]:
    valid = _usable(session)
    mask = tare_window(session, tare_duration) & np.all(valid, axis=1)
    if not mask.any():
        raise ValueError(f"session {session.session_id!r}: no usable samples in the rest window")
    return voltage_from_counts(session.counts[mask]).mean(axis=0)


def _known_tension(sessions: list[Session], tare_duration: float) -> NDArray[np.float64]:
    parts = []
    for s in sessions:
        mask = tare_window(s, tare_duration)
        if s.known_state is not None:
            mask = mask | s.known_state
        parts.append(s.tension_ref[mask])
    ref = np.concatenate(parts)
    if not np.all(np.any(np.isfinite(ref), axis=0)):
        raise ValueError("no reference tension at the known state for some cable")
    return np.nanmean(ref, axis=0)


def _training_data(
    sessions: list[Session], spec: FeatureSpec, reference: NDArray, opts: FitOptions
) -> tuple[NDArray, NDArray]:
    """Stacked features (m, n_b, n_f) and reference tensions (m, n_ch) of usable samples."""
    xs, ys = [], []
    for s in sessions:
        valid = _usable(s)
        shift = _rest_mean(s, opts.tare_duration) - reference
        feats = features_from_volts(spec, voltage_from_counts(s.counts), s.time, shift, valid)
        keep = np.all(valid, axis=1) & np.all(np.isfinite(s.tension_ref), axis=1)
        keep[np.arange(s.n_samples) % opts.decimation != 0] = False
        xs.append(feats[keep])
        ys.append(s.tension_ref[keep])
    return np.concatenate(xs), np.concatenate(ys)


def _fit_bracket(kind: str, x: NDArray, y: NDArray, opts: FitOptions) -> BracketFit:
    y_mean = y.mean(axis=0)
    y_scale = y.std(axis=0)
    y_scale = np.where(y_scale > 0, y_scale, 1.0)
    target = (y - y_mean) / y_scale
    if kind in ("linear", "linear_hyst", "quad_hyst"):  # numpy and scipy: no extra needed
        powers = quadratic_signal_powers(x.shape[1]) if kind == "quad_hyst" else None
        pipe = LinearPipeline(powers).fit(x, target)
        return BracketFit(pipeline=pipe, output_mean=y_mean, output_scale=y_scale)
    require("sklearn", "fit", f"the {kind} calibration fit")
    from sklearn.linear_model import Ridge
    from sklearn.neural_network import MLPRegressor
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import PolynomialFeatures, StandardScaler

    if kind == "poly3":
        steps = [
            ("scale", StandardScaler()),
            ("poly", PolynomialFeatures(3, include_bias=False)),
            ("model", Ridge(alpha=1e-6)),
        ]
    else:
        mlp = MLPRegressor(
            hidden_layer_sizes=opts.hidden_layer_sizes,
            activation=opts.activation,
            solver="lbfgs",
            alpha=opts.alpha,
            max_iter=opts.max_iter,
            tol=1e-9,
            random_state=opts.seed,
        )
        steps = [("scale", StandardScaler()), ("model", mlp)]
    import warnings

    from sklearn.exceptions import ConvergenceWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # max_iter is the budget
        pipe = Pipeline(steps).fit(x, target)
    return BracketFit(pipeline=pipe, output_mean=y_mean, output_scale=y_scale)


def quadratic_signal_powers(n_features: int) -> NDArray[np.int64]:
    """Terms of the ``quad_hyst`` model, (n_features + 2, n_features): every feature, then the
    square of each of the two zeroed gauge signals (features 0 and 1, standardised).

    Why: a gauge reads ``e = l (1 + k l / e_fs)`` of its linear strain ``l`` (the bracket's
    quadratic nonlinearity, docs/sensing.md), so ``l = e - k e^2 / e_fs + O(k^2)``: the
    tensions, linear in ``l``, are linear in each gauge's signal and its square."""
    if n_features < 2:
        raise ValueError(f"n_features = {n_features}: need the two gauge signals")
    sq = np.zeros((2, n_features), dtype=np.int64)
    sq[0, 0] = sq[1, 1] = 2
    return np.vstack([np.eye(n_features, dtype=np.int64), sq])


def network_from_fits(fits: list[BracketFit], n_features: int, activation: str) -> Network:
    """Export fitted scikit-learn pipelines (one per bracket) as a :class:`Network`."""
    means, scales, weights, biases = [], [], [], []
    powers = np.eye(n_features, dtype=np.int64)
    act = "identity"
    for fit in fits:
        pipe = fit.pipeline
        scaler = pipe.named_steps["scale"]
        means.append(scaler.mean_)
        scales.append(scaler.scale_)
        model = pipe.named_steps["model"]
        if "poly" in pipe.named_steps:
            powers = pipe.named_steps["poly"].powers_.astype(np.int64)
        if hasattr(model, "coefs_"):
            weights.append(list(model.coefs_))
            biases.append(list(model.intercepts_))
            act = activation
        else:
            weights.append([np.asarray(model.coef_).T])
            biases.append([np.asarray(model.intercept_)])
    n_layers = len(weights[0])
    return Network(
        input_mean=np.array(means),
        input_scale=np.array(scales),
        powers=powers,
        weights=tuple(np.array([w[i] for w in weights]) for i in range(n_layers)),
        biases=tuple(np.array([b[i] for b in biases]) for i in range(n_layers)),
        activation=act,
        output_mean=np.array([f.output_mean for f in fits]),
        output_scale=np.array([f.output_scale for f in fits]),
    )


def _fit_kind(
    kind: str,
    sessions: list[Session],
    layout: ChannelLayout,
    reference: NDArray,
    known: NDArray,
    opts: FitOptions,
) -> tuple[Calibration, list[BracketFit]]:
    hyst = ("linear_hyst", "quad_hyst", "mlp")
    spec = opts.features if kind in hyst else FeatureSpec.signals_only()
    x, y = _training_data(sessions, spec, reference, opts)
    idx = layout.bracket_tension_index
    fits = [
        _fit_bracket(kind, x[:, b, :], y[:, list(idx[b])], opts) for b in range(layout.n_brackets)
    ]
    cal = Calibration(
        layout=layout,
        features=spec,
        network=network_from_fits(fits, spec.n_features, opts.activation),
        model_kind=kind,
        tare_reference=reference,
        known_state_tension=known,
        tare_duration=opts.tare_duration,
        sample_rate=float(np.median([s.sample_rate for s in sessions])),
    )
    return cal, fits


def score_sessions(
    cal: Calibration,
    sessions: list[Session],
    mode: str,
    params: ZeroTrackingParams | None = None,
) -> tuple[dict[str, Any], dict[str, NDArray[np.float64]]]:
    """Pooled error metrics of ``cal`` on sessions with reference tensions, and predictions.

    Returns
    -------
    metrics : dict
        See :func:`ccrobot.sensing.metrics.error_metrics`.
    predictions : dict of str to ndarray, shape (n_samples, n_channels)
        Predicted tensions per session id, N.
    """
    preds, pairs = {}, []
    for s in sessions:
        if s.tension_ref is None:
            raise ValueError(f"session {s.session_id!r} has no reference tensions to score against")
        tension = apply_calibration(cal, s, mode, params).estimate.tension
        preds[s.session_id] = tension
        pairs.append((tension, s.tension_ref))
    return pooled_metrics(pairs, cal.layout.cables), preds


def fit_calibration(
    sessions: list[Session],
    options: FitOptions | None = None,
    tracking: ZeroTrackingParams | None = None,
    progress: Callable[[str], None] | None = None,
) -> FitResult:
    """Fit, select and score a calibration (see the module docstring for the method).

    Parameters
    ----------
    sessions : list of Session
        With reference tensions, all with the same channel count; at least 3.
    options : FitOptions, optional
    tracking : ZeroTrackingParams, optional
        Settings of the zero tracker used for the ``track`` metrics.
    progress : callable, optional
        Called with a short message at the start of every fitting stage (the full 1 kHz
        protocol takes one to two minutes on a 2-core machine).

    Returns
    -------
    FitResult
    """
    opts = FitOptions() if options is None else options
    if not sessions:
        raise ValueError("no sessions to fit")
    n_ch = {s.counts.shape[1] for s in sessions}
    if len(n_ch) != 1:
        raise ValueError(
            f"all sessions must have the same number of gauge channels, got {sorted(n_ch)}"
        )
    for s in sessions:
        if s.tension_ref is None:
            raise ValueError(
                f"session {s.session_id!r} has no tension_ref_C*_N columns: cannot fit"
            )
    by_id = {s.session_id: s for s in sessions}
    if len(by_id) != len(sessions):
        raise ValueError("session ids must be unique")
    split = split_sessions(list(by_id), opts.test_sessions, opts.validation_sessions)
    layout = sessions[0].layout
    train = [by_id[i] for i in split["train"]]
    val = [by_id[i] for i in split["validation"]]
    test = [by_id[i] for i in split["test"]]

    reference = np.mean([_rest_mean(s, opts.tare_duration) for s in train], axis=0)
    known = _known_tension(train, opts.tare_duration)
    candidates: dict[str, Any] = {}
    say = progress if progress is not None else (lambda _msg: None)
    for kind in opts.candidates:
        say(f"fitting candidate {kind} on {len(train)} training session(s)")
        cal, _ = _fit_kind(kind, train, layout, reference, known, opts)
        metrics, _ = score_sessions(cal, val, "tare", tracking)
        candidates[kind] = metrics["overall"]
    best = min(v["mean_abs_error_N"] for v in candidates.values())
    chosen = next(
        k
        for k in opts.candidates
        if candidates[k]["mean_abs_error_N"] <= best * (1.0 + opts.selection_tolerance)
    )
    fit_sessions = train + val
    say(f"refitting {chosen} on {len(fit_sessions)} session(s), scoring {len(test)} held out")
    reference = np.mean([_rest_mean(s, opts.tare_duration) for s in fit_sessions], axis=0)
    known = _known_tension(fit_sessions, opts.tare_duration)
    cal, fits = _fit_kind(chosen, fit_sessions, layout, reference, known, opts)
    metrics: dict[str, Any] = {"range_N": [0.0, PAPER_RANGE_MAX], "sessions": list(split["test"])}
    predictions: dict[str, dict[str, NDArray]] = {}
    for mode in DRIFT_MODES:
        m, preds = score_sessions(cal, test, mode, tracking)
        metrics[mode] = m
        predictions[mode] = preds
    selection = {
        "validation_metric": "mean_abs_error_N over 0-9.5 N with tare",
        "rule": f"simplest candidate within {opts.selection_tolerance:.0%} of the best",
        "candidates": candidates,
        "chosen": chosen,
    }
    cal = replace(
        cal,
        sessions=split,
        selection=selection,
        metrics=metrics,
        provenance={
            "fit_options": {
                "hidden_layer_sizes": list(opts.hidden_layer_sizes),
                "activation": opts.activation,
                "alpha": opts.alpha,
                "max_iter": opts.max_iter,
                "decimation": opts.decimation,
                "seed": opts.seed,
            },
            "session_sources": {s.session_id: str(s.metadata.get("source", "")) for s in sessions},
        },
    )
    return FitResult(calibration=cal, bracket_fits=tuple(fits), test_predictions=predictions)


def error_metrics_for(cal: Calibration, predicted: NDArray, reference: NDArray) -> dict[str, Any]:
    """:func:`ccrobot.sensing.metrics.error_metrics` with the calibration's cable order."""
    return error_metrics(predicted, reference, cal.layout.cables)
