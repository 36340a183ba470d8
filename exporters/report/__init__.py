"""``mapmgr report``: one self-contained HTML page of a workspace that a person can look at.

Every map as an image with its trajectory, link points, candidates and configuration; the
topological graph in the world frame with uncertainty ellipses; each link point's stored images
beside what confirmed it (matched features drawn, or clouds overlaid); the event timeline
against log time, each entry linked to its place on a map; with a simulator's truth file, the
evaluation figures and the true doors. Plain HTML, SVG and a small script of our own
(``report.js``); images are data URIs, so the page opens from disk and fetches nothing.

Modules: ``collect`` (the one read of the workspace, through ``mapmgr.store``), ``confirm``
(the recognitions, from the replayed log), ``truth``, ``mapview``, ``worldview``, ``places``,
``timeline``, ``svg`` (primitives) and ``page`` (assembly).
"""
from exporters.report.write import ReportResult, default_logs, write_report

__all__ = ["ReportResult", "default_logs", "write_report"]
