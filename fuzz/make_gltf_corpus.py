#!/usr/bin/python3
"""Writes the glTF fuzzer's seed corpus (fuzz/corpus_gltf/) and its buffer sandbox (fuzz/gltf_files/).

The repository holds no .gltf or .glb file (tests/unit/gltf_test_scene.h builds them in memory), so
the seeds are made here, from the same layouts as tests/unit/test_gltf.cpp: the flat-mirror twin
as .gltf (data-URI buffer, external buffer file) and .glb, glass with KHR_materials_ior / volume /
dispersion, spot and directional lights, a camera, normals and texture coordinates, node
hierarchies (TRS and matrix), strips and fans, byteStride, an ignored texture, and files that must
be refused with InputError (bad indices, required extensions, missing buffer, node cycles, ...).
Run it again only to change the seeds: python3 fuzz/make_gltf_corpus.py (from any directory)."""
import base64
import json
import os
import struct

here = os.path.dirname(os.path.abspath(__file__))
corpus = os.path.join(here, "corpus_gltf")
sandbox = os.path.join(here, "gltf_files")

FLOOR = ((-2.0, 0.0, 2.0), (4.0, 0.0, 0.0), (0.0, 0.0, -4.0))
MIRROR = ((-0.25, 0.5, -0.125), (0.5, 0.0, 0.0), (0.0, 0.5, 0.25))


def quad_positions(q):
    c, e1, e2 = q
    out = b""
    for k in range(4):
        p = [c[a] + (e1[a] if k in (1, 2) else 0.0) + (e2[a] if k in (2, 3) else 0.0) for a in range(3)]
        out += struct.pack("<3f", *p)
    return out


INDICES = struct.pack("<6H", 0, 1, 2, 0, 2, 3)


def quad_buffer(quads):
    return b"".join(quad_positions(q) for q in quads) + INDICES


def data_uri(b):
    return "data:application/octet-stream;base64," + base64.b64encode(b).decode()


MATERIALS = [
    {"name": "floor", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1.0], "metallicFactor": 0.0}},
    {"name": "mirror", "pbrMetallicRoughness": {"baseColorFactor": [0.95, 0.95, 0.95, 1.0], "metallicFactor": 1.0,
                                                "roughnessFactor": 0.0}},
]
LIGHT_NODE = {"translation": [0.0, 1.25, 1.5], "extensions": {"KHR_lights_punctual": {"light": 0}}}
LIGHTS = {"KHR_lights_punctual": {"lights": [{"type": "point", "intensity": 683.0, "name": "key"}]}}


def quad_gltf(quads, materials, extra_nodes, extensions, uri, extra=None):
    n = len(quads)
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": list(range(n + len(extra_nodes)))}],
        "nodes": [{"mesh": q} for q in range(n)] + extra_nodes,
        "meshes": [{"primitives": [{"attributes": {"POSITION": q}, "indices": n, "material": q}]} for q in range(n)],
        "materials": materials,
        "accessors": [{"bufferView": q, "componentType": 5126, "count": 4, "type": "VEC3"} for q in range(n)]
        + [{"bufferView": n, "componentType": 5123, "count": 6, "type": "SCALAR"}],
        "bufferViews": [{"buffer": 0, "byteOffset": 48 * q, "byteLength": 48} for q in range(n)]
        + [{"buffer": 0, "byteOffset": 48 * n, "byteLength": 12}],
        "buffers": [{"byteLength": 48 * n + 12}],
        "extensionsUsed": ["KHR_lights_punctual"],
    }
    if uri is not None:
        doc["buffers"][0]["uri"] = uri
    if extensions:
        doc["extensions"] = extensions
    if extra:
        doc.update(extra)
    return doc


def twin(uri="data", extra=None, quads=(FLOOR, MIRROR), materials=MATERIALS, nodes=(LIGHT_NODE,), lights=LIGHTS):
    u = data_uri(quad_buffer(quads)) if uri == "data" else uri
    return quad_gltf(list(quads), list(materials), list(nodes), lights, u, extra)


def glb(doc, binary):
    j = json.dumps(doc, separators=(",", ":")).encode()
    j += b" " * (-len(j) % 4)
    binary += b"\0" * (-len(binary) % 4)
    total = 12 + 8 + len(j) + 8 + len(binary)
    return b"glTF" + struct.pack("<II", 2, total) + struct.pack("<I", len(j)) + b"JSON" + j + \
        struct.pack("<I", len(binary)) + b"BIN\0" + binary


def write(name, content):
    if isinstance(content, dict):
        content = json.dumps(content, indent=1).encode()
    with open(os.path.join(corpus, name), "wb") as f:
        f.write(content)


def main():
    os.makedirs(corpus, exist_ok=True)
    os.makedirs(os.path.join(sandbox, "folder"), exist_ok=True)
    twin_bin = quad_buffer([FLOOR, MIRROR])
    # The sandbox: buffer files a fuzzed uri may name (tools/fuzz and gltf_fuzzer.cpp accept only
    # plain names there). "folder" is a directory, on purpose.
    for path, content in [("quad.bin", twin_bin), ("one_quad.bin", quad_buffer([FLOOR])), ("empty.bin", b""),
                          ("short.bin", twin_bin[:37]), ("folder/quad.bin", twin_bin)]:
        with open(os.path.join(sandbox, path), "wb") as f:
            f.write(content)

    write("twin_data_uri.gltf", twin())
    write("twin_external.gltf", twin(uri="quad.bin"))
    write("twin_short_buffer.gltf", twin(uri="short.bin"))
    write("twin_buffer_is_folder.gltf", twin(uri="folder"))  # a buffer uri naming a folder: InputError
    write("twin_missing_buffer.gltf", twin(uri="missing.bin"))
    write("twin.glb", glb(twin(uri=None), twin_bin))
    write("twin_glb_external.glb", glb(twin(uri="quad.bin"), b""))
    write("twin_glb_truncated.glb", glb(twin(uri=None), twin_bin)[:-20])

    glass = [
        {"extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}, "KHR_materials_ior": {"ior": 1.33},
                        "KHR_materials_volume": {"attenuationColor": [0.9, 0.8, 0.7], "attenuationDistance": 2.0,
                                                 "thicknessFactor": 0.1},
                        "KHR_materials_dispersion": {"dispersion": 0.5}},
         "pbrMetallicRoughness": {"roughnessFactor": 0.0}},
        {"extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}}, "pbrMetallicRoughness": {"roughnessFactor": 0.0}},
    ]
    spot_lights = {"KHR_lights_punctual": {"lights": [
        {"type": "spot", "intensity": 500.0, "color": [1.0, 0.9, 0.8], "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.6}},
        {"type": "directional", "intensity": 2.0},
        {"type": "point", "intensity": 10.0, "range": 5.0}]}}
    nodes = [
        {"translation": [0, 2, 0], "rotation": [-0.7071068, 0, 0, 0.7071068], "extensions": {"KHR_lights_punctual": {"light": 0}}},
        {"matrix": [1, 0, 0, 0, 0, 0, -1, 0, 0, 1, 0, 0, 0, 3, 0, 1], "extensions": {"KHR_lights_punctual": {"light": 1}}},
        {"scale": [2, 2, 2], "children": [5], "extensions": {"KHR_lights_punctual": {"light": 2}}},
        {"camera": 0, "translation": [0, 1, 5]},
    ]
    doc = twin(materials=glass, nodes=nodes, lights=spot_lights,
                                              extra={"cameras": [{"type": "perspective", "perspective": {
                                                  "yfov": 0.5, "aspectRatio": 2.0, "znear": 0.1, "zfar": 100}}],
                                                  "extensionsUsed": ["KHR_lights_punctual", "KHR_materials_transmission",
                                                                     "KHR_materials_ior", "KHR_materials_volume",
                                                                     "KHR_materials_dispersion"]})
    doc["scenes"][0]["nodes"].remove(5)  # the camera is node 4's child
    write("glass_spot_sun_camera.gltf", doc)
    write("glass_spot_sun_camera.glb", glb(twin(uri=None, materials=glass, nodes=nodes[:2], lights=spot_lights), twin_bin))

    # Normals, texture coordinates (an ignored texture), a strided interleaved view, a strip, a fan.
    pos = quad_positions(FLOOR)
    interleaved = b"".join(pos[12 * k:12 * k + 12] + struct.pack("<3f", 0, 1, 0) + struct.pack("<2f", k & 1, k >> 1)
                           for k in range(4))
    strip = struct.pack("<4B", 0, 1, 3, 2)
    fan = struct.pack("<4I", 0, 1, 2, 3)
    buf = interleaved + strip + fan
    doc = {
        "asset": {"version": "2.0", "generator": "make_gltf_corpus.py"},
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"children": [2], "rotation": [0, 0, 0.3826834, 0.9238795]}, LIGHT_NODE, {"mesh": 0, "translation": [0, 0.1, 0]}],
        "meshes": [{"primitives": [
            {"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3, "mode": 5, "material": 0},
            {"attributes": {"POSITION": 0}, "indices": 4, "mode": 6},
            {"attributes": {"POSITION": 0}, "mode": 4}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.5},
                       "emissiveFactor": [1, 0, 0], "alphaMode": "BLEND", "doubleSided": True}],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"magFilter": 9729, "wrapS": 10497}],
        "images": [{"uri": "data:image/png;base64,iVBORw0KGgo="}],
        "accessors": [
            {"bufferView": 0, "byteOffset": 0, "componentType": 5126, "count": 4, "type": "VEC3",
             "min": [-2, 0, -2], "max": [2, 0, 2]},
            {"bufferView": 0, "byteOffset": 12, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 0, "byteOffset": 24, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 1, "componentType": 5121, "count": 4, "type": "SCALAR"},
            {"bufferView": 2, "componentType": 5125, "count": 4, "type": "SCALAR"}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 128, "byteStride": 32, "target": 34962},
                        {"buffer": 0, "byteOffset": 128, "byteLength": 4, "target": 34963},
                        {"buffer": 0, "byteOffset": 132, "byteLength": 16}],
        "buffers": [{"byteLength": len(buf), "uri": data_uri(buf)}],
        "extensions": LIGHTS, "extensionsUsed": ["KHR_lights_punctual"],
        "animations": [], "skins": [],
    }
    write("strided_strip_fan_texture.gltf", doc)

    # Refused with InputError.
    bad = twin()
    bad["meshes"][1]["primitives"][0]["indices"] = 9
    write("err_index_accessor_out_of_range.gltf", bad)
    bad = twin()
    bad["meshes"][1]["primitives"][0]["mode"] = 1
    write("err_line_mode.gltf", bad)
    write("err_required_extension.gltf", twin(extra={"extensionsRequired": ["KHR_draco_mesh_compression"]}))
    bad = twin()
    bad["nodes"][0]["children"] = [0]
    write("err_node_cycle.gltf", bad)
    bad = twin()
    bad["accessors"][0]["sparse"] = {"count": 1, "indices": {"bufferView": 2, "componentType": 5123},
                                     "values": {"bufferView": 0}}
    write("err_sparse.gltf", bad)
    bad = twin()
    bad["accessors"][0]["count"] = 4000000000
    write("err_huge_count.gltf", bad)
    bad = twin()
    bad["bufferViews"][0]["byteOffset"] = 4294967280
    write("err_byte_offset.gltf", bad)
    nan = quad_buffer([FLOOR, MIRROR])
    nan = struct.pack("<f", float("nan")) + nan[4:]
    write("err_nan_position.gltf", twin(uri=data_uri(nan)))
    write("err_no_light.gltf", twin(lights={"KHR_lights_punctual": {"lights": []}}, nodes=()))
    write("err_not_json.gltf", b'{"asset": {"version": "2.0"}, "scenes": [')
    write("err_version_1.gltf", {"asset": {"version": "1.0"}})
    write("err_glb_bad_chunk.glb", b"glTF" + struct.pack("<III", 2, 28, 8) + b"BIN\0" + b"{}      ")


if __name__ == "__main__":
    main()
