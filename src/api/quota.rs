//! A user's quotas at submit. Checked before the upload is read (so a user
//! over a quota does not get to send a large body): active jobs, disk and
//! declared size; checked while it is read: the upload size; checked when
//! the job is recorded (see `farm::jobs`): the image size, and active jobs
//! again, atomically with the insert (the check here is only the cheap
//! early answer).
use super::error::ACTIVE_QUOTA_RETRY_SECS;
use super::{AppError, AppState};
use crate::users::Caller;

/// What the quotas make of one submit.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct SubmitQuota {
    /// The user's `max_upload_mb`, in bytes, when set.
    upload_limit: Option<u64>,
    /// Whether that is below the server's limit (so an over-size upload is
    /// the quota's refusal, and says so).
    upload_binds: bool,
}

/// Checks the quotas that can be checked before reading the body.
pub(super) async fn before_upload(
    state: &AppState,
    caller: &Caller,
    declared: Option<u64>,
) -> Result<SubmitQuota, AppError> {
    let q = caller.quotas;
    let user = caller.name().unwrap_or_default();
    let upload_limit = q.max_upload_mb.map(|mb| mb.saturating_mul(1 << 20));
    let quota = SubmitQuota {
        upload_limit,
        upload_binds: upload_limit.is_some_and(|l| l < state.upload_limits.max_upload_bytes),
    };
    if let (Some(limit), Some(n)) = (upload_limit, declared) {
        if quota.upload_binds && n > limit {
            return Err(upload_refusal(user, limit));
        }
    }
    let Some(name) = caller.name() else {
        return Ok(quota);
    };
    if q.max_active_jobs.is_none() && q.max_disk_mb.is_none() {
        return Ok(quota);
    }
    let usage = super::me::usage_of(state, name).await?;
    if let Some(max) = q.max_active_jobs {
        if usage.active_jobs.max(0) as u64 >= max {
            return Err(AppError::TooManyRequests {
                message: format!(
                    "quota max_active_jobs: {user} already has {} active jobs of at most {max} \
                     (queued, rendering or paused); wait for one to finish or cancel one",
                    usage.active_jobs
                ),
                retry_after_secs: ACTIVE_QUOTA_RETRY_SECS,
            });
        }
    }
    if let Some(max) = q.max_disk_mb {
        let incoming = declared.unwrap_or(0).div_ceil(1 << 20);
        if usage.disk_mb.saturating_add(incoming) > max {
            return Err(AppError::PayloadTooLarge(format!(
                "quota max_disk_mb: {user}'s jobs use {} MiB of at most {max} MiB{}; \
                 delete finished jobs to make room",
                usage.disk_mb,
                if incoming > 0 {
                    format!(" and this upload adds {incoming} MiB")
                } else {
                    String::new()
                }
            )));
        }
    }
    Ok(quota)
}

fn upload_refusal(user: &str, limit: u64) -> AppError {
    AppError::PayloadTooLarge(format!(
        "quota max_upload_mb: uploads of {user} are limited to {} MiB",
        limit >> 20
    ))
}

impl SubmitQuota {
    /// The upload limit: the server's, or the user's when lower.
    pub fn upload_bytes(&self, server: u64) -> u64 {
        match self.upload_limit {
            Some(l) if self.upload_binds => l,
            _ => server,
        }
    }

    /// Names the quota in an upload refused for its size.
    pub fn explain(&self, e: AppError, caller: &Caller) -> AppError {
        match (e, self.upload_limit) {
            (AppError::PayloadTooLarge(_), Some(limit)) if self.upload_binds => {
                upload_refusal(caller.name().unwrap_or_default(), limit)
            }
            (e, _) => e,
        }
    }

    /// The job's priority: as asked (within `max_priority`, else 422), or
    /// the default lowered to `max_priority`.
    pub fn priority(
        &self,
        asked: Option<i64>,
        default: i64,
        caller: &Caller,
    ) -> Result<i64, AppError> {
        let max = caller.quotas.max_priority;
        match (asked, max) {
            (Some(p), Some(max)) if p > max => Err(AppError::Invalid(format!(
                "quota max_priority: {} may give jobs a priority of at most {max}, not {p}",
                caller.name().unwrap_or_default()
            ))),
            (Some(p), _) => Ok(p),
            (None, Some(max)) => Ok(default.min(max)),
            (None, None) => Ok(default),
        }
    }
}
