r"""Statistics of the DROW v2 labels that make simulated crowds realistic.

The DROW dataset (Beyer et al.; MIT licence) labels wheelchairs (``.wc``),
walkers (``.wa``) and persons (``.wp``) in scans of a SICK S300 in a
hospital, one line per labelled frame: ``seq,[[r, phi], ...]``. Only the
labels are available here, not the scans. From them we keep, per class,

* the histogram of the labelled ranges :math:`r` (0.25 m bins, 0-15 m),
* the distribution of the number of labels per frame, and
* the same for the labels within ``NEAR`` = 5 m (the range datasets keep),

computed by :func:`compute_drow_stats` from ``../shared/data/drow_labels`` and
shipped as ``perception/scenarios/drow_stats.json`` so that nothing reads
the shared data at run time. :meth:`DrowStats.sample_range` draws a range from
the histogram, uniform within a bin and restricted to :math:`[r_{min}, r_{max}]`:

.. math:: P(\text{bin } b) \propto n_b \,[\text{bin } b \cap [r_{min}, r_{max}] \ne \emptyset].
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from estimation.errors import DataFormatError, UnknownLabelError, ValidationError

__all__ = ["DrowStats", "compute_drow_stats", "drow_stats", "BIN_WIDTH", "NEAR", "SUFFIXES"]

BIN_WIDTH = 0.25
NEAR = 5.0
N_BINS = 60
SUFFIXES = {"wheelchair": ".wc", "walker": ".wa", "person": ".wp"}


@dataclass(frozen=True, eq=False)
class DrowStats:
    """Per-class range histograms and count-per-frame distributions.

    Parameters
    ----------
    range_hist : dict of str to ndarray (N_BINS,)
        Label counts per 0.25 m range bin.
    count_hist : dict of str to ndarray (K,)
        Number of frames with 0, 1, 2, ... labels.
    near_count_hist : dict of str to ndarray (K,)
        Number of frames with 0, 1, 2, ... labels within ``NEAR`` metres.
    """

    range_hist: dict[str, NDArray[np.int64]]
    count_hist: dict[str, NDArray[np.int64]]
    near_count_hist: dict[str, NDArray[np.int64]]

    def _cls(self, cls: str) -> str:
        if cls not in self.range_hist:
            raise UnknownLabelError(f"cls: {cls!r} is not one of {sorted(self.range_hist)}")
        return cls

    def sample_range(self, cls: str, rng: np.random.Generator, r_min: float = 0.6,
                     r_max: float = 8.0) -> float:
        """A range of class ``cls`` drawn from the DROW histogram within ``[r_min, r_max]``."""
        h = self.range_hist[self._cls(cls)].astype(float)
        lo = np.arange(h.size) * BIN_WIDTH
        ok = (lo + BIN_WIDTH > r_min) & (lo < r_max)
        w = h * ok
        if w.sum() <= 0:
            raise ValidationError(f"r_min, r_max: no DROW {cls} label in [{r_min}, {r_max}] m")
        b = int(rng.choice(h.size, p=w / w.sum()))
        a, z = max(lo[b], r_min), min(lo[b] + BIN_WIDTH, r_max)
        return float(rng.uniform(a, z))

    def sample_count(self, cls: str, rng: np.random.Generator, near: bool = False) -> int:
        """A number of labels per frame of class ``cls`` (within ``NEAR`` m if ``near``)."""
        table = self.near_count_hist if near else self.count_hist
        h = table[self._cls(cls)].astype(float)
        return int(rng.choice(h.size, p=h / h.sum()))

    def to_json(self) -> str:
        """The statistics as JSON."""
        return json.dumps({
            "source": "DROW v2 labels (Beyer et al., MIT licence), train+val+test",
            "bin_width_m": BIN_WIDTH,
            "range_hist": {k: v.tolist() for k, v in self.range_hist.items()},
            "count_hist": {k: v.tolist() for k, v in self.count_hist.items()},
            "near_m": NEAR,
            "near_count_hist": {k: v.tolist() for k, v in self.near_count_hist.items()},
        }, indent=1)

    @staticmethod
    def from_json(text: str) -> DrowStats:
        """Parse :meth:`to_json` output."""
        d = json.loads(text)
        return DrowStats(
            *({k: np.asarray(v, dtype=np.int64) for k, v in d[key].items()}
              for key in ("range_hist", "count_hist", "near_count_hist")))


def compute_drow_stats(folder: str | Path) -> DrowStats:
    """Histograms from every ``*.wc``, ``*.wa``, ``*.wp`` file below ``folder``.

    Raises
    ------
    DataFormatError
        Missing folder, no label files, or a line that is not ``seq,[[r, phi], ...]``.
    """
    root = Path(folder)
    if not root.is_dir():
        raise DataFormatError(f"folder: no DROW label folder at {root}")
    rh: dict[str, NDArray[np.int64]] = {}
    ch: dict[str, NDArray[np.int64]] = {}
    nh: dict[str, NDArray[np.int64]] = {}
    for cls, suffix in SUFFIXES.items():
        files = sorted(root.rglob(f"*{suffix}"))
        if not files:
            raise DataFormatError(f"folder: no {suffix} files below {root}")
        ranges: list[float] = []
        counts: list[int] = []
        near: list[int] = []
        for f in files:
            for n, line in enumerate(f.read_text().splitlines(), 1):
                if not line.strip():
                    continue
                try:
                    _, rest = line.split(",", 1)
                    dets = json.loads(rest)
                    ranges += [float(d[0]) for d in dets]
                except (ValueError, IndexError, TypeError) as exc:
                    raise DataFormatError(f"{f}:{n}: expected 'seq,[[r, phi], ...]'") from exc
                counts.append(len(dets))
                near.append(sum(float(d[0]) <= NEAR for d in dets))
        r = np.clip(np.asarray(ranges), 0, N_BINS * BIN_WIDTH - 1e-9)
        rh[cls] = np.bincount((r // BIN_WIDTH).astype(int), minlength=N_BINS).astype(np.int64)
        ch[cls] = np.bincount(np.asarray(counts, dtype=int)).astype(np.int64)
        nh[cls] = np.bincount(np.asarray(near, dtype=int)).astype(np.int64)
    return DrowStats(rh, ch, nh)


@lru_cache(maxsize=1)
def drow_stats() -> DrowStats:
    """The shipped statistics (``perception/scenarios/drow_stats.json``)."""
    f = resources.files("perception") / "scenarios" / "drow_stats.json"
    return DrowStats.from_json(f.read_text())
