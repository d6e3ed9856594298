"""Run inside Blender's Python (the bpy package): import textured exports, report their materials'
images and render the head with Cycles on the CPU. Usage:

    python render_texture.py JOB.json OUT.json
    python render_texture.py --picture OUTPUT_FOLDER [PNG]

The second draws docs/img/texture_in_blender.png (or PNG) from a run's output folder: the demo's
USD (top row) and FBX (bottom row) at frames 0, 20 and 40.

A job is a list of {"kind": "fbx" | "usd", "path": ..., "frame": F, "png": where to save the
render, "size": pixels, "vertex": a vertex of the head to look at}. For each, the result holds every
material's image node (its file, size and whether it drives the base colour) and the rendered
colour around the vertex's pixel (in 0..1) and at a corner (the background).
"""

import json
import sys

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector


def images_of(mesh) -> list[dict]:
    out = []
    for slot in mesh.material_slots:
        mat = slot.material
        if mat is None or not mat.use_nodes:
            continue
        for node in mat.node_tree.nodes:
            if node.type == "TEX_IMAGE" and node.image is not None:
                img = node.image
                linked = any(link.to_node.type == "BSDF_PRINCIPLED" and link.to_socket.name == "Base Color"
                             for link in mat.node_tree.links if link.from_node == node)
                out.append({"material": mat.name, "file": bpy.path.abspath(img.filepath),
                            "size": list(img.size), "base_color": linked})
    return out


def stage(mesh, size: int) -> None:
    """A camera in front of the head, framing it, a sun from the camera's side, a dark world."""
    scene = bpy.context.scene
    box = [mesh.matrix_world @ Vector(c) for c in mesh.bound_box]
    lo = Vector([min(v[i] for v in box) for i in range(3)])
    hi = Vector([max(v[i] for v in box) for i in range(3)])
    centre, extent = (lo + hi) / 2, max(hi - lo)
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(cam)
    cam.location = centre + Vector((0.0, -2.2 * extent, 0.05 * extent))   # Blender: -y is the front (file +z)
    cam.rotation_euler = (np.pi / 2, 0.0, 0.0)
    cam.data.lens = 50
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (np.pi / 2.2, 0.0, 0.3)
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs[0].default_value = (0.02, 0.02, 0.02, 1.0)
    scene.world = world
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 8
    scene.render.resolution_x = scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.view_settings.view_transform = "Standard"   # the texture's colours as they are, no film look


def check(entry: dict) -> dict:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if entry["kind"] == "fbx":
        bpy.ops.import_scene.fbx(filepath=entry["path"], anim_offset=0.0)
    else:
        bpy.ops.wm.usd_import(filepath=entry["path"])
    scene = bpy.context.scene
    mesh = next(o for o in scene.objects if o.type == "MESH")
    scene.frame_set(entry["frame"])
    stage(mesh, entry["size"])
    scene.render.filepath = entry["png"]
    bpy.ops.render.render(write_still=True)
    render = bpy.data.images.load(entry["png"])
    w, h = render.size
    pixels = np.array(render.pixels[:]).reshape(h, w, 4)           # rows from the bottom
    ev = mesh.evaluated_get(bpy.context.evaluated_depsgraph_get())
    shape = ev.to_mesh()
    probe = ev.matrix_world @ shape.vertices[entry["vertex"]].co
    ev.to_mesh_clear()
    uv = world_to_camera_view(scene, scene.camera, probe)
    px, py = int(uv.x * (w - 1)), int(uv.y * (h - 1))
    patch = pixels[max(py - 2, 0):py + 3, max(px - 2, 0):px + 3, :3].reshape(-1, 3)
    return {"images": images_of(mesh), "probe_rgb": patch.mean(0).tolist(), "probe_px": [px, h - 1 - py],
            "corner_rgb": pixels[2, 2, :3].tolist()}


def picture(folder: str, png: str, frames=(0, 20, 40), size: int = 360) -> None:
    """The demo's USD and FBX rendered at the frames, in one image: a row a file."""
    import os
    import tempfile
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind, name in (("usd", "usd.usdc"), ("fbx", "fbx.fbx")):
            tiles = []
            for f in frames:
                out = os.path.join(tmp, f"{kind}{f}.png")
                check({"kind": kind, "path": os.path.join(folder, name), "frame": f, "png": out, "size": size,
                       "vertex": 0})
                img = bpy.data.images.load(out)
                tiles.append(np.array(img.pixels[:]).reshape(size, size, 4))
            rows.append(np.concatenate(tiles, axis=1))
    grid = np.concatenate(rows[::-1], axis=0)            # Blender's pixels run from the bottom row
    image = bpy.data.images.new("picture", grid.shape[1], grid.shape[0])
    image.pixels[:] = grid.ravel()
    image.filepath_raw = png
    image.file_format = "PNG"
    image.save()


if __name__ == "__main__":
    if sys.argv[1] == "--picture":
        picture(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else "docs/img/texture_in_blender.png")
    else:
        job = json.loads(open(sys.argv[1]).read())
        json.dump([check(e) for e in job], open(sys.argv[2], "w"))
