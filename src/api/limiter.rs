//! A small keyed token-bucket rate limiter (submits per user, failed
//! authentications per client address). Bounded: at most `max_keys` keys;
//! when full, keys whose bucket has refilled (indistinguishable from a new
//! key) go first, then the least limited one. So a flood of distinct keys
//! costs a fixed amount of memory and can only make limits forget, never
//! grow without end. (A crate such as `governor` would add a dependency tree
//! for what is forty lines here.)
use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Keys tracked at most per limiter.
pub(super) const MAX_KEYS: usize = 10_000;

#[derive(Debug)]
pub(super) struct KeyedLimiter {
    /// Tokens a key starts with (the burst).
    burst: f64,
    /// Tokens added per second; 0 turns the limiter off.
    per_second: f64,
    max_keys: usize,
    buckets: Mutex<HashMap<String, Bucket>>,
}

#[derive(Clone, Copy, Debug)]
struct Bucket {
    tokens: f64,
    at: Instant,
}

impl KeyedLimiter {
    /// `per_minute` tokens a minute, up to `per_minute` at once (0: no limit).
    pub fn per_minute(per_minute: u32) -> KeyedLimiter {
        KeyedLimiter::new(per_minute, MAX_KEYS)
    }

    fn new(per_minute: u32, max_keys: usize) -> KeyedLimiter {
        KeyedLimiter {
            burst: f64::from(per_minute),
            per_second: f64::from(per_minute) / 60.0,
            max_keys: max_keys.max(1),
            buckets: Mutex::new(HashMap::new()),
        }
    }

    fn refilled(&self, b: &Bucket, now: Instant) -> f64 {
        let secs = now.saturating_duration_since(b.at).as_secs_f64();
        (b.tokens + secs * self.per_second).min(self.burst)
    }

    fn wait_for_one(&self, tokens: f64) -> Duration {
        Duration::from_secs_f64(((1.0 - tokens) / self.per_second).max(0.0))
    }

    /// `Err(wait)` while `key` has no token left; takes nothing.
    pub fn check(&self, key: &str) -> Result<(), Duration> {
        if self.per_second == 0.0 {
            return Ok(());
        }
        let now = Instant::now();
        let buckets = self.buckets.lock().unwrap_or_else(|e| e.into_inner());
        match buckets.get(key) {
            Some(b) => {
                let tokens = self.refilled(b, now);
                if tokens >= 1.0 {
                    Ok(())
                } else {
                    Err(self.wait_for_one(tokens))
                }
            }
            None => Ok(()),
        }
    }

    /// Takes a token of `key`; `Err(wait)` (and nothing taken) when none is left.
    pub fn take(&self, key: &str) -> Result<(), Duration> {
        if self.per_second == 0.0 {
            return Ok(());
        }
        let now = Instant::now();
        let mut buckets = self.buckets.lock().unwrap_or_else(|e| e.into_inner());
        if !buckets.contains_key(key) && buckets.len() >= self.max_keys {
            buckets.retain(|_, b| self.refilled(b, now) < self.burst);
            if buckets.len() >= self.max_keys {
                let fullest = buckets
                    .iter()
                    .max_by(|a, b| self.refilled(a.1, now).total_cmp(&self.refilled(b.1, now)))
                    .map(|(k, _)| k.clone());
                if let Some(k) = fullest {
                    buckets.remove(&k);
                }
            }
        }
        let b = buckets.entry(key.to_string()).or_insert(Bucket {
            tokens: self.burst,
            at: now,
        });
        let tokens = self.refilled(b, now);
        if tokens < 1.0 {
            return Err(self.wait_for_one(tokens));
        }
        *b = Bucket {
            tokens: tokens - 1.0,
            at: now,
        };
        Ok(())
    }

    #[cfg(test)]
    fn len(&self) -> usize {
        self.buckets.lock().unwrap().len()
    }
}

/// Whole seconds for `Retry-After` (at least 1).
pub(super) fn retry_after_secs(wait: Duration) -> u64 {
    wait.as_secs() + u64::from(wait.subsec_nanos() > 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn burst_then_refusal_with_a_wait() {
        let l = KeyedLimiter::new(3, 100);
        for _ in 0..3 {
            assert!(l.take("a").is_ok());
        }
        let wait = l.take("a").unwrap_err();
        assert!(wait > Duration::ZERO && wait <= Duration::from_secs(20));
        assert!(l.check("a").is_err());
        assert!(l.take("b").is_ok(), "keys are separate");
        assert!(l.check("never").is_ok());
    }

    #[test]
    fn zero_means_no_limit() {
        let l = KeyedLimiter::new(0, 10);
        for _ in 0..1000 {
            assert!(l.take("a").is_ok());
        }
        assert_eq!(l.len(), 0);
    }

    #[test]
    fn memory_is_bounded() {
        let l = KeyedLimiter::new(5, 64);
        for i in 0..10_000 {
            let _ = l.take(&format!("client-{i}"));
        }
        assert!(l.len() <= 64);
        // A key that is being limited survives a flood of one-off keys.
        for _ in 0..5 {
            let _ = l.take("attacker");
        }
        for i in 0..1_000 {
            let _ = l.take(&format!("other-{i}"));
        }
        assert!(l.take("attacker").is_err());
        assert_eq!(retry_after_secs(Duration::from_millis(1500)), 2);
    }
}
