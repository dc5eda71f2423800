//! The simulated D435i: camera model + renderer + sensor model, producing perception's frames.

use stovsg_core::RgbdFrame;

use crate::camera::SimCamera;
use crate::error::SimResult;
use crate::noise::SensorNoise;
use crate::render::{RenderOutput, Renderer};
use crate::world::SimWorld;

/// Wall seconds one capture spent.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CaptureTimes {
    /// Rendering colour, depth and ids, read back.
    pub render: f64,
    /// The sensor model (noise, holes, quantisation).
    pub noise: f64,
}

/// A camera with its sensor model, seeded for an episode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RgbdSensor {
    /// Intrinsics, mount pose, range, rate.
    pub camera: SimCamera,
    /// Sensor model.
    pub noise: SensorNoise,
    /// Episode seed.
    pub seed: u64,
}

impl RgbdSensor {
    /// A sensor for `camera` with the default noise model.
    pub fn new(camera: SimCamera, noise: SensorNoise, seed: u64) -> Self {
        Self {
            camera,
            noise,
            seed,
        }
    }

    /// Renders the world now and applies the sensor model: frame `index`, captured at the world's
    /// current time, with ground-truth ids attached.
    pub fn capture(
        &self,
        renderer: &mut Renderer,
        world: &SimWorld,
        index: u64,
    ) -> SimResult<RgbdFrame> {
        self.capture_timed(renderer, world, index).map(|(f, _)| f)
    }

    /// [`Self::capture`], with the wall seconds spent rendering and in the sensor model.
    pub fn capture_timed(
        &self,
        renderer: &mut Renderer,
        world: &SimWorld,
        index: u64,
    ) -> SimResult<(RgbdFrame, CaptureTimes)> {
        if renderer.intrinsics() != self.camera.intrinsics {
            renderer.set_intrinsics(self.camera.intrinsics)?;
        }
        let t0 = std::time::Instant::now();
        let ideal = renderer.render_view(world, &self.camera.world_from_camera)?;
        let t1 = std::time::Instant::now();
        let out = self.noise.noisy(
            ideal,
            (self.camera.depth_min, self.camera.depth_max),
            self.seed,
            index,
        );
        let times = CaptureTimes {
            render: (t1 - t0).as_secs_f64(),
            noise: t1.elapsed().as_secs_f64(),
        };
        let frame = RgbdFrame {
            index,
            capture_time: world.time(),
            latency: 0.0,
            intrinsics: self.camera.intrinsics,
            world_from_camera: self.camera.world_from_camera,
            color: out.color,
            depth: out.depth,
            ids: Some(out.ids),
        };
        Ok((frame, times))
    }

    /// Applies the sensor model to an ideal render of frame `index`.
    pub fn apply(&self, out: &mut RenderOutput, index: u64) {
        self.noise.apply(
            out,
            (self.camera.depth_min, self.camera.depth_max),
            self.seed,
            index,
        );
    }
}
