"""``export.alembic``: the mesh sequence (with UVs and normals) and the head pose as an Alembic
archive (Ogawa), written by Blender's own Alembic exporter in Blender's Python (the bpy package,
run as a process of its own: it pins numpy < 2).

The node hands Blender the take in its axes (Z up; Y up's (x, y, z) is Blender's (x, -z, y), exact
in float): the first frame with the triangles and UVs, every frame's points as a PC2 point cache
streamed a block at a time, and the head pose; blender_alembic.py builds the scene from them and
exports it, and Blender's exporter turns Z up back into Alembic's Y up.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from dcsflow import Port, SpecError
from dcsflow.face import pointcache

from .meshseq import MeshSequenceExporter

BLENDER_PYTHON_VARIABLE = "DCSFLOW_BLENDER_PYTHON"
CHECKOUT_BLENDER_PYTHON = Path(__file__).resolve().parents[2] / ".venv-blender" / "bin" / "python"
SCRIPT = Path(__file__).with_name("blender_alembic.py")
#: Y up (the store) to Blender's Z up: (x, y, z) -> (x, -z, y)
TO_BLENDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def blender_python() -> Path:
    """Where the Python that has Blender's bpy should be: $DCSFLOW_BLENDER_PYTHON, else the
    checkout's .venv-blender (as .ci/install makes it)."""
    given = os.environ.get(BLENDER_PYTHON_VARIABLE)
    return Path(given) if given else CHECKOUT_BLENDER_PYTHON


def poses_to_blender(poses: np.ndarray, scale: float) -> np.ndarray:
    """[F, 4, 4] head poses (mm, Y up) in Blender's axes and file units."""
    out = np.array(poses, np.float64)
    out[:, :3, 3] *= scale
    swap = np.eye(4)
    swap[:3, :3] = TO_BLENDER
    return swap @ out @ swap.T


class Alembic(MeshSequenceExporter):
    type = "export.alembic"
    version = 1
    doc = ("Writes the mesh sequence as Alembic (.abc, Ogawa) through Blender's own Alembic exporter: a "
           "PolyMesh with its UVs and every frame's points and corner normals, uniform time sampling at the "
           "frame rate; the head pose, where given, as an Xform <node>_head sampled every frame. Needs "
           "Blender's Python (bpy, tests/blender/requirements.txt) at $DCSFLOW_BLENDER_PYTHON or "
           ".venv-blender.")
    extension = ".abc"
    inputs = MeshSequenceExporter.inputs + (
        Port("pose", "pose", "the head pose per frame: written as the transform of an Xform <node>_head",
             optional=True),)
    params = MeshSequenceExporter.unitless_params

    def specs(self, params, inputs, types):
        if not blender_python().exists():
            raise SpecError(f"export.alembic writes through Blender's Alembic exporter and needs Blender's Python "
                            f"(the bpy package): there is none at {blender_python()} (${BLENDER_PYTHON_VARIABLE}, "
                            f"else the checkout's .venv-blender). Install it with `python -m venv .venv-blender && "
                            f".venv-blender/bin/python -m pip install -r tests/blender/requirements.txt` "
                            f"(bash .ci/install does), or set {BLENDER_PYTHON_VARIABLE} to a Python that has bpy")
        return super().specs(params, inputs, types)

    def compute(self, ctx):
        (frames,) = ctx.allowed("mesh")
        scale = self.scale(ctx)
        with tempfile.TemporaryDirectory(prefix="dcsflow-alembic-") as tmp:
            tmp = Path(tmp)
            job = {"rest": str(tmp / "rest.npz"), "cache": str(tmp / "points.pc2"), "pose": None,
                   "name": ctx.node, "first": frames.start, "frames": len(frames), "fps": self.fps(ctx),
                   "out": str(tmp / "take.abc")}
            self._write_rest(ctx, frames, scale, job["rest"])
            pointcache.write_blocks(lambda points: pointcache.PC2Writer(Path(job["cache"]), points, len(frames)),
                                    (block @ TO_BLENDER.T for _, block in self.blocks(ctx, scale)))
            if ctx.connected("pose"):
                job["pose"] = str(tmp / "pose.npy")
                np.save(job["pose"], poses_to_blender(ctx.read("pose"), scale))
            (tmp / "job.json").write_text(json.dumps(job))
            env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}  # its own numpy
            done = subprocess.run([str(blender_python()), str(SCRIPT), str(tmp / "job.json")],
                                  capture_output=True, text=True, env=env)
            if done.returncode != 0 or not Path(job["out"]).exists():
                raise RuntimeError(f"Blender's Alembic exporter failed (exit {done.returncode}): "
                                   f"{(done.stderr or done.stdout).strip()[-2000:]}")
            shutil.move(job["out"], self.path(ctx))
        return {}

    def _write_rest(self, ctx, frames: range, scale: float, path: str) -> None:
        """The first frame's points (Blender's axes, file units), the triangles and the UVs."""
        first = ctx.read("mesh", range(frames.start, frames.start + 1))[0].astype(np.float64) * scale
        topo = self.topology(ctx, len(first))
        rest = {"points": first @ TO_BLENDER.T, "faces": np.asarray(topo["faces"])}
        if "uv" in topo:
            rest |= {"uv": np.asarray(topo["uv"]), "faces_uv": np.asarray(topo["faces_uv"])}
        np.savez(path, **rest)
