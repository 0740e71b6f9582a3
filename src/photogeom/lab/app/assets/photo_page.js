/* photogeom lab, the photo tool (/photo), the page: its HTML, the settings, the wiring of
 * the controls, the start on #pgm-app.
 * One part of the tool that photo.js starts (window.pgPhotoTool, T). */
(function (P, T) {
  "use strict";

  var el = T.el, round = T.round, copy = T.copy, esc = T.esc, isNumber = T.isNumber;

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
      T.message(err.message + "; the previous value is kept.", "error");
      showSettings();
      return;
    }
    if (JSON.stringify(s) !== JSON.stringify(P.settings)) { T.edit(function () { P.settings = s; }); }
    showSettings();
  }

  function setPlane(plane) {
    P.plane = plane;
    var rect = T.rectOfSelection();
    if (rect !== null && P.rects[rect].plane !== plane) {
      T.edit(function () { P.rects[rect].plane = plane; });
    }
    T.draw();  // the sides being drawn take the plane's colours
  }

  /* ---------- building the page ---------- */
  var HTML = [
    '<div class="pgm-work">',
    ' <div class="pgm-toolbar">',
    '  <span class="pgm-tools">Draw:',
    '   <button type="button" class="pgm-tool pgm-on" data-tool="x" title="key 1">1 · X lines</button>',
    '   <button type="button" class="pgm-tool" data-tool="y" title="key 2">2 · Y lines</button>',
    '   <button type="button" class="pgm-tool" data-tool="z" title="key 3">3 · Z lines</button>',
    '   <button type="button" class="pgm-tool" data-tool="rect" title="key R: click its four corners">R · rectangle</button>',
    '   <button type="button" class="pgm-tool" data-tool="sides" title="key S: drag along its four sides">S · rectangle by sides</button>',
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
    "  rectangle (click its corners P1..P4 in order), <kbd>S</kbd> rectangle by its sides (drag along",
    "  P1P2, P2P3, P3P4, P4P1: the corners are where they meet), drag an end or corner to move it,",
    "  <kbd>←</kbd><kbd>→</kbd><kbd>↑</kbd><kbd>↓</kbd> nudge 0.1 px (<kbd>Shift</kbd> 1 px),",
    "  <kbd>Delete</kbd> remove, <kbd>Ctrl</kbd>+<kbd>Z</kbd> undo, <kbd>Ctrl</kbd>+<kbd>Shift</kbd>+<kbd>Z</kbd>",
    "  or <kbd>Ctrl</kbd>+<kbd>Y</kbd> redo, wheel zoom, middle drag or <kbd>Space</kbd>+drag pan,",
    "  <kbd>F</kbd> fit, <kbd>O</kbd> overlay, <kbd>Esc</kbd> cancel; touch: one finger draws, two pinch",
    "  to zoom and pan.</p>",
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
    ' <p class="pgm-note">or drop a photo or a measurement (.json) onto the page</p>',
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
    var s = T.svg();
    s.addEventListener("pointerdown", T.down);
    s.addEventListener("pointermove", T.pointerMove);
    s.addEventListener("pointerup", T.up);
    s.addEventListener("pointercancel", T.up);
    s.addEventListener("wheel", T.wheel, { passive: false });
    s.addEventListener("contextmenu", function (e) { e.preventDefault(); });
    P.root.addEventListener("click", function (e) {
      var t = e.target.closest("button");
      if (!t) { return; }
      if (t.classList.contains("pgm-tool")) { T.setTool(t.getAttribute("data-tool")); }
      else if (t.classList.contains("pgm-export")) { T.exportFile(t.getAttribute("data-fmt")); }
      else if (t.classList.contains("pgm-example")) { T.chooseExample(t.getAttribute("data-key")); }
      else if (t.id === "pgm-undo") { T.undo(true); }
      else if (t.id === "pgm-redo") { T.undo(false); }
      else if (t.id === "pgm-delete") { T.remove(); }
      else if (t.id === "pgm-clear") { T.clear(); }
      else if (t.id === "pgm-fit") { T.fit(); }
      else if (t.id === "pgm-save") { T.save(); }
      t.blur();
    });
    T.wireDrop(P.root);
    P.root.addEventListener("change", function (e) {
      var t = e.target;
      if (t.id === "pgm-overlay") { P.overlay = t.checked; T.draw(); }
      else if (t.id === "pgm-plane") { setPlane(t.value); t.blur(); }
      else if (t.id === "pgm-upload" && t.files.length) { T.upload(t.files[0]); t.value = ""; }
      else if (t.id === "pgm-load" && t.files.length) { T.load(t.files[0]); t.value = ""; }
      else if (t.name === "pgm-pp" || /^pgm-(sigma|focal|focal-known|pp|distance)$/.test(t.id)) {
        if (t.id === "pgm-focal-known" && t.checked && !el("pgm-focal").value) {
          el("pgm-focal").value = P.result && P.result.camera && isNumber(P.result.camera.focal_length) ?
            round(P.result.camera.focal_length, 1) : 1000;
        }
        readSettings();
      }
    });
  }

  function init(root) {
    P.root = root;
    root.innerHTML = HTML;
    root.setAttribute("data-ready", "1");
    wire();
    fetch("/api/photo/examples").then(function (r) {
      if (!r.ok) { return T.refusal(r).then(function (t) { throw new Error(t); }); }
      return r.json();
    }).then(function (list) {
      P.examples = list;
      el("pgm-examples").innerHTML = list.map(function (e, i) {
        return '<button type="button" class="pgm-example" data-key="' + esc(e.key) + '">' +
          esc(e.name) + (i === 0 ? " (default)" : "") + "</button>";
      }).join(" ");
      if (list.length) { T.setPhoto(list[0], list[0].measurement); }
    }).catch(function (err) { T.message("The example photos could not be read: " + err.message, "error"); });
  }

  T.add("page", {
    showSettings: showSettings,
    readNumber: readNumber,
    readSettings: readSettings,
    setPlane: setPlane,
    HTML: HTML,
    wire: wire,
    init: init
  });
})(window.pgPhoto, window.pgPhotoTool);
