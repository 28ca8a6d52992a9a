//! The kd-tree photon maps: caustics (`photons { caustics N kd gather radius }`)
//! and the global kd map of `irr-cache ... global N kd gather radius`.
use super::emit::PhotonHit;
use super::kd::{KdTree, Located, Nearest};
use crate::render::control::Ticker;
use crate::render::math::Rgb;
use crate::render::state::{LightSample, ShadingState};
use crate::render::trace::Ctx;
use crate::render::{Interrupted, RenderControl};
use glam::Vec3;
use rayon::prelude::*;
use std::f32::consts::PI;

impl Located for PhotonHit {
    fn pos(&self) -> Vec3 {
        self.p
    }
}

/// Sunflow caps the gather radius at 1.4·√(max photon power · gather count).
fn capped_radius(radius: f32, hits: &[PhotonHit], gather: u32) -> f32 {
    let max_power = hits
        .iter()
        .map(|h| h.power.max_element())
        .fold(0.0f32, f32::max);
    radius.min(1.4 * (max_power * gather as f32).sqrt())
}

/// The caustic photon map, queried at every shading point that gathers
/// light samples: each nearby photon becomes a light sample, weighted by a
/// cone filter.
pub struct CausticMap {
    tree: KdTree<PhotonHit>,
    gather: usize,
    radius: f32,
    filter: f32,
}

impl CausticMap {
    pub fn new(
        hits: Vec<PhotonHit>,
        gather: u32,
        radius: f32,
        filter: f32,
        control: &RenderControl,
    ) -> Result<CausticMap, Interrupted> {
        let radius = capped_radius(radius, &hits, gather);
        Ok(CausticMap {
            tree: KdTree::build(hits, control)?,
            gather: gather as usize,
            radius,
            filter,
        })
    }

    pub fn len(&self) -> usize {
        self.tree.len()
    }

    /// Push one light sample per photon near `st` that arrives from above
    /// the surface and lies near its plane (Sunflow needs at least 8
    /// photons for an estimate).
    pub fn add_samples(&self, st: &ShadingState, ctx: &mut Ctx) {
        if self.tree.is_empty() {
            return;
        }
        let mut np = std::mem::take(&mut ctx.gi.nearest);
        self.tree
            .locate(st.p, self.gather, self.radius * self.radius, &mut np);
        if np.found.len() >= 8 {
            let r2 = np.d2max;
            let inv_area = 1.0 / (PI * r2);
            // Sunflow compares a distance with 5% of the squared radius.
            let max_ndist = r2 * 0.05;
            let f2r2 = 1.0 / (self.filter * self.filter * r2);
            let f_inv = 1.0 / (1.0 - 2.0 / (3.0 * self.filter));
            for &(d2, i) in &np.found {
                let ph = self.tree.node(i);
                let cos = -ph.dir.dot(st.n);
                if cos > 0.001 {
                    let pcos = (ph.p - st.p).dot(st.n);
                    if pcos < max_ndist && pcos > -max_ndist {
                        let w = (1.0 - (d2 * f2r2).sqrt()) * f_inv;
                        ctx.samples.push(LightSample {
                            dir: -ph.dir,
                            diffuse: ph.power * (inv_area / cos * w),
                            specular: Vec3::ZERO,
                        });
                    }
                }
            }
        }
        ctx.gi.nearest = np;
    }
}

/// A photon of the global kd map after the radiance pass.
struct RadiancePhoton {
    p: Vec3,
    n: Vec3,
    radiance: Rgb,
}

impl Located for RadiancePhoton {
    fn pos(&self) -> Vec3 {
        self.p
    }
}

/// Sunflow's global kd photon map: a radiance estimate is precomputed at
/// the first quarter of the balanced tree's photons (its upper levels), and
/// a lookup returns the radiance of the nearest of those with a similar
/// normal.
pub struct GlobalKdMap {
    tree: KdTree<RadiancePhoton>,
    radius: f32,
}

impl GlobalKdMap {
    pub fn new(
        hits: Vec<PhotonHit>,
        gather: u32,
        radius: f32,
        control: &RenderControl,
    ) -> Result<GlobalKdMap, Interrupted> {
        let r = capped_radius(radius, &hits, gather);
        // The second cap uses a quarter of the gather count, as Sunflow
        // reduces it after the radiance pass.
        let lookup_radius = capped_radius(r, &hits, gather / 4);
        let tree = KdTree::build(hits, control)?;
        let m = tree.len() / 2 / 2;
        let r2 = r * r;
        let radiance: Result<Vec<RadiancePhoton>, Interrupted> = (0..m as u32)
            .into_par_iter()
            .map_init(
                || (Nearest::default(), Ticker::new(control)),
                |(np, tick), i| {
                    tick.step()?;
                    let ph = tree.node(i);
                    tree.locate(ph.p, gather as usize, r2, np);
                    let mut e = Vec3::ZERO;
                    if np.found.len() >= 8 {
                        let max_ndist = np.d2max * 0.05;
                        for &(_, j) in &np.found {
                            let q = tree.node(j);
                            if -q.dir.dot(ph.n) > 0.01 {
                                let d = (q.p - ph.p).dot(ph.n);
                                if d < max_ndist && d > -max_ndist {
                                    e += q.power;
                                }
                            }
                        }
                        e *= 1.0 / (PI * np.d2max);
                    }
                    Ok(RadiancePhoton {
                        p: ph.p,
                        n: ph.n,
                        radiance: e * ph.diffuse / PI,
                    })
                },
            )
            .collect();
        let radiance = radiance?;
        // The radiance photons keep their heap positions: nodes 1..=m of
        // the balanced tree form its upper levels, itself a balanced tree.
        let mut tree = tree;
        tree.truncate(m);
        let rtree = tree.map_nodes(radiance);
        Ok(GlobalKdMap {
            tree: rtree,
            radius: lookup_radius,
        })
    }

    pub fn len(&self) -> usize {
        self.tree.len()
    }

    pub fn radiance(&self, p: Vec3, n: Vec3) -> Rgb {
        self.tree
            .nearest_where(p, self.radius * self.radius, |ph| ph.n.dot(n) > 0.9)
            .map_or(Vec3::ZERO, |ph| ph.radiance)
    }
}
