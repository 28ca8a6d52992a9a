//! The shape of the built-in Cornell box (`light { type cornellbox }`): the
//! inside of an axis-aligned box open at y-min, hit from within. Its light
//! and wall colours are in `lights::cornell`.
use glam::Vec3;

/// Interior hit; face ids 0 −x, 1 +x, 3 +y, 4 −z, 5 +z (2, the y-min side, is open).
pub fn interior_hit(
    lo: Vec3,
    hi: Vec3,
    o: Vec3,
    d: Vec3,
    tmin: f32,
    tmax: f32,
) -> Option<(f32, u32)> {
    let mut tin = f32::NEG_INFINITY;
    let mut tout = f32::INFINITY;
    let (mut side_in, mut side_out) = (u32::MAX, u32::MAX);
    for axis in 0..3 {
        let inv = 1.0 / d[axis];
        let t1 = (lo[axis] - o[axis]) * inv;
        let t2 = (hi[axis] - o[axis]) * inv;
        let (near, far, sn, sf) = if inv > 0.0 {
            (t1, t2, 2 * axis as u32, 2 * axis as u32 + 1)
        } else {
            (t2, t1, 2 * axis as u32 + 1, 2 * axis as u32)
        };
        if near > tin {
            tin = near;
            side_in = sn;
        }
        if far < tout {
            tout = far;
            side_out = sf;
        }
        if tin > tout {
            return None;
        }
    }
    if side_in != 2 && tin > tmin && tin < tmax {
        Some((tin, side_in))
    } else if side_out != 2 && tout > tmin && tout < tmax {
        Some((tout, side_out))
    } else {
        None
    }
}

/// Inward-facing wall normal.
pub fn interior_normal(side: u32) -> Vec3 {
    match side {
        0 => Vec3::X,
        1 => -Vec3::X,
        2 => Vec3::Y,
        3 => -Vec3::Y,
        4 => Vec3::Z,
        _ => -Vec3::Z,
    }
}
