"""Execute every notebook in notebooks/ (one question each); a cell that raises fails the test.

Each notebook ends with one cell that asserts its number(s), so running it is the test. A new
notebook is picked up automatically (sorted glob). The kernel starts in the repository root, so the
notebooks' relative paths (``models/...``) resolve, and inherits this process's environment
(``conftest.py``: single-threaded BLAS, the Agg backend).

Warnings: only warnings raised in *this* process count under ``filterwarnings = error`` (the
kernel is another process). The known ones of the harness are jupyter_client's and zmq's
DeprecationWarnings, which pyproject.toml already ignores by module; with jupyter_client 8.10,
pyzmq 27.3, nbclient 0.11 and Python 3.11 the test emits no other warning (checked with
``-o filterwarnings=always -rw``), so no ``@pytest.mark.filterwarnings`` is needed here. If a
future version adds one, ignore it here by exact message and category, not wholesale.
"""

from __future__ import annotations

import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
CELL_TIMEOUT = 120  # seconds per cell


def test_notebooks_exist():
    assert len(NOTEBOOKS) >= 4, [p.name for p in NOTEBOOKS]


def test_notebooks_are_saved_without_outputs():
    """Outputs (figures) would bloat the repository; the tests regenerate them anyway."""
    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        dirty = [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and
                 (c.get("outputs") or c.get("execution_count") is not None)]
        assert not dirty, f"{path.name}: cells {dirty} have outputs; clear them before committing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path: Path):
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                            resources={"metadata": {"path": str(ROOT)}})
    start = time.perf_counter()
    client.execute()  # raises CellExecutionError (with the cell's traceback) if a cell raises
    print(f"{path.name}: {time.perf_counter() - start:.1f} s")
