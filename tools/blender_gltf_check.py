"""Imports a GLB written by `expressgesture generate -o out.glb` into Blender and reports what
Blender made of it: armature bones (= the skin's joints), skinned meshes, the action's frame
count, the Schedule in the asset's extras; optionally renders one frame to a PNG.

Run with Blender 3.4+ (Debian's `blender` package; the glTF importer ships with it):

    blender --background --factory-startup --python tools/blender_gltf_check.py -- OUT.glb \
        [--render FRAME.png --frame N]

Prints one JSON object on stdout (the line starting with `{"glb"`) and exits 1 when the import
fails or yields no armature, no skinned mesh or no animation. Not part of CI (Blender is large);
the GLB's structural check in CI is the Khronos validator.
"""
import json
import math
import struct
import sys

import bpy
import numpy

# Debian's Blender 3.4 importer still says `numpy.bool`, an alias NumPy 1.24 (Debian 12's)
# removed; give it back for this process so the stock importer runs unchanged.
if not hasattr(numpy, "bool"):
    numpy.bool = bool


def glb_json(path):
    """The GLB's JSON chunk (the Schedule lives in asset.extras, fps in there)."""
    with open(path, "rb") as f:
        magic, version, _length = struct.unpack("<4sII", f.read(12))
        if magic != b"glTF" or version != 2:
            raise SystemExit(f"{path}: not a glTF 2.0 binary file")
        chunk_length, chunk_type = struct.unpack("<I4s", f.read(8))
        if chunk_type != b"JSON":
            raise SystemExit(f"{path}: the first chunk is not JSON")
        return json.loads(f.read(chunk_length))


def main(argv):
    args = argv[argv.index("--") + 1 :] if "--" in argv else []
    if not args:
        raise SystemExit("usage: blender -b --python blender_gltf_check.py -- FILE.glb [--render OUT.png --frame N]")
    path = args[0]
    render = args[args.index("--render") + 1] if "--render" in args else None
    frame = int(args[args.index("--frame") + 1]) if "--frame" in args else None

    document = glb_json(path)
    schedule = (document.get("asset") or {}).get("extras") or {}
    fps = schedule.get("fps", 30.0)
    scene = bpy.context.scene
    # Blender keys animation in frames of the scene's rate: make it the GLB's, so that key k of
    # the file lands on frame k.
    scene.render.fps = int(round(fps))
    scene.render.fps_base = scene.render.fps / fps

    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj, do_unlink=True)
    result = bpy.ops.import_scene.gltf(filepath=path)
    report = {"glb": path, "import": sorted(result)}

    armatures = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    skinned = [
        m.name
        for m in meshes
        if any(mod.type == "ARMATURE" and mod.object is not None for mod in m.modifiers)
        and len(m.vertex_groups) > 0
    ]
    bones = [b.name for a in armatures for b in a.data.bones]
    actions = [a for a in bpy.data.actions]
    frames = None
    if actions:
        start, end = actions[0].frame_range
        frames = int(round(end - start)) + 1
    report.update(
        {
            "armatures": len(armatures),
            "bones": len(bones),
            "bone_names": bones,
            "meshes": [m.name for m in meshes],
            "skinned_meshes": skinned,
            "vertex_groups": max((len(m.vertex_groups) for m in meshes), default=0),
            "actions": [a.name for a in actions],
            "frames": frames,
            "scene_fps": fps,
            "schedule_schema": schedule.get("schema"),
            "schedule_gestures": len(schedule.get("gestures", [])),
            "audio_duration_s": (schedule.get("audio") or {}).get("duration_s"),
        }
    )

    if render:
        if frame is not None:
            scene.frame_set(frame)
        # The character faces glTF +Z, which Blender's importer turns into −Y: look at it from
        # there, a little from the side, with a sun over the camera's shoulder.
        camera_data = bpy.data.cameras.new("camera")
        camera = bpy.data.objects.new("camera", camera_data)
        scene.collection.objects.link(camera)
        # Aimed at the pelvis of the frame shown, wherever the root has walked to.
        armature = armatures[0]
        hips = armature.matrix_world @ armature.pose.bones[0].head
        target = bpy.data.objects.new("target", None)
        scene.collection.objects.link(target)
        target.location = (hips.x, hips.y, hips.z + 0.25)
        camera.location = (hips.x + 1.3, hips.y - 3.2, hips.z + 0.45)
        aim = camera.constraints.new(type="TRACK_TO")
        aim.target = target
        aim.track_axis = "TRACK_NEGATIVE_Z"
        aim.up_axis = "UP_Y"
        camera_data.lens = 45
        scene.camera = camera
        sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", type="SUN"))
        sun.rotation_euler = (math.radians(50), 0.0, math.radians(30))
        sun.data.energy = 4.0
        scene.collection.objects.link(sun)
        bpy.ops.mesh.primitive_plane_add(size=6, location=(0, 0, 0))
        world = bpy.data.worlds.new("world")
        world.color = (0.8, 0.82, 0.85)
        scene.world = world
        scene.render.engine = "CYCLES"
        scene.cycles.device = "CPU"
        scene.cycles.samples = 16
        scene.cycles.use_denoising = False
        scene.render.resolution_x = 480
        scene.render.resolution_y = 640
        scene.render.filepath = render
        bpy.ops.render.render(write_still=True)
        report["rendered"] = render
        report["rendered_frame"] = scene.frame_current

    print(json.dumps(report))
    ok = armatures and skinned and actions
    sys.stdout.flush()
    if not ok:
        raise SystemExit(1)


main(sys.argv)
