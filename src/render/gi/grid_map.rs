//! Sunflow's grid global photon map (`global N grid gather radius`): photons
//! are summed into voxels of the gather radius, split by surface orientation
//! (groups of normals within 10°), and the radiance of a group is the flux of
//! the surrounding 1³, 3³ or 5³ voxels (grown until `gather` photons are
//! found) over the disc they span, times the group's mean reflectance.
//!
//! Sunflow computes a group's radiance lazily at its first lookup (with that
//! lookup's normal) and caches it under a lock, which makes the value depend
//! on which thread asked first. Here every group's radiance is computed once
//! while building, with the group's own normal; lookups that find no group
//! compute a value on the spot without caching it. Both are deterministic.
use super::emit::PhotonHit;
use crate::render::control::Ticker;
use crate::render::math::Rgb;
use crate::render::{Interrupted, RenderControl};
use glam::Vec3;
use rayon::prelude::*;
use std::collections::HashMap;

/// cos 10° (not an approximation of a std constant, whatever clippy says).
#[allow(clippy::approx_constant)]
const NORMAL_THRESHOLD: f32 = 0.984_807_7;

struct Group {
    n: Vec3,
    count: u32,
    flux: Rgb,
    diffuse: Rgb,
    radiance: Rgb,
}

pub struct GridMap {
    lo: Vec3,
    hi: Vec3,
    ext: Vec3,
    res: [i32; 3],
    cells: HashMap<i64, Vec<Group>>,
    gather: u32,
    stored: usize,
}

impl GridMap {
    pub fn new(
        hits: &[PhotonHit],
        bounds: (Vec3, Vec3),
        gather: u32,
        radius: f32,
        control: &RenderControl,
    ) -> Result<GridMap, Interrupted> {
        let grow = |v: f32| 1e-4f32.max(v.abs() * f32::EPSILON);
        let lo = bounds.0 - bounds.0.map(grow);
        let hi = bounds.1 + bounds.1.map(grow);
        let ext = hi - lo;
        let r = |e: f32| ((e / radius + 0.5).max(1.0)) as i32;
        let mut m = GridMap {
            lo,
            hi,
            ext,
            res: [r(ext.x), r(ext.y), r(ext.z)],
            cells: HashMap::new(),
            gather,
            stored: 0,
        };
        for hs in hits.chunks(1 << 16) {
            control.check()?;
            for h in hs {
                m.store(h);
            }
        }
        for groups in m.cells.values_mut() {
            for g in groups.iter_mut() {
                g.diffuse /= g.count as f32;
            }
        }
        // Radiance of every group, in parallel over a fixed key order.
        let mut keys: Vec<i64> = m.cells.keys().copied().collect();
        keys.sort_unstable();
        let radiance: Result<Vec<Vec<Rgb>>, Interrupted> = keys
            .par_iter()
            .map_init(
                || Ticker::new(control),
                |tick, &k| {
                    tick.step()?;
                    let c = m.unpack(k);
                    Ok(m.cells[&k]
                        .iter()
                        .map(|g| m.estimate(c, g.n) * g.diffuse)
                        .collect())
                },
            )
            .collect();
        let radiance = radiance?;
        for (k, rs) in keys.iter().zip(radiance) {
            for (g, r) in m.cells.get_mut(k).unwrap().iter_mut().zip(rs) {
                g.radiance = r;
            }
        }
        Ok(m)
    }

    pub fn len(&self) -> usize {
        self.stored
    }

    fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.lo).all() && p.cmple(self.hi).all()
    }

    fn cell(&self, p: Vec3) -> [i32; 3] {
        let f = (p - self.lo) / self.ext;
        let c = |a: usize| ((f[a] * self.res[a] as f32) as i32).clamp(0, self.res[a] - 1);
        [c(0), c(1), c(2)]
    }

    fn key(&self, c: [i32; 3]) -> i64 {
        c[0] as i64 + self.res[0] as i64 * (c[1] as i64 + self.res[1] as i64 * c[2] as i64)
    }

    fn unpack(&self, k: i64) -> [i32; 3] {
        let (nx, ny) = (self.res[0] as i64, self.res[1] as i64);
        [
            (k % nx) as i32,
            ((k / nx) % ny) as i32,
            (k / (nx * ny)) as i32,
        ]
    }

    fn store(&mut self, h: &PhotonHit) {
        // Never on the far side of a surface, never outside the grid.
        if h.n.dot(h.dir) > 0.0 || !self.contains(h.p) {
            return;
        }
        let k = self.key(self.cell(h.p));
        let groups = self.cells.entry(k).or_default();
        let g = match groups.iter().position(|g| h.n.dot(g.n) > NORMAL_THRESHOLD) {
            Some(i) => &mut groups[i],
            None => {
                groups.push(Group {
                    n: h.n,
                    count: 0,
                    flux: Vec3::ZERO,
                    diffuse: Vec3::ZERO,
                    radiance: Vec3::ZERO,
                });
                groups.last_mut().unwrap()
            }
        };
        g.count += 1;
        g.flux += h.power;
        g.diffuse += h.diffuse;
        self.stored += 1;
    }

    fn group(&self, c: [i32; 3], n: Vec3) -> Option<&Group> {
        if (0..3).any(|a| c[a] < 0 || c[a] >= self.res[a]) {
            return None;
        }
        self.cells
            .get(&self.key(c))?
            .iter()
            .find(|g| n.dot(g.n) > NORMAL_THRESHOLD)
    }

    /// Irradiance from the groups facing `n` in the (2v−1)³ voxels around
    /// `c`, v growing from 1 until `gather` photons are found or v = 3.
    fn gather_around(&self, c: [i32; 3], n: Vec3) -> (Rgb, Rgb, u32) {
        let mut v = 1;
        loop {
            let (mut count, mut flux, mut diffuse, mut nd) = (0u32, Vec3::ZERO, Vec3::ZERO, 0);
            let r = v - 1;
            for z in c[2] - r..=c[2] + r {
                for y in c[1] - r..=c[1] + r {
                    for x in c[0] - r..=c[0] + r {
                        if let Some(g) = self.group([x, y, z], n) {
                            count += g.count;
                            flux += g.flux;
                            diffuse += g.diffuse;
                            nd += 1;
                        }
                    }
                }
            }
            if count >= self.gather || v >= 3 {
                let e = self.ext
                    / Vec3::new(self.res[0] as f32, self.res[1] as f32, self.res[2] as f32);
                let d = (2 * v - 1) as f32 / 3.0 * (e.x + e.y + e.z);
                let irr = flux * (1.0 / (d * d * std::f32::consts::PI));
                let mean = if nd > 0 { diffuse / nd as f32 } else { diffuse };
                return (irr, mean, nd);
            }
            v += 1;
        }
    }

    fn estimate(&self, c: [i32; 3], n: Vec3) -> Rgb {
        self.gather_around(c, n).0
    }

    /// Radiance leaving a surface at `p` facing `n`. Like Sunflow this is
    /// irradiance × reflectance with no 1/π (the kd map divides by π), so
    /// grid-map renders come out brighter than kd-map ones.
    pub fn radiance(&self, p: Vec3, n: Vec3) -> Rgb {
        if !self.contains(p) {
            return Vec3::ZERO;
        }
        let c = self.cell(p);
        if let Some(g) = self.group(c, n) {
            return g.radiance;
        }
        let (irr, mean, _) = self.gather_around(c, n);
        irr * mean
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hit(p: Vec3, n: Vec3, power: f32) -> PhotonHit {
        PhotonHit {
            p,
            n,
            dir: -n,
            power: Vec3::splat(power),
            diffuse: Vec3::splat(0.5),
        }
    }

    #[test]
    fn radiance_is_flux_over_the_voxel_disc_times_reflectance() {
        let bounds = (Vec3::ZERO, Vec3::splat(10.0));
        // 100 photons of power 0.01 in one unit voxel, facing up; one facing
        // down in the same voxel forms its own group; one back-facing photon
        // is not stored.
        let mut hits: Vec<PhotonHit> = (0..100)
            .map(|i| hit(Vec3::new(5.2 + 0.005 * i as f32, 5.5, 5.5), Vec3::Z, 0.01))
            .collect();
        hits.push(hit(Vec3::splat(5.5), -Vec3::Z, 1.0));
        let mut back = hit(Vec3::splat(5.5), Vec3::Z, 1.0);
        back.dir = Vec3::Z;
        hits.push(back);
        let m = GridMap::new(&hits, bounds, 50, 1.0, RenderControl::never()).unwrap();
        assert_eq!(m.len(), 101);
        let e = 1.0 / (std::f32::consts::PI); // flux 1 over a disc of radius 1
        let r = m.radiance(Vec3::splat(5.5), Vec3::Z);
        assert!((r.x - e * 0.5).abs() < 1e-3, "{r}");
        let down = m.radiance(Vec3::splat(5.5), -Vec3::Z);
        assert!(down.x > 0.0 && down.x < e, "{down}");
        assert_eq!(m.radiance(Vec3::splat(20.0), Vec3::Z), Vec3::ZERO);
    }
}
