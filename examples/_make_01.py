"""Write examples/01_bayes_filter_by_hand.ipynb (run: .venv/bin/python examples/_make_01.py).

The notebook is stored without outputs; the test suite executes it.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

CELLS = [
    new_markdown_cell(
        """# 01 — The Bayes filter by hand

A discrete Bayes filter over named states, checked number by number against a
hand computation. Two cases:

1. the door of *Probabilistic Robotics* (Thrun, Burgard, Fox 2005, sec. 2.4.2),
   in exact `Fraction` arithmetic, with each step's derivation printed by
   `StepRecord.explain()`;
2. a small version of the BR freespace filter of the stereo wheelchair paper:
   states FS (free space) / OB (obstacle), controls move / stop, and the paper's
   decision rule — the mean posterior over the last n steps against 0.8.

Conventions: transitions are column-stochastic, `T[i, j] = P(x_t = i | u, x_{t-1} = j)`,
so the prediction is `pbar = T @ p`; measurement tables are `M[z, i] = P(z | x = i)`."""
    ),
    new_code_cell(
        """from fractions import Fraction as F

import matplotlib.pyplot as plt

from estimation.beliefs import Categorical
from estimation.discrete import (
    AveragedPosteriorDecision,
    ControlledTransition,
    DiscreteBayesFilter,
    LikelihoodTable,
)"""
    ),
    new_markdown_cell(
        """## The door

Prior (1/2, 1/2) over (open, closed). Sensor: P(z=open | open) = 3/5,
P(z=open | closed) = 1/5. Pushing opens a closed door with probability 4/5 and
leaves an open door open; doing nothing changes nothing. Columns of each
matrix are the previous state."""
    ),
    new_code_cell(
        """door = DiscreteBayesFilter(
    Categorical([F(1, 2), F(1, 2)], ("open", "closed")),
    ControlledTransition(
        {"push": [[1, F(4, 5)], [0, F(1, 5)]], "nothing": [[1, 0], [0, 1]]},
        ("open", "closed"),
    ),
    LikelihoodTable({"open": [F(3, 5), F(1, 5)], "closed": [F(2, 5), F(4, 5)]}, ("open", "closed")),
)
first = door.step("nothing", "open")
print(first.explain())"""
    ),
    new_markdown_cell(
        """By hand: the product is (3/5 · 1/2, 1/5 · 1/2) = (3/10, 1/10), the
normaliser 2/5, the posterior (3/4, 1/4). Next the robot pushes:
P(open) = 1 · 3/4 + 4/5 · 1/4 = 19/20 before sensing, then
(3/5 · 19/20) / (3/5 · 19/20 + 1/5 · 1/20) = 57/58."""
    ),
    new_code_cell(
        """second = door.step("push", "open")
print(second.explain())
assert first.posterior["open"] == F(3, 4)
assert second.predicted["open"] == F(19, 20)
assert second.posterior["open"] == F(57, 58)"""
    ),
    new_markdown_cell(
        """## A small BR freespace filter

Moving changes the scene ahead: P(FS | move, FS) = 3/4, P(FS | move, OB) = 1/4;
stopping keeps it. The stereo freespace test reports fs or ob with
P(fs | FS) = 4/5, P(fs | OB) = 1/5. The decision rule accepts free space when
the mean of P(FS) over the last 3 posteriors is at least 4/5."""
    ),
    new_code_cell(
        """states = ("FS", "OB")
br = DiscreteBayesFilter(
    Categorical([F(1, 2), F(1, 2)], states),
    ControlledTransition(
        {"move": [[F(3, 4), F(1, 4)], [F(1, 4), F(3, 4)]], "stop": [[1, 0], [0, 1]]}, states
    ),
    LikelihoodTable({"fs": [F(4, 5), F(1, 5)], "ob": [F(1, 5), F(4, 5)]}, states),
)
rule = AveragedPosteriorDecision("FS", threshold=F(4, 5), window=3)
controls = ["stop", "stop", "move", "move", "stop", "stop"]
sensed = ["fs", "fs", "ob", "fs", "fs", "fs"]
p_fs, means, decisions = [], [], []
print(f"{'t':>2} {'u':>5} {'z':>3} {'P(FS) predicted':>16} {'P(FS) posterior':>16} {'mean(3)':>9}  pass?")
for t, (u, z) in enumerate(zip(controls, sensed), start=1):
    rec = br.step(u, z)
    decision = rule.update(rec.posterior)
    p_fs.append(float(rec.posterior["FS"]))
    means.append(float(rule.mean))
    decisions.append(decision)
    full = f"{float(rule.mean):9.3f}" if decision is not None else f"{'-':>9}"  # a full window only
    print(f"{t:>2} {u:>5} {z:>3} {str(rec.predicted['FS']):>16} {str(rec.posterior['FS']):>16} "
          f"{full}  {decision}")"""
    ),
    new_markdown_cell(
        """Step 3 by hand: after two stops with fs the belief is (16/17, 1/17); moving
gives P(FS) = 3/4 · 16/17 + 1/4 · 1/17 = 49/68, and sensing ob
(49/68 · 1/5) / (49/68 · 1/5 + 19/68 · 4/5) = 49/125. The mean of a full window
(three steps, from step 3 on; before that the rule says `None`) first reaches 4/5 at
step 6."""
    ),
    new_code_cell(
        """assert br.history[2].posterior["FS"] == F(49, 125)
assert decisions == [None, None, False, False, False, True]
print(br.history[2].explain())

fig, ax = plt.subplots(figsize=(6, 3))
steps = range(1, len(p_fs) + 1)
ax.plot(steps, p_fs, "o-", label="P(FS) posterior")
ax.plot(steps, means, "s--", label="mean of last 3")
ax.axhline(0.8, color="k", lw=0.8, label="threshold 0.8")
ax.set_xlabel("step")
ax.set_ylim(0, 1)
ax.legend(loc="lower right", fontsize=8)
plt.show()"""
    ),
    new_markdown_cell(
        """For long runs use `LogDiscreteBayesFilter` (same API, log-space arithmetic),
and for many filters at once `BatchDiscreteBayesFilter` (beliefs as an
`(N, K)` array). See `docs/concepts/discrete_bayes.md`."""
    ),
]


def main() -> None:
    """Write the notebook next to this script."""
    nb = new_notebook(cells=CELLS)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    path = Path(__file__).resolve().parent / "01_bayes_filter_by_hand.ipynb"
    nbformat.write(nb, path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
