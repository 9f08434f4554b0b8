"""CSV tables of post-processed results: a header row, then one row per point."""
from __future__ import annotations

import csv
from typing import Sequence

import numpy as np


def write_csv(path: str, header: Sequence[str], blocks: Sequence[tuple[str, Sequence]],
              file_column: bool) -> None:
    """Write columns of numbers, block after block.

    Parameters
    ----------
    path
        The CSV file.
    header
        Column names (with units), without the file column.
    blocks
        ``(label, columns)`` per results file; each column a (K,) array.
    file_column
        Prefix every row with the block's label (when several files share a table).
    """
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow((["file"] if file_column else []) + list(header))
        for label, columns in blocks:
            table = np.column_stack([np.asarray(c, dtype=float) for c in columns])
            for row in table:
                w.writerow(([label] if file_column else []) + [repr(float(v)) for v in row])
