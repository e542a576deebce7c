"""IMM against filterpy's IMMEstimator; IMMBank equals N single IMMs (hypothesis); bad input."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import IMMEstimator
from filterpy.kalman import KalmanFilter as FilterpyKF
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from estimation.beliefs import Gaussian
from estimation.errors import (
    NegativeProbabilityError,
    NonFiniteError,
    NotStochasticError,
    ShapeError,
    TimeOrderError,
    ValidationError,
)
from estimation.kalman import (
    IMM,
    ConstantAcceleration,
    ConstantVelocity,
    IMMBank,
    IMMBankState,
    IMMBelief,
    MotionModel,
    NearlyStationary,
    PositionMeasurement,
)

CV, NS = ConstantVelocity(0.5), NearlyStationary(tau=0.5, velocity_std=0.05, q_position=1e-3)
MEAS = PositionMeasurement(0.15)
# column-stochastic: T[i, j] = P(mode i now | mode j before); asymmetric on purpose so a
# transposed convention would fail the filterpy comparison
T = np.array([[0.95, 0.2], [0.05, 0.8]])


def _fp_kf(model: MotionModel, x0: np.ndarray, P0: np.ndarray, dt: float) -> FilterpyKF:
    kf = FilterpyKF(dim_x=4, dim_z=2)
    kf.x, kf.P = x0.reshape(4, 1).copy(), P0.copy()
    kf.F, kf.Q, kf.H, kf.R = model.F(dt), model.Q(dt), np.array(MEAS.H), np.array(MEAS.R)
    return kf


def _track(seed: int, T_steps: int = 60, dt: float = 0.1, noise: float = 0.15) -> np.ndarray:
    """A chair that drives at 1 m/s, stands, drives again (20 steps each); noisy positions."""
    rng = np.random.default_rng(seed)
    v = np.where((np.arange(T_steps) // 20) % 2 == 0, 1.0, 0.0)
    pos = np.stack([np.cumsum(v * dt), 0.2 * np.cumsum(v * dt)], axis=1)
    return pos + rng.normal(scale=noise, size=pos.shape)


def test_imm_matches_filterpy_imm_estimator() -> None:
    dt, mu0 = 0.1, np.array([0.6, 0.4])
    x0, P0 = np.array([0.0, 0.0, 0.5, 0.0]), np.diag([0.1, 0.1, 1.0, 1.0])
    fp = IMMEstimator([_fp_kf(CV, x0, P0, dt), _fp_kf(NS, x0, P0, dt)], mu0, T.T)
    imm = IMM([CV, NS], T, MEAS)
    b = imm.initial(Gaussian(x0, P0), mu0)
    for z in _track(1):
        fp.predict()
        b = imm.predict(b, dt)
        for comp, kf in zip(b.components, fp.filters, strict=True):
            assert_allclose(comp.mean, kf.x.ravel(), rtol=0, atol=1e-9)
            assert_allclose(comp.cov, kf.P, rtol=0, atol=1e-9)
        fp.update(z)
        b = imm.update(b, z)
        assert_allclose(b.probs, fp.mu, rtol=0, atol=1e-9)
        for comp, kf in zip(b.components, fp.filters, strict=True):
            assert_allclose(comp.mean, kf.x.ravel(), rtol=0, atol=1e-9)
            assert_allclose(comp.cov, kf.P, rtol=0, atol=1e-9)
        comb = b.combined()
        assert_allclose(comb.mean, fp.x.ravel(), rtol=0, atol=1e-9)
        assert_allclose(comb.cov, fp.P, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_imm_prefers_the_stopped_mode_while_the_chair_stands(seed: int) -> None:
    # persistent modes (3 % switch per step) and 5 cm noise so the phases are distinguishable
    imm = IMM([CV, NS], [[0.97, 0.03], [0.03, 0.97]], PositionMeasurement(0.05))
    b = imm.initial(Gaussian(np.zeros(4), np.diag([0.1, 0.1, 1.0, 1.0])))
    p_stopped = []
    for z in _track(seed, noise=0.05):
        b = imm.update(imm.predict(b, 0.1), z)
        p_stopped.append(b.probs[1])
    # the last 12 steps of each phase (after the switch has been noticed)
    driving, standing, again = (np.mean(p_stopped[s : s + 12]) for s in (8, 28, 48))
    assert standing > 0.6
    assert driving < 0.4 and again < 0.4


@settings(max_examples=20, deadline=None)
@given(n=st.integers(1, 8), seed=st.integers(0, 2**32 - 1), shared_dt=st.booleans())
def test_imm_bank_equals_n_single_imms(n: int, seed: int, shared_dt: bool) -> None:
    rng = np.random.default_rng(seed)
    imm, bank = IMM([CV, NS], T, MEAS), IMMBank([CV, NS], T, MEAS)
    A = rng.normal(size=(n, 4, 4))
    mean, cov = rng.normal(size=(n, 4)), A @ A.transpose(0, 2, 1) + 0.1 * np.eye(4)
    p0 = rng.dirichlet([1.0, 1.0], size=n)
    state = bank.initial(mean, cov, p0)
    singles = [imm.initial(Gaussian(mean[i], cov[i]), p0[i]) for i in range(n)]
    for _ in range(4):
        dt = float(rng.uniform(0.0, 0.4)) if shared_dt else rng.uniform(0.0, 0.4, n)
        pmask, umask = rng.random(n) < 0.8, rng.random(n) < 0.7
        z = mean[:, :2] + rng.normal(scale=0.5, size=(n, 2))
        z[~umask] = np.nan
        state = bank.update(bank.predict(state, dt, pmask), z, umask)
        for i in range(n):
            if pmask[i]:
                singles[i] = imm.predict(singles[i], dt if shared_dt else float(dt[i]))
            if umask[i]:
                singles[i] = imm.update(singles[i], z[i])
    cm, cc = state.combined()
    for i in range(n):
        assert_allclose(state.probs[i], singles[i].probs, rtol=1e-9, atol=1e-12)
        for j in range(2):
            assert_allclose(state.means[i, j], singles[i].components[j].mean, rtol=1e-9, atol=1e-9)
            assert_allclose(state.covs[i, j], singles[i].components[j].cov, rtol=1e-9, atol=1e-9)
        comb = singles[i].combined()
        assert_allclose(cm[i], comb.mean, rtol=1e-9, atol=1e-9)
        assert_allclose(cc[i], comb.cov, rtol=1e-9, atol=1e-9)


def test_imm_bank_gating_uses_the_combined_estimate() -> None:
    bank = IMMBank([CV, NS], T, MEAS)
    state = bank.initial(np.zeros((2, 4)), np.tile(np.eye(4), (2, 1, 1)), [0.5, 0.5])
    state = bank.predict(state, 0.1)
    cm, cc = state.combined()
    d2 = bank.mahalanobis2(state, np.array([[1.0, 0.0], [0.0, 2.0]]))
    assert d2.shape == (2, 2)
    S0 = cc[0, :2, :2] + MEAS.R
    assert d2[0, 0] == pytest.approx(float(np.array([1.0, 0.0]) @ np.linalg.solve(S0, [1.0, 0.0])))


def test_bank_state_take_and_concatenate() -> None:
    bank = IMMBank([CV, NS], T, MEAS)
    a = bank.initial(np.arange(8.0).reshape(2, 4), np.tile(np.eye(4), (2, 1, 1)), [0.3, 0.7])
    b = bank.initial(np.full((1, 4), 9.0), np.eye(4)[None])
    both = a.concatenate(b)
    assert both.n == 3 and both.means[2, 1, 0] == 9.0 and both.probs[0, 1] == 0.7
    kept = both.take(np.array([True, False, True]))
    assert kept.n == 2 and kept.means[0, 0, 1] == 1.0 and kept.probs[1, 0] == 0.5
    with pytest.raises(ShapeError, match="index"):
        both.take(np.array([True, False]))


def test_empty_bank() -> None:
    bank = IMMBank([CV, NS], T, MEAS)
    s = bank.initial(np.zeros((0, 4)), np.zeros((0, 4, 4)))
    s = bank.update(bank.predict(s, 0.1), np.zeros((0, 2)))
    assert s.means.shape == (0, 2, 4) and s.combined()[1].shape == (0, 4, 4)


def test_far_off_measurement_does_not_underflow_mode_probabilities() -> None:
    imm = IMM([CV, NS], T, MEAS)
    b = imm.update(imm.predict(imm.initial(Gaussian(np.zeros(4), np.eye(4) * 1e-4)), 0.1), [1e3, 0])
    assert np.isfinite(b.probs).all() and b.probs.sum() == pytest.approx(1.0)


# -- bad input ----------------------------------------------------------------


def test_row_stochastic_matrix_is_rejected_with_the_convention() -> None:
    with pytest.raises(NotStochasticError, match="column-stochastic"):
        IMM([CV, NS], T.T, MEAS)


def test_imm_bad_input() -> None:
    with pytest.raises(NegativeProbabilityError, match="transition"):
        IMM([CV, NS], [[1.1, 0.0], [-0.1, 1.0]], MEAS)
    with pytest.raises(ShapeError, match="transition"):
        IMMBank([CV, NS], np.eye(3), MEAS)
    with pytest.raises(ShapeError, match="models: expected one common state dimension"):
        IMM([CV, ConstantAcceleration(1.0)], np.eye(2), MEAS)
    with pytest.raises(ValidationError, match="models: expected at least two"):
        IMM([CV], np.eye(1), MEAS)
    imm = IMM([CV, NS], T, MEAS)
    with pytest.raises(NotStochasticError, match="probs"):
        imm.initial(Gaussian(np.zeros(4), np.eye(4)), [0.5, 0.6])
    with pytest.raises(TimeOrderError, match="dt"):
        imm.predict(imm.initial(Gaussian(np.zeros(4), np.eye(4))), -0.1)
    bank = IMMBank([CV, NS], T, MEAS)
    state = bank.initial(np.zeros((2, 4)), np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(TimeOrderError, match="dt"):
        bank.predict(state, np.array([0.1, -0.1]))
    with pytest.raises(ShapeError, match="z"):
        bank.update(state, np.zeros((3, 2)))
    with pytest.raises(ValidationError, match="cov: expected a positive semi-definite"):
        bank.initial(np.zeros((1, 4)), -np.eye(4)[None])


@settings(max_examples=20, deadline=None)
@given(n=st.integers(1, 6), seed=st.integers(0, 2**32 - 1))
def test_imm_bank_per_track_transitions_equal_single_imms(n: int, seed: int) -> None:
    # predict(transition=(N, r, r)): track i mixes with its own matrix, exactly as an IMM
    # built with that matrix does
    rng = np.random.default_rng(seed)
    stay = rng.uniform(0.5, 1.0, (n, 2))
    Ts = np.stack([[[s0, 1 - s1], [1 - s0, s1]] for s0, s1 in stay])
    bank = IMMBank([CV, NS], T, MEAS)
    A = rng.normal(size=(n, 4, 4))
    mean, cov = rng.normal(size=(n, 4)), A @ A.transpose(0, 2, 1) + 0.1 * np.eye(4)
    p0 = rng.dirichlet([1.0, 1.0], size=n)
    dt = rng.uniform(0.0, 0.4, n)
    mask = rng.random(n) < 0.8
    out = bank.predict(bank.initial(mean, cov, p0), dt, mask, transition=Ts)
    for i in range(n):
        imm = IMM([CV, NS], Ts[i], MEAS)
        single = imm.initial(Gaussian(mean[i], cov[i]), p0[i])
        if mask[i]:
            single = imm.predict(single, float(dt[i]))
        assert_allclose(out.probs[i], single.probs, rtol=1e-12, atol=1e-14)
        for j in range(2):
            assert_allclose(out.means[i, j], single.components[j].mean, rtol=1e-9, atol=1e-12)
            assert_allclose(out.covs[i, j], single.components[j].cov, rtol=1e-9, atol=1e-12)


def test_imm_bank_per_track_transition_bad_input() -> None:
    bank = IMMBank([CV, NS], T, MEAS)
    state = bank.initial(np.zeros((2, 4)), np.tile(np.eye(4), (2, 1, 1)))
    with pytest.raises(ShapeError, match="transition"):
        bank.predict(state, 0.1, transition=T)  # one matrix, not one per track
    with pytest.raises(NotStochasticError, match="column-stochastic"):
        bank.predict(state, 0.1, transition=np.stack([T, T.T]))


# -- review: IMMBelief / IMMBankState check their mode probabilities ---------------------------


G0 = Gaussian(np.zeros(4), np.eye(4))
G1 = Gaussian(np.array([2.0, 0.0, 0.0, 0.0]), np.eye(4))


@pytest.mark.parametrize(
    ("probs", "error", "match"),
    [
        ([0.5, 0.6], NotStochasticError, r"probs: expected mode probabilities summing to 1, got sum 1.1"),
        ([0.5, np.nan], NonFiniteError, r"probs: expected finite mode probabilities"),
        ([1.2, -0.2], NegativeProbabilityError, r"probs: expected probabilities >= 0"),
        ([1.0], ShapeError, r"probs: expected shape \(2,\)"),
        (["0.5", "0.5"], ValidationError, r"probs: expected a numeric array of real numbers"),
    ],
)
def test_imm_belief_rejects_bad_mode_probabilities(probs: object, error: type, match: str) -> None:
    # [0.5, 0.6] used to give the combined mean 0.6 * 2 = 1.2 instead of an error
    with pytest.raises(error, match=match):
        IMMBelief((G0, G1), probs)  # type: ignore[arg-type]


def test_imm_belief_components_and_list_probs() -> None:
    b = IMMBelief([G0, G1], [0.25, 0.75])  # type: ignore[arg-type]  # a list is converted
    assert isinstance(b.components, tuple) and not b.probs.flags.writeable
    assert_allclose(b.combined().mean, [1.5, 0.0, 0.0, 0.0])  # hand: 0.75 * 2
    # hand: 1 + sum_i mu_i (x_i - 1.5)^2 = 1 + 0.25 * 2.25 + 0.75 * 0.25 = 1.75 on the x axis
    assert b.combined().cov[0, 0] == pytest.approx(1.75)
    with pytest.raises(ValidationError, match=r"components\[1\]: expected an estimation.beliefs.Gaussian, got str"):
        IMMBelief((G0, "x"), [0.5, 0.5])  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="components: expected a non-empty sequence"):
        IMMBelief(G0, [1.0])  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match="components: expected Gaussians of one dimension"):
        IMMBelief((G0, Gaussian([0.0], [[1.0]])), [0.5, 0.5])
    imm = IMM([CV, NS], T, MEAS)
    with pytest.raises(ValidationError, match="belief: expected an IMMBelief with 2 components"):
        imm.predict(IMMBelief((G0,), [1.0]), 0.1)


def test_imm_bank_state_rejects_bad_mode_probabilities() -> None:
    means, covs = np.zeros((1, 2, 4)), np.tile(np.eye(4), (1, 2, 1, 1))
    text = r"probs: expected mode probabilities summing to 1, got sum 1.1 in row 0"
    with pytest.raises(NotStochasticError, match=text):
        IMMBankState(means, covs, np.array([[0.5, 0.6]]))
    with pytest.raises(NonFiniteError, match="probs"):
        IMMBankState(means, covs, np.array([[np.nan, 1.0]]))
    with pytest.raises(NegativeProbabilityError, match="probs"):
        IMMBankState(means, covs, np.array([[1.5, -0.5]]))
    with pytest.raises(ShapeError, match=r"covs: expected shape \(1, 2, 4, 4\)"):
        IMMBankState(means, covs[:, :, :3], np.array([[0.5, 0.5]]))
    with pytest.raises(ShapeError, match=r"means: expected shape \(1, 2, d\)"):
        IMMBankState(means[:, :1], covs, np.array([[0.5, 0.5]]))
    state = IMMBankState(means, covs, [[0.5, 0.5]])  # type: ignore[arg-type]  # lists convert
    assert state.probs.dtype == float
    assert IMMBankState(np.zeros((0, 2, 4)), np.zeros((0, 2, 4, 4)), np.zeros((0, 2))).n == 0  # empty bank
    # A state edited after construction is caught before predict renormalises it silently.
    state.probs[0] = [0.5, 0.6]
    bank = IMMBank([CV, NS], T, MEAS)
    with pytest.raises(NotStochasticError, match="state.probs"):
        bank.predict(state, 0.1)
    with pytest.raises(NotStochasticError, match="state.probs"):
        bank.update(state, np.zeros((1, 2)))


def test_a_mode_of_probability_zero_gets_no_weight_however_likely_the_measurement() -> None:
    # mu_i ∝ cbar_i Lambda_i: with cbar = (1, 0) the posterior is (1, 0) exactly, even for a
    # measurement that the second mode (q = 100) explains thousands of nats better (a floor
    # at log(tiny) = -708 handed it every weight). filterpy's IMMEstimator divides by the zero
    # mode's weight here, so the oracle is the equation itself.
    from estimation.kalman import PositionMeasurement

    meas = PositionMeasurement(0.1, 4, 2)
    models = [ConstantVelocity(0.01), ConstantVelocity(100.0)]
    imm = IMM(models, np.eye(2), meas)
    b = imm.predict(imm.initial(Gaussian(np.zeros(4), np.eye(4) * 0.01), [1.0, 0.0]), 1.0)
    post = imm.update(b, [60.0, 0.0])
    assert post.probs.tolist() == [1.0, 0.0]
    from estimation.kalman import KalmanFilter

    alone = KalmanFilter(models[0], meas).update(b.components[0], [60.0, 0.0])
    assert_allclose(post.combined().mean, alone.mean, atol=1e-12)
    bank = IMMBank(models, np.eye(2), meas)
    s = bank.predict(bank.initial(np.zeros((1, 4)), np.eye(4)[None] * 0.01, np.array([[1.0, 0.0]])), 1.0)
    assert bank.update(s, np.array([[60.0, 0.0]])).probs[0].tolist() == [1.0, 0.0]
