//! Path sandboxing: every file a scene names must stay inside the scene root.
//!
//! Names are normalised lexically (backslashes become `/`, `.` and empty parts
//! vanish, `..` pops a part) against the directory of the file that names
//! them. Absolute names, drive letters, and `..` that climbs above the root are
//! rejected before touching the disk; files that exist are then canonicalised
//! so that a symbolic link pointing outside the root is rejected too.
use super::desc::{resolve_in, AssetPath};
use std::path::{Path, PathBuf};

pub struct Sandbox {
    root: PathBuf,
    canonical_root: Option<PathBuf>,
}

impl Sandbox {
    pub fn new(root: &Path) -> Sandbox {
        Sandbox {
            root: root.to_path_buf(),
            canonical_root: std::fs::canonicalize(root).ok(),
        }
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Normalise `name` as written in a file whose folder is `dir` (a
    /// normalised root-relative folder, `""` for the root).
    pub fn join(&self, dir: &str, name: &str) -> Result<AssetPath, String> {
        normalise(dir, name)
    }

    /// Whether the file exists, after checking that it really lies inside
    /// the root (symbolic links included).
    pub fn check_existing(&self, path: &AssetPath) -> Result<bool, String> {
        let full = resolve_in(&self.root, path);
        if std::fs::symlink_metadata(&full).is_err() {
            return Ok(false);
        }
        let canon = match std::fs::canonicalize(&full) {
            Ok(c) => c,
            // A dangling link: treat as missing.
            Err(_) => return Ok(false),
        };
        match &self.canonical_root {
            Some(root) if canon.starts_with(root) => Ok(canon.is_file()),
            _ => Err(format!(
                "`{path}` leads outside the scene folder (symbolic link)"
            )),
        }
    }

    /// The canonical on-disk path of an existing file (for include cycles).
    pub fn canonical(&self, path: &AssetPath) -> PathBuf {
        let full = resolve_in(&self.root, path);
        std::fs::canonicalize(&full).unwrap_or(full)
    }
}

/// Lexical normalisation; see the module comment.
pub fn normalise(dir: &str, name: &str) -> Result<AssetPath, String> {
    if name.is_empty() {
        return Err("empty file name".into());
    }
    if name.contains('\0') {
        return Err(format!(
            "file name `{}` contains a NUL byte",
            name.escape_debug()
        ));
    }
    let unified = name.replace('\\', "/");
    // Blender writes `//textures/x.png` for "relative to the blend file".
    let rel = unified.strip_prefix("//").unwrap_or(&unified);
    let bytes = rel.as_bytes();
    let drive = bytes.len() >= 2 && bytes[0].is_ascii_alphabetic() && bytes[1] == b':';
    if rel.starts_with('/') || drive {
        return Err(format!(
            "absolute path `{name}` is not allowed; name files relative to the scene"
        ));
    }
    let mut parts: Vec<&str> = dir.split('/').filter(|p| !p.is_empty()).collect();
    for part in rel.split('/') {
        match part {
            "" | "." => {}
            ".." => {
                if parts.pop().is_none() {
                    return Err(format!("path `{name}` leads outside the scene folder"));
                }
            }
            p => parts.push(p),
        }
    }
    if parts.is_empty() {
        return Err(format!("`{name}` names a folder, not a file"));
    }
    Ok(AssetPath(parts.join("/")))
}

/// The folder part of a normalised path (`"a/b.sc"` → `"a"`, `"b.sc"` → `""`).
pub fn parent_dir(path: &AssetPath) -> String {
    match path.0.rfind('/') {
        Some(i) => path.0[..i].to_string(),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalising() {
        assert_eq!(normalise("", "a/b.png").unwrap().0, "a/b.png");
        assert_eq!(normalise("inc", "../tex/./b.png").unwrap().0, "tex/b.png");
        assert_eq!(normalise("", "tex\\b.png").unwrap().0, "tex/b.png");
        assert_eq!(normalise("x", "//t.png").unwrap().0, "x/t.png");
        assert_eq!(normalise("a/b", "c//d").unwrap().0, "a/b/c/d");
        assert!(normalise("", "../x").unwrap_err().contains("outside"));
        assert!(normalise("a", "../../x").is_err());
        assert!(normalise("", "/etc/passwd")
            .unwrap_err()
            .contains("absolute"));
        assert!(normalise("", "C:\\x\\y.png")
            .unwrap_err()
            .contains("absolute"));
        // A UNC-looking name stays inside the root like any other.
        assert_eq!(normalise("", "\\\\server\\x").unwrap().0, "server/x");
        assert!(normalise("", ".").is_err());
    }
}
