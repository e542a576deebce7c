"""Bitwise record of the detectors' outputs, to show that a speed change changes no float.

``dump OUT.npz`` runs the shipped wheelchair and leg ``LaserDetector`` on 640 simulated scans
(8 scene / scanner sets, the benchmark's cluttered room included) and stores, per set and
detector, every float of every detection as its raw 64-bit pattern (stamp, position,
covariance, class probability, point and cluster counts, orientation posterior, beam
indices), plus the public feature kernels' outputs on every 4th scan. ``compare A.npz
B.npz`` says whether two dumps are bitwise equal, names the arrays that differ and counts the
differing and the equal ones by kind (detections of each detector, feature kernels, scores).

Usage (the tree whose code is recorded comes first on the path)::

    PYTHONPATH=. .venv/bin/python tools/detector_golden.py dump /tmp/after.npz
    PYTHONPATH=/tmp/old_tree .venv/bin/python tools/detector_golden.py dump /tmp/before.npz
    .venv/bin/python tools/detector_golden.py compare /tmp/before.npz /tmp/after.npz
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from numpy.typing import NDArray

#: (scene, scanner, scans, simulator seed, with the benchmark's extra clutter)
SETS = (("room_a", "lms200", 200, 0, True), ("room_a", "ring1440", 40, 0, True),
        ("room_a", "lms200", 80, 1, False), ("room_b", "lms200", 80, 2, False),
        ("ward_corridor", "lms200", 80, 3, False), ("hospital_corridor", "lms200", 80, 4, False),
        ("room_b", "s300", 40, 5, False), ("ward_corridor", "urg04lx", 40, 6, False))


def _scans(name: str, scanner_name: str, n: int, seed: int, clutter: bool) -> list:
    from benchmarks.bench_detector import CLUTTER
    from perception.scan import scanner
    from perception.simulation import Simulation, load_scenario
    from perception.simulation.scenario import ObjectSpec

    s = load_scenario(name)
    if clutter:
        s = s.with_objects([ObjectSpec(c, 100 + k, {}, {"pose": [x, y, 0.0]})
                            for k, (c, x, y) in enumerate(CLUTTER)])
    sim = Simulation(s, scanner=scanner(scanner_name), rng=seed)
    return [f.scan for f in sim.run(duration=n / sim.scanner.rate_hz)][:n]


def dump() -> dict[str, NDArray[np.generic]]:
    """The record: arrays by name (``uint64`` bit patterns for detections, floats for kernels)."""
    from perception.features import geometric_features, neighbour_features, scan_features, signed_features
    from perception.pipeline import LaserDetector

    out: dict[str, NDArray[np.generic]] = {}
    dets = {t: LaserDetector.default(t) for t in ("wheelchair", "leg")}
    for name, sc, n, seed, clutter in SETS:
        key = f"{name}_{sc}_{seed}"
        scans = _scans(name, sc, n, seed, clutter)
        for target, d in dets.items():
            rows = []
            for k, s in enumerate(scans):
                for det in d.detect(s):
                    probs = det.orientation_probs if det.orientation_probs is not None else np.zeros(0)
                    rows.append(np.concatenate((
                        [k, det.stamp], det.position, det.covariance.ravel(),
                        [det.class_probability, det.n_points, det.extras["n_clusters"]], probs,
                        np.asarray(det.extras["beam_indices"], dtype=float))).view(np.uint64))
            out[f"{key}_{target}"] = np.concatenate(rows) if rows else np.zeros(0, np.uint64)
            out[f"{key}_{target}_lengths"] = np.array([r.size for r in rows], dtype=np.int64)
        d = dets["wheelchair"]
        for k, s in enumerate(scans[::4]):
            segs = d.segmenter.segment(s)
            if not segs:
                continue
            ctx = scan_features(s, segs)
            out[f"{key}_{k}_geometric"] = geometric_features(segs)
            out[f"{key}_{k}_signed"] = signed_features(segs)
            out[f"{key}_{k}_neighbours"] = neighbour_features(segs)
            out[f"{key}_{k}_scan"] = ctx
            out[f"{key}_{k}_score"] = d.score(segs, context=ctx)
            out[f"{key}_{k}_orientation"] = d.orientation(segs)
    return out


def compare(a: dict[str, NDArray[np.generic]], b: dict[str, NDArray[np.generic]]) -> list[str]:
    """Names of the arrays that are missing on one side or not bitwise equal (empty: identical)."""
    bad = sorted(set(a) ^ set(b))
    for k in sorted(set(a) & set(b)):
        x, y = np.asarray(a[k]), np.asarray(b[k])
        if x.shape != y.shape or x.dtype != y.dtype or x.tobytes() != y.tobytes():
            bad.append(k)
    return bad


def kind_of(name: str) -> str:
    """The record kind of an array name, without its set and scan index (e.g. ``"leg"``, ``"score"``)."""
    for scene, sc, _, seed, _ in SETS:
        key = f"{scene}_{sc}_{seed}_"
        if name.startswith(key):
            rest = name[len(key):]
            head, _, tail = rest.partition("_")
            return tail if head.isdigit() else rest
    return name


def tally(names: list[str]) -> dict[str, int]:
    """How many of ``names`` there are of each :func:`kind_of`, sorted by kind."""
    out: dict[str, int] = {}
    for n in names:
        out[kind_of(n)] = out.get(kind_of(n), 0) + 1
    return dict(sorted(out.items()))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("dump").add_argument("out")
    cmp = sub.add_parser("compare")
    cmp.add_argument("a")
    cmp.add_argument("b")
    args = ap.parse_args(argv)
    if args.cmd == "dump":
        rec = dump()
        np.savez(args.out, **rec)
        n = sum(v.size for k, v in rec.items() if k.endswith("_lengths"))
        print(f"{len(rec)} arrays, {n} detections -> {args.out}")
        return 0
    with np.load(args.a) as fa, np.load(args.b) as fb:
        a, b = dict(fa), dict(fb)
    bad = compare(a, b)
    if not bad:
        print(f"bitwise identical ({len(a)} arrays)")
    else:
        same = sorted(set(a) & set(b) - set(bad))
        print(f"{len(bad)} of {len(set(a) | set(b))} arrays differ: {', '.join(bad[:20])}")
        print(f"differ by kind: {tally(bad)}")
        print(f"bitwise equal by kind: {tally(same)}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
