"""Run inside Blender's Python (the bpy package), by ``export.alembic``: build the take's scene and
write it with Blender's own Alembic exporter. Usage: python blender_alembic.py JOB.json

The job names (all in Blender's axes, Z up, file units): "rest", an .npz of the mesh's first frame
("points" [V, 3]), its triangles ("faces") and, where it has them, UVs ("uv", "faces_uv"); "cache",
a PC2 file of every frame's points, which a Mesh Cache modifier plays; "pose", an .npy of the head
pose per frame [F, 4, 4] or null; "name", the mesh object's name; "first" and "frames", the take's
first frame and frame count; "fps"; and "out", the .abc file to write.

The mesh is smooth-shaded with custom corner normals (zero offsets from the smooth normals, so they
follow the deformation): Blender writes no normals for a plainly smooth-shaded mesh, and with these
it writes every frame's corner normals (face-varying N). The head pose is an Empty keyed every
frame. Blender's exporter turns Z up back into Alembic's Y up.
"""

import json
import sys

import bpy
import mathutils
import numpy as np


def fps_fraction(fps: float) -> tuple[int, float]:
    """Blender's frame rate as fps / fps_base, fps a whole number."""
    whole = max(1, round(fps))
    return whole, whole / fps


def build_mesh(job: dict):
    rest = np.load(job["rest"])
    points, faces = rest["points"], rest["faces"].astype(np.int32)
    mesh = bpy.data.meshes.new(job["name"])
    mesh.vertices.add(len(points))
    mesh.vertices.foreach_set("co", points.astype(np.float32).ravel())
    mesh.loops.add(faces.size)
    mesh.loops.foreach_set("vertex_index", faces.ravel())
    mesh.polygons.add(len(faces))
    mesh.polygons.foreach_set("loop_start", np.arange(0, faces.size, 3, dtype=np.int32))
    mesh.polygons.foreach_set("loop_total", np.full(len(faces), 3, np.int32))
    if "uv" in rest:
        uv = mesh.uv_layers.new(name="st")
        uv.data.foreach_set("uv", rest["uv"][rest["faces_uv"].ravel()].astype(np.float32).ravel())
    mesh.update()
    mesh.validate()
    mesh.shade_smooth()
    normals = np.empty(len(points) * 3, np.float32)
    mesh.vertices.foreach_get("normal", normals)
    mesh.normals_split_custom_set_from_vertices(normals.reshape(-1, 3))
    obj = bpy.data.objects.new(job["name"], mesh)
    bpy.context.scene.collection.objects.link(obj)
    cache = obj.modifiers.new("points", "MESH_CACHE")
    cache.cache_format = "PC2"
    cache.filepath = job["cache"]
    cache.interpolation = "NONE"
    cache.frame_start = job["first"]
    return obj


def build_pose(job: dict) -> None:
    """An Empty whose transform is keyed with the head pose every frame."""
    poses = np.load(job["pose"])
    empty = bpy.data.objects.new(job["name"] + "_head", None)
    bpy.context.scene.collection.objects.link(empty)
    empty.rotation_mode = "QUATERNION"
    frames = job["first"] + np.arange(len(poses), dtype=np.float64)
    channels = {"location": [], "rotation_quaternion": [], "scale": []}
    for m in poses:
        loc, rot, scale = mathutils.Matrix(m.tolist()).decompose()
        channels["location"].append(tuple(loc))
        channels["rotation_quaternion"].append(tuple(rot))
        channels["scale"].append(tuple(scale))
    action = bpy.data.actions.new(job["name"] + "_head")
    for path, values in channels.items():
        values = np.asarray(values)
        for k in range(values.shape[1]):
            curve = action.fcurves.new(path, index=k)
            curve.keyframe_points.add(len(frames))
            curve.keyframe_points.foreach_set("co", np.c_[frames, values[:, k]].astype(np.float32).ravel())
            curve.keyframe_points.foreach_set("interpolation", np.zeros(len(frames), np.int32))  # constant
            curve.update()
    empty.animation_data_create().action = action  # after its curves: the object takes the slot they made


def main(job: dict) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = fps_fraction(job["fps"])
    scene.frame_start, scene.frame_end = job["first"], job["first"] + job["frames"] - 1
    build_mesh(job)
    if job["pose"]:
        build_pose(job)
    bpy.ops.wm.alembic_export(filepath=job["out"], check_existing=False, start=scene.frame_start,
                              end=scene.frame_end, xsamples=1, uvs=True, normals=True, face_sets=False,
                              flatten=False, global_scale=1.0, triangulate=False, export_custom_properties=False,
                              evaluation_mode="RENDER", as_background_job=False, init_scene_frame_range=False)


if __name__ == "__main__":
    main(json.loads(open(sys.argv[1]).read()))
