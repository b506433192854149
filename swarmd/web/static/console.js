// swarmd console (issue 14): the page side of swarmd/web/CONSOLE.md.
// One WebSocket brings JSON messages and one binary frame per tick; the frame is read through
// typed-array views (no object per vehicle), drawn on one canvas by one requestAnimationFrame
// loop, and the panels are refreshed a few times a second at most.
(() => {
  "use strict";

  const $ = (id) => document.getElementById(id);

  // ---------------------------------------------------------------- constants
  const MODE_COLOURS = {
    foraging: "#2e7d32", evading: "#ef6c00", reuniting: "#1565c0", pursuing: "#6a1b9a",
    inactive: "#9e9e9e",
  };
  // no red among them: red means predators and the target's no-go circle
  const HULL_COLOURS = ["#1f77b4", "#17becf", "#8c564b", "#bcbd22", "#607d8b", "#e377c2",
    "#2ca02c", "#9467bd"];
  const FLAG_IN_NETWORK = 1, FLAG_TERMINATED = 2;
  const TRAIL_SECONDS = 3;          // contract: the last ~3 s per UAV
  const PANEL_MS = 250;             // swarm panel: at most 4 refreshes a second
  const TABLE_MS = 500;             // vehicle table: at most 2 data refreshes a second
  const GEO_MS = 250;               // /api/geodetic: at most 4 requests a second
  const STALE_S = 2;                // telemetry older than this is shown as stale
  const ROW_H = 22;                 // vehicle table row height (px), as in console.css
  const PICK_PX = 9;                // a vehicle is "under the cursor" within this radius
  const EVENTS_MAX = 200;

  // ---------------------------------------------------------------- state
  let session = null;               // /api/session; the CSRF token lives only here, in memory
  let fleet = null, summary = null, replay = null;
  let frame = null;                 // newest decoded frame: typed-array views, see decodeFrame
  let modeNames = Object.keys(MODE_COLOURS);
  let modeColours = modeNames.map((m) => MODE_COLOURS[m]);
  let modeCounts = new Int32Array(8);   // per mode, from the newest frame (for the legend)
  let followed = -1;                // fleet index followed by the map, -1 none
  let lastUploadId = null, pendingMission = null;

  // view: world point (cx, cy) at the canvas centre, `scale` CSS pixels per metre
  const view = { cx: 0, cy: 0, scale: 2, fitted: false };
  let cssW = 1, cssH = 1, dpr = 1;
  let dirty = true;                 // redraw on the next animation frame
  let panelDirty = false, tableDirty = false;
  let lastPanel = 0, lastTable = 0;

  // receive and draw statistics for stats()
  const stat = { frames: 0, bytes: 0, drawn: 0 };
  const DRAW_RING = 600;            // draw durations kept (the last 600 redraws)
  const drawMs = new Float64Array(DRAW_RING);
  let drawHead = 0, drawCount = 0;
  const frameMs = new Float64Array(DRAW_RING);   // per received frame: decode + trails + hulls
  let frameHead = 0, frameCount = 0;
  const RAF_RING = 512;             // animation-frame timestamps, for fps over the last 2 s
  const rafT = new Float64Array(RAF_RING);
  let rafHead = 0;

  // ---------------------------------------------------------------- binary frames
  // Layout: CONSOLE.md "Binary frames". Every array starts on a multiple of 4 bytes, so typed
  // views on the ArrayBuffer need no copy.
  const pad4 = (b) => (b + 3) & ~3;

  function decodeFrame(buf) {
    const dv = new DataView(buf);
    if (buf.byteLength < 24) throw new Error(`frame: ${buf.byteLength} bytes, shorter than its header`);
    const version = dv.getUint8(0);
    if (version !== 1) throw new Error(`frame: version ${version}, expected 1`);
    const m = dv.getUint16(2, true), n = dv.getUint32(4, true);
    let at = 24;
    const need = 24 + 16 * n + pad4(2 * n) + pad4(2 * n) + 13 * m;
    if (buf.byteLength < need) throw new Error(`frame: ${buf.byteLength} bytes, ${need} needed for ${n} vehicles, ${m} predators`);
    const f32 = (count) => { const a = new Float32Array(buf, at, count); at += 4 * count; return a; };
    const x = f32(n), y = f32(n), heading = f32(n), age = f32(n);
    const cluster = new Int16Array(buf, at, n); at += pad4(2 * n);
    const mode = new Uint8Array(buf, at, n); at += n;
    const flags = new Uint8Array(buf, at, n); at = at - n + pad4(2 * n);
    const px = f32(m), py = f32(m), ph = f32(m);
    const pseen = new Uint8Array(buf, at, m);
    return {
      t: dv.getFloat64(8, true), n, m, tx: dv.getFloat32(16, true), ty: dv.getFloat32(20, true),
      x, y, heading, age, cluster, mode, flags, px, py, ph, pseen,
    };
  }

  // ---------------------------------------------------------------- trails (typed ring buffers)
  // One sample per vehicle per frame in one shared ring of K slots: trailX[slot * n + i].
  let trailN = 0, trailK = 0, trailX = null, trailY = null, trailHead = 0, trailLen = 0, trailT = -Infinity;

  function trailReset(n) {
    const dt = fleet && fleet.dt > 0 ? fleet.dt : 0.1;
    trailK = Math.max(2, Math.min(64, Math.round(TRAIL_SECONDS / dt)));
    if (n !== trailN || !trailX || trailX.length !== n * trailK) {
      trailX = new Float32Array(n * trailK);
      trailY = new Float32Array(n * trailK);
    }
    trailN = n; trailHead = 0; trailLen = 0;
  }

  function trailPush(f) {
    // a jump back in time (a replay seek) or a long gap would draw false streaks: start afresh
    if (f.n !== trailN || f.t < trailT || f.t - trailT > 5) trailReset(f.n);
    trailT = f.t;
    trailX.set(f.x, trailHead * trailN);
    trailY.set(f.y, trailHead * trailN);
    trailHead = (trailHead + 1) % trailK;
    if (trailLen < trailK) trailLen++;
  }

  // ---------------------------------------------------------------- cluster hulls
  // Computed once per frame (not per draw): counting sort of vehicles by cluster, then
  // Andrew's monotone chain on each cluster. Hull vertices go to hullXY; cluster c's hull is
  // hullXY[2*hullStart[k] ...] for hullLen[k] points, hullId[k] = c.
  let hullCap = 0, order = null, counts = null, hullXY = null, hullStart = null, hullLen = null, hullId = null;
  let hullCount = 0;

  function hullsCompute(f) {
    const n = f.n;
    if (hullCap < n) {
      hullCap = Math.max(n, 16);
      order = new Int32Array(hullCap);
      hullXY = new Float32Array(4 * hullCap + 8);
      hullStart = new Int32Array(hullCap); hullLen = new Int32Array(hullCap); hullId = new Int32Array(hullCap);
    }
    let maxC = -1;
    for (let i = 0; i < n; i++) if (f.cluster[i] > maxC && !(f.flags[i] & FLAG_TERMINATED)) maxC = f.cluster[i];
    if (!counts || counts.length < maxC + 2) counts = new Int32Array(Math.max(maxC + 2, 64));
    counts.fill(0, 0, maxC + 2);
    for (let i = 0; i < n; i++) {
      const c = f.cluster[i];
      if (c >= 0 && !(f.flags[i] & FLAG_TERMINATED)) counts[c + 1]++;
    }
    for (let c = 1; c <= maxC + 1; c++) counts[c] += counts[c - 1];   // counts[c]: start of cluster c
    const fillAt = counts.slice(0, maxC + 1);
    for (let i = 0; i < n; i++) {
      const c = f.cluster[i];
      if (c >= 0 && !(f.flags[i] & FLAG_TERMINATED)) order[fillAt[c]++] = i;
    }
    const X = f.x, Y = f.y;
    const byXY = (a, b) => (X[a] - X[b]) || (Y[a] - Y[b]);
    const cross = (o, a, b) => (X[a] - X[o]) * (Y[b] - Y[o]) - (Y[a] - Y[o]) * (X[b] - X[o]);
    let out = 0;              // points written to hullXY
    hullCount = 0;
    const stack = hullScratch(n);
    for (let c = 0; c <= maxC; c++) {
      const s = counts[c], e = counts[c + 1];
      if (e - s < 1) continue;
      const idx = order.subarray(s, e);
      idx.sort(byXY);
      let h = 0;
      // lower hull, then upper hull; the last point of each is the first of the other
      for (let k = 0; k < idx.length; k++) {
        while (h >= 2 && cross(stack[h - 2], stack[h - 1], idx[k]) <= 0) h--;
        stack[h++] = idx[k];
      }
      for (let k = idx.length - 2, lo = h + 1; k >= 0; k--) {
        while (h >= lo && cross(stack[h - 2], stack[h - 1], idx[k]) <= 0) h--;
        stack[h++] = idx[k];
      }
      if (h > 1) h--;         // the first point closes the chain; drop its repeat
      hullStart[hullCount] = out; hullLen[hullCount] = h; hullId[hullCount] = c; hullCount++;
      for (let k = 0; k < h; k++) { hullXY[2 * out] = X[stack[k]]; hullXY[2 * out + 1] = Y[stack[k]]; out++; }
    }
  }
  let scratch = null;
  function hullScratch(n) { if (!scratch || scratch.length < 2 * n + 2) scratch = new Int32Array(2 * n + 2); return scratch; }

  // ---------------------------------------------------------------- canvas and view
  const canvas = $("map");
  const ctx = canvas.getContext("2d");
  const wx = (x) => cssW / 2 + (x - view.cx) * view.scale;     // world -> CSS pixels
  const wy = (y) => cssH / 2 - (y - view.cy) * view.scale;     // y north is up
  const sx = (px) => view.cx + (px - cssW / 2) / view.scale;   // CSS pixels -> world
  const sy = (py) => view.cy - (py - cssH / 2) / view.scale;

  function resize() {
    const r = canvas.getBoundingClientRect();
    dpr = window.devicePixelRatio || 1;
    cssW = Math.max(1, r.width); cssH = Math.max(1, r.height);
    canvas.width = Math.round(cssW * dpr); canvas.height = Math.round(cssH * dpr);
    dirty = true;
  }
  new ResizeObserver(resize).observe(canvas);

  // fit every active vehicle, predator and the target (with its no-go circle) in view
  function fit() {
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    const add = (x, y, r = 0) => {
      if (!Number.isFinite(x) || !Number.isFinite(y)) return;
      x0 = Math.min(x0, x - r); x1 = Math.max(x1, x + r); y0 = Math.min(y0, y - r); y1 = Math.max(y1, y + r);
    };
    if (frame) {
      for (let i = 0; i < frame.n; i++) if (!(frame.flags[i] & FLAG_TERMINATED)) add(frame.x[i], frame.y[i]);
      for (let j = 0; j < frame.m; j++) add(frame.px[j], frame.py[j]);
      add(frame.tx, frame.ty, fleet ? fleet.r_ft : 0);
    } else if (fleet && fleet.target) add(fleet.target[0], fleet.target[1], fleet.r_ft);
    if (!(x1 >= x0)) return;
    const w = Math.max(x1 - x0, 10), h = Math.max(y1 - y0, 10);
    view.cx = (x0 + x1) / 2; view.cy = (y0 + y1) / 2;
    view.scale = Math.min((cssW - 60) / w, (cssH - 60) / h);
    view.fitted = true; dirty = true;
  }

  // a 1-2-5 step of about `px` pixels at the current scale, in metres
  function niceStep(px) {
    const raw = px / view.scale, p = 10 ** Math.floor(Math.log10(raw)), d = raw / p;
    return p * (d < 1.5 ? 1 : d < 3.5 ? 2 : d < 7.5 ? 5 : 10);
  }
  const fmtM = (m) => (m >= 1000 ? `${+(m / 1000).toFixed(2)} km` : `${+m.toFixed(2)} m`);

  function drawGrid() {
    const step = niceStep(80);
    const xa = Math.floor(sx(0) / step) * step, xb = sx(cssW);
    const ya = Math.floor(sy(cssH) / step) * step, yb = sy(0);
    ctx.lineWidth = 1;
    ctx.strokeStyle = "rgba(40, 60, 80, 0.10)";
    ctx.beginPath();
    for (let x = xa; x <= xb; x += step) { const p = Math.round(wx(x)) + 0.5; ctx.moveTo(p, 0); ctx.lineTo(p, cssH); }
    for (let y = ya; y <= yb; y += step) { const p = Math.round(wy(y)) + 0.5; ctx.moveTo(0, p); ctx.lineTo(cssW, p); }
    ctx.stroke();
    // the mission origin's axes a little stronger
    ctx.strokeStyle = "rgba(40, 60, 80, 0.25)";
    ctx.beginPath();
    ctx.moveTo(Math.round(wx(0)) + 0.5, 0); ctx.lineTo(Math.round(wx(0)) + 0.5, cssH);
    ctx.moveTo(0, Math.round(wy(0)) + 0.5); ctx.lineTo(cssW, Math.round(wy(0)) + 0.5);
    ctx.stroke();
    ctx.fillStyle = "rgba(40, 60, 80, 0.55)";
    ctx.font = "10px system-ui, sans-serif";
    ctx.textBaseline = "bottom";
    for (let x = xa; x <= xb; x += step) ctx.fillText(`${+x.toFixed(6)}`, wx(x) + 2, cssH - 2);
    ctx.textBaseline = "top";
    // y labels on the left edge, clear of the tool bar at the top and the scale bar below
    for (let y = ya; y <= yb; y += step) {
      const p = wy(y);
      if (p > 44 && p < cssH - 50) ctx.fillText(`${+y.toFixed(6)}`, 2, p + 2);
    }
  }

  function drawScaleBar() {
    const m = niceStep(120), px = m * view.scale;
    const x0 = 16, y0 = cssH - 24;
    ctx.fillStyle = "rgba(255,255,255,0.85)";
    ctx.fillRect(x0 - 6, y0 - 16, px + 12, 24);
    ctx.strokeStyle = "#1d232a"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(x0, y0 - 4); ctx.lineTo(x0, y0); ctx.lineTo(x0 + px, y0); ctx.lineTo(x0 + px, y0 - 4); ctx.stroke();
    ctx.fillStyle = "#1d232a"; ctx.font = "11px system-ui, sans-serif"; ctx.textBaseline = "bottom";
    ctx.fillText(fmtM(m), x0 + 4, y0 - 3);
  }

  function star(x, y, r) {
    ctx.beginPath();
    for (let k = 0; k < 10; k++) {
      const a = -Math.PI / 2 + (k * Math.PI) / 5, rr = k % 2 ? r * 0.45 : r;
      ctx.lineTo(x + rr * Math.cos(a), y + rr * Math.sin(a));
    }
    ctx.closePath();
  }

  function drawTarget(f) {
    const x = wx(f.tx), y = wy(f.ty);
    if (fleet && fleet.r_ft > 0) {
      ctx.beginPath(); ctx.arc(x, y, fleet.r_ft * view.scale, 0, 2 * Math.PI);
      ctx.fillStyle = "rgba(179, 38, 30, 0.06)"; ctx.fill();
      ctx.strokeStyle = "rgba(179, 38, 30, 0.5)"; ctx.lineWidth = 1; ctx.stroke();
    }
    star(x, y, 9); ctx.fillStyle = "#f9a825"; ctx.fill(); ctx.strokeStyle = "#5d4300"; ctx.lineWidth = 1; ctx.stroke();
  }

  function drawHulls() {
    ctx.lineWidth = 1;
    for (let k = 0; k < hullCount; k++) {
      const s = hullStart[k], h = hullLen[k];
      const col = HULL_COLOURS[hullId[k] % HULL_COLOURS.length];
      ctx.beginPath();
      for (let j = 0; j < h; j++) ctx.lineTo(wx(hullXY[2 * (s + j)]), wy(hullXY[2 * (s + j) + 1]));
      ctx.closePath();
      ctx.globalAlpha = 0.07; ctx.fillStyle = col; if (h > 2) ctx.fill();
      ctx.globalAlpha = 0.45; ctx.strokeStyle = col; ctx.stroke();
    }
    ctx.globalAlpha = 1;
  }

  // trails and vehicles are batched: one path per mode colour, so ~10 strokes/fills per draw
  function drawTrails(f) {
    if (trailLen < 2) return;
    const n = trailN, K = trailK, first = (trailHead - trailLen + K) % K;
    ctx.lineWidth = 1.25; ctx.globalAlpha = 0.5;
    for (let md = 0; md < modeColours.length; md++) {
      ctx.beginPath();
      let any = false;
      for (let i = 0; i < n; i++) {
        if (f.mode[i] !== md || (f.flags[i] & FLAG_TERMINATED)) continue;
        any = true;
        let s = first;
        ctx.moveTo(wx(trailX[s * n + i]), wy(trailY[s * n + i]));
        for (let k = 1; k < trailLen; k++) { s = (s + 1) % K; ctx.lineTo(wx(trailX[s * n + i]), wy(trailY[s * n + i])); }
      }
      if (any) { ctx.strokeStyle = modeColours[md]; ctx.stroke(); }
    }
    ctx.globalAlpha = 1;
  }

  function drawVehicles(f) {
    // size grows a little when zoomed in, but stays readable at 1,000 vehicles zoomed out
    const L = Math.max(4, Math.min(10, 0.8 * (fleet ? fleet.r : 4) * view.scale));
    const W = L * 0.55;
    modeCounts.fill(0);
    for (let md = 0; md < modeColours.length; md++) {
      ctx.beginPath();
      let any = false;
      for (let i = 0; i < f.n; i++) {
        if (f.mode[i] !== md || (f.flags[i] & FLAG_TERMINATED)) continue;
        any = true;
        const x = wx(f.x[i]), y = wy(f.y[i]);
        if (x < -20 || y < -20 || x > cssW + 20 || y > cssH + 20) continue;
        const c = Math.cos(f.heading[i]), s = -Math.sin(f.heading[i]);   // screen y is down
        ctx.moveTo(x + c * L, y + s * L);
        ctx.lineTo(x - c * L * 0.6 - s * W, y - s * L * 0.6 + c * W);
        ctx.lineTo(x - c * L * 0.6 + s * W, y - s * L * 0.6 - c * W);
        ctx.closePath();
      }
      if (any) { ctx.fillStyle = modeColours[md]; ctx.fill(); }
    }
    // terminated: a grey cross where they were
    ctx.beginPath();
    for (let i = 0; i < f.n; i++) {
      if (!(f.flags[i] & FLAG_TERMINATED)) continue;
      const x = wx(f.x[i]), y = wy(f.y[i]);
      ctx.moveTo(x - 4, y - 4); ctx.lineTo(x + 4, y + 4); ctx.moveTo(x + 4, y - 4); ctx.lineTo(x - 4, y + 4);
    }
    ctx.strokeStyle = "#757575"; ctx.lineWidth = 1.5; ctx.stroke();
    // vehicles out of the network: a thin ring, so a lost link is visible on the map
    ctx.beginPath();
    for (let i = 0; i < f.n; i++) {
      if ((f.flags[i] & (FLAG_IN_NETWORK | FLAG_TERMINATED))) continue;
      const x = wx(f.x[i]), y = wy(f.y[i]);
      ctx.moveTo(x + L, y); ctx.arc(x, y, L, 0, 2 * Math.PI);
    }
    ctx.strokeStyle = "rgba(120,120,120,0.8)"; ctx.lineWidth = 1; ctx.stroke();
  }

  function drawPredators(f) {
    // the circle is each predator's sensing range R_ps (CONSOLE.md, fleet); r_p, the UAVs'
    // safe-zone radius, only for a server that sends no R_ps
    const rp = fleet ? (fleet.R_ps ?? fleet.r_p ?? 0) : 0;
    for (let j = 0; j < f.m; j++) {
      const x = wx(f.px[j]), y = wy(f.py[j]);
      if (rp > 0) {
        ctx.beginPath(); ctx.arc(x, y, rp * view.scale, 0, 2 * Math.PI);
        ctx.setLineDash(f.pseen[j] ? [] : [6, 5]);
        ctx.strokeStyle = f.pseen[j] ? "rgba(198, 40, 40, 0.9)" : "rgba(198, 40, 40, 0.6)";
        ctx.lineWidth = f.pseen[j] ? 1.5 : 1; ctx.stroke();
        ctx.setLineDash([]);
      }
      const c = Math.cos(f.ph[j]), s = -Math.sin(f.ph[j]), L = 12, W = 7;
      ctx.beginPath();
      ctx.moveTo(x + c * L, y + s * L);
      ctx.lineTo(x - c * L * 0.6 - s * W, y - s * L * 0.6 + c * W);
      ctx.lineTo(x - c * L * 0.6 + s * W, y - s * L * 0.6 - c * W);
      ctx.closePath();
      ctx.fillStyle = "#c62828"; ctx.fill(); ctx.strokeStyle = "#5a0f0f"; ctx.lineWidth = 1; ctx.stroke();
    }
  }

  function ring(i, colour, r) {
    if (!frame || i < 0 || i >= frame.n) return;
    ctx.beginPath(); ctx.arc(wx(frame.x[i]), wy(frame.y[i]), r, 0, 2 * Math.PI);
    ctx.strokeStyle = colour; ctx.lineWidth = 2; ctx.stroke();
  }

  function draw() {
    const t0 = performance.now();
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = "#fbfbf9";
    ctx.fillRect(0, 0, cssW, cssH);
    drawTiles();
    drawGrid();
    if (frame) {
      drawTarget(frame);
      drawHulls();
      drawTrails(frame);
      drawVehicles(frame);
      drawPredators(frame);
      ring(followed, "#1d232a", 12);
      ring(hoverIndex, "#1f5f8b", 10);
    }
    drawScaleBar();
    const ms = performance.now() - t0;
    drawMs[drawHead] = ms; drawHead = (drawHead + 1) % DRAW_RING;
    if (drawCount < DRAW_RING) drawCount++;
    stat.drawn++;
  }

  // ---------------------------------------------------------------- optional tile layer
  // Web-Mercator tiles placed by a local flat-earth approximation around the mission origin
  // (good to well under a pixel over the few kilometres a swarm covers); the hover position
  // still comes from the server's exact /api/geodetic.
  const tileInput = $("tiles");
  let tileUrl = "";
  // the operator's own choice (localStorage, even empty: "no tiles") wins over the server's
  // setting (/api/session "tiles"), which is also the only host the server's CSP lets images from
  function tilesFrom(serverUrl) {
    let mine = null;
    try { mine = localStorage.getItem("swarmd.tiles"); } catch { mine = null; }
    tileUrl = mine !== null ? mine : serverUrl || "";
    tileInput.value = tileUrl;
    dirty = true;
  }
  tileInput.addEventListener("change", () => {
    tileUrl = tileInput.value.trim();
    try { localStorage.setItem("swarmd.tiles", tileUrl); } catch { /* storage off: this page only */ }
    tileCache.clear(); dirty = true;
  });
  const tileCache = new Map();
  const R_EARTH = 6378137;

  function drawTiles() {
    if (!tileUrl || !/\{z\}/.test(tileUrl) || !fleet || !fleet.origin) return;
    const lat0 = fleet.origin.lat, lon0 = fleet.origin.lon, k = Math.PI / 180;
    const toLat = (y) => lat0 + y / R_EARTH / k, toLon = (x) => lon0 + x / (R_EARTH * Math.cos(lat0 * k)) / k;
    const fromLat = (lat) => (lat - lat0) * k * R_EARTH, fromLon = (lon) => (lon - lon0) * k * R_EARTH * Math.cos(lat0 * k);
    // zoom so one 256-px tile is about 256 CSS pixels
    const mPerPx = 1 / view.scale;
    const z = Math.max(0, Math.min(19, Math.round(Math.log2((2 * Math.PI * R_EARTH * Math.cos(lat0 * k)) / (256 * mPerPx)))));
    const N = 2 ** z;
    const tx = (lon) => ((lon + 180) / 360) * N;
    const ty = (lat) => ((1 - Math.log(Math.tan(lat * k) + 1 / Math.cos(lat * k)) / Math.PI) / 2) * N;
    const lonOf = (x) => (x / N) * 360 - 180;
    const latOf = (y) => Math.atan(Math.sinh(Math.PI * (1 - (2 * y) / N))) / k;
    const xa = Math.floor(tx(toLon(sx(0)))), xb = Math.floor(tx(toLon(sx(cssW))));
    const ya = Math.floor(ty(toLat(sy(0)))), yb = Math.floor(ty(toLat(sy(cssH))));
    if ((xb - xa + 1) * (yb - ya + 1) > 200) return;
    for (let X = xa; X <= xb; X++) for (let Y = ya; Y <= yb; Y++) {
      if (Y < 0 || Y >= N) continue;
      const url = tileUrl.replace("{z}", z).replace("{x}", ((X % N) + N) % N).replace("{y}", Y);
      let img = tileCache.get(url);
      if (!img) {
        if (tileCache.size > 300) tileCache.clear();
        img = new Image(); img.onload = () => { dirty = true; }; img.src = url; tileCache.set(url, img);
      }
      if (!img.complete || !img.naturalWidth) continue;
      const x0 = wx(fromLon(lonOf(X))), x1 = wx(fromLon(lonOf(X + 1)));
      const y0 = wy(fromLat(latOf(Y))), y1 = wy(fromLat(latOf(Y + 1)));
      ctx.drawImage(img, x0, y0, x1 - x0 + 0.5, y1 - y0 + 0.5);
    }
    ctx.fillStyle = "rgba(251, 251, 249, 0.35)";     // keep the swarm readable over imagery
    ctx.fillRect(0, 0, cssW, cssH);
  }

  // ---------------------------------------------------------------- animation loop
  function loop(now) {
    rafT[rafHead] = now; rafHead = (rafHead + 1) % RAF_RING;
    if (followed >= 0 && frame && followed < frame.n && Number.isFinite(frame.x[followed])) {
      if (view.cx !== frame.x[followed] || view.cy !== frame.y[followed]) {
        view.cx = frame.x[followed]; view.cy = frame.y[followed]; dirty = true;
      }
    }
    if (dirty) { dirty = false; draw(); }
    if (panelDirty && now - lastPanel >= PANEL_MS) { panelDirty = false; lastPanel = now; renderPanel(); }
    if (tableDirty && now - lastTable >= TABLE_MS) { tableDirty = false; lastTable = now; renderTable(); }
    requestAnimationFrame(loop);
  }

  // ---------------------------------------------------------------- map interaction
  let hoverIndex = -1, hoverPx = null, drag = null;

  function pick(px, py) {
    if (!frame) return -1;
    let best = -1, bestD = PICK_PX * PICK_PX;
    for (let i = 0; i < frame.n; i++) {
      const dx = wx(frame.x[i]) - px, dy = wy(frame.y[i]) - py, d = dx * dx + dy * dy;
      if (d < bestD) { bestD = d; best = i; }
    }
    return best;
  }

  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    drag = { x: e.offsetX, y: e.offsetY, cx: view.cx, cy: view.cy, moved: false };
  });
  canvas.addEventListener("pointermove", (e) => {
    if (drag) {
      const dx = e.offsetX - drag.x, dy = e.offsetY - drag.y;
      if (!drag.moved && dx * dx + dy * dy > 16) { drag.moved = true; canvas.classList.add("dragging"); if (followed >= 0) follow(-1); }
      if (drag.moved) { view.cx = drag.cx - dx / view.scale; view.cy = drag.cy + dy / view.scale; dirty = true; }
    }
    hoverPx = [e.offsetX, e.offsetY];
    updateHover();
  });
  canvas.addEventListener("pointerup", (e) => {
    if (drag && !drag.moved) follow(pick(e.offsetX, e.offsetY));   // empty map: -1 stops following
    drag = null; canvas.classList.remove("dragging");
  });
  canvas.addEventListener("pointerleave", () => { hoverPx = null; hoverIndex = -1; $("hover").hidden = true; dirty = true; });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const k = Math.exp(-e.deltaY * 0.0015);
    // zoom about the cursor (about the followed vehicle when following)
    const mx = followed >= 0 ? cssW / 2 : e.offsetX, my = followed >= 0 ? cssH / 2 : e.offsetY;
    const wxm = sx(mx), wym = sy(my);
    view.scale = Math.min(500, Math.max(1e-3, view.scale * k));
    view.cx = wxm - (mx - cssW / 2) / view.scale; view.cy = wym + (my - cssH / 2) / view.scale;
    dirty = true; updateHover();
  }, { passive: false });
  $("fit").addEventListener("click", () => { follow(-1); fit(); });
  $("unfollow").addEventListener("click", () => follow(-1));

  function vehicleLabel(i) {
    const key = fleet && fleet.keys && fleet.keys[i];
    return key ? `sysid ${key[1]} net ${key[0]}` : `vehicle ${i}`;
  }

  function follow(i) {
    followed = i;
    $("follow").textContent = i >= 0 ? `following ${vehicleLabel(i)}` : "";
    $("unfollow").hidden = i < 0;
    dirty = true; tableDirty = true;
    if (i >= 0) renderTable();
  }

  // hover text: world x, y now; lat/lon from the server at most 4 times a second
  let geo = { text: "", at: 0, timer: 0, key: "" };
  function updateHover() {
    const box = $("hover");
    if (!hoverPx) return;
    const [px, py] = hoverPx, x = sx(px), y = sy(py);
    const i = pick(px, py);
    if (i !== hoverIndex) { hoverIndex = i; dirty = true; }
    let text = `x ${x.toFixed(1)} m  y ${y.toFixed(1)} m\n${geo.text || "lat/lon …"}`;
    if (i >= 0 && frame) {
      const md = modeNames[frame.mode[i]] || `mode ${frame.mode[i]}`;
      text += `\n${vehicleLabel(i)}  ${md}${frame.flags[i] & FLAG_TERMINATED ? " (terminated)" : ""}`;
    }
    box.textContent = text;
    box.hidden = false;
    box.style.left = `${Math.min(px + 14, cssW - box.offsetWidth - 4)}px`;
    box.style.top = `${Math.min(py + 14, cssH - box.offsetHeight - 4)}px`;
    geoRequest(x, y);
  }
  function geoRequest(x, y) {
    geo.want = [x, y];
    if (geo.timer) return;                       // one request pending: it takes the newest point
    const wait = Math.max(0, geo.at + GEO_MS - performance.now());
    geo.timer = setTimeout(async () => {
      geo.at = performance.now();
      const [qx, qy] = geo.want;
      try {
        const r = await fetch(`/api/geodetic?x=${qx.toFixed(2)}&y=${qy.toFixed(2)}`, { credentials: "same-origin" });
        const body = await r.json().catch(() => ({}));
        geo.text = r.ok && Number.isFinite(body.lat)
          ? `lat ${body.lat.toFixed(6)}  lon ${body.lon.toFixed(6)}`
          : `lat/lon: ${r.status} ${body.error || ""}`.trim();
      } catch (err) {
        geo.text = `lat/lon: network error: ${err.message}`;
      }
      geo.timer = 0;
      if (hoverPx) updateHoverText();
    }, wait);
  }
  // refresh the hover box's text without asking the server again
  function updateHoverText() {
    const box = $("hover");
    const lines = box.textContent.split("\n");
    lines[1] = geo.text;
    box.textContent = lines.join("\n");
  }

  // ---------------------------------------------------------------- panels
  const setText = (id, s) => { const el = $(id); if (el.textContent !== s) el.textContent = s; };

  function renderPanel() {
    const s = summary;
    if (fleet || s) {
      const name = (fleet && fleet.name) || "";
      const id = (s && s.mission_id) || (fleet && fleet.mission_id) || "";
      setText("mission", name || id ? `${name}${id && id !== name ? ` (${id})` : ""}` : "-");
    }
    if (!s) return;
    setText("state", s.mission_state || "-");
    setText("clock", Number.isFinite(s.t) ? `${s.t.toFixed(1)} s` : "-");
    setText("survivors", `${s.survivors ?? "-"} / ${s.fleet ?? "-"}`);
    setText("clusters", `${s.clusters ?? "-"}`);
    setText("min-sep", s.min_separation == null ? "-" : `${s.min_separation.toFixed(2)} m`);
    setText("compliance", s.spacing_compliance == null ? "-" : `${(100 * s.spacing_compliance).toFixed(1)} %`);
    const fleetN = s.fleet ?? 0, inN = s.in_network ?? 0;
    setText("links", `in network ${inN}, out ${Math.max(0, fleetN - inN)}`);
    const modes = $("modes");
    const parts = Object.entries(s.modes || {});
    const key = parts.map(([k, v]) => `${k}${v}`).join();
    if (modes.dataset.key !== key) {
      modes.dataset.key = key;
      modes.replaceChildren(...parts.map(([k, v]) => {
        const span = document.createElement("span");
        span.style.color = MODE_COLOURS[k] || "inherit";
        span.textContent = `${k} ${v}`;
        return span;
      }));
    }
  }

  function renderLegend() {
    const ul = $("legend");
    ul.replaceChildren(...modeNames.map((name, i) => {
      const li = document.createElement("li");
      const sw = document.createElement("span");
      sw.className = "swatch"; sw.style.background = modeColours[i];
      li.append(sw, name);
      return li;
    }), (() => {
      const li = document.createElement("li");
      const sw = document.createElement("span");
      sw.className = "swatch"; sw.style.background = "#c62828";
      li.append(sw, "predator (circle: sensing range)");
      return li;
    })());
  }

  function addEvent(ev) {
    const ul = $("events");
    const li = document.createElement("li");
    const t = Number.isFinite(ev.t) ? ev.t.toFixed(1) : "-";
    li.textContent = `${t} ${ev.kind} ${ev.sysid ?? "-"} ${ev.detail ?? ""}`.trim();
    li.dataset.kind = ev.kind;
    ul.prepend(li);
    while (ul.childElementCount > EVENTS_MAX) ul.lastElementChild.remove();
  }

  // ---------------------------------------------------------------- virtual vehicle table
  // The tbody holds a top spacer row, the rows in view (plus a few), and a bottom spacer, so
  // 1,000 vehicles cost ~20 DOM rows. Rows carry data-index (fleet index) and data-sysid.
  const vscroll = $("vehicles-scroll");
  const tbody = $("vehicles").tBodies[0];
  vscroll.addEventListener("scroll", () => renderTable(), { passive: true });
  tbody.addEventListener("click", (e) => {
    const tr = e.target.closest("tr[data-index]");
    if (tr) follow(Number(tr.dataset.index));
  });

  // find a vehicle by "sysid" (the first network that has it) or "net:sysid"; follow it
  const findInput = $("vehicle-find"), findAnswer = $("vehicle-find-answer");
  findInput.addEventListener("keydown", (e) => {
    if (e.key !== "Enter") return;
    const m = /^\s*(?:(\d+)\s*:\s*)?(\d+)\s*$/.exec(findInput.value);
    const keys = fleet && fleet.keys ? fleet.keys : [];
    const i = m ? keys.findIndex(([net, sys]) => sys === Number(m[2]) && (m[1] === undefined || net === Number(m[1]))) : -1;
    findAnswer.hidden = i >= 0;
    if (i < 0) { findAnswer.textContent = m ? `no vehicle ${findInput.value.trim()}` : "type a sysid or net:sysid"; findAnswer.className = "answer small bad"; return; }
    const head = $("vehicles").tHead ? $("vehicles").tHead.offsetHeight : ROW_H;
    vscroll.scrollTop = Math.max(0, head + i * ROW_H - vscroll.clientHeight / 2);
    follow(i);
  });

  function renderTable() {
    const n = frame ? frame.n : fleet && fleet.keys ? fleet.keys.length : 0;
    setText("vehicle-count", `${n}`);
    const head = $("vehicles").tHead ? $("vehicles").tHead.offsetHeight : ROW_H;
    const first = Math.max(0, Math.floor((vscroll.scrollTop - head) / ROW_H) - 3);
    const count = Math.ceil(vscroll.clientHeight / ROW_H) + 6;
    const last = Math.min(n, first + count);
    const rows = [];
    rows.push(spacer(first * ROW_H));
    for (let i = first; i < last; i++) {
      const tr = document.createElement("tr");
      const key = fleet && fleet.keys ? fleet.keys[i] : null;
      tr.dataset.index = i;
      tr.dataset.sysid = key ? key[1] : "";
      let md = "-", cl = "-", age = "-";
      if (frame && i < frame.n) {
        const fl = frame.flags[i];
        md = modeNames[frame.mode[i]] || `${frame.mode[i]}`;
        if (fl & FLAG_TERMINATED) md += " ✕";
        cl = frame.cluster[i] >= 0 ? `${frame.cluster[i]}` : "-";
        age = `${frame.age[i].toFixed(1)} s`;
        if (frame.age[i] > STALE_S) tr.classList.add("stale");
        if (!(fl & FLAG_IN_NETWORK)) tr.classList.add("out");
      }
      if (i === followed) tr.classList.add("followed");
      for (const v of [key ? key[1] : "?", key ? key[0] : "?", md, cl, age]) {
        const td = document.createElement("td"); td.textContent = v; tr.append(td);
      }
      rows.push(tr);
    }
    rows.push(spacer((n - last) * ROW_H));
    tbody.replaceChildren(...rows);
  }
  function spacer(h) {
    const tr = document.createElement("tr");
    tr.className = "spacer";
    const td = document.createElement("td"); td.colSpan = 5; td.style.height = `${h}px`;
    tr.append(td);
    return tr;
  }

  // ---------------------------------------------------------------- HTTP helpers
  // Every answer is shown; a network error is shown too, never swallowed.
  async function post(url, body, contentType = "application/json") {
    let r;
    try {
      r = await fetch(url, {
        method: "POST", credentials: "same-origin",
        headers: { "Content-Type": contentType, "X-Swarmd-CSRF": session ? session.csrf : "" },
        body,
      });
    } catch (err) {
      return { ok: false, status: 0, body: null, error: `network error: ${err.message}` };
    }
    let parsed = null;
    try { parsed = await r.json(); } catch { parsed = null; }
    if (r.status === 401) setTimeout(() => location.assign("/login"), 1500);
    return {
      ok: r.ok, status: r.status, body: parsed,
      error: r.ok ? "" : `${r.status}: ${(parsed && parsed.error) || r.statusText || "error"}`,
    };
  }
  function answer(id, text, good) {
    const el = $(id);
    el.textContent = text;
    el.classList.toggle("good", good === true);
    el.classList.toggle("bad", good === false);
  }

  // ---------------------------------------------------------------- commands
  async function command(name) {
    answer("cmd-answer", `${name}: sent …`);
    const r = await post("/api/command", JSON.stringify({ command: name }));
    if (!r.ok || !r.body) { answer("cmd-answer", `${name}: ${r.error || "no answer"}`, false); return; }
    const b = r.body;
    const ok = b.state === "accepted";
    answer("cmd-answer", `${b.command || name}: ${b.state}${b.error ? `: ${b.error}` : ""}`, ok);
  }
  for (const name of ["hold", "resume", "start"]) $(`cmd-${name}`).addEventListener("click", () => command(name));
  $("cmd-abort").addEventListener("click", () => { $("confirm").hidden = false; $("confirm-no").focus(); });
  $("confirm-no").addEventListener("click", () => {
    $("confirm").hidden = true; answer("cmd-answer", "abort: not sent (cancelled)");
  });
  $("confirm-yes").addEventListener("click", () => { $("confirm").hidden = true; command("abort"); });
  $("confirm").addEventListener("keydown", (e) => { if (e.key === "Escape") $("confirm-no").click(); });

  // ---------------------------------------------------------------- uploads
  const uploadFile = $("upload-file"), uploadSend = $("upload-send");

  function uploadId(fileName) {
    const suffix = `-${Date.now()}`;
    const base = (fileName.replace(/\.[^.]*$/, "").replace(/[^A-Za-z0-9_.:@-]/g, "-") || "mission")
      .slice(0, 128 - suffix.length);
    return base + suffix;
  }
  function problems(lines, ok) {
    $("upload-problems").replaceChildren(...lines.map((p) => {
      const li = document.createElement("li"); li.textContent = p; if (ok) li.className = "ok"; return li;
    }));
  }

  uploadFile.addEventListener("change", async () => {
    uploadSend.disabled = true; pendingMission = null;
    answer("upload-verdict", "");
    const file = uploadFile.files[0];
    if (!file) { problems([]); return; }
    let text;
    try { text = await file.text(); } catch (err) { problems([`file: cannot read: ${err.message}`]); return; }
    problems(["validating …"], true);
    const r = await post("/api/validate", text, "text/plain");
    if (!r.ok || !r.body) { problems([`validate: ${r.error || "no answer"}`]); return; }
    if (!r.body.ok) { problems(r.body.problems && r.body.problems.length ? r.body.problems : ["invalid (no problem named)"]); return; }
    let mission;
    try { mission = JSON.parse(text.replace(/^\uFEFF/, "")); } catch (err) { problems([`file: not JSON: ${err.message}`]); return; }
    problems(["valid"], true);
    pendingMission = { id: uploadId(file.name), mission };
    uploadSend.disabled = false;
  });

  uploadSend.addEventListener("click", async () => {
    if (!pendingMission) return;
    const p = pendingMission;
    // one send per pick: a second click would queue the same mission twice under a new id
    uploadSend.disabled = true; pendingMission = null;
    lastUploadId = p.id;
    answer("upload-verdict", `${p.id}: sent …`);
    const r = await post("/api/upload", JSON.stringify(p));
    if (!r.ok || !r.body) { answer("upload-verdict", r.error || "no answer", false); lastUploadId = null; return; }
    showVerdict(r.body);
    uploadFile.value = "";       // the same file may be picked again for another upload
  });

  function showVerdict(b) {
    const errs = b.errors && b.errors.length ? `: ${b.errors.join("; ")}` : "";
    const good = b.state === "queued" || b.state === "flying" || b.state === "done";
    answer("upload-verdict", `${b.state}${errs}`, good);
  }

  function renderQueue(items) {
    $("queue").replaceChildren(...(items || []).map((q) => {
      const li = document.createElement("li");
      li.textContent = `${q.id} ${q.state}`;
      if (q.errors && q.errors.length) li.title = q.errors.join("\n");
      return li;
    }));
  }

  // ---------------------------------------------------------------- replay
  const slider = $("replay-slider"), speedSel = $("replay-speed");
  let sliding = false;
  function send(msg) {
    if (ws && ws.readyState === WebSocket.OPEN) { ws.send(JSON.stringify(msg)); return true; }
    answer("replay-answer", "not connected: not sent", false);
    return false;
  }
  $("replay-play").addEventListener("click", () => send({ type: replay && replay.playing ? "pause" : "play" }));
  speedSel.addEventListener("change", () => send({ type: "speed", speed: Number(speedSel.value) }));
  slider.addEventListener("input", () => { sliding = true; setText("replay-time", `${Number(slider.value).toFixed(1)} s`); });
  slider.addEventListener("change", () => { sliding = false; send({ type: "seek", t: Number(slider.value) }); });

  function renderReplay() {
    if (!replay) return;
    $("replay-play").textContent = replay.playing ? "pause" : "play";
    slider.min = replay.t0; slider.max = replay.t1;
    slider.step = fleet && fleet.dt > 0 ? fleet.dt : 0.1;
    const opt = [...speedSel.options].find((o) => Number(o.value) === replay.speed);
    if (opt) speedSel.value = opt.value;
    replayTime(replay.t);
  }
  function replayTime(t) {
    if (!replay || sliding) return;
    slider.value = t;
    setText("replay-time", `${t.toFixed(1)} / ${replay.t1.toFixed(1)} s`);
  }

  // ---------------------------------------------------------------- WebSocket
  let ws = null, backoff = 500;
  function connect() {
    const url = `${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/ws`;
    const sock = new WebSocket(url);
    ws = sock;
    ws.binaryType = "arraybuffer";
    let opened = false;
    ws.onopen = () => {
      opened = true;
      backoff = 500;
      setConn(true);
      $("events").replaceChildren();       // the server sends the last 200 again on connect
    };
    ws.onmessage = (e) => {
      if (typeof e.data === "string") {
        stat.bytes += e.data.length;
        let msg;
        try { msg = JSON.parse(e.data); } catch { console.warn("swarmd: a text message that is not JSON"); return; }
        onMessage(msg);
      } else {
        stat.bytes += e.data.byteLength;
        onFrame(e.data);
      }
    };
    ws.onclose = async () => {
      setConn(false);
      // a socket refused before it opened may mean the session is gone (server restarted,
      // signed out elsewhere): then sign in again rather than retry forever
      if (!opened) {
        try {
          const r = await fetch("/api/session", { credentials: "same-origin" });
          if (r.status === 401) { location.assign("/login"); return; }
        } catch { /* server unreachable: keep retrying, #conn says so */ }
      }
      setTimeout(connect, backoff);
      backoff = Math.min(backoff * 2, 10000);
    };
  }
  function setConn(up) {
    const el = $("conn");
    el.textContent = up ? "connected" : "reconnecting";
    el.classList.toggle("up", up);
    el.title = up ? "" : `next try in ${(backoff / 1000).toFixed(1)} s`;
  }

  let frameErrorShown = false;
  function onFrame(buf) {
    const t0 = performance.now();
    let f;
    try { f = decodeFrame(buf); } catch (err) {
      if (!frameErrorShown) { frameErrorShown = true; addEvent({ t: NaN, kind: "page_error", detail: err.message }); }
      return;
    }
    stat.frames++;
    frame = f;
    trailPush(f);
    hullsCompute(f);
    frameMs[frameHead] = performance.now() - t0; frameHead = (frameHead + 1) % DRAW_RING;
    if (frameCount < DRAW_RING) frameCount++;
    if (!view.fitted && f.n > 0) fit();
    dirty = true; tableDirty = true;
    if (replay) replayTime(f.t);
  }

  function onMessage(msg) {
    switch (msg.type) {
      case "fleet": {
        // a reconnect resends the same fleet: keep the operator's view, trails and follow then
        const fresh = !fleet || fleet.mission_id !== msg.mission_id;
        fleet = msg;
        if (Array.isArray(msg.modes) && msg.modes.length) {
          modeNames = msg.modes;
          modeColours = msg.modes.map((m) => MODE_COLOURS[m] || "#616161");
        }
        renderLegend();
        if (fresh) {
          trailReset(msg.keys ? msg.keys.length : 0);
          view.fitted = false;                 // a new mission: fit it once its first frame comes
          if (followed >= 0) follow(-1);
        }
        panelDirty = true; tableDirty = true; dirty = true;
        break;
      }
      case "summary": summary = msg; panelDirty = true; break;
      case "event": addEvent(msg); break;
      case "status":
        if (msg.id === lastUploadId) showVerdict(msg);
        break;
      case "queue": renderQueue(msg.items); break;
      case "replay": replay = msg; renderReplay(); break;
      case "error":
        // the only client messages are replay controls, so the answer goes there
        answer("replay-answer", `server: ${msg.error}`, false);
        console.warn("swarmd server:", msg.error);
        break;
      default: break;                          // newer server, older page: ignore unknown types
    }
  }

  // ---------------------------------------------------------------- session and start
  $("logout").addEventListener("click", async () => {
    const r = await post("/logout", "");
    if (r.status === 0) { answer("cmd-answer", `sign out: ${r.error}`, false); return; }
    location.assign("/login");
  });

  async function start() {
    renderLegend();
    let r;
    try {
      r = await fetch("/api/session", { credentials: "same-origin" });
    } catch (err) {
      setText("role", "?"); setText("conn", `network error: ${err.message}`);
      setTimeout(start, 3000);
      return;
    }
    if (r.status === 401) { location.assign("/login"); return; }
    if (!r.ok) { setText("conn", `session: ${r.status}`); setTimeout(start, 3000); return; }
    session = await r.json();
    setText("role", session.role);
    setText("user-name", session.user || "");
    tilesFrom(session.tiles);
    const operator = session.role === "operator";
    $("commands").hidden = !operator;
    $("uploads").hidden = !operator;
    $("replay").hidden = session.mode !== "replay";
    connect();
  }

  // ---------------------------------------------------------------- test and benchmark hooks
  const arr = (a) => Array.from(a);
  window.swarmdConsole = {
    frame: () => frame && {
      t: frame.t, n: frame.n, m: frame.m, x: arr(frame.x), y: arr(frame.y), heading: arr(frame.heading),
      cluster: arr(frame.cluster), mode: arr(frame.mode), flags: arr(frame.flags),
      px: arr(frame.px), py: arr(frame.py), ph: arr(frame.ph), pseen: arr(frame.pseen),
    },
    stats: () => {
      const sorted = (a, k) => Array.from(a.subarray(0, k)).sort((u, v) => u - v);
      const avg = (d) => (d.length ? d.reduce((u, v) => u + v, 0) / d.length : 0);
      const p95 = (d) => (d.length ? d[Math.min(d.length - 1, Math.floor(0.95 * d.length))] : 0);
      const d = sorted(drawMs, drawCount), fr = sorted(frameMs, frameCount);
      const now = performance.now();
      let fps = 0;
      for (let k = 0; k < RAF_RING; k++) if (rafT[k] > 0 && now - rafT[k] <= 2000) fps++;
      return {
        frames: stat.frames, bytes: stat.bytes, drawn: stat.drawn,
        drawMsMean: avg(d), drawMsP95: p95(d), drawMsMax: d.length ? d[d.length - 1] : 0, fps: fps / 2,
        frameMsMean: avg(fr), frameMsP95: p95(fr),      // beyond the contract: per-frame work
      };
    },
    fleet: () => fleet,
    summary: () => summary,
  };

  resize();
  requestAnimationFrame(loop);
  start();
})();
