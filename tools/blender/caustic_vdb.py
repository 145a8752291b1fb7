# Caustics VDB: a Blender add-on (and headless script) for the grids written by caustic-bake.
#
# Install: Edit > Preferences > Add-ons > Install..., pick this file, tick "Import-Export: Caustics
# VDB". Then File > Import > Caustics VDB (.vdb).
#
# Headless (no installation needed):
#
#   blender -b SCENE.blend --python tools/blender/caustic_vdb.py -- --vdb BAKE.vdb \
#       [--receiver NAME ...] [--lightmap NAME=FILE.exr ...] [--subdivide L] [--save OUT.blend] \
#       [--render OUT.png]
#
# (--help after "--" lists every option.) Other scripts can import this file and call
# import_caustics(); see its docstring.
#
# What it does (docs/blender.md has the details and the measurements behind them):
#
# * imports the .vdb as a Volume object, moved by -h/2 on x, y and z (h: the voxel size, from the
#   file's caustic_voxel_size metadata, else from the grid transform), which is where Cycles puts
#   the voxels OpenVDB centres at (i h, j h, k h); the volume's render precision is full float;
#   Geometry Nodes in Blender 3.4 place the voxels as Cycles does (measured: Volume to Mesh and
#   Distribute Points in Volume, on the volume object or through Object Info), so the same move
#   lines them up too; optionally a helper mesh object shows the fluence iso-surface (Volume to
#   Mesh of the volume, Object Info in Original space, parented to the volume). Object Info in
#   Relative space must not be used on a volume in Blender 3.4.1: each evaluation moves the
#   shared grids again (measured; docs/blender.md);
# * gives the volume an emission material that shows the fluence (emission sigma_s * phi / (4 pi),
#   no absorption, no scattering);
# * for each receiver (a diffuse mesh the baker put the caustic on) adds the caustic to its
#   material as emission of radiance L = albedo * E / pi: E from a lightmap EXR written by
#   caustic-bake --lightmap (on the mesh's first UV map), or sampled per vertex from the flux grid
#   (E = max(0, -F.n), pyopenvdb) into a colour attribute. Cycles' own caustics (the filter
#   options) are turned off so that the caustic is not counted twice;
# * a frame of caustic-bake --frames (OUT.0012.vdb) brings its run of frames: a volume sequence
#   and lightmap image sequences, scene frame f showing file f (docs/blender.md, "Frame sequences").
#
# Units: caustic-bake reads a glTF point light of I_cd candela as I_cd / 683 W/sr; Blender's glTF
# exporter writes a point light of P W as P / (4 pi) * 683 cd, so the baker's light is P / (4 pi)
# W/sr, which is what Cycles' point light of P W gives (measured: a diffuse floor lit by it
# renders at I cos(theta) / r^2 * albedo / pi to 0.1 %), and a Cycles emission strength of 1 is a
# radiance of 1. So the baked W/m^2 need no factor: emission colour = albedo * E, strength = 1/pi.

bl_info = {
    "name": "Caustics VDB",
    "author": "caustics project",
    "version": (1, 0, 0),
    "blender": (3, 4, 0),
    "location": "File > Import > Caustics VDB (.vdb)",
    "description": "Import caustic-bake grids aligned for Cycles and Geometry Nodes, and put the baked "
                   "caustic on the receivers' materials",
    "category": "Import-Export",
}

import math
import os
import re
import struct
import sys

try:
    import bpy
    from bpy_extras.io_utils import ImportHelper
except ImportError:  # outside Blender: the sampling and EXR functions still work (pyopenvdb, numpy)
    bpy = None

NODE_PREFIX = "CausticVDB"
ATTR_E = "caustic_irradiance"          # point float: E = max(0, -F.n), W/m^2
ATTR_E_RGB = "caustic_irradiance_rgb"  # point colour: E per RGB band, W/m^2
MAX_SUBDIVIDED_VERTICES = 4_000_000
BLOCK = 64  # dense block edge (voxels) copied out of the grids for sampling


class CausticVDBError(Exception):
    """A problem with the input (file, receiver name, lightmap) the caller should report."""


# --------------------------------------------------------------------------------------------
# pyopenvdb (python3-openvdb): Debian's Blender runs on the system Python, so it imports.

def pyopenvdb():
    """The pyopenvdb module, or None where it cannot be imported."""
    try:
        import pyopenvdb as vdb
        return vdb
    except ImportError:
        pass
    for folder in ("/usr/lib/python3/dist-packages",
                   "/usr/lib/python%d.%d/dist-packages" % sys.version_info[:2]):
        if os.path.isdir(folder) and folder not in sys.path:
            sys.path.append(folder)
    try:
        import pyopenvdb as vdb
        return vdb
    except ImportError:
        return None


def read_file_metadata(path):
    """The .vdb file's metadata as a dict (empty without pyopenvdb)."""
    vdb = pyopenvdb()
    if vdb is None:
        return {}
    try:
        return dict(vdb.readMetadata(path))
    except Exception as error:  # pyopenvdb raises plain exceptions for bad files
        raise CausticVDBError("%s: cannot read the metadata: %s" % (path, error))


def grid_names(path):
    vdb = pyopenvdb()
    if vdb is None:
        return None
    return [g.name for g in vdb.readAllGridMetadata(path)]


# --------------------------------------------------------------------------------------------
# Sampling the grids: trilinear in index space, OpenVDB's convention (voxel (i, j, k) centred at
# index (i, j, k), i.e. at world (i h, j h, k h) for the baker's transform).

def _index_affine(grid):
    """(origin, 3x3) with index = origin + world @ M, from the grid's (linear) transform."""
    import numpy as np
    t = grid.transform
    o = np.array(t.worldToIndex((0.0, 0.0, 0.0)), dtype=np.float64)
    m = np.array([np.array(t.worldToIndex(e), dtype=np.float64) - o
                  for e in ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))])
    return o, m


def sample_grid(grid, points):
    """Trilinear samples of a FloatGrid or Vec3SGrid at world points (N, 3): (N,) or (N, 3)."""
    import numpy as np
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    is_vec = grid.valueTypeName.startswith("vec3")
    out = np.zeros((len(points), 3) if is_vec else (len(points),), dtype=np.float64)
    if len(points) == 0 or grid.activeVoxelCount() == 0:
        return out
    o, m = _index_affine(grid)
    idx = o + points @ m
    base = np.floor(idx).astype(np.int64)
    frac = idx - base
    (lo, hi) = grid.evalActiveVoxelBoundingBox()
    lo = np.array(lo, dtype=np.int64) - 1
    hi = np.array(hi, dtype=np.int64)
    inside = np.all((base >= lo) & (base <= hi), axis=1)
    step = BLOCK - 1  # base and base + 1 in one block
    keys = np.floor_divide(base, step)
    sel = np.nonzero(inside)[0]
    if len(sel) == 0:
        return out
    uniq, inverse = np.unique(keys[sel], axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    shape = (BLOCK, BLOCK, BLOCK, 3) if is_vec else (BLOCK, BLOCK, BLOCK)
    dense = np.zeros(shape, dtype=np.float32)
    for b, key in enumerate(uniq):
        rows = sel[inverse == b]
        origin = key * step
        dense.fill(0.0)
        grid.copyToArray(dense, ijk=tuple(int(v) for v in origin))
        local = base[rows] - origin
        f = frac[rows]
        acc = 0.0
        for dx in (0, 1):
            wx = f[:, 0] if dx else 1.0 - f[:, 0]
            for dy in (0, 1):
                wy = f[:, 1] if dy else 1.0 - f[:, 1]
                for dz in (0, 1):
                    wz = f[:, 2] if dz else 1.0 - f[:, 2]
                    w = wx * wy * wz
                    v = dense[local[:, 0] + dx, local[:, 1] + dy, local[:, 2] + dz].astype(np.float64)
                    acc = acc + (v * w[:, None] if is_vec else v * w)
        out[rows] = acc
    return out


def surface_irradiance(path, points, normals):
    """E = max(0, -F.n) (W/m^2) and E per RGB band at world points with unit normals (N, 3).

    E_rgb = fluence_rgb * E / fluence (docs/grid-format.md, "Using the grids")."""
    import numpy as np
    vdb = pyopenvdb()
    if vdb is None:
        raise CausticVDBError("per-vertex caustics need pyopenvdb (Debian: apt-get install python3-openvdb); "
                              "or bake a lightmap (caustic-bake --lightmap)")
    names = grid_names(path)
    if "flux" not in names:
        raise CausticVDBError("%s has no grid 'flux' (not a caustic-bake file?)" % path)
    flux = sample_grid(vdb.read(path, "flux"), points)
    e = np.maximum(0.0, -np.einsum("ij,ij->i", flux, np.asarray(normals, dtype=np.float64)))
    rgb = np.repeat(e[:, None], 3, axis=1)
    if "fluence" in names and "fluence_rgb" in names:
        phi = sample_grid(vdb.read(path, "fluence"), points)
        phi_rgb = sample_grid(vdb.read(path, "fluence_rgb"), points)
        ok = phi > 1e-30
        rgb[ok] = phi_rgb[ok] * (e[ok] / phi[ok])[:, None]
    return e, rgb


# --------------------------------------------------------------------------------------------
# Lightmap EXR files (caustic-bake --lightmap): float RGB, E in W/m^2 per band, glTF UVs (file row
# 0 holds v in [0, 1/H]: what Blender's glTF importer maps onto its flipped v, so used as is).

def sanitize_receiver_name(name):
    return re.sub(r"[^A-Za-z0-9_-]", "_", name)


def default_lightmap_path(vdb_path, receiver_name):
    stem, _ = os.path.splitext(vdb_path)
    return "%s.lightmap.%s.exr" % (stem, sanitize_receiver_name(receiver_name))


# --------------------------------------------------------------------------------------------
# Frame sequences (caustic-bake --frames A-B -o OUT.####.vdb, issue 29 item 6): OUT.0001.vdb,
# OUT.0002.vdb, ... and the lightmaps OUT.lightmap.NAME.0001.exr, ... (the frame number goes last,
# where Blender looks for it: it takes the last run of digits in a file name as the frame).

_FRAME_IN_STEM = re.compile(r"^(.*?)(\d+)$")


def split_frame_number(path):
    """(folder, stem before the number, number, digits, extension) of a numbered file
    (".../OUT.0012.vdb" -> (".../", "OUT.", 12, 4, ".vdb")), or None when its stem does not end in
    digits (Blender's rule: the last run of digits, just before the extension)."""
    folder, name = os.path.split(path)
    stem, ext = os.path.splitext(name)
    m = _FRAME_IN_STEM.match(stem)
    if not m:
        return None
    return folder, m.group(1), int(m.group(2)), len(m.group(2)), ext


def frame_path(path, frame):
    """The file of another frame of path's sequence (the number replaced, zero-padded as in path)."""
    folder, before, _, digits, ext = split_frame_number(path)
    return os.path.join(folder, "%s%0*d%s" % (before, digits, frame, ext))


def sequence_frames(path, metadata=None):
    """(first, last) of the run of consecutive frames on disk that holds path's frame, or None
    when path is not numbered or stands alone; with a .vdb's metadata, also None unless the file
    says it is that frame (caustic_frame, written by caustic-bake --frames), so that bake_1.vdb
    beside bake_2.vdb is not taken for a sequence."""
    parts = split_frame_number(path)
    if parts is None:
        return None
    if metadata is not None and str(metadata.get("caustic_frame", "")) != str(parts[2]):
        return None
    frame = parts[2]
    first = last = frame
    while first > 0 and os.path.isfile(frame_path(path, first - 1)):
        first -= 1
    while os.path.isfile(frame_path(path, last + 1)):
        last += 1
    return (first, last) if last > first else None


def sequence_lightmap_path(vdb_path, receiver_name, frame=None):
    """caustic-bake's default lightmap of a sequence frame: OUT.0012.vdb ->
    OUT.lightmap.NAME.0012.exr (bake/bake_command_line.cpp, defaultLightmapPath: the stem loses
    its number and the separator before it, the number goes last)."""
    folder, before, number, digits, _ = split_frame_number(vdb_path)
    stem = before[:-1] if before[-1:] in (".", "_", "-") else before
    prefix = stem + "." if stem else ""
    return os.path.join(folder, "%slightmap.%s.%0*d.exr" % (
        prefix, sanitize_receiver_name(receiver_name), digits, number if frame is None else frame))


def _set_sequence(owner, first, last):
    """Blender's frame mapping for a volume (Volume) or an image texture (ImageUser): file number
    = scene frame - frame_start + 1 + frame_offset, the scene frames outside [first, last]
    holding the nearest baked frame (volumes: sequence_mode EXTEND; image users clamp)."""
    owner.frame_start = first
    owner.frame_duration = last - first + 1
    owner.frame_offset = first - 1


def read_exr_header(path):
    """The first header of an OpenEXR file: {attribute name: value} for string, int, float and
    box2i attributes (others as raw bytes)."""
    with open(path, "rb") as f:
        data = f.read(1 << 20)
    if data[:4] != b"\x76\x2f\x31\x01":
        raise CausticVDBError("%s: not an OpenEXR file" % path)
    pos = 8
    attrs = {}
    while pos < len(data) and data[pos] != 0:
        end = data.index(b"\0", pos)
        name = data[pos:end].decode("latin-1")
        pos = end + 1
        end = data.index(b"\0", pos)
        kind = data[pos:end].decode("latin-1")
        pos = end + 1
        (size,) = struct.unpack_from("<i", data, pos)
        pos += 4
        raw = data[pos:pos + size]
        pos += size
        if kind == "string":
            attrs[name] = raw.decode("utf-8", "replace")
        elif kind == "int":
            attrs[name] = struct.unpack("<i", raw)[0]
        elif kind == "float":
            attrs[name] = struct.unpack("<f", raw)[0]
        elif kind == "box2i":
            attrs[name] = struct.unpack("<4i", raw)
        else:
            attrs[name] = raw
    return attrs


# --------------------------------------------------------------------------------------------
# Receivers: glTF shape names are "<mesh name>/<primitive index>"; Blender's glTF exporter names a
# mesh after the mesh data block and writes one primitive per used material slot, ascending.

def split_shape_name(name):
    base, sep, prim = name.rpartition("/")
    if sep and prim.isdigit():
        return base, int(prim)
    return name, None


def find_receiver_objects(name, scene=None):
    """Mesh objects for a receiver name: an object of that name, else objects whose mesh data or
    object name equals the part before "/"."""
    objects = (scene.objects if scene is not None else bpy.data.objects)
    exact = [o for o in objects if o.type == 'MESH' and o.name == name]
    if exact:
        return exact
    base, _ = split_shape_name(name)
    by_data = [o for o in objects if o.type == 'MESH' and o.data.name == base]
    if by_data:
        return by_data
    return [o for o in objects if o.type == 'MESH' and o.name == base]


def used_material_slots(obj):
    """Material slot indices used by the faces, ascending (the glTF primitive order)."""
    used = sorted({p.material_index for p in obj.data.polygons})
    return used or [0]


def _principled_like(material):
    if material is None or not material.use_nodes:
        return None
    for node in material.node_tree.nodes:
        if node.type in ('BSDF_PRINCIPLED', 'BSDF_DIFFUSE'):
            return node
    return None


def is_diffuse_receiver(obj):
    """True where caustic-bake would treat every material of the object as diffuse (glTF mapping:
    transmission > 0 is glass, metallic 1 with roughness 0 a mirror, anything else diffuse)."""
    if obj.type != 'MESH':
        return False
    for slot in obj.material_slots or [None]:
        node = _principled_like(slot.material if slot else None)
        if node is None or node.type != 'BSDF_PRINCIPLED':
            continue
        if node.inputs["Transmission"].default_value > 0.0:
            return False
        if node.inputs["Metallic"].default_value >= 1.0 and node.inputs["Roughness"].default_value <= 0.0:
            return False
    return True


# --------------------------------------------------------------------------------------------
# Materials: the caustic as emission L = albedo * E / pi added to the surface shader.

def _remove_caustic_nodes(material):
    """Undo an earlier application: relink the original surface shader, drop our nodes."""
    nt = material.node_tree
    add = nt.nodes.get(NODE_PREFIX + " Add")
    if add is not None:
        source = add.inputs[0].links[0].from_socket if add.inputs[0].is_linked else None
        targets = [link.to_socket for link in add.outputs[0].links]
        for socket in targets:
            if source is not None:
                nt.links.new(source, socket)
    for node in [n for n in nt.nodes if n.name.startswith(NODE_PREFIX)]:
        nt.nodes.remove(node)


def _output_node(nt):
    outputs = [n for n in nt.nodes if n.type == 'OUTPUT_MATERIAL']
    for n in outputs:
        if n.is_active_output:
            return n
    return outputs[0] if outputs else None


def add_caustic_emission(material, make_irradiance, scale=1.0):
    """Add emission albedo * E / pi to the material's surface. make_irradiance(nt) returns the
    output socket giving E per RGB band (W/m^2). The albedo is the Principled BSDF's base colour
    (or the Diffuse BSDF's colour), its link included where it is textured."""
    material.use_nodes = True
    nt = material.node_tree
    _remove_caustic_nodes(material)
    out = _output_node(nt)
    if out is None:
        out = nt.nodes.new("ShaderNodeOutputMaterial")
    surface = out.inputs["Surface"]
    previous = surface.links[0].from_socket if surface.is_linked else None
    x, y = out.location
    irradiance = make_irradiance(nt)
    irradiance.node.location = (x - 700, y - 300)
    mul = nt.nodes.new("ShaderNodeVectorMath")
    mul.name = mul.label = NODE_PREFIX + " Albedo x E"
    mul.operation = 'MULTIPLY'
    mul.location = (x - 450, y - 250)
    nt.links.new(irradiance, mul.inputs[0])
    bsdf = _principled_like(material)
    albedo = None
    if bsdf is not None:
        albedo = bsdf.inputs["Base Color" if bsdf.type == 'BSDF_PRINCIPLED' else "Color"]
    if albedo is not None and albedo.is_linked:
        nt.links.new(albedo.links[0].from_socket, mul.inputs[1])
    else:
        value = albedo.default_value[:3] if albedo is not None else material.diffuse_color[:3]
        mul.inputs[1].default_value = value
    emission = nt.nodes.new("ShaderNodeEmission")
    emission.name = emission.label = NODE_PREFIX + " Emission"
    emission.location = (x - 250, y - 250)
    nt.links.new(mul.outputs[0], emission.inputs["Color"])
    emission.inputs["Strength"].default_value = scale / math.pi
    # Add(previous surface, caustic emission); with no previous surface its first input stays empty.
    add = nt.nodes.new("ShaderNodeAddShader")
    add.name = add.label = NODE_PREFIX + " Add"
    add.location = (x - 80, y - 80)
    if previous is not None:
        nt.links.new(previous, add.inputs[0])
    nt.links.new(emission.outputs[0], add.inputs[1])
    nt.links.new(add.outputs[0], surface)
    return emission


def _receiver_material(obj, slot_index, own_copy):
    """The material of a slot, copied for this object when own_copy and others use it; a plain
    grey diffuse (Blender's look of a mesh without material) where the slot is empty."""
    if not obj.material_slots:
        obj.data.materials.append(None)
    slot = obj.material_slots[slot_index]
    mat = slot.material
    if mat is None:
        mat = bpy.data.materials.new(NODE_PREFIX + " Receiver")
        mat.use_nodes = True
        bsdf = mat.node_tree.nodes.get("Principled BSDF")
        if bsdf is not None:
            bsdf.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
        slot.material = mat
    elif own_copy and mat.users > 1:
        mat = mat.copy()
        mat.name = "%s.%s" % (slot.material.name, obj.name)
        slot.material = mat
    return mat


# --------------------------------------------------------------------------------------------
# Per-vertex caustics

def subdivide_mesh(obj, max_edge_length):
    """Split edges (in place; a shared mesh is copied first) until none is longer than
    max_edge_length in world space."""
    import bmesh
    if max_edge_length <= 0:
        return 0
    if obj.data.users > 1:
        obj.data = obj.data.copy()
    mw = obj.matrix_world
    bm = bmesh.new()
    bm.from_mesh(obj.data)
    rounds = 0
    while True:
        long_edges = [e for e in bm.edges
                      if (mw @ e.verts[0].co - mw @ e.verts[1].co).length > max_edge_length]
        if not long_edges:
            break
        if len(bm.verts) + 3 * len(long_edges) > MAX_SUBDIVIDED_VERTICES:
            bm.free()
            raise CausticVDBError("%s: subdividing to edges of %g would pass %d vertices"
                                  % (obj.name, max_edge_length, MAX_SUBDIVIDED_VERTICES))
        bmesh.ops.subdivide_edges(bm, edges=long_edges, cuts=1, use_grid_fill=True)
        rounds += 1
    bm.to_mesh(obj.data)
    bm.free()
    obj.data.update()
    return rounds


def store_vertex_caustic(obj, vdb_path, subdivide=0.0, voxel_size=None):
    """Sample the caustic at the object's vertices into the point attributes ATTR_E and
    ATTR_E_RGB. Returns (vertex count, peak E, warning or None)."""
    import numpy as np
    if subdivide and subdivide > 0:
        subdivide_mesh(obj, subdivide)
    elif obj.data.users > 1:
        obj.data = obj.data.copy()
    mesh = obj.data
    n = len(mesh.vertices)
    co = np.empty(n * 3, dtype=np.float64)
    mesh.vertices.foreach_get("co", co)
    nrm = np.empty(n * 3, dtype=np.float64)
    mesh.vertices.foreach_get("normal", nrm)
    mw = np.array(obj.matrix_world, dtype=np.float64)
    pts = co.reshape(-1, 3) @ mw[:3, :3].T + mw[:3, 3]
    normal_matrix = np.linalg.inv(mw[:3, :3]).T
    nw = nrm.reshape(-1, 3) @ normal_matrix.T
    nw /= np.maximum(np.linalg.norm(nw, axis=1), 1e-30)[:, None]
    e, rgb = surface_irradiance(vdb_path, pts, nw)
    for name in (ATTR_E, ATTR_E_RGB):
        old = mesh.attributes.get(name)
        if old is not None:
            mesh.attributes.remove(old)
    a = mesh.attributes.new(ATTR_E, 'FLOAT', 'POINT')
    a.data.foreach_set("value", e.astype(np.float32))
    c = mesh.attributes.new(ATTR_E_RGB, 'FLOAT_COLOR', 'POINT')
    rgba = np.ones((n, 4), dtype=np.float32)
    rgba[:, :3] = rgb
    c.data.foreach_set("color", rgba.reshape(-1))
    mesh.update()
    warning = None
    if voxel_size and len(mesh.edges):
        ev = np.empty(len(mesh.edges) * 2, dtype=np.int64)
        mesh.edges.foreach_get("vertices", ev)
        ev = ev.reshape(-1, 2)
        longest = float(np.max(np.linalg.norm(pts[ev[:, 0]] - pts[ev[:, 1]], axis=1)))
        if longest > 2.0 * voxel_size:
            warning = ("%s: per-vertex caustic on edges up to %.3g long, more than 2 voxels (%.3g): "
                       "subdivide (--subdivide %.3g) or bake a lightmap" % (obj.name, longest, voxel_size, voxel_size / 2))
    if e.size and e.max() <= 0.0:
        warning = "%s: no caustic at its vertices (normals facing away from the light?)" % obj.name
    return n, float(e.max()) if e.size else 0.0, warning


def _attribute_irradiance(nt):
    node = nt.nodes.new("ShaderNodeAttribute")
    node.name = node.label = NODE_PREFIX + " Irradiance (vertex)"
    node.attribute_type = 'GEOMETRY'
    node.attribute_name = ATTR_E_RGB
    return node.outputs["Color"]


def _lightmap_irradiance(image, uv_map, frames=None):
    def make(nt):
        uv = nt.nodes.new("ShaderNodeUVMap")
        uv.name = uv.label = NODE_PREFIX + " UV"
        uv.uv_map = uv_map
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.name = tex.label = NODE_PREFIX + " Irradiance (lightmap)"
        tex.image = image
        tex.interpolation = 'Linear'
        tex.extension = 'EXTEND'
        if frames is not None:  # an image sequence: one lightmap per frame
            _set_sequence(tex.image_user, *frames)
            tex.image_user.use_cyclic = False
            tex.image_user.use_auto_refresh = True
        nt.links.new(uv.outputs["UV"], tex.inputs["Vector"])
        uv.location = (tex.location.x - 200, tex.location.y)
        return tex.outputs["Color"]
    return make


def apply_vertex_caustic(obj, vdb_path, scale=1.0, subdivide=0.0, voxel_size=None, slots=None):
    """Per-vertex caustic on the given material slots (default: all)."""
    count, peak, warning = store_vertex_caustic(obj, vdb_path, subdivide, voxel_size)
    for i in slots if slots is not None else range(max(1, len(obj.material_slots))):
        mat = _receiver_material(obj, i, own_copy=False)
        add_caustic_emission(mat, _attribute_irradiance, scale)
    return "per-vertex: %d vertices, peak E %.6g W/m^2" % (count, peak), warning


def apply_lightmap(obj, exr_path, slot_index=None, scale=1.0, shape_name=None, frames=None):
    """The lightmap's E on the object's first UV map, as emission on the slot's material (all
    slots where slot_index is None); frames=(first, last): exr_path is one file of an image
    sequence holding those frames. Returns (what was done, warning or None)."""
    if not os.path.isfile(exr_path):
        raise CausticVDBError("%s: no such lightmap" % exr_path)
    header = read_exr_header(exr_path)
    unit = header.get("caustic_unit_irradiance")
    receiver = header.get("caustic_receiver")
    warning = None
    if unit is not None and unit != "W/m2":
        warning = "%s: caustic_unit_irradiance is %r, not W/m2" % (exr_path, unit)
    elif shape_name and receiver and receiver != shape_name:
        warning = "%s: baked for receiver %r, used on %s (%s)" % (exr_path, receiver, obj.name, shape_name)
    if not obj.data.uv_layers:
        raise CausticVDBError("%s: a lightmap needs a UV map, and the mesh has none" % obj.name)
    image = bpy.data.images.load(os.path.abspath(exr_path), check_existing=True)
    image.colorspace_settings.name = 'Non-Color'
    if frames is not None:
        image.source = 'SEQUENCE'
    uv_map = obj.data.uv_layers[0].name  # TEXCOORD_0
    slots = [slot_index] if slot_index is not None else list(range(max(1, len(obj.material_slots))))
    for i in slots:
        mat = _receiver_material(obj, i, own_copy=True)
        add_caustic_emission(mat, _lightmap_irradiance(image, uv_map, frames), scale)
    w, h = image.size
    if (w, h) == (0, 0) and "dataWindow" in header:  # a sequence's image loads when first shown
        w, h = header["dataWindow"][2] - header["dataWindow"][0] + 1, header["dataWindow"][3] - header["dataWindow"][1] + 1
    what = "lightmap %s (%dx%d, UV map %s)" % (os.path.basename(exr_path), w, h, uv_map)
    if frames is not None:
        what = "lightmap sequence %s, frames %d-%d (%dx%d, UV map %s)" % (
            os.path.basename(exr_path), frames[0], frames[1], w, h, uv_map)
    return what, warning


# --------------------------------------------------------------------------------------------
# The volume: alignment, precision, material, Geometry Nodes iso-surface

def voxel_size_of(volume, metadata):
    h = metadata.get("caustic_voxel_size")
    if h:
        return float(h)
    volume.grids.load()
    for grid in volume.grids:
        m = grid.matrix_object
        return (m.col[0].xyz.length + m.col[1].xyz.length + m.col[2].xyz.length) / 3.0
    raise CausticVDBError("%s: no grid to take the voxel size from" % volume.filepath)


def cycles_offset(volume, h):
    """Object-space offset (-h/2 along each index axis) that moves Cycles' voxel (i, j, k) from
    index (i + 1/2, j + 1/2, k + 1/2) to OpenVDB's (i, j, k)."""
    from mathutils import Vector
    volume.grids.load()
    for grid in volume.grids:
        m = grid.matrix_object
        return -0.5 * (m.col[0].xyz + m.col[1].xyz + m.col[2].xyz)
    return Vector((-0.5 * h,) * 3)


def add_gn_mesh(volume_obj, threshold, collection):
    """A mesh object, child of the volume object, whose Geometry Nodes modifier meshes the volume:
    Object Info (Original space, so that the volume's Cycles move comes in once, through the
    parent) and Volume to Mesh at the threshold. The iso-surface lands where OpenVDB puts the
    voxels (measured with Blender 3.4.1, docs/blender.md)."""
    name = volume_obj.name + ".mesh"
    old = bpy.data.objects.get(name)
    if old is not None:
        bpy.data.objects.remove(old)
    obj = bpy.data.objects.new(name, bpy.data.meshes.new(name))
    collection.objects.link(obj)
    obj.parent = volume_obj
    obj.hide_render = True
    obj.display_type = 'WIRE'
    ng = bpy.data.node_groups.new(NODE_PREFIX + " Volume to Mesh", 'GeometryNodeTree')
    ng.inputs.new('NodeSocketGeometry', "Geometry")
    ng.outputs.new('NodeSocketGeometry', "Geometry")
    info = ng.nodes.new("GeometryNodeObjectInfo")
    info.transform_space = 'ORIGINAL'
    info.inputs["Object"].default_value = volume_obj
    to_mesh = ng.nodes.new("GeometryNodeVolumeToMesh")
    to_mesh.resolution_mode = 'GRID'
    to_mesh.inputs["Threshold"].default_value = threshold
    gout = ng.nodes.new("NodeGroupOutput")
    info.location, to_mesh.location, gout.location = (-500, 0), (-250, 0), (0, 0)
    ng.links.new(info.outputs["Geometry"], to_mesh.inputs["Volume"])
    ng.links.new(to_mesh.outputs["Mesh"], gout.inputs["Geometry"])
    mod = obj.modifiers.new(NODE_PREFIX + " Volume to Mesh", 'NODES')
    mod.node_group = ng
    return obj


def volume_material(name, grid, scattering):
    """Emission sigma_s * phi / (4 pi) from the grid (fluence_rgb or fluence): the single
    scattering of an isotropic medium of scattering coefficient sigma_s (1/m), without its
    extinction: no absorption, no scattering."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.name = attr.label = NODE_PREFIX + " Fluence"
    attr.attribute_type = 'GEOMETRY'
    attr.attribute_name = grid
    emission = nt.nodes.new("ShaderNodeEmission")
    emission.name = emission.label = NODE_PREFIX + " Fluence emission"
    emission.inputs["Strength"].default_value = scattering / (4.0 * math.pi)
    attr.location, emission.location, out.location = (-500, 0), (-250, 0), (0, 0)
    nt.links.new(attr.outputs["Color"], emission.inputs["Color"])
    nt.links.new(emission.outputs["Emission"], out.inputs["Volume"])
    return mat


# --------------------------------------------------------------------------------------------
# The one call

class ImportResult:
    def __init__(self):
        self.volume = None
        self.voxel_size = None
        self.offset = None
        self.gn_mesh = None
        self.receivers = []   # (object name, what was applied)
        self.warnings = []
        self.frames = None    # (first, last) when a frame sequence was imported

    def __repr__(self):
        return "ImportResult(volume=%r, voxel_size=%r, receivers=%r, warnings=%r)" % (
            self.volume.name if self.volume else None, self.voxel_size, self.receivers, self.warnings)


def _parse_lightmaps(lightmaps, vdb_path, default=None):
    """{receiver name: exr path} from a dict, or from strings NAME=PATH, NAME (default path beside
    the .vdb) or PATH.exr (the receiver from the file's caustic_receiver)."""
    if not lightmaps:
        return {}
    if isinstance(lightmaps, dict):
        return dict(lightmaps)
    result = {}
    for item in lightmaps:
        if "=" in item:
            name, path = item.split("=", 1)
        elif item.lower().endswith(".exr"):
            path = item
            name = read_exr_header(path).get("caustic_receiver")
            if not name:
                raise CausticVDBError("%s: no caustic_receiver attribute; give NAME=%s" % (path, path))
        else:
            name, path = item, (default or (lambda shape: default_lightmap_path(vdb_path, shape)))(item)
        result[name] = path
    return result


def import_caustics(filepath, *, receivers=None, lightmaps=None, auto_lightmaps=True, subdivide=0.0,
                    caustic_scale=1.0, scattering=1.0, align='CYCLES', render_volume=None,
                    gn_mesh=False, gn_threshold=None, disable_cycles_caustics=True, name=None,
                    sequence=True, context=None):
    """Import a caustic-bake .vdb into the current scene and put the caustic on the receivers.

    receivers: None for every diffuse mesh of the scene (caustic-bake's receivers), [] for none,
      else object names or glTF shape names ("Floor/0").
    lightmaps: NAME=PATH strings (or a dict), NAME alone for the default path
      <vdb stem>.lightmap.<NAME>.exr, or PATH.exr naming its receiver in its header. Receivers
      without one use their default lightmap where it exists (auto_lightmaps) and per-vertex
      samples of the flux grid otherwise.
    subdivide: for per-vertex receivers, split edges longer than this (world units; 0: off).
    caustic_scale: factor on the caustic emission (1: physically consistent with Cycles' lights).
    scattering: sigma_s (1/m) of the volume material's emission sigma_s * phi / (4 pi).
    align: 'CYCLES' (move the volume by -h/2: Cycles shows the voxels where OpenVDB has them) or
      'OPENVDB' (leave it in place).
    render_volume: whether the volume shows in renders (default: only without receivers).
    gn_mesh: also add the Geometry Nodes iso-surface helper at gn_threshold (W/m^2; default 10 %
      of the peak fluence).
    sequence: where filepath is one frame of a numbered run of files (caustic-bake --frames A-B
      -o OUT.####.vdb), import the run as a volume sequence, and the receivers' lightmaps as image
      sequences, scene frame f showing file f (frames outside the run hold the nearest one);
      False: that one file only.
    Returns an ImportResult; raises CausticVDBError for bad input."""
    context = context or bpy.context
    scene = context.scene
    collection = context.collection or scene.collection
    filepath = os.path.abspath(bpy.path.abspath(filepath))
    if not os.path.isfile(filepath):
        raise CausticVDBError("%s: no such file" % filepath)
    result = ImportResult()
    metadata = read_file_metadata(filepath)
    names = grid_names(filepath)
    frames = sequence_frames(filepath, metadata) if sequence else None
    result.frames = frames

    def lightmap_frames(path):
        """The frames of a lightmap sequence path belongs to, checked against the volume's."""
        if frames is None:
            return None
        if split_frame_number(path) is None:
            result.warnings.append("%s: not numbered, so the same lightmap on every frame of the sequence "
                                   "%d-%d" % (path, frames[0], frames[1]))
            return None
        have = sequence_frames(path)
        if have is None or have[0] > frames[0] or have[1] < frames[1]:
            missing = [os.path.basename(frame_path(path, f)) for f in range(frames[0], frames[1] + 1)
                       if not os.path.isfile(frame_path(path, f))]
            raise CausticVDBError("%s: the volume sequence has frames %d-%d, the lightmap sequence lacks %s%s" % (
                path, frames[0], frames[1], ", ".join(missing[:3]), " ..." if len(missing) > 3 else ""))
        return frames

    def default_lightmap(shape):
        return (sequence_lightmap_path(filepath, shape) if frames is not None
                else default_lightmap_path(filepath, shape))

    # Receivers and lightmaps first: bad names fail before anything is added to the scene.
    if receivers is None:
        targets = [(o.name, [o]) for o in scene.objects if o.type == 'MESH' and is_diffuse_receiver(o)]
    else:
        targets = []
        for r in receivers:
            found = find_receiver_objects(r, scene)
            if not found:
                raise CausticVDBError("receiver %r: no mesh object of that name, nor one whose mesh is "
                                      "named %r" % (r, split_shape_name(r)[0]))
            targets.append((r, found))
    maps = _parse_lightmaps(lightmaps, filepath, default_lightmap)
    for key, path in maps.items():
        found = find_receiver_objects(key, scene)
        if not found:
            raise CausticVDBError("lightmap %s: no receiver %r in the scene" % (path, key))
        if not os.path.isfile(path):
            raise CausticVDBError("%s: no such lightmap (for %s)" % (path, key))
        # a lightmap given for an object makes it a receiver
        if not any(o in objs for _, objs in targets for o in found):
            targets.append((key, found))
    # Per receiver: the material slots with a lightmap, and the rest (per-vertex caustic).
    plan = []
    done = set()
    for label, objs in targets:
        for o in objs:
            if o.name in done:
                continue
            done.add(o.name)
            slots = used_material_slots(o)
            shape_names = ["%s/%d" % (o.data.name, p) for p in range(len(slots))]
            per_slot = {}
            for p, shape in enumerate(shape_names):
                path = None
                for key in (shape, label, o.name, o.data.name):
                    if key in maps and (key == shape or len(slots) == 1):
                        path = maps[key]
                        break
                if path is None and auto_lightmaps and os.path.isfile(default_lightmap(shape)):
                    path = default_lightmap(shape)
                if path is not None:
                    per_slot[slots[p]] = (path, lightmap_frames(path))
            rest = [s for s in slots if s not in per_slot]
            if rest and pyopenvdb() is None:
                raise CausticVDBError("%s: per-vertex caustics need pyopenvdb (Debian: apt-get install "
                                      "python3-openvdb); or bake a lightmap (caustic-bake --lightmap)" % o.name)
            plan.append((o, shape_names, slots, per_slot, rest))

    if name is None and frames is not None:  # OUT.0012.vdb: "OUT"
        name = split_frame_number(filepath)[1].rstrip("._-") or None
    name = name or os.path.splitext(os.path.basename(filepath))[0]
    volume = bpy.data.volumes.new(name)
    volume.filepath = filepath
    volume.grids.load()
    if not volume.grids.is_loaded:
        raise CausticVDBError("%s: Blender cannot read it: %s" % (filepath, volume.grids.error_message))
    blender_names = [g.name for g in volume.grids]
    if frames is not None:
        # After the load: the original data block loads the file of frame 0 of a sequence (its
        # frame is set by the depsgraph, at the scene's frame, when the scene is evaluated).
        volume.is_sequence = True
        _set_sequence(volume, *frames)
        volume.sequence_mode = 'EXTEND'

    names = names or blender_names
    if "fluence" not in blender_names and "fluence_rgb" not in blender_names:
        result.warnings.append("%s: no fluence grid (grids: %s)" % (filepath, ", ".join(blender_names)))
    obj = bpy.data.objects.new(name, volume)
    collection.objects.link(obj)
    result.volume = obj
    h = voxel_size_of(volume, metadata)
    result.voxel_size = h
    offset = cycles_offset(volume, h)
    if align != 'CYCLES':
        offset = offset * 0.0
    obj.location = offset
    result.offset = tuple(offset)
    volume.render.precision = 'FULL'
    if "fluence" in blender_names:
        volume.grids.active_index = blender_names.index("fluence")
    obj["caustic_vdb"] = filepath
    obj["caustic_voxel_size"] = h
    if frames is not None:
        obj["caustic_frames"] = "%d-%d" % frames
    obj["caustic_alignment"] = ("cycles: moved by -h/2 (%g)" % (-h / 2) if align == 'CYCLES'
                                else "openvdb: not moved")
    for key in ("caustic_scene_file", "caustic_scene_hash", "caustic_program_version",
                "caustic_direct_light_stored"):
        if key in metadata:
            obj[key] = str(metadata[key])
    # A glTF exported Z-up (+Y Up unticked) bakes without a word, its lights elsewhere (issue 30).
    mismatch = light_mismatch(metadata, scene)
    if mismatch:
        result.warnings.append("%s: %s" % (filepath, mismatch))
    # Issue 32: a bake with store_direct_light_in_media carries the direct light inside fog bounded
    # by interface shapes; Blender's own lamps light that fog too, so it would be counted twice.
    if str(metadata.get("caustic_direct_light_stored", "")).lower() in ("true", "1"):
        result.warnings.append("%s: the grids carry the direct light in bounded media "
                               "(caustic_direct_light_stored): keep Blender's lamps from lighting "
                               "that fog, or rebake without store_direct_light_in_media" % filepath)
    grid = "fluence_rgb" if "fluence_rgb" in blender_names else "fluence"
    volume.materials.append(volume_material(name + ".fluence", grid, scattering))
    # The volume's emission must not light the receivers: their caustic is their own emission.
    obj.visible_diffuse = False
    obj.visible_volume_scatter = False
    obj.visible_shadow = False

    if gn_mesh:
        threshold = gn_threshold
        if threshold is None:
            threshold = 1.0
            vdb = pyopenvdb()
            if vdb is not None and "fluence" in names:
                threshold = 0.1 * vdb.read(filepath, "fluence").evalMinMax()[1]
        result.gn_mesh = add_gn_mesh(obj, threshold, collection)

    applied = []
    for o, shape_names, slots, per_slot, rest in plan:
        notes = []
        for slot, (path, path_frames) in per_slot.items():
            note, warning = apply_lightmap(o, path, slot, caustic_scale, shape_names[slots.index(slot)],
                                           path_frames)
            notes.append(note)
            if warning:
                result.warnings.append(warning)
        if rest:
            if per_slot:
                result.warnings.append("%s: lightmaps for %d of %d material slots; the others get the "
                                       "per-vertex caustic" % (o.name, len(per_slot), len(slots)))
            if frames is not None:
                result.warnings.append("%s: the per-vertex caustic is frame %d's on every frame (it does "
                                       "not follow the sequence); bake lightmaps for it (caustic-bake "
                                       "--lightmap) to animate it" % (o.name, split_frame_number(filepath)[2]))
            note, warning = apply_vertex_caustic(o, filepath, caustic_scale, subdivide, h, rest)
            notes.append(note)
            if warning:
                result.warnings.append(warning)
        applied.append((o.name, "; ".join(notes)))
    result.receivers = applied
    if render_volume is None:
        render_volume = not applied
    obj.hide_render = not render_volume
    if applied and disable_cycles_caustics and hasattr(scene, "cycles"):
        # Cycles' own (path-traced) caustics would add the same light a second time.
        scene.cycles.caustics_reflective = False
        scene.cycles.caustics_refractive = False
    return result


# --------------------------------------------------------------------------------------------
# Blender UI: File > Import > Caustics VDB (.vdb) (defined only inside Blender)

if bpy is not None:
    class IMPORT_OT_caustic_vdb(bpy.types.Operator, ImportHelper):
        """Import caustic-bake grids (.vdb), aligned for Cycles, and put the caustic on the receivers"""
        bl_idname = "import_scene.caustic_vdb"
        bl_label = "Import Caustics VDB"
        bl_options = {'REGISTER', 'UNDO', 'PRESET'}

        filename_ext = ".vdb"
        filter_glob: bpy.props.StringProperty(default="*.vdb", options={'HIDDEN'})
        receivers_mode: bpy.props.EnumProperty(
            name="Receivers",
            items=(('AUTO', "Diffuse meshes", "Every mesh whose materials caustic-bake treats as diffuse"),
                   ('SELECTED', "Selected", "The selected mesh objects"),
                   ('NAMED', "Named", "The objects (or glTF shapes, Floor/0) named below"),
                   ('NONE', "None", "Only import the volume")),
            default='AUTO')
        receiver_names: bpy.props.StringProperty(
            name="Names", description="Comma-separated object or glTF shape names (Floor/0)")
        auto_lightmaps: bpy.props.BoolProperty(
            name="Use lightmaps", default=True,
            description="Use <vdb stem>.lightmap.<shape>.exr beside the .vdb where it exists")
        subdivide: bpy.props.FloatProperty(
            name="Subdivide to", default=0.0, min=0.0, unit='LENGTH',
            description="Per-vertex receivers: split edges longer than this first (0: off; modifies the mesh)")
        caustic_scale: bpy.props.FloatProperty(
            name="Caustic scale", default=1.0, min=0.0,
            description="Factor on the caustic emission (1: consistent with Cycles' own lights)")
        scattering: bpy.props.FloatProperty(
            name="Volume scattering", default=1.0, min=0.0,
            description="Volume material emission sigma_s * fluence / (4 pi), sigma_s in 1/m")
        align: bpy.props.EnumProperty(
            name="Alignment",
            items=(('CYCLES', "Cycles (-h/2)", "Move the volume so that Cycles shows the voxels where OpenVDB has them"),
                   ('OPENVDB', "None", "Leave the volume where Blender puts it")),
            default='CYCLES')
        render_volume: bpy.props.BoolProperty(
            name="Render volume", default=False, description="Show the fluence volume in renders")
        gn_mesh: bpy.props.BoolProperty(
            name="Iso-surface mesh", default=False,
            description="Add a Geometry Nodes mesh of the fluence, placed where OpenVDB has the voxels")
        sequence: bpy.props.BoolProperty(
            name="Sequence", default=True,
            description="A numbered file (caustic-bake --frames): import its run of frames as a volume "
                        "sequence and the lightmaps as image sequences")

        def execute(self, context):
            if self.receivers_mode == 'AUTO':
                receivers = None
            elif self.receivers_mode == 'SELECTED':
                receivers = [o.name for o in context.selected_objects if o.type == 'MESH']
            elif self.receivers_mode == 'NAMED':
                receivers = [n.strip() for n in self.receiver_names.split(",") if n.strip()]
            else:
                receivers = []
            try:
                result = import_caustics(self.filepath, receivers=receivers, auto_lightmaps=self.auto_lightmaps,
                                         subdivide=self.subdivide, caustic_scale=self.caustic_scale,
                                         scattering=self.scattering, align=self.align,
                                         render_volume=True if self.render_volume else None,
                                         gn_mesh=self.gn_mesh, sequence=self.sequence, context=context)
            except CausticVDBError as error:
                self.report({'ERROR'}, str(error))
                return {'CANCELLED'}
            for warning in result.warnings:
                self.report({'WARNING'}, warning)
            self.report({'INFO'}, "Caustics VDB: %s, h = %g; %d receiver(s): %s" % (
                result.volume.name, result.voxel_size, len(result.receivers),
                ", ".join("%s (%s)" % r for r in result.receivers) or "none"))
            return {'FINISHED'}


# --------------------------------------------------------------------------------------------
# The bake button (issue 30, item 4): Properties > Render > Caustics. Exports the scene to a
# temporary glTF (lights on, +Y up), runs caustic-bake on it with its progress as JSON lines
# (caustic-bake --progress-format json, bake/progress.h) shown in Blender's progress bar and
# status line, and imports the result in place of the previous one. Esc cancels: the baker is
# stopped (SIGTERM; its outputs are written to temporary files and renamed only at the end, so
# nothing partial is left) and the scene is left as it was. The bake's scene hash and a
# fingerprint of what the baker reads from Blender (scene_fingerprint) are stored on the scene;
# the panel says when the scene has changed since (a stale bake).

BAKE_TAG = "caustic_bake_button"   # on the objects the bake button imported
BAKE_STAGES = (("light image", 0.0, 0.45), ("rasterizing", 0.45, 0.95), ("writing", 0.95, 1.0))


class CausticBakeCancelled(Exception):
    """The bake was cancelled (Esc, or the caller's cancel callback)."""


def find_caustic_bake(preferred=""):
    """The caustic-bake program: `preferred` (a path), else $CAUSTIC_BAKE, else caustic-bake on PATH."""
    import shutil
    for candidate in (preferred, os.environ.get("CAUSTIC_BAKE", "")):
        if candidate:
            path = os.path.abspath(bpy.path.abspath(candidate)) if bpy is not None else os.path.abspath(candidate)
            if os.path.isfile(path) and os.access(path, os.X_OK):
                return path
            raise CausticVDBError("caustic-bake program %r: no such executable file" % candidate)
    found = shutil.which("caustic-bake")
    if not found:
        raise CausticVDBError("caustic-bake is not on PATH: set the program in Render Properties > Caustics, or "
                              "the CAUSTIC_BAKE environment variable")
    return found


def progress_of(line):
    """(fraction 0..1, text) from one JSON progress line of caustic-bake, or None for other lines."""
    import json
    if not line.startswith('{"progress"'):
        return None
    try:
        stage = json.loads(line)["progress"]
        label, done, total = str(stage["label"]), int(stage["done"]), int(stage["total"])
    except (ValueError, KeyError, TypeError):
        return None
    name = label.rsplit(": ", 1)[-1]
    for key, lo, hi in BAKE_STAGES:
        if name == key:
            part = done / total if total > 0 else 1.0
            return lo + (hi - lo) * min(1.0, max(0.0, part)), "%s %d/%d" % (name, done, total)
    return None


def scene_fingerprint(scene):
    """A hash of what a bake reads from the scene: the renderable meshes (world matrix, vertices,
    faces, smooth flags, material slots), their materials' Principled BSDF inputs, and the lights.
    Not what the import adds (volume objects, the caustic's material nodes and attributes). numpy
    arrays of Blender's own float32 and int data: a million vertices in about 0.1 s."""
    import hashlib
    import numpy as np
    h = hashlib.sha256()

    def floats(values):
        h.update(np.asarray(values, dtype=np.float64).tobytes())

    for obj in sorted(scene.objects, key=lambda o: o.name):
        if obj.type not in ('MESH', 'LIGHT') or obj.hide_render or obj.get(BAKE_TAG):
            continue
        h.update(("%s|%s|" % (obj.type, obj.name)).encode())
        floats([v for row in obj.matrix_world for v in row])
        if obj.type == 'LIGHT':
            light = obj.data
            h.update(light.type.encode())
            floats([light.energy, *light.color, getattr(light, "spot_size", 0.0), getattr(light, "spot_blend", 0.0),
                    getattr(light, "shadow_soft_size", 0.0), getattr(light, "angle", 0.0)])
            continue
        mesh = obj.data
        co = np.empty(3 * len(mesh.vertices), dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        loops = np.empty(len(mesh.loops), dtype=np.int32)
        mesh.loops.foreach_get("vertex_index", loops)
        smooth = np.empty(len(mesh.polygons), dtype=bool)
        mesh.polygons.foreach_get("use_smooth", smooth)
        for array in (co, loops, smooth):
            h.update(array.tobytes())
        for slot in obj.material_slots:
            material = slot.material
            h.update(("slot %s|" % (material.name if material else "")).encode())
            bsdf = _principled_like(material) if material is not None else None
            if bsdf is not None:
                for socket in bsdf.inputs:
                    value = getattr(socket, "default_value", None)
                    if isinstance(value, (int, float)):
                        floats([value])
                    elif value is not None and hasattr(value, "__len__"):
                        floats(list(value))
    return h.hexdigest()


def light_mismatch(metadata, scene):
    """A warning when the lights in a bake's metadata are not Blender's (a glTF exported Z-up:
    +Y Up unticked, which the baker reads as Y-up), else None. Checked only for bakes of glTF
    files, against a scene that has lights."""
    from mathutils import Vector
    source = str(metadata.get("caustic_scene_file", "")).lower()
    if not source.endswith((".gltf", ".glb")):
        return None
    lights = [o for o in scene.objects if o.type == 'LIGHT' and not o.hide_render]
    if not lights:
        return None
    extent = max([1.0] + [abs(c) for o in scene.objects for c in o.matrix_world.translation])
    count = int(metadata.get("caustic_light_count", 0))
    for i in range(count):
        key = "caustic_light%d_" % i
        kind = str(metadata.get(key + "type", ""))
        if kind in ("point", "spot") and key + "position" in metadata:
            p = Vector(tuple(metadata[key + "position"]))
            nearest = min((o.matrix_world.translation - p).length for o in lights)
            if nearest > 1e-4 * extent:
                return ("the bake's light %r at (%.4g, %.4g, %.4g) is %.3g m from every Blender light: was the glTF "
                        "exported with +Y Up unticked? Export with +Y Up (the Bake caustics button does)"
                        % (str(metadata.get(key + "name", i)), p.x, p.y, p.z, nearest))
        elif kind == "directional" and key + "direction" in metadata:
            d = Vector(tuple(metadata[key + "direction"])).normalized()
            suns = [o for o in lights if o.data.type == 'SUN']
            best = max(((o.matrix_world.to_3x3() @ Vector((0.0, 0.0, -1.0))).normalized().dot(d) for o in suns),
                       default=-1.0)
            if best < math.cos(math.radians(0.1)):
                return ("the bake's sun %r shines along (%.4g, %.4g, %.4g), no Blender sun does: was the glTF "
                        "exported with +Y Up unticked? Export with +Y Up (the Bake caustics button does)"
                        % (str(metadata.get(key + "name", i)), d.x, d.y, d.z))
    return None


def _bake_outputs(scene, settings):
    """The .vdb path and the lightmaps ({key for import_caustics: exr path}, with the --lightmap
    arguments) of a bake-button bake."""
    out = settings.output if settings is not None else ""
    if not out:
        out = "//caustics/caustics.vdb"
    if out.startswith("//") and not bpy.data.filepath:
        import tempfile
        out = os.path.join(tempfile.gettempdir(), "caustics-bake", out[2:])
    out = os.path.abspath(bpy.path.abspath(out))
    if not out.lower().endswith(".vdb"):
        out += ".vdb"
    maps, arguments = {}, []
    if settings is None or settings.lightmaps:
        for obj in scene.objects:
            if obj.type != 'MESH' or obj.hide_render or obj.get(BAKE_TAG) or not is_diffuse_receiver(obj):
                continue
            if not obj.data.uv_layers:
                continue
            slots = used_material_slots(obj)
            for p in range(len(slots)):
                shape = "%s/%d" % (obj.data.name, p)
                path = default_lightmap_path(out, "%s/%d" % (obj.name, p))
                maps[shape] = path
                arguments += ["--lightmap", "%s/%d=%s" % (obj.name, p, path)]
        if arguments and settings is not None:
            arguments += ["--lightmap-resolution", str(settings.lightmap_resolution)]
    return out, maps, arguments


class BakeProcess:
    """caustic-bake running on an exported glTF: start(), then poll() until it returns the exit
    status; progress (fraction, text) as the baker reports it; cancel() stops it."""

    def __init__(self, command):
        import subprocess
        import threading
        self.command = command
        self.fraction, self.text = 0.0, "starting"
        self.reported = False  # a progress line has come
        self.lines = []
        self._process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                         stderr=subprocess.STDOUT, text=True, errors="replace", bufsize=1)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self):
        for line in self._process.stdout:
            line = line.rstrip("\n")
            progress = progress_of(line)
            if progress is not None:
                self.fraction, self.text = max(self.fraction, progress[0]), progress[1]
                self.reported = True
            elif line:
                self.lines.append(line)

    def poll(self):
        status = self._process.poll()
        if status is not None:
            self._reader.join(timeout=5.0)
        return status

    def wait(self):
        self._process.wait()
        self._reader.join(timeout=5.0)
        return self._process.returncode

    def cancel(self):
        if self._process.poll() is None:
            self._process.terminate()  # SIGTERM: the baker removes its temporary outputs
            try:
                self._process.wait(timeout=30)
            except Exception:
                self._process.kill()
                self._process.wait()
        self._reader.join(timeout=5.0)

    def error(self):
        errors = [l for l in self.lines if "error" in l]
        return (errors or self.lines or ["exit status %s" % self._process.returncode])[-1]


class CausticBake:
    """One bake-button bake: prepare() exports the scene and starts caustic-bake; finish() imports
    its result in place of the previous one; abort() cancels it and removes the export."""

    def __init__(self, context, settings=None, executable=None, extra_args=()):
        import shlex
        import tempfile
        self.context = context
        self.scene = context.scene
        self.settings = settings
        program = find_caustic_bake(executable if executable is not None else (settings.executable if settings else ""))
        self.fingerprint = scene_fingerprint(self.scene)
        self.folder = tempfile.mkdtemp(prefix="caustic-bake-")
        self.gltf = os.path.join(self.folder, "scene.gltf")
        try:
            # Lights on (KHR_lights_punctual), +Y up (the baker converts to Z up), modifiers applied.
            bpy.ops.export_scene.gltf(filepath=self.gltf, export_format='GLTF_SEPARATE', export_lights=True,
                                      export_yup=True, export_apply=True, export_cameras=False)
        except Exception as error:
            self._remove_folder()
            raise CausticVDBError("the glTF export failed: %s" % error)
        try:
            self.vdb, self.lightmaps, arguments = _bake_outputs(self.scene, settings)
            os.makedirs(os.path.dirname(self.vdb), exist_ok=True)
            command = [program, self.gltf, "-o", self.vdb, "--progress-format", "json"] + arguments
            if settings is not None:
                command += ["--quality", settings.quality.lower()]
                command += shlex.split(settings.extra_args)
            command += list(extra_args)
            self.process = BakeProcess(command)
        except (OSError, ValueError) as error:  # the output folder, the arguments' quotes, the program
            self._remove_folder()
            raise CausticVDBError("cannot start caustic-bake: %s" % error)

    def _remove_folder(self):
        import shutil
        shutil.rmtree(self.folder, ignore_errors=True)

    def abort(self):
        self.process.cancel()
        self._remove_folder()

    def finish(self):
        """Import the finished bake (raises CausticVDBError when the baker failed)."""
        status = self.process.wait()
        if status != 0:
            self._remove_folder()
            raise CausticVDBError("caustic-bake failed (exit status %d): %s" % (status, self.process.error()))
        # The new import first, then the old one removed: a failed import leaves the old in place.
        previous = [o.name for o in self.scene.objects if o.get(BAKE_TAG)]
        try:
            result = import_caustics(self.vdb, receivers=None, lightmaps=self.lightmaps, auto_lightmaps=False,
                                     context=self.context, name="Caustics")
        except CausticVDBError:
            self._remove_folder()
            raise
        remove_bake_button_import(self.scene, previous)
        for obj in (result.volume, result.gn_mesh):
            if obj is not None:
                obj[BAKE_TAG] = True
        result.volume.name = result.volume.data.name = "Caustics"
        metadata = read_file_metadata(self.vdb)
        store = self.scene
        store["caustic_bake_vdb"] = self.vdb
        store["caustic_bake_scene_hash"] = str(metadata.get("caustic_scene_hash", ""))
        store["caustic_bake_fingerprint"] = self.fingerprint
        store["caustic_bake_warnings"] = "\n".join(result.warnings)
        _stale_cache.clear()
        self._remove_folder()
        return result


def remove_bake_button_import(scene, names=None):
    """Remove what an earlier bake-button bake imported (its volume object and data); `names`:
    only those objects."""
    for obj in [o for o in scene.objects if o.get(BAKE_TAG) and (names is None or o.name in names)]:
        data = obj.data
        bpy.data.objects.remove(obj, do_unlink=True)
        if data is not None and data.users == 0 and isinstance(data, bpy.types.Volume):
            bpy.data.volumes.remove(data)


_stale_cache = {}


def bake_is_stale(scene):
    """None when the scene has no bake-button bake; else whether the scene changed since it."""
    stored = scene.get("caustic_bake_fingerprint")
    if not stored:
        return None
    key = scene.name
    if key not in _stale_cache:
        _stale_cache[key] = scene_fingerprint(scene) != stored
    return _stale_cache[key]


def bake_caustics(context=None, *, settings=None, executable=None, extra_args=(), progress=None, cancel=None):
    """The bake button without the UI, blocking: export, bake, import. progress(fraction, text)
    is called as the baker reports (its JSON progress lines); cancel() returning True stops the bake (CausticBakeCancelled,
    the scene as it was). Returns the ImportResult; raises CausticVDBError."""
    import time
    context = context or bpy.context
    job = CausticBake(context, settings, executable, extra_args)
    last = None
    while job.process.poll() is None:
        if cancel is not None and cancel():
            job.abort()
            raise CausticBakeCancelled("cancelled")
        if progress is not None and job.process.reported and (job.process.fraction, job.process.text) != last:
            last = (job.process.fraction, job.process.text)
            progress(*last)
        time.sleep(0.05)
    if progress is not None:
        progress(job.process.fraction, job.process.text)
    return job.finish()


if bpy is not None:
    def _stale_handler(scene, depsgraph=None):
        _stale_cache.clear()

    class CausticBakeSettings(bpy.types.PropertyGroup):
        executable: bpy.props.StringProperty(
            name="Program", subtype='FILE_PATH',
            description="caustic-bake (empty: $CAUSTIC_BAKE, else caustic-bake on PATH)")
        quality: bpy.props.EnumProperty(
            name="Quality",
            items=(('DRAFT', "Draft", "caustic-bake --quality draft"),
                   ('DEFAULT', "Default", "caustic-bake --quality default"),
                   ('FINAL', "Final", "caustic-bake --quality final")),
            default='DEFAULT')
        output: bpy.props.StringProperty(
            name="Output", subtype='FILE_PATH', default="//caustics/caustics.vdb",
            description="The .vdb to write (its lightmaps go beside it); replaced by every bake")
        lightmaps: bpy.props.BoolProperty(
            name="Lightmaps", default=True,
            description="Bake a lightmap for every diffuse mesh with UVs (else the caustic is sampled per vertex)")
        lightmap_resolution: bpy.props.IntProperty(name="Lightmap size", default=512, min=16, max=8192)
        extra_args: bpy.props.StringProperty(
            name="Arguments", description="More caustic-bake options (e.g. --voxel-size 0.01)")

    class CAUSTIC_OT_bake(bpy.types.Operator):
        """Export the scene, bake its caustics with caustic-bake and import them (Esc cancels)"""
        bl_idname = "caustic.bake"
        bl_label = "Bake Caustics"

        _job = None
        _timer = None

        def execute(self, context):  # blocking (scripts, blender -b)
            wm = context.window_manager
            wm.progress_begin(0, 1000)
            try:
                result = bake_caustics(context, settings=context.scene.caustic_bake,
                                       progress=lambda f, t: wm.progress_update(int(1000 * f)))
            except CausticVDBError as error:
                self.report({'ERROR'}, str(error))
                return {'CANCELLED'}
            finally:
                wm.progress_end()
            return self._done(result)

        def _done(self, result):
            for warning in result.warnings:
                self.report({'WARNING'}, warning)
            self.report({'INFO'}, "Caustics baked: %s; receivers: %s" % (
                bpy.path.basename(result.volume["caustic_vdb"]),
                ", ".join(name for name, _ in result.receivers) or "none"))
            return {'FINISHED'}

        def invoke(self, context, event):
            try:
                self._job = CausticBake(context, context.scene.caustic_bake)
            except CausticVDBError as error:
                self.report({'ERROR'}, str(error))
                return {'CANCELLED'}
            wm = context.window_manager
            self._timer = wm.event_timer_add(0.1, window=context.window)
            wm.progress_begin(0, 1000)
            wm.modal_handler_add(self)
            return {'RUNNING_MODAL'}

        def _end(self, context):
            wm = context.window_manager
            wm.progress_end()
            if self._timer is not None:
                wm.event_timer_remove(self._timer)
            context.workspace.status_text_set(None)

        def modal(self, context, event):
            if event.type == 'ESC':
                self._job.abort()
                self._end(context)
                self.report({'WARNING'}, "Caustics bake cancelled: the scene is as it was")
                return {'CANCELLED'}
            if event.type != 'TIMER':
                return {'PASS_THROUGH'}
            process = self._job.process
            context.window_manager.progress_update(int(1000 * process.fraction))
            context.workspace.status_text_set("Baking caustics: %s (%d%%), Esc to cancel" % (
                process.text, int(100 * process.fraction)))
            if process.poll() is None:
                return {'RUNNING_MODAL'}
            self._end(context)
            try:
                result = self._job.finish()
            except CausticVDBError as error:
                self.report({'ERROR'}, str(error))
                return {'CANCELLED'}
            return self._done(result)

    class CAUSTIC_PT_bake(bpy.types.Panel):
        bl_label = "Caustics"
        bl_space_type = 'PROPERTIES'
        bl_region_type = 'WINDOW'
        bl_context = "render"

        def draw(self, context):
            layout = self.layout
            settings = context.scene.caustic_bake
            layout.prop(settings, "quality")
            layout.prop(settings, "output")
            row = layout.row()
            row.prop(settings, "lightmaps")
            sub = row.row()
            sub.enabled = settings.lightmaps
            sub.prop(settings, "lightmap_resolution", text="Size")
            layout.prop(settings, "extra_args")
            layout.prop(settings, "executable")
            layout.operator(CAUSTIC_OT_bake.bl_idname, icon='LIGHT_SUN')
            stale = bake_is_stale(context.scene)
            if stale is None:
                layout.label(text="Not baked yet")
            elif stale:
                layout.label(text="The scene changed since the bake: bake again", icon='ERROR')
            else:
                layout.label(text="Baked: " + bpy.path.basename(context.scene.get("caustic_bake_vdb", "")),
                             icon='CHECKMARK')
            for warning in str(context.scene.get("caustic_bake_warnings", "")).splitlines():
                layout.label(text=warning, icon='ERROR')



def menu_func_import(self, context):
    self.layout.operator(IMPORT_OT_caustic_vdb.bl_idname, text="Caustics VDB (.vdb)")


def register():
    bpy.utils.register_class(IMPORT_OT_caustic_vdb)
    bpy.types.TOPBAR_MT_file_import.append(menu_func_import)
    bpy.utils.register_class(CausticBakeSettings)
    bpy.types.Scene.caustic_bake = bpy.props.PointerProperty(type=CausticBakeSettings)
    bpy.utils.register_class(CAUSTIC_OT_bake)
    bpy.utils.register_class(CAUSTIC_PT_bake)
    bpy.app.handlers.depsgraph_update_post.append(_stale_handler)


def unregister():
    if _stale_handler in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_stale_handler)
    bpy.utils.unregister_class(CAUSTIC_PT_bake)
    bpy.utils.unregister_class(CAUSTIC_OT_bake)
    del bpy.types.Scene.caustic_bake
    bpy.utils.unregister_class(CausticBakeSettings)
    bpy.types.TOPBAR_MT_file_import.remove(menu_func_import)
    bpy.utils.unregister_class(IMPORT_OT_caustic_vdb)


# --------------------------------------------------------------------------------------------
# Headless: blender -b SCENE.blend --python caustic_vdb.py -- --vdb BAKE.vdb ...

def main(argv):
    import argparse
    parser = argparse.ArgumentParser(
        prog="blender -b SCENE.blend --python caustic_vdb.py --",
        description="Import a caustic-bake .vdb into the open scene and put the caustic on the receivers.")
    parser.add_argument("--vdb", required=True, help="the .vdb written by caustic-bake")
    parser.add_argument("--receiver", action="append", metavar="NAME",
                        help="receiver object or glTF shape name (Floor/0); repeat for several; "
                             "default: every diffuse mesh")
    parser.add_argument("--no-receivers", action="store_true", help="only import the volume")
    parser.add_argument("--lightmap", action="append", metavar="NAME=FILE.exr",
                        help="a lightmap for a receiver (NAME alone: the default path beside the .vdb; "
                             "FILE.exr alone: the receiver named in its header)")
    parser.add_argument("--no-auto-lightmaps", action="store_true",
                        help="do not pick up <vdb stem>.lightmap.<shape>.exr by themselves")
    parser.add_argument("--subdivide", type=float, default=0.0, metavar="L",
                        help="per-vertex receivers: split edges longer than L (world units) first")
    parser.add_argument("--scale", type=float, default=1.0, help="factor on the caustic emission")
    parser.add_argument("--scattering", type=float, default=1.0,
                        help="volume emission sigma_s * fluence / (4 pi), sigma_s in 1/m")
    parser.add_argument("--align", choices=("cycles", "openvdb"), default="cycles")
    parser.add_argument("--render-volume", action="store_true", help="show the volume in renders")
    parser.add_argument("--gn-mesh", action="store_true", help="add the Geometry Nodes iso-surface helper")
    parser.add_argument("--gn-threshold", type=float, default=None)
    parser.add_argument("--keep-cycles-caustics", action="store_true",
                        help="leave Cycles' caustics filter options as they are")
    parser.add_argument("--no-sequence", action="store_true",
                        help="import only this file, not the numbered frames beside it (caustic-bake --frames) "
                             "as a volume and lightmap sequence")
    parser.add_argument("--save", metavar="OUT.blend", help="save the scene")
    parser.add_argument("--render", metavar="OUT.png", help="render a still with the scene's settings")
    args = parser.parse_args(argv)
    receivers = [] if args.no_receivers else args.receiver
    try:
        result = import_caustics(args.vdb, receivers=receivers, lightmaps=args.lightmap,
                                 auto_lightmaps=not args.no_auto_lightmaps, subdivide=args.subdivide,
                                 caustic_scale=args.scale, scattering=args.scattering,
                                 align=args.align.upper(), render_volume=True if args.render_volume else None,
                                 gn_mesh=args.gn_mesh, gn_threshold=args.gn_threshold,
                                 disable_cycles_caustics=not args.keep_cycles_caustics,
                                 sequence=not args.no_sequence)
    except CausticVDBError as error:
        print("caustic_vdb: error: %s" % error, file=sys.stderr)
        return 1
    print("caustic_vdb: %s: volume %s, voxel size %g, moved by %s%s" % (
        args.vdb, result.volume.name, result.voxel_size, tuple(round(c, 9) for c in result.offset),
        ", sequence of frames %d-%d" % result.frames if result.frames else ""))
    for name, what in result.receivers:
        print("caustic_vdb: receiver %s: %s" % (name, what))
    for warning in result.warnings:
        print("caustic_vdb: warning: %s" % warning, file=sys.stderr)
    if args.save:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.save))
        print("caustic_vdb: saved %s" % os.path.abspath(args.save))
    if args.render:
        bpy.context.scene.render.filepath = os.path.abspath(args.render)
        bpy.ops.render.render(write_still=True)
        print("caustic_vdb: rendered %s" % os.path.abspath(args.render))
    return 0


if __name__ == "__main__":
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    status = main(argv)
    if status and bpy.app.background:
        # blender -b --python exits with 0 whatever the script did: exit with the script's status.
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
