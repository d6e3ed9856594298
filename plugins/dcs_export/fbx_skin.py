"""``export.fbx`` rig ``skin``: one joint per landmark under the head's root, the mesh skinned to
them (dcs_export.rigs.Skin), each joint keyed every frame."""

from __future__ import annotations

import numpy as np

from dcsflow.face import headpose

from . import fbxbinary as fb
from . import rigs
from .fbxscene import Scene, model, name_of

def add_skin(ctx, scene: Scene, root_id: int, geom_id: int, rest: np.ndarray, poses: np.ndarray, scale: float,
             head_space) -> None:
    """A joint per landmark under the root, the mesh skinned to them; ``head_space`` yields the
    mesh's frames in the head's frame (blocks of (first frame, [n, V, 3] mm))."""
    ids = scene.ids
    labels = ctx.labels("landmarks")
    start = ctx.allowed("mesh")[0].start
    marks0 = ctx.read("landmarks", range(start, start + 1)).astype(np.float64)
    joints = headpose.to_head(marks0, poses[:1])[0]
    known = np.isfinite(joints).all(1)
    joints, labels = joints[known], [lab for lab, k in zip(labels, known) if k]
    skin = rigs.Skin(rest, joints)
    weights = skin.weights
    deltas = np.zeros((scene.n, len(joints), 3))
    for a, block in head_space:
        deltas[a - start:a - start + len(block)] = skin.deltas(block)
    skin_id = ids()
    record = fb.Record("Deformer", [fb.i64(skin_id), name_of(f"{ctx.node}_skin", "Deformer"), fb.string("Skin")])
    record.add("Version", fb.i32(101))
    record.add("Link_DeformAcuracy", fb.f64(50.0))
    scene.add(record)
    scene.oo(skin_id, geom_id)
    pose_id = ids()
    bind = fb.Record("Pose", [fb.i64(pose_id), name_of(f"{ctx.node}_bind", "Pose"), fb.string("BindPose")])
    bind.add("Type", fb.string("BindPose"))
    bind.add("Version", fb.i32(100))
    bind.add("NbPoseNodes", fb.i32(len(joints) + 2))
    bind.add("PoseNode").children = [fb.Record("Node", [fb.i64(root_id)]),
                                     fb.Record("Matrix", [fb.array("d", np.eye(4))])]
    names = [f"{ctx.node}_{lab}" for lab in labels] + [f"{ctx.node}_headjoint"]
    positions = np.vstack([joints, np.zeros((1, 3))]) * scale
    for j, (name, pos) in enumerate(zip(names, positions)):
        jid, joint = model(ids, name, "LimbNode", pos)
        scene.add(joint)
        scene.oo(jid, root_id)
        attr_id = ids()
        attr = fb.Record("NodeAttribute", [fb.i64(attr_id), name_of(name, "NodeAttribute"), fb.string("LimbNode")])
        attr.add("TypeFlags", fb.string("Skeleton"))
        scene.add(attr)
        scene.oo(attr_id, jid)
        link = np.eye(4)
        link[3, :3] = pos  # FBX stores matrices with the translation in the last four numbers
        to_bone = np.eye(4)
        to_bone[3, :3] = -pos  # the mesh (at the origin) in the joint's frame at bind time
        cluster_id = ids()
        cluster = fb.Record("Deformer", [fb.i64(cluster_id), name_of(name, "SubDeformer"), fb.string("Cluster")])
        cluster.add("Version", fb.i32(100))
        cluster.add("UserData", fb.string(""), fb.string(""))
        nz = np.flatnonzero(weights[:, j] > 0)
        cluster.add("Indexes", fb.array("i", nz))
        cluster.add("Weights", fb.array("d", weights[nz, j]))
        cluster.add("Transform", fb.array("d", to_bone))
        cluster.add("TransformLink", fb.array("d", link))
        scene.add(cluster)
        scene.oo(cluster_id, skin_id)
        scene.oo(jid, cluster_id)
        bind.add("PoseNode").children = [fb.Record("Node", [fb.i64(jid)]),
                                         fb.Record("Matrix", [fb.array("d", link)])]
        if j < len(joints):
            scene.animate(jid, "Lcl Translation", list("XYZ"), pos + deltas[:, j] * scale)
    scene.add(bind)
