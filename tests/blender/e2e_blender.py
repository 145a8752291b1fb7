# Stages of tests/blender/blender_end_to_end.sh that run inside Blender (blender -b --python THIS
# -- STAGE ...), and one that runs on the system Python (lightmap). Each check prints "PASS name"
# or "FAIL name: why"; a stage exits with 1 when any of its checks failed.
#
#   scene OUT [SEGMENTS]
#                       the test scene (a 1.2 m floor with UVs, a glass sphere, an off-axis point
#                       light), saved as OUT/scene.blend and exported with Blender's glTF exporter
#                       as OUT/scene_1.gltf and, with the light's power doubled, OUT/scene_2.gltf
#   lightmap VDB GLTF OUT.exr
#                       (system Python) a lightmap in caustic-bake's format, made here from the
#                       grids (the texel-centre world positions found through the glTF's own UVs)
#   install VDB         (with SCENE.blend open) install the add-on as Preferences > Add-ons does,
#                       enable it, run File > Import > Caustics VDB on VDB, disable it
#   button OUT          (opens OUT/scene.blend) the add-on's bake button: cancel, progress, import,
#                       bake again in place, stale after a change; a Z-up export's bake flagged
#   sequence_scene OUT  (opens OUT/scene.blend) the sphere animated (frames 1-3), exported with its
#                       animation as OUT/anim.gltf, saved as OUT/anim.blend
#   sequence OUT OUT/anim.####.vdb
#                       render OUT/imp_seq.blend (the bake's sequence imported) at frames 1 and 3
#                       and compare with each frame's grid; the caustic moved with the sphere
#   picture IMPORTED.blend OUT.png
#                       the picture of docs/blender.md (320x240, 256 samples)
#   check OUT CASE=IMPORTED.blend:BAKE.vdb ...
#                       render the floor of every imported scene from above and compare with the
#                       grids; check the scale against Cycles' own point light; check the volume
#                       alignment (Cycles and Geometry Nodes) on a synthetic grid
#
# Environment: CAUSTIC_VDB_ADDON (the add-on file; default tools/blender/caustic_vdb.py).
import importlib.util
import json
import math
import os
import struct
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ADDON = os.environ.get("CAUSTIC_VDB_ADDON") or os.path.join(HERE, "..", "..", "tools", "blender", "caustic_vdb.py")

# The scene, in Blender's units (metres, Z up).
FLOOR_SIZE = 1.2
ALBEDO = 0.8
SPHERE_CENTRE = (0.0, 0.0, 0.55)
SPHERE_RADIUS = 0.3
LIGHT_POSITION = (0.3, 0.2, 2.0)
LIGHT_POWER = 100.0  # W (Blender): I = P / (4 pi) W/sr after the glTF round trip
# The camera: orthographic, straight down, centred on the origin.
WIDTH, HEIGHT = 160, 120
ORTHO_SCALE = 0.96            # metres across the width: 6 mm pixels
PIXEL = ORTHO_SCALE / WIDTH
SUPERSAMPLE = 4               # per pixel edge, for the predicted box averages
TOLERANCE_PX = 2.0            # centroid and peak
TOLERANCE_SUM = 0.03          # rendered / predicted caustic power in the image
TOLERANCE_RATIO = 0.01        # doubled light / light

failures = 0


def report(ok, name, why=""):
    global failures
    if ok:
        print("PASS %s%s" % (name, (": " + why) if why else ""))
    else:
        failures += 1
        print("FAIL %s: %s" % (name, why))
    sys.stdout.flush()


def load_addon():
    spec = importlib.util.spec_from_file_location("caustic_vdb", ADDON)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# ---------------------------------------------------------------------------------------------
# scene

def stage_scene(out, segments=64):
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_plane_add(size=FLOOR_SIZE)
    floor = bpy.context.object
    floor.name = floor.data.name = "Floor"
    mat = bpy.data.materials.new("floor")
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (ALBEDO, ALBEDO, ALBEDO, 1.0)
    bsdf.inputs["Roughness"].default_value = 1.0
    bsdf.inputs["Specular"].default_value = 0.0
    floor.data.materials.append(mat)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=segments // 2, radius=SPHERE_RADIUS,
                                         location=SPHERE_CENTRE)
    sphere = bpy.context.object
    sphere.name = sphere.data.name = "Sphere"
    bpy.ops.object.shade_smooth()
    glass = bpy.data.materials.new("glass")
    glass.use_nodes = True
    bsdf = glass.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (1.0, 1.0, 1.0, 1.0)
    bsdf.inputs["Transmission"].default_value = 1.0
    bsdf.inputs["IOR"].default_value = 1.5
    bsdf.inputs["Roughness"].default_value = 0.0
    sphere.data.materials.append(glass)
    light = bpy.data.lights.new("Key", 'POINT')
    light.energy = LIGHT_POWER
    light.shadow_soft_size = 0.0
    key = bpy.data.objects.new("Key", light)
    key.location = LIGHT_POSITION
    scene.collection.objects.link(key)
    # KHR_lights_punctual needs export_lights; KHR_materials_transmission and _ior come from the
    # Principled BSDF's Transmission and IOR by themselves.
    for index, factor in ((1, 1.0), (2, 2.0)):
        light.energy = LIGHT_POWER * factor
        bpy.ops.export_scene.gltf(filepath=os.path.join(out, "scene_%d.gltf" % index), export_format='GLTF_SEPARATE',
                                  export_lights=True, export_yup=True, export_apply=True, export_cameras=False)
    light.energy = LIGHT_POWER
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "scene.blend"))
    doc = json.load(open(os.path.join(out, "scene_1.gltf")))
    lights = doc.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    used = doc.get("extensionsUsed", [])
    report(len(lights) == 1 and abs(lights[0]["intensity"] - LIGHT_POWER / (4 * math.pi) * 683) < 1e-3 * LIGHT_POWER,
           "glTF export: one point light of P/(4 pi)*683 cd", "lights %s" % lights)
    report("KHR_materials_transmission" in used, "glTF export: KHR_materials_transmission", "extensionsUsed %s" % used)


# ---------------------------------------------------------------------------------------------
# lightmap (system Python: pyopenvdb and numpy, no bpy)

def _gltf_primitive(path, mesh_name, primitive=0):
    """World positions (Z up, as caustic-bake converts them), UVs and triangles of one primitive."""
    doc = json.load(open(path))
    folder = os.path.dirname(path)
    buffers = [open(os.path.join(folder, b["uri"]), "rb").read() for b in doc["buffers"]]

    def accessor(i):
        a = doc["accessors"][i]
        view = doc["bufferViews"][a["bufferView"]]
        comps = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[a["type"]]
        dtype = {5126: "<f4", 5125: "<u4", 5123: "<u2", 5121: "u1"}[a["componentType"]]
        start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
        data = np.frombuffer(buffers[view["buffer"]], dtype=dtype, count=a["count"] * comps, offset=start)
        return data.reshape(a["count"], comps) if comps > 1 else data

    mesh_index = next(i for i, m in enumerate(doc["meshes"]) if m["name"] == mesh_name)
    node = next(n for n in doc["nodes"] if n.get("mesh") == mesh_index)
    if any(k in node for k in ("matrix", "rotation", "scale")):
        raise SystemExit("lightmap: the test's floor node has only a translation")
    t = np.array(node.get("translation", [0, 0, 0]), dtype=np.float64)
    prim = doc["meshes"][mesh_index]["primitives"][primitive]
    p = accessor(prim["attributes"]["POSITION"]).astype(np.float64) + t
    world = np.stack([p[:, 0], -p[:, 2], p[:, 1]], axis=1)  # (x, y, z)_gltf -> (x, -z, y)
    uv = accessor(prim["attributes"]["TEXCOORD_0"]).astype(np.float64)
    tris = accessor(prim["indices"]).astype(np.int64).reshape(-1, 3)
    return world, uv, tris


def floor_irradiance(vdb_path, points):
    """E = max(0, -F.z) (W/m^2) and E per band at world points on an upward-facing floor: the
    test's own trilinear lookup, independent of the add-on's, written from docs/grid-format.md
    alone: voxel (i, j, k) is centred at (i h, j h, k h), h = caustic_voxel_size;
    E_rgb = fluence_rgb * E / fluence."""
    import pyopenvdb as vdb
    h = float(vdb.readMetadata(vdb_path)["caustic_voxel_size"])
    q = np.asarray(points, dtype=np.float64) / h
    i0 = np.floor(q).astype(np.int64)
    f = q - i0
    lo = i0.min(axis=0)
    shape = tuple(int(v) for v in (i0.max(axis=0) - lo + 2))
    values = {}
    for name in ("flux", "fluence", "fluence_rgb"):
        grid = vdb.read(vdb_path, name)
        dense = np.zeros(shape + ((3,) if name != "fluence" else ()), dtype=np.float32)
        grid.copyToArray(dense, ijk=tuple(int(v) for v in lo))
        acc = 0.0
        for corner in np.ndindex(2, 2, 2):
            w = np.prod(np.where(np.array(corner) == 1, f, 1.0 - f), axis=1)
            k = i0 - lo + np.array(corner)
            v = dense[k[:, 0], k[:, 1], k[:, 2]].astype(np.float64)
            acc = acc + (v * w[:, None] if v.ndim == 2 else v * w)
        values[name] = acc
    e = np.maximum(0.0, -values["flux"][:, 2])
    phi = values["fluence"]
    rgb = np.where(phi[:, None] > 1e-30, values["fluence_rgb"] * (e / np.where(phi > 1e-30, phi, 1.0))[:, None], 0.0)
    return e, rgb


def stage_lightmap(vdb_path, gltf_path, exr_path, resolution=256, s=2):
    world, uv, tris = _gltf_primitive(gltf_path, "Floor")
    n = resolution
    # sub-sample centres of every texel, in glTF UVs: u to the right, v down, file row 0 = v in [0, 1/n]
    sub = (np.arange(n * s) + 0.5) / (n * s)
    U, V = np.meshgrid(sub, sub)  # V along rows
    q = np.stack([U.ravel(), V.ravel()], axis=1)
    points = np.zeros((len(q), 3))
    normals = np.zeros((len(q), 3))
    found = np.zeros(len(q), dtype=bool)
    for a, b, c in tris:
        e1, e2 = uv[b] - uv[a], uv[c] - uv[a]
        det = e1[0] * e2[1] - e1[1] * e2[0]
        d = q - uv[a]
        l1 = (d[:, 0] * e2[1] - d[:, 1] * e2[0]) / det
        l2 = (e1[0] * d[:, 1] - e1[1] * d[:, 0]) / det
        inside = (l1 >= -1e-9) & (l2 >= -1e-9) & (l1 + l2 <= 1 + 1e-9) & ~found
        points[inside] = world[a] + l1[inside, None] * (world[b] - world[a]) + l2[inside, None] * (world[c] - world[a])
        nrm = np.cross(world[b] - world[a], world[c] - world[a])
        normals[inside] = nrm / np.linalg.norm(nrm)
        found |= inside
    if not np.allclose(normals[found], [0.0, 0.0, 1.0]):
        raise SystemExit("lightmap: the test's floor faces +z")
    e, rgb = floor_irradiance(vdb_path, points)
    rgb[~found] = 0.0
    texels = rgb.reshape(n, s, n, s, 3).mean(axis=(1, 3)).astype(np.float32)  # row = v
    write_exr(exr_path, texels, {"caustic_receiver": "Floor/0", "caustic_unit_irradiance": "W/m2"})
    print("lightmap: %s, %dx%d, peak %.4g W/m^2" % (exr_path, n, n, float(texels.max())))


def write_exr(path, rgb, attributes):
    """A scanline OpenEXR file, no compression, FLOAT channels B, G, R; rgb[0] is the top row."""
    height, width, _ = rgb.shape

    def attr(name, kind, data):
        return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(data)) + data

    chlist = b"".join(c.encode() + b"\0" + struct.pack("<iB3xii", 2, 0, 1, 1) for c in "BGR") + b"\0"
    header = b"\x76\x2f\x31\x01" + struct.pack("<i", 2)
    header += attr("channels", "chlist", chlist)
    header += attr("compression", "compression", b"\0")
    header += attr("dataWindow", "box2i", struct.pack("<4i", 0, 0, width - 1, height - 1))
    header += attr("displayWindow", "box2i", struct.pack("<4i", 0, 0, width - 1, height - 1))
    header += attr("lineOrder", "lineOrder", b"\0")
    header += attr("pixelAspectRatio", "float", struct.pack("<f", 1.0))
    header += attr("screenWindowCenter", "v2f", struct.pack("<2f", 0.0, 0.0))
    header += attr("screenWindowWidth", "float", struct.pack("<f", 1.0))
    for key, value in attributes.items():
        header += attr(key, "string", value.encode())
    header += b"\0"
    line = 8 + width * 12
    first = len(header) + 8 * height
    table = struct.pack("<%dQ" % height, *[first + y * line for y in range(height)])
    body = b"".join(struct.pack("<ii", y, width * 12) + rgb[y, :, 2].astype("<f4").tobytes()
                    + rgb[y, :, 1].astype("<f4").tobytes() + rgb[y, :, 0].astype("<f4").tobytes()
                    for y in range(height))
    with open(path, "wb") as f:
        f.write(header + table + body)


# ---------------------------------------------------------------------------------------------
# check (inside Blender)

def setup_render(scene, width, height, samples, bounces):
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False  # Debian's Blender has no OpenImageDenoise
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.max_bounces = bounces
    scene.cycles.pixel_filter_type = 'BOX'
    scene.cycles.filter_width = 1.0
    scene.cycles.seed = 0
    scene.render.threads_mode = 'FIXED'
    scene.render.threads = 2
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = '32'
    scene.view_settings.view_transform = 'Standard'
    import bpy
    world = bpy.data.worlds.new("black")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    scene.world = world


def top_camera(scene, centre, ortho_scale, z=5.0):
    import bpy
    data = bpy.data.cameras.new("TestCamera")
    data.type = 'ORTHO'
    data.ortho_scale = ortho_scale
    data.clip_end = 100.0
    cam = bpy.data.objects.new("TestCamera", data)
    scene.collection.objects.link(cam)
    cam.location = (centre[0], centre[1], z)
    cam.rotation_euler = (0.0, 0.0, 0.0)
    scene.camera = cam
    return cam


def render_red(scene, path):
    """Render a still to EXR and return its red channel, row 0 at the bottom (Blender's order)."""
    import bpy
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(path)
    w, h = image.size
    a = np.array(image.pixels[:], dtype=np.float64).reshape(h, w, 4)[:, :, 0].copy()
    bpy.data.images.remove(image)
    return a


def pixel_world(width, height, pixel, centre=(0.0, 0.0), sub=1):
    """World x, y of (sub-)pixel centres, arrays (height*sub, width*sub), row 0 at the bottom."""
    xs = centre[0] + (np.arange(width * sub) + 0.5) / sub * pixel - width * pixel / 2
    ys = centre[1] + (np.arange(height * sub) + 0.5) / sub * pixel - height * pixel / 2
    return np.meshgrid(xs, ys)


def centroid_px(a):
    rows, cols = np.indices(a.shape)
    w = a.sum()
    return np.array([(a * cols).sum() / w, (a * rows).sum() / w])


def peak_px(a):
    r, c = np.unravel_index(np.argmax(a), a.shape)
    return np.array([c, r], dtype=np.float64)


def predicted_caustic(vdb_path):
    """Box averages over the test camera's pixels of L = albedo E / pi on the floor (z = 0, n = +z)."""
    X, Y = pixel_world(WIDTH, HEIGHT, PIXEL, sub=SUPERSAMPLE)
    inside = (np.abs(X) <= FLOOR_SIZE / 2) & (np.abs(Y) <= FLOOR_SIZE / 2)
    pts = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
    e, rgb = floor_irradiance(vdb_path, pts)
    L = ALBEDO * rgb[:, 0].reshape(X.shape) / math.pi * inside
    return L.reshape(HEIGHT, SUPERSAMPLE, WIDTH, SUPERSAMPLE).mean(axis=(1, 3))


def render_caustic(scene_path, out_path, frame=None):
    """The imported scene's floor from above: only the caustic emission (no lights, no bounces;
    the sphere hidden so that the camera sees the floor under it); at the scene's frame, or at
    `frame`."""
    import bpy
    bpy.ops.wm.open_mainfile(filepath=scene_path)
    scene = bpy.context.scene
    if frame is not None:
        scene.frame_set(frame)
    setup_render(scene, WIDTH, HEIGHT, samples=16, bounces=0)
    for obj in scene.objects:
        if obj.type in ('LIGHT', 'VOLUME') or obj.name == "Sphere":
            obj.hide_render = True
    top_camera(scene, (0.0, 0.0), ORTHO_SCALE)
    return render_red(scene, out_path)


def check_caustic(name, rendered, predicted, peak_tolerance=TOLERANCE_PX):
    c_r, c_p = centroid_px(rendered), centroid_px(predicted)
    p_r, p_p = peak_px(rendered), peak_px(predicted)
    d_c = float(np.linalg.norm(c_r - c_p))
    d_p = float(np.linalg.norm(p_r - p_p))
    report(d_c <= TOLERANCE_PX, "%s: caustic centroid where the grid puts it" % name,
           "rendered (%.2f, %.2f) px, grid (%.2f, %.2f) px, %.2f px apart (tolerance %.1f)"
           % (c_r[0], c_r[1], c_p[0], c_p[1], d_c, TOLERANCE_PX))
    report(d_p <= peak_tolerance, "%s: caustic peak where the grid puts it" % name,
           "rendered (%d, %d) px, grid (%d, %d) px, %.2f px apart (tolerance %.1f); peak radiance %.4g rendered, %.4g grid"
           % (p_r[0], p_r[1], p_p[0], p_p[1], d_p, peak_tolerance, rendered.max(), predicted.max()))
    ratio = rendered.sum() / predicted.sum()
    report(abs(ratio - 1.0) <= TOLERANCE_SUM, "%s: caustic brightness L = albedo E / pi" % name,
           "rendered / grid power in the image %.4f (tolerance %.2f)" % (ratio, TOLERANCE_SUM))
    return rendered.sum()


def check_scale(out, scene_path, gltf_path):
    """Cycles' own point light on the floor against I cos(theta) / r^2 * albedo / pi with the I that
    caustic-bake reads from the exported glTF (candela / 683): the factor the add-on assumes is 1."""
    import bpy
    bpy.ops.wm.open_mainfile(filepath=scene_path)
    scene = bpy.context.scene
    setup_render(scene, 48, 48, samples=16, bounces=0)
    bpy.data.objects["Sphere"].hide_render = True
    top_camera(scene, (0.0, 0.0), 0.96)
    a = render_red(scene, os.path.join(out, "direct.exr"))
    doc = json.load(open(gltf_path))
    intensity = doc["extensions"]["KHR_lights_punctual"]["lights"][0]["intensity"] / 683.0
    X, Y = pixel_world(48, 48, 0.96 / 48, sub=SUPERSAMPLE)
    dx, dy, dz = X - LIGHT_POSITION[0], Y - LIGHT_POSITION[1], -LIGHT_POSITION[2]
    r2 = dx * dx + dy * dy + dz * dz
    pred = ALBEDO / math.pi * intensity * (LIGHT_POSITION[2] / np.sqrt(r2)) / r2
    pred = pred.reshape(48, SUPERSAMPLE, 48, SUPERSAMPLE).mean(axis=(1, 3))
    ratio = a / pred
    report(abs(ratio.mean() - 1.0) <= 0.01 and ratio.std() <= 0.01,
           "scale: Cycles' point light against the glTF intensity (cd / 683) the baker uses",
           "rendered / (I cos / r^2 * albedo / pi): mean %.4f, min %.4f, max %.4f (tolerance 0.01)"
           % (ratio.mean(), ratio.min(), ratio.max()))


def check_volume(cv, out):
    """A synthetic, lopsided blob on a 5 cm grid: the imported volume's rendered fluence centroid
    (Cycles, orthographic from above and from the front) and Geometry Nodes' Volume to Mesh of it
    against OpenVDB's own voxel centres and its own mesher (pyopenvdb convertToQuads)."""
    import bpy
    import pyopenvdb as vdb
    h = 0.05
    path = os.path.join(out, "blob.vdb")
    grids = []
    for cls, name in ((vdb.FloatGrid, "fluence"), (vdb.Vec3SGrid, "fluence_rgb"), (vdb.Vec3SGrid, "flux")):
        g = cls()
        g.name = name
        g.transform = vdb.createLinearTransform(voxelSize=h)
        grids.append(g)
    acc = [g.getAccessor() for g in grids]
    c = np.array([4.3, -2.6, 6.8])
    for i in range(-4, 14):
        for j in range(-12, 8):
            for k in range(0, 14):
                d = (np.array([i, j, k]) - c) / np.array([1.6, 2.4, 1.2])
                v = 100.0 * math.exp(-0.5 * float(d @ d)) * (1.0 + 0.3 * math.tanh(i - c[0]))
                if v > 1e-3:
                    acc[0].setValueOn((i, j, k), v)
                    acc[1].setValueOn((i, j, k), (v, v, v))
                    acc[2].setValueOn((i, j, k), (0.0, 0.0, -v))
    vdb.write(path, grids=grids, metadata={"caustic_voxel_size": h})
    pts, ws = [], []
    for it in grids[0].citerOnValues():
        pts.append(it.min)
        ws.append(it.value)
    pts = np.array(pts, dtype=np.float64) * h
    ws = np.array(ws)
    ref = (pts * ws[:, None]).sum(axis=0) / ws.sum()
    quads_centroid = grids[0].convertToQuads(20.0)[0].mean(axis=0)

    for align in ('CYCLES', 'OPENVDB'):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        res = cv.import_caustics(path, receivers=[], align=align, gn_mesh=(align == 'CYCLES'),
                                 gn_threshold=20.0, scattering=4 * math.pi)
        volume = res.volume
        label = "volume, %s" % ("moved by -h/2" if align == 'CYCLES' else "not moved")
        if align == 'CYCLES':
            report(volume.data.render.precision == 'FULL', "volume: render precision full float",
                   "precision %s" % volume.data.render.precision)
            report(abs(res.voxel_size - h) < 1e-9, "volume: voxel size from caustic_voxel_size", "h = %g" % res.voxel_size)
            # Geometry Nodes, before any render: Volume to Mesh on the volume object, and the helper.
            ng = bpy.data.node_groups.new("TestVolumeToMesh", 'GeometryNodeTree')
            ng.inputs.new('NodeSocketGeometry', "Geometry")
            ng.outputs.new('NodeSocketGeometry', "Geometry")
            gin, gout = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
            to_mesh = ng.nodes.new("GeometryNodeVolumeToMesh")
            to_mesh.inputs["Threshold"].default_value = 20.0
            ng.links.new(gin.outputs[0], to_mesh.inputs["Volume"])
            ng.links.new(to_mesh.outputs["Mesh"], gout.inputs[0])
            twin = volume.copy()
            scene.collection.objects.link(twin)
            twin.modifiers.new("v2m", 'NODES').node_group = ng
            depsgraph = bpy.context.evaluated_depsgraph_get()
            found = {}
            for inst in depsgraph.object_instances:
                o = inst.object
                if o.type != 'MESH':
                    continue
                owner = inst.parent.original if inst.is_instance and inst.parent else o.original
                if owner in (twin, res.gn_mesh):
                    mw = np.array(inst.matrix_world)
                    co = np.array([v.co for v in o.data.vertices]).reshape(-1, 3)
                    found[owner.name] = co @ mw[:3, :3].T + mw[:3, 3]
            for owner, what in ((twin.name, "Volume to Mesh on the volume object"),
                                (res.gn_mesh.name, "the add-on's iso-surface helper")):
                co = found.get(owner)
                if co is None or len(co) == 0:
                    report(False, "Geometry Nodes: %s" % what, "no mesh came out")
                    continue
                d = (co.mean(axis=0) - quads_centroid) / h
                report(np.all(np.abs(d) <= 0.01), "Geometry Nodes: %s lands where OpenVDB meshes the grid" % what,
                       "centroid - convertToQuads centroid = (%.4f, %.4f, %.4f) h (tolerance 0.01 h)" % tuple(d))
            scene.collection.objects.unlink(twin)
            res.gn_mesh.hide_render = True
        setup_render(scene, 64, 64, samples=16, bounces=0)
        scene.cycles.volume_step_rate = 0.25
        cam = top_camera(scene, (ref[0], ref[1]), 1.5)
        a = render_red(scene, os.path.join(out, "blob_top.exr"))
        cx, cy = (centroid_px(a) + 0.5) * (1.5 / 64) - 0.75 + ref[:2]
        cam.location = (ref[0], -5.0, ref[2])
        cam.rotation_euler = (math.pi / 2, 0.0, 0.0)
        a = render_red(scene, os.path.join(out, "blob_front.exr"))
        cz = ((centroid_px(a) + 0.5) * (1.5 / 64) - 0.75)[1] + ref[2]
        d = (np.array([cx, cy, cz]) - ref) / h
        if align == 'CYCLES':
            report(np.all(np.abs(d) <= 0.05), "Cycles: %s shows the fluence where OpenVDB has it" % label,
                   "rendered centroid - OpenVDB centroid = (%.4f, %.4f, %.4f) h (tolerance 0.05 h)" % tuple(d))
        else:
            report(np.all(np.abs(d - 0.5) <= 0.05), "Cycles: %s is off by +h/2 (the reason for the move)" % label,
                   "rendered centroid - OpenVDB centroid = (%.4f, %.4f, %.4f) h" % tuple(d))


def stage_check(out, cases):
    cv = load_addon()
    sums = {}
    for case in cases:
        name, _, rest = case.partition("=")
        blend, _, vdb_path = rest.partition(":")
        predicted = predicted_caustic(vdb_path)
        rendered = render_caustic(blend, os.path.join(out, name + ".exr"))
        np.save(os.path.join(out, name + ".rendered.npy"), rendered)
        np.save(os.path.join(out, name + ".predicted.npy"), predicted)
        peak_tolerance = TOLERANCE_PX
        if name.startswith("baker_lightmap"):
            # caustic-bake's lightmap holds E from the beams' footprints on the floor, not from the
            # voxels: its focus is sharper than the grid's box average over 3 cm voxels (8x the peak)
            # and may peak anywhere in the grid's peak voxel: one voxel of tolerance for the peak.
            import pyopenvdb as vdb
            peak_tolerance = float(vdb.readMetadata(vdb_path)["caustic_voxel_size"]) / PIXEL
        sums[name] = check_caustic(name, rendered, predicted, peak_tolerance)
    if "vertex" in sums and "vertex_double" in sums:
        ratio = sums["vertex_double"] / sums["vertex"]
        report(abs(ratio / 2.0 - 1.0) <= TOLERANCE_RATIO, "doubling the light doubles the rendered caustic",
               "ratio %.5f (tolerance 2 +- %.2f)" % (ratio, 2 * TOLERANCE_RATIO))
    check_scale(out, os.path.join(out, "scene.blend"), os.path.join(out, "scene_1.gltf"))
    check_volume(cv, out)


# ---------------------------------------------------------------------------------------------
# sequence (issue 29 item 6): an animated glTF from Blender, baked with --frames, imported as a
# volume and lightmap sequence, rendered at two frames

SEQUENCE_FRAMES = (1, 3)             # keyframes of the sphere (linear between); baked 1-3
SEQUENCE_MOVE = (0.12, -0.08, 0.0)   # the sphere's move between them (Blender, metres, Z up)
TOLERANCE_SHIFT = 0.15               # grids' caustic shift / the sphere's shift seen from the light


def stage_sequence_scene(out):
    """OUT/scene.blend with the sphere moving (off both floor axes) from frame 1 to 3, exported
    with its animation as OUT/anim.gltf and saved as OUT/anim.blend."""
    import bpy
    bpy.ops.wm.open_mainfile(filepath=os.path.join(out, "scene.blend"))
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 24, 1.0
    scene.frame_start, scene.frame_end = SEQUENCE_FRAMES
    sphere = bpy.data.objects["Sphere"]
    first, last = SEQUENCE_FRAMES
    sphere.location = SPHERE_CENTRE
    sphere.keyframe_insert("location", frame=first)
    sphere.location = tuple(c + d for c, d in zip(SPHERE_CENTRE, SEQUENCE_MOVE))
    sphere.keyframe_insert("location", frame=last)
    for curve in sphere.animation_data.action.fcurves:
        for key in curve.keyframe_points:
            key.interpolation = 'LINEAR'
    scene.frame_set(first)
    path = os.path.join(out, "anim.gltf")
    bpy.ops.export_scene.gltf(filepath=path, export_format='GLTF_SEPARATE', export_lights=True,
                              export_yup=True, export_apply=True, export_cameras=False,
                              export_animations=True)
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, "anim.blend"))
    doc = json.load(open(path))
    channels = [c["target"].get("path") for a in doc.get("animations", []) for c in a.get("channels", [])]
    report("translation" in channels, "glTF export: the sphere's animation (translation channel)",
           "channels %s" % channels)


def stage_sequence(out, vdb_pattern):
    """Renders OUT/imp_seq.blend (the anim.blend with the bake's sequence imported) at the first
    and last keyframe: each frame's caustic where that frame's grid puts it (the volume and
    lightmap sequences show file f at scene frame f), and the caustic moved with the sphere: the
    grids' shift is the sphere's (Blender's own positions at those frames) seen from the light."""
    import bpy
    shifts = {}
    for frame in SEQUENCE_FRAMES:
        vdb_path = vdb_pattern.replace("####", "%04d" % frame)
        name = "sequence frame %d" % frame
        predicted = predicted_caustic(vdb_path)
        rendered = render_caustic(os.path.join(out, "imp_seq.blend"), os.path.join(out, "seq_%d.exr" % frame), frame)
        import pyopenvdb as vdb
        check_caustic(name, rendered, predicted,
                      float(vdb.readMetadata(vdb_path)["caustic_voxel_size"]) / PIXEL)
        volumes = [o for o in bpy.context.scene.objects if o.type == 'VOLUME']
        evaluated = volumes[0].evaluated_get(bpy.context.evaluated_depsgraph_get()).data if volumes else None
        loaded = bpy.path.abspath(evaluated.grids.frame_filepath) if evaluated is not None else ""
        report(len(volumes) == 1 and os.path.abspath(loaded) == os.path.abspath(vdb_path),
               "%s: the volume sequence shows that frame's file" % name,
               "%d volume object(s); at frame %d it loads %s" % (len(volumes), frame, loaded or "nothing"))
        centre = np.array(bpy.data.objects["Sphere"].matrix_world.translation)
        shifts[frame] = (centroid_px(rendered), centroid_px(predicted), centre)
    (r1, p1, c1), (r2, p2, c2) = shifts[SEQUENCE_FRAMES[0]], shifts[SEQUENCE_FRAMES[1]]
    # The sphere's centre seen from the point light, on the floor (z = 0), in pixels.
    light = np.array(LIGHT_POSITION)
    def on_floor(c):
        return (light + (c - light) * light[2] / (light[2] - c[2]))[:2] / PIXEL
    expected = on_floor(c2) - on_floor(c1)
    grid_shift, rendered_shift = p2 - p1, r2 - r1
    ratio = float(np.dot(grid_shift, expected) / np.dot(expected, expected))
    report(np.linalg.norm(c2 - c1) > 0.1 and abs(ratio - 1.0) <= TOLERANCE_SHIFT
           and np.linalg.norm(grid_shift - ratio * expected) <= TOLERANCE_SHIFT * np.linalg.norm(expected),
           "sequence: the baked caustic moved with the sphere (bake frame f is Blender's frame f)",
           "grids' centroid moved (%.2f, %.2f) px; the sphere seen from the light (%.2f, %.2f) px; ratio %.3f "
           "(tolerance 1 +- %.2f)" % (grid_shift[0], grid_shift[1], expected[0], expected[1], ratio, TOLERANCE_SHIFT))
    d = float(np.linalg.norm(rendered_shift - grid_shift))
    report(d <= TOLERANCE_PX, "sequence: the rendered caustic moved as the grids' did",
           "rendered (%.2f, %.2f) px, grids (%.2f, %.2f) px, %.2f px apart (tolerance %.1f)"
           % (rendered_shift[0], rendered_shift[1], grid_shift[0], grid_shift[1], d, TOLERANCE_PX))


def stage_install(vdb_path):
    """Preferences > Add-ons > Install (into the BLENDER_USER_SCRIPTS the caller set), enable, the
    File > Import entry, the operator on the open scene, disable."""
    import addon_utils
    import bpy
    bpy.ops.preferences.addon_install(filepath=os.path.abspath(ADDON), overwrite=True)
    bpy.ops.preferences.addon_enable(module="caustic_vdb")
    loaded, enabled = addon_utils.check("caustic_vdb")
    report(loaded and enabled and hasattr(bpy.types, "IMPORT_SCENE_OT_caustic_vdb"), "add-on: installs and enables",
           "loaded %s, enabled %s" % (loaded, enabled))
    menu = [f for f in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize() if getattr(f, "__module__", "") == "caustic_vdb"]
    report(len(menu) == 1, "add-on: File > Import > Caustics VDB (.vdb)", "%d menu entries" % len(menu))
    result = bpy.ops.import_scene.caustic_vdb(filepath=vdb_path, receivers_mode='AUTO')
    floor = bpy.data.objects["Floor"]
    nodes = [n.name for n in floor.active_material.node_tree.nodes]
    volumes = [o for o in bpy.context.scene.objects if o.type == 'VOLUME']
    report(result == {'FINISHED'} and "CausticVDB Emission" in nodes and len(volumes) == 1
           and floor.data.attributes.get("caustic_irradiance_rgb") is not None,
           "add-on: the import operator (receivers: diffuse meshes) puts the caustic on the floor only",
           "%s; floor nodes %s; sphere material untouched: %s" % (result, nodes, not any(
               n.name.startswith("CausticVDB") for n in bpy.data.objects["Sphere"].active_material.node_tree.nodes)))
    bpy.ops.preferences.addon_disable(module="caustic_vdb")
    report(not hasattr(bpy.types, "IMPORT_SCENE_OT_caustic_vdb"), "add-on: disables (unregister)")


def stage_button(out):
    """The add-on's bake button (issue 30 item 4), driven headless on the test scene: a bake
    cancelled at its first progress report leaves no file and the scene as it was; a bake reports
    its progress rising to 1 and imports one volume with the floor's lightmap, storing the bake's
    scene hash; baking again replaces that import; moving the sphere makes the bake stale; a glTF
    exported Z-up (+Y Up unticked) and baked gets a warning on import, a +Y-up one does not."""
    import glob
    import shutil
    import subprocess
    import tempfile
    import bpy
    bpy.ops.wm.open_mainfile(filepath=os.path.join(out, "scene.blend"))
    cv = load_addon()
    cv.register()
    scene = bpy.context.scene
    settings = scene.caustic_bake
    settings.executable = os.environ["CAUSTIC_BAKE"]
    folder = os.path.join(out, "button")
    shutil.rmtree(folder, ignore_errors=True)
    settings.output = os.path.join(folder, "caustics.vdb")
    settings.quality = 'DRAFT'
    settings.lightmap_resolution = 128
    settings.extra_args = "--voxel-size 0.03 --threads 2"
    objects_before = sorted(o.name for o in scene.objects)
    exports_before = set(glob.glob(os.path.join(tempfile.gettempdir(), "caustic-bake-*")))

    # 1. Cancelled at the first progress report (the light image's start; a bake of some seconds).
    seen = []
    settings.extra_args, settings.quality = "--voxel-size 0.004 --threads 2", 'FINAL'
    try:
        cv.bake_caustics(settings=settings, progress=lambda f, t: seen.append((f, t)), cancel=lambda: bool(seen))
        report(False, "bake button: a cancelled bake stops", "it finished")
    except cv.CausticBakeCancelled:
        left = sorted(os.listdir(folder)) if os.path.isdir(folder) else []
        report(not left and sorted(o.name for o in scene.objects) == objects_before,
               "bake button: cancelled at its first progress report, no file written, the scene unchanged",
               "progress %s; files left %s" % (seen[:2], left))

    settings.extra_args, settings.quality = "--voxel-size 0.03 --threads 2", 'DRAFT'

    # 2. A bake, its progress, its import.
    seen = []
    result = cv.bake_caustics(settings=settings, progress=lambda f, t: seen.append((f, t)))
    fractions = [f for f, _ in seen]
    report(len(seen) >= 3 and all(b >= a for a, b in zip(fractions, fractions[1:])) and fractions[-1] == 1.0
           and any("rasterizing" in t for _, t in seen),
           "bake button: progress from the baker's JSON lines rises to 1", "%d reports, last %s" % (len(seen), seen[-1:]))
    volumes = [o for o in scene.objects if o.type == 'VOLUME']
    floor = bpy.data.objects["Floor"]
    images = [n.image.filepath for n in floor.active_material.node_tree.nodes
              if n.type == 'TEX_IMAGE' and n.name.startswith("CausticVDB") and n.image]
    metadata = cv.read_file_metadata(settings.output)
    report(len(volumes) == 1 and volumes[0].get(cv.BAKE_TAG) and len(images) == 1 and os.path.isfile(images[0])
           and scene.get("caustic_bake_scene_hash") == str(metadata.get("caustic_scene_hash"))
           and scene.get("caustic_bake_scene_hash"),
           "bake button: imports one volume and the floor's lightmap, stores the bake's scene hash",
           "volumes %s, floor images %s, hash %s" % ([v.name for v in volumes], images,
                                                     scene.get("caustic_bake_scene_hash")))
    report(not any("+Y Up" in w for w in result.warnings), "bake button: no Z-up warning on its own export",
           "; ".join(result.warnings))
    report(cv.bake_is_stale(scene) is False, "bake button: not stale right after the bake")

    # 3. The operator (execute: blocking, as blender -b runs it) bakes again in place of it.
    status = bpy.ops.caustic.bake()
    volumes = [o for o in scene.objects if o.type == 'VOLUME']
    report(status == {'FINISHED'} and len(volumes) == 1 and len(bpy.data.volumes) == 1,
           "bake button: the operator bakes again, replacing the previous import",
           "%s; volume objects %s, volume data %d" % (status, [v.name for v in volumes], len(bpy.data.volumes)))

    # 4. A change makes it stale.
    bpy.data.objects["Sphere"].location.x += 0.05
    bpy.context.view_layer.update()
    report(cv.bake_is_stale(scene) is True, "bake button: moving the sphere makes the bake stale")

    # 5. A Z-up export baked by hand: the import warns.
    zup = os.path.join(out, "scene_zup.gltf")
    bpy.data.objects["Sphere"].location.x -= 0.05
    bpy.ops.export_scene.gltf(filepath=zup, export_format='GLTF_SEPARATE', export_lights=True, export_yup=False,
                              export_apply=True, export_cameras=False)
    vdb = os.path.join(out, "bake_zup.vdb")
    baked = subprocess.run([os.environ["CAUSTIC_BAKE"], zup, "-o", vdb, "--voxel-size", "0.03", "-q"],
                           capture_output=True, text=True)
    if baked.returncode != 0:
        report(False, "bake button: a Z-up export bakes", baked.stderr[-300:])
    else:
        imported = cv.import_caustics(vdb, receivers=[])
        report(any("+Y Up" in w for w in imported.warnings), "import: a Z-up glTF's bake is flagged (+Y Up unticked)",
               "; ".join(imported.warnings) or "no warning")
    cv.unregister()
    left = set(glob.glob(os.path.join(tempfile.gettempdir(), "caustic-bake-*"))) - exports_before
    report(not left, "bake button: its temporary exports are removed (cancelled or baked)", "left: %s" % sorted(left))


def stage_picture(blend, png, width=320, height=240, samples=256):
    """The picture in docs/blender.md: the imported scene in perspective, Cycles, Filmic."""
    import bpy
    from mathutils import Vector
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene
    setup_render(scene, width, height, samples=samples, bounces=12)
    scene.cycles.pixel_filter_type = 'BLACKMAN_HARRIS'
    scene.cycles.filter_width = 1.5
    scene.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.1
    scene.cycles.sample_clamp_indirect = 5.0
    scene.view_settings.view_transform = 'Filmic'
    scene.render.image_settings.file_format = 'PNG'
    scene.render.image_settings.color_depth = '8'
    data = bpy.data.cameras.new("PictureCamera")
    data.lens = 35.0
    cam = bpy.data.objects.new("PictureCamera", data)
    scene.collection.objects.link(cam)
    cam.location = (0.75, -1.75, 1.25)
    direction = Vector((-0.02, 0.0, 0.25)) - cam.location
    cam.rotation_euler = direction.to_track_quat('-Z', 'Y').to_euler()
    scene.camera = cam
    scene.render.filepath = png
    bpy.ops.render.render(write_still=True)


def main(argv):
    stage = argv[0]
    if stage == "scene":
        stage_scene(argv[1], *[int(a) for a in argv[2:3]])
    elif stage == "lightmap":
        stage_lightmap(argv[1], argv[2], argv[3])
    elif stage == "install":
        stage_install(argv[1])
    elif stage == "button":
        stage_button(argv[1])
    elif stage == "sequence_scene":
        stage_sequence_scene(argv[1])
    elif stage == "sequence":
        stage_sequence(argv[1], argv[2])
    elif stage == "picture":
        stage_picture(argv[1], argv[2])
    elif stage == "check":
        stage_check(argv[1], argv[2:])
    else:
        raise SystemExit("unknown stage %r" % stage)
    return 1 if failures else 0


if __name__ == "__main__":
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    sys.exit(main(args))
