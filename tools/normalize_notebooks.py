"""Normalize notebook metadata so that re-executing a notebook changes only its outputs.

Usage: ``python tools/normalize_notebooks.py notebooks/NN_name.ipynb ...``

Sets a fixed kernelspec and language_info (no interpreter patch version),
drops per-cell execution timestamps (``execution``, ``ExecuteTime``) and
notebook-level widget state, merges consecutive stream outputs of the same
stream (how the kernel splits printed text into messages depends on timing),
and rewrites the file in nbformat's canonical layout.  The file is only
rewritten when its content changes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import nbformat

KERNELSPEC = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}
LANGUAGE_INFO = {
    "codemirror_mode": {"name": "ipython", "version": 3},
    "file_extension": ".py",
    "mimetype": "text/x-python",
    "name": "python",
    "nbconvert_exporter": "python",
    "pygments_lexer": "ipython3",
}
CELL_KEYS_DROPPED = ("execution", "ExecuteTime", "collapsed", "scrolled")
NOTEBOOK_KEYS_DROPPED = ("widgets", "toc", "varInspector")


def _merge_streams(outputs: list) -> list:
    """Join consecutive ``stream`` outputs of the same name (stdout/stderr) into one."""
    merged: list = []
    for out in outputs:
        prev = merged[-1] if merged else None
        if (out.get("output_type") == "stream" and prev is not None and prev.get("output_type") == "stream"
                and prev.get("name") == out.get("name")):
            prev["text"] = "".join(prev["text"]) + "".join(out["text"])
        else:
            merged.append(out)
    return merged


def normalize(path: Path) -> bool:
    """Normalize one notebook in place; return True if the file changed."""
    before = path.read_text(encoding="utf-8")
    nb = nbformat.reads(before, as_version=4)
    nb.metadata["kernelspec"] = dict(KERNELSPEC)
    nb.metadata["language_info"] = dict(LANGUAGE_INFO)
    for key in NOTEBOOK_KEYS_DROPPED:
        nb.metadata.pop(key, None)
    for cell in nb.cells:
        for key in CELL_KEYS_DROPPED:
            cell.metadata.pop(key, None)
        if cell.cell_type == "code":
            cell.outputs = _merge_streams(cell.outputs)
    after = nbformat.writes(nb)
    if not after.endswith("\n"):
        after += "\n"
    if after != before:
        path.write_text(after, encoding="utf-8")
        return True
    return False


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    for name in argv:
        path = Path(name)
        if not path.is_file():
            raise SystemExit(f"normalize_notebooks: no such notebook: {name}")
        changed = normalize(path)
        print(f"{'normalized' if changed else 'unchanged '} {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
