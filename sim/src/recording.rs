//! Writes a recording folder (layout: [`stovsg_core::recording`]).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use stovsg_core::RgbdFrame;
use stovsg_core::recording::{FORMAT, FrameEntry, RecordingManifest, encode_npy_u32};
use stovsg_core::truth::{TrueFrame, TrueInstance};

use crate::error::{SimError, SimResult};
use crate::instance::{InstanceId, RecordedInstance};
use crate::noise::to_z16;
use crate::sensor::RgbdSensor;
use crate::world::SimWorld;

/// Writes frames, then `camera.json`, `instances.json` and `truth.json` (per-frame ground-truth
/// boxes and visibility, for evaluation) on [`RecordingWriter::finish`].
pub struct RecordingWriter {
    dir: PathBuf,
    manifest: RecordingManifest,
    truth: Vec<TrueFrame>,
}

/// Largest gap (m) between a body's bottom and a support's top for it to rest *on* that support
/// (with the two in contact).
pub const ON_CONTACT_TOL: f32 = 0.015;

/// The ground truth of a frame: every instance's world box, how many pixels of it are seen, what
/// it rests on (contact with the support's top face) and which container's interior holds it.
pub fn true_frame(world: &SimWorld, frame: &RgbdFrame) -> TrueFrame {
    let mut visible: std::collections::HashMap<u32, usize> = std::collections::HashMap::new();
    if let Some(ids) = &frame.ids {
        // Run by run (neighbouring pixels mostly share an id).
        for (id, run) in stovsg_core::id_runs(ids) {
            *visible.entry(id).or_default() += run.len();
        }
    }
    let states: Vec<crate::ObjectState> = world
        .instances()
        .iter()
        .filter_map(|i| world.state(i.id).ok())
        .collect();
    let containers: Vec<(InstanceId, stovsg_core::Pose, crate::shape::Interior)> = world
        .instances()
        .iter()
        .filter_map(|i| Some((i.id, world.pose(i.id)?, i.interior?)))
        .collect();
    TrueFrame {
        frame: frame.index,
        world_from_camera: frame.world_from_camera,
        instances: states
            .iter()
            .filter_map(|s| {
                let i = world.instance(s.id)?;
                let centre = (s.aabb_min + s.aabb_max) / 2.0;
                let on = s
                    .contacts
                    .iter()
                    .filter_map(|c| states.iter().find(|o| o.id == *c))
                    .filter(|o| {
                        (s.aabb_min.z - o.aabb_max.z).abs() <= ON_CONTACT_TOL
                            && centre.z > o.aabb_max.z
                    })
                    .map(|o| o.id)
                    .collect();
                let inside = containers
                    .iter()
                    .find(|(id, pose, interior)| {
                        *id != s.id && interior.contains(pose.inverse().transform_point(centre))
                    })
                    .map(|c| c.0);
                Some(TrueInstance {
                    id: s.id,
                    label: i.label.clone(),
                    synonyms: i.synonyms.clone(),
                    centre,
                    size: s.aabb_max - s.aabb_min,
                    visible_pixels: visible.get(&s.id.0).copied().unwrap_or(0),
                    on,
                    inside,
                })
            })
            .collect(),
    }
}

fn io(file: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        file: file.to_path_buf(),
        source,
    }
}

fn png_error(file: &Path) -> impl FnOnce(png::EncodingError) -> SimError + '_ {
    move |e| SimError::Io {
        file: file.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    }
}

/// Writes an 8-bit RGB or a 16-bit greyscale PNG.
fn write_png(
    path: &Path,
    w: u32,
    h: u32,
    colour: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> SimResult<()> {
    let file = File::create(path).map_err(io(path))?;
    let mut enc = png::Encoder::new(BufWriter::new(file), w, h);
    enc.set_color(colour);
    enc.set_depth(depth);
    enc.set_compression(png::Compression::Fast);
    let mut writer = enc.write_header().map_err(png_error(path))?;
    writer.write_image_data(data).map_err(png_error(path))?;
    writer.finish().map_err(png_error(path))
}

/// A false colour for an instance id (0 = black), well separated for neighbouring ids.
pub fn id_colour(id: u32) -> [u8; 3] {
    if id == 0 {
        return [0, 0, 0];
    }
    let hue = (id as f32 * 0.618_034).fract() * 6.0;
    let (s, v) = (0.75, if id.is_multiple_of(2) { 0.95 } else { 0.75 });
    let c = v * s;
    let x = c * (1.0 - (hue % 2.0 - 1.0).abs());
    let (r, g, b) = match hue as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r, g, b].map(|u| ((u + m) * 255.0).round() as u8)
}

impl RecordingWriter {
    /// Creates (or reuses) the folder and starts a manifest for `sensor` in `world`.
    pub fn create(dir: &Path, source: &str, sensor: &RgbdSensor) -> SimResult<Self> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let cam = &sensor.camera;
        Ok(Self {
            dir: dir.to_path_buf(),
            manifest: RecordingManifest {
                format: FORMAT.to_string(),
                source: source.to_string(),
                intrinsics: cam.intrinsics,
                world_from_camera: cam.world_from_camera,
                world_from_camera_matrix: RecordingManifest::matrix_of(&cam.world_from_camera),
                depth_unit: sensor.noise.depth_unit,
                depth_range: [cam.depth_min, cam.depth_max],
                noise: sensor.noise.enabled,
                seed: sensor.seed,
                frames: Vec::new(),
            },
            truth: Vec::new(),
        })
    }

    /// Writes one frame's images and records its ground truth from `world`.
    pub fn write_with_truth(&mut self, frame: &RgbdFrame, world: &SimWorld) -> SimResult<()> {
        self.write_frame_and_truth(frame, true_frame(world, frame))
    }

    /// Writes one frame's images with ground truth the caller already computed.
    pub fn write_frame_and_truth(&mut self, frame: &RgbdFrame, truth: TrueFrame) -> SimResult<()> {
        self.truth.push(truth);
        self.write(frame)
    }

    /// Writes one frame's images.
    pub fn write(&mut self, frame: &RgbdFrame) -> SimResult<()> {
        let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
        let n = frame.index;
        let color = format!("color_{n:06}.png");
        let depth = format!("depth_{n:06}.png");
        write_png(
            &self.dir.join(&color),
            w,
            h,
            png::ColorType::Rgb,
            png::BitDepth::Eight,
            &frame.color,
        )?;
        let z16 = to_z16(&frame.depth, self.manifest.depth_unit);
        let be: Vec<u8> = z16.iter().flat_map(|v| v.to_be_bytes()).collect();
        write_png(
            &self.dir.join(&depth),
            w,
            h,
            png::ColorType::Grayscale,
            png::BitDepth::Sixteen,
            &be,
        )?;
        let ids = if let Some(ids) = &frame.ids {
            let raw = format!("ids_{n:06}.npy");
            let p = self.dir.join(&raw);
            std::fs::write(&p, encode_npy_u32(ids, w, h)).map_err(io(&p))?;
            let view: Vec<u8> = ids.iter().flat_map(|i| id_colour(*i)).collect();
            write_png(
                &self.dir.join(format!("ids_{n:06}.png")),
                w,
                h,
                png::ColorType::Rgb,
                png::BitDepth::Eight,
                &view,
            )?;
            Some(raw)
        } else {
            None
        };
        self.manifest.frames.push(FrameEntry {
            index: n,
            capture_time: frame.capture_time,
            color,
            depth,
            ids,
        });
        Ok(())
    }

    /// Writes `camera.json` and `instances.json` and returns the manifest.
    pub fn finish(self, world: &SimWorld) -> SimResult<RecordingManifest> {
        let cam = self.dir.join("camera.json");
        let text = serde_json::to_string_pretty(&self.manifest).map_err(|e| SimError::Io {
            file: cam.clone(),
            source: std::io::Error::other(e),
        })?;
        std::fs::write(&cam, text).map_err(io(&cam))?;
        let inst = self.dir.join("instances.json");
        let infos: Vec<RecordedInstance> = world
            .instances()
            .iter()
            .map(RecordedInstance::from)
            .collect();
        let text = serde_json::to_string_pretty(&infos).map_err(|e| SimError::Io {
            file: inst.clone(),
            source: std::io::Error::other(e),
        })?;
        std::fs::write(&inst, text).map_err(io(&inst))?;
        if !self.truth.is_empty() {
            let tp = self.dir.join("truth.json");
            let text = serde_json::to_string(&self.truth).map_err(|e| SimError::Io {
                file: tp.clone(),
                source: std::io::Error::other(e),
            })?;
            std::fs::write(&tp, text).map_err(io(&tp))?;
        }
        Ok(self.manifest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn id_colours_differ_for_neighbours() {
        assert_eq!(id_colour(0), [0, 0, 0]);
        for i in 1..40 {
            assert_ne!(id_colour(i), id_colour(i + 1));
            assert_ne!(id_colour(i), [0, 0, 0]);
        }
    }
}
