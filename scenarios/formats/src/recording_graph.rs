//! The ST-OVSG over a recording folder or a ROS 2 bag: build the graph, score it against the recording's truth,
//! query the task subgraph of a command (what `stovsg graph build|eval|query` do).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use stovsg_perception::InstanceId;
use stovsg_perception::RgbdFrame;
use stovsg_perception::config::GraphConfig;
use stovsg_perception::detector::Detector;
use stovsg_perception::detector::GroundTruthDetector;
use stovsg_perception::eval::{EvalReport, TrueFrame, evaluate};
use stovsg_perception::graph::SceneGraph;
use stovsg_perception::learned::Encoders;
use stovsg_perception::pipeline::Pipeline;
use stovsg_perception::recording::{RecordedInstance, RecordingReader};
use stovsg_perception::subgraph::{Subgraph, SubgraphConfig, task_subgraph};
use stovsg_planner::{DescConfig, LvlmConfig, LvlmDetector};

use crate::FormatsError;
use crate::bag::{BagReader, Topics};

/// What this module's functions return.
type Result<T, E = FormatsError> = std::result::Result<T, E>;

/// A [`FormatsError::File`] at `file`.
fn file_error(file: &Path, message: String) -> FormatsError {
    FormatsError::File {
        file: file.to_path_buf(),
        message,
    }
}

/// The result of building a graph from a recording.
#[derive(Clone, Debug, Serialize)]
pub struct Built {
    /// The graph.
    pub graph: SceneGraph,
    /// Frames processed.
    pub frames: usize,
    /// Frames that could not be read or processed, with the reason.
    pub bad_frames: Vec<String>,
    /// Detections dropped (empty masks, no valid depth …).
    pub skipped_detections: usize,
    /// Encoders and detector used.
    pub components: HashMap<String, String>,
}

/// Where a graph's frames come from.
#[derive(Clone, Debug)]
pub enum Input {
    /// A recording folder (what `stovsg render` writes).
    Folder(PathBuf),
    /// A ROS 2 bag in MCAP storage (a `.mcap` file or a rosbag2 folder), read on these topics.
    Bag(PathBuf, Box<Topics>),
}

impl Input {
    /// The path, for messages.
    pub fn path(&self) -> &Path {
        match self {
            Input::Folder(p) | Input::Bag(p, _) => p,
        }
    }
}

/// What the graph builder needs to know of a recording besides its frames.
struct Meta {
    name: String,
    instances: Vec<RecordedInstance>,
    seed: u64,
    truth: Option<Vec<TrueFrame>>,
}

/// Opens `input` and hands its metadata and frames to `f`.
fn with_frames<R>(
    input: &Input,
    f: impl FnOnce(Meta, &mut dyn Iterator<Item = Result<RgbdFrame>>) -> Result<R>,
) -> Result<R> {
    match input {
        Input::Folder(dir) => {
            let rec = RecordingReader::open(dir)?;
            let tp = dir.join("truth.json");
            let truth = match std::fs::read_to_string(&tp) {
                Ok(text) => Some(
                    serde_json::from_str(&text)
                        .map_err(|e| file_error(&tp, format!("not a ground-truth file: {e}")))?,
                ),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
                Err(e) => return Err(file_error(&tp, format!("cannot read: {e}"))),
            };
            let meta = Meta {
                name: dir.display().to_string(),
                instances: rec.instances.clone(),
                seed: rec.manifest.seed,
                truth,
            };
            let mut frames = (0..rec.len()).map(|k| rec.frame(k).map_err(FormatsError::from));
            f(meta, &mut frames)
        }
        Input::Bag(path, topics) => {
            let bag = BagReader::open(path, topics)?;
            for n in &bag.notes {
                tracing::warn!("{n}");
            }
            let meta = Meta {
                name: bag.name(),
                instances: bag
                    .info
                    .as_ref()
                    .map(|i| i.instances.clone())
                    .unwrap_or_default(),
                seed: bag.info.as_ref().map_or(0, |i| i.seed),
                truth: (!bag.truth.is_empty()).then(|| bag.truth.clone()),
            };
            let mut frames = bag.frames();
            f(meta, &mut frames)
        }
    }
}

/// Builds the scene graph of the recording in `dir` with the encoders `enc`, and the
/// detection–description LVLM on the server of `lvlm` when given, else the ground-truth detector
/// (noise on, seeded with the recording's seed).
pub fn build(dir: &Path, enc: &Encoders, lvlm: Option<&LvlmConfig>) -> Result<Built> {
    build_logged(&Input::Folder(dir.to_path_buf()), enc, lvlm, None)
}

/// [`build`] from any [`Input`], writing every frame and the frame graph it made into a Rerun
/// recording at `rerun` when given (see [`RerunLog`](crate::RerunLog)).
pub fn build_logged(
    input: &Input,
    enc: &Encoders,
    lvlm: Option<&LvlmConfig>,
    rerun: Option<&Path>,
) -> Result<Built> {
    Ok(build_from(input, enc, lvlm, rerun)?.0)
}

fn build_from(
    input: &Input,
    enc: &Encoders,
    lvlm: Option<&LvlmConfig>,
    rerun: Option<&Path>,
) -> Result<(Built, Meta)> {
    with_frames(input, |meta, frames| {
        if lvlm.is_none() && meta.instances.is_empty() {
            return Err(FormatsError::Empty(format!(
                "{}: no ground-truth instances (a bag needs /stovsg/recording and \
                 /stovsg/instance_ids for the ground-truth detector); build with --detector lvlm",
                meta.name
            )));
        }
        let rr = match rerun {
            Some(p) => {
                let rr = crate::rerun_log::RerunLog::create(p, &meta.name)?;
                rr.instance_classes(&meta.instances)?;
                Some(rr)
            }
            None => None,
        };
        let config = GraphConfig::default();
        let detector: Box<dyn Detector> = match lvlm {
            Some(c) => Box::new(LvlmDetector::new(DescConfig::new(c.clone()))?),
            None => Box::new(GroundTruthDetector::for_instances(
                &meta.instances,
                config.detector_noise,
                meta.seed,
            )),
        };
        let detector_name = match lvlm {
            Some(_) => detector.name().to_string(),
            None => "ground-truth (noise on)".to_string(),
        };
        let mut pipeline = Pipeline::new(
            detector,
            Box::new(enc.visual.clone()),
            Box::new(enc.text.clone()),
            config,
        );
        let mut bad = Vec::new();
        let mut count = 0;
        for (k, frame) in frames.enumerate() {
            count += 1;
            match frame.and_then(|f| {
                let g = pipeline.process(&f)?;
                if let Some(rr) = &rr {
                    rr.at(f.capture_time, Some(f.index));
                    rr.frame(&f)?;
                    rr.graph(g)?;
                }
                Ok(())
            }) {
                Ok(()) => {}
                Err(e) => {
                    tracing::warn!("frame {k}: {e}");
                    bad.push(format!("frame {k}: {e}"));
                }
            }
        }
        if let Some(rr) = rr {
            rr.finish()?;
        }
        let graph = pipeline.scene_graph();
        let skipped = graph.frames.iter().map(|g| g.skipped.len()).sum();
        let components = HashMap::from([
            ("detector".to_string(), detector_name),
            ("visual_encoder".to_string(), enc.visual.name().to_string()),
            ("text_encoder".to_string(), enc.text.name().to_string()),
        ]);
        let built = Built {
            frames: count,
            graph,
            bad_frames: bad,
            skipped_detections: skipped,
            components,
        };
        Ok((built, meta))
    })
}

/// Accuracies of a recording's graph against its ground truth.
#[derive(Clone, Debug, Serialize)]
pub struct Evaluated {
    /// The accuracies.
    #[serde(flatten)]
    pub report: EvalReport,
    /// Frames processed.
    pub frames: usize,
    /// Frames that could not be read or processed.
    pub bad_frames: Vec<String>,
    /// Detections dropped.
    pub skipped_detections: usize,
}

/// Builds and evaluates against the folder's `truth.json` or the bag's `/stovsg/truth`.
pub fn eval(input: &Input, enc: &Encoders, lvlm: Option<&LvlmConfig>) -> Result<Evaluated> {
    let (built, meta) = build_from(input, enc, lvlm, None)?;
    let Some(mut truth) = meta.truth else {
        return Err(FormatsError::Empty(format!(
            "{}: no ground truth (truth.json in a folder, /stovsg/truth in a bag)",
            meta.name
        )));
    };
    // The graph is scored on the objects only (the table and the robot are not detected).
    let not_objects: Vec<InstanceId> = meta
        .instances
        .iter()
        .filter(|i| !i.role.is_object())
        .map(|i| i.id)
        .collect();
    for t in &mut truth {
        t.instances.retain(|i| !not_objects.contains(&i.id));
    }
    // Shared thresholds (moved, min_hits) come from the tracker settings the graph carries.
    let report = evaluate(&built.graph, &truth, &GraphConfig::default().eval);
    Ok(Evaluated {
        report,
        frames: built.frames,
        bad_frames: built.bad_frames,
        skipped_detections: built.skipped_detections,
    })
}

/// Loads a graph saved by `graph build` (or a bare scene graph).
pub fn load_graph(graph: &Path) -> Result<SceneGraph> {
    let text = std::fs::read_to_string(graph)
        .map_err(|e| file_error(graph, format!("cannot read: {e}")))?;
    let built: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| file_error(graph, format!("not JSON: {e}")))?;
    serde_json::from_value(built.get("graph").cloned().unwrap_or(built))
        .map_err(|e| file_error(graph, format!("not a scene graph: {e}")))
}

/// The task subgraph of `command` issued at `issued_at` from a saved graph.
pub fn query(graph: &Path, command: &str, issued_at: f64, enc: &Encoders) -> Result<Subgraph> {
    let g = load_graph(graph)?;
    Ok(task_subgraph(
        &g,
        command,
        issued_at,
        enc.text.as_ref(),
        enc.image_text.as_deref(),
        &SubgraphConfig::default(),
    )?)
}
