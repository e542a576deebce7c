"""False wheelchair detections and tracks on real scans without wheelchairs.

The leg_tracker bags of ``../shared/data/leg_tracker`` (a Hokuyo URG-04LX, 0.35 deg, in a lab)
hold people and furniture, no wheelchair: every wheelchair detection on them is false. Runs the
shipped wheelchair detector (and ``--baseline DIR``) on every LaserScan topic of every bag and
tracks ``negative_2.bag``'s three scanners with ``track_bag`` as ``wheelsense track --target
wheelchair`` does. Prints Markdown tables; nothing is tuned on them.

Each row says which split of :func:`perception.classifiers.train.real_negative_clusters` its scans
belong to: ``train`` scans may be in the training data of models built with
``real_negatives=True``; only the ``report`` rows measure such models on scans they have not seen.
``negative_2.bag`` is cut in time at :data:`~perception.classifiers.train.REAL_NEGATIVE_TRAIN_SHARE`
of each scanner's scans; its tracked rows count the track-scans of the report part separately.

Run: ``.venv/bin/python tools/real_wheelchair_negatives.py [--models DIR] [--baseline DIR]`` (about ten
seconds per model folder).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from decision.pipeline import track_bag  # noqa: E402
from perception.classifiers.train import REAL_NEGATIVE_BAGS, REAL_NEGATIVE_TRAIN_SHARE  # noqa: E402
from perception.io import list_topics, read_scans  # noqa: E402
from perception.pipeline import MODELS_DIR, LaserDetector  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "leg_tracker"
NEGATIVE = DATA / "training_scans" / "negative_2.bag"


def _cut(n: int) -> int:
    """Scans of a ``negative_2`` scanner in the training split (the first ones)."""
    return int(round(REAL_NEGATIVE_TRAIN_SHARE * n))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=None, help="a model folder to run beside the shipped models")
    ap.add_argument("--models", default=str(MODELS_DIR), help="the model folder to score (default: shipped)")
    args = ap.parse_args()
    folders = {"models": Path(args.models)} | ({"baseline": Path(args.baseline)} if args.baseline else {})
    detectors = [LaserDetector.load(folder) for folder in folders.values()]
    bags = [DATA / "demo_stationary_simple_environment.bag", *sorted((DATA / "training_scans").glob("*.bag"))]
    # rows: (split, label, scans); negative_2 is one row per split over its three scanners.
    rows: list[tuple[str, str, list]] = []
    for bag in bags:
        topics = [t for t, ty in list_topics(bag).items() if ty.endswith("LaserScan")]
        per_topic = {t: read_scans(bag, t) for t in topics}
        if bag == NEGATIVE:
            first = [s for t in topics for s in per_topic[t][:_cut(len(per_topic[t]))]]
            rest = [s for t in topics for s in per_topic[t][_cut(len(per_topic[t])):]]
            rows.append(("train", f"`{bag.name}` first {REAL_NEGATIVE_TRAIN_SHARE:.0%} ({', '.join(topics)})", first))
            rows.append(("report", f"`{bag.name}` rest ({', '.join(topics)})", rest))
        else:
            split = "train" if bag.name in REAL_NEGATIVE_BAGS else "report"
            rows.append((split, f"`{bag.name}` ({', '.join(topics)})", [s for t in topics for s in per_topic[t]]))
    print("| split | bag | scans | " + " | ".join(f"{k}: false detections (scans with one)" for k in folders) + " |")
    print("|---|---|---|" + "---|" * len(folders))
    totals = {split: [0] * (1 + 2 * len(folders)) for split in ("train", "report")}
    for split, label, scans in rows:
        cells = []
        tot = totals[split]
        tot[0] += len(scans)
        for j, det in enumerate(detectors):
            n = [len(det.detect(s)) for s in scans]
            cells.append(f"{sum(n)} ({sum(1 for k in n if k)})")
            tot[1 + 2 * j] += sum(n)
            tot[2 + 2 * j] += sum(1 for k in n if k)
        print(f"| {split} | {label} | {len(scans)} | " + " | ".join(cells) + " |")
    for split, tot in totals.items():
        cells = [f"**{tot[1 + 2 * j]}** ({tot[2 + 2 * j]})" for j in range(len(folders))]
        print(f"| {split} | all | {tot[0]} | " + " | ".join(cells) + " |")
    print()
    print("| `negative_2.bag` tracked | " + " | ".join(
        f"{k}: confirmed tracks / track-scans (in the report part)" for k in folders) + " |")
    print("|---|" + "---|" * len(folders))
    for topic in [t for t, ty in list_topics(NEGATIVE).items() if ty.endswith("LaserScan")]:
        scans = read_scans(NEGATIVE, topic)
        t_cut = scans[_cut(len(scans))].stamp
        cells = []
        for folder in folders.values():
            with tempfile.TemporaryDirectory() as out:
                track_bag(NEGATIVE, topic, out, target="wheelchair", animation=False, progress=False, models=folder)
                recs = [json.loads(line) for line in (Path(out) / "tracks.jsonl").read_text().splitlines()]
            ids = {t[0] for r in recs for t in r["tracks"]}
            late = sum(len(r["tracks"]) for r in recs if r["stamp"] >= t_cut)
            cells.append(f"{len(ids)} / {sum(len(r['tracks']) for r in recs)} ({late})")
        print(f"| {topic} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
