//! `.sca` commits: Sunflow plugin types and their parameter names mapped onto
//! the description (defaults as in the plugins' `update` methods).
use super::desc::*;
use super::lexer::Token;
use super::parser::{show, FileParser, PResult, Search};
use super::sca_params::{Interp, ParamList};
use super::settings::{bucket_order, filter_by_name, sampler_by_name};
use glam::Vec3;

const GRAY: Color = Color::gray(0.5);

impl<'a, 'c> FileParser<'a, 'c> {
    fn sca_texture(
        &mut self,
        params: &mut ParamList,
        key: &str,
        pos: &SourcePos,
    ) -> PResult<Option<AssetPath>> {
        let at = params.pos(key).unwrap_or_else(|| pos.clone());
        match params.string(key) {
            Some(name) => Ok(Some(self.resolve_name(
                &name,
                at.line,
                at.column,
                Search::Texture,
                "texture",
            )?)),
            None => Ok(None),
        }
    }

    fn need_texture(
        &mut self,
        params: &mut ParamList,
        key: &str,
        pos: &SourcePos,
        what: &str,
    ) -> PResult<AssetPath> {
        match self.sca_texture(params, key, pos)? {
            Some(t) => Ok(t),
            None => Err(self.err_pos(pos, format!("{what} needs a \"{key}\" parameter"))),
        }
    }

    /// A validated triangle mesh from `points`, `triangles` (or `quads`),
    /// `normals`, `uvs`, `faceshaders`. Quads are split along the a–c diagonal.
    fn sca_mesh(
        &mut self,
        name: &str,
        params: &mut ParamList,
        pos: &SourcePos,
        quads: bool,
    ) -> PResult<TriangleMesh> {
        let err = |p: &Self, m: String| p.err_pos(pos, format!("object \"{name}\": {m}"));
        let points = params.vec3s("points").map(|(_, v)| v).unwrap_or_default();
        let key = if quads { "quads" } else { "triangles" };
        let idx = params.ints(key).unwrap_or_default();
        let per = if quads { 4 } else { 3 };
        if !idx.len().is_multiple_of(per) {
            return Err(err(
                self,
                format!(
                    "\"{key}\" has {} indices, not a multiple of {per}",
                    idx.len()
                ),
            ));
        }
        if let Some(bad) = idx.iter().find(|&&i| i < 0 || i as usize >= points.len()) {
            return Err(err(
                self,
                format!("index {bad} is out of range for {} points", points.len()),
            ));
        }
        let faces = idx.len() / per;
        // For quads every face-varying list holds 4 values per face.
        let split = |v: Vec<[u32; 4]>| -> Vec<[u32; 3]> {
            v.iter()
                .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
                .collect()
        };
        let triangles: Vec<[u32; 3]> = if quads {
            split(
                idx.chunks_exact(4)
                    .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32, c[3] as u32])
                    .collect(),
            )
        } else {
            idx.chunks_exact(3)
                .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32])
                .collect()
        };
        fn attr<T: Copy>(
            v: Option<(Interp, Vec<T>)>,
            np: usize,
            faces: usize,
            per: usize,
            quads: bool,
        ) -> Result<MeshAttr<T>, String> {
            let Some((interp, data)) = v else {
                return Ok(MeshAttr::None);
            };
            match interp {
                Interp::Vertex if data.len() == np => Ok(MeshAttr::Vertex(data)),
                Interp::FaceVarying if data.len() == faces * per => {
                    Ok(MeshAttr::FaceVarying(if quads {
                        data.chunks_exact(4)
                            .flat_map(|q| [q[0], q[1], q[2], q[0], q[2], q[3]])
                            .collect()
                    } else {
                        data
                    }))
                }
                Interp::None => Ok(MeshAttr::None),
                _ => Err(format!(
                    "{} values do not match {np} points / {faces} faces",
                    data.len()
                )),
            }
        }
        let normals = attr(params.vec3s("normals"), points.len(), faces, per, quads)
            .map_err(|m| err(self, format!("normals: {m}")))?;
        let uvs = attr(params.texs("uvs"), points.len(), faces, per, quads)
            .map_err(|m| err(self, format!("uvs: {m}")))?;
        let face_shaders = match params.ints("faceshaders") {
            None => None,
            Some(v) if v.len() == faces && v.iter().all(|s| (0..=255).contains(s)) => Some(
                v.iter()
                    .flat_map(|&s| std::iter::repeat_n(s as u8, if quads { 2 } else { 1 }))
                    .collect(),
            ),
            Some(_) => {
                return Err(err(
                    self,
                    "\"faceshaders\" needs one value in 0..255 per face".into(),
                ))
            }
        };
        Ok(TriangleMesh {
            points,
            triangles,
            normals,
            uvs,
            face_shaders,
        })
    }

    pub(super) fn sca_geometry(
        &mut self,
        name: String,
        ty: &Token,
        pos: SourcePos,
        params: &mut ParamList,
    ) -> PResult<()> {
        let p = params;
        let kind = match ty.text {
            b"triangle_mesh" => GeometryKind::Mesh(self.sca_mesh(&name, p, &pos, false)?),
            b"quad_mesh" => GeometryKind::Mesh(self.sca_mesh(&name, p, &pos, true)?),
            b"sphere" => GeometryKind::Sphere,
            b"cylinder" => GeometryKind::Cylinder,
            b"banchoff" => GeometryKind::Banchoff,
            // The reference's box takes the bounds of its `points` (any
            // number of them); without points it is the cube ±1.
            b"box" => {
                let (min, max) = match p.vec3s("points") {
                    Some((_, pts)) if !pts.is_empty() => pts.iter().fold(
                        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                        |(lo, hi), q| (lo.min(*q), hi.max(*q)),
                    ),
                    _ => (Vec3::splat(-1.0), Vec3::ONE),
                };
                GeometryKind::Box { min, max }
            }
            b"torus" => GeometryKind::Torus {
                radius_inner: p.float_or("radiusInner", 0.25),
                radius_outer: p.float_or("radiusOuter", 1.0),
            },
            b"sphereflake" => GeometryKind::Sphereflake {
                level: p.int_or("level", 2).clamp(0, 20) as u32,
                axis: p.vec3_or("axis", Vec3::Z),
                radius: p.float_or("radius", 1.0),
            },
            b"plane" => {
                let center = p.vec3_or("center", Vec3::ZERO);
                match (p.vec3("point1"), p.vec3("point2")) {
                    (Some(p1), Some(p2)) => {
                        GeometryKind::Plane(PlaneDesc::Points { center, p1, p2 })
                    }
                    _ => GeometryKind::Plane(PlaneDesc::Normal {
                        center,
                        normal: p.vec3_or("normal", Vec3::Y),
                    }),
                }
            }
            b"hair" => {
                let segments = p.int_or("segments", 1).max(1) as u32;
                let width = p.float("widths").unwrap_or_else(|| {
                    p.floats("widths")
                        .and_then(|w| w.first().copied())
                        .unwrap_or(1.0)
                });
                let mut points = p.vec3s("points").map(|(_, v)| v).unwrap_or_default();
                points.truncate(points.len() / (segments as usize + 1) * (segments as usize + 1));
                GeometryKind::Hair {
                    segments,
                    width,
                    points,
                }
            }
            b"teapot" => GeometryKind::Teapot {
                subdivs: p.int_or("subdivs", 8).max(1) as u32,
                smooth: p.boolean_or("smooth", true),
            },
            b"gumbo" => GeometryKind::Gumbo {
                subdivs: p.int_or("subdivs", 8).max(1) as u32,
                smooth: p.boolean_or("smooth", true),
            },
            b"julia" => GeometryKind::Julia {
                q: [
                    p.float_or("cw", -0.4),
                    p.float_or("cx", 0.2),
                    p.float_or("cy", 0.3),
                    p.float_or("cz", -0.2),
                ],
                iterations: p.uint_or("iterations", 15),
                epsilon: p.float_or("epsilon", 1e-5),
            },
            b"particles" => {
                let pts = p.vec3s("particles").map(|(_, v)| v).unwrap_or_default();
                let num = p.int("num").map(|n| n.max(0) as u32);
                GeometryKind::Particles {
                    source: ParticleSource::Inline(pts),
                    num,
                    radius: p.float_or("radius", 1.0),
                }
            }
            b"file_mesh" => {
                let at = p.pos("filename").unwrap_or_else(|| pos.clone());
                let Some(f) = p.string("filename") else {
                    return Err(self.err_pos(&pos, "file_mesh needs a \"filename\" parameter"));
                };
                let path =
                    self.resolve_name(&f, at.line, at.column, Search::IncludeAsset, "mesh file")?;
                GeometryKind::FileMesh {
                    path,
                    smooth_normals: p.boolean_or("smooth_normals", false),
                }
            }
            b"bezier_mesh" => {
                let (nu, nv) = (
                    p.int_or("nu", 0).max(0) as u32,
                    p.int_or("nv", 0).max(0) as u32,
                );
                let points = p.vec3s("points").map(|(_, v)| v).unwrap_or_default();
                if points.len() != nu as usize * nv as usize {
                    return Err(self.err_pos(
                        &pos,
                        format!(
                            "bezier_mesh \"{name}\": {} points for {nu} × {nv}",
                            points.len()
                        ),
                    ));
                }
                GeometryKind::BezierMesh {
                    nu,
                    nv,
                    uwrap: p.boolean_or("uwrap", false),
                    vwrap: p.boolean_or("vwrap", false),
                    points,
                    subdivs: p.int_or("subdivs", 8).max(1) as u32,
                    smooth: p.boolean_or("smooth", true),
                }
            }
            b"background" => {
                self.ctx.background_geometry = Some(name);
                return Ok(());
            }
            b"janino_tesselatable" => return Err(self.reject_java(ty)),
            _ => return Err(self.err_tok(ty, format!("unknown geometry type {}", show(Some(*ty))))),
        };
        let accel = p.string("accel");
        self.add_geometry(GeometryDesc {
            name,
            pos,
            accel,
            kind,
        });
        Ok(())
    }

    pub(super) fn sca_shader(
        &mut self,
        name: String,
        ty: &Token,
        pos: SourcePos,
        params: &mut ParamList,
    ) -> PResult<()> {
        let p = params;
        let kind = match ty.text {
            b"diffuse" => ShaderKind::Diffuse {
                diffuse: p.color_or("diffuse", Color::WHITE),
                texture: None,
            },
            b"textured_diffuse" => ShaderKind::Diffuse {
                diffuse: Color::WHITE,
                texture: Some(self.need_texture(p, "texture", &pos, "textured_diffuse")?),
            },
            b"phong" | b"textured_phong" => {
                let texture = if ty.is("textured_phong") {
                    Some(self.need_texture(p, "texture", &pos, "textured_phong")?)
                } else {
                    None
                };
                ShaderKind::Phong {
                    diffuse: p.color_or("diffuse", GRAY),
                    texture,
                    specular: p.color_or("specular", GRAY),
                    power: p.float_or("power", 20.0),
                    samples: p.uint_or("samples", 4),
                }
            }
            b"ambient_occlusion" | b"textured_ambient_occlusion" => {
                let texture = if ty.is("textured_ambient_occlusion") {
                    Some(self.need_texture(p, "texture", &pos, "textured_ambient_occlusion")?)
                } else {
                    None
                };
                ShaderKind::AmbientOcclusion {
                    bright: p.color_or("bright", Color::WHITE),
                    texture,
                    dark: p.color_or("dark", Color::BLACK),
                    samples: p.uint_or("samples", 32),
                    max_dist: p.float_or("maxdist", 0.0),
                }
            }
            b"mirror" => ShaderKind::Mirror {
                color: p.color_or("color", Color::WHITE),
            },
            b"glass" => ShaderKind::Glass {
                eta: p.float_or("eta", 1.3),
                color: p.color_or("color", Color::WHITE),
                absorption_distance: p.float_or("absorption.distance", 0.0),
                absorption_color: p.color_or("absorption.color", GRAY),
            },
            b"shiny_diffuse" | b"textured_shiny_diffuse" => {
                let texture = if ty.is("textured_shiny_diffuse") {
                    Some(self.need_texture(p, "texture", &pos, "textured_shiny_diffuse")?)
                } else {
                    None
                };
                ShaderKind::Shiny {
                    diffuse: p.color_or("diffuse", GRAY),
                    texture,
                    shiny: p.float_or("shiny", 0.5),
                }
            }
            b"ward" | b"textured_ward" => {
                let texture = if ty.is("textured_ward") {
                    Some(self.need_texture(p, "texture", &pos, "textured_ward")?)
                } else {
                    None
                };
                ShaderKind::Ward {
                    diffuse: p.color_or("diffuse", GRAY),
                    texture,
                    specular: p.color_or("specular", GRAY),
                    roughness_x: p.float_or("roughnessX", 1.0),
                    roughness_y: p.float_or("roughnessY", 1.0),
                    samples: p.uint_or("samples", 4),
                }
            }
            b"constant" => ShaderKind::Constant {
                color: p.color_or("color", Color::WHITE),
            },
            b"uber" => {
                let diffuse_blend = p.float_or("diffuse.blend", 1.0).clamp(0.0, 1.0);
                ShaderKind::Uber {
                    diffuse: p.color_or("diffuse", GRAY),
                    diffuse_texture: self.sca_texture(p, "diffuse.texture", &pos)?,
                    diffuse_blend,
                    specular: p.color_or("specular", GRAY),
                    specular_texture: self.sca_texture(p, "specular.texture", &pos)?,
                    specular_blend: p.float_or("specular.blend", diffuse_blend).clamp(0.0, 1.0),
                    glossyness: p.float_or("glossyness", 0.0).clamp(0.0, 1.0),
                    samples: p.uint_or("samples", 4),
                }
            }
            b"wireframe" => ShaderKind::Wireframe {
                line: p.color_or("line", Color::BLACK),
                fill: p.color_or("fill", Color::WHITE),
                width: p.float_or("width", std::f32::consts::PI / 8192.0),
            },
            b"view_caustics" => ShaderKind::ViewCaustics,
            b"view_irradiance" => ShaderKind::ViewIrradiance,
            b"view_global" => ShaderKind::ViewGlobal,
            b"show_instance_id" => ShaderKind::ShowInstanceId,
            b"show_normals" => ShaderKind::ShowNormals,
            b"show_uvs" => ShaderKind::ShowUvs,
            b"show_primitive_id" => ShaderKind::ShowPrimitiveId,
            b"quick_gray" => ShaderKind::QuickGray,
            b"simple" => ShaderKind::Simple,
            _ => return Err(self.err_tok(ty, format!("unknown shader type {}", show(Some(*ty))))),
        };
        self.add_shader(ShaderDesc { name, pos, kind });
        Ok(())
    }

    pub(super) fn sca_modifier(
        &mut self,
        name: String,
        ty: &Token,
        pos: SourcePos,
        params: &mut ParamList,
    ) -> PResult<()> {
        let kind = match ty.text {
            b"bump_map" => {
                let texture = self.need_texture(params, "texture", &pos, "bump_map")?;
                ModifierKind::Bump {
                    texture,
                    scale: params.float_or("scale", 1.0),
                }
            }
            b"normal_map" => ModifierKind::NormalMap {
                texture: self.need_texture(params, "texture", &pos, "normal_map")?,
            },
            b"perlin" => ModifierKind::Perlin {
                function: params.int_or("function", 0),
                size: params.float_or("size", 1.0),
                scale: params.float_or("scale", 50.0),
            },
            _ => return Err(self.err_tok(ty, format!("unknown modifier type {}", show(Some(*ty))))),
        };
        self.add_modifier(ModifierDesc { name, pos, kind });
        Ok(())
    }

    pub(super) fn sca_light(
        &mut self,
        name: String,
        ty: &Token,
        pos: SourcePos,
        params: &mut ParamList,
    ) -> PResult<()> {
        let p = params;
        let kind = match ty.text {
            b"point" => LightKind::Point {
                center: p.vec3_or("center", Vec3::ZERO),
                power: p.color_or("power", Color::WHITE),
            },
            b"sphere" => LightKind::Spherical {
                radiance: p.color_or("radiance", Color::WHITE),
                center: p.vec3_or("center", Vec3::ZERO),
                radius: p.float_or("radius", 1.0),
                samples: p.uint_or("samples", 4),
            },
            b"directional" => LightKind::Directional {
                source: p.vec3_or("source", Vec3::ZERO),
                dir: p.vec3_or("dir", Vec3::new(0.0, 0.0, -1.0)),
                radius: p.float_or("radius", 1.0),
                radiance: p.color_or("radiance", Color::WHITE),
            },
            b"ibl" => {
                let image = self.need_texture(p, "texture", &pos, "ibl")?;
                let samples = p.uint_or("samples", 64);
                LightKind::Ibl {
                    image,
                    center: p.vec3_or("center", Vec3::new(0.0, 0.0, -1.0)),
                    up: p.vec3_or("up", Vec3::Y),
                    lock: p.boolean_or("fixed", true),
                    samples,
                    low_samples: p.uint_or("lowsamples", samples),
                }
            }
            b"triangle_mesh" => {
                let mesh = self.sca_mesh(&name, p, &pos, false)?;
                LightKind::Mesh {
                    radiance: p.color_or("radiance", Color::WHITE),
                    samples: p.uint_or("samples", 4),
                    points: mesh.points,
                    triangles: mesh.triangles,
                }
            }
            b"sunsky" => LightKind::Sunsky {
                up: p.vec3_or("up", Vec3::Y),
                east: p.vec3_or("east", Vec3::Z),
                sun_dir: p.vec3_or("sundir", Vec3::ONE),
                turbidity: p.float_or("turbidity", 6.0),
                samples: p.uint_or("samples", 64),
                ground_extend_sky: p.boolean_or("ground.extendsky", false),
                ground_color: p.color_or("ground.color", Color::BLACK),
            },
            b"cornell_box" => LightKind::CornellBox {
                corner0: p.vec3_or("corner0", Vec3::splat(-1.0)),
                corner1: p.vec3_or("corner1", Vec3::ONE),
                left: p.color_or("leftColor", Color::new(0.80, 0.25, 0.25)),
                right: p.color_or("rightColor", Color::new(0.25, 0.25, 0.8)),
                top: p.color_or("topColor", Color::gray(0.7)),
                bottom: p.color_or("bottomColor", Color::gray(0.7)),
                back: p.color_or("backColor", Color::gray(0.7)),
                radiance: p.color_or("radiance", Color::WHITE),
                samples: p.uint_or("samples", 16),
            },
            _ => return Err(self.err_tok(ty, format!("unknown light type {}", show(Some(*ty))))),
        };
        self.add_light(LightDesc { name, pos, kind });
        Ok(())
    }

    pub(super) fn sca_options(&mut self, params: &mut ParamList) -> PResult<()> {
        let p = params;
        for (key, what) in [
            ("resolutionX", "the image width"),
            ("resolutionY", "the image height"),
        ] {
            if let (Some(v), Some(pos)) = (p.int(key), p.pos(key)) {
                if v <= 0 {
                    return Err(self.err_pos(&pos, format!("{what} must be positive, found {v}")));
                }
            }
        }
        let raw = &mut self.ctx.raw;
        raw.width = p.int_or("resolutionX", raw.width);
        raw.height = p.int_or("resolutionY", raw.height);
        raw.aa_min = p.int_or("aa.min", raw.aa_min);
        raw.aa_max = p.int_or("aa.max", raw.aa_max);
        if let Some(s) = p.int("aa.samples") {
            raw.samples = Some(s);
        }
        raw.contrast = p.float_or("aa.contrast", raw.contrast);
        raw.bucket_size = p.int_or("bucket.size", raw.bucket_size);
        let img = &mut self.ctx.scene.image;
        img.jitter = p.boolean_or("aa.jitter", img.jitter);
        img.cache = p.boolean_or("aa.cache", img.cache);
        let warn_at = |p: &ParamList, k: &str| p.pos(k).unwrap_or_default();
        if let Some(s) = p.string("sampler") {
            match sampler_by_name(s.as_bytes()) {
                Some(v) => self.ctx.scene.image.sampler = v,
                None => {
                    return Err(
                        self.err_pos(&warn_at(p, "sampler"), format!("unknown sampler `{s}`"))
                    )
                }
            }
        }
        if let Some(s) = p.string("filter") {
            let f = filter_by_name(s.as_bytes());
            if f.is_none() {
                self.warn_pos(
                    &warn_at(p, "filter"),
                    format!("unrecognized filter `{s}`; using box"),
                );
            }
            self.ctx.scene.image.filter = f.unwrap_or(Filter::Box);
        }
        if let Some(s) = p.string("bucket.order") {
            let (order, reverse) = bucket_order(&s).unwrap_or((BucketOrder::Hilbert, false));
            self.ctx.scene.bucket.order = order;
            self.ctx.scene.bucket.reverse = reverse;
        }
        let d = &mut self.ctx.scene.trace_depths;
        d.diffuse = p.uint_or("depths.diffuse", d.diffuse);
        d.reflection = p.uint_or("depths.reflection", d.reflection);
        d.refraction = p.uint_or("depths.refraction", d.refraction);
        let ph = &mut self.ctx.scene.photons;
        if let Some(m) = p.string("caustics") {
            ph.caustics = if m == "kd" {
                CausticMap::Kd
            } else {
                CausticMap::None
            };
        }
        ph.emit = p.uint_or("caustics.emit", ph.emit);
        ph.gather = p.uint_or("caustics.gather", ph.gather);
        ph.radius = p.float_or("caustics.radius", ph.radius);
        ph.filter = p.float_or("caustics.filter", ph.filter);
        if let Some(s) = p.string("override.shader") {
            let pos = warn_at(p, "override.shader");
            self.ctx.override_req = Some((s, p.boolean_or("override.photons", false), pos));
        }
        if let Some(cam) = p.string("camera") {
            match self.ctx.cameras.get(&cam) {
                Some(c) => self.ctx.scene.camera = Some(c.clone()),
                None => {
                    let pos = warn_at(p, "camera");
                    self.warn_pos(&pos, format!("camera \"{cam}\" was not declared"));
                }
            }
        }
        self.sca_gi(p);
        Ok(())
    }

    /// Merge this commit's `gi.*` keys and rebuild the engine from all of them.
    fn sca_gi(&mut self, p: &mut ParamList) {
        let taken = p.take_prefix("gi.");
        if taken.is_empty() {
            return;
        }
        for (k, v) in taken {
            self.ctx.gi_options.insert(k, v);
        }
        let mut g = ParamList::default();
        for (k, v) in &self.ctx.gi_options {
            g.set(k.clone(), v.clone(), SourcePos::default());
        }
        let engine = g.string("gi.engine").unwrap_or_else(|| "none".into());
        self.ctx.scene.gi = match engine.as_str() {
            "irr-cache" => GiSettings::IrrCache {
                samples: g.uint_or("gi.irr-cache.samples", 256),
                tolerance: g.float_or("gi.irr-cache.tolerance", 0.05),
                min_spacing: g.float_or("gi.irr-cache.min_spacing", 0.05).max(0.001),
                max_spacing: g.float_or("gi.irr-cache.max_spacing", 5.0).max(0.001),
                global: match g.string("gi.irr-cache.gmap").as_deref() {
                    Some(m @ ("grid" | "kd")) => Some(GlobalPhotonMap {
                        emit: g.uint_or("gi.irr-cache.gmap.emit", 100000),
                        map: if m == "kd" {
                            PhotonMapKind::Kd
                        } else {
                            PhotonMapKind::Grid
                        },
                        gather: g.uint_or("gi.irr-cache.gmap.gather", 50),
                        radius: g.float_or("gi.irr-cache.gmap.radius", 0.5),
                    }),
                    _ => None,
                },
            },
            "path" => GiSettings::Path {
                samples: g.uint_or("gi.path.samples", 16),
            },
            "fake" => GiSettings::Fake {
                up: g.vec3_or("gi.fake.up", Vec3::Y),
                sky: g.color_or("gi.fake.sky", Color::WHITE),
                ground: g.color_or("gi.fake.ground", Color::BLACK),
            },
            "igi" => GiSettings::Igi {
                samples: g.uint_or("gi.igi.samples", 64),
                sets: g.uint_or("gi.igi.sets", 1).max(1),
                c: g.float_or("gi.igi.c", 0.00003),
                bias_samples: g.uint_or("gi.igi.bias_samples", 0),
            },
            "ambocc" => GiSettings::AmbOcc {
                bright: g.color_or("gi.ambocc.bright", Color::WHITE),
                dark: g.color_or("gi.ambocc.dark", Color::BLACK),
                samples: g.uint_or("gi.ambocc.samples", 32),
                max_dist: g.float_or("gi.ambocc.maxdist", 0.0),
            },
            // Sunflow treats an unknown engine as none, silently.
            _ => GiSettings::None,
        };
    }
}
