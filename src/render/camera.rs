//! Cameras: pinhole, thin lens, fisheye, spherical, as Sunflow's lenses map a
//! y-up raster position to a camera-space ray, then camera-to-world.
use super::math::Ray;
use crate::scene::{CameraDesc, Lens, Transform};
use glam::{Mat4, Vec3};
use std::f64::consts::PI;

pub struct Camera {
    lens: LensModel,
    transform: Transform,
    shutter: (f32, f32),
    c2w: Mat4,
    /// World-to-camera of the first transform step (wireframe shader).
    pub w2c: Mat4,
}

enum LensModel {
    Pinhole {
        au: f32,
        av: f32,
        shift_x: f32,
        shift_y: f32,
    },
    Thinlens {
        au: f32,
        av: f32,
        shift_x: f32,
        shift_y: f32,
        focus: f32,
        radius: f32,
        sides: u32,
        rotation: f32,
    },
    Fisheye,
    Spherical,
}

impl Camera {
    pub fn new(desc: &CameraDesc) -> Camera {
        let lens = match desc.lens {
            Lens::Pinhole { fov, aspect, shift } => {
                let au = (fov.to_radians() * 0.5).tan();
                LensModel::Pinhole {
                    au,
                    av: au / aspect,
                    shift_x: shift.x,
                    shift_y: shift.y,
                }
            }
            Lens::Thinlens {
                fov,
                aspect,
                shift,
                focus_distance,
                lens_radius,
                lens_sides,
                lens_rotation,
            } => {
                let au = (fov.to_radians() * 0.5).tan() * focus_distance;
                LensModel::Thinlens {
                    au,
                    av: au / aspect,
                    shift_x: shift.x,
                    shift_y: shift.y,
                    focus: focus_distance,
                    radius: lens_radius,
                    sides: lens_sides,
                    rotation: lens_rotation.to_radians(),
                }
            }
            Lens::Fisheye => LensModel::Fisheye,
            Lens::Spherical => LensModel::Spherical,
        };
        let c2w = desc.transform.first();
        Camera {
            lens,
            transform: desc.transform.clone(),
            shutter: desc.shutter,
            c2w,
            w2c: c2w.inverse(),
        }
    }

    /// Scene time for a QMC time sample: a tent warp between shutter open
    /// and close (Sunflow's "shutter efficiency"); open when they coincide.
    pub fn time(&self, s: f32) -> f32 {
        let (open, close) = self.shutter;
        if open >= close {
            return open;
        }
        // Tent distribution over [0, 1].
        let t = if s < 0.5 {
            -1.0 + (2.0 * s).sqrt()
        } else {
            1.0 - (2.0 - 2.0 * s).sqrt()
        };
        let t = t * 0.5 + 0.5;
        open + (close - open) * t
    }

    /// Ray through y-up raster position (x, y) of a w × h image; `None`
    /// where the lens produces no ray (outside the fisheye circle).
    ///
    /// Quirk kept from Sunflow (`PinholeLens` / `ThinLens`): pinhole and thin lens divide by
    /// (W−1) and (H−1) while the bucket renderer samples pixel centres, so
    /// the frustum sits half a pixel toward +x/+y. Fisheye and spherical
    /// divide by W and H.
    #[allow(clippy::too_many_arguments)]
    pub fn ray(
        &self,
        x: f32,
        y: f32,
        w: u32,
        h: u32,
        lens_u: f64,
        lens_v: f64,
        time: f32,
    ) -> Option<Ray> {
        let (wf, hf) = (w as f32, h as f32);
        let (o, d) = match self.lens {
            LensModel::Pinhole {
                au,
                av,
                shift_x,
                shift_y,
            } => {
                let (du, dv) = pinhole_plane((au, av), (shift_x, shift_y), x, y, wf, hf);
                (Vec3::ZERO, Vec3::new(du, dv, -1.0))
            }
            LensModel::Thinlens {
                au,
                av,
                shift_x,
                shift_y,
                focus,
                radius,
                sides,
                rotation,
            } => {
                let du = shift_x * focus - au + (2.0 * au * x) / (wf - 1.0);
                let dv = shift_y * focus - av + (2.0 * av * y) / (hf - 1.0);
                let (ex, ey) = if sides < 3 {
                    concentric_disk(lens_u, lens_v, radius)
                } else {
                    polygon_lens(lens_u, lens_v, sides, rotation, radius)
                };
                let e = Vec3::new(ex, ey, 0.0);
                (e, Vec3::new(du, dv, -focus) - e)
            }
            LensModel::Fisheye => {
                let cx = 2.0 * x / wf - 1.0;
                let cy = 2.0 * y / hf - 1.0;
                let r2 = cx * cx + cy * cy;
                if r2 > 1.0 {
                    return None;
                }
                (Vec3::ZERO, Vec3::new(cx, cy, -(1.0 - r2).sqrt()))
            }
            LensModel::Spherical => {
                let theta = 2.0 * PI * x as f64 / w as f64 + PI / 2.0;
                let phi = PI * (h as f64 - 1.0 - y as f64) / h as f64;
                (
                    Vec3::ZERO,
                    Vec3::new(
                        (theta.cos() * phi.sin()) as f32,
                        phi.cos() as f32,
                        (theta.sin() * phi.sin()) as f32,
                    ),
                )
            }
        };
        let m = if self.transform.is_motion() {
            self.transform.at(time)
        } else {
            self.c2w
        };
        let o = m.transform_point3(o);
        let d = m.transform_vector3(d).normalize();
        Some(Ray::new(o, d))
    }
}

impl Camera {
    /// The eye of a static pinhole camera (`None` for other lenses and
    /// moving cameras), where every camera ray starts.
    pub fn pinhole_eye(&self) -> Option<Vec3> {
        let is_pinhole = matches!(self.lens, LensModel::Pinhole { .. });
        (is_pinhole && !self.transform.is_motion()).then(|| self.c2w.transform_point3(Vec3::ZERO))
    }

    /// For a static pinhole camera: the eye and the four corners, at depth
    /// `far` along the view axis, of the cone of camera rays through the
    /// raster rectangle [x0, x1] × [y0, y1] (as [`Camera::ray`] maps it).
    pub fn pinhole_cone(
        &self,
        (x0, y0, x1, y1): (f32, f32, f32, f32),
        w: u32,
        h: u32,
        far: f32,
    ) -> Option<(Vec3, [Vec3; 4])> {
        let eye = self.pinhole_eye()?;
        let LensModel::Pinhole {
            au,
            av,
            shift_x,
            shift_y,
        } = self.lens
        else {
            return None;
        };
        let (wf, hf) = (w as f32, h as f32);
        let corner = |x: f32, y: f32| {
            let (du, dv) = pinhole_plane((au, av), (shift_x, shift_y), x, y, wf, hf);
            self.c2w.transform_point3(Vec3::new(du, dv, -1.0) * far)
        };
        Some((
            eye,
            [
                corner(x0, y0),
                corner(x1, y0),
                corner(x1, y1),
                corner(x0, y1),
            ],
        ))
    }
}

/// Where the pinhole ray through raster (x, y) of a wf × hf image crosses
/// the image plane at depth 1 (camera space); [`Camera::ray`] and
/// [`Camera::pinhole_cone`] share it so that cones hold their rays.
#[inline]
fn pinhole_plane(
    (au, av): (f32, f32),
    (sx, sy): (f32, f32),
    x: f32,
    y: f32,
    wf: f32,
    hf: f32,
) -> (f32, f32) {
    (
        sx - au + (2.0 * au * x) / (wf - 1.0),
        sy - av + (2.0 * av * y) / (hf - 1.0),
    )
}

fn concentric_disk(lx: f64, ly: f64, radius: f32) -> (f32, f32) {
    let r1 = 2.0 * lx - 1.0;
    let r2 = 2.0 * ly - 1.0;
    let (r, angle) = if r1 > -r2 {
        if r1 > r2 {
            (r1, 0.25 * PI * r2 / r1)
        } else {
            (r2, 0.25 * PI * (2.0 - r1 / r2))
        }
    } else if r1 < r2 {
        (-r1, 0.25 * PI * (4.0 + r2 / r1))
    } else {
        (
            -r2,
            if r2 != 0.0 {
                0.25 * PI * (6.0 - r1 / r2)
            } else {
                0.0
            },
        )
    };
    let r = r * radius as f64;
    ((angle.cos() * r) as f32, (angle.sin() * r) as f32)
}

fn polygon_lens(lx: f64, ly: f64, sides: u32, rotation: f32, radius: f32) -> (f32, f32) {
    let ly = ly * sides as f64;
    let side = ly.floor();
    let offs = (ly - side) as f32;
    let dist = (lx as f32).sqrt();
    let n = sides as f64;
    let a0 = side * PI * 2.0 / n + rotation as f64;
    let a1 = (side + 1.0) * PI * 2.0 / n + rotation as f64;
    let ex = (a0.cos() as f32 * (1.0 - offs) + a1.cos() as f32 * offs) * dist;
    let ey = (a0.sin() as f32 * (1.0 - offs) + a1.sin() as f32 * offs) * dist;
    (ex * radius, ey * radius)
}
