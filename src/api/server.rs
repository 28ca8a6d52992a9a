//! The HTTP/1.1 accept loop of `sunfarm serve`, in place of a bare
//! `axum::serve`, so that no client can hold the process's sockets:
//!
//! - at most `max_connections` connections are served at once; the loop
//!   stops accepting while all permits are taken, so further clients wait in
//!   the kernel's listen backlog (which costs this process no descriptor);
//! - a connection must deliver a request's headers within `header_timeout`
//!   of starting to wait for them, which also closes idle keep-alive
//!   connections (slowloris and forgotten sockets end the same way);
//! - request bodies that deliver nothing for `body_idle_timeout` fail (the
//!   [`tower_http::timeout::RequestBodyTimeoutLayer`] on the router).
//!
//! So the descriptors of the HTTP side are bounded by `max_connections` plus
//! one upload file per connection.
use axum::Router;
use hyper::server::conn::http1;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;

/// Connection limits of the accept loop.
#[derive(Clone, Copy, Debug)]
pub(super) struct ConnLimits {
    pub header_timeout: Duration,
    pub max_connections: usize,
}

/// Serves `app` on `listener` until `stop` is cancelled, then lets open
/// connections finish their current request (idle ones close at once) and
/// returns when all are closed. The caller bounds how long that may take.
pub(super) async fn run(
    listener: TcpListener,
    app: Router,
    limits: ConnLimits,
    stop: CancellationToken,
) {
    let permits = Arc::new(Semaphore::new(limits.max_connections.max(1)));
    let graceful = GracefulShutdown::new();
    // HTTP/1.1 only, as before (the server never offered HTTP/2).
    let mut builder = http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(limits.header_timeout)
        .keep_alive(true);
    let mut saturated = false;
    loop {
        // Take a permit before accepting: over the cap, new connections wait
        // in the backlog instead of holding a descriptor here.
        let permit = tokio::select! {
            p = permits.clone().acquire_owned() => match p {
                Ok(p) => p,
                Err(_) => break,
            },
            _ = stop.cancelled() => break,
        };
        let full = permits.available_permits() == 0;
        if full && !saturated {
            tracing::warn!(
                max_connections = limits.max_connections,
                "connection limit reached; new connections wait"
            );
        }
        saturated = full;
        let accepted = tokio::select! {
            r = listener.accept() => r,
            _ = stop.cancelled() => break,
        };
        let (stream, peer) = match accepted {
            Ok(accepted) => accepted,
            Err(e) if is_connection_error(&e) => continue,
            Err(e) => {
                // Out of descriptors or memory: back off instead of spinning;
                // open connections keep being served meanwhile.
                tracing::error!(error = %e, "accepting a connection failed");
                tokio::select! {
                    _ = tokio::time::sleep(Duration::from_millis(100)) => continue,
                    _ = stop.cancelled() => break,
                }
            }
        };
        let _ = stream.set_nodelay(true);
        // The peer address, for rate limits and logs of failed logins.
        let client = super::access::ClientAddr(peer);
        let app = tower::ServiceExt::map_request(
            app.clone(),
            move |mut req: hyper::Request<hyper::body::Incoming>| {
                req.extensions_mut().insert(client);
                req
            },
        );
        let service = TowerToHyperService::new(app);
        let conn = builder.serve_connection(TokioIo::new(stream), service);
        let conn = graceful.watch(conn);
        tokio::spawn(async move {
            if let Err(e) = conn.await {
                tracing::debug!(error = %e, "connection ended with an error");
            }
            drop(permit);
        });
    }
    drop(listener);
    graceful.shutdown().await;
}

/// Errors of one connection that the listener can ignore.
fn is_connection_error(e: &std::io::Error) -> bool {
    use std::io::ErrorKind::*;
    matches!(
        e.kind(),
        ConnectionRefused | ConnectionAborted | ConnectionReset
    )
}

/// Descriptors the process may need beyond the HTTP side (database, tiles
/// being written, the event bus, logs).
const FD_RESERVE: u64 = 256;

/// Raises the soft descriptor limit towards the hard one when the connection
/// cap (a socket and an upload file each) could exceed it, and warns when
/// even the hard limit is too low: running out of descriptors is what made
/// slow clients able to take the API down.
pub(super) fn ensure_fd_headroom(max_connections: usize) {
    #[cfg(unix)]
    {
        let needed = (max_connections as u64)
            .saturating_mul(2)
            .saturating_add(FD_RESERVE);
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit/setrlimit only read and write `lim`.
        if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) } != 0 {
            return;
        }
        let current = lim.rlim_cur;
        if current >= needed {
            return;
        }
        let raised = needed.min(lim.rlim_max);
        if raised > current {
            lim.rlim_cur = raised as libc::rlim_t;
            // SAFETY: as above.
            if unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &lim) } == 0 {
                tracing::info!(from = current, to = raised, "raised the open-file limit");
            }
        }
        if raised < needed {
            tracing::warn!(
                limit = raised,
                needed,
                "the open-file limit is below what --max-connections may use; lower it or raise `ulimit -n`"
            );
        }
    }
    #[cfg(not(unix))]
    let _ = max_connections;
}
