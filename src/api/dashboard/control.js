// sunfarm dashboard, job control: pause/resume/requeue buttons, the ETA, the
// bucket map over the preview (live: which buckets render on which worker;
// once done: a render-cost heatmap; for a sequence, of the frame picked in
// the filmstrip), and thumbnails in the job list. app.js passes its helpers
// to init() and calls the hooks below; untrusted text is only ever set as
// textContent.

let ctx = null; // { api, blobOf, el, $, showJob, showError, frame }
const MAP_INTERVAL_MS = 1000; // at most one timeline request per this while rendering
const THUMB_INTERVAL_MS = 5000; // at most one thumbnail per job per this
const ACTIVE = new Set(["queued", "rendering", "paused"]);

export function init(helpers) {
  ctx = helpers;
  const { $ } = ctx;
  const act = (path) => () =>
    jobAction(() => ctx.api(`/v1/jobs/${map.jobId}/${path}`, { method: "POST" }));
  $("pause-button").addEventListener("click", act("pause"));
  $("resume-button").addEventListener("click", act("resume"));
  $("requeue-button").addEventListener("click", act("requeue"));
  $("requeue-all-button").addEventListener("click", act("requeue?all=true"));
  $("heatmap-toggle").addEventListener("change", () => draw());
  window.addEventListener("resize", () => draw());
}

async function jobAction(fn) {
  ctx.showError(ctx.$("job-error"), null);
  try {
    const job = await fn();
    if (job) ctx.showJob(job);
  } catch (err) {
    ctx.showError(ctx.$("job-error"), err);
  }
}

// `12 s`, `3 min 20 s`, `2 h 5 min`; a dash when unknown.
export function eta(s) {
  if (s == null) return "—";
  if (s < 60) return `${Math.round(s)} s`;
  if (s < 3600) return `${Math.floor(s / 60)} min ${Math.round(s % 60)} s`;
  return `${Math.floor(s / 3600)} h ${Math.round((s % 3600) / 60)} min`;
}

// ---------- job list: thumbnail and ETA ----------

const thumbs = new Map(); // job id -> { key, url, at, loading }

export function decorateRow(tr, job) {
  const { el } = ctx;
  const nameCell = tr.cells[0];
  const thumb = el("img", { class: "thumb", alt: "" });
  thumb.dataset.job = job.id;
  const cached = thumbs.get(job.id);
  if (cached && cached.url) thumb.src = cached.url;
  nameCell.prepend(thumb);
  tr.append(el("td", { class: "eta", text: job.status === "rendering" ? eta(job.eta_seconds) : "—" }));
  loadThumb(job);
}

async function loadThumb(job) {
  // Sequences have frame previews (their job preview answers 409).
  if (job.frames || job.status === "queued" || job.buckets_done === 0) return;
  const key = `${job.status}:${job.buckets_done}`;
  const entry = thumbs.get(job.id) || { key: null, url: null, at: 0, loading: false };
  thumbs.set(job.id, entry);
  if (entry.key === key || entry.loading) return;
  if (ACTIVE.has(job.status) && Date.now() - entry.at < THUMB_INTERVAL_MS) return;
  entry.loading = true;
  entry.at = Date.now();
  try {
    const blob = await ctx.blobOf(`/v1/jobs/${job.id}/preview.png`);
    const url = URL.createObjectURL(blob);
    if (entry.url) URL.revokeObjectURL(entry.url);
    entry.url = url;
    entry.key = key;
    for (const img of document.querySelectorAll(`img.thumb[data-job="${CSS.escape(job.id)}"]`)) img.src = url;
  } catch (_) {
    /* no thumbnail; the row still shows */
  } finally {
    entry.loading = false;
  }
}

// ---------- job page: buttons, ETA, bucket map ----------

const map = { jobId: null, job: null, frame: null, buckets: [], at: 0, timer: null, loading: false, abort: null, eta: null };

// What the map shows: the whole image of a one-image job, or the picked
// frame of a sequence ({ width, height, done, frame }); null: nothing yet.
function subject() {
  const job = map.job;
  if (!job) return null;
  if (!job.frames) return { width: job.width, height: job.height, done: job.status === "completed", frame: null };
  const f = ctx.frame();
  return f ? { width: f.width, height: f.height, done: f.status === "done", frame: f.frame } : null;
}

export function showJob(job) {
  const { $, el } = ctx;
  if (map.jobId !== job.id) closeJob();
  map.jobId = job.id;
  const before = map.job;
  map.job = job;
  $("pause-button").disabled = !(job.status === "queued" || job.status === "rendering");
  $("resume-button").disabled = job.status !== "paused";
  const ended = job.status === "failed" || job.status === "canceled";
  $("requeue-button").disabled = !ended;
  $("requeue-all-button").disabled = !ended;
  const facts = $("job-facts");
  // Status and bucket events carry the ETA (null until one is known): the
  // last one known stays while it renders.
  if (job.eta_seconds != null) map.eta = job.eta_seconds;
  if (job.status !== "rendering") map.eta = null;
  facts.append(el("dt", { text: "ETA" }), el("dd", { id: "job-eta", text: eta(map.eta) }));
  if ((job.attempts || 1) > 1) facts.append(el("dt", { text: "Attempts" }), el("dd", { text: String(job.attempts) }));
  // A sequence's map is of the frame picked in the filmstrip.
  const shown = subject();
  const frame = shown ? shown.frame : null;
  const changed = !before || before.status !== job.status || before.buckets_done !== job.buckets_done || map.frame !== frame;
  if (map.frame !== frame) {
    map.frame = frame;
    map.buckets = [];
    draw();
  }
  if (changed) scheduleMap();
  if (ACTIVE.has(job.status) && !map.timer) {
    // Buckets start between bucket events: look again while it renders.
    map.timer = setInterval(() => {
      if (!document.hidden) scheduleMap();
    }, MAP_INTERVAL_MS * 1.5);
  } else if (!ACTIVE.has(job.status) && map.timer) {
    clearInterval(map.timer);
    map.timer = null;
  }
}

export function closeJob() {
  if (map.abort) map.abort.abort();
  clearInterval(map.timer);
  clearTimeout(map.pending);
  Object.assign(map, { jobId: null, job: null, frame: null, buckets: [], at: 0, timer: null, pending: null, loading: false, abort: null, eta: null });
  const canvas = ctx && ctx.$("bucket-map");
  if (canvas) {
    canvas.hidden = true;
    canvas.classList.remove("alone");
    ctx.$("job-image").hidden = false;
    canvas.dataset.rendering = "0";
    canvas.dataset.done = "0";
  }
  if (ctx) ctx.$("bucket-legend").replaceChildren();
}

function scheduleMap() {
  if (map.pending) return;
  const wait = Math.max(0, MAP_INTERVAL_MS - (Date.now() - map.at));
  map.pending = setTimeout(() => {
    map.pending = null;
    loadMap();
  }, wait);
}

async function loadMap() {
  if (!map.jobId || map.loading || !subject()) return;
  const id = map.jobId;
  const frame = map.frame;
  map.loading = true;
  map.at = Date.now();
  map.abort = new AbortController();
  try {
    const query = frame === null ? "" : `?frame=${frame}`;
    const t = await ctx.api(`/v1/jobs/${id}/buckets${query}`, { signal: map.abort.signal });
    if (map.jobId !== id || map.frame !== frame) return;
    map.buckets = t.buckets;
    draw();
  } catch (_) {
    /* the map waits for the next try */
  } finally {
    map.loading = false;
  }
}

// A stable colour per worker id.
function workerColour(worker) {
  let h = 0;
  for (const c of worker || "") h = (h * 31 + c.charCodeAt(0)) % 360;
  return `hsl(${h} 85% 45%)`;
}

// Blue (cheap) to red (costly).
function costColour(t) {
  const hue = 220 - 220 * Math.min(1, Math.max(0, t));
  return `hsl(${hue} 90% 50% / 0.55)`;
}

function draw() {
  const { $, el } = ctx;
  const shown = subject();
  const canvas = $("bucket-map");
  const img = $("job-image");
  // A sequence's frame has an image only once done: until then the map is
  // drawn on its own in the viewer (done buckets grey), not over the image
  // of another frame.
  const alone = Boolean(shown && shown.frame !== null && !shown.done);
  canvas.classList.toggle("alone", alone);
  img.hidden = alone;
  const wrongFrame = shown && shown.frame !== null && img.dataset.frame !== String(shown.frame);
  if (!shown || (!alone && (wrongFrame || !img.getAttribute("src") || !img.clientWidth))) {
    canvas.hidden = true;
    return;
  }
  canvas.width = shown.width;
  canvas.height = shown.height;
  if (alone) {
    // Sized as the viewer sizes frames: small ones larger.
    const scale = Math.max(1, Math.floor(512 / shown.width));
    canvas.style.width = `${shown.width * scale}px`;
    canvas.style.height = "auto";
  } else {
    canvas.style.width = `${img.clientWidth}px`;
    canvas.style.height = `${img.clientHeight}px`;
  }
  const g = canvas.getContext("2d");
  g.clearRect(0, 0, canvas.width, canvas.height);
  const rendering = map.buckets.filter((b) => b.status === "rendering");
  const done = map.buckets.filter((b) => b.status === "done");
  if (alone) {
    g.fillStyle = "hsl(210 12% 62%)";
    for (const b of done) g.fillRect(b.x, b.y, b.w, b.h);
  }
  const heat = shown.done && $("heatmap-toggle").checked;
  const line = Math.max(1, Math.round(shown.width / 256));
  if (heat) {
    const costs = done.map((b) => b.render_ms);
    const lo = Math.min(...costs);
    const hi = Math.max(...costs);
    for (const b of done) {
      g.fillStyle = costColour(hi > lo ? (b.render_ms - lo) / (hi - lo) : 0.5);
      g.fillRect(b.x, b.y, b.w, b.h);
    }
  } else {
    for (const b of rendering) {
      const c = workerColour(b.worker);
      g.fillStyle = c.replace(")", " / 0.25)");
      g.fillRect(b.x, b.y, b.w, b.h);
      g.strokeStyle = c;
      g.lineWidth = line * 2;
      g.strokeRect(b.x + line, b.y + line, b.w - 2 * line, b.h - 2 * line);
    }
  }
  canvas.hidden = !(alone || heat || rendering.length);
  canvas.dataset.mode = heat ? "heatmap" : "live";
  canvas.dataset.rendering = String(rendering.length);
  canvas.dataset.done = String(done.length);
  canvas.dataset.frame = shown.frame === null ? "" : String(shown.frame);
  // The legend: each worker's colour and what it holds and did.
  const workers = new Map();
  for (const b of map.buckets) {
    if (!b.worker || b.status === "queued") continue;
    const w = workers.get(b.worker) || { rendering: 0, done: 0 };
    if (b.status === "rendering") w.rendering += 1;
    else w.done += 1;
    workers.set(b.worker, w);
  }
  const items = [...workers.entries()].sort().map(([worker, n]) => {
    const swatch = el("span", { class: "swatch" });
    swatch.style.background = workerColour(worker);
    const li = el("li", {}, swatch, el("code", { text: worker }), el("span", { text: ` ${n.rendering} rendering, ${n.done} done` }));
    li.dataset.worker = worker;
    return li;
  });
  if (heat && done.length) {
    const costs = done.map((b) => b.render_ms);
    items.push(el("li", { class: "muted", text: `render time per bucket: ${Math.min(...costs)} ms (blue) to ${Math.max(...costs)} ms (red)` }));
  }
  $("bucket-legend").replaceChildren(...items);
}

// The preview or final image changed size or content.
export function redraw() {
  if (ctx) draw();
}
