//! `light { type ... }` (Sunflow's `SCParser.parseLightBlock`).
use super::desc::*;
use super::lexer::Token;
use super::parser::{FileParser, PResult, Search};
use glam::Vec3;

impl<'a, 'c> FileParser<'a, 'c> {
    /// The parser default for light sample counts, with Sunflow's warning.
    fn default_samples(&mut self, at: &Token, what: &str) -> u32 {
        let n = self.ctx.default_light_samples;
        self.warn_tok(at, format!("{what}: `samples` not given; using {n}"));
        n
    }

    pub(super) fn light_block(&mut self, kw: &Token) -> PResult<()> {
        self.expect("{")?;
        let ty = self.expect("type")?;
        let pos = self.pos_of(kw);
        let (name, kind) = if self.accept("mesh") {
            self.warn_tok(&ty, "light type `mesh` is deprecated; use meshlight");
            self.expect("name")?;
            let name = self.string("a light name")?;
            self.expect("emit")?;
            let radiance = self.color("emit")?;
            let samples = if self.accept("samples") {
                self.int("samples")?.max(0) as u32
            } else {
                self.default_samples(&ty, "mesh light")
            };
            let mesh = self.legacy_mesh(&name, false)?;
            (
                name,
                LightKind::Mesh {
                    radiance,
                    samples,
                    points: mesh.points,
                    triangles: mesh.triangles,
                },
            )
        } else if self.accept("point") {
            let power = if self.accept("power") {
                self.warn_tok(
                    &ty,
                    "point light `power <color>` is deprecated; use `color <c> power <p>`",
                );
                self.color("power")?
            } else {
                self.expect("color")?;
                let c = self.color("color")?;
                self.expect("power")?;
                c.scaled(self.float("power")?)
            };
            self.expect("p")?;
            let center = self.vec3("light position")?;
            (
                self.unique_name("pointlight"),
                LightKind::Point { center, power },
            )
        } else if self.accept("spherical") {
            self.expect("color")?;
            let c = self.color("color")?;
            self.expect("radiance")?;
            let radiance = c.scaled(self.float("radiance")?);
            self.expect("center")?;
            let center = self.vec3("center")?;
            self.expect("radius")?;
            let radius = self.float("radius")?;
            self.expect("samples")?;
            let samples = self.int("samples")?.max(0) as u32;
            (
                self.unique_name("spherelight"),
                LightKind::Spherical {
                    radiance,
                    center,
                    radius,
                    samples,
                },
            )
        } else if self.accept("directional") {
            self.expect("source")?;
            let source = self.vec3("source")?;
            self.expect("target")?;
            let target = self.vec3("target")?;
            self.expect("radius")?;
            let radius = self.float("radius")?;
            self.expect("emit")?;
            let emit = self.color("emit")?;
            let radiance = if self.accept("intensity") {
                emit.scaled(self.float("intensity")?)
            } else {
                self.warn_tok(
                    &ty,
                    "directional light without `intensity` is deprecated; the colour is used as is",
                );
                emit
            };
            let dir = target - source;
            if dir.length_squared() == 0.0 {
                return Err(self.err_tok(
                    &ty,
                    "directional light: source and target are the same point",
                ));
            }
            (
                self.unique_name("dirlight"),
                LightKind::Directional {
                    source,
                    dir,
                    radius,
                    radiance,
                },
            )
        } else if self.accept("ibl") {
            self.expect("image")?;
            let f = self.token("an image file name")?;
            let image = self.resolve_file(&f, Search::Texture, "IBL image")?;
            self.expect("center")?;
            let center = self.vec3("center")?;
            self.expect("up")?;
            let up = self.vec3("up")?;
            self.expect("lock")?;
            let lock = self.boolean("lock")?;
            let samples = if self.accept("samples") {
                self.int("samples")?.max(0) as u32
            } else {
                self.default_samples(&ty, "ibl light")
            };
            let low_samples = if self.accept("lowsamples") {
                self.int("lowsamples")?.max(0) as u32
            } else {
                samples
            };
            (
                self.unique_name("ibl"),
                LightKind::Ibl {
                    image,
                    center,
                    up,
                    lock,
                    samples,
                    low_samples,
                },
            )
        } else if self.accept("meshlight") {
            self.expect("name")?;
            let name = self.string("a light name")?;
            self.expect("emit")?;
            let emit = self.color("emit")?;
            let radiance = if self.accept("radiance") {
                emit.scaled(self.float("radiance")?)
            } else {
                self.warn_tok(
                    &ty,
                    "meshlight without `radiance` is deprecated; the colour is used as is",
                );
                emit
            };
            let samples = if self.accept("samples") {
                self.int("samples")?.max(0) as u32
            } else {
                self.default_samples(&ty, "meshlight")
            };
            self.expect("points")?;
            let np = self.count("points")?;
            let points = self.vec3_array(np, "points")?;
            self.expect("triangles")?;
            let nt = self.count("triangles")?;
            let triangles = self.triangle_array(nt, np, &name)?;
            (
                name,
                LightKind::Mesh {
                    radiance,
                    samples,
                    points,
                    triangles,
                },
            )
        } else if self.accept("sunsky") {
            self.expect("up")?;
            let up = self.vec3("up")?;
            self.expect("east")?;
            let east = self.vec3("east")?;
            self.expect("sundir")?;
            let sun_dir = self.vec3("sundir")?;
            self.expect("turbidity")?;
            let turbidity = self.float("turbidity")?;
            let samples = if self.accept("samples") {
                self.int("samples")?.max(0) as u32
            } else {
                64
            };
            let (mut ground_extend_sky, mut ground_color) = (false, Color::BLACK);
            if self.accept("ground.extendsky") {
                ground_extend_sky = self.boolean("ground.extendsky")?;
            } else if self.accept("ground.color") {
                ground_color = self.color("ground.color")?;
            }
            if up.length_squared() == 0.0
                || east.length_squared() == 0.0
                || sun_dir.length_squared() == 0.0
            {
                return Err(
                    self.err_tok(&ty, "sunsky: up, east and sundir must not be zero vectors")
                );
            }
            let kind = LightKind::Sunsky {
                up,
                east,
                sun_dir,
                turbidity,
                samples,
                ground_extend_sky,
                ground_color,
            };
            (self.unique_name("sunsky"), kind)
        } else if self.accept("cornellbox") {
            let kind = self.cornell_box()?;
            (self.unique_name("cornellbox"), kind)
        } else {
            let ty = self.unknown_item("light type")?;
            return self.end_unknown_type("light type", &ty);
        };
        self.expect("}")?;
        self.add_light(LightDesc { name, pos, kind });
        Ok(())
    }

    /// The body of `cornellbox` (light in 0.07.3, object in 0.07.2).
    pub(super) fn cornell_box(&mut self) -> PResult<LightKind> {
        self.expect("corner0")?;
        let corner0: Vec3 = self.vec3("corner0")?;
        self.expect("corner1")?;
        let corner1 = self.vec3("corner1")?;
        self.expect("left")?;
        let left = self.color("left")?;
        self.expect("right")?;
        let right = self.color("right")?;
        self.expect("top")?;
        let top = self.color("top")?;
        self.expect("bottom")?;
        let bottom = self.color("bottom")?;
        self.expect("back")?;
        let back = self.color("back")?;
        self.expect("emit")?;
        let radiance = self.color("emit")?;
        let samples = if self.accept("samples") {
            self.int("samples")?.max(0) as u32
        } else {
            16
        };
        Ok(LightKind::CornellBox {
            corner0,
            corner1,
            left,
            right,
            top,
            bottom,
            back,
            radiance,
            samples,
        })
    }
}
