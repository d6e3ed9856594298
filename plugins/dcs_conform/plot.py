"""``dcsflow plot fit``: how a conformer's mesh meets its frame's scan, as a picture.

Three panels in two views (front and three-quarter): the scan, the conformed mesh coloured by
its distance to the scan (grey where the scan has no surface under it: the closest point on the
scan's border), and the scan coloured by its distance to the mesh (grey likewise). Ray cast with
Open3D, orthographic, lit from the viewer. The front is the ICT head's +z carried onto the frame by a
rigid fit of its rest shape (another generic mesh: the scan's mean normal).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from dcsflow import Store, StoreError, node_records
from dcsflow.face.align import kabsch
from dcsflow.face.conform import boundary_edges
from dcsflow.face.porttypes import named
from dcsflow.face.surface import Surface, vertex_normals

PANEL = 420
FAR_MM = 2.0            # the colour scale's end: red at this distance and beyond
NO_SURFACE = (150, 150, 150)
VIEWS = (("front", 0.0), ("three-quarter", 35.0))
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _inputs(store: Store, node: str) -> tuple[dict, str, str]:
    """The conformer's record, and the node and port of its scan input."""
    records = node_records(store.engine_dir)
    if node not in records or f"nodes/{node}/mesh" not in store.root:
        known = ", ".join(sorted(n for n in records if "scan" in records[n]["inputs"])) or "none"
        raise StoreError(f"--node {node}: no conformed mesh of that node in {store.location} (conformers: {known})")
    ref = records[node]["inputs"].get("scan")
    if ref is None:
        raise StoreError(f"--node {node} ({records[node]['type']}): it has no scan input to compare with")
    up, port = ref.split(".")
    return records[node], up, port


def distance_colours(distance: np.ndarray, known: np.ndarray) -> np.ndarray:
    """BGR per point [n, 3]: blue at 0 through green to red at FAR_MM and beyond; grey where not known."""
    t = np.clip(distance / FAR_MM, 0.0, 1.0)
    hue = ((1.0 - t) * 120).astype(np.uint8)  # OpenCV hue: 120 blue .. 0 red
    hsv = np.stack([hue, np.full_like(hue, 220), np.full_like(hue, 235)], axis=1)[:, None]
    bgr = cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[:, 0].astype(np.float64)
    bgr[~known] = NO_SURFACE
    return bgr


def _distances(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each point's distance to a mesh, and whether its closest point is off the mesh's border."""
    surface = Surface(vertices, faces)
    if surface.empty:
        return np.full(len(points), np.inf), np.zeros(len(points), bool)
    closest, _, tri = surface.closest_triangles(points)
    edge = np.zeros(len(vertices), bool)
    edge[boundary_edges(faces).ravel()] = True
    return np.linalg.norm(closest - points, axis=1), ~edge[np.asarray(faces)[tri]].any(1)


def _front(params: dict, vertices: np.ndarray, scan_v: np.ndarray, scan_f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The face's front and up in the frame: the ICT head's +z and +y carried by a rigid fit of its
    rest shape; for another generic mesh (the store keeps only its digest), the scan's mean normal
    (a rig sees the face's front) and the world's +y."""
    if params.get("generic") is None:
        from dcsflow.face import ict
        R, _ = kabsch(ict.load().neutral.astype(np.float64), vertices)
        return R[:, 2], R[:, 1]
    area_normal = vertex_normals(scan_v, scan_f).sum(0) if len(scan_f) else np.zeros(3)
    front = area_normal / np.linalg.norm(area_normal) if np.linalg.norm(area_normal) > 0 else np.array([0.0, 0, 1])
    up = np.array([0.0, 1.0, 0.0]) - front[1] * front
    return front, up / max(np.linalg.norm(up), 1e-9)


def _view_axes(front: np.ndarray, up: np.ndarray, yaw_deg: float) -> np.ndarray:
    """Rows: image right, image up, towards the viewer; the view turned by yaw about up."""
    a = np.deg2rad(yaw_deg)
    towards = np.cos(a) * front + np.sin(a) * np.cross(up, front)
    right = np.cross(up, towards)
    return np.stack([right / np.linalg.norm(right), up, towards / np.linalg.norm(towards)])


def render(vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray, axes: np.ndarray, centre: np.ndarray,
           scale: float) -> np.ndarray:
    """The mesh, its vertex colours [V, 3] (BGR) interpolated, ray cast orthographically along
    -axes[2] into a PANEL square, ``scale`` pixels a millimetre about ``centre``; [PANEL, PANEL, 3]."""
    img = np.full((PANEL, PANEL, 3), 255, np.uint8)
    u, v = np.meshgrid(np.arange(PANEL) + 0.5, np.arange(PANEL) + 0.5)
    x, y = (u - PANEL / 2) / scale, (PANEL / 2 - v) / scale
    origins = centre + x[..., None] * axes[0] + y[..., None] * axes[1] + 1000.0 * axes[2]
    hit, colour = shade(vertices, faces, colours, origins.reshape(-1, 3),
                        np.broadcast_to(-axes[2], (PANEL * PANEL, 3)))
    img.reshape(-1, 3)[hit] = colour
    return img


def shade(vertices: np.ndarray, faces: np.ndarray, colours: np.ndarray, origins: np.ndarray,
          directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rays [n, 3] cast at the mesh (Open3D): which hit it [n], and the colour seen by each that does
    [hits, 3] uint8: its vertex colours interpolated, lit from the ray's side."""
    import open3d as o3d
    if not len(faces):
        return np.zeros(len(origins), bool), np.zeros((0, 3), np.uint8)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.ascontiguousarray(vertices, np.float32)),
                        o3d.core.Tensor(np.ascontiguousarray(faces, np.uint32)))
    rays = np.concatenate([origins, directions], axis=-1).astype(np.float32)
    hit = scene.cast_rays(o3d.core.Tensor(rays))
    ok = np.isfinite(hit["t_hit"].numpy())
    tri = hit["primitive_ids"].numpy()[ok].astype(np.int64)
    bary = hit["primitive_uvs"].numpy()[ok].astype(np.float64)
    corner = np.asarray(faces, np.int64)[tri]
    w = np.stack([1.0 - bary[:, 0] - bary[:, 1], bary[:, 0], bary[:, 1]], axis=1)
    colour = np.einsum("nk,nkc->nc", w, np.asarray(colours, np.float64)[corner])
    normals = hit["primitive_normals"].numpy()[ok].astype(np.float64)
    light = np.abs(np.sum(normals * directions[ok], axis=1))
    return ok, np.clip(colour * (0.35 + 0.65 * light[:, None]), 0, 255).astype(np.uint8)


def _legend(width: int) -> np.ndarray:
    bar = np.full((44, width, 3), 255, np.uint8)
    x0, x1 = 20, min(width - 20, 420)
    ramp = distance_colours(np.linspace(0, FAR_MM, x1 - x0), np.ones(x1 - x0, bool))
    bar[8:22, x0:x1] = ramp[None].astype(np.uint8)
    for mm in np.arange(0, FAR_MM + 0.01, 0.5):
        px = int(x0 + mm / FAR_MM * (x1 - x0 - 1))
        cv2.putText(bar, f"{mm:g}", (px - 6, 38), FONT, 0.4, (40, 40, 40), 1, cv2.LINE_AA)
    cv2.putText(bar, f"mm (red: {FAR_MM:g} mm and beyond; grey: no surface to measure to)", (x1 + 16, 20), FONT,
                0.45, (40, 40, 40), 1, cv2.LINE_AA)
    return bar


def fit(location: str, node: str, frame: int, out: Path | None = None) -> Path:
    """Draw how node's conformed mesh of ``frame`` meets that frame's scan; returns the PNG's path."""
    store = Store.open(location, mode="r")
    record, up, port = _inputs(store, node)
    mesh = store.root[f"nodes/{node}/mesh"]
    if not 0 <= frame < mesh.shape[0]:
        raise StoreError(f"--frame {frame}: the take has frames 0 to {mesh.shape[0] - 1}")
    vertices = mesh[frame].astype(np.float64)
    faces = np.asarray(store.read_static(node, "topology")["faces"], np.int64)
    scan = store.read_ragged(up, port, range(frame, frame + 1), named("scan").fields)[0]
    scan_v, scan_f = scan["vertices"].astype(np.float64), np.asarray(scan["faces"], np.int64)
    front, up = _front(record["params"], vertices, scan_v, scan_f)
    axes_of = {name: _view_axes(front, up, yaw) for name, yaw in VIEWS}
    to_scan, on_scan = _distances(vertices, scan_v, scan_f)
    to_mesh, on_mesh = _distances(scan_v, vertices, faces)
    grey = np.full((len(scan_v), 3), 210.0)
    panels = (("the scan", scan_v, scan_f, grey),
              (f"{node} to the scan", vertices, faces, distance_colours(to_scan, on_scan)),
              (f"the scan to {node}", scan_v, scan_f, distance_colours(to_mesh, on_mesh)))
    rows = []
    for view, axes in axes_of.items():
        centre = vertices.mean(0)
        extent = np.ptp((vertices - centre) @ axes[:2].T, axis=0).max()
        scale = 0.9 * PANEL / max(extent, 1e-6)
        row = []
        for title, v, f, colours in panels:
            img = render(v, f, colours, axes, centre, scale)
            cv2.putText(img, f"{title}, {view}", (10, 22), FONT, 0.5, (40, 40, 40), 1, cv2.LINE_AA)
            row.append(img)
        rows.append(np.concatenate(row, axis=1))
    picture = np.concatenate(rows + [_legend(rows[0].shape[1])], axis=0)
    caption = np.full((34, picture.shape[1], 3), 255, np.uint8)
    share = float(np.mean(to_scan[on_scan] <= FAR_MM)) if on_scan.any() else 0.0
    median = float(np.median(to_scan[on_scan])) if on_scan.any() else float("nan")
    cv2.putText(caption, f"{node} ({record['type']}), frame {frame}: of its vertices over the scan's surface, "
                f"{100 * share:.1f} % within {FAR_MM:g} mm, median {median:.2f} mm", (10, 23), FONT, 0.55,
                (20, 20, 20), 1, cv2.LINE_AA)
    picture = np.concatenate([caption, picture], axis=0)
    path = Path(out) if out is not None else Path(f"{node}_fit_frame{frame}.png")
    if not cv2.imwrite(str(path), picture):
        raise StoreError(f"-o {path}: cannot write the picture there")
    return path
