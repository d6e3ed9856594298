"""``export.fbx``: the conformed mesh as binary FBX 7.4, animated one of three ways (param ``rig``).

- ``skin``: one joint per landmark under a head root node; the mesh skinned to them with smooth
  weights (a Gaussian of the distance to each joint, the four strongest kept, and the head itself
  as a joint for what lies far from every landmark). The root carries the head's rigid motion;
  each joint's translation is keyed every frame with the displacement that best reproduces the
  exact conformed vertices (least squares over the mesh), so any package plays it with no side
  file. The error against the exact vertices is reported by the benchmark.
- ``blendshapes``: shapes the graph supplies (inputs ``shapes`` and ``weights``), and/or one shape
  per FAP of the input's mask, built on the mesh's first frame (the
  neutral face): the FAP decoder moves that FAP's feature point by ``shape_units`` units and the
  rest of the mesh follows smoothly (the conformer's surface spline, every other landmark held);
  each channel is keyed with the FAP's value / ``shape_units``, the head rotation FAPs turn the
  root. The FAP route plays on any mesh as a blend-shape rig.
- ``cache``: the exact per-vertex motion as a PC2 file beside the FBX, referenced by a vertex
  cache deformer.

Lengths are written in the file's units (param ``units``, cm by default as FBX expects), with
UnitScaleFactor saying how many cm a unit is; the frame rate is the param's (25 fps: FBX's PAL
time mode). Objects are named after the node id.
"""

from __future__ import annotations

import numpy as np

from dcsflow import Param, Port, SpecError
from dcsflow.face import align, headpose

from . import fbxbinary as fb
from .fbx_cache import add_cache
from .fbx_shapes import add_blendshapes
from .fbx_skin import add_skin
from .fbx_texture import add_textures
from .fbxscene import Scene, geometry, model
from .meshseq import MeshSequenceExporter
from .rate import MASK_INPUT
from .maps import MAPS_INPUT, check_maps_input
from .textures import SHARED_TEXTURES, TEXTURE_INPUTS, check_texture_inputs, textured

class FBX(MeshSequenceExporter):
    type = "export.fbx"
    version = 1
    doc = ("Writes the mesh sequence as binary FBX 7.4 with its UVs and normals, the head's rigid motion on a root "
           "node, and the animation as a skinned rig keyed per frame (rig: skin), as blend shapes keyed by the "
           "FAPs (rig: blendshapes) or as a PC2 point cache beside it (rig: cache); a texture atlas, where given, as "
           "a textured material per UDIM tile (the first frame's image), its PNGs those of an export.texture "
           "node's folder (input textures) or written into <file stem>_textures/ (inputs texture, texture_info); with "
           "input maps (an export.maps node's folder), each material's DisplacementColor a texture of its tile's map.")
    extension = ".fbx"
    inputs = MeshSequenceExporter.inputs + (
        Port("pose", "pose", "the head pose per frame (e.g. fap.encode's), for the root; else fitted to the mesh",
             optional=True),
        Port("landmarks", "landmarks", "the landmarks per frame: rig skin puts a joint at each (first frame)",
             optional=True),
        Port("faps", "faps", "FAPs per frame, for rig blendshapes", optional=True),
        Port("fapu", "fapu", "the FAP encoder's neutral face (its mask and landmark ids), for rig blendshapes",
             optional=True),
        Port("shapes", "mesh.shapes", "blend shapes of the mesh (deltas in the head's frame, and the neutral they "
             "apply to, else the first frame), for rig blendshapes", optional=True),
        Port("weights", "series", "each shape's weight per frame (0 to 1), named by its labels, with input shapes",
             optional=True),
        MASK_INPUT,
    ) + TEXTURE_INPUTS + (SHARED_TEXTURES, MAPS_INPUT)
    params = MeshSequenceExporter.common_params + (
        Param("rig", "str", "skin", "how the animation is carried: skin, blendshapes or cache",
              choices=("skin", "blendshapes", "cache")),
        Param("mesh_landmarks", "path", None, "the mesh's landmark file (vertex ids), for rig blendshapes "
              "(default: the ICT head's)"),
        Param("shape_units", "float", 1000.0, "how far, in FAP units, each FAP's shape moves its point",
              min=1.0, max=100000.0),
    )

    def specs(self, params, inputs, types):
        out = super().specs(params, inputs, types)
        check_texture_inputs(inputs)
        check_maps_input(inputs, inputs["mesh"].n_frames)
        have = {p for p, spec in inputs.items() if spec is not None}
        for pair in (("faps", "fapu"), ("shapes", "weights")):
            if len(have & set(pair)) == 1:
                raise SpecError(f"inputs {pair[0]!r} and {pair[1]!r} go together: connect both or neither")
        if params["rig"] == "skin" and "landmarks" not in have:
            raise SpecError("rig 'skin' needs input 'landmarks' (a joint at each)")
        if params["rig"] == "blendshapes" and not have & {"faps", "shapes"}:
            raise SpecError("rig 'blendshapes' needs inputs 'faps' and 'fapu', or 'shapes' and 'weights'")
        return out

    def compute(self, ctx):
        (frames,) = ctx.allowed("mesh")
        n, first = len(frames), frames.start
        scale = self.scale(ctx)
        rest_mm = ctx.read("mesh", range(first, first + 1))[0].astype(np.float64)
        topo = self.topology(ctx, len(rest_mm))
        poses = self._poses(ctx, rest_mm)
        scene = Scene(self.fps(ctx), n, first)
        ids = scene.ids
        node = ctx.node
        root_id, root = model(ids, f"{node}_head", "Null")
        scene.add(root)
        scene.oo(root_id, 0)
        # the mesh rests in the head's frame (its pose at frame 0 undone, or the shapes' own neutral);
        # the root carries the pose
        rest = headpose.to_head(rest_mm[None], poses[:1])[0]
        if ctx.params["rig"] == "blendshapes" and ctx.connected("shapes") and "neutral" in ctx.static("shapes"):
            rest = np.asarray(ctx.static("shapes")["neutral"], np.float64)
        mesh_id, mesh_model = model(ids, node, "Mesh")
        geom_id, geom = geometry(ids, node, rest * scale, topo)
        scene.add(mesh_model)
        scene.add(geom)
        scene.oo(geom_id, mesh_id)
        scene.oo(mesh_id, root_id if ctx.params["rig"] != "skin" else 0)
        if textured(ctx):
            add_textures(ctx, scene, mesh_id, geom, frames, scale)
        scene.animate(root_id, "Lcl Translation", list("XYZ"), poses[:, :3, 3] * scale)
        scene.animate(root_id, "Lcl Rotation", list("XYZ"), np.rad2deg(headpose.euler_xyz(poses[:, :3, :3])))
        if ctx.params["rig"] == "skin":
            add_skin(ctx, scene, root_id, geom_id, rest, poses, scale, self._head_space(ctx, poses))
        elif ctx.params["rig"] == "blendshapes":
            add_blendshapes(ctx, scene, geom_id, rest, topo, scale)
        else:
            add_cache(ctx, scene, geom_id, scale, self._head_space(ctx, poses))
        fb.write(self.path(ctx), scene.records(0.1 / scale))  # UnitScaleFactor: cm a unit
        return {}

    # ------------------------------------------------------------------ the head's motion

    def _poses(self, ctx, rest_mm: np.ndarray) -> np.ndarray:
        """[F, 4, 4] head poses (mm): the input's, or fitted rigidly to the mesh frame by frame."""
        if ctx.connected("pose"):
            return ctx.read("pose").astype(np.float64)
        out = []
        for _, block in self.blocks(ctx):
            for frame in block:
                pose = np.eye(4)
                pose[:3, :3], pose[:3, 3] = align.kabsch(rest_mm, frame)
                out.append(pose)
        return np.array(out)  # frame 0's is the identity: the rest pose is the head's own frame

    def _head_space(self, ctx, poses: np.ndarray):
        """Blocks of the mesh in the head's frame, mm."""
        start = ctx.allowed("mesh")[0].start
        for a, block in self.blocks(ctx):
            yield a, headpose.to_head(block, poses[a - start:a - start + len(block)])
