//! Helpers for the tests that check sunfarm with the tools operators run
//! (promtool, schemathesis, oiiotool): finding a tool, and a real
//! `sunfarm serve` process on a free port.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// `tool` on PATH (or in the variable `override_var`). Missing: a panic when
/// `CI` is set (CI installs it, so a missing tool is a broken CI), else
/// `None` after a loud notice that the test is skipped.
pub fn require_tool(tool: &str, override_var: &str, install_hint: &str) -> Option<PathBuf> {
    if let Some(path) = std::env::var_os(override_var) {
        return Some(PathBuf::from(path));
    }
    let found = std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|dir| dir.join(tool))
            .find(|p| p.is_file())
    });
    if found.is_none() {
        let message = format!("`{tool}` is not installed ({install_hint}; or set {override_var})");
        if std::env::var_os("CI").is_some() {
            panic!("{message}: CI must run this test");
        }
        skip_notice(&message);
    }
    found
}

/// Says on the real stderr (the test harness captures `eprintln!`) that a
/// test is skipped, and why.
pub fn skip_notice(why: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "\n!!! SKIPPED: {why}\n");
}

/// The `sunfarm` binary under test (`SUNFARM_TEST_BIN` overrides it).
pub fn sunfarm_bin() -> PathBuf {
    std::env::var_os("SUNFARM_TEST_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_sunfarm")))
}

/// A `sunfarm serve` child process listening on a port the OS picked; killed
/// when dropped.
pub struct ServeProcess {
    pub base: String,
    pub token: String,
    child: Child,
    _data: tempfile::TempDir,
}

impl ServeProcess {
    /// Starts `sunfarm serve --listen 127.0.0.1:0 --token …` with `extra`
    /// flags (and `--threads 2` unless they set it) and waits for its "ready" log line, which names the address.
    pub fn start(extra: &[&str]) -> ServeProcess {
        let data = tempfile::tempdir().unwrap();
        let token = format!("t-{}", std::process::id());
        // Two render threads unless `extra` says otherwise.
        let threads: &[&str] = if extra.contains(&"--threads") {
            &[]
        } else {
            &["--threads", "2"]
        };
        let mut child = Command::new(sunfarm_bin())
            .args(["serve", "--listen", "127.0.0.1:0"])
            .args(threads)
            .arg("--data")
            .arg(data.path())
            .args(["--token", &token, "--log-format", "json"])
            .args(extra)
            .env_remove("SUNFARM_DATABASE_URL")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start sunfarm serve");
        let stderr = child.stderr.take().unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut sent = false;
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if !sent {
                    let v: serde_json::Value = serde_json::from_str(&line).unwrap_or_default();
                    if v["message"] == "sunfarm serve ready" {
                        let _ = tx.send(v["listen"].as_str().unwrap_or("").to_string());
                        sent = true;
                    }
                }
                // Keep draining, so the server never blocks on a full pipe.
            }
        });
        let listen = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("sunfarm serve did not log that it was ready");
        ServeProcess {
            base: format!("http://{listen}"),
            token,
            child,
            _data: data,
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub fn auth(&self) -> String {
        format!("Bearer {}", self.token)
    }
}

impl Drop for ServeProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs `command` to its end or until `limit`, killing it then. Returns its
/// exit status (None: timed out) and its output.
pub fn run_with_limit(
    mut command: Command,
    limit: Duration,
) -> (Option<std::process::ExitStatus>, String, String) {
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the tool");
    let read = |pipe: Option<Box<dyn std::io::Read + Send>>| {
        std::thread::spawn(move || {
            let mut text = String::new();
            if let Some(mut p) = pipe {
                let mut bytes = Vec::new();
                let _ = p.read_to_end(&mut bytes);
                text = String::from_utf8_lossy(&bytes).into_owned();
            }
            text
        })
    };
    let out = read(child.stdout.take().map(|p| Box::new(p) as _));
    let err = read(child.stderr.take().map(|p| Box::new(p) as _));
    let deadline = Instant::now() + limit;
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    (status, out.join().unwrap(), err.join().unwrap())
}

/// A small scene that renders in milliseconds.
pub fn tiny_scene() -> &'static str {
    "image {\n  resolution 32 24\n  aa 0 0\n}\n\
     camera {\n  type pinhole\n  eye 0 0 -5\n  target 0 0 0\n  up 0 1 0\n  fov 45\n  aspect 1.333\n}\n\
     light {\n  type point\n  color 1 1 1\n  power 100\n  p 0 3 -3\n}\n\
     shader {\n  name grey\n  type diffuse\n  diff 0.7 0.7 0.7\n}\n\
     object {\n  shader grey\n  type sphere\n  c 0 0 0\n  r 1\n}\n"
}

/// The repository root.
pub fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}
