//! TEMPORARY interface placeholder (replaced by the budget branch at merge).
use crate::scene::Scene;

#[derive(Clone, Debug)]
pub struct Limits {
    pub max_memory_bytes: u64,
    pub max_rays_per_pixel: u64,
    pub max_build_rays: u64,
}

impl Limits {
    pub fn for_this_machine() -> Limits {
        Limits {
            max_memory_bytes: 4 << 30,
            max_rays_per_pixel: 1 << 20,
            max_build_rays: 1 << 32,
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct Estimate {
    pub memory_bytes: u64,
    pub rays_per_pixel: u64,
    pub build_rays: u64,
}

#[derive(Clone, Debug, thiserror::Error)]
#[error("{file}:{line}:{column}: {message}")]
pub struct BudgetError {
    pub file: String,
    pub line: u32,
    pub column: u32,
    pub block: String,
    pub message: String,
}

pub fn check(_scene: &Scene, _limits: &Limits) -> Result<Estimate, BudgetError> {
    Ok(Estimate::default())
}
