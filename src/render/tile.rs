//! What rendering a bucket gives back: its rectangle, its pixels and its
//! ray counters (the farm stores these; `Film` assembles them).
use serde::Serialize;

/// A bucket: pixels `x0..x0+width`, `y0..y0+height`, row 0 at the top.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct BucketRect {
    pub x0: u32,
    pub y0: u32,
    pub width: u32,
    pub height: u32,
}

impl BucketRect {
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// Counters for one bucket.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct BucketStats {
    /// All rays traced: camera, shadow, reflection, refraction, glossy, AO.
    pub rays: u64,
    /// Camera rays only.
    pub eye_rays: u64,
    /// Shadow (occlusion) rays only.
    pub shadow_rays: u64,
}

impl std::ops::AddAssign for BucketStats {
    fn add_assign(&mut self, o: BucketStats) {
        self.rays += o.rays;
        self.eye_rays += o.eye_rays;
        self.shadow_rays += o.shadow_rays;
    }
}

/// A rendered bucket: linear, premultiplied RGBA.
#[derive(Clone, Debug)]
pub struct Tile {
    pub rect: BucketRect,
    pub pixels: Vec<[f32; 4]>,
    pub stats: BucketStats,
}
