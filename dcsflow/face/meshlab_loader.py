"""pymeshlab's importers run in a child process of their own, because some damaged OBJ, PLY and
VRML files make them crash (a segmentation fault or an abort, found by fuzzing). A crash then
fails the one read, with the file named, and the next read starts a new child.

The child lives as long as the process that asked for it. Protocol over its stdin and stdout:
a path line in; a length-prefixed ``.npz`` out (``error`` or ``vertices``, ``faces``, ``rgb``,
``corner_uv``).
"""

from __future__ import annotations

import io
import os
import struct
import subprocess
import sys
import threading

import numpy as np

_LENGTH = struct.Struct("<Q")


class LoaderCrashed(RuntimeError):
    pass


class _Child:
    def __init__(self) -> None:
        self.proc: subprocess.Popen | None = None
        self.lock = threading.Lock()

    def load(self, path: str) -> dict[str, np.ndarray]:
        with self.lock:
            if self.proc is None or self.proc.poll() is not None:
                self.proc = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
            try:
                self.proc.stdin.write(path.encode("utf-8", "surrogateescape") + b"\n")
                self.proc.stdin.flush()
                head = self.proc.stdout.read(_LENGTH.size)
                if len(head) < _LENGTH.size:
                    raise EOFError
                (n,) = _LENGTH.unpack(head)
                data = self.proc.stdout.read(n)
                if len(data) < n:
                    raise EOFError
            except (EOFError, BrokenPipeError, OSError):
                code = self.proc.wait()
                self.proc = None
                raise LoaderCrashed(f"pymeshlab crashed reading it (exit {code})") from None
        with np.load(io.BytesIO(data)) as z:
            return {k: z[k] for k in z.files}


_child = _Child()


def load(path: str) -> dict[str, np.ndarray]:
    """The mesh in a file as pymeshlab reads it; {"error": message} where it refuses the file;
    LoaderCrashed where it crashes on it."""
    return _child.load(os.path.abspath(path))


def _serve() -> None:
    import pymeshlab
    out = os.fdopen(os.dup(1), "wb")  # the answers' own channel: whatever the importers print goes to stderr
    os.dup2(2, 1)
    for line in sys.stdin.buffer:
        path = line.rstrip(b"\n").decode("utf-8", "surrogateescape")
        arrays: dict[str, np.ndarray] = {}
        ms = pymeshlab.MeshSet()
        cwd = os.getcwd()
        try:
            ms.load_new_mesh(path)
            m = ms.current_mesh()
            arrays = {"vertices": m.vertex_matrix().astype(np.float32), "faces": m.face_matrix().astype(np.int32)}
            if m.has_vertex_color():
                arrays["rgb"] = np.clip(m.vertex_color_matrix()[:, :3] * 255 + 0.5, 0, 255).astype(np.uint8)
            if m.has_wedge_tex_coord():
                arrays["corner_uv"] = m.wedge_tex_coord_matrix().astype(np.float32)
        except pymeshlab.PyMeshLabException as e:
            arrays = {"error": np.array(str(e))}
        finally:
            os.chdir(cwd)  # its VRML importer moves into the file's folder and does not always come back
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        out.write(_LENGTH.pack(buf.tell()) + buf.getvalue())
        out.flush()


if __name__ == "__main__":
    _serve()
