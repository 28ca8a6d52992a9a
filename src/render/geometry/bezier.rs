//! Bicubic Bezier patch sets (`teapot`, `gumbo`, `bezier-mesh`) tessellated
//! into triangle meshes the way Sunflow does: (s+1)² vertices per patch, no
//! welding, uv = (u, v) per patch, optional raw (unnormalised) ∂S/∂u × ∂S/∂v
//! vertex normals, two triangles per cell with the B–C diagonal. All in f32
//! so the triangles match Sunflow's.
use crate::render::budget::{checked_count, try_vec};
use crate::render::RenderError;
use crate::scene::MeshAttr;
use glam::{Vec2, Vec3};

const TEAPOT: &str = include_str!("patches/teapot.txt");
const GUMBO: &str = include_str!("patches/gumbo.txt");

pub type Patch = [Vec3; 16];

/// Patches in a patch file: its lines that are neither empty nor comments
/// (what `parse_patches` reads), counted at compile time for the budget.
const fn patch_lines(text: &str) -> u64 {
    let b = text.as_bytes();
    let (mut i, mut n, mut start, mut blank) = (0, 0, true, true);
    let mut comment = false;
    while i <= b.len() {
        let c = if i < b.len() { b[i] } else { b'\n' };
        if c == b'\n' {
            if !blank && !comment {
                n += 1;
            }
            (start, blank, comment) = (true, true, false);
        } else {
            if start && c == b'#' {
                comment = true;
            }
            if !c.is_ascii_whitespace() {
                blank = false;
            }
            start = false;
        }
        i += 1;
    }
    n
}

pub const TEAPOT_PATCHES: u64 = patch_lines(TEAPOT);
pub const GUMBO_PATCHES: u64 = patch_lines(GUMBO);

fn parse_patches(text: &str) -> Vec<Patch> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f32> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            let mut p = [Vec3::ZERO; 16];
            for (k, pt) in p.iter_mut().enumerate() {
                *pt = Vec3::new(v[3 * k], v[3 * k + 1], v[3 * k + 2]);
            }
            p
        })
        .collect()
}

pub fn teapot_patches() -> Vec<Patch> {
    parse_patches(TEAPOT)
}

pub fn gumbo_patches() -> Vec<Patch> {
    parse_patches(GUMBO)
}

/// Patches along one direction of a `bezier-mesh` grid of `n` points.
fn grid_count(n: u32, wrap: bool) -> i64 {
    if wrap {
        n as i64 / 3
    } else {
        (n as i64 - 4) / 3 + 1
    }
}

/// How many patches [`grid_patches`] makes, without making them.
pub fn grid_patch_count(nu: u32, nv: u32, uwrap: bool, vwrap: bool) -> u64 {
    let (a, b) = (grid_count(nu, uwrap), grid_count(nv, vwrap));
    if a < 1 || b < 1 {
        0
    } else {
        (a as u64).saturating_mul(b as u64)
    }
}

/// Patches of a `bezier-mesh` control grid (RenderMan step 3 layout).
pub fn grid_patches(nu: u32, nv: u32, uwrap: bool, vwrap: bool, points: &[Vec3]) -> Vec<Patch> {
    let (pu_n, pv_n) = (grid_count(nu, uwrap), grid_count(nv, vwrap));
    let mut out = Vec::new();
    if pu_n < 1 || pv_n < 1 {
        return out;
    }
    for pv in 0..pv_n as u32 {
        for pu in 0..pu_n as u32 {
            let mut p = [Vec3::ZERO; 16];
            for r in 0..4 {
                for c in 0..4 {
                    let a = (3 * pu + c) % nu;
                    let b = (3 * pv + r) % nv;
                    p[(4 * r + c) as usize] = points[(a + nu * b) as usize];
                }
            }
            out.push(p);
        }
    }
    out
}

fn basis(t: f32) -> [f32; 4] {
    let m = 1.0 - t;
    [
        (m * m) * m,
        ((3.0 * t) * m) * m,
        ((3.0 * t) * t) * m,
        (t * t) * t,
    ]
}

fn dbasis(t: f32) -> [f32; 4] {
    let m = 1.0 - t;
    [
        3.0 * (0.0 - m * m),
        3.0 * (m * m - (2.0 * t) * m),
        3.0 * ((2.0 * t) * m - t * t),
        3.0 * (t * t - 0.0),
    ]
}

fn eval(p: &Patch, bu: &[f32; 4], bv: &[f32; 4]) -> Vec3 {
    let mut s = Vec3::ZERO;
    for r in 0..4 {
        for c in 0..4 {
            let w = bu[c] * bv[r];
            let q = p[4 * r + c];
            s.x += q.x * w;
            s.y += q.y * w;
            s.z += q.z * w;
        }
    }
    s
}

/// Tessellated mesh data: points, triangles, normals (smooth only), uvs.
pub struct Tessellation {
    pub points: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
    pub normals: MeshAttr<Vec3>,
    pub uvs: MeshAttr<Vec2>,
}

/// Tessellate; an error (not a wrapped count or an aborting allocation)
/// when the vertex count does not fit the u32 indices or memory.
pub fn tessellate(
    patches: &[Patch],
    subdivs: u32,
    smooth: bool,
) -> Result<Tessellation, RenderError> {
    let s = subdivs.max(1);
    let n1 = s.checked_add(1).ok_or_else(|| too_many(subdivs))?;
    let h = 1.0f32 / s as f32;
    let np = patches.len() as u64;
    let nv = checked_count(&[np, n1.into(), n1.into()], "bezier vertices")?;
    let nt = checked_count(&[np, 2, s.into(), s.into()], "bezier triangles")?;
    // Every vertex index must fit a u32.
    if u32::try_from(nv).is_err() {
        return Err(too_many(subdivs));
    }
    let mut points = try_vec(nv, "bezier vertices")?;
    let mut normals = try_vec(if smooth { nv } else { 0 }, "bezier normals")?;
    let mut uvs = try_vec(nv, "bezier uvs")?;
    let mut triangles = try_vec(nt, "bezier triangles")?;
    for (pi, p) in patches.iter().enumerate() {
        let base = pi as u32 * n1 * n1;
        for i in 0..n1 {
            let u = i as f32 * h;
            let bu = basis(u);
            let dbu = dbasis(u);
            for j in 0..n1 {
                let v = j as f32 * h;
                let bv = basis(v);
                points.push(eval(p, &bu, &bv));
                uvs.push(Vec2::new(u, v));
                if smooth {
                    let dbv = dbasis(v);
                    let a = eval(p, &dbu, &bv);
                    let b = eval(p, &bu, &dbv);
                    normals.push(Vec3::new(
                        a.y * b.z - a.z * b.y,
                        a.z * b.x - a.x * b.z,
                        a.x * b.y - a.y * b.x,
                    ));
                }
            }
        }
        for i in 0..s {
            for j in 0..s {
                let a = base + i * n1 + j;
                let b = base + (i + 1) * n1 + j;
                let c = base + i * n1 + j + 1;
                let d = base + (i + 1) * n1 + j + 1;
                triangles.push([a, b, c]);
                triangles.push([b, d, c]);
            }
        }
    }
    Ok(Tessellation {
        points,
        triangles,
        normals: if smooth {
            MeshAttr::Vertex(normals)
        } else {
            MeshAttr::None
        },
        uvs: MeshAttr::Vertex(uvs),
    })
}

fn too_many(subdivs: u32) -> RenderError {
    RenderError::Invalid(format!(
        "bezier patches with subdivs {subdivs} have more vertices than a mesh can index"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn teapot_sizes_match_sunflow() {
        let t = tessellate(&teapot_patches(), 8, true).unwrap();
        assert_eq!(t.points.len(), 2592);
        assert_eq!(t.triangles.len(), 4096);
        let g = tessellate(&gumbo_patches(), 8, false).unwrap();
        assert_eq!(g.points.len(), 10368);
        assert_eq!(g.triangles.len(), 16384);
        assert_eq!(TEAPOT_PATCHES as usize, teapot_patches().len());
        assert_eq!(GUMBO_PATCHES as usize, gumbo_patches().len());
    }

    #[test]
    fn huge_subdivs_is_an_error_not_an_abort() {
        // 32 patches × 100001² vertices: over u32 (the old code wrapped).
        assert!(tessellate(&teapot_patches(), 100_000, true).is_err());
        assert!(tessellate(&teapot_patches(), u32::MAX, true).is_err());
    }
}
