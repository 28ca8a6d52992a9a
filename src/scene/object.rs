//! `object { ... }` (every geometry type; Sunflow's `SCParser.parseObjectBlock`) and `instance { ... }`
//! (`SCParser.parseInstanceBlock`).
use super::desc::*;
use super::lexer::Token;
use super::parser::{show, FileParser, PResult, Search};
use glam::{Mat4, Vec2, Vec3};

type NameList = Vec<(String, SourcePos)>;

impl<'a, 'c> FileParser<'a, 'c> {
    pub(super) fn object_block(&mut self, kw: &Token) -> PResult<()> {
        self.expect("{")?;
        let pos = self.pos_of(kw);
        let no_instance = self.accept("noinstance");
        let mut shaders: NameList = Vec::new();
        let mut modifiers: NameList = Vec::new();
        let mut transform = None;
        if !no_instance {
            shaders = match self.name_list("shaders", "shader")? {
                Some(s) => s,
                None => {
                    let t = self.lex.next();
                    return Err(self.expected("`shader`, `shaders` or `noinstance`", t));
                }
            };
            modifiers = self.name_list("modifiers", "modifier")?.unwrap_or_default();
            if self.accept("transform") {
                transform = Some(self.mtransform()?);
            }
        }
        let accel = if self.accept("accel") {
            Some(self.string("an accelerator name")?)
        } else {
            None
        };
        self.expect("type")?;
        let type_tok = self.token("an object type")?;
        let ty = type_tok.string();
        let name = if self.accept("name") {
            self.string("an object name")?
        } else {
            self.unique_name(&ty)
        };
        let kind = match type_tok.text {
            b"mesh" | b"flat-mesh" => {
                self.warn_tok(
                    &type_tok,
                    format!("object type `{ty}` is deprecated; use generic-mesh"),
                );
                Some(GeometryKind::Mesh(
                    self.legacy_mesh(&name, type_tok.is("mesh"))?,
                ))
            }
            b"sphere" => {
                if transform.is_none() && !no_instance {
                    // Legacy form: `c <center> r <radius>` makes the instance now.
                    self.expect("c")?;
                    let c = self.vec3("sphere center")?;
                    self.expect("r")?;
                    let r = self.float("sphere radius")?;
                    let m = Mat4::from_translation(c) * Mat4::from_scale(Vec3::splat(r));
                    self.add_geometry(GeometryDesc {
                        name: name.clone(),
                        pos: pos.clone(),
                        accel,
                        kind: GeometryKind::Sphere,
                    });
                    let iname = format!("{name}.instance");
                    self.add_instance(
                        iname,
                        pos,
                        &name,
                        Transform::Static(m),
                        &shaders,
                        &modifiers,
                    );
                    self.expect("}")?;
                    return Ok(());
                }
                Some(GeometryKind::Sphere)
            }
            b"cylinder" => Some(GeometryKind::Cylinder),
            b"banchoff" => Some(GeometryKind::Banchoff),
            b"torus" => {
                self.expect("r")?;
                let radius_inner = self.float("torus inner radius")?;
                let radius_outer = self.float("torus outer radius")?;
                Some(GeometryKind::Torus {
                    radius_inner,
                    radius_outer,
                })
            }
            b"sphereflake" => {
                let level = if self.accept("level") {
                    self.int("level")?.clamp(0, 20) as u32
                } else {
                    2
                };
                let axis = if self.accept("axis") {
                    self.vec3("axis")?
                } else {
                    Vec3::Z
                };
                let radius = if self.accept("radius") {
                    self.float("radius")?
                } else {
                    1.0
                };
                Some(GeometryKind::Sphereflake {
                    level,
                    axis,
                    radius,
                })
            }
            b"plane" => {
                self.expect("p")?;
                let center = self.vec3("plane center")?;
                let plane = if self.accept("p") {
                    let p1 = self.vec3("plane point")?;
                    self.expect("p")?;
                    let p2 = self.vec3("plane point")?;
                    if (p1 - center).cross(p2 - center).length_squared() == 0.0 {
                        self.warn_pos(
                            &pos,
                            format!("plane \"{name}\": its three points are collinear"),
                        );
                    }
                    PlaneDesc::Points { center, p1, p2 }
                } else {
                    self.expect("n")?;
                    let normal = self.vec3("plane normal")?;
                    if normal.length_squared() == 0.0 {
                        return Err(
                            self.err_pos(&pos, format!("plane \"{name}\": the normal is zero"))
                        );
                    }
                    PlaneDesc::Normal { center, normal }
                };
                Some(GeometryKind::Plane(plane))
            }
            b"generic-mesh" => Some(GeometryKind::Mesh(self.generic_mesh(&name)?)),
            b"hair" => Some(self.hair(&name, &pos)?),
            b"janino-tesselatable" => return Err(self.reject_java(&type_tok)),
            b"teapot" | b"gumbo" => {
                let subdivs = if self.accept("subdivs") {
                    self.int("subdivs")?.max(1) as u32
                } else {
                    8
                };
                let smooth = if self.accept("smooth") {
                    self.boolean("smooth")?
                } else {
                    true
                };
                Some(if type_tok.is("teapot") {
                    GeometryKind::Teapot { subdivs, smooth }
                } else {
                    GeometryKind::Gumbo { subdivs, smooth }
                })
            }
            b"julia" => {
                let mut q = [-0.4, 0.2, 0.3, -0.2];
                if self.accept("q") {
                    for v in q.iter_mut() {
                        *v = self.float("julia q")?;
                    }
                }
                let iterations = if self.accept("iterations") {
                    self.int("iterations")?.max(0) as u32
                } else {
                    15
                };
                let epsilon = if self.accept("epsilon") {
                    self.float("epsilon")?
                } else {
                    1e-5
                };
                Some(GeometryKind::Julia {
                    q,
                    iterations,
                    epsilon,
                })
            }
            b"particles" | b"dlasurface" => {
                if type_tok.is("dlasurface") {
                    self.warn_tok(
                        &type_tok,
                        "object type `dlasurface` is deprecated; use particles",
                    );
                }
                Some(self.particles()?)
            }
            b"file-mesh" => {
                self.expect("filename")?;
                let f = self.token("a mesh file name")?;
                // Sunflow loads file meshes through the include search path.
                let path = self.resolve_file(&f, Search::IncludeAsset, "mesh file")?;
                let smooth_normals = if self.accept("smooth_normals") {
                    self.boolean("smooth_normals")?
                } else {
                    false
                };
                Some(GeometryKind::FileMesh {
                    path,
                    smooth_normals,
                })
            }
            b"bezier-mesh" => Some(self.bezier_mesh(&name)?),
            b"cornellbox" => {
                // 0.07.2 form; 0.07.3 made it a light. Accepted for compatibility.
                self.warn_tok(&type_tok, "`object { type cornellbox }` is the 0.07.2 form; read as `light { type cornellbox }`");
                let kind = self.cornell_box()?;
                self.add_light(LightDesc { name, pos, kind });
                self.expect("}")?;
                return Ok(());
            }
            _ => {
                // Sunflow: warning, the next token is skipped, no geometry.
                let msg = format!("unrecognized object type {}; ignored", show(Some(type_tok)));
                self.warn_tok(&type_tok, msg);
                self.lex.next();
                return self.end_unknown_type("object type", &type_tok);
            }
        };
        self.expect("}")?;
        if let Some(kind) = kind {
            self.add_geometry(GeometryDesc {
                name: name.clone(),
                pos: pos.clone(),
                accel,
                kind,
            });
            if !no_instance {
                let t = transform.unwrap_or_default();
                self.add_instance(
                    format!("{name}.instance"),
                    pos,
                    &name,
                    t,
                    &shaders,
                    &modifiers,
                );
            }
        }
        Ok(())
    }

    /// `points`, `triangles`, `normals`, `uvs`, `[face_shaders]` (the `generic-mesh` branch of `SCParser.parseObjectBlock`).
    fn generic_mesh(&mut self, name: &str) -> PResult<TriangleMesh> {
        self.expect("points")?;
        let np = self.count("points")?;
        let points = self.vec3_array(np, "points")?;
        self.expect("triangles")?;
        let nt = self.count("triangles")?;
        let triangles = self.triangle_array(nt, np, name)?;
        self.expect("normals")?;
        let normals = if self.accept("vertex") {
            MeshAttr::Vertex(self.vec3_array(np, "vertex normals")?)
        } else if self.accept("facevarying") {
            MeshAttr::FaceVarying(self.vec3_array(nt.saturating_mul(3), "facevarying normals")?)
        } else {
            self.expect_none("normals")?;
            MeshAttr::None
        };
        self.expect("uvs")?;
        let uvs = if self.accept("vertex") {
            MeshAttr::Vertex(self.vec2_array(np, "vertex uvs")?)
        } else if self.accept("facevarying") {
            MeshAttr::FaceVarying(self.vec2_array(nt.saturating_mul(3), "facevarying uvs")?)
        } else {
            self.expect_none("uvs")?;
            MeshAttr::None
        };
        let face_shaders = if self.accept("face_shaders") {
            let mut v = Vec::with_capacity(self.capacity_for(nt, 1));
            for i in 0..nt {
                let s = self.int_item(i, nt, "face_shaders")?;
                if !(0..=255).contains(&s) {
                    let (l, c) = self.lex.last_position();
                    return Err(self.err_at(
                        l,
                        c,
                        format!("object \"{name}\": face shader index {s} is outside 0..255"),
                    ));
                }
                v.push(s as u8);
            }
            Some(v)
        } else {
            None
        };
        Ok(TriangleMesh {
            points,
            triangles,
            normals,
            uvs,
            face_shaders,
        })
    }

    fn expect_none(&mut self, what: &str) -> PResult<()> {
        match self.lex.next() {
            Some(t) if t.is("none") => Ok(()),
            other => Err(self.expected(
                &format!("`none`, `vertex` or `facevarying` after `{what}`"),
                other,
            )),
        }
    }

    /// Deprecated `mesh`/`flat-mesh`: `nv nt`, then `v x y z nx ny nz u v`
    /// ×nv and `t a b c` ×nt. `flat-mesh` drops the normals.
    pub(super) fn legacy_mesh(&mut self, name: &str, smooth: bool) -> PResult<TriangleMesh> {
        let nv = self.count("the number of vertices")?;
        let nt = self.count("the number of triangles")?;
        let cap = self.capacity_for(nv, 9);
        let (mut points, mut normals, mut uvs) = (
            Vec::with_capacity(cap),
            Vec::with_capacity(cap),
            Vec::with_capacity(cap),
        );
        for i in 0..nv {
            self.expect("v")?;
            let mut d = [0f32; 8];
            for (k, v) in d.iter_mut().enumerate() {
                *v = self.item(8 * i + k, 8 * nv, "vertex records")?;
            }
            points.push(Vec3::new(d[0], d[1], d[2]));
            normals.push(Vec3::new(d[3], d[4], d[5]));
            uvs.push(Vec2::new(d[6], d[7]));
        }
        let mut triangles = Vec::with_capacity(self.capacity_for(nt, 4));
        for _ in 0..nt {
            self.expect("t")?;
            triangles.extend(self.triangle_array(1, nv, name)?);
        }
        let normals = if smooth {
            MeshAttr::Vertex(normals)
        } else {
            MeshAttr::None
        };
        Ok(TriangleMesh {
            points,
            triangles,
            normals,
            uvs: MeshAttr::Vertex(uvs),
            face_shaders: None,
        })
    }

    fn hair(&mut self, name: &str, pos: &SourcePos) -> PResult<GeometryKind> {
        self.expect("segments")?;
        let segments = self.int("hair segments")?.max(1) as u32;
        self.expect("width")?;
        let width = self.float("hair width")?;
        self.expect("points")?;
        // `points` counts floats, not points.
        let nf = self.count("hair points (a number of floats)")?;
        let mut floats = Vec::with_capacity(self.capacity_for(nf, 1));
        for i in 0..nf {
            floats.push(self.item(i, nf, "hair points")?);
        }
        let per_strand = 3 * (segments as usize + 1);
        let usable = nf / per_strand * per_strand;
        if usable != nf {
            self.warn_pos(
                pos,
                format!(
                    "hair \"{name}\": {} trailing numbers do not make a whole strand; ignored",
                    nf - usable
                ),
            );
        }
        let points = floats[..usable]
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect();
        Ok(GeometryKind::Hair {
            segments,
            width,
            points,
        })
    }

    fn particles(&mut self) -> PResult<GeometryKind> {
        let source = if self.accept("filename") {
            let f = self.token("a particle file name")?;
            // Sunflow opens this relative to the process folder; we use the
            // folder of the scene file that names it, inside the sandbox.
            let path = self.resolve_file(&f, Search::Local, "particle file")?;
            let little_endian = self.accept("little_endian");
            ParticleSource::File {
                path,
                little_endian,
            }
        } else {
            self.expect("points")?;
            let n = self.count("particle points")?;
            ParticleSource::Inline(self.vec3_array(n, "particle points")?)
        };
        let num = if self.accept("num") {
            Some(self.int("num")?.max(0) as u32)
        } else {
            None
        };
        self.expect("radius")?;
        let radius = self.float("particle radius")?;
        Ok(GeometryKind::Particles {
            source,
            num,
            radius,
        })
    }

    fn bezier_mesh(&mut self, name: &str) -> PResult<GeometryKind> {
        let n_tok = self.expect("n")?;
        let nu = self.count("bezier nu")?;
        let nv = self.count("bezier nv")?;
        let (mut uwrap, mut vwrap) = (false, false);
        if self.accept("wrap") {
            uwrap = self.boolean("wrap u")?;
            vwrap = self.boolean("wrap v")?;
        }
        let ok = |n: usize, wrap: bool| {
            if wrap {
                n >= 3 && n.is_multiple_of(3)
            } else {
                n >= 4 && (n - 4).is_multiple_of(3)
            }
        };
        if !ok(nu, uwrap) || !ok(nv, vwrap) {
            return Err(self.err_tok(
                &n_tok,
                format!("bezier-mesh \"{name}\": {nu} × {nv} control points do not form bicubic patches (need 3k+1, or 3k when wrapped)"),
            ));
        }
        self.expect("points")?;
        let points = self.vec3_array(nu.saturating_mul(nv), "bezier points")?;
        let subdivs = if self.accept("subdivs") {
            self.int("subdivs")?.max(1) as u32
        } else {
            8
        };
        let smooth = if self.accept("smooth") {
            self.boolean("smooth")?
        } else {
            true
        };
        Ok(GeometryKind::BezierMesh {
            nu: nu as u32,
            nv: nv as u32,
            uwrap,
            vwrap,
            points,
            subdivs,
            smooth,
        })
    }

    pub(super) fn instance_block(&mut self, kw: &Token) -> PResult<()> {
        self.expect("{")?;
        let pos = self.pos_of(kw);
        self.expect("name")?;
        let name = self.string("an instance name")?;
        self.expect("geometry")?;
        let geometry = self.string("a geometry name")?;
        self.expect("transform")?;
        let transform = self.mtransform()?;
        let shaders = match self.name_list("shaders", "shader")? {
            Some(s) => s,
            None => {
                let t = self.lex.next();
                return Err(self.expected("`shader` or `shaders`", t));
            }
        };
        let modifiers = self.name_list("modifiers", "modifier")?.unwrap_or_default();
        self.expect("}")?;
        self.add_instance(name, pos, &geometry, transform, &shaders, &modifiers);
        Ok(())
    }
}
