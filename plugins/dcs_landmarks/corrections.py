"""Looking at a store's landmarks and correcting them: the ``dcsflow landmarks show|edit|undo``
command.

Corrections go to the store's journal (target "landmarks"); they are source data, and the next
``dcsflow run`` reruns exactly what reads the edited frames (landmarks.retrack re-tracks from
there until it rejoins the track, landmarks.edits puts the value in). The landmarks shown and
checked against are the final ones: those of a ``landmarks.edits`` or ``landmarks.retrack`` node
where the store has one, else of the last node with landmarks.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

import dcsflow
from dcsflow import Command, Journal, JournalError, StoreError, UserError, float_arg, int_arg, node_records

TARGET = "landmarks"

#: the node types that put the journal's edits into landmarks
EDITING = ("landmarks.edits", "landmarks.retrack")

#: how far from the centre of a frame's landmarks (the head) an edit may put one, mm
PLAUSIBLE_MM = 500.0


@dataclass(frozen=True)
class LandmarkArrays:
    node: str
    labels: tuple[str, ...]
    n_frames: int


def find(store: dcsflow.Store) -> LandmarkArrays:
    types = {n: r.get("type") for n, r in node_records(store.engine_dir).items()}
    candidates = []
    if "nodes" in store.root:
        for node_id, group in sorted(store.root["nodes"].groups()):
            if "landmarks" in group and group["landmarks"].attrs.get("labels"):
                candidates.append(node_id)
    if not candidates:
        raise StoreError(f"{store.location}: no landmarks in this store (run a graph with a landmark tracker)")
    edited = [c for c in candidates if types.get(c) in EDITING]
    node = (edited or candidates)[-1]
    arr = store.root[f"nodes/{node}/landmarks"]
    return LandmarkArrays(node, tuple(arr.attrs["labels"]), arr.shape[0])


def _check_frame(found: LandmarkArrays, frame: int) -> None:
    if not 0 <= frame < found.n_frames:
        raise StoreError(f"--frame {frame}: the take has frames 0 to {found.n_frames - 1}")


def show(store: dcsflow.Store, frame: int) -> dict:
    found = find(store)
    _check_frame(found, frame)
    xyz = store.read_frames(found.node, "landmarks", range(frame, frame + 1))[0]
    conf = None
    if "confidence" in store.root[f"nodes/{found.node}"]:
        conf = store.read_frames(found.node, "confidence", range(frame, frame + 1))[0]
    edits = Journal(store.engine_dir).edits(TARGET).get(frame, {})
    rows = []
    for i, lid in enumerate(found.labels):
        row = {"id": lid, "xyz": [None if not np.isfinite(v) else round(float(v), 3) for v in xyz[i]]}
        if conf is not None:
            row["confidence"] = round(float(conf[i]), 3)
        if lid in edits:
            row["edited"] = [round(float(v), 3) for v in edits[lid]]
        rows.append(row)
    return {"store": store.location, "node": found.node, "frame": frame, "landmarks": rows}


def edit(store: dcsflow.Store, frame: int, landmark: str, xyz: list[float]) -> dict:
    found = find(store)
    _check_frame(found, frame)
    if landmark not in found.labels:
        raise StoreError(f"--landmark {landmark!r}: node '{found.node}' has no such landmark "
                         f"(it has {', '.join(found.labels[:8])}, ...)")
    if not all(np.isfinite(xyz)):
        raise StoreError(f"--xyz {xyz}: a position needs three finite numbers (mm)")
    frame_xyz = store.read_frames(found.node, "landmarks", range(frame, frame + 1))[0]
    _check_plausible(store, found, frame, frame_xyz, np.asarray(xyz, np.float64))
    old = frame_xyz[found.labels.index(landmark)]
    old_list = [round(float(v), 4) for v in old] if np.all(np.isfinite(old)) else None
    try:
        entry = Journal(store.engine_dir).set(TARGET, frame, landmark, [float(v) for v in xyz], old=old_list)
    except JournalError as e:
        raise StoreError(str(e)) from None
    return {"seq": entry.seq, "frame": frame, "landmark": landmark, "old": old_list, "new": entry.new}


def _check_plausible(store: dcsflow.Store, found: LandmarkArrays, frame: int, frame_xyz: np.ndarray, xyz: np.ndarray) -> None:
    """Refuse a position further than PLAUSIBLE_MM from the head: the centre of the frame's
    landmarks, or of the whole take's where this frame has none."""
    points, what = frame_xyz, f"frame {frame}'s landmarks"
    if not np.isfinite(points).all(axis=1).any():
        points = store.read_frames(found.node, "landmarks", range(0, found.n_frames)).reshape(-1, 3)
        what = "the take's landmarks"
    points = points[np.isfinite(points).all(axis=1)]
    if not len(points):
        points, what = np.zeros((1, 3)), "the take's origin (it has no landmarks yet)"
    d = xyz - points.mean(axis=0)
    if np.abs(d).max() > PLAUSIBLE_MM or np.linalg.norm(d) > PLAUSIBLE_MM:  # the first keeps 1e300 from overflowing
        raise StoreError(f"--xyz {' '.join(f'{v:g}' for v in xyz)}: more than {PLAUSIBLE_MM:g} mm from the centre "
                         f"of {what}; an edit must lie within {PLAUSIBLE_MM:g} mm of the head")


def undo(store: dcsflow.Store) -> dict:
    journal = Journal(store.engine_dir)
    try:
        entry = journal.undo()
    except JournalError as e:
        raise StoreError(f"{store.location}: {e}") from None
    undone = journal.entry(entry.of)
    return {"seq": entry.seq, "undid": undone.seq, "frame": undone.frame, "landmark": undone.key,
            "restored": undone.old, "was": undone.new}


# ----------------------------------------------------------------------------- the command


def _arguments(parser) -> None:
    parser.add_argument("action", choices=("show", "edit", "undo"))
    parser.add_argument("store")
    parser.add_argument("--frame", type=int_arg)
    parser.add_argument("--landmark", metavar="ID", help="a landmark id of the set, e.g. 8.3 or forehead_c")
    parser.add_argument("--xyz", type=float_arg, nargs=3, metavar=("X", "Y", "Z"), help="the corrected position, mm")
    parser.add_argument("--json", action="store_true")


_NEEDS = {"show": ["frame"], "edit": ["frame", "landmark", "xyz"], "undo": []}


def _run(args) -> int:
    missing = [f"--{n}" for n in _NEEDS[args.action] if getattr(args, n) is None]
    if missing:
        raise UserError(f"landmarks {args.action} needs {' '.join(missing)}")
    store = dcsflow.Store.open(args.store, "r" if args.action == "show" else "r+")
    if args.action == "show":
        shown = show(store, args.frame)
        if args.json:
            print(json.dumps(shown, indent=2))
            return 0
        print(f"frame {shown['frame']} of node '{shown['node']}' in {shown['store']}:")
        for row in shown["landmarks"]:
            xyz = "  ".join("     nan" if v is None else f"{v:8.2f}" for v in row["xyz"])
            conf = f"  confidence {row['confidence']:.2f}" if "confidence" in row else ""
            mark = "  (edited)" if "edited" in row else ""
            print(f"  {row['id']:>12}  {xyz}{conf}{mark}")
        return 0
    if args.action == "edit":
        done = edit(store, args.frame, args.landmark, args.xyz)
        print(f"edit {done['seq']}: frame {done['frame']}, landmark {done['landmark']}: {done['old']} -> {done['new']} "
              f"(journaled; `dcsflow run` reruns what it touches)")
    else:
        done = undo(store)
        print(f"undid edit {done['undid']}: frame {done['frame']}, landmark {done['landmark']} back to {done['restored']}")
    if args.json:
        print(json.dumps(done))
    return 0


COMMAND = Command("landmarks", "show, edit (journaled) and undo landmarks in a store", _arguments, _run)
