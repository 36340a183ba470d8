// mapmgr report: pan/zoom of the drawings, hover read-outs, link-point panel, timeline links.
// Plain DOM, no library, nothing fetched: the page must work opened from disk.
"use strict";
(function () {
  const tip = document.getElementById("tip");

  function parseBox(svg) {
    return svg.getAttribute("viewBox").split(/\s+/).map(Number);
  }
  function setBox(svg, b) {
    svg.setAttribute("viewBox", b.map(function (v) { return v.toFixed(3); }).join(" "));
  }
  function svgPoint(svg, ev) {
    const pt = svg.createSVGPoint();
    pt.x = ev.clientX; pt.y = ev.clientY;
    const m = svg.getScreenCTM();
    return m ? pt.matrixTransform(m.inverse()) : pt;
  }

  // --- pan and zoom: wheel zooms about the cursor, drag pans, double click resets ---------------
  function panzoom(svg) {
    const home = svg.getAttribute("viewBox");
    let drag = null;
    svg.addEventListener("wheel", function (ev) {
      ev.preventDefault();
      const b = parseBox(svg), p = svgPoint(svg, ev), k = ev.deltaY > 0 ? 1.2 : 1 / 1.2;
      setBox(svg, [p.x - (p.x - b[0]) * k, p.y - (p.y - b[1]) * k, b[2] * k, b[3] * k]);
    }, { passive: false });
    svg.addEventListener("mousedown", function (ev) {
      if (ev.button === 0) { drag = { p: svgPoint(svg, ev), b: parseBox(svg) }; svg.classList.add("dragging"); }
    });
    window.addEventListener("mouseup", function () { drag = null; svg.classList.remove("dragging"); });
    svg.addEventListener("mousemove", function (ev) {
      const p = svgPoint(svg, ev);
      const out = document.querySelector('[data-readout-for="' + svg.id + '"]');
      if (out) { out.textContent = svg.dataset.frame + ": x = " + p.x.toFixed(2) + " m, y = " + (-p.y).toFixed(2) + " m"; }
      if (!drag) { return; }
      const b = drag.b;
      setBox(svg, [b[0] - (p.x - drag.p.x), b[1] - (p.y - drag.p.y), b[2], b[3]]);
      drag.b = parseBox(svg);
    });
    svg.addEventListener("dblclick", function () { setBox(svg, home.split(/\s+/).map(Number)); });
  }
  document.querySelectorAll("svg.panzoom").forEach(panzoom);

  // --- hover: values of the thing under the cursor ----------------------------------------------
  document.addEventListener("mouseover", function (ev) {
    const el = ev.target.closest ? ev.target.closest("[data-tip]") : null;
    if (!el) { tip.style.display = "none"; return; }
    tip.textContent = el.getAttribute("data-tip");
    tip.style.display = "block";
  });
  document.addEventListener("mousemove", function (ev) {
    tip.style.left = (ev.pageX + 14) + "px";
    tip.style.top = (ev.pageY + 14) + "px";
  });

  // --- link points: a click shows the panel with its images ---------------------------------------
  const panel = document.getElementById("lp-panel");
  function showLinkPoint(id) {
    let found = false;
    panel.querySelectorAll(".lp-detail").forEach(function (d) {
      const on = d.dataset.lp === String(id);
      d.hidden = !on;
      found = found || on;
    });
    panel.hidden = !found;
    document.querySelectorAll("[data-lp].selected").forEach(function (e) { e.classList.remove("selected"); });
    document.querySelectorAll('[data-lp="' + id + '"]').forEach(function (e) { e.classList.add("selected"); });
  }
  document.addEventListener("click", function (ev) {
    const el = ev.target.closest ? ev.target.closest("[data-lp]") : null;
    if (el && el.dataset.lp !== "") { showLinkPoint(el.dataset.lp); }
  });
  document.getElementById("lp-close").addEventListener("click", function () { panel.hidden = true; });

  // --- timeline: an entry's place on the map, a tick's entry --------------------------------------
  function mark(svgId, x, y) {
    const svg = document.getElementById(svgId);
    if (!svg) { return false; }
    const here = svg.querySelector("circle.here");
    here.setAttribute("cx", x); here.setAttribute("cy", -y); here.style.display = "";
    const b = parseBox(svg);
    setBox(svg, [x - b[2] / 2, -y - b[3] / 2, b[2], b[3]]);
    return true;
  }
  function goToEvent(li) {
    document.querySelectorAll("li.event.current").forEach(function (e) { e.classList.remove("current"); });
    li.classList.add("current");
    const d = li.dataset;
    if (d.wx !== undefined) { mark("world-svg", Number(d.wx), Number(d.wy)); }
    if (d.map !== undefined && mark("map-svg-" + d.map, Number(d.x), Number(d.y))) {
      document.getElementById("map-" + d.map).scrollIntoView({ block: "center" });
    }
  }
  document.querySelectorAll("li.event a.where").forEach(function (a) {
    a.addEventListener("click", function (ev) { ev.preventDefault(); goToEvent(a.closest("li.event")); });
  });
  document.querySelectorAll(".strip [data-event]").forEach(function (t) {
    t.addEventListener("click", function () {
      const li = document.getElementById("ev-" + t.dataset.event);
      li.scrollIntoView({ block: "center" });
      document.querySelectorAll("li.event.current").forEach(function (e) { e.classList.remove("current"); });
      li.classList.add("current");
    });
  });
  document.querySelectorAll("input.group-filter").forEach(function (box) {
    box.addEventListener("change", function () {
      document.querySelectorAll("li.event.g-" + box.value).forEach(function (li) { li.hidden = !box.checked; });
    });
  });
})();
