"""Build examples/03_freespace_from_stereo.ipynb (run: .venv/bin/python examples/_make_03.py)."""

from pathlib import Path

import nbformat as nbf

nb = nbf.v4.new_notebook()
cells: list[nbf.NotebookNode] = []


def md(text: str) -> None:
    cells.append(nbf.v4.new_markdown_cell(text))


def code(text: str) -> None:
    cells.append(nbf.v4.new_code_cell(text))


md("""# Freespace from stereo: SAD disparity, 2D distance map, the BR decision

The chain of Nguyen & Nguyen (2011) on synthetic doorways with ground truth:
a rectified pair → SAD disparity → 3D points → 2D distance map → gap (width, height)
→ two Bayes filters (height, width) with move/stop control → pass / stop → steering.
Runs in well under 30 s.""")
code("""import numpy as np
import matplotlib.pyplot as plt
from fractions import Fraction

from perception.stereo import SADMatcher, point_map, distance_map, extract_freespace, measure_freespace
from perception.stereo_render import default_camera, doorway_scene, render_stereo
from decision.freespace import ChairGeometry, FreespaceEstimator, classify_gap, evaluate_doorway

cam = default_camera()          # Bumblebee-like: 640 x 480, 50 deg HFOV, 12 cm baseline
chair = ChairGeometry()         # 1.2 m high, 0.9 m safe width, 0.5 m safety distance
cam""")
md("## A door with a bar at 1.15 m (the paper's Experiment 1), 3 m ahead")
code("""scene = doorway_scene("bar", distance=3.0)
frame = render_stereo(scene, cam, rng=1)
disp = SADMatcher(num_disparities=48).compute(frame.left, frame.right)
err = np.abs(disp.disparity - frame.disparity)[disp.measured]
print(f"measured pixels {disp.measured.mean():.1%}, error > 0.5 px on {np.mean(err > 0.5):.1%} of them")
fig, ax = plt.subplots(1, 2, figsize=(9, 3))
ax[0].imshow(frame.left, cmap="gray"); ax[0].set_title("left image")
ax[1].imshow(disp.disparity, vmin=10, vmax=32); ax[1].set_title("SAD disparity")
for a in ax: a.axis("off")""")
code("""m = measure_freespace(frame.left, frame.right, cam, camera_height=1.0)
gap = m.nearest_to(0.0)
print(f"true width {scene.door_width:.3f} m, measured {gap.width:.3f} m")
print(f"true clear height {scene.clear_height:.3f} m, measured {gap.height:.3f} m")
print("measurements (z_h, z_w):", classify_gap(gap, chair))
d = m.distance
plt.figure(figsize=(6, 2.5))
plt.step(d.centres, np.where(np.isfinite(d.depth), d.depth, 5.2), where="mid", label="nearest depth")
plt.step(d.centres, d.height, where="mid", label="overhead height")
plt.axhline(1.2, ls=":", color="k"); plt.gca().invert_xaxis(); plt.legend(); plt.xlabel("y (m)");""")
md("""## The BR filter, worked by hand

Default model: P(z=FS|FS) = P(z=OB|OB) = 9/10, T_move keeps the state with 19/20,
T_stop with 99/100, prior 1/2. Everything is exact (Fractions).""")
code("""est = FreespaceEstimator(chair, window=3)
for u, zh, zw in [("stop", "FS", "FS"), ("move", "FS", "FS"), ("move", "OB", "FS")]:
    dec = est.step(u, zh, zw)
print(est.height_filter.history[-1].explain())
print()
print("averaged P(h=FS) over 3:", dec.height_fs, "=", float(dec.height_fs))
print(dec)""")
md("## One call per doorway (what `wheelsense freespace LEFT RIGHT` does)")
code("""for kind in ("bar", "open", "narrow", "fits"):
    f = render_stereo(doorway_scene(kind), cam, rng=7)
    print(f"{kind:7s}", evaluate_doorway(f.left, f.right, cam, 1.0, n_frames=5))""")
md("## Closed loop: binary-histogram steering through a 1.3 m door, and VFH+")
code("""from decision.world2d import HistogramAgent, VFHAgent, doorway_world, random_start, run_closed_loop
world = doorway_world(door_width=1.3)
fig, ax = plt.subplots(figsize=(6, 3))
for agent, colour in ((HistogramAgent(), "C0"), (VFHAgent(), "C1")):
    for seed in range(5):
        rng = np.random.default_rng(seed)
        res = run_closed_loop(world, agent, random_start(rng, world), rng)
        ax.plot(res.trajectory[:, 0], res.trajectory[:, 1], color=colour, lw=1,
                label=agent.name if seed == 0 else None)
        print(f"{agent.name:26s} seed {seed}: success={res.success}, min clearance {res.min_clearance:.2f} m")
for s in world.segments:
    ax.plot(s[:, 0], s[:, 1], "k", lw=1)
ax.set_xlim(0, 9); ax.set_ylim(-2, 2); ax.set_aspect("equal"); ax.legend(fontsize=7);""")
nb["cells"] = cells
nb["metadata"]["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
nbf.write(nb, Path(__file__).with_name("03_freespace_from_stereo.ipynb"))
