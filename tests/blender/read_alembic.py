"""Run inside Blender's Python (the bpy package): import an Alembic file with Blender's importer and
report what arrived, as JSON. Usage: python read_alembic.py FILE.abc FPS FRAMES OUT.json

Blender takes an Alembic file's times in seconds but not its rate: the scene is set to FPS
before the import. FRAMES is a comma-separated list; for each, the mesh's evaluated world positions, its corner normals
(world axes, with each corner's vertex) and every Empty's world matrix (Blender's units and axes) are saved beside OUT.json as
OUT.npz; the JSON holds the objects, the vertex count, the UV layers, whether normals came as
custom normals, the scene's frame range and rate.
"""

import json
import sys

import bpy
import numpy as np


def evaluated(obj, frame: int) -> tuple[np.ndarray, np.ndarray]:
    bpy.context.scene.frame_set(frame)
    ev = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = ev.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    normals = np.empty(len(mesh.loops) * 3)
    mesh.corner_normals.foreach_get("vector", normals)
    m = np.array(ev.matrix_world)
    ev.to_mesh_clear()
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3], normals.reshape(-1, 3) @ m[:3, :3].T


def main(path: str, fps: float, frames: list[int], out: str) -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = round(fps), round(fps) / fps
    bpy.ops.wm.alembic_import(filepath=path, set_frame_range=True)
    scene = bpy.context.scene
    meshes = [o for o in scene.objects if o.type == "MESH"]
    empties = [o for o in scene.objects if o.type == "EMPTY"]
    mesh = meshes[0]
    corners = np.empty(len(mesh.data.loops), np.int64)
    mesh.data.loops.foreach_get("vertex_index", corners)
    arrays = {"points": [], "normals": [], "empties": [], "corner_vertices": corners}
    for f in frames:
        points, normals = evaluated(mesh, f)
        arrays["points"].append(points)
        arrays["normals"].append(normals)
        arrays["empties"].append([np.array(e.matrix_world) for e in empties])
    np.savez(out.removesuffix(".json") + ".npz", **{k: np.array(v) for k, v in arrays.items()})
    report = {"meshes": [o.name for o in meshes], "empties": [e.name for e in empties],
              "vertices": len(mesh.data.vertices), "faces": len(mesh.data.polygons),
              "uv_layers": [u.name for u in mesh.data.uv_layers],
              "uv": [list(mesh.data.uv_layers[0].data[k].uv) for k in range(3)] if mesh.data.uv_layers else [],
              "custom_normals": mesh.data.has_custom_normals,
              "modifiers": [m.type for m in mesh.modifiers],
              "scene_range": [scene.frame_start, scene.frame_end], "fps": scene.render.fps / scene.render.fps_base}
    with open(out, "w") as fh:
        json.dump(report, fh)


if __name__ == "__main__":
    main(sys.argv[1], float(sys.argv[2]), [int(f) for f in sys.argv[3].split(",")], sys.argv[4])
