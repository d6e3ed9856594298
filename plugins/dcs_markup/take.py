"""What the mark-up page shows and changes of a take: each frame's scan model, its landmarks as
stored with the journal's edits over them, their confidence, the warnings the store's nodes
recorded about the frame, the conformed generic mesh, and the edits themselves.

Frames are read from the store one chunk at a time as the page asks for them (a few chunks are
kept), so a take of any length opens at once. Every position the page sends is checked against
the frame's model before anything is journaled.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from dcs_landmarks import corrections as landmark_edits
from dcsflow.face.conform import edges_of
from dcsflow import StoreError
from dcsflow.face import align, landmarks
from dcsflow import Journal, JournalError
from dcsflow import NumberError, node_records, parse_int
from dcsflow import Store, StoreWarnings
from dcsflow.face.surface import Surface, vertex_normals
from dcsflow.face.porttypes import named

SCAN = named("scan")
COLOURS = named("scan.colours")

#: a dragged landmark must lie this close to the frame's model (mm)
ON_SURFACE_MM = 0.5

#: at most how long an edit waits while another writer (`dcsflow landmarks edit`, a script) holds
#: the journal's lock, before it answers 503 (s)
JOURNAL_WAIT = 1.0


class MarkupError(ValueError):
    """A request the page (or anyone) made that cannot be done: ``status`` is the HTTP answer."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def frame_number(text: str) -> int:
    """A frame number the page sent as text (in a URL), read as the command line reads one."""
    try:
        return parse_int(text)
    except NumberError as e:
        raise MarkupError(400, f"frame {e}") from None


@dataclass
class FrameModel:
    frame: int
    vertices: np.ndarray  # [V, 3] float32 mm
    faces: np.ndarray  # [T, 3] int32
    rgb: np.ndarray  # [V, 3] uint8
    _surface: Surface | None = None
    _encoded: bytes | None = None

    @property
    def surface(self) -> Surface:
        if self._surface is None:
            surface = Surface(self.vertices, self.faces)
            if not surface.empty:
                surface.closest(self.vertices[:1])  # Open3D builds its search tree on the first query
            self._surface = surface
        return self._surface

    def encoded(self) -> bytes:
        if self._encoded is None:
            self._encoded = self._encode()
        return self._encoded

    def _encode(self) -> bytes:
        """The page's binary form, little-endian: b'DCSM', vertex and face counts (uint32), then
        positions and normals (float32 [V, 3]), colours (uint8 [V, 3], padded to 4 bytes) and
        faces (uint32 [T, 3])."""
        v, f = len(self.vertices), len(self.faces)
        rgb = self.rgb.astype(np.uint8).tobytes()
        rgb += bytes(-len(rgb) % 4)
        return b"".join([b"DCSM", np.array([v, f], "<u4").tobytes(), self.vertices.astype("<f4").tobytes(),
                         vertex_normals(self.vertices, self.faces).astype("<f4").tobytes(), rgb,
                         self.faces.astype("<u4").tobytes()])


class MarkupTake:
    """One store opened for mark-up. Thread-safe: the server answers requests in threads."""

    def __init__(self, location: str, low_confidence: float = landmarks.LOW_CONFIDENCE, cached_chunks: int = 2):
        self.store = Store.open(location, mode="r")
        found = landmark_edits.find(self.store)
        self.node, self.labels, self.n_frames = found.node, found.labels, found.n_frames
        self.low_confidence = low_confidence
        records = node_records(self.store.engine_dir)
        self.scan_node = self._upstream_scan(records)
        self.colour_node = self._colours_of_scan(records)
        self.generic_node = self._downstream_generic(records)
        self.names = _landmark_names(self.labels)
        self._chunks: OrderedDict[int, list] = OrderedDict()
        self._cached_chunks = cached_chunks
        self._lock = threading.Lock()
        self._edges: np.ndarray | None = None
        self._warnings = StoreWarnings(self.store.engine_dir)

    # -------------------------------------------------------------- where things are

    def _upstream_scan(self, records: dict) -> str:
        """The node whose scan the landmarks were tracked on: the nearest upstream scan output."""
        todo, seen = [self.node], set()
        while todo:
            node = todo.pop(0)
            for ref in records.get(node, {}).get("inputs", {}).values():
                up, port = ref.split(".", 1)
                if self._is_scan(up, port):
                    return f"{up}.{port}"
                if up not in seen:
                    seen.add(up)
                    todo.append(up)
        raise StoreError(f"{self.store.location}: node '{self.node}' has no scan upstream of it: "
                         "the mark-up page needs the models the landmarks lie on")

    def _colours_of_scan(self, records: dict) -> str | None:
        """A node that coloured the same scans from the colour cameras (texture.scan), if the store
        holds its output: the page shows its colours on the scan."""
        for node, rec in records.items():
            if rec.get("type") == "texture.scan" and rec.get("inputs", {}).get("scan") == self.scan_node \
                    and self._is_ragged(node, "colours", {"rgb"}):
                return f"{node}.colours"
        return None

    def _is_scan(self, node: str, port: str) -> bool:
        return self._is_ragged(node, port, {"vertices", "faces"})

    def _is_ragged(self, node: str, port: str, fields: set[str]) -> bool:
        """Whether the store holds a ragged output of the node's port with these fields."""
        try:
            group = self.store.root[self.store.key(node, port)]
        except KeyError:
            return False
        return group.attrs.get("dcsflow_layout") == "ragged" and any(
            set(g.attrs.get("fields", ())) >= fields for _, g in group.groups())

    def _downstream_generic(self, records: dict) -> str | None:
        """A node that conformed a generic mesh through these landmarks (mesh + topology), if any."""
        for node, rec in records.items():
            if f"{self.node}.landmarks" in rec.get("inputs", {}).values():
                try:
                    group = self.store.root[f"nodes/{node}"]
                except KeyError:
                    continue
                if "mesh" in group and "topology" in group:
                    return node
        return None

    def check_frame(self, frame) -> int:
        if isinstance(frame, bool) or not isinstance(frame, int):
            raise MarkupError(400, f"frame {frame!r}: expected a whole number")
        if not 0 <= frame < self.n_frames:
            raise MarkupError(404, f"frame {frame}: the take has frames 0 to {self.n_frames - 1}")
        return frame

    def check_landmark(self, landmark) -> int:
        if not isinstance(landmark, str) or landmark not in self.labels:
            raise MarkupError(404, f"landmark {landmark!r}: node '{self.node}' has no such landmark")
        return self.labels.index(landmark)

    # -------------------------------------------------------------- reading

    def model(self, frame: int) -> FrameModel:
        frame = self.check_frame(frame)
        fc = self.store.frame_chunk
        chunk = frame // fc
        with self._lock:
            models = self._chunks.get(chunk)
            if models is not None:
                self._chunks.move_to_end(chunk)
        if models is None:
            node, port = self.scan_node.split(".", 1)
            frames = range(chunk * fc, min((chunk + 1) * fc, self.n_frames))
            try:
                rows = self.store.read_ragged(node, port, frames, SCAN.fields)
            except Exception as e:  # a chunk being rewritten by a run, or damaged
                raise MarkupError(503, f"frames {frames.start}-{frames.stop - 1} of '{self.scan_node}' cannot be "
                                       f"read now ({type(e).__name__}: {e}); try again after the run") from None
            models = [FrameModel(f, r["vertices"], r["faces"], rgb) for f, r, rgb in zip(frames, rows,
                                                                                       self._colours(frames, rows))]
            with self._lock:
                self._chunks[chunk] = models
                while len(self._chunks) > self._cached_chunks:
                    self._chunks.popitem(last=False)
        return models[frame - chunk * fc]

    def _colours(self, frames: range, rows: list[dict]) -> list[np.ndarray]:
        """Each frame's vertex colours: the colour node's where it has the frame's scan, else the scan's."""
        out = [r["rgb"] for r in rows]
        if self.colour_node is None:
            return out
        node, port = self.colour_node.split(".", 1)
        try:
            coloured = self.store.read_ragged(node, port, frames, COLOURS.fields)
        except (StoreError, KeyError, ValueError):  # not computed for these frames yet: the scan's own colours
            return out
        return [c["rgb"] if len(c["rgb"]) == len(r["vertices"]) else r["rgb"] for c, r in zip(coloured, rows)]

    def edits(self) -> dict[int, dict[str, list[float]]]:
        return Journal(self.store.engine_dir).edits(landmark_edits.TARGET)

    def landmarks(self, frame: int) -> dict:
        """The frame's landmarks as the page shows them (stored, with the journal's edits over them)
        and the warnings recorded about the frame: those naming it, and those of the items that
        computed it that name no frame."""
        frame = self.check_frame(frame)
        return {"frame": frame, "landmarks": self._rows(frame),
                "warnings": [w.to_json() for w in self._warnings.of_frame(frame)]}

    def _rows(self, frame: int) -> list[dict]:
        """The frame's landmarks: stored, with the journal's edits over them."""
        xyz = self.store.read_frames(self.node, "landmarks", range(frame, frame + 1))[0].astype(np.float64)
        conf = self._confidence(range(frame, frame + 1))[0]
        edited = self.edits().get(frame, {})
        rows = []
        for i, lid in enumerate(self.labels):
            p = edited.get(lid, xyz[i])
            rows.append({"id": lid, "name": self.names[i], "xyz": _xyz(p), "confidence": round(float(conf[i]), 3),
                         "edited": lid in edited})
        return rows

    def _confidence(self, frames: range) -> np.ndarray:
        if "confidence" in self.store.root[f"nodes/{self.node}"]:
            return self.store.read_frames(self.node, "confidence", frames).astype(np.float64)
        return np.ones((len(frames), len(self.labels)))

    def low_confidence_frames(self, limit: int = 200) -> dict:
        """Frames with landmarks under the threshold, the worst first (an edited landmark counts
        as sure). Read a block of frames at a time."""
        edits = self.edits()
        rows = []
        block = 1000
        for a in range(0, self.n_frames, block):
            conf = self._confidence(range(a, min(a + block, self.n_frames)))
            for j, c in enumerate(conf):
                f = a + j
                low = [self.labels[i] for i in np.flatnonzero(c < self.low_confidence)
                       if self.labels[i] not in edits.get(f, {})]
                if low:
                    rows.append({"frame": f, "landmarks": low, "worst": round(float(c.min()), 3)})
        rows.sort(key=lambda r: (r["worst"], r["frame"]))
        return {"threshold": self.low_confidence, "count": len(rows), "frames": rows[:limit]}

    def generic(self, frame: int) -> bytes:
        """The conformed generic mesh at a frame for its wireframe: b'DCSG', vertex and edge counts
        (uint32), positions (float32 [V, 3]), edges (uint32 [E, 2])."""
        frame = self.check_frame(frame)
        if self.generic_node is None:
            raise MarkupError(404, "no conformed generic mesh in this store (the graph has no conformer after "
                                   f"'{self.node}')")
        if self._edges is None:
            self._edges = edges_of(np.asarray(self.store.read_static(self.generic_node, "topology")["faces"]))
        verts = self.store.read_frames(self.generic_node, "mesh", range(frame, frame + 1))[0]
        return b"".join([b"DCSG", np.array([len(verts), len(self._edges)], "<u4").tobytes(),
                         verts.astype("<f4").tobytes(), self._edges.astype("<u4").tobytes()])

    def projected(self, frame: int, source: int) -> dict:
        """The landmarks of frame ``source`` (with its edits) carried onto the model of ``frame``:
        moved rigidly with the head (ICP of the set) and then each onto the nearest surface point
        (the paper, section 3). ``moved_mm`` says how far each had to move onto the surface."""
        frame, source = self.check_frame(frame), self.check_frame(source)
        rows = self._rows(source)
        points = np.array([[np.nan] * 3 if r["xyz"] is None else r["xyz"] for r in rows], np.float64)
        surface = self.model(frame).surface
        if surface.empty:
            raise MarkupError(409, f"frame {frame}: the scan is empty, there is nothing to project onto")
        ok = np.isfinite(points).all(1)
        R, t, _ = align.rigid_icp(surface, points[ok], np.eye(3), np.zeros(3), iterations=10, max_distance=10.0)
        moved = points @ R.T + t
        onto, dist = align.snap(surface, moved, max_distance=5.0)
        out = []
        for i, lid in enumerate(self.labels):
            out.append({"id": lid, "name": self.names[i], "xyz": _xyz(onto[i]),
                        "moved_mm": None if not np.isfinite(dist[i]) else round(float(dist[i]), 3)})
        return {"frame": frame, "from": source, "landmarks": out}

    # -------------------------------------------------------------- changing

    def edit(self, frame, changes) -> list[dict]:
        """Journal landmark positions of one frame, each checked on the frame's model; all or none."""
        frame = self.check_frame(frame)
        if not isinstance(changes, list) or not changes or len(changes) > len(self.labels):
            raise MarkupError(400, f"'edits' must be a list of 1 to {len(self.labels)} {{landmark, xyz}} objects")
        checked = []
        surface = self.model(frame).surface
        for c in changes:
            if not isinstance(c, dict) or set(c) != {"landmark", "xyz"}:
                raise MarkupError(400, "each edit is an object with exactly 'landmark' and 'xyz'")
            i = self.check_landmark(c["landmark"])
            xyz = _finite_xyz(c["xyz"])
            if xyz is None:
                raise MarkupError(400, f"landmark {c['landmark']}: 'xyz' must be three finite numbers (mm)")
            if surface.empty:
                raise MarkupError(422, f"frame {frame}: the scan is empty, no landmark can be placed on it")
            near, _ = surface.closest(np.array([xyz], np.float64))
            off = float(np.linalg.norm(near[0] - xyz))
            if off > ON_SURFACE_MM:
                raise MarkupError(422, f"landmark {c['landmark']} at frame {frame}: the position is {off:.2f} mm off "
                                       f"the model (at most {ON_SURFACE_MM} mm)")
            checked.append((c["landmark"], i, [float(v) for v in xyz]))
        before = self._rows(frame)
        journal = Journal(self.store.engine_dir, wait=JOURNAL_WAIT)
        try:
            entries = journal.set_many(landmark_edits.TARGET, frame,
                                       [(lid, xyz, before[i]["xyz"]) for lid, i, xyz in checked])
        except JournalError as e:
            raise MarkupError(507, str(e)) from None
        except TimeoutError as e:
            raise MarkupError(503, f"{e}; try again") from None
        return [{"seq": e.seq, "frame": frame, "landmark": e.key, "xyz": e.new} for e in entries]

    def undo(self, redo: bool = False) -> dict:
        journal = Journal(self.store.engine_dir, wait=JOURNAL_WAIT)
        try:
            entry = journal.redo() if redo else journal.undo()
        except JournalError as e:
            raise MarkupError(409, str(e)) from None
        except TimeoutError as e:
            raise MarkupError(503, f"{e}; try again") from None
        target = journal.entry(entry.of)
        return {"seq": entry.seq, "op": entry.op, "frame": target.frame, "landmark": target.key}

    def summary(self) -> dict:
        return {"store": self.store.location, "node": self.node, "scan": self.scan_node,
                "generic": self.generic_node, "frames": self.n_frames,
                "landmarks": [{"id": lid, "name": name} for lid, name in zip(self.labels, self.names)],
                "low_confidence": self.low_confidence, "on_surface_mm": ON_SURFACE_MM}


def _finite_xyz(value) -> list[float] | None:
    """Three finite numbers as floats, or None (a bool, a string, an integer too big for a float)."""
    if not isinstance(value, list) or len(value) != 3:
        return None
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return None
    try:
        xyz = [float(v) for v in value]
    except OverflowError:
        return None
    return xyz if all(np.isfinite(xyz)) else None


def _xyz(p) -> list[float] | None:
    p = np.asarray(p, np.float64)
    return [round(float(v), 4) for v in p] if np.all(np.isfinite(p)) else None


def _landmark_names(labels: tuple[str, ...]) -> list[str]:
    """The built-in set's names for its ids; other ids are their own name."""
    known = landmarks.load_set()
    return [known.names[known.ids.index(lid)] if lid in known.ids else lid for lid in labels]
