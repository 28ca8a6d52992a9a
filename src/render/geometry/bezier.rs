//! Bicubic Bezier patch sets (`teapot`, `gumbo`, `bezier-mesh`) tessellated
//! into triangle meshes the way Sunflow does: (s+1)² vertices per patch, no
//! welding, uv = (u, v) per patch, optional raw (unnormalised) ∂S/∂u × ∂S/∂v
//! vertex normals, two triangles per cell with the B–C diagonal. All in f32
//! so the triangles match Sunflow's.
use crate::scene::MeshAttr;
use glam::{Vec2, Vec3};

const TEAPOT: &str = include_str!("patches/teapot.txt");
const GUMBO: &str = include_str!("patches/gumbo.txt");

pub type Patch = [Vec3; 16];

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

/// Patches of a `bezier-mesh` control grid (RenderMan step 3 layout).
pub fn grid_patches(nu: u32, nv: u32, uwrap: bool, vwrap: bool, points: &[Vec3]) -> Vec<Patch> {
    let count = |n: u32, wrap: bool| -> i64 {
        if wrap {
            n as i64 / 3
        } else {
            (n as i64 - 4) / 3 + 1
        }
    };
    let (pu_n, pv_n) = (count(nu, uwrap), count(nv, vwrap));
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

pub fn tessellate(patches: &[Patch], subdivs: u32, smooth: bool) -> Tessellation {
    let s = subdivs.max(1);
    let n1 = s + 1;
    let h = 1.0f32 / s as f32;
    let mut points = Vec::with_capacity(patches.len() * (n1 * n1) as usize);
    let mut normals = Vec::new();
    let mut uvs = Vec::with_capacity(points.capacity());
    let mut triangles = Vec::with_capacity(patches.len() * (2 * s * s) as usize);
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
    Tessellation {
        points,
        triangles,
        normals: if smooth {
            MeshAttr::Vertex(normals)
        } else {
            MeshAttr::None
        },
        uvs: MeshAttr::Vertex(uvs),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn teapot_sizes_match_sunflow() {
        let t = tessellate(&teapot_patches(), 8, true);
        assert_eq!(t.points.len(), 2592);
        assert_eq!(t.triangles.len(), 4096);
        let g = tessellate(&gumbo_patches(), 8, false);
        assert_eq!(g.points.len(), 10368);
        assert_eq!(g.triangles.len(), 16384);
    }
}
