"""An FBX 7.4 scene as records (dcs_export.fbxbinary writes them): objects and connections, the
mesh's geometry with normals and UVs, models, and animation curves keyed on every frame of one
layer. The rigs (fbx_skin, fbx_shapes, fbx_cache) add their deformers to it."""

from __future__ import annotations

import numpy as np

from dcsflow.face.surface import vertex_normals

from . import fbxbinary as fb

TICKS = 46_186_158_000  # FBX time units a second


class Ids:
    def __init__(self):
        self.next = 1_000_000

    def __call__(self) -> int:
        self.next += 1
        return self.next


def p70(*entries) -> fb.Record:
    rec = fb.Record("Properties70")
    for name, ptype, label, flags, *values in entries:
        vals = [v if isinstance(v, fb.Prop) else (fb.f64(v) if isinstance(v, float) else fb.i32(v)) for v in values]
        rec.add("P", fb.string(name), fb.string(ptype), fb.string(label), fb.string(flags), *vals)
    return rec


def name_of(name: str, cls: str) -> fb.Prop:
    return fb.string(name.encode() + b"\x00\x01" + cls.encode())


def model(ids, name: str, kind: str, translation=(0.0, 0.0, 0.0)) -> tuple[int, fb.Record]:
    mid = ids()
    rec = fb.Record("Model", [fb.i64(mid), name_of(name, "Model"), fb.string(kind)])
    rec.add("Version", fb.i32(232))
    rec.children.append(p70(("Lcl Translation", "Lcl Translation", "", "A", *map(float, translation)),
                             ("Lcl Rotation", "Lcl Rotation", "", "A", 0.0, 0.0, 0.0),
                             ("Lcl Scaling", "Lcl Scaling", "", "A", 1.0, 1.0, 1.0),
                             ("DefaultAttributeIndex", "int", "Integer", "", 0),
                             ("InheritType", "enum", "", "", 1)))
    rec.add("Shading", fb.boolean(True))
    rec.add("Culling", fb.string("CullingOff"))
    return mid, rec


class Scene:
    """Objects and connections of one FBX scene, with animation curves on a single layer."""

    def __init__(self, fps: float, n_frames: int, first: int):
        self.ids = Ids()
        self.objects: list[fb.Record] = []
        self.connections: list[fb.Record] = []
        self.fps, self.n, self.first = fps, n_frames, first
        self.stack, self.layer = self.ids(), self.ids()
        stop = self.time(first + n_frames - 1)
        stack = fb.Record("AnimationStack", [fb.i64(self.stack), name_of("Take 001", "AnimStack"), fb.string("")])
        stack.children.append(p70(("LocalStart", "KTime", "Time", "", fb.i64(self.time(first))),
                                   ("LocalStop", "KTime", "Time", "", fb.i64(stop)),
                                   ("ReferenceStart", "KTime", "Time", "", fb.i64(self.time(first))),
                                   ("ReferenceStop", "KTime", "Time", "", fb.i64(stop))))
        self.objects.append(stack)
        self.objects.append(fb.Record("AnimationLayer", [fb.i64(self.layer), name_of("BaseLayer", "AnimLayer"),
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
        rec = fb.Record("AnimationCurveNode", [fb.i64(node), name_of(prop.split()[-1][0], "AnimCurveNode"),
                                              fb.string("")])
        rec.children.append(p70(*[(f"d|{c}", "Number", "", "A", float(values[0, k])) for k, c in enumerate(channels)]))
        self.add(rec)
        self.oo(node, self.layer)
        self.op(node, target, prop)
        times = np.array([self.time(self.first + i) for i in range(len(values))], np.int64)
        for k, c in enumerate(channels):
            cid = self.ids()
            curve = fb.Record("AnimationCurve", [fb.i64(cid), name_of("", "AnimCurve"), fb.string("")])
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
        settings.children.append(p70(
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
        doc.children.append(p70(("ActiveAnimStackName", "KString", "", "", fb.string("Take 001"))))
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


def geometry(ids, name: str, vertices: np.ndarray, topo: dict) -> tuple[int, fb.Record]:
    faces = np.asarray(topo["faces"], np.int64)
    gid = ids()
    rec = fb.Record("Geometry", [fb.i64(gid), name_of(name, "Geometry"), fb.string("Mesh")])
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
