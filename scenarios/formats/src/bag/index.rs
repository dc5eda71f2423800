//! Indexing a bag: one pass over its messages that keeps what frames are made of (the stamps and
//! places of the colour, depth and id images), the camera info, TF and the ground truth; then
//! the camera and world frames, and each colour image paired with the depth and id images
//! nearest its stamp.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use stovsg_core::{Intrinsics, TrueFrame};

use super::msgs::{self, CameraInfo, Image, StringMsg, TfMessage};
use super::read::{BagReader, Plan, Slot, intrinsics_of, since, stamp_of, type_matches};
use super::records::{Messages, RawMsg};
use super::tf::{Rigid, TfBuffer, rigid_of};
use super::{BagInfo, Topics};
use crate::FormatsError;

/// Errors about the bag's files, as a whole.
struct Errors {
    file: String,
}

impl Errors {
    /// Something wrong with a whole topic.
    fn topic(&self, topic: &str, message: String) -> FormatsError {
        FormatsError::Topic {
            file: self.file.clone(),
            topic: topic.to_string(),
            message,
        }
    }

    /// Something wrong with message `index` of `topic`, at `field`.
    fn msg(&self, topic: &str, index: usize, field: &str, message: String) -> FormatsError {
        FormatsError::Message {
            file: self.file.clone(),
            topic: topic.to_string(),
            index,
            field: field.to_string(),
            message,
        }
    }
}

/// What the pass over the messages keeps.
#[derive(Default)]
struct Scan {
    /// Every topic seen, with its type and message count.
    seen: HashMap<String, (String, usize)>,
    color: Vec<Slot>,
    depth: Vec<Slot>,
    ids: Vec<Slot>,
    color_frame: Option<String>,
    info: Option<CameraInfo>,
    tf: TfBuffer,
    truth: Vec<(u64, usize, TrueFrame)>,
    bag_info: Option<BagInfo>,
    /// `/tf` transforms, timed once the time origin is known.
    dynamic_tf: Vec<(String, String, Rigid, u64)>,
    /// Messages so far, over all files.
    pos: usize,
}

impl Scan {
    /// Every message of one file.
    fn file(
        &mut self,
        path: &Path,
        bytes: &[u8],
        topics: &Topics,
        errs: &Errors,
    ) -> Result<(), FormatsError> {
        let mut last: Option<(String, usize)> = None;
        for m in Messages::new(bytes) {
            let m = m.map_err(|e| FormatsError::Container {
                file: path.display().to_string(),
                message: match &last {
                    Some((t, k)) => {
                        format!("damaged after message {k} of topic {t} (truncated or corrupt chunk?): {e}")
                    }
                    None => format!("damaged before its first message: {e}"),
                },
            })?;
            let entry = self
                .seen
                .entry(m.topic.clone())
                .or_insert_with(|| (m.schema.clone().unwrap_or_else(|| "?".into()), 0));
            let index = entry.1;
            entry.1 += 1;
            last = Some((m.topic.clone(), index));
            let here = self.pos;
            self.pos += 1;
            self.message(&m, index, here, topics, errs)?;
        }
        Ok(())
    }

    /// One message, message `index` of its topic and `here` of the bag; messages of topics the
    /// reader does not read are skipped.
    fn message(
        &mut self,
        m: &RawMsg,
        index: usize,
        here: usize,
        topics: &Topics,
        errs: &Errors,
    ) -> Result<(), FormatsError> {
        let topic = m.topic.clone();
        let schema = m.schema.clone();
        let want = if topic == topics.color || topic == topics.depth || topic == topics.ids {
            msgs::MsgType::Image
        } else if topic == topics.color_info {
            msgs::MsgType::CameraInfo
        } else if topic == topics.tf || topic == topics.tf_static {
            msgs::MsgType::TfMessage
        } else if topic == topics.truth || topic == topics.info {
            msgs::MsgType::String
        } else {
            return Ok(());
        };
        if !type_matches(schema.as_deref(), want) {
            return Err(errs.topic(
                &topic,
                format!(
                    "has type {}, expected {}",
                    schema.as_deref().unwrap_or("(no schema)"),
                    want.name()
                ),
            ));
        }
        if m.encoding != "cdr" {
            return Err(errs.topic(
                &topic,
                format!("message encoding `{}`, expected `cdr`", m.encoding),
            ));
        }
        let bad = |e: msgs::CdrError| errs.msg(&topic, index, "cdr", e.to_string());
        match want {
            msgs::MsgType::Image => {
                let img: Image = msgs::decode(&m.data).map_err(bad)?;
                let stamp = stamp_of(&img.header).ok_or_else(|| {
                    errs.msg(
                        &topic,
                        index,
                        "header.stamp",
                        "negative or nanosec ≥ 1e9".into(),
                    )
                })?;
                let slot = Slot {
                    pos: here,
                    stamp,
                    index,
                };
                if topic == topics.color {
                    self.color_frame
                        .get_or_insert_with(|| img.header.frame_id.clone());
                    self.color.push(slot);
                } else if topic == topics.depth {
                    self.depth.push(slot);
                } else {
                    self.ids.push(slot);
                }
            }
            msgs::MsgType::CameraInfo => {
                if self.info.is_none() {
                    self.info = Some(msgs::decode(&m.data).map_err(bad)?);
                }
            }
            msgs::MsgType::TfMessage => {
                let t: TfMessage = msgs::decode(&m.data).map_err(bad)?;
                for (j, e) in t.transforms.iter().enumerate() {
                    let pose = rigid_of(e).ok_or_else(|| {
                        errs.msg(
                            &topic,
                            index,
                            &format!("transforms[{j}].transform"),
                            "not finite, or a zero quaternion".into(),
                        )
                    })?;
                    if topic == topics.tf_static {
                        self.tf
                            .add(&e.header.frame_id, &e.child_frame_id, pose, None);
                    } else {
                        let s = stamp_of(&e.header).ok_or_else(|| {
                            errs.msg(
                                &topic,
                                index,
                                &format!("transforms[{j}].header.stamp"),
                                "negative or nanosec ≥ 1e9".into(),
                            )
                        })?;
                        self.dynamic_tf.push((
                            e.header.frame_id.clone(),
                            e.child_frame_id.clone(),
                            pose,
                            s,
                        ));
                    }
                }
            }
            msgs::MsgType::String => {
                let s: StringMsg = msgs::decode(&m.data).map_err(bad)?;
                if topic == topics.truth {
                    let t: TrueFrame = serde_json::from_str(&s.data).map_err(|e| {
                        errs.msg(
                            &topic,
                            index,
                            "data",
                            format!("not a ground-truth frame: {e}"),
                        )
                    })?;
                    self.truth.push((m.log_time, index, t));
                } else {
                    let i: BagInfo = serde_json::from_str(&s.data).map_err(|e| {
                        errs.msg(
                            &topic,
                            index,
                            "data",
                            format!("not a stovsg recording info: {e}"),
                        )
                    })?;
                    self.bag_info = Some(i);
                }
            }
        }
        Ok(())
    }

    /// The topics seen, for errors about a missing one.
    fn listing(&self) -> String {
        let mut t: Vec<String> = self
            .seen
            .iter()
            .map(|(k, (ty, n))| format!("{k} ({ty}, {n})"))
            .collect();
        t.sort();
        if t.is_empty() {
            "the bag has no messages".to_string()
        } else {
            format!("the bag has: {}", t.join(", "))
        }
    }
}

impl BagReader {
    /// Indexes the bag's `files` (the parts of one bag, in order).
    pub(super) fn index(
        files: Vec<(PathBuf, Vec<u8>)>,
        topics: &Topics,
    ) -> Result<Self, FormatsError> {
        let errs = Errors {
            file: files
                .iter()
                .map(|(p, _)| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
        };
        let mut scan = Scan::default();
        for (path, bytes) in &files {
            scan.file(path, bytes, topics, &errs)?;
        }
        let mut notes = Vec::new();
        let (intrinsics, camera_frame) = camera(&mut scan, topics, &errs, &mut notes)?;
        let origin_ns = match &scan.bag_info {
            Some(i) => i.time_origin_ns,
            None => scan.color.iter().map(|s| s.stamp).min().unwrap_or(0),
        };
        let secs = |ns: u64| since(ns, origin_ns);
        for (parent, child, pose, s) in std::mem::take(&mut scan.dynamic_tf) {
            scan.tf.add(&parent, &child, pose, Some(secs(s)));
        }
        let world_frame = match &topics.world_frame {
            Some(w) => w.clone(),
            None if scan.tf.is_empty() => {
                notes.push(format!(
                    "no TF in the bag: poses are in the camera frame `{camera_frame}`"
                ));
                camera_frame.clone()
            }
            None => scan
                .tf
                .root_of(&camera_frame)
                .map_err(|e| errs.topic(&topics.tf_static, e.to_string()))?,
        };
        let plans = plans(&mut scan, topics);
        Ok(Self {
            files,
            topics: topics.clone(),
            plans,
            tf: scan.tf,
            camera_frame,
            world_frame,
            intrinsics,
            info: scan.bag_info,
            truth: scan.truth.into_iter().map(|(_, _, t)| t).collect(),
            origin_ns,
            has_ids: !scan.ids.is_empty(),
            notes,
        })
    }
}

/// The camera: colour and depth present, its intrinsics from the camera info (distortion noted
/// and ignored), and its frame.
fn camera(
    scan: &mut Scan,
    topics: &Topics,
    errs: &Errors,
    notes: &mut Vec<String>,
) -> Result<(Intrinsics, String), FormatsError> {
    for (t, list) in [(&topics.color, &scan.color), (&topics.depth, &scan.depth)] {
        if list.is_empty() {
            return Err(errs.topic(
                t,
                format!(
                    "no messages; {} (set the topic with a flag)",
                    scan.listing()
                ),
            ));
        }
    }
    let Some(info) = scan.info.take() else {
        return Err(errs.topic(
            &topics.color_info,
            format!("no messages; {}", scan.listing()),
        ));
    };
    let intrinsics =
        intrinsics_of(&info).map_err(|(field, m)| errs.msg(&topics.color_info, 0, field, m))?;
    if info.d.iter().any(|d| *d != 0.0) {
        notes.push(format!(
            "{}: {} distortion ignored (the images are taken as rectified)",
            topics.color_info, info.distortion_model
        ));
    }
    let camera_frame = match (&topics.camera_frame, scan.color_frame.take()) {
        (Some(f), _) => f.clone(),
        (None, Some(f)) if !f.is_empty() => f,
        _ => {
            return Err(errs.msg(
                &topics.color,
                0,
                "header.frame_id",
                "empty; name the camera frame with --camera-frame".into(),
            ));
        }
    };
    Ok((intrinsics, camera_frame))
}

/// Each colour image, in stamp order, with the depth and id images nearest its stamp (within
/// the sync tolerance) and its frame index (the ground truth's at its stamp, else its rank).
fn plans(scan: &mut Scan, topics: &Topics) -> Vec<Plan> {
    scan.color.sort_by_key(|s| (s.stamp, s.pos));
    scan.depth.sort_by_key(|s| (s.stamp, s.pos));
    scan.ids.sort_by_key(|s| (s.stamp, s.pos));
    scan.truth.sort_by_key(|(t, k, _)| (*t, *k));
    let tol = (topics.sync_tolerance.max(0.0) * 1e9) as u64;
    let nearest = |list: &[Slot], t: u64| -> Option<Slot> {
        let k = list.partition_point(|s| s.stamp < t);
        [k.checked_sub(1), Some(k)]
            .into_iter()
            .flatten()
            .filter_map(|k| list.get(k))
            .filter(|s| s.stamp.abs_diff(t) <= tol)
            .min_by_key(|s| s.stamp.abs_diff(t))
            .copied()
    };
    let truth_at: HashMap<u64, u64> = scan.truth.iter().map(|(t, _, f)| (*t, f.frame)).collect();
    scan.color
        .iter()
        .enumerate()
        .map(|(k, c)| Plan {
            index: truth_at.get(&c.stamp).copied().unwrap_or(k as u64),
            stamp: c.stamp,
            color: *c,
            depth: nearest(&scan.depth, c.stamp),
            ids: nearest(&scan.ids, c.stamp),
        })
        .collect()
}
