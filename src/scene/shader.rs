//! `shader { name type ... }` and `modifier { name type ... }` (Sunflow's `SCParser.parseShader` / `parseModifier`).
use super::desc::*;
use super::lexer::Token;
use super::parser::{show, FileParser, PResult, Search};

const GRAY: Color = Color::gray(0.5);

impl<'a, 'c> FileParser<'a, 'c> {
    fn texture(&mut self) -> PResult<AssetPath> {
        let t = self.token("a texture file name")?;
        self.resolve_file(&t, Search::Texture, "texture")
    }

    /// `texture <file>` or `diff <color>`, the head of phong/shiny/ward.
    fn diffuse_or_texture(&mut self) -> PResult<(Color, Option<AssetPath>)> {
        if self.accept("texture") {
            Ok((GRAY, Some(self.texture()?)))
        } else {
            self.expect("diff")?;
            Ok((self.color("diff")?, None))
        }
    }

    pub(super) fn shader_block(&mut self, kw: &Token) -> PResult<()> {
        self.expect("{")?;
        self.expect("name")?;
        let name = self.string("a shader name")?;
        self.expect("type")?;
        let kind = if self.accept("diffuse") {
            if self.accept("diff") {
                Some(ShaderKind::Diffuse {
                    diffuse: self.color("diff")?,
                    texture: None,
                })
            } else if self.accept("texture") {
                Some(ShaderKind::Diffuse {
                    diffuse: Color::WHITE,
                    texture: Some(self.texture()?),
                })
            } else {
                self.unknown_item("diffuse shader")?;
                None
            }
        } else if self.accept("phong") {
            let (diffuse, texture) = self.diffuse_or_texture()?;
            self.expect("spec")?;
            let specular = self.color("spec")?;
            let power = self.float("phong power")?;
            let samples = if self.accept("samples") {
                self.int("samples")?.max(0) as u32
            } else {
                4
            };
            Some(ShaderKind::Phong {
                diffuse,
                texture,
                specular,
                power,
                samples,
            })
        } else if self.accept("amb-occ") || self.accept("amb-occ2") {
            let mut bright = Color::WHITE;
            let mut texture = None;
            if self.accept("diff") || self.accept("bright") {
                bright = self.color("bright")?;
            } else if self.accept("texture") {
                texture = Some(self.texture()?);
            }
            let (mut dark, mut samples, mut max_dist) = (Color::BLACK, 32, 0.0);
            if self.accept("dark") {
                dark = self.color("dark")?;
                self.expect("samples")?;
                samples = self.int("samples")?.max(0) as u32;
                self.expect("dist")?;
                max_dist = self.float("dist")?;
            }
            Some(ShaderKind::AmbientOcclusion {
                bright,
                texture,
                dark,
                samples,
                max_dist,
            })
        } else if self.accept("mirror") {
            self.expect("refl")?;
            Some(ShaderKind::Mirror {
                color: self.color("refl")?,
            })
        } else if self.accept("glass") {
            self.expect("eta")?;
            let eta = self.float("eta")?;
            self.expect("color")?;
            let color = self.color("color")?;
            let mut absorption_distance = 0.0;
            let mut absorption_color = GRAY;
            // 0.07.2 spelled it `absorbtion`; both are accepted.
            if self.accept("absorption.distance") || self.accept("absorbtion.distance") {
                absorption_distance = self.float("absorption.distance")?;
            }
            if self.accept("absorption.color") || self.accept("absorbtion.color") {
                absorption_color = self.color("absorption.color")?;
            }
            Some(ShaderKind::Glass {
                eta,
                color,
                absorption_distance,
                absorption_color,
            })
        } else if self.accept("shiny") {
            let (diffuse, texture) = self.diffuse_or_texture()?;
            self.expect("refl")?;
            Some(ShaderKind::Shiny {
                diffuse,
                texture,
                shiny: self.float("refl")?,
            })
        } else if self.accept("ward") {
            let (diffuse, texture) = self.diffuse_or_texture()?;
            self.expect("spec")?;
            let specular = self.color("spec")?;
            self.expect("rough")?;
            let roughness_x = self.float("rough x")?;
            let roughness_y = self.float("rough y")?;
            let samples = if self.accept("samples") {
                self.int("samples")?.max(0) as u32
            } else {
                4
            };
            Some(ShaderKind::Ward {
                diffuse,
                texture,
                specular,
                roughness_x,
                roughness_y,
                samples,
            })
        } else if self.accept("view-caustics") {
            Some(ShaderKind::ViewCaustics)
        } else if self.accept("view-irradiance") {
            Some(ShaderKind::ViewIrradiance)
        } else if self.accept("view-global") {
            Some(ShaderKind::ViewGlobal)
        } else if self.accept("constant") {
            self.accept("color");
            Some(ShaderKind::Constant {
                color: self.color("color")?,
            })
        } else if let Some(t) = self.lex.peek().filter(|t| t.is("janino")) {
            return Err(self.reject_java(&t));
        } else if self.accept("id") {
            Some(ShaderKind::ShowInstanceId)
        } else if self.accept("uber") {
            Some(self.uber()?)
        } else {
            let ty = self.unknown_item("shader type")?;
            return self.end_unknown_type("shader type", &ty);
        };
        self.expect("}")?;
        if let Some(kind) = kind {
            let pos = self.pos_of(kw);
            self.add_shader(ShaderDesc { name, pos, kind });
        }
        Ok(())
    }

    fn uber(&mut self) -> PResult<ShaderKind> {
        let mut diffuse = GRAY;
        let mut specular = GRAY;
        let mut diffuse_texture = None;
        let mut specular_texture = None;
        let mut diffuse_blend = 1.0f32;
        let mut specular_blend = None;
        let mut glossyness = 0.0f32;
        let mut samples = 4;
        if self.accept("diff") {
            diffuse = self.color("diff")?;
        }
        if self.accept("diff.texture") {
            diffuse_texture = Some(self.texture()?);
        }
        if self.accept("diff.blend") {
            diffuse_blend = self.float("diff.blend")?;
        }
        if self.accept("refl") || self.accept("spec") {
            specular = self.color("spec")?;
        }
        if let Some(t) = self.lex.peek().filter(|t| t.is("texture")) {
            self.lex.next();
            self.warn_tok(
                &t,
                "uber `texture` is deprecated; use diff.texture and diff.blend",
            );
            diffuse_texture = Some(self.texture()?);
            diffuse_blend = self.float("texture blend")?;
        }
        if self.accept("spec.texture") {
            specular_texture = Some(self.texture()?);
        }
        if self.accept("spec.blend") {
            specular_blend = Some(self.float("spec.blend")?);
        }
        if self.accept("glossy") {
            glossyness = self.float("glossy")?;
        }
        if self.accept("samples") {
            samples = self.int("samples")?.max(0) as u32;
        }
        let diffuse_blend = diffuse_blend.clamp(0.0, 1.0);
        Ok(ShaderKind::Uber {
            diffuse,
            diffuse_texture,
            diffuse_blend,
            specular,
            specular_texture,
            // Sunflow's default for the specular blend is the diffuse blend.
            specular_blend: specular_blend.unwrap_or(diffuse_blend).clamp(0.0, 1.0),
            glossyness: glossyness.clamp(0.0, 1.0),
            samples,
        })
    }

    /// Sunflow's "Unrecognized ..." path: warn and skip exactly one token
    /// (the caller then expects `}`), which is returned.
    pub(super) fn unknown_item(&mut self, what: &str) -> PResult<Token<'a>> {
        let t = self.token(&format!("a {what}"))?;
        let msg = format!("unrecognized {what} {}; ignored", show(Some(t)));
        self.warn_tok(&t, msg);
        Ok(t)
    }

    /// The end of a block whose type `ty` is unknown (warned about and
    /// skipped as Sunflow does): like Sunflow, the block must end here. When
    /// it does not, what follows are the unknown type's parameters, so the
    /// error names the type at its own token, not the missing `}`.
    pub(super) fn end_unknown_type(&mut self, what: &str, ty: &Token) -> PResult<()> {
        match self.lex.peek() {
            Some(t) if t.is("}") => {
                self.lex.next();
                Ok(())
            }
            _ => Err(self.err_tok(ty, format!("unknown {what} {}", show(Some(*ty))))),
        }
    }

    pub(super) fn modifier_block(&mut self, kw: &Token) -> PResult<()> {
        self.expect("{")?;
        self.expect("name")?;
        let name = self.string("a modifier name")?;
        self.expect("type")?;
        let kind = if self.accept("bump") {
            self.expect("texture")?;
            let texture = self.texture()?;
            self.expect("scale")?;
            Some(ModifierKind::Bump {
                texture,
                scale: self.float("bump scale")?,
            })
        } else if self.accept("normalmap") {
            self.expect("texture")?;
            Some(ModifierKind::NormalMap {
                texture: self.texture()?,
            })
        } else if self.accept("perlin") {
            self.expect("function")?;
            let function = self.int("perlin function")?;
            self.expect("size")?;
            let size = self.float("perlin size")?;
            self.expect("scale")?;
            let scale = self.float("perlin scale")?;
            Some(ModifierKind::Perlin {
                function,
                size,
                scale,
            })
        } else {
            let ty = self.unknown_item("modifier type")?;
            return self.end_unknown_type("modifier type", &ty);
        };
        self.expect("}")?;
        if let Some(kind) = kind {
            let pos = self.pos_of(kw);
            self.add_modifier(ModifierDesc { name, pos, kind });
        }
        Ok(())
    }
}
