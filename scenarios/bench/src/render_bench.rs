//! `bench render`: the renderer's frames per second at the three D435i sizes, every frame drawn
//! whole and all three images (colour, depth, ids) read back.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use stovsg_core::median;
use stovsg_perception::{Intrinsics, Resolution};
use stovsg_robot_sim::SimScene;
use stovsg_sim::render::AdapterDescription;
use stovsg_sim::{Renderer, Scene};

/// Throughput at one image size.
#[derive(Clone, Debug, Serialize)]
pub struct SizeResult {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Frames timed.
    pub frames: u32,
    /// Frames per second (render + read back colour, depth and ids).
    pub fps: f64,
    /// Median time of one frame (ms).
    pub median_ms: f64,
}

/// The whole benchmark.
#[derive(Clone, Debug, Serialize)]
pub struct RenderBench {
    /// Scene rendered.
    pub scene: String,
    /// Instances drawn.
    pub instances: usize,
    /// The adapter.
    pub adapter: AdapterDescription,
    /// One entry per size.
    pub results: Vec<SizeResult>,
}

/// Renders `scene` (with its robot) at the three D435i sizes, `frames` timed frames each after a
/// short warm-up.
pub fn render_bench(scene: &Path, frames: u32) -> anyhow::Result<RenderBench> {
    let scene_spec = Scene::load(scene)?;
    let world = SimScene::new(&scene_spec)?.world;
    let cam = scene_spec.camera.world_from_camera;
    let mut renderer = Renderer::new(Intrinsics::default())?;
    // Every frame drawn whole: the world here stands still, and a composited frame of a still
    // world reads nothing back (`bench episode` measures the compositing, on a moving scene).
    renderer.set_compositing(false);
    let mut results = Vec::new();
    for res in Resolution::ALL {
        renderer.set_intrinsics(Intrinsics::d435i(res))?;
        for _ in 0..10 {
            renderer.render(&world, &cam)?;
        }
        let mut out = stovsg_sim::RenderOutput::default();
        let mut times = Vec::with_capacity(frames as usize);
        let start = Instant::now();
        for _ in 0..frames {
            let t = Instant::now();
            renderer.render_into(&world, &cam, &mut out)?;
            std::hint::black_box(&out);
            times.push(t.elapsed().as_secs_f64());
        }
        let total = start.elapsed().as_secs_f64();
        let (width, height) = res.size();
        results.push(SizeResult {
            width,
            height,
            frames,
            fps: frames as f64 / total,
            median_ms: median(times) * 1e3,
        });
    }
    Ok(RenderBench {
        scene: scene_spec.name,
        instances: world.instances().len(),
        adapter: renderer.adapter().clone(),
        results,
    })
}
