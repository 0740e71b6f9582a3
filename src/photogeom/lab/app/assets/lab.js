/* photogeom lab: the keyboard macros, the +/- buttons, play, save / export, URL state.
 *
 * The lean redraw path (docs/app.md, "How it works"): frames come from
 * /api/frame/<sheet>, ahead of the drawing: while frame n is drawn, frame n + 1 is asked
 * for (server and browser are separate processes; FRAMES_AHEAD), never more; a frame
 * is drawn once the browser has painted the last one. While Q (or a +/-
 * button) is held, every frame asked for adds one increment to the selected parameter,
 * so the motion runs as fast as the pictures can be drawn and never queues up.
 *
 * A frame is drawn by Plotly.react, or, when its layout and trace structure are the last
 * frame's (redraw below) but for the axes' ranges, by Plotly.animate on the traces that
 * changed only (or Plotly.update of them when an axis range moved), with the
 * defaults of coordinates-only changes handed to Plotly directly and changed bold panel
 * titles written in place. tests/test_browser_lab.py checks that what these leave is
 * what a fresh plot of the same frame draws.
 *
 * Q adds the increment, Shift+Q subtracts it (held: repeated); W multiplies the increment
 * by 10, Shift+W divides it, never outside INCREMENT_LIMITS (Grabmaier (ITC), "Movie
 * like motion"). For driving the lab by the keyboard alone (his "macros to select
 * parameters without seeing them"): A / Shift+A (or the down / up arrow) select the
 * next / previous parameter, S / Shift+S the first parameter of the next / previous
 * group, R resets the selected parameter to its default, P starts and stops play, V
 * turns the presenter view (_view=present: controls hidden, pictures and read-outs
 * large) on and off. Keys act when the focus is not in a text field (layout.KEYS lists
 * them for the help line; docs/classroom.md).
 *
 * window.pgLab exposes the state and counters for the tests and the benchmark.
 */
(function () {
  "use strict";

  var INC_LIMITS = [0.001, 1000];
  var URL_EVERY_MS = 300;
  /* A press is one step; held longer than this, the key repeats (like a keyboard's
   * auto-repeat, but at the pace of the redraws). */
  var REPEAT_DELAY_MS = 200;
  /* Frames asked for and not yet drawn, at most: while frame n is drawn, n + 1 is on its
   * way. window.pgLab.depth = 2 asks for n + 2 too (the benchmark's peer): a round trip
   * longer than a display frame would still leave a frame ready at every paint, but on
   * two shared cores it measured slower on most sheets (the server's compute of n + 2
   * competes with the drawing of n). */
  var FRAMES_AHEAD = 1;
  /* After frames drawn without Plotly (drawDirect), idle this long: Plotly draws the last
   * one again from its data (S.syncAfter). */
  var SYNC_AFTER_MS = 150;
  /* Plotly clips lines farther off screen than this many plot widths: not drawn directly. */
  var FAR_SCREENS = 20;

  var S = {
    root: null, rootKey: "", sheet: "", spec: null, params: {}, order: [],
    values: {}, good: {}, inc: {}, selected: "",
    hold: 0, holdStart: 0, holdSteps: 0, holdTimer: null, repeatDelay: REPEAT_DELAY_MS,
    play: null, inflight: false, fetching: false, ready: null, drawing: false, pending: [],
    depth: FRAMES_AHEAD,
    unpainted: false, dirty: false, gen: 0, ahead: 0, dropped: 0,
    drawnKey: null, drawnData: null, drawnArray: null, drawnTexts: [], drawnPlaces: [], drawnRanges: {},
    imagesMoved: 0, imagesDirect: 0, rangesMoved: 0, rangesDirect: 0, reacts: 0,
    direct: true, directs: 0, directMiss: "", misses: {}, syncs: 0, syncAfter: SYNC_AFTER_MS,
    unsynced: null, syncTimer: null, spares: {},
    redrawn: 0,
    fastDefaults: true, skipped: false, view: "", presentHeight: 0, resizeNext: false,
    urlTimer: null, keyMark: null,
    frames: 0, latencies: [], drawTimes: [], fetchTimes: [], errors: 0, lastError: ""
  };
  window.pgLab = S;

  function fmt(v) {
    if (typeof v === "boolean") { return v ? "true" : "false"; }
    if (typeof v === "number") {
      var t = Number(v.toPrecision(12)).toString();
      return t === "-0" ? "0" : t;
    }
    return String(v);
  }

  function roundSig(v) { return Number(v.toPrecision(12)); }

  function el(id) { return document.getElementById(id); }

  function setProps(id, props) {
    var dc = window.dash_clientside;
    if (dc && dc.set_props && el(id)) {
      try { dc.set_props(id, props); } catch (e) { /* component gone: ignore */ }
    }
  }

  /* ---------- state from the page ---------- */

  function init(root) {
    S.root = root;
    S.spec = JSON.parse(root.getAttribute("data-spec"));
    var st = JSON.parse(root.getAttribute("data-state"));
    S.sheet = S.spec.name;
    S.params = {}; S.order = [];
    S.spec.parameters.forEach(function (p) { S.params[p.name] = p; S.order.push(p.name); });
    S.values = Object.assign({}, st.values);
    S.good = Object.assign({}, st.values);
    S.inc = {};
    S.order.forEach(function (n) {
      S.inc[n] = (st.increments && st.increments[n] !== undefined) ? st.increments[n]
        : (S.params[n].increment === null ? 1 : S.params[n].increment);
    });
    S.selected = st.selected || S.order[0] || "";
    S.hold = 0; stopPlay(); S.dirty = false; S.gen += 1;
    clearTimeout(S.syncTimer); S.syncTimer = null;
    S.drawing = S.unpainted = false; S.pending = []; pipeline();
    S.drawnKey = S.drawnData = S.drawnArray = S.unsynced = null;
    var asked = new URLSearchParams(window.location.search).get("_view");
    S.view = st.view === "present" || asked === "present" ? "present" : "";
    showView();
    showSelection();
    writeURL(true);
    /* the page's figure is drawn for the controls' view: draw the presenter's now */
    if (S.view) { S.dirty = true; pump(); }
  }

  function current() {
    /* React may reuse the #pg-root element for a new page: compare its contents too. */
    var root = el("pg-root");
    if (root) {
      var key = root.getAttribute("data-sheet") + "|" + root.getAttribute("data-state");
      if (root !== S.root || key !== S.rootKey) { S.rootKey = key; init(root); }
    }
    return S.root && document.body.contains(S.root);
  }

  function graphDiv() {
    var g = el("pg-graph");
    return g ? g.querySelector(".js-plotly-plot") : null;
  }

  /* ---------- showing values, selection, messages ---------- */

  function showValue(name) {
    var p = S.params[name], v = S.values[name], node = el("pg-v-" + name);
    if (name === S.selected) { showPresenter(); }
    if (!node) { return; }
    if (p.kind === "float" || p.kind === "int") {
      if (document.activeElement !== node) { node.value = fmt(v); }
    } else if (p.kind === "choice") {
      node.querySelectorAll("input").forEach(function (i) { i.checked = i.value === v; });
    } else {
      node.querySelectorAll("input").forEach(function (i) { i.checked = !!v; });
    }
  }

  function syncDash(name) {
    var p = S.params[name], v = S.values[name];
    if (p.kind === "float" || p.kind === "int") { setProps("pg-v-" + name, {value: fmt(v)}); }
    else if (p.kind === "choice") { setProps("pg-v-" + name, {value: v}); }
    else { setProps("pg-v-" + name, {value: v ? ["on"] : []}); }
  }

  function showSelection() {
    if (!S.root) { return; }
    S.root.querySelectorAll(".pg-param").forEach(function (row) {
      row.classList.toggle("pg-selected", row.getAttribute("data-name") === S.selected);
    });
    var p = S.params[S.selected];
    var nameNode = el("pg-sel-name"), incNode = el("pg-sel-inc");
    if (nameNode) { nameNode.textContent = p ? p.label + (p.unit ? " [" + p.unit + "]" : "") : "–"; }
    if (incNode) { incNode.textContent = p && isNumeric(p) ? fmt(S.inc[S.selected]) : "next choice"; }
    S.order.forEach(function (n) {
      var node = el("pg-inc-" + n);
      if (node && isNumeric(S.params[n])) { node.textContent = "step " + fmt(S.inc[n]); }
    });
    var play = el("pg-play");
    if (play) { play.textContent = S.play ? "■ stop" : "▶ play"; }
    showPresenter();
  }

  /* The presenter's bar: the selected parameter, its value and step, large. */
  function showPresenter() {
    var p = S.params[S.selected], name = el("pg-present-name");
    if (!name || !p) { return; }
    var value = S.values[p.name], text;
    if (isNumeric(p)) { text = fmt(value) + (p.unit ? " " + p.unit : ""); }
    else if (p.kind === "bool") { text = value ? "on" : "off"; }
    else { text = String(value); }
    name.textContent = p.label;
    el("pg-present-value").textContent = "= " + text;
    el("pg-present-step").textContent = isNumeric(p) ? "step " + fmt(S.inc[p.name]) : "Q: next";
  }

  /* ---------- the presenter view ---------- */

  var PRESENT_SCALE = 1.6;  /* fonts of the pictures in the presenter view, x normal */

  function showView() {
    var present = S.view === "present";
    if (S.root) { S.root.classList.toggle("pg-present", present); }
    document.body.classList.toggle("pg-presenting", present);
    /* the picture fills the screen below the bar (at least its normal height) */
    S.presentHeight = Math.max(400, window.innerHeight - 110);
  }

  function setView(view) {
    if (view === S.view) { return; }
    S.view = view;
    showView();
    writeURL(true);
    S.drawnKey = null;  /* another layout: the next frame goes through Plotly.react */
    S.resizeNext = true;
    S.dirty = true;
    pump();
  }

  function scaled(font, size) {
    return Object.assign({}, font, {size: Math.round(((font && font.size) || size) * PRESENT_SCALE)});
  }

  /* The frame's layout for the presenter view: every font PRESENT_SCALE times larger,
   * margins to match, the figure higher, fewer ticks; with several rows
   * of panels the panels' tops and titles move down (the larger tick labels and axis
   * titles of the row above need the room). */
  function presentLayout(layout) {
    var out = Object.assign({}, layout), m = layout.margin || {};
    out.font = scaled(layout.font, 12);
    out.margin = {l: Math.round((m.l || 50) * PRESENT_SCALE), r: m.r || 20,
                  t: Math.round((m.t || 36) * PRESENT_SCALE), b: Math.round((m.b || 40) * PRESENT_SCALE)};
    /* higher, up to the screen's height: a row of wide panels gains little from more */
    out.height = Math.round(Math.max(layout.height || 0,
                                     Math.min(S.presentHeight, PRESENT_SCALE * (layout.height || 0))));
    var rows = Object.keys(layout).some(function (k) {
      return /^yaxis/.test(k) && layout[k] && layout[k].domain && layout[k].domain[1] < 0.99;
    });
    var drop = rows ? 50 / (out.height - out.margin.t - out.margin.b) : 0;  /* 50 px */
    if (Array.isArray(layout.annotations)) {
      out.annotations = layout.annotations.map(function (a) {
        var b = Object.assign({}, a, {font: scaled(a.font, 12)});
        if (drop && a.yref === "paper" && a.yanchor === "bottom") { b.y = a.y - drop; }
        return b;
      });
    }
    Object.keys(layout).forEach(function (k) {
      if (!AXIS.test(k) || !layout[k]) { return; }
      var ax = out[k] = Object.assign({}, layout[k]);
      if (ax.title) { ax.title = Object.assign({}, ax.title, {font: scaled(ax.title.font, 12)}); }
      ax.tickfont = scaled(ax.tickfont, 12);
      ax.nticks = 6;
      if (drop && k[0] === "y" && Array.isArray(ax.domain)) {
        ax.domain = [ax.domain[0], Math.max(ax.domain[0] + drop, ax.domain[1] - drop)];
      }
    });
    return out;
  }
  /* Text traces (labels in the pictures) PRESENT_SCALE times larger too. */
  function presentData(data) {
    return data.map(function (t) {
      if (!t.textfont || t.textfont.size === undefined) { return t; }
      var size = t.textfont.size;
      var big = Array.isArray(size) ? size.map(function (v) { return Math.round(v * PRESENT_SCALE); })
        : Math.round(size * PRESENT_SCALE);
      return Object.assign({}, t, {textfont: Object.assign({}, t.textfont, {size: big})});
    });
  }

  function message(text) {
    var m = el("pg-message");
    if (!m) { return; }
    m.textContent = text || "";
    m.classList.toggle("pg-visible", !!text);
  }

  function isNumeric(p) { return p.kind === "float" || p.kind === "int"; }

  /* ---------- changing values ---------- */

  function clampWrap(p, v) {
    var lo = p.minimum === null ? -Infinity : p.minimum, hi = p.maximum === null ? Infinity : p.maximum;
    if (p.wrap && isFinite(lo) && isFinite(hi)) {
      var span = hi - lo;
      v = lo + (((v - lo) % span) + span) % span;
    } else {
      v = Math.min(Math.max(v, lo), hi);
    }
    if (p.kind === "int") { v = Math.round(v); }
    return roundSig(v);
  }

  function setValue(name, v) {
    if (S.values[name] === v) { return false; }
    S.values[name] = v;
    showValue(name);
    S.dirty = true;
    return true;
  }

  function step(direction) {
    var name = S.selected, p = S.params[name];
    if (!p) { return false; }
    if (isNumeric(p)) {
      return setValue(name, clampWrap(p, S.values[name] + direction * S.inc[name]));
    }
    S.hold = 0;  /* choices and switches move one step a press, not 30 a second */
    if (p.kind === "choice") {
      var i = p.choices.indexOf(S.values[name]), n = p.choices.length;
      return setValue(name, p.choices[(i + direction + n) % n]);
    }
    return setValue(name, !S.values[name]);
  }

  function scaleIncrement(factor) {
    var name = S.selected, p = S.params[name];
    if (!p || !isNumeric(p)) { return; }
    var next = roundSig(S.inc[name] * factor);
    var lo = p.kind === "int" ? Math.max(1, INC_LIMITS[0]) : INC_LIMITS[0];
    if (next < lo - 1e-12 || next > INC_LIMITS[1] + 1e-9) {
      message("The step of " + p.label + " stays " + fmt(S.inc[name]) +
        ": steps stay within " + fmt(lo) + " to " + fmt(INC_LIMITS[1]) + ".");
      return;
    }
    S.inc[name] = next;
    showSelection();
    writeURL(false);
  }

  function select(name) {
    if (!S.params[name] || name === S.selected) { return; }
    stopPlay();
    S.selected = name;
    showSelection();
    writeURL(false);
  }

  /* ---------- keyboard-only driving ---------- */

  function groupOf(name) { return S.params[name].group || "Parameters"; }

  function reveal() {
    var row = el("pg-param-" + S.selected);
    if (row && row.scrollIntoView) { row.scrollIntoView({block: "nearest"}); }
  }

  /* The next (+1) or previous (-1) parameter, round the end of the list. */
  function selectNext(direction) {
    var n = S.order.length, i = S.order.indexOf(S.selected);
    if (!n) { return; }
    select(S.order[i < 0 ? 0 : ((i + direction) % n + n) % n]);
    reveal();
  }

  /* The first parameter of the next (+1) or previous (-1) group, round the end. */
  function selectGroup(direction) {
    var groups = [], first = {};
    S.order.forEach(function (n) {
      var g = groupOf(n);
      if (first[g] === undefined) { first[g] = n; groups.push(g); }
    });
    if (!groups.length) { return; }
    var i = S.params[S.selected] ? groups.indexOf(groupOf(S.selected)) : -1;
    var k = groups.length;
    select(first[groups[i < 0 ? 0 : ((i + direction) % k + k) % k]]);
    reveal();
  }

  function resetSelected() {
    var p = S.params[S.selected];
    if (!p) { return; }
    S.hold = 0;
    stopPlay();
    if (setValue(p.name, p.default)) { pump(); }
  }

  function togglePlay() {
    if (S.play) { stopPlay(); } else { S.hold = 0; startPlay(); }
  }

  /* ---------- play: sweep the selected parameter back and forth ---------- */

  function startPlay() {
    var p = S.params[S.selected];
    if (!p || !isNumeric(p)) { message("Play sweeps a numeric parameter: select one first."); return; }
    var v = S.values[p.name], inc = S.inc[p.name];
    var lo = p.minimum === null ? v - 25 * inc : p.minimum, hi = p.maximum === null ? v + 25 * inc : p.maximum;
    if (p.minimum !== null && p.maximum === null) { hi = Math.max(v, lo) + 50 * inc; }
    if (p.maximum !== null && p.minimum === null) { lo = Math.min(v, hi) - 50 * inc; }
    var stride = Math.max(inc, (hi - lo) / 150);
    if (p.kind === "int") { stride = Math.max(1, Math.round(stride)); }
    S.play = {name: p.name, lo: lo, hi: hi, stride: stride, dir: 1};
    showSelection();
    pump();
  }

  function stopPlay() {
    if (S.play) { S.play = null; showSelection(); writeURL(true); }
  }

  function playStep() {
    var P = S.play, p = S.params[P.name];
    var v = S.values[P.name] + P.dir * P.stride;
    if (v >= P.hi) { v = P.hi; P.dir = -1; }
    if (v <= P.lo) { v = P.lo; P.dir = 1; }
    setValue(P.name, clampWrap(p, v));
  }

  function query(values, withUiState) {
    var parts = [];
    S.order.forEach(function (n) {
      parts.push(encodeURIComponent(n) + "=" + encodeURIComponent(fmt(values[n])));
    });
    if (withUiState) {
      if (S.selected) { parts.push("_sel=" + encodeURIComponent(S.selected)); }
      S.order.forEach(function (n) {
        if (isNumeric(S.params[n]) && S.inc[n] !== S.params[n].increment) {
          parts.push("_inc." + encodeURIComponent(n) + "=" + encodeURIComponent(fmt(S.inc[n])));
        }
      });
      if (S.view) { parts.push("_view=" + encodeURIComponent(S.view)); }
    }
    return parts.join("&");
  }

  function writeURL(now) {
    if (!S.sheet) { return; }
    var doIt = function () {
      S.urlTimer = null;
      var url = "/" + S.sheet + "?" + query(S.good, true);
      if (window.location.pathname + window.location.search !== url) {
        window.history.replaceState(window.history.state, "", url);
      }
    };
    if (now) { if (S.urlTimer) { clearTimeout(S.urlTimer); } doIt(); return; }
    if (!S.urlTimer) { S.urlTimer = setTimeout(doIt, URL_EVERY_MS); }
  }

  /* Start a hold. A press always moves at least one step: with a request out the step
   * is taken now, and the frame that request brings (of the old values) is dropped. */
  function press(direction) {
    S.hold = direction;
    S.holdStart = S.keyMark = performance.now();
    S.holdSteps = 0;
    if (S.pending.length) { step(direction); S.holdSteps = 1; }
    pump();
  }

  function busy() { return S.hold !== 0 || S.play !== null; }

  /* A frame whose layout and trace structure equal the last frame's only moves the
   * traces: Plotly.animate without redraw skips the axes, titles and images (about 40 %
   * of a Plotly.react on the multi-panel sheets), and it is given only the traces that
   * changed, so a panel whose data stay the same is not drawn again (Plotly styles every
   * NaN-separated part of a line as its own SVG path: a DTM grid is 82 of them). Anything
   * else goes through react. */
  function traceShape(t) {
    return [t.type, t.mode, t.xaxis, t.yaxis, t.fill || "", Object.keys(t).join(","),
            Object.keys(t.marker || {}).join(","), Object.keys(t.line || {}).join(","),
            Object.keys(t.textfont || {}).join(",")].join("|");
  }
  /* Equal plain JSON values (a frame's traces): a loop over the arrays, cheap beside a
   * redraw. */
  function same(a, b) {
    if (a === b) { return true; }
    if (typeof a !== "object" || typeof b !== "object" || a === null || b === null) {
      return false;
    }
    var i;
    if (Array.isArray(a)) {
      if (!Array.isArray(b) || a.length !== b.length) { return false; }
      for (i = 0; i < a.length; i++) {
        if (a[i] !== b[i] && !same(a[i], b[i])) { return false; }
      }
      return true;
    }
    if (Array.isArray(b)) { return false; }
    var keys = Object.keys(a);
    if (keys.length !== Object.keys(b).length) { return false; }
    for (i = 0; i < keys.length; i++) {
      if (!Object.prototype.hasOwnProperty.call(b, keys[i]) || !same(a[keys[i]], b[keys[i]])) {
        return false;
      }
    }
    return true;
  }
  /* The traces to move: in every panel (pair of axes) those from its first to its last
   * trace that differs from the last frame's, or its smallest trace when none differs.
   * A transition removes the layers of a panel it gets no trace for, and it puts the
   * traces it gets next to each other (d3's order()), so a trace in between would be
   * painted in another order. All traces when one is not a scatter. */
  function changedTraces(data, last) {
    var first = {}, end = {}, spare = {}, any = false, k;
    var size = function (t) { return (t.x ? t.x.length : 0) + (t.y ? t.y.length : 0); };
    var panels = data.map(function (t) { return (t.xaxis || "x") + "/" + (t.yaxis || "y"); });
    for (k = 0; k < data.length; k++) {
      var t = data[k], p = panels[k];
      if (t.type !== "scatter") { return data.map(function (_, n) { return n; }); }
      if (!same(t, last[k])) {
        any = true;
        if (first[p] === undefined) { first[p] = k; }
        end[p] = k;
      }
      if (spare[p] === undefined || size(t) < size(data[spare[p]])) { spare[p] = k; }
    }
    if (!any) { return []; }
    var idx = [];
    for (k = 0; k < data.length; k++) {
      var q = panels[k];
      if (first[q] === undefined ? spare[q] === k : first[q] <= k && k <= end[q]) { idx.push(k); }
    }
    return idx;
  }

  /* The attributes a frame may change without Plotly working out the trace's defaults
   * again: its coordinates and hover texts, which supplyDefaults takes over by reference
   * (and the number of points from them). */
  var MOVING = {x: true, y: true, hovertext: true};
  function movedOnly(t, old) {
    var keys = Object.keys(t);
    for (var i = 0; i < keys.length; i++) {
      if (!MOVING[keys[i]] && !same(t[keys[i]], old[keys[i]])) { return false; }
    }
    return true;
  }
  /* A label beside its point may change side while a key is held (the orbit's time
   * label finds the clearest place): on a trace of labels alone (mode "text", no
   * markers) plotly.js 4.1.1 draws "middle left", "middle center" and "middle right"
   * (drawing.textPointStyle: the textpoint's shift is the marker's radius times the
   * side, zero without markers, and its height is the vertical part's) as the same
   * text but for its text-anchor: end, middle, start. Such a change, the vertical parts
   * kept, is drawn directly (labelWrites); test_browser_direct checks it against Plotly. */
  var SIDE = /^(top|middle|bottom) (left|center|right)$/;
  var ANCHOR = {left: "end", center: "middle", right: "start"};
  function sidesOf(t) {
    var n = Array.isArray(t.x) ? t.x.length : 0, tp = t.textposition, out = [];
    for (var i = 0; i < n; i++) {
      var m = SIDE.exec(Array.isArray(tp) ? tp[i] : tp);
      if (!m) { return null; }
      out.push(m);
    }
    return out;
  }
  /* Its texts may change too (the orbit's time label while time is held) when each is
   * plain text, one line without markup, which Plotly draws as the text node's content
   * (and its data-unformatted attribute), no tspans (labelWrites checks the drawn one).
   * labelWrites writes plain texts wherever the drawn ones differ (after a range move
   * Plotly has drawn its own, older ones from calcdata); other texts are unchanged. */
  var PLAIN = /^[^<>&$\n]*$/;
  function plainTexts(t) {
    var n = Array.isArray(t.x) ? t.x.length : 0;
    if (!Array.isArray(t.text) || t.text.length !== n) { return null; }
    for (var i = 0; i < n; i++) {
      if (typeof t.text[i] !== "string" || !t.text[i] || !PLAIN.test(t.text[i])) { return null; }
    }
    return t.text;
  }
  function sidesOnly(t, old) {
    if (t.mode !== "text" || old.mode !== "text") { return false; }
    if (!same(t.text, old.text) && (!plainTexts(t) || !plainTexts(old))) { return false; }
    if (!same(t.textposition, old.textposition)) {
      var now = sidesOf(t), was = sidesOf(old);
      if (!now || !was || now.length !== was.length) { return false; }
      for (var i = 0; i < now.length; i++) { if (now[i][1] !== was[i][1]) { return false; } }
    }
    var rest = Object.assign({}, t, {textposition: old.textposition, text: old.text});
    return movedOnly(rest, old);
  }
  function sides(t) {
    var m = t.mode === "text" ? sidesOf(t) : null;
    return m && m.map(function (s) { return ANCHOR[s[2]]; });
  }
  /* Plotly.animate runs supplyDefaults on the whole figure (a third of a frame on the
   * multi-panel sheets), although nothing but coordinates changed: hand the new arrays
   * to the traces' defaults directly and let the transition skip that step. Only when
   * the defaults hold exactly the arrays drawn last; otherwise false (the full path). */
  function skipDefaults(gd, idx, changed, last) {
    var full = gd._fullData, layout = gd._fullLayout;
    if (!S.fastDefaults || !Array.isArray(full) || !layout || full.length !== last.length) {
      return false;
    }
    for (var i = 0; i < idx.length; i++) {
      var f = full[idx[i]], t = changed[i], old = last[idx[i]];
      if (!f || f.index !== idx[i] || f.type !== "scatter" || f.x !== old.x || f.y !== old.y ||
          !Array.isArray(t.x) || !Array.isArray(t.y) || !movedOnly(t, old)) {
        return false;
      }
    }
    idx.forEach(function (k, n) {
      var f = full[k], t = changed[n];
      f.x = t.x; f.y = t.y;
      if (t.hovertext !== undefined) { f.hovertext = t.hovertext; }
      f._length = Math.min(t.x.length, t.y.length);
    });
    layout._skipDefaults = true;  /* read and cleared by the next supplyDefaults */
    return true;
  }
  /* The layout as a key without the annotations' texts, without where the images lie
   * and what they show and without the axes' ranges, and those texts, places and
   * ranges: panel titles that show a value change from frame to frame while nothing
   * else in the layout does, and so do the images of moving marker clouds and the
   * ranges of panels that follow a moving object (see move). */
  var AXIS = /^[xy]axis[0-9]*$/;
  var IMAGE_PLACE = ["source", "x", "y", "sizex", "sizey"];
  function layoutKey(layout) {
    var texts = [], copy = Object.assign({}, layout), places = [], ranges = {};
    if (Array.isArray(layout.annotations)) {
      copy.annotations = layout.annotations.map(function (a) {
        texts.push(a.text);
        var b = Object.assign({}, a);
        delete b.text;
        return b;
      });
    }
    /* where the images lie and what they show (a cloud's PNG data URI: tens of kB) are
     * compared one by one, not written into the key */
    if (Array.isArray(layout.images)) {
      copy.images = layout.images.map(function (a) {
        var b = Object.assign({}, a);
        IMAGE_PLACE.forEach(function (name) { places.push(b[name]); delete b[name]; });
        return b;
      });
    }
    /* fixed ranges (autorange false) only: an autoranged axis is Plotly's to move */
    Object.keys(layout).forEach(function (k) {
      var ax = layout[k];
      if (AXIS.test(k) && ax && ax.autorange === false && Array.isArray(ax.range) &&
          ax.range.length === 2) {
        ranges[k] = ax.range;
        copy[k] = Object.assign({}, ax);
        delete copy[k].range;
      }
    });
    return {key: JSON.stringify(copy), texts: texts, places: places, ranges: ranges};
  }
  /* The axes whose range is not the drawn one, as Plotly.update's layout update
   * ({"xaxis3.range": [a, b]}), or null. */
  function movedRanges(ranges) {
    var update = null;
    Object.keys(ranges).forEach(function (k) {
      var r = ranges[k], was = S.drawnRanges[k];
      if (!was || r[0] !== was[0] || r[1] !== was[1]) {
        update = update || {};
        update[k + ".range"] = r.slice();
      }
    });
    return update;
  }
  function samePlaces(a, b) {
    if (!b || a.length !== b.length) { return false; }
    for (var i = 0; i < a.length; i++) { if (a[i] !== b[i]) { return false; } }
    return true;
  }
  /* Panel titles that show a value ("<b>Camera 1, c = 153.0 mm</b>") change while the
   * rest of the layout stays: write the new texts into the drawn titles and into the
   * figure's layout, since Plotly.relayout of an annotation's text draws the whole
   * figure again (75-130 ms for three panels). False, changing nothing, unless every
   * changed text is plain bold text drawn as one tspan that holds the old text alone. */
  var BOLD = /^<b>([^<>&]*)<\/b>$/;
  function retitle(gd, texts) {
    var todo = [], i;
    for (i = 0; i < texts.length; i++) {
      if (texts[i] === S.drawnTexts[i]) { continue; }
      var now = BOLD.exec(texts[i] || ""), was = BOLD.exec(S.drawnTexts[i] || "");
      var node = gd.querySelector("g.annotation[data-index='" + i + "'] text.annotation-text");
      var span = node && node.children.length === 1 &&
        node.textContent === node.children[0].textContent ? node.children[0] : null;
      var ann = gd.layout.annotations, full = gd._fullLayout && gd._fullLayout.annotations;
      if (!now || !was || !span || span.nodeName !== "tspan" || span.children.length ||
          span.textContent !== was[1] ||
          !ann || !ann[i] || !full || !full[i]) {
        return false;
      }
      todo.push([i, node, span, now[1]]);
    }
    todo.forEach(function (t) {
      t[2].textContent = t[3];
      t[1].setAttribute("data-unformatted", texts[t[0]]);
      gd.layout.annotations[t[0]].text = texts[t[0]];
      gd._fullLayout.annotations[t[0]].text = texts[t[0]];
    });
    S.drawnTexts = texts;
    return true;
  }
  function redraw(gd, j) {
    if (S.view === "present") { j.layout = presentLayout(j.layout); j.data = presentData(j.data); }
    var lk = layoutKey(j.layout);
    var key = lk.key + "#" + j.data.map(traceShape).join(";");
    var last = S.drawnData;
    /* gd.data is the array given to our last react: nobody else redrew the graph since */
    if (key === S.drawnKey && last && gd.data === S.drawnArray &&
        gd.data.length === j.data.length && retitle(gd, lk.texts)) {
      if (drawDirect(gd, j, last, lk, !samePlaces(lk.places, S.drawnPlaces))) {
        return Promise.resolve();
      }
      return move(gd, j, last, lk);
    }
    S.reacts += 1;
    S.redrawn = j.data.length;
    return react(gd, j.data, j.layout, key, lk);
  }
  /* Plotly.react of a frame's data and layout (key and lk: its layoutKey and key). */
  function react(gd, data, layout, key, lk) {
    S.drawnKey = S.drawnData = S.drawnArray = null;
    S.unsynced = null;
    forgetSpares();
    return window.Plotly.react(gd, data, layout).then(function () {
      if (S.resizeNext) {
        /* the controls came or went: the graph's width changed, not the window's */
        S.resizeNext = false;
        return window.Plotly.Plots.resize(gd);
      }
    }).then(function () {
      S.drawnKey = key;
      S.drawnData = data.slice();
      S.drawnArray = gd.data;
      S.drawnTexts = lk.texts;
      S.drawnPlaces = lk.places;
      S.drawnRanges = lk.ranges;
    });
  }
  /* The fast path of redraw: the traces that changed moved by Plotly.animate, then the
   * images (a cloud that moved) by Plotly.update of the layout's images alone, which
   * draws the images and nothing else (and, unlike Plotly.relayout, no plotly_relayout
   * event, on which dcc.Graph would plot its own, stale, figure again). A frame whose
   * fixed axis ranges moved (a panel that follows a moving object) goes instead through
   * one Plotly.update of the changed traces and the ranges (restyle and relayout, no
   * layout diff, no margins; Plotly.animate of ranges steps through a transition whose
   * first step can draw NaN transforms). */
  function move(gd, j, last, lk) {
    var idx = changedTraces(j.data, last), images = !samePlaces(lk.places, S.drawnPlaces);
    var ranges = movedRanges(lk.ranges), key = S.drawnKey;
    S.redrawn = idx.length;
    var moved = Promise.resolve();
    var keep = function () {
      /* the traces not moved keep the arrays Plotly holds (equal to the new ones) */
      var now = {};
      idx.forEach(function (k) { now[k] = true; });
      S.drawnData = j.data.map(function (t, k) { return now[k] ? t : last[k]; });
    };
    if (ranges && scaleAnchored(j.layout, ranges) && !sameSpans(ranges)) {
      S.reacts += 1;
      S.rangesMoved += 1;
      S.redrawn = j.data.length;
      return react(gd, j.data, j.layout, key, lk);
    }
    if (ranges) {
      var quick = rangesDirect(gd, j, last, lk, ranges, images);
      if (quick) { return quick; }
      forgetSpares();
      return moveRanges(gd, j, lk, ranges, images, idx, keep);
    }
    forgetSpares();
    if (idx.length) {
      var changed = idx.map(function (k) { return j.data[k]; });
      var layout = gd._fullLayout;
      S.skipped = skipDefaults(gd, idx, changed, last);
      var done = function () { if (layout) { delete layout._skipDefaults; } };
      moved = window.Plotly.animate(gd, {data: changed, traces: idx}, {
        transition: {duration: 0}, frame: {duration: 0, redraw: false}, mode: "immediate"
      }).then(function () { done(); keep(); S.unsynced = null; },
              function (err) { done(); S.drawnKey = null; throw err; });
    }
    if (!images) { return moved; }
    return moved.then(function () {
      S.drawnKey = null;  /* until the images are drawn */
      return window.Plotly.update(gd, {}, {images: j.layout.images}).then(function () {
        S.drawnKey = key;
        S.drawnPlaces = lk.places;
        S.imagesMoved += 1;
      });
    });
  }
  /* One Plotly.update of the traces that changed and of the axis ranges that moved (and
   * the images, when they did). The traces drawn directly since Plotly last computed
   * them (S.unsynced) are given again too: the update draws every trace of its panels
   * from Plotly's calcdata, theirs would be old. */
  function moveRanges(gd, j, lk, ranges, images, idx, keep) {
    var key = S.drawnKey, stale = S.unsynced ? S.unsynced.traces : {}, last = S.drawnData;
    var all = idx.slice();
    Object.keys(stale).forEach(function (k) { if (all.indexOf(+k) < 0) { all.push(+k); } });
    S.drawnKey = null;  /* until the update is drawn */
    S.skipped = false;
    var update = restyleOf(all.map(function (k) { return j.data[k]; }),
                           all.map(function (k) { return last[k]; }));
    all.forEach(function (k, n) {
      if (!stale[k]) { return; }
      ["x", "y"].forEach(function (name) {
        if (!update[name]) { update[name] = all.map(function () { return undefined; }); }
        if (update[name][n] === undefined) { update[name][n] = j.data[k][name].slice(); }
      });
    });
    if (images) { ranges.images = j.layout.images; }
    return window.Plotly.update(gd, update, ranges, all).then(function () {
      idx.push.apply(idx, all.slice(idx.length));
      keep();
      S.unsynced = null;
      S.drawnRanges = lk.ranges;
      S.drawnKey = key;
      S.rangesMoved += 1;
      if (images) { S.drawnPlaces = lk.places; S.imagesMoved += 1; }
    });
  }
  /* Whether an axis whose range moved is tied to another by scaleanchor (equal aspect):
   * plotly.js 4.1.1 computes and draws the whole figure again for a range edit of an
   * axis in a constraint group (its relayout sets the calc flag when the full axis has a
   * _constraintGroup: test_plotly_internals), 30-46 ms on grid_transform against 13-17
   * for the same edit of free axes. A window that only shifts (every moved axis keeps
   * its span) keeps the domains that the constraint gave the axes: rangesDirect moves it
   * at the cost of free axes (unconstrained). Any other such frame goes through
   * Plotly.react (32-40 ms; Plotly.update of traces and ranges: 45-55). */
  function scaleAnchored(layout, ranges) {
    var tied = {};
    Object.keys(layout).forEach(function (k) {
      var ax = layout[k];
      if (AXIS.test(k) && ax && typeof ax.scaleanchor === "string" && ax.scaleanchor) {
        tied[k] = true;
        tied[ax.scaleanchor.charAt(0) + "axis" + ax.scaleanchor.slice(1)] = true;
      }
    });
    return Object.keys(ranges).some(function (k) { return tied[k.split(".")[0]]; });
  }
  /* Every moved axis keeps the span of its drawn range (a shift of the window). */
  function sameSpans(ranges) {
    return Object.keys(ranges).every(function (k) {
      var r = ranges[k], was = S.drawnRanges[k.split(".")[0]];
      var span = r[1] - r[0];
      return !!was && Math.abs(span - (was[1] - was[0])) <= 1e-9 * Math.abs(span);
    });
  }
  /* Plotly.update of the layout ranges, with the moved axes' constraint groups hidden
   * from the call (plotly.js reads them while it works out what the edit needs, in the
   * call itself), so that a shift of equal-aspect axes takes the path of free axes:
   * the axes drawn again and the traces from calcdata, the constraints still applied
   * (from _axisConstraintGroups) and giving the domains they gave. Only for shifts. */
  function updateRanges(gd, layout) {
    var L = gd._fullLayout, hidden = [];
    Object.keys(layout).forEach(function (k) {
      var ax = AXIS.test(k.split(".")[0]) ? L[k.split(".")[0]] : null;
      if (ax && ax._constraintGroup) { hidden.push([ax, ax._constraintGroup]); ax._constraintGroup = null; }
    });
    try {
      return window.Plotly.update(gd, {}, layout);
    } finally {
      hidden.forEach(function (h) { h[0]._constraintGroup = h[1]; });
    }
  }
  /* A range move drawn at the cost of the axes: Plotly.update of the ranges alone (and
   * the images, when they moved), which draws the moved axes and every trace again from
   * Plotly's calcdata (plotly.js's "axrange" edit: no calc, no defaults; 13-17 ms for a
   * shift of grid_transform's window, 20-35 ms with the machine loaded, against 45-55 ms
   * for Plotly.update of its traces and ranges together, which computes the figure from
   * scratch), then the traces that changed, and those drawn
   * directly since Plotly last computed them (S.unsynced), written into the SVG through
   * the new axes' maps as drawDirect writes them. Null, changing nothing, unless each of
   * those traces can be drawn directly (checked on the drawn axes first); if one cannot
   * be on the new axes (far off screen now), the frame goes through Plotly.react. */
  function rangesDirect(gd, j, last, lk, ranges, images) {
    if (!S.direct || !Array.isArray(gd._fullData) || gd._fullData.length !== j.data.length) {
      return null;
    }
    var stale = S.unsynced ? S.unsynced.traces : {}, todo = [], k;
    for (k = 0; k < j.data.length; k++) {
      if (stale[k] || !same(j.data[k], last[k])) {
        if (!directWrites(gd, k, j.data[k], last[k], lk.ranges)) { return null; }
        todo.push(k);
      }
    }
    var key = S.drawnKey, layout = Object.assign({}, ranges);
    if (images) { layout.images = j.layout.images; }
    S.drawnKey = null;  /* until the update and the writes are done */
    S.skipped = false;
    return updateRanges(gd, layout).then(function () {
      var writes = [];
      for (var n = 0; n < todo.length; n++) {
        var w = directWrites(gd, todo[n], j.data[todo[n]], last[todo[n]], lk.ranges);
        if (!w) {
          S.reacts += 1;
          S.redrawn = j.data.length;
          return react(gd, j.data, j.layout, lk.key + "#" + j.data.map(traceShape).join(";"), lk);
        }
        writes.push.apply(writes, w);
      }
      applyWrites(writes);
      written(gd, j, last, lk, todo, key);
      S.drawnRanges = lk.ranges;
      S.rangesMoved += 1;
      S.rangesDirect += 1;
      if (images) { S.drawnPlaces = lk.places; S.imagesMoved += 1; }
    });
  }
  /* Plotly.restyle's form of the traces' changes: {attribute: [value of each trace]},
   * the attributes that differ from the drawn trace only (undefined: left as it is). */
  function restyleOf(traces, drawn) {
    var update = {};
    traces.forEach(function (t, n) {
      Object.keys(t).forEach(function (name) {
        if (same(t[name], drawn[n][name])) { return; }
        if (!update[name]) { update[name] = traces.map(function () { return undefined; }); }
        update[name][n] = t[name];
      });
    });
    return update;
  }

  /* ---------- the direct path: a held key's lines, markers and labels without Plotly ---------- */

  /* Plotly.animate spends 10-15 ms a frame on the light sheets (calc, the line
   * simplification, styling every part again) to move a few hundred points. When the
   * traces that changed are scatter traces whose coordinates alone changed, on fixed
   * linear axes, drawn as straight lines (a fill to themselves allowed), markers or
   * labels, with the same number of drawn line parts, markers and labels as before, the
   * frame writes the drawn SVG itself from the axes' data-to-pixel maps (xaxis.c2p: the
   * map Plotly draws with): each line part's "d", each marker's translate(), each label's
   * x and y; and when the layout images changed only in source or place (a Monte Carlo
   * cloud, a resampled crop), each image's href, x, y, width and height as Plotly
   * computes them (imageWrites). gd.data and the images of gd.layout and
   * gd._fullLayout are kept in step; Plotly's own state (calcdata, hover) is brought
   * back by one Plotly.react of the last frame once the motion stops (sync). Anything
   * else, or a frame after a direct one that needs Plotly (S.unsynced), goes through the
   * paths above. tests/lab/app/test_browser_direct.py compares what this draws with what
   * Plotly.react draws from the same frame, sheet by sheet. pgLab.direct = false turns
   * it off (the benchmark's peer). */

  function axisOf(layout, id) { return layout[id.charAt(0) + "axis" + id.slice(1)]; }

  /* The pixel points of one trace on its axes, or null when one is not a number or lies
   * farther off screen than Plotly draws unclipped; gaps (null) as null entries. */
  function pixels(t, xa, ya) {
    var n = t.x.length, out = new Array(n), xl = xa._length, yl = ya._length;
    for (var i = 0; i < n; i++) {
      var x = t.x[i], y = t.y[i];
      if (x === null || y === null) { out[i] = null; continue; }
      if (typeof x !== "number" || typeof y !== "number") { return null; }
      var px = xa.c2p(x), py = ya.c2p(y);
      if (!isFinite(px) || !isFinite(py)) { out[i] = null; continue; }
      if (px < -FAR_SCREENS * xl || px > (1 + FAR_SCREENS) * xl ||
          py < -FAR_SCREENS * yl || py > (1 + FAR_SCREENS) * yl) { return null; }
      out[i] = px + "," + py;
    }
    return out;
  }

  /* The line parts between gaps (connectgaps: across them) as Plotly's "M..L.." paths;
   * a lone point is a path of its own ("Mx,y"), as Plotly draws it. */
  function lineParts(pts, connect) {
    var parts = [], part = [];
    for (var i = 0; i <= pts.length; i++) {
      var p = i < pts.length ? pts[i] : null;
      if (p !== null) { part.push(p); continue; }
      if (connect && i < pts.length) { continue; }
      if (part.length) { parts.push("M" + part.join("L")); }
      part = [];
    }
    return parts;
  }

  /* Why the last frame could not be drawn directly (pgLab.directMiss): null. */
  function miss(k, why) {
    S.directMiss = "trace " + k + ": " + why;
    S.misses[S.directMiss] = (S.misses[S.directMiss] || 0) + 1;
    return null;
  }

  function directWrites(gd, k, t, old, ranges) {
    var f = gd._fullData[k], L = gd._fullLayout;
    if (!f || f.index !== k || f.type !== "scatter" || f.visible !== true || t.type !== "scatter" ||
        !Array.isArray(t.x) || !Array.isArray(t.y) || t.x.length !== t.y.length ||
        !(movedOnly(t, old) || sidesOnly(t, old)) || f._needsCull || (f.marker && f.marker.maxdisplayed) ||
        (f.error_x && f.error_x.visible) || (f.error_y && f.error_y.visible)) {
      return miss(k, "not a plain scatter trace whose coordinates alone changed");
    }
    var xa = axisOf(L, f.xaxis), ya = axisOf(L, f.yaxis);
    var xname = "xaxis" + f.xaxis.slice(1), yname = "yaxis" + f.yaxis.slice(1);
    if (!xa || !ya || !ranges[xname] || !ranges[yname] || xa.type !== "linear" ||
        ya.type !== "linear" || typeof xa.c2p !== "function" || typeof ya.c2p !== "function") {
      return miss(k, "not on fixed linear axes");
    }
    var groups = gd.querySelectorAll("g.trace.scatter.trace" + f.uid);
    if (groups.length !== 1 || !f.uid) { return miss(k, "its drawn group not found"); }
    var pts = t.x.length ? pixels(t, xa, ya) : null;
    if (!pts) { return miss(k, "no points, a coordinate not a number, or far off screen"); }
    var mode = f.mode || "", fill = f.fill || "none", writes = [];
    if (mode.indexOf("lines") >= 0 || fill !== "none") {
      if ((f.line && f.line.shape !== "linear") || (fill !== "none" && fill !== "toself")) {
        return miss(k, "a line shape or fill other than straight lines and toself");
      }
      if (!lineWrites(groups[0], lineParts(pts, f.connectgaps), mode, fill, writes, f.uid)) {
        return miss(k, "its line parts or fill not drawn as expected");
      }
    }
    if (mode.indexOf("markers") >= 0 && !markerWrites(groups[0], f, pts, writes)) {
      return miss(k, "markers of styles by point that come or go, or none to copy");
    }
    if (mode.indexOf("text") >= 0 &&
        !labelWrites(groups[0], pts, writes, sides(t), plainTexts(t))) {
      return miss(k, "another number of labels");
    }
    return writes;
  }

  /* The writes: [node, attribute, value]; [node, null, parent] adds node to parent,
   * [node, null, null] removes it. New nodes are copies of a drawn one (Plotly styles a
   * trace's line parts alike, and its markers when no style varies by point), or, when
   * none is drawn, of the spare kept when the last one was removed (S.spares: a trace's
   * line whose every point was a gap for a frame, the laser's scan line when the facet
   * changes; kept until Plotly draws the figure again, see forgetSpares). */
  function resize(nodes, n, parent, writes, spareKey) {
    if (!n && nodes.length) { S.spares[spareKey] = nodes[0].cloneNode(true); }
    var template = nodes.length ? nodes[nodes.length - 1] : S.spares[spareKey];
    if (n > nodes.length && !template) { return null; }
    var out = Array.prototype.slice.call(nodes, 0, n);
    for (var i = n; i < nodes.length; i++) { writes.push([nodes[i], null, null]); }
    while (out.length < n) {
      var copy = template.cloneNode(true);
      writes.push([copy, null, parent]);
      out.push(copy);
    }
    return out;
  }
  /* Plotly drew the figure (or the traces) itself: the spares may not be of its styles. */
  function forgetSpares() { S.spares = {}; }

  /* A path for each line part (and none when all are gaps), the fill to itself. */
  function lineWrites(g, parts, mode, fill, writes, uid) {
    if (mode.indexOf("lines") >= 0) {
      var box = g.querySelector("g.lines");
      var paths = box && resize(box.querySelectorAll(":scope > path.js-line"), parts.length, box,
                                writes, uid + ":line");
      if (!paths) { return false; }
      paths.forEach(function (node, i) { writes.push([node, "d", parts[i]]); });
    }
    if (fill === "toself") {
      var fills = g.querySelectorAll("g.fills path.js-fill");
      if (fills.length !== 1) { return false; }
      writes.push([fills[0], "d", parts.length ? parts.join("Z") + "Z" : "M0,0Z"]);
    }
    return true;
  }

  /* A marker at each point that is not a gap (Plotly removes those at gaps). */
  function markerWrites(g, f, pts, writes) {
    var m = f.marker || {}, line = m.line || {};
    var byPoint = [m.size, m.color, m.symbol, m.opacity, line.color, line.width].some(Array.isArray);
    var at = pts.filter(function (p) { return p !== null; });
    var box = g.querySelector("g.points"), marks = box && box.querySelectorAll(":scope > path.point");
    if (!box || (byPoint && marks.length !== at.length)) { return false; }
    marks = resize(marks, at.length, box, writes, f.uid + ":marker");
    if (!marks) { return false; }
    marks.forEach(function (node, i) {
      writes.push([node, "transform", at[i] === "0,0" ? "" : "translate(" + at[i] + ")"]);
    });
    return true;
  }

  /* Each label and its lines (tspan.line) at its point, and its text-anchor when the
   * label changed side (anchors: one a label, or null). */
  function labelWrites(g, pts, writes, anchors, texts) {
    var labels = g.querySelectorAll("g.text > g.textpoint > text");
    if (labels.length !== pts.length) { return false; }
    for (var i = 0; i < pts.length; i++) {
      if (pts[i] === null) { return false; }
      if (anchors) { writes.push([labels[i], "text-anchor", anchors[i]]); }
      if (texts && labels[i].textContent !== texts[i]) {
        if (labels[i].children.length) { return false; }  /* drawn as tspans: Plotly's */
        writes.push([labels[i], "#text", texts[i]], [labels[i], "data-unformatted", texts[i]]);
      }
      var xy = pts[i].split(","), nodes = [labels[i]];
      labels[i].querySelectorAll("tspan.line").forEach(function (n) { nodes.push(n); });
      nodes.forEach(function (node) { writes.push([node, "x", xy[0]], [node, "y", xy[1]]); });
    }
    return true;
  }

  var XLINK = "http://www.w3.org/1999/xlink";
  function applyWrites(writes) {
    writes.forEach(function (w) {
      if (w[1] === null) {
        if (w[2]) { w[2].appendChild(w[0]); } else { w[0].remove(); }
      } else if (w[1] === "#text") {
        w[0].textContent = w[2];
      } else if (w[1] === "xlink:href") {
        if (w[0].getAttributeNS(XLINK, "href") !== w[2]) { w[0].setAttributeNS(XLINK, w[1], w[2]); }
      } else if (w[0].getAttribute(w[1]) !== w[2]) {
        w[0].setAttribute(w[1], w[2]);
      }
    });
  }

  /* ---------- the direct path's layout images: a cloud or a raster that moved ---------- */

  /* An image's anchor as a part of its size (plotly.js 4.1.1, components/images/draw.js:
   * x = xaxis.r2p(x) + xaxis._offset + width * offset, the same for y). */
  var ANCHOR_OFFSET = {left: 0, center: -0.5, right: -1, top: 0, middle: -0.5, bottom: -1};

  /* The full axis an image's xref or yref names, when it is a fixed linear axis (not
   * "paper", not a domain reference), else null. */
  function imageAxis(L, ref, letter, ranges) {
    if (typeof ref !== "string" || !new RegExp("^" + letter + "[0-9]*$").test(ref)) { return null; }
    var ax = axisOf(L, ref);
    return ax && ranges[letter + "axis" + ref.slice(1)] && ax.type === "linear" &&
      typeof ax.r2p === "function" && typeof ax.l2p === "function" &&
      typeof ax._offset === "number" ? ax : null;
  }

  function imageMiss(i, why) {
    S.directMiss = "image " + i + ": " + why;
    S.misses[S.directMiss] = (S.misses[S.directMiss] || 0) + 1;
    return null;
  }

  /* The drawn <image> of full layout image f: the one d3 bound image f._index to (its
   * __data__: the full image of the last drawing of the images, an object that later
   * defaults, such as Plotly.animate's, replaced by a copy), in whichever layer Plotly
   * drew it (a panel's imagelayer, the figure's lower or upper one). */
  function drawnImage(gd, f) {
    var found = Array.prototype.filter.call(gd.querySelectorAll("image"), function (node) {
      var d = node.__data__;
      return !!d && d._index === f._index && d.xref === f.xref && d.yref === f.yref &&
        d.layer === f.layer;
    });
    return found.length === 1 ? found[0] : null;
  }

  /* The writes that move the images whose source or place is not the drawn one (the
   * full layout's) as Plotly draws them: href, x, y, width and height; each
   * [node, full image, new image] in todo. Null (and why in pgLab.directMiss) when an
   * image is not on fixed linear axes, not drawn, or its place is not numbers. The rest
   * of each image (count, refs, layer, sizing, anchors, opacity) is the drawn one: the
   * layout's key (layoutKey) says so. */
  function imageWrites(gd, images, ranges, writes, todo) {
    var L = gd._fullLayout, full = L.images;
    if (!Array.isArray(images) || !Array.isArray(full) || full.length !== images.length ||
        (gd._context && gd._context.staticPlot)) {
      return imageMiss("-", "the drawn images are not the frame's");
    }
    for (var i = 0; i < images.length; i++) {
      var a = images[i], f = full[i];
      if (f && a && IMAGE_PLACE.every(function (name) { return f[name] === a[name]; })) { continue; }
      if (!f || f._index !== i || f.visible !== true || typeof a.source !== "string" || !a.source ||
          ![a.x, a.y, a.sizex, a.sizey].every(function (v) { return typeof v === "number" && isFinite(v); })) {
        return imageMiss(i, "not visible, or its source or place not given");
      }
      var xa = imageAxis(L, f.xref, "x", ranges), ya = imageAxis(L, f.yref, "y", ranges);
      if (!xa || !ya || ANCHOR_OFFSET[f.xanchor] === undefined || ANCHOR_OFFSET[f.yanchor] === undefined) {
        return imageMiss(i, "not on fixed linear axes");
      }
      var node = drawnImage(gd, f);
      if (!node) { return imageMiss(i, "its drawn element not found"); }
      var width = Math.abs(xa.l2p(a.sizex) - xa.l2p(0)), height = Math.abs(ya.l2p(a.sizey) - ya.l2p(0));
      var x = xa.r2p(a.x) + xa._offset + width * ANCHOR_OFFSET[f.xanchor];
      var y = ya.r2p(a.y) + ya._offset + height * ANCHOR_OFFSET[f.yanchor];
      writes.push([node, "xlink:href", a.source], [node, "x", String(x)], [node, "y", String(y)],
                  [node, "width", String(width)], [node, "height", String(height)]);
      todo.push([node, f, a, i]);
    }
    return writes;
  }

  /* The images written: their full layout, the data d3 bound to the drawn elements
   * (the key of Plotly's next join of images: xref, x, sizex, yref, y, sizey), gd.layout
   * and the source Plotly last wrote (node._imgSrc: it writes the href only when the
   * source is another) in step. */
  function imagesWritten(gd, todo) {
    todo.forEach(function (t) {
      var node = t[0], f = t[1], a = t[2], given = gd.layout.images && gd.layout.images[t[3]];
      IMAGE_PLACE.forEach(function (name) {
        f[name] = node.__data__[name] = a[name];
        if (given) { given[name] = a[name]; }
      });
      node._imgSrc = a.source;
    });
  }

  /* Draw the frame directly if every trace that changed can be (true), else change
   * nothing (false). The layout (but for bold titles, written already) is the drawn one. */
  function drawDirect(gd, j, last, lk, images) {
    if (!S.direct || movedRanges(lk.ranges) || !Array.isArray(gd._fullData) ||
        !gd._fullLayout || gd._fullData.length !== j.data.length) {
      S.directMiss = !S.direct ? "off" : "an axis range moved";
      return false;
    }
    var writes = [], moved = [], todo = [], k;
    for (k = 0; k < j.data.length; k++) {
      if (same(j.data[k], last[k])) { continue; }
      var w = directWrites(gd, k, j.data[k], last[k], lk.ranges);
      if (!w) { return false; }
      writes.push.apply(writes, w);
      moved.push(k);
    }
    if (images && !imageWrites(gd, j.layout.images, lk.ranges, writes, todo)) {
      return false;
    }
    applyWrites(writes);
    imagesWritten(gd, todo);
    /* imagesMoved: frames whose images moved without Plotly.react (by Plotly.update or
     * here), imagesDirect: here */
    if (images) { S.drawnPlaces = lk.places; S.imagesMoved += 1; S.imagesDirect += 1; }
    written(gd, j, last, lk, moved, S.drawnKey);
    S.directs += 1;
    return true;
  }

  /* After traces were written into the SVG: the data and their defaults hold the drawn
   * arrays (as skipDefaults hands them), and they wait for the sync (S.unsynced). */
  function written(gd, j, last, lk, moved, key) {
    var now = {};
    moved.forEach(function (m) {
      var t = j.data[m], d = gd.data[m], f = gd._fullData[m];
      d.x = f.x = t.x; d.y = f.y = t.y;
      f._length = t.x.length;
      if (t.hovertext !== undefined) { d.hovertext = f.hovertext = t.hovertext; }
      if (t.textposition !== undefined) { d.textposition = f.textposition = t.textposition; }
      if (t.mode === "text" && t.text !== undefined) { d.text = f.text = t.text; }
      now[m] = true;
    });
    S.drawnData = j.data.map(function (t, m) { return now[m] ? t : last[m]; });
    S.drawnKey = key;
    S.redrawn = moved.length;
    var stale = S.unsynced ? S.unsynced.traces : {};
    moved.forEach(function (m) { stale[m] = true; });
    S.unsynced = {data: j.data, layout: j.layout, lk: lk, key: key, traces: stale};
  }

  /* After direct frames, once nothing moves for SYNC_AFTER_MS: one Plotly.react of the
   * last frame, so that Plotly's calcdata and hover are of the drawn picture again. */
  function scheduleSync() {
    if (!S.unsynced || S.syncTimer !== null) { return; }
    S.syncTimer = setTimeout(function () {
      S.syncTimer = null;
      pipeline();
      pump();
    }, S.syncAfter);
    pipeline();
  }
  function syncNow() {
    var gd = graphDiv(), u = S.unsynced, gen = S.gen;
    if (!u || !gd || S.drawing || S.unpainted || S.pending.length || busy() || S.dirty ||
        S.syncTimer !== null) {
      return false;
    }
    S.unsynced = null;
    S.drawing = true;
    S.syncs += 1;
    pipeline();
    /* new arrays: react computes again what it was given new arrays for */
    var data = u.data.map(function (t, k) {
      return u.traces[k] ? Object.assign({}, t, {x: t.x.slice(), y: t.y.slice()}) : t;
    });
    react(gd, data, u.layout, u.key, u.lk).catch(function (err) {
      if (gen === S.gen) { fail("The frame could not be drawn: " + err); }
    }).then(function () {
      if (gen !== S.gen) { return; }
      S.drawing = false;
      pipeline();
      pump();
    });
    return true;
  }

  /* for the tests: what the direct path would write, and the sync on demand */
  S.directWrites = directWrites;
  S.applyWrites = applyWrites;
  S.imageWrites = imageWrites;
  S.imagesWritten = imagesWritten;
  S.syncNow = syncNow;

  /* ---------- the frame loop: one frame ahead ---------- */

  /* The next step of a held key (after the repeat delay) or of play, when no values
   * wait to be asked for; false while the hold waits for its repeat delay. */
  function advance() {
    if (S.dirty) { return true; }
    if (S.hold) {
      var wait = S.holdStart + REPEAT_DELAY_MS - performance.now();
      if (S.holdSteps === 0 || wait <= 0) {
        S.holdSteps += 1;
        step(S.hold);
      } else {
        clearTimeout(S.holdTimer);
        S.holdTimer = setTimeout(pump, wait);
        return false;
      }
    } else if (S.play) { playStep(); }
    return S.dirty;
  }

  /* inflight (read by the tests and the benchmark): a frame is asked for, waits to be
   * drawn or is being drawn. fetching: a request is out; ready: the next frame to draw,
   * fetched. */
  function pipeline() {
    var head = S.pending[0];
    S.fetching = S.pending.some(function (f) { return !f.arrived; });
    S.ready = head && head.arrived ? head : null;
    S.inflight = S.pending.length > 0 || S.drawing || S.syncTimer !== null;
  }

  /* The frames asked for are of the values the held key or play stepped to, one after
   * the other; when the values changed otherwise (a value typed, a press, a reset, a
   * failed frame) since the last was asked for, they are all of old values. */
  function staleCheck() {
    var tail = S.pending[S.pending.length - 1];
    if (tail && !same(tail.values, S.values)) {
      S.pending.forEach(function (f) { f.stale = true; });
    }
  }

  /* Ask for the frames of the next values, up to S.depth frames not yet drawn. */
  function request() {
    staleCheck();
    while (S.pending.length < S.depth) {
      var gd = graphDiv();
      if (!gd || !window.Plotly) { setTimeout(pump, 50); return; }
      if (!advance()) { return; }
      ask();
    }
  }

  function ask() {
    S.dirty = false;
    if (S.drawing || S.pending.length) { S.ahead += 1; }
    var frame = {gen: S.gen, values: Object.assign({}, S.values), mark: S.keyMark,
                 t0: performance.now(), ok: false, j: null, error: "", arrived: false,
                 stale: false};
    S.keyMark = null;
    S.pending.push(frame);
    pipeline();
    fetch("/api/frame/" + encodeURIComponent(S.sheet) + "?" + query(frame.values, false),
          {cache: "no-store"})
      .then(function (r) { return r.json().then(function (j) { frame.ok = r.ok; frame.j = j; }); })
      .catch(function (err) { frame.error = "The frame could not be fetched: " + err; })
      .then(function () {
        if (frame.gen !== S.gen) { return; }  /* the page changed meanwhile */
        S.fetchTimes.push(performance.now() - frame.t0);
        frame.arrived = true;
        pipeline();
        pump();
      });
  }

  /* After a drawn frame the next one waits until the browser has painted this one, so
   * that no drawn frame goes unseen: until a rendering step (a requestAnimationFrame
   * asked for when the drawing began) has run and the drawing is done, then a task
   * later (after that step's paint). Plotly.animate draws in a rendering step itself,
   * Plotly.react before one: both are painted in the first step after they began. A
   * timer in case the page is hidden and does not paint. */
  function paintWatch() {
    var gen = S.gen, watch = {stepped: false, drawn: false, released: false};
    var release = function () {
      if (watch.released || gen !== S.gen) { return; }
      watch.released = true;
      S.unpainted = false;
      pump();
    };
    watch.done = function () {
      watch.drawn = true;
      S.unpainted = true;
      if (watch.stepped) { setTimeout(release, 0); }
      setTimeout(release, 1000);
    };
    window.requestAnimationFrame(function () {
      watch.stepped = true;
      if (watch.drawn) { setTimeout(release, 0); }
    });
    return watch;
  }

  /* Draw the next fetched frame, if the browser is free, and ask for the next before the
   * drawing starts: the server computes frame n + 1 while the browser draws frame n. A
   * fetched frame of old values (a value typed, a press, a reset meanwhile) is
   * dropped. */
  function drawReady() {
    var frame = S.pending[0];
    if (!frame || !frame.arrived || S.drawing || S.unpainted) { return; }
    staleCheck();
    S.pending.shift();
    if (frame.stale) {
      if (S.keyMark === null) { S.keyMark = frame.mark; }
      S.dropped += 1;
      pipeline();
      request();
      drawReady();  /* the next may be here already (and of old values too) */
      return;
    }
    var j = frame.j;
    if (frame.error || !frame.ok || !j || j.error) {
      fail(frame.error || (j && j.error) || "the frame could not be drawn");
      pipeline();
      return;
    }
    var gd = graphDiv(), gen = S.gen;
    if (!gd) { S.dirty = true; pipeline(); setTimeout(pump, 50); return; }
    S.drawing = true;
    pipeline();
    request();
    var watch = paintWatch();
    redraw(gd, j).then(function () {
      if (gen !== S.gen) { return; }
      drawn(frame, j);
    }).catch(function (err) {
      if (gen === S.gen) { fail("The frame could not be drawn: " + err); }
    }).then(function () {
      if (gen !== S.gen) { return; }
      S.drawing = false;
      pipeline();
      watch.done();
    });
  }

  /* A frame is on screen: counters, the read-outs, caption and title, the address. */
  function drawn(frame, j) {
    var t1 = performance.now();
    S.frames += 1;
    S.drawTimes.push(t1 - frame.t0);
    if (frame.mark !== null) { S.latencies.push(t1 - frame.mark); }
    S.good = frame.values;
    S.lastError = "";
    var cap = el("pg-caption"), title = el("pg-title");
    if (cap && cap.textContent !== j.caption) { cap.textContent = j.caption; }
    showReadouts(j.readouts || []);
    if (title && j.title && title.textContent !== j.title) { title.textContent = j.title; }
    var m = el("pg-message");
    if (m && m.getAttribute("data-kind") === "error") {
      m.removeAttribute("data-kind"); message("");
    }
    if (S.root) { S.root.setAttribute("data-frames", String(S.frames)); }
    if (!busy() && !S.dirty && !S.pending.length) {
      writeURL(true); S.order.forEach(syncDash); scheduleSync();
    }
  }

  function pump() {
    if (!current()) { return; }
    drawReady();
    request();
    syncNow();
  }

  /* Read-out panels as HTML tables: the same structure as layout.readout_tables. */
  function esc(t) {
    return String(t).replace(/&/g, "&amp;").replace(/</g, "&lt;").replace(/>/g, "&gt;");
  }

  /* The read-outs' structure: titles, columns and the number of cells of each row. */
  function readoutShape(panels) {
    return JSON.stringify(panels.map(function (p) {
      return [p.title, p.tables.map(function (t) {
        return [t.title, t.columns, t.rows.map(function (r) { return r.length; })];
      })];
    }));
  }

  /* Tables of the same structure as those shown: only the cells whose text changed are
   * written (a held key changes a few numbers a frame, not the tables). */
  function showReadouts(panels) {
    var node = el("pg-readouts");
    if (!node) { return; }
    var shape = readoutShape(panels);
    if (node.getAttribute("data-shape") === shape) {
      var cells = node.querySelectorAll("td"), k = 0;
      panels.forEach(function (p) {
        p.tables.forEach(function (t) {
          t.rows.forEach(function (r) {
            r.forEach(function (c) {
              var text = String(c), cell = cells[k++];
              if (cell && cell.textContent !== text) { cell.textContent = text; }
            });
          });
        });
      });
      if (k === cells.length) { return; }
    }
    node.setAttribute("data-shape", shape);
    node.innerHTML = panels.map(function (p) {
      return "<div class=\"pg-readout\"><h4>" + esc(p.title) + "</h4>" +
        p.tables.map(function (t) {
          return "<table class=\"pg-table\">" +
            (t.title && t.title !== p.title ? "<caption>" + esc(t.title) + "</caption>" : "") +
            "<thead><tr>" + t.columns.map(function (c) { return "<th>" + esc(c) + "</th>"; }).join("") +
            "</tr></thead><tbody>" + t.rows.map(function (r) {
              return "<tr>" + r.map(function (c) { return "<td>" + esc(c) + "</td>"; }).join("") + "</tr>";
            }).join("") + "</tbody></table>";
        }).join("") + "</div>";
    }).join("");
  }

  function fail(text) {
    /* One line in the page; the last good picture and values stay. */
    S.errors += 1;
    S.lastError = text;
    S.hold = 0;
    stopPlay();
    S.values = Object.assign({}, S.good);
    S.order.forEach(showValue);
    S.dirty = false;
    message(text);
    var m = el("pg-message");
    if (m) { m.setAttribute("data-kind", "error"); }
    return null;
  }

  /* ---------- typed values ---------- */

  function commitTyped(input) {
    var row = input.closest(".pg-param");
    var name = row ? row.getAttribute("data-name") : "", p = S.params[name];
    if (!p) { return; }
    var text = input.value.trim().replace(",", ".");
    var v = Number(text);
    if (text === "" || !isFinite(v)) {
      message(p.label + ": expected a number, got \"" + input.value + "\".");
      input.value = fmt(S.values[name]);
      return;
    }
    var lo = p.minimum === null ? -Infinity : p.minimum, hi = p.maximum === null ? Infinity : p.maximum;
    if (!p.wrap && (v < lo || v > hi)) {
      message(p.label + ": " + text + " is outside the range " + fmt(lo) + " to " + fmt(hi) + ".");
      input.value = fmt(S.values[name]);
      return;
    }
    message("");
    select(name);
    if (setValue(name, clampWrap(p, v))) { pump(); }
    input.value = fmt(S.values[name]);
  }

  /* ---------- downloads ---------- */

  function download(url, fallbackName) {
    message("");
    fetch(url, {cache: "no-store"}).then(function (r) {
      if (!r.ok) {
        return r.json().then(function (j) { message(j.error || "The download failed."); },
                             function () { message("The download failed (" + r.status + ")."); });
      }
      var cd = r.headers.get("Content-Disposition") || "";
      var m = /filename="([^"]+)"/.exec(cd);
      return r.blob().then(function (blob) {
        var a = document.createElement("a");
        a.href = URL.createObjectURL(blob);
        a.download = m ? m[1] : fallbackName;
        document.body.appendChild(a);
        a.click();
        setTimeout(function () { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
      });
    }).catch(function (err) { message("The download failed: " + err); });
  }

  /* ---------- events (delegated: the page is re-rendered by Dash) ---------- */

  function isValueInput(t) {
    return !!(t && t.tagName === "INPUT" && t.id && t.id.indexOf("pg-v-") === 0);
  }

  function inTextField(t) {
    if (!t || !t.tagName) { return false; }
    var tag = t.tagName.toLowerCase();
    if (tag === "textarea" || tag === "select" || t.isContentEditable) { return true; }
    if (tag !== "input") { return false; }
    var type = (t.getAttribute("type") || "text").toLowerCase();
    return ["checkbox", "radio", "button", "submit", "file", "range"].indexOf(type) < 0;
  }

  document.addEventListener("keydown", function (e) {
    if (e.ctrlKey || e.altKey || e.metaKey) { return; }
    if (!current()) { return; }
    var key = (e.key || "").toLowerCase();
    if (inTextField(e.target)) {
      if (e.key === "Enter" && isValueInput(e.target)) {
        commitTyped(e.target);
        e.target.blur();
      } else if (e.key === "Escape") {
        e.target.blur();
      }
      return;
    }
    var code = e.code || "";
    if (key === "q" || code === "KeyQ") {
      e.preventDefault();
      if (e.repeat && S.hold) { return; }
      stopPlay();
      press(e.shiftKey ? -1 : 1);
    } else if (key === "w" || code === "KeyW") {
      e.preventDefault();
      if (!e.repeat) { scaleIncrement(e.shiftKey ? 0.1 : 10); }
    } else if (key === "a" || code === "KeyA" || e.key === "ArrowDown" || e.key === "ArrowUp") {
      e.preventDefault();
      selectNext(e.key === "ArrowUp" || (e.shiftKey && e.key !== "ArrowDown") ? -1 : 1);
    } else if (key === "s" || code === "KeyS") {
      e.preventDefault();
      selectGroup(e.shiftKey ? -1 : 1);
    } else if (key === "r" || code === "KeyR") {
      e.preventDefault();
      if (!e.repeat) { resetSelected(); }
    } else if (key === "p" || code === "KeyP") {
      e.preventDefault();
      if (!e.repeat) { togglePlay(); }
    } else if (key === "v" || code === "KeyV") {
      e.preventDefault();
      if (!e.repeat) { setView(S.view === "present" ? "" : "present"); }
    } else if (e.key === "Escape") {
      S.hold = 0; stopPlay();
    }
  });

  document.addEventListener("keyup", function (e) {
    var key = (e.key || "").toLowerCase();
    if (key === "q" || e.code === "KeyQ") { S.hold = 0; }
  });
  window.addEventListener("blur", function () { S.hold = 0; });

  document.addEventListener("change", function (e) {
    var t = e.target;
    if (!t || !current()) { return; }
    if (isValueInput(t)) { commitTyped(t); return; }
    var row = t.closest && t.closest(".pg-param");
    if (!row) { return; }
    var name = row.getAttribute("data-name"), p = S.params[name];
    if (!p) { return; }
    select(name);
    if (p.kind === "choice" && t.checked) { if (setValue(name, t.value)) { pump(); } }
    if (p.kind === "bool") { if (setValue(name, !!t.checked)) { pump(); } }
  }, true);

  document.addEventListener("focusin", function (e) {
    var row = e.target && e.target.closest && e.target.closest(".pg-param");
    if (row && current()) { select(row.getAttribute("data-name")); }
  });

  document.addEventListener("click", function (e) {
    if (!current()) { return; }
    var t = e.target;
    var row = t.closest && t.closest(".pg-param");
    if (row) { select(row.getAttribute("data-name")); return; }
    var b = t.closest && t.closest("button");
    if (!b) { return; }
    var id = b.id || "";
    if (id === "pg-play") { togglePlay(); }
    else if (id === "pg-inc-up") { scaleIncrement(10); }
    else if (id === "pg-inc-down") { scaleIncrement(0.1); }
    else if (id === "pg-save") {
      download("/api/save/" + S.sheet + "?" + query(S.good, true), "photogeom-" + S.sheet + ".json");
    } else if (id.indexOf("pg-export-") === 0) {
      var ext = id.slice("pg-export-".length);
      download("/api/export/" + S.sheet + "." + ext + "?" + query(S.good, false),
               "photogeom-" + S.sheet + "." + ext);
    }
  });

  /* +/- buttons repeat while pressed (mouse, pen and touch through pointer events). */
  function holdButton(e) {
    var b = e.target.closest && e.target.closest("#pg-plus, #pg-minus");
    if (!b || !current()) { return; }
    e.preventDefault();
    stopPlay();
    if (b.setPointerCapture && e.pointerId !== undefined) {
      try { b.setPointerCapture(e.pointerId); } catch (err) { /* ignore */ }
    }
    press(b.id === "pg-plus" ? 1 : -1);
  }
  function releaseButton() { if (S.hold) { S.hold = 0; } }
  document.addEventListener("pointerdown", holdButton);
  document.addEventListener("pointerup", releaseButton);
  document.addEventListener("pointercancel", releaseButton);
  document.addEventListener("lostpointercapture", releaseButton, true);

  /* Uploads: a file over the holder's data-max-bytes is refused here, before the browser
   * reads and sends it (the server would refuse so large a request without a word in the
   * page); the message goes where data-message-id says. Type, pixels and content are
   * checked by the server, which answers with a message too. */
  function refuseUpload(e, files, holder) {
    var limit = Number(holder.getAttribute("data-max-bytes"));
    var f = files && files[0];
    if (!f || !(limit > 0) || f.size <= limit) { return; }
    e.preventDefault();
    e.stopImmediatePropagation();
    if (e.target && e.target.type === "file") { e.target.value = ""; }
    var name = f.name.length > 40 ? f.name.slice(0, 37) + "..." : f.name;
    var mb = Number((limit / 1048576).toPrecision(3)).toString() + " MB";
    var text = "Could not load " + name + ": the file has " + f.size.toLocaleString("en-US") +
      " bytes, over the limit of " + mb + " (" + limit.toLocaleString("en-US") + " bytes)." +
      (holder.getAttribute("data-message-tail") || "");
    setProps(holder.getAttribute("data-message-id"), {
      children: text, style: {},
      className: holder.getAttribute("data-message-class") || "pg-message pg-visible"
    });
  }
  document.addEventListener("change", function (e) {
    var t = e.target;
    var holder = t && t.type === "file" && t.closest && t.closest("[data-max-bytes]");
    if (holder) { refuseUpload(e, t.files, holder); }
  }, true);
  document.addEventListener("drop", function (e) {
    var holder = e.target && e.target.closest && e.target.closest("[data-max-bytes]");
    if (holder && e.dataTransfer) { refuseUpload(e, e.dataTransfer.files, holder); }
  }, true);

  /* Initialise when Dash renders (or re-renders) the page. Every handler checks too; a
   * slow poll (not a MutationObserver, which would see every node Plotly.react touches)
   * catches pages that appear without an event. */
  window.setInterval(current, 200);
})();
