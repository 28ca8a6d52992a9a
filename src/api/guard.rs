//! Request guards: parsing the bearer token (checked in `access`), and the
//! `Origin` check that keeps other web sites' pages from changing anything here.
use super::{AppError, AppState};
use axum::extract::{Request, State};
use axum::http::header::{HOST, ORIGIN};
use axum::http::{HeaderMap, Method};
use axum::middleware::Next;
use axum::response::Response;

/// The credentials of an `Authorization: Bearer <token>` header. The scheme
/// name is case-insensitive (RFC 7235 §2.1); spaces or tabs separate it.
pub(super) fn bearer_token(value: &str) -> Option<&str> {
    let value = value.trim_start_matches([' ', '\t']);
    let (scheme, rest) = value.split_once([' ', '\t'])?;
    scheme
        .eq_ignore_ascii_case("bearer")
        .then(|| rest.trim_matches([' ', '\t']))
}

/// Browsers send `Origin` with every cross-site POST (and with same-site
/// ones); a state-changing request whose origin is neither this server (as
/// named by `Host`) nor listed in `--allowed-origins` is refused, so a page
/// elsewhere cannot submit or delete jobs on a server without a token.
/// Requests without `Origin` (curl, the CLI, other programs) pass.
pub(super) async fn check_origin(
    State(state): State<AppState>,
    req: Request,
    next: Next,
) -> Result<Response, AppError> {
    if matches!(*req.method(), Method::GET | Method::HEAD | Method::OPTIONS) {
        return Ok(next.run(req).await);
    }
    if let Some(origin) = req.headers().get(ORIGIN) {
        let origin = origin.to_str().unwrap_or("");
        if !origin_allowed(origin, req.headers(), &state.allowed_origins) {
            return Err(AppError::Forbidden(format!(
                "cross-origin request from {origin:?} refused; start the server with \
                 --allowed-origins {origin} to allow it"
            )));
        }
    }
    Ok(next.run(req).await)
}

fn origin_allowed(origin: &str, headers: &HeaderMap, allowed: &[String]) -> bool {
    if allowed
        .iter()
        .any(|a| a.trim_end_matches('/').eq_ignore_ascii_case(origin))
    {
        return true;
    }
    // `null` (sandboxed frames, file: pages) and malformed origins never match.
    let Some((scheme, authority)) = origin.split_once("://") else {
        return false;
    };
    let default_port = match scheme.to_ascii_lowercase().as_str() {
        "http" => ":80",
        "https" => ":443",
        _ => return false,
    };
    let Some(host) = headers.get(HOST).and_then(|h| h.to_str().ok()) else {
        return false;
    };
    let strip = |s: &str| {
        let s = s.trim();
        s.strip_suffix(default_port)
            .unwrap_or(s)
            .to_ascii_lowercase()
    };
    !authority.is_empty() && strip(authority) == strip(host)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bearer_scheme_is_case_insensitive() {
        assert_eq!(bearer_token("Bearer abc"), Some("abc"));
        assert_eq!(bearer_token("bearer abc"), Some("abc"));
        assert_eq!(bearer_token("BEARER\tabc "), Some("abc"));
        assert_eq!(bearer_token("Basic abc"), None);
        assert_eq!(bearer_token("Bearerabc"), None);
        assert_eq!(bearer_token(""), None);
    }

    #[test]
    fn origins() {
        let mut headers = HeaderMap::new();
        headers.insert(HOST, "127.0.0.1:8080".parse().unwrap());
        let allowed = vec!["https://farm.example".to_string()];
        assert!(origin_allowed("http://127.0.0.1:8080", &headers, &allowed));
        assert!(origin_allowed("https://farm.example", &headers, &allowed));
        assert!(!origin_allowed("http://evil.example", &headers, &allowed));
        assert!(!origin_allowed("http://127.0.0.1:8081", &headers, &allowed));
        assert!(!origin_allowed("null", &headers, &allowed));
        assert!(!origin_allowed("", &headers, &allowed));
        headers.insert(HOST, "farm.local".parse().unwrap());
        assert!(origin_allowed("http://farm.local:80", &headers, &[]));
        assert!(origin_allowed("http://FARM.local", &headers, &[]));
    }
}
