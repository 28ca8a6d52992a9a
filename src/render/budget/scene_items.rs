//! The geometry and texture items of an estimate: one per used geometry
//! (triangles after tessellation) and one per distinct texture file.
use super::files;
use super::{add, mul, Estimator};
use super::{HAIR_SEGMENT_BYTES, PARTICLE_BYTES, SMALL_BLOCK_BYTES, TRI_BYTES, VERT_BYTES};
use crate::render::geometry::bezier;
use crate::render::textures::{self, TextureMode};
use crate::scene::{
    AssetPath, GeometryKind, LightKind, MeshAttr, ModifierKind, ParticleSource, ShaderKind,
    SourcePos,
};

impl Estimator<'_> {
    pub(super) fn geometry(&mut self) {
        let scene = self.scene;
        let mut used = vec![false; scene.geometries.len()];
        for i in &scene.instances {
            if let Some(u) = used.get_mut(i.geometry) {
                *u = true;
            }
        }
        for (g, _) in scene.geometries.iter().zip(&used).filter(|(_, u)| **u) {
            let (what, tris, verts, other): (String, u64, u64, u64) = match &g.kind {
                GeometryKind::Mesh(m) => {
                    let n = m.triangles.len() as u64;
                    let v = match (&m.normals, &m.uvs) {
                        (MeshAttr::FaceVarying(_), _) | (_, MeshAttr::FaceVarying(_)) => mul(n, 3),
                        _ => m.points.len() as u64,
                    };
                    (format!("mesh \"{}\" ({n} triangles)", g.name), n, v, 0)
                }
                GeometryKind::Teapot { subdivs, .. } => {
                    let (t, v) = patch_counts(bezier::TEAPOT_PATCHES, *subdivs);
                    (format!("teapot subdivs {subdivs}"), t, v, 0)
                }
                GeometryKind::Gumbo { subdivs, .. } => {
                    let (t, v) = patch_counts(bezier::GUMBO_PATCHES, *subdivs);
                    (format!("gumbo subdivs {subdivs}"), t, v, 0)
                }
                GeometryKind::BezierMesh {
                    nu,
                    nv,
                    uwrap,
                    vwrap,
                    subdivs,
                    ..
                } => {
                    let p = bezier::grid_patch_count(*nu, *nv, *uwrap, *vwrap);
                    let (t, v) = patch_counts(p, *subdivs);
                    let what =
                        format!("bezier-mesh \"{}\" ({p} patches) subdivs {subdivs}", g.name);
                    (what, t, v, 0)
                }
                GeometryKind::FileMesh { path, .. } => {
                    let (t, v) = files::mesh_counts(&scene.resolve(path), &path.extension());
                    (format!("file-mesh {path} ({t} triangles)"), t, v, 0)
                }
                GeometryKind::Hair {
                    segments, points, ..
                } => {
                    let per = u64::from(*segments).saturating_add(1);
                    let n = mul(points.len() as u64 / per, u64::from(*segments));
                    let what = format!("hair \"{}\" ({n} segments)", g.name);
                    (what, 0, 0, mul(n, HAIR_SEGMENT_BYTES))
                }
                GeometryKind::Particles { source, num, .. } => {
                    let have = match source {
                        ParticleSource::Inline(p) => p.len() as u64,
                        ParticleSource::File { path, .. } => {
                            files::file_len(&scene.resolve(path)) / 12
                        }
                    };
                    let n = num.map_or(have, |k| have.min(u64::from(k)));
                    let what = format!("particles \"{}\" ({n} points)", g.name);
                    (what, 0, 0, mul(n, PARTICLE_BYTES))
                }
                GeometryKind::Sphere
                | GeometryKind::Cylinder
                | GeometryKind::Banchoff
                | GeometryKind::Torus { .. }
                | GeometryKind::Sphereflake { .. }
                | GeometryKind::Plane(_)
                | GeometryKind::Julia { .. }
                | GeometryKind::Box { .. } => continue,
            };
            let mem = add(add(mul(tris, TRI_BYTES), mul(verts, VERT_BYTES)), other);
            let res = if tris > 0 { "triangles" } else { "geometry" };
            self.item("object", &g.pos, what, res, mem, 0, 0, tris);
        }
        // Instances, shaders and modifiers: a flat allowance each.
        let n = (scene.instances.len() + scene.shaders.len() + scene.modifiers.len()) as u64;
        if let Some(first) = scene.instances.first() {
            let pos = first.pos.clone();
            let what = format!("{} instances", scene.instances.len());
            self.item(
                "instance",
                &pos,
                what,
                "instances",
                mul(n, SMALL_BLOCK_BYTES),
                0,
                0,
                0,
            );
        }
    }

    /// Every distinct image file, sized from its header.
    pub(super) fn textures(&mut self) {
        let scene = self.scene;
        type Ref<'s> = (&'static str, &'s SourcePos, &'s AssetPath, TextureMode);
        let mut refs: Vec<Ref> = Vec::new();
        for s in &scene.shaders {
            let texs: [&Option<AssetPath>; 2] = match &s.kind {
                ShaderKind::Diffuse { texture, .. }
                | ShaderKind::Phong { texture, .. }
                | ShaderKind::AmbientOcclusion { texture, .. }
                | ShaderKind::Shiny { texture, .. }
                | ShaderKind::Ward { texture, .. } => [texture, &None],
                ShaderKind::Uber {
                    diffuse_texture,
                    specular_texture,
                    ..
                } => [diffuse_texture, specular_texture],
                _ => [&None, &None],
            };
            for t in texs.into_iter().flatten() {
                refs.push(("shader", &s.pos, t, TextureMode::Color));
            }
        }
        for m in &scene.modifiers {
            if let ModifierKind::Bump { texture, .. } | ModifierKind::NormalMap { texture } =
                &m.kind
            {
                refs.push(("modifier", &m.pos, texture, TextureMode::Linear));
            }
        }
        for l in &scene.lights {
            if let LightKind::Ibl { image, .. } = &l.kind {
                refs.push(("light", &l.pos, image, TextureMode::Color));
                // The light's importance table: one f32 per texel.
                if let Some(h) = textures::header(&scene.resolve(image)) {
                    let what = format!("ibl {image} sampling table");
                    let mem = mul(h.texels(), 4);
                    self.item("light", &l.pos, what, "light sampling table", mem, 0, 0, 0);
                }
            }
        }
        let mut seen: Vec<(&AssetPath, TextureMode)> = Vec::new();
        for (block, pos, path, mode) in refs {
            // One decode per file and mode (the texture cache's key).
            if seen.contains(&(path, mode)) {
                continue;
            }
            seen.push((path, mode));
            // Unreadable headers fail the build with a clear error later.
            let Some(h) = textures::header(&scene.resolve(path)) else {
                continue;
            };
            self.texture_peak = self.texture_peak.max(h.decoder_bytes());
            let what = format!("texture {path} ({} x {})", h.width, h.height);
            self.item(
                block,
                pos,
                what,
                "decoded textures",
                h.stored_bytes(),
                0,
                0,
                0,
            );
            if let Some(it) = self.items.last_mut() {
                it.texels = h.texels();
            }
        }
    }
}

/// Triangles and vertices of `patches` bicubic patches at `subdivs`:
/// `2·s²` triangles and `(s+1)²` vertices each, as `bezier::tessellate` makes.
fn patch_counts(patches: u64, subdivs: u32) -> (u64, u64) {
    let s = u64::from(subdivs.max(1));
    let tris = mul(patches, mul(2, mul(s, s)));
    let verts = mul(patches, mul(s + 1, s + 1));
    (tris, verts)
}
