"""The link-point panel and the candidate list: stored images, what confirmed each link point
(matched features drawn, or the clouds overlaid), and point clouds seen from above."""
from __future__ import annotations

import numpy as np

from exporters.report import svg
from exporters.report.collect import Place, ReportData
from exporters.report.confirm import Confirmation, above_ground

CLOUD_POINTS_MAX = 1500  # per cloud drawn


def _img(data: bytes, fmt: str, alt: str, cls: str = "") -> str:
    return f'<img {svg.attrs(class_=cls or None)} alt="{svg.esc(alt)}" src="{svg.data_uri(data, fmt)}">'


def stored_images(place: Place | None, t0_ns: int) -> str:
    if place is None or not place.images:
        return '<p class="note">the workspace stores no images here (record_imgs_and_pc off, or no camera)</p>'
    figs = []
    for row in place.images:
        figs.append(f'<figure>{_img(row.data, row.format, f"{row.side} image {row.idx}")}<figcaption>stored '
                    f'{row.side} image, t = {(row.stamp_ns - t0_ns) / 1e9:.2f} s</figcaption></figure>')
    return f'<div class="pair">{"".join(figs)}</div>'


def _cloud_points(xyz: np.ndarray) -> np.ndarray:
    xyz = np.asarray(xyz, dtype=np.float64)
    step = max(1, len(xyz) // CLOUD_POINTS_MAX)
    return xyz[::step, :2]


def cloud_drawing(stored: np.ndarray | None, current: np.ndarray | None, ident: str) -> str:
    """Point clouds from above in the stored cloud's frame: stored black, current (registered) red."""
    if stored is None:
        return ""
    bounds, body = svg.Bounds(), []
    for xyz, cls in ((stored, "#000"), (current, "#d62728")):
        if xyz is None:
            continue
        pts = _cloud_points(xyz)
        bounds.add(pts)
        body.append("".join(f'<circle cx="{svg.num(x)}" cy="{svg.num(-y)}" r="0.04" fill="{cls}"/>' for x, y in pts))
    return svg.drawing(body, bounds, frame="cloud", css_class="panzoom cloud", ident=ident)


def _confirmation(c: Confirmation, t0_ns: int) -> str:
    head = (f"<h4>confirmed by {svg.esc(c.place)}: median {c.median_good_matches:.1f} good matches "
            f"(threshold {c.threshold:g}), event {c.seq}</h4>")
    parts = [head]
    if c.matches_jpeg:
        when = "" if c.current_stamp_ns is None else f" at t = {(c.current_stamp_ns - t0_ns) / 1e9:.2f} s"
        parts.append(f'<figure>{_img(c.matches_jpeg, "jpeg", "matched features")}<figcaption>left: stored '
                     f'{c.stored_side} image; right: the front image seen{when}; {c.n_inliers} matched features '
                     f'(inliers), lines join them</figcaption></figure>')
    if c.cloud_stored_xyz_m is not None:
        fit = "" if c.icp_fitness_m2 is None else f"; ICP fitness {c.icp_fitness_m2:.4f} m²"
        parts.append(cloud_drawing(c.cloud_stored_xyz_m, c.cloud_current_xyz_m, f"cloud-confirm-{c.seq}"))
        parts.append(f"<figcaption>laser: stored cloud (black) and the cloud seen then registered onto it "
                     f"(red){fit}</figcaption>")
    if c.note:
        parts.append(f'<p class="note">{svg.esc(c.note.strip("; "))}</p>')
    return "".join(parts)


def _laser_events(data: ReportData, lp_id: int) -> list[str]:
    """Events of the laser's confirmation, whatever the replay stores (they name the link point)."""
    out = []
    for e in data.events:
        if ("icp" in e.kind.lower() or "laser" in e.kind.lower()) and lp_id in (
                e.payload.get("lp_id"), e.payload.get("link_point")):
            out.append(f"<li>{svg.esc(e.kind)}: {svg.esc(e.payload)}</li>")
    return out


def link_point_detail(data: ReportData, lp, confs: list[Confirmation], t0_ns: int) -> str:
    place = data.places.get(("link_point", lp.lp_id))
    mine = [c for c in confs if c.lp_id == lp.lp_id]
    src = "" if lp.from_candidate is None else f", promoted from candidate C{lp.from_candidate} (loop closure)"
    parts = [f'<div class="lp-detail" data-lp="{lp.lp_id}" id="lp-{lp.lp_id}" hidden>',
             f"<h3>link point L{lp.lp_id}: map {lp.map_a} ↔ map {lp.map_b}{src}</h3>",
             f"<p>pose in map {lp.map_a} {svg.fmt_pose(lp.pose_a.mean)}, in map {lp.map_b} "
             f"{svg.fmt_pose(lp.pose_b.mean)}, global {svg.fmt_pose(None if lp.global_pose is None else lp.global_pose.mean)}"
             f"; created t = {(lp.created_log_time_ns - t0_ns) / 1e9:.2f} s</p>",
             stored_images(place, t0_ns)]
    if place is not None and place.cloud_xyz_m is not None and not any(c.cloud_stored_xyz_m is not None for c in mine):
        parts.append(cloud_drawing(above_ground(place.cloud_xyz_m), None, f"cloud-lp-{lp.lp_id}"))
        parts.append(f"<figcaption>stored point cloud ({len(place.cloud_xyz_m)} points) from above, without the "
                     "ground</figcaption>")
    parts += [_confirmation(c, t0_ns) for c in mine]
    laser = _laser_events(data, lp.lp_id)
    if laser:
        parts.append(f"<ul>{''.join(laser)}</ul>")
    if not mine:
        why = (f"it was set when map {lp.map_b} started (a door passage, or a set_linkpoint command), not at a "
               "revisit") if lp.from_candidate is None else "no PlaceRecognised event names it"
        parts.append(f'<p class="note">not confirmed by a recognition: {why}</p>')
    parts.append("</div>")
    return "".join(parts)


def link_point_table(data: ReportData, t0_ns: int) -> str:
    rows = []
    for lp in data.link_points:
        g = None if lp.global_pose is None else lp.global_pose
        rows.append(f'<tr data-lp="{lp.lp_id}" style="cursor:pointer"><td>L{lp.lp_id}</td><td>{lp.map_a} ↔ {lp.map_b}'
                    f'</td><td>{svg.fmt_pose(None if g is None else g.mean)}</td><td>'
                    f'{svg.sigma_m(None if g is None else g.cov):.3f}</td><td>'
                    f'{"-" if lp.from_candidate is None else f"C{lp.from_candidate}"}</td>'
                    f'<td>{(lp.created_log_time_ns - t0_ns) / 1e9:.2f}</td></tr>')
    return ("<table><tr><th>link point</th><th>maps</th><th>global pose</th><th>σ [m]</th><th>from candidate</th>"
            f"<th>t [s]</th></tr>{''.join(rows)}</table>")


def candidate_table(data: ReportData, t0_ns: int) -> str:
    rows = []
    for c in data.candidates:
        place = data.places.get(("candidate", c.cand_id))
        thumbs = "".join(_img(r.data, r.format, f"{r.side} image", "thumb") for r in (place.images if place else ()))
        state = "open" if c.promoted_to is None else f"promoted to L{c.promoted_to}"
        rows.append(f"<tr><td>C{c.cand_id}</td><td>{c.map_id}</td><td>{svg.fmt_pose(c.pose.mean)}</td>"
                    f"<td>{state}</td><td>{(c.created_log_time_ns - t0_ns) / 1e9:.2f}</td><td>{thumbs}</td></tr>")
    return ("<table><tr><th>candidate</th><th>map</th><th>pose in its map</th><th>state</th><th>t [s]</th>"
            f"<th>stored images</th></tr>{''.join(rows)}</table>")
