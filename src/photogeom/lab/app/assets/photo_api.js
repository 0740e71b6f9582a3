/* photogeom lab, the photo tool (/photo), talking to the server (the /api/photo endpoints):
 * the live solve, the read-out, the rectified plane, save/load, exports, photos.
 * One part of the tool that photo.js starts (window.pgPhotoTool, T). */
(function (P, T) {
  "use strict";

  var el = T.el, esc = T.esc, isNumber = T.isNumber, centre = T.centre;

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
    P.lastBody = T.measurement();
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
    T.draw();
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
    var shaped = first && (T.cornersOf(first) ||
      (lines && lines.direction_1.length >= 2 && lines.direction_2.length >= 2));
    if (!shaped || !P.result || !P.result.ok) {
      img.removeAttribute("src"); img.style.display = "none"; P.rectifiedVersion = v; return;
    }
    postJson("/api/photo/export/rectified", T.measurement()).then(function (response) {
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
    var body = JSON.stringify(T.measurement(), null, 2) + "\n";
    download(new Blob([body], { type: "application/json" }), "measurement.json");
  }

  function exportFile(fmt) {
    message("Preparing the " + fmt + " file ...", "info");
    postJson("/api/photo/export/" + fmt, T.measurement()).then(function (response) {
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
      var m = T.readMeasurement(doc), photoKey = doc._photo && doc._photo.key;
      var ex = P.examples.filter(function (e) { return e.key === photoKey; })[0];
      var apply = function () {
        T.edit(function () {
          P.axisLines = m.axisLines; P.rects = m.rects; P.extra = m.extra; P.settings = m.settings;
          P.sel = null;
        });
        T.showSettings();
      };
      if (photoKey && photoKey !== P.photo.key && (ex || doc._photo.size)) {
        setPhoto(ex ? ex : { key: photoKey, name: doc._photo.name, size: doc._photo.size }, null);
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

  /* ---------- files dropped onto the page ---------- */
  function kindOf(file) {
    /* "photo", "measurement" or null, by the file's type, else by its name's ending. */
    var type = (file.type || "").toLowerCase(), name = (file.name || "").toLowerCase();
    if (type === "image/png" || type === "image/jpeg" || /\.(png|jpe?g)$/.test(name)) { return "photo"; }
    if (type === "application/json" || /\.json$/.test(name)) { return "measurement"; }
    return null;
  }

  function drop(files) {
    /* A dropped photo is uploaded as "Load a photo" does, a .json measurement is loaded as
     * "Load measurement" does; anything else is named in one sentence. */
    if (!files || files.length !== 1) {
      message("Drop one file at a time: a photo (PNG or JPEG) or a measurement (.json); " +
        (files ? files.length : 0) + " were dropped.", "error");
      return;
    }
    var file = files[0], kind = kindOf(file);
    if (kind === "photo") { upload(file); }
    else if (kind === "measurement") { load(file); }
    else {
      message("Could not use " + file.name + ": drop a photo (PNG or JPEG) or a measurement " +
        "(.json) onto the page.", "error");
    }
  }

  function dragging(e) {
    /* Only a drag that carries files is taken (not a dragged text or link). */
    var types = e.dataTransfer ? Array.prototype.slice.call(e.dataTransfer.types || []) : [];
    return types.indexOf("Files") >= 0;
  }

  function wireDrop(root) {
    var depth = 0;
    root.addEventListener("dragenter", function (e) {
      if (!dragging(e)) { return; }
      e.preventDefault();
      depth += 1;
      root.classList.add("pgm-dropping");
    });
    root.addEventListener("dragover", function (e) {
      if (!dragging(e)) { return; }
      e.preventDefault();
      e.dataTransfer.dropEffect = "copy";
    });
    root.addEventListener("dragleave", function () {
      depth = Math.max(0, depth - 1);
      if (!depth) { root.classList.remove("pgm-dropping"); }
    });
    root.addEventListener("drop", function (e) {
      if (!dragging(e)) { return; }
      e.preventDefault();
      depth = 0;
      root.classList.remove("pgm-dropping");
      drop(e.dataTransfer.files);
    });
  }

  // a file dropped beside the tool is not opened by the browser in place of the page
  ["dragover", "drop"].forEach(function (type) {
    document.addEventListener(type, function (e) { if (T.live() && dragging(e)) { e.preventDefault(); } });
  });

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
    T.fit();
    if (doc) {
      var m = T.readMeasurement(doc);
      if (!fresh) { T.remember(); }
      P.axisLines = m.axisLines; P.rects = m.rects; P.extra = m.extra;
      P.settings = fresh ? P.settings : m.settings;
      if (fresh && P.settings.ppMode === "given") { P.settings.ppMode = "centre"; }
      T.showSettings();
      T.changed();
    }
  }

  function chooseExample(photoKey) {
    var ex = P.examples.filter(function (e) { return e.key === photoKey; })[0];
    if (ex) { setPhoto(ex, ex.measurement); }
  }

  T.add("api", {
    message: message,
    postJson: postJson,
    refusal: refusal,
    solve: solve,
    shown: shown,
    cell: cell,
    showResults: showResults,
    settleLater: settleLater,
    rectified: rectified,
    download: download,
    save: save,
    exportFile: exportFile,
    load: load,
    upload: upload,
    drop: drop,
    wireDrop: wireDrop,
    setPhoto: setPhoto,
    chooseExample: chooseExample
  });
})(window.pgPhoto, window.pgPhotoTool);
