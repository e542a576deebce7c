"""Run every benchmark in this folder and rewrite docs/benchmarks/*.md and docs/benchmarks.md.

Command: ``make bench`` (or ``.venv/bin/python -m benchmarks.run_all``). Takes
tens of minutes on 2 cores; each benchmark can also be run alone as
``python -m benchmarks.bench_<area> --write``.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ORDER = ["discrete", "kalman", "raycast", "detector", "tracking", "stereo", "freespace"]


def main() -> int:
    failed = []
    for name in ORDER:
        mod = f"benchmarks.bench_{name}"
        if not (ROOT / "benchmarks" / f"bench_{name}.py").exists():
            continue
        print(f"== {mod}", flush=True)
        if subprocess.call([sys.executable, "-m", mod, "--write"], cwd=ROOT) != 0:
            failed.append(mod)
    subprocess.call([sys.executable, str(ROOT / "tools" / "gen_benchmarks_index.py")], cwd=ROOT)
    if failed:
        print(f"failed: {failed}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
