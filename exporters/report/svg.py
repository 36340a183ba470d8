"""SVG and data-URI primitives in metres: the report's drawings are plain SVG written here.

Every drawing's user units are metres of its frame with y flipped (SVG's y grows downwards), so
``(x, y)`` in a map frame is drawn at ``(x, -y)``. Elements a person can hover carry a
``data-tip`` (the values shown by the page's script); elements that can be clicked carry
``data-lp`` or ``data-event``.
"""
from __future__ import annotations

import base64
import html
from dataclasses import dataclass

import numpy as np

SIGMA_K = 3.0  # ellipses are drawn at 3 sigma, as the graph plot does


def esc(text) -> str:
    return html.escape(str(text), quote=True)


def data_uri(data: bytes, fmt: str) -> str:
    mime = {"png": "image/png", "jpeg": "image/jpeg", "jpg": "image/jpeg", "svg": "image/svg+xml"}[fmt]
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def attrs(**kw) -> str:
    """``key="value"`` pairs; underscores in names become dashes, None values are left out."""
    return " ".join(f'{k.rstrip("_").replace("_", "-")}="{esc(v)}"' for k, v in kw.items() if v is not None)


def num(v: float) -> str:
    return f"{float(v):.3f}".rstrip("0").rstrip(".") if np.isfinite(v) else "0"


@dataclass
class Bounds:
    """The extent of a drawing in its frame's metres, grown by each thing drawn."""

    x0: float = np.inf
    y0: float = np.inf
    x1: float = -np.inf
    y1: float = -np.inf

    def add(self, xy) -> None:
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts):
            self.x0, self.y0 = min(self.x0, pts[:, 0].min()), min(self.y0, pts[:, 1].min())
            self.x1, self.y1 = max(self.x1, pts[:, 0].max()), max(self.y1, pts[:, 1].max())

    def view_box(self, margin_m: float = 1.0) -> str:
        if not np.isfinite(self.x0):
            return "-5 -5 10 10"
        w, h = self.x1 - self.x0 + 2 * margin_m, self.y1 - self.y0 + 2 * margin_m
        return f"{num(self.x0 - margin_m)} {num(-self.y1 - margin_m)} {num(w)} {num(h)}"


def polyline(xy: np.ndarray, **kw) -> str:
    pts = " ".join(f"{num(x)},{num(-y)}" for x, y in np.asarray(xy).reshape(-1, 2))
    return f'<polyline points="{pts}" {attrs(**kw)}/>'


def circle(x: float, y: float, r_m: float, **kw) -> str:
    return f'<circle cx="{num(x)}" cy="{num(-y)}" r="{num(r_m)}" {attrs(**kw)}/>'


def arrow(pose, length_m: float, **kw) -> str:
    """A heading tick from the pose's position along its yaw."""
    x, y, yaw = (float(v) for v in pose[:3])
    return (f'<line x1="{num(x)}" y1="{num(-y)}" x2="{num(x + length_m * np.cos(yaw))}" '
            f'y2="{num(-(y + length_m * np.sin(yaw)))}" {attrs(**kw)}/>')


def triangle(x: float, y: float, r_m: float, **kw) -> str:
    pts = [(x, y + r_m), (x - 0.87 * r_m, y - 0.5 * r_m), (x + 0.87 * r_m, y - 0.5 * r_m)]
    return f'<polygon points="{" ".join(f"{num(a)},{num(-b)}" for a, b in pts)}" {attrs(**kw)}/>'


def text(x: float, y: float, label: str, size_m: float, **kw) -> str:
    return f'<text x="{num(x)}" y="{num(-y)}" font-size="{num(size_m)}" {attrs(**kw)}>{esc(label)}</text>'


def ellipse(mean, cov, **kw) -> str:
    """The 3-sigma ellipse of the position part of ``cov`` around ``mean`` ('' when degenerate)."""
    if mean is None or cov is None:
        return ""
    c = np.asarray(cov, dtype=np.float64)[:2, :2]
    vals, vecs = np.linalg.eigh(0.5 * (c + c.T))
    vals = np.sqrt(np.maximum(vals, 0.0)) * SIGMA_K
    if vals[1] < 1e-4:
        return ""
    # SVG's y is flipped: the major axis angle is mirrored
    angle_deg = -float(np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1])))
    x, y = float(mean[0]), -float(mean[1])
    return (f'<ellipse cx="{num(x)}" cy="{num(y)}" rx="{num(vals[1])}" ry="{num(max(vals[0], 1e-4))}" '
            f'transform="rotate({num(angle_deg)} {num(x)} {num(y)})" {attrs(**kw)}/>')


def sigma_m(cov) -> float:
    """The largest position standard deviation of ``cov`` (m)."""
    if cov is None:
        return float("nan")
    return float(np.sqrt(max(np.linalg.eigvalsh(np.asarray(cov, dtype=np.float64)[:2, :2]).max(), 0.0)))


def fmt_pose(p) -> str:
    if p is None:
        return "-"
    return f"({float(p[0]):.2f}, {float(p[1]):.2f}, {np.degrees(float(p[2])):.1f}°)"


def drawing(body: list[str], bounds: Bounds, *, frame: str, css_class: str = "panzoom", ident: str = "") -> str:
    """One pan-and-zoom drawing: the page's script reads ``data-frame`` for the hover read-out."""
    return (f'<svg class="{css_class}" {attrs(id=ident or None)} viewBox="{bounds.view_box()}" '
            f'data-frame="{esc(frame)}" preserveAspectRatio="xMidYMid meet" xmlns="http://www.w3.org/2000/svg">'
            f'<g class="zoom">{"".join(body)}</g></svg>')
