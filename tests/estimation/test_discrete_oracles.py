"""The discrete filters against independent implementations: filterpy and GTSAM."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.beliefs import Categorical
from estimation.discrete import (
    BatchDiscreteBayesFilter,
    ControlledTransition,
    DiscreteBayesFilter,
    KernelTransition,
    LikelihoodTable,
    LogDiscreteBayesFilter,
)

discrete_bayes = pytest.importorskip("filterpy.discrete_bayes")
gtsam = pytest.importorskip("gtsam")


def _random_pdf(rng: np.random.Generator, k: int) -> np.ndarray:
    p = rng.random(k) + 0.01
    return p / p.sum()


@pytest.mark.parametrize("shift", [-3, 0, 1, 2, 7])
@pytest.mark.parametrize("kernel", [[0.1, 0.8, 0.1], [0.05, 0.15, 0.6, 0.15, 0.05], [0.3, 0.7]])
def test_kernel_predict_matches_filterpy(shift: int, kernel: list[float]) -> None:
    rng = np.random.default_rng(abs(shift) + 10 * len(kernel))
    k = 10
    pdf = _random_pdf(rng, k)
    expected = discrete_bayes.predict(pdf, shift, np.array(kernel))
    # filterpy shifts by `shift` then convolves with a kernel centred at L // 2:
    # the same as our zero-motion index offset = L // 2 - shift.
    model = KernelTransition(kernel, k, offset=len(kernel) // 2 - shift)
    f = DiscreteBayesFilter(Categorical(pdf), model)
    np.testing.assert_allclose(f.predict().as_float(), expected, rtol=0, atol=1e-12)


def test_predict_update_sequence_matches_filterpy() -> None:
    rng = np.random.default_rng(3)
    k, kernel = 12, np.array([0.1, 0.2, 0.4, 0.2, 0.1])
    belief = _random_pdf(rng, k)
    ours = DiscreteBayesFilter(Categorical(belief), KernelTransition(kernel, k, offset=2 - 1))
    logs = LogDiscreteBayesFilter(Categorical(belief), KernelTransition(kernel, k, offset=2 - 1))
    bank = BatchDiscreteBayesFilter(np.tile(belief, (3, 1)), KernelTransition(kernel, k, offset=1))
    for _ in range(20):
        lik = rng.random(k) * 3.0
        belief = discrete_bayes.update(lik, discrete_bayes.predict(belief, 1, kernel))
        ours.step(None, lik)
        logs.step(None, lik)
        bank.predict()
        bank.update(np.tile(lik, (3, 1)))
        np.testing.assert_allclose(ours.belief.as_float(), belief, rtol=0, atol=1e-12)
        np.testing.assert_allclose(logs.belief.as_float(), belief, rtol=0, atol=1e-12)
        np.testing.assert_allclose(bank.probs, np.tile(belief, (3, 1)), rtol=0, atol=1e-12)


def _gtsam_conditional(child: tuple[int, int], parent: tuple[int, int], t: np.ndarray) -> object:
    # Spec rows are the parent's values; each row lists P(child = i | parent = j) over i.
    spec = " ".join("/".join(repr(float(t[i, j])) for i in range(t.shape[0])) for j in range(t.shape[1]))
    return gtsam.DiscreteConditional(child, [parent], spec)


def test_three_step_hmm_matches_gtsam_factor_graph() -> None:
    labels = ("a", "b", "c")
    t_move = np.array([[0.6, 0.2, 0.1], [0.3, 0.5, 0.1], [0.1, 0.3, 0.8]])
    t_stop = np.array([[0.9, 0.05, 0.0], [0.1, 0.9, 0.1], [0.0, 0.05, 0.9]])
    m = np.array([[0.7, 0.2, 0.1], [0.2, 0.5, 0.3], [0.1, 0.3, 0.6]])  # rows z = r, g, b
    prior = np.array([0.5, 0.3, 0.2])
    controls, zs = ["move", "stop"], ["g", "r", "b"]
    trans = ControlledTransition({"move": t_move, "stop": t_stop}, labels)
    sensor = LikelihoodTable.from_matrix(m, ["r", "g", "b"], labels)

    # x0 -> x1 -> x2 with z_t observed at every x_t; gtsam 4.3's DiscreteFactorGraph.add
    # does not take factors, push_back does.
    keys = [(t, 3) for t in range(3)]
    graph = gtsam.DiscreteFactorGraph()
    graph.push_back(gtsam.DecisionTreeFactor(keys[0], prior.tolist()))
    for t, u in enumerate(controls, start=1):
        cond = _gtsam_conditional(keys[t], keys[t - 1], trans.matrix(u))
        values = gtsam.DiscreteValues()
        values[t - 1], values[t] = 2, 1
        assert cond(values) == pytest.approx(trans.matrix(u)[1, 2])  # the oracle reads T as we do
        graph.push_back(cond)
    for t, z in enumerate(zs):
        graph.push_back(gtsam.DecisionTreeFactor(keys[t], m[["r", "g", "b"].index(z)].tolist()))
    # With no measurement after x2, the marginal of x2 in the full graph is the filtering one.
    expected = np.asarray(gtsam.DiscreteMarginals(graph).marginalProbabilities(keys[2]))
    ordering = gtsam.Ordering()
    for t in (0, 1, 2):
        ordering.push_back(t)
    bayes_net = graph.eliminateSequential(ordering)
    last = bayes_net.at(bayes_net.size() - 1)  # P(x2) after eliminating x0, x1
    from_bn = np.array([last(_values(2, i)) for i in range(3)])
    np.testing.assert_allclose(from_bn / from_bn.sum(), expected, atol=1e-12)

    # Summing the product of every factor over all 27 assignments gives P(z0, z1, z2).
    evidence = graph.product().sum(3)(gtsam.DiscreteValues())

    for cls in (DiscreteBayesFilter, LogDiscreteBayesFilter):
        f = cls(Categorical(prior, labels), trans, sensor)
        f.update(zs[0])
        for u, z in zip(controls, zs[1:], strict=True):
            f.step(u, z)
        np.testing.assert_allclose(f.belief.as_float(), expected, rtol=0, atol=1e-12)
        assert f.log_marginal_likelihood == pytest.approx(np.log(evidence), abs=1e-12)
    bank = BatchDiscreteBayesFilter(np.tile(prior, (2, 1)), trans, sensor, labels)
    bank.update([zs[0]] * 2)
    for u, z in zip(controls, zs[1:], strict=True):
        bank.predict(u)
        bank.update([z, z])
    np.testing.assert_allclose(bank.probs, np.tile(expected, (2, 1)), rtol=0, atol=1e-12)


def _values(key: int, value: int) -> object:
    v = gtsam.DiscreteValues()
    v[key] = value
    return v
