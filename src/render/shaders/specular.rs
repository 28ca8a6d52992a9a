//! Mirror, glass, shiny, Ward and uber: the shaders that trace reflection,
//! refraction or glossy rays (Schlick-Fresnel weights as in Sunflow).
use crate::render::math::{Ray, Rgb};
use crate::render::state::ShadingState;
use crate::render::trace::Ctx;
use glam::Vec3;
use std::f32::consts::PI;

/// Schlick's approximation: F0 + (1 − F0)(1 − cos)⁵.
#[inline]
fn schlick(f0: Rgb, cos_nd: f32) -> Rgb {
    let c = 1.0 - cos_nd;
    let c5 = c * c * c * c * c;
    (Vec3::ONE - f0) * c5 + f0
}

pub fn mirror(color: Rgb, st: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
    if !st.include_specular {
        return Vec3::ZERO;
    }
    st.faceforward();
    let refl = Ray::new(st.p, st.reflect_dir());
    schlick(color, st.cos_nd) * ctx.trace_reflection(st, refl, 0)
}

pub fn shiny(diffuse: Rgb, shiny: f32, st: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
    st.faceforward();
    st.init_light_samples(ctx);
    let lr = st.diffuse(ctx, diffuse);
    if !st.include_specular {
        return lr;
    }
    let refl = Ray::new(st.p, st.reflect_dir());
    lr + schlick(diffuse * shiny, st.cos_nd) * ctx.trace_reflection(st, refl, 0)
}

pub fn uber(
    diffuse: Rgb,
    spec: Rgb,
    glossyness: f32,
    samples: u32,
    st: &mut ShadingState,
    ctx: &mut Ctx,
) -> Rgb {
    st.faceforward();
    st.init_light_samples(ctx);
    let lr = st.diffuse(ctx, diffuse);
    if !st.include_specular {
        return lr;
    }
    if glossyness == 0.0 {
        let refl = Ray::new(st.p, st.reflect_dir());
        lr + schlick(spec, st.cos_nd) * ctx.trace_reflection(st, refl, 0)
    } else {
        lr + st.specular_phong(ctx, spec, 2.0 / glossyness, samples)
    }
}

pub fn glass(
    eta: f32,
    color: Rgb,
    abs_dist: f32,
    abs_color: Rgb,
    st: &mut ShadingState,
    ctx: &mut Ctx,
) -> Rgb {
    if !st.include_specular {
        return Vec3::ZERO;
    }
    st.faceforward();
    let neta = if st.behind { eta } else { 1.0 / eta };
    let cos = st.cos_nd;
    let refl_dir = st.reflect_dir();
    let arg = 1.0 - neta * neta * (1.0 - cos * cos);
    let tir = arg < 0.0;
    let refr_dir = if tir {
        Vec3::ZERO
    } else {
        let nk = neta * cos - arg.sqrt();
        st.ray.d * neta + st.n * nk
    };
    // Fresnel (unpolarised dielectric) with Sunflow's use of eta on both sides.
    let c1 = st.n.dot(refl_dir);
    let c2 = -st.n.dot(refr_dir);
    let p_para = (c1 - eta * c2) / (c1 + eta * c2);
    let p_perp = (eta * c1 - c2) / (eta * c1 + c2);
    let kr = 0.5 * (p_para * p_para + p_perp * p_perp);
    let kt = 1.0 - kr;
    let mut absorption = None;
    if st.behind && abs_dist > 0.0 {
        // Leaving the object: attenuate by the distance travelled inside.
        let a = ((Vec3::ONE - abs_color) * (-st.ray.tmax / abs_dist)).exp();
        if a == Vec3::ZERO {
            return Vec3::ZERO;
        }
        absorption = Some(a);
    }
    let mut ret = Vec3::ZERO;
    if !tir {
        let r = Ray::new(st.refraction_origin(), refr_dir);
        ret += ctx.trace_refraction(st, r, 0) * kt;
    }
    // Inside the object, reflection is traced only on total internal reflection.
    if !st.behind || tir {
        let r = Ray::new(st.p, refl_dir);
        ret += ctx.trace_reflection(st, r, 0) * kr;
    }
    ret *= color;
    match absorption {
        Some(a) => ret * a,
        None => ret,
    }
}

pub fn ward(
    diffuse: Rgb,
    rho_s: Rgb,
    ax: f32,
    ay: f32,
    samples: u32,
    st: &mut ShadingState,
    ctx: &mut Ctx,
) -> Rgb {
    st.faceforward();
    st.init_light_samples(ctx);
    let mut lr = Vec3::ZERO;
    if st.include_specular {
        let onb = st.basis;
        let inc = -st.ray.d;
        for s in &ctx.samples[st.samples.0..st.samples.1] {
            let cos_nl = s.dir.dot(st.n);
            let fr = ward_brdf(inc, s.dir, &onb, ax, ay);
            lr += s.specular * (cos_nl * fr);
        }
        if samples > 0 {
            let n = if st.depth() == 0 { samples } else { 1 };
            let ratio = ay / ax;
            for i in 0..n {
                if ctx.interrupted() {
                    break;
                }
                let r1 = st.random(i, 0, n);
                let r2 = st.random(i, 1, n);
                let quarter =
                    |v: f64| (ratio as f64 * (std::f64::consts::FRAC_PI_2 * v).tan()).atan();
                let phi = if r1 < 0.25 {
                    quarter(4.0 * r1)
                } else if r1 < 0.5 {
                    std::f64::consts::PI - quarter(1.0 - 4.0 * (0.5 - r1))
                } else if r1 < 0.75 {
                    quarter(4.0 * (r1 - 0.5)) + std::f64::consts::PI
                } else {
                    2.0 * std::f64::consts::PI - quarter(1.0 - 4.0 * (1.0 - r1))
                } as f32;
                let (sin_p, cos_p) = phi.sin_cos();
                let denom = cos_p * cos_p / (ax * ax) + sin_p * sin_p / (ay * ay);
                let theta = ((-(1.0 - r2).ln() / denom as f64).sqrt()).atan() as f32;
                let (sin_t, cos_t) = theta.sin_cos();
                let h = onb.to_world(Vec3::new(sin_t * cos_p, sin_t * sin_p, cos_t));
                let ih = h.dot(inc);
                let o = h * (2.0 * ih) - inc;
                let no = o.dot(onb.w);
                let ni = inc.dot(onb.w);
                let w = ih * cos_t * cos_t * cos_t * (no / ni).abs().sqrt();
                let r = Ray::new(st.p, o);
                lr += ctx.trace_glossy(st, r, i) * (w / n as f32);
            }
        }
        lr *= rho_s;
    }
    lr + st.diffuse(ctx, diffuse)
}

fn ward_brdf(i: Vec3, o: Vec3, basis: &crate::render::math::Onb, ax: f32, ay: f32) -> f32 {
    let mut fr = 4.0 * PI * ax * ay;
    let p = i.dot(basis.w) * o.dot(basis.w);
    if p > 0.0 {
        fr *= p.sqrt();
    } else {
        fr = 0.0;
    }
    let h = basis.to_local(i + o);
    let hx = (h.x / ax) * (h.x / ax);
    let hy = (h.y / ay) * (h.y / ay);
    let hn = h.z * h.z;
    if fr > 0.0 {
        (-(hx + hy) / hn).exp() / fr
    } else {
        0.0
    }
}
