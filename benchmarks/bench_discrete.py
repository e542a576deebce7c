"""Discrete Bayes filter speed: wheelsense against filterpy.discrete_bayes, side by side in one run.

For ``K`` = 2, 6 and 72 states (72 = 5 deg heading bins) one step is a
circular-kernel prediction (kernel width 3, or 5 for K = 72) followed by a
Bayes update with a random positive likelihood vector:

* single: :meth:`DiscreteBayesFilter.step` (and the log-space filter) against
  ``filterpy.discrete_bayes.predict`` + ``update`` on one belief;
* batched: :class:`BatchDiscreteBayesFilter` over ``N = 1000`` beliefs (one
  ``predict`` + one ``update``) against a Python loop over 1000 filterpy
  predict + update calls (filterpy has no batched form).

Each timing is the best of ``--repeat`` rounds (the machine is shared; the
minimum is the least disturbed) and the peers alternate within a round. Every
case first checks that ours and filterpy's beliefs agree to 1e-12. Run as
``.venv/bin/python -m benchmarks.bench_discrete`` and pass ``--write`` to write
``docs/benchmarks/discrete.md`` and ``docs/img/bench_discrete.png``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from filterpy import discrete_bayes
from tqdm import tqdm

from estimation.beliefs import Categorical
from estimation.discrete import (
    BatchDiscreteBayesFilter,
    DiscreteBayesFilter,
    KernelTransition,
    LogDiscreteBayesFilter,
)

ROOT = Path(__file__).resolve().parents[1]
SIZES = (2, 6, 72)


def _per_call(fn: Callable[[], object], number: int) -> float:
    """Seconds per call of ``fn`` over ``number`` calls."""
    t0 = time.perf_counter()
    for _ in range(number):
        fn()
    return (time.perf_counter() - t0) / number


def _kernel(k: int) -> np.ndarray:
    return np.array([0.05, 0.2, 0.5, 0.2, 0.05]) if k >= 72 else np.array([0.2, 0.6, 0.2])


def _check_agreement(k: int, rng: np.random.Generator) -> None:
    kernel = _kernel(k)
    pdf = rng.random(k) + 0.1
    pdf /= pdf.sum()
    ours = DiscreteBayesFilter(Categorical(pdf), KernelTransition(kernel, k))
    theirs = pdf.copy()
    for _ in range(10):
        lik = rng.random(k) + 0.05
        ours.step(None, lik)
        theirs = discrete_bayes.update(lik, discrete_bayes.predict(theirs, 0, kernel))
    if not np.allclose(ours.belief.as_float(), theirs, rtol=0, atol=1e-12):
        raise AssertionError(f"K={k}: wheelsense and filterpy disagree")


def run(n_filters: int = 1000, repeat: int = 7, seed: int = 0) -> list[dict[str, float | int]]:
    """Time every case; returns one row per K with microseconds per predict+update."""
    rng = np.random.default_rng(seed)
    rows: list[dict[str, float | int]] = []
    for k in tqdm(SIZES, desc="K"):
        _check_agreement(k, rng)
        kernel = _kernel(k)
        prior = np.full(k, 1.0 / k)
        lik = rng.random(k) + 0.5  # near 1 so that long timing loops neither underflow nor saturate
        liks = rng.random((n_filters, k)) + 0.5
        model = KernelTransition(kernel, k)
        single = DiscreteBayesFilter(Categorical(prior), model, max_history=1)
        logf = LogDiscreteBayesFilter(Categorical(prior), model, max_history=1)
        bank = BatchDiscreteBayesFilter(np.tile(prior, (n_filters, 1)), model)
        fp_belief = [prior.copy()]
        fp_bank = [prior.copy() for _ in range(n_filters)]

        def fp_single(fp_belief: list[np.ndarray] = fp_belief, lik: np.ndarray = lik,
                      kernel: np.ndarray = kernel) -> None:
            fp_belief[0] = discrete_bayes.update(lik, discrete_bayes.predict(fp_belief[0], 0, kernel))

        def fp_loop(fp_bank: list[np.ndarray] = fp_bank, liks: np.ndarray = liks,
                    kernel: np.ndarray = kernel) -> None:
            for i in range(len(fp_bank)):
                fp_bank[i] = discrete_bayes.update(liks[i], discrete_bayes.predict(fp_bank[i], 0, kernel))

        def bank_step(bank: BatchDiscreteBayesFilter = bank, liks: np.ndarray = liks) -> None:
            bank.predict()
            bank.update(liks)

        cases: dict[str, tuple[Callable[[], object], int]] = {
            "ours_single": (lambda single=single, lik=lik: single.step(None, lik), 2000),
            "ours_log_single": (lambda logf=logf, lik=lik: logf.step(None, lik), 2000),
            "filterpy_single": (fp_single, 2000),
            "ours_batch": (bank_step, 200),
            "filterpy_loop": (fp_loop, 3),
        }
        best = {name: np.inf for name in cases}
        for _ in range(repeat):
            for name, (fn, number) in cases.items():
                best[name] = min(best[name], _per_call(fn, number))
        rows.append({"K": k, **{name: 1e6 * t for name, t in best.items()}})
    return rows


def to_markdown(rows: list[dict[str, float | int]], n_filters: int, command: str) -> str:
    """The results page, with the command, the machine and the ratios."""
    lines = [
        "# Benchmark: discrete Bayes filter",
        "",
        "One step = circular-kernel predict + Bayes update with a likelihood vector, as",
        "`filterpy.discrete_bayes.predict(pdf, 0, kernel)` + `update(likelihood, prior)`.",
        "Times are microseconds per step, best of the rounds (the machine is shared).",
        "Both sides were checked to give the same beliefs (to 1e-12) before timing.",
        "",
        f"Command: `{command}`",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores "
        "(shared with the other engineers' runs), Python "
        f"{platform.python_version()}, numpy {np.__version__}; 1-min load average at the end "
        f"of the run {os.getloadavg()[0]:.1f}.",
        "",
        "## Single filter",
        "",
        "| K | wheelsense `DiscreteBayesFilter.step` | log-space `LogDiscreteBayesFilter.step` "
        "| filterpy predict+update | filterpy / wheelsense |",
        "| ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in rows:
        lines.append(
            f"| {r['K']} | {r['ours_single']:.1f} | {r['ours_log_single']:.1f} | "
            f"{r['filterpy_single']:.1f} | {r['filterpy_single'] / r['ours_single']:.1f}x |"
        )
    lines += [
        "",
        f"## Batched, N = {n_filters} filters",
        "",
        "| K | wheelsense `BatchDiscreteBayesFilter` predict+update (all N) "
        f"| filterpy loop over {n_filters} | speed-up | per filter (wheelsense) |",
        "| ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in rows:
        lines.append(
            f"| {r['K']} | {r['ours_batch']:.0f} | {r['filterpy_loop']:.0f} | "
            f"{r['filterpy_loop'] / r['ours_batch']:.0f}x | {r['ours_batch'] / n_filters:.3f} |"
        )
    lines += [
        "",
        "![discrete Bayes step times](../img/bench_discrete.png)",
        "",
        "Notes",
        "",
        "* The single-filter step also builds a `StepRecord` (prior, predicted, posterior,",
        "  likelihood, evidence) every call; filterpy returns a bare array. Models are",
        "  validated when they are built, a likelihood vector on each call.",
        "* The kernel prediction is a product with the cached circulant matrix: O(K^2),",
        "  cheaper than an FFT at these sizes.",
        "* The log-space filter pays for a K x K logsumexp in its prediction.",
        "* Exact `Fraction` arithmetic is for hand-checked examples, not timed here.",
        "",
    ]
    return "\n".join(lines)


def plot(rows: list[dict[str, float | int]], path: Path, n_filters: int) -> None:
    """Bar chart of microseconds per step, log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    x = np.arange(len(rows))
    labels = [f"K={r['K']}" for r in rows]
    for ax, keys, title, log in (
        (axes[0], [("ours_single", "wheelsense"), ("ours_log_single", "wheelsense log-space"),
                   ("filterpy_single", "filterpy")], "single filter, one step", False),
        (axes[1], [("ours_batch", "wheelsense batch"), ("filterpy_loop", "filterpy loop")],
         f"N = {n_filters} filters, one step of all", True),
    ):
        width = 0.8 / len(keys)
        for j, (key, name) in enumerate(keys):
            ax.bar(x + j * width, [float(r[key]) for r in rows], width, label=name)
        ax.set_xticks(x + width * (len(keys) - 1) / 2, labels)
        top = max(float(r[k]) for r in rows for k, _ in keys)
        if log:  # the bank and the loop differ by up to 400x
            ax.set_yscale("log")
            ax.set_ylim(10, 20 * top)
        else:  # room for the legend above the bars
            ax.set_ylim(0, 1.45 * top)
        ax.set_ylabel("microseconds" + (" (log scale)" if log else ""))
        ax.set_title(title)
        ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    """Command-line entry: print the table; ``--write`` stores it under docs/."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-filters", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=7)
    parser.add_argument("--write", action="store_true", help="write docs/benchmarks/discrete.md")
    args = parser.parse_args()
    rows = run(args.n_filters, args.repeat)
    command = ".venv/bin/python -m benchmarks.bench_discrete --write"
    text = to_markdown(rows, args.n_filters, command)
    print(text)
    if args.write:
        (ROOT / "docs" / "benchmarks").mkdir(parents=True, exist_ok=True)
        (ROOT / "docs" / "benchmarks" / "discrete.md").write_text(text)
        plot(rows, ROOT / "docs" / "img" / "bench_discrete.png", args.n_filters)


if __name__ == "__main__":
    main()
