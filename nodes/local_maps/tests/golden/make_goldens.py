#!/usr/bin/env python3
"""Renders the observation-map goldens (I_s and I_p) of every scene in scenes.json.

This is an independent implementation of the encoder documented in nodes/local_maps/README.md:
it tests every cell of the 50 x 50 map against the definitions (cell centre within a radius of
a disc or capsule; a cell painted by a trajectory segment when the segment has a point in the
half-open cell) instead of walking the grid as the Rust encoder does. Only the floating-point
formulas are shared, written in the same order, so that both sides round identically.

Usage (from the repository root):
    $(tools/python-env.sh) nodes/local_maps/tests/golden/make_goldens.py
Writes <scene>_static.pgm and <scene>_people.pgm next to this file: binary PGM (P5), maxval
100, cell values 0 / 50 / 100, the first image row being the map's highest-y row (north up).
"""

import json
import math
import pathlib

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
N = 50
RES = 0.1
HALF = N / 2.0
BLACK, GREY, WHITE = 0, 50, 100


def rel_centres():
    """Robot-relative cell-centre coordinate of each column (or row), metres."""
    return ((np.arange(N, dtype=np.float64) + 0.5) - HALF) * RES


def build_grid(g):
    data = np.full((g["height"], g["width"]), g["fill"], dtype=np.int16)
    for ix0, iy0, ix1, iy1, v in g["boxes"]:
        data[iy0:iy1, ix0:ix1] = v
    return data


def static_layer(params, robot, g, data, out):
    c = rel_centres()
    px = robot[0] + c[np.newaxis, :]  # [row, col]
    py = robot[1] + c[:, np.newaxis]
    px, py = np.broadcast_arrays(px, py)
    qx = (px - g["origin"][0]) / g["resolution"]
    qy = (py - g["origin"][1]) / g["resolution"]
    inside = (qx >= 0) & (qy >= 0)
    ix = np.floor(np.where(inside, qx, 0)).astype(np.int64)
    iy = np.floor(np.where(inside, qy, 0)).astype(np.int64)
    inside &= (ix < g["width"]) & (iy < g["height"])
    vals = np.where(inside, data[np.clip(iy, 0, g["height"] - 1), np.clip(ix, 0, g["width"] - 1)], -1)
    out[vals >= params["occupied_threshold"]] = GREY


def eval_piece(piece, t):
    d = piece["duration"]
    t = min(max(t, 0.0), d)
    pos = []
    for axis in range(2):
        c = piece["coeffs"][axis]
        p = 0.0
        for k in range(5, -1, -1):
            p = p * t + c[k]
        pos.append(p)
    return pos


def eval_rel(pieces, t):
    t = max(t, 0.0)
    for piece in pieces:
        if t <= piece["duration"]:
            return eval_piece(piece, t)
        t -= piece["duration"]
    return eval_piece(pieces[-1], pieces[-1]["duration"])


def axis_interval(a, d, i):
    """t-interval (lo, lo_closed, hi, hi_closed) per cell index i where a + t d lies in [i, i+1)."""
    i = i.astype(np.float64)
    if d != 0:
        inv = 1.0 / d  # the encoder multiplies by the reciprocal too: same rounding
    if d > 0:
        return (i - a) * inv, True, (i + 1.0 - a) * inv, False
    if d < 0:
        return (i + 1.0 - a) * inv, False, (i - a) * inv, True
    inside = (i <= a) & (a < i + 1.0)
    lo = np.where(inside, -np.inf, np.inf)
    hi = np.where(inside, np.inf, -np.inf)
    return lo, True, hi, True


def segment_cells(a, b):
    """Boolean [row, col] mask of the cells holding at least one point of segment a -> b."""
    idx = np.arange(N)
    xlo, xlc, xhi, xhc = axis_interval(a[0], b[0] - a[0], idx)
    ylo, ylc, yhi, yhc = axis_interval(a[1], b[1] - a[1], idx)
    xlo, xhi = np.broadcast_to(xlo, (N,)), np.broadcast_to(xhi, (N,))
    ylo, yhi = np.broadcast_to(ylo, (N,)), np.broadcast_to(yhi, (N,))
    # Combine [0, 1] (closed), the x interval (per column) and the y interval (per row).
    lo_x, lo_y = xlo[np.newaxis, :], ylo[:, np.newaxis]
    hi_x, hi_y = xhi[np.newaxis, :], yhi[:, np.newaxis]
    lo = np.maximum(np.maximum(lo_x, lo_y), 0.0)
    hi = np.minimum(np.minimum(hi_x, hi_y), 1.0)
    # A bound is closed only if every constraint attaining it is closed.
    lo_closed = ~(((lo_x == lo) & (not xlc)) | ((lo_y == lo) & (not ylc)))
    hi_closed = ~(((hi_x == hi) & (not xhc)) | ((hi_y == hi) & (not yhc)))
    return (lo < hi) | ((lo == hi) & lo_closed & hi_closed)


def trajectory_layer(params, now_ns, robot, tr, out):
    if tr is None:
        return
    pieces = tr["pieces"]
    total = sum(p["duration"] for p in pieces)
    t_start = max(float(now_ns - tr["start_ns"]) * 1e-9, 0.0)
    if not t_start <= total:
        return
    t_end = min(total, t_start + params["trajectory_horizon_s"])
    dt = params["trajectory_sample_dt_s"]
    times = []
    k = 0
    while True:
        t = t_start + float(k) * dt
        if k > 0 and t >= t_end:
            break
        times.append(t)
        k += 1
    times.append(t_end)

    def cells(t):
        x, y = eval_rel(pieces, t)
        return ((x - robot[0]) / RES + HALF, (y - robot[1]) / RES + HALF)

    pts = [cells(t) for t in times]
    for a, b in zip(pts, pts[1:]):
        out[segment_cells(a, b)] = WHITE


def capsule_mask(a, b, r):
    c = rel_centres()
    cx = np.broadcast_to(c[np.newaxis, :], (N, N))
    cy = np.broadcast_to(c[:, np.newaxis], (N, N))
    ex, ey = b[0] - a[0], b[1] - a[1]
    l2 = ex * ex + ey * ey
    qx, qy = cx - a[0], cy - a[1]
    t = np.clip((qx * ex + qy * ey) / l2, 0.0, 1.0) if l2 > 0.0 else np.zeros((N, N))
    dx, dy = qx - t * ex, qy - t * ey
    return dx * dx + dy * dy <= r * r


def people_layer(params, robot, people, out):
    drawn = []
    for p in people:
        if not all(math.isfinite(v) for v in p["position"]):
            continue
        if not p["reliability"] >= params["min_reliability"]:
            continue
        r = p["radius"]
        r = min(max(r, params["min_person_radius_m"]), params["max_person_radius_m"]) if math.isfinite(r) else params["default_person_radius_m"]
        vx, vy = p["velocity"]
        if not (math.isfinite(vx) and math.isfinite(vy)):
            vx, vy = 0.0, 0.0
        speed = math.sqrt(vx * vx + vy * vy)
        if speed > params["max_person_speed_mps"]:
            scale = params["max_person_speed_mps"] / speed
            vx, vy = vx * scale, vy * scale
        a = (p["position"][0] - robot[0], p["position"][1] - robot[1])
        h = params["prediction_horizon_s"]
        b = (a[0] + vx * h, a[1] + vy * h)
        drawn.append((a, b, r))
    for a, b, r in drawn:
        out[capsule_mask(a, b, r)] = WHITE
    for a, _, r in drawn:
        out[capsule_mask(a, a, r)] = GREY


def write_pgm(path, img):
    north_up = img[::-1, :].astype(np.uint8)
    path.write_bytes(b"P5\n%d %d\n100\n" % (N, N) + north_up.tobytes())


def main():
    spec = json.loads((HERE / "scenes.json").read_text())
    params = spec["obs_params"]
    for scene in spec["scenes"]:
        robot = scene["robot"]
        static = np.zeros((N, N), dtype=np.int16)
        people = np.zeros((N, N), dtype=np.int16)
        grid = build_grid(scene["grid"])
        static_layer(params, robot, scene["grid"], grid, static)
        trajectory_layer(params, scene["now_ns"], robot, scene["trajectory"], static)
        people_layer(params, robot, scene["people"], people)
        write_pgm(HERE / f"{scene['name']}_static.pgm", static)
        write_pgm(HERE / f"{scene['name']}_people.pgm", people)
        print(f"{scene['name']}: I_s grey {int((static == GREY).sum())} white {int((static == WHITE).sum())}, "
              f"I_p grey {int((people == GREY).sum())} white {int((people == WHITE).sum())}")


if __name__ == "__main__":
    main()
