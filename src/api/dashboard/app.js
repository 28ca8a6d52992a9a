// sunfarm dashboard: a job list, a job page with a live preview, and an upload
// form, over the /v1 API. Everything goes through fetch() so that the token
// (kept in localStorage) travels as `Authorization: Bearer`, also for the event
// stream (read from the response body: EventSource cannot send headers) and
// for images (loaded as blobs). Untrusted text is only ever set as textContent.

import { bindFrames, clearFrames, loadFrameImage, loadFrames, scheduleFrames } from "/dashboard/frames.js";
import * as control from "./control.js";

const $ = (id) => document.getElementById(id);
const TOKEN_KEY = "sunfarm.token";
const FINAL = new Set(["completed", "failed", "canceled"]);
const PREVIEW_INTERVAL_MS = 400; // at most one preview.png per this while rendering
const SUMMARY_INTERVAL_MS = 5000;

// ---------- API ----------

class ApiError extends Error {
  constructor(status, body) {
    const e = (body && body.error) || {};
    super(e.message || `HTTP ${status}`);
    this.status = status;
    this.code = e.code || "http_error";
    this.file = e.file || null;
    this.line = e.line || null;
    this.column = e.column || null;
  }
  // `file:line:column: message` for scene errors, the message otherwise.
  describe() {
    if (this.file) {
      const place = [this.file, this.line, this.column].filter((p) => p).join(":");
      return `${place}: ${this.message}`;
    }
    return this.message;
  }
}

function token() {
  return localStorage.getItem(TOKEN_KEY) || "";
}

function authHeaders(extra = {}) {
  const t = token();
  return t ? { ...extra, Authorization: `Bearer ${t}` } : extra;
}

// `sent`: the token the request went with (a 401 of a request sent before
// the token was entered must not ask for it again).
async function errorOf(res, sent = token()) {
  let body = null;
  try {
    body = await res.json();
  } catch (_) {
    /* not JSON */
  }
  const err = new ApiError(res.status, body);
  if (res.status === 401 && sent === token()) askForToken();
  return err;
}

async function api(path, { method = "GET", json, body, signal } = {}) {
  const sent = token();
  const headers = authHeaders(json !== undefined ? { "Content-Type": "application/json" } : {});
  const res = await fetch(path, {
    method,
    headers,
    signal,
    body: json !== undefined ? JSON.stringify(json) : body,
  });
  if (!res.ok) throw await errorOf(res, sent);
  return res.status === 204 ? null : res.json();
}

async function blobOf(path, signal) {
  const res = await fetch(path, { headers: authHeaders(), signal, cache: "no-store" });
  if (!res.ok) throw await errorOf(res);
  return res.blob();
}

// Server-Sent Events from a fetch() body: yields {event, data, id}.
// `lastId` resumes a stream that sends ids (`Last-Event-ID`).
async function* events(path, signal, lastId = null) {
  const extra = { Accept: "text/event-stream" };
  if (lastId) extra["Last-Event-ID"] = lastId;
  const sent = token();
  const res = await fetch(path, {
    headers: authHeaders(extra),
    signal,
    cache: "no-store",
  });
  if (!res.ok) throw await errorOf(res, sent);
  const reader = res.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return;
    buffer += value;
    buffer = buffer.replace(/\r\n?/g, "\n");
    let end;
    while ((end = buffer.indexOf("\n\n")) >= 0) {
      const block = buffer.slice(0, end);
      buffer = buffer.slice(end + 2);
      let event = "message";
      let id = null;
      const data = [];
      for (const line of block.split("\n")) {
        if (line === "" || line.startsWith(":")) continue; // keep-alive comments
        const colon = line.indexOf(":");
        const field = colon < 0 ? line : line.slice(0, colon);
        let val = colon < 0 ? "" : line.slice(colon + 1);
        if (val.startsWith(" ")) val = val.slice(1);
        if (field === "event") event = val;
        else if (field === "id") id = val;
        else if (field === "data") data.push(val);
      }
      if (data.length) yield { event, data: data.join("\n"), id };
    }
  }
}

// ---------- small helpers ----------

function el(tag, props = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(props)) {
    if (k === "class") node.className = v;
    else if (k === "text") node.textContent = v;
    else if (k.startsWith("data-")) node.setAttribute(k, v);
    else node[k] = v;
  }
  node.append(...children);
  return node;
}

function percent(progress) {
  return `${Math.floor(progress * 100)} %`;
}

function when(iso) {
  if (!iso) return "—";
  const d = new Date(iso);
  const today = new Date().toDateString() === d.toDateString();
  return today ? d.toLocaleTimeString() : d.toLocaleString();
}

function seconds(s) {
  if (s == null) return "—";
  if (s < 60) return `${s.toFixed(1)} s`;
  const m = Math.floor(s / 60);
  return `${m} min ${Math.round(s - m * 60)} s`;
}

function badge(status) {
  return el("span", { class: `badge ${status}`, text: status });
}

// One notice line at the top; `kind` lets a later success clear only its
// own kind of problem (a list refresh must not hide "Job deleted.").
function showNotice(text, kind = "info") {
  const n = $("notice");
  n.textContent = text;
  n.hidden = !text;
  n.dataset.kind = kind;
}

function clearNotice(...kinds) {
  if (kinds.includes($("notice").dataset.kind)) showNotice("");
}

function askForToken() {
  showNotice("This server needs an API token: enter it above and press Save.", "auth");
  $("token").focus();
}

function showError(box, err) {
  box.hidden = !err;
  box.textContent = err ? (err instanceof ApiError ? err.describe() : String(err.message || err)) : "";
}

// ---------- token ----------

function showTokenState() {
  $("token-state").textContent = token() ? "token saved in this browser" : "no token";
}

$("token-form").addEventListener("submit", (e) => {
  e.preventDefault();
  const t = $("token").value.trim();
  if (t) localStorage.setItem(TOKEN_KEY, t);
  $("token").value = "";
  showTokenState();
  showNotice("");
  loadMe();
  route();
});

$("token-clear").addEventListener("click", () => {
  localStorage.removeItem(TOKEN_KEY);
  showTokenState();
  loadMe();
});

// ---------- who is signed in (GET /v1/me) ----------

// The caller's role decides which actions are shown; the server checks
// every request anyway, so this only spares clicks that would get a 403.
const me = { user: null, role: "admin", quotas: {}, usage: null };

function may(action) {
  if (action === "submit") return me.role === "admin" || me.role === "submitter";
  // A submitter only ever sees its own jobs, which it may change.
  if (action === "change") return me.role === "admin" || me.role === "submitter";
  return true;
}

function usageText() {
  const u = me.usage;
  if (!u) return "";
  const q = me.quotas || {};
  const of = (n, max, unit = "") => (max === undefined ? `${n}${unit}` : `${n} of ${max}${unit}`);
  return ` · active jobs ${of(u.active_jobs, q.max_active_jobs)} · disk ${of(u.disk_mb, q.max_disk_mb, " MiB")}`;
}

function applyRole() {
  $("whoami").hidden = !me.user;
  $("me-name").textContent = me.user || "";
  $("me-role").textContent = me.role;
  $("me-usage").textContent = usageText();
  $("upload").hidden = !may("submit");
  for (const id of ["priority-form", "cancel-button", "delete-button"]) {
    $(id).hidden = !may("change");
  }
}

async function loadMe() {
  try {
    const m = await api("/v1/me");
    Object.assign(me, { user: m.user, role: m.role, quotas: m.quotas || {}, usage: m.usage });
  } catch (err) {
    // No (valid) token yet: show everything; the server answers 401.
    Object.assign(me, { user: null, role: "admin", quotas: {}, usage: null });
  }
  applyRole();
}

// ---------- job list ----------

const list = { timer: null, cursor: null, extra: [], loading: false, again: false, shown: null };

function jobRow(job) {
  const progress = el("progress", { max: 1, value: job.progress });
  progress.setAttribute("aria-label", `${job.name}: ${percent(job.progress)}`);
  const row = el(
    "tr",
    { "data-id": job.id, "data-status": job.status },
    el("td", {}, el("a", { href: `#/jobs/${job.id}`, text: job.name || job.id })),
    el("td", {}, badge(job.status)),
    el("td", { class: "num", text: String(job.priority) }),
    el("td", { class: "progress-cell" }, progress, el("span", { text: percent(job.progress) })),
    el("td", { text: when(job.created_at) }),
    el("td", { text: when(job.started_at) }),
    el("td", { text: when(job.finished_at) }),
  );
  control.decorateRow(row, job);
  return row;
}

function listQuery(cursor) {
  const q = new URLSearchParams();
  const status = $("status-filter").value;
  if (status) q.set("status", status);
  if (cursor) q.set("cursor", cursor);
  q.set("limit", "50");
  return `/v1/jobs?${q}`;
}

// Refreshes the first page; pages loaded with "older" stay below it.
async function refreshList() {
  if (list.loading) {
    list.again = true; // the filter changed mid-request: ask again after it
    return;
  }
  list.loading = true;
  list.again = false;
  try {
    const first = await api(listQuery(null));
    const jobs = first.jobs.concat(list.extra.filter((j) => !first.jobs.some((p) => p.id === j.id)));
    const shown = JSON.stringify(jobs);
    if (shown !== list.shown) {
      if (me.user) loadMe(); // usage changes with the jobs
      // Keep keyboard focus on the same job's link across the refresh.
      const focused = document.activeElement?.closest?.("#jobs tr")?.dataset.id;
      $("jobs").tBodies[0].replaceChildren(...jobs.map(jobRow));
      list.shown = shown;
      if (focused) document.querySelector(`#jobs tr[data-id="${CSS.escape(focused)}"] a`)?.focus();
    }
    $("jobs-empty").hidden = jobs.length > 0;
    if (!list.extra.length) list.cursor = first.next_cursor;
    $("more").hidden = !list.cursor;
    clearNotice("auth", "list");
  } catch (err) {
    if (err.status !== 401) showNotice(`Cannot load jobs: ${err.message}`, "list");
  } finally {
    list.loading = false;
    if (list.again) refreshList();
  }
}

$("more").addEventListener("click", async () => {
  try {
    const older = await api(listQuery(list.cursor));
    list.extra = list.extra.concat(older.jobs);
    list.cursor = older.next_cursor;
    await refreshList();
  } catch (err) {
    showNotice(`Cannot load jobs: ${err.message}`, "list");
  }
});

$("status-filter").addEventListener("change", () => {
  list.extra = [];
  list.cursor = null;
  refreshList();
});

// The list follows the farm-wide event stream (see `followFarm`) instead of
// polling: a job created, changing status or deleted reloads the first page,
// progress updates its row in place.
function startList() {
  list.timer = true;
  refreshList();
}

function stopList() {
  list.timer = null;
}

function showProgress(p) {
  const row = document.querySelector(`#jobs tr[data-id="${CSS.escape(p.id)}"]`);
  if (!row) return;
  const bar = row.querySelector("progress");
  const text = row.querySelector(".progress-cell span");
  if (bar) bar.value = p.progress;
  if (text) text.textContent = percent(p.progress);
}

// ---------- farm-wide events, summary, workers ----------

const farm = { lastId: null, listTimer: null, workersTimer: null, summaryTimer: null };

function soon(key, fn, ms) {
  if (farm[key]) return;
  farm[key] = setTimeout(() => {
    farm[key] = null;
    fn();
  }, ms);
}

function onFarmEvent(ev) {
  if (ev.id) farm.lastId = ev.id;
  const name = ev.event;
  const listShown = !$("list-view").hidden;
  const workersShown = !$("workers-view").hidden;
  if (name === "job_progress") {
    if (listShown) showProgress(JSON.parse(ev.data));
  } else if (name.startsWith("job_") || name === "ready" || name === "resync") {
    if (listShown) soon("listTimer", refreshList, 200);
  }
  if ((name.startsWith("worker_") || name === "ready" || name === "resync") && workersShown) {
    soon("workersTimer", refreshWorkers, 200);
  }
  if (name !== "job_progress") soon("summaryTimer", refreshSummary, 300);
}

// Follows `/v1/events` for as long as the page is open, resuming after a
// dropped connection with the last id seen (a `resync` then reloads).
async function followFarm() {
  for (;;) {
    try {
      for await (const ev of events("/v1/events", undefined, farm.lastId)) onFarmEvent(ev);
    } catch (_) {
      /* reconnect below */
    }
    await new Promise((r) => setTimeout(r, 1000));
  }
}

async function refreshSummary() {
  try {
    const f = await api("/v1/farm");
    const counts = (o) =>
      Object.entries(o)
        .filter(([, n]) => n > 0)
        .map(([k, n]) => `${n} ${k}`)
        .join(", ") || "none";
    $("sum-queue").textContent = String(f.queue_depth);
    $("sum-jobs").textContent = counts(f.jobs);
    $("sum-workers").textContent = counts(f.workers);
    $("sum-rate").textContent = `${f.buckets_per_second.toFixed(1)} buckets/s, ${Math.round(f.rays_per_second).toLocaleString()} rays/s`;
  } catch (_) {
    /* the list shows what is wrong */
  }
}

function workerRow(w) {
  const current = w.current_buckets
    .slice(0, 4)
    .map((b) => `${b.job_id.slice(0, 8)}…${b.frame == null ? "" : ` f${b.frame}`} #${b.bucket}`)
    .join(", ");
  const more = w.current_buckets.length > 4 ? ` +${w.current_buckets.length - 4}` : "";
  const actions = el("td", { class: "row-actions" });
  const button = (label, path, method, cls) => {
    const b = el("button", { type: "button", text: label });
    if (cls) b.className = cls;
    b.setAttribute("aria-label", `${label} ${w.name}`);
    b.addEventListener("click", async () => {
      showError($("workers-error"), null);
      try {
        await api(path, { method });
      } catch (err) {
        showError($("workers-error"), err);
      }
      refreshWorkers();
    });
    return b;
  };
  const base = `/v1/workers/${encodeURIComponent(w.id)}`;
  if (w.status === "offline") actions.append(button("Forget", base, "DELETE", "danger"));
  else if (w.draining) actions.append(button("Undrain", `${base}/undrain`, "POST"));
  else actions.append(button("Drain", `${base}/drain`, "POST"));
  return el(
    "tr",
    { "data-id": w.id, "data-status": w.status },
    el("td", { text: w.name }),
    el("td", {}, badge(w.status)),
    el("td", { text: w.kind }),
    el("td", { class: "num", text: String(w.threads) }),
    el("td", { class: "tags" }, ...w.tags.map((t) => el("span", { text: t }))),
    el("td", { text: current + more || "—" }),
    el("td", { class: "num", text: String(w.buckets_rendered) }),
    el("td", { class: "num", text: Math.round(w.rays_per_second).toLocaleString() }),
    el("td", { text: when(w.last_seen) }),
    actions,
  );
}

async function refreshWorkers() {
  try {
    const { workers } = await api("/v1/workers");
    $("workers").tBodies[0].replaceChildren(...workers.map(workerRow));
    $("workers-empty").hidden = workers.length > 0;
    showError($("workers-error"), null);
  } catch (err) {
    if (err.status !== 401) showError($("workers-error"), err);
  }
}

// ---------- upload ----------

// The files to send: the scene, and assets with their path relative to it;
// for a sequence, every file of the picked folder (`folderFiles`).
const upload = { scene: null, assets: [], folderFiles: null };
const SCENE_RE = /\.(sc|sca)$/i;

// Paths the scene text names whose last part is `name` (a good first guess
// for a file picked on its own: `tex/checker.png` for `checker.png`).
async function guessPath(name) {
  if (!upload.scene) return name;
  const text = await upload.scene.text();
  const tokens = text.match(/"[^"\n]*"|[^\s"{}]+/g) || [];
  for (let t of tokens) {
    t = t.replace(/^"|"$/g, "").replace(/\\/g, "/").replace(/^\/\//, "");
    if (t === name || t.endsWith(`/${name}`)) return t.replace(/^\.\//, "");
  }
  return name;
}

function renderAssets() {
  const body = $("asset-table").tBodies[0];
  body.replaceChildren(
    ...upload.assets.map((asset, i) => {
      const input = el("input", { type: "text", value: asset.path, spellcheck: false });
      input.setAttribute("aria-label", `Path of ${asset.file.name}`);
      input.addEventListener("input", () => {
        asset.path = input.value;
        asset.edited = true;
      });
      const remove = el("button", { type: "button", text: "Remove" });
      remove.setAttribute("aria-label", `Remove ${asset.file.name}`);
      remove.addEventListener("click", () => {
        upload.assets.splice(i, 1);
        renderAssets();
      });
      return el("tr", {}, el("td", { text: asset.file.name }), el("td", {}, input), el("td", {}, remove));
    }),
  );
  $("asset-table").hidden = upload.assets.length === 0;
}

async function reguessPaths() {
  for (const asset of upload.assets) {
    if (!asset.edited && !asset.fromFolder) asset.path = await guessPath(asset.file.name);
  }
  renderAssets();
}

$("scene-input").addEventListener("change", async () => {
  upload.scene = $("scene-input").files[0] || null;
  upload.folderFiles = null;
  upload.assets = upload.assets.filter((a) => !a.fromFolder);
  $("folder-input").value = "";
  hideFolderScene();
  await reguessPaths();
});

$("asset-input").addEventListener("change", async () => {
  for (const file of $("asset-input").files) {
    upload.assets.push({ file, path: await guessPath(file.name), edited: false, fromFolder: false });
  }
  $("asset-input").value = "";
  renderAssets();
});

function hideFolderScene() {
  $("folder-scene").hidden = true;
  $("folder-scene-label").hidden = true;
}

// A picked folder: its scene file, and every other file under the scene's
// own folder with its path relative to it (hidden files left out).
function useFolderScene(files, scenePath) {
  const dir = scenePath.includes("/") ? scenePath.slice(0, scenePath.lastIndexOf("/") + 1) : "";
  upload.scene = files.find((f) => f.webkitRelativePath === scenePath);
  upload.assets = upload.assets.filter((a) => !a.fromFolder);
  for (const file of files) {
    const rel = file.webkitRelativePath;
    if (rel === scenePath || !rel.startsWith(dir)) continue;
    const path = rel.slice(dir.length);
    if (path.split("/").some((part) => part.startsWith("."))) continue;
    upload.assets.push({ file, path, edited: false, fromFolder: true });
  }
  renderAssets();
}

$("folder-input").addEventListener("change", () => {
  const files = [...$("folder-input").files];
  if (!files.length) return;
  upload.folderFiles = files;
  $("scene-input").value = "";
  // Shallowest scene first: the main scene rather than an included part.
  const scenes = files
    .map((f) => f.webkitRelativePath)
    .filter((p) => SCENE_RE.test(p))
    .sort((a, b) => a.split("/").length - b.split("/").length || a.localeCompare(b));
  if (!scenes.length) {
    showError($("upload-error"), new Error("That folder holds no .sc or .sca file."));
    return;
  }
  showError($("upload-error"), null);
  const select = $("folder-scene");
  select.replaceChildren(...scenes.map((p) => el("option", { value: p, text: p })));
  // Shown even with one choice: it says which file goes as the scene.
  select.hidden = false;
  $("folder-scene-label").hidden = false;
  select.onchange = () => useFolderScene(files, select.value);
  useFolderScene(files, scenes[0]);
});

$("upload-form").addEventListener("submit", async (e) => {
  e.preventDefault();
  const errorBox = $("upload-error");
  showError(errorBox, null);
  const pattern = $("pattern-input").value.trim();
  const form = pattern ? sequenceForm(pattern, errorBox) : sceneForm(errorBox);
  if (!form) return;
  const name = $("job-name-input").value.trim();
  if (name) form.append("name", name);
  form.append("priority", $("priority-input").value || "50");
  const button = $("submit-button");
  button.disabled = true;
  $("upload-state").textContent = "Uploading…";
  try {
    const job = await api("/v1/jobs", { method: "POST", body: form });
    $("upload-state").textContent = `Submitted ${job.name}.`;
    resetUpload();
    location.hash = `#/jobs/${job.id}`;
  } catch (err) {
    $("upload-state").textContent = "";
    showError(errorBox, err);
  } finally {
    button.disabled = false;
  }
});

// A sequence: every (non-hidden) file of the picked folder with its path
// inside it, the pattern naming the frame files and the frame set.
function sequenceForm(pattern, errorBox) {
  const frames = $("frames-input").value.trim();
  if (!frames) {
    showError(errorBox, new Error("A sequence needs its frames (1-240, 1-240x2, 1,5,10-20)."));
    $("frames-input").focus();
    return null;
  }
  if (!upload.folderFiles) {
    showError(errorBox, new Error("Pick the sequence's folder (its frame files and the files they use)."));
    $("folder-input").focus();
    return null;
  }
  const form = new FormData();
  form.append("scene_pattern", pattern);
  form.append("frames", frames);
  for (const file of upload.folderFiles) {
    const path = file.webkitRelativePath.split("/").slice(1);
    if (!path.length || path.some((part) => part.startsWith("."))) continue;
    form.append("asset", file, path.join("/"));
  }
  return form;
}

function sceneForm(errorBox) {
  if (!upload.scene) {
    showError(errorBox, new Error("Pick a scene file (or a folder with one) first."));
    $("scene-input").focus();
    return null;
  }
  // Exactly what `curl -F scene=@x.sc -F asset=@tex/a.png;filename=tex/a.png` sends.
  const form = new FormData();
  form.append("scene", upload.scene, upload.scene.name);
  for (const asset of upload.assets) form.append("asset", asset.file, asset.path.trim());
  return form;
}

function resetUpload() {
  upload.scene = null;
  upload.assets = [];
  upload.folderFiles = null;
  for (const id of ["scene-input", "asset-input", "folder-input", "job-name-input", "pattern-input", "frames-input"]) {
    $(id).value = "";
  }
  hideFolderScene();
  renderAssets();
}

// ---------- job page ----------

const page = {
  id: null, job: null, abort: null, imageUrl: null, previewTimer: null, lastPreview: 0, shownPriority: null,
  // Sequences: the frames by number, the one shown, thumbnails by number.
  frames: new Map(), selected: null, thumbs: new Map(), framesTimer: null, lastFrames: 0,
};

function fact(term, value) {
  return [el("dt", { text: term }), el("dd", {}, value)];
}

function showJob(job) {
  page.job = job;
  $("job-name").textContent = job.name || job.id;
  document.title = `${job.name || job.id} · sunfarm`;
  $("job-progress").value = job.progress;
  $("job-percent").textContent = percent(job.progress);
  const stats = job.stats || {};
  $("job-facts").replaceChildren(
    ...fact("Status", badge(job.status)),
    ...fact("Priority", String(job.priority)),
    ...(job.owner ? fact("Owner", job.owner) : []),
    ...fact("Size", `${job.width} × ${job.height}`),
    ...fact("Buckets", `${job.buckets_done} of ${job.buckets_total}`),
    ...fact("Created", when(job.created_at)),
    ...fact("Started", when(job.started_at)),
    ...fact("Finished", when(job.finished_at)),
    ...fact("Wall time", seconds(stats.wall_seconds)),
    ...fact("Render time", seconds(stats.render_seconds)),
    ...fact("Rays", (stats.rays || 0).toLocaleString()),
    ...fact("Job id", el("code", { text: job.id })),
  );
  $("job-view").dataset.status = job.status;
  const frame = job.frames ? page.frames.get(page.selected) : null;
  // A sequence downloads the shown frame (once done) or every done frame.
  const done = job.frames ? frame?.status === "done" : job.status === "completed";
  const links = frame ? frame.links : job.links;
  // A frame is saved as its scene file's name (shot.0007.exr).
  const stem = frame ? frame.scene_file.split("/").pop().replace(/\.[^.]*$/, "") : job.name || job.id;
  for (const [id, link] of [["download-exr", links.image_exr], ["download-png", links.image_png]]) {
    const a = $(id);
    a.hidden = !done;
    a.href = link;
    a.download = `${stem}.${id.endsWith("exr") ? "exr" : "png"}`;
  }
  $("sequence").hidden = !job.frames;
  $("download-tar").hidden = !(job.frames && job.frames.done > 0);
  $("download-tar").href = `/v1/jobs/${job.id}/images.tar`;
  // shot.####.sc → shot.tar
  const base = job.frames?.pattern.split("/").pop().replace(/\.[^.]*$/, "").replace(/[._-]*(#+|%0?\d*d)/, "");
  $("download-tar").download = `${base || "frames"}.tar`;
  if (job.frames) $("frames-count").textContent = `(${job.frames.done} of ${job.frames.count} done)`;
  const final = FINAL.has(job.status);
  $("cancel-button").disabled = final;
  $("priority-form").querySelector("button").disabled = final;
  $("job-priority").disabled = final;
  // Only a change on the server overwrites what the user may be typing.
  if (page.shownPriority !== job.priority) {
    $("job-priority").value = job.priority;
    page.shownPriority = job.priority;
  }
  const warnings = Array.isArray(job.warnings) ? job.warnings : [];
  $("job-warnings").hidden = warnings.length === 0;
  $("job-warnings").querySelector("ul").replaceChildren(
    ...warnings.map((w) => el("li", { text: w.file ? `${w.file}:${w.line}:${w.column}: ${w.message}` : w.message || String(w) })),
  );
  const errBox = $("job-error");
  errBox.hidden = !job.error;
  errBox.textContent = job.error ? `Failed: ${job.error}` : "";
  control.showJob(job);
}

// The final image once completed, the preview so far otherwise; for a
// sequence, of the frame picked in the filmstrip.
async function loadImage() {
  const job = page.job;
  if (!job) return;
  if (job.frames) return loadFrameImage(job);
  const done = job.status === "completed";
  page.lastPreview = Date.now();
  try {
    const blob = await blobOf(done ? job.links.image_png : job.links.preview_png, page.abort.signal);
    if (!page.job || page.job.id !== job.id) return;
    const url = URL.createObjectURL(blob);
    const img = $("job-image");
    img.onload = () => {
      // Small images are shown larger, with crisp pixels.
      const scale = Math.max(1, Math.floor(512 / img.naturalWidth));
      img.style.width = `${img.naturalWidth * scale}px`;
      img.classList.toggle("pixelated", scale > 1);
      control.redraw();
    };
    img.src = url;
    if (page.imageUrl) URL.revokeObjectURL(page.imageUrl);
    page.imageUrl = url;
    img.dataset.kind = done ? "final" : "preview";
    img.alt = done ? `Rendered image of ${job.name}` : `Preview of ${job.name}: ${job.buckets_done} of ${job.buckets_total} buckets`;
    $("image-caption").textContent = done
      ? `Final image, ${job.width} × ${job.height}.`
      : `Preview: ${job.buckets_done} of ${job.buckets_total} buckets${FINAL.has(job.status) ? "" : ", filling in live"}.`;
  } catch (err) {
    if (err.name !== "AbortError") $("image-caption").textContent = `No image: ${err.message}`;
  }
}

// Preview refreshes are throttled: many small buckets would otherwise ask
// the server for one PNG each.
function schedulePreview() {
  if (page.previewTimer) return;
  const wait = Math.max(0, PREVIEW_INTERVAL_MS - (Date.now() - page.lastPreview));
  page.previewTimer = setTimeout(() => {
    page.previewTimer = null;
    loadImage();
  }, wait);
}

// Follows the job's events, resuming after the last id seen when the
// connection drops (a `resync` means events were lost: reload).
async function followJob(id) {
  const signal = page.abort.signal;
  let lastId = null;
  while (!signal.aborted && page.job && !FINAL.has(page.job.status)) {
    try {
      for await (const ev of events(`/v1/jobs/${id}/events`, signal, lastId)) {
        if (ev.id) lastId = ev.id;
        if (ev.event === "status" || ev.event === "resync") {
          const before = page.job.status;
          showJob(JSON.parse(ev.data));
          if (ev.event === "resync" && page.job.frames) scheduleFrames();
          if (ev.event === "resync" || before !== page.job.status) schedulePreview();
        } else if (ev.event === "bucket") {
          const b = JSON.parse(ev.data);
          showJob({ ...page.job, buckets_done: b.buckets_done, buckets_total: b.buckets_total, progress: b.progress, eta_seconds: b.eta_seconds });
          if (page.job.frames) scheduleFrames();
          else schedulePreview();
        } else if (ev.event === "frame") {
          const f = JSON.parse(ev.data);
          showJob({ ...page.job, frames: { ...page.job.frames, done: f.frames_done } });
          scheduleFrames();
        } else if (ev.event === "deleted") {
          showNotice("This job was deleted.");
          location.hash = "#/";
          return;
        }
      }
      // The stream ended (job final or server stopping): read the truth.
      showJob(await api(`/v1/jobs/${id}`, { signal }));
    } catch (err) {
      if (signal.aborted) return;
      if (err.status === 404) {
        showNotice("This job no longer exists.");
        return;
      }
      if (err.status === 401) return;
    }
    if (!FINAL.has(page.job.status)) await new Promise((r) => setTimeout(r, 2000));
  }
  clearTimeout(page.previewTimer);
  page.previewTimer = null;
  if (!signal.aborted && page.job?.frames) await loadFrames();
  if (!signal.aborted) await loadImage();
}

async function openJob(id) {
  closeJob();
  page.id = id;
  page.abort = new AbortController();
  showError($("job-error"), null);
  $("job-image").removeAttribute("src");
  $("image-caption").textContent = "";
  $("filmstrip").replaceChildren();
  try {
    showJob(await api(`/v1/jobs/${id}`, { signal: page.abort.signal }));
    if (page.job.frames) await loadFrames();
  } catch (err) {
    if (err.name === "AbortError") return;
    $("job-name").textContent = id;
    showError($("job-error"), err);
    return;
  }
  await loadImage();
  followJob(id);
}

function closeJob() {
  control.closeJob();
  if (page.abort) page.abort.abort();
  clearTimeout(page.previewTimer);
  page.previewTimer = null;
  clearFrames();
  page.job = null;
  page.id = null;
  page.shownPriority = null;
}

async function jobAction(fn) {
  showError($("job-error"), null);
  try {
    const job = await fn();
    if (job) showJob(job);
  } catch (err) {
    showError($("job-error"), err);
  }
}

$("cancel-button").addEventListener("click", () =>
  jobAction(() => api(`/v1/jobs/${page.id}/cancel`, { method: "POST" })),
);

$("priority-form").addEventListener("submit", (e) => {
  e.preventDefault();
  const priority = Number($("job-priority").value);
  jobAction(() => api(`/v1/jobs/${page.id}`, { method: "PATCH", json: { priority } }));
});

$("delete-button").addEventListener("click", () => $("delete-dialog").showModal());
$("delete-keep").addEventListener("click", () => $("delete-dialog").close());
$("delete-confirm").addEventListener("click", async () => {
  $("delete-dialog").close();
  const id = page.id;
  await jobAction(async () => {
    await api(`/v1/jobs/${id}`, { method: "DELETE" });
    showNotice("Job deleted.");
    location.hash = "#/";
    return null;
  });
});

// With a token, a plain link would arrive without it: fetch and save instead.
for (const id of ["download-exr", "download-png", "download-tar"]) {
  $(id).addEventListener("click", async (e) => {
    if (!token()) return;
    e.preventDefault();
    const a = e.currentTarget;
    try {
      const url = URL.createObjectURL(await blobOf(a.href));
      const save = el("a", { href: url, download: a.download });
      document.body.append(save);
      save.click();
      save.remove();
      setTimeout(() => URL.revokeObjectURL(url), 10000);
    } catch (err) {
      showError($("job-error"), err);
    }
  });
}

// ---------- routing: #/ (list) and #/jobs/ID ----------

function route() {
  const m = location.hash.match(/^#\/jobs\/([^/]+)$/);
  const onJob = Boolean(m);
  const onWorkers = location.hash === "#/workers";
  $("list-view").hidden = onJob || onWorkers;
  $("job-view").hidden = !onJob;
  $("workers-view").hidden = !onWorkers;
  if (onWorkers) {
    stopList();
    closeJob();
    refreshWorkers();
    document.title = "sunfarm: workers";
  } else if (onJob) {
    stopList();
    clearNotice("info");
    openJob(decodeURIComponent(m[1]));
  } else {
    closeJob();
    if (list.timer) refreshList();
    else startList();
    document.title = "sunfarm";
  }
}

bindFrames({ $, el, api, blobOf, percent, page, showJob, loadImage, redraw: control.redraw });
window.addEventListener("hashchange", route);
// The frame a sequence's bucket map shows: the one picked in the filmstrip.
const shownFrame = () => (page.job && page.job.frames ? page.frames.get(page.selected) || null : null);
control.init({ api, blobOf, el, $, showJob, showError, frame: shownFrame });
showTokenState();
loadMe();
route();
refreshSummary();
// Rates change without events: the summary is read again now and then.
setInterval(() => {
  if (!document.hidden) refreshSummary();
}, SUMMARY_INTERVAL_MS);
followFarm();
