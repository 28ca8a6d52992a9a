//! `sunfarm healthcheck [URL]`: exit 0 when `URL` answers 2xx within the
//! timeout, 1 otherwise (with the reason on stderr). Container health checks
//! use it, so the runtime image needs no curl.
use clap::Args;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Args, Debug)]
pub struct HealthcheckArgs {
    /// URL to probe (`http://` is assumed when no scheme is given).
    #[arg(
        env = "SUNFARM_HEALTHCHECK_URL",
        default_value = "http://127.0.0.1:8080/healthz"
    )]
    pub url: String,
    /// Seconds the whole request (connect, headers and body) may take.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=300))]
    pub timeout: u64,
}

/// Why a probe failed.
#[derive(Debug, thiserror::Error)]
pub enum ProbeError {
    #[error("GET {url}: {cause}")]
    Request {
        url: String,
        /// What went wrong underneath (connection refused, timed out):
        /// reqwest's own message only repeats the URL.
        cause: String,
        #[source]
        source: reqwest::Error,
    },
    #[error("{url} answered {status}")]
    Status {
        url: String,
        status: reqwest::StatusCode,
    },
    #[error("cannot start the async runtime: {0}")]
    Runtime(#[source] std::io::Error),
}

/// `URL` with `http://` in front when it names no scheme.
pub fn with_scheme(url: &str) -> String {
    if url.contains("://") {
        url.to_string()
    } else {
        format!("http://{url}")
    }
}

/// The sources under a reqwest error, joined (its own message if none).
fn causes(e: &reqwest::Error) -> String {
    let mut parts = Vec::new();
    let mut cause = std::error::Error::source(e);
    while let Some(c) = cause {
        parts.push(c.to_string());
        cause = c.source();
    }
    if parts.is_empty() {
        e.to_string()
    } else {
        parts.join(": ")
    }
}

/// One GET of `url`; `Ok` with the status when it is 2xx.
pub fn probe(url: &str, timeout: Duration) -> Result<reqwest::StatusCode, ProbeError> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(ProbeError::Runtime)?;
    let url = with_scheme(url);
    runtime.block_on(async {
        let request = |source: reqwest::Error| ProbeError::Request {
            url: url.clone(),
            cause: causes(&source),
            source,
        };
        let client = reqwest::Client::builder()
            .timeout(timeout)
            .connect_timeout(timeout)
            .build()
            .map_err(request)?;
        let response = client.get(&url).send().await.map_err(request)?;
        let status = response.status();
        // Read the body too, so a server that stalls after its headers fails.
        response.bytes().await.map_err(request)?;
        if status.is_success() {
            Ok(status)
        } else {
            Err(ProbeError::Status {
                url: url.clone(),
                status,
            })
        }
    })
}

pub fn run(args: HealthcheckArgs) -> ExitCode {
    match probe(&args.url, Duration::from_secs(args.timeout)) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sunfarm healthcheck: {e}");
            ExitCode::FAILURE
        }
    }
}
