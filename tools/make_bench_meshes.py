#!/usr/bin/python3
"""Generates the meshes of two benchmark scenes (issue "Run time against error", part 4):

  data/meshes/pool_water.obj   a water surface over a pool floor (paper Fig. 12): a height field
                               z = DEPTH + sum_k a_k sin(kx x + ky y + phase_k) over the square
                               [-1, 1]^2, 120 x 120 cells, smooth analytic vertex normals (+z side
                               up). Used by data/scenes/pool.json (water: dielectric, index 1.33).
  data/meshes/bumpy_sphere.obj a noisy mirror sphere (paper Fig. 7): a UV sphere of radius 0.4 whose
                               radius is modulated by 2% with a few low-order spherical waves,
                               128 x 64 segments, smooth vertex normals from the triangle fan
                               (area weighted), outward. Used by data/scenes/bumpy_mirror.json.

Every triangle is wound counter-clockwise seen from the side its normals point to; the script
asserts that the geometric normal agrees with the vertex normals before writing. Standard library
only; the output is byte-identical from run to run.

Usage: /usr/bin/python3 tools/make_bench_meshes.py [OUT_DIR]   (default data/meshes)
"""

import math
import os
import sys

DEPTH = 0.4
WAVES = [(0.015, 14.0, 6.0, 0.3), (0.010, -8.0, 17.0, 1.1), (0.006, 25.0, -11.0, 2.0)]  # a, kx, ky, phase (m, 1/m)
POOL_CELLS = 120
SPHERE_RADIUS = 0.4
SPHERE_BUMP = 0.02  # relative
SPHERE_SEGMENTS = (128, 64)


def fmt(x):
    s = f"{x:.6f}"
    return "0.000000" if s == "-0.000000" else s


def sub(a, b): return (a[0] - b[0], a[1] - b[1], a[2] - b[2])
def cross(a, b): return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])
def dot(a, b): return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
def norm(a):
    l = math.sqrt(dot(a, a))
    return (a[0] / l, a[1] / l, a[2] / l)


def write(path, header, verts, normals, tris):
    for t in tris:
        g = cross(sub(verts[t[1]], verts[t[0]]), sub(verts[t[2]], verts[t[0]]))
        for v in t:
            assert dot(g, normals[v]) > 0.0, "winding disagrees with the vertex normals"
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(header)
        for v in verts:
            f.write("v %s %s %s\n" % tuple(fmt(c) for c in v))
        for n in normals:
            f.write("vn %s %s %s\n" % tuple(fmt(c) for c in n))
        for t in tris:
            f.write("f %d//%d %d//%d %d//%d\n" % (t[0] + 1, t[0] + 1, t[1] + 1, t[1] + 1, t[2] + 1, t[2] + 1))
    os.replace(tmp, path)


def pool(path):
    n = POOL_CELLS
    verts, normals = [], []
    for j in range(n + 1):
        for i in range(n + 1):
            x, y = -1.0 + 2.0 * i / n, -1.0 + 2.0 * j / n
            z, dzdx, dzdy = DEPTH, 0.0, 0.0
            for a, kx, ky, ph in WAVES:
                z += a * math.sin(kx * x + ky * y + ph)
                dzdx += a * kx * math.cos(kx * x + ky * y + ph)
                dzdy += a * ky * math.cos(kx * x + ky * y + ph)
            verts.append((x, y, z))
            normals.append(norm((-dzdx, -dzdy, 1.0)))
    tris = []
    for j in range(n):
        for i in range(n):
            a, b, c, d = j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i
            tris += [(a, b, c), (a, c, d)]
    write(path, "# pool water surface, tools/make_bench_meshes.py\n", verts, normals, tris)


def bumpy_sphere(path):
    nu, nv = SPHERE_SEGMENTS
    def radius(th, ph):
        return SPHERE_RADIUS * (1.0 + SPHERE_BUMP * (math.sin(3 * ph) * math.sin(2 * th) + 0.6 * math.cos(5 * th)
                                                      + 0.4 * math.sin(4 * ph + 1.0) * math.sin(th) ** 2))
    verts = []
    index = {}
    def vid(i, j):
        if j == 0: key = ("n",)
        elif j == nv: key = ("s",)
        else: key = (i % nu, j)
        if key not in index:
            th, ph = math.pi * j / nv, 2.0 * math.pi * (i % nu) / nu
            r = radius(th, ph)
            index[key] = len(verts)
            verts.append((r * math.sin(th) * math.cos(ph), r * math.sin(th) * math.sin(ph), r * math.cos(th)))
        return index[key]
    tris = []
    for j in range(nv):
        for i in range(nu):
            a, b, c, d = vid(i, j), vid(i, j + 1), vid(i + 1, j + 1), vid(i + 1, j)
            if j != 0: tris.append((a, b, d))
            if j != nv - 1: tris.append((b, c, d))
    acc = [(0.0, 0.0, 0.0)] * len(verts)
    for t in tris:
        g = cross(sub(verts[t[1]], verts[t[0]]), sub(verts[t[2]], verts[t[0]]))
        for v in t:
            acc[v] = (acc[v][0] + g[0], acc[v][1] + g[1], acc[v][2] + g[2])
    normals = [norm(a) for a in acc]
    for t in tris:  # outward: the geometric normal points away from the centre
        c = tuple(sum(verts[v][k] for v in t) / 3.0 for k in range(3))
        g = cross(sub(verts[t[1]], verts[t[0]]), sub(verts[t[2]], verts[t[0]]))
        assert dot(g, c) > 0.0, "inward triangle"
    write(path, "# bumpy mirror sphere, tools/make_bench_meshes.py\n", verts, normals, tris)


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "meshes")
    pool(os.path.join(out, "pool_water.obj"))
    bumpy_sphere(os.path.join(out, "bumpy_sphere.obj"))


if __name__ == "__main__":
    main()
