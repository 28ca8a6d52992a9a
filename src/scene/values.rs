//! Shared productions: colours, matrices, transforms, name lists and the
//! counted number arrays of meshes (the hot path for big scenes).
use super::color;
use super::desc::{Color, SourcePos, Transform};
use super::lexer::Token;
use super::num;
use super::parser::{show, FileParser, PResult};
use glam::{Mat4, Vec2, Vec3};

impl<'a, 'c> FileParser<'a, 'c> {
    /// `<color>`: bare linear RGB or `{ <space> <values> }` (Sunflow's `SCParser.parseColor`).
    pub fn color(&mut self, what: &str) -> PResult<Color> {
        if !self.accept("{") {
            return Ok(Color::new(
                self.float(what)?,
                self.float(what)?,
                self.float(what)?,
            ));
        }
        let c = self.color_in_space()?;
        self.expect("}")?;
        Ok(c)
    }

    /// `<space> <values>`: the inside of a braced colour (and a `.sca` colour).
    pub fn color_in_space(&mut self) -> PResult<Color> {
        let what = "a colour value";
        let space = self.token("a colour space")?;
        let c = match space.text {
            b"sRGB nonlinear" => {
                let (r, g, b) = (self.float(what)?, self.float(what)?, self.float(what)?);
                Color::new(color::srgb_decode(r), color::srgb_decode(g), color::srgb_decode(b))
            }
            b"sRGB linear" => Color::new(self.float(what)?, self.float(what)?, self.float(what)?),
            b"XYZ" => {
                let (x, y, z) = (self.float(what)?, self.float(what)?, self.float(what)?);
                color::xyz_to_rgb(x as f64, y as f64, z as f64)
            }
            b"blackbody" => {
                let k = self.float("a blackbody temperature")?;
                if k <= 0.0 {
                    return Err(self.err_tok(&space, format!("blackbody temperature must be positive, found {k}")));
                }
                color::blackbody(k)
            }
            t if t.starts_with(b"spectrum") => self.spectrum(&space)?,
            _ => {
                return Err(self.err_tok(
                    &space,
                    format!(
                        "unknown colour space {} (expected \"sRGB nonlinear\", \"sRGB linear\", XYZ, blackbody or \"spectrum <min> <max>\")",
                        show(Some(space))
                    ),
                ))
            }
        };
        if !(c.r.is_finite() && c.g.is_finite() && c.b.is_finite()) {
            return Err(self.err_tok(&space, "the colour is not a finite number"));
        }
        Ok(c)
    }

    fn spectrum(&mut self, space: &Token<'a>) -> PResult<Color> {
        let text = space.string();
        let parts: Vec<&str> = text.split_ascii_whitespace().collect();
        let range = match parts.as_slice() {
            ["spectrum", lo, hi] => {
                num::parse_f32(lo.as_bytes()).zip(num::parse_f32(hi.as_bytes()))
            }
            _ => None,
        };
        let Some((lo, hi)) = range.filter(|(lo, hi)| lo.is_finite() && hi.is_finite() && lo < hi)
        else {
            return Err(self.err_tok(
                space,
                format!(
                    "expected \"spectrum <min nm> <max nm>\" with min < max, found {}",
                    show(Some(*space))
                ),
            ));
        };
        let n = self.count("the number of spectrum samples")?;
        if n < 2 {
            return Err(self.err_tok(
                space,
                format!("a spectrum needs at least 2 samples, found {n}"),
            ));
        }
        let mut data = Vec::with_capacity(self.capacity_for(n, 1));
        for i in 0..n {
            data.push(self.item(i, n, "spectrum samples")?);
        }
        Ok(color::regular_spectrum(lo, hi, &data))
    }

    /// `<matrix>`: `row` ×16, `col` ×16, or `{ op* }` composed in written order.
    pub fn matrix(&mut self) -> PResult<Mat4> {
        if let Some(t) = self.lex.peek() {
            if t.is("row") || t.is("col") {
                self.lex.next();
                let mut d = [0f32; 16];
                for (i, v) in d.iter_mut().enumerate() {
                    *v = self.item(i, 16, "matrix elements")?;
                }
                let m = if t.is("row") {
                    Mat4::from_cols_array(&d).transpose()
                } else {
                    Mat4::from_cols_array(&d)
                };
                return self.affine(m, &t);
            }
        }
        match self.lex.next() {
            Some(t) if t.is("{") => {}
            other => return Err(self.expected("a matrix (`row`, `col` or `{`)", other)),
        }
        let mut m = Mat4::IDENTITY;
        loop {
            let t = self.token("a transformation or `}`")?;
            let op = match t.text {
                b"}" => return Ok(m),
                b"translate" => Mat4::from_translation(self.vec3("translate")?),
                b"scaleu" => Mat4::from_scale(Vec3::splat(self.float("scaleu")?)),
                b"scale" => Mat4::from_scale(self.vec3("scale")?),
                // Documented by the Sunflow manual, ignored by Sunflow itself;
                // we implement them.
                b"scalex" => Mat4::from_scale(Vec3::new(self.float("scalex")?, 1.0, 1.0)),
                b"scaley" => Mat4::from_scale(Vec3::new(1.0, self.float("scaley")?, 1.0)),
                b"scalez" => Mat4::from_scale(Vec3::new(1.0, 1.0, self.float("scalez")?)),
                b"rotatex" => Mat4::from_rotation_x(self.float("rotatex")?.to_radians()),
                b"rotatey" => Mat4::from_rotation_y(self.float("rotatey")?.to_radians()),
                b"rotatez" => Mat4::from_rotation_z(self.float("rotatez")?.to_radians()),
                b"rotate" => {
                    let axis = self.vec3("rotate")?;
                    let deg = self.float("rotate")?;
                    if axis.length_squared() == 0.0 || !axis.length_squared().is_finite() {
                        return Err(self.err_tok(&t, "rotate: the axis must not be zero"));
                    }
                    Mat4::from_axis_angle(axis.normalize(), deg.to_radians())
                }
                _ => {
                    // Sunflow skips the token and goes on, so the op's
                    // arguments are skipped one by one as well.
                    let msg = format!("unrecognized transformation {}; ignored", show(Some(t)));
                    self.warn_tok(&t, msg);
                    continue;
                }
            };
            m = op * m;
        }
    }

    /// Require the bottom row 0 0 0 1. Deliberately lenient by 1e-6 (Sunflow
    /// compares exactly); the row is then set exactly.
    fn affine(&self, mut m: Mat4, at: &Token) -> PResult<Mat4> {
        let row = m.row(3);
        let ok = (row - glam::Vec4::new(0.0, 0.0, 0.0, 1.0))
            .abs()
            .max_element()
            <= 1e-6;
        if !ok {
            return Err(self.err_tok(
                at,
                format!(
                    "matrix is not affine: its bottom row is {} {} {} {}, not 0 0 0 1",
                    row.x, row.y, row.z, row.w
                ),
            ));
        }
        m.x_axis.w = 0.0;
        m.y_axis.w = 0.0;
        m.z_axis.w = 0.0;
        m.w_axis.w = 1.0;
        Ok(m)
    }

    /// `<mtransform>` after `transform`: a matrix, or `steps N times t0 t1`
    /// and N matrices, each optionally preceded by the word `transform` (the
    /// manual's form). One step is a static transform.
    pub fn mtransform(&mut self) -> PResult<Transform> {
        let Some(t) = self.lex.peek() else {
            return Err(self.expected("a matrix or `steps`", None));
        };
        if !t.is("steps") {
            return Ok(Transform::Static(self.matrix()?));
        }
        self.lex.next();
        let n = self.count("motion steps")?;
        if n == 0 {
            return Err(self.err_tok(&t, "motion blur needs at least one step"));
        }
        self.expect("times")?;
        let times = (self.float("times")?, self.float("times")?);
        let mut steps = Vec::with_capacity(self.capacity_for(n, 4));
        for _ in 0..n {
            self.accept("transform");
            steps.push(self.matrix()?);
        }
        Ok(if n == 1 {
            Transform::Static(steps[0])
        } else {
            Transform::Motion { times, steps }
        })
    }

    /// `<plural> N name×N | <singular> name`, or nothing.
    pub fn name_list(
        &mut self,
        plural: &str,
        singular: &str,
    ) -> PResult<Option<Vec<(String, SourcePos)>>> {
        if self.accept(plural) {
            let n = self.count(plural)?;
            let mut v = Vec::with_capacity(self.capacity_for(n, 1));
            for _ in 0..n {
                let t = self.token(&format!("a name in the `{plural}` list"))?;
                v.push((t.string(), self.pos_of(&t)));
            }
            Ok(Some(v))
        } else if self.accept(singular) {
            let t = self.token(&format!("a name after `{singular}`"))?;
            Ok(Some(vec![(t.string(), self.pos_of(&t))]))
        } else {
            Ok(None)
        }
    }

    // ---- counted arrays --------------------------------------------------

    /// Element `i` of `n` of a number list.
    #[inline]
    pub fn item(&mut self, i: usize, n: usize, what: &str) -> PResult<f32> {
        let t = self.lex.next();
        if let Some(tok) = t {
            if let Some(v) = num::parse_f32(tok.text) {
                if v.is_finite() {
                    return Ok(v);
                }
            }
        }
        Err(self.item_error(t, i, n, what, "a finite number"))
    }

    #[cold]
    fn item_error(
        &self,
        t: Option<Token>,
        i: usize,
        n: usize,
        what: &str,
        kind: &str,
    ) -> super::SceneError {
        self.expected(&format!("{kind} ({what}: value {} of {n})", i + 1), t)
    }

    #[inline]
    pub fn int_item(&mut self, i: usize, n: usize, what: &str) -> PResult<i32> {
        let t = self.lex.next();
        if let Some(v) = t.and_then(|t| num::parse_i32(t.text)) {
            return Ok(v);
        }
        Err(self.item_error(t, i, n, what, "an integer"))
    }

    /// `n` points (3 numbers each).
    pub fn vec3_array(&mut self, n: usize, what: &str) -> PResult<Vec<Vec3>> {
        let total = n.saturating_mul(3);
        let mut v = Vec::with_capacity(self.capacity_for(n, 3));
        for i in 0..n {
            let x = self.item(3 * i, total, what)?;
            let y = self.item(3 * i + 1, total, what)?;
            let z = self.item(3 * i + 2, total, what)?;
            v.push(Vec3::new(x, y, z));
        }
        Ok(v)
    }

    /// `n` uv pairs.
    pub fn vec2_array(&mut self, n: usize, what: &str) -> PResult<Vec<Vec2>> {
        let total = n.saturating_mul(2);
        let mut v = Vec::with_capacity(self.capacity_for(n, 2));
        for i in 0..n {
            let x = self.item(2 * i, total, what)?;
            let y = self.item(2 * i + 1, total, what)?;
            v.push(Vec2::new(x, y));
        }
        Ok(v)
    }

    /// `n` triangles of 0-based indices, each checked against `points`.
    pub fn triangle_array(
        &mut self,
        n: usize,
        points: usize,
        object: &str,
    ) -> PResult<Vec<[u32; 3]>> {
        let total = n.saturating_mul(3);
        let mut v = Vec::with_capacity(self.capacity_for(n, 3));
        for i in 0..n {
            let mut tri = [0u32; 3];
            for (k, slot) in tri.iter_mut().enumerate() {
                let idx = self.int_item(3 * i + k, total, "triangles")?;
                if idx < 0 || idx as usize >= points {
                    let (l, c) = self.lex.last_position();
                    return Err(self.err_at(
                        l,
                        c,
                        format!("object \"{object}\": triangle {i} uses point {idx}, but there are only {points} points"),
                    ));
                }
                *slot = idx as u32;
            }
            v.push(tri);
        }
        Ok(v)
    }
}
