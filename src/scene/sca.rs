//! The `.sca` text format (Sunflow's `SCAsciiParser`): a flat log of Sunflow API calls,
//! read into the same description as `.sc`. Plugin type names and parameter
//! names are Sunflow's (`triangle_mesh`, `quad_mesh`, `box`, `wireframe`, ...).
//!
//! Deliberate choices: `reset`, `remove` and `frame` are warned about and
//! ignored (one frame, one scene); `plugin` (Java code) is rejected; an
//! unknown statement keyword aborts, as in Sunflow.
use super::desc::*;
use super::lexer::Token;
use super::parser::{show, FileParser, PResult, Search};
use super::sca_params::{Interp, PValue, ParamList};
use glam::Mat4;

impl<'a, 'c> FileParser<'a, 'c> {
    pub(super) fn parse_sca(&mut self) -> PResult<()> {
        let mut params = ParamList::default();
        while let Some(t) = self.lex.next() {
            let pos = self.pos_of(&t);
            match t.text {
                b"reset" => self.warn_tok(&t, "`reset` is not supported in a farm scene; ignored"),
                b"parameter" | b"param" | b"p" => {
                    let name = self.string("a parameter name")?;
                    let value = self.sca_value()?;
                    params.set(name, value, pos);
                }
                b"geometry" | b"geom" | b"g" => {
                    let (name, ty) = (
                        self.string("a geometry name")?,
                        self.token("a geometry type")?,
                    );
                    self.sca_geometry(name, &ty, pos, &mut params)?;
                    self.flush(&mut params);
                }
                b"instance" | b"inst" | b"i" => {
                    let (name, geo) = (
                        self.string("an instance name")?,
                        self.string("a geometry name")?,
                    );
                    self.sca_instance(name, &geo, pos, &mut params)?;
                    self.flush(&mut params);
                }
                b"shader" | b"shd" | b"s" => {
                    let (name, ty) = (self.string("a shader name")?, self.token("a shader type")?);
                    self.sca_shader(name, &ty, pos, &mut params)?;
                    self.flush(&mut params);
                }
                b"modifier" | b"mod" | b"m" => {
                    let (name, ty) = (
                        self.string("a modifier name")?,
                        self.token("a modifier type")?,
                    );
                    self.sca_modifier(name, &ty, pos, &mut params)?;
                    self.flush(&mut params);
                }
                b"light" | b"l" => {
                    let (name, ty) = (self.string("a light name")?, self.token("a light type")?);
                    self.sca_light(name, &ty, pos, &mut params)?;
                    self.flush(&mut params);
                }
                b"camera" | b"cam" | b"c" => {
                    let (name, ty) = (self.string("a camera name")?, self.token("a lens type")?);
                    self.sca_camera(name, &ty, pos, &mut params)?;
                    self.flush(&mut params);
                }
                b"options" | b"opt" | b"o" => {
                    self.token("an options name")?;
                    self.sca_options(&mut params)?;
                    self.flush(&mut params);
                }
                b"include" | b"inc" => self.include()?,
                b"remove" => {
                    self.token("a name after `remove`")?;
                    self.warn_tok(&t, "`remove` is not supported; ignored");
                }
                b"frame" => {
                    self.int("the frame number")?;
                    self.warn_tok(&t, "`frame` is ignored (a scene renders one frame)");
                }
                b"plugin" | b"plug" => return Err(self.reject_java(&t)),
                b"searchpath" => {
                    let kind = self.token("`include` or `texture`")?;
                    let search = match kind.text {
                        b"include" => Search::Include,
                        b"texture" => Search::Texture,
                        _ => return Err(self.expected("`include` or `texture`", Some(kind))),
                    };
                    let dir = self.token("a folder")?;
                    self.add_search_dir(&dir, search)?;
                }
                _ => {
                    return Err(
                        self.err_tok(&t, format!("unknown .sca statement {}", show(Some(t))))
                    )
                }
            }
        }
        self.flush(&mut params);
        Ok(())
    }

    fn flush(&mut self, params: &mut ParamList) {
        for (pos, msg) in params.clear() {
            self.warn_pos(&pos, msg);
        }
    }

    /// `<ptype> <value>` after `parameter <name>`.
    fn sca_value(&mut self) -> PResult<PValue> {
        let ty = self.token("a parameter type")?;
        Ok(match ty.text {
            b"string" | b"str" => PValue::Str(self.string("a string value")?),
            b"boolean" | b"bool" => PValue::Bool(self.boolean("a boolean value")?),
            b"integer" | b"int" => PValue::Int(self.int("an integer value")?),
            b"float" | b"flt" => PValue::Float(self.float("a float value")?),
            b"color" | b"col" => PValue::Color(self.sca_color()?),
            b"point" | b"pnt" => PValue::Point(self.vec3("a point value")?),
            b"vector" | b"vec" => PValue::Vector(self.vec3("a vector value")?),
            b"texcoord" | b"tex" => {
                // Checked, not kept: no plugin reads a single texcoord.
                self.float("texcoord")?;
                self.float("texcoord")?;
                PValue::Tex
            }
            b"matrix" | b"mat" => PValue::Matrix(self.matrix()?),
            b"string[]" | b"str[]" => {
                let n = self.count("string[]")?;
                let mut v = Vec::with_capacity(self.capacity_for(n, 1));
                for _ in 0..n {
                    v.push(self.string("a string")?);
                }
                PValue::StrArr(v)
            }
            b"integer[]" | b"int[]" => {
                let n = self.count("integer[]")?;
                let mut v = Vec::with_capacity(self.capacity_for(n, 1));
                for i in 0..n {
                    v.push(self.int_item(i, n, "integer[]")?);
                }
                PValue::IntArr(v)
            }
            b"float[]" | b"flt[]" => {
                let interp = self.interp();
                let n = self.count("float[]")?;
                let mut v = Vec::with_capacity(self.capacity_for(n, 1));
                for i in 0..n {
                    v.push(self.item(i, n, "float[]")?);
                }
                PValue::FloatArr(interp, v)
            }
            b"point[]" | b"pnt[]" => {
                let interp = self.interp();
                let n = self.count("point[]")?;
                PValue::PointArr(interp, self.vec3_array(n, "point[]")?)
            }
            b"vector[]" | b"vec[]" => {
                let interp = self.interp();
                let n = self.count("vector[]")?;
                PValue::VectorArr(interp, self.vec3_array(n, "vector[]")?)
            }
            b"texcoord[]" | b"tex[]" => {
                let interp = self.interp();
                let n = self.count("texcoord[]")?;
                PValue::TexArr(interp, self.vec2_array(n, "texcoord[]")?)
            }
            b"matrix[]" | b"mat[]" => {
                // Checked, not kept: no plugin reads a matrix array.
                self.interp();
                let n = self.count("matrix[]")?;
                for _ in 0..n {
                    self.matrix()?;
                }
                PValue::MatArr
            }
            _ => return Err(self.expected("a parameter type", Some(ty))),
        })
    }

    /// `none | vertex | face | facevarying`; anything else means none and is
    /// not consumed.
    fn interp(&mut self) -> Interp {
        if self.accept("none") {
            Interp::None
        } else if self.accept("vertex") {
            Interp::Vertex
        } else if self.accept("face") {
            Interp::Face
        } else if self.accept("facevarying") {
            Interp::FaceVarying
        } else {
            Interp::None
        }
    }

    /// `.sca` colour: the space first (as the `{ }` form of `.sc` without braces).
    fn sca_color(&mut self) -> PResult<Color> {
        let Some(t) = self.lex.peek() else {
            return Err(self.expected("a colour space", None));
        };
        if super::num::parse_f32(t.text).is_some() {
            return self.color("color");
        }
        // Re-use the braced-colour reader on a space token without braces.
        self.color_in_space()
    }

    pub(super) fn sca_transform(
        &mut self,
        params: &mut ParamList,
        pos: &SourcePos,
    ) -> PResult<Transform> {
        if let Some(n) = params.int("transform.steps") {
            let times = params
                .floats("transform.times")
                .unwrap_or_else(|| vec![0.0, 0.0]);
            let mut steps = Vec::new();
            for i in 0..n.max(0) {
                match params.matrix(&format!("transform[{i}]")) {
                    Some(m) => steps.push(m),
                    None => {
                        return Err(
                            self.err_pos(pos, format!("motion step transform[{i}] is missing"))
                        )
                    }
                }
            }
            let times = (
                times.first().copied().unwrap_or(0.0),
                times.get(1).copied().unwrap_or(0.0),
            );
            return Ok(match steps.len() {
                0 => Transform::Static(Mat4::IDENTITY),
                1 => Transform::Static(steps[0]),
                _ => Transform::Motion { times, steps },
            });
        }
        Ok(Transform::Static(
            params.matrix("transform").unwrap_or(Mat4::IDENTITY),
        ))
    }

    fn sca_instance(
        &mut self,
        name: String,
        geo: &str,
        pos: SourcePos,
        params: &mut ParamList,
    ) -> PResult<()> {
        let transform = self.sca_transform(params, &pos)?;
        let list = |v: Option<Vec<String>>| -> Vec<(String, SourcePos)> {
            v.unwrap_or_default()
                .into_iter()
                .map(|s| (s, pos.clone()))
                .collect()
        };
        let shaders = list(params.strings("shaders"));
        let modifiers = list(params.strings("modifiers"));
        if self.ctx.background_geometry.as_deref() == Some(geo) {
            // The `.sc` background writes a constant shader, a `background`
            // geometry and this instance; keep it as the scene background.
            let color = shaders
                .first()
                .and_then(|(s, p)| self.lookup_shader(s, p))
                .and_then(|i| match self.ctx.scene.shaders[i].kind {
                    ShaderKind::Constant { color } => Some(color),
                    _ => None,
                })
                .unwrap_or(Color::BLACK);
            self.ctx.scene.background = Some(color);
            return Ok(());
        }
        self.add_instance(name, pos, geo, transform, &shaders, &modifiers);
        Ok(())
    }

    fn sca_camera(
        &mut self,
        name: String,
        ty: &Token,
        pos: SourcePos,
        params: &mut ParamList,
    ) -> PResult<()> {
        let transform = self.sca_transform(params, &pos)?;
        let shutter = (
            params.float_or("shutter.open", 0.0),
            params.float_or("shutter.close", 0.0),
        );
        let fov = params.float_or("fov", 90.0);
        let aspect = params.float_or("aspect", 1.0);
        let shift = glam::Vec2::new(
            params.float_or("shift.x", 0.0),
            params.float_or("shift.y", 0.0),
        );
        let lens = match ty.text {
            b"pinhole" => Lens::Pinhole { fov, aspect, shift },
            b"thinlens" => Lens::Thinlens {
                fov,
                aspect,
                shift,
                focus_distance: params.float_or("focus.distance", 1.0),
                lens_radius: params.float_or("lens.radius", 0.0),
                lens_sides: params.uint_or("lens.sides", 0),
                lens_rotation: params.float_or("lens.rotation", 0.0),
            },
            b"spherical" => Lens::Spherical,
            b"fisheye" => Lens::Fisheye,
            _ => return Err(self.err_tok(ty, format!("unknown camera lens {}", show(Some(*ty))))),
        };
        self.ctx.cameras.insert(
            name,
            CameraDesc {
                pos,
                lens,
                shutter,
                transform,
            },
        );
        Ok(())
    }
}
