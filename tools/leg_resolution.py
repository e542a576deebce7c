"""The leg model at coarser scanners: trained on the bags' own scans (shipped) or also on every
2nd and 3rd beam (``leg_data(every=(1, 2, 3))``). Written to ``docs/detection.md``, "Real data".

1. Cluster level, the ten grouped outer folds of the shipped protocol (outer groups drawn from
   the bags' own scans; a scan's coarser copies go with it): the validation F1 (inner 4 grouped
   folds, out of fold, on the training part only -- the criterion) and the held-out F1 at each
   beam step, each model at its own best-validation-F1 threshold after isotonic calibration,
   as :func:`perception.classifiers.legs.fit_leg_detector`.
2. Scan level, through the whole people tracker (``track_bag --target person`` and
   ``score_bag``) on simulated ward corridors (seeds 60-61, 60 s) seen at 0.35 deg (the bags'
   own URG-04LX), 0.5 and 1 deg, with the shipped model and with the one trained on the copies
   (fold 0's training part, as shipped).

Run: ``.venv/bin/python tools/leg_resolution.py`` (about 8 minutes on 2 cores).
"""

from __future__ import annotations

import tempfile
from importlib import resources
from pathlib import Path

import numpy as np
from sklearn.model_selection import StratifiedGroupKFold
from tqdm import tqdm

from perception.classifiers.calibration import Calibrator
from perception.classifiers.legs import LegData, _prf, leg_data, leg_extractor, train_leg_detector
from perception.classifiers.train import best_f1_threshold, leg_model
from perception.features import geometric_features

STEPS = (1, 2, 3)
CHOICES = {"the bags' own scans (shipped)": (1,), "+ every 2nd and 3rd beam": STEPS}


def _threshold(y: np.ndarray, p: np.ndarray) -> tuple[Calibrator, float]:
    """Isotonic calibration of ``p`` = P(leg) and the best-F1 threshold on it."""
    p2 = np.column_stack((p, 1.0 - p))
    cal = Calibrator("isotonic").fit(p2, (~y).astype(np.int64))
    return cal, best_f1_threshold(cal.transform(p2), y, 0)


def folds() -> dict[str, dict[str, list[float]]]:
    """Validation and held-out F1 per fold, choice and step."""
    return grouped_folds(leg_data(), leg_data(every=STEPS), CHOICES, STEPS)


def grouped_folds(full: LegData, aug: LegData, choices: dict[str, tuple[int, ...]],
                  steps_scored: tuple[int, ...]) -> dict[str, dict[str, list[float]]]:
    """Validation and held-out F1 per fold, choice and scored step, on the ten grouped outer folds
    of the bags' own scans ``full``: ``aug`` holds them and their copies (:attr:`LegData.step`),
    each choice trains on the steps it names, and every step of ``steps_scored`` is scored."""
    step = aug.step
    x = leg_extractor().transform(aug.clusters, geometric_features(aug.clusters), aug.context)
    lab = aug.labels
    outer = list(StratifiedGroupKFold(n_splits=10, shuffle=True, random_state=0).split(
        np.zeros(len(full.labels)), full.labels == "leg", full.group))
    out: dict[str, dict[str, list[float]]] = {n: {f"{kind} {k}": [] for kind in ("val", "test")
                                                  for k in steps_scored} for n in choices}
    for fold in tqdm(range(10), desc="outer folds"):
        held = np.isin(aug.group, np.unique(full.group[outer[fold][1]]))
        train_all = np.flatnonzero(~held & (lab != "clutter"))
        native = train_all[step[train_all] == 1]
        inner = list(StratifiedGroupKFold(n_splits=4, shuffle=True, random_state=0).split(
            x[native], lab[native] == "leg", aug.group[native]))
        for name, steps in choices.items():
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
            for k in steps_scored:
                v = train_all[step[train_all] == k]
                pv = cal.transform(np.column_stack((oof[v], 1 - oof[v])))[:, 0]
                out[name][f"val {k}"].append(_prf(lab[v] == "leg", pv >= thr)[2])
                s = np.flatnonzero(held & (lab != "clutter") & (step == k))
                pt = cal.transform(m.predict_proba(x[s]))[:, list(m.classes_).index("leg")]
                out[name][f"test {k}"].append(_prf(lab[s] == "leg", pt >= thr)[2])
    return out


def people(models: Path | None) -> list[str]:
    """MOTA (misses / false positives / ID switches of visible person-scans) of the people tracker."""
    from decision.pipeline import score_bag, track_bag
    from perception.io import write_simulation
    from perception.simulation import Scenario, Simulation

    text = (resources.files("perception") / "scenarios" / "ward_corridor.yaml").read_text()
    cells = []
    for scanner in ("urg04lx", "lms200_0.5deg", "lms200"):
        parts = []
        for seed in (60, 61):
            scenario = Scenario._parse(text.replace("scanner: lms200", f"scanner: {scanner}"), "ward_corridor")
            frames = Simulation(scenario, rng=seed).run(duration=60.0)
            with tempfile.TemporaryDirectory() as tmp:
                bag = Path(tmp) / "run.bag"
                write_simulation(bag, frames)
                track_bag(bag, out_dir=Path(tmp) / "o", target="person", animation=False, progress=False,
                          models=models)
                r = score_bag(Path(tmp) / "o" / "tracks.jsonl", bag, "person")
            parts.append(f"{r.mota:.2f} ({r.n_misses} / {r.n_false_positives} / {r.n_switches} of {r.n_objects})")
        cells.append(", ".join(parts))
    return cells


def main() -> None:
    res = folds()
    print("| trained on | validation F1, steps 1 / 2 / 3 (the choice) | "
          "held-out F1, steps 1 / 2 / 3 (mean of 10 folds) |")
    print("|---|---|---|")
    for name, v in res.items():
        val = " / ".join(f"{np.mean(v[f'val {k}']):.3f}" for k in STEPS)
        test = " / ".join(f"{np.mean(v[f'test {k}']):.3f}" for k in STEPS)
        print(f"| {name} | {val} | {test} |")
    for name, v in res.items():
        print(name, "held-out F1 per fold, step 1:", [round(f, 3) for f in v["test 1"]])
    with tempfile.TemporaryDirectory() as tmp:
        ev = train_leg_detector(tmp, 0, every=STEPS)
        print(f"+ copies, fold 0: threshold {ev.threshold:.2f}, by step {ev.by_step}")
        print("| leg model | URG-04LX 0.35 deg, seeds 60, 61 | LMS200 0.5 deg | LMS200 1 deg |")
        print("|---|---|---|---|")
        for name, folder in (("shipped", None), ("+ every 2nd and 3rd beam", Path(tmp))):
            print(f"| {name} | " + " | ".join(people(folder)) + " |")


if __name__ == "__main__":
    main()
