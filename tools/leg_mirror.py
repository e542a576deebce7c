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
from sklearn.model_selection import StratifiedGroupKFold
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))

from leg_resolution import _threshold  # noqa: E402

from perception.classifiers.legs import _prf, leg_data, leg_extractor  # noqa: E402
from perception.classifiers.train import leg_model  # noqa: E402
from perception.features import geometric_features  # noqa: E402

VIEWS = {1: "as recorded", -1: "mirrored"}
CHOICES = {"the bags' own scans (shipped)": (1,), "+ their mirror images": (1, -1)}


def folds() -> dict[str, dict[str, list[float]]]:
    """Validation and held-out F1 per fold, choice and view."""
    full = leg_data()
    aug = leg_data(mirror=True)
    step = aug.step
    x = leg_extractor().transform(aug.clusters, geometric_features(aug.clusters), aug.context)
    lab = aug.labels
    outer = list(StratifiedGroupKFold(n_splits=10, shuffle=True, random_state=0).split(
        np.zeros(len(full.labels)), full.labels == "leg", full.group))
    out: dict[str, dict[str, list[float]]] = {n: {f"{kind} {k}": [] for kind in ("val", "test") for k in VIEWS}
                                              for n in CHOICES}
    for fold in tqdm(range(10), desc="outer folds"):
        held = np.isin(aug.group, np.unique(full.group[outer[fold][1]]))
        train_all = np.flatnonzero(~held & (lab != "clutter"))
        native = train_all[step[train_all] == 1]
        inner = list(StratifiedGroupKFold(n_splits=4, shuffle=True, random_state=0).split(
            x[native], lab[native] == "leg", aug.group[native]))
        for name, steps in CHOICES.items():
            oof = np.full(len(lab), np.nan)
            for a, b in inner:
                ga, gb = np.unique(aug.group[native[a]]), np.unique(aug.group[native[b]])
                tr = train_all[np.isin(aug.group[train_all], ga) & np.isin(step[train_all], steps)]
                va = train_all[np.isin(aug.group[train_all], gb)]
                m = leg_model(0).fit(x[tr], np.where(lab[tr] == "leg", "leg", "other"))
                oof[va] = m.predict_proba(x[va])[:, list(m.classes_).index("leg")]
            own = train_all[np.isin(step[train_all], steps)]
            cal, thr = _threshold(lab[own] == "leg", oof[own])
            m = leg_model(0).fit(x[own], np.where(lab[own] == "leg", "leg", "other"))
            for k in VIEWS:
                v = train_all[step[train_all] == k]
                pv = cal.transform(np.column_stack((oof[v], 1 - oof[v])))[:, 0]
                out[name][f"val {k}"].append(_prf(lab[v] == "leg", pv >= thr)[2])
                s = np.flatnonzero(held & (lab != "clutter") & (step == k))
                pt = cal.transform(m.predict_proba(x[s]))[:, list(m.classes_).index("leg")]
                out[name][f"test {k}"].append(_prf(lab[s] == "leg", pt >= thr)[2])
    return out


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
