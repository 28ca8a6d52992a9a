//! Parser core: shared state across a scene and its includes, token helpers,
//! the top-level statement loop, includes and the final fix-ups.
//!
//! Policy where Sunflow is lenient or broken (deliberate):
//! - An error inside an included file is fatal and names that file and line
//!   (Sunflow silently renders the part of the scene read before the error;
//!   a render farm should not bill for half a scene).
//! - Unknown top-level tokens, unknown block items, undeclared names and
//!   duplicate names are warnings, as in Sunflow; the first declaration wins.
//! - Bad numbers, end of file, unknown colour spaces and non-affine matrices
//!   are errors (uncaught exceptions in Sunflow). Non-finite numbers (`NaN`,
//!   `Infinity`, overflow) are errors too: they would poison the renderer.
//! - Missing referenced files are errors by default (Sunflow crashes at render
//!   time); [`ParseOptions::require_files`] turns them into warnings.
//! - An unknown `sampler` is an error (Sunflow then renders nothing at all).
use super::desc::*;
use super::lexer::{Lexer, Token};
use super::num;
use super::paths::{parent_dir, Sandbox};
use super::SceneError;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

/// Includes may nest this deep (the top-level file is depth 0).
pub const MAX_INCLUDE_DEPTH: usize = 16;

#[derive(Clone, Debug)]
pub struct ParseOptions {
    /// Referenced textures, meshes and particle files must exist (default true).
    pub require_files: bool,
}

impl Default for ParseOptions {
    fn default() -> Self {
        ParseOptions {
            require_files: true,
        }
    }
}

/// What a name in Sunflow's single global namespace refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Named {
    Shader(usize),
    Modifier(usize),
    Geometry(usize),
    Instance,
    Light,
}

/// Options whose effective value depends on others, clamped at the end.
pub(super) struct RawOptions {
    pub width: i32,
    pub height: i32,
    pub aa_min: i32,
    pub aa_max: i32,
    pub samples: Option<i32>,
    pub contrast: f32,
    pub bucket_size: i32,
}

/// State shared by the top-level file and all its includes.
pub(super) struct Ctx {
    pub scene: Scene,
    pub names: HashMap<String, Named>,
    pub sandbox: Sandbox,
    pub include_dirs: Vec<String>,
    pub texture_dirs: Vec<String>,
    pub parser_count: u32,
    /// `lightserver { direct-samples }`: default for mesh/ibl light samples.
    pub default_light_samples: u32,
    pub raw: RawOptions,
    pub override_req: Option<(String, bool, SourcePos)>,
    /// Canonical paths of the files being parsed (include cycle detection).
    pub stack: Vec<PathBuf>,
    pub opts: ParseOptions,
    /// `.sca`: cameras by name (the `camera` option picks one).
    pub cameras: HashMap<String, CameraDesc>,
    /// `.sca`: the name of the `background` geometry, if one was declared.
    pub background_geometry: Option<String>,
    /// `.sca`: every `gi.*` option seen so far (they merge across commits).
    pub gi_options: HashMap<String, super::sca_params::PValue>,
    seen_files: HashSet<AssetPath>,
}

/// Where to look for a named file.
#[derive(Clone, Copy)]
pub(super) enum Search {
    /// Scene files: these must always exist.
    Include,
    /// Mesh files, found through the include search path.
    IncludeAsset,
    Texture,
    /// Relative to the current file's folder only.
    Local,
}

/// One file being parsed.
pub(super) struct FileParser<'a, 'c> {
    pub ctx: &'c mut Ctx,
    pub lex: Lexer<'a>,
    /// Root-relative name of this file.
    pub file: String,
    /// Root-relative folder of this file.
    pub dir: String,
    /// The `@sc_<n>` number of this parser instance.
    pub prefix: u32,
    counters: HashMap<String, u32>,
}

pub(super) type PResult<T> = Result<T, SceneError>;

/// A token for messages: quoted, shortened.
pub(super) fn show(t: Option<Token>) -> String {
    match t {
        None => "end of file".to_string(),
        Some(t) => {
            let s = t.string();
            if s.chars().count() > 40 {
                format!("`{}…`", s.chars().take(40).collect::<String>())
            } else {
                format!("`{s}`")
            }
        }
    }
}

impl<'a, 'c> FileParser<'a, 'c> {
    pub fn new(ctx: &'c mut Ctx, src: &'a [u8], file: &AssetPath) -> Self {
        ctx.parser_count += 1;
        let prefix = ctx.parser_count;
        FileParser {
            ctx,
            lex: Lexer::new(src),
            file: file.0.clone(),
            dir: parent_dir(file),
            prefix,
            counters: HashMap::new(),
        }
    }

    // ---- positions, errors, warnings -------------------------------------

    pub fn pos_of(&self, t: &Token) -> SourcePos {
        SourcePos {
            file: self.file.clone(),
            line: t.line,
            column: t.column,
        }
    }

    pub fn err_at(&self, line: u32, column: u32, message: impl Into<String>) -> SceneError {
        SceneError {
            file: self.file.clone(),
            line,
            column,
            message: message.into(),
        }
    }

    pub fn err_tok(&self, t: &Token, message: impl Into<String>) -> SceneError {
        self.err_at(t.line, t.column, message)
    }

    pub fn err_pos(&self, p: &SourcePos, message: impl Into<String>) -> SceneError {
        SceneError {
            file: p.file.clone(),
            line: p.line,
            column: p.column,
            message: message.into(),
        }
    }

    /// "expected X, found Y" at Y (or at the end of the file).
    pub fn expected(&self, what: &str, found: Option<Token>) -> SceneError {
        let msg = format!("expected {what}, found {}", show(found));
        match found {
            Some(t) => self.err_tok(&t, msg),
            None => {
                let (l, c) = self.lex.end_position();
                self.err_at(l, c, msg)
            }
        }
    }

    pub fn warn_at(&mut self, line: u32, column: u32, message: impl Into<String>) {
        self.ctx.scene.warnings.push(Warning {
            file: self.file.clone(),
            line,
            column,
            message: message.into(),
        });
    }

    pub fn warn_tok(&mut self, t: &Token, message: impl Into<String>) {
        self.warn_at(t.line, t.column, message)
    }

    pub fn warn_pos(&mut self, p: &SourcePos, message: impl Into<String>) {
        let w = Warning {
            file: p.file.clone(),
            line: p.line,
            column: p.column,
            message: message.into(),
        };
        self.ctx.scene.warnings.push(w);
    }

    // ---- tokens and scalars ----------------------------------------------

    pub fn token(&mut self, what: &str) -> PResult<Token<'a>> {
        match self.lex.next() {
            Some(t) => Ok(t),
            None => Err(self.expected(what, None)),
        }
    }

    pub fn expect(&mut self, kw: &str) -> PResult<Token<'a>> {
        match self.lex.next() {
            Some(t) if t.is(kw) => Ok(t),
            other => Err(self.expected(&format!("`{kw}`"), other)),
        }
    }

    #[inline]
    pub fn accept(&mut self, kw: &str) -> bool {
        self.lex.accept(kw)
    }

    pub fn string(&mut self, what: &str) -> PResult<String> {
        Ok(self.token(what)?.string())
    }

    #[inline]
    pub fn int(&mut self, what: &str) -> PResult<i32> {
        let t = self.lex.next();
        match t.and_then(|t| num::parse_i32(t.text)) {
            Some(v) => Ok(v),
            None => Err(self.expected(&format!("an integer for {what}"), t)),
        }
    }

    /// A positive integer (image sizes: Sunflow would render nothing, or
    /// divide by it, for zero or less).
    pub fn positive_int(&mut self, what: &str) -> PResult<i32> {
        let t = self.lex.next();
        match t.and_then(|t| num::parse_i32(t.text)) {
            Some(v) if v > 0 => Ok(v),
            Some(v) => {
                Err(self.err_tok(&t.unwrap(), format!("{what} must be positive, found {v}")))
            }
            None => Err(self.expected(&format!("an integer for {what}"), t)),
        }
    }

    /// A non-negative count.
    pub fn count(&mut self, what: &str) -> PResult<usize> {
        let t = self.lex.next();
        match t.and_then(|t| num::parse_i32(t.text)) {
            Some(v) if v >= 0 => Ok(v as usize),
            _ => Err(self.expected(&format!("a count (a non-negative integer) for {what}"), t)),
        }
    }

    #[inline]
    pub fn float(&mut self, what: &str) -> PResult<f32> {
        let t = self.lex.next();
        match t.and_then(|t| num::parse_f32(t.text)) {
            Some(v) if v.is_finite() => Ok(v),
            Some(_) => Err(self.err_tok(
                &t.unwrap(),
                format!("expected a finite number for {what}, found {}", show(t)),
            )),
            None => Err(self.expected(&format!("a number for {what}"), t)),
        }
    }

    pub fn boolean(&mut self, what: &str) -> PResult<bool> {
        Ok(num::parse_bool(
            self.token(&format!("a boolean for {what}"))?.text,
        ))
    }

    pub fn vec3(&mut self, what: &str) -> PResult<glam::Vec3> {
        Ok(glam::Vec3::new(
            self.float(what)?,
            self.float(what)?,
            self.float(what)?,
        ))
    }

    /// An upper bound for how many values of at least 2 bytes each can still
    /// follow, so that a huge count never allocates before the data is seen.
    pub fn capacity_for(&self, n: usize, per_item: usize) -> usize {
        let left = self.lex.remaining() / (2 * per_item.max(1)) + 1;
        n.min(left)
    }

    // ---- names ------------------------------------------------------------

    /// Sunflow's generated names: `@sc_<parser>::<kind>_<k>`, k counting
    /// per kind within one file.
    pub fn unique_name(&mut self, kind: &str) -> String {
        let k = self.counters.entry(kind.to_string()).or_insert(0);
        *k += 1;
        format!("@sc_{}::{}_{}", self.prefix, kind, k)
    }

    /// Claim `name` in the global namespace; a taken name is a warning and the
    /// new declaration is dropped (the first one wins, as in Sunflow).
    pub fn claim(&mut self, name: &str, pos: &SourcePos, what: Named, kind: &str) -> bool {
        if self.ctx.names.contains_key(name) {
            self.warn_pos(
                pos,
                format!("name \"{name}\" is already in use; this {kind} is ignored"),
            );
            false
        } else {
            self.ctx.names.insert(name.to_string(), what);
            true
        }
    }

    pub fn add_shader(&mut self, s: ShaderDesc) {
        let i = self.ctx.scene.shaders.len();
        if self.claim(&s.name.clone(), &s.pos, Named::Shader(i), "shader") {
            self.ctx.scene.shaders.push(s);
        }
    }

    pub fn add_modifier(&mut self, m: ModifierDesc) {
        let i = self.ctx.scene.modifiers.len();
        if self.claim(&m.name.clone(), &m.pos, Named::Modifier(i), "modifier") {
            self.ctx.scene.modifiers.push(m);
        }
    }

    pub fn add_geometry(&mut self, g: GeometryDesc) {
        let i = self.ctx.scene.geometries.len();
        if self.claim(&g.name.clone(), &g.pos, Named::Geometry(i), "object") {
            self.ctx.scene.geometries.push(g);
        }
    }

    pub fn add_light(&mut self, l: LightDesc) {
        if self.claim(&l.name.clone(), &l.pos, Named::Light, "light") {
            self.ctx.scene.lights.push(l);
        }
    }

    /// Create an instance of the geometry called `geometry`, resolving the
    /// shader and modifier names now (Sunflow resolves them at this point, so
    /// later declarations do not count).
    pub fn add_instance(
        &mut self,
        name: String,
        pos: SourcePos,
        geometry: &str,
        transform: Transform,
        shaders: &[(String, SourcePos)],
        modifiers: &[(String, SourcePos)],
    ) {
        let g = match self.ctx.names.get(geometry) {
            Some(Named::Geometry(g)) => *g,
            _ => {
                self.warn_pos(
                    &pos,
                    format!(
                        "geometry \"{geometry}\" was not declared; instance \"{name}\" is ignored"
                    ),
                );
                return;
            }
        };
        let shaders = shaders
            .iter()
            .map(|(s, p)| self.lookup_shader(s, p))
            .collect();
        let modifiers = modifiers
            .iter()
            .map(|(m, p)| self.lookup_modifier(m, p))
            .collect();
        if self.ctx.names.contains_key(&name) {
            self.warn_pos(
                &pos,
                format!("name \"{name}\" is already in use; this instance is ignored"),
            );
            return;
        }
        if transform.first().determinant().abs() < 1e-30 || !transform.first().is_finite() {
            self.warn_pos(
                &pos,
                format!("instance \"{name}\" has a transform that cannot be inverted"),
            );
        }
        self.ctx.names.insert(name.clone(), Named::Instance);
        self.ctx.scene.instances.push(InstanceDesc {
            name,
            pos,
            geometry: g,
            transform,
            shaders,
            modifiers,
        });
    }

    pub fn lookup_shader(&mut self, name: &str, pos: &SourcePos) -> Option<usize> {
        match self.ctx.names.get(name) {
            Some(Named::Shader(i)) => Some(*i),
            _ => {
                self.warn_pos(
                    pos,
                    format!("shader \"{name}\" was not declared yet; the slot stays empty"),
                );
                None
            }
        }
    }

    pub fn lookup_modifier(&mut self, name: &str, pos: &SourcePos) -> Option<usize> {
        match self.ctx.names.get(name) {
            Some(Named::Modifier(i)) => Some(*i),
            _ => {
                self.warn_pos(
                    pos,
                    format!("modifier \"{name}\" was not declared yet; the slot stays empty"),
                );
                None
            }
        }
    }

    // ---- files ------------------------------------------------------------

    fn record_file(&mut self, p: &AssetPath, line: u32, column: u32) {
        if self.ctx.seen_files.insert(p.clone()) {
            self.ctx.scene.files.push(p.clone());
            let pos = SourcePos {
                file: self.file.clone(),
                line,
                column,
            };
            self.ctx.scene.file_refs.insert(p.clone(), pos);
        }
    }

    /// Resolve a file name through a search path, inside the sandbox.
    pub fn resolve_file(&mut self, t: &Token, search: Search, what: &str) -> PResult<AssetPath> {
        self.resolve_name(&t.string(), t.line, t.column, search, what)
    }

    /// [`Self::resolve_file`] for a name not taken straight from a token.
    pub fn resolve_name(
        &mut self,
        name: &str,
        line: u32,
        column: u32,
        search: Search,
        what: &str,
    ) -> PResult<AssetPath> {
        let dirs: Vec<String> = match search {
            Search::Include | Search::IncludeAsset => self.ctx.include_dirs.clone(),
            Search::Texture => self.ctx.texture_dirs.clone(),
            Search::Local => vec![self.dir.clone()],
        };
        let mut fallback: Option<AssetPath> = None;
        let mut last_err = None;
        for dir in &dirs {
            match self.ctx.sandbox.join(dir, name) {
                Ok(p) => match self.ctx.sandbox.check_existing(&p) {
                    Ok(true) => {
                        self.record_file(&p, line, column);
                        return Ok(p);
                    }
                    Ok(false) => {
                        if fallback.is_none() {
                            fallback = Some(p);
                        }
                    }
                    Err(e) => return Err(self.err_at(line, column, e)),
                },
                Err(e) => last_err = Some(e),
            }
        }
        match fallback {
            Some(p) => {
                let msg = format!("{what} `{name}` not found in the scene folder");
                if self.ctx.opts.require_files || matches!(search, Search::Include) {
                    Err(self.err_at(line, column, msg))
                } else {
                    self.warn_at(line, column, msg);
                    self.record_file(&p, line, column);
                    Ok(p)
                }
            }
            None => Err(self.err_at(
                line,
                column,
                last_err.unwrap_or_else(|| format!("cannot resolve {what} `{name}`")),
            )),
        }
    }

    /// A `janino` code block: rejected.
    pub fn reject_java(&self, t: &Token) -> SceneError {
        self.err_tok(t, "Java code in scenes is not supported (janino)")
    }

    // ---- includes and search paths ---------------------------------------

    pub fn include(&mut self) -> PResult<()> {
        let t = self.token("a file name after `include`")?;
        let path = self.resolve_file(&t, Search::Include, "included file")?;
        let ext = path.extension();
        if ext != "sc" && ext != "sca" {
            return Err(self.err_tok(
                &t,
                format!("cannot include `{path}`: only .sc and .sca scene files are supported"),
            ));
        }
        if self.ctx.stack.len() > MAX_INCLUDE_DEPTH {
            return Err(self.err_tok(
                &t,
                format!("includes nest deeper than {MAX_INCLUDE_DEPTH} levels"),
            ));
        }
        let canon = self.ctx.sandbox.canonical(&path);
        if self.ctx.stack.contains(&canon) {
            return Err(self.err_tok(&t, format!("include cycle: `{path}` is already being read")));
        }
        let bytes = std::fs::read(self.ctx.sandbox.root().join(&path.0))
            .map_err(|e| self.err_tok(&t, format!("cannot read included file `{path}`: {e}")))?;
        self.ctx.stack.push(canon);
        let r = parse_unit(self.ctx, &path, &bytes);
        self.ctx.stack.pop();
        r
    }

    pub fn add_search_dir(&mut self, t: &Token, search: Search) -> PResult<()> {
        let name = t.string();
        let unified = name.replace('\\', "/");
        let dir = if unified == "." || unified.is_empty() {
            self.dir.clone()
        } else {
            self.ctx
                .sandbox
                .join(&self.dir, &name)
                .map_err(|e| self.err_tok(t, e))?
                .0
        };
        let list = match search {
            Search::Include | Search::IncludeAsset => &mut self.ctx.include_dirs,
            _ => &mut self.ctx.texture_dirs,
        };
        if !list.contains(&dir) {
            list.push(dir);
        }
        Ok(())
    }

    // ---- the top level -----------------------------------------------------

    pub fn parse_sc(&mut self) -> PResult<()> {
        while let Some(t) = self.lex.next() {
            match t.text {
                b"image" => {
                    self.ctx.scene.settings_pos.image = Some(self.pos_of(&t));
                    self.image_block()?
                }
                b"background" => self.background_block(&t)?,
                b"accel" => {
                    self.token("an accelerator name after `accel`")?;
                    self.warn_tok(&t, "setting the accelerator type is not supported; ignored");
                }
                b"filter" => self.filter_statement(&t)?,
                b"bucket" => {
                    self.ctx.scene.settings_pos.bucket = Some(self.pos_of(&t));
                    self.bucket_statement()?
                }
                b"photons" => {
                    self.ctx.scene.settings_pos.photons = Some(self.pos_of(&t));
                    self.photons_block()?
                }
                b"gi" => {
                    self.ctx.scene.settings_pos.gi = Some(self.pos_of(&t));
                    self.gi_block()?
                }
                b"lightserver" => self.lightserver_block(&t)?,
                b"trace-depths" => {
                    self.ctx.scene.settings_pos.trace_depths = Some(self.pos_of(&t));
                    self.trace_depths_block()?
                }
                b"camera" => self.camera_block(&t)?,
                b"shader" => self.shader_block(&t)?,
                b"modifier" => self.modifier_block(&t)?,
                b"override" => self.override_statement(&t)?,
                b"object" => self.object_block(&t)?,
                b"instance" => self.instance_block(&t)?,
                b"light" => self.light_block(&t)?,
                b"texturepath" => {
                    let p = self.token("a folder after `texturepath`")?;
                    self.add_search_dir(&p, Search::Texture)?;
                }
                b"includepath" => {
                    let p = self.token("a folder after `includepath`")?;
                    self.add_search_dir(&p, Search::Include)?;
                }
                b"include" => self.include()?,
                _ => {
                    self.ctx.scene.unrecognized_bytes += t.text.len() as u64;
                    let msg = format!("unrecognized token {}; skipped", show(Some(t)));
                    self.warn_tok(&t, msg);
                }
            }
        }
        Ok(())
    }
}

fn parse_unit(ctx: &mut Ctx, path: &AssetPath, bytes: &[u8]) -> PResult<()> {
    // Sunflow adds an included file's folder to both search paths first.
    let dir = parent_dir(path);
    for list in [&mut ctx.include_dirs, &mut ctx.texture_dirs] {
        if !list.contains(&dir) {
            list.push(dir.clone());
        }
    }
    ctx.scene.source_bytes += bytes.len() as u64;
    let mut p = FileParser::new(ctx, bytes, path);
    if path.extension() == "sca" {
        p.parse_sca()
    } else {
        p.parse_sc()
    }
}

/// Parse `src` as the file `rel` inside `root`.
pub fn parse_source(
    root: &Path,
    rel: &str,
    src: &[u8],
    opts: &ParseOptions,
) -> Result<Scene, SceneError> {
    let top_err = |m: String| SceneError {
        file: rel.to_string(),
        line: 0,
        column: 0,
        message: m,
    };
    let path = super::paths::normalise("", rel).map_err(top_err)?;
    // Nothing but blank lines and comments: say so (an included file may be
    // empty; a scene may not).
    if super::lexer::Lexer::new(src).next().is_none() {
        return Err(top_err(
            "empty scene: the file holds no statements, only blank lines or comments".into(),
        ));
    }
    let sandbox = Sandbox::new(root);
    let canon = sandbox.canonical(&path);
    let mut ctx = Ctx {
        scene: Scene::new(root.to_path_buf(), path.0.clone()),
        names: HashMap::new(),
        sandbox,
        include_dirs: Vec::new(),
        texture_dirs: Vec::new(),
        parser_count: 0,
        default_light_samples: 1,
        raw: RawOptions {
            width: 640,
            height: 480,
            aa_min: 0,
            aa_max: 0,
            samples: None,
            contrast: 0.1,
            bucket_size: 32,
        },
        override_req: None,
        stack: vec![canon],
        opts: opts.clone(),
        cameras: HashMap::new(),
        background_geometry: None,
        gi_options: HashMap::new(),
        seen_files: HashSet::new(),
    };
    parse_unit(&mut ctx, &path, src)?;
    finish(ctx)
}

/// Parse the scene file `rel` (root-relative) inside the sandbox `root`.
pub fn parse_in_root(root: &Path, rel: &str, opts: &ParseOptions) -> Result<Scene, SceneError> {
    let top_err = |m: String| SceneError {
        file: rel.to_string(),
        line: 0,
        column: 0,
        message: m,
    };
    let path = super::paths::normalise("", rel).map_err(top_err)?;
    let sandbox = Sandbox::new(root);
    match sandbox.check_existing(&path) {
        Ok(true) => {}
        Ok(false) => return Err(top_err("cannot read scene file: not found".into())),
        Err(e) => return Err(top_err(e)),
    }
    let ext = path.extension();
    if ext != "sc" && ext != "sca" {
        return Err(top_err(
            "only .sc and .sca scene files are supported".into(),
        ));
    }
    let bytes = std::fs::read(root.join(&path.0))
        .map_err(|e| top_err(format!("cannot read scene file: {e}")))?;
    parse_source(root, &path.0, &bytes, opts)
}

/// Parse a scene file; its folder is the sandbox root.
pub fn parse_file_with(path: &Path, opts: &ParseOptions) -> Result<Scene, SceneError> {
    let shown = path.display().to_string();
    let err = |m: String| SceneError {
        file: shown.clone(),
        line: 0,
        column: 0,
        message: m,
    };
    let canon =
        std::fs::canonicalize(path).map_err(|e| err(format!("cannot read scene file: {e}")))?;
    let root = canon
        .parent()
        .ok_or_else(|| err("scene file has no folder".into()))?;
    let name = canon.file_name().ok_or_else(|| err("not a file".into()))?;
    let name = name
        .to_str()
        .ok_or_else(|| err("file name is not valid UTF-8".into()))?;
    parse_in_root(root, name, opts)
}

/// Apply clamps and defaults that depend on the whole file, resolve the
/// override shader, and add end-of-scene warnings.
fn finish(mut ctx: Ctx) -> Result<Scene, SceneError> {
    let r = &ctx.raw;
    let img = &mut ctx.scene.image;
    img.width = r.width.clamp(1, 16384) as u32;
    img.height = r.height.clamp(1, 16384) as u32;
    img.aa_min = r.aa_min.clamp(-4, 5);
    img.aa_max = r.aa_max.clamp(img.aa_min, 5);
    let default_samples = if img.sampler == Sampler::Multipass {
        16
    } else {
        1
    };
    img.samples = r.samples.unwrap_or(default_samples).clamp(1, 256) as u32;
    img.contrast = r.contrast.clamp(0.0, 1.0);
    ctx.scene.bucket.size = r.bucket_size.clamp(16, 512) as u32;
    if let Some((name, photons, pos)) = ctx.override_req.take() {
        if name != "none" {
            match ctx.names.get(&name) {
                Some(Named::Shader(i)) => {
                    ctx.scene.override_shader = Some(OverrideShader {
                        shader: *i,
                        photons,
                    });
                }
                _ => ctx.scene.warnings.push(Warning {
                    file: pos.file,
                    line: pos.line,
                    column: pos.column,
                    message: format!("override shader \"{name}\" was not declared; no override"),
                }),
            }
        }
    }
    if let Some(message) = ctx.scene.garbage_message() {
        let file = ctx.scene.file.clone();
        ctx.scene.warnings.push(Warning {
            file,
            line: 0,
            column: 0,
            message,
        });
    }
    if ctx.scene.camera.is_none() {
        let file = ctx.scene.file.clone();
        ctx.scene.warnings.push(Warning {
            file,
            line: 0,
            column: 0,
            message: "the scene has no camera".into(),
        });
    }
    Ok(ctx.scene)
}
