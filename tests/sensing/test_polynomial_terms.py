"""The polynomial terms of the calibration models (``ccrobot.sensing.network.polynomial_terms``,
shared by the fit and the network): each term is 1.0 multiplied by each feature as often as its
power, features in ascending order, so the bits are those of a readable per-sample loop and of
the compiled single-sample kernel, whatever the array's layout."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from ccrobot.sensing.fitting import quadratic_signal_powers
from ccrobot.sensing.network import Network, network_kernel, pack_network, polynomial_terms


def _reference(z: np.ndarray, powers: np.ndarray) -> np.ndarray:
    """One sample and one term at a time, in Python floats (IEEE doubles)."""
    out = np.empty((z.shape[0], powers.shape[0]))
    for n, row in enumerate(z):
        for k, exps in enumerate(powers):
            p = 1.0
            for i, e in enumerate(exps):
                for _ in range(int(e)):
                    p *= float(row[i])
            out[n, k] = p
    return out


def _cubic_powers(n_features: int) -> np.ndarray:
    """Every monomial of degree 1-3 (the ``poly3`` model's terms), constant term 0 included."""
    rows = [
        p for p in itertools.product(range(4), repeat=n_features) if sum(p) <= 3
    ]  # includes (0, ..., 0): the term 1.0
    return np.array(rows, dtype=np.int64)


POWERS = {
    "quad_hyst": quadratic_signal_powers(9),
    "poly3": _cubic_powers(3),
}


@pytest.fixture(scope="module")
def z():
    return np.random.default_rng(7).normal(0.0, 1.5, (400, 9))


@pytest.mark.parametrize("name", sorted(POWERS))
def test_terms_equal_the_per_sample_loop_bit_for_bit(z, name):
    powers = POWERS[name]
    x = z[:, : powers.shape[1]]
    np.testing.assert_array_equal(polynomial_terms(x, powers), _reference(x, powers))


def test_squares_are_the_correctly_rounded_products(z):
    """A square is ``z * z`` (one IEEE multiply: correctly rounded), not a vectorised
    ``power`` whose result may be an ulp away."""
    terms = polynomial_terms(z, POWERS["quad_hyst"])
    np.testing.assert_array_equal(terms[:, :9], z)
    np.testing.assert_array_equal(terms[:, 9], z[:, 0] * z[:, 0])
    np.testing.assert_array_equal(terms[:, 10], z[:, 1] * z[:, 1])


@pytest.mark.parametrize("name", sorted(POWERS))
def test_terms_do_not_depend_on_the_layout_or_the_batch(z, name):
    powers = POWERS[name]
    x = z[:, : powers.shape[1]]
    want = polynomial_terms(np.ascontiguousarray(x), powers)
    np.testing.assert_array_equal(polynomial_terms(np.asfortranarray(x), powers), want)
    np.testing.assert_array_equal(polynomial_terms(np.repeat(x, 2, axis=0)[::2], powers), want)
    for i in (0, 17, 399):
        np.testing.assert_array_equal(polynomial_terms(x[i : i + 1], powers)[0], want[i])
    assert polynomial_terms(x, powers).flags.c_contiguous


@pytest.mark.parametrize("name", sorted(POWERS))
def test_compiled_kernel_forms_the_same_terms(z, name):
    """A network whose one linear layer picks two terms (weights 1 and 0, no bias, unit
    output scaling) returns them exactly, so its compiled single-sample path must return the
    batch's terms bit for bit."""
    powers = POWERS[name]
    n_f, n_t = powers.shape[1], powers.shape[0]
    x = z[:, :n_f]
    batch = polynomial_terms(x, powers)
    for pick in ((0, n_t - 1), (n_t // 2, n_t - 2)):
        w = np.zeros((1, n_t, 2))
        w[0, pick[0], 0] = w[0, pick[1], 1] = 1.0
        net = Network(
            input_mean=np.zeros((1, n_f)), input_scale=np.ones((1, n_f)), powers=powers,
            weights=(w,), biases=(np.zeros((1, 2)),), activation="identity",
            output_mean=np.zeros((1, 2)), output_scale=np.ones((1, 2)),
        )  # fmt: skip
        p = pack_network(net)
        buf = np.zeros((2, p.max_width))
        out = np.empty((1, 2))
        for i in range(0, x.shape[0], 37):
            network_kernel(
                x[i : i + 1], p.input_mean, p.input_scale, p.powers, p.identity_expansion,
                p.flat, p.sizes, p.activation_code, p.output_mean, p.output_scale, buf, out,
            )  # fmt: skip
            np.testing.assert_array_equal(out[0], batch[i, list(pick)])
