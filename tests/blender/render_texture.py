"""Run inside Blender's Python (the bpy package): import textured exports, report their materials'
images and render the head with Cycles on the CPU. Usage:

    python render_texture.py JOB.json OUT.json
    python render_texture.py --picture OUTPUT_FOLDER [PNG]
    python render_texture.py --displaced OUTPUT_FOLDER [PNG]

The second draws docs/img/texture_in_blender.png (or PNG) from a run's output folder: the demo's
USD (top row) and FBX (bottom row) at frames 0, 20 and 40. The third draws
docs/img/displacement_in_blender.png from the output folder of graphs/displaced.yaml: the same
files at frame 20: each file's head without its maps, with them, and a close-up of the middle of
the face with them.

A job is a list of {"kind": "fbx" | "usd", "path": ..., "frame": F, "png": where to save the
render, "size": pixels, "vertex": a vertex of the head to look at, "maps": whether to apply the
displacement maps, "sequence": whether the maps play as their numbered files (the frame's own
map, not the first file, which is all that the importers load), "zoom": the camera's focal
length a multiple of the framing one}. For each, the result holds every material's image node
(its file, size and whether it drives the base colour), every image node that feeds a
Displacement node's height (its material, the file the frame reads and the node's scale), and the
rendered colour around the vertex's pixel (in 0..1) and at a corner (the background).

Blender's USD importer turns a UsdPreviewSurface's displacement into a Displacement node itself.
Its FBX importer leaves DisplacementColor out ("material link ignored"): with "maps", the
material's DisplacementColor textures and DisplacementFactor are read from the file with the
importer's own parser (io_scene_fbx.parse_fbx) and wired the same way (image, its red channel, a
Displacement node of that scale). Without "maps", the Displacement nodes are cut off the output.
"""

import json
import sys

import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector


def node_materials(mesh):
    """The mesh's materials that have node trees."""
    return [slot.material for slot in mesh.material_slots if slot.material is not None and slot.material.use_nodes]


def images_of(mesh) -> list[dict]:
    out = []
    for mat in node_materials(mesh):
        for node in mat.node_tree.nodes:
            if node.type == "TEX_IMAGE" and node.image is not None:
                img = node.image
                linked = any(link.to_node.type == "BSDF_PRINCIPLED" and link.to_socket.name == "Base Color"
                             for link in mat.node_tree.links if link.from_node == node)
                out.append({"material": mat.name, "file": bpy.path.abspath(img.filepath),
                            "size": list(img.size), "base_color": linked})
    return out


def displacement_of(mesh) -> list[dict]:
    """The image nodes that feed a Displacement node's height, with their material, the file the
    current frame reads and the node's scale."""
    return [{"material": mat.name, "file": bpy.path.abspath(image.image.filepath_from_user(image_user=image.image_user)),
             "scale": relief.inputs["Scale"].default_value} for mat, image, relief in displacement_images(mesh)]


def displacement_images(mesh) -> list[tuple]:
    """(material, image node, Displacement node) for each image node that feeds a Displacement
    node's height, directly or through a Separate Color node."""
    out = []
    for mat in node_materials(mesh):
        for link in mat.node_tree.links:
            if link.to_node.type != "DISPLACEMENT" or link.to_socket.name != "Height":
                continue
            node = link.from_node
            if node.type == "SEPARATE_COLOR":
                node = next(l.from_node for l in mat.node_tree.links if l.to_node == node)
            if node.type == "TEX_IMAGE" and node.image is not None:
                out.append((mat, node, link.to_node))
    return out


def play_maps(mesh) -> None:
    """Each displacement map played as the numbered sequence its first file starts (an Image
    Sequence: scene frame f reads the file numbered f), not that first file alone, which is all that
    Blender's importers load: the frame shown is displaced by its own maps."""
    import os
    for _, node, _ in displacement_images(mesh):
        folder, name = os.path.split(bpy.path.abspath(node.image.filepath))
        stem = name.rsplit(".", 2)[0]                   # displacement.<tile>, before .<frame>.exr
        node.image.source = "SEQUENCE"
        node.image_user.frame_duration = sum(f.startswith(stem + ".") for f in os.listdir(folder))
        node.image_user.frame_start = 1                 # Blender's image frame is the scene's - start + 1
        node.image_user.frame_offset = 0
        node.image_user.use_auto_refresh = True


def fbx_displacement(path: str) -> dict[str, tuple[str, float]]:
    """Each material's DisplacementColor texture file (relative to the FBX) and its
    DisplacementFactor, by material name, as the file holds them."""
    from io_scene_fbx import parse_fbx
    root, _ = parse_fbx.parse(path)
    objects = next(e for e in root.elems if e.id == b"Objects")
    connections = next(e for e in root.elems if e.id == b"Connections")

    def name(elem) -> str:
        return elem.props[1].split(b"\x00\x01")[0].decode()

    def prop(elem, key: bytes):
        p70 = next(e for e in elem.elems if e.id == b"Properties70")
        return next((e.props[4] for e in p70.elems if e.props[0] == key), None)
    by_id = {e.props[0]: e for e in objects.elems}
    out = {}
    for c in connections.elems:
        if c.props[0] == b"OP" and len(c.props) > 3 and c.props[3] == b"DisplacementColor":
            texture, material = by_id[c.props[1]], by_id[c.props[2]]
            file = next(e.props[0] for e in texture.elems if e.id == b"RelativeFilename").decode()
            out[name(material)] = (file, float(prop(material, b"DisplacementFactor") or 1.0))
    return out


def wire_displacement(mesh, maps: dict[str, tuple[str, float]], folder: str) -> None:
    """A Displacement node per material named in ``maps``, its height the red channel of the map's
    image (non-colour data), of the given scale, into the material's output."""
    import os
    for mat in node_materials(mesh):
        if mat.name not in maps:
            continue
        file, scale = maps[mat.name]
        tree = mat.node_tree
        image = tree.nodes.new("ShaderNodeTexImage")
        image.image = bpy.data.images.load(os.path.join(folder, file))
        image.image.colorspace_settings.name = "Non-Color"
        uv = tree.nodes.new("ShaderNodeUVMap")
        tree.links.new(uv.outputs["UV"], image.inputs["Vector"])
        red = tree.nodes.new("ShaderNodeSeparateColor")
        tree.links.new(image.outputs["Color"], red.inputs["Color"])
        relief = tree.nodes.new("ShaderNodeDisplacement")
        relief.inputs["Scale"].default_value = scale
        relief.inputs["Midlevel"].default_value = 0.0
        tree.links.new(red.outputs["Red"], relief.inputs["Height"])
        output = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
        tree.links.new(relief.outputs["Displacement"], output.inputs["Displacement"])
        mat.displacement_method = "BOTH"


def unwire_displacement(mesh) -> None:
    """Every material's displacement cut off its output: the head as its mesh alone."""
    for mat in node_materials(mesh):
        for link in [l for l in mat.node_tree.links if l.to_socket.name == "Displacement"]:
            mat.node_tree.links.remove(link)


def stage(mesh, size: int, zoom: float = 1.0) -> None:
    """A camera in front of the head, framing it (``zoom`` times closer in focal length), a sun
    from the camera's side, a dark world."""
    scene = bpy.context.scene
    box = [mesh.matrix_world @ Vector(c) for c in mesh.bound_box]
    lo = Vector([min(v[i] for v in box) for i in range(3)])
    hi = Vector([max(v[i] for v in box) for i in range(3)])
    centre, extent = (lo + hi) / 2, max(hi - lo)
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    scene.collection.objects.link(cam)
    cam.location = centre + Vector((0.0, -2.2 * extent, 0.05 * extent))   # Blender: -y is the front (file +z)
    cam.rotation_euler = (np.pi / 2, 0.0, 0.0)
    cam.data.lens = 50 * zoom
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
    if not entry.get("maps"):
        unwire_displacement(mesh)
    elif entry["kind"] == "fbx":
        import os
        wire_displacement(mesh, fbx_displacement(entry["path"]), os.path.dirname(entry["path"]))
    if entry.get("maps") and entry.get("sequence"):
        play_maps(mesh)
    scene.frame_set(entry["frame"])
    stage(mesh, entry["size"], entry.get("zoom", 1.0))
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
    return {"images": images_of(mesh), "displacement": displacement_of(mesh), "probe_rgb": patch.mean(0).tolist(),
            "probe_px": [px, h - 1 - py],
            "corner_rgb": pixels[2, 2, :3].tolist()}


def picture(folder: str, png: str, frames=(0, 20, 40), size: int = 360) -> None:
    """The demo's USD and FBX rendered at the frames, in one image: a row a file."""
    grid(folder, png, [{"frame": f} for f in frames], size)


def displaced(folder: str, png: str, frame: int = 20, size: int = 360) -> None:
    """The USD and FBX of graphs/displaced.yaml at a frame, in one image, a row a file: the head
    without its maps, with them, and a close-up of the middle of the face (3 times closer) with them."""
    maps = {"frame": frame, "maps": True, "sequence": True}
    grid(folder, png, [{"frame": frame}, maps, {**maps, "zoom": 3.0}], size)


def grid(folder: str, png: str, columns: list[dict], size: int) -> None:
    """One render of the folder's USD (top row) and FBX (bottom row) per entry of ``columns`` (a
    frame and check's options), side by side, saved as ``png``."""
    import os
    import tempfile
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind, name in (("usd", "usd.usdc"), ("fbx", "fbx.fbx")):
            tiles = []
            for k, options in enumerate(columns):
                out = os.path.join(tmp, f"{kind}{k}.png")
                check({"kind": kind, "path": os.path.join(folder, name), "png": out, "size": size, "vertex": 0,
                       **options})
                img = bpy.data.images.load(out)
                tiles.append(np.array(img.pixels[:]).reshape(size, size, 4))
            rows.append(np.concatenate(tiles, axis=1))
    whole = np.concatenate(rows[::-1], axis=0)            # Blender's pixels run from the bottom row
    image = bpy.data.images.new("picture", whole.shape[1], whole.shape[0])
    image.pixels[:] = whole.ravel()
    image.filepath_raw = png
    image.file_format = "PNG"
    image.save()


if __name__ == "__main__":
    if sys.argv[1] == "--picture":
        picture(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else "docs/img/texture_in_blender.png")
    elif sys.argv[1] == "--displaced":
        displaced(sys.argv[2], sys.argv[3] if len(sys.argv) > 3 else "docs/img/displacement_in_blender.png")
    else:
        job = json.loads(open(sys.argv[1]).read())
        json.dump([check(e) for e in job], open(sys.argv[2], "w"))
