//! Debug shaders: normals, uvs, instance and primitive ids, wireframe.
use crate::render::math::Rgb;
use crate::render::state::ShadingState;
use crate::render::trace::Ctx;
use glam::Vec3;

pub fn normals(st: &ShadingState) -> Rgb {
    if !st.has_normal {
        return Vec3::ZERO;
    }
    (st.n + Vec3::ONE) * 0.5
}

pub fn uvs(st: &ShadingState) -> Rgb {
    if !st.has_normal {
        return Vec3::ZERO;
    }
    Vec3::new(st.uv.x, st.uv.y, 0.0)
}

fn facing(st: &ShadingState) -> f32 {
    if st.has_normal {
        st.ray.d.dot(st.n).abs()
    } else {
        1.0
    }
}

/// A stable colour per instance (Sunflow uses Java identity hash codes,
/// which differ run to run; any fixed hash serves the same purpose).
pub fn instance_id(st: &ShadingState) -> Rgb {
    let mut h = st.hit.inst.wrapping_mul(0x9E37_79B9) ^ 0x5bd1_e995;
    h ^= h >> 15;
    h = h.wrapping_mul(0x2c1b_3c6d);
    h ^= h >> 12;
    let c = Vec3::new(
        ((h >> 16) & 0xff) as f32 / 255.0,
        ((h >> 8) & 0xff) as f32 / 255.0,
        (h & 0xff) as f32 / 255.0,
    );
    c * facing(st)
}

pub fn primitive_id(st: &ShadingState) -> Rgb {
    const COLORS: [Vec3; 6] = [
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(0.0, 1.0, 1.0),
        Vec3::new(1.0, 0.0, 1.0),
    ];
    COLORS[st.hit.prim as usize % COLORS.len()] * facing(st)
}

/// Lines where the view direction to the hit lies within the angular width
/// of a triangle edge (seen from the camera); fill elsewhere.
pub fn wireframe(line: Rgb, fill: Rgb, cos_width: f32, st: &ShadingState, ctx: &Ctx) -> Rgb {
    let Some(tri) = ctx.rd.world.triangle_world_points(&st.hit) else {
        return fill;
    };
    let w2c = ctx.rd.camera.w2c;
    let center = w2c.transform_point3(st.ray.at(st.hit.t));
    let p = tri.map(|q| w2c.transform_point3(q));
    let cn = 1.0 / center.length();
    for i in 0..3 {
        let (a, b) = (p[i], p[(i + 2) % 3]);
        let t = (center - a).dot(b - a) / a.distance_squared(b);
        let proj = a * (1.0 - t) + b * t;
        let n = 1.0 / proj.length();
        if proj.dot(center) * n * cn >= cos_width {
            return line;
        }
    }
    fill
}
