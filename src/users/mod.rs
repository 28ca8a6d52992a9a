//! Users of a shared farm: the users file (`sunfarm serve --users
//! users.toml`), roles, quotas and token hashes. The file holds only SHA-256
//! hashes of tokens (a list per user, so a token can be rotated: add the new
//! hash, hand out the token, remove the old hash); a token is shown once, by
//! `sunfarm user add`, and never stored in clear.
//!
//! ```toml
//! [[user]]
//! name = "alice"
//! role = "submitter"
//! token_sha256 = ["<64 hex digits>"]
//! max_active_jobs = 3
//! ```
//!
//! [`Directory`] is the loaded file behind a lock, swapped whole on reload
//! (`reload` module): a request keeps the [`Caller`] it authenticated as, so
//! reloading never disturbs requests in flight.
use serde::Deserialize;
use sha2::{Digest, Sha256};
use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::{Arc, RwLock};
use subtle::ConstantTimeEq;

mod reload;

pub use reload::{watch, Trigger};

/// What a user may do (see the permission table in `api::access`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Everything, including other users' jobs and farm-wide routes.
    Admin,
    /// Submits jobs and manages its own (other users' jobs do not exist for it).
    Submitter,
    /// Reads everything, changes nothing.
    Viewer,
    /// Remote render processes. They talk to the database, not the API, so
    /// this role reaches only `GET /v1/me` (see README "Users and permissions").
    Worker,
}

impl Role {
    pub const ALL: [Role; 4] = [Role::Admin, Role::Submitter, Role::Viewer, Role::Worker];

    pub fn as_str(self) -> &'static str {
        match self {
            Role::Admin => "admin",
            Role::Submitter => "submitter",
            Role::Viewer => "viewer",
            Role::Worker => "worker",
        }
    }
}

impl std::str::FromStr for Role {
    type Err = UsersError;
    fn from_str(s: &str) -> Result<Role, UsersError> {
        Role::ALL
            .into_iter()
            .find(|r| r.as_str() == s)
            .ok_or_else(|| {
                UsersError::Invalid(format!(
                    "unknown role {s:?} (admin, submitter, viewer, worker)"
                ))
            })
    }
}

/// Per-user limits; `None` is unlimited (the server-wide limits still apply).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize, serde::Serialize)]
pub struct Quotas {
    /// Jobs queued or rendering (or paused) at once.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_active_jobs: Option<u64>,
    /// Pixels (width × height) of one image; each frame of a sequence.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_pixels_per_job: Option<u64>,
    /// Largest upload, in MiB (below `--max-upload-mb`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_upload_mb: Option<u64>,
    /// Disk used by all of the user's jobs, in MiB.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_disk_mb: Option<u64>,
    /// Highest priority the user may give a job.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_priority: Option<i64>,
}

/// One `[[user]]` of the file, as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct UserEntry {
    name: String,
    role: Role,
    #[serde(default)]
    token_sha256: Vec<String>,
    // The quotas one by one: `flatten` would switch off deny_unknown_fields.
    max_active_jobs: Option<u64>,
    max_pixels_per_job: Option<u64>,
    max_upload_mb: Option<u64>,
    max_disk_mb: Option<u64>,
    max_priority: Option<i64>,
}

impl UserEntry {
    fn quotas(&self) -> Quotas {
        Quotas {
            max_active_jobs: self.max_active_jobs,
            max_pixels_per_job: self.max_pixels_per_job,
            max_upload_mb: self.max_upload_mb,
            max_disk_mb: self.max_disk_mb,
            max_priority: self.max_priority,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct UsersFile {
    #[serde(default)]
    user: Vec<UserEntry>,
}

/// A known user.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct User {
    pub name: Arc<str>,
    pub role: Role,
    pub quotas: Quotas,
    hashes: Vec<[u8; 32]>,
}

/// Who sent a request. `name` is `None` on an open server (no users, no
/// token): everyone is an anonymous admin there, as before users existed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Caller {
    pub name: Option<Arc<str>>,
    pub role: Role,
    pub quotas: Quotas,
}

impl Caller {
    pub fn anonymous() -> Caller {
        Caller {
            name: None,
            role: Role::Admin,
            quotas: Quotas::default(),
        }
    }

    pub fn name(&self) -> Option<&str> {
        self.name.as_deref()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum UsersError {
    #[error("reading {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Parse {
        path: PathBuf,
        #[source]
        source: toml::de::Error,
    },
    #[error("{0}")]
    Invalid(String),
}

/// The name `--token` authenticates as (a single admin, as before users).
pub const TOKEN_USER: &str = "admin";

/// The largest users file read (a bound on what a reload may allocate).
const MAX_FILE_BYTES: u64 = 4 << 20;

/// A user name: what `owner` holds and audit entries name.
pub fn check_name(name: &str) -> Result<(), UsersError> {
    let ok = !name.is_empty()
        && name.len() <= 64
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'_' | b'-' | b'@'));
    if ok {
        Ok(())
    } else {
        Err(UsersError::Invalid(format!(
            "user name {:?}: 1 to 64 of A-Z a-z 0-9 . _ - @",
            name.chars().take(80).collect::<String>()
        )))
    }
}

/// SHA-256 of a token, as the file stores it (lowercase hex).
pub fn token_sha256_hex(token: &str) -> String {
    Sha256::digest(token.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn parse_hash(hex: &str) -> Option<[u8; 32]> {
    if hex.len() != 64 || !hex.is_ascii() {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, byte) in out.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(out)
}

/// A new random token: 32 bytes from the operating system, hex, with a
/// prefix that makes a leaked one easy to recognise in logs and repos.
pub fn new_token() -> Result<String, UsersError> {
    let mut bytes = [0u8; 32];
    getrandom::getrandom(&mut bytes)
        .map_err(|e| UsersError::Invalid(format!("no randomness from the system: {e}")))?;
    let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    Ok(format!("sunfarm_{hex}"))
}

/// Everyone who may use the API.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct UserSet {
    users: Vec<User>,
}

impl UserSet {
    /// Parses a users file's text; `path` only names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<UserSet, UsersError> {
        let file: UsersFile = toml::from_str(text).map_err(|source| UsersError::Parse {
            path: path.to_path_buf(),
            source,
        })?;
        let mut names = HashSet::new();
        let mut hashes = HashSet::new();
        let mut users = Vec::with_capacity(file.user.len());
        for entry in file.user {
            check_name(&entry.name)?;
            if !names.insert(entry.name.clone()) {
                return Err(UsersError::Invalid(format!(
                    "{}: user {:?} appears twice",
                    path.display(),
                    entry.name
                )));
            }
            if entry.max_priority.is_some_and(|p| !(0..=100).contains(&p)) {
                return Err(UsersError::Invalid(format!(
                    "{}: user {:?}: max_priority must be within 0..=100",
                    path.display(),
                    entry.name
                )));
            }
            let mut parsed = Vec::with_capacity(entry.token_sha256.len());
            for hex in &entry.token_sha256 {
                let hash = parse_hash(&hex.to_ascii_lowercase()).ok_or_else(|| {
                    UsersError::Invalid(format!(
                        "{}: user {:?}: token_sha256 entries are 64 hex digits (sunfarm user add writes them)",
                        path.display(),
                        entry.name
                    ))
                })?;
                // One token, one user: otherwise who submitted a job would
                // depend on the order of the file.
                if !hashes.insert(hash) {
                    return Err(UsersError::Invalid(format!(
                        "{}: a token hash of user {:?} also belongs to another user",
                        path.display(),
                        entry.name
                    )));
                }
                parsed.push(hash);
            }
            users.push(User {
                name: Arc::from(entry.name.as_str()),
                role: entry.role,
                quotas: entry.quotas(),
                hashes: parsed,
            });
        }
        Ok(UserSet { users })
    }

    /// Reads and parses a users file.
    pub fn load(path: &Path) -> Result<UserSet, UsersError> {
        let io = |source| UsersError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::open(path).map_err(io)?;
        let mut text = String::new();
        use std::io::Read;
        file.take(MAX_FILE_BYTES + 1)
            .read_to_string(&mut text)
            .map_err(io)?;
        if text.len() as u64 > MAX_FILE_BYTES {
            return Err(UsersError::Invalid(format!(
                "{}: larger than {} MiB",
                path.display(),
                MAX_FILE_BYTES >> 20
            )));
        }
        UserSet::parse(&text, path)
    }

    /// `--token`: one admin user.
    pub fn with_token(mut self, token: &str) -> UserSet {
        let hash = Sha256::digest(token.as_bytes()).into();
        self.users.push(User {
            name: Arc::from(TOKEN_USER),
            role: Role::Admin,
            quotas: Quotas::default(),
            hashes: vec![hash],
        });
        self
    }

    pub fn len(&self) -> usize {
        self.users.len()
    }

    pub fn is_empty(&self) -> bool {
        self.users.is_empty()
    }

    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.users.iter().map(|u| &*u.name)
    }

    /// The user holding `token`. Every stored hash is compared, each in
    /// constant time, so the answer's timing says nothing about which
    /// hash (or how much of one) matched.
    pub fn authenticate(&self, token: &str) -> Option<Caller> {
        let given: [u8; 32] = Sha256::digest(token.as_bytes()).into();
        let mut found: Option<&User> = None;
        for user in &self.users {
            for hash in &user.hashes {
                if bool::from(hash.ct_eq(&given)) {
                    found = Some(user);
                }
            }
        }
        found.map(|u| Caller {
            name: Some(u.name.clone()),
            role: u.role,
            quotas: u.quotas,
        })
    }
}

/// The users the server knows now; replaced whole on reload.
pub struct Directory {
    /// The users file, if any (`--users`); reloads read it again.
    path: Option<PathBuf>,
    /// `--token`, added to every load of the file.
    token: Option<String>,
    current: RwLock<Arc<UserSet>>,
}

impl std::fmt::Debug for Directory {
    // Not derived: it would print `--token`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Directory")
            .field("path", &self.path)
            .field("token", &self.token.as_ref().map(|_| "<hidden>"))
            .field("users", &self.current().len())
            .finish()
    }
}

impl Directory {
    /// `path` (the users file) and `token` (`--token`): with neither, the
    /// server is open ([`Directory::is_open`]).
    pub fn new(path: Option<PathBuf>, token: Option<String>) -> Result<Directory, UsersError> {
        let dir = Directory {
            path,
            token: token.filter(|t| !t.is_empty()),
            current: RwLock::new(Arc::new(UserSet::default())),
        };
        let set = dir.read()?;
        *dir.current.write().unwrap_or_else(|e| e.into_inner()) = Arc::new(set);
        Ok(dir)
    }

    /// Only `--token` (or nothing): cannot fail, there is no file to read.
    pub fn from_token(token: Option<String>) -> Directory {
        let dir = Directory {
            path: None,
            token: token.filter(|t| !t.is_empty()),
            current: RwLock::new(Arc::new(UserSet::default())),
        };
        if let Some(t) = &dir.token {
            *dir.current.write().unwrap_or_else(|e| e.into_inner()) =
                Arc::new(UserSet::default().with_token(t));
        }
        dir
    }

    /// No users file and no token: no authentication at all.
    pub fn is_open(&self) -> bool {
        self.path.is_none() && self.token.is_none()
    }

    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    pub fn current(&self) -> Arc<UserSet> {
        self.current
            .read()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    fn read(&self) -> Result<UserSet, UsersError> {
        let mut set = match &self.path {
            Some(path) => UserSet::load(path)?,
            None => UserSet::default(),
        };
        if let Some(token) = &self.token {
            set = set.with_token(token);
        }
        Ok(set)
    }

    /// Reads the file again. On an error the users stay as they were.
    pub fn reload(&self) -> Result<Arc<UserSet>, UsersError> {
        let set = Arc::new(self.read()?);
        *self.current.write().unwrap_or_else(|e| e.into_inner()) = set.clone();
        Ok(set)
    }
}

/// `sunfarm user add`: appends a `[[user]]` with the hash of a new token
/// to `path` (created if missing) and returns the token. Refuses a name the
/// file already has; the file is checked to parse before and after.
pub fn add_user(
    path: &Path,
    name: &str,
    role: Role,
    quotas: &Quotas,
) -> Result<String, UsersError> {
    check_name(name)?;
    let existing = match std::fs::read_to_string(path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
        Err(source) => {
            return Err(UsersError::Io {
                path: path.to_path_buf(),
                source,
            })
        }
    };
    let set = UserSet::parse(&existing, path)?;
    if set.names().any(|n| n == name) {
        return Err(UsersError::Invalid(format!(
            "{} already has a user {name:?} (add a token hash to its token_sha256 list to rotate)",
            path.display()
        )));
    }
    let token = new_token()?;
    let mut entry = format!(
        "\n[[user]]\nname = \"{name}\"\nrole = \"{}\"\ntoken_sha256 = [\"{}\"]\n",
        role.as_str(),
        token_sha256_hex(&token)
    );
    let q = quotas;
    for (key, value) in [
        ("max_active_jobs", q.max_active_jobs.map(|v| v as i64)),
        ("max_pixels_per_job", q.max_pixels_per_job.map(|v| v as i64)),
        ("max_upload_mb", q.max_upload_mb.map(|v| v as i64)),
        ("max_disk_mb", q.max_disk_mb.map(|v| v as i64)),
        ("max_priority", q.max_priority),
    ] {
        if let Some(v) = value {
            entry.push_str(&format!("{key} = {v}\n"));
        }
    }
    let mut text = existing;
    if !text.is_empty() && !text.ends_with('\n') {
        text.push('\n');
    }
    text.push_str(&entry);
    UserSet::parse(&text, path)?;
    // Written next to the file and renamed over it, so a server reloading
    // at this moment reads the old file or the new one, never half of one.
    let tmp = path.with_extension("toml.tmp");
    let io = |source| UsersError::Io {
        path: path.to_path_buf(),
        source,
    };
    write_private(&tmp, text.as_bytes()).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)?;
    Ok(token)
}

/// Writes `bytes` to a new file only its owner may read (hashes are not
/// secrets, but the file says who may do what).
fn write_private(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.mode(0o600);
    }
    let mut file = options.open(path)?;
    file.write_all(bytes)?;
    file.sync_all()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> Result<UserSet, UsersError> {
        UserSet::parse(text, Path::new("users.toml"))
    }

    #[test]
    fn tokens_authenticate_by_hash() {
        let a = token_sha256_hex("alpha");
        let b = token_sha256_hex("beta");
        let set = file(&format!(
            "[[user]]\nname = \"ann\"\nrole = \"submitter\"\ntoken_sha256 = [\"{a}\", \"{b}\"]\nmax_active_jobs = 3\n"
        ))
        .unwrap();
        let ann = set.authenticate("alpha").unwrap();
        assert_eq!(ann.name(), Some("ann"));
        assert_eq!(ann.role, Role::Submitter);
        assert_eq!(ann.quotas.max_active_jobs, Some(3));
        assert_eq!(set.authenticate("beta").unwrap().name(), Some("ann"));
        assert!(set.authenticate("gamma").is_none());
        assert!(set.authenticate("").is_none());
    }

    #[test]
    fn malformed_files_are_refused() {
        let h = token_sha256_hex("x");
        for bad in [
            "[[user]]\nname = \"a\"\nrole = \"root\"\n".to_string(),
            "[[user]]\nname = \"a b\"\nrole = \"admin\"\n".to_string(),
            "[[user]]\nname = \"a\"\nrole = \"admin\"\ntoken_sha256 = [\"00\"]\n".to_string(),
            "[[user]]\nname = \"a\"\nrole = \"admin\"\ntoken = \"clear\"\n".to_string(),
            format!("[[user]]\nname = \"a\"\nrole = \"admin\"\ntoken_sha256 = [\"{h}\"]\n[[user]]\nname = \"b\"\nrole = \"viewer\"\ntoken_sha256 = [\"{h}\"]\n"),
            "[[user]]\nname = \"a\"\nrole = \"admin\"\n[[user]]\nname = \"a\"\nrole = \"viewer\"\n".to_string(),
            "[[user]]\nname = \"a\"\nrole = \"admin\"\nmax_priority = 101\n".to_string(),
            "[[user]]\nname = \"a\"\nrole = \"admin\"\nmax_active_jobs = -1\n".to_string(),
            "not toml at all [".to_string(),
        ] {
            assert!(file(&bad).is_err(), "accepted: {bad}");
        }
        assert!(file("").unwrap().is_empty());
    }

    #[test]
    fn the_readme_example_is_a_valid_users_file() {
        let readme = include_str!("../../README.md");
        let start = readme
            .find("```toml\n# users.toml")
            .expect("users.toml example")
            + 8;
        let end = start + readme[start..].find("```").unwrap();
        let set = file(&readme[start..end]).unwrap();
        assert_eq!(
            set.names().collect::<Vec<_>>(),
            ["ops", "alice", "producer"]
        );
    }

    #[test]
    fn add_user_appends_a_hash_and_keeps_the_file_valid() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("users.toml");
        std::fs::write(&path, "# farm users\n").unwrap();
        let quotas = Quotas {
            max_active_jobs: Some(2),
            ..Quotas::default()
        };
        let token = add_user(&path, "bob", Role::Submitter, &quotas).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("# farm users\n"));
        assert!(!text.contains(&token), "the token itself is never stored");
        let set = UserSet::load(&path).unwrap();
        let bob = set.authenticate(&token).unwrap();
        assert_eq!(bob.quotas.max_active_jobs, Some(2));
        assert!(add_user(&path, "bob", Role::Viewer, &Quotas::default()).is_err());
        let other = add_user(&path, "eve", Role::Viewer, &Quotas::default()).unwrap();
        assert_ne!(other, token);
        assert_eq!(UserSet::load(&path).unwrap().len(), 2);
    }
}
