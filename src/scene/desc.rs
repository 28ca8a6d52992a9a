//! The typed scene description: what a parsed `.sc`/`.sca` scene *means*.
//!
//! Everything downstream (render, farm, api, cli) reads these types and never
//! sees tokens or names again: instances refer to geometries, shaders and
//! modifiers by index, colours are linear RGB (Rec.709 primaries, D65), and the
//! grammar's defaults and the renderer's clamps are already applied.
//!
//! Conventions:
//! - Matrices are `glam::Mat4` acting on column vectors (`p' = M · p`).
//!   Object/instance transforms are object-to-world; the camera transform is
//!   camera-to-world (the camera looks down its local −Z, +X right, +Y up).
//! - Angles are stored as written in the scene (degrees) unless a field says
//!   otherwise.
//! - File references are [`AssetPath`]s: normalised, `/`-separated paths
//!   relative to [`Scene::root`], already checked to stay inside it.
use glam::{Mat4, Vec2, Vec3};
use serde::Serialize;
use std::path::{Path, PathBuf};

pub use super::desc_settings::*;

/// Linear RGB colour (Rec.709 primaries, D65 white). Values may exceed 1
/// (emission, `shiny` reflectance) and, for spectra, be very large.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Color {
    pub r: f32,
    pub g: f32,
    pub b: f32,
}

impl Color {
    pub const BLACK: Color = Color::gray(0.0);
    pub const WHITE: Color = Color::gray(1.0);

    pub const fn new(r: f32, g: f32, b: f32) -> Color {
        Color { r, g, b }
    }
    pub const fn gray(v: f32) -> Color {
        Color { r: v, g: v, b: v }
    }
    pub fn to_vec3(self) -> Vec3 {
        Vec3::new(self.r, self.g, self.b)
    }
    pub fn scaled(self, s: f32) -> Color {
        Color::new(self.r * s, self.g * s, self.b * s)
    }
}

impl From<Color> for Vec3 {
    fn from(c: Color) -> Vec3 {
        c.to_vec3()
    }
}

impl From<Vec3> for Color {
    fn from(v: Vec3) -> Color {
        Color::new(v.x, v.y, v.z)
    }
}

/// Where a block (or a warning) starts: the file relative to the scene root,
/// 1-based line and column.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SourcePos {
    pub file: String,
    pub line: u32,
    pub column: u32,
}

/// A non-fatal problem found while parsing (Sunflow prints these and goes on).
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Warning {
    pub file: String,
    pub line: u32,
    pub column: u32,
    pub message: String,
}

/// A place in a scene as messages show it: `file:line:column`, `file:line`
/// without a column, or just `file` when it is not tied to a line (line 0),
/// so no message reads `file:0:0`.
pub struct Place<'a> {
    pub file: &'a str,
    pub line: u32,
    pub column: u32,
}

impl std::fmt::Display for Place<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.line, self.column) {
            (0, _) => write!(f, "{}", self.file),
            (line, 0) => write!(f, "{}:{line}", self.file),
            (line, column) => write!(f, "{}:{line}:{column}", self.file),
        }
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let place = Place {
            file: &self.file,
            line: self.line,
            column: self.column,
        };
        write!(f, "{place}: warning: {}", self.message)
    }
}

/// A file referenced by the scene: normalised, `/`-separated, relative to the
/// scene root, never absolute and never containing `..`.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(transparent)]
pub struct AssetPath(pub String);

impl AssetPath {
    pub fn as_str(&self) -> &str {
        &self.0
    }
    /// The lower-cased file extension (`"png"`, `"obj"`, ...), or `""`.
    pub fn extension(&self) -> String {
        let name = self.0.rsplit('/').next().unwrap_or("");
        match name.rfind('.') {
            Some(i) if i > 0 => name[i + 1..].to_ascii_lowercase(),
            _ => String::new(),
        }
    }
}

impl std::fmt::Display for AssetPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// A possibly motion-blurred affine transform.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Transform {
    Static(Mat4),
    /// `steps N times t0 t1` followed by N matrices. Sunflow blends the two
    /// neighbouring steps element-wise at time `t` clamped to `[t0, t1]`; with
    /// one step or `t0 >= t1` step 0 is always used. `steps` is never empty.
    Motion {
        times: (f32, f32),
        steps: Vec<Mat4>,
    },
}

impl Default for Transform {
    fn default() -> Self {
        Transform::Static(Mat4::IDENTITY)
    }
}

impl Transform {
    /// The matrix at scene time `t` (Sunflow's element-wise blend).
    pub fn at(&self, t: f32) -> Mat4 {
        match self {
            Transform::Static(m) => *m,
            Transform::Motion { times, steps } => {
                let n = steps.len();
                if n == 0 {
                    return Mat4::IDENTITY;
                }
                let (t0, t1) = *times;
                if n == 1 || t0 >= t1 {
                    return steps[0];
                }
                let t = t.clamp(t0, t1);
                let s = (t - t0) * (n - 1) as f32 / (t1 - t0);
                let i = (s.floor() as usize).min(n - 2);
                let f = s - i as f32;
                let (a, b) = (steps[i], steps[i + 1]);
                Mat4::from_cols(
                    a.x_axis.lerp(b.x_axis, f),
                    a.y_axis.lerp(b.y_axis, f),
                    a.z_axis.lerp(b.z_axis, f),
                    a.w_axis.lerp(b.w_axis, f),
                )
            }
        }
    }

    /// The first (or only) matrix.
    pub fn first(&self) -> Mat4 {
        match self {
            Transform::Static(m) => *m,
            Transform::Motion { steps, .. } => steps.first().copied().unwrap_or(Mat4::IDENTITY),
        }
    }

    pub fn is_motion(&self) -> bool {
        matches!(self, Transform::Motion { steps, .. } if steps.len() > 1)
    }
}

// ---------------------------------------------------------------------------
// Camera
// ---------------------------------------------------------------------------

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum Lens {
    Pinhole {
        /// Horizontal field of view in degrees, default 90.
        fov: f32,
        /// Default 1; independent of the image resolution.
        aspect: f32,
        /// Default (0, 0).
        shift: Vec2,
    },
    Thinlens {
        fov: f32,
        aspect: f32,
        shift: Vec2,
        /// `fdist`, default 1.
        focus_distance: f32,
        /// `lensr`, default 0.
        lens_radius: f32,
        /// Aperture polygon sides; < 3 means a circular aperture. Default 0.
        lens_sides: u32,
        /// Aperture rotation in degrees, default 0.
        lens_rotation: f32,
    },
    Spherical,
    Fisheye,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CameraDesc {
    pub pos: SourcePos,
    pub lens: Lens,
    /// `shutter open close`, default (0, 0): no motion blur.
    pub shutter: (f32, f32),
    /// Camera-to-world (from `transform` or from `eye/target/up`), per motion step.
    pub transform: Transform,
}

// ---------------------------------------------------------------------------
// Shaders and modifiers
// ---------------------------------------------------------------------------

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ShaderDesc {
    pub name: String,
    pub pos: SourcePos,
    pub kind: ShaderKind,
}

/// One variant per Sunflow shader plugin. Textured variants (`textured_*`)
/// are the plain variant with `texture: Some(..)`: the texture then replaces
/// the diffuse colour (or `bright` for ambient occlusion).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum ShaderKind {
    /// `diffuse` / `textured_diffuse`. diffuse default white.
    Diffuse {
        diffuse: Color,
        texture: Option<AssetPath>,
    },
    /// `phong` / `textured_phong`. Defaults: diffuse gray 0.5, specular gray
    /// 0.5, power 20, samples 4 (0 = no glossy reflection).
    Phong {
        diffuse: Color,
        texture: Option<AssetPath>,
        specular: Color,
        power: f32,
        samples: u32,
    },
    /// `amb-occ`, `amb-occ2` / `ambient_occlusion`, `textured_ambient_occlusion`.
    /// Defaults: bright white, dark black, samples 32, max_dist 0 (= unlimited).
    AmbientOcclusion {
        bright: Color,
        texture: Option<AssetPath>,
        dark: Color,
        samples: u32,
        max_dist: f32,
    },
    /// Schlick-Fresnel mirror; `color` (`refl`) default white.
    Mirror {
        color: Color,
    },
    /// Defaults: eta 1.3, color white, absorption distance 0 (off), absorption colour gray 0.5.
    Glass {
        eta: f32,
        color: Color,
        absorption_distance: f32,
        absorption_color: Color,
    },
    /// `shiny` / `shiny_diffuse`, `textured_shiny_diffuse`. Defaults: diffuse
    /// gray 0.5, shiny 0.5 (values > 1 are meaningful).
    Shiny {
        diffuse: Color,
        texture: Option<AssetPath>,
        shiny: f32,
    },
    /// Anisotropic Ward / `textured_ward`. Defaults: diffuse, specular gray
    /// 0.5, roughness 1 × 1, samples 4.
    Ward {
        diffuse: Color,
        texture: Option<AssetPath>,
        specular: Color,
        roughness_x: f32,
        roughness_y: f32,
        samples: u32,
    },
    /// Unlit colour, default white.
    Constant {
        color: Color,
    },
    /// Defaults: diffuse, specular gray 0.5; blends 1 (clamped 0..=1; the
    /// specular blend defaults to the diffuse blend, as in Sunflow);
    /// glossyness 0 (sharp mirror, clamped 0..=1); samples 4.
    Uber {
        diffuse: Color,
        diffuse_texture: Option<AssetPath>,
        diffuse_blend: f32,
        specular: Color,
        specular_texture: Option<AssetPath>,
        specular_blend: f32,
        glossyness: f32,
        samples: u32,
    },
    /// `.sca` only. Defaults: line black, fill white, width π/8192 (an angle in radians).
    Wireframe {
        line: Color,
        fill: Color,
        width: f32,
    },
    ViewCaustics,
    ViewIrradiance,
    ViewGlobal,
    /// `id` in `.sc`.
    ShowInstanceId,
    ShowNormals,
    ShowUvs,
    ShowPrimitiveId,
    QuickGray,
    Simple,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModifierDesc {
    pub name: String,
    pub pos: SourcePos,
    pub kind: ModifierKind,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum ModifierKind {
    /// `bump_map`: scale default 1 (0.07.3 convention; black is lowest).
    Bump { texture: AssetPath, scale: f32 },
    /// `normal_map`: RGB → tangent-space normal.
    NormalMap { texture: AssetPath },
    /// Defaults: function 0, size 1, scale 50.
    Perlin {
        function: i32,
        size: f32,
        scale: f32,
    },
}

// ---------------------------------------------------------------------------
// Geometry
// ---------------------------------------------------------------------------

/// A per-vertex or per-face-corner attribute of a triangle mesh.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum MeshAttr<T> {
    None,
    /// One value per point.
    Vertex(Vec<T>),
    /// Three values per triangle, in triangle order (corner 0, 1, 2).
    FaceVarying(Vec<T>),
}

impl<T> MeshAttr<T> {
    pub fn is_none(&self) -> bool {
        matches!(self, MeshAttr::None)
    }
}

/// A triangle mesh (`generic-mesh`, deprecated `mesh`/`flat-mesh`, `.sca`
/// `triangle_mesh` and `quad_mesh`). Counts and indices are validated: every
/// index is `< points.len()`, attribute lengths match.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TriangleMesh {
    pub points: Vec<Vec3>,
    /// 0-based point indices.
    pub triangles: Vec<[u32; 3]>,
    pub normals: MeshAttr<Vec3>,
    pub uvs: MeshAttr<Vec2>,
    /// One entry per triangle: an index into the instance's shader *and*
    /// modifier lists (out-of-range means "no shader/modifier").
    pub face_shaders: Option<Vec<u8>>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum PlaneDesc {
    /// `p <center> n <normal>`: no UVs.
    Normal { center: Vec3, normal: Vec3 },
    /// `p c p p1 p p2`: normal = (p1−c)×(p2−c); uv maps c→(0,0), p1→u=1, p2→v=1.
    Points { center: Vec3, p1: Vec3, p2: Vec3 },
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum ParticleSource {
    /// Raw float32 xyz triples, big-endian unless `little_endian`.
    File {
        path: AssetPath,
        little_endian: bool,
    },
    Inline(Vec<Vec3>),
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GeometryDesc {
    pub name: String,
    pub pos: SourcePos,
    /// Per-object acceleration structure hint (`accel`), as written.
    pub accel: Option<String>,
    pub kind: GeometryKind,
}

/// One variant per Sunflow geometry plugin. Procedural and file-based
/// geometry keeps its parameters; tessellation and loading happen later.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum GeometryKind {
    Mesh(TriangleMesh),
    /// Unit sphere at the origin (uv: u = atan2(y,x)/2π, v = acos(z)/π).
    Sphere,
    /// Radius 1 about Z, z ∈ [−1, 1], no caps.
    Cylinder,
    /// x⁴+y⁴+z⁴ − (x²+y²+z²) + 3/8 = 0 within ±1.5.
    Banchoff,
    /// In the XY plane. Defaults: inner 0.25, outer 1.
    Torus {
        radius_inner: f32,
        radius_outer: f32,
    },
    /// Defaults: level 2 (clamped 0..=20), axis (0,0,1), radius 1.
    Sphereflake {
        level: u32,
        axis: Vec3,
        radius: f32,
    },
    /// Infinite plane.
    Plane(PlaneDesc),
    /// Strands of `segments + 1` points each; `width` constant.
    /// Defaults: segments 1, width 1. `points.len()` is a multiple of `segments + 1`.
    Hair {
        segments: u32,
        width: f32,
        points: Vec<Vec3>,
    },
    /// Built-in Utah teapot patches (Z-up). Defaults: subdivs 8, smooth true.
    Teapot {
        subdivs: u32,
        smooth: bool,
    },
    /// Built-in Gumbo patches (Z-up). Defaults: subdivs 8, smooth true.
    Gumbo {
        subdivs: u32,
        smooth: bool,
    },
    /// Quaternion Julia set. Defaults: q = (cw, cx, cy, cz) = (−0.4, 0.2, 0.3, −0.2),
    /// iterations 15, epsilon 1e-5.
    Julia {
        q: [f32; 4],
        iterations: u32,
        epsilon: f32,
    },
    /// Spheres of one radius. `num` = how many points to use (default: all).
    Particles {
        source: ParticleSource,
        num: Option<u32>,
        radius: f32,
    },
    /// `.ra3`, `.obj` or binary `.stl`, loaded by the renderer.
    FileMesh {
        path: AssetPath,
        smooth_normals: bool,
    },
    /// Bicubic Bezier patches sharing edges (RenderMan ustep/vstep 3 layout),
    /// `points` in row-major order, `nu * nv` of them. Defaults: subdivs 8, smooth true.
    BezierMesh {
        nu: u32,
        nv: u32,
        uwrap: bool,
        vwrap: bool,
        points: Vec<Vec3>,
        subdivs: u32,
        smooth: bool,
    },
    /// `.sca` `box`: axis-aligned, default −1..1.
    Box {
        min: Vec3,
        max: Vec3,
    },
}

// ---------------------------------------------------------------------------
// Instances and lights
// ---------------------------------------------------------------------------

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InstanceDesc {
    pub name: String,
    pub pos: SourcePos,
    /// Index into [`Scene::geometries`].
    pub geometry: usize,
    /// Object-to-world.
    pub transform: Transform,
    /// Indices into [`Scene::shaders`]; `None` is an empty slot (renders black).
    pub shaders: Vec<Option<usize>>,
    /// Indices into [`Scene::modifiers`]; `None` is an empty slot.
    pub modifiers: Vec<Option<usize>>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LightDesc {
    pub name: String,
    pub pos: SourcePos,
    pub kind: LightKind,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub enum LightKind {
    /// Radiant intensity = power / 4π, not visible to camera rays.
    Point { center: Vec3, power: Color },
    /// Visible emitting sphere. Defaults: radiance white, radius 1, samples 4.
    Spherical {
        radiance: Color,
        center: Vec3,
        radius: f32,
        samples: u32,
    },
    /// A cylindrical beam of parallel rays; `dir` = target − source (not normalised).
    Directional {
        source: Vec3,
        dir: Vec3,
        radius: f32,
        radiance: Color,
    },
    /// Lat-long image light. `samples` default from `lightserver direct-samples`
    /// (1); `low_samples` defaults to `samples`.
    Ibl {
        image: AssetPath,
        center: Vec3,
        up: Vec3,
        lock: bool,
        samples: u32,
        low_samples: u32,
    },
    /// One-sided triangle area light (`meshlight`, deprecated `light { type mesh }`).
    /// `samples` is per triangle.
    Mesh {
        radiance: Color,
        samples: u32,
        points: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
    },
    /// Preetham sun and sky. Defaults: sun_dir (1,1,1), turbidity 6, samples 64,
    /// ground_extend_sky false, ground_color black.
    Sunsky {
        up: Vec3,
        east: Vec3,
        sun_dir: Vec3,
        turbidity: f32,
        samples: u32,
        ground_extend_sky: bool,
        ground_color: Color,
    },
    /// Built-in Z-up box that is geometry and a light (also from the 0.07.2
    /// `object { type cornellbox }` form).
    CornellBox {
        corner0: Vec3,
        corner1: Vec3,
        left: Color,
        right: Color,
        top: Color,
        bottom: Color,
        back: Color,
        radiance: Color,
        /// Default 16.
        samples: u32,
    },
}

// ---------------------------------------------------------------------------
// The scene
// ---------------------------------------------------------------------------

/// A parsed, validated scene.
#[derive(Clone, Debug, Serialize)]
pub struct Scene {
    /// The sandbox root: the folder of the top-level scene file. Every
    /// [`AssetPath`] is relative to it. Not serialised (a server path).
    #[serde(skip)]
    pub root: PathBuf,
    /// The top-level file's name, relative to `root`.
    pub file: String,
    pub image: ImageSettings,
    pub bucket: BucketSettings,
    /// `background { color }`: seen by camera rays only.
    pub background: Option<Color>,
    /// The last `camera` block (Sunflow renders with the last one declared).
    pub camera: Option<CameraDesc>,
    pub shaders: Vec<ShaderDesc>,
    pub modifiers: Vec<ModifierDesc>,
    pub geometries: Vec<GeometryDesc>,
    pub instances: Vec<InstanceDesc>,
    pub lights: Vec<LightDesc>,
    pub gi: GiSettings,
    pub photons: PhotonSettings,
    pub trace_depths: TraceDepths,
    pub override_shader: Option<OverrideShader>,
    /// Where the settings blocks start, for resource-budget messages.
    #[serde(skip)]
    pub settings_pos: SettingsPos,
    pub warnings: Vec<Warning>,
    /// Every file the scene referenced besides the top-level file (includes,
    /// textures, meshes, particle data), each once, in first-use order.
    pub files: Vec<AssetPath>,
    /// Where each of `files` is first named (the token of its file name),
    /// for messages about a file that cannot be read; see [`Scene::named_at`].
    #[serde(skip)]
    pub file_refs: std::collections::HashMap<AssetPath, SourcePos>,
    /// Bytes read from the scene file and its includes, and how many of
    /// them were top-level tokens skipped as unrecognized: a file that is
    /// mostly not scene statements (binary garbage, another format) is
    /// refused by `render` and at submit (see [`Scene::not_a_scene`]).
    #[serde(skip)]
    pub source_bytes: u64,
    #[serde(skip)]
    pub unrecognized_bytes: u64,
}

impl Scene {
    /// An empty scene with every default, rooted at `root`.
    pub fn new(root: PathBuf, file: String) -> Scene {
        Scene {
            root,
            file,
            image: ImageSettings::default(),
            bucket: BucketSettings::default(),
            background: None,
            camera: None,
            shaders: Vec::new(),
            modifiers: Vec::new(),
            geometries: Vec::new(),
            instances: Vec::new(),
            lights: Vec::new(),
            gi: GiSettings::None,
            photons: PhotonSettings::default(),
            trace_depths: TraceDepths::default(),
            override_shader: None,
            settings_pos: SettingsPos::default(),
            warnings: Vec::new(),
            files: Vec::new(),
            file_refs: std::collections::HashMap::new(),
            source_bytes: 0,
            unrecognized_bytes: 0,
        }
    }

    /// Set when more than half of the bytes read were skipped as
    /// unrecognized top-level tokens.
    pub fn garbage_message(&self) -> Option<String> {
        (self.unrecognized_bytes * 2 > self.source_bytes).then(|| {
            format!(
                "{} of its {} bytes are unrecognized tokens; this does not look like a Sunflow scene",
                self.unrecognized_bytes, self.source_bytes
            )
        })
    }

    /// Why this parse is not a scene worth rendering: no camera, or more
    /// than half of its bytes skipped as unrecognized tokens. `check` only
    /// warns about both; `render` and the farm refuse them.
    pub fn not_a_scene(&self) -> Option<super::SceneError> {
        let message = if let Some(m) = self.garbage_message() {
            m
        } else if self.camera.is_none() {
            "the scene has no camera".to_string()
        } else {
            return None;
        };
        Some(super::SceneError {
            file: self.file.clone(),
            line: 0,
            column: 0,
            message,
        })
    }

    /// The place (file, line, column) that first names the referenced file
    /// `path`: an `include`, `texture`, `filename` and so on.
    pub fn named_at(&self, path: &AssetPath) -> Option<&SourcePos> {
        self.file_refs.get(path)
    }

    /// The on-disk location of a referenced file.
    pub fn resolve(&self, path: &AssetPath) -> PathBuf {
        resolve_in(&self.root, path)
    }

    /// Total triangles of explicit meshes (instanced geometry counted once per
    /// instance; procedural and file geometry not counted).
    pub fn instanced_triangle_count(&self) -> u64 {
        self.instances
            .iter()
            .map(|i| match &self.geometries[i.geometry].kind {
                GeometryKind::Mesh(m) => m.triangles.len() as u64,
                _ => 0,
            })
            .sum()
    }

    /// Triangles of explicit meshes, each geometry once, plus mesh lights.
    pub fn triangle_count(&self) -> u64 {
        let geo: u64 = self
            .geometries
            .iter()
            .map(|g| match &g.kind {
                GeometryKind::Mesh(m) => m.triangles.len() as u64,
                _ => 0,
            })
            .sum();
        let lights: u64 = self
            .lights
            .iter()
            .map(|l| match &l.kind {
                LightKind::Mesh { triangles, .. } => triangles.len() as u64,
                _ => 0,
            })
            .sum();
        geo + lights
    }

    pub fn shader_index(&self, name: &str) -> Option<usize> {
        self.shaders.iter().position(|s| s.name == name)
    }
    pub fn geometry_index(&self, name: &str) -> Option<usize> {
        self.geometries.iter().position(|g| g.name == name)
    }
    pub fn instance(&self, name: &str) -> Option<&InstanceDesc> {
        self.instances.iter().find(|i| i.name == name)
    }
    pub fn light(&self, name: &str) -> Option<&LightDesc> {
        self.lights.iter().find(|l| l.name == name)
    }
}

/// Join a sandboxed relative path onto a root folder.
pub fn resolve_in(root: &Path, path: &AssetPath) -> PathBuf {
    let mut p = root.to_path_buf();
    for part in path.0.split('/') {
        p.push(part);
    }
    p
}
