"""False wheelchair detections and tracks on real scans without wheelchairs.

The leg_tracker bags of ``../shared/data/leg_tracker`` (a Hokuyo URG-04LX, 0.35 deg, in a lab)
hold people and furniture, no wheelchair: every wheelchair detection on them is false. Runs the
shipped wheelchair detector (and ``--baseline DIR``) on every LaserScan topic of every bag and
tracks ``negative_2.bag``'s three scanners with ``track_bag`` as ``wheelsense track --target
wheelchair`` does. Prints a Markdown table; nothing is tuned on it.

Run: ``.venv/bin/python tools/real_wheelchair_negatives.py [--baseline DIR]`` (about three
minutes per model folder).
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
from perception.io import list_topics, read_scans  # noqa: E402
from perception.pipeline import MODELS_DIR, LaserDetector  # noqa: E402

DATA = ROOT.parent / "shared" / "data" / "leg_tracker"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=None, help="a model folder to run beside the shipped models")
    args = ap.parse_args()
    folders = {"shipped": MODELS_DIR} | ({"before": Path(args.baseline)} if args.baseline else {})
    detectors = [LaserDetector.load(folder) for folder in folders.values()]
    bags = [DATA / "demo_stationary_simple_environment.bag", *sorted((DATA / "training_scans").glob("*.bag"))]
    print("| bag | scans | " + " | ".join(f"{k}: false detections (scans with one)" for k in folders) + " |")
    print("|---|---|" + "---|" * len(folders))
    for bag in bags:
        topics = [t for t, ty in list_topics(bag).items() if ty.endswith("LaserScan")]
        scans = [s for t in topics for s in read_scans(bag, t)]
        cells = []
        for det in detectors:
            n = [len(det.detect(s)) for s in scans]
            cells.append(f"{sum(n)} ({sum(1 for k in n if k)})")
        print(f"| `{bag.name}` ({', '.join(topics)}) | {len(scans)} | " + " | ".join(cells) + " |")
    print()
    print("| `negative_2.bag` tracked | " + " | ".join(f"{k}: confirmed tracks / track-scans" for k in folders) + " |")
    print("|---|" + "---|" * len(folders))
    neg = DATA / "training_scans" / "negative_2.bag"
    for topic in [t for t, ty in list_topics(neg).items() if ty.endswith("LaserScan")]:
        cells = []
        for folder in folders.values():
            with tempfile.TemporaryDirectory() as out:
                track_bag(neg, topic, out, target="wheelchair", animation=False, progress=False, models=folder)
                rows = [json.loads(line)["tracks"] for line in (Path(out) / "tracks.jsonl").read_text().splitlines()]
            cells.append(f"{len({t[0] for r in rows for t in r})} / {sum(len(r) for r in rows)}")
        print(f"| {topic} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
