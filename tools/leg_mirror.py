"""The leg model and mirrored scans: trained on the bags' own scans (shipped) or also on their
mirror images (``leg_data(mirror=True)``).

The shipped leg model reads scan context (the neighbours before and after a cluster), which
swaps sides in a mirrored scan, and it was never trained on one: review round six measured its
recall on the bags' own labelled scans at 99.5 % as recorded and 76.4 % mirrored. A mirrored
scan is an exact stand-in for another room's layout.

Protocol, as ``tools/leg_resolution.py``: the ten grouped outer folds of the shipped protocol
(outer groups drawn from the bags' own scans; a scan's mirror image goes with it); on each, the
validation F1 (inner 4 grouped folds, out of fold, on the training part only: the criterion,
the mean of as-recorded and mirrored) and the held-out F1 as recorded and mirrored, each model
at its own best-validation-F1 threshold after isotonic calibration.

Run: ``.venv/bin/python tools/leg_mirror.py`` (about 10 minutes on 2 cores).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from leg_resolution import grouped_folds  # noqa: E402

from perception.classifiers.legs import leg_data  # noqa: E402

VIEWS = {1: "as recorded", -1: "mirrored"}
CHOICES = {"the bags' own scans (shipped)": (1,), "+ their mirror images": (1, -1)}


def folds() -> dict[str, dict[str, list[float]]]:
    """Validation and held-out F1 per fold, choice and view."""
    return grouped_folds(leg_data(), leg_data(mirror=True), CHOICES, tuple(VIEWS))


def main() -> None:
    res = folds()
    print("| trained on | validation F1, as recorded / mirrored / mean (the choice) | "
          "held-out F1, as recorded / mirrored (mean of 10 folds) |")
    print("|---|---|---|")
    for name, v in res.items():
        a, b = np.mean(v["val 1"]), np.mean(v["val -1"])
        print(f"| {name} | {a:.3f} / {b:.3f} / {0.5 * (a + b):.3f} | "
              f"{np.mean(v['test 1']):.3f} / {np.mean(v['test -1']):.3f} |")
    for name, v in res.items():
        print(name, "held-out F1 per fold, as recorded:", [round(f, 3) for f in v["test 1"]])
        print(name, "held-out F1 per fold, mirrored:", [round(f, 3) for f in v["test -1"]])


if __name__ == "__main__":
    main()
