"""How far scoring a bag alone (``score_bag``) is from scoring with the simulator's truth.

For fresh scenes (seeds never used elsewhere) this simulates a run, writes it as a bag
(``simulate_to_bag``), tracks wheelchairs with ``track_bag`` (poses from the bag's /tf),
and scores the same track file twice:

* ``score_bag``: truth from the bag's PoseArray, visible when the scan has at least 3
  returns within 0.65 m (``scan_visibility``);
* the simulator's visibility: at least 3 valid returns owned by the chair
  (``SimFrame.returns_per_object``, as the corridor benchmark).

It also prints how often the two visibility rules agree, and the MOTA of tracking the
same bag on its simulated odometry (``pose_source="odom"``, which drifts) and with
``pose_source="none"`` (what ``wheelsense track`` did before it read /tf).
The shipped scenes move their robot in a straight line at constant speed, which a
constant-velocity tracker absorbs even in the sensor frame; the ``ward_corridor`` scene
is also run with its robot driving a 1.5 m x 1 m loop and turning on the spot at each
corner (90 deg at 1.5 rad/s).

Run: ``.venv/bin/python tools/bag_scoring_check.py``
"""

from __future__ import annotations

import tempfile
from importlib import resources
from pathlib import Path

import numpy as np
from tqdm import tqdm

from decision.pipeline import TRUTH_RADIUS, scan_visibility, score_bag, track_bag
from estimation.tracking import score_tracks_jsonl
from perception.io import write_simulation
from perception.simulation import Scenario, Simulation, load_scenario

DURATION = 20.0
_STRAIGHT = "sensor: {waypoints: [[0.0, 0.0], [1.5, 0.0]], speed: 0.1, pause: 5.0}"
_LOOP = "sensor: {waypoints: [[0.0, 0.0], [1.5, 0.0], [1.5, 1.0], [0.0, 1.0]], speed: 0.25, loop: true}"


def _turning_ward() -> Scenario:
    text = (resources.files("perception") / "scenarios" / "ward_corridor.yaml").read_text()
    assert _STRAIGHT in text, "the ward corridor's robot line changed"
    return Scenario._parse(text.replace(_STRAIGHT, _LOOP), "ward_corridor, turning robot")


SCENES = ([("hospital_corridor", s, load_scenario("hospital_corridor")) for s in (60, 61, 62)]
          + [("ward_corridor", s, load_scenario("ward_corridor")) for s in (60, 61, 62)]
          + [("ward_corridor, turning robot", s, _turning_ward()) for s in (60, 61, 62)])


def main() -> None:
    rows = []
    agree = total = sim_only = bag_only = 0
    for name, seed, scenario in tqdm(SCENES, desc="scenes"):
        frames = Simulation(scenario, rng=seed).run(duration=DURATION)
        with tempfile.TemporaryDirectory() as tmp:
            bag = Path(tmp) / "run.bag"
            write_simulation(bag, frames)
            truth, hidden = [], []
            for f in frames:
                counts = f.returns_per_object()
                chairs = [o for o in f.objects if o.cls == "wheelchair"]
                xy = f.to_sensor(np.array([[o.x, o.y] for o in chairs]).reshape(-1, 2))
                sim_vis = np.array([o.id < counts.size and counts[o.id] >= 3 for o in chairs], dtype=bool)
                bag_vis = scan_visibility(f.scan, xy, TRUTH_RADIUS["wheelchair"])
                agree += int((sim_vis == bag_vis).sum())
                total += len(chairs)
                sim_only += int((sim_vis & ~bag_vis).sum())
                bag_only += int((bag_vis & ~sim_vis).sum())
                truth.append((f.scan.stamp, {o.id: p for o, p, v in zip(chairs, xy, sim_vis, strict=True) if v}))
                hidden.append(xy[~sim_vis])
            result = {}
            for source in ("auto", "odom", "none"):
                out = Path(tmp) / source
                track_bag(bag, out_dir=out, target="wheelchair", animation=False, progress=False,
                          pose_source=source)
                result[source] = score_bag(out / "tracks.jsonl", bag, "wheelchair")
            sim = score_tracks_jsonl(Path(tmp) / "auto" / "tracks.jsonl", truth, dont_care=hidden)
            rows.append((name, seed, sim, result["auto"], result["odom"], result["none"]))
    print(f"visibility: the two rules agree on {agree} of {total} chair-scans ({100 * agree / total:.1f} %); "
          f"simulator only {sim_only}, bag rule only {bag_only}")
    print("| scene | chair-scans (sim / bag rule) | MOTA, simulator visibility | MOTA (FP / ID switches), "
          "score_bag | the same, tracked on /odom | the same, poses ignored |")
    print("|---|---|---|---|---|---|")
    for name, seed, sim, *rs in rows:
        cells = " | ".join(f"{r.mota:.3f} ({r.n_false_positives} / {r.n_switches})" for r in rs)
        print(f"| {name} {seed} | {sim.n_objects} / {rs[0].n_objects} | {sim.mota:.3f} | {cells} |")


if __name__ == "__main__":
    main()
