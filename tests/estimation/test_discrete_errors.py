"""Bad input to estimation.discrete raises the specific error, and its message names the field."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest

from estimation.beliefs import Categorical
from estimation.discrete import (
    SPRT,
    AveragedPosteriorDecision,
    BatchDiscreteBayesFilter,
    ConfusionMatrixModel,
    ControlledTransition,
    DiscreteBayesFilter,
    GaussianTurnTransition,
    KernelTransition,
    LastPosteriorDecision,
    LikelihoodTable,
    LogDiscreteBayesFilter,
    MarkovTransition,
    Transition,
)
from estimation.errors import (
    NegativeProbabilityError,
    NonFiniteError,
    NotStochasticError,
    ShapeError,
    TimeOrderError,
    UnknownLabelError,
    ValidationError,
    ZeroEvidenceError,
)

DOOR = ("open", "closed")


def door() -> DiscreteBayesFilter:
    return DiscreteBayesFilter(
        Categorical([0.5, 0.5], DOOR),
        ControlledTransition({"push": [[1, 0.8], [0, 0.2]], "nothing": np.eye(2)}, DOOR),
        LikelihoodTable({"open": [0.6, 0.2], "closed": [0.4, 0.8]}, DOOR),
    )


# --- non-stochastic -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: MarkovTransition([[0.5, 0.5], [0.4, 0.5]]), r"matrix: .*column 0 sums to 0.9"),
        # rows summing to one is the row-stochastic convention, not ours
        (lambda: MarkovTransition([[0.9, 0.1], [0.3, 0.7]]), r"matrix: .*column-stochastic"),
        (lambda: MarkovTransition([[F(1, 2), 1], [F(1, 3), 0]]), r"matrix: .*exactly 1.*5/6"),
        (lambda: ControlledTransition({"move": np.eye(2), "stop": [[1, 1], [0, 0.5]]}),
         r"matrices\['stop'\]"),
        (lambda: KernelTransition([0.2, 0.2], 4), r"kernel: .*sums to 0.4"),
        (lambda: LikelihoodTable({"a": [0.6, 0.2], "b": [0.3, 0.8]}), r"table .*exhaustive.*column 0"),
        (lambda: BatchDiscreteBayesFilter([[0.5, 0.5], [0.5, 0.6]]), r"priors: .*row 1 sums to 1.1"),
    ],
)
def test_not_stochastic(build, match: str) -> None:
    with pytest.raises(NotStochasticError, match=match):
        build()


# --- negative probability -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: MarkovTransition([[1.5, 0.0], [-0.5, 1.0]]), r"matrix: expected probabilities >= 0"),
        (lambda: KernelTransition([-0.1, 1.1], 3), r"kernel: expected probabilities >= 0"),
        (lambda: LikelihoodTable({"a": [0.5, -0.1]}, exhaustive=False), r"table: expected"),
        (lambda: ConfusionMatrixModel([[3, -1], [0, 4]], ["a", "b"]), r"confusion: expected"),
        (lambda: door().update([0.5, -0.5]), r"likelihood: expected probabilities >= 0"),
        (lambda: BatchDiscreteBayesFilter([[0.5, 0.5]]).update([[0.5, -1.0]]), r"likelihoods:"),
    ],
)
def test_negative_probability(build, match: str) -> None:
    with pytest.raises(NegativeProbabilityError, match=match):
        build()


# --- wrong shape ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: MarkovTransition([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]]), r"matrix: expected a square"),
        (lambda: MarkovTransition([]), r"matrix: expected a square"),
        (lambda: ControlledTransition({"a": np.eye(2), "b": np.eye(3)}), r"matrices\['b'\]: .*\(2, 2\)"),
        (lambda: KernelTransition([[0.5, 0.5]], 3), r"kernel: expected a non-empty 1-D"),
        (lambda: LikelihoodTable({"a": [1.0, 0.0], "b": [0.0, 1.0, 0.0]}), r"table: .*same length"),
        (lambda: door().update([0.2, 0.3, 0.5]), r"likelihood: expected shape \(2,\)"),
        (lambda: DiscreteBayesFilter(Categorical([0.5, 0.5]), MarkovTransition(np.eye(3))),
         r"transition: expected a model over K = 2"),
        (lambda: MarkovTransition(np.eye(2), labels=("a", "b", "c")), r"labels: expected 2"),
        (lambda: BatchDiscreteBayesFilter([0.5, 0.5]), r"priors: expected a non-empty \(N, K\)"),
        (lambda: BatchDiscreteBayesFilter([[0.5, 0.5]] * 2).update(np.ones((3, 2))),
         r"likelihoods: expected shape \(2, 2\)"),
        (lambda: BatchDiscreteBayesFilter([[0.5, 0.5]] * 2).update(np.ones((2, 2)), mask=[True]),
         r"mask: expected a boolean array of shape \(2,\)"),
        (lambda: BatchDiscreteBayesFilter([[0.5, 0.5]] * 2, MarkovTransition(np.eye(2))).predict(
            dt=[0.1, 0.2, 0.3]), r"dt: expected one entry per filter"),
        (lambda: door().run(["push"], []), r"measurements: expected one per control"),
        (lambda: MarkovTransition([[1.0, 0.0], [0.0]]), r"matrix: expected a rectangular"),
    ],
)
def test_wrong_shape(build, match: str) -> None:
    with pytest.raises(ShapeError, match=match):
        build()


# --- unknown labels -------------------------------------------------------------------------


def test_unknown_control_and_measurement_labels_leave_the_filter_unchanged() -> None:
    f = door()
    with pytest.raises(UnknownLabelError, match=r"u: expected one of the controls \('push', 'nothing'\), got 'pull'"):
        f.predict("pull")
    with pytest.raises(UnknownLabelError, match=r"u: expected one of the controls .* got None"):
        f.predict()
    labels_text = r"z: expected one of the measurement labels \('open', 'closed'\), got 'ajar'"
    with pytest.raises(UnknownLabelError, match=labels_text):
        f.step("push", "ajar")
    assert f.history == () and f.belief == Categorical([0.5, 0.5], DOOR)
    with pytest.raises(UnknownLabelError, match=r"u: MarkovTransition takes no control"):
        MarkovTransition(np.eye(2)).matrix("move")
    bank = BatchDiscreteBayesFilter([[0.5, 0.5]], f.transition, f.measurement)
    with pytest.raises(UnknownLabelError, match=r"z: .*got 'ajar'"):
        bank.update(["ajar"])
    with pytest.raises(UnknownLabelError, match=r"u: .*got 'pull'"):
        bank.predict(["pull"])
    with pytest.raises(UnknownLabelError, match=r"h1: 'FS' is not one of the states"):
        SPRT(h1="FS").update(Categorical([0.5, 0.5], DOOR))
    assert isinstance(UnknownLabelError("x"), KeyError)  # generic handlers still catch it


# --- zero evidence --------------------------------------------------------------------------


@pytest.mark.parametrize("cls", [DiscreteBayesFilter, LogDiscreteBayesFilter])
def test_zero_evidence(cls: type) -> None:
    table = LikelihoodTable({"only_b": [0.0, 1.0]}, exhaustive=False)
    f = cls(Categorical([1.0, 0.0]), None, table)
    with pytest.raises(ZeroEvidenceError, match=r"z: measurement 'only_b' has zero likelihood"):
        f.update("only_b")
    with pytest.raises(ZeroEvidenceError, match=r"evidence eta = 0"):
        f.update([0.0, 0.0])
    assert f.belief.as_float().tolist() == [1.0, 0.0] and f.history == ()


# --- non-finite -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: MarkovTransition([[np.nan, 0.0], [1.0, 1.0]]), r"matrix: expected finite values"),
        (lambda: KernelTransition([np.inf, 0.0], 2), r"kernel: expected finite values"),
        (lambda: LikelihoodTable({"a": [np.nan, 1.0]}, exhaustive=False), r"table: expected finite"),
        (lambda: door().update([0.5, np.inf]), r"likelihood: expected finite values"),
        (lambda: door().predict("push", dt=np.nan), r"dt: expected a finite time step"),
        (lambda: LogDiscreteBayesFilter(Categorical([0.5, 0.5])).update_log([np.nan, 0.0]),
         r"log_likelihood: expected finite values or -inf"),
        (lambda: BatchDiscreteBayesFilter([[0.5, 0.5]]).update([[np.nan, 1.0]]), r"likelihoods:"),
        (lambda: KernelTransition.gaussian_turn(8, np.inf), r"sigma_per_sqrt_s: expected a finite"),
        (lambda: BatchDiscreteBayesFilter([[np.nan, 1.0]]), r"priors: expected finite"),
    ],
)
def test_non_finite(build, match: str) -> None:
    with pytest.raises(NonFiniteError, match=match):
        build()


# --- time, models, decisions ----------------------------------------------------------------


def test_negative_dt_is_a_time_order_error() -> None:
    turn = KernelTransition.gaussian_turn(8, 0.3)
    with pytest.raises(TimeOrderError, match=r"dt: expected a time step >= 0 s, got -0.1"):
        DiscreteBayesFilter(Categorical.uniform(8), turn).predict(dt=-0.1)
    with pytest.raises(TimeOrderError, match=r"dt\[1\]: expected a time step >= 0"):
        BatchDiscreteBayesFilter(np.full((2, 8), 1 / 8), turn).predict(dt=[0.1, -0.1])


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: DiscreteBayesFilter([0.5, 0.5]), r"prior: expected an estimation.beliefs.Categorical"),
        (lambda: DiscreteBayesFilter(Categorical([0.5, 0.5], ("x", "y")), None,
                                     LikelihoodTable({"a": [0.5, 0.5]}, DOOR, exhaustive=False)),
         r"measurement: state labels \('open', 'closed'\) differ from the prior's labels"),
        (lambda: DiscreteBayesFilter(Categorical([0.5, 0.5])).update("open"),
         r"z: got the label 'open' but the filter has no measurement model"),
        (lambda: DiscreteBayesFilter(Categorical([0.5, 0.5])).predict("push"),
         r"u: the filter has no transition model"),
        (lambda: DiscreteBayesFilter(Categorical.uniform(4), KernelTransition.gaussian_turn(4, 0.1)).predict(),
         r"dt: GaussianTurnTransition needs the time step"),
        (lambda: ControlledTransition({}), r"matrices: expected a non-empty mapping"),
        (lambda: LikelihoodTable({}), r"table: expected a non-empty mapping"),
        (lambda: ConfusionMatrixModel([[0, 0], [1, 1]], ["a", "b"], alpha=0),
         r"confusion: true state row\(s\) \[0\] hold no counts"),
        (lambda: ConfusionMatrixModel([[1, 0], [1, 1]], ["a", "b"], alpha=-1), r"alpha: expected"),
        (lambda: KernelTransition.gaussian_turn(8, -0.1), r"sigma_per_sqrt_s: expected >= 0"),
        (lambda: AveragedPosteriorDecision(window=0), r"window: expected an integer >= 1"),
        (lambda: AveragedPosteriorDecision(threshold=1.2), r"threshold: expected a probability"),
        (lambda: LastPosteriorDecision("FS").update(1.5), r"posterior: expected P\(FS\) in \[0, 1\]"),
        (lambda: SPRT(alpha=0.0), r"alpha: expected an error probability in \(0, 1\)"),
        (lambda: SPRT(alpha=0.6, beta=0.5), r"alpha \+ beta: expected < 1"),
        (lambda: SPRT(h1="a").update(Categorical.uniform(("a", "b", "c"))), r"h0: expected a label"),
        (lambda: DiscreteBayesFilter(Categorical([0.5, 0.5]), max_history=-1), r"max_history:"),
    ],
)
def test_validation_errors(build, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        build()


def test_records_and_models_are_read_only() -> None:
    f = door()
    rec = f.step("push", np.array([0.6, 0.2]))
    for arr in (rec.likelihood, rec.posterior.probs, f.transition.matrix("push"),
                f.measurement.matrix):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 0.0
    exact = MarkovTransition([[1, 0], [0, 1]]).exact_matrix()
    with pytest.raises(ValueError, match="read-only"):
        exact[0, 0] = F(1, 2)


def test_batch_accepts_numpy_labels_and_scalars() -> None:
    sensor = LikelihoodTable({"open": [0.6, 0.2], "closed": [0.4, 0.8]}, DOOR)
    bank = BatchDiscreteBayesFilter(np.full((2, 2), 0.5), MarkovTransition(np.eye(2)), sensor, DOOR)
    bank.predict(dt=np.float64(0.1))
    bank.update(np.array(["open", "closed"]))
    np.testing.assert_allclose(bank.probs[:, 0], [0.75, 1 / 3])  # (0.3, 0.1)/0.4 and (0.2, 0.4)/0.6
    with pytest.raises(ValidationError, match=r"z: expected a label, a sequence of labels"):
        bank.update([{"open": 1}, None])


# -- review: contract breaks (text, non-integers, int labels) -------------------------------


@pytest.mark.parametrize(
    ("build", "error", "match"),
    [
        (lambda: LogDiscreteBayesFilter(Categorical([0.5, 0.5])).update_log("a"), ValidationError,
         r"log_likelihood: expected a numeric array of real numbers, got str"),
        (lambda: ConfusionMatrixModel([[3, 1], [1, 3]], ["a", "b"], alpha="x"), ValidationError,
         r"alpha: expected a real number, got str 'x'"),
        (lambda: ConfusionMatrixModel([[3, 1], [1, 3]], ["a", "b"], alpha=True), ValidationError,
         r"alpha: expected a real number, got bool"),
        (lambda: AveragedPosteriorDecision(window=2.5), ValidationError,
         r"window: expected an integer >= 1, got 2.5"),
        (lambda: AveragedPosteriorDecision(window="3"), ValidationError, r"window: expected an integer"),
        (lambda: GaussianTurnTransition(2.7, 0.1), ValidationError, r"n_states: expected an integer >= 1, got 2.7"),
        (lambda: GaussianTurnTransition(8, "0.1"), ValidationError, r"sigma_per_sqrt_s: expected a real number"),
        (lambda: KernelTransition([0.25, 0.5, 0.25], 2.7), ValidationError,
         r"n_states: expected an integer >= 1, got 2.7"),
        (lambda: KernelTransition([0.25, 0.5, 0.25], 4, offset=1.5), ValidationError,
         r"offset: expected an integer, got 1.5"),
        (lambda: MarkovTransition.identity(2.5), ValidationError, r"n_states: expected an integer >= 1"),
        (lambda: DiscreteBayesFilter(Categorical([0.5, 0.5]), max_history=2.5), ValidationError,
         r"max_history: expected an integer >= 0, got 2.5"),
        (lambda: MarkovTransition([["0.5", "0.5"], ["0.5", "0.5"]]), ValidationError,
         r"matrix: expected real numbers, got str entries"),
        (lambda: DiscreteBayesFilter(Categorical([0.5, 0.5])).update(["0.5", "1"]), ValidationError,
         r"likelihood: expected real numbers, got str entries"),
        (lambda: DiscreteBayesFilter(Categorical([0.5, 0.5])).predict(dt="0.1"), ValidationError,
         r"dt: expected a time step in seconds, got '0.1'"),
        (lambda: LastPosteriorDecision(threshold="0.8"), ValidationError, r"threshold: expected a probability"),
        (lambda: SPRT(alpha="0.05"), ValidationError, r"alpha: expected a real number"),
    ],
)
def test_text_and_non_integers_are_rejected_not_converted(build, error: type, match: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(error, match=match):
        build()


def test_integral_floats_are_still_accepted_as_counts() -> None:
    assert AveragedPosteriorDecision(window=3.0).window == 3
    assert KernelTransition([0.25, 0.5, 0.25], 4.0, offset=np.int64(1)).n_states == 4
    assert GaussianTurnTransition(np.int64(8), 0.1).n_states == 8


def test_likelihood_table_keys_must_be_strings() -> None:
    # {1: [...]} was stored under "1", so likelihood(1) raised UnknownLabelError
    text = r"table keys \(measurement labels\): expected str labels, got int 1 \(write it as '1'\)"
    with pytest.raises(ValidationError, match=text):
        LikelihoodTable({1: [0.6, 0.2], "b": [0.4, 0.8]})  # type: ignore[dict-item]
    with pytest.raises(ValidationError, match=r"measurement_labels: expected str labels, got int 0"):
        LikelihoodTable.from_matrix([[0.6, 0.2], [0.4, 0.8]], [0, 1])  # type: ignore[list-item]
    with pytest.raises(ValidationError, match=r"measurement_labels: expected str labels"):
        ConfusionMatrixModel([[3, 1], [1, 3]], [0, 1])  # type: ignore[list-item]
    table = LikelihoodTable({"1": [0.6, 0.2], "2": [0.4, 0.8]})
    assert table.likelihood("1").tolist() == [0.6, 0.2]


def test_control_labels_of_the_wrong_type_are_named() -> None:
    T = np.eye(2)
    with pytest.raises(ValidationError, match="expected control labels that are strings, got 0"):
        ControlledTransition({0: T, 1: T})  # became "0" and "1", and matrix(0) then failed
    ct = ControlledTransition({"move": T, "stop": T})
    f = DiscreteBayesFilter(Categorical([0.5, 0.5], ("FS", "OB")), ct)
    for bad in (["move"], np.array(["move"]), {"move"}):
        with pytest.raises(UnknownLabelError, match="u: expected one of the controls"):
            f.predict(bad)  # type: ignore[arg-type]  # TypeError: unhashable type before
    b = BatchDiscreteBayesFilter([[0.5, 0.5]] * 3, ct, labels=("FS", "OB"))
    with pytest.raises(UnknownLabelError, match=r"u\[0\]: expected one of the controls"):
        b.predict([["move"], ["stop"], ["move"]])  # type: ignore[list-item]
    assert b.belief(1.0).labels == ("FS", "OB")  # an integral float is an index
    with pytest.raises(ValidationError, match="n: expected an integer"):
        b.belief(1.5)  # type: ignore[arg-type]


class _UserTransition(Transition):
    """A user's own transition model (a subclass defined outside the package)."""

    def __init__(self, t: np.ndarray, n_states: int = 2) -> None:
        self.t = t
        self.n_states = n_states  # what it claims; matrix() may disagree
        self.labels = None
        self.controls = ()
        self.exact = False

    def matrix(self, u: str | None = None, dt: float | None = None) -> np.ndarray:
        return self.t


@pytest.mark.parametrize(("t", "error"), [
    (np.array([[0.9, 0.9], [0.9, 0.8]]), NotStochasticError),  # gave a belief summing to 1.75
    (np.array([[np.nan, 0.5], [0.5, 0.5]]), NonFiniteError),  # gave a NaN belief
    (np.array([[1.2, 0.5], [-0.2, 0.5]]), NegativeProbabilityError),
    (np.eye(3), ShapeError),  # claims 2 states, returns a 3 x 3 matrix
])
def test_a_user_transition_is_checked(t: np.ndarray, error: type) -> None:
    prior = Categorical([0.5, 0.5], ("a", "b"))
    for f in (DiscreteBayesFilter(prior, _UserTransition(t)), LogDiscreteBayesFilter(prior, _UserTransition(t))):
        with pytest.raises(error):
            f.predict()
    b = BatchDiscreteBayesFilter([[0.5, 0.5]] * 2, _UserTransition(t), labels=("a", "b"))
    with pytest.raises(error):
        b.predict()


def test_a_right_user_transition_predicts_by_hand() -> None:
    # T = [[0.9, 0.2], [0.1, 0.8]] from (0.5, 0.5): (0.55, 0.45)
    f = DiscreteBayesFilter(Categorical([0.5, 0.5], ("a", "b")), _UserTransition(np.array([[0.9, 0.2], [0.1, 0.8]])))
    assert np.allclose(f.predict().probs, [0.55, 0.45])
