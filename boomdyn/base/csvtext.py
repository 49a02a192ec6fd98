"""CSV text of columns, formatted fast and with exactly the text of ``f"{x:.12g}"``.

The result CSVs used to be written cell by cell (an f-string per number and ``csv.writer`` per
row: ~45 us a row of 23 cells). Here each row is one ``%`` operation on a tuple of Python floats
(the C formatter of ``str % tuple`` does all cells at once; ~14 us a row), and the rows of a
chunk are joined into one string. ``"%.12g" % x`` and ``f"{x:.12g}"`` are the same C routine
(``PyOS_double_to_string``, format code 'g', precision 12), so the text is byte-identical,
``nan``, ``inf`` and ``-0`` included (tests/test_csvtext.py checks it against the csv module).

Where numba is there (an AOT build, or its JIT), the rows are written by one compiled call per
chunk (:func:`_csv_rows`, ~1 us a row of 23 cells instead of ~14): each number is rounded to 12
significant digits *exactly* as ``PyOS_double_to_string`` rounds it (correctly rounded from the
binary value, ties to even), then laid out by the rules of C's ``%g`` (fixed notation for
decimal exponents -4 to 11, else ``d.ddde+XX``; trailing zeros and a bare point dropped). The
rounding takes the 12-digit integer nearest to ``|x| 10**s`` from a float product, whose error
is below 3.3e-16 relative (at most three correctly rounded operations); only where a half-integer
lies within 2e-15 relative of it (about 1 number in 500) is the exact comparison made, in integer
arithmetic on the binary value (:func:`_cmp_scaled`: ``2 m 2**k 10**s`` against an odd integer,
as multi-limb integers). Columns of other dtypes than float16/32/64 and integers of up to 64
bits, and a process without numba, take the ``%`` path above.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

from boomdyn.base import jit
from boomdyn.base.jit import borrowing, njit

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
    # (a constant cell is kept as row-format text, its % doubled; the compiled rows undo that)
    if jit.HAVE_NUMBA and all(c.dtype.kind in "USO" or c.dtype in _NUMERIC for c in varying):
        yield from _compiled_chunks(fields, cols, n, rows_per_chunk)
        return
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


# ------------------------------------------------------------------ the compiled rows
#: the numeric dtypes the compiled rows write (converted to float64 exactly as ``%`` converts
#: their ``tolist()`` values: float16/32 widen exactly, integers round to nearest as ``float()``)
_NUMERIC = tuple(
    np.dtype(t) for t in ("f2", "f4", "f8", "i1", "i2", "i4", "i8", "u1", "u2", "u4", "u8")
)
#: the longest text of a number: ``-1.23456789012e-308`` is 19 bytes
_NUMBER_BYTES = 20
_P10 = np.array([float(10**i) for i in range(309)])  # exact integers, correctly rounded
_LIMBS = 48  # 32-bit limbs of the exact comparison (1536 bits; it needs at most ~840)


def _compiled_chunks(fields, cols, n, rows_per_chunk) -> Iterator[str]:
    """The rows of :func:`csv_chunks`, chunk by chunk, from :func:`_csv_rows`. ``fields`` holds
    each column's row-format text (a constant cell, its % doubled) or format (a varying one)."""
    entries, index = [], {}

    def entry(text: str) -> int:
        if text not in index:
            index[text] = len(entries)
            entries.append(text.encode("utf-8"))
        return index[text]

    ftype, fidx, numeric, texts, width = [], [], [], [], 0
    for f, c in zip(fields, cols, strict=True):
        if f not in ("%.12g", "%s"):  # a constant cell
            ftype.append(0)
            fidx.append(entry(f.replace("%%", "%")))
            width += len(entries[fidx[-1]])
        elif f == "%.12g":
            ftype.append(1)
            fidx.append(len(numeric))
            numeric.append(c)
            width += _NUMBER_BYTES
        else:
            ftype.append(2)
            fidx.append(len(texts))
            texts.append(c)
    ftype, fidx = np.array(ftype, np.int64), np.array(fidx, np.int64)
    big = np.zeros((3, _LIMBS), np.int64)  # the two integers compared, the digits
    for a in range(0, n, rows_per_chunk):
        b = min(n, a + rows_per_chunk)
        V = np.empty((b - a, len(numeric)))
        for i, c in enumerate(numeric):
            V[:, i] = c[a:b]
        codes = np.empty((b - a, len(texts)), np.int64)
        text_width = 0
        for i, c in enumerate(texts):
            codes[:, i], widest = _text_codes(c[a:b], entry, entries)
            text_width += widest
        offs = np.zeros(len(entries) + 1, np.int64)
        offs[1:] = np.cumsum([len(e) for e in entries])
        blob = np.frombuffer(b"".join(entries) or b"\0", np.uint8)
        out = np.empty((b - a) * (width + text_width + len(fields) + 1), np.uint8)
        used = _csv_rows(b - a, V, codes, ftype, fidx, blob, offs, _P10, big, out)
        yield out[:used].tobytes().decode("utf-8")


def _text_codes(part: np.ndarray, entry, entries) -> tuple:
    """(each value's entry in the text table, the longest entry's bytes) of a text column: a
    numpy text column by its distinct values (``np.unique``), an object column value by value
    (equal values of other types, 1 and True and 1.0, are other texts)."""
    if part.dtype.kind in "US":
        distinct, inverse = np.unique(part, return_inverse=True)
        table = np.array([entry(t) for t in _quoted_all(distinct.tolist())], np.int64)
        used = table
        codes = table[inverse.reshape(-1)]
    else:
        codes = np.array([entry(t) for t in _quoted_all(part.tolist())], np.int64)
        used = set(codes.tolist())
    return codes, max((len(entries[e]) for e in used), default=0)


@borrowing
@njit
def _csv_rows(n, V, codes, ftype, fidx, blob, offs, P10, big, out):
    """Rows 0..n-1 of a CSV into ``out`` (bytes); returns how many bytes. Field j of a row is
    entry ``fidx[j]`` of the text table (``blob[offs[e]:offs[e + 1]]``) if ``ftype[j]`` is 0,
    ``'%.12g' % V[row, fidx[j]]`` if 1, entry ``codes[row, fidx[j]]`` if 2."""
    pos = 0
    for r in range(n):
        for j in range(ftype.shape[0]):
            if j:
                out[pos] = 44  # ,
                pos += 1
            kind = ftype[j]
            if kind == 1:
                pos = _g12(V[r, fidx[j]], P10, big, out, pos)
                continue
            e = fidx[j] if kind == 0 else codes[r, fidx[j]]
            for i in range(offs[e], offs[e + 1]):
                out[pos] = blob[i]
                pos += 1
        out[pos] = 10  # newline
        pos += 1
    return pos


@borrowing
@njit
def _g12(x, P10, big, out, pos):
    """``'%.12g' % x`` into ``out`` from ``pos``; returns the position after it."""
    if x != x:
        return _put3(out, pos, 110, 97, 110)  # nan (no sign, as Python writes it)
    if x < 0.0 or (x == 0.0 and math.copysign(1.0, x) < 0.0):
        out[pos] = 45  # -
        pos += 1
        x = -x
    if x == 0.0:
        out[pos] = 48
        return pos + 1
    if x == math.inf:
        return _put3(out, pos, 105, 110, 102)  # inf
    N, X = _digits12(x, P10, big)
    D = big[2]  # the 12 digits, the leading one first
    u, ten = np.uint64(N), np.uint64(10)  # unsigned: no floor-division sign fix-up (3x faster)
    for i in range(11, -1, -1):
        q = u // ten
        D[i] = u - q * ten
        u = q
    nd = 12  # significant digits left after the trailing zeros are dropped
    while nd > 1 and D[nd - 1] == 0:
        nd -= 1
    if -4 <= X < 12:  # fixed notation, X + 1 digits before the point
        if X >= 0:
            pos = _digits(out, pos, D, 0, X + 1)
            if nd > X + 1:
                out[pos] = 46  # .
                pos = _digits(out, pos + 1, D, X + 1, nd)
            return pos
        out[pos], out[pos + 1] = 48, 46  # 0.
        pos += 2
        for _ in range(-X - 1):
            out[pos] = 48
            pos += 1
        return _digits(out, pos, D, 0, nd)
    pos = _digits(out, pos, D, 0, 1)  # d.ddde+XX
    if nd > 1:
        out[pos] = 46
        pos = _digits(out, pos + 1, D, 1, nd)
    out[pos] = 101  # e
    out[pos + 1] = 45 if X < 0 else 43
    pos += 2
    ex = -X if X < 0 else X
    if ex >= 100:
        out[pos] = 48 + ex // 100
        pos += 1
    out[pos], out[pos + 1] = 48 + (ex // 10) % 10, 48 + ex % 10
    return pos + 2


@borrowing
@njit
def _put3(out, pos, a, b, c):
    out[pos], out[pos + 1], out[pos + 2] = a, b, c
    return pos + 3


@borrowing
@njit
def _digits(out, pos, D, i0, i1):
    """Digits i0..i1-1 of ``D`` as text at ``out[pos]``; returns the position after them."""
    for i in range(i0, i1):
        out[pos] = 48 + D[i]
        pos += 1
    return pos


@borrowing
@njit
def _digits12(a, P10, big):
    """(N, X): ``a`` > 0 rounded to 12 significant digits, ``N 10**(X - 11)`` with
    10**11 <= N < 10**12, X the decimal exponent of the rounded value (as ``%g`` takes it)."""
    e = int(math.floor(math.log10(a)))
    for _ in range(8):  # the estimate of e is off by at most one: two rounds suffice
        N = _round_scaled(a, 11 - e, P10, big)
        if N >= 1_000_000_000_000:
            e += 1
        elif N < 100_000_000_000:
            e -= 1
        else:
            break
    return N, e


@borrowing
@njit
def _round_scaled(a, s, P10, big):
    """The integer nearest to ``a 10**s`` (exactly; ties to even), for a result below 2**53."""
    if s > 308:
        y = (a * P10[s - 300]) * P10[300]
    elif s >= 0:
        y = a * P10[s]
    else:
        y = a / P10[-s]
    lo = math.floor(y)
    f = y - lo  # exact
    tol = y * 2e-15  # > the error of y (three roundings: 3.3e-16 relative)
    n = int(lo)
    if f - 0.5 > tol:
        return n + 1
    if 0.5 - f > tol:
        return n
    c = _cmp_scaled(a, s, 2 * n + 1, big)  # a 10**s against n + 1/2, exactly
    if c > 0 or (c == 0 and n % 2 == 1):
        return n + 1
    return n


@borrowing
@njit
def _cmp_scaled(a, s, K, big):
    """The sign of ``2 a 10**s - K`` (K an integer below 2**62), exact: with ``a = m 2**k``
    (m an integer below 2**53), ``m 5**s 2**(k + 1 + s)`` against K, each side as an integer of
    32-bit limbs (a negative power moved to the other side)."""
    fr, ex = math.frexp(a)
    m = int(fr * 9007199254740992.0)  # fr 2**53: an exact integer
    e2 = ex - 53 + 1 + s
    L, R = big[0], big[1]
    nL, nR = _big_set(L, m), _big_set(R, K)
    if s >= 0:
        nL = _big_pow5(L, nL, s)
    else:
        nR = _big_pow5(R, nR, -s)
    if e2 >= 0:
        nL = _big_shl(L, nL, e2)
    else:
        nR = _big_shl(R, nR, -e2)
    return _big_cmp(L, nL, R, nR)


@borrowing
@njit
def _big_set(b, v):
    """b = v (0 <= v < 2**63) as 32-bit limbs, least significant first; returns the limbs used."""
    for i in range(b.shape[0]):
        b[i] = 0
    b[0], b[1] = v & 0xFFFFFFFF, v >> 32
    return 2


@borrowing
@njit
def _big_mul(b, n, f):
    """b *= f (0 < f < 2**31); returns the limbs used."""
    carry = 0
    for i in range(n):
        p = b[i] * f + carry  # < 2**63
        b[i] = p & 0xFFFFFFFF
        carry = p >> 32
    if carry:
        b[n] = carry
        n += 1
    return n


@borrowing
@njit
def _big_pow5(b, n, s):
    """b *= 5**s; returns the limbs used."""
    while s >= 13:
        n = _big_mul(b, n, 1220703125)  # 5**13 < 2**31
        s -= 13
    f = 1
    for _ in range(s):
        f *= 5
    return _big_mul(b, n, f)


@borrowing
@njit
def _big_shl(b, n, bits):
    """b *= 2**bits; returns the limbs used."""
    w, r = bits // 32, bits % 32
    if r:
        b[n] = 0
        for i in range(n, 0, -1):
            b[i] = ((b[i] << r) & 0xFFFFFFFF) | (b[i - 1] >> (32 - r))
        b[0] = (b[0] << r) & 0xFFFFFFFF
        n += 1
    if w:
        for i in range(n - 1, -1, -1):
            b[i + w] = b[i]
        for i in range(w):
            b[i] = 0
        n += w
    return n


@borrowing
@njit
def _big_cmp(a, na, b, nb):
    """The sign of a - b."""
    for i in range(max(na, nb) - 1, -1, -1):
        x = a[i] if i < na else 0
        y = b[i] if i < nb else 0
        if x != y:
            return 1 if x > y else -1
    return 0
