r"""Labelled cluster datasets from simulated scans, the way the paper built its data.

Each trial simulates one wheelchair run in a room (or a corridor scene), each
frame is segmented with :class:`perception.segmentation.Segmenter`, and each
cluster gets the class of the object whose footprint contains its centroid
(the paper: "segmented object clusters can be automatically labelled as
wheelchairs if their centroid coincides with the pre-set coordinates"). A
centroid inside no footprint takes the nearest footprint within
``label_margin``, else ``"background"``. Wheelchair clusters carry their
relative orientation

.. math:: \alpha = \operatorname{wrap}(\psi - \operatorname{atan2}(s_y - c_y, s_x - c_x))

(:func:`estimation.orientation.relative_orientation`) and its class in the
six- and eight-class schemes (-1 where none applies or not a wheelchair).

Trials (default, "rooms"): the paper's 50 trials of 10-200 frames, split
between ``room_a`` and ``room_b``. A trial picks one of the room's 14
positions and a single-DOF run kind with the probabilities of the paper's
Table IV (plus a few back-45 runs for the eight-class scheme), or a still
chair; 0-2 people walk and 0-3 extra props stand in the room. The corridor
("corridor") draws the number of wheelchairs, walkers and people per frame and
the wheelchairs' ranges from the DROW v2 label statistics
(``perception/scenarios/drow_stats.json``, see :mod:`perception.simulation.drow`).
"""

from __future__ import annotations

import hashlib
import json
import numbers
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from estimation.errors import DataFormatError, ShapeError, ValidationError
from estimation.orientation import EIGHT_CLASS, SIX_CLASS, relative_orientation
from perception.features import SCAN_FEATURE_NAMES
from perception.scan import PRESETS
from perception.scan import scanner as preset
from perception.simulation.objects import DEFAULT_HEIGHT
from perception.simulation.scenario import ObjectSpec, Scenario, load_scenario

__all__ = [
    "FORMAT_VERSION",
    "GENERATOR_VERSION",
    "ClusterDataset",
    "DatasetConfig",
    "generate_dataset",
    "load_or_generate",
    "label_segments",
    "PAPER_TABLE_IV",
]

FORMAT_VERSION = 3

#: Version of what generates a dataset: the simulator, the scanner presets, which readings a
#: :class:`~perception.scan.LaserScan` counts as returns, segmentation and the scan-context
#: columns. It is part of :func:`load_or_generate`'s cache key with the preset's parameters, so
#: a cache written by an older generator is not read back as if it were current (review round
#: eight: the urg04lx preset's 683 -> 682 beams and a reading of exactly ``range_max`` becoming
#: no return left a warm cache training on 31 stale clusters where a fresh run gave 26). Bump it
#: with any change that alters the generated clusters for an unchanged config.
GENERATOR_VERSION = 2

#: The paper's Table IV: wheelchair clusters per orientation class (six-class names).
PAPER_TABLE_IV = {"back": 308, "front": 960, "left45": 446, "right45": 293, "left": 338,
                  "right": 329}


@dataclass(frozen=True, eq=False)
class ClusterDataset:
    """Labelled clusters, one row per cluster.

    Parameters
    ----------
    points : list of ndarray (n_i, 2)
        Cluster points in the sensor frame, metres.
    labels : ndarray of str, shape (M,)
        Object class (see :data:`perception.simulation.CLASSES`) or ``"background"``.
    alpha : ndarray, shape (M,)
        Relative orientation of wheelchairs, radians; NaN for other clusters.
    orient6, orient8 : ndarray of int, shape (M,)
        Class index in :data:`~estimation.orientation.SIX_CLASS` /
        :data:`~estimation.orientation.EIGHT_CLASS`; -1 where none applies.
    ranges : ndarray, shape (M,)
        Range of the cluster centroid from the sensor, metres.
    trial, frame : ndarray of int, shape (M,)
    scenario : ndarray of str, shape (M,)
    scanner : str
        Scanner preset name.
    object_id : ndarray of int, shape (M,)
        Id of the labelling object, -1 for background.
    purity : ndarray, shape (M,)
        Share of the cluster's points whose beam hit the labelling object (before
        noise; mixed pixels count as the surface behind), NaN for background.
    completeness : ndarray, shape (M,)
        Share of the labelling object's returns in the scan that are in this
        cluster: below 1 where DBSCAN split an object or dropped some of it.
    scan_context : ndarray, shape (M, 9)
        :func:`perception.features.scan_features` of each cluster in its scan (the
        columns that need the whole scan); NaN when not known. Clusters of one scan
        share ``(trial, frame)``. Added in format version 3.
    meta : dict
        Generation config and seed.

    Raises
    ------
    ValidationError
        Columns of different lengths.
    """

    points: list[NDArray[np.float64]]
    labels: NDArray[np.str_]
    alpha: NDArray[np.float64]
    orient6: NDArray[np.int64]
    orient8: NDArray[np.int64]
    ranges: NDArray[np.float64]
    trial: NDArray[np.int64]
    frame: NDArray[np.int64]
    scenario: NDArray[np.str_]
    scanner: str
    object_id: NDArray[np.int64] | None = None
    purity: NDArray[np.float64] | None = None
    completeness: NDArray[np.float64] | None = None
    scan_context: NDArray[np.float64] | None = None
    meta: dict[str, object] = field(default_factory=dict)

    _COLUMNS = ("labels", "alpha", "orient6", "orient8", "ranges", "trial", "frame", "scenario",
                "object_id", "purity", "completeness")

    def __post_init__(self) -> None:
        m = len(self.points)
        if self.object_id is None:
            object.__setattr__(self, "object_id", np.full(m, -1, dtype=np.int64))
        for name in ("purity", "completeness"):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(m, np.nan))
        k = len(SCAN_FEATURE_NAMES)
        sc = np.full((m, k), np.nan) if self.scan_context is None else np.asarray(self.scan_context, dtype=float)
        if sc.shape != (m, k):
            raise ValidationError(f"scan_context: expected shape ({m}, {k}), got {sc.shape}")
        object.__setattr__(self, "scan_context", sc)
        for name in self._COLUMNS:
            v = np.asarray(getattr(self, name))
            if v.shape != (m,):
                raise ValidationError(f"{name}: expected shape ({m},) (one per cluster), "
                                      f"got {v.shape}")
            object.__setattr__(self, name, v)
        for i, p in enumerate(self.points):
            if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] == 0:
                raise ValidationError(f"points[{i}]: expected shape (n, 2) with n >= 1 points, got {p.shape}")

    def __len__(self) -> int:
        return len(self.points)

    def is_target(self, cls: str = "wheelchair") -> NDArray[np.bool_]:
        """Mask of clusters of class ``cls``, shape (M,).

        Parameters
        ----------
        cls : str, optional
            Class name (default ``"wheelchair"``).

        Returns
        -------
        ndarray of bool, shape (M,)
            ``labels == cls``.
        """
        return np.asarray(self.labels == cls)

    @property
    def n_points(self) -> NDArray[np.int64]:
        """Points per cluster, shape (M,)."""
        return np.array([len(p) for p in self.points], dtype=np.int64)

    def subset(self, mask: NDArray[np.bool_]) -> ClusterDataset:
        """The clusters where ``mask`` (M,) is true.

        Parameters
        ----------
        mask : ndarray of bool, shape (M,)
            Which clusters to keep.

        Returns
        -------
        ClusterDataset
            The kept clusters, in order, with the same ``scanner`` and a copy of ``meta``.

        Raises
        ------
        ShapeError
            ``mask`` is not a boolean array of shape (M,) (an index array would be read as a mask).
        """
        m = np.asarray(mask)
        if m.dtype != np.bool_ or m.shape != (len(self),):
            raise ShapeError(f"mask: expected a boolean array of shape ({len(self)},), got {m.dtype} {m.shape}")
        idx = np.flatnonzero(m)
        cols = {n: np.asarray(getattr(self, n))[idx] for n in self._COLUMNS}
        return ClusterDataset([self.points[i] for i in idx], scanner=self.scanner,
                              scan_context=np.asarray(self.scan_context)[idx], meta=dict(self.meta), **cols)

    def save(self, path: str | Path) -> None:
        """Write one ``.npz`` file: the columns, the points (flat + offsets) and a JSON header.

        The header (key ``meta``) holds ``format_version``, ``scanner`` and ``meta``.

        Parameters
        ----------
        path : str or Path
            Output file, written with :func:`numpy.savez_compressed` (which appends
            ``.npz`` to a name without it); the folder must exist.
        """
        flat = np.vstack(self.points) if self.points else np.zeros((0, 2))
        offsets = np.concatenate(([0], np.cumsum(self.n_points)))
        header = json.dumps({"format_version": FORMAT_VERSION, "scanner": self.scanner,
                             "meta": self.meta})
        np.savez_compressed(
            Path(path), meta=np.array(header), points=flat, offsets=offsets,
            scan_context=np.asarray(self.scan_context),
            **{n: np.asarray(getattr(self, n)) for n in self._COLUMNS},  # type: ignore[arg-type]
        )

    @staticmethod
    def load(path: str | Path) -> ClusterDataset:
        """Read a file written by :meth:`save`.

        Parameters
        ----------
        path : str or Path
            A ``.npz`` file written by :meth:`save` (read without pickle).

        Returns
        -------
        ClusterDataset
            The dataset, with the header's ``scanner`` and ``meta``.

        Raises
        ------
        DataFormatError
            Missing or unreadable file, another ``format_version``, missing columns, or
            ``offsets`` that do not cut the points into one non-empty cluster per row.
        """
        p = Path(path)
        try:
            loaded = np.load(p, allow_pickle=False)
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:  # truncated or damaged archives too
            raise DataFormatError(f"path: cannot read dataset {p}: {exc}") from exc
        if not isinstance(loaded, np.lib.npyio.NpzFile):  # an .npy array under another name
            raise DataFormatError(f"path: {p} is a single array, expected a dataset archive written by save")
        try:
            with loaded as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise DataFormatError(f"path: cannot read dataset {p}: {exc}") from exc
        try:
            header = json.loads(str(data["meta"]))
        except (KeyError, json.JSONDecodeError) as exc:
            raise DataFormatError(f"path: {p} has no dataset header ('meta')") from exc
        if not isinstance(header, dict):
            raise DataFormatError(f"path: {p} has a dataset header that is no mapping: {type(header).__name__}")
        # true and 3.0 equal 3 in Python and were read as this version (the model files refuse them)
        if type(header.get("format_version")) is not int or header.get("format_version") != FORMAT_VERSION:
            raise DataFormatError(
                f"format_version: {p} has version {header.get('format_version')!r}, "
                f"expected {FORMAT_VERSION}"
            )
        missing = [n for n in (*ClusterDataset._COLUMNS, "points", "offsets", "scan_context")
                   if n not in data]
        if missing:
            raise DataFormatError(f"path: {p} lacks columns {missing}")
        off, points = data["offsets"], data["points"]
        n_rows = len(data[ClusterDataset._COLUMNS[0]])
        # Offsets that fall, stop short or run past the points loaded as wrong clusters
        if (off.ndim != 1 or off.dtype.kind not in "iu" or off.size != n_rows + 1 or off.size == 0
                or off[0] != 0 or off[-1] != len(points) or np.any(np.diff(off) <= 0)):
            raise DataFormatError(
                f"offsets: {p} has offsets that do not cut its {len(points)} points into {n_rows} "
                f"clusters (expected {n_rows + 1} increasing integers from 0 to {len(points)})"
            )
        pts = [points[off[i]:off[i + 1]] for i in range(len(off) - 1)]
        if "scanner" not in header:
            raise DataFormatError(f"path: {p} has a dataset header without 'scanner'")
        return ClusterDataset(pts, scanner=str(header["scanner"]), meta=header.get("meta", {}),
                              scan_context=data["scan_context"],
                              **{n: data[n] for n in ClusterDataset._COLUMNS})

    def card(self) -> str:
        """A Markdown dataset card: sizes, counts per class and per orientation (cf. Table IV).

        Returns
        -------
        str
            Markdown text ending in a newline: a summary list (clusters, trials, frames,
            scanner, scenarios, points per cluster, centroid range, generation config),
            then tables of clusters per class, per six-class orientation beside
            :data:`PAPER_TABLE_IV`, and per eight-class orientation.
        """
        lines = ["# Cluster dataset card", ""]
        frames = len(set(zip(self.trial.tolist(), self.frame.tolist(), strict=True)))
        lines += [
            f"- clusters: {len(self)}; trials: {len(np.unique(self.trial))}; frames: {frames}",
            f"- scanner: `{self.scanner}`; scenarios: "
            f"{', '.join(sorted(set(self.scenario.tolist())))}",
            f"- points per cluster: median {np.median(self.n_points) if len(self) else 0:.0f}; "
            f"centroid range {np.min(self.ranges) if len(self) else 0:.2f}-"
            f"{np.max(self.ranges) if len(self) else 0:.2f} m",
            f"- generation: `{json.dumps(self.meta, sort_keys=True)}`",
            "", "## Clusters per class", "", "| class | clusters | share |", "| --- | ---: | ---: |",
        ]
        names, counts = np.unique(self.labels, return_counts=True)
        for n, c in sorted(zip(names.tolist(), counts.tolist(), strict=True), key=lambda x: -x[1]):
            lines.append(f"| {n} | {c} | {100 * c / max(len(self), 1):.1f}% |")
        wc = self.is_target()
        lines += ["", "## Wheelchair orientation, six classes (the paper's Table IV beside)", "",
                  "| class | clusters | share | paper | paper share |",
                  "| --- | ---: | ---: | ---: | ---: |"]
        tot6 = max(int(np.sum(self.orient6[wc] >= 0)), 1)
        paper_tot = sum(PAPER_TABLE_IV.values())
        for k, lab in enumerate(SIX_CLASS.labels):
            c = int(np.sum(self.orient6[wc] == k))
            lines.append(f"| {lab} | {c} | {100 * c / tot6:.1f}% | {PAPER_TABLE_IV[lab]} | "
                         f"{100 * PAPER_TABLE_IV[lab] / paper_tot:.1f}% |")
        lines.append(f"| (none: back-45 or between bins) | {int(np.sum(self.orient6[wc] < 0))} "
                     f"| | | |")
        lines += ["", "## Wheelchair orientation, eight classes", "",
                  "| class | clusters |", "| --- | ---: |"]
        for k, lab in enumerate(EIGHT_CLASS.labels):
            lines.append(f"| {lab} | {int(np.sum(self.orient8[wc] == k))} |")
        return "\n".join(lines) + "\n"


#: Run kinds and their probabilities: Table IV's class shares, 8 % back-45, then a still chair.
_DEFAULT_MIX = (
    ("towards", 0.33), ("away", 0.106), ("diagonal_left", 0.154), ("diagonal_right", 0.10),
    ("across_left", 0.116), ("across_right", 0.113), ("back_diagonal_left", 0.04),
    ("back_diagonal_right", 0.04),
)


#: Where corridor trials put the robot and the drawn objects in each corridor scene: the range
#: of the sensor's x, its y, the band of y the objects use and the largest object x (all m).
_CORRIDOR_LAYOUT: dict[str, dict[str, Any]] = {
    "hospital_corridor": {"sensor_x": (0.0, 12.0), "sensor_y": -0.7, "y": (-1.0, 1.0), "x_max": 27.5},
    "ward_corridor": {"sensor_x": (-1.0, 6.0), "sensor_y": 0.0, "y": (-1.8, 1.8), "x_max": 13.5},
}


@dataclass(frozen=True)
class DatasetConfig:
    r"""How to generate a :class:`ClusterDataset`.

    Parameters
    ----------
    scenario : {"rooms", "corridor"}
        Paper-like rooms (``room_a``/``room_b``) or the hospital corridor with
        DROW-drawn crowds.
    scanner : str
        A preset of :data:`perception.scan.PRESETS` (e.g. ``"lms200_0.5deg"``).
    n_trials : int
        Number of trials (the paper: 50).
    frames_min, frames_max : int
        Frames per trial (the paper: 10 to 200).
    total_frames : int
        Frames over all trials, roughly: per-trial counts are drawn log-uniformly, scaled to this
        sum, then rounded and clipped to ``[frames_min, frames_max]``, which moves the sum (the
        default configuration at seed 0 makes 2415 frames, not 2400).
    p_still : float
        Probability that a trial's chair stands still (turned to the run's orientation).
    max_people, max_props : int
        At most this many walking people / extra props per room trial.
    p_keep_prop : float
        Probability that each of the room's own props is present in a trial.
    p_powered : float
        Corridor only: probability that a corridor trial also holds a powered
        wheelchair (a hard negative for a manual-wheelchair detector).
    corridor_scene : {"hospital_corridor", "ward_corridor"}
        Corridor only: the walls and fixed furniture the DROW-drawn objects are placed in.
    max_object_range : float
        Corridor only: objects are placed at DROW-drawn ranges up to this (m), and
        at most 0.5 m inside the scanner's range. The default 5 m is the range the
        default segmenter keeps; a segmenter that keeps farther returns needs
        farther objects in its training data.
    label_margin : float
        Fallback labelling distance to the nearest footprint, metres.
    scan_height : float
        Height of the scan plane above the floor, metres (default the paper's 0.20 m):
        where it cuts the manual wheelchairs' wheels (chord half-length
        :math:`\sqrt{R^2 - (R - h)^2}`). In (0.05, 0.5) m, below the smallest wheel's top.
        Other objects are the same at every height (pedestrians' legs keep their radii).
    segmenter : dict
        Keyword arguments of :class:`perception.segmentation.Segmenter`. The
        default widens DBSCAN's eps to 0.4 m so that most simulated chairs come out
        as one cluster (the paper tuned eps to keep its chairs whole; see
        docs/laser_world.md for the shares) and ignores returns beyond 5 m (the
        paper keeps chairs within 4 m).
    """

    scenario: str = "rooms"
    scanner: str = "lms200"
    n_trials: int = 50
    frames_min: int = 10
    frames_max: int = 200
    total_frames: int = 2400
    p_still: float = 0.25
    max_people: int = 2
    max_props: int = 2
    p_keep_prop: float = 0.35
    p_powered: float = 0.2
    corridor_scene: str = "hospital_corridor"
    max_object_range: float = 5.0
    label_margin: float = 0.15
    segmenter: dict[str, Any] = field(default_factory=lambda: {"eps": 0.4, "max_range": 5.0})
    scan_height: float = DEFAULT_HEIGHT

    def __post_init__(self) -> None:
        if self.scenario not in ("rooms", "corridor"):
            raise ValidationError(f"scenario: expected 'rooms' or 'corridor', got "
                                  f"{self.scenario!r}")
        if self.scanner not in PRESETS:
            raise ValidationError(f"scanner: {self.scanner!r} is not one of {sorted(PRESETS)}")
        if self.corridor_scene not in _CORRIDOR_LAYOUT:
            raise ValidationError(f"corridor_scene: expected one of {sorted(_CORRIDOR_LAYOUT)}, got "
                                  f"{self.corridor_scene!r}")
        if not self.max_object_range > 0.6:
            raise ValidationError(f"max_object_range: expected a range > 0.6 m, got {self.max_object_range}")
        if not 0.05 < self.scan_height < 0.5:
            raise ValidationError(f"scan_height: expected a height in (0.05, 0.5) m, got {self.scan_height}")
        counts = ("n_trials", "frames_min", "frames_max", "total_frames", "max_people", "max_props")
        for name in counts:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer):
                raise ValidationError(f"{name}: expected an int, got {v!r}")
        if not 1 <= self.frames_min <= self.frames_max or self.n_trials < 1:
            raise ValidationError("n_trials, frames_min, frames_max: expected n_trials >= 1 and "
                                  "1 <= frames_min <= frames_max")
        if self.total_frames < 1 or self.max_people < 0 or self.max_props < 0:
            raise ValidationError(
                "total_frames, max_people, max_props: expected total_frames >= 1 and counts >= 0, got "
                f"{self.total_frames}, {self.max_people}, {self.max_props}"
            )
        # A probability outside [0, 1] (or NaN) would make every trial alike without a word.
        for name in ("p_still", "p_keep_prop", "p_powered"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not 0.0 <= float(v) <= 1.0:
                raise ValidationError(f"{name}: expected a probability in [0, 1], got {v!r}")
        if isinstance(self.label_margin, bool) or not isinstance(self.label_margin, numbers.Real) \
                or not 0.0 <= float(self.label_margin) < np.inf:
            raise ValidationError(f"label_margin: expected finite metres >= 0, got {self.label_margin!r}")
        if not isinstance(self.segmenter, dict):
            raise ValidationError(
                f"segmenter: expected a dict of Segmenter keyword arguments, got {type(self.segmenter).__name__}"
            )


def label_segments(
    centroids_world: NDArray[np.float64],
    states: tuple[object, ...],
    margin: float,
) -> tuple[list[str], NDArray[np.int64]]:
    """Class and object id of each centroid (n, 2): the footprint containing it, else nearest.

    Non-wall footprints are tried before walls, so a chair against a wall is a chair.
    Within ``margin`` of no footprint a centroid is ``"background"`` with id -1.

    Parameters
    ----------
    centroids_world : ndarray, shape (n, 2)
        Cluster centroids in the world frame, m.
    states : tuple of object states
        The simulated objects of the frame, each with ``cls``, ``id`` and ``footprint``
        (polygon, world frame).
    margin : float
        Largest distance (m, inclusive) from a centroid to the nearest footprint edge
        for the fallback label.

    Returns
    -------
    labels : list of str, length n
        Class of the containing (else nearest) footprint, or ``"background"``.
    ids : ndarray of int64, shape (n,)
        Id of that object, -1 for background.
    """
    from perception.simulation.geometry import point_in_polygon, polygon_segments

    n = len(centroids_world)
    labels = ["background"] * n
    ids = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return labels, ids
    ordered = sorted(states, key=lambda s: s.cls == "wall")  # type: ignore[attr-defined]
    done = np.zeros(n, dtype=bool)
    for s in ordered:
        inside = point_in_polygon(centroids_world, s.footprint) & ~done  # type: ignore[attr-defined]
        for i in np.flatnonzero(inside):
            labels[i], ids[i] = s.cls, s.id  # type: ignore[attr-defined]
        done |= inside
    for i in np.flatnonzero(~done):
        best, who = margin, None
        for s in ordered:
            seg = polygon_segments(s.footprint)  # type: ignore[attr-defined]
            d = _point_segment_distance(centroids_world[i], seg)
            if d <= best:
                best, who = d, s
        if who is not None:
            labels[i], ids[i] = who.cls, who.id  # type: ignore[attr-defined]
    return labels, ids


def _point_segment_distance(p: NDArray[np.float64], seg: NDArray[np.float64]) -> float:
    a, b = seg[:, :2], seg[:, 2:]
    ab = b - a
    u = np.clip(np.sum((p - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-12), 0, 1)
    return float(np.min(np.hypot(*(a + u[:, None] * ab - p).T)))


def _segment_distance(p: NDArray[np.float64], a: NDArray[np.float64],
                      b: NDArray[np.float64]) -> float:
    """Distance from point ``p`` to the segment ``a``-``b``."""
    return _point_segment_distance(p, np.concatenate((a, b))[None, :])


def _frame_counts(cfg: DatasetConfig, rng: np.random.Generator) -> NDArray[np.int64]:
    raw = np.exp(rng.uniform(np.log(cfg.frames_min), np.log(cfg.frames_max), cfg.n_trials))
    scaled = raw * cfg.total_frames / raw.sum()
    return np.clip(np.round(scaled), cfg.frames_min, cfg.frames_max).astype(np.int64)


def _assign_kinds(counts: NDArray[np.int64], rng: np.random.Generator) -> list[str]:
    """Run kind of each trial so that frames per kind follow :data:`_DEFAULT_MIX`.

    Trials are visited in random order and each takes the kind furthest below its
    target share of the frames assigned so far (largest deficit first).
    """
    kinds = [k for k, _ in _DEFAULT_MIX]
    share = np.array([p for _, p in _DEFAULT_MIX]) / sum(p for _, p in _DEFAULT_MIX)
    got = np.zeros(len(kinds))
    out = [""] * len(counts)
    for i in rng.permutation(len(counts)):
        deficit = share * (got.sum() + counts[i]) - got
        k = int(np.argmax(deficit))
        out[i] = kinds[k]
        got[k] += counts[i]
    return out


def _room_trial(cfg: DatasetConfig, trial: int, n_frames: int, rate: float,
                rng: np.random.Generator, kind: str) -> Scenario:
    room = load_scenario("room_a" if trial % 2 == 0 else "room_b")
    base = [o for o in room.objects if o.cls not in ("wheelchair", "person")
            and rng.random() < cfg.p_keep_prop]
    centre = np.asarray(room.positions[int(rng.integers(len(room.positions)))], dtype=float)
    centre = centre + rng.normal(0.0, 0.1, 2)
    params = dict(
        wheel_diameter=float(rng.choice([0.56, 0.61, 0.61, 0.61, 0.66])),
        track=float(rng.uniform(0.55, 0.60)), spoke_pass=float(rng.uniform(0.45, 0.75)),
        leg_radius=float(rng.uniform(0.04, 0.055)), user=bool(rng.random() < 0.9),
        height=cfg.scan_height,
    )
    duration = n_frames / rate
    from perception.simulation.motion import RUN_KINDS

    if rng.random() < cfg.p_still:
        beta = float(np.arctan2(-centre[1], -centre[0]))
        psi = beta + np.deg2rad(RUN_KINDS[kind] + rng.normal(0.0, 8.0))
        motion: dict[str, object] = {"pose": [float(centre[0]), float(centre[1]), psi]}
    else:
        speed = float(rng.uniform(0.3, 0.8))
        length = float(min(speed * duration, rng.uniform(0.8, 1.6)))
        # A run towards the sensor stops 1 m short of it (the chair's footprint reaches 0.53 m).
        length = min(length, 2.0 * max(float(np.hypot(*centre)) - 1.0, 0.1))
        motion = {"run": {"centre": centre.tolist(), "kind": kind, "length": length,
                          "speed": speed}}
    extra = [ObjectSpec("wheelchair", 100, params, motion)]
    for j in range(int(rng.integers(0, cfg.max_people + 1))):
        a = rng.uniform([0.8, -3.0], [5.0, 2.5])
        b = rng.uniform([0.8, -3.0], [5.0, 2.5])
        if np.hypot(*(a - b)) < 1.0 or _segment_distance(np.zeros(2), a, b) < 0.8:
            continue
        extra.append(ObjectSpec("person", 200 + j,
                                {"leg_radius": float(rng.uniform(0.07, 0.09))},
                                {"waypoints": [a.tolist(), b.tolist()],
                                 "speed": float(rng.uniform(0.6, 1.3)),
                                 "start": float(rng.uniform(0, duration / 2))}))
    props = ("box", "chair", "bin", "column")
    for j in range(int(rng.integers(0, cfg.max_props + 1))):
        xy = rng.uniform([1.0, -3.0], [5.5, 3.0])
        if np.hypot(*(xy - centre)) < 1.3 or np.hypot(*xy) < 0.8:
            continue
        extra.append(ObjectSpec(str(rng.choice(props)), 300 + j, {},
                                {"pose": [float(xy[0]), float(xy[1]), float(rng.uniform(-3, 3))]}))
    sc = Scenario(room.name, room.description, duration, cfg.scanner, room.odometry_noise,
                        room.sensor, room.walls, tuple(base) + tuple(extra), room.positions)
    return sc


def _corridor_trial(cfg: DatasetConfig, trial: int, n_frames: int, rate: float,
                    rng: np.random.Generator, kind: str) -> Scenario:
    from perception.simulation.drow import drow_stats

    hall = load_scenario(cfg.corridor_scene)
    lay = _CORRIDOR_LAYOUT[cfg.corridor_scene]
    stats = drow_stats()
    base = [o for o in hall.objects if o.cls not in ("wheelchair", "person", "walker")]
    duration = n_frames / rate
    sx, sy = float(rng.uniform(*lay["sensor_x"])), float(lay["sensor_y"])
    sensor = {"pose": [sx, sy, 0.0]}
    occupied = [np.array([sx, sy])] + [np.asarray(o.motion["pose"][:2]) for o in base]
    extra: list[ObjectSpec] = []
    # Counts per frame as in the DROW frames within NEAR (5 m); ranges up to max_object_range.
    # Wheelchairs follow the DROW frames that have one (the count conditioned on >= 1, by
    # rejection); a powered chair joins them with probability p_powered.
    counts = {c: stats.sample_count(c, rng, near=True) for c in ("walker", "person")}
    counts["wheelchair"] = 0
    while counts["wheelchair"] == 0:
        counts["wheelchair"] = stats.sample_count("wheelchair", rng, near=True)
    counts["powered_wheelchair"] = int(rng.random() < cfg.p_powered)
    r_max = min(cfg.max_object_range, preset(cfg.scanner).range_max - 0.5)
    oid = 100
    for cls, n in counts.items():
        for _ in range(n):
            for _attempt in range(20):
                r = stats.sample_range("wheelchair" if "wheelchair" in cls else cls, rng,
                                       r_max=r_max)
                y = float(rng.uniform(*lay["y"]))
                if abs(y - sy) >= r:
                    continue
                x = sx + float(np.sqrt(r * r - (y - sy) ** 2))
                if x <= lay["x_max"] and all(np.hypot(x - q[0], y - q[1]) > 0.9 for q in occupied):
                    break
            else:
                continue
            occupied.append(np.array([x, y]))
            psi = float(rng.uniform(-np.pi, np.pi))
            v = float(rng.uniform(0.3, 1.0))
            d = np.array([np.cos(psi), np.sin(psi)]) * min(v * duration, 1.5) / 2
            a, b = np.array([x, y]) - d, np.array([x, y]) + d
            motion: dict[str, object] = {"pose": [x, y, psi]}
            # Half the objects move, along paths that keep clear of the robot.
            if rng.random() < 0.5 and _segment_distance(occupied[0], a, b) > 0.9:
                motion = {"waypoints": [a.tolist(), b.tolist()], "speed": v}
            extra.append(ObjectSpec(cls, oid, {"height": cfg.scan_height} if cls == "wheelchair" else {},
                                    motion))
            oid += 1
    return Scenario(hall.name, hall.description, duration, cfg.scanner, hall.odometry_noise,
                          sensor, hall.walls, tuple(base) + tuple(extra), hall.positions)


def generate_dataset(
    config: DatasetConfig | None = None, seed: int = 0, progress: bool = True
) -> ClusterDataset:
    """Simulate, segment and label; deterministic for a ``seed``.

    Parameters
    ----------
    config : DatasetConfig, optional
        Default :class:`DatasetConfig` (the paper's size: about 10.8k clusters,
        about 25 % wheelchairs, 50 trials of 10-200 frames, LMS200 at 1 deg).
    seed : int
    progress : bool
        Show a tqdm bar over trials.

    Returns
    -------
    ClusterDataset
    """
    from tqdm.auto import tqdm

    from perception.features import scan_features
    from perception.segmentation import Segmenter
    from perception.simulation import Simulation

    cfg = config or DatasetConfig()
    rng = np.random.default_rng(seed)
    scan_model = preset(cfg.scanner)
    seg = Segmenter(**cfg.segmenter)  # type: ignore[arg-type]
    counts = _frame_counts(cfg, rng)
    kinds = _assign_kinds(counts, rng)
    pts: list[NDArray[np.float64]] = []
    context: list[NDArray[np.float64]] = []
    cols: dict[str, list[object]] = {n: [] for n in ClusterDataset._COLUMNS}
    make = _room_trial if cfg.scenario == "rooms" else _corridor_trial
    for trial in tqdm(range(cfg.n_trials), disable=not progress, desc="trials", unit="trial"):
        scenario = make(cfg, trial, int(counts[trial]), scan_model.rate_hz, rng, kinds[trial])
        sim = Simulation(scenario, scan_model, rng=rng)
        for k, f in enumerate(sim.run(duration=counts[trial] / scan_model.rate_hz)):
            segments = seg.segment(f.scan)
            if not segments:
                continue
            cen = np.array([s.centroid for s in segments])
            x, y, yaw = f.sensor_pose
            c, s = np.cos(yaw), np.sin(yaw)
            world = np.column_stack((x + c * cen[:, 0] - s * cen[:, 1],
                                     y + s * cen[:, 0] + c * cen[:, 1]))
            labels, ids = label_segments(world, f.objects, cfg.label_margin)
            context.append(scan_features(f.scan, segments))
            for j, sg in enumerate(segments):
                alpha = np.nan
                if labels[j] == "wheelchair":
                    o = f.object(int(ids[j]))
                    alpha = float(relative_orientation(o.heading, (o.x, o.y), (x, y)))
                pts.append(np.asarray(sg.points, dtype=float))
                cols["labels"].append(labels[j])
                cols["alpha"].append(alpha)
                cols["orient6"].append(int(SIX_CLASS.classify(alpha)) if alpha == alpha else -1)
                cols["orient8"].append(int(EIGHT_CLASS.classify(alpha)) if alpha == alpha else -1)
                cols["ranges"].append(float(np.hypot(*cen[j])))
                cols["trial"].append(trial)
                cols["frame"].append(k)
                cols["scenario"].append(scenario.name)
                cols["object_id"].append(int(ids[j]))
                mine = f.beam_owner[sg.beam_indices] == ids[j]
                total = int(np.count_nonzero(f.beam_owner[f.scan.valid] == ids[j]))
                cols["purity"].append(float(mine.mean()) if ids[j] >= 0 else np.nan)
                cols["completeness"].append(float(mine.sum() / total) if ids[j] >= 0 and total
                                            else np.nan)
    dtypes = {"labels": str, "alpha": float, "orient6": np.int64, "orient8": np.int64,
              "ranges": float, "trial": np.int64, "frame": np.int64, "scenario": str,
              "object_id": np.int64, "purity": float, "completeness": float}
    arrays: dict[str, Any] = {n: np.asarray(cols[n], dtype=dtypes[n]) for n in ClusterDataset._COLUMNS}
    ctx = np.vstack(context) if context else np.zeros((0, len(SCAN_FEATURE_NAMES)))
    return ClusterDataset(pts, scanner=cfg.scanner, scan_context=ctx,
                          meta={"config": _config_dict(cfg), "seed": seed}, **arrays)


def _config_dict(cfg: DatasetConfig) -> dict[str, object]:
    """The config as JSON types; ``scan_height`` only where it is not the default, so that the
    cache keys and cards of the datasets made before the field existed stay the same."""
    d: dict[str, object] = json.loads(json.dumps(asdict(cfg)))
    if cfg.scan_height == DEFAULT_HEIGHT:
        del d["scan_height"]
    return d


def _preset_key(name: str) -> dict[str, Any]:
    """The scanner preset's parameters as plain JSON (numpy floats as floats; its repr depends
    on numpy's version and print options)."""
    return json.loads(json.dumps(asdict(preset(name)), default=float))


def load_or_generate(
    config: DatasetConfig | None = None,
    seed: int = 0,
    cache_dir: str | Path = "data_cache",
    progress: bool = True,
) -> ClusterDataset:
    """:func:`generate_dataset` once, then load it from ``cache_dir``.

    The file name is a hash of the config, the seed, :data:`FORMAT_VERSION`,
    :data:`GENERATOR_VERSION` and the scanner preset's parameters, so a changed config,
    format, generator or preset makes a new file (an old one is left, never read).

    Parameters
    ----------
    config : DatasetConfig, optional
        Default :class:`DatasetConfig`.
    seed : int, optional
        Seed of :func:`generate_dataset` (default 0).
    cache_dir : str or Path, optional
        Cache folder (default ``"data_cache"``), created when missing.
    progress : bool, optional
        Show a tqdm bar over trials when generating.

    Returns
    -------
    ClusterDataset
        The cached dataset, or a freshly generated one (then saved to the cache).

    Raises
    ------
    DataFormatError
        A cache file of that name that cannot be read (:meth:`ClusterDataset.load`).
    """
    cfg = config or DatasetConfig()
    key = json.dumps({"config": _config_dict(cfg), "seed": seed, "v": FORMAT_VERSION,
                      "generator": GENERATOR_VERSION, "scanner": _preset_key(cfg.scanner)}, sort_keys=True)
    path = Path(cache_dir) / f"clusters_{hashlib.sha1(key.encode()).hexdigest()[:12]}.npz"
    if path.exists():
        return ClusterDataset.load(path)
    ds = generate_dataset(cfg, seed, progress)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    ds.save(tmp)
    tmp.replace(path)
    return ds
