"""``export.fbx`` rig ``cache``: the exact per-vertex motion as a PC2 point cache beside the FBX,
referenced by a vertex cache deformer."""

from __future__ import annotations

from dcsflow.face import pointcache

from . import fbxbinary as fb
from .fbxscene import Scene, name_of, p70

def add_cache(ctx, scene: Scene, geom_id: int, scale: float, head_space) -> None:
    """The exact motion as a PC2 file beside the FBX and a vertex cache deformer reading it;
    ``head_space`` as for add_skin."""
    ids = scene.ids
    name = (ctx.params["file"] or f"{ctx.node}.fbx").rsplit(".", 1)[0] + ".pc2"
    path = ctx.output_file(name)
    pointcache.write_blocks(lambda points: pointcache.PC2Writer(path, points, scene.n, scene.first),
                            (block * scale for _, block in head_space))
    deformer_id, cache_id = ids(), ids()
    deformer = fb.Record("Deformer", [fb.i64(deformer_id), name_of(f"{ctx.node}_cache", "Deformer"),
                                      fb.string("VertexCacheDeformer")])
    deformer.add("Version", fb.i32(100))
    deformer.children.append(p70(("ChannelName", "KString", "", "", fb.string(ctx.node)),
                                  ("Active", "bool", "", "", 1)))
    cache = fb.Record("Cache", [fb.i64(cache_id), name_of(f"{ctx.node}_cache", "Cache"), fb.string("")])
    cache.add("Version", fb.i32(100))
    cache.children.append(p70(("CacheFileName", "KString", "XRefUrl", "", fb.string(name)),
                               ("CacheAbsoluteFileName", "KString", "XRefUrl", "", fb.string(name)),
                               ("CacheFileType", "enum", "", "", 2)))  # 2: PC2
    scene.add(deformer)
    scene.add(cache)
    scene.oo(deformer_id, geom_id)
    scene.oo(cache_id, deformer_id)
