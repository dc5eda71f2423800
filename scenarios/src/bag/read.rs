//! Reading a rosbag2 MCAP recording into posed RGB-D frames (see the module docs of
//! [`crate::bag`] for the topics).
//!
//! The bag is read twice: once to index it (stamps, camera info, TF, ground truth), once to
//! decode the images of each frame in order, so only the frames being paired are held decoded.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use stovsg_core::TrueFrame;
use stovsg_core::{Intrinsics, Pose, RgbdFrame};

use super::msgs::{self, CameraInfo, Image, StringMsg, TfMessage};
use super::tf::{Rigid, TfBuffer, rigid_of};
use super::{BagError, BagInfo, Topics};

/// One message's place: its position in the file's message stream, stamp and index on its topic.
#[derive(Clone, Copy, Debug)]
struct Slot {
    pos: usize,
    stamp: u64,
    index: usize,
}

/// The messages one frame is made of.
#[derive(Clone, Debug)]
struct Plan {
    index: u64,
    stamp: u64,
    color: Slot,
    depth: Option<Slot>,
    ids: Option<Slot>,
}

/// Largest decompressed chunk or record accepted: a thousand times the file, at least 64 MiB and
/// at most 4 GiB (a damaged length field must not make the reader allocate exabytes).
fn record_limit(file_len: usize) -> usize {
    file_len.saturating_mul(1000).clamp(64 << 20, 4 << 30)
}

/// One message of a bag with what its channel says about it.
struct RawMsg {
    topic: String,
    schema: Option<String>,
    encoding: String,
    log_time: u64,
    data: Vec<u8>,
}

/// The messages of one MCAP file in file order: `mcap`'s sans-I/O reader walks the records with a
/// bound on their sizes; chunks are unpacked here, in one bounded call to zstd or lz4 and checked
/// against their CRC, so damaged compressed data is an error, never a long or unbounded loop.
struct Messages<'a> {
    reader: mcap::sans_io::linear_reader::LinearReader,
    buf: &'a [u8],
    limit: usize,
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, (String, u16, String)>,
    /// The unpacked records of the chunk being read, and where the next one starts.
    chunk: Vec<u8>,
    at: usize,
    failed: bool,
}

/// Decompresses a chunk's records into at most `size` bytes.
fn unpack(
    header: &mcap::records::ChunkHeader,
    data: &[u8],
    limit: usize,
) -> Result<Vec<u8>, String> {
    let size = usize::try_from(header.uncompressed_size)
        .ok()
        .filter(|s| *s <= limit)
        .ok_or_else(|| {
            format!(
                "a chunk claims {} uncompressed bytes, over the limit of {limit}",
                header.uncompressed_size
            )
        })?;
    let out = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size).map_err(|e| format!("zstd chunk: {e}"))?,
        "lz4" => {
            use std::io::Read;
            let mut out = Vec::new();
            lz4::Decoder::new(data)
                .map_err(|e| format!("lz4 chunk: {e}"))?
                .take(size as u64)
                .read_to_end(&mut out)
                .map_err(|e| format!("lz4 chunk: {e}"))?;
            out
        }
        c => return Err(format!("chunk compression `{c}` is not zstd, lz4 or none")),
    };
    if out.len() != size {
        return Err(format!(
            "a chunk unpacks to {} bytes, its header says {size}",
            out.len()
        ));
    }
    if header.uncompressed_crc != 0 && crc32fast::hash(&out) != header.uncompressed_crc {
        return Err("a chunk fails its CRC check".into());
    }
    Ok(out)
}

impl<'a> Messages<'a> {
    fn new(buf: &'a [u8]) -> Self {
        let limit = record_limit(buf.len());
        let options = mcap::sans_io::linear_reader::LinearReaderOptions::default()
            .with_record_length_limit(limit)
            .with_emit_chunks(true);
        Self {
            reader: mcap::sans_io::linear_reader::LinearReader::new_with_options(options),
            buf,
            limit,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            chunk: Vec::new(),
            at: 0,
            failed: false,
        }
    }

    /// The next record of the chunk being read: (opcode, body).
    fn chunk_record(&mut self) -> Option<Result<(u8, std::ops::Range<usize>), String>> {
        let rest = self.chunk.len() - self.at;
        if rest == 0 {
            return None;
        }
        if rest < 9 {
            return Some(Err(format!("{rest} stray bytes at the end of a chunk")));
        }
        let op = self.chunk[self.at];
        let mut len = [0u8; 8];
        len.copy_from_slice(&self.chunk[self.at + 1..self.at + 9]);
        let len = u64::from_le_bytes(len);
        let body = self.at + 9;
        match usize::try_from(len)
            .ok()
            .filter(|l| *l <= self.chunk.len() - body)
        {
            Some(l) => {
                self.at = body + l;
                Some(Ok((op, body..body + l)))
            }
            None => Some(Err(format!(
                "a record in a chunk claims {len} bytes, past the chunk's end"
            ))),
        }
    }

    /// Handles one record; a message comes back.
    fn take(&mut self, record: mcap::records::Record<'_>) -> Result<Option<RawMsg>, String> {
        use mcap::records::Record;
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                self.channels
                    .insert(c.id, (c.topic, c.schema_id, c.message_encoding));
            }
            Record::Message { header, data } => {
                let Some((topic, schema, encoding)) = self.channels.get(&header.channel_id) else {
                    return Err(format!(
                        "a message on channel {} that no channel record declared",
                        header.channel_id
                    ));
                };
                return Ok(Some(RawMsg {
                    topic: topic.clone(),
                    schema: self.schemas.get(schema).cloned(),
                    encoding: encoding.clone(),
                    log_time: header.log_time,
                    data: data.into_owned(),
                }));
            }
            _ => {}
        }
        Ok(None)
    }

    fn step(&mut self) -> Option<Result<RawMsg, String>> {
        use mcap::sans_io::linear_reader::LinearReadEvent;
        loop {
            if let Some(r) = self.chunk_record() {
                let got = r.and_then(|(op, body)| {
                    let chunk = std::mem::take(&mut self.chunk);
                    let out = mcap::parse_record(op, &chunk[body])
                        .map_err(|e| e.to_string())
                        .and_then(|rec| self.take(rec.into_owned()));
                    self.chunk = chunk;
                    out
                });
                match got {
                    Ok(Some(m)) => return Some(Ok(m)),
                    Ok(None) => continue,
                    Err(e) => return Some(Err(e)),
                }
            }
            let record = match self.reader.next_event()? {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(self.buf.len());
                    self.reader.insert(n).copy_from_slice(&self.buf[..n]);
                    self.reader.notify_read(n);
                    self.buf = &self.buf[n..];
                    continue;
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    mcap::parse_record(opcode, data).map(|r| r.into_owned())
                }
                Err(e) => Err(e),
            };
            let record = match record {
                Ok(r) => r,
                Err(e) => return Some(Err(e.to_string())),
            };
            if let mcap::records::Record::Chunk { header, data } = &record {
                match unpack(header, data, self.limit) {
                    Ok(c) => {
                        self.chunk = c;
                        self.at = 0;
                    }
                    Err(e) => return Some(Err(e)),
                }
                continue;
            }
            match self.take(record) {
                Ok(Some(m)) => return Some(Ok(m)),
                Ok(None) => {}
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

impl Iterator for Messages<'_> {
    type Item = Result<RawMsg, String>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let out = self.step();
        if matches!(out, Some(Err(_))) {
            self.failed = true;
        }
        out
    }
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
    files: Vec<(PathBuf, Vec<u8>)>,
    topics: Topics,
    plans: Vec<Plan>,
    tf: TfBuffer,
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
fn mcap_files(path: &Path) -> Result<Vec<PathBuf>, BagError> {
    let io = |source| BagError::Io {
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
        return Err(BagError::Container {
            file: path.display().to_string(),
            message: "a folder with no .mcap file (only MCAP storage is read; convert .db3 bags \
                      with `ros2 bag convert`)"
                .into(),
        });
    }
    Ok(files)
}

fn stamp_of(h: &msgs::Header) -> Option<u64> {
    h.stamp.nanos()
}

/// The expected type of a topic, accepting both `pkg/msg/Type` and `pkg/Type`.
fn type_matches(schema: Option<&str>, want: msgs::MsgType) -> bool {
    let name = want.name();
    schema.is_some_and(|s| s == name || s == name.replace("/msg/", "/"))
}

impl BagReader {
    /// Opens and indexes the bag at `path` (an `.mcap` file or a rosbag2 folder).
    pub fn open(path: &Path, topics: &Topics) -> Result<Self, BagError> {
        let mut files = Vec::new();
        for f in mcap_files(path)? {
            let bytes = std::fs::read(&f).map_err(|source| BagError::Io {
                file: f.display().to_string(),
                source,
            })?;
            files.push((f, bytes));
        }
        Self::index(files, topics)
    }

    /// Indexes bag bytes already in memory (`name` is used in errors).
    pub fn from_bytes(name: &str, bytes: Vec<u8>, topics: &Topics) -> Result<Self, BagError> {
        Self::index(vec![(PathBuf::from(name), bytes)], topics)
    }

    fn index(files: Vec<(PathBuf, Vec<u8>)>, topics: &Topics) -> Result<Self, BagError> {
        let file = files
            .iter()
            .map(|(p, _)| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ");
        let topic_err = |topic: &str, message: String| BagError::Topic {
            file: file.clone(),
            topic: topic.to_string(),
            message,
        };
        let msg_err = |topic: &str, index: usize, field: &str, message: String| BagError::Message {
            file: file.clone(),
            topic: topic.to_string(),
            index,
            field: field.to_string(),
            message,
        };
        let mut seen: HashMap<String, (String, usize)> = HashMap::new();
        let (mut color, mut depth, mut ids) = (Vec::new(), Vec::new(), Vec::new());
        let mut color_frame: Option<String> = None;
        let mut info: Option<CameraInfo> = None;
        let mut tf = TfBuffer::default();
        let mut truth: Vec<(u64, usize, TrueFrame)> = Vec::new();
        let mut bag_info: Option<BagInfo> = None;
        let mut dynamic_tf = Vec::new();
        let mut pos = 0usize;
        for (path, bytes) in &files {
            let stream = Messages::new(bytes);
            let mut last: Option<(String, usize)> = None;
            for m in stream {
                let m = m.map_err(|e| BagError::Container {
                    file: path.display().to_string(),
                    message: match &last {
                        Some((t, k)) => {
                            format!("damaged after message {k} of topic {t} (truncated or corrupt chunk?): {e}")
                        }
                        None => format!("damaged before its first message: {e}"),
                    },
                })?;
                let topic = m.topic.clone();
                let schema = m.schema.clone();
                let entry = seen
                    .entry(topic.clone())
                    .or_insert_with(|| (schema.clone().unwrap_or_else(|| "?".into()), 0));
                let index = entry.1;
                entry.1 += 1;
                last = Some((topic.clone(), index));
                let here = pos;
                pos += 1;
                let want = if topic == topics.color || topic == topics.depth || topic == topics.ids
                {
                    msgs::MsgType::Image
                } else if topic == topics.color_info {
                    msgs::MsgType::CameraInfo
                } else if topic == topics.tf || topic == topics.tf_static {
                    msgs::MsgType::TfMessage
                } else if topic == topics.truth || topic == topics.info {
                    msgs::MsgType::String
                } else {
                    continue;
                };
                if !type_matches(schema.as_deref(), want) {
                    return Err(topic_err(
                        &topic,
                        format!(
                            "has type {}, expected {}",
                            schema.as_deref().unwrap_or("(no schema)"),
                            want.name()
                        ),
                    ));
                }
                if m.encoding != "cdr" {
                    return Err(topic_err(
                        &topic,
                        format!("message encoding `{}`, expected `cdr`", m.encoding),
                    ));
                }
                let bad = |e: msgs::CdrError| msg_err(&topic, index, "cdr", e.to_string());
                match want {
                    msgs::MsgType::Image => {
                        let img: Image = msgs::decode(&m.data).map_err(bad)?;
                        let stamp = stamp_of(&img.header).ok_or_else(|| {
                            msg_err(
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
                            color_frame.get_or_insert_with(|| img.header.frame_id.clone());
                            color.push(slot);
                        } else if topic == topics.depth {
                            depth.push(slot);
                        } else {
                            ids.push(slot);
                        }
                    }
                    msgs::MsgType::CameraInfo => {
                        if info.is_none() {
                            info = Some(msgs::decode(&m.data).map_err(bad)?);
                        }
                    }
                    msgs::MsgType::TfMessage => {
                        let t: TfMessage = msgs::decode(&m.data).map_err(bad)?;
                        for (j, e) in t.transforms.iter().enumerate() {
                            let pose = rigid_of(e).ok_or_else(|| {
                                msg_err(
                                    &topic,
                                    index,
                                    &format!("transforms[{j}].transform"),
                                    "not finite, or a zero quaternion".into(),
                                )
                            })?;
                            if topic == topics.tf_static {
                                tf.add(&e.header.frame_id, &e.child_frame_id, pose, None);
                            } else {
                                let s = stamp_of(&e.header).ok_or_else(|| {
                                    msg_err(
                                        &topic,
                                        index,
                                        &format!("transforms[{j}].header.stamp"),
                                        "negative or nanosec ≥ 1e9".into(),
                                    )
                                })?;
                                dynamic_tf.push((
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
                                msg_err(
                                    &topic,
                                    index,
                                    "data",
                                    format!("not a ground-truth frame: {e}"),
                                )
                            })?;
                            truth.push((m.log_time, index, t));
                        } else {
                            let i: BagInfo = serde_json::from_str(&s.data).map_err(|e| {
                                msg_err(
                                    &topic,
                                    index,
                                    "data",
                                    format!("not a stovsg recording info: {e}"),
                                )
                            })?;
                            bag_info = Some(i);
                        }
                    }
                }
            }
        }
        let listing = || {
            let mut t: Vec<String> = seen
                .iter()
                .map(|(k, (ty, n))| format!("{k} ({ty}, {n})"))
                .collect();
            t.sort();
            if t.is_empty() {
                "the bag has no messages".to_string()
            } else {
                format!("the bag has: {}", t.join(", "))
            }
        };
        for (t, list) in [(&topics.color, &color), (&topics.depth, &depth)] {
            if list.is_empty() {
                return Err(topic_err(
                    t,
                    format!("no messages; {} (set the topic with a flag)", listing()),
                ));
            }
        }
        let Some(info) = info else {
            return Err(topic_err(
                &topics.color_info,
                format!("no messages; {}", listing()),
            ));
        };
        let intrinsics =
            intrinsics_of(&info).map_err(|(field, m)| msg_err(&topics.color_info, 0, field, m))?;
        let mut notes = Vec::new();
        if info.d.iter().any(|d| *d != 0.0) {
            notes.push(format!(
                "{}: {} distortion ignored (the images are taken as rectified)",
                topics.color_info, info.distortion_model
            ));
        }
        let camera_frame = match (&topics.camera_frame, color_frame) {
            (Some(f), _) => f.clone(),
            (None, Some(f)) if !f.is_empty() => f,
            _ => {
                return Err(msg_err(
                    &topics.color,
                    0,
                    "header.frame_id",
                    "empty; name the camera frame with --camera-frame".into(),
                ));
            }
        };
        let origin_ns = match &bag_info {
            Some(i) => i.time_origin_ns,
            None => color.iter().map(|s| s.stamp).min().unwrap_or(0),
        };
        let secs = |ns: u64| since(ns, origin_ns);
        for (parent, child, pose, s) in dynamic_tf {
            tf.add(&parent, &child, pose, Some(secs(s)));
        }
        let world_frame = match &topics.world_frame {
            Some(w) => w.clone(),
            None if tf.is_empty() => {
                notes.push(format!(
                    "no TF in the bag: poses are in the camera frame `{camera_frame}`"
                ));
                camera_frame.clone()
            }
            None => tf
                .root_of(&camera_frame)
                .map_err(|e| topic_err(&topics.tf_static, e.to_string()))?,
        };
        color.sort_by_key(|s| (s.stamp, s.pos));
        depth.sort_by_key(|s| (s.stamp, s.pos));
        ids.sort_by_key(|s| (s.stamp, s.pos));
        truth.sort_by_key(|(t, k, _)| (*t, *k));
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
        let truth_at: HashMap<u64, u64> = truth.iter().map(|(t, _, f)| (*t, f.frame)).collect();
        let plans = color
            .iter()
            .enumerate()
            .map(|(k, c)| Plan {
                index: truth_at.get(&c.stamp).copied().unwrap_or(k as u64),
                stamp: c.stamp,
                color: *c,
                depth: nearest(&depth, c.stamp),
                ids: nearest(&ids, c.stamp),
            })
            .collect();
        Ok(Self {
            files,
            topics: topics.clone(),
            plans,
            tf,
            camera_frame,
            world_frame,
            intrinsics,
            info: bag_info,
            truth: truth.into_iter().map(|(_, _, t)| t).collect(),
            origin_ns,
            has_ids: !ids.is_empty(),
            notes,
        })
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

    fn msg_err(&self, topic: &str, index: usize, field: &str, message: String) -> BagError {
        BagError::Message {
            file: self.name(),
            topic: topic.to_string(),
            index,
            field: field.to_string(),
            message,
        }
    }

    /// The frames in stamp order; a frame that cannot be assembled is an `Err` and the rest go on.
    pub fn frames(&self) -> impl Iterator<Item = Result<RgbdFrame, BagError>> + '_ {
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

    fn assemble(&self, p: &Plan, stash: &HashMap<usize, Vec<u8>>) -> Result<RgbdFrame, BagError> {
        let t = &self.topics;
        let get = |s: &Slot| stash.get(&s.pos).map(Vec::as_slice).unwrap_or_default();
        let decode = |topic: &str, s: &Slot| -> Result<Image<'_>, BagError> {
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
fn since(ns: u64, origin: u64) -> f64 {
    (ns as i128 - origin as i128) as f64 * 1e-9
}

/// The f32 pose of an f64 transform.
fn pose_of(r: &Rigid) -> Pose {
    Pose::new(r.translation.as_vec3(), r.rotation.as_quat().normalize())
}

/// Intrinsics from a camera info's `K`; the error names the field.
fn intrinsics_of(info: &CameraInfo) -> Result<Intrinsics, (&'static str, String)> {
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
    type Item = Result<RgbdFrame, BagError>;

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
