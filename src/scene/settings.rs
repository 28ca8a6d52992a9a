//! Render-settings statements: `image`, `background`, `filter`, `bucket`,
//! `photons`, `gi`, `lightserver`, `trace-depths`, `override` (Sunflow's `SCParser.parse` top-level statements).
use super::desc::*;
use super::lexer::Token;
use super::parser::{show, FileParser, PResult};

pub(super) fn filter_by_name(name: &[u8]) -> Option<Filter> {
    Some(match name {
        b"box" => Filter::Box,
        b"triangle" => Filter::Triangle,
        b"gaussian" => Filter::Gaussian,
        b"mitchell" => Filter::Mitchell,
        b"catmull-rom" => Filter::CatmullRom,
        b"lanczos" => Filter::Lanczos,
        b"blackman-harris" => Filter::BlackmanHarris,
        b"sinc" => Filter::Sinc,
        b"bspline" => Filter::Bspline,
        _ => return None,
    })
}

pub(super) fn sampler_by_name(name: &[u8]) -> Option<Sampler> {
    Some(match name {
        b"bucket" => Sampler::Bucket,
        b"ipr" => Sampler::Ipr,
        b"fast" => Sampler::Fast,
        b"multipass" => Sampler::Multipass,
        _ => return None,
    })
}

/// `"[reverse|inverse|invert ]order"`; unknown orders are `None`.
pub(super) fn bucket_order(text: &str) -> Option<(BucketOrder, bool)> {
    let parts: Vec<&str> = text.split_ascii_whitespace().collect();
    let (name, reverse) = match parts.as_slice() {
        [p, o] if matches!(*p, "reverse" | "inverse" | "invert") => (*o, true),
        [o] => (*o, false),
        _ => return None,
    };
    let order = match name {
        "hilbert" => BucketOrder::Hilbert,
        "spiral" => BucketOrder::Spiral,
        "column" => BucketOrder::Column,
        "row" => BucketOrder::Row,
        "diagonal" => BucketOrder::Diagonal,
        "random" => BucketOrder::Random,
        _ => return None,
    };
    Some((order, reverse))
}

impl<'a, 'c> FileParser<'a, 'c> {
    pub(super) fn set_filter(&mut self, t: &Token) {
        match filter_by_name(t.text) {
            Some(f) => self.ctx.scene.image.filter = f,
            None => {
                let msg = format!("unrecognized filter {}; using box", show(Some(*t)));
                self.warn_tok(t, msg);
                self.ctx.scene.image.filter = Filter::Box;
            }
        }
    }

    pub(super) fn set_sampler(&mut self, t: &Token) -> PResult<()> {
        match sampler_by_name(t.text) {
            Some(s) => {
                self.ctx.scene.image.sampler = s;
                Ok(())
            }
            None => Err(self.err_tok(
                t,
                format!(
                    "unknown sampler {} (expected bucket, ipr, fast or multipass)",
                    show(Some(*t))
                ),
            )),
        }
    }

    pub(super) fn set_bucket_order(&mut self, t: &Token) {
        match bucket_order(&t.string()) {
            Some((order, reverse)) => {
                self.ctx.scene.bucket.order = order;
                self.ctx.scene.bucket.reverse = reverse;
            }
            None => {
                let msg = format!(
                    "unrecognized bucket order {}; using hilbert",
                    show(Some(*t))
                );
                self.warn_tok(t, msg);
                self.ctx.scene.bucket.order = BucketOrder::Hilbert;
                self.ctx.scene.bucket.reverse = false;
            }
        }
    }

    pub(super) fn image_block(&mut self) -> PResult<()> {
        self.expect("{")?;
        if self.accept("resolution") {
            self.ctx.raw.width = self.positive_int("the image width")?;
            self.ctx.raw.height = self.positive_int("the image height")?;
        }
        if self.accept("sampler") {
            let t = self.token("a sampler name")?;
            self.set_sampler(&t)?;
        }
        if self.accept("aa") {
            self.ctx.raw.aa_min = self.int("aa min")?;
            self.ctx.raw.aa_max = self.int("aa max")?;
        }
        if self.accept("samples") {
            self.ctx.raw.samples = Some(self.int("samples")?);
        }
        if self.accept("contrast") {
            self.ctx.raw.contrast = self.float("contrast")?;
        }
        if self.accept("filter") {
            let t = self.token("a filter name")?;
            self.set_filter(&t);
        }
        if self.accept("jitter") {
            self.ctx.scene.image.jitter = self.boolean("jitter")?;
        }
        if let Some(t) = self.lex.peek().filter(|t| t.is("show-aa")) {
            self.lex.next();
            self.boolean("show-aa")?;
            self.warn_tok(&t, "`show-aa` is deprecated; ignored");
        }
        if self.accept("cache") {
            self.ctx.scene.image.cache = self.boolean("cache")?;
        }
        if let Some(t) = self.lex.peek().filter(|t| t.is("output")) {
            self.lex.next();
            self.token("an output name")?;
            self.warn_tok(
                &t,
                "`output` is deprecated; ignored (the output file is chosen when rendering)",
            );
        }
        self.expect("}")?;
        Ok(())
    }

    pub(super) fn background_block(&mut self, kw: &Token) -> PResult<()> {
        self.expect("{")?;
        self.expect("color")?;
        let c = self.color("background color")?;
        self.expect("}")?;
        if self.ctx.scene.background.is_some() {
            self.warn_tok(
                kw,
                "a second background is ignored (its names are already in use)",
            );
        } else {
            self.ctx.scene.background = Some(c);
        }
        Ok(())
    }

    /// Deprecated top-level `filter <name> [<w> <h>]`.
    pub(super) fn filter_statement(&mut self, kw: &Token) -> PResult<()> {
        let t = self.token("a filter name")?;
        self.set_filter(&t);
        if matches!(
            t.text,
            b"box" | b"gaussian" | b"blackman-harris" | b"sinc" | b"triangle"
        ) {
            self.float("filter width")?;
            self.float("filter height")?;
        }
        self.warn_tok(
            kw,
            "top-level `filter` is deprecated; use `image { filter ... }`",
        );
        Ok(())
    }

    pub(super) fn bucket_statement(&mut self) -> PResult<()> {
        self.ctx.raw.bucket_size = self.int("the bucket size")?;
        let t = self.token("a bucket order")?;
        self.set_bucket_order(&t);
        Ok(())
    }

    pub(super) fn photons_block(&mut self) -> PResult<()> {
        self.expect("{")?;
        let mut emit = None;
        if self.accept("emit") {
            emit = Some(self.int("photons emit")?);
        }
        if let Some(t) = self.lex.peek().filter(|t| t.is("global")) {
            self.lex.next();
            if emit.is_none() {
                self.int("global photons emit")?;
            }
            self.token("a global photon map type")?;
            self.int("global photons gather")?;
            self.float("global photons radius")?;
            self.warn_tok(&t, "`photons { global ... }` is deprecated; use `gi { type irr-cache ... global ... }`; ignored");
        }
        self.expect("caustics")?;
        let emit = match emit {
            Some(e) => e,
            None => self.int("caustics emit")?,
        };
        let map = self.token("a caustic photon map type")?;
        let photons = &mut self.ctx.scene.photons;
        photons.emit = emit.max(0) as u32;
        photons.caustics = if map.is("kd") {
            CausticMap::Kd
        } else {
            CausticMap::None
        };
        let known = map.is("kd") || map.is("none");
        let gather = self.int("caustics gather")?;
        let radius = self.float("caustics radius")?;
        let photons = &mut self.ctx.scene.photons;
        photons.gather = gather.max(0) as u32;
        photons.radius = radius;
        if !known {
            let msg = format!(
                "unrecognized caustic photon map {}; caustics disabled",
                show(Some(map))
            );
            self.warn_tok(&map, msg);
        }
        self.expect("}")?;
        Ok(())
    }

    pub(super) fn gi_block(&mut self) -> PResult<()> {
        self.expect("{")?;
        self.expect("type")?;
        let gi = if self.accept("irr-cache") {
            self.expect("samples")?;
            let samples = self.int("irr-cache samples")?.max(0) as u32;
            self.expect("tolerance")?;
            let tolerance = self.float("irr-cache tolerance")?;
            self.expect("spacing")?;
            let min_spacing = self.float("irr-cache min spacing")?.max(0.001);
            let max_spacing = self.float("irr-cache max spacing")?.max(0.001);
            let mut global = None;
            if self.accept("global") {
                let emit = self.int("global photons emit")?.max(0) as u32;
                let map_tok = self.token("a global photon map type (grid or kd)")?;
                let gather = self.int("global photons gather")?.max(0) as u32;
                let radius = self.float("global photons radius")?;
                let map = match map_tok.text {
                    b"grid" => Some(PhotonMapKind::Grid),
                    b"kd" => Some(PhotonMapKind::Kd),
                    _ => {
                        let msg = format!(
                            "unrecognized global photon map {}; no global map",
                            show(Some(map_tok))
                        );
                        self.warn_tok(&map_tok, msg);
                        None
                    }
                };
                global = map.map(|map| GlobalPhotonMap {
                    emit,
                    map,
                    gather,
                    radius,
                });
            }
            GiSettings::IrrCache {
                samples,
                tolerance,
                min_spacing,
                max_spacing,
                global,
            }
        } else if self.accept("path") {
            self.expect("samples")?;
            let samples = self.int("path samples")?.max(0) as u32;
            if let Some(t) = self.lex.peek().filter(|t| t.is("bounces")) {
                self.lex.next();
                self.int("path bounces")?;
                self.warn_tok(&t, "`bounces` is deprecated (use trace-depths); ignored");
            }
            GiSettings::Path { samples }
        } else if self.accept("fake") {
            self.expect("up")?;
            let up = self.vec3("fake up")?;
            self.expect("sky")?;
            let sky = self.color("fake sky")?;
            self.expect("ground")?;
            let ground = self.color("fake ground")?;
            GiSettings::Fake { up, sky, ground }
        } else if self.accept("igi") {
            self.expect("samples")?;
            let samples = self.int("igi samples")?.max(0) as u32;
            self.expect("sets")?;
            let sets = self.int("igi sets")?.max(1) as u32;
            if !self.accept("b") {
                self.expect("c")?;
            }
            let c = self.float("igi bias")?;
            self.expect("bias-samples")?;
            let bias_samples = self.int("igi bias-samples")?.max(0) as u32;
            GiSettings::Igi {
                samples,
                sets,
                c,
                bias_samples,
            }
        } else if self.accept("ambocc") {
            self.expect("bright")?;
            let bright = self.color("ambocc bright")?;
            self.expect("dark")?;
            let dark = self.color("ambocc dark")?;
            self.expect("samples")?;
            let samples = self.int("ambocc samples")?.max(0) as u32;
            let max_dist = if self.accept("maxdist") {
                self.float("ambocc maxdist")?
            } else {
                0.0
            };
            GiSettings::AmbOcc {
                bright,
                dark,
                samples,
                max_dist,
            }
        } else if self.accept("none") || self.accept("null") {
            GiSettings::None
        } else {
            // Sunflow: warn, skip one token, keep the previous engine.
            let t = self.token("a GI engine type")?;
            let msg = format!("unrecognized GI engine {}; ignored", show(Some(t)));
            self.warn_tok(&t, msg);
            self.expect("}")?;
            return Ok(());
        };
        self.ctx.scene.gi = gi;
        self.expect("}")?;
        Ok(())
    }

    pub(super) fn lightserver_block(&mut self, kw: &Token) -> PResult<()> {
        self.warn_tok(
            kw,
            "`lightserver` is deprecated; only direct-samples and max-depth are used",
        );
        self.expect("{")?;
        if self.accept("shadows") {
            self.boolean("shadows")?;
        }
        if self.accept("direct-samples") {
            self.ctx.default_light_samples = self.int("direct-samples")?.max(0) as u32;
        }
        if self.accept("glossy-samples") {
            self.int("glossy-samples")?;
        }
        if self.accept("max-depth") {
            let d = self.int("max-depth")?;
            self.ctx.scene.trace_depths = TraceDepths {
                diffuse: 1,
                reflection: (d.saturating_sub(1)).max(0) as u32,
                refraction: 0,
            };
        }
        if self.accept("global") {
            self.boolean("global")?;
            self.int("global")?;
            self.int("global")?;
            self.int("global")?;
            self.float("global")?;
        }
        if self.accept("caustics") {
            self.boolean("caustics")?;
            self.int("caustics")?;
            self.float("caustics")?;
            self.int("caustics")?;
            self.float("caustics")?;
        }
        if self.accept("irr-cache") {
            self.int("irr-cache")?;
            self.float("irr-cache")?;
            self.float("irr-cache")?;
            self.float("irr-cache")?;
        }
        self.expect("}")?;
        Ok(())
    }

    pub(super) fn trace_depths_block(&mut self) -> PResult<()> {
        self.expect("{")?;
        if self.accept("diff") {
            self.ctx.scene.trace_depths.diffuse = self.int("diff depth")?.max(0) as u32;
        }
        if self.accept("refl") {
            self.ctx.scene.trace_depths.reflection = self.int("refl depth")?.max(0) as u32;
        }
        if self.accept("refr") {
            self.ctx.scene.trace_depths.refraction = self.int("refr depth")?.max(0) as u32;
        }
        self.expect("}")?;
        Ok(())
    }

    /// `override <shader> <photons>`: resolved at the end (it is an option,
    /// so a shader declared later counts), `none` disables it.
    pub(super) fn override_statement(&mut self, kw: &Token) -> PResult<()> {
        let name = self.string("a shader name after `override`")?;
        let photons = self.boolean("override photons")?;
        let pos = self.pos_of(kw);
        self.ctx.override_req = Some((name, photons, pos));
        Ok(())
    }
}
