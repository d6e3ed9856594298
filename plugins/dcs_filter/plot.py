"""``dcsflow plot trajectory``: one vertex's path through the take before and after a filter
(the paper's figure 8), drawn with OpenCV as a PNG: x, y and z against the frame, one panel each."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from dcsflow import StoreError
from dcsflow import node_records
from dcsflow import Store

WIDTH, PANEL, MARGIN_L, MARGIN_R, TOP = 1000, 230, 90, 30, 60
BEFORE, AFTER, INK, GRID = (170, 150, 120), (40, 40, 220), (40, 40, 40), (225, 225, 225)
FONT = cv2.FONT_HERSHEY_SIMPLEX


def _arrays(store: Store, node: str) -> tuple[str, str, str]:
    """The node's output array and the input it filtered (same shape): their keys and the source's name."""
    records = node_records(store.engine_dir)
    if node not in records or f"nodes/{node}" not in store.root:
        known = ", ".join(sorted(records)) or "none"
        raise StoreError(f"--node {node}: no such node in {store.location} (nodes: {known})")
    outputs = [name for name, arr in store.root[f"nodes/{node}"].arrays() if arr.ndim == 3 and arr.shape[2] == 3]
    for port, ref in records[node]["inputs"].items():
        up, up_port = ref.split(".")
        key = f"nodes/{up}/{up_port}"
        for out in outputs:
            if key in store.root and store.root[key].shape == store.root[f"nodes/{node}/{out}"].shape:
                return key, f"nodes/{node}/{out}", ref
    raise StoreError(f"--node {node} ({records[node]['type']}): no per-vertex input and output of the same shape "
                     f"to compare (is it a filter?)")


def _nice_ticks(lo: float, hi: float, n: int = 4) -> np.ndarray:
    step = 10 ** np.floor(np.log10(max(hi - lo, 1e-9) / n))
    step *= next(m for m in (1, 2, 5, 10) if (hi - lo) / (step * m) <= n + 1)
    return np.arange(np.ceil(lo / step) * step, hi + step / 2, step)


def axes(img: np.ndarray, y0: int, x_range: tuple[float, float], y_range: tuple[float, float],
         x_text=lambda x: f"{int(x)}", y_text=lambda y: f"{y:.1f}"):
    """A chart's frame in ``img``, PANEL high from row ``y0``: a grid with nice ticks over the
    ranges, labelled by ``x_text`` and ``y_text``, and a box. Returns the function from (x, y) to
    pixels (y clamped to its range)."""
    x0, x1, y1 = MARGIN_L, img.shape[1] - MARGIN_R, y0 + PANEL - 40
    (xa, xb), (ya, yb) = x_range, y_range

    def px(x, y):
        return (x0 + (x - xa) / max(xb - xa, 1) * (x1 - x0), y1 - (min(max(y, ya), yb) - ya) / (yb - ya) * (y1 - y0))

    for v in _nice_ticks(ya, yb):
        _, yy = px(xa, v)
        cv2.line(img, (x0, int(yy)), (x1, int(yy)), GRID, 1)
        cv2.putText(img, y_text(v), (8, int(yy) + 5), FONT, 0.45, INK, 1, cv2.LINE_AA)
    for f in _nice_ticks(float(xa), float(xb), 8):
        xx, _ = px(f, ya)
        cv2.line(img, (int(xx), y0), (int(xx), y1), GRID, 1)
        cv2.putText(img, x_text(f), (int(xx) - 10, y1 + 18), FONT, 0.45, INK, 1, cv2.LINE_AA)
    cv2.rectangle(img, (x0, y0), (x1, y1), INK, 1)
    return px


def label(img: np.ndarray, y0: int, text: str) -> None:
    """A chart's label, in the corner of its frame from row ``y0``."""
    cv2.putText(img, text, (MARGIN_L + 8, y0 + 20), FONT, 0.55, INK, 1, cv2.LINE_AA)


def panel(img: np.ndarray, y0: int, t: np.ndarray, series, text: str, lo: float | None = None,
          hi: float | None = None) -> None:
    """One chart panel of ``img``, PANEL high from row ``y0``: each of ``series`` (values against t,
    BGR colour, line width) over a grid with nice ticks, ``text`` in its corner; the value axis spans
    the series (padded) unless ``lo`` and ``hi`` are given."""
    if lo is None or hi is None:
        lo, hi = (float(min(np.nanmin(v) for v, _, _ in series)), float(max(np.nanmax(v) for v, _, _ in series)))
        pad = max(hi - lo, 0.1) * 0.08
        lo, hi = lo - pad, hi + pad
    px = axes(img, y0, (t[0], t[-1]), (lo, hi))
    for values, colour, thick in series:
        pts = np.array([px(f, v) for f, v in zip(t, values)], np.float64)
        cv2.polylines(img, [np.round(pts * 16).astype(np.int32)], False, colour, thick, cv2.LINE_AA, shift=4)
    label(img, y0, text)


def trajectory(location: str, node: str, vertex: int, out: Path | None = None) -> Path:
    """Draw vertex ``vertex`` of a filter node's input and output; returns the PNG's path."""
    store = Store.open(location, mode="r")
    src_key, out_key, ref = _arrays(store, node)
    n_vertices = store.root[out_key].shape[1]
    if not 0 <= vertex < n_vertices:
        raise StoreError(f"--vertex {vertex}: the mesh has vertices 0 to {n_vertices - 1}")
    before = store.root[src_key][:, vertex].astype(np.float64)
    after = store.root[out_key][:, vertex].astype(np.float64)
    t = np.arange(len(before), dtype=np.float64)
    img = np.full((TOP + 3 * PANEL + 30, WIDTH, 3), 255, np.uint8)
    cv2.putText(img, f"vertex {vertex}: {ref} (grey) and {node} (red), mm against frame", (MARGIN_L, 32), FONT, 0.65,
                INK, 1, cv2.LINE_AA)
    for k, axis in enumerate("xyz"):
        panel(img, TOP + k * PANEL, t, ((before[:, k], BEFORE, 1), (after[:, k], AFTER, 2)), axis)
    path = Path(out) if out is not None else Path(f"{node}_vertex{vertex}.png")
    if not cv2.imwrite(str(path), img):
        raise StoreError(f"-o {path}: cannot write the picture there")
    return path
