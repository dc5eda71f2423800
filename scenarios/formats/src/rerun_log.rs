//! Rerun recordings (`.rrd`) of episodes and of recorded sequences, for the Rerun viewer
//! (`rerun out.rrd`, the viewer of the `rerun-sdk` package on PyPI).
//!
//! Written with the `rerun` crate, pinned to 0.36.3 (the newest whose minimum Rust version this
//! project's toolchain meets; the Python package of the same version reads its files), with the
//! default features off: `sdk` to log, `rrd` to write files, `glam` for the vectors. Two
//! timelines: `sim_time` (simulated seconds, the robot's clock) and `frame` (the camera frame
//! index). Entities, world frame REP-103 (x forward, y left, z up; the camera's optical frame is
//! Rerun's RDF, so the pinhole needs no conversion):
//!
//! | entity | what |
//! |---|---|
//! | `world/camera` | the camera's pose (`Transform3D`) and intrinsics (`Pinhole`) |
//! | `world/camera/image`, `…/depth`, `…/segmentation` | colour, depth (mm, 16 bit), instance ids with class labels |
//! | `world/graph/nodes` | every node of the frame graph as a box labelled `#track label` |
//! | `world/graph/edges` | spatial edges as line strips between the nodes' centres |
//! | `events/temporal` | appeared / disappeared / moved / reappeared, as text |
//! | `world/arm` | the arm's links as their world boxes, per frame |
//! | `world/plan/target`, `world/plan/destination`, `world/truth/target` | the planned pick and place boxes, the intended object's true box |
//! | `events/operator` | the command's issue (τ_u) and its arrival |
//! | `verdict` | the episode's outcome |

use std::path::Path;

use glam::Vec3;
use stovsg_perception::RgbdFrame;
use stovsg_perception::frame_graph::FrameGraph;
use stovsg_perception::tracking::TemporalLabel;

use crate::FormatsError;

/// A recording being written.
pub struct RerunLog {
    rec: rerun::RecordingStream,
    path: String,
}

/// The timeline of simulated time.
pub const SIM_TIME: &str = "sim_time";
/// The timeline of camera frames.
pub const FRAME: &str = "frame";

impl RerunLog {
    /// Starts a recording into `path` (`.rrd`), under the application id `stovsg`.
    pub fn create(path: &Path, name: &str) -> Result<Self, FormatsError> {
        let p = path.display().to_string();
        let rec = rerun::RecordingStreamBuilder::new("stovsg")
            .recording_name(name)
            .save(path)
            .map_err(|e| FormatsError::Rerun {
                path: p.clone(),
                message: e.to_string(),
            })?;
        Ok(Self { rec, path: p })
    }

    fn check(&self, r: Result<(), rerun::RecordingStreamError>) -> Result<(), FormatsError> {
        r.map_err(|e| FormatsError::Rerun {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }

    /// Sets the time of what is logged next: simulated seconds, and the frame when there is one.
    pub fn at(&self, t: f64, frame: Option<u64>) {
        self.rec.set_duration_secs(SIM_TIME, t);
        match frame {
            Some(n) => self.rec.set_time_sequence(FRAME, n as i64),
            None => self.rec.disable_timeline(FRAME),
        }
    }

    /// The class labels of the segmentation image's ids (logged once, static).
    pub fn classes(&self, labels: &[(u32, String)]) -> Result<(), FormatsError> {
        let ctx: Vec<(u16, &str)> = labels
            .iter()
            .filter_map(|(id, l)| u16::try_from(*id).ok().map(|id| (id, l.as_str())))
            .collect();
        self.check(
            self.rec
                .log_static("world/camera", &rerun::AnnotationContext::new(ctx)),
        )
    }

    /// The instances' names and labels as the class labels of their ids ("name (label)").
    pub fn instance_classes(
        &self,
        instances: &[stovsg_core::recording::RecordedInstance],
    ) -> Result<(), FormatsError> {
        let classes: Vec<(u32, String)> = instances
            .iter()
            .map(|i| (i.id.0, format!("{} ({})", i.name, i.label)))
            .collect();
        self.classes(&classes)
    }

    /// One camera frame: pose, intrinsics, colour, depth and (when it has them) instance ids.
    pub fn frame(&self, f: &RgbdFrame) -> Result<(), FormatsError> {
        let k = f.intrinsics;
        let res = [k.width, k.height];
        let pose = f.world_from_camera;
        self.check(self.rec.log(
            "world/camera",
            &rerun::Transform3D::from_translation_rotation(
                pose.translation.to_array(),
                rerun::Quaternion::from_xyzw(pose.rotation.to_array()),
            ),
        ))?;
        self.check(
            self.rec.log(
                "world/camera",
                &rerun::Pinhole::from_focal_length_and_resolution(
                    [k.fx, k.fy],
                    [k.width as f32, k.height as f32],
                )
                .with_principal_point([k.cx, k.cy]),
            ),
        )?;
        // Depth as 16-bit millimetres, the D435i's own format (half the size of metres in f32).
        self.check(self.rec.log(
            "world/camera/image",
            &rerun::Image::from_rgb24(f.color.clone(), res),
        ))?;
        let depth: Vec<u8> = f
            .depth
            .iter()
            .flat_map(|d| ((d * 1000.0).round().clamp(0.0, 65535.0) as u16).to_le_bytes())
            .collect();
        self.check(self.rec.log(
            "world/camera/depth",
            &rerun::DepthImage::from_gray16(depth, res).with_meter(1000.0),
        ))?;
        if let Some(ids) = &f.ids {
            let bytes: Vec<u8> = ids
                .iter()
                .flat_map(|i| u16::try_from(*i).unwrap_or(u16::MAX).to_le_bytes())
                .collect();
            self.check(self.rec.log(
                "world/camera/segmentation",
                &rerun::SegmentationImage::new(
                    bytes,
                    rerun::ImageFormat::segmentation(res, rerun::ChannelDatatype::U16),
                ),
            ))?;
        }
        Ok(())
    }

    /// One frame graph: its nodes as labelled boxes, its spatial edges as lines between their
    /// centres, its temporal events as text.
    pub fn graph(&self, g: &FrameGraph) -> Result<(), FormatsError> {
        let centres: Vec<[f32; 3]> = g.nodes.iter().map(|n| n.centroid.to_array()).collect();
        let sizes: Vec<[f32; 3]> = g.nodes.iter().map(|n| n.size.to_array()).collect();
        let labels: Vec<String> = g
            .nodes
            .iter()
            .map(|n| format!("#{} {}", n.track.0, n.label))
            .collect();
        self.check(self.rec.log(
            "world/graph/nodes",
            &rerun::Boxes3D::from_centers_and_sizes(centres, sizes).with_labels(labels),
        ))?;
        let at = |t| g.nodes.iter().find(|n| n.track == t).map(|n| n.centroid);
        let (mut strips, mut names) = (Vec::new(), Vec::new());
        for e in &g.spatial {
            if let (Some(a), Some(b)) = (at(e.subject), at(e.object)) {
                strips.push(vec![a.to_array(), b.to_array()]);
                names.push(format!("{:?}", e.relation));
            }
        }
        self.check(self.rec.log(
            "world/graph/edges",
            &rerun::LineStrips3D::new(strips).with_labels(names),
        ))?;
        for e in g
            .temporal
            .iter()
            .filter(|e| e.label != TemporalLabel::SameInstance)
        {
            let what = format!("track {} {:?}", e.track.0, e.label).to_lowercase();
            self.check(self.rec.log("events/temporal", &rerun::TextLog::new(what)))?;
        }
        Ok(())
    }

    /// The arm's links as world boxes (name, lower and upper corner).
    pub fn arm(&self, links: &[(String, Vec3, Vec3)]) -> Result<(), FormatsError> {
        let centres: Vec<[f32; 3]> = links
            .iter()
            .map(|l| ((l.1 + l.2) / 2.0).to_array())
            .collect();
        let sizes: Vec<[f32; 3]> = links.iter().map(|l| (l.2 - l.1).to_array()).collect();
        let names: Vec<String> = links.iter().map(|l| l.0.clone()).collect();
        self.check(self.rec.log(
            "world/arm",
            &rerun::Boxes3D::from_centers_and_sizes(centres, sizes).with_labels(names),
        ))
    }

    /// A labelled box at `entity` (centre and size, m): a planned target or destination, a true
    /// box.
    pub fn boxed(
        &self,
        entity: &str,
        centre: Vec3,
        size: Vec3,
        label: &str,
    ) -> Result<(), FormatsError> {
        self.check(
            self.rec.log(
                entity,
                &rerun::Boxes3D::from_centers_and_sizes([centre.to_array()], [size.to_array()])
                    .with_labels([label]),
            ),
        )
    }

    /// A text event at `entity` (the operator's issue, the arrival, the verdict), at the time
    /// set last.
    pub fn note(&self, entity: &str, text: &str, warn: bool) -> Result<(), FormatsError> {
        let level = if warn {
            rerun::TextLogLevel::WARN
        } else {
            rerun::TextLogLevel::INFO
        };
        self.check(
            self.rec
                .log(entity, &rerun::TextLog::new(text).with_level(level)),
        )
    }

    /// Writes everything out.
    pub fn finish(self) -> Result<(), FormatsError> {
        self.rec.flush_blocking().map_err(|e| FormatsError::Rerun {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }
}
