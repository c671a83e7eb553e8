"""Exported calibration models: one small feed-forward map per bracket, evaluated in numpy.

Every model kind of :mod:`ccrobot.sensing.fitting` is stored in one form:

    z = (features - input_mean) / input_scale                  standardise, shape (n_f,)
    z = prod_i z_i ** powers[k, i]  for each term k             polynomial terms (degree 1:
                                                                identity), shape (n_terms,)
    z = act(z @ W_l + b_l)  for the hidden layers l             tanh or relu
    y = z @ W_L + b_L                                           linear output, shape (2,)
    tension = y * output_scale + output_mean                    N, (upper, lower) cable

A linear fit has no hidden layer; a polynomial fit has ``powers`` of higher degree and no
hidden layer; the MLP has hidden layers and identity ``powers``. All brackets share the
architecture; weights are stacked along a leading bracket axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

ACTIVATIONS = ("identity", "tanh", "relu")


#: Largest magnitude of a weight, bias, feature mean or scale (standardised inputs and
#: outputs: fitted values are of order 1 to 100), and largest polynomial exponent.
MAX_PARAMETER = 1e6
MAX_POWER = 12


@dataclass(frozen=True, eq=False)
class Network:
    """Stacked per-bracket models (see the module docstring for the formula).

    Parameters
    ----------
    input_mean, input_scale : ndarray, shape (n_brackets, n_features)
        Standardisation of the features, in feature units (V).
    powers : ndarray of int, shape (n_terms, n_features)
        Exponents of the polynomial terms of the standardised features.
    weights : tuple of ndarray, each shape (n_brackets, n_in, n_out)
        Layer weights; ``n_in`` of the first layer is ``n_terms``, ``n_out`` of the last is 2.
    biases : tuple of ndarray, each shape (n_brackets, n_out)
    activation : str
        Hidden-layer activation, one of ``ACTIVATIONS``.
    output_mean, output_scale : ndarray, shape (n_brackets, 2)
        Un-standardisation of the outputs, N.
    """

    input_mean: NDArray[np.float64]
    input_scale: NDArray[np.float64]
    powers: NDArray[np.int64]
    weights: tuple[NDArray[np.float64], ...]
    biases: tuple[NDArray[np.float64], ...]
    activation: str
    output_mean: NDArray[np.float64]
    output_scale: NDArray[np.float64]

    def __post_init__(self) -> None:
        def arr(name: str, value, dtype=float) -> NDArray:
            a = np.array(value, dtype=dtype)
            if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
                raise ValueError(f"Network.{name} has non-finite entries")
            bound = MAX_POWER if a.dtype.kind == "i" else MAX_PARAMETER
            bad = np.abs(a) > bound
            if np.any(bad):
                i = tuple(int(k) for k in np.argwhere(bad)[0])
                raise ValueError(
                    f"Network.{name} entries must lie in [-{bound:g}, {bound:g}] (a fitted "
                    f"model never needs more); first at index {i}: {a[i].item()!r} "
                    f"({int(bad.sum())} of {a.size} values)"
                )
            a.flags.writeable = False
            return a

        for name in ("input_mean", "input_scale", "output_mean", "output_scale"):
            object.__setattr__(self, name, arr(name, getattr(self, name)))
        object.__setattr__(self, "powers", arr("powers", self.powers, np.int64))
        object.__setattr__(
            self, "weights", tuple(arr(f"weights[{i}]", w) for i, w in enumerate(self.weights))
        )
        object.__setattr__(
            self, "biases", tuple(arr(f"biases[{i}]", b) for i, b in enumerate(self.biases))
        )
        if self.activation not in ACTIVATIONS:
            raise ValueError(
                f"Network.activation must be one of {ACTIVATIONS}, got {self.activation!r}"
            )
        n_b, n_f = self.input_mean.shape if self.input_mean.ndim == 2 else (0, 0)
        if self.input_mean.ndim != 2 or self.input_scale.shape != (n_b, n_f):
            raise ValueError(
                f"Network.input_mean/input_scale must have the same shape (n_brackets, "
                f"n_features), got {self.input_mean.shape} and {self.input_scale.shape}"
            )
        if np.any(self.input_scale <= 0) or np.any(self.output_scale <= 0):
            raise ValueError("Network.input_scale and output_scale must be > 0")
        if self.powers.ndim != 2 or self.powers.shape[1] != n_f or np.any(self.powers < 0):
            raise ValueError(
                f"Network.powers must be non-negative integers of shape (n_terms, {n_f}), "
                f"got {self.powers.shape}"
            )
        if not self.weights or len(self.weights) != len(self.biases):
            raise ValueError("Network needs >= 1 layer and one bias vector per weight matrix")
        n_in = self.powers.shape[0]
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if w.ndim != 3 or w.shape[:2] != (n_b, n_in) or b.shape != (n_b, w.shape[2]):
                raise ValueError(
                    f"Network layer {i}: weights must be ({n_b}, {n_in}, n_out) with biases "
                    f"({n_b}, n_out), got {w.shape} and {b.shape}"
                )
            n_in = w.shape[2]
        if n_in != 2 or self.output_mean.shape != (n_b, 2) or self.output_scale.shape != (n_b, 2):
            raise ValueError(
                f"Network must end in 2 outputs per bracket with output_mean/output_scale of "
                f"shape ({n_b}, 2); got {n_in} outputs, {self.output_mean.shape}"
            )

    @property
    def n_brackets(self) -> int:
        return int(self.input_mean.shape[0])

    @property
    def n_features(self) -> int:
        return int(self.input_mean.shape[1])

    @property
    def hidden_sizes(self) -> tuple[int, ...]:
        return tuple(int(w.shape[2]) for w in self.weights[:-1])

    @property
    def is_identity_expansion(self) -> bool:
        return self.powers.shape[0] == self.powers.shape[1] and np.array_equal(
            self.powers, np.eye(self.powers.shape[1], dtype=np.int64)
        )


def _activate(z: NDArray, activation: str) -> NDArray:
    if activation == "tanh":
        return np.tanh(z)
    if activation == "relu":
        return np.maximum(z, 0.0)
    return z


def polynomial_terms(z: NDArray, powers: NDArray) -> NDArray[np.float64]:
    """The terms ``prod_i z_i ** powers[k, i]`` (n, n_terms) of ``z`` (n, n_features), as the
    fit (:class:`ccrobot.sensing.least_squares.LinearPipeline`) and the network form them.

    Each term is ``1.0`` multiplied by ``z_i`` ``powers[k, i]`` times, features in ascending
    order: the order of :func:`network_kernel`, so the batch and the compiled single-sample
    path form the same terms bit for bit. Only the nonzero powers are visited (a quadratic
    model's terms cost one or two multiplications each), and every step is one IEEE multiply,
    so the bits depend neither on the CPU's vector units nor on the array's layout (numpy's
    ``power`` with an array exponent takes a vectorised path whose squares are not always
    the correctly rounded ``z * z``)."""
    z = np.asarray(z, dtype=np.float64)
    powers = np.asarray(powers, dtype=np.int64)
    out = np.ones((z.shape[0], powers.shape[0]))
    for k, i in zip(*np.nonzero(powers), strict=True):  # row-major: terms, then features
        for _ in range(int(powers[k, i])):
            out[:, k] *= z[:, i]
    return out


def evaluate_network(network: Network, features: NDArray) -> NDArray[np.float64]:
    """Tensions of every bracket from its features (numpy, batch).

    Parameters
    ----------
    network : Network
    features : ndarray, shape (..., n_brackets, n_features)

    Returns
    -------
    tension : ndarray, shape (..., n_brackets, 2)
        (upper, lower) cable tension of each bracket, N.
    """
    f = np.asarray(features, dtype=float)
    if f.shape[-2:] != (network.n_brackets, network.n_features):
        raise ValueError(
            f"features must have shape (..., {network.n_brackets}, {network.n_features}), "
            f"got {f.shape}"
        )
    lead = f.shape[:-2]
    f = f.reshape(-1, network.n_brackets, network.n_features)
    out = np.empty((f.shape[0], network.n_brackets, 2))
    for b in range(network.n_brackets):
        z = (f[:, b, :] - network.input_mean[b]) / network.input_scale[b]
        if not network.is_identity_expansion:
            z = polynomial_terms(z, network.powers)
        last = len(network.weights) - 1
        for i, (w, bias) in enumerate(zip(network.weights, network.biases, strict=True)):
            z = z @ w[b] + bias[b]
            if i < last:
                z = _activate(z, network.activation)
        out[:, b, :] = z * network.output_scale[b] + network.output_mean[b]
    return out.reshape(*lead, network.n_brackets, 2)


@dataclass(frozen=True, eq=False)
class PackedNetwork:
    """The network as flat arrays for the compiled single-sample kernel."""

    input_mean: NDArray[np.float64]
    input_scale: NDArray[np.float64]
    powers: NDArray[np.int64]
    identity_expansion: bool
    flat: NDArray[np.float64]  # (n_brackets, n_params): per layer W (row-major) then b
    sizes: NDArray[np.int64]  # (n_layers + 1,): n_terms, hidden..., 2
    activation_code: int
    output_mean: NDArray[np.float64]
    output_scale: NDArray[np.float64]
    max_width: int


def pack_network(network: Network) -> PackedNetwork:
    """Flatten ``network`` for :func:`network_kernel`."""
    parts = []
    for w, b in zip(network.weights, network.biases, strict=True):
        parts.append(w.reshape(network.n_brackets, -1))
        parts.append(b)
    sizes = np.array(
        [network.powers.shape[0]] + [w.shape[2] for w in network.weights], dtype=np.int64
    )
    return PackedNetwork(
        input_mean=np.ascontiguousarray(network.input_mean),
        input_scale=np.ascontiguousarray(network.input_scale),
        powers=np.ascontiguousarray(network.powers),
        identity_expansion=network.is_identity_expansion,
        flat=np.ascontiguousarray(np.concatenate(parts, axis=1)),
        sizes=sizes,
        activation_code=ACTIVATIONS.index(network.activation),
        output_mean=np.ascontiguousarray(network.output_mean),
        output_scale=np.ascontiguousarray(network.output_scale),
        max_width=int(max(sizes.max(), network.n_features)),
    )


@njit(cache=True)
def network_kernel(
    features, in_mean, in_scale, powers, identity, flat, sizes, act, out_mean, out_scale, buf, out
):  # pragma: no cover
    """One sample: features (n_b, n_f) -> out (n_b, 2), N. ``buf`` is (2, max_width) scratch."""
    n_b, n_f = features.shape
    n_layers = sizes.size - 1
    for b in range(n_b):
        a = buf[0]
        nxt = buf[1]
        for k in range(n_f):
            nxt[k] = (features[b, k] - in_mean[b, k]) / in_scale[b, k]
        if identity:
            for k in range(n_f):
                a[k] = nxt[k]
        else:
            for t in range(powers.shape[0]):
                p = 1.0
                for k in range(n_f):
                    e = powers[t, k]
                    for _ in range(e):
                        p *= nxt[k]
                a[t] = p
        pos = 0
        for layer in range(n_layers):
            n_in = sizes[layer]
            n_out = sizes[layer + 1]
            for o in range(n_out):
                nxt[o] = flat[b, pos + n_in * n_out + o]
            for i in range(n_in):
                ai = a[i]
                row = pos + i * n_out
                for o in range(n_out):
                    nxt[o] += ai * flat[b, row + o]
            pos += n_in * n_out + n_out
            hidden = layer < n_layers - 1
            for o in range(n_out):
                z = nxt[o]
                if hidden:
                    if act == 1:
                        z = np.tanh(z)
                    elif act == 2:
                        z = max(z, 0.0)
                a[o] = z
        for o in range(2):
            out[b, o] = a[o] * out_scale[b, o] + out_mean[b, o]
