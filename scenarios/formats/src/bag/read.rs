//! Reading a rosbag2 MCAP recording into posed RGB-D frames (see the module docs of
//! [`crate::bag`] for the topics).
//!
//! The bag is read twice: once to index it (stamps, camera info, TF, ground truth; `index.rs`),
//! once to decode the images of each frame in order (here), so only the frames being paired are
//! held decoded. `records.rs` reads the MCAP records both times.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use stovsg_core::TrueFrame;
use stovsg_core::{Intrinsics, Pose, RgbdFrame};

use super::msgs::{self, CameraInfo, Image};
use super::records::Messages;
use super::tf::{Rigid, TfBuffer};
use super::{BagInfo, Topics};
use crate::FormatsError;

/// One message's place: its position in the file's message stream, stamp and index on its topic.
#[derive(Clone, Copy, Debug)]
pub(super) struct Slot {
    pub(super) pos: usize,
    pub(super) stamp: u64,
    pub(super) index: usize,
}

/// The messages one frame is made of.
#[derive(Clone, Debug)]
pub(super) struct Plan {
    pub(super) index: u64,
    pub(super) stamp: u64,
    pub(super) color: Slot,
    pub(super) depth: Option<Slot>,
    pub(super) ids: Option<Slot>,
}

impl Plan {
    /// The messages the frame is made of.
    fn slots(&self) -> impl Iterator<Item = Slot> {
        [Some(self.color), self.depth, self.ids]
            .into_iter()
            .flatten()
    }
}

/// A bag opened for reading: its index, camera and ground truth.
#[derive(Debug)]
pub struct BagReader {
    pub(super) files: Vec<(PathBuf, Vec<u8>)>,
    pub(super) topics: Topics,
    pub(super) plans: Vec<Plan>,
    pub(super) tf: TfBuffer,
    /// The camera's optical frame.
    pub camera_frame: String,
    /// The world frame poses are given in.
    pub world_frame: String,
    /// The colour camera's intrinsics (from the first camera info).
    pub intrinsics: Intrinsics,
    /// `/stovsg/recording`, when the bag has it.
    pub info: Option<BagInfo>,
    /// `/stovsg/truth`, in frame order (empty when the bag has none).
    pub truth: Vec<TrueFrame>,
    /// Stamp of capture time 0 (ns).
    pub origin_ns: u64,
    /// Whether the bag has ground-truth instance ids.
    pub has_ids: bool,
    /// Notes on what was read leniently (distortion ignored, no TF ...), for the log.
    pub notes: Vec<String>,
}

/// The `.mcap` files of a bag: the file itself, or the sorted `.mcap` files of a rosbag2 folder.
fn mcap_files(path: &Path) -> Result<Vec<PathBuf>, FormatsError> {
    let io = |source| FormatsError::Io {
        file: path.display().to_string(),
        source,
    };
    if !path.is_dir() {
        return Ok(vec![path.to_path_buf()]);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(FormatsError::Container {
            file: path.display().to_string(),
            message: "a folder with no .mcap file (only MCAP storage is read; convert .db3 bags \
                      with `ros2 bag convert`)"
                .into(),
        });
    }
    Ok(files)
}

pub(super) fn stamp_of(h: &msgs::Header) -> Option<u64> {
    h.stamp.nanos()
}

/// The expected type of a topic, accepting both `pkg/msg/Type` and `pkg/Type`.
pub(super) fn type_matches(schema: Option<&str>, want: msgs::MsgType) -> bool {
    let name = want.name();
    schema.is_some_and(|s| s == name || s == name.replace("/msg/", "/"))
}

impl BagReader {
    /// Opens and indexes the bag at `path` (an `.mcap` file or a rosbag2 folder).
    pub fn open(path: &Path, topics: &Topics) -> Result<Self, FormatsError> {
        let mut files = Vec::new();
        for f in mcap_files(path)? {
            let bytes = std::fs::read(&f).map_err(|source| FormatsError::Io {
                file: f.display().to_string(),
                source,
            })?;
            files.push((f, bytes));
        }
        Self::index(files, topics)
    }

    /// Indexes bag bytes already in memory (`name` is used in errors).
    pub fn from_bytes(name: &str, bytes: Vec<u8>, topics: &Topics) -> Result<Self, FormatsError> {
        Self::index(vec![(PathBuf::from(name), bytes)], topics)
    }

    /// Frames in the bag (colour images).
    pub fn len(&self) -> usize {
        self.plans.len()
    }

    /// Whether the bag has no frame.
    pub fn is_empty(&self) -> bool {
        self.plans.is_empty()
    }

    /// The files read, for messages.
    pub fn name(&self) -> String {
        self.files
            .iter()
            .map(|(p, _)| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }

    fn msg_err(&self, topic: &str, index: usize, field: &str, message: String) -> FormatsError {
        FormatsError::Message {
            file: self.name(),
            topic: topic.to_string(),
            index,
            field: field.to_string(),
            message,
        }
    }

    /// The frames in stamp order; a frame that cannot be assembled is an `Err` and the rest go on.
    pub fn frames(&self) -> impl Iterator<Item = Result<RgbdFrame, FormatsError>> + '_ {
        let mut wanted: HashMap<usize, usize> = HashMap::new();
        for p in &self.plans {
            for s in p.slots() {
                *wanted.entry(s.pos).or_default() += 1;
            }
        }
        FrameIter {
            bag: self,
            streams: self.files.iter().map(|(_, b)| Messages::new(b)).collect(),
            pos: 0,
            next: 0,
            wanted,
            stash: HashMap::new(),
            done: false,
        }
    }

    fn assemble(
        &self,
        p: &Plan,
        stash: &HashMap<usize, Vec<u8>>,
    ) -> Result<RgbdFrame, FormatsError> {
        let t = &self.topics;
        let get = |s: &Slot| stash.get(&s.pos).map(Vec::as_slice).unwrap_or_default();
        let decode = |topic: &str, s: &Slot| -> Result<Image<'_>, FormatsError> {
            msgs::decode::<Image>(get(s))
                .map_err(|e| self.msg_err(topic, s.index, "cdr", e.to_string()))
        };
        let c = decode(&t.color, &p.color)?;
        let k = self.intrinsics;
        let check_size = |topic: &str, s: &Slot, img: &Image| {
            if (img.width, img.height) == (k.width, k.height) {
                Ok(())
            } else {
                Err(self.msg_err(
                    topic,
                    s.index,
                    "width/height",
                    format!(
                        "{}x{}, but the camera info says {}x{}",
                        img.width, img.height, k.width, k.height
                    ),
                ))
            }
        };
        check_size(&t.color, &p.color, &c)?;
        let color = color_rgb(&c).map_err(|(f, m)| self.msg_err(&t.color, p.color.index, f, m))?;
        let ds = p.depth.ok_or_else(|| {
            self.msg_err(
                &t.color,
                p.color.index,
                "header.stamp",
                format!(
                    "no depth image on {} within {} s of this colour image",
                    t.depth, t.sync_tolerance
                ),
            )
        })?;
        let d = decode(&t.depth, &ds)?;
        check_size(&t.depth, &ds, &d)?;
        let depth = depth_m(&d).map_err(|(f, m)| self.msg_err(&t.depth, ds.index, f, m))?;
        let ids = match p.ids {
            Some(s) => {
                let i = decode(&t.ids, &s)?;
                check_size(&t.ids, &s, &i)?;
                Some(ids_u32(&i).map_err(|(f, m)| self.msg_err(&t.ids, s.index, f, m))?)
            }
            None if self.has_ids => {
                return Err(self.msg_err(
                    &t.color,
                    p.color.index,
                    "header.stamp",
                    format!(
                        "no instance-id image on {} within {} s",
                        t.ids, t.sync_tolerance
                    ),
                ));
            }
            None => None,
        };
        let capture_time = since(p.stamp, self.origin_ns);
        let pose = self
            .tf
            .lookup(&self.world_frame, &self.camera_frame, capture_time)
            .map_err(|e| self.msg_err(&t.color, p.color.index, "header.frame_id", e.to_string()))?;
        Ok(RgbdFrame {
            index: p.index,
            capture_time,
            latency: 0.0,
            intrinsics: k,
            world_from_camera: pose_of(&pose),
            color,
            depth,
            ids,
        })
    }
}

/// Seconds from `origin` to `ns` (both in ns since the epoch), exact to the nanosecond.
pub(super) fn since(ns: u64, origin: u64) -> f64 {
    (ns as i128 - origin as i128) as f64 * 1e-9
}

/// The f32 pose of an f64 transform.
fn pose_of(r: &Rigid) -> Pose {
    Pose::new(r.translation.as_vec3(), r.rotation.as_quat().normalize())
}

/// Intrinsics from a camera info's `K`; the error names the field.
pub(super) fn intrinsics_of(info: &CameraInfo) -> Result<Intrinsics, (&'static str, String)> {
    let k = info.k;
    let ok = |v: f64| v.is_finite();
    if info.width == 0 || info.height == 0 {
        return Err(("width/height", format!("{}x{}", info.width, info.height)));
    }
    if !(k[0] > 0.0 && k[4] > 0.0 && ok(k[0]) && ok(k[4]) && ok(k[2]) && ok(k[5])) {
        return Err(("k", format!("no focal lengths in {k:?}")));
    }
    Ok(Intrinsics {
        width: info.width,
        height: info.height,
        fx: k[0] as f32,
        fy: k[4] as f32,
        cx: k[2] as f32,
        cy: k[5] as f32,
    })
}

/// The rows of an image: checks `step` and `data` against `bpp` bytes per pixel.
fn rows<'a>(
    img: &'a Image,
    bpp: usize,
) -> Result<impl Iterator<Item = &'a [u8]>, (&'static str, String)> {
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    if step < w * bpp {
        return Err((
            "step",
            format!("{step} bytes, fewer than width × {bpp} = {}", w * bpp),
        ));
    }
    let need = step.saturating_mul(h.saturating_sub(1)) + w * bpp;
    if h > 0 && img.data.len() < need {
        return Err((
            "data",
            format!(
                "{} bytes, expected at least {need} for {w}x{h} with step {step}",
                img.data.len()
            ),
        ));
    }
    Ok((0..h).map(move |r| &img.data[r * step..r * step + w * bpp]))
}

/// RGB8 from rgb8/bgr8/rgba8/bgra8.
fn color_rgb(img: &Image) -> Result<Vec<u8>, (&'static str, String)> {
    let (bpp, order): (usize, [usize; 3]) = match img.encoding.as_str() {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" => (4, [2, 1, 0]),
        e => {
            return Err((
                "encoding",
                format!("`{e}` is not a colour encoding read here (rgb8, bgr8, rgba8, bgra8)"),
            ));
        }
    };
    let mut out = Vec::with_capacity(img.width as usize * img.height as usize * 3);
    for row in rows(img, bpp)? {
        for px in row.chunks_exact(bpp) {
            out.extend(order.map(|c| px[c]));
        }
    }
    Ok(out)
}

/// Each pixel's `N` bytes, in little-endian order whatever the image's byte order.
fn words<'a, const N: usize>(
    img: &'a Image,
) -> Result<impl Iterator<Item = [u8; N]> + 'a, (&'static str, String)> {
    let be = img.is_bigendian != 0;
    Ok(rows(img, N)?.flat_map(move |row| {
        row.chunks_exact(N).map(move |c| {
            let mut w = [0u8; N];
            w.copy_from_slice(c);
            if be {
                w.reverse();
            }
            w
        })
    }))
}

/// Metres from 16UC1/mono16 (mm) or 32FC1 (m); invalid values become 0.
fn depth_m(img: &Image) -> Result<Vec<f32>, (&'static str, String)> {
    match img.encoding.as_str() {
        "16UC1" | "mono16" => Ok(words::<2>(img)?
            .map(|w| u16::from_le_bytes(w) as f32 * 0.001)
            .collect()),
        "32FC1" => Ok(words::<4>(img)?
            .map(f32::from_le_bytes)
            .map(|v| if v.is_finite() && v > 0.0 { v } else { 0.0 })
            .collect()),
        e => Err((
            "encoding",
            format!("`{e}` is not a depth encoding read here (16UC1 in mm, 32FC1 in m)"),
        )),
    }
}

/// Instance ids from 32SC1.
fn ids_u32(img: &Image) -> Result<Vec<u32>, (&'static str, String)> {
    if img.encoding != "32SC1" {
        return Err(("encoding", format!("`{}`, expected 32SC1", img.encoding)));
    }
    words::<4>(img)?
        .map(i32::from_le_bytes)
        .map(|v| u32::try_from(v).map_err(|_| ("data", format!("negative instance id {v}"))))
        .collect()
}

/// Walks the message streams once, stashing the messages the frames need and handing out each
/// frame as soon as all of its messages have been read.
struct FrameIter<'a> {
    bag: &'a BagReader,
    streams: Vec<Messages<'a>>,
    pos: usize,
    next: usize,
    wanted: HashMap<usize, usize>,
    stash: HashMap<usize, Vec<u8>>,
    done: bool,
}

impl FrameIter<'_> {
    fn last_pos(p: &Plan) -> usize {
        p.slots().map(|s| s.pos).max().unwrap_or(0)
    }
}

impl Iterator for FrameIter<'_> {
    type Item = Result<RgbdFrame, FormatsError>;

    fn next(&mut self) -> Option<Self::Item> {
        let plan = self.bag.plans.get(self.next)?;
        let need = Self::last_pos(plan);
        while !self.done && self.pos <= need {
            let Some(stream) = self.streams.first_mut() else {
                self.done = true;
                break;
            };
            match stream.next() {
                Some(Ok(m)) => {
                    if self.wanted.contains_key(&self.pos) {
                        self.stash.insert(self.pos, m.data);
                    }
                    self.pos += 1;
                }
                // The index pass read every message without error; a stream that ends or fails
                // now has changed under us.
                Some(Err(_)) | None => {
                    self.streams.remove(0);
                }
            }
        }
        self.next += 1;
        let out = self.bag.assemble(plan, &self.stash);
        for s in plan.slots() {
            if let Some(n) = self.wanted.get_mut(&s.pos) {
                *n -= 1;
                if *n == 0 {
                    self.wanted.remove(&s.pos);
                    self.stash.remove(&s.pos);
                }
            }
        }
        Some(out)
    }
}
