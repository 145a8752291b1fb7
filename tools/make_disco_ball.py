#!/usr/bin/python3
"""Generates data/meshes/disco_ball.obj, the faceted mirror ball of the paper's Fig. 9
("Disco era memories"; data/scenes/disco_fog.json).

A UV sphere of radius 1 centred at the origin, cut into RINGS bands of latitude and SEGMENTS
facets of longitude; every facet is a flat quad (two triangles sharing the quad's plane: the
four corners of a latitude-longitude cell are coplanar on a sphere) with no vertex normals, so it
reflects as a small flat mirror and the light beams fan out in discrete spots. The poles are
triangle fans. Counter-clockwise seen from outside (outward geometric normals); the script
checks that before writing. Scale and place it with the shape's transform.

Usage: /usr/bin/python3 tools/make_disco_ball.py [OUT.obj]   (default data/meshes/disco_ball.obj)
Standard library only; the output is byte-identical from run to run.
"""

import math
import os
import sys

RINGS = 12
SEGMENTS = 24


def fmt(x):
    s = f"{x:.6f}"
    return "0.000000" if s == "-0.000000" else s


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "data", "meshes", "disco_ball.obj")
    verts = [(0.0, 0.0, 1.0)]
    for r in range(1, RINGS):
        theta = math.pi * r / RINGS
        for s in range(SEGMENTS):
            phi = 2.0 * math.pi * s / SEGMENTS
            verts.append((math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)))
    verts.append((0.0, 0.0, -1.0))
    south = len(verts) - 1

    def ring(r, s):  # vertex index of ring r (1..RINGS-1), segment s
        return 1 + (r - 1) * SEGMENTS + s % SEGMENTS

    tris = []
    for s in range(SEGMENTS):
        tris.append((0, ring(1, s), ring(1, s + 1)))
    for r in range(1, RINGS - 1):
        for s in range(SEGMENTS):
            a, b, c, d = ring(r, s), ring(r + 1, s), ring(r + 1, s + 1), ring(r, s + 1)
            tris.append((a, b, c))
            tris.append((a, c, d))
    for s in range(SEGMENTS):
        tris.append((ring(RINGS - 1, s), south, ring(RINGS - 1, s + 1)))
    for t in tris:  # outward winding
        p = [verts[i] for i in t]
        e1 = [p[1][k] - p[0][k] for k in range(3)]
        e2 = [p[2][k] - p[0][k] for k in range(3)]
        n = (e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0])
        c = [sum(q[k] for q in p) / 3.0 for k in range(3)]
        assert sum(n[k] * c[k] for k in range(3)) > 0.0, t
    with open(out, "w") as f:
        f.write(f"# disco ball: {RINGS} x {SEGMENTS} flat facets, radius 1 (tools/make_disco_ball.py)\n")
        for v in verts:
            f.write("v " + " ".join(fmt(x) for x in v) + "\n")
        for t in tris:
            f.write("f " + " ".join(str(i + 1) for i in t) + "\n")


if __name__ == "__main__":
    main()
