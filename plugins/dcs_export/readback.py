"""Reading exported files back with independent readers (ufbx, pxr), for tests and benchmarks.
Each ufbx read runs in a child process of its own, which never frees the scene it read
(dcsflow.face.isolated)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dcsflow.face.isolated import in_child, keep


def ufbx_positions(path: Path, times: list[float]) -> tuple[dict, np.ndarray]:
    """What ufbx reads from an FBX in strict mode, and the first mesh's evaluated world positions
    [len(times), V, 3] (file units) at the given times (seconds)."""
    return in_child(_ufbx_positions, path, times)


def _moved(xyz: np.ndarray, matrix) -> np.ndarray:
    """Points moved by a ufbx affine matrix (read here, so that its wrapper is gone when this returns)."""
    a = np.array([[c.x, c.y, c.z] for c in (matrix.c0, matrix.c1, matrix.c2, matrix.c3)]).T
    return xyz @ a[:, :3].T + a[:, 3]


def _ufbx_positions(path: Path, times: list[float]) -> tuple[dict, np.ndarray]:
    import ufbx
    scene = ufbx.load_file(str(path), strict=True, load_external_files=True)
    mesh = scene.meshes[0]
    info = {"vertices": mesh.num_vertices, "faces": mesh.num_faces, "uv": mesh.vertex_uv.exists,
            "fps": scene.settings.frames_per_second, "unit_m": scene.settings.unit_meters,
            "skins": [len(s.clusters) for s in mesh.skin_deformers],
            "channels": [len(b.channels) for b in mesh.blend_deformers], "caches": len(mesh.cache_deformers)}
    if mesh.vertex_uv.exists:
        info["uv_values"] = np.array([[v.x, v.y] for v in mesh.vertex_uv.values])
    out = []
    for t in times:
        ev = ufbx.evaluate_scene(scene, scene.anim, t, evaluate_skinning=True, evaluate_caches=True,
                                 load_external_files=True)
        m = ev.meshes[0]
        pos = np.array([[p.x, p.y, p.z] for p in m.skinned_position.values])
        xyz = np.zeros((m.num_vertices, 3))
        xyz[np.array(list(m.vertex_indices))] = pos[np.array(list(m.skinned_position.indices))]
        if m.skinned_is_local:
            xyz = _moved(xyz, m.instances[0].geometry_to_world)
        out.append(xyz)
        del m, ev  # an evaluated scene must be freed before the scene it came from, and its parts before it
    keep(mesh, scene)
    return info, np.stack(out)


def ufbx_skin_weights(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per joint of the first mesh's first skin: the vertices it binds and their weights, as ufbx
    reads them."""
    return in_child(_ufbx_skin_weights, path)


def _ufbx_skin_weights(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    import ufbx
    scene = ufbx.load_file(str(path), strict=True)
    meshes = scene.meshes
    mesh = meshes[0]
    deformers = mesh.skin_deformers
    deformer = deformers[0]
    clusters = deformer.clusters
    out = {}
    for i in range(len(clusters)):
        c = clusters[i]
        bone = c.bone_node
        out[bone.name] = (np.array(list(c.vertices)), np.array(list(c.weights)))
        del bone, c
    # every wrapper held until here: one outliving its parent (a temporary such as
    # mesh.skin_deformers[0]) crashes ufbx's bindings when it goes
    keep(clusters, deformer, deformers, mesh, meshes, scene)
    return out


def usd_points(path: Path, prim: str, frames: list[int]) -> tuple[dict, np.ndarray]:
    """The stage's frame rate, unit and time range, and a mesh's points at the frames [n, V, 3]."""
    from pxr import Usd, UsdGeom
    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(prim))
    info = {"fps": stage.GetFramesPerSecond(), "meters_per_unit": UsdGeom.GetStageMetersPerUnit(stage),
            "range": (stage.GetStartTimeCode(), stage.GetEndTimeCode()),
            "samples": list(mesh.GetPointsAttr().GetTimeSamples())}
    return info, np.stack([np.array(mesh.GetPointsAttr().Get(f)) for f in frames])


def ufbx_materials(path: Path) -> list[dict]:
    """What ufbx reads of the first mesh's materials: each one's name, the relative file names of
    its diffuse colour and displacement textures (None without one), its displacement factor and
    how many faces it covers."""
    return in_child(_ufbx_materials, path)


def _ufbx_materials(path: Path) -> list[dict]:
    import ufbx
    scene = ufbx.load_file(str(path), strict=True)
    mesh = scene.meshes[0]
    counts = np.bincount(np.array(list(mesh.face_material), np.int64), minlength=len(mesh.materials))
    out = []
    for k, m in enumerate(mesh.materials):
        diffuse = [t.texture.relative_filename for t in m.textures if t.material_prop == "DiffuseColor"]
        relief = [t.texture.relative_filename for t in m.textures if t.material_prop == "DisplacementColor"]
        out.append({"name": m.name, "diffuse": diffuse[0] if diffuse else None, "faces": int(counts[k]),
                    "displacement": relief[0] if relief else None,
                    "displacement_factor": float(m.fbx.displacement_factor.value_vec4[0])})
    keep(mesh, scene)
    return out


def ufbx_mesh(path: Path) -> dict:
    """What ufbx reads of the first mesh's surface: its triangles [F, 3] (vertex ids), the UV of
    each corner [F, 3, 2] (None without UVs) and the names of its first blend deformer's channels."""
    return in_child(_ufbx_mesh, path)


def _ufbx_mesh(path: Path) -> dict:
    import ufbx
    scene = ufbx.load_file(str(path), strict=True)
    mesh = scene.meshes[0]
    faces = np.array(list(mesh.vertex_indices), np.int64).reshape(-1, 3)
    uv = None
    if mesh.vertex_uv.exists:
        values = np.array([[v.x, v.y] for v in mesh.vertex_uv.values])
        uv = values[np.array(list(mesh.vertex_uv.indices), np.int64)].reshape(-1, 3, 2)
    channels = []
    blends = mesh.blend_deformers
    if len(blends):
        deformer = blends[0]
        wrapped = deformer.channels
        for i in range(len(wrapped)):
            channel = wrapped[i]
            channels.append(str(channel.name))
        keep(wrapped, deformer)
    keep(blends, mesh, scene)
    return {"faces": faces, "uv": uv, "channels": channels}


def usd_surface(path: Path, prim: str) -> dict:
    """A UsdGeomMesh's triangles [F, 3], the UV of each corner [F, 3, 2] (primvars:st, None
    without) and every texture file its materials' UsdUVTexture shaders name at any time, resolved
    against the layer."""
    from pxr import Usd, UsdGeom, UsdShade
    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath(prim))
    faces = np.array(mesh.GetFaceVertexIndicesAttr().Get(), np.int64).reshape(-1, 3)
    st = UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st")
    uv = np.array(st.ComputeFlattened(), np.float64).reshape(-1, 3, 2) if st else None
    files = set()
    for p in stage.Traverse():
        shader = UsdShade.Shader(p)
        if shader and shader.GetIdAttr().Get() == "UsdUVTexture":
            attr = shader.GetInput("file").GetAttr()
            for t in [Usd.TimeCode.Default()] + [Usd.TimeCode(s) for s in attr.GetTimeSamples()]:
                files.add(Path(attr.Get(t).resolvedPath or (Path(path).parent / attr.Get(t).path)))
    return {"faces": faces, "uv": uv, "textures": sorted(files)}


def usdskel_rig(path: Path, times: list[float] | None = None) -> dict:
    """A UsdSkel blend-shape rig as pxr's UsdSkel API reads it: the stage's fps and metersPerUnit,
    the bound mesh's rest points [V, 3], its blend shapes' names and dense offsets [S, V, 3], and
    the animation's blend-shape weights [T, S] and joint skinning transforms [T, 4, 4] (row-vector
    convention) at ``times`` (by default each time sample of the weights), with those times."""
    from pxr import Usd, UsdGeom, UsdSkel
    stage = Usd.Stage.Open(str(path))
    cache = UsdSkel.Cache()
    root = next(UsdSkel.Root(p) for p in stage.Traverse() if p.IsA(UsdSkel.Root))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    binding = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)[0]
    skel = cache.GetSkelQuery(binding.GetSkeleton())
    target = binding.GetSkinningTargets()[0].GetPrim()
    api = UsdSkel.BindingAPI(target)
    rest = np.array(UsdGeom.Mesh(target).GetPointsAttr().Get(), np.float64)
    offsets = []
    for p in api.GetBlendShapeTargetsRel().GetTargets():
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(p))
        dense = np.zeros_like(rest)
        dense[np.array(shape.GetPointIndicesAttr().Get(), np.int64)] = np.array(shape.GetOffsetsAttr().Get())
        offsets.append(dense)
    anim = skel.GetAnimQuery()
    if times is None:
        times = sorted(UsdSkel.Animation(anim.GetPrim()).GetBlendShapeWeightsAttr().GetTimeSamples())
    return {"fps": stage.GetFramesPerSecond(), "meters_per_unit": UsdGeom.GetStageMetersPerUnit(stage),
            "rest": rest, "names": list(api.GetBlendShapesAttr().Get()),
            "order": list(anim.GetBlendShapeOrder()), "offsets": np.array(offsets), "times": times,
            "weights": np.array([np.array(anim.ComputeBlendShapeWeights(t)) for t in times]),
            "joints": np.array([np.array(skel.ComputeSkinningTransforms(t)[0]) for t in times])}
