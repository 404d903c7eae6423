"""What each game engine or DCC expects of a character file, as exporter settings.

A preset fixes the file's up and forward axes, its unit, whether chains end in leaf bones and
where the character's travel lives; ``None`` keeps Blender's own conventions (the files this
add-on wrote before presets). The figures come from each tool's import conventions:

- Unity: Y up, metres, no leaf bones (Mecanim maps them as extra joints), travel on the hips,
  where the Humanoid rig derives root motion from the body's centre.
- Unreal: Z up like Blender, centimetres in USD (Unreal's unit), no leaf bones, and the travel
  on a bone named ``root`` at the floor under the pelvis, which is what Unreal's root-motion
  extraction reads.
- Maya: Y up, centimetres in USD (Maya's default working unit), leaf bones kept so each
  chain's last joint has a length in the Outliner and HumanIK, travel on the hips.

FBX files always carry their unit in the header with every object at scale 1 ("Apply Scale:
FBX All"): each of these tools converts a declared unit on import, while Blender's default
puts a scale of 100 on the armature, which Unreal and Unity then show on every bone.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Where the performer's horizontal travel goes: left on the pelvis as captured, removed
#: (in place, for looping game animation), or moved onto a new root bone at the floor.
ROOT_MOTION = ("pelvis", "in_place", "root_bone")


@dataclass(frozen=True)
class ExportPreset:
    label: str
    description: str
    up: str  # "Y" or "Z"
    forward: str  # "-Z" or "-Y": where the performer's front points in the file
    centimetres: bool  # USD's metres per unit (FBX declares its unit, glTF is metres by definition)
    leaf_bones: bool
    root_motion: str

    def fbx(self) -> dict:
        return {
            "axis_up": self.up, "axis_forward": self.forward, "add_leaf_bones": self.leaf_bones,
            "apply_scale_options": "FBX_SCALE_ALL", "global_scale": 1.0, "apply_unit_scale": True,
        }

    def gltf(self) -> dict:
        # glTF is Y up and in metres by definition; only the leaf bones differ.
        return {"export_yup": True, "export_leaf_bone": self.leaf_bones}

    def usd(self) -> dict:
        return {
            "convert_orientation": True, "export_global_up_selection": self.up,
            "export_global_forward_selection": self.forward.replace("-", "NEGATIVE_"),
            "convert_scene_units": "CENTIMETERS" if self.centimetres else "METERS",
        }


PRESETS: dict[str, ExportPreset] = {
    "unity": ExportPreset("Unity", "Y up, metres, no leaf bones, travel on the hips", "Y", "-Z", False, False, "pelvis"),
    "unreal": ExportPreset("Unreal", "Z up, centimetres, no leaf bones, travel on a root bone", "Z", "-Y", True, False,
                           "root_bone"),
    "maya": ExportPreset("Maya", "Y up, centimetres, leaf bones, travel on the hips", "Y", "-Z", True, True, "pelvis"),
}


def preset_named(name: str | None) -> ExportPreset | None:
    """The preset called ``name``; None keeps Blender's conventions."""
    if name is not None and name not in PRESETS:
        raise KeyError(f"no export preset '{name}': choose {', '.join(PRESETS)}")
    return PRESETS[name] if name else None
