/* photogeom lab, the photo tool (/photo): match a camera to a photo.
 *
 * The photo with an SVG overlay in photo pixel coordinates (u right, v down, the centre of
 * the top-left pixel at 0, 0). Segments along object lines parallel to the X, Y, Z axes
 * (red, green, blue as fSpy) and rectangles in the planes xy, xz, yz are drawn with the
 * pointer; every edit posts the measurement (the JSON of `photogeom orient`) to
 * /api/photo/solve, one request in flight, the newest edit winning, and draws the answer:
 * vanishing points, horizon, residuals, read-out, the check overlay. Undo/redo keep
 * snapshots of the measurement. The script acts only on a page with #pgm-app.
 *
 * The tool is plain JavaScript in parts, no build step; the page loads them in the order
 * of their names (Dash serves assets sorted), this file first:
 *   photo.js          the state (window.pgPhoto), the constants, small helpers, the start;
 *   photo_api.js      talking to the server: the live solve, the read-out, files, photos;
 *   photo_draw.js     drawing the measurement and the answer over the photo;
 *   photo_model.js    the measurement document, the selection, edits and undo/redo;
 *   photo_page.js     the page's HTML, the settings, the wiring of the controls;
 *   photo_pointer.js  the pointer and the keys: hit testing, drawing, dragging, panning;
 *   photo_view.js     the view (zoom, pan, fit) and the loupe.
 * Each part adds its functions to window.pgPhotoTool (T) with T.add; a part calls another
 * part's function as T.name(...), so the order of loading does not matter past this file,
 * and the tool starts when every part is there.
 */
(function () {
  "use strict";

  var PARTS = ["api", "draw", "model", "page", "pointer", "view"];
  var SETTLE_MS = 600;     // the rectified plane is asked for this long after the last edit

  var P = {
    root: null, photo: null, image: null, examples: [],
    axisLines: { x: [], y: [], z: [] }, rects: [], extra: {},
    settings: { sigma: 0.5, focal: null, ppMode: "centre", pp: null, distance: null },
    tool: "x", plane: "xy", overlay: true, sel: null, pending: [], pendingSides: [],
    view: null, drag: null, pan: null, space: false, gesture: null,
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
  function centre() { return [(P.photo.size[0] - 1) / 2, (P.photo.size[1] - 1) / 2]; }
  function live() { return P.root && document.body.contains(P.root); }

  var T = {
    AXES: ["x", "y", "z"],
    COLOURS: { x: "#e0302b", y: "#2ca02c", z: "#1f6fe0" },
    PLANES: { xy: ["x", "y"], xz: ["x", "z"], yz: ["y", "z"] },
    HIT_PX: 9,          // a handle within this many screen pixels is grabbed
    BODY_PX: 6,         // a segment's body within this many screen pixels is selected
    MIN_SEGMENT_PX: 4,  // a shorter drag is a click, not a segment
    LOUPE_PX: 180,      // the loupe's side (CSS pixels)
    LOUPE_ZOOM: 4,      // the loupe magnifies the shown photo this many times
    HISTORY: 500,       // undo steps kept
    el: el, round: round, copy: copy, esc: esc, isNumber: isNumber, centre: centre, live: live,
    parts: {},
    add: function (part, functions) {
      Object.keys(functions).forEach(function (name) { T[name] = functions[name]; });
      T.parts[part] = true;
    }
  };
  window.pgPhotoTool = T;

  function current() {
    var root = el("pgm-app");
    var ready = PARTS.every(function (part) { return T.parts[part]; });
    if (ready && root && root !== P.root) { T.init(root); }
  }

  window.setInterval(current, 200);
  document.addEventListener("DOMContentLoaded", current);
})();
