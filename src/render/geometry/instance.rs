//! Shapes placed in the world: an instance's transform, shader and
//! modifier slots, and the transform steps of a moving one.
use crate::render::math::Xform;
use crate::scene::Transform;
use glam::Mat4;

/// A shape placed in the world with its shader and modifier slots.
pub struct Instance {
    pub shape: u32,
    pub xform: Xform,
    /// Built shader indices per slot (`None` = no shader: black, still opaque).
    pub shaders: Vec<Option<u32>>,
    pub modifiers: Vec<Option<u32>>,
    /// Motion-blurred placement; `xform` then holds step 0.
    pub motion: Option<Box<Motion>>,
}

/// A moving instance's transform steps. Like the reference, rays go to
/// object space through the element-wise blend of the *inverted* steps and
/// shading comes back through the blend of the steps themselves.
pub struct Motion {
    pub o2w: Transform,
    pub w2o: Transform,
}

impl Motion {
    /// `None` unless `t` really moves (more than one step, t0 < t1).
    pub fn new(t: &Transform) -> Option<Motion> {
        match t {
            Transform::Motion { times, steps } if steps.len() > 1 && times.0 < times.1 => {
                Some(Motion {
                    o2w: t.clone(),
                    w2o: Transform::Motion {
                        times: *times,
                        steps: steps.iter().map(|m| m.inverse()).collect(),
                    },
                })
            }
            _ => None,
        }
    }

    pub fn steps(&self) -> &[Mat4] {
        match &self.o2w {
            Transform::Motion { steps, .. } => steps,
            Transform::Static(m) => std::slice::from_ref(m),
        }
    }

    #[inline]
    pub fn xform_at(&self, time: f32) -> Xform {
        Xform::from_pair(self.o2w.at(time), self.w2o.at(time))
    }
}

impl Instance {
    /// A static instance of `shape` without shaders (for tests).
    #[cfg(test)]
    pub fn test_instance(shape: u32, xform: Xform) -> Instance {
        Instance {
            shape,
            xform,
            shaders: vec![None],
            modifiers: Vec::new(),
            motion: None,
        }
    }

    pub fn shader(&self, slot: usize) -> Option<u32> {
        self.shaders.get(slot).copied().flatten()
    }
    pub fn modifier(&self, slot: usize) -> Option<u32> {
        self.modifiers.get(slot).copied().flatten()
    }
    /// The placement at scene time `time`.
    #[inline]
    pub fn xform_at(&self, time: f32) -> std::borrow::Cow<'_, Xform> {
        match &self.motion {
            None => std::borrow::Cow::Borrowed(&self.xform),
            Some(m) => std::borrow::Cow::Owned(m.xform_at(time)),
        }
    }
}
