"""Invariants of the discrete filters, checked with hypothesis."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from estimation.beliefs import Categorical
from estimation.discrete import (
    BatchDiscreteBayesFilter,
    ControlledTransition,
    DiscreteBayesFilter,
    GaussianTurnTransition,
    KernelTransition,
    LogDiscreteBayesFilter,
    MarkovTransition,
)

SETTINGS = settings(max_examples=60, deadline=None)


@st.composite
def stochastic_vector(draw: st.DrawFn, k: int, floor: float = 0.0) -> np.ndarray:
    w = np.array(draw(st.lists(st.floats(floor, 1.0), min_size=k, max_size=k)))
    if w.sum() <= 0:
        w = np.ones(k)
    return w / w.sum()


@st.composite
def column_stochastic(draw: st.DrawFn, k: int) -> np.ndarray:
    return np.column_stack([draw(stochastic_vector(k)) for _ in range(k)])


@st.composite
def problem(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    k = draw(st.integers(2, 6))
    prior = draw(stochastic_vector(k, floor=1e-3))
    t = draw(column_stochastic(k))
    liks = [
        np.array(draw(st.lists(st.floats(1e-3, 10.0), min_size=k, max_size=k)))
        for _ in range(draw(st.integers(1, 8)))
    ]
    return prior, t, liks


@SETTINGS
@given(problem())
def test_posteriors_are_nonnegative_and_sum_to_one(case: tuple) -> None:
    prior, t, liks = case
    f = DiscreteBayesFilter(Categorical(prior), MarkovTransition(t))
    for lik in liks:
        r = f.step(None, lik)
        for belief in (r.predicted, r.posterior):
            p = belief.as_float()
            assert np.all(p >= 0)
            assert abs(p.sum() - 1.0) < 1e-12


@SETTINGS
@given(problem(), st.floats(1e-6, 1e6))
def test_uniform_likelihood_leaves_the_belief_unchanged(case: tuple, c: float) -> None:
    prior, _, _ = case
    f = DiscreteBayesFilter(Categorical(prior))
    post = f.update(np.full(prior.size, c))
    np.testing.assert_allclose(post.as_float(), prior, rtol=0, atol=1e-15)
    assert abs(f.history[-1].evidence - c) <= 1e-12 * c  # eta = sum_i c p_i = c


@SETTINGS
@given(problem())
def test_column_stochastic_transition_preserves_mass(case: tuple) -> None:
    prior, t, _ = case
    # mass of any non-negative vector, not only of a belief: sum_i (T v)_i = sum_j v_j
    v = prior * 7.0
    assert abs((t @ v).sum() - 7.0) < 1e-12
    f = DiscreteBayesFilter(Categorical(prior), MarkovTransition(t))
    for _ in range(20):
        assert abs(f.predict().as_float().sum() - 1.0) < 1e-12


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 4), st.data())
def test_exact_arithmetic_preserves_mass_exactly(k: int, data: st.DataObject) -> None:
    def frac_vector() -> list[Fraction]:
        w = data.draw(st.lists(st.integers(1, 9), min_size=k, max_size=k))
        return [Fraction(x, sum(w)) for x in w]

    t = np.array([frac_vector() for _ in range(k)], dtype=object).T
    lik = [Fraction(x, 10) for x in data.draw(st.lists(st.integers(1, 10), min_size=k, max_size=k))]
    f = DiscreteBayesFilter(Categorical(frac_vector()), MarkovTransition(t))
    for _ in range(3):
        r = f.step(None, lik)
        assert sum(r.predicted.probs) == 1 and sum(r.posterior.probs) == 1
        assert r.posterior.exact and isinstance(r.evidence, Fraction)


@SETTINGS
@given(problem())
def test_log_space_equals_linear_space(case: tuple) -> None:
    prior, t, liks = case
    lin = DiscreteBayesFilter(Categorical(prior), MarkovTransition(t))
    log = LogDiscreteBayesFilter(Categorical(prior), MarkovTransition(t))
    for lik in liks:
        a, b = lin.step(None, lik), log.step(None, lik)
        np.testing.assert_allclose(b.posterior.as_float(), a.posterior.as_float(), atol=1e-12)
        assert abs(float(a.log_evidence) - float(b.log_evidence)) < 1e-10
    assert abs(lin.log_marginal_likelihood - log.log_marginal_likelihood) < 1e-9


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 6), st.integers(2, 5), st.data())
def test_batch_equals_n_single_filters(n: int, k: int, data: st.DataObject) -> None:
    t_move = data.draw(column_stochastic(k))
    t_stop = data.draw(column_stochastic(k))
    trans = ControlledTransition({"move": t_move, "stop": t_stop})
    priors = np.stack([data.draw(stochastic_vector(k, floor=1e-3)) for _ in range(n)])
    bank = BatchDiscreteBayesFilter(priors, trans)
    singles = [DiscreteBayesFilter(Categorical(p), trans) for p in priors]
    for _ in range(data.draw(st.integers(1, 5))):
        us = data.draw(st.lists(st.sampled_from(["move", "stop"]), min_size=n, max_size=n))
        liks = np.array(
            data.draw(st.lists(st.lists(st.floats(1e-3, 5.0), min_size=k, max_size=k),
                               min_size=n, max_size=n))
        )
        mask = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
        bank.predict(us)
        bank.update(liks, mask=mask)
        for i, f in enumerate(singles):
            f.step(us[i], liks[i] if mask[i] else None)
    expected = np.stack([f.belief.as_float() for f in singles])
    np.testing.assert_allclose(bank.probs, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        bank.log_marginal_likelihood, [f.log_marginal_likelihood for f in singles], atol=1e-9
    )


@settings(max_examples=30, deadline=None)
@given(st.integers(4, 72), st.floats(0.0, 3.0), st.floats(-2.0, 2.0), st.floats(0.0, 2.0))
def test_gaussian_turn_is_column_stochastic_and_batch_per_dt_matches(
    k: int, sigma: float, rate: float, dt: float
) -> None:
    model = KernelTransition.gaussian_turn(k, sigma, rate)
    assert isinstance(model, GaussianTurnTransition)
    t = model.matrix(dt=dt)
    assert np.all(t >= 0)
    np.testing.assert_allclose(t.sum(axis=0), 1.0, atol=1e-12)
    prior = np.full(k, 1.0 / k)
    prior[0] += 0.5
    prior /= prior.sum()
    bank = BatchDiscreteBayesFilter(np.stack([prior, prior]), model)
    bank.predict(dt=[dt, 2 * dt])
    np.testing.assert_allclose(bank.probs[0], t @ prior, atol=1e-12)
    np.testing.assert_allclose(bank.probs[1], model.matrix(dt=2 * dt) @ prior, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 80), st.integers(1, 7), st.integers(-5, 5), st.data())
def test_kernel_propagate_equals_the_circulant_matrix_product(
    k: int, width: int, offset: int, data: st.DataObject
) -> None:
    # Narrow kernels on wide grids with >= 16 rows take the gather path; the rest the product.
    kernel = data.draw(stochastic_vector(width))
    model = KernelTransition(kernel, k, offset=offset)
    rng = np.random.default_rng(k * 100 + width)
    p = rng.random((20, k)) + 1e-3
    p /= p.sum(axis=1, keepdims=True)
    np.testing.assert_allclose(model.propagate(p), p @ model.matrix().T, atol=1e-15)
    np.testing.assert_allclose(model.propagate(p[0]), model.matrix() @ p[0], atol=1e-15)


@settings(max_examples=25, deadline=None)
@given(st.integers(2, 5), st.data())
def test_float_filter_agrees_with_exact_fractions(k: int, data: st.DataObject) -> None:
    # The Fraction run is exact; the float run of the same numbers must match it to rounding.
    def frac_vector() -> list[Fraction]:
        w = data.draw(st.lists(st.integers(1, 20), min_size=k, max_size=k))
        return [Fraction(x, sum(w)) for x in w]

    t_exact = np.array([frac_vector() for _ in range(k)], dtype=object).T
    prior = frac_vector()
    exact = DiscreteBayesFilter(Categorical(prior), MarkovTransition(t_exact))
    floats = DiscreteBayesFilter(
        Categorical(np.array(prior, dtype=float)), MarkovTransition(t_exact.astype(float))
    )
    for _ in range(4):
        lik = [Fraction(x, 7) for x in data.draw(st.lists(st.integers(1, 7), min_size=k, max_size=k))]
        a = exact.step(None, lik)
        b = floats.step(None, np.array(lik, dtype=float))
        np.testing.assert_allclose(b.posterior.as_float(), a.posterior.as_float(), atol=1e-13)
        assert abs(float(b.evidence) - float(a.evidence)) < 1e-13
