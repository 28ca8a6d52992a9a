//! Reading the rest of a request's body before answering.
//!
//! A handler or guard that refuses a request (401, 403, 405, 413, 422, …)
//! usually stops reading its body, and a route that takes no body (a `GET`
//! of the dashboard sent with one) never reads it. hyper then closes the
//! connection with unread bytes in the socket, which resets it, and a client
//! still writing the body sees a broken pipe instead of the answer. This
//! layer keeps a handle on every request body; when the handler is done and
//! the body is not, it reads and discards what is left, within a byte and a
//! time bound, then answers. Bodies past the bound are cut off (the
//! connection closes, as before).
use axum::body::{Body, Bytes, HttpBody};
use axum::extract::Request;
use axum::middleware::Next;
use axum::response::Response;
use http_body::{Frame, SizeHint};
use std::pin::Pin;
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;

/// How long the rest of a body may take to arrive.
const DRAIN_TIME: Duration = Duration::from_secs(10);

/// Bytes read at most after the handler: the upload limit (a client may have
/// been allowed to send that much anyway), at least 8 MiB.
pub(super) fn drain_bytes(max_upload_bytes: u64) -> u64 {
    max_upload_bytes.max(8 << 20)
}

/// A request body the handler reads through while the layer keeps a handle.
struct SharedBody(Arc<Mutex<Option<Body>>>);

impl HttpBody for SharedBody {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        let mut inner = self.0.lock().unwrap_or_else(|p| p.into_inner());
        match inner.as_mut() {
            Some(body) => Pin::new(body).poll_frame(cx),
            None => Poll::Ready(None),
        }
    }

    fn is_end_stream(&self) -> bool {
        let inner = self.0.lock().unwrap_or_else(|p| p.into_inner());
        inner.as_ref().is_none_or(|b| b.is_end_stream())
    }

    fn size_hint(&self) -> SizeHint {
        let inner = self.0.lock().unwrap_or_else(|p| p.into_inner());
        inner
            .as_ref()
            .map_or_else(|| SizeHint::with_exact(0), |b| b.size_hint())
    }
}

/// The middleware: `limit` is [`drain_bytes`].
pub(super) async fn drain_rest(limit: u64, req: Request, next: Next) -> Response {
    let (parts, body) = req.into_parts();
    let declared = body.size_hint().exact();
    let shared = Arc::new(Mutex::new(Some(body)));
    let req = Request::from_parts(parts, Body::new(SharedBody(shared.clone())));
    let response = next.run(req).await;
    let rest = shared
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .take()
        .filter(|body| !body.is_end_stream());
    // A declared length past the bound would be cut off anyway: answer now.
    if let Some(body) = rest.filter(|_| declared.is_none_or(|n| n <= limit)) {
        let _ = tokio::time::timeout(DRAIN_TIME, discard(body, limit)).await;
    }
    response
}

async fn discard(body: Body, limit: u64) {
    use futures_util::StreamExt;
    let mut stream = body.into_data_stream();
    let mut read = 0u64;
    while let Some(Ok(chunk)) = stream.next().await {
        read += chunk.len() as u64;
        if read > limit {
            break;
        }
    }
}
