/* photogeom lab, the photo tool (/photo), the view: photo pixels <-> screen, zoom about the
 * pointer, pan, fit, and the loupe.
 * One part of the tool that photo.js starts (window.pgPhotoTool, T). */
(function (P, T) {
  "use strict";

  var el = T.el, COLOURS = T.COLOURS, LOUPE_PX = T.LOUPE_PX, LOUPE_ZOOM = T.LOUPE_ZOOM;

  /* ---------- the view: photo pixels <-> screen ---------- */
  function svg() { return el("pgm-svg"); }

  function toPhoto(e) {
    var s = svg(), pt = s.createSVGPoint();
    pt.x = e.clientX; pt.y = e.clientY;
    var q = pt.matrixTransform(s.getScreenCTM().inverse());
    return [q.x, q.y];
  }

  function scale() { var m = svg().getScreenCTM(); return m ? m.a : 1; }

  function viewWidth(vw) {
    /* The shown width (photo px) kept from 1/200 of the photo to 1.5 times it. */
    var w = P.photo.size[0];
    return Math.min(Math.max(vw, w / 200), w * 1.5);
  }

  function setView(v) {
    var w = P.photo.size[0], h = P.photo.size[1], vw = viewWidth(v[2]);
    P.view = [v[0], v[1], vw, vw * h / w];
    svg().setAttribute("viewBox", P.view.join(" "));
    T.draw();
  }

  function fit() { setView([-0.5, -0.5, P.photo.size[0], P.photo.size[1]]); }

  function zoomAbout(p, f) {
    /* Magnify the view f times about the photo point p (it stays where it is on screen). */
    var v = P.view, vw = viewWidth(v[2] / f), k = vw / v[2];
    setView([p[0] - (p[0] - v[0]) * k, p[1] - (p[1] - v[1]) * k, vw]);
  }

  function panBy(dx, dy) {
    /* Move the photo by (dx, dy) screen pixels. */
    var k = scale(), v = P.view;
    setView([v[0] - dx / k, v[1] - dy / k, v[2]]);
  }

  function wheel(e) {
    e.preventDefault();
    zoomAbout(toPhoto(e), Math.exp(-e.deltaY * 0.0015));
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
    T.segmentSets().forEach(function (set) {
      set.list.forEach(function (s, i) {
        ctx.strokeStyle = COLOURS[T.axisOf(set, i)];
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

  T.add("view", {
    svg: svg,
    toPhoto: toPhoto,
    scale: scale,
    setView: setView,
    fit: fit,
    zoomAbout: zoomAbout,
    panBy: panBy,
    wheel: wheel,
    loupe: loupe
  });
})(window.pgPhoto, window.pgPhotoTool);
