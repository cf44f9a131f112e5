// AnytimeFusion live viewer: renders the state pushed by /api/events (Server-Sent Events).
// No libraries, no external resources.
"use strict";

const RADAR_RGB = [[0, 16, 24], [138, 106, 58], [255, 212, 0], [43, 93, 70]]; // empty land object noise
const CAMERA_RGB = [[120, 170, 230], [20, 60, 120], [120, 100, 60], [200, 40, 40], [255, 150, 30]]; // sky sea land ship buoy
const BOX_COLOURS = { fused: "#3ddc84", camera_only: "#ff9f1c", unmatched: "#ff4d4d", pending: "#9aa7b4" };
const OUTLINE_COLOURS = { fused: "#3ddc84", camera_only: "#ff9f1c", radar_only: "#4dd2ff" };
const CLASS_NAMES = { 0: "sky", 1: "sea", 2: "land", 3: "ship", 4: "buoy" };
const RADAR_CLASS_NAMES = { 0: "empty", 1: "land", 2: "object", 3: "noise" };

const ppi = document.getElementById("ppi");
const ppiCtx = ppi.getContext("2d");
let ppiRaster = null;        // ImageData of the last radar image, PPI-resampled
let ppiRasterFrame = null;   // frame index of ppiRaster
let ppiLut = null;           // Int32Array: canvas pixel -> radar cell (or -1)
let ppiLutKey = "";
let lastState = null;
let radarLoading = null;
const cameraFrames = {};     // camera name -> frame index drawn
const cameraRasters = {};    // camera name -> ImageData with colour-mapped labels
const trails = new Map();    // track id -> recent map positions [[x_m, y_m], ...]
let trailsStamp = null;
const TRAIL_POINTS = 30;

function updateTrails(state) {
  if (state.tracks_stamp_ns === null || state.tracks_stamp_ns === trailsStamp) return;
  trailsStamp = state.tracks_stamp_ns;
  const live = new Set();
  for (const t of state.tracks) {
    live.add(t.id);
    const pts = trails.get(t.id) || [];
    pts.push([t.x_m, t.y_m]);
    if (pts.length > TRAIL_POINTS) pts.shift();
    trails.set(t.id, pts);
  }
  for (const id of [...trails.keys()]) if (!live.has(id)) trails.delete(id);
}

// map (x east, y north) -> vessel (fwd, stbd) for ownship at nav
function toVessel(x, y, nav) {
  const h = nav.heading_deg * Math.PI / 180, dx = x - nav.x_m, dy = y - nav.y_m;
  return [dx * Math.sin(h) + dy * Math.cos(h), dx * Math.cos(h) - dy * Math.sin(h)];
}

function $(id) { return document.getElementById(id); }
function fmt(x, digits = 0) { return x === null || x === undefined ? "–" : Number(x).toFixed(digits); }
function trackClass(t) {
  if (t.class_id < 0) return "unknown";
  if (t.sensors === "radar_only") return "radar";
  return CLASS_NAMES[t.class_id] || RADAR_CLASS_NAMES[t.class_id] || String(t.class_id);
}
function trackColour(t) {
  if (t.class_id === 3 && t.sensors !== "radar_only") return "#ff4d4d";
  if (t.class_id === 4 && t.sensors !== "radar_only") return "#ff9f1c";
  return "#4dd2ff";
}

function decodeLabels(img) {
  const c = document.createElement("canvas");
  c.width = img.naturalWidth; c.height = img.naturalHeight;
  const g = c.getContext("2d", { willReadFrequently: true });
  g.drawImage(img, 0, 0);
  const rgba = g.getImageData(0, 0, c.width, c.height).data;
  const ids = new Uint8Array(c.width * c.height);
  for (let i = 0; i < ids.length; i++) ids[i] = rgba[4 * i];
  return { ids, width: c.width, height: c.height };
}

function loadImage(url) {
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => resolve(img);
    img.onerror = () => reject(new Error("cannot load " + url));
    img.src = url;
  });
}

// ---------------------------------------------------------------- PPI
function buildLut(nAz, nRange) {
  const w = ppi.width, h = ppi.height, cx = w / 2, cy = h / 2, rPix = Math.min(cx, cy) - 8;
  const lut = new Int32Array(w * h);
  for (let y = 0; y < h; y++) {
    for (let x = 0; x < w; x++) {
      const dx = x + 0.5 - cx, dy = y + 0.5 - cy;
      const r = Math.hypot(dx, dy) / rPix;
      if (r >= 1) { lut[y * w + x] = -1; continue; }
      let az = Math.atan2(dx, -dy) * 180 / Math.PI; // clockwise from the bow (up)
      if (az < 0) az += 360;
      const row = Math.min(nAz - 1, Math.floor(az / 360 * nAz));
      const col = Math.min(nRange - 1, Math.floor(r * nRange));
      lut[y * w + x] = row * nRange + col;
    }
  }
  return lut;
}

function rasterisePpi(labels) {
  const key = labels.height + "x" + labels.width;
  if (ppiLutKey !== key) { ppiLut = buildLut(labels.height, labels.width); ppiLutKey = key; }
  const out = ppiCtx.createImageData(ppi.width, ppi.height);
  const d = out.data;
  for (let i = 0; i < ppiLut.length; i++) {
    const cell = ppiLut[i];
    let rgb;
    if (cell < 0) rgb = [5, 9, 14];
    else rgb = RADAR_RGB[labels.ids[cell]] || [255, 255, 255];
    d[4 * i] = rgb[0]; d[4 * i + 1] = rgb[1]; d[4 * i + 2] = rgb[2]; d[4 * i + 3] = 255;
  }
  return out;
}

function drawPpi(state) {
  const w = ppi.width, h = ppi.height, cx = w / 2, cy = h / 2, rPix = Math.min(cx, cy) - 8;
  ppiCtx.fillStyle = "#05090e";
  ppiCtx.fillRect(0, 0, w, h);
  if (ppiRaster) ppiCtx.putImageData(ppiRaster, 0, 0);
  const frame = state.frame;
  const rangeM = frame && frame.radar.range_m ? frame.radar.range_m : null;
  // range rings every quarter of the range, heading line up
  ppiCtx.strokeStyle = "rgba(120,200,255,0.35)";
  ppiCtx.lineWidth = 1;
  ppiCtx.font = "11px system-ui, sans-serif";
  ppiCtx.fillStyle = "rgba(160,210,255,0.8)";
  for (let k = 1; k <= 4; k++) {
    ppiCtx.beginPath();
    ppiCtx.arc(cx, cy, rPix * k / 4, 0, 2 * Math.PI);
    ppiCtx.stroke();
    if (rangeM) ppiCtx.fillText(String(Math.round(rangeM * k / 4)), cx + 3, cy - rPix * k / 4 + 12);
  }
  ppiCtx.beginPath(); ppiCtx.moveTo(cx, cy); ppiCtx.lineTo(cx, cy - rPix); ppiCtx.stroke();
  ppiCtx.fillStyle = "#ffffff";
  ppiCtx.beginPath(); ppiCtx.moveTo(cx, cy - 7); ppiCtx.lineTo(cx - 5, cy + 5); ppiCtx.lineTo(cx + 5, cy + 5);
  ppiCtx.closePath(); ppiCtx.fill();
  if (!rangeM) return;
  const scale = rPix / rangeM;
  ppiCtx.save();
  ppiCtx.beginPath(); ppiCtx.arc(cx, cy, rPix, 0, 2 * Math.PI); ppiCtx.clip();
  ppiCtx.font = "bold 11px system-ui, sans-serif";
  if (frame) drawOutlines(frame, cx, cy, scale);
  if (frame) {  // trails: where each track has been over its last scans
    ppiCtx.lineWidth = 1;
    for (const t of state.tracks) {
      const pts = trails.get(t.id);
      if (!pts || pts.length < 2) continue;
      ppiCtx.strokeStyle = trackColour(t) + "88";
      ppiCtx.beginPath();
      pts.forEach(([x, y], k) => {
        const [f, st] = toVessel(x, y, frame.nav);
        const px = cx + st * scale, py = cy - f * scale;
        if (k === 0) ppiCtx.moveTo(px, py); else ppiCtx.lineTo(px, py);
      });
      ppiCtx.stroke();
    }
  }
  for (const t of state.tracks) {
    if (t.fwd_m === null || t.stbd_m === null) continue;
    const x = cx + t.stbd_m * scale, y = cy - t.fwd_m * scale;
    if (Math.hypot(x - cx, y - cy) > rPix + 4) continue;
    const colour = trackColour(t);
    ppiCtx.strokeStyle = colour; ppiCtx.fillStyle = colour; ppiCtx.lineWidth = 2;
    ppiCtx.setLineDash(t.status === "confirmed" ? [] : [3, 3]);
    ppiCtx.beginPath(); ppiCtx.arc(x, y, 6, 0, 2 * Math.PI); ppiCtx.stroke();
    if (t.rel_course_deg !== null && t.vector_m > 0) {
      const a = t.rel_course_deg * Math.PI / 180, L = t.vector_m * scale;
      ppiCtx.setLineDash([]);
      ppiCtx.beginPath(); ppiCtx.moveTo(x, y); ppiCtx.lineTo(x + Math.sin(a) * L, y - Math.cos(a) * L); ppiCtx.stroke();
    }
    ppiCtx.setLineDash([]);
    ppiCtx.fillText(String(t.id), x + 8, y - 6);
  }
  ppiCtx.restore();
}

// each fused object's outline (error polygon, or radar contour for radar-only objects): a
// closed ring in the map frame, drawn head-up from the frame's own navigation
function drawOutlines(frame, cx, cy, scale) {
  const outlines = frame.fusion.outlines || [];
  ppiCtx.lineWidth = 1.5;
  for (const o of outlines) {
    const colour = OUTLINE_COLOURS[o.kind] || "#ffffff";
    ppiCtx.strokeStyle = colour;
    ppiCtx.fillStyle = colour + "26";
    ppiCtx.beginPath();
    o.ring_map.forEach(([x, y], k) => {
      const [f, st] = toVessel(x, y, frame.nav);
      const px = cx + st * scale, py = cy - f * scale;
      if (k === 0) ppiCtx.moveTo(px, py); else ppiCtx.lineTo(px, py);
    });
    ppiCtx.closePath();
    ppiCtx.fill();
    ppiCtx.stroke();
  }
  document.body.dataset.outlines = String(outlines.length);
}

async function updateRadar(state) {
  const frame = state.frame;
  if (!frame || frame.index === ppiRasterFrame || radarLoading === frame.index) return;
  radarLoading = frame.index;
  try {
    const img = await loadImage(frame.radar.url);
    ppiRaster = rasterisePpi(decodeLabels(img));
    ppiRasterFrame = frame.index;
    document.body.dataset.radarFrame = String(frame.index);
    if (lastState) drawPpi(lastState);
  } catch (err) {
    console.warn(err);
  } finally {
    radarLoading = null;
  }
}

// ---------------------------------------------------------------- cameras
function cameraFigure(cam) {
  let fig = document.getElementById("cam-" + cam.name);
  if (!fig) {
    fig = document.createElement("figure");
    fig.className = "cam"; fig.id = "cam-" + cam.name;
    const c = document.createElement("canvas");
    c.width = cam.width; c.height = cam.height;
    const cap = document.createElement("figcaption");
    fig.appendChild(c); fig.appendChild(cap);
    $("cameras").appendChild(fig);
  }
  return fig;
}

function drawCamera(cam, fig) {
  const c = fig.querySelector("canvas");
  const g = c.getContext("2d");
  const raster = cameraRasters[cam.name];
  if (raster) g.putImageData(raster, 0, 0); else { g.fillStyle = "#000"; g.fillRect(0, 0, c.width, c.height); }
  const lw = Math.max(2, Math.round(c.width / 320));
  g.lineWidth = lw;
  g.font = `bold ${6 * lw}px system-ui, sans-serif`;
  const counts = {};
  for (const b of cam.boxes) {
    const [u0, v0, u1, v1] = b.box_uv;
    g.strokeStyle = BOX_COLOURS[b.status] || "#fff";
    g.fillStyle = g.strokeStyle;
    g.strokeRect(u0, v0, u1 - u0, v1 - v0);
    g.fillText(String(b.id), u0, Math.max(6 * lw, v0 - 2));
    counts[b.status] = (counts[b.status] || 0) + 1;
  }
  const parts = Object.entries(counts).map(([k, v]) => `${v} ${k.replace("_", "-")}`);
  fig.querySelector("figcaption").textContent = `${cam.name}: ${cam.boxes.length} boxes` + (parts.length ? " (" + parts.join(", ") + ")" : "");
}

async function updateCameras(state) {
  const frame = state.frame;
  if (!frame) return;
  for (const cam of frame.cameras) {
    const fig = cameraFigure(cam);
    if (cameraFrames[cam.name] !== frame.index) {
      cameraFrames[cam.name] = frame.index;
      try {
        const labels = decodeLabels(await loadImage(cam.url));
        const c = fig.querySelector("canvas");
        if (c.width !== labels.width || c.height !== labels.height) { c.width = labels.width; c.height = labels.height; }
        const out = c.getContext("2d").createImageData(labels.width, labels.height);
        const d = out.data;
        for (let i = 0; i < labels.ids.length; i++) {
          const rgb = CAMERA_RGB[labels.ids[i]] || [255, 255, 255];
          d[4 * i] = rgb[0]; d[4 * i + 1] = rgb[1]; d[4 * i + 2] = rgb[2]; d[4 * i + 3] = 255;
        }
        cameraRasters[cam.name] = out;
      } catch (err) {
        console.warn(err);
      }
    }
    drawCamera(cam, fig);
  }
}

// ---------------------------------------------------------------- tables
function row(cells, attrs = {}) {
  const tr = document.createElement("tr");
  for (const [k, v] of Object.entries(attrs)) tr.setAttribute(k, v);
  for (const cell of cells) {
    const td = document.createElement("td");
    if (cell instanceof Node) td.appendChild(cell); else td.textContent = cell;
    tr.appendChild(td);
  }
  return tr;
}

function renderTracks(state) {
  const body = $("tracks").querySelector("tbody");
  body.replaceChildren(...state.tracks.map((t) => row([
    String(t.id), trackClass(t), t.status, t.sensors.replace("_", "-"), fmt(t.range_m), fmt(t.bearing_deg),
    fmt(t.course_deg), fmt(t.speed_mps * 1.943844, 1), fmt(t.cpa_m), fmt(t.tcpa_s),
  ], { "data-track-id": String(t.id), "data-class": trackClass(t), "data-status": t.status })));
  $("tracks-count").textContent = String(state.tracks.length);
  document.body.dataset.tracks = String(state.tracks.length);
  document.body.dataset.trackIds = state.tracks.map((t) => t.id).join(",");
}

function intervalBars(counts, need) {
  const span = document.createElement("span");
  span.className = "bars";
  span.title = counts ? counts.join(" · ") : "no state";
  if (!counts) { span.textContent = "–"; return span; }
  for (const n of counts) {
    const b = document.createElement("span");
    b.style.height = `${Math.max(1, Math.min(18, (n / need) * 18))}px`;
    if (n >= need) b.className = "full";
    span.appendChild(b);
  }
  return span;
}

function yesNo(v) {
  const s = document.createElement("span");
  s.className = v ? "yes" : "no"; s.textContent = v ? "yes" : "no";
  return s;
}

function renderCalibration(state) {
  const body = $("calibration").querySelector("tbody");
  body.replaceChildren(...Object.entries(state.calibration).map(([cam, c]) => {
    const st = c.state, az = c.azimuth, ipm = c.ipm, ev = c.event;
    const converged = (st && st.converged) || (az && az.converged);
    const event = document.createElement("span");
    event.textContent = ev ? ev.text : "–";
    if (ev) event.title = ev.reason;
    return row([
      cam,
      st ? `${st.samples} (${st.inliers} in)` : "–",
      intervalBars(st ? st.per_interval : null, 5),
      yesNo(Boolean(converged)),
      az ? `v${az.version}: ${az.inliers}/${az.outliers}, ${fmt(az.rmse_deg, 2)}°` : "–",
      ipm ? `${fmt(ipm.roll_deg, 2)} / ${fmt(ipm.pitch_deg, 2)} / ${fmt(ipm.yaw_deg, 2)}` : "–",
      ipm ? `${fmt(ipm.cost, 3)} · ${ipm.n_rays}` : "–",
      event,
    ], { "data-camera": cam, "data-converged": String(Boolean(converged)) });
  }));
}

function renderServices(state) {
  const body = $("services").querySelector("tbody");
  body.replaceChildren(...Object.entries(state.services).map(([name, s]) => {
    const c = s.counters || {};
    return row([name, yesNo(s.alive.length > 0), s.state || "–", fmt(c.in), fmt(c.out), fmt(c.rejected), fmt(c.dropped), fmt(s.latency_p50_ms, 1)],
      { "data-service": name });
  }));
  $("errors").replaceChildren(...state.errors.map((e) => {
    const li = document.createElement("li");
    li.textContent = `${e.service}: ${e.error_class}: ${e.reason}`;
    return li;
  }));
}

function renderHeader(state) {
  $("root").textContent = state.root;
  const f = state.frame;
  $("frame-index").textContent = f ? String(f.index) : "–";
  $("heading").textContent = f ? fmt(f.nav.heading_deg, 1) + "°" : "–";
  $("ppi-range").textContent = f && f.radar.range_m ? String(f.radar.range_m) : "–";
  const counts = f ? f.fusion.counts : {};
  $("n-fused").textContent = fmt(counts.fused || 0);
  $("n-camera").textContent = fmt(counts.camera_only || 0);
  $("n-radar").textContent = fmt(counts.radar_only || 0);
  document.body.dataset.frame = f ? String(f.index) : "";
}

function render(state) {
  lastState = state;
  updateTrails(state);
  renderHeader(state);
  renderTracks(state);
  renderCalibration(state);
  renderServices(state);
  drawPpi(state);
  updateRadar(state);
  updateCameras(state);
  document.body.dataset.version = String(state.version);
}

function connect() {
  const es = new EventSource("/api/events");
  es.addEventListener("state", (ev) => render(JSON.parse(ev.data)));
  es.onopen = () => { $("conn").textContent = "live"; $("conn").className = "badge on"; document.body.dataset.connected = "true"; };
  es.onerror = () => { $("conn").textContent = "reconnecting…"; $("conn").className = "badge off"; document.body.dataset.connected = "false"; };
}

drawPpi({ frame: null, tracks: [] });
connect();
