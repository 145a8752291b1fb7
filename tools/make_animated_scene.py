#!/usr/bin/python3
"""Generates data/scenes/glass_sphere_moving.gltf and its buffer glass_sphere_moving.bin: an
animated glTF 2.0 scene for caustic-bake --frames (issue 29; docs/scene-format.md, "Animations").
With --bead, data/scenes/glass_bead_moving.gltf instead (below).

In glTF's axes (+Y up, metres):
  * "Floor": a diffuse 4 m x 4 m quad at y = 0 (albedo 0.8), with TEXCOORD_0 (lightmaps);
  * "Sphere": a glass UV sphere (KHR_materials_transmission, ior 1.5; 32 segments x 16 rings,
    smooth normals) of radius 0.35 whose centre moves from x = -0.6 to x = +0.6 at height 0.75
    over 2 s (LINEAR translation, keys at 0 and 2 s) while it turns about -Z as a ball of that
    radius rolling that far would (LINEAR rotation: 5 keys 0.857 rad apart, interpolated by slerp);
  * "Light": a point light of 6830 cd (10 W/sr) at (0, 3, 0);
  * "Camera": a perspective camera in front of and above the floor, looking at its centre.
At 24 frames per second (caustic-bake's default --fps) frames 0 to 48 cover the motion; the
caustic under the sphere follows it across the floor.

--bead: the scene of the incremental re-bake (issue 29 item 2: a small object moving under
static specular ones): the same floor, light and camera; "Sphere", the glass sphere above, held
still at x = -0.5; "Bead", a glass bead of radius 0.1 (the same UV sphere scaled) rolling along
+Z from z = -0.6 to z = +0.6 at x = 0.55, 0.1 above the floor, over 2 s (it carries 4.8% of the
beam power at frame 1).

Usage: /usr/bin/python3 tools/make_animated_scene.py [--bead] [OUT.gltf]
       (default data/scenes/glass_sphere_moving.gltf, or glass_bead_moving.gltf with --bead)
Standard library only; the output is byte-identical from run to run.
"""

import json
import math
import os
import struct
import sys

RADIUS = 0.35
HEIGHT = 0.75
SEGMENTS = 32
RINGS = 16
X_START, X_END = -0.6, 0.6
DURATION = 2.0
ROTATION_KEYS = 5


def sphere():
    """Positions, normals and triangle indices of a UV sphere about the origin, wound
    counter-clockwise seen from outside (glTF's front faces)."""
    positions, normals, indices = [], [], []
    for r in range(RINGS + 1):
        theta = math.pi * r / RINGS  # from +Y (0) to -Y (pi)
        for s in range(SEGMENTS + 1):
            phi = 2.0 * math.pi * s / SEGMENTS
            n = (math.sin(theta) * math.cos(phi), math.cos(theta), -math.sin(theta) * math.sin(phi))
            normals.append(n)
            positions.append(tuple(RADIUS * c for c in n))
    row = SEGMENTS + 1
    for r in range(RINGS):
        for s in range(SEGMENTS):
            a, b = r * row + s, r * row + s + 1
            c, d = (r + 1) * row + s, (r + 1) * row + s + 1
            if r != 0:
                indices += [a, c, b]
            if r != RINGS - 1:
                indices += [b, c, d]
    # Every triangle faces outwards: (v1 - v0) x (v2 - v0) along the position of its centroid.
    for t in range(0, len(indices), 3):
        p0, p1, p2 = (positions[i] for i in indices[t:t + 3])
        e1 = [p1[k] - p0[k] for k in range(3)]
        e2 = [p2[k] - p0[k] for k in range(3)]
        n = (e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0])
        centroid = [(p0[k] + p1[k] + p2[k]) / 3.0 for k in range(3)]
        assert sum(n[k] * centroid[k] for k in range(3)) > 0.0, "a sphere triangle faces inwards"
    return positions, normals, indices


class Buffer:
    """The binary buffer, its views and accessors, each view 4-byte aligned."""

    def __init__(self):
        self.data = bytearray()
        self.views, self.accessors = [], []

    def add(self, fmt, values, accessor_type, component_type, with_bounds=False, target=None):
        while len(self.data) % 4:
            self.data += b"\0"
        start = len(self.data)
        for v in values:
            self.data += struct.pack("<" + fmt, *(v if isinstance(v, (tuple, list)) else (v,)))
        view = {"buffer": 0, "byteOffset": start, "byteLength": len(self.data) - start}
        if target:
            view["target"] = target
        self.views.append(view)
        accessor = {"bufferView": len(self.views) - 1, "componentType": component_type, "count": len(values),
                    "type": accessor_type}
        if with_bounds:  # POSITION and sampler inputs must give min and max (glTF 2.0 spec 3.7.2.1, 3.11)
            values = [v if isinstance(v, (tuple, list)) else (v,) for v in values]
            width = len(values[0])
            accessor["min"] = [min(struct.unpack("<f", struct.pack("<f", v[k]))[0] for v in values) for k in range(width)]
            accessor["max"] = [max(struct.unpack("<f", struct.pack("<f", v[k]))[0] for v in values) for k in range(width)]
        self.accessors.append(accessor)
        return len(self.accessors) - 1


FLOAT, USHORT = 5126, 5123
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


BEAD_RADIUS = 0.1
BEAD_X, BEAD_HEIGHT = 0.55, 0.2
SPHERE_STILL_X = -0.5


def main():
    args = sys.argv[1:]
    bead = "--bead" in args
    args = [a for a in args if a != "--bead"]
    default = "glass_bead_moving.gltf" if bead else "glass_sphere_moving.gltf"
    out = args[0] if args else os.path.join(os.path.dirname(__file__), "..", "data", "scenes", default)
    bin_name = os.path.splitext(os.path.basename(out))[0] + ".bin"
    buf = Buffer()

    floor_pos = [(-2.0, 0.0, 2.0), (2.0, 0.0, 2.0), (2.0, 0.0, -2.0), (-2.0, 0.0, -2.0)]
    floor_acc = {
        "POSITION": buf.add("3f", floor_pos, "VEC3", FLOAT, True, ARRAY_BUFFER),
        "NORMAL": buf.add("3f", [(0.0, 1.0, 0.0)] * 4, "VEC3", FLOAT, False, ARRAY_BUFFER),
        "TEXCOORD_0": buf.add("2f", [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)], "VEC2", FLOAT, False, ARRAY_BUFFER),
    }
    floor_idx = buf.add("H", [0, 1, 2, 0, 2, 3], "SCALAR", USHORT, False, ELEMENT_ARRAY_BUFFER)

    positions, normals, indices = sphere()
    sphere_acc = {
        "POSITION": buf.add("3f", positions, "VEC3", FLOAT, True, ARRAY_BUFFER),
        "NORMAL": buf.add("3f", normals, "VEC3", FLOAT, False, ARRAY_BUFFER),
    }
    sphere_idx = buf.add("H", indices, "SCALAR", USHORT, False, ELEMENT_ARRAY_BUFFER)

    # Translation: two keys, linear. Rotation about -Z by the rolling angle distance / radius.
    times_t = buf.add("f", [0.0, DURATION], "SCALAR", FLOAT, True)
    translations = buf.add("3f", [(X_START, HEIGHT, 0.0), (X_END, HEIGHT, 0.0)], "VEC3", FLOAT)
    angle = (X_END - X_START) / RADIUS
    key_times = [DURATION * k / (ROTATION_KEYS - 1) for k in range(ROTATION_KEYS)]
    quats = []
    for k in range(ROTATION_KEYS):
        half = 0.5 * angle * k / (ROTATION_KEYS - 1)
        quats.append((0.0, 0.0, -math.sin(half), math.cos(half)))
    times_r = buf.add("f", key_times, "SCALAR", FLOAT, True)
    rotations = buf.add("4f", quats, "VEC4", FLOAT)

    # The camera: at (0, 3.0, 4.2), looking at the floor's centre (its -Z towards it, +Y up).
    eye = (0.0, 3.0, 4.2)
    pitch = math.atan2(eye[1], eye[2])  # rotation about +X that turns -Z towards the centre
    camera_rotation = [-math.sin(0.5 * pitch), 0.0, 0.0, math.cos(0.5 * pitch)]

    nodes = [
        {"name": "Floor", "mesh": 0},
        {"name": "Sphere", "mesh": 1, "translation": [X_START, HEIGHT, 0.0]},
        {"name": "Light", "translation": [0.0, 3.0, 0.0], "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {"name": "Camera", "camera": 0, "translation": list(eye), "rotation": camera_rotation},
    ]
    animation = {
        "name": "Glide",
        "channels": [
            {"sampler": 0, "target": {"node": 1, "path": "translation"}},
            {"sampler": 1, "target": {"node": 1, "path": "rotation"}},
        ],
        "samplers": [
            {"input": times_t, "output": translations, "interpolation": "LINEAR"},
            {"input": times_r, "output": rotations, "interpolation": "LINEAR"},
        ],
    }
    if bead:
        # The sphere still; the bead (the same mesh, scaled) rolls along +Z, turning about +X.
        nodes[1] = {"name": "Sphere", "mesh": 1, "translation": [SPHERE_STILL_X, HEIGHT, 0.0]}
        nodes.append({"name": "Bead", "mesh": 1, "translation": [BEAD_X, BEAD_HEIGHT, X_START],
                      "scale": [BEAD_RADIUS / RADIUS] * 3})
        bead_t = buf.add("3f", [(BEAD_X, BEAD_HEIGHT, X_START), (BEAD_X, BEAD_HEIGHT, X_END)], "VEC3", FLOAT)
        bead_angle = (X_END - X_START) / BEAD_RADIUS
        bead_q = []
        for k in range(ROTATION_KEYS):
            half = 0.5 * bead_angle * k / (ROTATION_KEYS - 1) / 4.0  # a quarter turn per key at most (slerp)
            bead_q.append((math.sin(half), 0.0, 0.0, math.cos(half)))
        bead_r = buf.add("4f", bead_q, "VEC4", FLOAT)
        animation = {
            "name": "Roll",
            "channels": [
                {"sampler": 0, "target": {"node": 4, "path": "translation"}},
                {"sampler": 1, "target": {"node": 4, "path": "rotation"}},
            ],
            "samplers": [
                {"input": times_t, "output": bead_t, "interpolation": "LINEAR"},
                {"input": times_r, "output": bead_r, "interpolation": "LINEAR"},
            ],
        }

    gltf = {
        "asset": {"version": "2.0", "generator": "tools/make_animated_scene.py" + (" --bead" if bead else "")},
        "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_transmission", "KHR_materials_ior"],
        "scene": 0,
        "scenes": [{"nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": [
            {"name": "Floor", "primitives": [{"attributes": floor_acc, "indices": floor_idx, "material": 0}]},
            {"name": "Sphere", "primitives": [{"attributes": sphere_acc, "indices": sphere_idx, "material": 1}]},
        ],
        "materials": [
            {"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0,
                                                       "roughnessFactor": 1.0}},
            {"name": "glass", "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0,
                                                       "roughnessFactor": 0.0},
             "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}, "KHR_materials_ior": {"ior": 1.5}}},
        ],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.6, "aspectRatio": 4.0 / 3.0, "znear": 0.05}}],
        "animations": [animation],
        "extensions": {"KHR_lights_punctual": {"lights": [{"name": "key", "type": "point", "intensity": 6830.0}]}},
        "accessors": buf.accessors,
        "bufferViews": buf.views,
        "buffers": [{"uri": bin_name, "byteLength": len(buf.data)}],
    }
    with open(out, "w") as f:
        json.dump(gltf, f, indent=1)
        f.write("\n")
    with open(os.path.join(os.path.dirname(out), bin_name), "wb") as f:
        f.write(bytes(buf.data))


if __name__ == "__main__":
    main()
