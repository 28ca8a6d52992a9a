// sunfarm dashboard, sequence jobs: a filmstrip of frame thumbnails with
// each frame's status and progress (refreshed, throttled, as bucket and frame
// events arrive) and a viewer showing the picked frame. The page's helpers
// and state come from app.js through bindFrames().

let ctx = null;

export function bindFrames(context) {
  ctx = context;
}

export function clearFrames() {
  const page = ctx.page;
  clearTimeout(page.framesTimer);
  page.framesTimer = null;
  for (const t of page.thumbs.values()) URL.revokeObjectURL(t.url);
  page.thumbs.clear();
  page.frames.clear();
  page.selected = null;
}

const FRAMES_INTERVAL_MS = 500; // at most one frame list refresh per this
const MAX_FRAME_PAGES = 10; // 10 pages of 1000: the server's --max-frames default

export function scheduleFrames() {
  if (ctx.page.framesTimer) return;
  const wait = Math.max(0, FRAMES_INTERVAL_MS - (Date.now() - ctx.page.lastFrames));
  ctx.page.framesTimer = setTimeout(() => {
    ctx.page.framesTimer = null;
    loadFrames();
  }, wait);
}

// Reads every frame's state, redraws the strip, and refreshes the
// thumbnails (and the viewer) of the frames that changed.
export async function loadFrames() {
  const job = ctx.page.job;
  if (!job) return;
  ctx.page.lastFrames = Date.now();
  const signal = ctx.page.abort.signal;
  const frames = [];
  try {
    let cursor = 0;
    for (let i = 0; i < MAX_FRAME_PAGES && cursor !== null; i++) {
      const res = await ctx.api(`/v1/jobs/${job.id}/frames?limit=1000&cursor=${cursor}`, { signal });
      frames.push(...res.frames);
      cursor = res.next_cursor;
    }
  } catch (err) {
    if (err.name !== "AbortError") ctx.$("image-caption").textContent = `No frames: ${err.message}`;
    return;
  }
  if (!ctx.page.job || ctx.page.job.id !== job.id) return;
  const changed = [];
  for (const f of frames) {
    const before = ctx.page.frames.get(f.frame);
    if (!before || before.status !== f.status || before.buckets_done !== f.buckets_done) changed.push(f.frame);
    ctx.page.frames.set(f.frame, f);
  }
  if (ctx.page.selected === null && frames.length) ctx.page.selected = frames[0].frame;
  renderFilmstrip(frames);
  ctx.showJob(ctx.page.job);
  for (const n of changed) loadThumb(n);
  if (changed.includes(ctx.page.selected)) ctx.loadImage();
}

function frameLabel(f) {
  return `frame ${f.frame} · ${f.status}${f.status === "rendering" ? ` ${ctx.percent(f.progress)}` : ""}`;
}

function renderFilmstrip(frames) {
  const strip = ctx.$("filmstrip");
  const items = new Map([...strip.children].map((li) => [Number(li.dataset.frame), li]));
  const wanted = frames.map((f) => {
    let li = items.get(f.frame);
    if (!li) {
      const img = ctx.el("img", { alt: "" });
      const button = ctx.el("button", { type: "button" }, img, ctx.el("span", { class: "frame-label" }), ctx.el("progress", { max: 1 }));
      button.addEventListener("click", () => selectFrame(f.frame));
      li = ctx.el("li", { "data-frame": String(f.frame) }, button);
    }
    li.dataset.status = f.status;
    const button = li.querySelector("button");
    button.setAttribute("aria-pressed", String(f.frame === ctx.page.selected));
    button.setAttribute("aria-label", frameLabel(f));
    li.querySelector(".frame-label").textContent = frameLabel(f);
    li.querySelector("progress").value = f.progress;
    const thumb = ctx.page.thumbs.get(f.frame);
    if (thumb) li.querySelector("img").src = thumb.url;
    return li;
  });
  strip.replaceChildren(...wanted);
}

// A frame's thumbnail: its preview (downscaled) once a bucket is done.
async function loadThumb(n) {
  const f = ctx.page.frames.get(n);
  if (!f || f.status === "queued") return;
  try {
    const blob = await ctx.blobOf(f.links.preview_png, ctx.page.abort.signal);
    if (!ctx.page.frames.has(n)) return;
    const old = ctx.page.thumbs.get(n);
    const url = URL.createObjectURL(blob);
    ctx.page.thumbs.set(n, { url });
    const img = document.querySelector(`#filmstrip li[data-frame="${n}"] img`);
    if (img) {
      img.src = url;
      img.alt = `Frame ${n}`;
    }
    if (old) URL.revokeObjectURL(old.url);
  } catch (_) {
    /* the strip shows the status; the next change tries again */
  }
}

function selectFrame(n) {
  ctx.page.selected = n;
  renderFilmstrip([...ctx.page.frames.values()]);
  ctx.showJob(ctx.page.job);
  ctx.loadImage();
}

// The viewer: the picked frame's PNG once done (the bucket map before).
export async function loadFrameImage(job) {
  const f = ctx.page.frames.get(ctx.page.selected);
  if (!f) return;
  if (f.status !== "done") {
    // A frame has an image once done: until then the bucket map shows it.
    ctx.$("image-caption").textContent = `Frame ${f.frame}: ${f.buckets_done} of ${f.buckets_total} buckets.`;
    ctx.redraw();
    return;
  }
  try {
    const blob = await ctx.blobOf(f.links.image_png, ctx.page.abort.signal);
    if (!ctx.page.job || ctx.page.job.id !== job.id || ctx.page.selected !== f.frame) return;
    const url = URL.createObjectURL(blob);
    const img = ctx.$("job-image");
    img.onload = () => {
      const scale = Math.max(1, Math.floor(512 / img.naturalWidth));
      img.style.width = `${img.naturalWidth * scale}px`;
      img.classList.toggle("pixelated", scale > 1);
      ctx.redraw();
    };
    img.src = url;
    if (ctx.page.imageUrl) URL.revokeObjectURL(ctx.page.imageUrl);
    ctx.page.imageUrl = url;
    img.dataset.kind = "final";
    img.dataset.frame = String(f.frame);
    img.alt = `Frame ${f.frame} of ${job.name}`;
    ctx.$("image-caption").textContent = `Frame ${f.frame}, ${f.width} × ${f.height}.`;
  } catch (err) {
    if (err.name !== "AbortError") ctx.$("image-caption").textContent = `No image: ${err.message}`;
  }
}
