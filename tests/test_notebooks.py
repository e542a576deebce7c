"""Execute every notebook in examples/ and the README's planner example.

A notebook that raises fails the test; outputs are not stored back.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "examples").glob("[0-9][0-9]_*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path: Path) -> None:
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    )
    client.execute()


def test_there_are_notebooks() -> None:
    assert len(NOTEBOOKS) >= 1, "examples/ should hold the tutorial notebooks"


def _readme_python_blocks() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_readme_planner_example_runs() -> None:
    blocks = _readme_python_blocks()
    assert blocks, "README.md should contain a python planner example"
    namespace: dict[str, object] = {"__name__": "__readme__"}
    exec(compile(blocks[0], "README.md", "exec"), namespace)  # noqa: S102 - the README is ours
