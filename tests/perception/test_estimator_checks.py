"""scikit-learn's estimator checks on the wheelsense classifiers (the oracle of the estimator contract)."""

from __future__ import annotations

from typing import Any

from sklearn.utils.estimator_checks import parametrize_with_checks

from perception.classifiers import (
    AdaBoostDetector,
    GradientBoostingDetector,
    MeanEnsembleDetector,
    MLPDetector,
    OrientationMLP,
    RandomForestDetector,
)

ESTIMATORS = [
    RandomForestDetector(10, random_state=0, n_jobs=1),
    AdaBoostDetector(20, random_state=0),
    GradientBoostingDetector(20, random_state=0),
    MLPDetector((16,), max_iter=200, random_state=0),
    OrientationMLP((16,), max_iter=200, random_state=0),
    MeanEnsembleDetector((RandomForestDetector(10, random_state=0, n_jobs=1),
                          MLPDetector((16,), max_iter=200, random_state=0))),
]


def _expected_failures(estimator: Any) -> dict[str, str]:
    """Checks our contract deliberately does not follow, with the reason."""
    return {
        "check_supervised_y_2d": "a column-vector y is refused with a ShapeError naming y, not ravelled "
                                 "with a DataConversionWarning: silent reshaping hides caller bugs",
    }


@parametrize_with_checks(ESTIMATORS, expected_failed_checks=_expected_failures)  # type: ignore[misc]
def test_sklearn_estimator_checks(estimator: Any, check: Any) -> None:
    check(estimator)
