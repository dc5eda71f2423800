//! The detection–description detector (the paper's Ψ_desc; Qwen2.5-VL-7B there): the RGB frame
//! goes to an OpenAI-compatible server, which answers with objects (boxes, open-vocabulary labels,
//! scores) and pairwise relations with interaction boxes. The reply is validated strictly; boxes
//! become masks through a [`BoxSegmenter`] (by default the depth image); relations become
//! [`RelationProposal`]s, which the pipeline resolves to partner objects with the spatial cost
//! (`perception::spatial::resolve`), so "the mug on the tray" picks the right mug among two.
//!
//! It lives in `planner`, beside the chat client it shares with the LVLM planner, and implements
//! perception's [`Detector`] trait, so the crate dependencies keep their direction.

use base64::Engine;
use serde_json::{Value, json};
use stovsg_perception::RgbdFrame;
use stovsg_perception::detector::{DetectError, Detection, Detector, RelationProposal};
use stovsg_perception::segment::{BoxSegmenter, DepthBoxSegmenter};
use stovsg_perception::spatial::Relation;

use crate::chat::{ChatClient, LvlmConfig, LvlmError, snippet};

/// The system prompt of the detector: the reply schema.
pub const DETECT_PROMPT: &str = r#"You are the eyes of a robot arm working on a tabletop. List every distinct object you see on the table (not the table itself, not the robot), and the spatial relations between pairs of them.
Reply with JSON only, exactly of this form:
{"objects": [{"id": 1, "label": "red mug", "box": [u_min, v_min, u_max, v_max], "score": 0.9}, ...],
 "relations": [{"subject": 1, "relation": "on", "object": 2, "box": [u_min, v_min, u_max, v_max]}, ...]}
Labels are short open-vocabulary noun phrases with a colour when it helps. Boxes are the pixel edges of the object in the image, origin at the top-left corner. relation is one of "on", "inside", "next_to", "left_of", "right_of", "in_front_of", "behind"; its box is the image region where the two objects interact (about the union of their boxes). Ids are integers you assign; relations use them."#;

/// How the server gives box coordinates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoxUnits {
    /// Pixels of the image sent (Qwen2.5-VL).
    Pixels,
    /// Thousandths of the image width and height (Qwen2-VL and others).
    PerThousand,
}

/// Settings of the detector.
pub struct DescConfig {
    /// The server.
    pub chat: LvlmConfig,
    /// Box coordinate convention of the model.
    pub units: BoxUnits,
    /// Objects scored below this are dropped.
    pub min_score: f32,
    /// Replies with more objects are rejected (a runaway answer).
    pub max_objects: usize,
}

impl DescConfig {
    /// Settings for `chat`, pixel boxes, every score, at most 64 objects.
    pub fn new(chat: LvlmConfig) -> Self {
        Self {
            chat,
            units: BoxUnits::Pixels,
            min_score: 0.0,
            max_objects: 64,
        }
    }
}

/// A problem in a reply, with the JSON path at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ReplyError {
    /// Where, e.g. `objects[2].box`.
    pub path: String,
    /// What is wrong.
    pub message: String,
}

/// One object of a validated reply.
#[derive(Clone, Debug, PartialEq)]
pub struct DescObject {
    /// The model's id.
    pub id: i64,
    /// The label.
    pub label: String,
    /// Box in pixels, clipped to the image (inclusive; the reply's edges u_min..u_max cover
    /// pixels floor(u_min) ..= ceil(u_max) − 1).
    pub bbox: [u32; 4],
    /// Confidence.
    pub score: f32,
}

/// One relation of a validated reply.
#[derive(Clone, Debug, PartialEq)]
pub struct DescRelation {
    /// Index into the objects of the subject.
    pub subject: usize,
    /// The relation.
    pub relation: Relation,
    /// Index of the object.
    pub object: usize,
    /// Interaction zone in pixels.
    pub zone: [f32; 4],
}

/// A validated reply.
#[derive(Clone, Debug, PartialEq)]
pub struct DescReply {
    /// Objects, in reply order.
    pub objects: Vec<DescObject>,
    /// Relations.
    pub relations: Vec<DescRelation>,
}

fn err(path: impl Into<String>, message: impl Into<String>) -> ReplyError {
    ReplyError {
        path: path.into(),
        message: message.into(),
    }
}

fn relation_of(name: &str) -> Option<Relation> {
    Some(
        match name.to_lowercase().replace([' ', '-'], "_").as_str() {
            "on" | "on_top_of" => Relation::On,
            "inside" | "in" => Relation::Inside,
            "next_to" | "beside" | "near" => Relation::NextTo,
            "left_of" => Relation::LeftOf,
            "right_of" => Relation::RightOf,
            "in_front_of" => Relation::InFrontOf,
            "behind" => Relation::Behind,
            _ => return None,
        },
    )
}

/// A box `[u_min, v_min, u_max, v_max]` at `path`, converted to pixels of a `w`×`h` image.
fn parse_box(
    v: Option<&Value>,
    path: &str,
    units: BoxUnits,
    w: u32,
    h: u32,
) -> Result<[f32; 4], ReplyError> {
    let a = v
        .and_then(Value::as_array)
        .ok_or_else(|| err(path, "expected [u_min, v_min, u_max, v_max]"))?;
    if a.len() != 4 {
        return Err(err(path, format!("expected 4 numbers, got {}", a.len())));
    }
    let mut b = [0.0f32; 4];
    for (i, x) in a.iter().enumerate() {
        let x = x
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| err(format!("{path}[{i}]"), "expected a finite number"))?;
        let scale = match units {
            BoxUnits::Pixels => 1.0,
            BoxUnits::PerThousand => (if i % 2 == 0 { w } else { h }) as f64 / 1000.0,
        };
        b[i] = (x * scale) as f32;
    }
    if b[2] <= b[0] || b[3] <= b[1] {
        return Err(err(path, "u_max must exceed u_min and v_max exceed v_min"));
    }
    if b[2] < 0.0 || b[3] < 0.0 || b[0] >= w as f32 || b[1] >= h as f32 {
        return Err(err(path, format!("box lies outside the {w}x{h} image")));
    }
    Ok(b)
}

/// Parses and validates a reply for a `w`×`h` image. Leading thoughts and a fenced code block
/// around the JSON are tolerated ([`crate::chat::reply_json`]); anything else that is not the
/// schema is an error naming the path at fault.
pub fn parse_reply(text: &str, w: u32, h: u32, cfg: &DescConfig) -> Result<DescReply, ReplyError> {
    let t = crate::chat::reply_json(text);
    let v: Value = serde_json::from_str(t).map_err(|e| err("reply", format!("not JSON: {e}")))?;
    let objects = v
        .get("objects")
        .and_then(Value::as_array)
        .ok_or_else(|| err("objects", "expected an array"))?;
    if objects.len() > cfg.max_objects {
        return Err(err(
            "objects",
            format!(
                "{} objects, more than the {} allowed",
                objects.len(),
                cfg.max_objects
            ),
        ));
    }
    let mut out = Vec::new();
    let mut ids: Vec<i64> = Vec::new();
    for (i, o) in objects.iter().enumerate() {
        let p = format!("objects[{i}]");
        let id = o
            .get("id")
            .and_then(Value::as_i64)
            .ok_or_else(|| err(format!("{p}.id"), "expected an integer"))?;
        if ids.contains(&id) {
            return Err(err(format!("{p}.id"), format!("id {id} used twice")));
        }
        ids.push(id);
        let label = o
            .get("label")
            .and_then(Value::as_str)
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .ok_or_else(|| err(format!("{p}.label"), "expected a non-empty string"))?;
        let b = parse_box(o.get("box"), &format!("{p}.box"), cfg.units, w, h)?;
        let score = match o.get("score") {
            None => 1.0,
            Some(s) => s
                .as_f64()
                .filter(|s| (0.0..=1.0).contains(s))
                .ok_or_else(|| err(format!("{p}.score"), "expected a number in [0, 1]"))?
                as f32,
        };
        // Box edges are continuous: pixels floor(min) ..= ceil(max) − 1, clipped to the image.
        let first = |x: f32, n: u32| x.floor().clamp(0.0, (n - 1) as f32) as u32;
        let last = |x: f32, n: u32| (x.ceil() - 1.0).clamp(0.0, (n - 1) as f32) as u32;
        out.push(DescObject {
            id,
            label: label.to_string(),
            bbox: [first(b[0], w), first(b[1], h), last(b[2], w), last(b[3], h)],
            score,
        });
    }
    let mut relations = Vec::new();
    let rels = match v.get("relations") {
        None | Some(Value::Null) => &Vec::new(),
        Some(r) => r
            .as_array()
            .ok_or_else(|| err("relations", "expected an array"))?,
    };
    for (i, r) in rels.iter().enumerate() {
        let p = format!("relations[{i}]");
        let index = |key: &str| -> Result<usize, ReplyError> {
            let id = r
                .get(key)
                .and_then(Value::as_i64)
                .ok_or_else(|| err(format!("{p}.{key}"), "expected an object id"))?;
            ids.iter()
                .position(|x| *x == id)
                .ok_or_else(|| err(format!("{p}.{key}"), format!("no object has id {id}")))
        };
        let (subject, object) = (index("subject")?, index("object")?);
        if subject == object {
            return Err(err(p, "subject and object are the same object"));
        }
        let name = r
            .get("relation")
            .and_then(Value::as_str)
            .ok_or_else(|| err(format!("{p}.relation"), "expected a string"))?;
        let relation = relation_of(name).ok_or_else(|| {
            err(
                format!("{p}.relation"),
                format!("unknown relation `{name}` (on, inside, next_to, left_of, right_of, in_front_of, behind)"),
            )
        })?;
        let zone = parse_box(r.get("box"), &format!("{p}.box"), cfg.units, w, h)?;
        relations.push(DescRelation {
            subject,
            relation,
            object,
            zone,
        });
    }
    Ok(DescReply {
        objects: out,
        relations,
    })
}

/// The detector.
pub struct LvlmDetector {
    chat: ChatClient,
    cfg: DescConfig,
    segmenter: Box<dyn BoxSegmenter>,
    name: String,
}

impl LvlmDetector {
    /// A detector on the server of `cfg.chat`, with the depth segmenter.
    pub fn new(cfg: DescConfig) -> Result<Self, LvlmError> {
        Ok(Self {
            chat: ChatClient::new(cfg.chat.clone())?,
            name: format!("lvlm-desc:{}", cfg.chat.model),
            cfg,
            segmenter: Box::new(DepthBoxSegmenter::default()),
        })
    }

    /// Uses `segmenter` (e.g. a segmentation model) to turn boxes into masks.
    pub fn with_segmenter(mut self, segmenter: Box<dyn BoxSegmenter>) -> Self {
        self.segmenter = segmenter;
        self
    }

    /// The detections of a validated reply on `frame`.
    pub fn detections(&self, frame: &RgbdFrame, reply: &DescReply) -> Vec<Detection> {
        let mut dets: Vec<Detection> = reply
            .objects
            .iter()
            .map(|o| Detection {
                bbox: o.bbox,
                mask: self.segmenter.segment(frame, o.bbox),
                label: o.label.clone(),
                score: o.score,
                gt_id: None,
                relations: Vec::new(),
            })
            .collect();
        for r in &reply.relations {
            let partner = reply.objects[r.object].label.clone();
            dets[r.subject].relations.push(RelationProposal {
                relation: r.relation,
                partner,
                zone: r.zone,
            });
        }
        dets.retain(|d| d.score >= self.cfg.min_score);
        dets
    }

    fn ask(&self, frame: &RgbdFrame) -> Result<DescReply, String> {
        let (w, h) = (frame.intrinsics.width, frame.intrinsics.height);
        let png = frame
            .color_png()
            .ok_or_else(|| "the colour buffer does not match the intrinsics".to_string())?;
        let b64 = base64::engine::general_purpose::STANDARD.encode(png);
        let mut messages = vec![
            json!({"role": "system", "content": DETECT_PROMPT}),
            json!({"role": "user", "content": [
                {"type": "text", "text": format!("The image is {w}x{h} pixels. List the objects and their relations.")},
                {"type": "image_url", "image_url": {"url": format!("data:image/png;base64,{b64}")}},
            ]}),
        ];
        let mut last = String::new();
        for ask in 1..=self.cfg.chat.max_reasks + 1 {
            let reply = self.chat.complete(&messages).map_err(|e| e.to_string())?;
            match parse_reply(&reply, w, h, &self.cfg) {
                Ok(r) => return Ok(r),
                Err(e) => {
                    tracing::warn!(ask, "invalid detection reply: {e}: {}", snippet(&reply));
                    last = e.to_string();
                    messages.push(json!({"role": "assistant", "content": reply}));
                    messages.push(json!({
                        "role": "user",
                        "content": format!("Your reply was rejected: {e}. Reply again with JSON only, following the schema."),
                    }));
                }
            }
        }
        Err(format!(
            "no valid reply after {} asks; last problem: {last}",
            self.cfg.chat.max_reasks + 1
        ))
    }
}

impl Detector for LvlmDetector {
    fn name(&self) -> &str {
        &self.name
    }

    fn detect(&mut self, frame: &RgbdFrame) -> Result<Vec<Detection>, DetectError> {
        let reply = self.ask(frame).map_err(|message| DetectError::Backend {
            detector: self.name.clone(),
            frame: frame.index,
            message,
        })?;
        Ok(self.detections(frame, &reply))
    }
}
