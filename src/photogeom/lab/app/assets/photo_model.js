/* photogeom lab, the photo tool (/photo), the measurement: the document posted, saved and
 * loaded (the JSON of `photogeom orient`), read back from a file, its segment sets, the
 * selection, and every edit with its undo/redo history.
 * One part of the tool that photo.js starts (window.pgPhotoTool, T). */
(function (P, T) {
  "use strict";

  var el = T.el, copy = T.copy, isNumber = T.isNumber, centre = T.centre, AXES = T.AXES,
    PLANES = T.PLANES, HISTORY = T.HISTORY;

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
      if (r.sides) { item.sides = copy(r.sides); }
      else if (r.corners) { item.image_points = copy(r.corners); }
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

  function cornersOf(r) {
    /* A rectangle's corners P1..P4: placed, or where its sides (on P1P2, P2P3, P3P4, P4P1)
     * meet; null for one measured by lines alone. */
    var s = r.sides;
    if (!s) { return r.corners || null; }
    return [intersect(s[3], s[0]), intersect(s[0], s[1]), intersect(s[1], s[2]), intersect(s[2], s[3])];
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
    var corners = item.image_points, extra = copy(item), sides = null;
    if (!corners && item.sides !== undefined && item.sides !== null) {
      sides = segmentList(item.sides, name + ", side");
      if (sides.length !== 4) { throw new Error(name + ": sides is not four segments (P1P2, P2P3, P3P4, P4P1)"); }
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
    if (!corners && !sides && !lines) {
      throw new Error(name + " has neither corners (image_points), sides nor lines");
    }
    var plane = item.plane || null;
    if (plane && !PLANES[plane]) { throw new Error(name + ": plane " + plane + " is not xy, xz or yz"); }
    delete extra.image_points; delete extra.plane; delete extra.lines;
    return {
      corners: corners ? corners.map(function (c) { return c.slice(); }) : null,
      sides: sides, lines: lines, plane: plane, extra: extra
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
    T.showSettings();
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
    T.draw();
    T.solve();
  }

  function edit(fn) { remember(); fn(); changed(); }

  function undo(back) {
    var from = back ? P.undo : P.redo, to = back ? P.redo : P.undo;
    if (!from.length) { return; }
    to.push(JSON.stringify(editable()));
    restore(from.pop());
    changed();
  }

  /* ---------- segment sets: the axis lines and the rectangles' lines ---------- */
  function segmentSets() {
    /* [{id, axis, list}]: "x", "y", "z" (axis_lines), "r<i>.direction_<k>" (the lines of
     * rectangle i, along its plane's first or second axis), "r<i>.sides" (its four sides,
     * P1P2 and P3P4 along the first axis, P2P3 and P4P1 along the second: ``axes`` gives
     * each one's) and "pending" (the sides of a rectangle being drawn, not yet measured). */
    var out = AXES.map(function (a) { return { id: a, axis: a, list: P.axisLines[a] }; });
    P.rects.forEach(function (r, i) {
      var ax = PLANES[r.plane || "xy"];
      if (r.sides) {
        out.push({ id: "r" + i + ".sides", axis: ax[0], axes: [ax[0], ax[1], ax[0], ax[1]],
          list: r.sides, rect: i, dir: "sides" });
      }
      if (!r.lines) { return; }
      ["direction_1", "direction_2"].forEach(function (d, k) {
        out.push({ id: "r" + i + "." + d, axis: ax[k], list: r.lines[d], rect: i, dir: d });
      });
    });
    var ax = PLANES[P.plane];
    out.push({ id: "pending", axis: ax[0], axes: [ax[0], ax[1], ax[0], ax[1]], list: P.pendingSides,
      pending: true });
    return out;
  }

  function axisOf(set, i) { return set.axes ? set.axes[i] : set.axis; }

  function rectOfSelection() {
    /* The rectangle that the selection belongs to (a corner, a side, one of its lines). */
    var s = P.sel;
    if (!s || !selected()) { return null; }
    if (s.kind === "rect") { return s.index; }
    var set = setById(s.set);
    return set && set.rect !== undefined ? set.rect : null;
  }

  function setById(id) {
    return segmentSets().filter(function (s) { return s.id === id; })[0] || null;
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
      var set = sel.kind === "line" ? setById(sel.set) : null;
      if (set && set.dir === "sides") { P.rects.splice(set.rect, 1); }  // three sides are no rectangle
      else if (set) { set.list.splice(sel.index, 1); }
      else { P.rects.splice(sel.index, 1); }
      P.sel = null;
    });
  }

  function clear() {
    edit(function () { P.axisLines = { x: [], y: [], z: [] }; P.rects = []; P.sel = null; P.pending = []; P.pendingSides = []; });
  }

  T.add("model", {
    measurement: measurement,
    intersect: intersect,
    cornersOf: cornersOf,
    axisOf: axisOf,
    rectOfSelection: rectOfSelection,
    segmentList: segmentList,
    rectFrom: rectFrom,
    readMeasurement: readMeasurement,
    editable: editable,
    restore: restore,
    remember: remember,
    changed: changed,
    edit: edit,
    undo: undo,
    segmentSets: segmentSets,
    setById: setById,
    selected: selected,
    point: point,
    move: move,
    nudge: nudge,
    remove: remove,
    clear: clear
  });
})(window.pgPhoto, window.pgPhotoTool);
