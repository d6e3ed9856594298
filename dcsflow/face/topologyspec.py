"""What a ``mesh.topology``'s spec says of it at plan time, so that the nodes reading it can check
it before anything runs (a static input's data is not there while the engine plans; its spec's
labels are).

The labels: the arrays the topology holds ('faces', 'uv', 'faces_uv'), then with UVs each UDIM
tile its triangles' UV centres lie in ('udim 1001', ...; tile 1001 + floor(u) + 10 floor(v)).
A node that makes a topology gives ``StaticSpec(n, labels=labels(topology))``; a node that needs a
UV layout reads ``has_uvs`` and ``tiles`` of its input's labels. A spec without labels (a node that
does not give them) says nothing: its reader checks the data when it runs."""

from __future__ import annotations

import numpy as np

UDIM = "udim "


def face_tiles(topology: dict) -> np.ndarray:
    """Each face's UDIM tile [F], the one its UV centre lies in (the topology has 'uv' and 'faces_uv')."""
    centre = np.asarray(topology["uv"], np.float64)[np.asarray(topology["faces_uv"])].mean(1)
    return 1001 + np.floor(centre[:, 0]).astype(np.int64) + 10 * np.floor(centre[:, 1]).astype(np.int64)


def labels(topology: dict) -> tuple[str, ...]:
    keys = tuple(k for k in ("faces", "uv", "faces_uv") if k in topology and len(topology[k]))
    if not has_uvs(keys):
        return keys
    return keys + tuple(f"{UDIM}{t}" for t in np.unique(face_tiles(topology)).tolist())


def has_uvs(spec_labels: tuple[str, ...]) -> bool:
    return "uv" in spec_labels and "faces_uv" in spec_labels


def tiles(spec_labels: tuple[str, ...]) -> list[int]:
    """The UDIM tiles the labels name (none without UVs)."""
    return [int(label[len(UDIM):]) for label in spec_labels if label.startswith(UDIM)]
