"""The Blender add-on in Debian's Blender, headless (tests/blender/run.sh runs it):
  blender -b --factory-startup --python-exit-code 1 --python test_bake.py -- ADDON_ZIP WAV OUT_DIR

- installs the add-on's zip and enables it, as a user does;
- a mesh with the 12 ARKit-named shape keys: "Bake speech" on a real utterance at 24, 30 and 60 fps;
  one F-curve a shape key with one key a frame of analyze(...).at_fps(fps), values r >= 0.99 (and equal
  to float precision) against it; baking again replaces the F-curves (none doubled); undo of a bake
  brings back the one before; the jaw bone of an armature keyed from jawOpen;
- exports glTF (GLB, with its morph animation) and imports it back: the jawOpen animation survives
  (its keys and values) (Rhubarb's issue #177 is about losing it);
- a mesh with VRM 1.0 names (aa ih ou ee oh) and one with a mapping ("jawOpen=MouthOpen") bake too;
- bad input: no sound file, a file that is not audio, a mapping to a missing key: the operator
  cancels with an error naming it and leaves the earlier bake alone;
- writes OUT_DIR/blender-bake.svg: the baked jawOpen and aa curves over the frames.
"""
import math
import os
import sys

import bpy

argv = sys.argv[sys.argv.index("--") + 1:]
ZIP, WAV, OUT = argv[0], argv[1], argv[2]
ARKIT = ["jawOpen", "mouthClose", "mouthFunnel", "mouthPucker", "mouthStretchLeft", "mouthStretchRight", "mouthSmileLeft",
         "mouthSmileRight", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft", "mouthUpperUpRight"]
failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)


def pearson(a, b):
    n = len(a)
    ma, mb = sum(a) / n, sum(b) / n
    sab = sum((x - ma) * (y - mb) for x, y in zip(a, b))
    saa = sum((x - ma) ** 2 for x in a)
    sbb = sum((y - mb) ** 2 for y in b)
    return sab / math.sqrt(saa * sbb) if saa > 0 and sbb > 0 else 0.0


def mesh_with_keys(name, keys):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)
    o = bpy.context.object
    o.name = name
    o.shape_key_add(name="Basis")
    for i, k in enumerate(keys):
        kb = o.shape_key_add(name=k)
        for v in kb.data:
            v.co.z += 0.01 * (i + 1)
    return o


def curve(obj, key):
    act = obj.data.shape_keys.animation_data.action
    fc = act.fcurves.find('key_blocks["%s"].value' % key)
    return None if fc is None else [tuple(k.co) for k in fc.keyframe_points]


def bake(obj):
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    return bpy.ops.speechface.bake()


# install and enable, as a user does
bpy.ops.preferences.addon_install(filepath=ZIP, overwrite=True)
bpy.ops.preferences.addon_enable(module="speechface_bake")
import speechface_bake  # noqa: E402
from speechface_bake import speechface as sf  # noqa: E402  (the package inside the add-on)

check(hasattr(bpy.ops.speechface, "bake"), "the add-on registers speechface.bake")
samples, rate = sf.read_audio(WAV)
frames60 = sf.analyze(samples, rate)
scene = bpy.context.scene
scene.frame_start = 1

o = mesh_with_keys("Head", ARKIT)
o.speechface.filepath = WAV
for fps in (24, 30, 60):
    scene.render.fps, scene.render.fps_base = fps, 1.0
    r = bake(o)
    check(r == {"FINISHED"}, "bake at %d fps: %s" % (fps, r))
    ref = frames60.at_fps(fps)
    got = curve(o, "jawOpen")
    want = ref.control("jawOpen").tolist()
    check(got is not None and len(got) == len(ref), "%d fps: one key a frame (%s keys, %d frames)" % (fps, got and len(got), len(ref)))
    if got:
        vals = [v for _, v in got]
        rr = pearson(vals, want)
        dmax = max(abs(a - b) for a, b in zip(vals, want))
        check(rr >= 0.99 and dmax < 1e-6, "%d fps: jawOpen r %.6f against analyze().at_fps(%d), max difference %.2e" % (fps, rr, fps, dmax))
        check(got[0][0] == scene.frame_start and got[-1][0] == scene.frame_start + len(ref) - 1, "%d fps: keys from frame %d to %d" % (fps, got[0][0], got[-1][0]))
    n_curves = len(o.data.shape_keys.animation_data.action.fcurves)
    check(n_curves == len(ARKIT), "%d fps: %d F-curves for %d shape keys (a re-bake replaces)" % (fps, n_curves, len(ARKIT)))

# the jaw bone of a rig
bpy.ops.object.armature_add()
arm = bpy.context.object
arm.name = "Rig"
bpy.ops.object.mode_set(mode="EDIT")
arm.data.edit_bones[0].name = "jaw"
bpy.ops.object.mode_set(mode="OBJECT")
o.speechface.jaw_armature, o.speechface.jaw_bone, o.speechface.jaw_degrees = arm, "jaw", 20.0
scene.render.fps = 30
check(bake(o) == {"FINISHED"}, "bake with the jaw bone")
jaw = arm.animation_data.action.fcurves.find('pose.bones["jaw"].rotation_euler', index=0)
ref30 = frames60.at_fps(30).control("jawOpen").tolist()
check(jaw is not None and len(jaw.keyframe_points) == len(ref30) and
      max(abs(k.co[1] - math.radians(20) * j) for k, j in zip(jaw.keyframe_points, ref30)) < 1e-6,
      "the jaw bone's X rotation is jawOpen x 20 degrees at every frame")
o.speechface.jaw_armature = None

# undo brings back the bake before
scene.render.fps = 24
bake(o)
before = curve(o, "jawOpen")
bpy.ops.ed.undo_push(message="24 fps bake")
scene.render.fps = 60
bake(o)
bpy.ops.ed.undo_push(message="60 fps bake")
after = curve(o, "jawOpen")
bpy.ops.ed.undo()
o, scene = bpy.data.objects["Head"], bpy.context.scene  # undo rebuilds the data: take them again
undone = curve(o, "jawOpen")
check(len(after) != len(before) and undone is not None and len(undone) == len(before), "undo of the 60 fps bake brings back the 24 fps one (%d -> %d -> %s keys)" % (len(before), len(after), undone and len(undone)))

# bad input: cancelled, named, and the bake before left alone
scene.render.fps = 24
bake(o)
kept = curve(o, "jawOpen")
for what, setup in (("no file", lambda: setattr(o.speechface, "filepath", "")),
                    ("not audio", lambda: setattr(o.speechface, "filepath", ZIP)),
                    ("a mapping to a missing key", lambda: (setattr(o.speechface, "filepath", WAV), setattr(o.speechface, "mapping", "jawOpen=NoSuchKey")))):
    setup()
    try:
        r = bake(o)
    except RuntimeError as e:  # an operator's ERROR report raises in background mode
        r, msg = {"CANCELLED"}, str(e)
    else:
        msg = ""
    check(r == {"CANCELLED"} and curve(o, "jawOpen") == kept, "%s: cancelled (%s), the earlier bake kept" % (what, msg.strip().splitlines()[-1] if msg else r))
o.speechface.mapping = ""
o.speechface.filepath = WAV

# glTF out and back in: the morph animation survives
scene.render.fps = 30
bake(o)
baked = curve(o, "jawOpen")
glb = os.path.join(OUT, "head.glb")
for other in [x for x in bpy.data.objects if x.name != "Head"]:
    bpy.data.objects.remove(other)
bpy.ops.object.select_all(action="DESELECT")
o.select_set(True)
bpy.ops.export_scene.gltf(filepath=glb, export_format="GLB", use_selection=True, export_animations=True, export_morph=True)
check(os.path.getsize(glb) > 1000, "exported %s (%d bytes)" % (glb, os.path.getsize(glb)))
bpy.ops.wm.read_factory_settings(use_empty=True)
import numpy  # noqa: E402
if not hasattr(numpy, "bool"):  # Debian's Blender 3.4 glTF importer calls numpy.bool, gone in numpy 1.24
    numpy.bool = bool
bpy.ops.import_scene.gltf(filepath=glb)
imported = [x for x in bpy.data.objects if x.type == "MESH" and x.data.shape_keys]
check(len(imported) == 1, "the GLB imports one mesh with shape keys")
if imported:
    keys = imported[0].data.shape_keys
    act = keys.animation_data.action if keys.animation_data else None
    if act is None:  # the importer may keep it in an NLA track
        tracks = keys.animation_data.nla_tracks if keys.animation_data else []
        act = tracks[0].strips[0].action if tracks and tracks[0].strips else None
    fc = act.fcurves.find('key_blocks["jawOpen"].value') if act else None
    check(fc is not None, "the imported mesh's jawOpen is animated")
    if fc is not None:
        back = [k.co[1] for k in fc.keyframe_points]
        orig = [v for _, v in baked]
        n = min(len(back), len(orig))
        check(abs(len(back) - len(orig)) <= 1 and pearson(back[:n], orig[:n]) >= 0.99,
              "glTF round trip: %d keys against %d baked, r %.4f" % (len(back), len(orig), pearson(back[:n], orig[:n])))

# VRM 1.0 names, and a mapping
bpy.ops.preferences.addon_enable(module="speechface_bake")
scene = bpy.context.scene
scene.render.fps, scene.frame_start = 24, 1
v = mesh_with_keys("VrmHead", ["aa", "ih", "ou", "ee", "oh", "Blink"])
v.speechface.filepath = WAV
check(bake(v) == {"FINISHED"}, "bake on VRM 1.0 names")
acts = v.data.shape_keys.animation_data.action.fcurves
check(sorted(f.data_path for f in acts) == sorted('key_blocks["%s"].value' % k for k in ["aa", "ih", "ou", "ee", "oh"]),
      "VRM 1.0: aa ih ou ee oh keyed, Blink left alone")
aa = curve(v, "aa")
ref24 = frames60.at_fps(24)
check(aa is not None and max(abs(a[1] - b) for a, b in zip(aa, ref24.control("aa").tolist())) < 1e-6, "VRM 1.0: aa equals analyze().at_fps(24)")
# the scene's sound strip instead of a file: the keys start at the strip's frame
if not scene.sequence_editor:
    scene.sequence_editor_create()
scene.sequence_editor.sequences.new_sound("speech", WAV, 3, 10)
v.speechface.source = "STRIP"
check(bake(v) == {"FINISHED"}, "bake from the scene's sound strip")
aa = curve(v, "aa")
check(aa is not None and aa[0][0] == 10 and len(aa) == len(ref24), "the strip's bake starts at its frame 10 (%s)" % (aa and aa[0][0]))
v.speechface.source = "FILE"
bake(v)
# a VRM-named GLB keeps its animation too
glb2 = os.path.join(OUT, "vrm.glb")
bpy.ops.object.select_all(action="DESELECT")
v.select_set(True)
bpy.ops.export_scene.gltf(filepath=glb2, export_format="GLB", use_selection=True, export_animations=True, export_morph=True)
before_names = set(bpy.data.objects.keys())
bpy.ops.import_scene.gltf(filepath=glb2)
new = [bpy.data.objects[n] for n in set(bpy.data.objects.keys()) - before_names if bpy.data.objects[n].type == "MESH"]
ok = False
if new and new[0].data.shape_keys and new[0].data.shape_keys.animation_data:
    ad = new[0].data.shape_keys.animation_data
    act = ad.action or (ad.nla_tracks[0].strips[0].action if ad.nla_tracks and ad.nla_tracks[0].strips else None)
    fc = act.fcurves.find('key_blocks["aa"].value') if act else None
    ok = fc is not None and abs(len(fc.keyframe_points) - len(ref24)) <= 1
check(ok, "the VRM-named mesh's GLB round trip keeps its aa animation")
m = mesh_with_keys("Mapped", ["MouthOpen", "Smile"])
m.speechface.filepath, m.speechface.mapping = WAV, "jawOpen=MouthOpen, mouthSmileLeft=Smile"
check(bake(m) == {"FINISHED"} and curve(m, "MouthOpen") is not None and curve(m, "Smile") is not None, "a mapping: jawOpen=MouthOpen, mouthSmileLeft=Smile")

# cues for a 2-D rig: the integer property speechface_mouth keyed at each cue, held
m.speechface.mode = "CUES"
check(bake(m) == {"FINISHED"}, "bake cues")
fc = m.animation_data.action.fcurves.find('["speechface_mouth"]')
want = [(1 + int(round(s * 24)), "XABCDEFGH".index(v)) for s, _, v in frames60.cues(24)]
got_keys = [(int(k.co[0]), int(k.co[1])) for k in fc.keyframe_points] if fc else []
check(got_keys == want and all(k.interpolation == "CONSTANT" for k in fc.keyframe_points),
      "cues: %d keys on speechface_mouth, one a cue of Frames.cues(24), constant" % len(got_keys))
m.speechface.mode = "SHAPES"

# the baked curves, drawn (docs/BLENDER.md)
w, h, pad = 900, 300, 40
aa_vals = [b for _, b in curve(v, "aa")]  # as baked on the VRM mesh
jaw_vals = ref24.control("jawOpen").tolist()  # as baked on the ARKit mesh at 24 fps (equal above)
def path(vals, colour):
    pts = " ".join("%.1f,%.1f" % (pad + i * (w - 2 * pad) / max(1, len(vals) - 1), h - pad - val * (h - 2 * pad)) for i, val in enumerate(vals))
    return '<polyline fill="none" stroke="%s" stroke-width="1.5" points="%s"/>' % (colour, pts)
svg = ['<svg xmlns="http://www.w3.org/2000/svg" width="%d" height="%d" font-family="sans-serif" font-size="12">' % (w, h),
       '<rect width="100%" height="100%" fill="white"/>',
       '<text x="%d" y="20">speechface Blender add-on: shape-key F-curves baked at 24 fps (CXYFNE11), jawOpen (red) and aa (blue)</text>' % pad,
       '<line x1="%d" y1="%d" x2="%d" y2="%d" stroke="#999"/>' % (pad, h - pad, w - pad, h - pad),
       '<text x="%d" y="%d">frame 1</text><text x="%d" y="%d">frame %d</text>' % (pad, h - pad + 15, w - pad - 60, h - pad + 15, len(jaw_vals)),
       path(jaw_vals, "#c0392b"), path(aa_vals, "#2980b9"), "</svg>"]
open(os.path.join(OUT, "blender-bake.svg"), "w").write("\n".join(svg))
print("wrote", os.path.join(OUT, "blender-bake.svg"))

print("blender: %d checks failed" % len(failures) if failures else "blender: all checks passed")
sys.exit(1 if failures else 0)
