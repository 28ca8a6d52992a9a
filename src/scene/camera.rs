//! `camera { type ... }` (Sunflow's `SCParser.parseCamera`), including motion steps in the 0.07.3
//! form (`steps N times t0 t1`) and the 0.07.2 form (no `times`).
use super::desc::*;
use super::lexer::Token;
use super::parser::{show, FileParser, PResult};
use glam::{Mat4, Vec2, Vec3};

/// Sunflow's look-at: w = normalize(eye − target), u = normalize(up × w),
/// v = w × u; camera-to-world has columns (u, v, w, eye).
pub fn look_at(eye: Vec3, target: Vec3, up: Vec3) -> Option<Mat4> {
    let w = (eye - target).normalize_or_zero();
    let u = up.cross(w).normalize_or_zero();
    if w == Vec3::ZERO || u == Vec3::ZERO {
        return None;
    }
    let v = w.cross(u);
    Some(Mat4::from_cols(
        u.extend(0.0),
        v.extend(0.0),
        w.extend(0.0),
        eye.extend(1.0),
    ))
}

impl<'a, 'c> FileParser<'a, 'c> {
    pub(super) fn camera_block(&mut self, kw: &Token) -> PResult<()> {
        self.expect("{")?;
        self.expect("type")?;
        let lens_tok = self.token("a camera type")?;
        let mut shutter = (0.0, 0.0);
        if self.accept("shutter") {
            shutter = (self.float("shutter open")?, self.float("shutter close")?);
        }
        let transform = self.camera_transform()?;
        let lens = match lens_tok.text {
            b"pinhole" | b"thinlens" => {
                self.expect("fov")?;
                let fov = self.float("fov")?;
                self.expect("aspect")?;
                let aspect = self.float("aspect")?;
                let mut shift = Vec2::ZERO;
                if self.accept("shift") {
                    shift = Vec2::new(self.float("shift x")?, self.float("shift y")?);
                }
                if lens_tok.is("pinhole") {
                    Lens::Pinhole { fov, aspect, shift }
                } else {
                    self.expect("fdist")?;
                    let focus_distance = self.float("fdist")?;
                    self.expect("lensr")?;
                    let lens_radius = self.float("lensr")?;
                    let lens_sides = if self.accept("sides") {
                        self.int("sides")?.max(0) as u32
                    } else {
                        0
                    };
                    let lens_rotation = if self.accept("rotation") {
                        self.float("rotation")?
                    } else {
                        0.0
                    };
                    Lens::Thinlens {
                        fov,
                        aspect,
                        shift,
                        focus_distance,
                        lens_radius,
                        lens_sides,
                        lens_rotation,
                    }
                }
            }
            b"spherical" => Lens::Spherical,
            b"fisheye" => Lens::Fisheye,
            _ => {
                // Sunflow: warning, one token skipped, no camera created.
                let msg = format!(
                    "unrecognized camera type {}; no camera created",
                    show(Some(lens_tok))
                );
                self.warn_tok(&lens_tok, msg);
                self.lex.next();
                return self.end_unknown_type("camera type", &lens_tok);
            }
        };
        self.expect("}")?;
        // The last camera block wins, as Sunflow's `camera` option does.
        self.ctx.scene.camera = Some(CameraDesc {
            pos: self.pos_of(kw),
            lens,
            shutter,
            transform,
        });
        Ok(())
    }

    fn camera_transform(&mut self) -> PResult<Transform> {
        let Some(t) = self.lex.peek() else {
            return Err(self.expected("`transform`, `eye` or `steps`", None));
        };
        if !t.is("steps") {
            return Ok(Transform::Static(self.camera_matrix(false)?));
        }
        self.lex.next();
        let n = self.count("camera motion steps")?;
        if n == 0 {
            return Err(self.err_tok(&t, "motion blur needs at least one step"));
        }
        // 0.07.2 wrote no `times`; its steps then span the time range 0..1.
        let times = if self.accept("times") {
            (self.float("times")?, self.float("times")?)
        } else {
            (0.0, 1.0)
        };
        let mut steps = Vec::with_capacity(self.capacity_for(n, 4));
        for _ in 0..n {
            steps.push(self.camera_matrix(true)?);
        }
        Ok(if n == 1 {
            Transform::Static(steps[0])
        } else {
            Transform::Motion { times, steps }
        })
    }

    /// `transform <matrix>` or `eye target up` (braced when a motion step).
    fn camera_matrix(&mut self, step: bool) -> PResult<Mat4> {
        if self.accept("transform") {
            return self.matrix();
        }
        if step {
            self.expect("{")?;
        }
        let eye_tok = match self.lex.next() {
            Some(t) if t.is("eye") => t,
            other => return Err(self.expected("`transform` or `eye`", other)),
        };
        let eye = self.vec3("eye")?;
        self.expect("target")?;
        let target = self.vec3("target")?;
        self.expect("up")?;
        let up = self.vec3("up")?;
        if step {
            self.expect("}")?;
        }
        look_at(eye, target, up).ok_or_else(|| {
            self.err_tok(
                &eye_tok,
                "camera eye equals target, or up is parallel to the view direction",
            )
        })
    }
}
