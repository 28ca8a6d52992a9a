//! `gi { type irr-cache samples N tolerance T spacing MIN MAX [global ...] }`:
//! Ward's irradiance caching with final gathering. A cache record holds the
//! irradiance gathered by N cosine rays at a point and the harmonic mean
//! distance of what the rays hit; it is reused nearby while Ward's error
//! estimate stays under `tolerance` (Sunflow's octree and weights). The
//! gather rays are shaded by the surfaces' own shaders, or, with a global
//! photon map, answered by the map.
//!
//! Determinism. Sunflow fills one cache from all render threads, so which
//! records exist depends on bucket timing. Here the cache is filled before
//! any bucket renders, by a prepass over the image: pixel centres on grids
//! of spacing 32, 16, … 1 pixels, coarse to fine. The points of one step are
//! shaded in parallel, each seeing only the records of earlier steps (plus
//! its own), and the new records are then added in pixel order, so the
//! cache is the same on every run and machine. Buckets read this cache and
//! keep the records they still have to create (sub-pixel samples, rare
//! misses) in a cache of their own that is dropped with the bucket: a
//! bucket's pixels depend on nothing but the scene and the bucket, and since
//! the shared cache covers nearly every lookup, neighbouring buckets agree.
use super::emit::{self, StoreKind};
use super::grid_map::GridMap;
use super::photon_map::GlobalKdMap;
use super::{cosine_dir, final_gather, scene_bounds, shade_own};
use crate::render::data::RenderData;
use crate::render::math::{Ray, Rgb};
use crate::render::sampler;
use crate::render::state::ShadingState;
use crate::render::trace::Ctx;
use crate::render::{Interrupted, RenderControl};
use crate::scene::{GlobalPhotonMap, PhotonMapKind};
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;

const NONE: u32 = u32::MAX;

#[derive(Clone, Copy)]
struct Params {
    tolerance: f32,
    min_spacing: f32,
    max_spacing: f32,
}

#[derive(Clone, Copy)]
struct Record {
    p: Vec3,
    n: Vec3,
    /// Harmonic mean hit distance as gathered (before clamping).
    r: f32,
    inv_r0: f32,
    irr: Rgb,
    next: u32,
}

struct Node {
    center: Vec3,
    side: f32,
    children: [u32; 8],
    first: u32,
}

/// Sunflow's irradiance-cache octree: records live in the node whose side is
/// just under four times their validity radius.
pub struct Octree {
    nodes: Vec<Node>,
    records: Vec<Record>,
}

impl Octree {
    fn new(center: Vec3, side: f32) -> Octree {
        Octree {
            nodes: vec![Node {
                center,
                side,
                children: [NONE; 8],
                first: NONE,
            }],
            records: Vec::new(),
        }
    }

    pub fn len(&self) -> usize {
        self.records.len()
    }

    fn insert(&mut self, p: Vec3, n: Vec3, r: f32, irr: Rgb, k: &Params) {
        let r0 = (r * k.tolerance).clamp(k.min_spacing, k.max_spacing) / k.tolerance;
        let mut node = 0usize;
        let root = &self.nodes[0];
        if ((p - root.center).abs().cmplt(Vec3::splat(0.5 * root.side))).all() {
            while self.nodes[node].side >= 4.0 * r0 * k.tolerance {
                let nd = &self.nodes[node];
                let c = nd.center;
                let i = (p.x > c.x) as usize
                    | ((p.y > c.y) as usize) << 1
                    | ((p.z > c.z) as usize) << 2;
                if nd.children[i] == NONE {
                    let q = 0.25 * nd.side;
                    let off = Vec3::new(
                        if i & 1 == 0 { -q } else { q },
                        if i & 2 == 0 { -q } else { q },
                        if i & 4 == 0 { -q } else { q },
                    );
                    let child = Node {
                        center: c + off,
                        side: 0.5 * nd.side,
                        children: [NONE; 8],
                        first: NONE,
                    };
                    self.nodes.push(child);
                    let id = self.nodes.len() as u32 - 1;
                    self.nodes[node].children[i] = id;
                }
                node = self.nodes[node].children[i] as usize;
            }
        }
        self.records.push(Record {
            p,
            n: n.normalize(),
            r,
            inv_r0: 1.0 / r0,
            irr,
            next: self.nodes[node].first,
        });
        self.nodes[node].first = self.records.len() as u32 - 1;
    }

    /// Add Ward-weighted irradiance of the records valid at (p, n).
    fn find(&self, p: Vec3, n: Vec3, k: &Params, acc: &mut (Rgb, f32)) {
        self.find_in(0, p, n, k, acc);
    }

    fn find_in(&self, node: usize, p: Vec3, n: Vec3, k: &Params, acc: &mut (Rgb, f32)) {
        let nd = &self.nodes[node];
        let tol2 = k.tolerance * k.tolerance;
        let mut r = nd.first;
        while r != NONE {
            let s = &self.records[r as usize];
            let a = 1.0 - n.dot(s.n);
            let d2 = p.distance_squared(s.p);
            if a <= tol2 && d2 <= k.max_spacing * k.max_spacing {
                let e = d2.sqrt() * s.inv_r0 + a.max(0.0).sqrt();
                if e < k.tolerance || d2 < k.min_spacing * k.min_spacing {
                    let w = (1.0 / e).min(1e10);
                    acc.0 += s.irr * w;
                    acc.1 += w;
                }
            }
            r = s.next;
        }
        let half = 0.5 * nd.side;
        for &c in &nd.children {
            if c != NONE {
                let cc = self.nodes[c as usize].center;
                if ((cc - p).abs().cmple(Vec3::splat(half))).all() {
                    self.find_in(c as usize, p, n, k, acc);
                }
            }
        }
    }
}

enum GlobalMap {
    Kd(GlobalKdMap),
    Grid(GridMap),
}

pub struct IrrCache {
    samples: u32,
    params: Params,
    root: (Vec3, f32),
    global: Option<GlobalMap>,
    cache: Octree,
}

impl IrrCache {
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        rd: &RenderData,
        samples: u32,
        tolerance: f32,
        min_spacing: f32,
        max_spacing: f32,
        global: Option<&GlobalPhotonMap>,
        shader_override: Option<u32>,
        warnings: &mut Vec<String>,
        control: &RenderControl,
    ) -> Result<IrrCache, Interrupted> {
        let (lo, hi) = scene_bounds(rd);
        let center = (lo + hi) * 0.5;
        let side = 1.0001 * (hi - lo).max_element();
        let global = match global {
            None => None,
            Some(g) => {
                match emit::trace(rd, StoreKind::Global, g.emit, 0, shader_override, control) {
                    Ok(hits) => Some(match g.map {
                        PhotonMapKind::Kd => {
                            GlobalMap::Kd(GlobalKdMap::new(hits, g.gather, g.radius, control)?)
                        }
                        PhotonMapKind::Grid => GlobalMap::Grid(GridMap::new(
                            &hits,
                            (lo, hi),
                            g.gather,
                            g.radius,
                            control,
                        )?),
                    }),
                    Err(emit::EmitError::Interrupted(e)) => return Err(e),
                    Err(e) => {
                        warnings.push(format!(
                        "irr-cache global photon map: {e}; secondary bounces are path traced instead"
                    ));
                        None
                    }
                }
            }
        };
        Ok(IrrCache {
            samples,
            params: Params {
                tolerance,
                min_spacing: min_spacing.max(0.001),
                max_spacing: max_spacing.max(0.001),
            },
            root: (center, side),
            global,
            cache: Octree::new(center, side),
        })
    }

    /// Records in the shared cache; photons in the global map.
    pub fn counts(&self) -> (usize, Option<usize>) {
        let g = self.global.as_ref().map(|g| match g {
            GlobalMap::Kd(m) => m.len(),
            GlobalMap::Grid(m) => m.len(),
        });
        (self.cache.len(), g)
    }

    /// Radiance leaving a final-gather hit: the global photon map's
    /// estimate, or the surface's own shader.
    pub fn global_radiance(&self, g: &mut ShadingState, ctx: &mut Ctx) -> Rgb {
        match &self.global {
            Some(GlobalMap::Kd(m)) => m.radiance(g.p, g.n),
            Some(GlobalMap::Grid(m)) => m.radiance(g.p, g.n),
            None => shade_own(g, ctx),
        }
    }

    pub fn irradiance(&self, st: &ShadingState, ctx: &mut Ctx) -> Rgb {
        if self.samples == 0 {
            return Vec3::ZERO;
        }
        if st.diffuse_depth > 0 {
            // Sunflow traces one more gather ray here but never prepares the
            // hit's shading state, so the hit has no shader (or, with a
            // global map, no point) and contributes black: irr-cache
            // renders have exactly one diffuse bounce beyond the cache.
            return Vec3::ZERO;
        }
        let k = self.params;
        if k.tolerance > 0.0 {
            let mut acc = (Vec3::ZERO, 0.0);
            ctx.gi
                .cache_base
                .unwrap_or(&self.cache)
                .find(st.p, st.n, &k, &mut acc);
            if let Some(o) = &ctx.gi.overlay {
                o.find(st.p, st.n, &k, &mut acc);
            }
            if acc.1 > 0.0 {
                return acc.0 / acc.1;
            }
        }
        let mut irr = Vec3::ZERO;
        let mut inv_r = 0.0;
        for i in 0..self.samples {
            if ctx.interrupted() {
                // A partial gather must not become a record.
                return Vec3::ZERO;
            }
            let (w, _) = cosine_dir(st, i, self.samples);
            if let Some(mut g) = final_gather(st, ctx, Ray::new(st.p, w), i) {
                inv_r += 1.0 / g.ray.tmax;
                irr += self.global_radiance(&mut g, ctx);
            }
        }
        irr *= PI / self.samples as f32;
        if k.tolerance > 0.0 {
            let r = self.samples as f32 / inv_r;
            let (c, s) = self.root;
            ctx.gi
                .overlay
                .get_or_insert_with(|| Octree::new(c, s))
                .insert(st.p, st.n, r, irr, &k);
        }
        irr
    }

    /// Fill the shared cache (see the module comment). Runs after the rest
    /// of the GI data is in `rd`.
    pub fn prepass(&self, rd: &RenderData, control: &RenderControl) -> Result<Octree, Interrupted> {
        let mut tree = Octree::new(self.root.0, self.root.1);
        if self.samples == 0 || self.params.tolerance <= 0.0 {
            return Ok(tree);
        }
        let (w, h) = (rd.width as i32, rd.height as i32);
        let k = self.params;
        let mut step = 32;
        let mut first = true;
        while step >= 1 {
            let classes: &[(i32, i32)] = if first {
                &[(0, 0)]
            } else {
                &[(1, 0), (0, 1), (1, 1)]
            };
            for &(ox, oy) in classes {
                let (gx, gy) = if first {
                    (step, step)
                } else {
                    (2 * step, 2 * step)
                };
                let mut pts = Vec::new();
                let mut y = oy * step;
                while y < h {
                    let mut x = ox * step;
                    while x < w {
                        pts.push((x, y));
                        x += gx;
                    }
                    y += gy;
                }
                let base = &tree;
                let found: Result<Vec<Vec<Record>>, Interrupted> = pts
                    .par_chunks(32)
                    .with_max_len(1)
                    .map_init(
                        || {
                            let mut ctx = Ctx::with_control(rd, control);
                            ctx.gi.prepass = true;
                            ctx.gi.cache_base = Some(base);
                            ctx
                        },
                        |ctx, chunk| {
                            ctx.check_now()?;
                            let mut recs = Vec::new();
                            for &(x, y) in chunk {
                                ctx.gi.overlay = None;
                                let sp = sampler::subpixel_sample(x, y, rd.aa.sigma_order, false);
                                let cs = sampler::camera_sample(sp.instance, 0, 1);
                                ctx.eye(
                                    x as f32 + 0.5,
                                    h as f32 - (y as f32 + 0.5),
                                    (cs.lens_u, cs.lens_v),
                                    cs.time,
                                    sp.instance,
                                );
                                if let Some(o) = ctx.gi.overlay.take() {
                                    recs.extend(o.records);
                                }
                            }
                            // Records shaded after a stop are partial.
                            ctx.result()?;
                            Ok(recs)
                        },
                    )
                    .collect();
                for r in found?.into_iter().flatten() {
                    tree.insert(r.p, r.n, r.r, r.irr, &k);
                }
            }
            step /= 2;
            first = false;
        }
        Ok(tree)
    }

    pub fn set_cache(&mut self, cache: Octree) {
        self.cache = cache;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const K: Params = Params {
        tolerance: 0.1,
        min_spacing: 0.05,
        max_spacing: 5.0,
    };

    fn lookup(t: &Octree, p: Vec3, n: Vec3) -> Option<Rgb> {
        let mut acc = (Vec3::ZERO, 0.0);
        t.find(p, n, &K, &mut acc);
        (acc.1 > 0.0).then(|| acc.0 / acc.1)
    }

    #[test]
    fn records_are_reused_within_ward_error_only() {
        let mut t = Octree::new(Vec3::ZERO, 100.0);
        // Harmonic distance 10: valid out to tolerance·10 = 1 unit.
        t.insert(Vec3::ZERO, Vec3::Z, 10.0, Vec3::ONE, &K);
        t.insert(
            Vec3::new(0.5, 0.0, 0.0),
            Vec3::Z,
            10.0,
            Vec3::splat(3.0),
            &K,
        );
        assert_eq!(
            lookup(&t, Vec3::new(0.0, 0.0, 0.0), Vec3::Z).unwrap().x,
            1.0
        );
        let mid = lookup(&t, Vec3::new(0.25, 0.0, 0.0), Vec3::Z).unwrap();
        assert!((mid.x - 2.0).abs() < 1e-4, "{mid}");
        assert!(lookup(&t, Vec3::new(3.0, 0.0, 0.0), Vec3::Z).is_none());
        // A normal a few degrees off fails the 1 − n·nᵢ ≤ tolerance² test.
        let tilted = Vec3::new(0.2, 0.0, 1.0).normalize();
        assert!(lookup(&t, Vec3::new(0.1, 0.0, 0.0), tilted).is_none());
        // Within the minimum spacing a record is always taken.
        t.insert(Vec3::new(20.0, 0.0, 0.0), Vec3::Z, 0.01, Vec3::ONE, &K);
        assert!(lookup(&t, Vec3::new(20.04, 0.0, 0.0), Vec3::Z).is_some());
        assert!(lookup(&t, Vec3::new(20.2, 0.0, 0.0), Vec3::Z).is_none());
    }
}
