"""Multi-target tracking: detections in, tracks out.

See ``docs/tracking.md``. The pieces, each usable on its own:

* :class:`Detection` (input) and :class:`Track` / :class:`TrackReport` (output);
* :mod:`~estimation.tracking.gating` (chi-square Mahalanobis gates, KD-tree pre-gating);
* :mod:`~estimation.tracking.association` (GNN, JPDA);
* :mod:`~estimation.tracking.management` (M-of-N, deletion, score);
* :mod:`~estimation.tracking.kinematics` (CV and IMM on the batched Kalman bank);
* :mod:`~estimation.tracking.heading` (discrete Bayes heading filter);
* :mod:`~estimation.tracking.existence` (two-state existence filter);
* :mod:`~estimation.tracking.detectability` (a detection probability that falls with range);
* :mod:`~estimation.tracking.legs` (people from leg pairs);
* :mod:`~estimation.tracking.io` (JSON-lines track files and their scoring);
* :class:`Tracker` composing them.
"""

from estimation.tracking.association import Assignment, JpdaWeights, gnn, jpda
from estimation.tracking.detectability import RangeDetectionProbability
from estimation.tracking.detection import Detection
from estimation.tracking.existence import ExistenceModel
from estimation.tracking.gating import GatedPairs, chi2_threshold, gate
from estimation.tracking.heading import HeadingModel, neighbour_confusion
from estimation.tracking.io import TrackWriter, read_tracks_jsonl, score_tracks_jsonl
from estimation.tracking.legs import pair_legs
from estimation.tracking.management import ManagementPolicy, sprt_reject_threshold, sprt_threshold
from estimation.tracking.track import Track, TrackReport, TrackStatus
from estimation.tracking.tracker import ObjectClass, Tracker, sensor_from_world, world_from_sensor

__all__ = [
    "Assignment",
    "Detection",
    "ExistenceModel",
    "GatedPairs",
    "HeadingModel",
    "JpdaWeights",
    "ManagementPolicy",
    "sprt_reject_threshold",
    "sprt_threshold",
    "ObjectClass",
    "RangeDetectionProbability",
    "Track",
    "TrackReport",
    "TrackStatus",
    "TrackWriter",
    "Tracker",
    "chi2_threshold",
    "gate",
    "gnn",
    "jpda",
    "neighbour_confusion",
    "pair_legs",
    "read_tracks_jsonl",
    "score_tracks_jsonl",
    "sensor_from_world",
    "world_from_sensor",
]
