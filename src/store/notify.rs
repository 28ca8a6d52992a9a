//! Events between processes over PostgreSQL `LISTEN`/`NOTIFY`: every server
//! and worker listens on one channel, so a bucket finished by a remote worker
//! reaches SSE clients on every API replica.
//!
//! Notifications go through their own small pool whose sessions run with
//! `synchronous_commit = off`: PostgreSQL serialises committing transactions
//! that sent a `NOTIFY` behind one lock, and with synchronous commit each
//! would hold it through a WAL flush. Events are transient anyway (a lost one
//! is recovered by the readers' periodic resync), so they need no flush.
use super::{Backend, Store, StoreResult};
use sqlx::postgres::{PgConnectOptions, PgListener, PgPoolOptions};
use std::str::FromStr;
use std::time::Duration;

/// The one channel all sunfarm processes of a database use.
pub const CHANNEL: &str = "sunfarm_events";

pub(super) fn connect_pool(url: &str) -> StoreResult<sqlx::PgPool> {
    let options = PgConnectOptions::from_str(url)?;
    Ok(PgPoolOptions::new()
        // One held by the listener, one for sending, one spare.
        .max_connections(3)
        .min_connections(0)
        .acquire_timeout(Duration::from_secs(30))
        .after_connect(|conn, _meta| {
            Box::pin(async move {
                use sqlx::Executor;
                conn.execute("SET synchronous_commit = off").await?;
                Ok(())
            })
        })
        .connect_lazy_with(options))
}

/// Receives the payloads sent with [`Store::notify`] by any process.
pub struct Listener {
    inner: PgListener,
}

impl Listener {
    /// The next payload. `Ok(None)`: the connection was lost and is being
    /// re-established; notifications sent meanwhile are lost.
    pub async fn recv(&mut self) -> StoreResult<Option<String>> {
        Ok(self
            .inner
            .try_recv()
            .await?
            .map(|n| n.payload().to_string()))
    }
}

impl Store {
    /// Sends `payload` (at most ~8000 bytes) to every [`Listener`] of this
    /// database, this process's included. A no-op on SQLite, which has one
    /// process.
    pub async fn notify(&self, payload: &str) -> StoreResult<()> {
        if let Some(pool) = &self.notify_pool {
            sqlx::query("SELECT pg_notify($1, $2)")
                .bind(CHANNEL)
                .bind(payload)
                .execute(pool)
                .await?;
        }
        Ok(())
    }

    /// Starts listening (PostgreSQL); `None` on SQLite.
    pub async fn listen(&self) -> StoreResult<Option<Listener>> {
        let (Backend::Postgres, Some(pool)) = (self.backend, &self.notify_pool) else {
            return Ok(None);
        };
        let mut inner = PgListener::connect_with(pool).await?;
        // Reconnect at once after a lost connection, not on the next receive.
        inner.eager_reconnect(true);
        inner.listen(CHANNEL).await?;
        Ok(Some(Listener { inner }))
    }
}
