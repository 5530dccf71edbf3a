"""CSV rows of float columns at printf precision, byte-identical to Python's `fmt % value`, compiled (numba).

Python formats one cell per call (~1 us); a 200 s log at 1 kHz has 1.4 M cells. Here each cell's decimal
digits are found by exact arithmetic in compiled code: x * 10**m is rounded half-to-even on its exact value
(Dekker's error-free product, for |m| <= 22 where 10**m is an exact double), which is what printf does, then
the digits are laid out as %f / %g / %e would. Cells outside that exact range (tiny or huge values, 16+
significant digits, NaN/inf, other formats) are formatted by Python itself and copied in, so every byte
matches `fmt % value`.
"""

from __future__ import annotations

import math
import os
import re
from concurrent.futures import ThreadPoolExecutor
from typing import Sequence

import numpy as np
from numba import njit

__all__ = ["format_rows"]

_PRINTF = re.compile(r"^%\.(\d+)([fge])$")
KIND_F, KIND_G, KIND_E, KIND_PYTHON = 0, 1, 2, 3
_POW10 = np.array([10.0**i for i in range(23)])  # exact doubles
_MAX_EXACT = 2.0**52  # below: the fraction of a double is exact to 1/2
_MAX_SIG = 15  # 10**15 < 2**52
_BLOCK_ROWS = 32768
_LOG10_2 = 0.30102999566398120
_IPOW10 = np.array([10**i for i in range(19)], dtype=np.int64)


@njit(cache=True, error_model="numpy")
def _two_product(a, b):
    """p, e with p = fl(a*b) and p + e == a*b exactly (Veltkamp split, Dekker product)."""
    p = a * b
    c = 134217729.0 * a
    ah = c - (c - a)
    al = a - ah
    c = 134217729.0 * b
    bh = c - (c - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


@njit(cache=True, error_model="numpy")
def _scaled(a, m, pow10):
    """a * 10**m as (p, r): for m >= 0 p + r is the exact product; for m < 0 p is the quotient and r has the
    sign of the exact remainder a - p * 10**-m (a - ph is exact by Sterbenz)."""
    s = pow10[abs(m)]
    if m >= 0:
        return _two_product(a, s)
    q = a / s
    ph, pl = _two_product(q, s)
    return q, (a - ph) - pl


@njit(cache=True, error_model="numpy")
def _round_half_even(p, r):
    """Nearest integer to the exact p + r (|r| <= ulp(p)/2, p < 2**52), ties to even, as printf rounds."""
    k = np.floor(p)
    d = p - k
    if d > 0.5 or (d == 0.5 and (r > 0.0 or (r == 0.0 and np.int64(k) & 1 == 1))):
        k += 1.0
    return k


@njit(cache=True, error_model="numpy")
def _digits(x, kind, prec, pow10):
    """(ok, k, exp): the printed digits of |x| as an integer and, for %g/%e, the decimal exponent."""
    a = abs(x)
    if kind == KIND_F:
        if prec > _MAX_SIG:  # 10**prec must also fit an int64 to split k into integer and fraction
            return False, 0, 0
        p, r = _scaled(a, prec, pow10)
        if not p < _MAX_EXACT:
            return False, 0, 0
        return True, np.int64(_round_half_even(p, r)), 0
    sig = prec + 1 if kind == KIND_E else max(prec, 1)
    if sig > _MAX_SIG or not np.isfinite(a):
        return False, 0, 0
    if a == 0.0:
        return True, 0, 0
    e = np.int64(np.floor((math.frexp(a)[1] - 1) * _LOG10_2))  # floor(log10(a)) or one less
    lo, hi = pow10[sig - 1], pow10[sig]
    for _ in range(3):  # log10 may be one off near a power of ten: the exact scaled value decides
        m = sig - 1 - e
        if abs(m) > 22:
            return False, 0, 0
        p, r = _scaled(a, m, pow10)
        if p >= hi:
            e += 1
        elif p < lo or (p == lo and r < 0.0):
            e -= 1
        else:
            k = np.int64(_round_half_even(p, r))
            if k == np.int64(hi):  # 9.999995 -> 10.0000: one more decade
                return True, k // 10, e + 1
            return True, k, e
    return False, 0, 0


@njit(cache=True, error_model="numpy")
def _put_int(out, pos, v, width):
    """Write v >= 0 in decimal, zero-padded to at least width digits; returns the new position."""
    n = 1
    while n < 19 and v >= _IPOW10[n]:
        n += 1
    n = max(n, width)
    for i in range(n - 1, -1, -1):
        q = v // 10
        out[pos + i] = 48 + (v - 10 * q)
        v = q
    return pos + n


@njit(cache=True, error_model="numpy")
def _put_exponent(out, pos, e):
    out[pos] = 101  # 'e'
    out[pos + 1] = 45 if e < 0 else 43
    return _put_int(out, pos + 2, abs(e), 2)


@njit(cache=True, error_model="numpy")
def _put_sig(out, pos, k, sig, point, strip):
    """The sig digits of k with a '.' after `point` of them (strip: drop trailing zeros and a bare '.')."""
    end = _put_int(out, pos, k, sig)
    if point < sig:
        for i in range(end - 1, pos + point - 1, -1):
            out[i + 1] = out[i]
        out[pos + point] = 46
        end += 1
        if strip:
            while out[end - 1] == 48:
                end -= 1
            if out[end - 1] == 46:
                end -= 1
    return end


@njit(cache=True, error_model="numpy")
def _put_cell(out, pos, x, k, e, kind, prec):
    if np.signbit(x):
        out[pos] = 45
        pos += 1
    if kind == KIND_F:
        unit = _IPOW10[prec]
        pos = _put_int(out, pos, k // unit, 1)
        if prec > 0:
            out[pos] = 46
            pos = _put_int(out, pos + 1, k % unit, prec)
        return pos
    if kind == KIND_E:
        pos = _put_sig(out, pos, k, prec + 1, 1, False)
        return _put_exponent(out, pos, e)
    sig = max(prec, 1)
    if k == 0:
        out[pos] = 48
        return pos + 1
    if -4 <= e < sig:  # %g as fixed point: sig digits, point after e + 1 of them (leading zeros if e < 0)
        if e >= 0:
            return _put_sig(out, pos, k, sig, e + 1, True)
        out[pos] = 48
        out[pos + 1] = 46
        pos += 2
        for _ in range(-e - 1):
            out[pos] = 48
            pos += 1
        end = _put_int(out, pos, k, sig)
        while out[end - 1] == 48:
            end -= 1
        return end
    pos = _put_sig(out, pos, k, sig, 1, True)
    return _put_exponent(out, pos, e)


@njit(cache=True, error_model="numpy")
def _plan(data, kinds, precs, pow10):
    """Digits and exponent of every cell, and which cells Python must format."""
    n, m = data.shape
    ks = np.zeros((n, m), dtype=np.int64)
    es = np.zeros((n, m), dtype=np.int64)
    ok = np.zeros((n, m), dtype=np.bool_)
    for j in range(m):
        if kinds[j] == KIND_PYTHON:
            continue
        for i in range(n):
            ok[i, j], ks[i, j], es[i, j] = _digits(data[i, j], kinds[j], precs[j], pow10)
    return ks, es, ok


@njit(cache=True, error_model="numpy")
def _render(data, kinds, precs, ks, es, ok, fallback, fallback_at, size):
    """All rows as CSV text; cells not ok are copied from fallback (their slices at fallback_at)."""
    n, m = data.shape
    out = np.empty(size, dtype=np.uint8)
    pos = 0
    h = 0
    for i in range(n):
        for j in range(m):
            if ok[i, j]:
                pos = _put_cell(out, pos, data[i, j], ks[i, j], es[i, j], kinds[j], precs[j])
            else:
                a, b = fallback_at[h], fallback_at[h + 1]
                out[pos : pos + b - a] = fallback[a:b]
                pos += b - a
                h += 1
            out[pos] = 44 if j < m - 1 else 10
            pos += 1
    return out[:pos]


def _kind(fmt: str) -> tuple[int, int]:
    m = _PRINTF.match(fmt)
    if m is None:
        return KIND_PYTHON, 0
    return {"f": KIND_F, "g": KIND_G, "e": KIND_E}[m.group(2)], int(m.group(1))


def format_rows(columns: Sequence[np.ndarray], formats: Sequence[str]) -> bytes:
    """The CSV rows ("v,v,...\n" each) of equal-length float columns, cell j as `formats[j] % value`.

    Blocks of rows are formatted on all cores (the compiled passes release the GIL) and joined in order.
    """
    data = np.ascontiguousarray(np.column_stack([np.asarray(c, dtype=np.float64) for c in columns]))
    kinds, precs = (np.array(v, dtype=np.int64) for v in zip(*map(_kind, formats)))
    blocks = [data[a : a + _BLOCK_ROWS] for a in range(0, data.shape[0], _BLOCK_ROWS)]
    if len(blocks) == 1:
        return _format_block(blocks[0], kinds, precs, formats)
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        return b"".join(pool.map(lambda b: _format_block(b, kinds, precs, formats), blocks))


def _python_cells(data: np.ndarray, ok: np.ndarray, formats: Sequence[str]) -> list[str]:
    """`fmt % value` of the cells not ok, in row-major order (the order _render meets them in).

    One `%` over all of a column's cells (a format string repeated, split on NUL) costs a fraction of one
    `%` per cell: tiny values (a decaying current, a valve flow at rest) can be a tenth of a log."""
    rows, cols = np.nonzero(~ok)
    texts = np.empty(rows.size, dtype=object)
    for j in np.unique(cols).tolist():
        at = np.flatnonzero(cols == j)
        vals = data[rows[at], j].tolist()
        texts[at] = ("\0".join([formats[j]] * len(vals)) % tuple(vals)).split("\0")
    return texts.tolist()


def _format_block(data: np.ndarray, kinds: np.ndarray, precs: np.ndarray, formats: Sequence[str]) -> bytes:
    ks, es, ok = _plan(data, kinds, precs, _POW10)
    texts = _python_cells(data, ok, formats)
    fallback = np.frombuffer("".join(texts).encode("ascii"), dtype=np.uint8)
    fallback_at = np.concatenate([[0], np.cumsum([len(t) for t in texts], dtype=np.int64)]).astype(np.int64)
    width = sum(30 + p for p in precs.tolist()) + len(formats)  # bound on one row of exact cells
    size = data.shape[0] * width + fallback.size
    return _render(data, kinds, precs, ks, es, ok, fallback, fallback_at, size).tobytes()
