"""The committed notebooks match their jupytext sources and carry clean outputs.

``pytest --nbmake notebooks/`` re-executes the notebooks; these checks are what execution cannot
see: that the ``.ipynb`` a reader opens on a code host was built from the current ``.py`` source
(``notebooks/build.py``), that its outputs hold no error and no path of the machine that built
it, and that it stays small.
"""

from __future__ import annotations

from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext")
nbformat = pytest.importorskip("nbformat")

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
SOURCES = sorted(NOTEBOOKS.glob("[0-9][0-9]_*.py"))
MAX_BYTES = 1_000_000


def test_every_source_has_a_notebook():
    assert SOURCES, f"no notebook sources in {NOTEBOOKS}"
    for src in SOURCES:
        assert src.with_suffix(".ipynb").is_file(), f"{src.name} has no built notebook"


@pytest.mark.parametrize("src", SOURCES, ids=lambda p: p.stem)
def test_notebook_built_from_current_source(src):
    expected = jupytext.read(src)
    built = nbformat.read(src.with_suffix(".ipynb"), as_version=4)

    def cells(nb):
        return [(c.cell_type, c.source.strip()) for c in nb.cells]

    assert cells(built) == cells(expected), (
        f"{src.with_suffix('.ipynb').name} is out of date: run `python notebooks/build.py "
        f"{src.name[:2]}`"
    )


@pytest.mark.parametrize("src", SOURCES, ids=lambda p: p.stem)
def test_notebook_outputs_clean_and_small(src):
    path = src.with_suffix(".ipynb")
    assert path.stat().st_size < MAX_BYTES, f"{path.name} is {path.stat().st_size} bytes"
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(c.get("execution_count") for c in code), f"{path.name} is not executed"
    repo = str(NOTEBOOKS.parent)
    for c in code:
        for out in c.get("outputs", []):
            assert out.get("output_type") != "error", f"{path.name}: {out.get('ename')}"
            text = out.get("text", "") + str(out.get("data", {}).get("text/plain", ""))
            assert repo not in text, f"{path.name} output names the build machine's checkout"
    assert any("image/png" in out.get("data", {}) for c in code for out in c.get("outputs", [])), (
        f"{path.name} has no plot"
    )
