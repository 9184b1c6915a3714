#!/usr/bin/env python3
"""Instant Meshes on the same triangles as `cargo bench --bench field`, for issue 23's comparison.

Usage (not part of the test suite; needs `pip install pynanoinstantmeshes numpy`):
    EDGELIT_FIELD_OBJ_DIR=/tmp/obj cargo bench --bench field     # writes <scan>-in.obj
    python3 benches/instant_meshes.py /tmp/obj/*-in.obj           # prints one JSON line per scan

Instant Meshes extracts a quad-dominant mesh at about `vertex_count` vertices and splits every face
into quads through its edge midpoints (four quads per coarse quad), so ~1,250 vertices give the
~5,000 quads that the field bench asks of edgelit. Figures use edgelit's definitions: singular =
vertices on no border edge whose valence is not 4; coverage = quad area / input area.
"""
import json
import os
import sys
import time
from collections import defaultdict

import numpy as np
import pynanoinstantmeshes


def load_obj(path):
    points, faces = [], []
    with open(path) as f:
        for line in f:
            t = line.split()
            if not t:
                continue
            if t[0] == "v":
                points.append([float(x) for x in t[1:4]])
            elif t[0] == "f":
                faces.append([int(x.split("/")[0]) - 1 for x in t[1:]])
    return np.array(points, np.float32), np.array(faces, np.uint32)


def polygon_area(points, face):
    p = points[face]
    c = p.mean(axis=0)
    return sum(np.linalg.norm(np.cross(p[i] - c, p[(i + 1) % len(p)] - c)) / 2 for i in range(len(p)))


def figures(points, faces):
    edges = defaultdict(int)
    for f in faces:
        for i in range(len(f)):
            a, b = f[i], f[(i + 1) % len(f)]
            edges[(min(a, b), max(a, b))] += 1
    border = {v for (a, b), n in edges.items() if n == 1 for v in (a, b)}
    valence = defaultdict(int)
    for a, b in edges:
        valence[a] += 1
        valence[b] += 1
    used = {v for f in faces for v in f}
    quads = [f for f in faces if len(f) == 4]
    return {
        "faces": len(faces),
        "quads": len(quads),
        "quad_fraction": len(quads) / max(1, len(faces)),
        "singularities": sum(1 for v in used if v not in border and valence[v] != 4),
        "border_edges": sum(1 for n in edges.values() if n == 1),
        "quad_area": float(sum(polygon_area(points, f) for f in quads)),
    }


def quiet_remesh(points, faces, vertex_count):
    """Instant Meshes prints its progress on stdout; keep it off ours."""
    sys.stdout.flush()
    saved = os.dup(1)
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    try:
        return pynanoinstantmeshes.remesh(points, faces, vertex_count, deterministic=True)
    finally:
        os.dup2(saved, 1)
        os.close(null)
        os.close(saved)


def main():
    vertex_count = int(os.environ.get("IM_VERTEX_COUNT", "1250"))
    for path in sys.argv[1:]:
        points, faces = load_obj(path)
        tri = points[faces]
        area_in = float(np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum() / 2)
        times = []
        for _ in range(3):
            t = time.perf_counter()
            out_points, out_faces = quiet_remesh(points, faces, vertex_count)
            times.append(time.perf_counter() - t)
        out = figures(np.array(out_points), np.array(out_faces).tolist())
        out["coverage"] = out.pop("quad_area") / area_in
        out["seconds"] = sorted(times)[1]
        out["faces_in"] = len(faces)
        out["scan"] = os.path.basename(path).split("-")[0]
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
