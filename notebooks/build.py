"""Build the notebooks from their jupytext sources: ``NN_name.py`` -> executed ``NN_name.ipynb``.

The ``py:percent`` scripts are the reviewable sources; the ``.ipynb`` files are committed with
their outputs so that a reader on a code host sees the plots. Run from the repository root::

    .venv/bin/python notebooks/build.py            # every notebook
    .venv/bin/python notebooks/build.py 02         # those whose name starts with 02

Execution uses ``nbclient`` (a dependency of ``nbmake``) in the notebook's own folder, as
``pytest --nbmake notebooks/`` does, and records no per-cell timings, so that rebuilding an
unchanged notebook changes only the outputs that really vary (timings printed by the cells).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import jupytext
import nbclient

HERE = Path(__file__).resolve().parent


def build(source: Path) -> Path:
    nb = jupytext.read(source)
    nb.metadata.pop("jupytext", None)  # the pairing lives in the .py header only
    nb.metadata["kernelspec"] = {
        "display_name": "Python 3 (ipykernel)",
        "language": "python",
        "name": "python3",
    }
    client = nbclient.NotebookClient(
        nb,
        timeout=600,
        kernel_name="python3",
        record_timing=False,
        resources={"metadata": {"path": str(source.parent)}},
    )
    tic = time.perf_counter()
    client.execute()
    out = source.with_suffix(".ipynb")
    jupytext.write(nb, out, fmt="ipynb")
    size = out.stat().st_size / 1e6
    print(f"{out.name}: executed in {time.perf_counter() - tic:.1f} s, {size:.2f} MB", flush=True)
    return out


def main(argv: list[str]) -> int:
    sources = sorted(HERE.glob("[0-9][0-9]_*.py"))
    if argv:
        sources = [s for s in sources if any(s.name.startswith(a) for a in argv)]
    if not sources:
        print(f"no notebook sources match {argv}", file=sys.stderr)
        return 1
    for s in sources:
        build(s)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
