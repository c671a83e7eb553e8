"""The linear calibration fit in numpy and scipy: standardised features, then ordinary least
squares with an intercept. The same model as scikit-learn's ``Pipeline([StandardScaler(),
LinearRegression()])`` (tested against it to 1e-9 relative), so the simulated bench's linear
calibration needs no scikit-learn (the ``fit`` extra is for the polynomial and network fits).

It exposes the attributes that :func:`ccrobot.sensing.fitting.network_from_fits` reads:
``named_steps["scale"].mean_`` / ``scale_`` and ``named_steps["model"].coef_`` /
``intercept_``; with ``powers`` (polynomial terms of the standardised features, the
:class:`ccrobot.sensing.network.Network`'s ``z = prod(z ** powers)``) also
``named_steps["poly"].powers_``.

>>> import numpy as np
>>> x = np.array([[0.0, 1.0], [1.0, 0.0], [2.0, 2.0], [3.0, 1.0]])
>>> y = x @ np.array([[2.0], [-1.0]]) + 0.5
>>> pipe = LinearPipeline().fit(x, y)
>>> np.allclose(pipe.predict(x), y)
True
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ccrobot.sensing.network import polynomial_terms

__all__ = ["LinearPipeline"]


class _Scaler:
    """Per-feature mean and standard deviation (population, ddof 0); a constant feature keeps
    scale 1, as in scikit-learn's ``StandardScaler``."""

    def fit(self, x: NDArray) -> _Scaler:
        self.mean_ = x.mean(axis=0)
        scale = x.std(axis=0)
        tiny = 10 * np.finfo(np.float64).eps * np.maximum(1.0, np.abs(self.mean_))
        self.scale_ = np.where(scale < tiny, 1.0, scale)
        return self

    def transform(self, x: NDArray) -> NDArray[np.float64]:
        return (x - self.mean_) / self.scale_


class _LeastSquares:
    """y = x coef_.T + intercept_, by LAPACK's minimum-norm least squares on centred data."""

    def fit(self, x: NDArray, y: NDArray) -> _LeastSquares:
        x_mean, y_mean = x.mean(axis=0), y.mean(axis=0)
        coef, *_ = scipy.linalg.lstsq(x - x_mean, y - y_mean)
        self.coef_ = np.asarray(coef).T  # (n_outputs, n_features)
        self.intercept_ = y_mean - x_mean @ coef
        return self

    def predict(self, x: NDArray) -> NDArray[np.float64]:
        return x @ self.coef_.T + self.intercept_


class _Terms:
    """Polynomial terms ``prod_i z_i ** powers[k, i]`` of standardised features."""

    def __init__(self, powers: NDArray) -> None:
        self.powers_ = np.asarray(powers, dtype=np.int64)

    def transform(self, z: NDArray) -> NDArray[np.float64]:
        return polynomial_terms(z, self.powers_)


class LinearPipeline:
    """Standardise, then (with ``powers``, shape (n_terms, n_features)) form polynomial terms
    of the standardised features, then fit a linear map with an intercept.

    ``fit(x, y)`` with ``x`` of shape (n, n_features), ``y`` of shape (n, n_outputs);
    ``predict(x)`` gives (n, n_outputs).
    """

    def __init__(self, powers: NDArray | None = None) -> None:
        self.named_steps = {"scale": _Scaler(), "model": _LeastSquares()}
        if powers is not None:
            self.named_steps["poly"] = _Terms(powers)

    def _terms(self, x: NDArray) -> NDArray[np.float64]:
        z = self.named_steps["scale"].transform(np.asarray(x, dtype=np.float64))
        return self.named_steps["poly"].transform(z) if "poly" in self.named_steps else z

    def fit(self, x: NDArray, y: NDArray) -> LinearPipeline:
        self.named_steps["scale"].fit(np.asarray(x, dtype=np.float64))
        self.named_steps["model"].fit(self._terms(x), np.asarray(y, dtype=np.float64))
        return self

    def predict(self, x: NDArray) -> NDArray[np.float64]:
        return self.named_steps["model"].predict(self._terms(x))
