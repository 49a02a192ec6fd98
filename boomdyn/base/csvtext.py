"""CSV text of columns, with exactly the text of ``f"{x:.12g}"``.

Each row is one ``%`` operation on a tuple of Python values (the C formatter of ``str % tuple``
does all cells at once; ~14 us a row of 23 cells, against ~45 us cell by cell with
``csv.writer``), and the rows of a chunk are joined into one string. ``"%.12g" % x`` and
``f"{x:.12g}"`` are the same C routine (``PyOS_double_to_string``, format code 'g', precision
12), so the text is byte-identical, ``nan``, ``inf`` and ``-0`` included (tests/test_csvtext.py
checks it against the csv module). A column of one value is formatted once."""

from __future__ import annotations

from collections.abc import Iterator, Sequence

import numpy as np

#: rows formatted per chunk: bounds the memory of a long run's CSV (~1.3 MB of text a chunk)
ROWS_PER_CHUNK = 4096

_SPECIAL = (",", '"', "\n", "\r")


def _quoted(s: str) -> str:
    """A text field as ``csv.writer`` (QUOTE_MINIMAL) writes it."""
    if any(c in s for c in _SPECIAL):
        return '"' + s.replace('"', '""') + '"'
    return s


def _quoted_all(values: list) -> list:
    """:func:`_quoted` of each value's text, each distinct text quoted once (a state column
    holds a few words over thousands of rows)."""
    quoted: dict = {}
    return [
        quoted[t] if t in quoted else quoted.setdefault(t, _quoted(t)) for t in map(str, values)
    ]


def _field_format(col: np.ndarray) -> str:
    if col.dtype.kind in "fiu":
        return "%.12g"
    if col.dtype.kind in "USO":
        return "%s"
    raise TypeError(f"cannot write a column of dtype {col.dtype} as CSV")


def csv_chunks(
    header: Sequence[str], columns: Sequence, rows_per_chunk: int = ROWS_PER_CHUNK
) -> Iterator[str]:
    """The CSV text of ``columns`` (equal-length 1-D arrays) under ``header``, in chunks.

    Numeric columns are written with 12 significant digits (``%.12g``), text columns as they are
    (quoted as ``csv.writer`` would when a value holds a comma, quote or line break). Lines end
    with ``\\n``. The first chunk is the header line.
    """
    cols = [np.asarray(c) for c in columns]
    if len(cols) != len(header):
        raise ValueError(f"{len(header)} header names for {len(cols)} columns")
    n = len(cols[0]) if cols else 0
    if any(c.ndim != 1 or len(c) != n for c in cols):
        raise ValueError("columns must be 1-D arrays of one length")
    yield ",".join(_quoted(str(h)) for h in header) + "\n"
    fields, varying = [], []
    for c in cols:  # a column of one value (bit for bit) is formatted once, into the row format
        fmt = _field_format(c)
        if n and _constant(c):
            cell = fmt % (c[0].item(),) if fmt != "%s" else _quoted(str(c[0]))
            fields.append(cell.replace("%", "%%"))
        else:
            fields.append(fmt)
            varying.append(c)
    row = ",".join(fields) + "\n"
    text = [c.dtype.kind in "USO" for c in varying]
    for a in range(0, n, rows_per_chunk):
        block = []
        for c, is_text in zip(varying, text, strict=True):
            part = c[a : a + rows_per_chunk]
            block.append(_quoted_all(part.tolist()) if is_text else part.tolist())
        if not block:  # every column constant
            yield (row % ()) * (min(n, a + rows_per_chunk) - a)
            continue
        yield "".join([row % r for r in zip(*block, strict=True)])


def _constant(col: np.ndarray) -> bool:
    """Whether every entry is the first, bit for bit (``-0.0`` is not ``0.0``: other text) or,
    for text, equal."""
    if col.dtype.kind == "f":
        b = col.view(np.dtype(f"u{col.dtype.itemsize}"))
        return bool(np.all(b == b[0]))
    if col.dtype.kind in "iu":
        return bool(np.all(col == col[0]))
    return all(x == col[0] for x in col.tolist())
