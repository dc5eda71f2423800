//! The ST-OVSG over a recording folder: build the graph, score it against the recording's truth,
//! query the task subgraph of a command (what `stovsg graph build|eval|query` do).

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;
use stovsg_perception::InstanceId;
use stovsg_perception::config::GraphConfig;
use stovsg_perception::detector::Detector;
use stovsg_perception::detector::GroundTruthDetector;
use stovsg_perception::eval::{EvalReport, TrueFrame, evaluate};
use stovsg_perception::graph::SceneGraph;
use stovsg_perception::learned::Encoders;
use stovsg_perception::pipeline::Pipeline;
use stovsg_perception::recording::RecordingReader;
use stovsg_perception::subgraph::{Subgraph, SubgraphConfig, task_subgraph};
use stovsg_planner::{DescConfig, LvlmConfig, LvlmDetector};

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

/// Builds the scene graph of the recording in `dir` with the encoders `enc`, and the
/// detection–description LVLM on the server of `lvlm` when given, else the ground-truth detector
/// (noise on, seeded with the recording's seed).
pub fn build(dir: &Path, enc: &Encoders, lvlm: Option<&LvlmConfig>) -> Result<Built> {
    build_logged(dir, enc, lvlm, None)
}

/// [`build`], writing every frame and the frame graph it made into a Rerun recording at `rerun`
/// (see [`crate::rerun_log`]).
pub fn build_logged(
    dir: &Path,
    enc: &Encoders,
    lvlm: Option<&LvlmConfig>,
    rerun: Option<&Path>,
) -> Result<Built> {
    let rec = RecordingReader::open(dir)?;
    let rr = match rerun {
        Some(p) => {
            let rr = crate::rerun_log::RerunLog::create(p, &dir.display().to_string())?;
            let classes: Vec<(u32, String)> = rec
                .instances
                .iter()
                .map(|i| (i.id.0, format!("{} ({})", i.name, i.label)))
                .collect();
            rr.classes(&classes)?;
            Some(rr)
        }
        None => None,
    };
    let config = GraphConfig::default();
    let detector = GroundTruthDetector::for_instances(
        &rec.instances,
        config.detector_noise,
        rec.manifest.seed,
    );
    let detector: Box<dyn Detector> = match lvlm {
        Some(c) => Box::new(LvlmDetector::new(DescConfig::new(c.clone()))?),
        None => Box::new(detector),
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
    for k in 0..rec.len() {
        match rec.frame(k).map_err(anyhow::Error::from).and_then(|f| {
            let g = pipeline.process(&f).map_err(anyhow::Error::from)?;
            if let Some(rr) = &rr {
                rr.at(f.capture_time, Some(f.index));
                rr.frame(&f)?;
                rr.graph(g)?;
            }
            Ok(())
        }) {
            Ok(()) => {}
            Err(e) => {
                tracing::warn!("frame {k}: {e:#}");
                bad.push(format!("frame {k}: {e:#}"));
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
    Ok(Built {
        frames: rec.len(),
        graph,
        bad_frames: bad,
        skipped_detections: skipped,
        components,
    })
}

/// Accuracies of a recording's graph against its `truth.json`.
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

/// Builds and evaluates.
pub fn eval(dir: &Path, enc: &Encoders, lvlm: Option<&LvlmConfig>) -> Result<Evaluated> {
    let built = build(dir, enc, lvlm)?;
    // The graph is scored on the objects only (the table and the robot are not detected).
    let not_objects: Vec<InstanceId> = RecordingReader::open(dir)?
        .instances
        .iter()
        .filter(|i| !i.role.is_object())
        .map(|i| i.id)
        .collect();
    let tp = dir.join("truth.json");
    let text = std::fs::read_to_string(&tp)
        .with_context(|| format!("{}: cannot read the ground truth", tp.display()))?;
    let mut truth: Vec<TrueFrame> = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a ground-truth file", tp.display()))?;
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
        .with_context(|| format!("{}: cannot read", graph.display()))?;
    let built: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", graph.display()))?;
    serde_json::from_value(built.get("graph").cloned().unwrap_or(built))
        .with_context(|| format!("{}: not a scene graph", graph.display()))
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
