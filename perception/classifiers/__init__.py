"""Cluster classifiers: the paper's Table I models, calibration, evaluation and persistence.

Detection: :class:`RandomForestDetector` (300 trees, no depth limit, with the
exact vectorised :class:`FlatForest` evaluator), :class:`AdaBoostDetector`
(300 stumps), :class:`MLPDetector` (500, 50 ReLU), :class:`CNNDetector`
(36 and 24 3x3 filters), and :class:`MeanEnsembleDetector` (weighted mean of member
probabilities), and, beyond the paper, :class:`GradientBoostingDetector` (histogram
gradient boosting with the same exact flat evaluator). Orientation: :class:`OrientationMLP` (200 ReLU, L2).
:class:`ClusterClassifier` bundles features, model and calibrator and saves
them without pickle.
"""

from perception.classifiers.boosting import AdaBoostDetector
from perception.classifiers.calibration import (
    Calibrator,
    expected_calibration_error,
    reliability_curve,
)
from perception.classifiers.cnn import CNNDetector
from perception.classifiers.ensemble import MeanEnsembleDetector
from perception.classifiers.evaluation import Evaluation, confusion, fit_evaluate
from perception.classifiers.forest import FlatForest, RandomForestDetector
from perception.classifiers.gbdt import GradientBoostingDetector
from perception.classifiers.mlp import MLPDetector, OrientationMLP
from perception.classifiers.model import FORMAT_VERSION, MODEL_KINDS, ClusterClassifier

__all__ = [
    "AdaBoostDetector",
    "CNNDetector",
    "Calibrator",
    "ClusterClassifier",
    "Evaluation",
    "FORMAT_VERSION",
    "FlatForest",
    "GradientBoostingDetector",
    "MLPDetector",
    "MODEL_KINDS",
    "MeanEnsembleDetector",
    "OrientationMLP",
    "RandomForestDetector",
    "confusion",
    "expected_calibration_error",
    "fit_evaluate",
    "reliability_curve",
]
