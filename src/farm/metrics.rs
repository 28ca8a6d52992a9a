//! Prometheus metrics. Counters live in the process; job and queue gauges are
//! read from the database at scrape time, so they survive restarts and count
//! work of every process sharing the database.
use crate::store::{Store, StoreResult};
use prometheus_client::encoding::EncodeLabelSet;
use prometheus_client::metrics::counter::Counter;
use prometheus_client::metrics::family::Family;
use prometheus_client::metrics::gauge::Gauge;
use prometheus_client::registry::Registry;
use std::sync::atomic::AtomicU64;

#[derive(Clone, Debug, Hash, PartialEq, Eq, EncodeLabelSet)]
struct StatusLabel {
    status: String,
}

pub struct Metrics {
    registry: Registry,
    jobs: Family<StatusLabel, Gauge>,
    queue_depth: Gauge,
    pub(crate) in_flight: Gauge,
    buckets_rendered: Counter,
    pub(crate) bucket_failures: Counter,
    rays: Counter,
    render_seconds: Counter<f64, AtomicU64>,
    pub(crate) submissions_abandoned: Counter,
    pub(crate) submissions_checking: Gauge,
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
        let queue_depth = Gauge::default();
        let in_flight = Gauge::default();
        let buckets_rendered = Counter::default();
        let bucket_failures = Counter::default();
        let rays = Counter::default();
        let render_seconds = Counter::<f64, AtomicU64>::default();
        let submissions_abandoned = Counter::default();
        let submissions_checking = Gauge::default();
        registry.register("jobs", "Jobs by status", jobs.clone());
        registry.register(
            "queue_depth",
            "Buckets waiting to be rendered in queued or rendering jobs",
            queue_depth.clone(),
        );
        registry.register(
            "buckets_in_flight",
            "Buckets this process is rendering now",
            in_flight.clone(),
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
        Metrics {
            registry,
            submissions_abandoned,
            submissions_checking,
            jobs,
            queue_depth,
            in_flight,
            buckets_rendered,
            bucket_failures,
            rays,
            render_seconds,
        }
    }

    pub(crate) fn bucket_rendered(&self, rays: u64, millis: u64) {
        self.buckets_rendered.inc();
        self.rays.inc_by(rays);
        self.render_seconds.inc_by(millis as f64 / 1000.0);
    }

    /// The OpenMetrics/Prometheus text exposition, with database gauges
    /// refreshed first.
    pub async fn render(&self, store: &Store) -> StoreResult<String> {
        for (status, n) in store.count_jobs_by_status().await? {
            self.jobs
                .get_or_create(&StatusLabel {
                    status: status.as_str().to_string(),
                })
                .set(n);
        }
        self.queue_depth.set(store.queue_depth().await?);
        let mut out = String::new();
        prometheus_client::encoding::text::encode(&mut out, &self.registry)
            .expect("writing to a String cannot fail");
        Ok(out)
    }
}
