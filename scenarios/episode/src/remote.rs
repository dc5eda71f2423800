//! The robot's side of an episode: the camera rendering at its rate, the ST-OVSG built from every
//! frame, the downlink delaying each frame, the ground truth kept for scoring, and the grasp
//! watched every step. The episode's loop calls [`Remote::on_step`] after each physics step.

use std::cell::RefCell;
use std::time::Instant;

use stovsg_latency::{Channel, FrameFate, PerceptionClock};
use stovsg_perception::RgbdFrame;
use stovsg_perception::eval::TrueFrame;
use stovsg_perception::pipeline::Pipeline;
use stovsg_sim::recording::true_frame;
use stovsg_sim::{InstanceId, RecordingWriter, Renderer, RgbdSensor, SimWorld};

use crate::EpisodeError;
use crate::record::ComputeRecord;
use crate::record::{HOLD_TIME, LIFT_CLEARANCE};

thread_local! {
    /// One renderer per worker thread, reused across episodes (creating a device is slow).
    static RENDERER: RefCell<Option<Renderer>> = const { RefCell::new(None) };
}

/// Drops this thread's renderer, if it has one. Call on every worker thread before the threads
/// go away: a renderer dropped by a thread-local destructor while the process exits races the
/// graphics driver's own teardown.
pub fn release_renderer() {
    drop(RENDERER.with(|r| r.borrow_mut().take()));
}

/// This thread's renderer (made for `intrinsics` the first time), cleared of the last episode's
/// geometry.
pub(crate) fn take_renderer(
    intrinsics: stovsg_perception::Intrinsics,
) -> Result<Renderer, EpisodeError> {
    let mut r = match RENDERER.with(|r| r.borrow_mut().take()) {
        Some(r) => r,
        None => Renderer::new(intrinsics)?,
    };
    r.clear_geometry();
    Ok(r)
}

/// The robot side: camera, perception and the downlink, fed every physics step by the episode's
/// loop.
pub(crate) struct Remote {
    pub(crate) sensor: RgbdSensor,
    /// Given back to the thread when the episode is over (see [`Drop`]).
    pub(crate) renderer: Option<Renderer>,
    pub(crate) pipeline: Pipeline,
    pub(crate) down: Channel,
    pub(crate) next: u64,
    pub(crate) truth: Vec<TrueFrame>,
    /// Seen-frame PNG for image-reading planners: (capture time, colour) of the newest frame that
    /// reached the operator by τ_u.
    pub(crate) keep_image_until: Option<f64>,
    pub(crate) seen_image: Option<(f64, Vec<u8>)>,
    pub(crate) recorder: Option<RecordingWriter>,
    /// The ROS 2 bag the camera's frames go to, when one is written.
    pub(crate) bag: Option<stovsg_formats::bag::BagWriter>,
    pub(crate) step_log: Option<std::io::BufWriter<std::fs::File>>,
    pub(crate) logged: Vec<(String, InstanceId)>,
    pub(crate) phase: &'static str,
    pub(crate) hold: HoldMonitor,
    pub(crate) rendering: f64,
    /// Of `rendering`: the renderer and the sensor model.
    pub(crate) render: f64,
    pub(crate) noise: f64,
    pub(crate) perception: f64,
    pub(crate) error: Option<EpisodeError>,
    /// The perception worker's compute latency.
    pub(crate) worker: PerceptionClock,
    /// (frame, when its graph exists) of every processed frame.
    pub(crate) ready: Vec<(u64, f64)>,
    /// Compute times and dropped frames.
    pub(crate) compute: ComputeRecord,
    /// τ_u (true time), and the newest capture the operator had seen by then.
    pub(crate) issue: f64,
    pub(crate) operator_capture: Option<f64>,
    /// Whether a detector failure is recorded and the episode goes on (an LVLM detector) or
    /// ends it (the ground truth cannot fail but on a bug).
    pub(crate) tolerate_detector: bool,
    pub(crate) detector_failures: crate::record::DetectorFailures,
    /// The Rerun recording, when one is written.
    pub(crate) rerun: Option<stovsg_formats::RerunLog>,
}

impl Remote {
    /// Captures every frame due by the world's time (and watches the grasp while executing).
    pub(crate) fn on_step(&mut self, world: &SimWorld) {
        if self.phase == "execute" {
            self.hold.on_step(world);
        }
        if let Some(log) = &mut self.step_log {
            use std::io::Write;
            let poses: Vec<serde_json::Value> = self
                .logged
                .iter()
                .filter_map(|(n, id)| {
                    let p = world.pose(*id)?;
                    Some(serde_json::json!({"name": n, "position": p.translation.to_array()}))
                })
                .collect();
            let line =
                serde_json::json!({"t": world.time(), "phase": self.phase, "objects": poses});
            let _ = writeln!(log, "{line}");
        }
        let half = 0.5 * world.timestep();
        while self.sensor.camera.frame_time(self.next) <= world.time() + half {
            if self.error.is_some() {
                return;
            }
            let n = self.next;
            self.next += 1;
            let t0 = Instant::now();
            let Some(renderer) = self.renderer.as_mut() else {
                self.error = Some(EpisodeError::NoRenderer);
                return;
            };
            let frame = self.sensor.capture_timed(renderer, world, n).map(|(f, t)| {
                self.render += t.render;
                self.noise += t.noise;
                f
            });
            self.rendering += t0.elapsed().as_secs_f64();
            let mut frame = match frame {
                Ok(f) => f,
                Err(e) => {
                    self.error = Some(EpisodeError::from(e).at_frame("frame ", n));
                    return;
                }
            };
            frame.latency = self.down.next_delay();
            if frame.capture_time + frame.latency <= self.issue {
                self.operator_capture = Some(frame.capture_time);
            }
            if let Some(until) = self.keep_image_until
                && frame.capture_time + frame.latency <= until
            {
                self.seen_image = Some((frame.capture_time, frame.color.clone()));
            }
            if self.worker.drops(frame.capture_time) {
                // The detector is busy: no graph, but the camera's recording keeps the frame.
                self.compute.dropped += 1;
                self.record(&frame, true_frame(world, &frame));
                continue;
            }
            let t1 = Instant::now();
            let truth = true_frame(world, &frame);
            let result = self.pipeline.process(&frame).map(|_| ());
            let wall = t1.elapsed().as_secs_f64();
            self.perception += wall;
            match result {
                Ok(()) => {}
                Err(stovsg_perception::pipeline::PipelineError::Detect(e))
                    if self.tolerate_detector =>
                {
                    // No graph for this frame; the detector was busy all the same.
                    self.detector_failures.add(n, e.to_string());
                    let _ = self.worker.process(n, frame.capture_time, wall);
                    continue;
                }
                Err(e) => self.error = Some(EpisodeError::from(e).at_frame("frame ", n)),
            }
            if let FrameFate::Processed {
                detect,
                graph,
                ready,
            } = self.worker.process(n, frame.capture_time, wall)
            {
                self.compute.detector.add(detect);
                self.compute.graph.add(graph);
                self.ready.push((n, ready));
            }
            if let Some(rr) = &self.rerun
                && let Err(e) = self.log_rerun(rr, world, &frame)
            {
                self.error = Some(e.into());
            }
            self.record(&frame, truth.clone());
            // The graph is scored on the objects only (the table and the arm are not detected).
            let mut truth = truth;
            truth
                .instances
                .retain(|i| !self.hold.not_objects.contains(&i.id));
            self.truth.push(truth);
        }
    }
}

impl Remote {
    /// A frame and its truth into the episode's recording folder and bag, when they are written.
    fn record(&mut self, frame: &RgbdFrame, truth: TrueFrame) {
        let n = frame.index;
        if let Some(b) = &mut self.bag
            && let Err(e) = b.frame(frame, Some(&truth))
        {
            self.error = Some(EpisodeError::from(e).at_frame("bag frame ", n));
        }
        if let Some(r) = &mut self.recorder
            && let Err(e) = r.write_frame_and_truth(frame, truth)
        {
            self.error = Some(EpisodeError::from(e).at_frame("recording frame ", n));
        }
    }

    /// One processed frame into the Rerun recording: the camera, the frame graph it made, the
    /// arm's links.
    fn log_rerun(
        &self,
        rr: &stovsg_formats::RerunLog,
        world: &SimWorld,
        frame: &stovsg_perception::RgbdFrame,
    ) -> Result<(), stovsg_formats::FormatsError> {
        rr.at(frame.capture_time, Some(frame.index));
        rr.frame(frame)?;
        if let Some(g) = self.pipeline.graphs().last()
            && g.frame == frame.index
        {
            rr.graph(g)?;
        }
        let links: Vec<(String, glam::Vec3, glam::Vec3)> = world
            .instances()
            .iter()
            .filter(|i| i.role == stovsg_sim::BodyRole::RobotLink)
            .filter_map(|i| {
                let s = world.state(i.id).ok()?;
                Some((i.name.clone(), s.aabb_min, s.aabb_max))
            })
            .collect();
        rr.arm(&links)
    }
}

/// Watches the gripper every physics step: a body is *held* once it has stayed lifted clear of the
/// table (bottom [`LIFT_CLEARANCE`] above the top, no contact with the table) between both fingers
/// for [`HOLD_TIME`]. Touching is not holding.
pub(crate) struct HoldMonitor {
    pub(crate) fingers: Vec<InstanceId>,
    /// Robot links and the table: never what is held.
    pub(crate) not_objects: Vec<InstanceId>,
    pub(crate) table: InstanceId,
    /// The body lifted between the fingers now, and since when (s).
    pub(crate) current: Option<(InstanceId, f64)>,
    /// The first body held.
    pub(crate) held: Option<InstanceId>,
}

impl HoldMonitor {
    pub(crate) fn on_step(&mut self, world: &SimWorld) {
        let [a, b] = self.fingers[..] else {
            return;
        };
        let cb = world.contacts(b);
        let between = world
            .contacts(a)
            .into_iter()
            .find(|x| cb.contains(x) && !self.not_objects.contains(x));
        let lifted = between.filter(|id| {
            world.state(*id).is_ok_and(|s| {
                s.aabb_min.z > world.table_top() + LIFT_CLEARANCE
                    && !s.contacts.contains(&self.table)
            })
        });
        let t = world.time();
        self.current = match (lifted, self.current) {
            (Some(id), Some((c, since))) if c == id => Some((c, since)),
            (Some(id), _) => Some((id, t)),
            (None, _) => None,
        };
        if let Some((id, since)) = self.current
            && self.held.is_none()
            && t - since + 0.5 * world.timestep() >= HOLD_TIME
        {
            self.held = Some(id);
        }
    }
}

impl Drop for Remote {
    /// Gives the renderer back to the thread for the next episode (not after a panic, which may
    /// have left it mid-frame).
    fn drop(&mut self) {
        if let Some(r) = self.renderer.take()
            && !std::thread::panicking()
        {
            RENDERER.with(|slot| *slot.borrow_mut() = Some(r));
        }
    }
}
