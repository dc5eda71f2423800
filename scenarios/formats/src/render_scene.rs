//! Rendering a scene: step it and write its RGB-D frames, with their ground truth, to a recording
//! folder, and optionally a ROS 2 bag (what `stovsg render` does).

use std::path::{Path, PathBuf};

use stovsg_perception::Intrinsics;
use stovsg_perception::recording::RecordingManifest;
use stovsg_robot_sim::SimScene;
use stovsg_sim::recording::true_frame;
use stovsg_sim::{RecordingWriter, Renderer, RgbdSensor, Scene, SensorNoise};

use crate::FormatsError;
use crate::bag::BagWriter;

/// What to render.
#[derive(Clone, Debug)]
pub struct RenderJob {
    /// Scene file.
    pub scene: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Number of frames, at the camera's rate from t = 0.
    pub frames: u64,
    /// Image size override (D435i-like intrinsics for that size).
    pub size: Option<(u32, u32)>,
    /// Sensor model on or off.
    pub noise: bool,
    /// Seed override (default: the scene's).
    pub seed: Option<u64>,
    /// Also write the frames and their truth as a ROS 2 bag (MCAP) here.
    pub bag: Option<PathBuf>,
}

/// Runs a render job; `progress` is called after each frame with (done, total).
pub fn run(
    job: &RenderJob,
    mut progress: impl FnMut(u64, u64),
) -> Result<RecordingManifest, FormatsError> {
    let scene = Scene::load(&job.scene)?;
    let mut sim = SimScene::new(&scene)?;
    let mut camera = scene.camera;
    if let Some((w, h)) = job.size {
        camera.intrinsics = Intrinsics::d435i_like(w, h).map_err(|e| {
            stovsg_sim::SimError::invalid(Path::new("--width/--height"), "size", e.to_string())
        })?;
    }
    let noise = if job.noise {
        SensorNoise::default()
    } else {
        SensorNoise::off()
    };
    let sensor = RgbdSensor::new(camera, noise, job.seed.unwrap_or(scene.seed));
    let mut renderer = Renderer::new(camera.intrinsics)?;
    let mut writer = RecordingWriter::create(&job.out, &scene.name, &sensor)?;
    let mut bag = match &job.bag {
        Some(p) => Some(BagWriter::for_sensor(p, &scene.name, &sensor)?),
        None => None,
    };
    for n in 0..job.frames {
        sim.step_until(camera.frame_time(n));
        let frame = sensor.capture(&mut renderer, &sim.world, n)?;
        let truth = true_frame(&sim.world, &frame);
        if let Some(b) = &mut bag {
            b.frame(&frame, Some(&truth))?;
        }
        writer.write_frame_and_truth(&frame, truth)?;
        progress(n + 1, job.frames);
    }
    tracing::info!(adapter = %renderer.adapter().name, frames = job.frames, "render done");
    if let Some(b) = bag {
        b.finish_with_world(&sim.world)?;
    }
    Ok(writer.finish(&sim.world)?)
}
