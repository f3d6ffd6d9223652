"""Every notebook in notebooks/ runs top to bottom (short settings: COBRA_DRAKE_TEST=1).
Each executed copy is kept in out/notebooks-test/, where `make docs` renders it from
(tools/notebook_copies.py), so the site need not execute the notebooks again."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

REPO_ROOT = Path(__file__).resolve().parents[1]
EXECUTED = REPO_ROOT / "out" / "notebooks-test"  # tools/notebook_copies.py's SHORT
INLINE = "module://matplotlib_inline.backend_inline"


NOTEBOOKS = sorted((REPO_ROOT / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    monkeypatch.setenv("COBRA_DRAKE_TEST", "1")
    # The kernel's inline backend (headless): the figures are in the outputs, so the
    # copy kept for the site shows them (Agg would draw them nowhere).
    monkeypatch.setenv("MPLBACKEND", INLINE)
    monkeypatch.setenv("COBRA_DRAKE_REPO", str(REPO_ROOT))
    monkeypatch.setenv("COBRA_DRAKE_OUT", str(tmp_path / "out"))
    before = sorted(p.name for p in (REPO_ROOT / "notebooks").iterdir())
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    errors = [
        o
        for cell in nb.cells
        if cell.cell_type == "code"
        for o in cell.get("outputs", [])
        if o.get("output_type") == "error"
    ]
    assert not errors, errors
    EXECUTED.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, EXECUTED / path.name)
    # Everything it wrote went to its OUT folder, nothing into the repository tree.
    assert sorted(p.name for p in (REPO_ROOT / "notebooks").iterdir()) == before


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_every_cell_has_a_unique_id(path):
    """nbformat 4.5 wants an id on every cell (a missing one is a warning now and an
    error in nbformat's future); a cell added by hand is where one goes missing."""
    import json

    cells = json.loads(path.read_text())["cells"]
    ids = [cell.get("id") for cell in cells]
    assert None not in ids and len(set(ids)) == len(ids), ids
