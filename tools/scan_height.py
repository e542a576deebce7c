"""The shipped wheelchair models at other scan heights than the paper's 0.20 m.

Robots mount their scanners at different heights (DROW's S300 at 0.37 m); the plane then
cuts the wheels into other chords. Generates the reported rooms set (seed 100, never used
for training or tuning) at several ``DatasetConfig.scan_height`` values, segments each with
the shipped segmenter and scores the shipped detector and orientation model on it as
``tools/detection_generalisation.py`` does (threshold 0.5; TPR at precision >= 0.97).
Writes the section between the markers in ``docs/detection_generalisation.md``.

Run: ``.venv/bin/python tools/scan_height.py`` (about five minutes: four datasets per height,
cached in ``data_cache/``).
"""

from __future__ import annotations

import datetime
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from perception.classifiers.evaluation import tpr_at_precision  # noqa: E402
from perception.classifiers.paper_tables import _transfer  # noqa: E402
from perception.classifiers.train import scan_ids, segmenter_config, training_config  # noqa: E402
from perception.datasets import DatasetConfig, load_or_generate  # noqa: E402
from perception.pipeline import LaserDetector  # noqa: E402

HEIGHTS = (0.12, 0.16, 0.20, 0.25, 0.30, 0.37)
#: The reported rooms seed and three fresh ones (no training, validation or report set uses
#: 500-502): one seed's TPR at precision >= 0.97 moves by 10 points between redraws.
SEEDS = (100, 500, 501, 502)
DOC = ROOT / "docs" / "detection_generalisation.md"
BEGIN, END = "<!-- scan-height:begin -->", "<!-- scan-height:end -->"


def main() -> None:
    models = ROOT / "perception" / "models"
    seg = segmenter_config(models)
    det = LaserDetector.load(models, "wheelchair")
    assert det.orientation_model is not None
    rows = []
    col = list(det.detector.classes_).index("wheelchair")
    for h in tqdm(HEIGHTS, desc="scan heights"):
        base = training_config("rooms", seg)
        per_seed = []
        for seed in SEEDS:
            ds = load_or_generate(DatasetConfig(**{**base.__dict__, "scan_height": h}), seed=seed, progress=False)
            r = _transfer(det.detector, det.orientation_model, ds)
            p = det.detector.predict_proba(ds.points, context=np.asarray(ds.scan_context), scans=scan_ids(ds))[:, col]
            r["tpr97"] = tpr_at_precision(np.asarray(ds.labels) == "wheelchair", p)
            per_seed.append(r)

        def cell(key: str, fmt: str = "pct", runs: list[dict[str, float]] = per_seed) -> str:
            v = np.array([r[key] for r in runs])
            if fmt == "pct":
                return f"{v.mean():.1%} ± {v.std(ddof=1):.1%}"
            return f"{v.mean():.3f} ± {v.std(ddof=1):.3f}"

        n = int(sum(r["n_wheelchairs"] for r in per_seed))
        rows.append(f"| {h:.2f} m{' (trained)' if h == 0.20 else ''} | {n} | {cell('tpr')} | "
                    f"{cell('precision', 'f')} | {cell('tpr97')} | {cell('orientation')} | {cell('combined')} |")
        print(rows[-1], flush=True)
    section = [
        BEGIN,
        "## Other scan heights (shipped models, trained at 0.20 m)",
        "",
        f"Command: `.venv/bin/python tools/scan_height.py` ({datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC).",
        f"Rooms sets of seeds {', '.join(map(str, SEEDS))} (the reported seed and three fresh ones; the LMS200",
        "at 1 deg) generated at each height (`DatasetConfig.scan_height`: the plane cuts the manual",
        "wheelchairs' wheels into other chords; the other objects, pedestrians' legs included, are the",
        "same at every height), segmented with the shipped segmenter and scored as in the tables above",
        "(threshold 0.5). Mean ± standard deviation over the four seeds; clusters summed. Nothing was",
        "trained or tuned on any of these sets.",
        "",
        "| scan height | wheelchair clusters (4 seeds) | TPR @ 0.5 | precision @ 0.5 | TPR @ precision >= 0.97 | "
        "orientation | combined |",
        "|---|---|---|---|---|---|---|",
        *rows,
        "",
        END,
    ]
    text = DOC.read_text()
    if BEGIN in text:
        head, rest = text.split(BEGIN, 1)
        text = head + "\n".join(section) + rest.split(END, 1)[1]
    else:
        marker = "## Gradient-boosted trees"
        head, rest = text.split(marker, 1)
        text = head + "\n".join(section) + "\n\n" + marker + rest
    DOC.write_text(text)
    print(f"wrote {DOC.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
