#!/usr/bin/env python3
"""A small external perception program for tangle, numpy only: my_pipeline.py CLOUD.ply OUT.json

What `tangle perceive --cmd` and `tangle bench --pipeline-cmd` expect of any program: read the
PLY tangle writes (binary little-endian, float x y z [m] in the camera frame, int pixel, and
"comment organized W H"), write a tubes.json (docs/schemas/tubes.schema.json), exit 0.

The method is deliberately simple, a baseline and not the paper's algorithm:
1. depth threshold: the bin floor is the most common depth; points between FLOOR_MARGIN_M and
   PILE_HEIGHT_M above it are foreground (tubes, and the inner faces of the bin walls);
2. connected components of the foreground on a grid of every STRIDE-th pixel, neighbours
   joined when their depths differ by less than DEPTH_STEP_M (a tube lying over another is
   cut off from it);
3. line fit: each component is split until the centreline of every piece (the mean offset of
   its points in bins along the principal axis) stays within BEND_TOLERANCE_M of a straight
   line (pieces shorter than 2 * MIN_PIECE_M are not split); each piece becomes a cylinder of
   the conduit's radius, its axis pushed from the mean of the visible surface to the tube's
   centre. Wide pieces (bin walls) and short crooked ones (two tubes meeting) are dropped; pieces meeting end to end are chained.
"""
import json
import sys
import time
from collections import deque

import numpy as np

RADIUS_M = 0.0125          # the paper's conduit: 25 mm across
FLOOR_MARGIN_M = 0.006     # about half a radius above the floor: tubes, not floor noise
PILE_HEIGHT_M = 0.15       # tubes lie lower than this above the floor (the bin's rims do not)
DEPTH_STEP_M = 0.004       # a depth jump larger than this separates two surfaces
STRIDE = 3                 # grid of every 3rd pixel: ~3.5 mm cells at 0.85 m
MIN_POINTS = 40            # grid cells of a piece worth a cylinder (~ 2 cm of tube)
BEND_TOLERANCE_M = 0.004   # well within the evaluation's "lies on" tolerance (half a radius)
MIN_PIECE_M = 0.05         # shorter pieces are not split: their principal axis turns across
MAX_WIDTH_M = 0.04         # a tube seen from above is 25 mm wide; a wall much wider
BIN_STEP_M = 0.01          # bins along a piece's axis for its centreline
END_TRIM_M = 0.006         # half a radius: points of a cap or bend lie beyond the straight run
JOIN_GAP_M = 0.08          # bridges a crossing (25 mm) or a dropped crooked piece
JOIN_ANGLE_DEG = 60        # a piece of a bend turns by less than this from the previous one
# Mean depth offset of a half cylinder seen from above, sampled uniformly across its width:
# the axis lies pi/4 radii behind the mean of the visible surface.
AXIS_OFFSET_RADII = np.pi / 4


def read_ply(path):
    """Vertices (x, y, z, pixel) and the organized size of a tangle PLY."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        raise SystemExit("my_pipeline: %s: expected a binary little-endian PLY" % path)
    types = {"float": "<f4", "float32": "<f4", "double": "<f8", "float64": "<f8",
             "uint": "<u4", "uint32": "<u4", "int": "<i4", "int32": "<i4", "ushort": "<u2",
             "uint16": "<u2", "short": "<i2", "int16": "<i2", "uchar": "u1", "uint8": "u1",
             "char": "i1", "int8": "i1"}
    fields, count, width, height = [], 0, 0, 0
    for line in header:
        words = line.split()
        if words[:2] == ["element", "vertex"]:
            count = int(words[2])
        elif words[:1] == ["property"]:
            fields.append((words[2], types[words[1]]))
        elif words[:2] == ["comment", "organized"]:
            width, height = int(words[2]), int(words[3])
    vertices = np.frombuffer(data, dtype=np.dtype(fields), count=count, offset=end)
    if width == 0 or "pixel" not in vertices.dtype.names:
        raise SystemExit("my_pipeline: %s: expected an organized cloud (pixel property)" % path)
    return vertices, width, height


def components(valid, depth):
    """4-connected components of `valid` cells whose depths differ by < DEPTH_STEP_M."""
    h, w = valid.shape
    label = np.full(valid.shape, -1, dtype=np.int64)
    out = []
    for start in zip(*np.nonzero(valid)):
        if label[start] >= 0:
            continue
        label[start] = len(out)
        cells, queue = [], deque([start])
        while queue:
            v, u = queue.popleft()
            cells.append((v, u))
            for dv, du in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                vv, uu = v + dv, u + du
                if (0 <= vv < h and 0 <= uu < w and valid[vv, uu] and label[vv, uu] < 0
                        and abs(depth[vv, uu] - depth[v, u]) < DEPTH_STEP_M):
                    label[vv, uu] = len(out)
                    queue.append((vv, uu))
        out.append(np.array(cells))
    return out


def fit_pieces(points, indices):
    """Straight pieces of one component: [(axis centre, unit axis, t0, t1, indices)]."""
    if len(points) < MIN_POINTS:
        return []
    mean = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - mean, full_matrices=False)
    axis = vt[0]
    t = (points - mean) @ axis
    across = (points - mean) - np.outer(t, axis)
    # Centreline: mean sideways offset of the points in bins along the axis.
    bins = np.floor((t - t.min()) / BIN_STEP_M).astype(int)
    counts = np.bincount(bins)
    sums = np.stack([np.bincount(bins, weights=across[:, k]) for k in range(3)], axis=1)
    filled = counts >= 3
    centre_offsets = sums[filled] / counts[filled, None]
    deviation = np.linalg.norm(centre_offsets, axis=1)
    if (deviation.max() > BEND_TOLERANCE_M and len(points) >= 2 * MIN_POINTS
            and t.max() - t.min() > 2 * MIN_PIECE_M):
        # Split where the centreline is farthest from the line, unless that is an end bin.
        worst = np.nonzero(filled)[0][np.argmax(deviation)]
        cut = t.min() + (worst + 0.5) * BIN_STEP_M
        if not (t.min() + MIN_PIECE_M < cut < t.max() - MIN_PIECE_M):
            cut = np.median(t)
        left = t < cut
        return fit_pieces(points[left], indices[left]) + fit_pieces(points[~left], indices[~left])
    width = 2 * np.percentile(np.abs(across @ vt[1]), 95)
    # Too short to split yet not straight: where two touching tubes meet. Dropped.
    if width > MAX_WIDTH_M or deviation.max() > 1.5 * BEND_TOLERANCE_M:
        return []
    # Push the axis from the visible surface to the tube's centre, away from the camera.
    ray = mean / np.linalg.norm(mean)
    centre = mean + AXIS_OFFSET_RADII * RADIUS_M * ray
    # Ends: the extent of the points, less the rounded end caps and the first bit of a bend.
    t0, t1 = np.percentile(t, 1) + END_TRIM_M, np.percentile(t, 99) - END_TRIM_M
    if t1 - t0 < MIN_POINTS * 0.5e-3:
        return []
    return [(centre, axis, t0, t1, indices)]


def chains(pieces):
    """Greedy chains of pieces joined end to end: from the piece with the longest axis, extend
    the chain at either end with the piece whose nearer end is closest, if within JOIN_GAP_M
    and turning by less than JOIN_ANGLE_DEG. Each chain is one tube."""
    ends = [(c + t0 * a, c + t1 * a, a, idx) for c, a, t0, t1, idx in pieces]
    left = sorted(range(len(ends)), key=lambda i: -np.linalg.norm(ends[i][1] - ends[i][0]))
    out = []
    while left:
        chain = [ends[left.pop(0)]]
        grown = True
        while grown and left:
            grown = False
            best = None
            for k in left:
                a0, a1, _, _ = ends[k]
                for at_tail in (True, False):
                    tip = chain[-1][1] if at_tail else chain[0][0]
                    for near, far in ((a0, a1), (a1, a0)):
                        gap = np.linalg.norm(near - tip)
                        piece_dir = (far - near) / max(np.linalg.norm(far - near), 1e-9)
                        chain_dir = chain[-1][2] if at_tail else -chain[0][2]
                        turn = np.degrees(np.arccos(np.clip(piece_dir @ chain_dir, -1, 1)))
                        if gap < JOIN_GAP_M and turn < JOIN_ANGLE_DEG and (best is None or gap < best[0]):
                            best = (gap, k, at_tail, near, far)
            if best is not None:
                _, k, at_tail, near, far = best
                left.remove(k)
                axis = (far - near) / np.linalg.norm(far - near)
                if at_tail:
                    chain.append((near, far, axis, ends[k][3]))
                else:
                    chain.insert(0, (far, near, -axis, ends[k][3]))
                grown = True
        out.append({"cylinders": [{"end0": e0.tolist(), "end1": e1.tolist(), "radius_m": RADIUS_M}
                                  for e0, e1, _, _ in chain],
                    "point_indices": sorted(int(i) for piece in chain for i in piece[3])})
    return out


def main():
    if len(sys.argv) != 3:
        raise SystemExit("usage: my_pipeline.py CLOUD.ply OUT.json")
    start = time.perf_counter()
    vertices, width, height = read_ply(sys.argv[1])
    xyz = np.stack([vertices["x"], vertices["y"], vertices["z"]], axis=1).astype(np.float64)
    depth = np.zeros(width * height)
    vertex_of_pixel = np.full(width * height, -1, dtype=np.int64)
    depth[vertices["pixel"]] = xyz[:, 2]
    vertex_of_pixel[vertices["pixel"]] = np.arange(len(vertices))
    depth = depth.reshape(height, width)[::STRIDE, ::STRIDE]
    vertex_of_cell = vertex_of_pixel.reshape(height, width)[::STRIDE, ::STRIDE]
    t_filter = time.perf_counter()

    measured = depth[depth > 0]
    histogram, edges = np.histogram(measured, bins=np.arange(measured.min(), measured.max() + 0.002, 0.001))
    floor_m = edges[np.argmax(histogram)]
    foreground = (depth > floor_m - PILE_HEIGHT_M) & (depth < floor_m - FLOOR_MARGIN_M)
    parts = components(foreground, depth)
    t_segment = time.perf_counter()

    tubes = []
    for cells in parts:
        idx = vertex_of_cell[cells[:, 0], cells[:, 1]]
        pieces = fit_pieces(xyz[idx], idx)
        if not pieces:
            continue
        tubes.extend(chains(pieces))
    t_fit = time.perf_counter()

    out = {
        "format_version": 1,
        "units": "m",
        "pipeline": "my_pipeline (numpy: depth threshold, components, line fit)",
        "point_indices_refer_to": "input_points",
        "summary": {"timing_s": {"filtering": t_filter - start, "segmentation": t_segment - t_filter,
                                 "fitting": t_fit - t_segment, "joining": 0.0,
                                 "total": t_fit - start},
                    "segment_count": sum(len(c) >= MIN_POINTS for c in parts)},
        "tubes": tubes,
    }
    with open(sys.argv[2], "w") as f:
        json.dump(out, f)


if __name__ == "__main__":
    main()
