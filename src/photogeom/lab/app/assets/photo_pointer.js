/* photogeom lab, the photo tool (/photo), the pointer and the keys: hit testing, drawing a
 * segment, placing corners, dragging ends and corners, panning, the keyboard.
 * One part of the tool that photo.js starts (window.pgPhotoTool, T). */
(function (P, T) {
  "use strict";

  var el = T.el, live = T.live, AXES = T.AXES, HIT_PX = T.HIT_PX, BODY_PX = T.BODY_PX,
    MIN_SEGMENT_PX = T.MIN_SEGMENT_PX;

  /* ---------- hit testing ---------- */
  function handles() {
    var out = [];
    T.segmentSets().forEach(function (set) {
      if (set.pending) { return; }  // the sides being drawn are not grabbed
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

  function hit(p, reach) {
    /* The handle, else the segment, under the photo point p; reach: 2 for a finger. */
    var k = T.scale(), best = null, bestD = HIT_PX * reach;
    handles().forEach(function (h) {
      var d = Math.hypot(h.uv[0] - p[0], h.uv[1] - p[1]) * k;
      if (d < bestD) { best = h; bestD = d; }
    });
    if (best && best.kind === "rect") { return { kind: "rect", index: best.index, end: best.end }; }
    if (best) { return { kind: "line", set: best.set, index: best.index, end: best.end }; }
    bestD = BODY_PX * reach;
    T.segmentSets().forEach(function (set) {
      if (set.pending) { return; }
      set.list.forEach(function (s, i) {
        var d = distToSegment(p, s) * k;
        if (d < bestD) { best = { kind: "line", set: set.id, index: i, end: null }; bestD = d; }
      });
    });
    return best;  // a rectangle is selected by a corner: a click inside may start another
  }

  /* ---------- pointer: draw, place, drag, pan ---------- */
  function down(e) {
    if (!P.photo) { return; }
    var s = T.svg();
    s.setPointerCapture(e.pointerId);
    if (e.pointerType === "touch" && fingerDown(e)) { return; }
    if (e.button === 1 || e.button === 2 || P.space || e.altKey) {
      e.preventDefault();
      P.pan = { x: e.clientX, y: e.clientY, view: P.view.slice(), k: T.scale() };
      return;
    }
    if (e.button !== 0) { return; }
    var p = T.toPhoto(e), h = hit(p, e.pointerType === "touch" ? 2 : 1), before = JSON.stringify(T.editable());
    if (h && h.end !== null) {
      P.sel = h;
      P.drag = { kind: "move", before: before, moved: false, at: T.point(h) };
    } else if (h) {
      // a click selects the segment under the pointer; a drag from it draws a new one
      P.sel = h;
      P.drag = P.tool === "rect" ? null : { kind: "body", before: before, at: p, start: p };
    } else if (P.tool === "rect") {
      P.drag = { kind: "corner", at: p };
    } else {
      startSegment(p, before);
    }
    T.loupe(P.drag && P.drag.kind !== "body" ? P.drag.at : null);
    T.draw();
  }

  function startSegment(p, before) {
    /* A new segment: an axis line, or (tool "sides") the next side of a rectangle. */
    var id = P.tool === "sides" ? "pending" : P.tool, list = T.setById(id).list;
    list.push([p[0], p[1], p[0], p[1]]);
    P.sel = { kind: "line", set: id, index: list.length - 1, end: 1 };
    P.drag = { kind: "new", before: before, at: p, start: p };
  }

  function pointerMove(e) {
    if (e.pointerType === "touch" && fingerMove(e)) { return; }
    if (P.pan) {
      var d = P.pan;
      T.setView([d.view[0] - (e.clientX - d.x) / d.k, d.view[1] - (e.clientY - d.y) / d.k, d.view[2]]);
      return;
    }
    if (!P.drag) { return; }
    var p = T.toPhoto(e), start = P.drag.start;
    if (P.drag.kind === "body") {
      if (Math.hypot(p[0] - start[0], p[1] - start[1]) * T.scale() < MIN_SEGMENT_PX) { return; }
      startSegment(start, P.drag.before);
    }
    P.drag.at = p;
    if (P.drag.kind === "corner") { T.loupe(p); T.draw(); return; }
    T.move(P.sel, p);
    T.loupe(p);
    var short = P.drag.kind === "new" && Math.hypot(p[0] - start[0], p[1] - start[1]) * T.scale() < MIN_SEGMENT_PX;
    if (short || P.sel.set === "pending") {
      T.draw();  // not a segment yet, or a side of a rectangle not yet whole: nothing to solve
      return;
    }
    P.drag.moved = true;
    P.version += 1;
    P.editTimes[P.version] = performance.now();
    T.draw();
    T.solve();
  }

  function up(e) {
    var s = T.svg();
    if (s.hasPointerCapture(e.pointerId)) { s.releasePointerCapture(e.pointerId); }
    if (e.pointerType === "touch" && fingerUp(e)) { return; }
    if (P.pan) { P.pan = null; return; }
    var d = P.drag;
    P.drag = null;
    T.loupe(null);
    if (!d || d.kind === "body") { T.draw(); return; }
    if (d.kind === "corner") { placeCorner(d.at); return; }
    if (d.kind === "new") {
      var seg = T.selected(), pending = P.sel.set === "pending";
      if (Math.hypot(seg[2] - seg[0], seg[3] - seg[1]) * T.scale() < MIN_SEGMENT_PX) {
        T.setById(P.sel.set).list.pop();
        P.sel = null;
        T.draw();
        if (!pending) { T.solve(); }
        return;
      }
      if (pending) { P.sel = null; placeSide(); return; }
    }
    if (d.kind === "new" || d.moved) { T.remember(d.before); T.changed(); } else { T.draw(); }
  }

  /* ---------- touch: one finger draws as the mouse does; two pinch to zoom and pan ---------- */
  var fingers = {};  // pointerId -> [clientX, clientY] of each finger on the photo

  function fingerList() { return Object.keys(fingers).map(function (id) { return fingers[id]; }); }

  function twoFingers() {
    var f = fingerList(), a = f[0], b = f[1];
    return { mid: [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2],
      dist: Math.max(1, Math.hypot(a[0] - b[0], a[1] - b[1])) };
  }

  function fingerDown(e) {
    /* True when the finger joins a gesture (it does not draw): a second finger cancels the
     * first one's stroke and starts the pinch; no finger draws until all are lifted. */
    fingers[e.pointerId] = [e.clientX, e.clientY];
    var n = fingerList().length;
    if (n === 1 && !P.gesture) { return false; }
    if (n >= 2) { cancelDrag(); P.gesture = twoFingers(); }
    return true;
  }

  function fingerMove(e) {
    if (!fingers[e.pointerId]) { return false; }
    fingers[e.pointerId] = [e.clientX, e.clientY];
    if (!P.gesture) { return false; }
    if (fingerList().length >= 2) {
      var now = twoFingers(), before = P.gesture;
      T.zoomAbout(T.toPhoto({ clientX: before.mid[0], clientY: before.mid[1] }), now.dist / before.dist);
      T.panBy(now.mid[0] - before.mid[0], now.mid[1] - before.mid[1]);
      P.gesture = now;
    }
    return true;
  }

  function fingerUp(e) {
    delete fingers[e.pointerId];
    if (!P.gesture) { return false; }
    if (!fingerList().length) { P.gesture = null; }
    return true;
  }

  function cancelDrag() {
    /* The stroke or drag under way undone without an undo step (a pinch began). */
    var d = P.drag;
    P.drag = null;
    T.loupe(null);
    if (d && P.sel && P.sel.set === "pending") {
      if (d.kind === "new") { P.pendingSides.pop(); }
      P.sel = null;
    } else if (d && d.before && (d.kind === "new" || d.moved)) {
      T.restore(d.before);
      P.version += 1;
      P.editTimes[P.version] = performance.now();
      T.solve();
    }
    T.draw();
  }

  function placeSide() {
    /* A side drawn: the fourth makes the rectangle (its corners where the sides meet). */
    if (P.pendingSides.length < 4) { T.draw(); return; }
    var sides = P.pendingSides;
    P.pendingSides = [];
    T.edit(function () {
      P.rects.push({ corners: null, sides: sides, lines: null, plane: P.plane, extra: { shape: "rectangle" } });
      P.sel = null;
    });
  }

  function placeCorner(p) {
    P.pending.push(p);
    if (P.pending.length < 4) { T.draw(); return; }
    var corners = P.pending;
    P.pending = [];
    T.edit(function () {
      P.rects.push({ corners: corners, sides: null, lines: null, plane: P.plane, extra: { shape: "rectangle" } });
      P.sel = null;  // the plane chosen next is for the next rectangle, not this one
    });
  }

  /* ---------- keys ---------- */
  function typing(t) {
    var tag = t && t.tagName ? t.tagName.toLowerCase() : "";
    return tag === "textarea" || tag === "select" ||
      (tag === "input" && ["checkbox", "radio", "button", "file"].indexOf(t.type) < 0);
  }

  function key(e) {
    if (!live()) { return; }
    if (e.key === " " && !typing(e.target)) { P.space = e.type === "keydown"; e.preventDefault(); return; }
    if (e.type !== "keydown" || typing(e.target)) { return; }
    var k = e.key, ctrl = e.ctrlKey || e.metaKey;
    if (ctrl && (k === "z" || k === "Z")) { e.preventDefault(); T.undo(!e.shiftKey); return; }
    if (ctrl && (k === "y" || k === "Y")) { e.preventDefault(); T.undo(false); return; }
    if (ctrl || e.altKey) { return; }
    var step = e.shiftKey ? 1 : 0.1;
    var arrows = { ArrowLeft: [-step, 0], ArrowRight: [step, 0], ArrowUp: [0, -step], ArrowDown: [0, step] };
    if (arrows[k] && P.sel) { e.preventDefault(); T.nudge(arrows[k][0], arrows[k][1]); return; }
    if (k === "Delete" || k === "Backspace") { e.preventDefault(); T.remove(); return; }
    if (k === "1" || k === "2" || k === "3") { setTool(AXES[Number(k) - 1]); return; }
    if (k === "r" || k === "R") { setTool("rect"); return; }
    if (k === "s" || k === "S") { setTool("sides"); return; }
    if (k === "o" || k === "O") { P.overlay = !P.overlay; el("pgm-overlay").checked = P.overlay; T.draw(); return; }
    if (k === "f" || k === "F") { T.fit(); return; }
    if (k === "Escape") { P.pending = []; P.pendingSides = []; P.sel = null; T.draw(); }
  }

  function setTool(tool) {
    P.tool = tool;
    P.pending = [];
    P.pendingSides = [];
    Array.prototype.forEach.call(document.querySelectorAll(".pgm-tool"), function (b) {
      b.classList.toggle("pgm-on", b.getAttribute("data-tool") === tool);
    });
    T.draw();
  }

  document.addEventListener("keydown", key);
  document.addEventListener("keyup", key);
  window.addEventListener("blur", function () { P.space = false; });

  T.add("pointer", {
    handles: handles,
    distToSegment: distToSegment,
    hit: hit,
    down: down,
    startSegment: startSegment,
    pointerMove: pointerMove,
    up: up,
    placeCorner: placeCorner,
    typing: typing,
    key: key,
    setTool: setTool
  });
})(window.pgPhoto, window.pgPhotoTool);
