"""Bulk encoding of a block of log instants: the MCAP message records of every state, pose and
transform message at once, in compiled code, byte-identical to the per-record encoders.

The per-record path (:class:`usv_mj.recording.channels.StateLayout` ``.message`` and
:class:`usv_mj.recording.poses.PoseEncoder`) stays the reference: ``tests/test_bulk_log.py``
checks every message of a log written through this module against it (``test_bulk_log6.py``: files).

Numbers: ``"%.<P>g"`` of a double is the exact binary value rounded half-even to P significant
digits (C and Python agree). :func:`_format_g` computes it with the scaled value in double-double
(error below 1e-30 relative; P <= 15, so that N fits a double): the rounding is decided exactly
except within 1e-9 of a tie. A message with a non-finite number has ``null`` there and ``repr`` for
the others, as the reference (:func:`_format_repr`). A number either cannot decide, or one out of
the fast range (|x| outside 1e-250 .. 1e250), marks its message, then encoded in Python by the
reference. The time stamp ``"t"`` is ``repr(t)``, formatted in Python once per instant.
"""
from __future__ import annotations

import math
from fractions import Fraction

import numba
import numpy as np

MESSAGE_HEADER = 31  # opcode (1), record length (8), channel (2), sequence (4), log and publish time (8 + 8)
_POW_MIN, _POW_MAX = -270, 290
_RANGE = (1e-250, 1e250)
_TIE_MARGIN = 1e-9
_LOG10_2 = math.log10(2.0)


def _pow10_table() -> np.ndarray:
    """10^p as a double-double (hi, lo), p = _POW_MIN .. _POW_MAX, hi + lo within 2^-106 relative."""
    rows = []
    for p in range(_POW_MIN, _POW_MAX + 1):
        exact = Fraction(10) ** p
        hi = float(exact)
        rows.append((hi, float(exact - Fraction(hi))))
    return np.array(rows)


POW10 = _pow10_table()


@numba.njit(inline="always")
def _two_product(a, b):
    """(p, e) with p + e == a * b exactly (Dekker; no fused multiply-add needed)."""
    p = a * b
    c = 134217729.0 * a
    ah = c - (c - a)
    al = a - ah
    c = 134217729.0 * b
    bh = c - (c - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


@numba.njit(inline="always")
def _scaled(ax, e, precision, pow10):
    """|x| * 10^(precision - 1 - e) as a normalized double-double (hi, lo)."""
    row = precision - 1 - e - _POW_MIN
    ph, pl = _two_product(ax, pow10[row, 0])
    pl += ax * pow10[row, 1]
    hi = ph + pl
    return hi, pl - (hi - ph)


@numba.njit(inline="always")
def _digits(ax, precision, pow10):
    """(N, X): |x| ~= N * 10^(X - precision + 1) with 10^(precision-1) <= N < 10^precision, the
    exact value rounded half-even; N = -1 when the rounding is within the tie margin.

    The decimal exponent X may come out one too small when |x| * 10^(precision - 1 - X) is within
    1e-30 of a power of ten: the rounding then carries into the next decade, as it must."""
    lo_bound, hi_bound = 10.0 ** (precision - 1), 10.0 ** precision
    e = int(math.floor((math.frexp(ax)[1] - 1) * _LOG10_2))  # floor(log10 |x|), or one less
    hi, lo = _scaled(ax, e, precision, pow10)
    if hi < lo_bound or (hi == lo_bound and lo < 0.0):
        e -= 1
        hi, lo = _scaled(ax, e, precision, pow10)
    elif hi > hi_bound or (hi == hi_bound and lo >= 0.0):
        e += 1
        hi, lo = _scaled(ax, e, precision, pow10)
    n = math.floor(hi)
    frac = (hi - n) + lo
    if frac < 0.0:
        n -= 1.0
        frac += 1.0
    elif frac >= 1.0:
        n += 1.0
        frac -= 1.0
    if abs(frac - 0.5) < _TIE_MARGIN or not (0.5 * lo_bound <= n <= hi_bound):
        return -1, 0
    digits = int(n) + (1 if frac > 0.5 else 0)
    if digits >= int(hi_bound):
        digits //= 10
        e += 1
    elif digits < int(lo_bound):  # X was one too large (n within 1e-30 of lo_bound, below it)
        return -1, 0
    return digits, e


@numba.njit(inline="always")
def _write_digits(out, pos, n, count, skip_after):
    """The first ``count`` of the ``precision`` digits (``n`` with its trailing digits already
    divided away), a '.' after digit ``skip_after`` (none if negative); the new position."""
    dot = 1 if 0 <= skip_after < count - 1 else 0
    end = pos + count + dot
    n = np.uint64(n)
    ten = np.uint64(10)
    for k in range(count - 1, -1, -1):
        q = n // ten
        out[pos + k + (dot if k > skip_after else 0)] = np.uint8(48 + (n - q * ten))
        n = q
    if dot:
        out[pos + skip_after + 1] = 46
    return end


@numba.njit(inline="always")
def _format_g(x, precision, pow10, out, pos):
    """Write ``"%.<precision>g" % x`` at ``out[pos:]``; the new position, or -1 (reference path)."""
    if not (x == x) or abs(x) > _RANGE[1] or (x != 0.0 and abs(x) < _RANGE[0]):
        return -1
    if math.copysign(1.0, x) < 0.0:
        out[pos] = 45  # '-'
        pos += 1
    if x == 0.0:
        out[pos] = 48
        return pos + 1
    n, e = _digits(abs(x), precision, pow10)
    if n < 0:
        return -1
    count = precision  # significant digits kept: trailing zeros go
    n = np.uint64(n)
    ten = np.uint64(10)
    while count > 1 and n % ten == 0:
        n //= ten
        count -= 1
    if 0 <= e < precision:  # fixed notation, integer part e + 1 digits
        while count < e + 1:
            n *= ten
            count += 1
        return _write_digits(out, pos, n, count, e)
    if -4 <= e < 0:  # fixed notation, 0.000ddd
        out[pos], out[pos + 1] = 48, 46
        pos += 2
        for _ in range(-e - 1):
            out[pos] = 48
            pos += 1
        return _write_digits(out, pos, n, count, -1)
    return _exponent(out, _write_digits(out, pos, n, count, 0), e)


@numba.njit(inline="always")
def _exponent(out, pos, e):
    """``e+XX`` / ``e-XX`` (at least two digits) at ``out[pos:]``; the new position."""
    out[pos] = 101  # 'e'
    out[pos + 1] = 45 if e < 0 else 43
    pos += 2
    a = abs(e)
    if a >= 100:
        out[pos] = 48 + a // 100
        pos += 1
    out[pos], out[pos + 1] = 48 + (a // 10) % 10, 48 + a % 10
    return pos + 2


@numba.njit(cache=True)
def _shortest(ax, pow10):
    """``(N, decpt)`` of ``repr(ax)`` (ax > 0 in the fast range): the shortest digits N that read back
    as ``ax``, the nearest to it if several (half-even on a tie), ``ax ~= 0.N * 10^decpt``; N = -1
    within the margin of the rounding interval's ends (the reference path then decides). Exact 17
    digits of ``ax`` in double-double, the half-gaps to the neighbouring doubles scaled alike, then
    for P = 1 .. 17 digits the two integers next to ``ax * 10^(P - 1 - e)`` tried against them."""
    e = int(math.floor((math.frexp(ax)[1] - 1) * _LOG10_2))
    hi, lo = _scaled(ax, e, 17, pow10)
    low = hi < 1e16 or (hi == 1e16 and lo < 0.0)
    if low or hi > 1e17 or (hi == 1e17 and lo >= 0.0):
        e += -1 if low else 1
        hi, lo = _scaled(ax, e, 17, pow10)
    base = math.floor(lo)  # hi >= 1e16 > 2^53: an integer
    n17, frac = np.int64(hi) + np.int64(base), lo - base
    mant, ex = math.frexp(ax)
    odd, j = np.int64(math.ldexp(mant, 53)), ex - 53  # ax = odd * 2^j
    while odd % 2 == 0:
        odd //= 2
        j += 1
    up = math.ldexp(1.0, ex - 54) * pow10[16 - e - _POW_MIN, 0]  # half the gap to the next double, scaled
    down = 0.5 * up if mant == 0.5 else up
    if not 10**16 <= n17 < 10**17:
        return -1, 0
    div = np.int64(10**16)
    for p in range(1, 18):  # distances in units of the 17th digit: error < 1e-13, half-gaps <= 22
        n, rem = n17 // div, n17 % div
        below, above, skew = rem + frac, float(div - rem) - frac, float(2 * rem - div) + 2.0 * frac
        div //= 10
        amb_lo, amb_hi = abs(below - down) <= 1e-12, abs(above - up) <= 1e-12
        in_lo, in_hi = below < down and not amb_lo, above < up and not amb_hi
        if not (in_lo or in_hi or amb_lo or amb_hi):
            continue
        s = p - 1 - e  # a tie: ax * 10^s * 2 an odd integer (the exact skew 0)
        tie = j + s + 1 == 0 and (s >= 0 or (-s <= 22 and odd % 5 ** -s == 0))
        if abs(skew) <= 1e-12 and not tie:
            return -1, 0
        if in_lo and in_hi:
            digits = n + (n % 2 if tie else 1 if skew > 0.0 else 0)
        elif in_lo and (not amb_hi or skew < 0.0):
            digits = n
        elif in_hi and (not amb_lo or skew > 0.0):
            digits = n + 1
        else:
            return -1, 0
        decpt = e + 1 + (1 if digits == 10**p else 0)
        while digits % 10 == 0:
            digits //= 10
        return digits, decpt
    return -1, 0


@numba.njit(cache=True)
def _format_repr(x, pow10, out, pos):
    """Write ``repr(x)`` (a finite float) at ``out[pos:]``; the new position, or -1 (reference path)."""
    if abs(x) > _RANGE[1] or (x != 0.0 and abs(x) < _RANGE[0]):
        return -1
    if math.copysign(1.0, x) < 0.0:
        out[pos] = 45
        pos += 1
    if x == 0.0:
        out[pos], out[pos + 1], out[pos + 2] = 48, 46, 48
        return pos + 3
    n, decpt = _shortest(abs(x), pow10)
    if n < 0:
        return -1
    count, m = 1, n
    while m >= 10:
        m //= 10
        count += 1
    if decpt <= -4 or decpt > 16:  # d.ddde+XX, as repr
        return _exponent(out, _write_digits(out, pos, n, count, 0), decpt - 1)
    if decpt <= 0:
        out[pos], out[pos + 1] = 48, 46
        pos += 2
        for _ in range(-decpt):
            out[pos] = 48
            pos += 1
        return _write_digits(out, pos, n, count, -1)
    if decpt >= count:
        pos = _write_digits(out, pos, n, count, -1)
        for _ in range(decpt - count):
            out[pos] = 48
            pos += 1
        out[pos], out[pos + 1] = 46, 48
        return pos + 2
    return _write_digits(out, pos, n, count, decpt - 1)


@numba.njit(inline="always")
def _put(out, pos, src, start, stop):
    for k in range(start, stop):
        out[pos] = src[k]
        pos += 1
    return pos


@numba.njit(inline="always")
def _put_u64(out, pos, value):
    for k in range(8):
        out[pos + k] = (value >> (8 * k)) & 0xFF
    return pos + 8


@numba.njit(inline="always")
def _varint(out, pos, value):
    while value > 0x7F:
        out[pos] = (value & 0x7F) | 0x80
        value >>= 7
        pos += 1
    out[pos] = value
    return pos + 1


@numba.njit(inline="always")
def _header(out, pos, channel, ns):
    """An MCAP Message record's header (sequence 0, log = publish time); :func:`_close` writes
    its length once the payload is in."""
    out[pos] = 0x05
    out[pos + 9], out[pos + 10] = channel & 0xFF, (channel >> 8) & 0xFF
    for k in range(11, 15):
        out[pos + k] = 0
    _put_u64(out, pos + 15, ns)
    _put_u64(out, pos + 23, ns)
    return pos + MESSAGE_HEADER


@numba.njit(inline="always")
def _close(out, start, end):
    """Write the record length of the message record ``out[start:end]``."""
    _put_u64(out, start + 1, end - start - 9)


@numba.njit(inline="always")
def _stamp(out, ns):
    """The ``google.protobuf.Timestamp`` field 1 of a pose / transform at ``ns``; its length."""
    out[0], out[2] = 0x0A, 0x08
    pos = _varint(out, 3, ns // 1_000_000_000)
    out[pos] = 0x10
    pos = _varint(out, pos + 1, ns % 1_000_000_000)
    out[1] = pos - 2
    return pos


@numba.njit(inline="always")
def _state(out, pos, row, t_text, t0, t1, lit, lit_off, cols, width, precision, pow10):
    """One state message's JSON at ``out[pos:]``; the new position, or -1 (reference path). With a
    non-finite number, as the reference: ``null`` for each, ``repr`` for the others."""
    finite = True
    for j in range(width):
        if not abs(row[cols[j]]) <= 1.7976931348623157e308:
            finite = False
    pos = _put(out, pos, lit, lit_off[0], lit_off[1])
    pos = _put(out, pos, t_text, t0, t1)
    for j in range(width):
        pos = _put(out, pos, lit, lit_off[j + 1], lit_off[j + 2])
        v = row[cols[j]]
        if finite:
            pos = _format_g(v, precision, pow10, out, pos)
        elif abs(v) <= 1.7976931348623157e308:
            pos = _format_repr(v, pow10, out, pos)
        else:
            out[pos], out[pos + 1], out[pos + 2], out[pos + 3] = 110, 117, 108, 108  # null
            pos += 4
        if pos < 0:
            return -1
    return _put(out, pos, lit, lit_off[width + 1], lit_off[width + 2])


@numba.njit(inline="always")
def _pose_tails(tails, template, slots, doubles):
    """Each vessel's 67-byte Pose (position, orientation): the template with its 7 doubles."""
    scratch = np.empty(1, np.float64)
    raw = scratch.view(np.uint8)
    for i in range(tails.shape[0]):
        tails[i] = template
        for d in range(7):
            scratch[0] = doubles[i, d]
            for b in range(8):
                tails[i, slots[d] + b] = raw[b]


@numba.njit(cache=True, nogil=True)
def encode_block(values, ns, t_text, t_off, state_layout, precision, pow10, channels, doubles,
                 pose_parts, out, starts, flags):
    """Every message record of ``ns.size`` log instants into ``out``; returns the bytes written.

    Per instant, in the reference's order: n state messages (``values[r, i]``, formatted through
    the vessel's literals ``state_layout = (lit, lit_off, cols, widths)``), n ``PoseInFrame``, one
    ``FrameTransforms``; ``channels`` (2n + 1,) their channel ids; ``doubles`` (m, n, 7) x, y, z,
    qx, qy, qz, qw; ``pose_parts = (prefix, template, slots, frames, frame_off)``. ``starts``
    gets each record's offset (and the end); a state message the fast path cannot write is left
    out (zero bytes) and flagged in ``flags`` (m, n).
    """
    lit, lit_off, cols, widths = state_layout
    prefix, template, slots, frames, frame_off = pose_parts
    n = values.shape[1]
    stamp = np.empty(32, np.uint8)
    tails = np.empty((n, template.size), np.uint8)
    pos = k = 0
    for r in range(ns.size):
        for i in range(n):
            starts[k] = start = pos
            end = _state(out, _header(out, pos, channels[i], ns[r]), values[r, i], t_text, t_off[r],
                         t_off[r + 1], lit, lit_off[i], cols[i], widths[i], precision, pow10)
            if end < 0:
                flags[r, i] = True
            else:
                _close(out, start, end)
                pos = end
            k += 1
        slen = _stamp(stamp, ns[r])
        _pose_tails(tails, template, slots, doubles[r])
        for i in range(n):
            starts[k] = start = pos
            pos = _put(out, _header(out, pos, channels[n + i], ns[r]), stamp, 0, slen)
            pos = _put(out, _put(out, pos, prefix, 0, prefix.size), tails[i], 0, template.size)
            _close(out, start, pos)
            k += 1
        starts[k] = start = pos
        pos = _header(out, pos, channels[2 * n], ns[r])
        for i in range(n):
            out[pos] = 0x0A  # FrameTransforms.transforms (field 1)
            pos = _varint(out, pos + 1, slen + frame_off[i + 1] - frame_off[i] + template.size)
            pos = _put(out, _put(out, pos, stamp, 0, slen), frames, frame_off[i], frame_off[i + 1])
            out[pos] = 0x22  # translation (field 4) = the Pose's position
            pos = _put(out, pos + 1, tails[i], 1, 29)
            out[pos] = 0x2A  # rotation (field 5) = the Pose's orientation
            pos = _put(out, pos + 1, tails[i], 30, template.size)
        _close(out, start, pos)
        k += 1
    starts[k] = pos
    return pos
