//! The headless wgpu renderer: colour, linear depth and instance ids in one pass.

mod gpu;
mod renderer;

pub use gpu::{ADAPTER_HINT, AdapterDescription, Gpu};
pub use renderer::{CompositeStats, Lighting, RenderOutput, Renderer};
