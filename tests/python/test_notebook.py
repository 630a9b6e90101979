"""notebooks/paper.ipynb runs top to bottom (small optimizer settings) and writes its
figures, each under 150 KB."""

import os
import pathlib

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("matplotlib")

NOTEBOOK = pathlib.Path(__file__).resolve().parents[2] / "notebooks" / "paper.ipynb"
FIGURES = ["lateral_30degs.png", "vertical_3degs.png", "handlebar_comparison.png",
           "ga_fitness.png", "dlqr_convergence.png", "claims_table.png"]


def test_notebook_executes_and_writes_its_figures(tmp_path, monkeypatch):
    monkeypatch.setenv("STANDSTILL_NOTEBOOK_QUICK", "1")
    # Into a temporary folder: the test must not rewrite the committed figures.
    monkeypatch.setenv("STANDSTILL_FIGURES", str(tmp_path))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOK.parent)}})
    client.execute()
    for name in FIGURES:
        png = tmp_path / name
        assert png.exists(), name
        assert png.stat().st_size < 150 * 1024, (name, png.stat().st_size)
    committed = NOTEBOOK.parents[1] / "docs" / "figures"
    for name in FIGURES:
        assert (committed / name).exists(), f"docs/figures/{name} is not committed"
