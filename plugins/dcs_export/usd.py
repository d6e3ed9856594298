"""``export.usd``: the mesh sequence as a UsdGeomMesh with time-sampled points (usd-core).

A point sample is written only where the mesh changes: at the first and last frame, and at each
frame that differs from the one before or after it (so a still stretch keeps its two ends and
USD's linear interpolation holds it). Long takes go into value clips of ``clip_frames`` frames
each (``<file>.clips/``), so the exporter holds one clip's samples at a time and a reader loads
what it plays.
"""

from __future__ import annotations

import numpy as np

from dcsflow import Param, Port

from .maps import MAPS_INPUT, check_maps_input, displacement_files
from .meshseq import MeshSequenceExporter
from .textures import SHARED_TEXTURES, TEXTURE_INPUTS, check_texture_inputs, faces_per_tile, texture_files, textured, \
    tiles_of


def _samples(block: np.ndarray, before: np.ndarray | None, after: np.ndarray | None, a: int,
             keep: set[int]) -> list[int]:
    """Frames of a block (its first frame is a) that get a sample: those in ``keep`` and those that
    differ from the frame before or the frame after (``before``/``after``: the frames either side of
    the block, None at the take's ends)."""
    ext = [before] if before is not None else []
    ext += list(block) + ([after] if after is not None else [])
    off = 1 if before is not None else 0
    same = [np.array_equal(ext[i], ext[i + 1]) for i in range(len(ext) - 1)]
    out = []
    for i in range(len(block)):
        j = i + off
        still = j >= 1 and same[j - 1] and j < len(same) and same[j]
        if a + i in keep or not still:
            out.append(a + i)
    return out


def new_stage(frames: range, fps: float, scale: float):
    """An in-memory stage: Y up, metersPerUnit from the scale (file units a mm), the take's time
    range at fps, and the default prim /dcsflow."""
    from pxr import Sdf, Usd, UsdGeom
    stage = Usd.Stage.Open(Sdf.Layer.CreateAnonymous("root.usdc"))
    stage.SetMetadata("metersPerUnit", 0.001 / scale)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    stage.SetStartTimeCode(frames.start)
    stage.SetEndTimeCode(frames.stop - 1)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/dcsflow").GetPrim())
    return stage


def write_topology(mesh, topo: dict) -> None:
    """A UsdGeomMesh's triangles, no subdivision."""
    from pxr import UsdGeom, Vt
    faces = np.asarray(topo["faces"])
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.astype(np.int32).ravel()))


def write_uv(mesh, topo: dict) -> None:
    """The topology's UVs, where it has them, as primvars:st (face-varying, indexed)."""
    from pxr import Sdf, UsdGeom, Vt
    if "uv" in topo:
        st = UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                                                     UsdGeom.Tokens.faceVarying)
        st.Set(Vt.Vec2fArray.FromNumpy(np.asarray(topo["uv"], np.float32)))
        st.SetIndices(Vt.IntArray.FromNumpy(np.asarray(topo["faces_uv"], np.int32).ravel()))


def write_materials(stage, mesh, prim_path: str, topology: dict, tiles: list[int], files: dict[int, list[str]],
                    frames: range, displacement: dict[int, list[str]] | None = None, scale: float = 1.0) -> None:
    """A UsdPreviewSurface material per UDIM tile, its diffuse colour a UsdUVTexture of the tile's
    image (``files[tile]``: one path a frame, relative to the layer; time-sampled, the first also
    the default) on primvars:st, wrapping; bound to a GeomSubset of the faces whose UVs lie in the
    tile. With ``displacement`` (the tile's maps, mm, in the same way), the surface's displacement
    input is a UsdUVTexture of the tile's map, raw, its channel times ``scale`` (file units a mm)."""
    from pxr import Sdf, UsdGeom, UsdShade
    looks = f"{prim_path}_looks"
    UsdGeom.Scope.Define(stage, looks)
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim())
    for tile, faces in faces_per_tile(topology, tiles).items():
        material = UsdShade.Material.Define(stage, f"{looks}/tile{tile}")
        surface = UsdShade.Shader.Define(stage, f"{looks}/tile{tile}/surface")
        surface.CreateIdAttr("UsdPreviewSurface")
        surface.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.6)
        reader = UsdShade.Shader.Define(stage, f"{looks}/tile{tile}/st")
        reader.CreateIdAttr("UsdPrimvarReader_float2")
        reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
        image = _texture(stage, f"{looks}/tile{tile}/texture", reader, files[tile], frames, "sRGB")
        rgb = image.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
        surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(rgb)
        if displacement is not None:
            relief = _texture(stage, f"{looks}/tile{tile}/displacement", reader, displacement[tile], frames, "raw")
            relief.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set((scale, scale, scale, scale))
            relief.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set((0.0, 0.0, 0.0, 0.0))
            r = relief.CreateOutput("r", Sdf.ValueTypeNames.Float)
            surface.CreateInput("displacement", Sdf.ValueTypeNames.Float).ConnectToSource(r)
            material.CreateDisplacementOutput().ConnectToSource(surface.ConnectableAPI(), "displacement")
        material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
        subset = UsdGeom.Subset.CreateGeomSubset(mesh, f"tile{tile}", UsdGeom.Tokens.face,
                                                 faces.astype(int).tolist(), "materialBind")
        UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(material)


def _texture(stage, path: str, reader, files: list[str], frames: range, colour_space: str):
    """A UsdUVTexture at ``path`` on the reader's UVs, wrapping, its file time-sampled per frame
    (the first also the default)."""
    from pxr import Sdf, UsdShade
    image = UsdShade.Shader.Define(stage, path)
    image.CreateIdAttr("UsdUVTexture")
    file_input = image.CreateInput("file", Sdf.ValueTypeNames.Asset)
    file_input.Set(Sdf.AssetPath(files[0]))
    for frame, file in zip(frames, files):
        file_input.Set(Sdf.AssetPath(file), float(frame))
    image.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    for wrap in ("wrapS", "wrapT"):
        image.CreateInput(wrap, Sdf.ValueTypeNames.Token).Set("repeat")
    image.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(colour_space)
    return image


def write_pose(stage, path: str, poses: np.ndarray, frames: range, scale: float) -> None:
    """An Xform whose transform is the head pose (head to rig) per frame, in file units: what a
    package parents a helmet, a camera or a head bone to."""
    from pxr import Gf, UsdGeom
    op = UsdGeom.Xform.Define(stage, path).AddTransformOp()
    for pose, frame in zip(poses, frames):
        m = np.array(pose, np.float64)
        m[:3, 3] *= scale
        op.Set(Gf.Matrix4d(m.T.tolist()), float(frame))  # Gf matrices act on row vectors


class USD(MeshSequenceExporter):
    type = "export.usd"
    version = 1
    doc = ("Writes the mesh sequence as USD (usd-core): a UsdGeomMesh with its UVs (primvars:st), points sampled "
           "in time where they change, the frame rate and metersPerUnit; long takes in value clips; the head pose, "
           "where given, as a time-sampled Xform; a texture atlas, where given, as a UsdPreviewSurface material per "
           "UDIM tile whose texture file is time-sampled per frame, its PNGs those of an export.texture node's "
           "folder (input textures) or written into <file stem>_textures/ (inputs texture, texture_info); with "
           "input maps (an export.maps node's folder), each material's displacement a UsdUVTexture of its tile's map.")
    extension = ".usdc"
    inputs = MeshSequenceExporter.inputs + (
        Port("pose", "pose", "the head pose per frame: written as the time-sampled transform of an Xform "
             "<node>_head", optional=True),) + TEXTURE_INPUTS + (SHARED_TEXTURES, MAPS_INPUT)
    params = MeshSequenceExporter.common_params + (
        Param("clip_frames", "int", 500, "frames per value clip; a take no longer than this is one file",
              min=10, max=1_000_000),
    )

    def compute(self, ctx):
        from pxr import Sdf, Tf, Usd, UsdGeom, Vt
        (frames,) = ctx.allowed("mesh")
        n, fps, clip = len(frames), self.fps(ctx), ctx.params["clip_frames"]
        name = ctx.params["file"] or f"{ctx.node}{self.extension}"
        stage = new_stage(frames, fps, self.scale(ctx))
        prim_path = f"/dcsflow/{Tf.MakeValidIdentifier(ctx.node)}"
        mesh = UsdGeom.Mesh.Define(stage, prim_path)
        clipped = n > clip
        starts = list(range(frames.start, frames.stop, clip))
        keep = {frames.start, frames.stop - 1}
        if clipped:
            keep |= set(starts) | {min(s + clip, frames.stop) - 1 for s in starts}
        clip_paths, active, times = [], [], []
        layer, before = None, None
        blocks = self.blocks(ctx, self.scale(ctx))
        pending = next(blocks)
        while pending is not None:
            a, block = pending
            pending = next(blocks, None)
            if before is None:
                self._rest(ctx, mesh, block[0], clipped)
            for f in _samples(block, before, None if pending is None else pending[1][0], a, keep):
                if clipped and (f - frames.start) % clip == 0:  # a clip starts
                    if layer is not None:
                        layer.Export(str(ctx.output_file(clip_paths[-1])))
                    layer = Sdf.Layer.CreateAnonymous("clip.usdc")
                    Sdf.CreatePrimInLayer(layer, prim_path).specifier = Sdf.SpecifierOver
                    for attr in ("points", "extent"):
                        Sdf.AttributeSpec(layer.GetPrimAtPath(prim_path), attr, Sdf.ValueTypeNames.Point3fArray
                                          if attr == "points" else Sdf.ValueTypeNames.Float3Array)
                    end = min(f + clip, frames.stop) - 1
                    clip_paths.append(f"{name}.clips/{len(clip_paths):05d}.usdc")
                    active.append((float(f), float(len(clip_paths) - 1)))
                    times += [(float(f), float(f)), (float(end), float(end))]
                pts = block[f - a].astype(np.float32)
                box = Vt.Vec3fArray.FromNumpy(np.stack([pts.min(0), pts.max(0)]))
                if layer is None:
                    mesh.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(pts), float(f))
                    mesh.GetExtentAttr().Set(box, float(f))
                else:
                    layer.SetTimeSample(f"{prim_path}.points", float(f), Vt.Vec3fArray.FromNumpy(pts))
                    layer.SetTimeSample(f"{prim_path}.extent", float(f), box)
            before = block[-1]
        if layer is not None:
            layer.Export(str(ctx.output_file(clip_paths[-1])))
            clips = Usd.ClipsAPI(mesh.GetPrim())
            clips.SetClipAssetPaths(Sdf.AssetPathArray([f"./{p}" for p in clip_paths]))
            clips.SetClipPrimPath(prim_path)
            clips.SetClipActive(active)
            clips.SetClipTimes(times)
        if ctx.connected("pose"):
            write_pose(stage, f"{prim_path}_head", ctx.read("pose"), frames, self.scale(ctx))
        if textured(ctx):
            tiles = tiles_of(ctx)
            maps = displacement_files(ctx, name, frames, tiles) if ctx.connected("maps") else None
            write_materials(stage, mesh, prim_path, ctx.static("topology"), tiles, texture_files(ctx, name, frames),
                            frames, maps, self.scale(ctx))
        stage.GetRootLayer().Export(str(ctx.output_file(name)))
        return {}

    def specs(self, params, inputs, types):
        check_texture_inputs(inputs)
        out = super().specs(params, inputs, types)
        check_maps_input(inputs, inputs["mesh"].n_frames)
        return out

    def _rest(self, ctx, mesh, first: np.ndarray, clipped: bool) -> None:
        """Topology, UVs and, in one file, the first frame's points as the rest pose (with clips a
        default in the root layer would hide the clips' samples)."""
        from pxr import Vt
        topo = self.topology(ctx, len(first))
        write_topology(mesh, topo)
        points = mesh.CreatePointsAttr()
        if not clipped:
            points.Set(Vt.Vec3fArray.FromNumpy(first.astype(np.float32)))
        mesh.CreateExtentAttr()
        write_uv(mesh, topo)


