"""False wheelchair detections and tracks on real scans without wheelchairs.

The leg_tracker bags of ``../shared/data/leg_tracker`` (a Hokuyo URG-04LX, 0.35 deg, in a lab)
hold people and furniture, no wheelchair: every wheelchair detection on them is false. Runs the
shipped wheelchair detector (and ``--baseline DIR``) on every LaserScan topic of every bag and
tracks ``negative_2.bag``'s three scanners with ``track_bag`` as ``wheelsense track --target
wheelchair`` does. Prints Markdown tables; nothing is tuned on them.

Each row is one scanner of one split of :func:`perception.classifiers.train.real_negative_scans`:
``train`` scans may be in the training data of models built with ``real_negatives=True``; only
the ``report`` rows measure such models on scans they have not seen. ``negative_2.bag`` is cut in
time; its tracked rows count the track-scans of the report part separately.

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
from perception.classifiers.train import real_negative_scans  # noqa: E402
from perception.pipeline import MODELS_DIR, LaserDetector  # noqa: E402

NEGATIVE = ROOT.parent / "shared" / "data" / "leg_tracker" / "training_scans" / "negative_2.bag"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=None, help="a model folder to run beside the shipped models")
    ap.add_argument("--models", default=str(MODELS_DIR), help="the model folder to score (default: shipped)")
    args = ap.parse_args()
    folders = {"models": Path(args.models)} | ({"baseline": Path(args.baseline)} if args.baseline else {})
    detectors = [LaserDetector.load(folder) for folder in folders.values()]
    print("| split | bag:scanner | scans | " + " | ".join(f"{k}: false detections (scans with one)" for k in folders)
          + " |")
    print("|---|---|---|" + "---|" * len(folders))
    report_start: dict[str, float] = {}  # negative_2's scanners: the first stamp of the report part
    for split in ("train", "report"):
        tot = [0] * (1 + 2 * len(folders))
        for name, scans in real_negative_scans(split):
            if split == "report" and name.startswith(NEGATIVE.name + ":"):
                report_start[name.split(":", 1)[1]] = scans[0].stamp
            cells = []
            tot[0] += len(scans)
            for j, det in enumerate(detectors):
                n = [len(det.detect(s)) for s in scans]
                cells.append(f"{sum(n)} ({sum(1 for k in n if k)})")
                tot[1 + 2 * j] += sum(n)
                tot[2 + 2 * j] += sum(1 for k in n if k)
            print(f"| {split} | `{name}` | {len(scans)} | " + " | ".join(cells) + " |")
        cells = [f"**{tot[1 + 2 * j]}** ({tot[2 + 2 * j]})" for j in range(len(folders))]
        print(f"| {split} | all | {tot[0]} | " + " | ".join(cells) + " |")
    print()
    print("| `negative_2.bag` tracked | " + " | ".join(
        f"{k}: confirmed tracks / track-scans (in the report part)" for k in folders) + " |")
    print("|---|" + "---|" * len(folders))
    for topic, t_cut in report_start.items():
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
