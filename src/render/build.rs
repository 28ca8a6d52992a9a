//! Scene description → render objects: shapes (meshes with BVHs, analytic
//! primitives, tessellated patches), instances, lights, shaders with their
//! textures, modifiers, camera and the sampling plan.
use super::bucket::order::bucket_sequence;
use super::camera::Camera;
use super::data::{AaPlan, Depths, Modifier, RenderData};
use super::geometry::analytic::PlaneShape;
use super::geometry::mesh::Mesh;
use super::geometry::{
    bezier, filemesh, hair, julia, particles, sphereflake, Instance, Motion, Shape, World,
};
use super::lights::{ibl, sunsky, CornellBox, Light, TriangleLight};
use super::math::{Rgb, Xform};
use super::shaders::{Shader, Tex};
use super::textures::{Texture, TextureCache, TextureMode};
use super::{BucketRect, BuildOptions, BuiltScene, RenderControl, RenderError};
use crate::scene::{self, GeometryKind, LightKind, MeshAttr, PlaneDesc, Scene, ShaderKind};
use glam::{Mat4, Vec3};
use std::sync::Arc;
use std::time::Instant;

struct Builder<'a> {
    scene: &'a Scene,
    control: &'a RenderControl,
    cache: TextureCache,
    shapes: Vec<Shape>,
    instances: Vec<Instance>,
    shaders: Vec<Shader>,
    lights: Vec<Light>,
    warnings: Vec<String>,
}

impl Builder<'_> {
    /// A file of the scene that cannot be read or decoded, with the line
    /// that names it.
    fn asset_error(&self, path: &scene::AssetPath, message: String) -> RenderError {
        RenderError::Asset {
            path: path.to_string(),
            named_at: self.scene.named_at(path).cloned(),
            message,
        }
    }

    fn texture(
        &self,
        path: &scene::AssetPath,
        mode: TextureMode,
    ) -> Result<Arc<Texture>, RenderError> {
        // Between files: decoding a large image takes a while.
        self.control.check()?;
        self.cache
            .get(&self.scene.resolve(path), mode)
            .map_err(|e| self.asset_error(path, e.to_string()))
    }

    fn opt_texture(&self, path: &Option<scene::AssetPath>) -> Result<Tex, RenderError> {
        path.as_ref()
            .map(|p| self.texture(p, TextureMode::Color))
            .transpose()
    }

    fn shader(&self, kind: &ShaderKind) -> Result<Shader, RenderError> {
        Shader::from_desc(kind, |path| self.opt_texture(path))
    }

    /// The render shape for a geometry, or `None` (with a warning) for one
    /// that cannot be built (e.g. a bezier-mesh with too few control points).
    fn shape(&mut self, g: &scene::GeometryDesc) -> Result<Option<Shape>, RenderError> {
        Ok(Some(match &g.kind {
            GeometryKind::Mesh(m) => Shape::Mesh(Mesh::new(m)),
            GeometryKind::Sphere => Shape::Sphere,
            GeometryKind::Cylinder => Shape::Cylinder,
            GeometryKind::Torus {
                radius_inner,
                radius_outer,
            } => Shape::Torus {
                ri: *radius_inner,
                ro: *radius_outer,
            },
            GeometryKind::Box { min, max } => Shape::Box { lo: *min, hi: *max },
            GeometryKind::Plane(p) => Shape::Plane(plane(p)),
            GeometryKind::Teapot { subdivs, smooth } => {
                patch_mesh(&bezier::teapot_patches(), *subdivs, *smooth)?
            }
            GeometryKind::Gumbo { subdivs, smooth } => {
                patch_mesh(&bezier::gumbo_patches(), *subdivs, *smooth)?
            }
            GeometryKind::BezierMesh {
                nu,
                nv,
                uwrap,
                vwrap,
                points,
                subdivs,
                smooth,
            } => {
                let patches = bezier::grid_patches(*nu, *nv, *uwrap, *vwrap, points);
                if patches.is_empty() {
                    self.warnings.push(format!(
                        "bezier-mesh {:?}: too few control points, skipped",
                        g.name
                    ));
                    return Ok(None);
                }
                patch_mesh(&patches, *subdivs, *smooth)?
            }
            GeometryKind::FileMesh {
                path,
                smooth_normals,
            } => {
                let bytes = std::fs::read(self.scene.resolve(path))
                    .map_err(|e| self.asset_error(path, e.to_string()))?;
                let m = filemesh::load(&bytes, &path.extension(), *smooth_normals)
                    .map_err(|e| self.asset_error(path, e.to_string()))?;
                Shape::Mesh(Mesh::from_parts(
                    m.points,
                    m.triangles,
                    m.normals,
                    filemesh::no_uvs(),
                    None,
                ))
            }
            GeometryKind::Particles {
                source,
                num,
                radius,
            } => {
                let mut pts = match source {
                    scene::ParticleSource::Inline(p) => p.clone(),
                    scene::ParticleSource::File {
                        path,
                        little_endian,
                    } => {
                        let b = std::fs::read(self.scene.resolve(path))
                            .map_err(|e| self.asset_error(path, e.to_string()))?;
                        let f = |c: &[u8]| {
                            let a = [c[0], c[1], c[2], c[3]];
                            if *little_endian {
                                f32::from_le_bytes(a)
                            } else {
                                f32::from_be_bytes(a)
                            }
                        };
                        b.chunks_exact(12)
                            .map(|c| Vec3::new(f(&c[0..4]), f(&c[4..8]), f(&c[8..12])))
                            .collect()
                    }
                };
                if let Some(n) = num {
                    pts.truncate(*n as usize);
                }
                Shape::Particles(particles::Particles::new(&pts, *radius))
            }
            GeometryKind::Banchoff => Shape::Banchoff,
            GeometryKind::Hair {
                segments,
                width,
                points,
            } => Shape::Hair(hair::Hair::new(points.clone(), *segments, *width)),
            GeometryKind::Julia {
                q,
                iterations,
                epsilon,
            } => Shape::Julia(julia::Julia::new(*q, *iterations, *epsilon)),
            GeometryKind::Sphereflake {
                level,
                axis,
                radius,
            } => Shape::Sphereflake(sphereflake::Sphereflake::new(*level, *axis, *radius)),
        }))
    }

    fn add_instance(&mut self, shape: Shape, o2w: Mat4, shaders: Vec<Option<u32>>) {
        self.shapes.push(shape);
        self.instances.push(Instance {
            shape: self.shapes.len() as u32 - 1,
            xform: Xform::new(o2w),
            shaders,
            modifiers: Vec::new(),
            motion: None,
        });
    }

    fn add_sky(&mut self, light: u32) {
        let s = self.push_shader(Shader::Sky { light });
        self.add_instance(Shape::Infinite, Mat4::IDENTITY, vec![Some(s)]);
    }

    fn push_shader(&mut self, s: Shader) -> u32 {
        self.shaders.push(s);
        self.shaders.len() as u32 - 1
    }

    fn light(&mut self, l: &scene::LightDesc) -> Result<(), RenderError> {
        match &l.kind {
            LightKind::Point { center, power } => self.lights.push(Light::Point {
                pos: *center,
                power: Rgb::from(*power),
            }),
            LightKind::Directional {
                source,
                dir,
                radius,
                radiance,
            } => self.lights.push(Light::Directional {
                src: *source,
                dir: dir.normalize(),
                r2: radius * radius,
                radiance: Rgb::from(*radiance),
            }),
            LightKind::Spherical {
                radiance,
                center,
                radius,
                samples,
            } => {
                self.lights.push(Light::Sphere {
                    center: *center,
                    radius: *radius,
                    radiance: Rgb::from(*radiance),
                    samples: *samples,
                });
                let s = self.push_shader(Shader::Emitter {
                    radiance: Rgb::from(*radiance),
                });
                let m = Mat4::from_translation(*center) * Mat4::from_scale(Vec3::splat(*radius));
                self.add_instance(Shape::Sphere, m, vec![Some(s)]);
            }
            LightKind::Mesh {
                radiance,
                samples,
                points,
                triangles,
            } => {
                let mut tl = TriangleLight::new(
                    points.clone(),
                    triangles.clone(),
                    Rgb::from(*radiance),
                    *samples,
                );
                if tl.is_planar() {
                    // The emitter instance is added right below.
                    tl.skip_instance = self.instances.len() as u32;
                }
                self.lights.push(Light::Triangles(tl));
                let s = self.push_shader(Shader::Emitter {
                    radiance: Rgb::from(*radiance),
                });
                let mesh = Mesh::from_parts(
                    points.clone(),
                    triangles.clone(),
                    MeshAttr::None,
                    MeshAttr::None,
                    None,
                );
                self.add_instance(Shape::Mesh(mesh), Mat4::IDENTITY, vec![Some(s)]);
            }
            LightKind::CornellBox {
                corner0,
                corner1,
                left,
                right,
                top,
                bottom,
                back,
                radiance,
                samples,
            } => {
                let li = self.lights.len() as u32;
                let cb = CornellBox::new(
                    *corner0,
                    *corner1,
                    Rgb::from(*left),
                    Rgb::from(*right),
                    Rgb::from(*top),
                    Rgb::from(*bottom),
                    Rgb::from(*back),
                    Rgb::from(*radiance),
                    *samples,
                );
                let (lo, hi) = (cb.lo, cb.hi);
                self.lights.push(Light::Cornell(cb));
                let s = self.push_shader(Shader::CornellBox { light: li });
                self.add_instance(Shape::Cornell { lo, hi }, Mat4::IDENTITY, vec![Some(s)]);
            }
            LightKind::Sunsky {
                up,
                east,
                sun_dir,
                turbidity,
                samples,
                ground_extend_sky,
                ground_color,
            } => {
                let ground = if *ground_extend_sky {
                    sunsky::Ground::ExtendSky
                } else {
                    sunsky::Ground::Color(Rgb::from(*ground_color))
                };
                let sky = sunsky::SunSky::new(*up, *east, *sun_dir, *turbidity, ground);
                let li = self.lights.len() as u32;
                self.lights.push(Light::SunSky {
                    sky: Box::new(sky),
                    samples: *samples,
                });
                self.add_sky(li);
            }
            LightKind::Ibl {
                image,
                center,
                up,
                lock,
                samples,
                low_samples,
            } => {
                let tex = self.texture(image, TextureMode::Color)?;
                let mut ibl = ibl::Ibl::new(tex, *center, *up);
                if *lock {
                    ibl = ibl.lock(*samples as usize, *low_samples as usize, self.control)?;
                }
                let li = self.lights.len() as u32;
                self.lights.push(Light::Ibl {
                    ibl: Box::new(ibl),
                    samples: *samples,
                    low_samples: *low_samples,
                });
                self.add_sky(li);
            }
        }
        Ok(())
    }
}

fn plane(p: &PlaneDesc) -> PlaneShape {
    match *p {
        PlaneDesc::Normal { center, normal } => PlaneShape {
            center,
            normal: normal.normalize(),
            uv_axes: None,
        },
        PlaneDesc::Points { center, p1, p2 } => {
            let (a, b) = (p1 - center, p2 - center);
            let n = a.cross(b).normalize();
            let bu = n.cross(b);
            let bv = a.cross(n);
            PlaneShape {
                center,
                normal: n,
                uv_axes: Some((bu / bu.dot(a), bv / bv.dot(b))),
            }
        }
    }
}

fn patch_mesh(patches: &[bezier::Patch], subdivs: u32, smooth: bool) -> Result<Shape, RenderError> {
    let t = bezier::tessellate(patches, subdivs, smooth)?;
    Ok(Shape::Mesh(Mesh::from_parts(
        t.points,
        t.triangles,
        t.normals,
        t.uvs,
        None,
    )))
}

/// Build a scene for rendering.
pub fn build(scene: &Scene, opts: &BuildOptions) -> Result<BuiltScene, RenderError> {
    build_with(scene, opts, &RenderControl::none())
}

/// [`build`] that stops with [`RenderError::Interrupted`] once `control`
/// is canceled or past its deadline.
pub fn build_with(
    scene: &Scene,
    opts: &BuildOptions,
    control: &RenderControl,
) -> Result<BuiltScene, RenderError> {
    let t0 = Instant::now();
    control.check()?;
    // Before anything is allocated: refuse what cannot fit at all.
    super::budget::guard(scene, opts)?;
    let cam_desc = scene.camera.as_ref().ok_or(RenderError::NoCamera)?;
    let (width, height) = image_size(scene, opts)?;
    let mut b = Builder {
        scene,
        control,
        cache: TextureCache::new(),
        shapes: Vec::new(),
        instances: Vec::new(),
        shaders: Vec::new(),
        lights: Vec::new(),
        warnings: Vec::new(),
    };
    for s in &scene.shaders {
        let sh = b.shader(&s.kind)?;
        b.shaders.push(sh);
    }
    let mut modifiers = Vec::new();
    for m in &scene.modifiers {
        modifiers.push(match &m.kind {
            scene::ModifierKind::Bump { texture, scale } => Modifier::Bump {
                tex: b.texture(texture, TextureMode::Linear)?,
                scale: *scale,
            },
            scene::ModifierKind::NormalMap { texture } => Modifier::NormalMap {
                tex: b.texture(texture, TextureMode::Linear)?,
            },
            scene::ModifierKind::Perlin {
                function,
                size,
                scale,
            } => Modifier::Perlin {
                function: *function,
                size: *size,
                scale: *scale,
            },
        });
    }
    // Geometry is shared between instances: one shape per geometry.
    let mut shape_of: Vec<Option<u32>> = vec![None; scene.geometries.len()];
    let used: std::collections::HashSet<usize> =
        scene.instances.iter().map(|i| i.geometry).collect();
    for (gi, g) in scene.geometries.iter().enumerate() {
        if !used.contains(&gi) {
            continue;
        }
        // Between objects: tessellation and BVH builds can be long.
        control.check()?;
        if let Some(s) = b.shape(g)? {
            b.shapes.push(s);
            shape_of[gi] = Some(b.shapes.len() as u32 - 1);
        }
    }
    for (k, inst) in scene.instances.iter().enumerate() {
        if k % 4096 == 0 {
            control.check()?;
        }
        let Some(shape) = shape_of[inst.geometry] else {
            continue;
        };
        // Without an open shutter the scene time is the shutter's open
        // time, which picks one fixed blend of the steps.
        let open = cam_desc.shutter.0 < cam_desc.shutter.1;
        let motion = if open {
            Motion::new(&inst.transform).map(Box::new)
        } else {
            None
        };
        let still = if open {
            inst.transform.first()
        } else {
            inst.transform.at(cam_desc.shutter.0)
        };
        b.instances.push(Instance {
            shape,
            motion,
            xform: Xform::new(still),
            shaders: inst.shaders.iter().map(|s| s.map(|i| i as u32)).collect(),
            modifiers: inst.modifiers.iter().map(|m| m.map(|i| i as u32)).collect(),
        });
    }
    // Hair without a shader of its own uses the built-in hair shader.
    let mut hair_shader = None;
    for i in 0..b.instances.len() {
        let inst = &b.instances[i];
        if matches!(b.shapes[inst.shape as usize], Shape::Hair(_)) && inst.shader(0).is_none() {
            let s = *hair_shader.get_or_insert_with(|| {
                b.shaders.push(Shader::Hair);
                b.shaders.len() as u32 - 1
            });
            let sh = &mut b.instances[i].shaders;
            if sh.is_empty() {
                sh.push(Some(s));
            } else {
                sh[0] = Some(s);
            }
        }
    }
    for l in &scene.lights {
        control.check()?;
        b.light(l)?;
    }
    if let Some(bg) = scene.background {
        let s = b.push_shader(Shader::Background {
            color: Rgb::from(bg),
        });
        b.add_instance(Shape::Infinite, Mat4::IDENTITY, vec![Some(s)]);
    }
    let img = &scene.image;
    let mut aa = AaPlan::new(
        img.aa_min,
        img.aa_max,
        img.samples,
        img.contrast,
        img.jitter,
        img.filter,
    );
    aa.sampler = img.sampler;
    let override_shader = scene.override_shader.as_ref().map(|o| o.shader as u32);
    let has_transparency = b.shaders.iter().any(|s| !s.is_opaque());
    // As in the reference: an instance lets shadows through when its first
    // shader does (and an override, if any, does too).
    let see_through: Vec<bool> = b
        .instances
        .iter()
        .map(|inst| {
            let see = |s: Option<u32>| s.is_some_and(|s| !b.shaders[s as usize].is_opaque());
            see(inst.shader(0)) && override_shader.is_none_or(|o| see(Some(o)))
        })
        .collect();
    control.check()?;
    let mut world = World::new(b.shapes, b.instances);
    world.set_see_through(see_through);
    let mut data = RenderData {
        width,
        height,
        world,
        camera: Camera::new(cam_desc),
        lights: b.lights,
        shaders: b.shaders,
        modifiers,
        depths: Depths {
            diffuse: scene.trace_depths.diffuse,
            reflection: scene.trace_depths.reflection,
            refraction: scene.trace_depths.refraction,
        },
        override_shader,
        aa,
        warnings: b.warnings,
        has_transparency,
        gi: Default::default(),
    };
    control.check()?;
    // gi hook: photon maps and GI engine need the finished scene to trace.
    let mut warnings = std::mem::take(&mut data.warnings);
    data.gi = super::gi::build(&data, scene, &mut warnings, control)?;
    data.warnings = warnings;
    super::gi::finish(&mut data, control)?;
    control.check()?;
    let buckets = bucket_rects(scene, width, height);
    Ok(BuiltScene {
        data,
        buckets,
        build_time: t0.elapsed(),
    })
}

/// The image size and buckets (in the scene's order) that [`build`] will
/// produce, without building anything: what the farm records at submit.
pub fn bucket_layout(
    scene: &Scene,
    opts: &BuildOptions,
) -> Result<(u32, u32, Vec<BucketRect>), RenderError> {
    scene.camera.as_ref().ok_or(RenderError::NoCamera)?;
    let (width, height) = image_size(scene, opts)?;
    Ok((width, height, bucket_rects(scene, width, height)))
}

/// The rendered size: the override, else the scene's resolution.
fn image_size(scene: &Scene, opts: &BuildOptions) -> Result<(u32, u32), RenderError> {
    let (width, height) = opts
        .resolution
        .unwrap_or((scene.image.width, scene.image.height));
    if width == 0 || height == 0 {
        return Err(RenderError::Invalid(
            "resolution must be at least 1x1".into(),
        ));
    }
    Ok((width, height))
}

fn bucket_rects(scene: &Scene, width: u32, height: u32) -> Vec<BucketRect> {
    let size = scene.bucket.size.clamp(16, 512);
    let (nbw, nbh) = (width.div_ceil(size), height.div_ceil(size));
    bucket_sequence(scene.bucket.order, scene.bucket.reverse, nbw, nbh)
        .into_iter()
        .map(|(bx, by)| {
            let (x0, y0) = (bx * size, by * size);
            BucketRect {
                x0,
                y0,
                width: size.min(width - x0),
                height: size.min(height - y0),
            }
        })
        .collect()
}
