//! Job events within and between processes. Every event goes to this
//! process's subscribers (SSE streams) at once; with PostgreSQL it is also
//! sent over `NOTIFY` (batched, in order) and every other process's listener
//! hands it to its own subscribers and reacts to it: a new job wakes idle
//! workers, a finished or deleted job frees its cached scene.
use super::{Farm, FarmEvent};
use crate::store::JobStatus;
use serde::{Deserialize, Serialize};
use std::time::Duration;
use tokio::sync::mpsc;

/// One `NOTIFY` payload.
#[derive(Serialize, Deserialize)]
struct Envelope {
    /// Lease owner id of the sending process (its own events are skipped).
    origin: String,
    events: Vec<FarmEvent>,
}

/// PostgreSQL limits a payload to 8000 bytes.
const MAX_PAYLOAD: usize = 7000;

impl Farm {
    /// Tells subscribers here and in every other process.
    pub(crate) fn publish(&self, event: FarmEvent) {
        self.shared.pauses.note(&event, crate::store::now_ms());
        let _ = self.shared.events.send(event.clone());
        if let Some(outbox) = &self.shared.outbox {
            let _ = outbox.send(event);
        }
    }

    /// What this process does about another process's event.
    fn on_remote_event(&self, event: &FarmEvent) {
        super::control::on_remote_status(self, event);
        match event {
            FarmEvent::Status { job_id, status } if status.is_terminal() => {
                self.drop_slot(job_id);
            }
            FarmEvent::Status {
                status: JobStatus::Queued,
                ..
            } => self.shared.wake.notify_one(),
            FarmEvent::Deleted { job_id } => self.drop_slot(job_id),
            FarmEvent::WorkerDrain {
                worker_id,
                draining,
            } if *worker_id == self.shared.worker_id => self.apply_drain(*draining),
            _ => {}
        }
    }
}

/// Sends queued events, several per `NOTIFY` when they pile up.
pub(super) async fn run_notifier(farm: Farm, mut outbox: mpsc::UnboundedReceiver<FarmEvent>) {
    let origin = farm.shared.worker_id.clone();
    while let Some(first) = outbox.recv().await {
        let mut envelope = Envelope {
            origin: origin.clone(),
            events: vec![first],
        };
        let mut payload = serde_json::to_string(&envelope).expect("events serialize");
        while let Ok(next) = outbox.try_recv() {
            envelope.events.push(next);
            let longer = serde_json::to_string(&envelope).expect("events serialize");
            if longer.len() > MAX_PAYLOAD {
                let next = envelope.events.pop().expect("just pushed");
                send(&farm, &payload).await;
                envelope.events = vec![next];
                payload = serde_json::to_string(&envelope).expect("events serialize");
            } else {
                payload = longer;
            }
        }
        send(&farm, &payload).await;
    }
}

async fn send(farm: &Farm, payload: &str) {
    if let Err(e) = farm.store().notify(payload).await {
        // Readers resynchronise from the database periodically.
        tracing::warn!(error = %e, "sending job events failed");
    }
}

/// Receives other processes' events until shutdown.
pub(super) async fn run_listener(farm: Farm) {
    let shutdown = farm.shutdown_token();
    let me = farm.shared.worker_id.clone();
    loop {
        let listener = tokio::select! {
            l = farm.store().listen() => l,
            _ = shutdown.cancelled() => return,
        };
        let mut listener = match listener {
            Ok(Some(l)) => l,
            Ok(None) => return,
            Err(e) => {
                tracing::warn!(error = %e, "listening for job events failed; retrying");
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_secs(1)) => continue,
                    _ = shutdown.cancelled() => return,
                }
            }
        };
        loop {
            let received = tokio::select! {
                r = listener.recv() => r,
                _ = shutdown.cancelled() => return,
            };
            match received {
                Ok(Some(payload)) => match serde_json::from_str::<Envelope>(&payload) {
                    Ok(envelope) if envelope.origin == me => {}
                    Ok(envelope) => {
                        for event in envelope.events {
                            farm.on_remote_event(&event);
                            let _ = farm.shared.events.send(event);
                        }
                    }
                    Err(e) => tracing::warn!(error = %e, "ignoring a malformed job event"),
                },
                Ok(None) => tracing::warn!("job event connection lost; reconnecting"),
                Err(e) => {
                    tracing::warn!(error = %e, "receiving job events failed; reconnecting");
                    break;
                }
            }
        }
    }
}
