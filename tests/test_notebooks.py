"""Execute every notebook in notebooks/ (one question each); a cell that raises fails the test.

Each notebook ends with its figure and a cell that asserts its number(s), so running it is the test.
A new notebook is picked up automatically (sorted glob). The kernel starts in ``notebooks/``, where
Jupyter starts, so the notebooks must find ``models/`` themselves (they walk up from their working
directory), and it inherits this process's environment (``conftest.py``: single-threaded BLAS, the
Agg backend; ``SLITCONT_FULL=1`` runs the notebooks at full resolution, the default is the coarse
resolution the tests of the paper's scenes use).

The notebooks are stored with their outputs (the repository shows the figures): that is checked
here too, and executing them here does not write them.

Warnings: only warnings raised in *this* process count under ``filterwarnings = error`` (the
kernel is another process). The known ones of the harness are jupyter_client's and zmq's
DeprecationWarnings, which pyproject.toml already ignores by module.
"""

from __future__ import annotations

import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
CELL_TIMEOUT = 900  # seconds per cell (the full-resolution Fig. 4 maps take minutes)


def test_notebooks_exist():
    names = {p.stem[:2] for p in NOTEBOOKS}
    assert len(NOTEBOOKS) >= 10 and {"00", "05", "06", "07", "08"} <= names, [p.name for p in NOTEBOOKS]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_is_stored_with_its_outputs(path: Path):
    """Every code cell was executed, in order, without an error, and the notebook shows a figure."""
    nb = nbformat.read(path, as_version=4)
    cells = [c for c in nb.cells if c.cell_type == "code"]
    counts = [c.get("execution_count") for c in cells]
    assert None not in counts and counts == sorted(counts), f"{path.name}: execution counts {counts}"
    errors = [i for i, c in enumerate(cells) for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors, f"{path.name}: cells {errors} stored with an error"
    images = [i for i, c in enumerate(cells) for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert images, f"{path.name}: no figure in the stored outputs"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_runs(path: Path):
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=CELL_TIMEOUT, kernel_name="python3",
                            resources={"metadata": {"path": str(ROOT / "notebooks")}})
    start = time.perf_counter()
    client.execute()  # raises CellExecutionError (with the cell's traceback) if a cell raises
    print(f"{path.name}: {time.perf_counter() - start:.1f} s")
