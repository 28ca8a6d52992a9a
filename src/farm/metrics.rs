//! Prometheus metrics. Counters live in the process; job and queue gauges are
//! read from the database at scrape time, so they survive restarts and count
//! work of every process sharing the database.
//!
//! Two text formats: OpenMetrics 1.0 (what `prometheus-client` encodes) and
//! the classic Prometheus text format 0.0.4, derived from it by
//! [`classic_text`]. `/metrics` picks one by the request's `Accept` header
//! ([`Exposition::negotiate`]).
use crate::store::{Store, StoreResult};
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::metrics::histogram::{exponential_buckets, Histogram};
use prometheus_client::registry::Registry;
use std::sync::atomic::AtomicU64;

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct StatusLabel {
    status: String,
}

pub struct Metrics {
    registry: Registry,
    jobs: Family<StatusLabel, Gauge>,
    workers: Family<StatusLabel, Gauge>,
    queue_depth: Gauge,
    pub(crate) leased: Gauge,
    threads: Gauge,
    buckets_rendered: Counter,
    pub(crate) bucket_failures: Counter,
    rays: Counter,
    render_seconds: Counter<f64, AtomicU64>,
    pub(crate) submissions_abandoned: Counter,
    pub(crate) submissions_checking: Gauge,
    pub(crate) blob_bytes_received: Counter,
    bucket_render_seconds: Histogram,
    queue_wait_seconds: Histogram,
}

impl Default for Metrics {
    fn default() -> Self {
        Metrics::new()
    }
}

impl Metrics {
    pub fn new() -> Metrics {
        let mut registry = Registry::with_prefix("sunfarm");
        let jobs = Family::<StatusLabel, Gauge>::default();
        let workers = Family::<StatusLabel, Gauge>::default();
        let queue_depth = Gauge::default();
        let leased = Gauge::default();
        let threads = Gauge::default();
        let buckets_rendered = Counter::default();
        let bucket_failures = Counter::default();
        let rays = Counter::default();
        let render_seconds = Counter::<f64, AtomicU64>::default();
        let submissions_abandoned = Counter::default();
        let submissions_checking = Gauge::default();
        let blob_bytes_received = Counter::default();
        // 10 ms .. about 5.5 min: tiny test buckets to heavy GI ones.
        let bucket_render_seconds = Histogram::new(exponential_buckets(0.01, 2.0, 16));
        // 100 ms .. about 55 min between submit and the first bucket.
        let queue_wait_seconds = Histogram::new(exponential_buckets(0.1, 2.0, 16));
        registry.register(
            "bucket_render_seconds",
            "Render time of each bucket this process rendered and stored",
            bucket_render_seconds.clone(),
        );
        registry.register(
            "queue_wait_seconds",
            "Time from submit to the first bucket starting, per job started by this process",
            queue_wait_seconds.clone(),
        );
        registry.register("jobs", "Jobs by status", jobs.clone());
        registry.register(
            "workers",
            "Render processes in the workers registry by status (idle, rendering, draining, offline)",
            workers.clone(),
        );
        registry.register(
            "queue_depth",
            "Buckets waiting to be rendered in queued or rendering jobs",
            queue_depth.clone(),
        );
        registry.register(
            "buckets_leased",
            "Buckets this process holds a lease on: rendering now plus those leased ahead \
             (up to render_threads + render_threads/4), so it can exceed render_threads",
            leased.clone(),
        );
        registry.register(
            "render_threads",
            "Render threads of this process (0: an API-only server)",
            threads.clone(),
        );
        registry.register(
            "buckets_rendered",
            "Buckets rendered and stored by this process",
            buckets_rendered.clone(),
        );
        registry.register(
            "bucket_failures",
            "Bucket renders that panicked or errored",
            bucket_failures.clone(),
        );
        registry.register("rays", "Rays traced by this process", rays.clone());
        registry.register(
            "render_seconds",
            "Thread-seconds spent rendering buckets",
            render_seconds.clone(),
        );
        registry.register(
            "submissions_abandoned",
            "Submissions whose client hung up before their check ended (the check stopped)",
            submissions_abandoned.clone(),
        );
        registry.register(
            "submissions_checking",
            "Submissions being checked or waiting for the submit pool",
            submissions_checking.clone(),
        );
        registry.register(
            "blob_bytes_received",
            "Bytes of file content this process received (PUT /v1/blobs and files sent whole \
             in submissions); files sent as blob references add nothing",
            blob_bytes_received.clone(),
        );
        Metrics {
            registry,
            blob_bytes_received,
            submissions_abandoned,
            submissions_checking,
            jobs,
            workers,
            queue_depth,
            leased,
            threads,
            buckets_rendered,
            bucket_failures,
            rays,
            render_seconds,
            bucket_render_seconds,
            queue_wait_seconds,
        }
    }

    /// A job's first bucket started `millis` after it was submitted.
    pub(crate) fn queue_waited(&self, millis: i64) {
        self.queue_wait_seconds
            .observe(millis.max(0) as f64 / 1000.0);
    }

    /// Records this process's render thread count (once, at start).
    pub(crate) fn set_render_threads(&self, threads: usize) {
        self.threads.set(i64::try_from(threads).unwrap_or(i64::MAX));
    }

    pub(crate) fn bucket_rendered(&self, rays: u64, millis: u64) {
        self.buckets_rendered.inc();
        self.rays.inc_by(rays);
        self.render_seconds.inc_by(millis as f64 / 1000.0);
        self.bucket_render_seconds.observe(millis as f64 / 1000.0);
    }

    /// The exposition in `format`, with database gauges refreshed first.
    pub async fn render(&self, store: &Store, format: Exposition) -> StoreResult<String> {
        for (status, n) in store.count_jobs_by_status().await? {
            self.jobs
                .get_or_create(&StatusLabel {
                    status: status.as_str().to_string(),
                })
                .set(n);
        }
        let now = crate::store::now_ms();
        let mut by_status: Vec<(crate::store::WorkerStatus, i64)> = crate::store::WorkerStatus::ALL
            .iter()
            .map(|&s| (s, 0))
            .collect();
        for w in store.list_workers().await? {
            let status = w.status(now);
            if let Some(slot) = by_status.iter_mut().find(|(s, _)| *s == status) {
                slot.1 += 1;
            }
        }
        for (status, n) in by_status {
            self.workers
                .get_or_create(&StatusLabel {
                    status: status.as_str().to_string(),
                })
                .set(n);
        }
        self.queue_depth.set(store.queue_depth().await?);
        let mut out = String::new();
        prometheus_client::encoding::text::encode(&mut out, &self.registry)
            .expect("writing to a String cannot fail");
        Ok(match format {
            Exposition::OpenMetrics => out,
            Exposition::Classic => classic_text(&out),
        })
    }
}

/// The two text formats `/metrics` speaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exposition {
    /// `text/plain; version=0.0.4`: what `promtool check metrics`, older
    /// scrapers and people with curl read. The default.
    Classic,
    /// `application/openmetrics-text; version=1.0.0`.
    OpenMetrics,
}

impl Exposition {
    /// The format for an `Accept` header, as Prometheus clients negotiate
    /// it: OpenMetrics only when `application/openmetrics-text` is listed
    /// with a quality at least that of the classic format (`text/plain`,
    /// `text/*` or `*/*`); the classic format otherwise, also without a
    /// header.
    pub fn negotiate(accept: Option<&str>) -> Exposition {
        let Some(accept) = accept else {
            return Exposition::Classic;
        };
        let (mut open, mut classic) = (0.0f32, 0.0f32);
        for range in accept.split(',') {
            let mut params = range.split(';');
            let media = params.next().unwrap_or("").trim().to_ascii_lowercase();
            let q = params
                .filter_map(|p| p.split_once('='))
                .find(|(k, _)| k.trim().eq_ignore_ascii_case("q"))
                .map(|(_, v)| v.trim().parse::<f32>().unwrap_or(0.0))
                .unwrap_or(1.0)
                .clamp(0.0, 1.0);
            match media.as_str() {
                "application/openmetrics-text" => open = open.max(q),
                "text/plain" | "text/*" | "*/*" => classic = classic.max(q),
                _ => {}
            }
        }
        if open > 0.0 && open >= classic {
            Exposition::OpenMetrics
        } else {
            Exposition::Classic
        }
    }

    pub fn content_type(self) -> &'static str {
        match self {
            Exposition::Classic => "text/plain; version=0.0.4; charset=utf-8",
            Exposition::OpenMetrics => "application/openmetrics-text; version=1.0.0; charset=utf-8",
        }
    }
}

/// Rewrites an OpenMetrics exposition as the classic text format: a
/// counter family `x` (samples `x_total`) is named `x_total` in its HELP and
/// TYPE lines, `# UNIT` and `# EOF` lines are dropped, samples stay as they
/// are. Covers the counter and gauge families this crate registers.
pub fn classic_text(open_metrics: &str) -> String {
    let mut out = String::with_capacity(open_metrics.len() + 256);
    // HELP comes before TYPE; it is held until TYPE says the family's kind.
    let mut help: Option<(&str, &str)> = None;
    for line in open_metrics.lines() {
        if let Some(rest) = line.strip_prefix("# HELP ") {
            let (name, text) = rest.split_once(' ').unwrap_or((rest, ""));
            help = Some((name, text));
        } else if let Some(rest) = line.strip_prefix("# TYPE ") {
            let (name, kind) = rest.split_once(' ').unwrap_or((rest, "untyped"));
            let family = if kind == "counter" {
                format!("{name}_total")
            } else {
                name.to_string()
            };
            if let Some((help_name, text)) = help.take() {
                if help_name == name {
                    out.push_str(&format!("# HELP {family} {text}\n"));
                }
            }
            let kind = match kind {
                "counter" | "gauge" | "histogram" | "summary" => kind,
                _ => "untyped",
            };
            out.push_str(&format!("# TYPE {family} {kind}\n"));
        } else if line.starts_with("# UNIT ") || line == "# EOF" {
            continue;
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{classic_text, Exposition};

    #[test]
    fn accept_headers_pick_the_format_prometheus_clients_expect() {
        use Exposition::*;
        for (accept, want) in [
            (None, Classic),
            (Some("text/plain;version=0.0.4"), Classic),
            (Some("*/*"), Classic),
            (Some("application/json"), Classic),
            // Prometheus 2.x scrapes.
            (Some("application/openmetrics-text;version=1.0.0,application/openmetrics-text;version=0.0.1;q=0.75,text/plain;version=0.0.4;q=0.5,*/*;q=0.1"), OpenMetrics),
            (Some("application/openmetrics-text; version=0.0.1,text/plain;version=0.0.4;q=0.5,*/*;q=0.1"), OpenMetrics),
            (Some("Application/OpenMetrics-Text"), OpenMetrics),
            (Some("text/plain, application/openmetrics-text;q=0.3"), Classic),
            (Some("application/openmetrics-text;q=0"), Classic),
        ] {
            assert_eq!(Exposition::negotiate(accept), want, "{accept:?}");
        }
    }

    #[test]
    fn classic_text_names_counter_families_by_their_samples() {
        let open = "# HELP a_rays Rays.\n# TYPE a_rays counter\na_rays_total 7\n\
                    # HELP a_depth Depth.\n# TYPE a_depth gauge\na_depth 3\n# EOF\n";
        assert_eq!(
            classic_text(open),
            "# HELP a_rays_total Rays.\n# TYPE a_rays_total counter\na_rays_total 7\n\
             # HELP a_depth Depth.\n# TYPE a_depth gauge\na_depth 3\n"
        );
    }
}
