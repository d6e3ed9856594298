"""Run inside Blender's Python (the bpy package): import the files a job names and report what
arrived, as JSON. Usage: python check_imports.py JOB.json OUT.json

A job is a list of {"kind": "fbx" | "usd" | "cache", "path": ..., "frames": [...]} where a cache
entry also names "format" (PC2 or MDD) and "rest" (a USD file to import the rest mesh from).
For each, the result holds the mesh's vertex count, the armature's bones, the shape keys, the
animation's frame range, the scene's frame rate and the mesh's evaluated world positions at
the frames (Blender's own units and axes), saved to <path>.blender.npy.
"""

import json
import sys

import bpy
import numpy as np


def evaluated(obj, frame: int) -> np.ndarray:
    bpy.context.scene.frame_set(frame)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = ev.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = np.array(ev.matrix_world)
    ev.to_mesh_clear()
    return co @ m[:3, :3].T + m[:3, 3]


def check(entry: dict) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if entry["kind"] == "fbx":
        bpy.ops.import_scene.fbx(filepath=entry["path"], anim_offset=0.0)
    else:
        bpy.ops.wm.usd_import(filepath=entry["rest"] if entry["kind"] == "cache" else entry["path"])
    scene = bpy.context.scene
    meshes = [o for o in scene.objects if o.type == "MESH"]
    arms = [o for o in scene.objects if o.type == "ARMATURE"]
    mesh = meshes[0]
    if entry["kind"] == "cache":
        mesh.modifiers.clear()
        mod = mesh.modifiers.new("cache", "MESH_CACHE")
        mod.cache_format = entry["format"]
        mod.filepath = entry["path"]
    ranges = [list(a.frame_range) for a in bpy.data.actions]
    keys = mesh.data.shape_keys
    out = {"vertices": len(mesh.data.vertices), "uv_layers": len(mesh.data.uv_layers),
           "bones": len(arms[0].data.bones) if arms else 0,
           "shape_keys": len(keys.key_blocks) - 1 if keys else 0,
           "modifiers": [m.type for m in mesh.modifiers], "action_ranges": ranges,
           "scene_range": [scene.frame_start, scene.frame_end], "fps": scene.render.fps / scene.render.fps_base}
    np.save(entry["path"] + ".blender.npy", np.stack([evaluated(mesh, f) for f in entry["frames"]]))
    if entry.get("shape_values") and keys:
        out["shape_key_names"] = [k.name for k in keys.key_blocks[1:]]
        out["shape_values"] = []
        for f in entry["frames"]:
            scene.frame_set(f)
            out["shape_values"].append([k.value for k in keys.key_blocks[1:]])
    return out


if __name__ == "__main__":
    job = json.loads(open(sys.argv[1]).read())
    json.dump([check(e) for e in job], open(sys.argv[2], "w"))
