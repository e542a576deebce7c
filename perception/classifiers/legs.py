r"""The leg detector on leg_tracker's real training bags: data, scan-context features, training, evaluation.

Data (``../shared/data/leg_tracker/training_scans``, the bags of Leigh et al., ICRA 2015):

* positives -- clusters of ``/training_scan`` in ``positive_*.bag`` whose centroid lies
  within 0.1 m of a ``/leg_cluster_positions`` pose of the same message. With the
  leg segmenter (DBSCAN at leg_tracker's 0.13 m, >= 3 points) 99.4 % of the 1852
  annotated positions have exactly one cluster within 0.1 m, nearly all at distance
  0: the annotations are centroids of the clusters leg_tracker itself extracted,
  so segmentation and matching lose almost nothing;
* negatives -- every cluster of the three scanners of ``negative_2.bag``;
* clutter -- clusters of the positive bags further than 0.5 m from every annotated
  leg. They are not used for training (an unannotated leg may be among them) but
  measure the false-positive rate in the rooms and on the scanner of the positives,
  which tells whether the detector only learned "which bag".

Features: the 15 geometric ones of :func:`perception.features.geometric_features`
plus the scan context of each cluster (:func:`scan_context_features`): the jump
distances to the neighbouring returns before and after (Arras et al., ICRA 2007),
the signed range steps to them (positive when the neighbour is behind, i.e. the
cluster occludes it) and the beam gaps to them (invalid beams between). A leg is a
small object in front of the background; on validation data these columns raise
the best F1 from 0.61 to 0.81 (measured on the scans as recorded, before the synthetic
backgrounds below). The positive bags were recorded in open
space and the negative one in rooms, so the background behind a cluster tells the bags
apart; the shipped model is therefore also trained on each scan with its no-return beams
filled by a synthetic wall (:func:`leg_data` ``backgrounds``, :data:`LEG_TRAINING_BACKGROUNDS`).

Splits: scans are cut into time blocks of :data:`BLOCK_SCANS` consecutive scans per
bag (the three scanners of ``negative_2.bag`` at the same instants share a block);
the held-out test part is one fold of a 10-fold ``StratifiedGroupKFold`` over the
blocks and the 4 validation folds are grouped the same way, so no test cluster has a
neighbouring frame in training. The threshold is the best F1 on the out-of-fold
validation predictions; nothing is chosen on the test part.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from estimation._validation import is_finite_real
from estimation.errors import ValidationError
from perception.classifiers.base import ClassifierBase
from perception.classifiers.calibration import Calibrator
from perception.classifiers.model import ClusterClassifier
from perception.classifiers.train import DATA_DIR, LEG_SEGMENTER, leg_model
from perception.features import CONTEXT_FEATURE_NAMES, FeatureExtractor, geometric_features, scan_features
from perception.scan import LaserScan
from perception.segmentation import Segment, Segmenter

__all__ = [
    "BLOCK_SCANS",
    "BACKGROUND_MARGIN",
    "LEG_TRAINING_BACKGROUNDS",
    "LEG_TRAINING_EVERY",
    "LEG_TRAINING_MIRROR",
    "with_background",
    "LegData",
    "LegEvaluation",
    "scan_context_features",
    "leg_data",
    "leg_extractor",
    "fit_leg_detector",
    "train_leg_detector",
    "report_lines",
]

#: Consecutive scans of one bag that form one group of the grouped splits.
BLOCK_SCANS = 40

#: Beam steps the shipped leg model is trained on: the bags' own scans only. Trained also on
#: every 2nd and every 3rd beam (``every=(1, 2, 3)``), the cluster-level validation F1 of the
#: ten grouped outer splits is 0.835 / 0.841 / 0.842 at steps 1 / 2 / 3 against 0.834 / 0.755 /
#: 0.717, but its threshold falls (0.53 -> 0.44) and on simulated people at the bags' own
#: 0.35 deg the whole tracker's false positives grow 5-fold (``docs/detection.md``, "Real data"):
#: not shipped. (Figures of the model trained without :data:`LEG_TRAINING_BACKGROUNDS`; not
#: re-measured since.)
LEG_TRAINING_EVERY: tuple[int, ...] = (1,)

#: Whether the shipped leg model is trained on the mirror images of the scans too: no. Its
#: scan-context columns swap sides in a mirrored scan; trained on the bags' own scans only, its
#: held-out F1 of the ten grouped outer folds is 0.844 as recorded and 0.772 mirrored, trained also
#: on the mirror images 0.830 and 0.829, and the mean validation F1 over both views is 0.826 against
#: 0.798 (``tools/leg_mirror.py``, review round six). But through the whole people tracker on the
#: simulated ward corridors at the bags' own 0.35 deg (the scan-level check that kept the coarser
#: copies out too) it is a little worse, MOTA 0.32 / 0.31 against 0.35 / 0.34 (``docs/detection.md``,
#: "Real data"), so by the same rule it is opt-in: ``train_leg_detector(..., mirror=True)``.
#: (Figures of the model trained without :data:`LEG_TRAINING_BACKGROUNDS`; not re-measured since.)
LEG_TRAINING_MIRROR: bool = False


#: Copies of each training scan read with a synthetic background (:func:`leg_data` ``backgrounds``)
#: that the shipped leg model is trained on: one. The positive bags were recorded in open space
#: (most beams behind the legs have no return) and the negative one in rooms, so trained on the
#: scans as recorded the model read "a return right behind the cluster" (beam gap one beam instead
#: of 10 deg) as "not a leg": a leg pair at 2 m scored P(leg) 0.94 with nothing behind and 0.13
#: with a wall at 25 or 6 m (threshold 0.43), and on the real demo bag (first 300 scans, every
#: 3rd) it found 1.33 legs a scan as recorded and 0.02 with the no-return beams at 5.5 m.
#: Every scan (legs and negatives alike) is also read once with those beams filled by a wall at a
#: range drawn per scan. Choice rule, fixed before any test figure: the mean of the out-of-fold
#: validation F1 as recorded and with a synthetic background (test fold 0's 4 inner folds):
#: 0.472 (0.826 / 0.118) trained as recorded, **0.669** (0.754 / 0.585) with one copy, 0.653
#: (0.729 / 0.577) with two, 0.541 (0.544 / 0.538) without the context columns. The price is on
#: the scans as recorded: held-out F1 0.758 against 0.920 (precision 0.614 against 0.869, recall
#: 0.989 against 0.977; 2.4 % of the held-out negatives pass, 0.6 % before); with a background the
#: held-out F1 is 0.585 against 0.155. The leg pair scores 0.89 / 0.65 with nothing behind and
#: 0.53 with a wall at 25 or 6 m, 0.39 at 3.5 m (threshold 0.34); the demo bag gives 1.65 legs a
#: scan as recorded, 1.29 with the no-return beams at 5.5 m and 1.23 at 4 m.
LEG_TRAINING_BACKGROUNDS: int = 1

#: The synthetic background of :func:`leg_data` lies at least this far (m) behind the scan's
#: nearest cluster.
BACKGROUND_MARGIN = 0.5

#: Scan-to-scan noise of the synthetic background: that of :func:`perception.scan.urg04lx`, the
#: leg_tracker bags' scanner (sigma 6 mm plus 0.05 % of the range, 1 mm steps).
_BACKGROUND_SIGMA, _BACKGROUND_SIGMA_REL, _BACKGROUND_STEP = 0.006, 0.0005, 0.001


def with_background(scan: LaserScan, distance: float, rng: np.random.Generator | None = None) -> LaserScan:
    r"""``scan`` with every beam without a valid return given one at ``distance`` (plus noise).

    The filled beams read :math:`r = q\,\mathrm{round}((d + \epsilon) / q)`,
    :math:`\epsilon \sim N(0, \sigma_0^2 + (\sigma_r d)^2)` with the noise of
    :func:`perception.scan.urg04lx` (:math:`\sigma_0` = 6 mm, :math:`\sigma_r` = 0.05 %, :math:`q` = 1 mm),
    kept inside ``[range_min, range_max)``; no noise when ``rng`` is None. The valid returns are
    unchanged: a scene whose open space ends in a wall (a circle round the scanner) at ``distance``.

    Parameters
    ----------
    scan : LaserScan
    distance : float
        Range of the background, metres, in ``[range_min, range_max)``.
    rng : numpy.random.Generator, optional
        Noise source; None: the background lies exactly at ``distance``.

    Returns
    -------
    LaserScan
        The same beams, ``ranges`` filled.

    Raises
    ------
    ValidationError
        ``scan`` is not a LaserScan, or ``distance`` is no real number (text, a bool) or lies
        outside ``[range_min, range_max)`` or at 0.
    """
    from dataclasses import replace

    if not isinstance(scan, LaserScan):
        raise ValidationError(f"scan: expected a LaserScan, got {type(scan).__name__}")
    if not (is_finite_real(distance) and max(scan.range_min, 0.0) < distance < scan.range_max) and not (
            is_finite_real(distance) and distance == scan.range_min > 0.0):
        raise ValidationError(f"distance: expected a range in [{scan.range_min}, {scan.range_max}) above 0, "
                              f"got {distance!r}")
    hole = ~scan.valid
    r = np.array(scan.ranges, dtype=float)
    fill = np.full(int(hole.sum()), float(distance))
    if rng is not None:
        sd = np.hypot(_BACKGROUND_SIGMA, _BACKGROUND_SIGMA_REL * distance)
        fill = np.round((fill + rng.normal(0.0, sd, fill.size)) / _BACKGROUND_STEP) * _BACKGROUND_STEP
    # A valid return lies in [range_min, range_max): keep the noisy ones there.
    hi = np.nextafter(scan.range_max, -np.inf) if np.isfinite(scan.range_max) else np.inf
    r[hole] = np.clip(fill, max(scan.range_min, np.nextafter(0.0, 1.0)), hi)
    return replace(scan, ranges=r)


def scan_context_features(scan: LaserScan, segments: Sequence[Segment]) -> NDArray[np.float64]:
    r"""The neighbouring returns of each cluster, shape (M, 6); columns :data:`CONTEXT_FEATURE_NAMES`.

    For a cluster with first beam :math:`b_0` and last beam :math:`b_1` (indices
    into ``scan.ranges``), let :math:`q^-` be the valid return of the largest beam
    :math:`k^- < b_0` and :math:`q^+` that of the smallest :math:`k^+ > b_1`, and
    :math:`p_0, p_1` the returns of :math:`b_0, b_1`. With the window
    :math:`D = 3` m, :math:`G = 10^\circ` and :math:`\Delta\theta` = ``|angle_increment|``:

    - ``jump_before`` :math:`\min(\|q^- - p_0\|, D)`, ``jump_after`` :math:`\min(\|q^+ - p_1\|, D)`;
    - ``range_step_before`` :math:`\mathrm{clip}(\|q^-\| - \|p_0\|, -D, D)`, ``range_step_after``
      likewise with :math:`q^+, p_1` (positive: the neighbour is behind the cluster);
    - ``beam_gap_before`` :math:`\min((b_0 - k^-)\,\Delta\theta, G)`, ``beam_gap_after``
      :math:`\min((k^+ - b_1)\,\Delta\theta, G)` in rad (one beam spacing for an adjacent valid beam).

    A side is open when it has no neighbour or the neighbour is more than :math:`G`
    round; then jump and step are :math:`D` and the gap is :math:`G`. On a
    :attr:`~perception.scan.LaserScan.full_circle` scan the beams are taken round the ring
    (beam :math:`B - 1` neighbours beam 0), so a cluster next to the scan's first or last
    beam reads its neighbour across the seam: the columns do not depend on where the
    driver starts the ring. The window
    makes the columns independent of the scanner's maximum range and beam count:
    beyond :math:`D` a far wall and no return at all read the same.

    Parameters
    ----------
    scan : LaserScan
    segments : sequence of Segment
        Clusters of ``scan`` (beam indices into ``scan.ranges``).

    Returns
    -------
    ndarray, shape (M, 6)

    Raises
    ------
    ValidationError
        ``scan`` is not a LaserScan.
    ShapeError
        A segment's beam indices lie outside the scan.
    """
    if not isinstance(scan, LaserScan):
        raise ValidationError(f"scan: expected a LaserScan, got {type(scan).__name__}")
    if len(segments) == 0:
        return np.zeros((0, len(CONTEXT_FEATURE_NAMES)))
    # One implementation for both detectors: the first six scan-level columns are these.
    return scan_features(scan, segments)[:, : len(CONTEXT_FEATURE_NAMES)]


@dataclass(frozen=True)
class LegData:
    """Clusters of the leg_tracker bags with their labels, scan context and split groups.

    Attributes
    ----------
    clusters : list of Segment, length N
    labels : ndarray of str, shape (N,)
        ``"leg"`` (annotated), ``"other"`` (``negative_2.bag``) or ``"clutter"``
        (positive bags, > 0.5 m from every annotated leg; evaluation only).
    context : ndarray, shape (N, 6)
        :func:`scan_context_features` of each cluster in its scan.
    group : ndarray of int, shape (N,)
        Time block (:data:`BLOCK_SCANS` scans of one bag).
    source : ndarray of str, shape (N,)
        Bag file name (and topic for the negatives).
    step : ndarray of int, shape (N,)
        The beam step the cluster's scan was read with (1: the bags' own scans; see
        :func:`leg_data` ``every``), negative for a mirrored copy (``mirror``).
    background : ndarray of float, shape (N,)
        Range (m) of the synthetic background the cluster's scan was read with
        (:func:`leg_data` ``backgrounds``); 0 for the scans as recorded. None at
        construction: all 0.
    """

    clusters: list[Segment]
    labels: NDArray[np.str_]
    context: NDArray[np.float64]
    group: NDArray[np.int64]
    source: NDArray[np.str_]
    step: NDArray[np.int64]
    background: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        if self.background is None:
            object.__setattr__(self, "background", np.zeros(len(self.clusters)))

    def subset(self, idx: NDArray[np.intp]) -> LegData:
        """The clusters at ``idx``.

        Parameters
        ----------
        idx : ndarray of int, shape (K,)
            Integer positions of the clusters to keep, in the order wanted (a boolean
            mask is not supported: ``clusters`` is indexed element by element).

        Returns
        -------
        LegData
            The ``K`` clusters with their labels, context, groups, sources, steps and backgrounds.
        """
        assert self.background is not None  # filled by __post_init__
        return LegData([self.clusters[i] for i in idx], self.labels[idx], self.context[idx],
                       self.group[idx], self.source[idx], self.step[idx], self.background[idx])


def leg_data(root: str | Path | None = None, match_radius: float = 0.1, clutter_radius: float = 0.5,
             progress: bool = False, every: Sequence[int] = (1,), mirror: bool = False,
             backgrounds: int = 0, background_seed: int = 0) -> LegData:
    """Read the leg_tracker training bags into a :class:`LegData` (see the module docstring).

    Parameters
    ----------
    root : str or Path, optional
        Folder of the bags; ``../shared/data/leg_tracker/training_scans`` by default.
    match_radius : float
        A cluster is a leg when its centroid is within this distance (m) of an
        annotated position of the same message.
    clutter_radius : float
        Clusters of positive bags further than this from every annotated leg are clutter.
    progress : bool
        tqdm bar over the bags.
    every : sequence of int
        Read each scan once per entry ``k``, keeping every ``k``-th beam
        (:meth:`~perception.scan.LaserScan.decimated`): the same scene seen by a scanner
        ``k`` times coarser. The copies share their scan's split group, and ``k`` is
        stored in :attr:`LegData.step` (negated for the mirrored copies).
    mirror : bool
        Also read each of those scans mirrored (:meth:`~perception.scan.LaserScan.mirrored`,
        annotations :math:`(x, y) \\to (x, -y)`): the same scene with left and right swapped, which
        the scan-context columns (neighbours before and after a cluster) tell apart. The copies
        share their scan's split group; their :attr:`LegData.step` is :math:`-k`.
    backgrounds : int
        Also read each of those scans ``backgrounds`` times with its beams without a return
        filled by a synthetic background (:func:`with_background`, with noise) at a range drawn
        uniformly from [nearest cluster + :data:`BACKGROUND_MARGIN`, ``range_max``) of the scan:
        the same clusters in front of a wall instead of open space. The copy is segmented again
        and its clusters labelled by the same rule (a leg that merges with the background is no
        longer matched; the clusters the background adds to a positive bag lie further than
        ``clutter_radius`` from the legs: clutter, not trained on); the copies share their scan's
        split group and :attr:`LegData.step`; :attr:`LegData.background` holds the drawn range.
    background_seed : int
        Seed of the backgrounds' ranges and noise; each scan's draw depends only on the seed,
        the bag's place among the sorted ``positive_*.bag`` of ``root`` (or the topic of
        ``negative_2.bag``), the scan's index, its view (``every``, ``mirror``) and the copy, so
        it is reproducible.

    Returns
    -------
    LegData
        The matched leg clusters and clutter of the positive bags, then every cluster of
        the three scanners of ``negative_2.bag``; each scan read ascending and segmented
        with :data:`~perception.classifiers.train.LEG_SEGMENTER`.

    Raises
    ------
    ValidationError
        ``root`` (or the default folder) is not a directory.
    """
    from scipy.spatial import cKDTree
    from tqdm.auto import tqdm

    from perception.io import read_pose_arrays, read_scans

    d = Path(root) if root is not None else DATA_DIR / "leg_tracker" / "training_scans"
    if not d.is_dir():
        raise ValidationError(f"root: expected the folder of leg_tracker's training bags, got {d}")
    seg = Segmenter(**LEG_SEGMENTER)  # type: ignore[arg-type]
    clusters: list[Segment] = []
    labels: list[str] = []
    ctx: list[NDArray[np.float64]] = []
    group: list[int] = []
    source: list[str] = []
    step: list[int] = []
    background: list[float] = []
    if isinstance(backgrounds, bool) or not isinstance(backgrounds, (int, np.integer)) or backgrounds < 0:
        raise ValidationError(f"backgrounds: expected a non-negative integer, got {backgrounds!r}")

    def views(scan: LaserScan, segs: list[Segment], key: tuple[int, ...]
              ) -> list[tuple[LaserScan, list[Segment], float]]:
        # The scan as read, then its copies in front of a synthetic background (drawn per scan).
        out = [(scan, segs, 0.0)]
        if backgrounds and segs:
            near = min(float(np.mean(np.hypot(s.points[:, 0], s.points[:, 1]))) for s in segs)
            hi = float(min(scan.range_max, 1e3))
            lo = min(near + BACKGROUND_MARGIN, 0.99 * hi)
            for b in range(backgrounds):
                rng = np.random.default_rng((background_seed, *key, b))
                r = float(rng.uniform(lo, hi))
                bg = with_background(scan, r, rng)
                out.append((bg, seg.segment(bg), r))
        return out

    g0 = 0
    bags = sorted(d.glob("positive_*.bag"))
    for ib, f in enumerate(tqdm(bags, desc="positive bags", disable=not progress)):
        poses = read_pose_arrays(f, "/leg_cluster_positions")
        n = 0
        # The two topics are published in lock-step; their header stamps differ, so pair by index.
        for i, (full, (_, legs)) in enumerate(zip(read_scans(f, "/training_scan"), poses, strict=False)):
            n = i + 1
            for k, flip in ((k, f) for k in every for f in ((False, True) if mirror else (False,))):
                # the features read points counter-clockwise, as LaserDetector.detect does
                scan = full.ascending().decimated(k)
                at = legs[:, :2]
                if flip:
                    scan, at = scan.mirrored().ascending(), at * np.array([1.0, -1.0])
                if legs.shape[0] == 0:
                    continue
                tree = cKDTree(at)
                for view, segs, r_bg in views(scan, seg.segment(scan), (0, ib, i, k, int(flip))):
                    if not segs:
                        continue
                    dist, _ = tree.query(np.array([s.centroid for s in segs]))
                    lab = np.where(dist < match_radius, "leg", np.where(dist > clutter_radius, "clutter", ""))
                    keep = np.flatnonzero(lab != "")
                    if keep.size == 0:
                        continue
                    ctx.append(scan_context_features(view, segs)[keep])
                    clusters += [segs[j] for j in keep]
                    labels += list(lab[keep])
                    group += [g0 + i // BLOCK_SCANS] * keep.size
                    source += [f.name] * keep.size
                    step += [-k if flip else k] * keep.size
                    background += [r_bg] * keep.size
        g0 += n // BLOCK_SCANS + 1
    neg = d / "negative_2.bag"
    for it, topic in enumerate(("/left_scan", "/rear_scan", "/right_scan")):
        for i, full in enumerate(read_scans(neg, topic)):
            for k, flip in ((k, f) for k in every for f in ((False, True) if mirror else (False,))):
                scan = full.ascending().decimated(k)
                if flip:
                    scan = scan.mirrored().ascending()
                for view, segs, r_bg in views(scan, seg.segment(scan), (1, it, i, k, int(flip))):
                    if not segs:
                        continue
                    clusters += segs
                    labels += ["other"] * len(segs)
                    ctx.append(scan_context_features(view, segs))
                    # The three scanners see the same instants: one block holds all three.
                    group += [g0 + i // BLOCK_SCANS] * len(segs)
                    source += [f"{neg.name}:{topic}"] * len(segs)
                    step += [-k if flip else k] * len(segs)
                    background += [r_bg] * len(segs)
    return LegData(clusters, np.asarray(labels, dtype=str), np.vstack(ctx),
                   np.asarray(group, dtype=np.int64), np.asarray(source, dtype=str), np.asarray(step, dtype=np.int64),
                   np.asarray(background, dtype=np.float64))


def leg_extractor() -> FeatureExtractor:
    """The 15 geometric features followed by the 6 scan-context columns.

    Returns
    -------
    FeatureExtractor
        ``FeatureExtractor(None, True, context=True)``: no raster, the geometric
        features, and the scan-context columns; 21 columns in all.
    """
    return FeatureExtractor(None, True, context=True)


@dataclass(frozen=True)
class LegEvaluation:
    """Held-out and validation scores of a leg detector.

    ``*_test`` are on the held-out blocks at ``threshold``, at the bags' own resolution;
    ``validation_f1`` is the best out-of-fold F1 that chose it; ``clutter_fp_rate`` is the
    fraction of the held-out clutter clusters (positive bags, no annotated leg within 0.5 m)
    scored at least ``threshold``, ``negative_fp_rate`` the same for held-out negatives;
    ``by_step`` the held-out (precision, recall, F1) at ``threshold`` of the scans read with
    every ``k``-th beam, for each ``k`` of the data (:func:`leg_data` ``every``);
    ``background_test`` the same for the held-out copies read with a synthetic background
    (:func:`leg_data` ``backgrounds``), at the bags' own resolution.

    Attributes
    ----------
    threshold : float
        Decision threshold on the calibrated leg probability (best validation F1).
    validation_f1 : float
        Best out-of-fold F1, reached at ``threshold``.
    precision_test, recall_test, f1_test : float
        Held-out scores at ``threshold`` (clutter excluded).
    precision_test_05, recall_test_05, f1_test_05 : float
        Held-out scores at a calibrated probability of 0.5.
    negative_fp_rate : float
        Fraction of held-out ``"other"`` clusters scored at least ``threshold``.
    clutter_fp_rate : float
        Fraction of held-out clutter clusters scored at least ``threshold`` (0 when there
        are none).
    n_train : int
        Training clusters (clutter excluded, all beam steps).
    n_test : int
        Scored held-out clusters at the bags' own resolution (legs and negatives).
    n_test_legs : int
        Legs among them.
    n_test_clutter : int
        Held-out clutter clusters at the bags' own resolution.
    by_step : dict of int to (float, float, float)
        Held-out (precision, recall, F1) at ``threshold`` per beam step ``k`` (negative
        ``k``: mirrored copies), scans without a synthetic background.
    validation_f1_recorded : float
        Out-of-fold F1 at ``threshold`` of the validation clusters of the bags' own scans as
        recorded (step 1, no synthetic background).
    validation_f1_background : float
        The same for their copies with a synthetic background, scored by the fold models whether
        or not they were trained on such copies (NaN when the data has none).
    background_test : (float, float, float) or None
        Held-out (precision, recall, F1) at ``threshold`` of the copies with a synthetic
        background at step 1 (clutter excluded); None when the data has none.
    """

    threshold: float
    validation_f1: float
    precision_test: float
    recall_test: float
    f1_test: float
    precision_test_05: float
    recall_test_05: float
    f1_test_05: float
    negative_fp_rate: float
    clutter_fp_rate: float
    n_train: int
    n_test: int
    n_test_legs: int
    n_test_clutter: int
    by_step: dict[int, tuple[float, float, float]] = field(default_factory=dict)
    validation_f1_recorded: float = float("nan")
    validation_f1_background: float = float("nan")
    background_test: tuple[float, float, float] | None = None


def _prf(y: NDArray[np.bool_], pred: NDArray[np.bool_]) -> tuple[float, float, float]:
    tp = float(np.sum(y & pred))
    p = tp / max(float(pred.sum()), 1.0)
    r = tp / max(float(y.sum()), 1.0)
    return p, r, 2 * p * r / max(p + r, 1e-12)


def fit_leg_detector(data: LegData, seed: int = 0, n_test_folds: int = 10, n_splits: int = 4,
                     with_context: bool = True, test_fold: int = 0, progress: bool = False,
                     make_model: Callable[[int], ClassifierBase] = leg_model,
                     train_backgrounds: bool = True,
                     ) -> tuple[ClusterClassifier, LegEvaluation]:
    r"""Grouped test split, grouped CV, isotonic calibration, best-F1 threshold, refit.

    The test part is fold ``test_fold`` of ``StratifiedGroupKFold(n_test_folds)`` over
    ``data.group`` (clutter excluded from training); the calibrator is fitted on the
    ``n_splits`` out-of-fold predictions and the threshold maximises
    :math:`F_1 = 2PR/(P+R)` on those calibrated predictions; the returned model is
    refitted on the whole training part. ``with_context=False`` drops the
    scan-context columns (the geometric-only baseline, same splits). ``make_model(seed)``
    builds each fold's model and the refit (default :func:`~perception.classifiers.train.leg_model`;
    :func:`~perception.classifiers.train.leg_forest` is the one shipped before).
    Copies with a synthetic background (:func:`leg_data` ``backgrounds``) are trained on
    unless ``train_backgrounds=False``; then they are only scored, by the model of the
    validation fold of their group and by the refit, so that a model trained on the scans
    as recorded is measured on the same clusters.

    Parameters
    ----------
    data : LegData
        The clusters, labels, scan context and groups (:func:`leg_data`).
    seed : int, optional
        Seed of both grouped splits and of ``make_model`` (default 0).
    n_test_folds : int, optional
        Folds of the outer split; one of them is held out (default 10).
    n_splits : int, optional
        Validation folds within the training part (default 4).
    with_context : bool, optional
        Use the scan-context columns (default ``True``).
    test_fold : int, optional
        Which outer fold is held out, in ``[0, n_test_folds)`` (default 0). The split is
        drawn on the clusters of the bags' own scans (step 1); all copies of a held-out
        block go with it.
    progress : bool, optional
        tqdm bar over the validation folds.
    make_model : callable, optional
        ``make_model(seed)`` returns an unfitted classifier.
    train_backgrounds : bool, optional
        Train on the copies with a synthetic background (default ``True``).

    Returns
    -------
    ClusterClassifier, LegEvaluation
        The refitted model with its extractor and calibrator, classes ``["leg",
        "other"]``; and its held-out and validation scores.

    Raises
    ------
    ValidationError
        ``test_fold`` outside ``[0, n_test_folds)``, or a refitted model whose classes are
        not ``["leg", "other"]``.
    """
    from sklearn.metrics import precision_recall_curve
    from sklearn.model_selection import StratifiedGroupKFold
    from tqdm.auto import tqdm

    ext = leg_extractor() if with_context else FeatureExtractor(None, True)
    x = ext.transform(data.clusters, geometric_features(data.clusters), data.context if with_context else None)
    lab = data.labels
    train_ok = lab != "clutter"
    y_all = lab == "leg"
    outer = StratifiedGroupKFold(n_splits=n_test_folds, shuffle=True, random_state=seed)
    if not 0 <= test_fold < n_test_folds:
        raise ValidationError(f"test_fold: expected an integer in [0, {n_test_folds}), got {test_fold}")
    # The held-out blocks are drawn from the bags' own scans; their coarser copies go with them.
    step = data.step
    assert data.background is not None  # filled by LegData.__post_init__
    has_bg = data.background > 0
    native = np.flatnonzero((step == 1) & ~has_bg)
    _, te_native = list(outer.split(x[native], y_all[native], data.group[native]))[test_fold]
    held = np.isin(data.group, data.group[native[te_native]])
    fit_ok = train_ok & (has_bg <= train_backgrounds)
    tr = np.flatnonzero(~held & fit_ok)
    extra = np.flatnonzero(~held & train_ok & ~fit_ok)  # copies scored, not trained on
    te = np.flatnonzero(held)
    y_tr = np.where(y_all[tr], "leg", "other")
    oof = np.zeros(tr.size)
    oof_extra = np.zeros(extra.size)
    folds = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    for a, b in tqdm(list(folds.split(x[tr], y_tr, data.group[tr])), desc="leg folds", disable=not progress):
        m = make_model(seed).fit(x[tr][a], y_tr[a])
        col = list(m.classes_).index("leg")
        oof[b] = m.predict_proba(x[tr][b])[:, col]
        mine = np.isin(data.group[extra], data.group[tr[b]])
        if np.any(mine):
            oof_extra[mine] = m.predict_proba(x[extra[mine]])[:, col]
    classes = np.array(["leg", "other"])
    oof2 = np.column_stack((oof, 1.0 - oof))
    calib = Calibrator("isotonic").fit(oof2, (y_tr == "other").astype(np.int64))
    p, r, t = precision_recall_curve(y_tr == "leg", calib.transform(oof2)[:, 0])
    f1 = 2 * p * r / np.maximum(p + r, 1e-12)
    best = int(np.argmax(f1[:-1]))
    thr = float(t[best])
    # Validation F1 at the threshold, as recorded and with a synthetic background.
    val = np.concatenate((tr, extra))
    val_p = calib.transform(np.column_stack((np.concatenate((oof, oof_extra)),
                                             1.0 - np.concatenate((oof, oof_extra)))))[:, 0]
    view_rec = (step[val] == 1) & ~has_bg[val]
    view_bg = (step[val] == 1) & has_bg[val]
    f1_rec = _prf(y_all[val][view_rec], val_p[view_rec] >= thr)[2]
    f1_bg = _prf(y_all[val][view_bg], val_p[view_bg] >= thr)[2] if np.any(view_bg) else float("nan")
    model = make_model(seed).fit(x[tr], y_tr)
    if list(model.classes_) != list(classes):
        raise ValidationError(f"classes: expected {list(classes)}, got {list(model.classes_)}")
    clf = ClusterClassifier(ext, model, calib)
    prob_all = calib.transform(model.predict_proba(x[te]))[:, 0]
    bg_te = has_bg[te]
    by_step = {int(k): _prf(lab[te][(step[te] == k) & ~bg_te & (lab[te] != "clutter")] == "leg",
                            prob_all[(step[te] == k) & ~bg_te & (lab[te] != "clutter")] >= thr)
               for k in np.unique(step[te][~bg_te])}
    bg_view = (step[te] == 1) & bg_te & (lab[te] != "clutter")
    bg_test = _prf(lab[te][bg_view] == "leg", prob_all[bg_view] >= thr) if np.any(bg_view) else None
    own = (step[te] == 1) & ~bg_te
    prob, lt = prob_all[own], lab[te][own]
    scored = lt != "clutter"
    yt = lt[scored] == "leg"
    pt, rt, ft = _prf(yt, prob[scored] >= thr)
    p5, r5, f5 = _prf(yt, prob[scored] >= 0.5)
    ev = LegEvaluation(
        threshold=thr, validation_f1=float(f1[best]), precision_test=pt, recall_test=rt, f1_test=ft,
        precision_test_05=p5, recall_test_05=r5, f1_test_05=f5,
        negative_fp_rate=float(np.mean(prob[lt == "other"] >= thr)),
        clutter_fp_rate=float(np.mean(prob[lt == "clutter"] >= thr)) if np.any(lt == "clutter") else 0.0,
        n_train=int(tr.size), n_test=int(scored.sum()), n_test_legs=int(yt.sum()),
        n_test_clutter=int(np.sum(lt == "clutter")), by_step=by_step,
        validation_f1_recorded=float(f1_rec), validation_f1_background=float(f1_bg), background_test=bg_test)
    return clf, ev


def train_leg_detector(out_dir: str | Path, seed: int = 0, root: str | Path | None = None,
                       progress: bool = False, every: Sequence[int] = LEG_TRAINING_EVERY,
                       mirror: bool = LEG_TRAINING_MIRROR,
                       backgrounds: int = LEG_TRAINING_BACKGROUNDS) -> LegEvaluation:
    """Fit the leg detector (:func:`fit_leg_detector` on :func:`leg_data` with ``every``,
    ``mirror`` and ``backgrounds``) and save it as ``leg_*`` in ``out_dir``.

    Parameters
    ----------
    out_dir : path
        The model folder.
    seed : int
    root : path, optional
        Folder of leg_tracker's training bags (default under :data:`~perception.classifiers.train.DATA_DIR`).
    progress : bool
    every : sequence of int
        Beam steps (:func:`leg_data`).
    mirror : bool
        Also train on the scans' mirror images (:data:`LEG_TRAINING_MIRROR`).
    backgrounds : int
        Copies of each scan with a synthetic background (:data:`LEG_TRAINING_BACKGROUNDS`,
        drawn with ``background_seed=seed``).

    Returns
    -------
    LegEvaluation
        Held-out figures of test fold 0 (``by_step`` -1: its mirror images; ``background_test``:
        its copies with a synthetic background).
    """
    from dataclasses import asdict

    from perception.pipeline import LaserDetector

    clf, ev = fit_leg_detector(leg_data(root, progress=progress, every=every, mirror=mirror,
                                        backgrounds=backgrounds, background_seed=seed), seed, progress=progress)
    clf.metadata = {"trained_on": "leg_tracker training_scans", "beam_steps": list(every), "mirrored": mirror,
                    "backgrounds": backgrounds, "background_margin": BACKGROUND_MARGIN,
                    "seed": seed,
                    "threshold": ev.threshold,
                    "threshold_rule": "best F1 on 4-fold out-of-fold validation, grouped by time block",
                    "metrics": asdict(ev)}
    LaserDetector(Segmenter(**LEG_SEGMENTER), clf, None,  # type: ignore[arg-type]
                  target="leg", threshold=ev.threshold).save(out_dir, "leg")
    return ev


def report_lines(ev: LegEvaluation, baseline: LegEvaluation | None = None) -> list[str]:
    """Markdown rows (decision rule | precision | recall | F1) of ``ev`` (and a geometric-only baseline).

    Parameters
    ----------
    ev : LegEvaluation
        The detector with scan context.
    baseline : LegEvaluation, optional
        A geometric-only detector; its row at its own threshold comes first.

    Returns
    -------
    list of str
        Table rows without header, three decimals: the baseline (if given), then ``ev``
        at calibrated p >= 0.5 and at its threshold.
    """
    rows = []
    if baseline is not None:
        rows.append(f"| geometric features only, p >= {baseline.threshold:.2f} (best validation F1) | "
                    f"{baseline.precision_test:.3f} | {baseline.recall_test:.3f} | {baseline.f1_test:.3f} |")
    rows += [
        f"| + scan context, calibrated p >= 0.5 | {ev.precision_test_05:.3f} | {ev.recall_test_05:.3f} | "
        f"{ev.f1_test_05:.3f} |",
        f"| + scan context, calibrated p >= {ev.threshold:.2f} (best validation F1; shipped) | "
        f"{ev.precision_test:.3f} | {ev.recall_test:.3f} | {ev.f1_test:.3f} |",
    ]
    return rows
