//! Webhooks: a job submitted with `notify_url` gets the job object POSTed
//! there when it completes, fails or is canceled.
//!
//! Who may be called is the operator's choice, since the server makes the
//! request from inside its network (server-side request forgery): with no
//! `--webhook-allow-hosts` a `notify_url` is refused (422); otherwise its
//! host must be one listed (`*` allows any host, for servers whose clients
//! are trusted). Only `http`/`https`, no user name or password in the URL,
//! at most [`MAX_URL_BYTES`]; redirects are not followed (they could lead
//! anywhere) and each try has a time limit.
//!
//! Delivery never blocks the scheduler: API processes send them (render
//! workers never do) from a bounded queue on their own tasks. A webhook is
//! claimed in the database just before it is sent, so it is sent once per
//! final status whatever the number of API replicas; one that fails is
//! tried again with a growing pause ([`RETRIES`]). Events bring the final
//! status at once; a sweep every few seconds finds the ones an event missed
//! (a restart, a full queue, a lost notification). A webhook being sent at
//! shutdown is lost.
//!
//! With `--webhook-secret`, `X-Sunfarm-Signature: sha256=HEX` carries the
//! HMAC-SHA256 of the body under the secret.
use super::model::JobView;
use super::AppError;
use crate::farm::{Farm, FarmEvent};
use hmac::{Hmac, Mac};
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::{mpsc, Semaphore};

/// Longest `notify_url`.
pub const MAX_URL_BYTES: usize = 2048;
/// Pauses between the tries of one webhook (so 1 + 5 tries).
const RETRIES: [Duration; 5] = [
    Duration::from_secs(1),
    Duration::from_secs(2),
    Duration::from_secs(4),
    Duration::from_secs(8),
    Duration::from_secs(16),
];
/// Time limit of one try (connect, send, response headers).
const TRY_TIMEOUT: Duration = Duration::from_secs(10);
/// Webhooks waiting to be sent; more wait for the sweep.
const QUEUE: usize = 256;
/// Webhooks being sent at once.
const IN_FLIGHT: usize = 8;
/// How often final statuses without a sent webhook are looked for.
const SWEEP_EVERY: Duration = Duration::from_secs(5);

/// The operator's webhook settings (`serve --webhook-allow-hosts`,
/// `--webhook-secret`).
#[derive(Clone, Debug, Default)]
pub struct WebhookPolicy {
    /// Hosts a `notify_url` may name; empty: webhooks are refused; `*`: any.
    pub allow_hosts: Vec<String>,
    pub secret: Option<String>,
}

impl WebhookPolicy {
    /// Checks a client's `notify_url`; returns it as it will be called.
    pub fn check(&self, raw: &str) -> Result<String, AppError> {
        let raw = raw.trim();
        if self.allow_hosts.is_empty() {
            return Err(AppError::Invalid(
                "this server sends no webhooks (start it with --webhook-allow-hosts)".into(),
            ));
        }
        if raw.len() > MAX_URL_BYTES {
            return Err(AppError::Invalid(format!(
                "notify_url is longer than {MAX_URL_BYTES} bytes"
            )));
        }
        let shown: String = raw.chars().take(128).collect();
        let url = reqwest::Url::parse(raw)
            .map_err(|e| AppError::BadRequest(format!("notify_url {shown:?}: {e}")))?;
        if !matches!(url.scheme(), "http" | "https") {
            return Err(AppError::BadRequest(format!(
                "notify_url {shown:?}: only http and https URLs"
            )));
        }
        if !url.username().is_empty() || url.password().is_some() {
            return Err(AppError::BadRequest(
                "notify_url: no user name or password in the URL (use --webhook-secret to sign)"
                    .into(),
            ));
        }
        let host = url.host_str().unwrap_or("").to_ascii_lowercase();
        let allowed = self
            .allow_hosts
            .iter()
            .any(|h| h == "*" || h.eq_ignore_ascii_case(&host));
        if !allowed {
            return Err(AppError::Invalid(format!(
                "notify_url: host {host:?} is not in this server's --webhook-allow-hosts"
            )));
        }
        Ok(url.to_string())
    }
}

/// The hex HMAC-SHA256 of `body` under `secret`.
pub fn signature(secret: &str, body: &[u8]) -> String {
    let mut mac =
        Hmac::<sha2::Sha256>::new_from_slice(secret.as_bytes()).expect("HMAC takes any key");
    mac.update(body);
    hex::encode(mac.finalize().into_bytes())
}

/// Starts the sender of `farm`'s webhooks (inside a runtime; else nothing).
pub fn start(farm: &Farm, policy: &WebhookPolicy) {
    if tokio::runtime::Handle::try_current().is_err() {
        return;
    }
    let (tx, rx) = mpsc::channel::<String>(QUEUE);
    tokio::spawn(feed(farm.clone(), tx));
    tokio::spawn(send_all(farm.clone(), policy.secret.clone(), rx));
}

/// Queues job ids whose final status may need a webhook: from events at
/// once, from the sweep now and then.
async fn feed(farm: Farm, tx: mpsc::Sender<String>) {
    let mut events = farm.subscribe();
    let shutdown = farm.shutdown_token();
    let mut sweep = tokio::time::interval(SWEEP_EVERY);
    sweep.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            received = events.recv() => match received {
                Ok(FarmEvent::Status { job_id, status }) if status.is_terminal() => {
                    // Full: the sweep finds it later.
                    let _ = tx.try_send(job_id);
                }
                Ok(_) | Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                Err(tokio::sync::broadcast::error::RecvError::Closed) => return,
            },
            _ = sweep.tick() => match farm.store().unsent_webhooks(QUEUE as i64 / 2).await {
                Ok(ids) => {
                    for id in ids {
                        if tx.try_send(id).is_err() {
                            break;
                        }
                    }
                }
                Err(e) => tracing::warn!(error = %e, "looking for unsent webhooks failed"),
            },
            _ = shutdown.cancelled() => return,
        }
    }
}

async fn send_all(farm: Farm, secret: Option<String>, mut rx: mpsc::Receiver<String>) {
    let client = match reqwest::Client::builder()
        .redirect(reqwest::redirect::Policy::none())
        .timeout(TRY_TIMEOUT)
        .user_agent(concat!("sunfarm/", env!("CARGO_PKG_VERSION")))
        .build()
    {
        Ok(c) => c,
        Err(e) => {
            tracing::error!(error = %e, "no HTTP client for webhooks; none will be sent");
            return;
        }
    };
    let gate = Arc::new(Semaphore::new(IN_FLIGHT));
    let secret: Option<Arc<str>> = secret.map(Arc::from);
    let shutdown = farm.shutdown_token();
    loop {
        let id = tokio::select! {
            id = rx.recv() => match id { Some(id) => id, None => return },
            _ = shutdown.cancelled() => return,
        };
        let Ok(permit) = gate.clone().acquire_owned().await else {
            return;
        };
        let (farm, client, secret) = (farm.clone(), client.clone(), secret.clone());
        tokio::spawn(async move {
            let _permit = permit;
            let shutdown = farm.shutdown_token();
            tokio::select! {
                _ = deliver(&farm, &client, secret.as_deref(), &id) => {}
                _ = shutdown.cancelled() => {}
            }
        });
    }
}

/// Claims and sends one job's webhook.
async fn deliver(farm: &Farm, client: &reqwest::Client, secret: Option<&str>, id: &str) {
    match farm.store().claim_webhook(id).await {
        Ok(true) => {}
        Ok(false) => return,
        Err(e) => {
            // Unclaimed: the sweep tries again.
            tracing::warn!(job = %id, error = %e, "claiming a webhook failed");
            return;
        }
    }
    let job = match farm.store().job(id).await {
        Ok(Some(job)) => job,
        Ok(None) => return,
        Err(e) => {
            tracing::warn!(job = %id, error = %e, "reading the job for its webhook failed; not sent");
            return;
        }
    };
    let Some(url) = job.notify_url.clone() else {
        return;
    };
    let body = match serde_json::to_vec(&JobView::new(&job, None, None)) {
        Ok(body) => body,
        Err(e) => {
            tracing::error!(job = %id, error = %e, "encoding the webhook failed");
            return;
        }
    };
    let event = format!("job.{}", job.status);
    let delivery = format!("{id}:{}", job.status);
    for (attempt, pause) in std::iter::once(None)
        .chain(RETRIES.iter().map(Some))
        .enumerate()
    {
        if let Some(pause) = pause {
            tokio::time::sleep(*pause).await;
        }
        let mut request = client
            .post(&url)
            .header("content-type", "application/json")
            .header("x-sunfarm-event", &event)
            .header("x-sunfarm-delivery", &delivery)
            .body(body.clone());
        if let Some(secret) = secret {
            request = request.header(
                "x-sunfarm-signature",
                format!("sha256={}", signature(secret, &body)),
            );
        }
        match request.send().await {
            Ok(r) if r.status().is_success() => {
                tracing::info!(job = %id, event = %event, attempt = attempt + 1, "webhook sent");
                return;
            }
            Ok(r) => {
                tracing::warn!(job = %id, status = r.status().as_u16(), attempt = attempt + 1, "webhook refused")
            }
            Err(e) => {
                tracing::warn!(job = %id, error = %e, attempt = attempt + 1, "webhook failed")
            }
        }
    }
    tracing::error!(job = %id, event = %event, "webhook given up after {} tries", RETRIES.len() + 1);
}
