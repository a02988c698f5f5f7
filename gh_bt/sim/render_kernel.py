"""Compiled per-pixel loops of the depth renderer (numba), bit for bit the numpy path's results.

The numpy renderer (:mod:`gh_bt.sim.render`, :mod:`gh_bt.sim.depth_sensor`,
:mod:`gh_bt.sim.vegetation`, :mod:`gh_bt.sim.stereo`) makes some fifty float32 array passes
over every block of pixels. The loops here do the same float32 operations in the same order,
per pixel, so each value is the same to the bit (IEEE rounding is exact in both; no fused
multiply-adds without ``fastmath``): :func:`scene_depth` (floor, end wall, fallen leaves,
canopy), :func:`pipe_hits` (the pipes and the leaves on them, on their candidate rows) and
:func:`sensor_image` (stereo occlusion, dropout, blobs, range limits, noise -> uint16 mm).
Inner loops are branch-free over a row so that LLVM vectorises them (8 floats); texture reads
are plain gathers between them. The floor texture's homography stays an OpenCV call.

Compiled with ``cache=True``: the first call of a process loads the machine code from numba's
cache (``__pycache__`` beside this file, or ``NUMBA_CACHE_DIR``); compiling, on a cold cache,
takes a few seconds once. Without numba (or with ``GH_BT_NO_KERNEL=1``) :data:`AVAILABLE` is
False and the renderer uses its numpy path.
"""

from __future__ import annotations

import importlib.util
import os
from typing import Any

import numpy as np

from gh_bt.jit import Loops

__all__ = ["AVAILABLE", "ahead", "loops"]

#: numba is installed and not switched off (``GH_BT_NO_KERNEL=1``); numba itself is imported
#: only when :func:`loops` is first called (its import and the first call cost about a second)
AVAILABLE = (
    os.environ.get("GH_BT_NO_KERNEL", "") in ("", "0")
    and importlib.util.find_spec("numba") is not None
)

_INLINE: list[str] = []  # helpers inlined into the loops
_DECLARED: dict[str, str] = {}  # the loops and their argument types (gh_bt.jit.argument_types)


def _helper(f: Any) -> Any:
    _INLINE.append(f.__name__)
    return f


def _loop(arguments: str) -> Any:
    def declare(f: Any) -> Any:
        _DECLARED[f.__name__] = arguments
        return f

    return declare


def loops() -> Any:
    """The compiled loops as a namespace (``scene_depth``, ``sensor_image``, ``pipe_hits``),
    compiled or loaded from numba's cache on the first call of a process."""

    return _LOOPS.get()


def ahead() -> Any:
    """The loops for :func:`gh_bt.jit.compile_ahead`."""

    return _LOOPS.ahead()


@_helper
def _fmin(a: Any, b: Any) -> Any:
    """np.fmin: the other value where one is NaN (b where both are; 4 vector instructions)."""

    return b if (a > b or a != a) else a


@_helper
def _fmax(a: Any, b: Any) -> Any:
    """np.fmax: the other value where one is NaN (b where both are)."""

    return b if (a < b or a != a) else a


@_helper
def _minimum(a: Any, b: Any) -> Any:
    """np.minimum: NaN where either is NaN."""

    return a + b if (a != a or b != b) else (a if a <= b else b)


@_helper
def _maximum(a: Any, b: Any) -> Any:
    """np.maximum: NaN where either is NaN."""

    return a + b if (a != a or b != b) else (a if a >= b else b)


@_helper
def _ray(u: Any, vbx: Any, vby: Any, vbz: Any, ax: Any, ay: Any, az: Any, cx: Any, cy: Any, cz: Any) -> Any:  # fmt: skip
    """The ray of column ``u`` on a row (its row terms ``vb*`` given), linear in the column:
    (u a + vb) + c per axis, in this order."""

    return (u * ax + vbx) + cx, (u * ay + vby) + cy, (u * az + vbz) + cz


@_helper
def _minimum_nan_max0(x: Any) -> Any:
    """np.maximum(x, 0): NaN stays NaN."""

    return x if (x != x or x >= np.float32(0.0)) else np.float32(0.0)


@_helper
def _trunc_i32(x: Any) -> Any:
    """float32 -> int32 toward zero as numpy's unsafe cast on x86 (INT_MIN when out of range)."""

    ok = x > np.float32(-2147483648.0) and x < np.float32(2147483648.0)
    return np.int32(x) if ok else np.int32(-2147483648)


@_helper
def _rint(x: Any) -> Any:
    """np.rint (to nearest, ties to even) of a float32 of magnitude below 2^22; larger values
    come out at least 2^22 in magnitude with their sign, which is all the clip after it needs."""

    magic = np.float32(12582912.0)  # 1.5 * 2^23
    y = x + magic
    return y - magic


@_helper
def _cell(
    t: Any, along: Any, along0: Any, k: Any, scale: bool, dzc: Any, oz_res: Any,
    rows: int, cols: int, clip: bool, size: int,
) -> Any:  # fmt: skip
    """Index of the texture cell reached at ``t`` (Vegetation._canopy's ``lookup``): the
    np.take(mode="wrap") of a texture of 2^k cells is the index modulo 2^k."""

    tf = t * along
    tf = tf + along0
    if scale:
        tf = tf * k
    i1 = _trunc_i32(tf) & np.int32(cols - 1)
    tf = t * dzc
    tf = tf + oz_res
    i2 = _trunc_i32(tf)
    if clip:
        i2 = min(max(i2, np.int32(0)), np.int32(rows - 1))
    return np.uint32((i2 * np.int32(cols) + i1) & np.int32(size - 1))


@_helper
def _geometry(
    inside: bool, aisle: bool, fs: Any, flags: Any, rows: Any, flr: Any, cvr: Any, out: Any,
    en_r: Any,
) -> None:  # fmt: skip
    """scene_depth's first loop over a row (up to the outermost layer's entry); ``inside`` and
    ``aisle`` are constants at each call: each mode a loop of its own, without the others'."""

    one, zero, inf = np.float32(1.0), np.float32(0.0), np.float32(np.inf)
    c, s, wall_rel, edge_rel, oy_sign, inv_pitch, rails_max, pitch = fs[:8]
    dd_in, ad_in, off0, off_face, inv_face_res, cap, step = fs[8:]
    rxr, ryr, tfl, twt, tct, tflr, fl_cu = rows
    neg, front0_in, front_face_in, leaf_row = flags
    zz_r, hi_r, te_r, along_r, tef_r, wif_r = out
    for u in range(rxr.size):  # geometry, up to the outermost layer's entry
        x_r, y_r = rxr[u], ryr[u]
        dx = x_r * c
        dx = dx - y_r * s
        dy = x_r * s
        dy = dy + y_r * c
        inv_dx = one / dx
        # the end wall (in front, below its top) and the floor
        t = inv_dx * wall_rel
        t = inf if (t <= zero or t > twt[u]) else t
        zz = _minimum(tfl[u], t)
        # fallen leaves (not in the aisle)
        lin = fl_cu[u] + cvr
        zl = _minimum(zz, tflr[u])
        zz = zl if (leaf_row and lin <= zero and flr[u] != 0) else zz
        zz_r[u] = zz
        # the canopy: the ray inside the x range [edge, wall]
        ta = inv_dx * edge_rel
        tb = inv_dx * wall_rel
        mx = _fmax(ta, tb)
        t_lo = zero if inside else (_fmax(ta, zero) if aisle else _fmax(_fmin(ta, tb), zero))
        t_hi = tb if aisle else mx
        t_hi = _fmin(t_hi, tct[u])
        t_hi = _fmin(t_hi, zz)
        dyr = -dy if neg else dy
        dd = t_lo * dyr
        dd = dd + oy_sign
        q = dd * inv_pitch
        q = _rint(q)
        q = min(max(q, zero), rails_max)
        q = q * pitch
        dd = dd - q
        ad = abs(dd)
        dd = dd_in if inside else dd
        ad = ad_in if inside else ad
        iv = one / dyr
        wi = abs(iv)
        ddiv = dd * iv
        te = wi * off0
        te = te - ddiv
        te_out = te + t_lo
        te = (zero if front0_in else te) if inside else (t_lo if ad >= off0 else te_out)
        en_r[u] = te < t_hi  # the rays that enter the canopy: only these change
        hi_r[u] = t_hi
        te_r[u] = te
        along = dx + dy
        along_r[u] = along * inv_face_res
        tf = wi * off_face  # the face's entry (the same as te without leaves)
        tf = tf - ddiv
        tf_out = tf + t_lo
        front = front_face_in if inside else ad >= off_face
        tef_r[u] = (zero if front else tf) if inside else (t_lo if front else tf_out)
        # the face, pushed back by its texture: FACE_STEP_M per step along the ray,
        # / |dx| through the front, / |dyr| sideways
        wf = abs(inv_dx) if front else wi
        wf = _fmin(wf, cap)
        wif_r[u] = wf * step


@_loop(
    "float32[:, ::1], float32[:, ::1], float32[:, ::1], float32[:, ::1], float32[:, ::1], "
    "float32[:, ::1], int64, boolean, uint8[:, ::1], float32[::1], float32[::1], float32[:, ::1], "
    "float32[:, ::1], float32[:, ::1], uint8[::1], readonly(uint8[::1]), float32[::1], int64[::1]"
)
def scene_depth(
    z: Any, rx: Any, ry: Any, t_floor: Any, t_wall_top: Any, t_canopy_top: Any,
    fl_row0: int, fl_on: bool, fl_leaf: Any, fl_cu: Any, fl_cv: Any, t_floor_leaf: Any,
    dz_leaf: Any, dz_face: Any, leaf_tex: Any, face_tex: Any, fparams: Any, iparams: Any,
) -> int:  # fmt: skip
    """Fill ``z`` (H, W) float32 with the nearest hit of the floor, end wall, fallen leaves and
    canopy for one pose; 1 if a depth came out NaN (never on a sane scene), else 0.

    ``fparams`` (float32): c, s, wall_x - ox, edge_x - ox, sign, pitch, 1/pitch, oy * sign,
    dd, |dd| (from inside), leaf layer offset, face offset, along0, k_leaf, k_face,
    oz / LEAF_RES_M, oz / FACE_RES_M, FACE_STEP_M, 1/FACE_RES_M.
    ``iparams``: mode (0 inside the x range, 1 in the aisle, 2 beyond the wall), rails,
    leaves on, leaf rows, leaf cols, clip leaf rows, face rows, face cols, clip face rows.

    Each row goes through branch-free loops that the compiler vectorises (the geometry, one
    loop per mode; the leaves; the face's entry; the face), the texture reads between them.
    """

    f32 = np.float32
    c, s = fparams[0], fparams[1]
    wall_rel, edge_rel = fparams[2], fparams[3]
    sign, pitch, inv_pitch, oy_sign = fparams[4], fparams[5], fparams[6], fparams[7]
    dd_in, ad_in = fparams[8], fparams[9]
    off_leaf, off_face = fparams[10], fparams[11]
    along0, k_leaf, k_face = fparams[12], fparams[13], fparams[14]
    oz_leaf, oz_face, step, inv_face_res = fparams[15], fparams[16], fparams[17], fparams[18]
    mode, rails, leaves = iparams[0], iparams[1], iparams[2] != 0
    l_rows, l_cols, l_clip = iparams[3], iparams[4], iparams[5] != 0
    f_rows, f_cols, f_clip = iparams[6], iparams[7], iparams[8] != 0
    one, zero, cap = f32(1.0), f32(0.0), f32(1e4)
    rails_max = f32(rails - 1)
    scale_leaf, scale_face = k_leaf != one, k_face != one
    inside, aisle = mode == 0, mode == 1
    neg = not sign > zero
    off0 = off_leaf if leaves else off_face  # the outermost layer: leaves, or the face
    # from inside the x range, which layers the camera itself is in (entry's front_all)
    front0_in = ad_in >= off0
    front_face_in = ad_in >= off_face
    l_size, f_size = leaf_tex.size, face_tex.size
    h, w = z.shape
    zz_r = np.empty(w, np.float32)
    hi_r = np.empty(w, np.float32)
    te_r = np.empty(w, np.float32)
    along_r = np.empty(w, np.float32)
    tef_r = np.empty(w, np.float32)  # the face layer's entry
    wif_r = np.empty(w, np.float32)  # the face's push-back per texture step
    idx_r = np.empty(w, np.uint32)  # unsigned: no wraparound test in the texture reads
    cell_r = np.empty(w, np.uint8)
    en_r = np.empty(w, np.bool_)
    some_nan = False  # a bool, not a count: an int64 sum would halve the vector width
    for r in range(h):
        zr, rxr, ryr = z[r], rx[r], ry[r]
        tfl, twt, tct = t_floor[r], t_wall_top[r], t_canopy_top[r]
        dzl, dzf = dz_leaf[r], dz_face[r]
        leaf_row = fl_on and r >= fl_row0
        flr, tflr, cvr = fl_leaf[r], t_floor_leaf[r], fl_cv[r]
        fs = (c, s, wall_rel, edge_rel, oy_sign, inv_pitch, rails_max, pitch, dd_in, ad_in,
              off0, off_face, inv_face_res, cap, step)  # fmt: skip
        rows = (rxr, ryr, tfl, twt, tct, tflr, fl_cu)
        out = (zz_r, hi_r, te_r, along_r, tef_r, wif_r)
        flags = (neg, front0_in, front_face_in, leaf_row)
        if inside:  # constant flags: a loop of its own for each mode
            _geometry(True, False, fs, flags, rows, flr, cvr, out, en_r)
        elif aisle:
            _geometry(False, True, fs, flags, rows, flr, cvr, out, en_r)
        else:
            _geometry(False, False, fs, flags, rows, flr, cvr, out, en_r)
        if leaves:  # one layer in front of the face, where the texture has a leaf
            for u in range(w):
                te = _fmin(te_r[u], hi_r[u])
                te_r[u] = te
                idx_r[u] = _cell(te, along_r[u], along0, k_leaf, scale_leaf, dzl[u], oz_leaf,
                                 l_rows, l_cols, l_clip, l_size)  # fmt: skip
            for u in range(w):
                cell_r[u] = leaf_tex[idx_r[u]]
        for u in range(w):  # the face's entry
            t_hi = hi_r[u]
            if leaves:
                tf = te_r[u] / f32(cell_r[u])  # te where there is a leaf, inf (or NaN) if not
                t_hi = _fmin(t_hi, tf)
            te = _fmin(tef_r[u], t_hi)
            hi_r[u] = t_hi
            tef_r[u] = te
            idx_r[u] = _cell(te, along_r[u], along0, k_face, scale_face, dzf[u], oz_face,
                             f_rows, f_cols, f_clip, f_size)  # fmt: skip
        for u in range(w):
            cell_r[u] = face_tex[idx_r[u]]
        for u in range(w):  # the face, pushed back by its texture
            tf = f32(cell_r[u]) * wif_r[u]
            tf = tf + tef_r[u]
            t_hi = _fmin(hi_r[u], tf)
            zz = zz_r[u]
            out = t_hi if en_r[u] else zz
            some_nan = some_nan | (out != out)
            zr[u] = out
    return 1 if some_nan else 0


@_loop(
    "uint16[:, ::1], float32[:, ::1], float32, float32, float32, float32, readonly(float32[::1]), "
    "int64, readonly(boolean[::1]), int64, boolean[:, ::1]"
)
def sensor_image(
    out: Any, z: Any, fxb: Any, lo: Any, hi: Any, k: Any, noise: Any, o1: int,
    keep: Any, o2: int, blobs: Any,
) -> None:  # fmt: skip
    """``out`` (H, W) uint16 mm := the depth ``z`` (H, W) float32 m, NaN-free, as the D435
    gives it: 0 outside ``lo..hi`` m, where the right imager cannot see the pixel, where
    dropped (``keep[o2 + i]`` False, ``blobs`` (H, W) 0); elsewhere ``rint(z (1000 + k z N))``
    with ``N = noise[o1 + i]``, ``i`` the flat pixel index. Occlusion (``StereoEffects``): u
    is hidden where ``max(key[u + 1:]) >= key[u] + 0.5``, ``key = fxb / z - u`` (the numpy
    path's windowed maximum decides the same), the maximum by windows of 8 (doubling) and a
    step-8 recurrence, every loop vectorised (no NaN: a maximum of floats is exact)."""

    f32 = np.float32
    half, thousand, ninf = f32(0.5), f32(1000.0), f32(-np.inf)
    h, w = z.shape
    key = np.full(w + 16, ninf, np.float32)  # -inf right of the row
    m2 = np.full(w + 16, ninf, np.float32)
    m4 = np.full(w + 16, ninf, np.float32)
    suf = np.full(w + 16, ninf, np.float32)  # max(key[u:])
    val = np.empty(w, np.float32)
    ok = np.empty(w, np.bool_)
    for r in range(h):
        zr, outr, blr = z[r], out[r], blobs[r]
        nr = noise[o1 + r * w : o1 + r * w + w]
        kr = keep[o2 + r * w : o2 + r * w + w]
        for u in range(w):  # branch-free: vectorised
            zz = zr[u]
            k_u = fxb / zz
            key[u] = k_u - f32(u)
            ok[u] = (zz >= lo) & (zz <= hi) & kr[u] & (blr[u] != 0)
            zn = _fmin(zz, hi)
            t = zn * nr[u]
            t = t * k
            t = t + thousand
            val[u] = t * zn  # used where valid; an invalid pixel is 0 (numpy: its zn is 0)
        for u in range(w):
            m2[u] = max(key[u], key[u + 1])
        for u in range(w):
            m4[u] = max(m2[u], m2[u + 2])
        for u in range(w):  # m8: max(key[u:u + 8]), into m2
            m2[u] = max(m4[u], m4[u + 4])
        for b in range((w + 7) // 8 - 1, -1, -1):  # suf[u] = max(m8[u], suf[u + 8]), from
            for j in range(8):  # the right, 8 at a time (one vector maximum)
                suf[8 * b + j] = max(m2[8 * b + j], suf[8 * b + 8 + j])
        for u in range(w - 1):
            seen = ok[u] & (suf[u + 1] < key[u] + half)
            outr[u] = np.uint16(np.rint(val[u])) if seen else np.uint16(0)
        outr[w - 1] = np.uint16(np.rint(val[w - 1])) if ok[w - 1] else np.uint16(0)


@_helper
def _span(lw: Any, i: int, row: int) -> Any:
    """Columns lo..hi of row ``row`` of the window ``lw[i]`` (``pipe_pixels.window_spans``)."""

    c0, c1 = lw[i, 2], lw[i, 3]
    lo, hi = c0, c1
    if lw[i, 10] != 0.0:
        rf = np.float64(row)
        ua = lw[i, 4] + (rf - lw[i, 6]) * lw[i, 8]
        ub = lw[i, 5] + (rf - lw[i, 7]) * lw[i, 9]
        lo = np.floor(min(ua, ub)) - 1.0
        hi = np.ceil(max(ua, ub)) + 2.0
    a, b = np.int64(min(max(lo, c0), c1)), np.int64(min(max(hi, c0), c1))
    n8 = (b - a + 7) // 8 * 8  # whole vectors, within the window: no scalar remainder
    b = min(a + n8, np.int64(c1))
    return max(b - n8, np.int64(c0)), b


@_loop(
    "float32[:, ::1], float32[:, ::1], float64[:, ::1], float32[::1], float32[::1], "
    "float64[:, ::1], float32[::1], readonly(float32[:, ::1]), float32[::1]"
)
def pipe_hits(
    z: Any, ray_coeffs: Any, wins: Any, dyc_table: Any, fparams: Any,
    leaf_wins: Any, dyp_table: Any, rail_tex: Any, lparams: Any,
) -> None:  # fmt: skip
    """The pipes and the leaves on them (``DepthRenderer._pipes``, ``Vegetation._rail_leaves``)
    into the depth ``z`` (H, W), which keeps the nearer of its depth and a hit; rays linear in
    the pixel (``ray_coeffs`` (3, 3)). ``wins``, ``leaf_wins`` (P, 12): ``line_windows`` and
    the pipe; the candidates are the spans of ``pipe_pixels.window_spans``. ``dyc_table``: oy
    - pipe y; ``fparams``: c, s, oz - pipe height, (oz - pipe height)^2 - r^2, -ox, rail
    length - ox. ``dyp_table``: pose y - pipe y; ``rail_tex`` (pipes, cells): leaf half-widths;
    ``lparams``: c, s, leaf height - mount z, mount x, mount y, pose x, 1 / cell, cell, rail
    length. All float32."""

    f32 = np.float32
    one, zero = f32(1.0), f32(0.0)
    ax, bx, cx = ray_coeffs[0, 0], ray_coeffs[0, 1], ray_coeffs[0, 2]
    ay, by, cy = ray_coeffs[1, 0], ray_coeffs[1, 1], ray_coeffs[1, 2]
    az, bz, cz = ray_coeffs[2, 0], ray_coeffs[2, 1], ray_coeffs[2, 2]
    c, s, dzc, cc0, mox, lox = (
        fparams[0], fparams[1], fparams[2], fparams[3], fparams[4], fparams[5],
    )  # fmt: skip
    for i in range(wins.shape[0]):
        for row in range(np.int64(wins[i, 0]), np.int64(wins[i, 1])):
            lo, hi = _span(wins, i, row)
            if hi <= lo:
                continue
            dyc = dyc_table[np.int64(wins[i, 11])]
            zr = z[row, lo:hi]  # indices from 0: no wraparound test, the loop vectorises
            vv = f32(row)
            vbx, vby, vbz = vv * bx, vv * by, vv * bz
            cc = dyc * dyc
            cc = cc + cc0
            for j in range(hi - lo):  # branch-free: vectorised
                rx, ry, dz = _ray(f32(lo + j), vbx, vby, vbz, ax, ay, az, cx, cy, cz)
                dx = c * rx
                dx = dx - s * ry
                dy = s * rx
                dy = dy + c * ry
                a = dy * dy
                a = a + dz * dz
                bb = dyc * dy
                bb = bb + dzc * dz
                disc = bb * bb
                disc = disc - a * cc
                ok = disc >= zero
                sq = np.sqrt(_minimum_nan_max0(disc))
                ivx = one / dx
                tx0 = mox * ivx
                tx1 = lox * ivx
                nb = -bb
                t_in = _maximum((nb - sq) / a, _minimum(tx0, tx1))
                t_out = _minimum((nb + sq) / a, _maximum(tx0, tx1))
                zz = zr[j]
                zr[j] = _minimum(zz, t_in) if (ok and t_in <= t_out and t_in > zero) else zz
    c, s, lift, mx, my, px = lparams[0], lparams[1], lparams[2], lparams[3], lparams[4], lparams[5]
    inv_res, res, length = lparams[6], lparams[7], lparams[8]
    mask = np.int32(rail_tex.shape[1] - 1)
    inf = f32(np.inf)
    wd = z.shape[1]
    t_r = np.empty(wd, np.float32)
    off_r = np.empty(wd, np.float32)
    cell_r = np.empty(wd, np.uint32)
    for i in range(leaf_wins.shape[0]):
        for row in range(np.int64(leaf_wins[i, 0]), np.int64(leaf_wins[i, 1])):
            lo, hi = _span(leaf_wins, i, row)
            if hi <= lo:
                continue
            p = np.int64(leaf_wins[i, 11])
            dyp = dyp_table[p]
            tex = rail_tex[p]
            zr = z[row, lo:hi]
            vv = f32(row)
            vbx, vby, vbz = vv * bx, vv * by, vv * bz
            for j in range(hi - lo):  # branch-free: vectorised
                rx, ry, rz = _ray(f32(lo + j), vbx, vby, vbz, ax, ay, az, cx, cy, cz)
                t = lift / rz
                lx = t * rx
                lx = mx + lx
                ly = t * ry
                ly = my + ly
                g = c * lx
                g = px + g
                g = g - s * ly
                g = g * inv_res
                cell_r[j] = np.uint32(_trunc_i32(g) & mask)
                off = s * lx
                off = dyp + off
                off = off + c * ly
                off_r[j] = abs(off)
                ok = t > zero and abs(t) < inf and g >= zero and g * res < length
                t_r[j] = t if ok else inf
            for j in range(hi - lo):  # the pipe's texture: a leaf this wide on this stretch
                hw = tex[cell_r[j]]
                off = off_r[j]
                if hw > zero and off < hw:
                    zr[j] = _minimum(zr[j], t_r[j])


_LOOPS = Loops(globals(), tuple(_INLINE), _DECLARED)
