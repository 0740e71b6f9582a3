/* photogeom lab, the photo tool (/photo): match a camera to a photo.
 *
 * The photo with an SVG overlay in photo pixel coordinates (u right, v down, the centre of
 * the top-left pixel at 0, 0). Segments along object lines parallel to the X, Y, Z axes
 * (red, green, blue as fSpy) and rectangles in the planes xy, xz, yz are drawn with the
 * pointer; every edit posts the measurement (the JSON of `photogeom orient`) to
 * /api/photo/solve, one request in flight, the newest edit winning, and draws the answer:
 * vanishing points, horizon, residuals, read-out, the check overlay. Undo/redo keep
 * snapshots of the measurement. The script acts only on a page with #pgm-app.
 */
(function () {
  "use strict";

  var AXES = ["x", "y", "z"];
  var COLOURS = { x: "#e0302b", y: "#2ca02c", z: "#1f6fe0" };
  var PLANES = { xy: ["x", "y"], xz: ["x", "z"], yz: ["y", "z"] };
  var HIT_PX = 9;          // a handle within this many screen pixels is grabbed
  var BODY_PX = 6;         // a segment's body within this many screen pixels is selected
  var MIN_SEGMENT_PX = 4;  // a shorter drag is a click, not a segment
  var LOUPE_PX = 180;      // the loupe's side (CSS pixels)
  var LOUPE_ZOOM = 4;      // the loupe magnifies the shown photo this many times
  var HISTORY = 500;       // undo steps kept
  var SETTLE_MS = 600;     // the rectified plane is asked for this long after the last edit

  var P = {
    root: null, photo: null, image: null, examples: [],
    axisLines: { x: [], y: [], z: [] }, rects: [], extra: {},
    settings: { sigma: 0.5, focal: null, ppMode: "centre", pp: null, distance: null },
    tool: "x", plane: "xy", overlay: true, sel: null, pending: [],
    view: null, drag: null, pan: null, space: false,
    undo: [], redo: [],
    version: 0, sent: 0, drawnVersion: 0, inflight: false, result: null,
    editTimes: {}, latencies: [], domLatencies: [], fetchLatencies: [], solves: 0, rectifiedVersion: 0,
    settleMs: SETTLE_MS
  };
  window.pgPhoto = P;

  function el(id) { return document.getElementById(id); }
  function round(x, n) { var f = Math.pow(10, n); return Math.round(x * f) / f; }
  function copy(x) { return JSON.parse(JSON.stringify(x)); }
  function esc(s) {
    return String(s).replace(/[&<>"]/g, function (c) {
      return { "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;" }[c];
    });
  }
  function isNumber(x) { return typeof x === "number" && isFinite(x); }

  /* ---------- the measurement: the document posted, saved and loaded ---------- */
  function centre() { return [(P.photo.size[0] - 1) / 2, (P.photo.size[1] - 1) / 2]; }

  function measurement() {
    var s = P.settings, doc = {};
    Object.keys(P.extra).forEach(function (k) { doc[k] = copy(P.extra[k]); });
    doc.frame = "pixel";
    doc.principal_point = s.ppMode === "estimate" ? "estimate" :
      s.ppMode === "given" && s.pp ? s.pp.slice() : centre();
    doc.focal_length = s.focal;
    doc.sigma = s.sigma;
    var lines = {};
    AXES.forEach(function (a) {
      // a segment being drawn is left out until it has a length
      var list = P.axisLines[a].filter(function (s) { return s[0] !== s[2] || s[1] !== s[3]; });
      if (list.length) { lines[a] = copy(list); }
    });
    if (Object.keys(lines).length) { doc.axis_lines = lines; } else { delete doc.axis_lines; }
    doc.parallelograms = P.rects.map(function (r, i) {
      var item = copy(r.extra || {});
      if (r.corners) { item.image_points = copy(r.corners); }
      if (r.lines) { item.lines = copy(r.lines); }
      item.shape = item.shape || "rectangle";
      if (r.plane) { item.plane = r.plane; }
      if (i === 0 && s.distance) {
        var between = item.known_distance && item.known_distance.between;
        item.known_distance = { between: between || ["P1", "P2"], value: s.distance };
      } else if (i === 0) { delete item.known_distance; }
      return item;
    });
    doc._photo = { key: P.photo.key, name: P.photo.name, size: P.photo.size.slice() };
    return doc;
  }

  function intersect(a, b) {
    /* The corner where the side segments a and b (u1, v1, u2, v2) meet. */
    var l1 = [a[1] - a[3], a[2] - a[0], a[0] * a[3] - a[2] * a[1]];
    var l2 = [b[1] - b[3], b[2] - b[0], b[0] * b[3] - b[2] * b[1]];
    var w = l1[0] * l2[1] - l1[1] * l2[0];
    return [(l1[1] * l2[2] - l1[2] * l2[1]) / w, (l1[2] * l2[0] - l1[0] * l2[2]) / w];
  }

  function segmentList(value, what) {
    if (value === undefined || value === null) { return []; }
    if (!Array.isArray(value)) { throw new Error(what + " is not a list of segments"); }
    return value.map(function (s, i) {
      if (!Array.isArray(s) || s.length !== 4 || !s.every(isNumber)) {
        throw new Error(what + " " + (i + 1) + " is not four numbers u1, v1, u2, v2");
      }
      return s.slice();
    });
  }

  function rectFrom(item, i) {
    var name = "parallelogram " + (i + 1);
    if (!item || typeof item !== "object" || Array.isArray(item)) {
      throw new Error(name + " is not an object");
    }
    var corners = item.image_points, extra = copy(item);
    if (!corners && Array.isArray(item.sides) && item.sides.length === 4) {
      var s = segmentList(item.sides, name + ", side");
      corners = [intersect(s[3], s[0]), intersect(s[0], s[1]), intersect(s[1], s[2]),
        intersect(s[2], s[3])];
      delete extra.sides;
    }
    if (corners !== undefined && (!Array.isArray(corners) || corners.length !== 4 ||
        !corners.every(function (c) { return Array.isArray(c) && c.length === 2 && c.every(isNumber); }))) {
      throw new Error(name + ": image_points is not four corners [[u, v] x 4]");
    }
    var lines = null, given = item.lines;
    if (given !== undefined && given !== null) {
      if (typeof given !== "object" || Array.isArray(given)) { throw new Error(name + ": lines is not an object"); }
      lines = {
        direction_1: segmentList(given.direction_1, name + ", direction_1 segment"),
        direction_2: segmentList(given.direction_2, name + ", direction_2 segment")
      };
    }
    if (!corners && !lines) { throw new Error(name + " has neither corners (image_points) nor lines"); }
    var plane = item.plane || null;
    if (plane && !PLANES[plane]) { throw new Error(name + ": plane " + plane + " is not xy, xz or yz"); }
    delete extra.image_points; delete extra.plane; delete extra.lines;
    return {
      corners: corners ? corners.map(function (c) { return c.slice(); }) : null,
      lines: lines, plane: plane, extra: extra
    };
  }

  function readMeasurement(doc) {
    /* The editable state of a measurement document; Error with one sentence if it is not. */
    if (!doc || typeof doc !== "object" || Array.isArray(doc)) {
      throw new Error("the file is not a measurement (a JSON object)");
    }
    var out = { axisLines: { x: [], y: [], z: [] }, rects: [], extra: {}, settings: {} };
    var lines = doc.axis_lines || {};
    AXES.forEach(function (a) { out.axisLines[a] = segmentList(lines[a], "axis line " + a); });
    out.rects = (doc.parallelograms || []).map(rectFrom);
    var s = out.settings, pp = doc.principal_point;
    s.sigma = isNumber(doc.sigma) && doc.sigma > 0 ? doc.sigma : 0.5;
    s.focal = isNumber(doc.focal_length) && doc.focal_length > 0 ? doc.focal_length : null;
    s.ppMode = pp === "estimate" ? "estimate" : Array.isArray(pp) ? "given" : "centre";
    s.pp = Array.isArray(pp) && pp.length === 2 && pp.every(isNumber) ? pp.slice() : null;
    if (s.ppMode === "given" && !s.pp) { throw new Error("principal_point is not [u, v]"); }
    var kd = out.rects.length ? out.rects[0].extra.known_distance : null;
    s.distance = kd && isNumber(kd.value) ? kd.value : null;
    var known = ["frame", "principal_point", "focal_length", "sigma", "axis_lines",
      "parallelograms", "_photo"];
    Object.keys(doc).forEach(function (k) { if (known.indexOf(k) < 0) { out.extra[k] = doc[k]; } });
    return out;
  }

  function editable() {
    return { axisLines: P.axisLines, rects: P.rects, extra: P.extra, settings: P.settings };
  }

  function restore(snapshot) {
    var s = JSON.parse(snapshot);
    P.axisLines = s.axisLines; P.rects = s.rects; P.extra = s.extra; P.settings = s.settings;
    if (P.sel && !selected()) { P.sel = null; }
    showSettings();
  }

  /* ---------- edits and history ---------- */
  function remember(snapshot) {
    P.undo.push(snapshot || JSON.stringify(editable()));
    if (P.undo.length > HISTORY) { P.undo.shift(); }
    P.redo = [];
  }

  function changed() {
    var img = el("pgm-rectified");
    if (img) { img.classList.add("pgm-stale"); }
    P.version += 1;
    P.editTimes[P.version] = performance.now();
    delete P.editTimes[P.version - 50];
    draw();
    solve();
  }

  function edit(fn) { remember(); fn(); changed(); }

  function undo(back) {
    var from = back ? P.undo : P.redo, to = back ? P.redo : P.undo;
    if (!from.length) { return; }
    to.push(JSON.stringify(editable()));
    restore(from.pop());
    changed();
  }

  /* ---------- the view: photo pixels <-> screen ---------- */
  function svg() { return el("pgm-svg"); }

  function toPhoto(e) {
    var s = svg(), pt = s.createSVGPoint();
    pt.x = e.clientX; pt.y = e.clientY;
    var q = pt.matrixTransform(s.getScreenCTM().inverse());
    return [q.x, q.y];
  }

  function scale() { var m = svg().getScreenCTM(); return m ? m.a : 1; }

  function setView(v) {
    var w = P.photo.size[0], h = P.photo.size[1];
    var vw = Math.min(Math.max(v[2], w / 200), w * 1.5), vh = vw * h / w;
    P.view = [v[0], v[1], vw, vh];
    svg().setAttribute("viewBox", P.view.join(" "));
    draw();
  }

  function fit() { setView([-0.5, -0.5, P.photo.size[0], P.photo.size[1]]); }

  function wheel(e) {
    e.preventDefault();
    var p = toPhoto(e), f = Math.exp(-e.deltaY * 0.0015), v = P.view;
    var vw = v[2] / f, k = vw / v[2];
    setView([p[0] - (p[0] - v[0]) * k, p[1] - (p[1] - v[1]) * k, vw]);
  }

  /* ---------- segment sets: the axis lines and the rectangles' lines ---------- */
  function segmentSets() {
    /* [{id, axis, list}]: "x", "y", "z" (axis_lines) and "r<i>.direction_<k>" (the lines
     * of rectangle i, along its plane's first or second axis). */
    var out = AXES.map(function (a) { return { id: a, axis: a, list: P.axisLines[a] }; });
    P.rects.forEach(function (r, i) {
      if (!r.lines) { return; }
      ["direction_1", "direction_2"].forEach(function (d, k) {
        out.push({ id: "r" + i + "." + d, axis: PLANES[r.plane || "xy"][k], list: r.lines[d], rect: i, dir: d });
      });
    });
    return out;
  }

  function setById(id) {
    return segmentSets().filter(function (s) { return s.id === id; })[0] || null;
  }

  /* ---------- hit testing ---------- */
  function handles() {
    var out = [];
    segmentSets().forEach(function (set) {
      set.list.forEach(function (s, i) {
        out.push({ kind: "line", set: set.id, index: i, end: 0, uv: [s[0], s[1]] });
        out.push({ kind: "line", set: set.id, index: i, end: 1, uv: [s[2], s[3]] });
      });
    });
    P.rects.forEach(function (r, i) {
      (r.corners || []).forEach(function (c, k) { out.push({ kind: "rect", index: i, end: k, uv: c }); });
    });
    return out;
  }

  function distToSegment(p, s) {
    var dx = s[2] - s[0], dy = s[3] - s[1], l2 = dx * dx + dy * dy;
    var t = l2 ? Math.max(0, Math.min(1, ((p[0] - s[0]) * dx + (p[1] - s[1]) * dy) / l2)) : 0;
    return Math.hypot(p[0] - s[0] - t * dx, p[1] - s[1] - t * dy);
  }

  function hit(p) {
    var k = scale(), best = null, bestD = HIT_PX;
    handles().forEach(function (h) {
      var d = Math.hypot(h.uv[0] - p[0], h.uv[1] - p[1]) * k;
      if (d < bestD) { best = h; bestD = d; }
    });
    if (best && best.kind === "rect") { return { kind: "rect", index: best.index, end: best.end }; }
    if (best) { return { kind: "line", set: best.set, index: best.index, end: best.end }; }
    bestD = BODY_PX;
    segmentSets().forEach(function (set) {
      set.list.forEach(function (s, i) {
        var d = distToSegment(p, s) * k;
        if (d < bestD) { best = { kind: "line", set: set.id, index: i, end: null }; bestD = d; }
      });
    });
    return best;  // a rectangle is selected by a corner: a click inside may start another
  }

  function selected() {
    var s = P.sel;
    if (!s) { return null; }
    if (s.kind === "line") { var set = setById(s.set); return set ? set.list[s.index] || null : null; }
    return P.rects[s.index] || null;
  }

  function point(sel) {
    var item = selected();
    if (!item || sel.end === null) { return null; }
    if (sel.kind === "line") { return [item[2 * sel.end], item[2 * sel.end + 1]]; }
    return item.corners ? item.corners[sel.end] : null;
  }

  function move(sel, uv) {
    var item = selected();
    if (sel.kind === "line") { item[2 * sel.end] = uv[0]; item[2 * sel.end + 1] = uv[1]; }
    else { item.corners[sel.end] = [uv[0], uv[1]]; }
  }

  /* ---------- pointer: draw, place, drag, pan ---------- */
  function down(e) {
    if (!P.photo) { return; }
    var s = svg();
    s.setPointerCapture(e.pointerId);
    if (e.button === 1 || e.button === 2 || P.space || e.altKey) {
      e.preventDefault();
      P.pan = { x: e.clientX, y: e.clientY, view: P.view.slice(), k: scale() };
      return;
    }
    if (e.button !== 0) { return; }
    var p = toPhoto(e), h = hit(p), before = JSON.stringify(editable());
    if (h && h.end !== null) {
      P.sel = h;
      P.drag = { kind: "move", before: before, moved: false, at: point(h) };
    } else if (h) {
      // a click selects the segment under the pointer; a drag from it draws a new one
      P.sel = h;
      P.drag = P.tool === "rect" ? null : { kind: "body", before: before, at: p, start: p };
    } else if (P.tool === "rect") {
      P.drag = { kind: "corner", at: p };
    } else {
      startSegment(p, before);
    }
    loupe(P.drag && P.drag.kind !== "body" ? P.drag.at : null);
    draw();
  }

  function startSegment(p, before) {
    P.axisLines[P.tool].push([p[0], p[1], p[0], p[1]]);
    P.sel = { kind: "line", set: P.tool, index: P.axisLines[P.tool].length - 1, end: 1 };
    P.drag = { kind: "new", before: before, at: p, start: p };
  }

  function pointerMove(e) {
    if (P.pan) {
      var d = P.pan;
      setView([d.view[0] - (e.clientX - d.x) / d.k, d.view[1] - (e.clientY - d.y) / d.k, d.view[2]]);
      return;
    }
    if (!P.drag) { return; }
    var p = toPhoto(e), start = P.drag.start;
    if (P.drag.kind === "body") {
      if (Math.hypot(p[0] - start[0], p[1] - start[1]) * scale() < MIN_SEGMENT_PX) { return; }
      startSegment(start, P.drag.before);
    }
    P.drag.at = p;
    if (P.drag.kind === "corner") { loupe(p); draw(); return; }
    move(P.sel, p);
    loupe(p);
    if (P.drag.kind === "new" && Math.hypot(p[0] - start[0], p[1] - start[1]) * scale() < MIN_SEGMENT_PX) {
      draw();  // not a segment yet: nothing to solve
      return;
    }
    P.drag.moved = true;
    P.version += 1;
    P.editTimes[P.version] = performance.now();
    draw();
    solve();
  }

  function up(e) {
    var s = svg();
    if (s.hasPointerCapture(e.pointerId)) { s.releasePointerCapture(e.pointerId); }
    if (P.pan) { P.pan = null; return; }
    var d = P.drag;
    P.drag = null;
    loupe(null);
    if (!d || d.kind === "body") { draw(); return; }
    if (d.kind === "corner") { placeCorner(d.at); return; }
    if (d.kind === "new") {
      var seg = selected();
      if (Math.hypot(seg[2] - seg[0], seg[3] - seg[1]) * scale() < MIN_SEGMENT_PX) {
        P.axisLines[P.sel.set].pop();
        P.sel = null;
        draw();
        solve();
        return;
      }
    }
    if (d.kind === "new" || d.moved) { remember(d.before); changed(); } else { draw(); }
  }

  function placeCorner(p) {
    P.pending.push(p);
    if (P.pending.length < 4) { draw(); return; }
    var corners = P.pending;
    P.pending = [];
    edit(function () {
      P.rects.push({ corners: corners, lines: null, plane: P.plane, extra: { shape: "rectangle" } });
      P.sel = null;  // the plane chosen next is for the next rectangle, not this one
    });
  }

  /* ---------- keys ---------- */
  function typing(t) {
    var tag = t && t.tagName ? t.tagName.toLowerCase() : "";
    return tag === "textarea" || tag === "select" ||
      (tag === "input" && ["checkbox", "radio", "button", "file"].indexOf(t.type) < 0);
  }

  function nudge(dx, dy) {
    var sel = P.sel, item = selected();
    if (!item) { return; }
    edit(function () {
      if (sel.end !== null) {
        var p = point(sel);
        move(sel, [p[0] + dx, p[1] + dy]);
      } else if (sel.kind === "line") {
        for (var i = 0; i < 4; i += 1) { item[i] += i % 2 ? dy : dx; }
      } else if (item.corners) {
        item.corners = item.corners.map(function (c) { return [c[0] + dx, c[1] + dy]; });
      }
    });
  }

  function remove() {
    var sel = P.sel;
    if (!selected()) { return; }
    edit(function () {
      if (sel.kind === "line") { setById(sel.set).list.splice(sel.index, 1); }
      else { P.rects.splice(sel.index, 1); }
      P.sel = null;
    });
  }

  function clear() {
    edit(function () { P.axisLines = { x: [], y: [], z: [] }; P.rects = []; P.sel = null; P.pending = []; });
  }

  function key(e) {
    if (!live()) { return; }
    if (e.key === " " && !typing(e.target)) { P.space = e.type === "keydown"; e.preventDefault(); return; }
    if (e.type !== "keydown" || typing(e.target)) { return; }
    var k = e.key, ctrl = e.ctrlKey || e.metaKey;
    if (ctrl && (k === "z" || k === "Z")) { e.preventDefault(); undo(!e.shiftKey); return; }
    if (ctrl && (k === "y" || k === "Y")) { e.preventDefault(); undo(false); return; }
    if (ctrl || e.altKey) { return; }
    var step = e.shiftKey ? 1 : 0.1;
    var arrows = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] };
    if (arrows[k] && P.sel) { e.preventDefault(); nudge(arrows[k][0], arrows[k][1]); return; }
    if (k === "Delete" || k === "Backspace") { e.preventDefault(); remove(); return; }
    if (k === "1" || k === "2" || k === "3") { setTool(AXES[Number(k) - 1]); return; }
    if (k === "r" || k === "R") { setTool("rect"); return; }
    if (k === "o" || k === "O") { P.overlay = !P.overlay; el("pgm-overlay").checked = P.overlay; draw(); return; }
    if (k === "f" || k === "F") { fit(); return; }
    if (k === "Escape") { P.pending = []; P.sel = null; draw(); }
  }

  function setTool(tool) {
    P.tool = tool;
    P.pending = [];
    Array.prototype.forEach.call(document.querySelectorAll(".pgm-tool"), function (b) {
      b.classList.toggle("pgm-on", b.getAttribute("data-tool") === tool);
    });
    draw();
  }

  /* ---------- drawing the overlay ---------- */
  function residualOf(set, i) {
    /* The residual (px) of segment i of a segment set, or of corner i of rectangle set. */
    var r = P.result && P.result.ok && P.result.residuals, list = null;
    if (!r) { return null; }
    if (typeof set === "number") {
      list = ((r.parallelograms || [])[set] || {}).corners;
    } else if (set.rect === undefined) {
      list = (r.axis_lines || {})[set.id];
    } else {
      list = ((r.parallelograms || [])[set.rect] || {})[set.dir];
    }
    return list && isNumber(list[i]) ? list[i] : null;
  }

  function badness(r) {
    /* r / sigma -> a colour from green (within 1 sigma) over yellow to red (3 sigma). */
    var sigma = (P.result && P.result.residuals && P.result.residuals.sigma) || P.settings.sigma;
    var t = Math.max(0, Math.min(1, (Math.abs(r) / sigma - 1) / 2));
    return { colour: "hsl(" + Math.round(120 * (1 - t)) + ", 85%, 45%)", width: 5 + 7 * t, t: t };
  }

  function lineSvg(s, colour, width, extra) {
    return '<line x1="' + s[0] + '" y1="' + s[1] + '" x2="' + s[2] + '" y2="' + s[3] +
      '" stroke="' + colour + '" stroke-width="' + width + '" vector-effect="non-scaling-stroke"' +
      (extra || "") + "/>";
  }

  function dot(p, r, cls, fill) {
    return '<circle class="' + cls + '" cx="' + p[0] + '" cy="' + p[1] + '" r="' + r + '"' +
      (fill ? ' fill="' + fill + '"' : "") + "/>";
  }

  function drawSegments(k) {
    var parts = [];
    segmentSets().forEach(function (set) {
      var a = set.axis;
      set.list.forEach(function (s, i) {
        var r = residualOf(set, i), on = P.sel && P.sel.kind === "line" &&
          P.sel.set === set.id && P.sel.index === i;
        if (r !== null) {
          var b = badness(r);
          parts.push(lineSvg(s, b.colour, b.width, ' class="pgm-halo" data-r="' + round(r, 4) + '"'));
        }
        parts.push(lineSvg(s, COLOURS[a], on ? 3 : 2, ' class="pgm-seg pgm-seg-' + a + '" data-set="' + set.id + '"'));
        [0, 1].forEach(function (end) {
          var cls = "pgm-handle" + (on && P.sel.end === end ? " pgm-sel" : "");
          parts.push(dot([s[2 * end], s[2 * end + 1]], 4 / k, cls, COLOURS[a]));
        });
      });
    });
    return parts.join("");
  }

  function drawRects(k) {
    var parts = [];
    P.rects.forEach(function (r, i) {
      var c = r.corners, ax = PLANES[r.plane || "xy"], on = P.sel && P.sel.kind === "rect" && P.sel.index === i;
      if (!c) { return; }
      var sides = [[0, 1, ax[0]], [1, 2, ax[1]], [2, 3, ax[0]], [3, 0, ax[1]]];
      parts.push('<polygon class="pgm-rect' + (on ? " pgm-sel" : "") + '" points="' +
        c.map(function (p) { return p.join(","); }).join(" ") + '"/>');
      sides.forEach(function (sd) {
        parts.push(lineSvg([c[sd[0]][0], c[sd[0]][1], c[sd[1]][0], c[sd[1]][1]], COLOURS[sd[2]],
          on ? 3 : 2, ' stroke-dasharray="7 3"'));
      });
      c.forEach(function (p, j) {
        var res = residualOf(i, j);
        if (res !== null) { parts.push(dot(p, badness(res).width / k, "pgm-halo", badness(res).colour)); }
        parts.push(dot(p, 5 / k, "pgm-corner" + (on && P.sel.end === j ? " pgm-sel" : "")));
        parts.push('<text class="pgm-label" x="' + (p[0] + 7 / k) + '" y="' + (p[1] - 7 / k) +
          '" font-size="' + 12 / k + '">' + (i + 1) + "·P" + (j + 1) + "</text>");
      });
    });
    if (P.pending.length > 1) {
      parts.push('<polyline class="pgm-pending-line" vector-effect="non-scaling-stroke" points="' +
        P.pending.map(function (p) { return p.join(","); }).join(" ") + '"/>');
    }
    P.pending.forEach(function (p, j) {
      parts.push(dot(p, 5 / k, "pgm-corner pgm-pending"));
      parts.push('<text class="pgm-label" x="' + (p[0] + 7 / k) + '" y="' + (p[1] - 7 / k) +
        '" font-size="' + 12 / k + '">P' + (j + 1) + "</text>");
    });
    return parts.join("");
  }

  function label(p, text, k) {
    return '<text class="pgm-label" x="' + p[0] + '" y="' + p[1] + '" font-size="' + 12 / k + '">' +
      esc(text) + "</text>";
  }

  function polylines(list, cls) {
    return (list || []).map(function (line) {
      return '<polyline class="' + cls + '" vector-effect="non-scaling-stroke" points="' +
        line.map(function (p) { return p[0] + "," + p[1]; }).join(" ") + '"/>';
    }).join("");
  }

  function edgePoint(dir) {
    /* Where the ray from the photo's centre along dir leaves the photo's box (inset). */
    var c = centre(), w = P.photo.size[0], h = P.photo.size[1], m = 18 / scale();
    var tx = dir[0] ? ((dir[0] > 0 ? w - 1 - m : m) - c[0]) / dir[0] : Infinity;
    var ty = dir[1] ? ((dir[1] > 0 ? h - 1 - m : m) - c[1]) / dir[1] : Infinity;
    var t = Math.min(Math.abs(tx), Math.abs(ty));
    return [c[0] + t * dir[0], c[1] + t * dir[1]];
  }

  function drawVanishing(k) {
    var res = P.result, parts = [];
    if (!res) { return ""; }
    if (res.ok && res.horizon) {
      parts.push(lineSvg([res.horizon[0][0], res.horizon[0][1], res.horizon[1][0], res.horizon[1][1]],
        "#f0b000", 1.5, ' class="pgm-horizon" stroke-dasharray="10 5"'));
    }
    var seen = [];
    (res.vanishing_points || []).forEach(function (vp) {
      var uv = vp.uv, at = uv || vp.direction || [];
      if (seen.some(function (q) { return Math.hypot(q[0] - at[0], q[1] - at[1]) < 0.5; })) { return; }
      seen.push(at);
      var axis = vp.axis, name = axis ? axis.toUpperCase() : "";
      if (!axis && isNumber(vp.parallelogram) && P.rects[vp.parallelogram]) {
        var rect = P.rects[vp.parallelogram];
        axis = rect.plane ? PLANES[rect.plane][vp.line_direction === 2 ? 1 : 0] : null;
        name = (vp.parallelogram + 1) + "·" + (vp.line_direction === 2 ? "P1P4" : "P1P2");
      }
      var col = COLOURS[axis] || "#c040c0", cls = axis || "other";
      if (uv && vp.inside) {
        var ring = ' stroke="' + col + '" stroke-width="2" vector-effect="non-scaling-stroke"/>';
        parts.push(dot(uv, 6 / k, "pgm-vp pgm-vp-" + cls, "none").replace("/>", ring));
        if (isNumber(vp.sigma_px) && vp.sigma_px * k > 3) {
          parts.push(dot(uv, vp.sigma_px, "pgm-vp-sigma", "none").replace("/>", ring));
        }
        parts.push(label([uv[0] + 8 / k, uv[1] - 8 / k], "VP " + name, k));
        return;
      }
      var c = centre(), dir = uv ? [uv[0] - c[0], uv[1] - c[1]] : vp.direction;
      if (!dir || !isNumber(dir[0]) || !isNumber(dir[1]) || (!dir[0] && !dir[1])) { return; }
      var n = Math.hypot(dir[0], dir[1]), d = [dir[0] / n, dir[1] / n], tip = edgePoint(d);
      var L = 16 / k, W = 7 / k, base = [tip[0] - L * d[0], tip[1] - L * d[1]];
      var pts = [tip, [base[0] - W * d[1], base[1] + W * d[0]], [base[0] + W * d[1], base[1] - W * d[0]]];
      parts.push('<polygon class="pgm-arrow pgm-vp-' + cls + '" fill="' + col + '" points="' +
        pts.map(function (p) { return p.join(","); }).join(" ") + '"><title>vanishing point ' +
        name + (uv ? " at " + Math.round(uv[0]) + ", " + Math.round(uv[1]) : " at infinity") +
        "</title></polygon>");
      parts.push(label([base[0] - 2 * L * d[0] - 6 / k, base[1] - 2 * L * d[1] + 4 / k], name, k));
    });
    return parts.join("");
  }

  function draw() {
    if (!live() || !P.photo || !P.view) { return; }
    var k = scale(), res = P.result;
    var over = P.overlay && res && res.ok && res.overlay ?
      polylines(res.overlay.grid, "pgm-grid") + polylines(res.overlay.box, "pgm-box") : "";
    el("pgm-layer-overlay").innerHTML = over;
    el("pgm-layer-vp").innerHTML = drawVanishing(k);
    el("pgm-layer-edit").innerHTML = drawRects(k) + drawSegments(k);
    el("pgm-image").style.imageRendering = k > 2 ? "pixelated" : "auto";
    showSelection();
  }

  function showSelection() {
    var s = P.sel, t = "nothing selected";
    if (s && selected()) {
      var p = point(s);
      t = s.kind === "line" ? "segment " + s.set.toUpperCase() + " " + (s.index + 1) :
        "rectangle " + (s.index + 1) + " (" + (P.rects[s.index].plane || "no plane") + ")";
      if (p) { t += s.kind === "line" ? ", end " + (s.end + 1) : ", P" + (s.end + 1); }
      if (p) { t += ": u = " + p[0].toFixed(2) + ", v = " + p[1].toFixed(2); }
    }
    el("pgm-selection").textContent = t;
  }

  /* ---------- the loupe ---------- */
  function loupe(p) {
    var box = el("pgm-loupe");
    if (!box) { return; }
    if (!p || !P.image || !P.image.complete) { box.style.display = "none"; return; }
    var stage = el("pgm-stage").getBoundingClientRect(), m = svg().getScreenCTM();
    var sx = m.a * p[0] + m.e - stage.left, left = sx < stage.width / 2;
    box.style.display = "block";
    box.style.left = left ? "" : "8px";
    box.style.right = left ? "8px" : "";
    var ctx = box.getContext("2d"), zoom = LOUPE_ZOOM * m.a, half = LOUPE_PX / 2 / zoom;
    var dpr = window.devicePixelRatio || 1;
    if (box.width !== LOUPE_PX * dpr) { box.width = box.height = LOUPE_PX * dpr; }
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.imageSmoothingEnabled = false;
    ctx.fillStyle = "#000";
    ctx.fillRect(0, 0, LOUPE_PX, LOUPE_PX);
    ctx.drawImage(P.image, p[0] + 0.5 - half, p[1] + 0.5 - half, 2 * half, 2 * half, 0, 0, LOUPE_PX, LOUPE_PX);
    ctx.save();
    ctx.translate(LOUPE_PX / 2, LOUPE_PX / 2);
    ctx.scale(zoom, zoom);
    ctx.translate(-p[0], -p[1]);
    ctx.lineWidth = 1.5 / zoom;
    segmentSets().forEach(function (set) {
      ctx.strokeStyle = COLOURS[set.axis];
      set.list.forEach(function (s) {
        ctx.beginPath(); ctx.moveTo(s[0], s[1]); ctx.lineTo(s[2], s[3]); ctx.stroke();
      });
    });
    ctx.restore();
    ctx.strokeStyle = "rgba(255,255,255,0.9)";
    ctx.lineWidth = 1;
    ctx.beginPath();
    ctx.moveTo(LOUPE_PX / 2, 0); ctx.lineTo(LOUPE_PX / 2, LOUPE_PX / 2 - 6);
    ctx.moveTo(LOUPE_PX / 2, LOUPE_PX / 2 + 6); ctx.lineTo(LOUPE_PX / 2, LOUPE_PX);
    ctx.moveTo(0, LOUPE_PX / 2); ctx.lineTo(LOUPE_PX / 2 - 6, LOUPE_PX / 2);
    ctx.moveTo(LOUPE_PX / 2 + 6, LOUPE_PX / 2); ctx.lineTo(LOUPE_PX, LOUPE_PX / 2);
    ctx.stroke();
  }

  /* ---------- talking to the server ---------- */
  function message(text, kind) {
    var m = el("pgm-message");
    m.textContent = text || "";
    m.className = "pgm-message" + (text ? " pgm-" + (kind || "info") : "");
  }

  function postJson(path, body) {
    return fetch(path, {
      method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body)
    });
  }

  function refusal(response) {
    return response.json().then(function (j) { return j && j.error ? j.error : response.statusText; },
      function () { return "the server answered " + response.status + " " + response.statusText; });
  }

  function solve() {
    if (!P.photo) { return; }
    if (P.inflight) { return; }
    var v = P.version;
    P.inflight = true;
    P.sent = v;
    P.lastBody = measurement();
    var sent = performance.now();
    postJson("/api/photo/solve", P.lastBody).then(function (response) {
      if (!response.ok) { return refusal(response).then(function (t) { return { refused: t }; }); }
      return response.json();
    }).then(function (answer) { P.fetchMs = performance.now() - sent; shown(v, answer); }, function (err) {
      shown(v, { refused: "the lab could not be reached (" + err.message + ")" });
    });
  }

  function shown(v, answer) {
    P.inflight = false;
    P.solves += 1;
    P.result = answer.refused ? null : answer;
    draw();
    showResults(answer);
    P.drawnVersion = v;
    var t0 = P.editTimes[v];
    if (v === P.version && t0 !== undefined) {
      P.domLatencies.push(performance.now() - t0);
      P.fetchLatencies.push(P.fetchMs);
      requestAnimationFrame(function () {
        var ms = performance.now() - t0;
        P.latencies.push(ms);
        P.painted = v;
        el("pgm-drawn-ms").textContent = "; drawn " + ms.toFixed(0) + " ms after the edit";
      });
    }
    if (P.version > v) { solve(); } else { settleLater(v); }
  }

  function cell(text) { return "<td>" + esc(text === null || text === undefined ? "" : text) + "</td>"; }

  function showResults(a) {
    var table = el("pgm-readout");
    if (a.refused) {
      message("Not solved: " + a.refused, "error");
      return;
    }
    var words = (a.warnings || []).join(" ");
    if (!a.ok) {
      message(a.message + (words ? " " + words : ""), "info");
      table.innerHTML = "";
      return;
    }
    message(words, words ? "warn" : "");
    var head = "<tr><th>quantity</th><th>estimate</th><th>" + (a.truth ? "reference, truth" : "reference") +
      "</th></tr>";
    table.innerHTML = "<thead>" + head + "</thead><tbody>" + (a.readout || []).map(function (row) {
      return "<tr>" + cell(row[0]) + cell(row[1]) + cell(row[2]) + "</tr>";
    }).join("") + "</tbody>";
    el("pgm-solve-ms").textContent = isNumber(a.solve_ms) ? "solved in " + a.solve_ms.toFixed(1) + " ms" : "";
    el("pgm-drawn-ms").textContent = "";
  }

  function settleLater(v) {
    window.clearTimeout(P.settleTimer);
    P.settleTimer = window.setTimeout(function () { if (P.version === v) { rectified(v); } }, P.settleMs);
  }

  function rectified(v) {
    var img = el("pgm-rectified");
    var first = P.rects[0], lines = first && first.lines;
    var shaped = first && (first.corners ||
      (lines && lines.direction_1.length >= 2 && lines.direction_2.length >= 2));
    if (!shaped || !P.result || !P.result.ok) {
      img.removeAttribute("src"); img.style.display = "none"; P.rectifiedVersion = v; return;
    }
    postJson("/api/photo/export/rectified", measurement()).then(function (response) {
      return response.ok ? response.blob() : null;
    }).then(function (blob) {
      if (P.version !== v) { return; }
      if (img.src) { URL.revokeObjectURL(img.src); }
      if (blob) {
        img.src = URL.createObjectURL(blob);
        img.style.display = "block";
        img.classList.remove("pgm-stale");
      }
      else { img.removeAttribute("src"); img.style.display = "none"; }
      P.rectifiedVersion = v;
    }, function () { P.rectifiedVersion = v; });
  }

  /* ---------- files: save, load, export, photos ---------- */
  function download(blob, name) {
    var a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = name;
    document.body.appendChild(a);
    a.click();
    window.setTimeout(function () { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
  }

  function save() {
    var body = JSON.stringify(measurement(), null, 2) + "\n";
    download(new Blob([body], { type: "application/json" }), "measurement.json");
  }

  function exportFile(fmt) {
    message("Preparing the " + fmt + " file ...", "info");
    postJson("/api/photo/export/" + fmt, measurement()).then(function (response) {
      if (!response.ok) { return refusal(response).then(function (t) { message("Not exported: " + t, "error"); }); }
      var cd = response.headers.get("Content-Disposition") || "";
      var m = /filename="?([^";]+)"?/.exec(cd);
      return response.blob().then(function (blob) {
        download(blob, m ? m[1] : "photogeom-camera." + fmt);
        message("", "");
      });
    }, function (err) { message("Not exported: the lab could not be reached (" + err.message + ")", "error"); });
  }

  function load(file) {
    file.text().then(function (text) {
      var doc;
      try { doc = JSON.parse(text); } catch (err) { throw new Error(file.name + " is not JSON"); }
      var m = readMeasurement(doc), key = doc._photo && doc._photo.key;
      var ex = P.examples.filter(function (e) { return e.key === key; })[0];
      var apply = function () {
        edit(function () {
          P.axisLines = m.axisLines; P.rects = m.rects; P.extra = m.extra; P.settings = m.settings;
          P.sel = null;
        });
        showSettings();
      };
      if (key && key !== P.photo.key && (ex || doc._photo.size)) {
        setPhoto(ex ? ex : { key: key, name: doc._photo.name, size: doc._photo.size }, null);
      }
      apply();
    }).catch(function (err) { message("Could not load the measurement: " + err.message + ".", "error"); });
  }

  function upload(file) {
    var limit = Number(P.root.getAttribute("data-pgm-max-bytes"));
    if (limit > 0 && file.size > limit) {
      message("Could not load " + file.name + ": the file has " + file.size.toLocaleString("en-US") +
        " bytes, over the limit of " + limit.toLocaleString("en-US") + " bytes. The photo shown is kept.", "error");
      return;
    }
    message("Loading " + file.name + " ...", "info");
    fetch("/api/photo/upload?name=" + encodeURIComponent(file.name), { method: "POST", body: file })
      .then(function (response) {
        if (!response.ok) {
          return refusal(response).then(function (t) {
            message("Could not load " + file.name + ": " + t + " The photo shown is kept.", "error");
          });
        }
        return response.json().then(function (photo) {
          setPhoto(photo, { axis_lines: {}, parallelograms: [] }, true);
        });
      }, function (err) { message("Could not load " + file.name + ": " + err.message + ".", "error"); });
  }

  function setPhoto(photo, doc, fresh) {
    P.photo = { key: photo.key, name: photo.name, size: photo.size.slice() };
    var url = "/api/photo/" + encodeURIComponent(photo.key);
    el("pgm-image").setAttribute("href", url);
    el("pgm-image").setAttribute("width", photo.size[0]);
    el("pgm-image").setAttribute("height", photo.size[1]);
    el("pgm-stage").style.aspectRatio = photo.size[0] + " / " + photo.size[1];
    P.image = new Image();
    P.image.src = url;
    el("pgm-photo-name").textContent = photo.name + " (" + photo.size[0] + " × " + photo.size[1] + " px)";
    Array.prototype.forEach.call(document.querySelectorAll(".pgm-example"), function (b) {
      b.classList.toggle("pgm-on", b.getAttribute("data-key") === photo.key);
    });
    P.result = null;
    P.sel = null; P.pending = [];
    var img = el("pgm-rectified");
    if (img.src) { URL.revokeObjectURL(img.src); }
    img.removeAttribute("src"); img.style.display = "none";
    fit();
    if (doc) {
      var m = readMeasurement(doc);
      if (!fresh) { remember(); }
      P.axisLines = m.axisLines; P.rects = m.rects; P.extra = m.extra;
      P.settings = fresh ? P.settings : m.settings;
      if (fresh && P.settings.ppMode === "given") { P.settings.ppMode = "centre"; }
      showSettings();
      changed();
    }
  }

  /* ---------- settings ---------- */
  function showSettings() {
    var s = P.settings;
    el("pgm-sigma").value = s.sigma;
    el("pgm-focal-known").checked = s.focal !== null;
    el("pgm-focal").value = s.focal === null ? "" : s.focal;
    el("pgm-focal").disabled = s.focal === null;
    Array.prototype.forEach.call(document.getElementsByName("pgm-pp"), function (r) {
      r.checked = r.value === s.ppMode;
    });
    el("pgm-pp").value = s.pp ? s.pp.join(" ") : "";
    el("pgm-pp").disabled = s.ppMode !== "given";
    el("pgm-distance").value = s.distance === null ? "" : s.distance;
  }

  function readNumber(id, what, low, high, optional) {
    var t = el(id).value.trim();
    if (!t && optional) { return null; }
    var x = Number(t);
    if (!t || !isFinite(x) || x < low || x > high) {
      throw new Error(what + ": expected a number from " + low + " to " + high + ", got \"" + t.slice(0, 20) + "\"");
    }
    return x;
  }

  function readSettings() {
    var s = copy(P.settings);
    try {
      s.sigma = readNumber("pgm-sigma", "sigma of the measurements (px)", 0.001, 100);
      s.focal = el("pgm-focal-known").checked ?
        readNumber("pgm-focal", "known focal length (px)", 1, 1e6) : null;
      var mode = document.querySelector("input[name=pgm-pp]:checked");
      s.ppMode = mode ? mode.value : "centre";
      if (s.ppMode === "given") {
        var parts = el("pgm-pp").value.trim().split(/[\s,;]+/).map(Number);
        if (parts.length !== 2 || !parts.every(isFinite)) {
          throw new Error("principal point: expected two numbers u0 v0 (px)");
        }
        s.pp = parts;
      }
      s.distance = readNumber("pgm-distance", "known distance P1-P2", 1e-6, 1e9, true);
    } catch (err) {
      message(err.message + "; the previous value is kept.", "error");
      showSettings();
      return;
    }
    if (JSON.stringify(s) !== JSON.stringify(P.settings)) { edit(function () { P.settings = s; }); }
    showSettings();
  }

  function setPlane(plane) {
    P.plane = plane;
    var sel = P.sel;
    if (sel && sel.kind === "rect" && selected() && selected().plane !== plane) {
      edit(function () { P.rects[sel.index].plane = plane; });
    }
  }

  /* ---------- building the page ---------- */
  var HTML = [
    '<div class="pgm-work">',
    ' <div class="pgm-toolbar">',
    '  <span class="pgm-tools">Draw:',
    '   <button type="button" class="pgm-tool pgm-on" data-tool="x" title="key 1">1 · X lines</button>',
    '   <button type="button" class="pgm-tool" data-tool="y" title="key 2">2 · Y lines</button>',
    '   <button type="button" class="pgm-tool" data-tool="z" title="key 3">3 · Z lines</button>',
    '   <button type="button" class="pgm-tool" data-tool="rect" title="key R">R · rectangle</button>',
    "  </span>",
    '  <label>plane <select id="pgm-plane"><option value="xy">xy (ground)</option>',
    '   <option value="xz">xz (wall along X)</option><option value="yz">yz (wall along Y)</option></select></label>',
    '  <button type="button" id="pgm-undo" title="Ctrl+Z">undo</button>',
    '  <button type="button" id="pgm-redo" title="Ctrl+Shift+Z, Ctrl+Y">redo</button>',
    '  <button type="button" id="pgm-delete" title="Delete">delete</button>',
    '  <button type="button" id="pgm-clear" title="remove every line and rectangle">clear</button>',
    '  <button type="button" id="pgm-fit" title="F">fit</button>',
    '  <label><input type="checkbox" id="pgm-overlay" checked> check overlay (O)</label>',
    " </div>",
    ' <div class="pgm-stage" id="pgm-stage">',
    '  <svg id="pgm-svg" class="pgm-svg" xmlns="http://www.w3.org/2000/svg" preserveAspectRatio="xMidYMid meet">',
    '   <image id="pgm-image" x="-0.5" y="-0.5" preserveAspectRatio="none"/>',
    '   <g id="pgm-layer-overlay"></g><g id="pgm-layer-vp"></g><g id="pgm-layer-edit"></g>',
    "  </svg>",
    '  <canvas id="pgm-loupe" class="pgm-loupe"></canvas>',
    " </div>",
    ' <p class="pgm-keys"><span id="pgm-selection">nothing selected</span> · drag along an edge to draw a',
    "  segment; <kbd>1</kbd> <kbd>2</kbd> <kbd>3</kbd> X/Y/Z lines, <kbd>R</kbd>",
    "  rectangle (click its corners P1..P4 in order), drag an end or corner to move it,",
    "  <kbd>←</kbd><kbd>→</kbd><kbd>↑</kbd><kbd>↓</kbd> nudge 0.1 px (<kbd>Shift</kbd> 1 px),",
    "  <kbd>Delete</kbd> remove, <kbd>Ctrl</kbd>+<kbd>Z</kbd> undo, <kbd>Ctrl</kbd>+<kbd>Shift</kbd>+<kbd>Z</kbd>",
    "  or <kbd>Ctrl</kbd>+<kbd>Y</kbd> redo, wheel zoom, middle drag or <kbd>Space</kbd>+drag pan,",
    "  <kbd>F</kbd> fit, <kbd>O</kbd> overlay, <kbd>Esc</kbd> cancel.</p>",
    "</div>",
    '<aside class="pgm-panel">',
    ' <div id="pgm-message" class="pgm-message" role="status"></div>',
    ' <table id="pgm-readout" class="pgm-readout"></table>',
    ' <p class="pgm-note"><span id="pgm-solve-ms"></span><span id="pgm-drawn-ms"></span></p>',
    " <h4>Photo</h4>",
    ' <p id="pgm-photo-name" class="pgm-note"></p>',
    ' <div id="pgm-examples"></div>',
    ' <label class="pgm-file">Load a photo (PNG or JPEG) <input type="file" id="pgm-upload"',
    '  accept="image/png,image/jpeg"></label>',
    " <h4>Settings</h4>",
    ' <label>sigma of the measurements (px) <input id="pgm-sigma" type="text" size="6"></label>',
    ' <label><input type="checkbox" id="pgm-focal-known"> focal length known (px)',
    '  <input id="pgm-focal" type="text" size="8"></label>',
    ' <div>principal point: <label><input type="radio" name="pgm-pp" value="centre"> centre</label>',
    '  <label><input type="radio" name="pgm-pp" value="given"> given</label>',
    '  <input id="pgm-pp" type="text" size="12" placeholder="u0 v0">',
    '  <label><input type="radio" name="pgm-pp" value="estimate"> estimate (3 axes)</label></div>',
    ' <label>known distance P1–P2 of rectangle 1 <input id="pgm-distance" type="text" size="6"',
    '  placeholder="none"></label>',
    " <h4>Files</h4>",
    ' <div class="pgm-files"><button type="button" id="pgm-save">Save measurement</button>',
    '  <label class="pgm-file">Load measurement <input type="file" id="pgm-load" accept=".json,application/json"></label></div>',
    ' <div class="pgm-files">Export: <button type="button" class="pgm-export" data-fmt="blender">Blender</button>',
    '  <button type="button" class="pgm-export" data-fmt="colmap">COLMAP</button>',
    '  <button type="button" class="pgm-export" data-fmt="opencv">OpenCV</button>',
    '  <button type="button" class="pgm-export" data-fmt="orient">orient JSON</button>',
    '  <button type="button" class="pgm-export" data-fmt="rectified">rectified PNG</button></div>',
    " <h4>Rectified plane (rectangle 1)</h4>",
    ' <img id="pgm-rectified" class="pgm-rectified" alt="the first rectangle\'s plane, rectified">',
    "</aside>"
  ].join("\n");

  function wire() {
    var s = svg();
    s.addEventListener("pointerdown", down);
    s.addEventListener("pointermove", pointerMove);
    s.addEventListener("pointerup", up);
    s.addEventListener("pointercancel", up);
    s.addEventListener("wheel", wheel, { passive: false });
    s.addEventListener("contextmenu", function (e) { e.preventDefault(); });
    P.root.addEventListener("click", function (e) {
      var t = e.target.closest("button");
      if (!t) { return; }
      if (t.classList.contains("pgm-tool")) { setTool(t.getAttribute("data-tool")); }
      else if (t.classList.contains("pgm-export")) { exportFile(t.getAttribute("data-fmt")); }
      else if (t.classList.contains("pgm-example")) { chooseExample(t.getAttribute("data-key")); }
      else if (t.id === "pgm-undo") { undo(true); }
      else if (t.id === "pgm-redo") { undo(false); }
      else if (t.id === "pgm-delete") { remove(); }
      else if (t.id === "pgm-clear") { clear(); }
      else if (t.id === "pgm-fit") { fit(); }
      else if (t.id === "pgm-save") { save(); }
      t.blur();
    });
    P.root.addEventListener("change", function (e) {
      var t = e.target;
      if (t.id === "pgm-overlay") { P.overlay = t.checked; draw(); }
      else if (t.id === "pgm-plane") { setPlane(t.value); t.blur(); }
      else if (t.id === "pgm-upload" && t.files.length) { upload(t.files[0]); t.value = ""; }
      else if (t.id === "pgm-load" && t.files.length) { load(t.files[0]); t.value = ""; }
      else if (t.name === "pgm-pp" || /^pgm-(sigma|focal|focal-known|pp|distance)$/.test(t.id)) {
        if (t.id === "pgm-focal-known" && t.checked && !el("pgm-focal").value) {
          el("pgm-focal").value = P.result && P.result.camera && isNumber(P.result.camera.focal_length) ?
            round(P.result.camera.focal_length, 1) : 1000;
        }
        readSettings();
      }
    });
  }

  function chooseExample(key) {
    var ex = P.examples.filter(function (e) { return e.key === key; })[0];
    if (ex) { setPhoto(ex, ex.measurement); }
  }

  function init(root) {
    P.root = root;
    root.innerHTML = HTML;
    root.setAttribute("data-ready", "1");
    wire();
    fetch("/api/photo/examples").then(function (r) {
      if (!r.ok) { return refusal(r).then(function (t) { throw new Error(t); }); }
      return r.json();
    }).then(function (list) {
      P.examples = list;
      el("pgm-examples").innerHTML = list.map(function (e, i) {
        return '<button type="button" class="pgm-example" data-key="' + esc(e.key) + '">' +
          esc(e.name) + (i === 0 ? " (default)" : "") + "</button>";
      }).join(" ");
      if (list.length) { setPhoto(list[0], list[0].measurement); }
    }).catch(function (err) { message("The example photos could not be read: " + err.message, "error"); });
  }

  function live() { return P.root && document.body.contains(P.root); }

  function current() {
    var root = el("pgm-app");
    if (root && root !== P.root) { init(root); }
  }

  document.addEventListener("keydown", key);
  document.addEventListener("keyup", key);
  window.addEventListener("blur", function () { P.space = false; });
  window.addEventListener("resize", function () { if (live()) { draw(); } });
  window.setInterval(current, 200);
  current();
})();
