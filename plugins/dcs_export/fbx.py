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
from dcs_export import fbxbinary as fb
from dcsflow.face import pointcache
from dcsflow.face import align, fap, headpose, landmarks
from dcsflow.face.surface import vertex_normals

from . import rigs
from .meshseq import MeshSequenceExporter

TICKS = 46_186_158_000  # FBX time units a second


class _Ids:
    def __init__(self):
        self.next = 1_000_000

    def __call__(self) -> int:
        self.next += 1
        return self.next


def _p70(*entries) -> fb.Record:
    rec = fb.Record("Properties70")
    for name, ptype, label, flags, *values in entries:
        vals = [v if isinstance(v, fb.Prop) else (fb.f64(v) if isinstance(v, float) else fb.i32(v)) for v in values]
        rec.add("P", fb.string(name), fb.string(ptype), fb.string(label), fb.string(flags), *vals)
    return rec


def _name(name: str, cls: str) -> fb.Prop:
    return fb.string(name.encode() + b"\x00\x01" + cls.encode())


def _model(ids, name: str, kind: str, translation=(0.0, 0.0, 0.0)) -> tuple[int, fb.Record]:
    mid = ids()
    rec = fb.Record("Model", [fb.i64(mid), _name(name, "Model"), fb.string(kind)])
    rec.add("Version", fb.i32(232))
    rec.children.append(_p70(("Lcl Translation", "Lcl Translation", "", "A", *map(float, translation)),
                             ("Lcl Rotation", "Lcl Rotation", "", "A", 0.0, 0.0, 0.0),
                             ("Lcl Scaling", "Lcl Scaling", "", "A", 1.0, 1.0, 1.0),
                             ("DefaultAttributeIndex", "int", "Integer", "", 0),
                             ("InheritType", "enum", "", "", 1)))
    rec.add("Shading", fb.boolean(True))
    rec.add("Culling", fb.string("CullingOff"))
    return mid, rec


class _Scene:
    """Objects and connections of one FBX scene, with animation curves on a single layer."""

    def __init__(self, fps: float, n_frames: int, first: int):
        self.ids = _Ids()
        self.objects: list[fb.Record] = []
        self.connections: list[fb.Record] = []
        self.fps, self.n, self.first = fps, n_frames, first
        self.stack, self.layer = self.ids(), self.ids()
        stop = self.time(first + n_frames - 1)
        stack = fb.Record("AnimationStack", [fb.i64(self.stack), _name("Take 001", "AnimStack"), fb.string("")])
        stack.children.append(_p70(("LocalStart", "KTime", "Time", "", fb.i64(self.time(first))),
                                   ("LocalStop", "KTime", "Time", "", fb.i64(stop)),
                                   ("ReferenceStart", "KTime", "Time", "", fb.i64(self.time(first))),
                                   ("ReferenceStop", "KTime", "Time", "", fb.i64(stop))))
        self.objects.append(stack)
        self.objects.append(fb.Record("AnimationLayer", [fb.i64(self.layer), _name("BaseLayer", "AnimLayer"),
                                                         fb.string("")]))
        self.oo(self.layer, self.stack)

    def time(self, frame: int) -> int:
        return round(frame * TICKS / self.fps)

    def oo(self, child: int, parent: int) -> None:
        self.connections.append(fb.Record("C", [fb.string("OO"), fb.i64(child), fb.i64(parent)]))

    def op(self, child: int, parent: int, prop: str) -> None:
        self.connections.append(fb.Record("C", [fb.string("OP"), fb.i64(child), fb.i64(parent), fb.string(prop)]))

    def add(self, rec: fb.Record) -> None:
        self.objects.append(rec)

    def animate(self, target: int, prop: str, channels: list[str], values: np.ndarray) -> None:
        """Key a property of an object on every frame: values [F, len(channels)]."""
        node = self.ids()
        rec = fb.Record("AnimationCurveNode", [fb.i64(node), _name(prop.split()[-1][0], "AnimCurveNode"),
                                              fb.string("")])
        rec.children.append(_p70(*[(f"d|{c}", "Number", "", "A", float(values[0, k])) for k, c in enumerate(channels)]))
        self.add(rec)
        self.oo(node, self.layer)
        self.op(node, target, prop)
        times = np.array([self.time(self.first + i) for i in range(len(values))], np.int64)
        for k, c in enumerate(channels):
            cid = self.ids()
            curve = fb.Record("AnimationCurve", [fb.i64(cid), _name("", "AnimCurve"), fb.string("")])
            curve.add("Default", fb.f64(values[0, k]))
            curve.add("KeyVer", fb.i32(4008))
            curve.add("KeyTime", fb.array("l", times))
            curve.add("KeyValueFloat", fb.array("f", values[:, k]))
            curve.add("KeyAttrFlags", fb.array("i", [4]))            # linear interpolation
            curve.add("KeyAttrDataFloat", fb.array("f", [0, 0, 0, 0]))
            curve.add("KeyAttrRefCount", fb.array("i", [len(times)]))
            self.add(curve)
            self.op(cid, node, f"d|{c}")

    def records(self, unit_cm: float) -> list[fb.Record]:
        header = fb.Record("FBXHeaderExtension")
        header.add("FBXHeaderVersion", fb.i32(1003))
        header.add("FBXVersion", fb.i32(fb.VERSION))
        header.add("EncryptionType", fb.i32(0))
        stamp = header.add("CreationTimeStamp")
        for k, v in (("Version", 1000), ("Year", 2000), ("Month", 1), ("Day", 1), ("Hour", 0), ("Minute", 0),
                     ("Second", 0), ("Millisecond", 0)):
            stamp.add(k, fb.i32(v))
        header.add("Creator", fb.string("dcsflow"))
        custom = abs(self.fps - 25.0) > 1e-9
        settings = fb.Record("GlobalSettings")
        settings.add("Version", fb.i32(1000))
        settings.children.append(_p70(
            ("UpAxis", "int", "Integer", "", 1), ("UpAxisSign", "int", "Integer", "", 1),
            ("FrontAxis", "int", "Integer", "", 2), ("FrontAxisSign", "int", "Integer", "", 1),
            ("CoordAxis", "int", "Integer", "", 0), ("CoordAxisSign", "int", "Integer", "", 1),
            ("OriginalUpAxis", "int", "Integer", "", 1), ("OriginalUpAxisSign", "int", "Integer", "", 1),
            ("UnitScaleFactor", "double", "Number", "", float(unit_cm)),
            ("OriginalUnitScaleFactor", "double", "Number", "", float(unit_cm)),
            ("TimeMode", "enum", "", "", 14 if custom else 10),          # 10: PAL, 25 fps; 14: custom
            ("TimeSpanStart", "KTime", "Time", "", fb.i64(self.time(self.first))),
            ("TimeSpanStop", "KTime", "Time", "", fb.i64(self.time(self.first + self.n - 1))),
            ("CustomFrameRate", "double", "Number", "", float(self.fps))))
        docs = fb.Record("Documents")
        docs.add("Count", fb.i32(1))
        doc = docs.add("Document", fb.i64(self.ids()), fb.string(""), fb.string("Scene"))
        doc.children.append(_p70(("ActiveAnimStackName", "KString", "", "", fb.string("Take 001"))))
        doc.add("RootNode", fb.i64(0))
        counts: dict[str, int] = {}
        for rec in self.objects:
            counts[rec.name] = counts.get(rec.name, 0) + 1
        definitions = fb.Record("Definitions")
        definitions.add("Version", fb.i32(100))
        definitions.add("Count", fb.i32(sum(counts.values()) + 1))
        definitions.add("ObjectType", fb.string("GlobalSettings")).add("Count", fb.i32(1))
        for name, count in counts.items():
            definitions.add("ObjectType", fb.string(name)).add("Count", fb.i32(count))
        return [header, fb.Record("FileId", [fb.raw(b"dcsflow-fbx-0001")]),
                fb.Record("CreationTime", [fb.string("2000-01-01 00:00:00:000")]),
                fb.Record("Creator", [fb.string("dcsflow")]), settings, docs, fb.Record("References"),
                definitions, fb.Record("Objects", children=self.objects),
                fb.Record("Connections", children=self.connections)]


def _geometry(ids, name: str, vertices: np.ndarray, topo: dict) -> tuple[int, fb.Record]:
    faces = np.asarray(topo["faces"], np.int64)
    gid = ids()
    rec = fb.Record("Geometry", [fb.i64(gid), _name(name, "Geometry"), fb.string("Mesh")])
    rec.add("GeometryVersion", fb.i32(124))
    rec.add("Vertices", fb.array("d", vertices))
    poly = faces.copy()
    poly[:, 2] = -poly[:, 2] - 1  # the last corner of each polygon is stored as -(index + 1)
    rec.add("PolygonVertexIndex", fb.array("i", poly))
    normals = rec.add("LayerElementNormal", fb.i32(0))
    normals.add("Version", fb.i32(102))
    normals.add("Name", fb.string(""))
    normals.add("MappingInformationType", fb.string("ByPolygonVertex"))
    normals.add("ReferenceInformationType", fb.string("Direct"))
    normals.add("Normals", fb.array("d", vertex_normals(vertices, faces)[faces]))
    layer = fb.Record("Layer", [fb.i32(0)])
    layer.add("Version", fb.i32(100))
    layer.add("LayerElement").children = [fb.Record("Type", [fb.string("LayerElementNormal")]),
                                          fb.Record("TypedIndex", [fb.i32(0)])]
    if "uv" in topo:
        uv = rec.add("LayerElementUV", fb.i32(0))
        uv.add("Version", fb.i32(101))
        uv.add("Name", fb.string("UVMap"))
        uv.add("MappingInformationType", fb.string("ByPolygonVertex"))
        uv.add("ReferenceInformationType", fb.string("IndexToDirect"))
        uv.add("UV", fb.array("d", np.asarray(topo["uv"], np.float64)))
        uv.add("UVIndex", fb.array("i", np.asarray(topo["faces_uv"], np.int64)))
        layer.add("LayerElement").children = [fb.Record("Type", [fb.string("LayerElementUV")]),
                                              fb.Record("TypedIndex", [fb.i32(0)])]
    rec.children.append(layer)
    return gid, rec


class FBX(MeshSequenceExporter):
    type = "export.fbx"
    version = 1
    doc = ("Writes the mesh sequence as binary FBX 7.4 with its UVs and normals, the head's rigid motion on a root "
           "node, and the animation as a skinned rig keyed per frame (rig: skin), as blend shapes keyed by the "
           "FAPs (rig: blendshapes) or as a PC2 point cache beside it (rig: cache).")
    extension = ".fbx"
    inputs = MeshSequenceExporter.inputs + (
        Port("pose", "pose", "the head pose per frame (e.g. fap.encode's), for the root; else fitted to the mesh",
             optional=True),
        Port("landmarks", "landmarks", "the landmarks per frame: rig skin puts a joint at each (first frame)",
             optional=True),
        Port("faps", "faps", "FAPs per frame, for rig blendshapes", optional=True),
        Port("fapu", "fapu", "the FAP encoder's neutral face (its mask and landmark ids), for rig blendshapes",
             optional=True),
        Port("shapes", "mesh.shapes", "blend shapes of the mesh (deltas in the head's frame), for rig blendshapes",
             optional=True),
        Port("weights", "series", "each shape's weight per frame (0 to 1), named by its labels, with input shapes",
             optional=True),
    )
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
        scene = _Scene(ctx.params["fps"], n, first)
        ids = scene.ids
        node = ctx.task.node
        root_id, root = _model(ids, f"{node}_head", "Null")
        scene.add(root)
        scene.oo(root_id, 0)
        # the mesh rests in the head's frame (its pose at frame 0 undone); the root carries the pose
        rest = headpose.to_head(rest_mm[None], poses[:1])[0]
        mesh_id, mesh_model = _model(ids, node, "Mesh")
        geom_id, geom = _geometry(ids, node, rest * scale, topo)
        scene.add(mesh_model)
        scene.add(geom)
        scene.oo(geom_id, mesh_id)
        scene.oo(mesh_id, root_id if ctx.params["rig"] != "skin" else 0)
        scene.animate(root_id, "Lcl Translation", list("XYZ"), poses[:, :3, 3] * scale)
        scene.animate(root_id, "Lcl Rotation", list("XYZ"), np.rad2deg(headpose.euler_xyz(poses[:, :3, :3])))
        if ctx.params["rig"] == "skin":
            self._skin(ctx, scene, root_id, geom_id, rest, poses, scale)
        elif ctx.params["rig"] == "blendshapes":
            self._blendshapes(ctx, scene, geom_id, rest, topo, scale)
        else:
            self._cache(ctx, scene, geom_id, poses, scale)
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

    # ------------------------------------------------------------------ rig: skin

    def _skin(self, ctx, scene: _Scene, root_id: int, geom_id: int, rest: np.ndarray, poses: np.ndarray,
              scale: float) -> None:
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
        for a, block in self._head_space(ctx, poses):
            deltas[a - start:a - start + len(block)] = skin.deltas(block)
        skin_id = ids()
        record = fb.Record("Deformer", [fb.i64(skin_id), _name(f"{ctx.task.node}_skin", "Deformer"), fb.string("Skin")])
        record.add("Version", fb.i32(101))
        record.add("Link_DeformAcuracy", fb.f64(50.0))
        scene.add(record)
        scene.oo(skin_id, geom_id)
        pose_id = ids()
        bind = fb.Record("Pose", [fb.i64(pose_id), _name(f"{ctx.task.node}_bind", "Pose"), fb.string("BindPose")])
        bind.add("Type", fb.string("BindPose"))
        bind.add("Version", fb.i32(100))
        bind.add("NbPoseNodes", fb.i32(len(joints) + 2))
        bind.add("PoseNode").children = [fb.Record("Node", [fb.i64(root_id)]),
                                         fb.Record("Matrix", [fb.array("d", np.eye(4))])]
        names = [f"{ctx.task.node}_{lab}" for lab in labels] + [f"{ctx.task.node}_headjoint"]
        positions = np.vstack([joints, np.zeros((1, 3))]) * scale
        for j, (name, pos) in enumerate(zip(names, positions)):
            jid, joint = _model(ids, name, "LimbNode", pos)
            scene.add(joint)
            scene.oo(jid, root_id)
            attr_id = ids()
            attr = fb.Record("NodeAttribute", [fb.i64(attr_id), _name(name, "NodeAttribute"), fb.string("LimbNode")])
            attr.add("TypeFlags", fb.string("Skeleton"))
            scene.add(attr)
            scene.oo(attr_id, jid)
            link = np.eye(4)
            link[3, :3] = pos  # FBX stores matrices with the translation in the last four numbers
            to_bone = np.eye(4)
            to_bone[3, :3] = -pos  # the mesh (at the origin) in the joint's frame at bind time
            cluster_id = ids()
            cluster = fb.Record("Deformer", [fb.i64(cluster_id), _name(name, "SubDeformer"), fb.string("Cluster")])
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

    # ------------------------------------------------------------------ rig: blend shapes

    def _blendshapes(self, ctx, scene: _Scene, geom_id: int, rest: np.ndarray, topo: dict, scale: float) -> None:
        """Channels for the graph's shapes (inputs shapes, weights) and for the FAPs (faps, fapu)."""
        channels = []  # (name, displacement [V, 3] mm, percent per frame [F])
        if ctx.connected("shapes"):
            deltas = np.asarray(ctx.static("shapes")["deltas"], np.float64)
            weights = ctx.read("weights").astype(np.float64)
            names = list(ctx.labels("weights")) or [f"shape{k:03d}" for k in range(weights.shape[1])]
            if deltas.shape[1:] != rest.shape or weights.shape[1] != len(deltas):
                raise ValueError(f"input 'shapes' holds deltas of shape {deltas.shape} and 'weights' {weights.shape[1]} "
                                 f"a frame, for a mesh of {len(rest)} vertices")
            channels += [(name, deltas[k], 100.0 * weights[:, k]) for k, name in enumerate(names)]
        if ctx.connected("faps"):
            channels += self._fap_channels(ctx, rest, topo)
        blend_id = scene.ids()
        blend = fb.Record("Deformer", [fb.i64(blend_id), _name(f"{ctx.task.node}_shapes", "Deformer"),
                                       fb.string("BlendShape")])
        blend.add("Version", fb.i32(100))
        scene.add(blend)
        scene.oo(blend_id, geom_id)
        for name, delta_mm, percent in channels:
            delta = delta_mm * scale
            nz = np.flatnonzero(np.abs(delta).max(1) > 1e-6)
            shape_id, channel_id = scene.ids(), scene.ids()
            shape = fb.Record("Geometry", [fb.i64(shape_id), _name(name, "Geometry"), fb.string("Shape")])
            shape.add("Version", fb.i32(100))
            shape.add("Indexes", fb.array("i", nz))
            shape.add("Vertices", fb.array("d", delta[nz]))
            shape.add("Normals", fb.array("d", np.zeros((len(nz), 3))))
            channel = fb.Record("Deformer", [fb.i64(channel_id), _name(name, "SubDeformer"),
                                             fb.string("BlendShapeChannel")])
            channel.add("Version", fb.i32(100))
            channel.add("DeformPercent", fb.f64(0.0))
            channel.add("FullWeights", fb.array("d", [100.0]))
            channel.children.append(_p70(("DeformPercent", "Number", "", "A", 0.0)))
            scene.add(shape)
            scene.add(channel)
            scene.oo(channel_id, blend_id)
            scene.oo(shape_id, channel_id)
            scene.animate(channel_id, "DeformPercent", ["DeformPercent"], percent[:, None])

    def _fap_channels(self, ctx, rest: np.ndarray, topo: dict) -> list:
        fapu = ctx.static("fapu")
        if fapu is None or "mask" not in fapu:
            raise ValueError("input 'fapu' has no FAP mask: connect the FAP encoder's fapu output")
        try:
            _, lmset = fap.NeutralFace.from_json(fapu)
            placement = landmarks.load_placement(ctx.params["mesh_landmarks"] or landmarks.ICT_PLACEMENT,
                                                 len(rest))
            vids = placement.vertex_ids(lmset)
        except (landmarks.LandmarkFileError, KeyError, fap.FapError) as e:
            raise ValueError(f"the mesh's landmarks for the FAP shapes: {e}") from None
        amount = ctx.params["shape_units"]
        shapes = rigs.fap_shapes(rest, np.asarray(topo["faces"]), lmset, vids, np.array(fapu["mask"], bool), amount)
        faps = ctx.read("faps").astype(np.float64)
        return [(f"fap{number:02d}", delta, 100.0 * faps[:, number - 1] / amount) for number, delta in shapes.items()]

    # ------------------------------------------------------------------ rig: cache

    def _cache(self, ctx, scene: _Scene, geom_id: int, poses: np.ndarray, scale: float) -> None:
        ids = scene.ids
        name = (ctx.params["file"] or f"{ctx.task.node}.fbx").rsplit(".", 1)[0] + ".pc2"
        path = ctx.output_file(name)
        pointcache.write_blocks(lambda points: pointcache.PC2Writer(path, points, scene.n, scene.first),
                                (block * scale for _, block in self._head_space(ctx, poses)))
        deformer_id, cache_id = ids(), ids()
        deformer = fb.Record("Deformer", [fb.i64(deformer_id), _name(f"{ctx.task.node}_cache", "Deformer"),
                                          fb.string("VertexCacheDeformer")])
        deformer.add("Version", fb.i32(100))
        deformer.children.append(_p70(("ChannelName", "KString", "", "", fb.string(ctx.task.node)),
                                      ("Active", "bool", "", "", 1)))
        cache = fb.Record("Cache", [fb.i64(cache_id), _name(f"{ctx.task.node}_cache", "Cache"), fb.string("")])
        cache.add("Version", fb.i32(100))
        cache.children.append(_p70(("CacheFileName", "KString", "XRefUrl", "", fb.string(name)),
                                   ("CacheAbsoluteFileName", "KString", "XRefUrl", "", fb.string(name)),
                                   ("CacheFileType", "enum", "", "", 2)))  # 2: PC2
        scene.add(deformer)
        scene.add(cache)
        scene.oo(deformer_id, geom_id)
        scene.oo(cache_id, deformer_id)

