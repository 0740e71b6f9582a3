/* photogeom lab, the photo tool (/photo), drawing the measurement and the answer over the
 * photo: segments, rectangles, residual halos, vanishing points, horizon, check overlay.
 * One part of the tool that photo.js starts (window.pgPhotoTool, T). */
(function (P, T) {
  "use strict";

  var el = T.el, round = T.round, esc = T.esc, isNumber = T.isNumber, centre = T.centre,
    live = T.live, COLOURS = T.COLOURS, PLANES = T.PLANES;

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
    T.segmentSets().forEach(function (set) {
      set.list.forEach(function (s, i) {
        var a = T.axisOf(set, i), r = residualOf(set, i), on = P.sel && P.sel.kind === "line" &&
          P.sel.set === set.id && P.sel.index === i;
        if (r !== null) {
          var b = badness(r);
          parts.push(lineSvg(s, b.colour, b.width, ' class="pgm-halo" data-r="' + round(r, 4) + '"'));
        }
        parts.push(lineSvg(s, COLOURS[a], on ? 3 : 2, ' class="pgm-seg pgm-seg-' + a + '" data-set="' + set.id + '"' +
          (set.pending ? ' stroke-dasharray="5 3"' : "")));
        if (set.pending) { parts.push(label([s[2] + 7 / k, s[3] - 7 / k], "side " + (i + 1), k)); }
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
      var c = T.cornersOf(r), ax = PLANES[r.plane || "xy"], on = P.sel && P.sel.kind === "rect" && P.sel.index === i;
      if (!c || !c.every(function (p) { return isNumber(p[0]) && isNumber(p[1]); })) { return; }
      var derived = !r.corners;  // the sides' intersections: drawn, not dragged
      var sides = [[0, 1, ax[0]], [1, 2, ax[1]], [2, 3, ax[0]], [3, 0, ax[1]]];
      parts.push('<polygon class="pgm-rect' + (on ? " pgm-sel" : "") + '" points="' +
        c.map(function (p) { return p.join(","); }).join(" ") + '"/>');
      sides.forEach(function (sd) {
        parts.push(lineSvg([c[sd[0]][0], c[sd[0]][1], c[sd[1]][0], c[sd[1]][1]], COLOURS[sd[2]],
          derived ? 1 : on ? 3 : 2, ' stroke-dasharray="' + (derived ? "3 4" : "7 3") + '"'));
      });
      c.forEach(function (p, j) {
        var res = residualOf(i, j);
        if (res !== null) { parts.push(dot(p, badness(res).width / k, "pgm-halo", badness(res).colour)); }
        parts.push(dot(p, (derived ? 3 : 5) / k, "pgm-corner" + (derived ? " pgm-derived" : "") +
          (on && P.sel.end === j ? " pgm-sel" : "")));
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
    var c = centre(), w = P.photo.size[0], h = P.photo.size[1], m = 18 / T.scale();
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
    var k = T.scale(), res = P.result;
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
    if (s && T.selected()) {
      var p = T.point(s);
      var set = s.kind === "line" ? T.setById(s.set) : null, rect = T.rectOfSelection();
      t = set && set.dir === "sides" ? "rectangle " + (rect + 1) + " (" + (P.rects[rect].plane || "no plane") +
        "), side " + ["P1P2", "P2P3", "P3P4", "P4P1"][s.index] :
        set && set.pending ? "side " + (s.index + 1) + " of the rectangle being drawn" :
        set ? "segment " + s.set.toUpperCase() + " " + (s.index + 1) :
        "rectangle " + (s.index + 1) + " (" + (P.rects[s.index].plane || "no plane") + ")";
      if (p) { t += s.kind === "line" ? ", end " + (s.end + 1) : ", P" + (s.end + 1); }
      if (p) { t += ": u = " + p[0].toFixed(2) + ", v = " + p[1].toFixed(2); }
    }
    el("pgm-selection").textContent = t;
  }

  window.addEventListener("resize", function () { if (live()) { draw(); } });

  T.add("draw", {
    residualOf: residualOf,
    badness: badness,
    lineSvg: lineSvg,
    dot: dot,
    drawSegments: drawSegments,
    drawRects: drawRects,
    label: label,
    polylines: polylines,
    edgePoint: edgePoint,
    drawVanishing: drawVanishing,
    draw: draw,
    showSelection: showSelection
  });
})(window.pgPhoto, window.pgPhotoTool);
