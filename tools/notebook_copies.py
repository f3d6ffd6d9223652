"""Executed copies of the notebooks, for the documentation site.

`make notebooks` writes full-length executed copies to out/notebooks/; the test suite
(tests/test_notebooks.py) keeps its short-setting ones in out/notebooks-test/. A copy is
current when its code cells are those of the notebook in notebooks/ (a stale copy is never
rendered). Run as a script, this executes (short settings) every notebook that has no
current copy, so `make docs` works without `make test` first.

    python tools/notebook_copies.py
"""

import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
FULL = ROOT / "out" / "notebooks"  # `make notebooks`
SHORT = ROOT / "out" / "notebooks-test"  # tests/test_notebooks.py and this script


def code_cells(path: Path) -> list[str]:
    import nbformat

    nb = nbformat.read(path, as_version=4)
    return [c.source for c in nb.cells if c.cell_type == "code"]


def sources() -> list[Path]:
    return sorted(NOTEBOOKS.glob("*.ipynb"))


def current_copy(source: Path) -> Path | None:
    """The executed copy to render: the full run's if current, else the short one's."""
    wanted = code_cells(source)
    for folder in (FULL, SHORT):
        copy = folder / source.name
        if copy.exists() and code_cells(copy) == wanted:
            return copy
    return None


def execute_short(source: Path) -> Path:
    """Executes `source` on short settings (COBRA_DRAKE_TEST=1) into out/notebooks-test/."""
    import nbformat
    from nbclient import NotebookClient

    SHORT.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as work:
        os.environ.update(
            COBRA_DRAKE_TEST="1",
            MPLBACKEND="module://matplotlib_inline.backend_inline",  # figures in the outputs
            COBRA_DRAKE_REPO=str(ROOT),
            COBRA_DRAKE_OUT=str(Path(work) / "out"),
        )
        nb = nbformat.read(source, as_version=4)
        NotebookClient(
            nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": work}}
        ).execute()
    out = SHORT / source.name
    nbformat.write(nb, out)
    return out


def main() -> int:
    for source in sources():
        if current_copy(source) is None:
            print(f"executing {source.relative_to(ROOT)} (short settings) ...", flush=True)
            execute_short(source)
    return 0


if __name__ == "__main__":
    sys.exit(main())
