//! Webhook bookkeeping: which final status of a job was claimed for
//! sending, so one process sends it once (see `api::webhooks`).
use super::{Store, StoreResult};
use sqlx::Row;

impl Store {
    /// Claims the webhook of job `id`'s current final status. True for the
    /// one caller that gets it; false when it was claimed already, the job
    /// has no webhook, is not final (any more), or is gone.
    pub async fn claim_webhook(&self, id: &str) -> StoreResult<bool> {
        Ok(sqlx::query(
            "UPDATE jobs SET notified = status
             WHERE id = $1 AND notify_url IS NOT NULL
               AND status IN ('completed', 'failed', 'canceled')
               AND (notified IS NULL OR notified <> status)",
        )
        .bind(id)
        .execute(self.pool())
        .await?
        .rows_affected()
            > 0)
    }

    /// Jobs whose final status has a webhook not claimed yet (oldest first).
    pub async fn unsent_webhooks(&self, limit: i64) -> StoreResult<Vec<String>> {
        let rows = sqlx::query(
            "SELECT id FROM jobs WHERE notify_url IS NOT NULL
               AND status IN ('completed', 'failed', 'canceled')
               AND (notified IS NULL OR notified <> status)
             ORDER BY finished_at LIMIT $1",
        )
        .bind(limit)
        .fetch_all(self.pool())
        .await?;
        rows.iter()
            .map(|r| r.try_get::<String, _>("id").map_err(Into::into))
            .collect()
    }
}
