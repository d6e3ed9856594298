"""``export.usdskel``: a blend-shape rig and its weights per frame as UsdSkel (usd-core).

The stage holds a SkelRoot with a one-joint Skeleton (the head) and a Mesh at the shapes' neutral
(in the head's frame), bound rigidly to that joint, with one UsdSkelBlendShape per shape (its
offsets and the points it moves). A SkelAnimation, the skeleton's animation source, carries the
weights per frame (blendShapeWeights) and the head pose as the joint's translation and rotation,
so a package plays the animation from the rig alone.
"""

from __future__ import annotations

import numpy as np

from dcsflow import Node, Port, SpecError, Whole

from .meshseq import UNITS, MeshSequenceExporter
from .rate import fps
from .usd import new_stage, write_topology, write_uv

MOVED = 1e-7  # file units: a shape's offsets are written for the points it moves further than this


class USDSkel(Node):
    type = "export.usdskel"
    version = 1
    doc = ("Writes a blend-shape rig as USD: UsdSkel blend shapes on the neutral mesh and a SkelAnimation of "
           "their weights per frame (blendShapeWeights), the head pose on a single joint the mesh is bound to.")
    inputs = (
        Port("shapes", "mesh.shapes", "the shapes and their neutral (blendshapes.solve, blendshapes.retarget)"),
        Port("weights", "series", "each shape's weight per frame, named by the shapes"),
        Port("topology", "mesh.topology", "the mesh's faces (and UVs)"),
        Port("pose", "pose", "the head pose per frame, for the joint; else the head stays at rest", optional=True),
    )
    outputs = (Port("files", "files", "the exported file"),)
    params = MeshSequenceExporter.common_params

    def footprint(self, params):
        return Whole()

    def specs(self, params, inputs, types):
        if not inputs["weights"].labels:
            raise SpecError("input 'weights' does not name its shapes")
        return super().specs(params, inputs, types)

    def compute(self, ctx):
        from pxr import Tf
        deltas, neutral, names = self._shapes(ctx)
        weights = np.nan_to_num(ctx.read("weights").astype(np.float64))
        (frames,) = ctx.allowed("weights")
        scale = UNITS[ctx.params["units"]]
        stage = new_stage(frames, fps(ctx, "weights"), scale)
        root = f"/dcsflow/{Tf.MakeValidIdentifier(ctx.node)}"
        tokens = [Tf.MakeValidIdentifier(n) for n in names]
        skel = _skeleton(stage, root)
        _mesh(stage, root, skel, ctx.static("topology"), neutral * scale, deltas * scale, tokens)
        poses = ctx.read("pose") if ctx.connected("pose") else np.tile(np.eye(4), (len(weights), 1, 1))
        _animation(stage, root, skel, tokens, frames, weights, poses, scale)
        stage.GetRootLayer().Export(str(ctx.output_file(ctx.params["file"] or f"{ctx.node}.usdc")))
        return {}

    @staticmethod
    def _shapes(ctx) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        shapes = ctx.static("shapes")
        if "neutral" not in shapes:
            raise ValueError("input 'shapes' has no neutral mesh: connect blendshapes.solve's or "
                             "blendshapes.retarget's shapes")
        deltas, neutral = np.asarray(shapes["deltas"], np.float64), np.asarray(shapes["neutral"], np.float64)
        names = ctx.labels("weights")
        if len(deltas) != len(names) or deltas.shape[1:] != neutral.shape:
            raise ValueError(f"input 'shapes' holds {len(deltas)} shapes of {deltas.shape[1]} points, input "
                             f"'weights' names {len(names)}")
        return deltas, neutral, names


def _skeleton(stage, root: str):
    """The SkelRoot and its one-joint Skeleton (the head), bound and resting at the identity."""
    from pxr import Gf, UsdSkel, Vt
    UsdSkel.Root.Define(stage, root)
    skel = UsdSkel.Skeleton.Define(stage, f"{root}/skeleton")
    skel.CreateJointsAttr(Vt.TokenArray(["head"]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1.0)]))
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1.0)]))
    return skel


def _mesh(stage, root: str, skel, topology: dict, neutral: np.ndarray, deltas: np.ndarray, tokens: list[str]) -> None:
    """The neutral mesh, bound rigidly to the head joint, with one BlendShape per shape (file units)."""
    from pxr import Gf, UsdGeom, UsdSkel, Vt
    mesh = UsdGeom.Mesh.Define(stage, f"{root}/mesh")
    write_topology(mesh, topology)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(neutral.astype(np.float32)))
    write_uv(mesh, topology)
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([0]))
    binding.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))
    binding.CreateBlendShapesAttr(Vt.TokenArray(tokens))
    targets = []
    for token, delta in zip(tokens, deltas):
        moved = np.flatnonzero(np.abs(delta).max(1) > MOVED)
        shape = UsdSkel.BlendShape.Define(stage, mesh.GetPath().AppendChild(token))
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(delta[moved].astype(np.float32)))
        shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(moved.astype(np.int32)))
        targets.append(shape.GetPath())
    binding.CreateBlendShapeTargetsRel().SetTargets(targets)


def _animation(stage, root: str, skel, tokens: list[str], frames: range, weights: np.ndarray, poses: np.ndarray,
               scale: float) -> None:
    """The SkelAnimation: the weights per frame and the head pose as the joint's transform."""
    from pxr import Gf, UsdSkel, Vt
    anim = UsdSkel.Animation.Define(stage, f"{root}/animation")
    anim.CreateJointsAttr(Vt.TokenArray(["head"]))
    anim.CreateBlendShapesAttr(Vt.TokenArray(tokens))
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)]))
    translations, rotations = anim.CreateTranslationsAttr(), anim.CreateRotationsAttr()
    values = anim.CreateBlendShapeWeightsAttr()
    for k, frame in enumerate(frames):
        rot = Gf.Matrix3d(*poses[k, :3, :3].T.ravel().tolist())  # Gf matrices act on row vectors
        translations.Set(Vt.Vec3fArray([Gf.Vec3f(*(poses[k, :3, 3] * scale).tolist())]), float(frame))
        rotations.Set(Vt.QuatfArray([Gf.Quatf(rot.ExtractRotation().GetQuat())]), float(frame))
        values.Set(Vt.FloatArray.FromNumpy(weights[k].astype(np.float32)), float(frame))
