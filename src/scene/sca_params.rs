//! The typed parameter list of the `.sca` format (Sunflow's `ParameterList`):
//! `parameter` statements fill it, the next commit (`geometry`, `shader`, ...)
//! reads what it needs and every parameter left unread becomes a warning.
use super::desc::{Color, SourcePos};
use glam::{Mat4, Vec2, Vec3};
use std::collections::HashMap;

/// How an array parameter is attached to a mesh.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interp {
    None,
    Vertex,
    Face,
    FaceVarying,
}

/// A parameter value. Single texcoords and matrix arrays are checked but
/// not kept: no plugin parameter of the description uses them.
#[derive(Clone, Debug)]
pub enum PValue {
    Str(String),
    Bool(bool),
    Int(i32),
    Float(f32),
    Color(Color),
    Point(Vec3),
    Vector(Vec3),
    Tex,
    Matrix(Mat4),
    StrArr(Vec<String>),
    IntArr(Vec<i32>),
    FloatArr(Interp, Vec<f32>),
    PointArr(Interp, Vec<Vec3>),
    VectorArr(Interp, Vec<Vec3>),
    TexArr(Interp, Vec<Vec2>),
    MatArr,
}

impl PValue {
    fn type_name(&self) -> &'static str {
        match self {
            PValue::Str(_) => "string",
            PValue::Bool(_) => "boolean",
            PValue::Int(_) => "integer",
            PValue::Float(_) => "float",
            PValue::Color(_) => "color",
            PValue::Point(_) => "point",
            PValue::Vector(_) => "vector",
            PValue::Tex => "texcoord",
            PValue::Matrix(_) => "matrix",
            PValue::StrArr(_) => "string[]",
            PValue::IntArr(_) => "integer[]",
            PValue::FloatArr(..) => "float[]",
            PValue::PointArr(..) => "point[]",
            PValue::VectorArr(..) => "vector[]",
            PValue::TexArr(..) => "texcoord[]",
            PValue::MatArr => "matrix[]",
        }
    }
}

struct Param {
    value: PValue,
    pos: SourcePos,
    used: bool,
}

/// Pending parameters plus the problems found while reading them.
#[derive(Default)]
pub struct ParamList {
    map: HashMap<String, Param>,
    pub problems: Vec<(SourcePos, String)>,
}

impl ParamList {
    pub fn set(&mut self, name: String, value: PValue, pos: SourcePos) {
        self.map.insert(
            name,
            Param {
                value,
                pos,
                used: false,
            },
        );
    }

    /// Take everything: returns the list of unused-parameter warnings and clears.
    pub fn clear(&mut self) -> Vec<(SourcePos, String)> {
        let mut out = std::mem::take(&mut self.problems);
        let mut unused: Vec<_> = self.map.drain().filter(|(_, p)| !p.used).collect();
        unused.sort_by_key(|(_, p)| (p.pos.line, p.pos.column));
        for (name, p) in unused {
            out.push((p.pos, format!("unused parameter \"{name}\"")));
        }
        out
    }

    /// Take (and mark used) every parameter whose name starts with `prefix`.
    pub fn take_prefix(&mut self, prefix: &str) -> Vec<(String, PValue)> {
        let keys: Vec<String> = self
            .map
            .keys()
            .filter(|k| k.starts_with(prefix))
            .cloned()
            .collect();
        keys.into_iter()
            .filter_map(|k| self.map.remove(&k).map(|p| (k, p.value)))
            .collect()
    }

    fn get(&mut self, name: &str) -> Option<&mut Param> {
        let p = self.map.get_mut(name)?;
        p.used = true;
        Some(p)
    }

    /// Read `name` through `f`; a parameter of another type is a warning
    /// and reads as missing (Sunflow's behaviour).
    fn read<T>(
        &mut self,
        name: &str,
        want: &str,
        f: impl FnOnce(&PValue) -> Option<T>,
    ) -> Option<T> {
        let p = self.get(name)?;
        match f(&p.value) {
            Some(v) => Some(v),
            None => {
                let msg = format!(
                    "parameter \"{name}\" is a {}, expected {want}; ignored",
                    p.value.type_name()
                );
                let pos = p.pos.clone();
                self.problems.push((pos, msg));
                None
            }
        }
    }

    pub fn pos(&self, name: &str) -> Option<SourcePos> {
        self.map.get(name).map(|p| p.pos.clone())
    }

    pub fn float(&mut self, name: &str) -> Option<f32> {
        self.read(name, "a float", |v| match v {
            PValue::Float(f) => Some(*f),
            PValue::Int(i) => Some(*i as f32),
            _ => None,
        })
    }

    pub fn float_or(&mut self, name: &str, d: f32) -> f32 {
        self.float(name).unwrap_or(d)
    }

    pub fn int(&mut self, name: &str) -> Option<i32> {
        self.read(name, "an integer", |v| match v {
            PValue::Int(i) => Some(*i),
            _ => None,
        })
    }

    pub fn int_or(&mut self, name: &str, d: i32) -> i32 {
        self.int(name).unwrap_or(d)
    }

    pub fn uint_or(&mut self, name: &str, d: u32) -> u32 {
        self.int(name).map(|v| v.max(0) as u32).unwrap_or(d)
    }

    pub fn boolean_or(&mut self, name: &str, d: bool) -> bool {
        self.read(name, "a boolean", |v| match v {
            PValue::Bool(b) => Some(*b),
            _ => None,
        })
        .unwrap_or(d)
    }

    pub fn string(&mut self, name: &str) -> Option<String> {
        self.read(name, "a string", |v| match v {
            PValue::Str(s) => Some(s.clone()),
            PValue::StrArr(a) if a.len() == 1 => Some(a[0].clone()),
            _ => None,
        })
    }

    pub fn strings(&mut self, name: &str) -> Option<Vec<String>> {
        self.read(name, "a string list", |v| match v {
            PValue::Str(s) => Some(vec![s.clone()]),
            PValue::StrArr(a) => Some(a.clone()),
            _ => None,
        })
    }

    pub fn color_or(&mut self, name: &str, d: Color) -> Color {
        self.read(name, "a color", |v| match v {
            PValue::Color(c) => Some(*c),
            _ => None,
        })
        .unwrap_or(d)
    }

    pub fn vec3(&mut self, name: &str) -> Option<Vec3> {
        self.read(name, "a point or vector", |v| match v {
            PValue::Point(p) | PValue::Vector(p) => Some(*p),
            _ => None,
        })
    }

    pub fn vec3_or(&mut self, name: &str, d: Vec3) -> Vec3 {
        self.vec3(name).unwrap_or(d)
    }

    pub fn matrix(&mut self, name: &str) -> Option<Mat4> {
        self.read(name, "a matrix", |v| match v {
            PValue::Matrix(m) => Some(*m),
            _ => None,
        })
    }

    pub fn ints(&mut self, name: &str) -> Option<Vec<i32>> {
        self.read(name, "an integer array", |v| match v {
            PValue::IntArr(a) => Some(a.clone()),
            _ => None,
        })
    }

    pub fn floats(&mut self, name: &str) -> Option<Vec<f32>> {
        self.read(name, "a float array", |v| match v {
            PValue::FloatArr(_, a) => Some(a.clone()),
            _ => None,
        })
    }

    /// A point or vector array (a float array of 3k values also works).
    pub fn vec3s(&mut self, name: &str) -> Option<(Interp, Vec<Vec3>)> {
        self.read(name, "a point or vector array", |v| match v {
            PValue::PointArr(i, a) | PValue::VectorArr(i, a) => Some((*i, a.clone())),
            PValue::FloatArr(i, a) if a.len() % 3 == 0 => Some((
                *i,
                a.chunks_exact(3)
                    .map(|c| Vec3::new(c[0], c[1], c[2]))
                    .collect(),
            )),
            _ => None,
        })
    }

    pub fn texs(&mut self, name: &str) -> Option<(Interp, Vec<Vec2>)> {
        self.read(name, "a texcoord array", |v| match v {
            PValue::TexArr(i, a) => Some((*i, a.clone())),
            PValue::FloatArr(i, a) if a.len() % 2 == 0 => Some((
                *i,
                a.chunks_exact(2).map(|c| Vec2::new(c[0], c[1])).collect(),
            )),
            _ => None,
        })
    }
}
