//! The built scene as buckets read it, immutable while rendering: the world
//! (shapes, instances, BVHs), camera, lights, shaders, modifiers, trace
//! depths and the anti-aliasing plan. `build` makes it from the scene
//! description; the runtime methods live beside the code that uses them
//! (`trace`: shader dispatch, `state`: modifiers and the background,
//! `lights`: sky and Cornell box radiance).
use super::camera::Camera;
use super::geometry::World;
use super::lights::Light;
use super::sampler;
use super::shaders::Shader;
use super::textures::Texture;
use std::sync::Arc;

pub enum Modifier {
    Bump {
        tex: Arc<Texture>,
        scale: f32,
    },
    NormalMap {
        tex: Arc<Texture>,
    },
    Perlin {
        function: i32,
        size: f32,
        scale: f32,
    },
}

pub struct Depths {
    pub diffuse: u32,
    pub reflection: u32,
    pub refraction: u32,
}

/// Everything a bucket needs, immutable while rendering.
pub struct RenderData {
    pub width: u32,
    pub height: u32,
    pub world: World,
    pub camera: Camera,
    pub lights: Vec<Light>,
    pub shaders: Vec<Shader>,
    pub modifiers: Vec<Modifier>,
    pub depths: Depths,
    pub override_shader: Option<u32>,
    pub aa: AaPlan,
    pub warnings: Vec<String>,
    /// Some shader lets shadow rays through (slow shadow path needed).
    pub has_transparency: bool,
    /// GI engine, photon maps, irradiance cache (see `gi`).
    pub gi: super::gi::Gi,
}

impl RenderData {
    pub fn triangle_count(&self) -> u64 {
        self.world.triangle_count()
    }
}

/// The anti-aliasing plan derived from `aa min max`, `samples`, `contrast`,
/// `jitter` and the filter.
#[derive(Clone, Debug)]
pub struct AaPlan {
    pub sub_pixel_size: i32,
    pub min_step: i32,
    pub max_step: i32,
    /// Filter border in sub-pixels.
    pub fs: i32,
    /// Half the filter width, pixels.
    pub fhs: f32,
    pub thresh: f32,
    pub samples: u32,
    pub jitter: bool,
    pub sigma_order: u32,
    pub filter: super::filter::Filter,
    /// `image { sampler }`; `fast`, `ipr` and `multipass` skip the grid (see `simple`).
    pub sampler: crate::scene::Sampler,
}

impl AaPlan {
    pub fn new(
        aa_min: i32,
        aa_max: i32,
        samples: u32,
        contrast: f32,
        jitter: bool,
        filter: super::filter::Filter,
    ) -> AaPlan {
        let sub_pixel_size = if aa_max > 0 { 1 << aa_max } else { 1 };
        let min_step = if aa_max >= 0 { 1 } else { 1 << (-aa_max) };
        // Quirk kept from Sunflow (`BucketRenderer.renderBucket`): for 0 < min < max the first pass
        // steps 2^min sub-pixels, not 2^(max−min).
        let max_step = if aa_min == aa_max {
            min_step
        } else if aa_min > 0 {
            1 << aa_min
        } else {
            sub_pixel_size << (-aa_min)
        };
        let size = filter.size();
        let fs = ((sub_pixel_size as f32) * (size * 0.5 - 0.5))
            .ceil()
            .max(0.0) as i32;
        AaPlan {
            sub_pixel_size,
            min_step,
            max_step,
            fs,
            fhs: size * 0.5,
            thresh: contrast * 2f32.powi(aa_min),
            samples: samples.max(1),
            jitter: jitter && aa_max > 0,
            sigma_order: sampler::sigma_order(aa_max),
            filter,
            sampler: crate::scene::Sampler::Bucket,
        }
    }
}
