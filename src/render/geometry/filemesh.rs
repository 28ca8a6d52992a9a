//! `file-mesh` loading as Sunflow's `FileMesh` does it: `.ra3` (little-endian
//! vertex and index counts, then floats and ints), `.obj` (only `v` and `f`
//! lines with plain 1-based indices; triangles and quads), binary `.stl`.
//! `smooth_normals` adds area-weighted vertex normals.
use crate::scene::MeshAttr;
use glam::{Vec2, Vec3};

/// Why a mesh file cannot be loaded.
#[derive(Debug, thiserror::Error)]
pub enum MeshFileError {
    #[error("unsupported mesh file type {0:?} (ra3, obj, stl)")]
    UnsupportedType(String),
    #[error("vertex index {index} out of range ({vertices} vertices)")]
    IndexOutOfRange { index: u32, vertices: usize },
    #[error("file is truncated")]
    Truncated,
    #[error("ra3 file is truncated ({have} of {need} bytes)")]
    Ra3Truncated { have: usize, need: usize },
    #[error("binary stl file is truncated (ascii stl is not supported)")]
    StlTruncated,
    #[error("obj line {line}: bad {what}: {text:?}")]
    BadObjLine {
        line: usize,
        what: &'static str,
        text: String,
    },
}

type Parsed = Result<(Vec<Vec3>, Vec<[u32; 3]>), MeshFileError>;

pub struct Loaded {
    pub points: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub normals: MeshAttr<Vec3>,
}

pub fn load(bytes: &[u8], ext: &str, smooth: bool) -> Result<Loaded, MeshFileError> {
    let (points, triangles) = match ext {
        "ra3" => ra3(bytes)?,
        "obj" => obj(bytes)?,
        "stl" => stl(bytes)?,
        other => return Err(MeshFileError::UnsupportedType(other.to_string())),
    };
    if let Some(bad) = triangles
        .iter()
        .flatten()
        .find(|&&i| i as usize >= points.len())
    {
        return Err(MeshFileError::IndexOutOfRange {
            index: *bad,
            vertices: points.len(),
        });
    }
    // Like the reference: stl triangles share no vertices, so smoothing
    // would only reproduce the face normals; it is skipped.
    let normals = if smooth && ext != "stl" {
        let mut n = vec![Vec3::ZERO; points.len()];
        for t in &triangles {
            let [a, b, c] = t.map(|i| points[i as usize]);
            let f = (b - a).cross(c - a);
            for &i in t {
                n[i as usize] += f;
            }
        }
        MeshAttr::Vertex(n.into_iter().map(|v| v.normalize_or_zero()).collect())
    } else {
        MeshAttr::None
    };
    Ok(Loaded {
        points,
        triangles,
        normals,
    })
}

/// No uvs in any of these formats.
pub fn no_uvs() -> MeshAttr<Vec2> {
    MeshAttr::None
}

fn u32_at(b: &[u8], off: usize) -> Result<u32, MeshFileError> {
    b.get(off..off + 4)
        .map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
        .ok_or(MeshFileError::Truncated)
}

fn f32_at(b: &[u8], off: usize) -> Result<f32, MeshFileError> {
    u32_at(b, off).map(f32::from_bits)
}

fn ra3(b: &[u8]) -> Parsed {
    let nv = u32_at(b, 0)? as usize;
    let nt = u32_at(b, 4)? as usize;
    let need = 8 + 12 * nv + 12 * nt;
    if b.len() < need {
        return Err(MeshFileError::Ra3Truncated {
            have: b.len(),
            need,
        });
    }
    let mut points = Vec::with_capacity(nv);
    for i in 0..nv {
        let o = 8 + 12 * i;
        points.push(Vec3::new(
            f32_at(b, o)?,
            f32_at(b, o + 4)?,
            f32_at(b, o + 8)?,
        ));
    }
    let base = 8 + 12 * nv;
    let mut tris = Vec::with_capacity(nt);
    for i in 0..nt {
        let o = base + 12 * i;
        tris.push([u32_at(b, o)?, u32_at(b, o + 4)?, u32_at(b, o + 8)?]);
    }
    Ok((points, tris))
}

fn obj(b: &[u8]) -> Parsed {
    let text = String::from_utf8_lossy(b);
    let mut points = Vec::new();
    let mut tris = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let bad = |what: &'static str| MeshFileError::BadObjLine {
            line: ln + 1,
            what,
            text: line.to_string(),
        };
        // As in Sunflow, every line starting with `v` is a vertex, so `vt`
        // and `vn` lines are not supported.
        if line.starts_with('v') {
            if f.len() < 4 {
                return Err(bad("vertex"));
            }
            let c = |s: &str| s.parse::<f32>().map_err(|_| bad("vertex"));
            points.push(Vec3::new(c(f[1])?, c(f[2])?, c(f[3])?));
        } else if line.starts_with('f') {
            let idx = |s: &str| -> Result<u32, MeshFileError> {
                s.parse::<u32>()
                    .ok()
                    .and_then(|i| i.checked_sub(1))
                    .ok_or_else(|| bad("face index (only plain 1-based indices)"))
            };
            match f.len() {
                4 => tris.push([idx(f[1])?, idx(f[2])?, idx(f[3])?]),
                5 => {
                    let (a, b2, c, d) = (idx(f[1])?, idx(f[2])?, idx(f[3])?, idx(f[4])?);
                    tris.push([a, b2, c]);
                    tris.push([a, c, d]);
                }
                _ => return Err(bad("face (3 or 4 vertices)")),
            }
        }
    }
    Ok((points, tris))
}

fn stl(b: &[u8]) -> Parsed {
    let n = u32_at(b, 80)? as usize;
    if b.len() < 84 + 50 * n {
        return Err(MeshFileError::StlTruncated);
    }
    let mut points = Vec::with_capacity(3 * n);
    let mut tris = Vec::with_capacity(n);
    for i in 0..n {
        let o = 84 + 50 * i + 12;
        for k in 0..3 {
            let p = o + 12 * k;
            points.push(Vec3::new(
                f32_at(b, p)?,
                f32_at(b, p + 4)?,
                f32_at(b, p + 8)?,
            ));
        }
        let s = 3 * i as u32;
        tris.push([s, s + 1, s + 2]);
    }
    Ok((points, tris))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_triangles_and_quads() {
        let src = b"# cube face\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf 1 2 3\n";
        let m = load(src, "obj", true).unwrap();
        assert_eq!(m.points.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 2]]);
        match m.normals {
            MeshAttr::Vertex(n) => assert!((n[0] - Vec3::Z).length() < 1e-6),
            _ => panic!("smooth normals expected"),
        }
        assert!(load(b"v 0 0 0\nf 1/1/1 2/2/2 3/3/3\n", "obj", false).is_err());
        assert!(load(b"v 0 0 0\nf 1 2 3\n", "obj", false).is_err());
    }

    #[test]
    fn ra3_and_stl() {
        let mut b = Vec::new();
        b.extend(3u32.to_le_bytes());
        b.extend(1u32.to_le_bytes());
        for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
            b.extend(v.to_le_bytes());
        }
        for i in [0u32, 1, 2] {
            b.extend(i.to_le_bytes());
        }
        let m = load(&b, "ra3", false).unwrap();
        assert_eq!(m.points[1], Vec3::X);
        assert_eq!(m.triangles, vec![[0, 1, 2]]);
        let mut s = vec![0u8; 80];
        s.extend(1u32.to_le_bytes());
        for v in [
            0.0f32, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0,
        ] {
            s.extend(v.to_le_bytes());
        }
        s.extend([0u8, 0]);
        let m = load(&s, "stl", false).unwrap();
        assert_eq!(m.points.len(), 3);
        assert!(load(&s[..90], "stl", false).is_err());
    }
}
