#!/usr/bin/python3
"""Generates data/media/smoke.vdb, the non-uniform smoke of data/scenes/smoke_glass.json (the
seed paper's Fig. 11 left: "non-uniform smoke with sampled attenuation").

A float grid named "density" (fog volume, voxel 0.06 scene units, world = index * 0.06) over
x, y in [-1.5, 1.5], z in [0, 2]: a sum of five Gaussian puffs with a layered ripple, in [0, ~1.2];
voxels below 0.02 are left inactive (background 0), so the file stays small. Deterministic.

Usage: /usr/bin/python3 tools/make_smoke.py [OUT.vdb]   (default data/media/smoke.vdb)
Needs Debian's python3-openvdb (/usr/bin/python3) and python3-numpy.
"""

import math
import os
import sys

import numpy as np
import pyopenvdb as vdb

VOXEL = 0.06
PUFFS = [  # centre (x, y, z), radius, peak density
    ((-0.6, 0.2, 0.9), 0.55, 1.0),
    ((0.5, -0.3, 1.2), 0.6, 0.8),
    ((0.1, 0.6, 0.5), 0.45, 0.9),
    ((0.7, 0.7, 1.5), 0.4, 0.6),
    ((-0.4, -0.7, 1.5), 0.5, 0.7),
]


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "data", "media", "smoke.vdb")
    i = np.arange(int(-1.5 / VOXEL), int(1.5 / VOXEL) + 1)
    k = np.arange(0, int(2.0 / VOXEL) + 1)
    x, y, z = np.meshgrid(i * VOXEL, i * VOXEL, k * VOXEL, indexing="ij")
    rho = np.zeros_like(x)
    for (cx, cy, cz), r, peak in PUFFS:
        rho += peak * np.exp(-((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2) / (r * r))
    rho *= 1.0 + 0.25 * np.sin(7.0 * z + 3.0 * x) * np.cos(5.0 * y)
    rho = np.where(rho >= 0.02, rho, 0.0).astype(np.float32)
    grid = vdb.FloatGrid(0.0)
    grid.copyFromArray(rho, ijk=(int(i[0]), int(i[0]), 0), tolerance=0.0)
    grid.transform = vdb.createLinearTransform(voxelSize=VOXEL)
    grid.name = "density"
    grid.gridClass = vdb.GridClass.FOG_VOLUME
    vdb.write(out, grids=[grid])
    print("wrote %s: %d active voxels, max %.3f" % (out, grid.activeVoxelCount(), float(rho.max())))


if __name__ == "__main__":
    main()
