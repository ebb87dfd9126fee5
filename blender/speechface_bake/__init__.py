"""speechface for Blender: bake speech into shape keys (Object Data properties > Shape Keys > Bake speech).

One F-curve a shape key, at the scene's frame rate from its start frame, from a sound file or the
scene's first sound strip. Shape keys are found by ARKit names (jawOpen ...), VRM 1.0 (aa ih ou ee oh)
or VRM 0.x (A I U E O), with an edited mapping on top ("jawOpen=MouthOpen, aa=Ah"). A rigged head's
jaw bone can be keyed too, rotated by jawOpen. Baking again replaces the earlier bake; undo restores
it. The engine is the speechface Python package inside this add-on (ctypes over libspeechface).
"""
bl_info = {
    "name": "speechface: bake speech into shape keys",
    "author": "speechface",
    "version": (0, 4, 0),
    "blender": (3, 4, 0),
    "location": "Properties > Object Data > Shape Keys > Bake speech",
    "description": "Lip and face motion from a recording, keyed on ARKit, VRM or mapped shape keys",
    "category": "Animation",
}

import math

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, PointerProperty, StringProperty

ACTION_PREFIX = "speechface: "


def _engine():
    from . import speechface  # the package shipped inside the add-on
    return speechface


def _fps(scene):
    return scene.render.fps / scene.render.fps_base


def _sound(scene, settings):
    """(file path, start frame) of what to bake."""
    if settings.source == "STRIP":
        seq = scene.sequence_editor
        strips = [s for s in (seq.sequences_all if seq else []) if s.type == "SOUND"]
        if not strips:
            raise ValueError("the scene has no sound strip (add one in the Video Sequencer, or pick a file)")
        strip = min(strips, key=lambda s: s.frame_start)
        return bpy.path.abspath(strip.sound.filepath), int(strip.frame_start)
    if not settings.filepath:
        raise ValueError("pick a sound file")
    return bpy.path.abspath(settings.filepath), scene.frame_start


def mapping(settings, key_names, control_names):
    """{control name: shape key name} for the chosen name set, then the edited pairs on top."""
    out = {}
    sets = {"ARKIT": ["arkit"], "VRM1": ["vrm1"], "VRM0": ["vrm0"], "AUTO": ["arkit", "vrm1", "vrm0"]}[settings.names]
    for s in sets:
        for canonical, name in zip(control_names["arkit"], control_names[s]):
            if name and name in key_names and canonical not in out:
                out[canonical] = name
            elif name and ("viseme_" + name) in key_names and canonical not in out:
                out[canonical] = "viseme_" + name
    for pair in filter(None, (p.strip() for p in settings.mapping.split(","))):
        if "=" not in pair:
            raise ValueError("mapping: '%s' is not control=shape key" % pair)
        control, key = (x.strip() for x in pair.split("=", 1))
        canonical = None
        for s in ("arkit", "vrm1", "vrm0"):
            if control in control_names[s]:
                canonical = control_names["arkit"][control_names[s].index(control)]
        if canonical is None:
            raise ValueError("mapping: no control named '%s'" % control)
        if key not in key_names:
            raise ValueError("mapping: the mesh has no shape key '%s'" % key)
        out[canonical] = key
    return out


CUE_SHAPES = "XABCDEFGH"  # the integer a cue bake keys: 0 rest, 1 A closed, ... (Rhubarb's letters)
CUE_PROPERTY = "speechface_mouth"


def bake_cues(context, obj, settings):
    """Keys the object's integer property `speechface_mouth` (0 X, 1 A, ... 8 H) at each cue's first frame,
    held (constant interpolation), for 2-D rigs whose drawings a driver switches. Returns the cue count."""
    sf = _engine()
    scene = context.scene
    path, start = _sound(scene, settings)
    samples, rate = sf.read_audio(path)
    cues = sf.analyze(samples, rate).cues(min(_fps(scene), 100.0))
    obj[CUE_PROPERTY] = 0
    if obj.animation_data is None:
        obj.animation_data_create()
    if obj.animation_data.action is None:
        obj.animation_data.action = bpy.data.actions.new(ACTION_PREFIX + obj.name)
    act = obj.animation_data.action
    old = act.fcurves.find('["%s"]' % CUE_PROPERTY)
    if old is not None:
        act.fcurves.remove(old)
    fc = act.fcurves.new('["%s"]' % CUE_PROPERTY, action_group="speechface")
    fps = _fps(scene)
    keys = []
    for s, _, shape in cues:
        frame = start + int(round(s * fps))
        if keys and keys[-1][0] == frame:
            continue  # two cues on one frame: the first holds (as Rhubarb's .dat)
        keys.append((frame, CUE_SHAPES.index(shape)))
    fc.keyframe_points.add(len(keys))
    fc.keyframe_points.foreach_set("co", [c for k in keys for c in k])
    for kp in fc.keyframe_points:
        kp.interpolation = "CONSTANT"
    fc.update()
    return len(keys)


def bake(context, obj, settings):
    """Bakes and returns (number of frames, {control: shape key}). Raises ValueError with what to fix."""
    sf = _engine()
    scene = context.scene
    keys = obj.data.shape_keys if obj and obj.type == "MESH" else None
    if keys is None or len(keys.key_blocks) < 2:
        raise ValueError("the active object needs shape keys (a Basis and at least one more)")
    path, start = _sound(scene, settings)
    samples, rate = sf.read_audio(path)
    model = sf.Model.builtin()
    names = {s: model.control_names(s) for s in ("arkit", "vrm1", "vrm0")}
    # the controls' ARKit names for blendshapes; visemes named by their VRM 1.0 names
    names["arkit"] = [a or v for a, v in zip(names["arkit"], names["vrm1"])]
    pairs = mapping(settings, set(keys.key_blocks.keys()), names)
    if not pairs:
        raise ValueError("no shape key has an ARKit, VRM or mapped name (e.g. jawOpen, aa or A)")
    frames = sf.analyze(samples, rate, model).at_fps(_fps(scene))
    if keys.animation_data is None:
        keys.animation_data_create()
    action_name = ACTION_PREFIX + obj.name
    action = keys.animation_data.action
    if action is None or not action.name.startswith(ACTION_PREFIX):
        action = bpy.data.actions.get(action_name) or bpy.data.actions.new(action_name)
        keys.animation_data.action = action
    frame_numbers = [start + i for i in range(len(frames))]
    for control, key in pairs.items():
        path_ = 'key_blocks["%s"].value' % key
        old = action.fcurves.find(path_)
        if old is not None:
            action.fcurves.remove(old)  # a clean replacement of an earlier bake
        fc = action.fcurves.new(path_, action_group="speechface")
        values = frames.control(control)
        fc.keyframe_points.add(len(frames))
        fc.keyframe_points.foreach_set("co", [c for pair in zip(frame_numbers, values.tolist()) for c in pair])
        fc.keyframe_points.foreach_set("interpolation", [bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value] * len(frames))
        fc.update()
    if settings.jaw_armature and settings.jaw_bone:
        arm = settings.jaw_armature
        bone = arm.pose.bones.get(settings.jaw_bone)
        if bone is None:
            raise ValueError("the armature %s has no bone %s" % (arm.name, settings.jaw_bone))
        if arm.animation_data is None:
            arm.animation_data_create()
        if arm.animation_data.action is None:
            arm.animation_data.action = bpy.data.actions.new(ACTION_PREFIX + arm.name)
        bone.rotation_mode = "XYZ"
        path_ = 'pose.bones["%s"].rotation_euler' % settings.jaw_bone
        act = arm.animation_data.action
        old = act.fcurves.find(path_, index=0)
        if old is not None:
            act.fcurves.remove(old)
        fc = act.fcurves.new(path_, index=0, action_group="speechface")
        angles = (frames.control("jawOpen") * math.radians(settings.jaw_degrees)).tolist()
        fc.keyframe_points.add(len(frames))
        fc.keyframe_points.foreach_set("co", [c for pair in zip(frame_numbers, angles) for c in pair])
        fc.update()
    scene.frame_end = max(scene.frame_end, frame_numbers[-1])
    return len(frames), pairs


class SpeechfaceSettings(bpy.types.PropertyGroup):
    mode: EnumProperty(name="Bake", default="SHAPES", items=[
        ("SHAPES", "Shape keys", "one F-curve a shape key"),
        ("CUES", "Cues", "mouth cues (Rhubarb's A-F, X) as the integer property speechface_mouth, for switched 2-D drawings")])
    source: EnumProperty(name="Sound", items=[("FILE", "File", "a sound file"), ("STRIP", "Sound strip", "the scene's first sound strip")], default="FILE")
    filepath: StringProperty(name="File", subtype="FILE_PATH", description="WAV (16/24/32-bit or float)")
    names: EnumProperty(name="Names", default="AUTO", items=[
        ("AUTO", "Any", "ARKit, then VRM 1.0, then VRM 0.x names (also viseme_ prefixed)"),
        ("ARKIT", "ARKit", "jawOpen, mouthClose, ..."), ("VRM1", "VRM 1.0", "aa ih ou ee oh"), ("VRM0", "VRM 0.x", "A I U E O")])
    mapping: StringProperty(name="Mapping", description="control=shape key pairs, comma-separated (e.g. jawOpen=MouthOpen, aa=Ah)")
    jaw_armature: PointerProperty(name="Jaw rig", type=bpy.types.Object, poll=lambda self, o: o.type == "ARMATURE")
    jaw_bone: StringProperty(name="Jaw bone")
    jaw_degrees: FloatProperty(name="Jaw angle", default=20.0, min=0.0, max=90.0, description="rotation about X at jawOpen = 1")


class SPEECHFACE_OT_bake(bpy.types.Operator):
    """Bake speech into this mesh's shape keys at the scene's frame rate"""
    bl_idname = "speechface.bake"
    bl_label = "Bake speech"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        o = context.object
        return o is not None and (o.speechface.mode == "CUES" or (o.type == "MESH" and o.data.shape_keys is not None))

    def execute(self, context):
        try:
            if context.object.speechface.mode == "CUES":
                n = bake_cues(context, context.object, context.object.speechface)
                self.report({"INFO"}, "baked %d mouth cues on %s" % (n, CUE_PROPERTY))
                return {"FINISHED"}
            n, pairs = bake(context, context.object, context.object.speechface)
        except (ValueError, OSError) as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        except Exception as e:  # the engine's own errors (speechface.Error): a bad file, a bad model
            self.report({"ERROR"}, "speechface: %s" % e)
            return {"CANCELLED"}
        self.report({"INFO"}, "baked %d frames on %d shape keys (%s)" % (n, len(pairs), ", ".join(sorted(pairs.values()))))
        return {"FINISHED"}


def draw(self, context):
    o = context.object
    if o is None or o.type != "MESH" or o.data.shape_keys is None:
        return
    s = o.speechface
    box = self.layout.box()
    box.label(text="speechface", icon="SPEAKER")
    box.prop(s, "mode", expand=True)
    box.prop(s, "source", expand=True)
    if s.source == "FILE":
        box.prop(s, "filepath")
    if s.mode == "SHAPES":
        box.prop(s, "names")
        box.prop(s, "mapping")
        row = box.row()
        row.prop(s, "jaw_armature")
        row.prop(s, "jaw_bone")
        if s.jaw_armature:
            box.prop(s, "jaw_degrees")
    box.operator(SPEECHFACE_OT_bake.bl_idname, icon="REC")


CLASSES = (SpeechfaceSettings, SPEECHFACE_OT_bake)


def register():
    for c in CLASSES:
        bpy.utils.register_class(c)
    bpy.types.Object.speechface = PointerProperty(type=SpeechfaceSettings)
    bpy.types.DATA_PT_shape_keys.append(draw)


def unregister():
    bpy.types.DATA_PT_shape_keys.remove(draw)
    del bpy.types.Object.speechface
    for c in reversed(CLASSES):
        bpy.utils.unregister_class(c)
