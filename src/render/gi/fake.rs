//! `gi { type fake up V sky C ground C }`: a constant ambient term blended
//! between sky and ground by the normal's angle to `up`.
use crate::render::math::Rgb;
use crate::render::state::ShadingState;
use glam::Vec3;

pub struct FakeGi {
    pub up: Vec3,
    /// Both already multiplied by π (irradiance of a uniform radiance).
    pub sky: Rgb,
    pub ground: Rgb,
}

impl FakeGi {
    pub fn new(up: Vec3, sky: Rgb, ground: Rgb) -> FakeGi {
        FakeGi {
            up: up.normalize_or_zero(),
            sky: sky * std::f32::consts::PI,
            ground: ground * std::f32::consts::PI,
        }
    }

    /// Sunflow's blend: half the sine of the angle to `up` toward the other
    /// colour, so a horizontal surface gets the mean of sky and ground.
    pub fn irradiance(&self, st: &ShadingState) -> Rgb {
        let c = self.up.dot(st.n);
        let s2 = 1.0 - c * c;
        let t = if s2 > 0.0 { s2.sqrt() * 0.5 } else { 0.0 };
        if c > 0.0 {
            self.sky.lerp(self.ground, t)
        } else {
            self.ground.lerp(self.sky, t)
        }
    }
}
