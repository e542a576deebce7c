"""Four small input checks from review round twelve's "seen, not fixed" lists."""

from __future__ import annotations

import numpy as np
import pytest

from estimation.beliefs import Categorical
from estimation.discrete import MarkovTransition
from estimation.errors import ValidationError
from estimation.kalman import (
    IMM,
    ConstantVelocity,
    IMMBank,
    KalmanFilter,
    KalmanFilterBank,
    NearlyStationary,
    PositionMeasurement,
)
from estimation.smoothing import FixedLagSmoother
from estimation.tracking import Detection


def test_a_detection_stamp_of_true_is_refused_as_trackers_t_is() -> None:
    """Detection(stamp=True) read as 1.0 s; Tracker.step(t=True) is refused."""
    with pytest.raises(ValidationError, match="stamp: .*bool"):
        Detection(True, [0.0, 0.0], np.eye(2))
    assert Detection(np.float32(1.5), [0.0, 0.0], np.eye(2)).stamp == 1.5  # control


def test_a_string_of_labels_is_refused_not_split_into_letters() -> None:
    """Categorical([.5, .5], "FS") became the states ('F', 'S'), while Categorical.uniform
    refuses "FS"; a transition's labels did the same."""
    with pytest.raises(ValidationError, match="labels: .*string 'FS'"):
        Categorical([0.5, 0.5], "FS")
    with pytest.raises(ValidationError, match="labels: .*string 'FS'"):
        MarkovTransition(np.eye(2), labels="FS")
    assert Categorical([0.5, 0.5], ["F", "S"]).labels == ("F", "S")  # control


class _HalfDim:
    """A user's own motion model with a non-integral dimension."""

    dim = 2.5

    def F(self, dt: float) -> np.ndarray:
        return np.eye(2)

    def Q(self, dt: float) -> np.ndarray:
        return np.eye(2)


@pytest.mark.parametrize("make", [
    lambda m: KalmanFilter(m, PositionMeasurement(0.1)),
    lambda m: KalmanFilterBank(m, PositionMeasurement(0.1)),
    lambda m: FixedLagSmoother(m, PositionMeasurement(0.1), lag=1.0),
])
def test_a_motion_model_of_dimension_2_5_is_refused_not_truncated(make) -> None:  # type: ignore[no-untyped-def]
    """int(2.5) = 2 made a 2-state filter of a model that says 2.5."""
    with pytest.raises(ValidationError, match=r"motion.dim: expected an integer >= 1, got 2.5"):
        make(_HalfDim())


def test_imm_models_are_read_only() -> None:
    """Assigning IMM.models had no effect (the per-mode filters are built once): it is refused
    now, as any read-only property is; reading it gives the models (control)."""
    models = (ConstantVelocity(0.5), NearlyStationary())
    T = np.array([[0.95, 0.05], [0.05, 0.95]])
    for est in (IMM(models, T, PositionMeasurement(0.1)), IMMBank(models, T, PositionMeasurement(0.1))):
        assert est.models == models
        with pytest.raises(AttributeError):
            est.models = (ConstantVelocity(5.0), NearlyStationary())  # type: ignore[misc]


def test_a_seed_sequence_or_bit_generator_seeds_a_simulation_as_default_rng_does() -> None:
    """numpy's SeedSequence.spawn pattern: Simulation(rng=SeedSequence(0)) and rng=PCG64(0) were
    refused (r12m's report); they seed as numpy.random.default_rng does, so the same draws."""
    from estimation._validation import as_generator

    for seed in (np.random.SeedSequence(7), np.random.PCG64(7)):
        assert as_generator(seed).random(3).tolist() == np.random.default_rng(7).random(3).tolist()
    with pytest.raises(ValidationError, match="rng: expected a numpy Generator"):
        as_generator(0.5)  # control
