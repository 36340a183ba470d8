"""The topological graph in the world frame: every map's grid placed at its origin, the origins
with their 3-sigma ellipses, link points and candidates at their global poses with theirs, the
edges between link points of a map, the tracked trajectory by map and (given a truth file) the
true doors and the true trajectory. The world frame is the origin of the first map.
"""
from __future__ import annotations

import numpy as np

from exporters.report import svg
from exporters.report.collect import ReportData
from exporters.report.mapview import OCCUPIED_PERCENT, grid_png

TRUTH_POINTS_MAX = 1500


def _palette(i: int) -> str:
    return ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
            "#bcbd22", "#17becf")[i % 10]


def map_colours(data: ReportData) -> dict[int, str]:
    return {m.map_id: _palette(i) for i, m in enumerate(data.maps)}


def _bgr(colour: str) -> tuple[int, int, int]:
    return int(colour[5:7], 16), int(colour[3:5], 16), int(colour[1:3], 16)


def _placed_grid(data: ReportData, map_id: int, origin, colour: str, bounds: svg.Bounds) -> str:
    grid = data.grids.get(map_id)
    if grid is None or origin is None:
        return ""
    h, w = grid.occupancy.shape
    x0, y0 = grid.origin_xy_m
    wm, hm = w * grid.resolution_m, h * grid.resolution_m
    c, s = np.cos(origin[2]), np.sin(origin[2])
    rows, cols = np.nonzero(grid.occupancy >= OCCUPIED_PERCENT)  # the view spans walls, not unknown space
    if len(rows):
        cells = np.column_stack((cols, rows)) * grid.resolution_m + np.array([x0, y0])
        bounds.add(cells[::max(1, len(cells) // 2000)] @ np.array([[c, s], [-s, c]]) + np.asarray(origin[:2]))
    place = f"translate({svg.num(origin[0])} {svg.num(-origin[1])}) rotate({svg.num(-np.degrees(origin[2]))})"
    return (f'<g transform="{place}"><image class="grid world-grid" href="{svg.data_uri(grid_png(grid, _bgr(colour)), "png")}" '
            f'x="{svg.num(x0)}" y="{svg.num(-(y0 + hm))}" width="{svg.num(wm)}" height="{svg.num(hm)}" '
            f'preserveAspectRatio="none" opacity="0.7"/></g>')


def _origins(data: ReportData, colours: dict[int, str], bounds: svg.Bounds) -> list[str]:
    out = []
    for m in data.graph.maps:
        o = m["origin"]
        if o is None:
            continue
        col = colours.get(m["map_id"], "#000")
        out.append(_placed_grid(data, m["map_id"], o, col, bounds))
        out.append(svg.ellipse(o, m["cov"], class_="ell", style=f"stroke:{col}"))
        tip = (f"map {m['map_id']} ({m['profile']}) origin {svg.fmt_pose(o)}; σ {svg.sigma_m(m['cov']):.3f} m"
               f"{' (optimised)' if m['optimised'] else ''}; reached via link points {m['link_path']}")
        out.append(svg.arrow(o, 1.0, class_="origin", style=f"stroke:{col}", data_tip=tip))
        out.append(svg.text(o[0] + 0.2, o[1] - 0.6, f"map {m['map_id']}", 0.6, class_="label", style=f"fill:{col}"))
    return out


def _trajectories(data: ReportData, colours: dict[int, str], bounds: svg.Bounds) -> list[str]:
    out = []
    for m_id, traj in data.graph.trajectory.items():
        if len(traj):
            bounds.add(traj[:, :2])
            out.append(svg.polyline(traj[:, :2], class_="traj", style=f"stroke:{colours.get(m_id, '#000')}",
                                    data_tip=f"tracked trajectory in map {m_id} ({len(traj)} samples)"))
    return out


def _places(data: ReportData, colours: dict[int, str], bounds: svg.Bounds) -> list[str]:
    out = []
    xy = {r["lp_id"]: r["global"] for r in data.graph.link_points if r["global"] is not None}
    for e in data.graph.edges:
        a, b = xy.get(e["lp_from"]), xy.get(e["lp_to"])
        if a is not None and b is not None:
            out.append(svg.polyline(np.array([a[:2], b[:2]]), class_="edge", style=f"stroke:{colours.get(e['map_id'], '#000')}",
                                    data_tip=f"edge L{e['lp_from']}–L{e['lp_to']} in map {e['map_id']}, "
                                             f"{e['length_m']:.2f} m"))
    for c in data.graph.candidates:
        g = c["global"]
        if g is not None:
            bounds.add(g[:2])
            out.append(svg.ellipse(g, c["cov"], class_="ell cand-ell"))
            out.append(svg.triangle(g[0], g[1], 0.35, class_="cand", data_cand=c["cand_id"],
                                    data_tip=f"candidate C{c['cand_id']} of map {c['map_id']} at {svg.fmt_pose(g)}; "
                                             f"σ {svg.sigma_m(c['cov']):.3f} m"))
    for r in data.graph.link_points:
        g = r["global"]
        if g is None:
            continue
        bounds.add(g[:2])
        out.append(svg.ellipse(g, r["cov"], class_="ell lp-ell"))
        out.append(svg.circle(g[0], g[1], 0.3, class_="lp", data_lp=r["lp_id"],
                              data_tip=f"link point L{r['lp_id']} (maps {r['maps'][0]}–{r['maps'][1]}) at "
                                       f"{svg.fmt_pose(g)}; σ {svg.sigma_m(r['cov']):.3f} m — click for its images"))
        out.append(svg.text(g[0] + 0.35, g[1] + 0.35, f"L{r['lp_id']}", 0.6, class_="label"))
    return out


def _truth(truth, bounds: svg.Bounds) -> list[str]:
    if truth is None:
        return []
    out = []
    traj = truth.trajectory_world_m
    if len(traj):
        step = max(1, len(traj) // TRUTH_POINTS_MAX)
        out.append(svg.polyline(traj[::step], class_="truth-traj", data_tip="true trajectory (simulator)"))
    for d in truth.doors:
        jambs = np.asarray(d["jambs_world_m"])
        bounds.add(jambs)
        out.append(svg.polyline(jambs, class_="truth-door",
                                data_tip=f"true door {d['name']} ({d['kind']}, {d['width_m']:.2f} m)"))
        mid = jambs.mean(axis=0)
        out.append(svg.text(mid[0] + 0.2, mid[1] - 0.5, d["name"], 0.5, class_="truth-label"))
    return out


def world_drawing(data: ReportData, truth=None) -> str:
    colours = map_colours(data)
    bounds = svg.Bounds()
    body = _origins(data, colours, bounds) + _truth(truth, bounds) + _trajectories(data, colours, bounds)
    body += _places(data, colours, bounds)
    body.append('<circle class="here" r="0.6" cx="0" cy="0" style="display:none"/>')
    return svg.drawing(body, bounds, frame="world", css_class="panzoom world", ident="world-svg")
