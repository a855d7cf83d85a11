// cosim live view: plots, picture and state of a running (or recorded) run.
// Plain ES2020, no dependencies; every request keeps location.search (the token).
"use strict";
(() => {
  const Q = location.search;
  const $ = (id) => document.getElementById(id);

  const WINDOWS = [0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10];
  const SPEEDS = [0.1, 0.25, 0.5, 1, 2, 5];
  const HIST_SECONDS = 60; // live history: at most 60 s of model time ...
  const HIST_POINTS = 20000; // ... or 20000 points, whichever is smaller
  const HIST_BUDGET = 4e6; // doubles for all columns together (memory cap)
  const RECEIVED_MAX = 100000;
  const FONT = "system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif";
  const LINE_COLOR = "#0969da";

  // Test hooks, kept up to date.
  const hook = {
    mode: null,
    meta: null,
    frames: 0,
    lastFrame: null,
    shownTime: null,
    pictures: 0,
    rate: 0,
    state: null,
    received: [], // model times t of the first 100000 frames received
    walls: [], // their server wall stamps ("wall"), the same frames
    arrivals: [], // performance.now() (ms) when each of those frames arrived in the page
    seek: null,
    renderMs: 0, // duration of the last render (status, values, picture, plots)
  };
  window.cosimLive = hook;

  let meta = null;
  let columns = [];
  let views = [];
  let selected = []; // boolean per column
  let plotted = []; // column indices, in column order
  let panels = []; // {col, canvas, ctx, w, h}
  let valueRows = []; // {col, cell, text}
  let viewCanvases = []; // {view, canvas, ctx, w, h, picH, barH, hasBars}
  let windowSec = 2;

  // Live state.
  let hist = null; // History
  let latest = null; // newest frame
  let runState = null;
  let es = null;
  const arrivals = []; // performance.now() of frame arrivals
  let arrivalsStart = 0;

  // Replay state.
  let data = null;
  let cur = 0; // row index shown
  let playing = false;
  let playT = 0;
  let lastTs = null;
  let speed = 1;
  let scrub = null;
  let playBtn = null;
  let scrubTime = null;

  // ---------------------------------------------------------------- helpers

  function setText(el, s) {
    if (el && el.textContent !== s) el.textContent = s;
  }

  function setClass(el, cls) {
    if (el && el.className !== cls) el.className = cls;
  }

  function colLabel(c) {
    return c.unit ? `${c.name} [${c.unit}]` : c.name;
  }

  function fmtValue(v) {
    if (v === null || v === undefined || typeof v !== "number" || !Number.isFinite(v)) return "-";
    return v.toPrecision(6);
  }

  function fmtShort(v) {
    if (!Number.isFinite(v)) return "-";
    if (v === 0) return "0";
    const a = Math.abs(v);
    if (a >= 1e6 || a < 1e-3) return v.toExponential(2);
    return String(Number(v.toPrecision(4)));
  }

  function num(x, d) {
    return typeof x === "number" && Number.isFinite(x) ? x : d;
  }

  function clamp(x, lo, hi) {
    return x < lo ? lo : x > hi ? hi : x;
  }

  function dpr() {
    return window.devicePixelRatio || 1;
  }

  function sizeCanvas(c, ctx, w, h) {
    const d = dpr();
    const W = Math.max(1, Math.round(w * d));
    const H = Math.max(1, Math.round(h * d));
    if (c.width !== W) c.width = W;
    if (c.height !== H) c.height = H;
    const hs = h + "px";
    if (c.style.height !== hs) c.style.height = hs;
    ctx.setTransform(d, 0, 0, d, 0, 0);
  }

  function niceStep(x) {
    // the largest of 1, 2, 5 times a power of ten not above x
    if (!(x > 0)) return 1;
    const p = Math.pow(10, Math.floor(Math.log10(x)));
    const m = x / p;
    return (m >= 5 ? 5 : m >= 2 ? 2 : 1) * p;
  }

  function niceTickStep(range, maxTicks) {
    const raw = range / Math.max(1, maxTicks);
    const p = Math.pow(10, Math.floor(Math.log10(raw)));
    const m = raw / p;
    return (m <= 1 ? 1 : m <= 2 ? 2 : m <= 5 ? 5 : 10) * p;
  }

  const STOPS = [
    [0x21, 0x66, 0xac], // 0: blue
    [0x7b, 0x32, 0x94], // 0.5: purple
    [0xb2, 0x18, 0x2b], // 1: red
  ];

  function levelColor(level) {
    if (typeof level !== "number" || !Number.isFinite(level)) return "#9aa0a6";
    const f = clamp(level, 0, 1) * 2;
    const i = Math.min(1, Math.floor(f));
    const u = f - i;
    const a = STOPS[i];
    const b = STOPS[i + 1];
    const c = (k) => Math.round(a[k] + (b[k] - a[k]) * u);
    return `rgb(${c(0)},${c(1)},${c(2)})`;
  }

  // ---------------------------------------------------------------- data sources

  // Live history: one shared ring of times and one ring per column.
  class History {
    constructor(ncols) {
      const cap = Math.max(1000, Math.min(HIST_POINTS, Math.floor(HIST_BUDGET / (ncols + 1))));
      this.cap = cap;
      this.ncols = ncols;
      this.t = new Float64Array(cap);
      this.v = [];
      for (let c = 0; c < ncols; c++) this.v.push(new Float64Array(cap));
      this.head = 0;
      this.len = 0;
    }
    n() {
      return this.len;
    }
    T(i) {
      return this.t[(this.head + i) % this.cap];
    }
    V(i, c) {
      return this.v[c][(this.head + i) % this.cap];
    }
    lastT() {
      return this.len ? this.T(this.len - 1) : NaN;
    }
    push(t, vals) {
      if (typeof t !== "number" || !Number.isFinite(t)) return;
      if (this.len) {
        const last = this.lastT();
        if (t < last) {
          this.head = 0; // model time went back: a new run
          this.len = 0;
        } else if (t === last) {
          return; // the same row again
        }
      }
      let idx;
      if (this.len < this.cap) {
        idx = (this.head + this.len) % this.cap;
        this.len++;
      } else {
        idx = this.head;
        this.head = (this.head + 1) % this.cap;
      }
      this.t[idx] = t;
      const nv = vals ? vals.length : 0;
      for (let c = 0; c < this.ncols; c++) {
        const x = c < nv ? vals[c] : null;
        this.v[c][idx] = typeof x === "number" ? x : NaN;
      }
      const lim = t - HIST_SECONDS;
      while (this.len > 1 && this.t[this.head] < lim) {
        this.head = (this.head + 1) % this.cap;
        this.len--;
      }
    }
  }

  // Replay rows as the same interface.
  function replaySource(d) {
    return {
      n: () => d.t.length,
      T: (i) => d.t[i],
      V: (i, c) => {
        const row = d.v[i];
        const x = row ? row[c] : null;
        return typeof x === "number" ? x : NaN;
      },
    };
  }
  let replaySrc = null;

  function source() {
    return meta && meta.mode === "replay" ? replaySrc : hist;
  }

  // first index with T(i) >= t
  function lowerBound(src, t) {
    let lo = 0;
    let hi = src.n();
    while (lo < hi) {
      const m = (lo + hi) >> 1;
      if (src.T(m) < t) lo = m + 1;
      else hi = m;
    }
    return lo;
  }

  // first index with T(i) > t
  function upperBound(src, t) {
    let lo = 0;
    let hi = src.n();
    while (lo < hi) {
      const m = (lo + hi) >> 1;
      if (src.T(m) <= t) lo = m + 1;
      else hi = m;
    }
    return lo;
  }

  // ---------------------------------------------------------------- selection

  function buildSelector() {
    const box = $("signals");
    box.textContent = "";
    const frag = document.createDocumentFragment();
    columns.forEach((c, i) => {
      const lab = document.createElement("label");
      lab.dataset.name = c.name;
      lab.dataset.search = colLabel(c).toLowerCase();
      const cb = document.createElement("input");
      cb.type = "checkbox";
      cb.value = String(i);
      cb.dataset.name = c.name;
      cb.checked = selected[i];
      const span = document.createElement("span");
      span.textContent = colLabel(c);
      lab.append(cb, span);
      frag.appendChild(lab);
    });
    box.appendChild(frag);
    box.addEventListener("change", (e) => {
      const cb = e.target;
      if (!cb || cb.type !== "checkbox") return;
      selected[Number(cb.value)] = cb.checked;
      selectionChanged();
    });
    $("filter").addEventListener("input", applyFilter);
    $("clear-signals").addEventListener("click", () => {
      selected.fill(false);
      syncCheckboxes();
      selectionChanged();
    });
    $("default-signals").addEventListener("click", () => {
      setDefaults();
      syncCheckboxes();
      selectionChanged();
    });
  }

  function setDefaults() {
    selected = columns.map(() => false);
    const byName = new Map();
    columns.forEach((c, i) => {
      if (!byName.has(c.name)) byName.set(c.name, i);
    });
    for (const n of meta.defaults || []) {
      if (byName.has(n)) selected[byName.get(n)] = true;
    }
  }

  function syncCheckboxes() {
    for (const cb of $("signals").querySelectorAll("input[type=checkbox]")) {
      cb.checked = selected[Number(cb.value)];
    }
  }

  function applyFilter() {
    const words = $("filter").value.toLowerCase().split(/\s+/).filter(Boolean);
    let shown = 0;
    for (const lab of $("signals").children) {
      const s = lab.dataset.search;
      const ok = words.every((w) => s.includes(w));
      lab.classList.toggle("hidden", !ok);
      if (ok) shown++;
    }
    updateCounts(shown);
  }

  function updateCounts(shown) {
    const n = plotted.length;
    const total = columns.length;
    const vis = shown === undefined ? total - $("signals").querySelectorAll("label.hidden").length : shown;
    setText($("signal-count"), `${n} of ${total} checked` + (vis < total ? `, ${vis} shown` : ""));
    setText($("plot-count"), n ? `${n} signal${n === 1 ? "" : "s"}` : "");
  }

  function selectionChanged() {
    plotted = [];
    selected.forEach((s, i) => {
      if (s) plotted.push(i);
    });
    buildPanels();
    buildValues();
    updateCounts();
    layoutPanels();
    schedule(true);
  }

  // ---------------------------------------------------------------- plots

  function buildPanels() {
    const box = $("plots");
    const keep = new Map(panels.map((p) => [p.col, p]));
    const next = [];
    for (const c of plotted) {
      let p = keep.get(c);
      if (!p) {
        const canvas = document.createElement("canvas");
        canvas.className = "plot";
        canvas.dataset.name = columns[c].name;
        p = { col: c, canvas, ctx: canvas.getContext("2d"), w: 0, h: 0, visible: true, stale: false };
        canvas._panel = p;
        if (plotObserver) plotObserver.observe(canvas);
      }
      next.push(p);
    }
    if (plotObserver) {
      const live = new Set(next);
      for (const p of panels) if (!live.has(p)) plotObserver.unobserve(p.canvas);
    }
    box.textContent = "";
    if (!next.length) {
      const d = document.createElement("div");
      d.className = "empty";
      d.textContent = "No signal checked: pick some on the left.";
      box.appendChild(d);
    }
    for (const p of next) box.appendChild(p.canvas);
    panels = next;
  }

  function layoutPanels() {
    const col = $("plots-col");
    const box = $("plots");
    const w = box.clientWidth;
    if (!w) return false;
    const avail = col.clientHeight - box.offsetTop + col.offsetTop - 12;
    const n = Math.max(1, panels.length);
    const h = Math.round(clamp(avail / n - 6, 72, 160));
    let changed = false;
    for (const p of panels) {
      const cw = p.canvas.clientWidth || w;
      if (p.w !== cw || p.h !== h) {
        p.w = cw;
        p.h = h;
        sizeCanvas(p.canvas, p.ctx, cw, h);
        changed = true;
      }
    }
    return changed;
  }

  function shownEnd() {
    if (!meta) return NaN;
    if (meta.mode === "replay") return data && data.t.length ? data.t[cur] : NaN;
    return hist && hist.n() ? hist.lastT() : NaN;
  }

  function drawPlots() {
    const src = source();
    const tEnd = shownEnd();
    let t0 = num(meta.start, NaN);
    if (src && src.n()) t0 = Number.isFinite(t0) ? Math.min(t0, src.T(0)) : src.T(0);
    if (!Number.isFinite(t0)) t0 = 0;
    let tA;
    if (Number.isFinite(tEnd)) tA = Math.max(tEnd - windowSec, t0);
    else tA = t0;
    const tB = tA + windowSec;
    let i0 = 0;
    let i1 = 0;
    if (src && src.n() && Number.isFinite(tEnd)) {
      i0 = lowerBound(src, tA);
      i1 = upperBound(src, tEnd);
    }
    for (const p of panels) {
      // panels scrolled out of sight are drawn when they come back
      if (!p.visible) {
        p.stale = true;
        continue;
      }
      p.stale = false;
      drawPanel(p, src, i0, i1, tA, tB, tEnd);
    }
  }

  const plotObserver = window.IntersectionObserver
    ? new IntersectionObserver(
        (entries) => {
          let redraw = false;
          for (const e of entries) {
            const p = e.target._panel;
            if (!p) continue;
            p.visible = e.isIntersecting;
            if (p.visible && p.stale) redraw = true;
          }
          if (redraw) schedule(false);
        },
        { root: document.getElementById("plots-col"), rootMargin: "200px 0px" }
      )
    : null;

  function drawPanel(p, src, i0, i1, tA, tB, tEnd) {
    const ctx = p.ctx;
    const w = p.w;
    const h = p.h;
    if (!w || !h) return;
    const c = p.col;
    const col = columns[c];
    const L = 56;
    const R = 8;
    const T = 18;
    const B = 15;
    const pw = Math.max(10, w - L - R);
    const ph = Math.max(10, h - T - B);
    ctx.clearRect(0, 0, w, h);

    // y range over the window
    let lo = Infinity;
    let hi = -Infinity;
    for (let i = i0; i < i1; i++) {
      const v = src.V(i, c);
      if (v < lo) lo = v;
      if (v > hi) hi = v;
    }
    const haveData = lo <= hi;
    let yLo;
    let yHi;
    if (!haveData) {
      yLo = 0;
      yHi = 1;
    } else if (lo === hi) {
      const d = Math.abs(lo) * 0.05 || 1;
      yLo = lo - d;
      yHi = hi + d;
    } else {
      const d = (hi - lo) * 0.06;
      yLo = lo - d;
      yHi = hi + d;
    }
    const sy = ph / (yHi - yLo);
    const Y = (v) => T + (yHi - v) * sy;
    const sx = pw / (tB - tA);
    const X = (t) => L + (t - tA) * sx;

    // title and newest value
    ctx.font = `600 11px ${FONT}`;
    ctx.textBaseline = "alphabetic";
    ctx.textAlign = "left";
    ctx.fillStyle = "#1f2328";
    ctx.fillText(colLabel(col), 6, 12, w - 120);
    if (i1 > i0) {
      ctx.font = `11px ${FONT}`;
      ctx.textAlign = "right";
      ctx.fillStyle = "#0b4f9c";
      const last = src.V(i1 - 1, c);
      ctx.fillText(fmtValue(Number.isFinite(last) ? last : null) + (col.unit ? " " + col.unit : ""), w - R, 12);
    }

    // frame
    ctx.strokeStyle = "#d0d7de";
    ctx.lineWidth = 1;
    ctx.strokeRect(L + 0.5, T + 0.5, pw - 1, ph - 1);

    // time ticks
    ctx.font = `10px ${FONT}`;
    ctx.fillStyle = "#656d76";
    ctx.textAlign = "center";
    ctx.textBaseline = "top";
    const step = niceTickStep(tB - tA, Math.max(2, Math.floor(pw / 70)));
    const dec = Math.max(0, Math.ceil(-Math.log10(step) - 1e-9));
    ctx.strokeStyle = "#eef0f2";
    ctx.beginPath();
    const k0 = Math.ceil(tA / step - 1e-9);
    for (let k = k0; k * step <= tB + 1e-12; k++) {
      const t = k * step;
      const x = Math.round(X(t)) + 0.5;
      ctx.moveTo(x, T + 1);
      ctx.lineTo(x, T + ph - 1);
      let lx = x;
      if (k === k0 && x - L < 12) lx = Math.max(x, L + 10);
      ctx.fillText(t.toFixed(dec), lx, T + ph + 2);
    }
    ctx.stroke();

    if (haveData) {
      // min / max labels and guides
      ctx.strokeStyle = "#e3e6ea";
      ctx.setLineDash([3, 3]);
      ctx.beginPath();
      const yh = Math.round(Y(hi)) + 0.5;
      const yl = Math.round(Y(lo)) + 0.5;
      ctx.moveTo(L, yh);
      ctx.lineTo(L + pw, yh);
      if (lo !== hi) {
        ctx.moveTo(L, yl);
        ctx.lineTo(L + pw, yl);
      }
      ctx.stroke();
      ctx.setLineDash([]);
      if (yLo < 0 && yHi > 0) {
        ctx.strokeStyle = "#c8ccd1";
        ctx.beginPath();
        const y0 = Math.round(Y(0)) + 0.5;
        ctx.moveTo(L, y0);
        ctx.lineTo(L + pw, y0);
        ctx.stroke();
      }
      ctx.fillStyle = "#444c56";
      ctx.textAlign = "right";
      ctx.textBaseline = "middle";
      ctx.font = `10px ${FONT}`;
      if (lo === hi) {
        ctx.fillText(fmtShort(hi), L - 4, yh);
      } else {
        ctx.fillText(fmtShort(hi), L - 4, clamp(yh, T + 5, T + ph - 5));
        ctx.fillText(fmtShort(lo), L - 4, clamp(yl, T + 5, T + ph - 5));
      }

      // the series, clipped, at most ~2 points per pixel column
      ctx.save();
      ctx.beginPath();
      ctx.rect(L, T, pw, ph);
      ctx.clip();
      ctx.strokeStyle = LINE_COLOR;
      ctx.lineWidth = 1.25;
      ctx.lineJoin = "round";
      ctx.beginPath();
      const s0 = i0 > 0 ? i0 - 1 : i0;
      const count = i1 - s0;
      let pen = false;
      if (count <= 2 * pw) {
        for (let i = s0; i < i1; i++) {
          const v = src.V(i, c);
          if (v !== v) {
            pen = false;
            continue;
          }
          const x = X(src.T(i));
          const y = Y(v);
          if (pen) ctx.lineTo(x, y);
          else ctx.moveTo(x, y);
          pen = true;
        }
        if (count === 1 && pen) {
          const v = src.V(s0, c);
          const x = X(src.T(s0));
          ctx.moveTo(x - 1.5, Y(v));
          ctx.lineTo(x + 1.5, Y(v));
        }
      } else {
        let pc = -1e9;
        let mn = 0;
        let mx = 0;
        let imn = 0;
        let imx = 0;
        const flush = () => {
          if (pc === -1e9) return;
          const x = L + pc + 0.5;
          const a = imn <= imx ? mn : mx;
          const b = imn <= imx ? mx : mn;
          if (pen) ctx.lineTo(x, Y(a));
          else ctx.moveTo(x, Y(a));
          ctx.lineTo(x, Y(b));
          pen = true;
        };
        for (let i = s0; i < i1; i++) {
          const v = src.V(i, c);
          if (v !== v) {
            flush();
            pc = -1e9;
            pen = false;
            continue;
          }
          const px = Math.floor((src.T(i) - tA) * sx);
          if (px !== pc) {
            flush();
            pc = px;
            mn = mx = v;
            imn = imx = i;
          } else {
            if (v < mn) {
              mn = v;
              imn = i;
            }
            if (v > mx) {
              mx = v;
              imx = i;
            }
          }
        }
        flush();
      }
      ctx.stroke();
      ctx.restore();
    } else {
      ctx.fillStyle = "#8c959f";
      ctx.textAlign = "center";
      ctx.textBaseline = "middle";
      ctx.font = `11px ${FONT}`;
      ctx.fillText("no data", L + pw / 2, T + ph / 2);
    }

    // cursor at the shown time when the window is not yet full
    if (Number.isFinite(tEnd) && tEnd < tB - (tB - tA) * 1e-6) {
      const x = Math.round(X(tEnd)) + 0.5;
      ctx.strokeStyle = "rgba(207,34,46,0.5)";
      ctx.lineWidth = 1;
      ctx.beginPath();
      ctx.moveTo(x, T);
      ctx.lineTo(x, T + ph);
      ctx.stroke();
    }
  }

  // ---------------------------------------------------------------- values table

  function buildValues() {
    const table = $("values");
    table.textContent = "";
    const tbody = document.createElement("tbody");
    valueRows = [];
    for (const c of plotted) {
      const col = columns[c];
      const tr = document.createElement("tr");
      tr.dataset.name = col.name;
      const a = document.createElement("td");
      a.textContent = col.name;
      const b = document.createElement("td");
      b.className = "value";
      b.textContent = "-";
      const u = document.createElement("td");
      u.textContent = col.unit || "";
      tr.append(a, b, u);
      tbody.appendChild(tr);
      valueRows.push({ col: c, cell: b, text: "-" });
    }
    table.appendChild(tbody);
  }

  function shownRow() {
    if (!meta) return null;
    if (meta.mode === "replay") {
      if (!data || !data.t.length) return null;
      return { t: data.t[cur], v: data.v[cur] || [], pic: (data.pic && data.pic[cur]) || [] };
    }
    return latest;
  }

  function updateValues(row) {
    const v = row ? row.v || [] : [];
    for (const r of valueRows) {
      const s = row ? fmtValue(v[r.col]) : "-";
      if (r.text !== s) {
        r.cell.textContent = s;
        r.text = s;
      }
    }
    setText($("values-time"), row ? String(row.t) : "-");
  }

  // ---------------------------------------------------------------- status bar

  function showState(state, message, cls) {
    const el = $("state");
    setText(el, message ? `${state}: ${message}` : state);
    setClass(el, "state-" + (cls || state));
  }

  function currentRate() {
    const now = performance.now();
    while (arrivalsStart < arrivals.length && arrivals[arrivalsStart] < now - 1000) arrivalsStart++;
    if (arrivalsStart > 2000) {
      arrivals.splice(0, arrivalsStart);
      arrivalsStart = 0;
    }
    return arrivals.length - arrivalsStart;
  }

  function updateRate() {
    if (!meta || meta.mode !== "live") return;
    hook.rate = currentRate();
    setText($("update-rate"), `${hook.rate} frames/s`);
  }

  function linkText(l) {
    const rate = Number.isFinite(l.success_rate) ? (l.success_rate * 100).toFixed(1) : "-";
    const rt = Number.isFinite(l.round_trip_us) ? l.round_trip_us.toFixed(0) : "-";
    let s = `${l.instance || "link"}: ${l.verdict || "?"}, success ${rate} %, losses ${num(l.losses, "-")}, round trip ${rt} us`;
    if (l.connected === false) s += ", not connected";
    return s;
  }

  function updateStatus(row) {
    setText($("model-time"), row && Number.isFinite(row.t) ? row.t.toFixed(4) + " s" : "-");
    if (meta.mode !== "live") return;
    const f = latest;
    if (!f) return;
    setText($("rtf"), Number.isFinite(f.rtf) ? f.rtf.toFixed(3) + "x" : "-");
    setText($("missed"), `missed ${num(f.missed, "-")} of ${num(f.steps, "-")} steps`);
    setText($("late"), Number.isFinite(f.late_us) ? f.late_us.toFixed(1) + " us" : "-");
    const link = $("link");
    if (f.link) {
      setText(link, linkText(f.link));
      const v = f.link.verdict;
      setClass(link, v === "ok" || v === "degraded" || v === "lost" ? "link-" + v : "");
      link.title = `hardware link; late replies ${num(f.link.late, "-")}`;
    } else {
      setText(link, "no hardware link");
      setClass(link, "");
    }
  }

  // ---------------------------------------------------------------- picture

  function buildViews() {
    const box = $("views");
    box.textContent = "";
    viewCanvases = [];
    for (const v of views) {
      const canvas = document.createElement("canvas");
      canvas.className = "view";
      canvas.dataset.view = v.name;
      box.appendChild(canvas);
      viewCanvases.push({ view: v, canvas, ctx: canvas.getContext("2d"), w: 0, h: 0, picH: 0, barH: 0, hasBars: false });
    }
  }

  function viewBounds(v) {
    const b = Array.isArray(v.bounds) && v.bounds.length === 4 ? v.bounds.map(Number) : [-1, -1, 1, 1];
    if (!(b[2] > b[0])) b[2] = b[0] + 1;
    if (!(b[3] > b[1])) b[3] = b[1] + 1;
    return b;
  }

  function layoutViews() {
    const box = $("views");
    const w = box.clientWidth;
    if (!w) return false;
    let changed = false;
    for (const vc of viewCanvases) {
      const b = viewBounds(vc.view);
      const aspect = (b[3] - b[1]) / (b[2] - b[0]);
      const maxH = Math.max(200, Math.round(window.innerHeight * (viewCanvases.length > 1 ? 0.4 : 0.58)));
      // A view of bars only (muscles) needs no picture area, only its title.
      const picH = vc.view.bars ? 22 : Math.round(clamp(w * aspect, 120, maxH));
      const barH = vc.hasBars ? 92 : 0;
      const cw = vc.canvas.clientWidth || w;
      if (vc.w !== cw || vc.picH !== picH || vc.barH !== barH) {
        vc.w = cw;
        vc.picH = picH;
        vc.barH = barH;
        vc.h = picH + barH;
        sizeCanvas(vc.canvas, vc.ctx, cw, vc.h);
        changed = true;
      }
    }
    return changed;
  }

  function drawPictures(row) {
    const pic = row && Array.isArray(row.pic) ? row.pic : [];
    let relayout = false;
    viewCanvases.forEach((vc, k) => {
      const items = Array.isArray(pic[k]) ? pic[k] : [];
      if (!vc.hasBars && items.some((it) => it && it.type === "bar")) {
        vc.hasBars = true;
        relayout = true;
      }
    });
    if (relayout) layoutViews();
    viewCanvases.forEach((vc, k) => drawView(vc, Array.isArray(pic[k]) ? pic[k] : []));
    hook.pictures++;
  }

  function fmtLength(len, unit) {
    const r = (x) => String(Number(x.toPrecision(3)));
    if (unit === "m") {
      if (len >= 1) return r(len) + " m";
      if (len >= 0.01) return r(len * 100) + " cm";
      return r(len * 1000) + " mm";
    }
    return r(len) + (unit ? " " + unit : "");
  }

  function polyPoints(pts) {
    return Array.isArray(pts) ? pts.filter((_, i) => i < pts.length - (pts.length % 2)) : [];
  }

  function strokePoly(ctx, pts, X, Z) {
    ctx.beginPath();
    let pen = false;
    for (let i = 0; i + 1 < pts.length; i += 2) {
      const x = pts[i];
      const z = pts[i + 1];
      if (typeof x !== "number" || typeof z !== "number" || !Number.isFinite(x) || !Number.isFinite(z)) {
        pen = false;
        continue;
      }
      if (pen) ctx.lineTo(X(x), Z(z));
      else ctx.moveTo(X(x), Z(z));
      pen = true;
    }
    ctx.stroke();
  }

  function polyMid(pts) {
    // the point at half the polyline's length
    const n = Math.floor(pts.length / 2);
    if (n === 0) return null;
    if (n === 1) return [pts[0], pts[1]];
    let total = 0;
    for (let i = 1; i < n; i++) total += Math.hypot(pts[2 * i] - pts[2 * i - 2], pts[2 * i + 1] - pts[2 * i - 1]);
    let half = total / 2;
    for (let i = 1; i < n; i++) {
      const d = Math.hypot(pts[2 * i] - pts[2 * i - 2], pts[2 * i + 1] - pts[2 * i - 1]);
      if (d >= half && d > 0) {
        const u = half / d;
        return [pts[2 * i - 2] + (pts[2 * i] - pts[2 * i - 2]) * u, pts[2 * i - 1] + (pts[2 * i + 1] - pts[2 * i - 1]) * u];
      }
      half -= d;
    }
    return [pts[0], pts[1]];
  }

  function drawView(vc, items) {
    const ctx = vc.ctx;
    const w = vc.w;
    const picH = vc.picH;
    if (!w || !picH) return;
    const b = viewBounds(vc.view);
    const unit = vc.view.unit || "";
    const m = 12;
    const xr = b[2] - b[0];
    const zr = b[3] - b[1];
    const s = Math.min((w - 2 * m) / xr, (picH - 2 * m) / zr);
    const ox = (w - xr * s) / 2;
    const oy = (picH - zr * s) / 2;
    const X = (x) => ox + (x - b[0]) * s;
    const Z = (z) => oy + (b[3] - z) * s;
    ctx.clearRect(0, 0, w, vc.h);

    // the bounds, faint
    ctx.fillStyle = "#fbfcfd";
    ctx.fillRect(X(b[0]), Z(b[3]), xr * s, zr * s);
    ctx.strokeStyle = "#eceff2";
    ctx.lineWidth = 1;
    ctx.strokeRect(Math.round(X(b[0])) + 0.5, Math.round(Z(b[3])) + 0.5, Math.round(xr * s) - 1, Math.round(zr * s) - 1);

    ctx.save();
    ctx.beginPath();
    ctx.rect(0, 0, w, picH);
    ctx.clip();
    ctx.lineCap = "round";
    ctx.lineJoin = "round";

    const bars = [];
    // grounds first, so everything stands on them
    for (const it of items) {
      if (it && it.type === "ground") drawGround(ctx, it, Z, w, picH);
    }
    for (const it of items) {
      if (!it || typeof it !== "object") continue;
      switch (it.type) {
        case "line": {
          const pts = polyPoints(it.pts);
          ctx.strokeStyle = typeof it.color === "string" ? it.color : "#3d444d";
          ctx.lineWidth = Math.max(1.5, num(it.width, 0) * s);
          strokePoly(ctx, pts, X, Z);
          break;
        }
        case "muscle": {
          const pts = polyPoints(it.pts);
          const col = levelColor(it.level);
          ctx.strokeStyle = col;
          ctx.lineWidth = 4;
          strokePoly(ctx, pts, X, Z);
          if (it.label) {
            const mid = polyMid(pts);
            if (mid && Number.isFinite(mid[0]) && Number.isFinite(mid[1])) {
              ctx.font = `10px ${FONT}`;
              ctx.textAlign = "left";
              ctx.textBaseline = "middle";
              ctx.fillStyle = col;
              ctx.fillText(String(it.label), X(mid[0]) + 6, Z(mid[1]));
            }
          }
          break;
        }
        case "arrow":
          drawArrow(ctx, it, X, Z);
          break;
        case "text": {
          const at = Array.isArray(it.at) ? it.at : null;
          if (at && Number.isFinite(at[0]) && Number.isFinite(at[1])) {
            ctx.font = `11px ${FONT}`;
            ctx.textAlign = "left";
            ctx.textBaseline = "middle";
            ctx.fillStyle = "#1f2328";
            ctx.fillText(String(it.text ?? ""), X(at[0]), Z(at[1]));
          }
          break;
        }
        case "bar":
          bars.push(it);
          break;
        default:
          break;
      }
    }

    // view name
    ctx.font = `600 11px ${FONT}`;
    ctx.textAlign = "left";
    ctx.textBaseline = "top";
    ctx.fillStyle = "#656d76";
    ctx.fillText(vc.view.name || "", 6, 5);

    if (vc.view.bars) {
      ctx.restore();
      if (vc.barH) drawBars(ctx, bars, w, picH, vc.barH);
      return;
    }
    // scale bar, bottom right
    const len = niceStep(xr / 5);
    const px = len * s;
    const x1 = w - m;
    const x0 = x1 - px;
    const y = picH - 10;
    ctx.strokeStyle = "#444c56";
    ctx.lineWidth = 1;
    ctx.lineCap = "butt";
    ctx.beginPath();
    ctx.moveTo(x0, y - 3);
    ctx.lineTo(x0, y);
    ctx.lineTo(x1, y);
    ctx.lineTo(x1, y - 3);
    ctx.stroke();
    ctx.font = `10px ${FONT}`;
    ctx.fillStyle = "#444c56";
    ctx.textAlign = "center";
    ctx.textBaseline = "bottom";
    ctx.fillText(fmtLength(len, unit), (x0 + x1) / 2, y - 2);
    ctx.restore();

    if (vc.barH) drawBars(ctx, bars, w, picH, vc.barH);
  }

  function drawGround(ctx, it, Z, w, picH) {
    const z = it.z;
    if (typeof z !== "number" || !Number.isFinite(z)) return;
    const y = Math.round(Z(z)) + 0.5;
    ctx.save();
    ctx.beginPath();
    ctx.rect(0, y, w, Math.max(0, picH - y));
    ctx.clip();
    ctx.strokeStyle = "#9aa0a6";
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (let x = -12; x < w + 12; x += 7) {
      ctx.moveTo(x + 10, y);
      ctx.lineTo(x, y + 10);
    }
    ctx.stroke();
    ctx.restore();
    ctx.strokeStyle = "#57606a";
    ctx.lineWidth = 1.5;
    ctx.beginPath();
    ctx.moveTo(0, y);
    ctx.lineTo(w, y);
    ctx.stroke();
    if (it.label) {
      ctx.font = `10px ${FONT}`;
      ctx.textAlign = "left";
      ctx.textBaseline = "bottom";
      ctx.fillStyle = "#57606a";
      ctx.fillText(String(it.label), 6, y - 3);
    }
  }

  function drawArrow(ctx, it, X, Z) {
    const f = it.from;
    const v = it.vec;
    if (!Array.isArray(f) || !Array.isArray(v)) return;
    if (![f[0], f[1], v[0], v[1]].every((x) => typeof x === "number" && Number.isFinite(x))) return;
    const x0 = X(f[0]);
    const y0 = Z(f[1]);
    const x1 = X(f[0] + v[0]);
    const y1 = Z(f[1] + v[1]);
    const len = Math.hypot(x1 - x0, y1 - y0);
    const col = typeof it.color === "string" ? it.color : "#1a7f37";
    ctx.strokeStyle = col;
    ctx.fillStyle = col;
    let ux = 1;
    let uy = 0;
    if (len >= 1) {
      ux = (x1 - x0) / len;
      uy = (y1 - y0) / len;
      const hl = Math.min(9, len * 0.6);
      const hw = hl * 0.5;
      ctx.lineWidth = 2;
      ctx.lineCap = "round";
      ctx.beginPath();
      ctx.moveTo(x0, y0);
      ctx.lineTo(x1 - ux * hl * 0.8, y1 - uy * hl * 0.8);
      ctx.stroke();
      ctx.beginPath();
      ctx.moveTo(x1, y1);
      ctx.lineTo(x1 - ux * hl - uy * hw, y1 - uy * hl + ux * hw);
      ctx.lineTo(x1 - ux * hl + uy * hw, y1 - uy * hl - ux * hw);
      ctx.closePath();
      ctx.fill();
    } else {
      ctx.beginPath();
      ctx.arc(x0, y0, 2, 0, 2 * Math.PI);
      ctx.fill();
    }
    if (it.label) {
      ctx.font = `10px ${FONT}`;
      ctx.textBaseline = "middle";
      ctx.textAlign = ux >= -0.2 ? "left" : "right";
      ctx.fillText(String(it.label), x1 + ux * 5 + (Math.abs(ux) < 0.2 ? 5 : 0), y1 + uy * 7);
    }
  }

  function fitText(ctx, s, maxW) {
    if (ctx.measureText(s).width <= maxW) return s;
    let lo = 0;
    let hi = s.length;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (ctx.measureText(s.slice(0, mid) + "…").width <= maxW) lo = mid;
      else hi = mid - 1;
    }
    return s.slice(0, lo) + "…";
  }

  function drawBars(ctx, bars, w, top, barH) {
    ctx.strokeStyle = "#e3e6ea";
    ctx.lineWidth = 1;
    ctx.beginPath();
    ctx.moveTo(6, top + 0.5);
    ctx.lineTo(w - 6, top + 0.5);
    ctx.stroke();
    const n = bars.length;
    if (!n) return;
    const m = 10;
    const slot = (w - 2 * m) / n;
    const bw = clamp(slot * 0.55, 4, 36);
    const base = top + barH - 18;
    const maxH = barH - 18 - 16;
    bars.forEach((it, i) => {
      const cx = m + slot * (i + 0.5);
      const lvl = typeof it.level === "number" && Number.isFinite(it.level) ? clamp(it.level, 0, 1) : 0;
      const hgt = lvl * maxH;
      ctx.fillStyle = "#f0f2f4";
      ctx.fillRect(cx - bw / 2, base - maxH, bw, maxH);
      ctx.fillStyle = levelColor(it.level);
      ctx.fillRect(cx - bw / 2, base - hgt, bw, hgt);
      ctx.font = `10px ${FONT}`;
      ctx.textAlign = "center";
      ctx.fillStyle = "#1f2328";
      ctx.textBaseline = "bottom";
      if (it.value !== undefined && it.value !== null) ctx.fillText(fitText(ctx, String(it.value), slot - 2), cx, base - hgt - 2);
      ctx.textBaseline = "top";
      ctx.fillStyle = "#57606a";
      if (it.label) ctx.fillText(fitText(ctx, String(it.label), slot - 2), cx, base + 3);
    });
  }

  // ---------------------------------------------------------------- rendering

  let pending = false;
  let dirtyFrame = false;
  let dirtyPlots = false;
  // At most meta.draw_hz redraws a second (25, or fewer where the server says the
  // run shares a small machine with this browser; `?draw=N` in the address
  // overrides): the rows still arrive at 50/s and all go into the plots, but
  // drawing is the page's main cost.
  let MIN_RENDER_MS = 40;
  let lastRender = -1e9;

  function schedule(frame) {
    if (frame) dirtyFrame = true;
    dirtyPlots = true;
    if (!pending) {
      pending = true;
      const wait = lastRender + MIN_RENDER_MS - performance.now();
      if (wait > 0) setTimeout(() => requestAnimationFrame(renderNow), wait);
      else requestAnimationFrame(renderNow);
    }
  }

  function renderNow() {
    pending = false;
    if (!meta) return;
    const t0 = performance.now();
    lastRender = t0;
    const row = shownRow();
    if (dirtyFrame) {
      dirtyFrame = false;
      hook.shownTime = row ? row.t : null;
      updateStatus(row);
      updateValues(row);
      drawPictures(row);
      if (meta.mode === "replay") {
        if (scrubTime) setText(scrubTime, row ? row.t.toFixed(4) + " s" : "-");
        hook.lastFrame = row; // {t, v, pic} of the row shown
      }
    }
    if (dirtyPlots) {
      dirtyPlots = false;
      drawPlots();
    }
    updateRate();
    hook.renderMs = performance.now() - t0;
  }

  function relayout() {
    const a = layoutPanels();
    const b = layoutViews();
    if (a) schedule(false);
    if (b) schedule(true);
  }

  // ---------------------------------------------------------------- live

  function onFrame(f) {
    if (!f || typeof f !== "object") return;
    hook.frames++;
    if (hook.received.length < RECEIVED_MAX) {
      hook.received.push(f.t);
      hook.walls.push(f.wall);
      hook.arrivals.push(performance.now());
    }
    arrivals.push(performance.now());
    hist.push(f.t, f.v);
    latest = f;
    hook.lastFrame = f; // the frame as received: t, v, pic, wall, steps, ...
    hook.rate = currentRate();
    schedule(true);
  }

  function startLive() {
    hist = new History(columns.length);
    setText($("update-rate"), "0 frames/s");
    setText($("link"), "no hardware link");
    showState("waiting");
    es = new EventSource("events" + Q);
    es.addEventListener("frame", (e) => {
      let f;
      try {
        f = JSON.parse(e.data);
      } catch (err) {
        return;
      }
      onFrame(f);
    });
    es.addEventListener("state", (e) => {
      let s;
      try {
        s = JSON.parse(e.data);
      } catch (err) {
        return;
      }
      if (!s || typeof s.state !== "string") return;
      runState = s.state;
      hook.state = s.state;
      showState(s.state, s.message || "");
      if (s.state === "finished" || s.state === "failed") {
        es.close();
        // The last row at once, not after the draw rate's wait.
        dirtyFrame = true;
        dirtyPlots = true;
        renderNow();
      }
    });
    es.addEventListener("error", () => {
      if (runState === "finished" || runState === "failed") {
        es.close();
        return;
      }
      if (es.readyState === EventSource.CLOSED) showState("connection lost", "", "lost");
      else showState("connection lost", "retrying", "lost");
    });
    setInterval(updateRate, 500);
  }

  // ---------------------------------------------------------------- replay

  function nearestIndex(t) {
    const n = data.t.length;
    if (!n) return 0;
    const i = lowerBound(replaySrc, t);
    if (i <= 0) return 0;
    if (i >= n) return n - 1;
    return t - data.t[i - 1] <= data.t[i] - t ? i - 1 : i;
  }

  function setIndex(i) {
    const n = data.t.length;
    cur = clamp(Math.round(i), 0, Math.max(0, n - 1));
    if (scrub && Number(scrub.value) !== cur) scrub.value = String(cur);
  }

  function setPlaying(on) {
    playing = on;
    setText(playBtn, on ? "pause" : "play");
    if (on) {
      lastTs = null;
      requestAnimationFrame(tick);
    }
  }

  function tick(ts) {
    if (!playing) return;
    const n = data.t.length;
    if (lastTs === null) lastTs = ts;
    const dt = Math.min(0.25, Math.max(0, (ts - lastTs) / 1000));
    lastTs = ts;
    playT += dt * speed;
    const tLast = data.t[n - 1];
    if (playT >= tLast) {
      playT = tLast;
      if (cur !== n - 1) {
        setIndex(n - 1);
        schedule(true);
      }
      setPlaying(false);
      return;
    }
    const i = Math.max(0, upperBound(replaySrc, playT) - 1);
    if (i !== cur) {
      setIndex(i);
      schedule(true);
    }
    requestAnimationFrame(tick);
  }

  function buildReplayBar() {
    const bar = $("replay-bar");
    bar.textContent = "";
    playBtn = document.createElement("button");
    playBtn.id = "play";
    playBtn.type = "button";
    playBtn.textContent = "play";
    scrub = document.createElement("input");
    scrub.type = "range";
    scrub.id = "scrub";
    scrub.min = "0";
    scrub.max = String(Math.max(0, data.t.length - 1));
    scrub.step = "1";
    scrub.value = "0";
    scrubTime = document.createElement("span");
    scrubTime.className = "scrub-time";
    const sl = document.createElement("label");
    sl.textContent = "speed ";
    const sp = document.createElement("select");
    sp.id = "speed";
    for (const v of SPEEDS) {
      const o = document.createElement("option");
      o.value = String(v);
      o.textContent = v + "x";
      if (v === 1) o.selected = true;
      sp.appendChild(o);
    }
    sl.appendChild(sp);
    bar.append(playBtn, scrub, scrubTime, sl);
    bar.hidden = false;

    scrub.addEventListener("input", () => {
      setIndex(Number(scrub.value));
      playT = data.t[cur];
      schedule(true);
    });
    sp.addEventListener("change", () => {
      speed = Number(sp.value) || 1;
    });
    playBtn.addEventListener("click", () => {
      const n = data.t.length;
      if (!n) return;
      if (playing) {
        setPlaying(false);
        return;
      }
      if (cur >= n - 1) {
        setIndex(0);
        schedule(true);
      }
      playT = data.t[cur];
      setPlaying(true);
    });
    document.addEventListener("keydown", (e) => {
      const tg = e.target;
      if (e.key !== " " || tg === playBtn) return;
      if (tg && (tg.tagName === "SELECT" || (tg.tagName === "INPUT" && tg.type !== "range" && tg.type !== "checkbox"))) return;
      e.preventDefault();
      playBtn.click();
    });
  }

  async function startReplay() {
    showState("replay", "loading");
    const r = await fetch("data" + Q, { cache: "no-store" });
    if (!r.ok) throw new Error(`data: HTTP ${r.status}`);
    const d = await r.json();
    data = {
      t: Array.isArray(d.t) ? d.t : [],
      v: Array.isArray(d.v) ? d.v : [],
      pic: Array.isArray(d.pic) ? d.pic : [],
    };
    replaySrc = replaySource(data);
    for (const id of ["rtf", "missed", "late", "link", "update-rate"]) {
      setText($(id), "-");
      $(id).classList.add("na");
    }
    hook.state = "replay";
    showState("replay");
    setText($("run-info"), $("run-info").textContent + ` · ${data.t.length} rows`);
    buildReplayBar();
    setIndex(0);
    playT = data.t.length ? data.t[0] : 0;
    hook.seek = (t) => {
      if (!data.t.length) return null;
      setIndex(nearestIndex(Number(t)));
      playT = data.t[cur];
      dirtyFrame = true;
      dirtyPlots = true;
      renderNow();
      return hook.shownTime;
    };
    schedule(true);
  }

  // ---------------------------------------------------------------- start

  function runInfo(m) {
    const parts = [m.mode];
    if (Number.isFinite(m.start) && Number.isFinite(m.stop)) parts.push(`${m.start} to ${m.stop} s`);
    if (Number.isFinite(m.step)) parts.push(m.step < 1 ? `step ${Number((m.step * 1000).toPrecision(6))} ms` : `step ${m.step} s`);
    if (m.paced === true) parts.push(Number.isFinite(m.slowdown) && m.slowdown !== 1 ? `paced, slowdown ${m.slowdown}x` : "paced");
    else if (m.paced === false) parts.push("not paced");
    return parts.join(" · ");
  }

  function defaultWindow(m) {
    let d = num(m.stop, NaN) - num(m.start, NaN);
    if (!(d > 0)) d = 2;
    const target = Math.min(2, d);
    for (const w of WINDOWS) if (w >= target - 1e-12) return w;
    return WINDOWS[WINDOWS.length - 1];
  }

  async function main() {
    const r = await fetch("meta" + Q, { cache: "no-store" });
    if (!r.ok) throw new Error(`meta: HTTP ${r.status}`);
    meta = await r.json();
    hook.meta = meta;
    const drawHz = Number(new URLSearchParams(Q).get("draw")) || Number(meta.draw_hz) || 25;
    MIN_RENDER_MS = 1000 / Math.min(60, Math.max(1, drawHz));
    hook.mode = meta.mode;
    columns = Array.isArray(meta.columns) ? meta.columns.map((c) => ({ name: String(c.name), unit: c.unit ? String(c.unit) : "" })) : [];
    views = Array.isArray(meta.views) ? meta.views : [];
    const title = meta.title || "cosim";
    document.title = `${title} · cosim ${meta.mode === "replay" ? "replay" : "live"}`;
    setText($("title"), title);
    setText($("run-info"), runInfo(meta));

    windowSec = defaultWindow(meta);
    const ws = $("window");
    ws.value = String(windowSec);
    ws.addEventListener("change", () => {
      windowSec = Number(ws.value) || windowSec;
      schedule(false);
    });

    setDefaults();
    buildSelector();
    buildViews();
    selectionChanged();
    layoutViews();

    let raf = 0;
    const onResize = () => {
      if (raf) return;
      raf = requestAnimationFrame(() => {
        raf = 0;
        relayout();
      });
    };
    window.addEventListener("resize", onResize);
    if (window.ResizeObserver) {
      const ro = new ResizeObserver(onResize);
      ro.observe($("plots"));
      ro.observe($("views"));
    }

    if (meta.mode === "replay") await startReplay();
    else startLive();
    schedule(true);
  }

  main().catch((err) => {
    showState("failed", "page: " + (err && err.message ? err.message : String(err)));
    console.error(err);
  });
})();
