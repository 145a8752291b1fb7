"""Exports the Blender-made glTF scenes of data/scenes/blender/ (issue 30: defaults measured on files
exported by Blender, as a user makes them), with Blender's own glTF exporter and its defaults but
for Include > Punctual Lights and +Y up, which the add-on's export sets too.

  blender --background --factory-startup --python tools/make_blender_scenes.py -- data/scenes/blender

blender_glass_sphere.gltf  a smooth-shaded UV sphere of clear glass (IOR 1.5) resting on a 4 m floor,
                           a 500 W point light above and off its axis, a camera
blender_torus_spot.gltf    a clear glass torus tilted 30 degrees on the floor, under an off-axis
                           40-degree spot (300 W, blend 0.15) and a sun (2 W/m^2) from the side, a camera
"""
import math
import os
import sys

import bpy


def material(name, glass):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    bsdf = m.node_tree.nodes["Principled BSDF"]
    if glass:
        bsdf.inputs["Base Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        bsdf.inputs["Transmission"].default_value = 1.0
        bsdf.inputs["IOR"].default_value = 1.5
        bsdf.inputs["Roughness"].default_value = 0.0
    else:
        bsdf.inputs["Base Color"].default_value = (0.8, 0.8, 0.8, 1.0)
        bsdf.inputs["Roughness"].default_value = 1.0
        bsdf.inputs["Specular"].default_value = 0.0
    return m


def floor(size):
    bpy.ops.mesh.primitive_plane_add(size=size)
    f = bpy.context.object
    f.name = "Floor"
    f.data.name = "Plane"  # Blender's own mesh name; the object's is what the outliner shows
    f.data.materials.append(material("floor", False))


def light(kind, name, energy, location, rotation=(0.0, 0.0, 0.0)):
    data = bpy.data.lights.new(name, kind)
    data.energy = energy
    if kind != 'SUN':
        data.shadow_soft_size = 0.0
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    obj.rotation_euler = rotation
    bpy.context.scene.collection.objects.link(obj)
    return data


def aim(location, target):
    """Euler rotation that points a light's -Z from `location` at `target`."""
    from mathutils import Vector
    d = Vector(target) - Vector(location)
    return d.to_track_quat('-Z', 'Y').to_euler()


def camera(location, target):
    data = bpy.data.cameras.new("Camera")
    data.lens = 35.0
    obj = bpy.data.objects.new("Camera", data)
    obj.location = location
    from mathutils import Vector
    obj.rotation_euler = (Vector(target) - Vector(location)).to_track_quat('-Z', 'Y').to_euler()
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj
    bpy.context.scene.render.resolution_x, bpy.context.scene.render.resolution_y = 480, 360


def export(folder, name):
    bpy.ops.export_scene.gltf(filepath=os.path.join(folder, name), export_format='GLTF_SEPARATE',
                              export_lights=True, export_yup=True, export_apply=True, export_cameras=True)


def glass_sphere(folder):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    floor(4.0)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=32, radius=0.5, location=(0.0, 0.0, 0.5))
    s = bpy.context.object
    s.name = "GlassBall"
    bpy.ops.object.shade_smooth()
    s.data.materials.append(material("glass", True))
    light('POINT', "Lamp", 500.0, (0.8, -0.5, 3.0))
    camera((1.6, 2.4, 2.2), (-0.2, -0.3, 0.2))
    export(folder, "blender_glass_sphere.gltf")


def torus_spot(folder):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    floor(4.0)
    bpy.ops.mesh.primitive_torus_add(major_radius=0.5, minor_radius=0.15, major_segments=64, minor_segments=24,
                                     location=(0.0, 0.0, 0.15 + 0.5 * math.sin(math.radians(30.0)) + 0.02),
                                     rotation=(math.radians(30.0), 0.0, math.radians(20.0)))
    t = bpy.context.object
    t.name = "GlassTorus"
    bpy.ops.object.shade_smooth()
    t.data.materials.append(material("glass", True))
    spot_at = (1.2, -0.9, 2.4)
    spot = light('SPOT', "Spot", 300.0, spot_at, aim(spot_at, (0.0, 0.0, 0.3)))
    spot.spot_size = math.radians(40.0)
    spot.spot_blend = 0.15
    camera((-1.4, 2.4, 2.3), (0.2, -0.4, 0.2))
    light('SUN', "Sun", 2.0, (0.0, 0.0, 5.0), (math.radians(35.0), 0.0, math.radians(-60.0)))
    export(folder, "blender_torus_spot.gltf")


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    folder = os.path.abspath(argv[0] if argv else os.path.join(os.path.dirname(__file__), "..", "data", "scenes", "blender"))
    os.makedirs(folder, exist_ok=True)
    glass_sphere(folder)
    torus_spot(folder)


main()
