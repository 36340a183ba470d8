"""One map as a drawing in its own frame: the occupancy grid, the robot's trajectory while it was
the current map, the link points and candidates on it with their 3-sigma ellipses, and (given a
truth file) the true doors. The page's script moves a marker to where a timeline entry happened.
"""
from __future__ import annotations

import cv2
import numpy as np

from exporters.report import svg
from exporters.report.collect import Grid, ReportData
from readers.core.geometry import se2_inverse, se2_transform_points

HOVER_DOTS_MAX = 400  # trajectory samples that carry a hover read-out, per map
OCCUPIED_PERCENT = 65  # map_server's occupied_thresh, in percent


def grid_png(grid: Grid, colour_bgr: tuple[int, int, int] | None = None) -> bytes:
    """The grid as a PNG, top row the largest y (as a map is looked at). Unknown cells are
    transparent; without ``colour_bgr`` free cells are white and occupied ones dark by their
    probability, with it only the occupied cells are drawn, in that colour (maps overlaid)."""
    occ = grid.occupancy.astype(np.int16)
    grey = (255 - np.clip(occ, 0, 100) * 255 // 100).astype(np.uint8)
    rgba = np.dstack([grey, grey, grey, np.where(occ < 0, 0, 255).astype(np.uint8)])
    if colour_bgr is not None:
        rgba[..., :3] = np.array(colour_bgr, dtype=np.uint8)
        rgba[..., 3] = np.where(occ >= OCCUPIED_PERCENT, 255, 0)
    ok, buf = cv2.imencode(".png", np.flipud(rgba), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise ValueError(f"cannot encode a grid of shape {occ.shape} as PNG")
    return buf.tobytes()


def _grid_image(grid: Grid, bounds: svg.Bounds) -> str:
    h, w = grid.occupancy.shape
    x0, y0 = grid.origin_xy_m
    x1, y1 = x0 + w * grid.resolution_m, y0 + h * grid.resolution_m
    bounds.add([[x0, y0], [x1, y1]])
    return (f'<image class="grid" href="{svg.data_uri(grid_png(grid), "png")}" x="{svg.num(x0)}" '
            f'y="{svg.num(-y1)}" width="{svg.num(x1 - x0)}" height="{svg.num(y1 - y0)}" '
            f'preserveAspectRatio="none" style="image-rendering:pixelated"/>')


def _trajectory(data: ReportData, map_id: int, bounds: svg.Bounds) -> list[str]:
    samples = [s for s in data.trajectory if s.map_id == map_id]
    if not samples:
        return []
    xy = np.array([s.local_pose[:2] for s in samples])
    bounds.add(xy)
    out = [svg.polyline(xy, class_="traj")]
    t0 = data.events[0].log_time_ns if data.events else 0
    step = max(1, len(samples) // HOVER_DOTS_MAX)
    for s in samples[::step]:
        sig = svg.sigma_m(None if s.global_pose is None else s.global_pose.cov)
        tip = (f"t = {(s.log_time_ns - t0) / 1e9:.2f} s; pose in map {map_id} {svg.fmt_pose(s.local_pose)}; "
               f"global σ {sig:.3f} m")
        out.append(svg.circle(s.local_pose[0], s.local_pose[1], 0.08, class_="sample", data_tip=tip))
    return out


def _link_points(data: ReportData, map_id: int, bounds: svg.Bounds) -> list[str]:
    out = []
    for lp in data.link_points:
        for m, pose, other in ((lp.map_a, lp.pose_a, lp.map_b), (lp.map_b, lp.pose_b, lp.map_a)):
            if m != map_id:
                continue
            bounds.add(pose.mean[:2])
            src = "" if lp.from_candidate is None else f", was candidate C{lp.from_candidate}"
            tip = (f"link point L{lp.lp_id} to map {other}{src}; pose here {svg.fmt_pose(pose.mean)}; "
                   f"σ {svg.sigma_m(pose.cov):.3f} m — click for its images")
            out.append(svg.ellipse(pose.mean, pose.cov, class_="ell lp-ell"))
            out.append(svg.arrow(pose.mean, 0.6, class_="lp-dir"))
            out.append(svg.circle(pose.mean[0], pose.mean[1], 0.25, class_="lp", data_lp=lp.lp_id, data_tip=tip))
            out.append(svg.text(pose.mean[0] + 0.3, pose.mean[1] + 0.3, f"L{lp.lp_id}", 0.5, class_="label"))
    return out


def _candidates(data: ReportData, map_id: int, bounds: svg.Bounds) -> list[str]:
    out = []
    for c in data.candidates:
        if c.map_id != map_id:
            continue
        bounds.add(c.pose.mean[:2])
        state = "open" if c.promoted_to is None else f"promoted to L{c.promoted_to}"
        tip = f"candidate C{c.cand_id} ({state}); pose {svg.fmt_pose(c.pose.mean)}; σ {svg.sigma_m(c.pose.cov):.3f} m"
        cls = "cand" if c.promoted_to is None else "cand promoted"
        out.append(svg.ellipse(c.pose.mean, c.pose.cov, class_="ell cand-ell"))
        out.append(svg.triangle(c.pose.mean[0], c.pose.mean[1], 0.3, class_=cls, data_cand=c.cand_id,
                                data_lp=c.promoted_to, data_tip=tip))
        out.append(svg.text(c.pose.mean[0] + 0.3, c.pose.mean[1] - 0.6, f"C{c.cand_id}", 0.5, class_="label"))
    return out


def _truth_doors(doors: list[dict], T_world_map, bounds: svg.Bounds) -> list[str]:
    """The truth's doors (jambs in the workspace's world frame) drawn in this map's frame."""
    if T_world_map is None:
        return []
    out = []
    T_map_world = se2_inverse(np.asarray(T_world_map, dtype=np.float64))
    for d in doors:
        jambs = se2_transform_points(T_map_world, np.asarray(d["jambs_world_m"], dtype=np.float64))
        tip = f"true door {d['name']} ({d['kind']}, {d['width_m']:.2f} m wide, between {' and '.join(d['between'])})"
        out.append(svg.polyline(jambs, class_="truth-door", data_tip=tip))
        mid = jambs.mean(axis=0)
        out.append(svg.text(mid[0] + 0.2, mid[1] - 0.5, d["name"], 0.45, class_="truth-label"))
    return out


def map_drawing(data: ReportData, map_id: int, *, truth_doors: list[dict] | None = None) -> str:
    """The SVG of map ``map_id``; its view box spans the map and what lies on it, not the truth
    doors of other areas (they are drawn, and reached by zooming out)."""
    bounds = svg.Bounds()
    body = []
    grid = data.grids.get(map_id)
    if grid is not None:
        body.append(_grid_image(grid, bounds))
    traj, lps, cands = (_trajectory(data, map_id, bounds), _link_points(data, map_id, bounds),
                        _candidates(data, map_id, bounds))
    origin = next((m["origin"] for m in data.graph.maps if m["map_id"] == map_id), None)
    body += _truth_doors(truth_doors or [], origin, svg.Bounds())
    body += traj + cands + lps
    body.append('<circle class="here" r="0.5" cx="0" cy="0" style="display:none"/>')
    return svg.drawing(body, bounds, frame=f"map {map_id}", ident=f"map-svg-{map_id}")
