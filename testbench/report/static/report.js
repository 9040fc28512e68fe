/* testbench report runtime: renders the <figure class="tb-plot"> fragments written by testbench/report/html.py.
 *
 * Each figure holds its data in a <script type="application/json"> child. Plots are drawn lazily when they come
 * near the viewport (a 30-scenario report opens fast); with the URL hash #selfcheck every plot is drawn at once.
 * After each render the hidden div#selfcheck gets a JSON summary (scenarios shown in full, sweep runs listed
 * as rows, open <details>, plots, rendered, errors) that the browser test reads from the dumped DOM.
 */
(function () {
  "use strict";
  var PALETTE = ["#0969da", "#cf222e", "#1a7f37", "#8250df", "#bc4c00", "#1b7c83", "#6e7781", "#bf3989"];
  var BOUND_COLOR = "rgba(154, 103, 0, 0.9)", MARKER_COLOR = "rgba(207, 34, 46, 0.9)", SPAN_COLOR = "rgba(130, 80, 223, 0.09)";
  var VIRIDIS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
  var figures = [];
  var groups = {};

  function spec(fig) {
    return JSON.parse(fig.querySelector("script[type='application/json']").textContent);
  }

  function finite(v) { return v !== null && isFinite(v); }

  /* a #rrggbb colour with an alpha byte appended (other CSS colours are kept opaque) */
  function translucent(color, alpha) { return /^#[0-9a-f]{6}$/i.test(color) ? color + alpha : color; }

  /* ---------- line plots (uPlot) ---------- */

  /* horizontal limit lines (bounds), vertical markers and shaded x spans, drawn on uPlot's canvas */
  function overlayPlugin(s) {
    var bounds = s.bounds || {}, names = Object.keys(bounds), markers = s.markers || {}, labels = Object.keys(markers);
    var spans = s.spans || [];
    function dashed(u, color) {
      var ctx = u.ctx, dpr = uPlot.pxRatio;
      ctx.save();
      ctx.strokeStyle = color; ctx.fillStyle = color;
      ctx.lineWidth = dpr; ctx.setLineDash([6 * dpr, 4 * dpr]);
      ctx.font = (10 * dpr) + "px system-ui, sans-serif";
      return ctx;
    }
    return {
      hooks: {
        drawClear: function (u) {
          if (!spans.length) return;
          var ctx = u.ctx, b = u.bbox;
          ctx.save();
          ctx.fillStyle = SPAN_COLOR;
          spans.forEach(function (sp) {
            var x0 = Math.max(b.left, u.valToPos(sp[0], "x", true)), x1 = Math.min(b.left + b.width, u.valToPos(sp[1], "x", true));
            if (x1 > x0) ctx.fillRect(x0, b.top, x1 - x0, b.height);
          });
          ctx.restore();
        },
        draw: function (u) {
          var l = u.bbox.left, w = u.bbox.width, t = u.bbox.top, h = u.bbox.height, dpr = uPlot.pxRatio, ctx;
          if (names.length) {
            ctx = dashed(u, BOUND_COLOR);
            ctx.textAlign = "right";
            names.forEach(function (name) {
              var y = Math.round(u.valToPos(bounds[name], "y", true));
              if (y < t || y > t + h) return;
              ctx.beginPath(); ctx.moveTo(l, y); ctx.lineTo(l + w, y); ctx.stroke();
              ctx.fillText(name, l + w - 4 * dpr, y - 3 * dpr);
            });
            ctx.restore();
          }
          if (labels.length) {
            ctx = dashed(u, MARKER_COLOR);
            ctx.textAlign = "left";
            labels.forEach(function (name) {
              var x = Math.round(u.valToPos(markers[name], "x", true));
              if (x < l || x > l + w) return;
              ctx.beginPath(); ctx.moveTo(x, t); ctx.lineTo(x, t + h); ctx.stroke();
              ctx.fillText(name, x + 3 * dpr, t + 11 * dpr);
            });
            ctx.restore();
          }
        }
      }
    };
  }

  function yRange(bounds, zero) {
    var vals = Object.keys(bounds || {}).map(function (k) { return bounds[k]; }).filter(finite);
    if (zero) vals.push(0);
    return function (u, lo, hi) {
      var all = vals.slice();
      if (finite(lo)) all.push(lo);
      if (finite(hi)) all.push(hi);
      if (!all.length) return [0, 1];
      lo = Math.min.apply(null, all); hi = Math.max.apply(null, all);
      var pad = hi > lo ? 0.06 * (hi - lo) : Math.max(Math.abs(hi) * 0.1, 1e-3);
      return [lo - pad, hi + pad];
    };
  }

  function syncZoom(group) {
    return function (u, key) {
      if (key !== "x" || !group || u._tbSyncing) return;
      var min = u.scales.x.min, max = u.scales.x.max;
      (groups[group] || []).forEach(function (o) {
        if (o === u || (o.scales.x.min === min && o.scales.x.max === max)) return;
        o._tbSyncing = true;
        o.setScale("x", { min: min, max: max });
        o._tbSyncing = false;
      });
    };
  }

  /* the x range of a bar plot: half a bar (of the mean spacing) beyond the first and the last bar */
  function padHalfBar(u, lo, hi) {
    var n = u.data[0].length, half = n > 1 ? 0.5 * (hi - lo) / (n - 1) : 0.5;
    return [lo - half, hi + half];
  }

  /* x positions: an array, or a uniform grid downsampled in buckets (two positions each: first and last row) */
  function axis(x) {
    if (Array.isArray(x)) return x;
    var out = [], i;
    if (x.bucket <= 1) for (i = 0; i < x.n; i++) out.push(x.start + i * x.step);
    else for (i = 0; i < x.n; i += x.bucket) out.push(x.start + i * x.step, x.start + (Math.min(i + x.bucket, x.n) - 1) * x.step);
    return out;
  }

  /* tick labels with the decimals the tick spacing needs (uPlot's default rounds 0.0012 and 0.0014 both to
     "0.001"): as many as the spacing itself has (0.25: 2, 0.0002: 4), exponents below 1e-4 and from 1e6 */
  function tickLabels(u, splits, axis, space, incr) {
    var decimals = 0;
    while (decimals < 12 && Math.abs(Math.round(incr * Math.pow(10, decimals)) - incr * Math.pow(10, decimals)) > 1e-6 * Math.pow(10, decimals) * incr) decimals++;
    return splits.map(function (v) {
      if (v === null || v === undefined) return "";
      if (v !== 0 && (Math.abs(v) < 1e-4 || Math.abs(v) >= 1e6))
        return v.toExponential(Math.max(0, Math.min(3, Math.floor(Math.log10(Math.abs(v))) - Math.floor(Math.log10(incr)))));
      return v.toFixed(Math.min(decimals, 12));
    });
  }

  /* a value for the legend: 4 significant digits, exponents below 1e-3 and from 1e6 (as format_number) */
  function num(v) {
    if (!finite(v)) return "--";
    if (v === 0) return "0";
    var a = Math.abs(v);
    if (a < 1e-3 || a >= 1e6) return v.toExponential(2);
    return a >= 1e4 ? v.toFixed(0) : String(+v.toPrecision(4));
  }

  /* a series' legend value: at the cursor, or (cursor off the plot) the value the report chose to show */
  function legendValue(idle) {
    return function (u, raw, si, idx) { return idx === null || idx === undefined ? idle : num(raw); };
  }

  /* the indices of a series' values that have no finite neighbour: a line through them draws nothing, so
     they are drawn as dots (a history of one run, a lone sample between gaps) */
  function isolated(u, si) {
    var v = u.data[si], out = [];
    for (var i = 0; i < v.length; i++)
      if (finite(v[i]) && !(i > 0 && finite(v[i - 1])) && !(i + 1 < v.length && finite(v[i + 1]))) out.push(i);
    return out.length ? out : null;
  }

  /* an x range that is not empty when every x is the same (one run) */
  function widen(u, lo, hi) { return lo === hi ? [lo - 1, hi + 1] : [lo, hi]; }

  var INT_INCRS = [1, 2, 5, 10, 20, 25, 50, 100, 200, 250, 500, 1e3, 2e3, 2.5e3, 5e3, 1e4, 2e4, 5e4, 1e5, 1e6, 1e7, 1e8, 1e9];

  function renderLine(fig, s, box) {
    var integer = s.integer || {};
    var series = [{ label: s.xlabel || "x", value: legendValue(s.idle_label || "") }];
    s.series.forEach(function (line, i) {
      var color = line.color || PALETTE[i % PALETTE.length];
      var opts = { label: line.name, stroke: color, width: 1.25, spanGaps: false, value: legendValue(num(line.idle)),
                   points: { show: false, filter: isolated, size: 7, width: 1, stroke: color, fill: color } };
      if (line.dash === "dot") { opts.dash = [1.5, 2.5]; opts.width = 2; }
      else if (line.dash) opts.dash = [5, 3];
      if (line.style === "steps") opts.paths = uPlot.paths.stepped({ align: 1 });
      else if (line.style === "points") {
        opts.paths = function () { return null; };
        opts.points = { show: true, space: 0, size: 6, width: 1, stroke: color, fill: translucent(color, "b3") };
      } else if (line.style === "bars") {
        opts.paths = uPlot.paths.bars({ size: [0.8, 40] });
        opts.fill = translucent(color, "66");
      }
      series.push(opts);
    });
    var bands = [];  /* uPlot fills a band only where its first series is above: add both orders */
    (s.bands || []).forEach(function (b) {
      bands.push({ series: [b[0] + 1, b[1] + 1], fill: "rgba(207, 34, 46, 0.18)" });
      bands.push({ series: [b[1] + 1, b[0] + 1], fill: "rgba(207, 34, 46, 0.18)" });
    });
    var opts = {
      width: box.clientWidth || 400,
      height: s.height,
      series: series,
      bands: bands,
      scales: { x: { time: false, range: s.bars ? padHalfBar : widen }, y: { range: yRange(s.bounds, s.bars) } },
      axes: [
        { label: s.xlabel, size: 34, labelSize: 14, labelFont: "11px system-ui", font: "11px system-ui", grid: { stroke: "#eaeef2" },
          values: tickLabels, incrs: integer.x ? INT_INCRS : undefined },
        { label: s.ylabel, size: 52, labelSize: 14, labelFont: "11px system-ui", font: "11px system-ui", grid: { stroke: "#eaeef2" },
          values: tickLabels, incrs: integer.y ? INT_INCRS : undefined }
      ],
      legend: { live: true },
      cursor: { sync: s.group ? { key: s.group } : undefined, drag: { x: true, y: false } },
      hooks: { setScale: [syncZoom(s.group)] },
      plugins: [overlayPlugin(s)]
    };
    var u = new uPlot(opts, [axis(s.x)].concat(s.series.map(function (l) { return l.values; })), box);
    u.setLegend({ idx: null });  /* the idle values, before the cursor first enters */
    if (s.group) {
      var peers = groups[s.group] = groups[s.group] || [];
      var zoomed = peers.find(function (o) { return o.scales.x.min > o.data[0][0] || o.scales.x.max < o.data[0][o.data[0].length - 1]; });
      peers.push(u);
      if (zoomed) u.setScale("x", { min: zoomed.scales.x.min, max: zoomed.scales.x.max });
    }
    return {
      uplot: u,
      resize: function () { u.setSize({ width: box.clientWidth, height: s.height }); }
    };
  }

  /* ---------- XY paths (own canvas: equal aspect, coloured segments) ---------- */

  function colormap(t) {
    t = Math.min(1, Math.max(0, t)) * (VIRIDIS.length - 1);
    var i = Math.min(VIRIDIS.length - 2, Math.floor(t)), f = t - i, a = VIRIDIS[i], b = VIRIDIS[i + 1];
    return "rgb(" + [0, 1, 2].map(function (k) { return Math.round(a[k] + f * (b[k] - a[k])); }).join(",") + ")";
  }

  function niceTicks(lo, hi, n) {
    var raw = (hi - lo) / n, mag = Math.pow(10, Math.floor(Math.log10(raw))), r = raw / mag;
    var step = (r < 1.5 ? 1 : r < 3.5 ? 2 : r < 7.5 ? 5 : 10) * mag, out = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(+v.toFixed(10));
    return out;
  }

  function extent(paths, equal) {
    var e = [Infinity, -Infinity, Infinity, -Infinity];
    paths.forEach(function (p) {
      for (var i = 0; i < p.x.length; i++) {
        if (!finite(p.x[i]) || !finite(p.y[i])) continue;
        e[0] = Math.min(e[0], p.x[i]); e[1] = Math.max(e[1], p.x[i]);
        e[2] = Math.min(e[2], p.y[i]); e[3] = Math.max(e[3], p.y[i]);
      }
    });
    if (!isFinite(e[0])) return [-1, 1, -1, 1];
    var pad = 0.04 * Math.max(e[1] - e[0], e[3] - e[2], 1e-3);
    var padY = equal ? pad : 0.08 * Math.max(e[3] - e[2], 1e-3);
    return [e[0] - pad, e[1] + pad, e[2] - padY, e[3] + padY];
  }

  function renderXY(fig, s, box) {
    box.classList.add("tb-xy");
    var canvas = document.createElement("canvas"), legend = document.createElement("div");
    legend.className = "legend";
    box.appendChild(canvas); box.appendChild(legend);
    var paths = s.paths.map(function (p, i) {
      return { name: p.name, x: p.x, y: p.y, c: p.c || null, color: p.color || PALETTE[(i + 6) % PALETTE.length], dash: !!p.dash,
               points: !!p.points, on: true };
    });
    var M = { l: 46, r: s.color_label ? 64 : 12, t: 8, b: 30 };
    var equal = s.equal !== false;
    var full = extent(paths, equal), view = full.slice(), drag = null, W = 0, H = s.height, scale = 1, scaleY = 1, ox = 0, oy = 0;

    paths.forEach(function (p) {
      var item = document.createElement("span");
      item.innerHTML = "<i></i>";
      item.firstChild.style.background = p.c ? colormap(0.6) : p.color;
      item.appendChild(document.createTextNode(p.name));
      item.addEventListener("click", function () { p.on = !p.on; item.classList.toggle("off", !p.on); draw(); });
      legend.appendChild(item);
    });

    function layout() {
      W = box.clientWidth || 400;
      var dpr = window.devicePixelRatio || 1;
      canvas.width = W * dpr; canvas.height = H * dpr;
      canvas.style.width = W + "px"; canvas.style.height = H + "px";
      canvas.getContext("2d").setTransform(dpr, 0, 0, dpr, 0, 0);
      var pw = W - M.l - M.r, ph = H - M.t - M.b;
      scale = Math.min(pw / (view[1] - view[0]), ph / (view[3] - view[2]));
      scaleY = scale;
      if (!equal) { scale = pw / (view[1] - view[0]); scaleY = ph / (view[3] - view[2]); }
      ox = M.l + (pw - scale * (view[1] - view[0])) / 2 - scale * view[0];
      oy = M.t + (ph + scaleY * (view[3] - view[2])) / 2 + scaleY * view[2];
    }
    function px(x) { return ox + scale * x; }
    function py(y) { return oy - scaleY * y; }

    function draw() {
      layout();
      var ctx = canvas.getContext("2d"), pw = W - M.l - M.r, ph = H - M.t - M.b;
      ctx.clearRect(0, 0, W, H);
      ctx.font = "11px system-ui, sans-serif"; ctx.fillStyle = "#59636e"; ctx.strokeStyle = "#eaeef2"; ctx.lineWidth = 1;
      var x0 = (M.l - ox) / scale, x1 = (M.l + pw - ox) / scale, y0 = (oy - M.t - ph) / scaleY, y1 = (oy - M.t) / scaleY;
      ctx.textAlign = "center";
      niceTicks(x0, x1, Math.max(2, pw / 90)).forEach(function (v) {
        var X = Math.round(px(v)) + 0.5;
        ctx.beginPath(); ctx.moveTo(X, M.t); ctx.lineTo(X, M.t + ph); ctx.stroke();
        ctx.fillText(String(v), X, H - M.b + 13);
      });
      ctx.textAlign = "right";
      niceTicks(y0, y1, Math.max(2, ph / 60)).forEach(function (v) {
        var Y = Math.round(py(v)) + 0.5;
        ctx.beginPath(); ctx.moveTo(M.l, Y); ctx.lineTo(M.l + pw, Y); ctx.stroke();
        ctx.fillText(String(v), M.l - 4, Y + 4);
      });
      ctx.textAlign = "center";
      ctx.fillText(s.xlabel || "", M.l + pw / 2, H - 3);
      ctx.save(); ctx.translate(11, M.t + ph / 2); ctx.rotate(-Math.PI / 2); ctx.fillText(s.ylabel || "", 0, 0); ctx.restore();
      ctx.strokeStyle = "#d1d9e0"; ctx.strokeRect(M.l + 0.5, M.t + 0.5, pw, ph);

      ctx.save();
      ctx.beginPath(); ctx.rect(M.l, M.t, pw, ph); ctx.clip();
      paths.forEach(function (p) {
        if (!p.on) return;
        if (p.points) {  /* markers (cones): a dot per point */
          ctx.fillStyle = p.color;
          for (var j = 0; j < p.x.length; j++) {
            if (!finite(p.x[j]) || !finite(p.y[j])) continue;
            ctx.beginPath(); ctx.arc(px(p.x[j]), py(p.y[j]), 3, 0, 2 * Math.PI); ctx.fill();
          }
          return;
        }
        ctx.setLineDash(p.dash ? [5, 4] : []);
        ctx.lineWidth = p.c ? 2 : 1.2;
        var prev = false;
        if (!p.c) { ctx.strokeStyle = p.color; ctx.beginPath(); }
        for (var i = 0; i < p.x.length; i++) {
          var ok = finite(p.x[i]) && finite(p.y[i]);
          if (p.c) {
            if (ok && prev && finite(p.c[i])) {
              ctx.strokeStyle = colormap((p.c[i] - s.cmin) / ((s.cmax - s.cmin) || 1));
              ctx.beginPath(); ctx.moveTo(px(p.x[i - 1]), py(p.y[i - 1])); ctx.lineTo(px(p.x[i]), py(p.y[i])); ctx.stroke();
            }
          } else if (ok) {
            if (prev) ctx.lineTo(px(p.x[i]), py(p.y[i])); else ctx.moveTo(px(p.x[i]), py(p.y[i]));
          }
          prev = ok;
        }
        if (!p.c) ctx.stroke();
      });
      ctx.restore();

      if (s.color_label) {
        var bx = W - M.r + 14, bh = ph - 24;
        for (var k = 0; k < bh; k++) { ctx.fillStyle = colormap(1 - k / bh); ctx.fillRect(bx, M.t + 12 + k, 10, 1); }
        ctx.fillStyle = "#59636e"; ctx.textAlign = "left";
        ctx.fillText(fmt(s.cmax), bx + 13, M.t + 20);
        ctx.fillText(fmt(s.cmin), bx + 13, M.t + 12 + bh);
        ctx.fillText(s.color_label, W - M.r + 4, M.t + 6);
      }
      if (drag && drag.x1 !== undefined) {
        ctx.fillStyle = "rgba(0,0,0,0.07)";
        ctx.fillRect(Math.min(drag.x0, drag.x1), Math.min(drag.y0, drag.y1), Math.abs(drag.x1 - drag.x0), Math.abs(drag.y1 - drag.y0));
      }
    }
    function fmt(v) { return finite(v) ? (+v.toPrecision(3)).toString() : ""; }

    function pos(e) { var r = canvas.getBoundingClientRect(); return [e.clientX - r.left, e.clientY - r.top]; }
    canvas.addEventListener("mousedown", function (e) { var p = pos(e); drag = { x0: p[0], y0: p[1] }; });
    canvas.addEventListener("mousemove", function (e) { if (!drag) return; var p = pos(e); drag.x1 = p[0]; drag.y1 = p[1]; draw(); });
    window.addEventListener("mouseup", function () {
      if (!drag) return;
      var d = drag; drag = null;
      if (d.x1 !== undefined && Math.abs(d.x1 - d.x0) > 5 && Math.abs(d.y1 - d.y0) > 5) {
        var xa = (Math.min(d.x0, d.x1) - ox) / scale, xb = (Math.max(d.x0, d.x1) - ox) / scale;
        var ya = (oy - Math.max(d.y0, d.y1)) / scaleY, yb = (oy - Math.min(d.y0, d.y1)) / scaleY;
        view = [xa, xb, ya, yb];
      }
      draw();
    });
    canvas.addEventListener("dblclick", function () { view = full.slice(); draw(); });
    draw();
    return { resize: draw, view: function () { return view.slice(); } };
  }

  /* ---------- heat maps: failing columns out of view ---------- */

  /* a heat map too wide for its card scrolls sideways: a note above it says how many columns with a failing
     cell (td.outside) are out of view on either side, and a click on it scrolls to the nearest one */
  function watchHeat(fig) {
    var box = fig.querySelector(".scroll"), cells = fig.querySelectorAll("td.outside"), note;
    if (!box || !cells.length) return;
    note = document.createElement("div");
    note.className = "heat-off";
    box.parentNode.insertBefore(note, box);
    function hidden() {
      var b = box.getBoundingClientRect(), left = {}, right = {};
      Array.prototype.forEach.call(cells, function (td) {
        var r = td.getBoundingClientRect();
        if (r.left < b.left - 0.5) left[td.cellIndex] = td;
        else if (r.right > b.right + 0.5) right[td.cellIndex] = td;
      });
      return { left: Object.keys(left).map(function (k) { return left[k]; }),
               right: Object.keys(right).map(function (k) { return right[k]; }) };
    }
    function plural(n) { return n + " failing column" + (n > 1 ? "s" : ""); }
    function update() {
      var h = hidden(), parts = [];
      if (h.left.length) parts.push("← " + plural(h.left.length) + " out of view");
      if (h.right.length) parts.push(plural(h.right.length) + " out of view →");
      note.textContent = parts.length ? "✗ " + parts.join(" · ") + " (scroll the map or click here)" : "";
      note.hidden = !parts.length;
    }
    note.addEventListener("click", function () {
      var h = hidden(), b = box.getBoundingClientRect(), td = h.right.length ? h.right[0] : h.left[h.left.length - 1];
      if (!td) return;
      var r = td.getBoundingClientRect();
      box.scrollLeft += r.right > b.right ? r.right - b.right + 8 : r.left - b.left - 8;
    });
    box.addEventListener("scroll", update);
    window.addEventListener("resize", update);
    update();
  }

  /* ---------- lazy rendering and self-check ---------- */

  function render(entry) {
    if (entry.done) return;
    entry.done = true;
    try {
      var s = spec(entry.fig), box = entry.fig.querySelector(".tb-chart");
      entry.chart = s.kind === "xy" ? renderXY(entry.fig, s, box) : renderLine(entry.fig, s, box);
      entry.fig.setAttribute("data-rendered", "1");
    } catch (err) {
      window.__tbErrors.push("plot '" + entry.fig.getAttribute("data-title") + "': " + (err && err.stack || err));
    }
    selfcheck();
  }

  function attrs(name) {
    return Array.prototype.map.call(document.querySelectorAll("[" + name + "]"), function (e) { return e.getAttribute(name); });
  }

  function selfcheck() {
    var out = document.getElementById("selfcheck");
    if (!out) return;
    out.textContent = JSON.stringify({
      scenarios: attrs("data-scenario"),
      runs: attrs("data-run"),
      opened: document.querySelectorAll("details[open]").length,
      plots: figures.length,
      rendered: figures.filter(function (f) { return f.fig.querySelector("canvas"); }).length,
      errors: window.__tbErrors
    });
  }

  function start() {
    figures = Array.prototype.map.call(document.querySelectorAll("figure.tb-plot"), function (fig) { return { fig: fig, done: false }; });
    var eager = location.hash === "#selfcheck" || !("IntersectionObserver" in window);
    if (eager) {
      figures.forEach(render);
    } else {
      var io = new IntersectionObserver(function (items) {
        items.forEach(function (it) {
          if (!it.isIntersecting) return;
          io.unobserve(it.target);
          render(figures.find(function (f) { return f.fig === it.target; }));
        });
      }, { rootMargin: "400px 0px" });
      figures.forEach(function (f) {
        var r = f.fig.getBoundingClientRect();  /* the first screen draws at once, the rest when scrolled to */
        if (r.top < window.innerHeight + 400 && r.bottom > -400) render(f); else io.observe(f.fig);
      });
    }
    var timer = null;
    window.addEventListener("resize", function () {
      clearTimeout(timer);
      timer = setTimeout(function () { figures.forEach(function (f) { if (f.chart) f.chart.resize(); }); }, 150);
    });
    Array.prototype.forEach.call(document.querySelectorAll("figure.tb-heat"), watchHeat);
    reveal();
    selfcheck();
  }

  /* a link into a collapsed <details> (a sweep's run table) opens it first, then scrolls there */
  function reveal() {
    var id = decodeURIComponent(location.hash.slice(1)), el = id && document.getElementById(id);
    if (!el) return;
    var opened = false;
    for (var p = el.parentElement; p; p = p.parentElement) if (p.tagName === "DETAILS" && !p.open) { p.open = true; opened = true; }
    if (opened) el.scrollIntoView();
  }
  window.addEventListener("hashchange", reveal);

  /* for debugging and the browser test: the figures with their charts ({uplot} or {view()} once drawn) */
  window.tbReport = { figures: function () { return figures; } };

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", start); else start();
})();
