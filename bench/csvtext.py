"""CSV text of a log block, compiled: floats exactly as Python's ``repr`` writes them.

Writing a Manhattan log as CSV is about 16 million numbers; formatting each with ``repr`` was
most of ``hhb simulate``'s time once the loop was compiled. :func:`format_block` writes a
block of rows (integer and float columns, comma-separated, one line per row) into a byte
buffer in one compiled call. The float text is the shortest decimal string that reads back to
the same double, with ties broken towards the exact value: that string is unique, so this is
exactly ``repr(float)`` (CPython uses David Gay's correctly rounded shortest conversion) and
then CPython's layout: fixed notation for decimal exponents -4 < e <= 16 with ``.0`` on
integers, otherwise ``d.ddde+XX``; ``inf``, ``-inf``, ``nan``, ``-0.0``.

The shortest digits come from Ulf Adams' Ryu (PLDI 2018, "Ryu: fast float-to-string
conversion"; reference implementation Apache-2.0 / Boost), ``d2d``, transcribed with its
125-bit power-of-five tables computed here at import with Python integers. 128-bit products
are formed from 32-bit halves. ``tests/bench_tests/test_bench_csvtext.py`` compares it with
``repr`` on millions of random bit patterns, the edge cases and whole logs;
:mod:`bench.logio` keeps the pure-Python writer as the reference and fallback.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_POW5_INV_BITCOUNT = 125
_POW5_BITCOUNT = 125
_INV_TABLE_SIZE = 342
_POW5_TABLE_SIZE = 326


def _pow5bits(e: int) -> int:
    return ((e * 1217359) >> 19) + 1


def _tables() -> tuple[np.ndarray, np.ndarray]:
    """DOUBLE_POW5_INV_SPLIT and DOUBLE_POW5_SPLIT of Ryu, as (n, 2) uint64 (low, high)."""
    mask = (1 << 64) - 1
    inv = np.zeros((_INV_TABLE_SIZE, 2), dtype=np.uint64)
    for i in range(_INV_TABLE_SIZE):
        p5 = 5**i
        j = _pow5bits(i) - 1 + _POW5_INV_BITCOUNT
        v = (1 << j) // p5 + 1
        inv[i, 0] = v & mask
        inv[i, 1] = v >> 64
    fwd = np.zeros((_POW5_TABLE_SIZE, 2), dtype=np.uint64)
    for i in range(_POW5_TABLE_SIZE):
        p5 = 5**i
        shift = _pow5bits(i) - _POW5_BITCOUNT
        v = p5 >> shift if shift >= 0 else p5 << -shift
        fwd[i, 0] = v & mask
        fwd[i, 1] = v >> 64
    return inv, fwd


POW5_INV_SPLIT, POW5_SPLIT = _tables()

_U32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)


@njit(cache=True)
def _umul128(a: np.uint64, b: np.uint64) -> tuple[np.uint64, np.uint64]:
    """Full 64 x 64 -> 128-bit product (low, high) from 32-bit halves."""
    a_lo = a & _U32
    a_hi = a >> _S32
    b_lo = b & _U32
    b_hi = b >> _S32
    b00 = a_lo * b_lo
    b01 = a_lo * b_hi
    b10 = a_hi * b_lo
    b11 = a_hi * b_hi
    b00_hi = b00 >> _S32
    mid1 = b10 + b00_hi
    mid1_lo = mid1 & _U32
    mid1_hi = mid1 >> _S32
    mid2 = b01 + mid1_lo
    mid2_lo = mid2 & _U32
    mid2_hi = mid2 >> _S32
    hi = b11 + mid1_hi + mid2_hi
    lo = (mid2_lo << _S32) | (b00 & _U32)
    return lo, hi


@njit(cache=True)
def _mul_shift64(m: np.uint64, mul0: np.uint64, mul1: np.uint64, j: int) -> np.uint64:
    """((m * mul) >> j) for the 128-bit ``mul`` = mul1 * 2^64 + mul0, 64 < j < 128."""
    _, b0_hi = _umul128(m, mul0)
    b2_lo, b2_hi = _umul128(m, mul1)
    lo = b2_lo + b0_hi
    hi = b2_hi + (np.uint64(1) if lo < b0_hi else np.uint64(0))
    dist = np.uint64(j - 64)
    return (hi << (np.uint64(64) - dist)) | (lo >> dist)


@njit(cache=True)
def _pow5_factor(value: np.uint64) -> int:
    count = 0
    five = np.uint64(5)
    zero = np.uint64(0)
    while value % five == zero:
        value //= five
        count += 1
    return count


@njit(cache=True)
def _d2d(bits: np.uint64, inv: np.ndarray, fwd: np.ndarray) -> tuple[np.uint64, int]:
    """Ryu d2d: (decimal significand, decimal exponent) of a finite non-zero double's bits."""
    one = np.uint64(1)
    zero = np.uint64(0)
    ten = np.uint64(10)
    ieee_mantissa = bits & np.uint64((1 << 52) - 1)
    ieee_exponent = int((bits >> np.uint64(52)) & np.uint64(0x7FF))
    if ieee_exponent == 0:
        e2 = 1 - 1023 - 52 - 2
        m2 = ieee_mantissa
    else:
        e2 = ieee_exponent - 1023 - 52 - 2
        m2 = (one << np.uint64(52)) | ieee_mantissa
    even = (m2 & one) == zero
    accept_bounds = even
    mv = np.uint64(4) * m2
    mm_shift = np.uint64(1) if (ieee_mantissa != zero or ieee_exponent <= 1) else zero
    vm_trailing = False
    vr_trailing = False
    if e2 >= 0:
        q = ((e2 * 78913) >> 18) - (1 if e2 > 3 else 0)
        e10 = q
        k = _POW5_INV_BITCOUNT + (((q * 1217359) >> 19) + 1) - 1
        i = -e2 + q + k
        mul0 = inv[q, 0]
        mul1 = inv[q, 1]
        vr = _mul_shift64(np.uint64(4) * m2, mul0, mul1, i)
        vp = _mul_shift64(np.uint64(4) * m2 + np.uint64(2), mul0, mul1, i)
        vm = _mul_shift64(np.uint64(4) * m2 - one - mm_shift, mul0, mul1, i)
        if q <= 21:
            if mv % np.uint64(5) == zero:
                vr_trailing = _pow5_factor(mv) >= q
            elif accept_bounds:
                vm_trailing = _pow5_factor(mv - one - mm_shift) >= q
            elif _pow5_factor(mv + np.uint64(2)) >= q:
                vp -= one
    else:
        q = (((-e2) * 732923) >> 20) - (1 if -e2 > 1 else 0)
        e10 = q + e2
        i = -e2 - q
        k = (((i * 1217359) >> 19) + 1) - _POW5_BITCOUNT
        j = q - k
        mul0 = fwd[i, 0]
        mul1 = fwd[i, 1]
        vr = _mul_shift64(np.uint64(4) * m2, mul0, mul1, j)
        vp = _mul_shift64(np.uint64(4) * m2 + np.uint64(2), mul0, mul1, j)
        vm = _mul_shift64(np.uint64(4) * m2 - one - mm_shift, mul0, mul1, j)
        if q <= 1:
            vr_trailing = True
            if accept_bounds:
                vm_trailing = mm_shift == one
            else:
                vp -= one
        elif q < 63:
            vr_trailing = (mv & ((one << np.uint64(q)) - one)) == zero
    removed = 0
    last_removed = zero
    if vm_trailing or vr_trailing:
        while vp // ten > vm // ten:
            vm_trailing = vm_trailing and vm % ten == zero
            vr_trailing = vr_trailing and last_removed == zero
            last_removed = vr % ten
            vr //= ten
            vp //= ten
            vm //= ten
            removed += 1
        if vm_trailing:
            while vm % ten == zero:
                vr_trailing = vr_trailing and last_removed == zero
                last_removed = vr % ten
                vr //= ten
                vp //= ten
                vm //= ten
                removed += 1
        if vr_trailing and last_removed == np.uint64(5) and vr % np.uint64(2) == zero:
            last_removed = np.uint64(4)  # exactly halfway: round to even
        up = (vr == vm and (not accept_bounds or not vm_trailing)) or last_removed >= np.uint64(5)
        output = vr + (one if up else zero)
    else:
        round_up = False
        hundred = np.uint64(100)
        if vp // hundred > vm // hundred:
            round_up = bool(vr % hundred >= np.uint64(50))
            vr //= hundred
            vp //= hundred
            vm //= hundred
            removed += 2
        while vp // ten > vm // ten:
            round_up = bool(vr % ten >= np.uint64(5))
            vr //= ten
            vp //= ten
            vm //= ten
            removed += 1
        output = vr + (one if (vr == vm or round_up) else zero)
    return output, e10 + removed


@njit(cache=True)
def _put_float(
    buf: np.ndarray, pos: int, bits: np.uint64, inv: np.ndarray, fwd: np.ndarray, digits: np.ndarray
) -> int:
    """Write repr of the double whose bits are ``bits`` at buf[pos:]; return the new position."""
    sign = (bits >> np.uint64(63)) != np.uint64(0)
    exp_bits = int((bits >> np.uint64(52)) & np.uint64(0x7FF))
    mant = bits & np.uint64((1 << 52) - 1)
    if exp_bits == 0x7FF:
        if mant != np.uint64(0):
            buf[pos] = 110  # nan (repr ignores the sign)
            buf[pos + 1] = 97
            buf[pos + 2] = 110
            return pos + 3
        if sign:
            buf[pos] = 45
            pos += 1
        buf[pos] = 105  # inf
        buf[pos + 1] = 110
        buf[pos + 2] = 102
        return pos + 3
    if sign:
        buf[pos] = 45  # '-'
        pos += 1
    if exp_bits == 0 and mant == np.uint64(0):
        buf[pos] = 48  # 0.0
        buf[pos + 1] = 46
        buf[pos + 2] = 48
        return pos + 3
    out, e10 = _d2d(bits, inv, fwd)
    n = 0
    ten = np.uint64(10)
    while out > np.uint64(0):
        digits[n] = 48 + int(out % ten)
        out //= ten
        n += 1
    # digits[n-1] is the leading digit; value = 0.d1d2... x 10^decpt
    decpt = n + e10
    if decpt <= -4 or decpt > 16:
        buf[pos] = digits[n - 1]
        pos += 1
        if n > 1:
            buf[pos] = 46
            pos += 1
            for i in range(n - 2, -1, -1):
                buf[pos] = digits[i]
                pos += 1
        e = decpt - 1
        buf[pos] = 101  # 'e'
        pos += 1
        if e < 0:
            buf[pos] = 45
            e = -e
        else:
            buf[pos] = 43
        pos += 1
        if e >= 100:
            buf[pos] = 48 + e // 100
            pos += 1
            e %= 100
        buf[pos] = 48 + e // 10
        buf[pos + 1] = 48 + e % 10
        return pos + 2
    if decpt <= 0:
        buf[pos] = 48
        buf[pos + 1] = 46
        pos += 2
        for _ in range(-decpt):
            buf[pos] = 48
            pos += 1
        for i in range(n - 1, -1, -1):
            buf[pos] = digits[i]
            pos += 1
        return pos
    if decpt >= n:
        for i in range(n - 1, -1, -1):
            buf[pos] = digits[i]
            pos += 1
        for _ in range(decpt - n):
            buf[pos] = 48
            pos += 1
        buf[pos] = 46
        buf[pos + 1] = 48
        return pos + 2
    for i in range(n - 1, -1, -1):
        if n - 1 - i == decpt:
            buf[pos] = 46
            pos += 1
        buf[pos] = digits[i]
        pos += 1
    return pos


@njit(cache=True)
def _put_int(buf: np.ndarray, pos: int, v: int, digits: np.ndarray) -> int:
    if v < 0:
        buf[pos] = 45
        pos += 1
        if v == -9223372036854775808:  # its magnitude does not fit an int64
            for c in "9223372036854775808":
                buf[pos] = ord(c)
                pos += 1
            return pos
        v = -v
    n = 0
    while True:
        digits[n] = 48 + v % 10
        v //= 10
        n += 1
        if v == 0:
            break
    for i in range(n - 1, -1, -1):
        buf[pos] = digits[i]
        pos += 1
    return pos


@njit(cache=True)
def _copy_field(buf: np.ndarray, pos: int, src: int, n: int) -> int:
    """Copy the ``n`` bytes at ``src`` to ``pos`` (an earlier field's text); new position."""
    for i in range(n):
        buf[pos + i] = buf[src + i]
    return pos + n


# Bytes a field can take: '-', 17 digits, '.', 'e-308' and the like, with room to spare.
FIELD_BYTES = 32


@njit(cache=True)
def _format_block(
    ints: np.ndarray,
    fbits: np.ndarray,
    is_float: np.ndarray,
    col: np.ndarray,
    buf: np.ndarray,
    inv: np.ndarray,
    fwd: np.ndarray,
) -> int:
    digits = np.empty(24, dtype=np.int64)
    pos = 0
    n_rows = ints.shape[0] if ints.shape[1] else fbits.shape[0]
    n_cols = is_float.shape[0]
    # Held signals repeat row after row: a field equal (same bits) to the one above it copies
    # that field's text instead of formatting it again.
    last_start = np.zeros(n_cols, dtype=np.int64)
    last_len = np.full(n_cols, -1, dtype=np.int64)
    last_f = np.zeros(n_cols, dtype=np.uint64)
    last_i = np.zeros(n_cols, dtype=np.int64)
    for r in range(n_rows):
        for c in range(n_cols):
            if c:
                buf[pos] = 44  # ','
                pos += 1
            start = pos
            ln = last_len[c]
            if is_float[c]:
                b = fbits[r, col[c]]
                if ln >= 0 and b == last_f[c]:
                    pos = _copy_field(buf, pos, last_start[c], ln)
                else:
                    pos = _put_float(buf, pos, b, inv, fwd, digits)
                    last_f[c] = b
            else:
                v = ints[r, col[c]]
                if ln >= 0 and v == last_i[c]:
                    pos = _copy_field(buf, pos, last_start[c], ln)
                else:
                    pos = _put_int(buf, pos, v, digits)
                    last_i[c] = v
            last_start[c] = start
            last_len[c] = pos - start
        buf[pos] = 10  # '\n'
        pos += 1
    return pos


def format_block_bytes(columns: list[np.ndarray], is_float: list[bool]) -> bytes:
    """The CSV lines of equal-length columns (int64 or float64 each, as ``is_float`` says):
    fields joined by ',', each row ended by a newline; ASCII."""
    n = columns[0].shape[0] if columns else 0
    fl = [c for c, f in zip(columns, is_float, strict=True) if f]
    it = [c for c, f in zip(columns, is_float, strict=True) if not f]
    floats = np.ascontiguousarray(np.column_stack(fl), dtype=np.float64) if fl else np.empty((n, 0))
    ints = (
        np.ascontiguousarray(np.column_stack(it), dtype=np.int64)
        if it
        else np.empty((n, 0), dtype=np.int64)
    )
    col = np.empty(len(columns), dtype=np.int64)
    i_f = i_i = 0
    for k, f in enumerate(is_float):
        if f:
            col[k] = i_f
            i_f += 1
        else:
            col[k] = i_i
            i_i += 1
    flags = np.array(is_float, dtype=np.bool_)
    buf = np.empty(n * (len(columns) * (FIELD_BYTES + 1) + 1), dtype=np.uint8)
    end = _format_block(ints, floats.view(np.uint64), flags, col, buf, POW5_INV_SPLIT, POW5_SPLIT)
    return buf[:end].tobytes()


def format_block(columns: list[np.ndarray], is_float: list[bool]) -> str:
    """:func:`format_block_bytes` as text."""
    return format_block_bytes(columns, is_float).decode("ascii")


def float_texts(values: np.ndarray) -> list[str]:
    """repr of every value (a test's view of the formatter)."""
    text = format_block([np.asarray(values, dtype=np.float64)], [True])
    return text.split("\n")[:-1]
