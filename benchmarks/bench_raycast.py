"""Ray-casting speed: the all-at-once numpy cast against two loop peers, side by side.

Scene: 30 objects in a 10 x 8 m room (its 4 walls count as 4 of the 30):
6 manual wheelchairs with users, 6 walking people, 4 chairs, 3 tables,
3 boxes, 2 bins, 2 columns; together S segments and C circles (printed).
Scanners: the LMS200 (181 beams) and the 360-deg 1440-beam preset.

Peers, in the same run, checked to give the same ranges (1e-9 m) first:

* ``cast_rays``: for evenly spaced beams, each primitive's angular interval
  picks the beams that can meet it and all those (beam, primitive) pairs are
  intersected in one set of numpy array ops (dense beam x primitive arrays for
  uneven beams);
* per-primitive loop: a Python loop over primitives, numpy over beams (the
  usual "for each obstacle" simulator);
* per-beam loop: a Python loop over beams, numpy over primitives.

Also timed: one full :meth:`Simulation.frame` (primitives of the moving
objects, casting, noise, ground truth), a 60 s run of ``hospital_corridor`` and
the default labelled dataset.
Each timing is the median of ``--repeat`` calls. Run as
``.venv/bin/python -m benchmarks.bench_raycast`` and pass ``--write`` to write
``docs/benchmarks/raycast.md``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from perception.scan import lms200, ring1440
from perception.simulation import (
    Primitives,
    Simulation,
    Trajectory,
    World,
    WorldObject,
    cast_rays,
    load_scenario,
    make_model,
)

ROOT = Path(__file__).resolve().parents[1]


def scene(rng: np.random.Generator) -> World:
    """The 30-object benchmark room, sensor at the origin facing +x."""
    objs: list[WorldObject] = []
    corners = [(-1, -4), (9, -4), (9, 4), (-1, 4)]
    for i in range(4):
        a, b = corners[i], corners[(i + 1) % 4]
        objs.append(WorldObject(i, make_model("wall", start=a, end=b), Trajectory.static((0, 0, 0))))
    kinds = (["wheelchair"] * 6 + ["person"] * 6 + ["chair"] * 4 + ["table"] * 3 + ["box"] * 3
             + ["bin"] * 2 + ["column"] * 2)
    placed: list[np.ndarray] = [np.zeros(2)]
    for j, cls in enumerate(kinds, start=4):
        while True:
            xy = rng.uniform([0.8, -3.3], [8.3, 3.3])
            if all(np.hypot(*(xy - q)) > 1.2 for q in placed):
                break
        placed.append(xy)
        if cls in ("wheelchair", "person"):
            psi = rng.uniform(-np.pi, np.pi)
            d = 0.4 * np.array([np.cos(psi), np.sin(psi)])
            tr = Trajectory.from_waypoints([xy - d, xy + d], 0.5)
        else:
            tr = Trajectory.static((xy[0], xy[1], rng.uniform(-np.pi, np.pi)))
        objs.append(WorldObject(j, make_model(cls), tr))
    return World(objs)


def per_primitive(origin: np.ndarray, angles: np.ndarray, w: Primitives) -> np.ndarray:
    """Peer: loop over primitives, numpy over beams."""
    dx, dy = np.cos(angles), np.sin(angles)
    best = np.full(angles.size, np.inf)
    for x1, y1, x2, y2 in w.segments:
        wx, wy, ex, ey = x1 - origin[0], y1 - origin[1], x2 - x1, y2 - y1
        den = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (wx * ey - wy * ex) / den
            u = (wx * dy - wy * dx) / den
        ok = (t > 1e-9) & (u >= 0) & (u <= 1)
        best = np.where(ok & (t < best), t, best)
    for cx, cy, r in w.circles:
        wx, wy = cx - origin[0], cy - origin[1]
        b = dx * wx + dy * wy
        disc = b * b - (wx * wx + wy * wy - r * r)
        with np.errstate(invalid="ignore"):
            t = b - np.sqrt(disc)
        ok = (disc >= 0) & (t > 1e-9)
        best = np.where(ok & (t < best), t, best)
    return best


def per_beam(origin: np.ndarray, angles: np.ndarray, w: Primitives) -> np.ndarray:
    """Peer: loop over beams, numpy over primitives."""
    s, c = w.segments, w.circles
    wx, wy, ex, ey = s[:, 0] - origin[0], s[:, 1] - origin[1], s[:, 2] - s[:, 0], s[:, 3] - s[:, 1]
    cx, cy, r = c[:, 0] - origin[0], c[:, 1] - origin[1], c[:, 2]
    cc = cx * cx + cy * cy - r * r
    out = np.empty(angles.size)
    for i, a in enumerate(angles):
        dx, dy = np.cos(a), np.sin(a)
        den = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (wx * ey - wy * ex) / den
            u = (wx * dy - wy * dx) / den
            b = dx * cx + dy * cy
            disc = b * b - cc
            tc = b - np.sqrt(disc)
        ts = np.where((t > 1e-9) & (u >= 0) & (u <= 1), t, np.inf)
        tc = np.where((disc >= 0) & (tc > 1e-9), tc, np.inf)
        out[i] = min(ts.min(initial=np.inf), tc.min(initial=np.inf))
    return out


def median_time(fn: Callable[[], object], repeat: int) -> float:
    """Median seconds per call over ``repeat`` calls (after one warm-up call)."""
    fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--write", action="store_true", help="write docs/benchmarks/raycast.md")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    world = scene(rng)
    prims = world.primitives(0.0)
    origin = np.zeros(2)
    rows = []
    for sc in (lms200(), ring1440()):
        ang = sc.angles
        ref = cast_rays(origin, ang, prims)[0]
        for peer in (per_primitive, per_beam):
            np.testing.assert_allclose(peer(origin, ang, prims), ref, rtol=0, atol=1e-9)
        t_vec = median_time(lambda a=ang: cast_rays(origin, a, prims), args.repeat)
        t_prim = median_time(lambda a=ang: per_primitive(origin, a, prims), max(args.repeat // 10, 5))
        t_beam = median_time(lambda a=ang: per_beam(origin, a, prims), max(args.repeat // 20, 3))
        sim = Simulation(world, sc, rng=1)
        t_frame = median_time(lambda s=sim: s.frame(0.5), max(args.repeat // 4, 10))
        rows.append((sc.name, sc.n_beams, t_vec, t_prim, t_beam, t_frame))
        print(f"{sc.name:10s} B={sc.n_beams:5d}  cast_rays {t_vec * 1e3:7.3f} ms  "
              f"per-primitive {t_prim * 1e3:7.2f} ms ({t_prim / t_vec:5.1f}x)  "
              f"per-beam {t_beam * 1e3:7.2f} ms ({t_beam / t_vec:5.1f}x)  "
              f"Simulation.frame {t_frame * 1e3:6.2f} ms")
    t0 = time.perf_counter()
    frames = Simulation(load_scenario("hospital_corridor"), rng=0).run()
    t_corr = time.perf_counter() - t0
    print(f"hospital_corridor: {len(frames)} frames (60 s at 9 Hz) in {t_corr:.2f} s")
    from perception.datasets import DatasetConfig, generate_dataset

    t0 = time.perf_counter()
    ds = generate_dataset(DatasetConfig(), seed=0, progress=False)
    t_ds = time.perf_counter() - t0
    print(f"generate_dataset(DatasetConfig()): {len(ds)} clusters in {t_ds:.1f} s")
    print(f"scene: {len(world.objects)} objects, S={len(prims.segments)} segments, "
          f"C={len(prims.circles)} circles")
    if args.write:
        lines = [
            "# Benchmark: ray casting", "",
            "One scan of a 30-object room (4 walls, 6 manual wheelchairs with users, 6 walking",
            "people, 4 chairs, 3 tables, 3 boxes, 2 bins, 2 columns: "
            f"S = {len(prims.segments)} segments and C = {len(prims.circles)} circles), "
            "median of repeated calls.",
            "All three casters were first checked to give the same ranges to 1e-9 m.", "",
            "Command: `.venv/bin/python -m benchmarks.bench_raycast --write`", "",
            f"Machine: {platform.machine()}, {os.cpu_count()} cores (shared with the other "
            f"engineers' runs), Python {platform.python_version()}, numpy {np.__version__}.", "",
            "| scanner | beams | `cast_rays` (ms) | per-primitive loop (ms) | ratio | "
            "per-beam loop (ms) | ratio | full `Simulation.frame` (ms) | target |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
        ]
        for name, b, tv, tp, tb, tf in rows:
            target = "<= 1 ms" if b == 181 else "<= 5 ms"
            ok = "met" if tv <= (1e-3 if b == 181 else 5e-3) else "MISSED"
            lines.append(f"| {name} | {b} | {tv * 1e3:.3f} | {tp * 1e3:.2f} | {tp / tv:.1f}x | "
                         f"{tb * 1e3:.2f} | {tb / tv:.1f}x | {tf * 1e3:.2f} | {target}: {ok} |")
        lines += [
            "", f"A 60 s run of `hospital_corridor` at 9 Hz ({len(frames)} frames, LMS200, "
            f"moving sensor, 5 wheelchairs, 3 people, a walker, furniture): {t_corr:.2f} s "
            "(target: well under 30 s).", "",
            f"The default labelled dataset, `generate_dataset(DatasetConfig(), seed=0)` (50 trials, "
            f"{len(ds)} clusters, simulation + segmentation + labelling): {t_ds:.1f} s "
            "(target: under 2 min).", "",
            "Notes", "",
            "- `cast_rays` takes each primitive's angular interval (a circle spans "
            "phi +- asin(r/d), a segment the arc between its ends' bearings), pairs it with "
            "the beams inside and intersects all pairs at once (see "
            "`perception/simulation/geometry.py`); uneven beam angles fall back to dense "
            "(B, S) and (B, C) arrays. The loops are the two obvious alternatives.",
            "- `Simulation.frame` adds placing the moving objects' primitives, the noise model "
            "(range noise, quantisation, dropouts, mixed pixels, see-through spokes) and the "
            "ground-truth states; that overhead, not the casting, dominates at 181 beams.",
            "- Timings are on a shared 2-core machine; expect some scatter between runs.",
        ]
        (ROOT / "docs" / "benchmarks" / "raycast.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
