//! Users for the permission tests: a users file with one user per role
//! (and a second submitter), each with a known token.
use std::path::{Path, PathBuf};
use std::sync::Arc;
use sunfarm::api::ApiConfig;
use sunfarm::users::{token_sha256_hex, Directory};

/// (name, role, token)
pub const USERS: [(&str, &str, &str); 5] = [
    ("root", "admin", "tok-root"),
    ("alice", "submitter", "tok-alice"),
    ("bob", "submitter", "tok-bob"),
    ("vic", "viewer", "tok-vic"),
    ("wendy", "worker", "tok-wendy"),
];

pub fn token_of(name: &str) -> &'static str {
    USERS.iter().find(|u| u.0 == name).map(|u| u.2).unwrap()
}

/// The `[[user]]` entry of `name` with `role`, `token` and extra `lines`.
pub fn entry(name: &str, role: &str, token: &str, lines: &str) -> String {
    format!(
        "[[user]]\nname = \"{name}\"\nrole = \"{role}\"\ntoken_sha256 = [\"{}\"]\n{lines}\n",
        token_sha256_hex(token)
    )
}

/// Writes a users file with [`USERS`] plus `extra` text.
pub fn write_users(dir: &Path, extra: &str) -> PathBuf {
    let mut text = String::from("# test users\n");
    for (name, role, token) in USERS {
        text.push_str(&entry(name, role, token, ""));
    }
    text.push_str(extra);
    let path = dir.join("users.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// An API config reading `path`, without rate limits (tests that want
/// them set them).
pub fn api_with_users(path: &Path) -> ApiConfig {
    ApiConfig {
        users: Some(Arc::new(
            Directory::new(Some(path.to_path_buf()), None).unwrap(),
        )),
        submits_per_minute: 0,
        auth_failures_per_minute: 0,
        ..ApiConfig::default()
    }
}
