//! `stovsg graph build|eval|query`: the ST-OVSG of a recording folder or a ROS 2 bag.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Subcommand, ValueEnum};
use stovsg_formats::bag::Topics;
use stovsg_formats::recording_graph as graph;
use stovsg_perception::eval::Accuracy;
use stovsg_planner::LvlmConfig;

use super::Globals;
use super::plan::CommandOpts;

/// Which detector builds the graph.
#[derive(Clone, Copy, ValueEnum)]
pub(crate) enum DetectorKind {
    /// The recording's ground truth with the noise model.
    Gt,
    /// The detection–description model on the server of `STOVSG_LVLM_*`.
    Lvlm,
}

/// Where the frames come from: a recording folder or a ROS 2 bag, and the bag's topics.
#[derive(clap::Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["frames", "bag"])))]
pub(crate) struct InputOpts {
    /// Recording folder (as `stovsg render` writes).
    #[arg(long)]
    frames: Option<PathBuf>,
    /// ROS 2 bag in MCAP storage: a `.mcap` file or a rosbag2 folder.
    #[arg(long)]
    bag: Option<PathBuf>,
    /// Colour topic (default: realsense-ros's /camera/camera/color/image_raw).
    #[arg(long, requires = "bag")]
    color_topic: Option<String>,
    /// Colour camera-info topic (default: /camera/camera/color/camera_info).
    #[arg(long, requires = "bag")]
    info_topic: Option<String>,
    /// Depth aligned to colour (default: /camera/camera/aligned_depth_to_color/image_raw).
    #[arg(long, requires = "bag")]
    depth_topic: Option<String>,
    /// The camera's optical frame (default: the colour images' frame_id).
    #[arg(long, requires = "bag")]
    camera_frame: Option<String>,
    /// The world frame (default: the root of the camera frame's TF tree).
    #[arg(long, requires = "bag")]
    world_frame: Option<String>,
    /// Largest colour–depth stamp difference to pair them (s).
    #[arg(long, requires = "bag", default_value_t = 0.01)]
    sync_tolerance: f64,
}

impl InputOpts {
    /// The input these options name.
    pub(crate) fn input(&self) -> graph::Input {
        match (&self.frames, &self.bag) {
            (Some(f), _) => graph::Input::Folder(f.clone()),
            (None, b) => {
                let d = Topics::default();
                let topics = Topics {
                    color: self.color_topic.clone().unwrap_or(d.color.clone()),
                    color_info: self.info_topic.clone().unwrap_or(d.color_info.clone()),
                    depth: self.depth_topic.clone().unwrap_or(d.depth.clone()),
                    camera_frame: self.camera_frame.clone(),
                    world_frame: self.world_frame.clone(),
                    sync_tolerance: self.sync_tolerance,
                    ..d
                };
                graph::Input::Bag(b.clone().unwrap_or_default(), Box::new(topics))
            }
        }
    }
}

/// The `graph` subcommands.
#[derive(Subcommand)]
pub(crate) enum Command {
    /// Build the graph of a recording folder or a ROS 2 bag and save it as JSON.
    Build {
        #[command(flatten)]
        input: InputOpts,
        /// Output file.
        #[arg(long, default_value = "graph.json")]
        out: PathBuf,
        /// Detector.
        #[arg(long, value_enum, default_value = "gt")]
        detector: DetectorKind,
        /// Also write a Rerun recording of the frames and their graphs (`.rrd`).
        #[arg(long)]
        rerun: Option<PathBuf>,
    },
    /// Build the graph and score it against the recording's ground truth (a folder's truth.json,
    /// a bag's /stovsg/truth).
    Eval {
        #[command(flatten)]
        input: InputOpts,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Print the task-oriented subgraph JSON of a command.
    Query {
        #[command(flatten)]
        cmd: CommandOpts,
    },
}

/// Runs a `graph` subcommand.
pub(super) fn run(c: Command, g: &Globals) -> Result<()> {
    match c {
        Command::Build {
            input,
            out,
            detector,
            rerun,
        } => build(&input.input(), &out, detector, rerun.as_deref(), g),
        Command::Eval { input, json } => eval(&input.input(), json, g),
        Command::Query { cmd } => {
            let s = graph::query(&cmd.graph, &cmd.command, cmd.issued_at, &g.encoders()?)?;
            outln!("{}", serde_json::to_string_pretty(&s)?);
            Ok(())
        }
    }
}

fn build(
    input: &graph::Input,
    out: &std::path::Path,
    d: DetectorKind,
    rerun: Option<&std::path::Path>,
    g: &Globals,
) -> Result<()> {
    let lvlm = match d {
        DetectorKind::Gt => None,
        DetectorKind::Lvlm => Some(LvlmConfig::from_env()?),
    };
    let built = graph::build_logged(input, &g.encoders()?, lvlm.as_ref(), rerun)?;
    std::fs::write(out, serde_json::to_string(&built)?)
        .with_context(|| format!("{}: cannot write", out.display()))?;
    outln!(
        "graph of {} frames ({} unreadable, {} detections dropped), {} tracks, written to {}",
        built.frames,
        built.bad_frames.len(),
        built.skipped_detections,
        built
            .graph
            .frames
            .iter()
            .flat_map(|g| g.nodes.iter().map(|n| n.track))
            .collect::<std::collections::BTreeSet<_>>()
            .len(),
        out.display()
    );
    for b in &built.bad_frames {
        eprintln!("warning: {b}");
    }
    Ok(())
}

fn eval(input: &graph::Input, json: bool, g: &Globals) -> Result<()> {
    let e = graph::eval(input, &g.encoders()?, None)?;
    if json {
        outln!("{}", serde_json::to_string(&e)?);
    } else {
        let r = &e.report;
        let acc = |a: &Accuracy| match a.value {
            Some(v) => format!("{v:.3} ({}/{})", a.correct, a.total),
            None => format!("none ({})", a.reason.as_deref().unwrap_or("")),
        };
        outln!(
            "node accuracy {}, object recall {}, spatial-edge accuracy {}, temporal-edge accuracy {}, {} ID switches, {} fragmentations; {} frames, {} unreadable",
            acc(&r.node_accuracy),
            acc(&r.object_recall),
            acc(&r.spatial_accuracy),
            acc(&r.temporal_accuracy),
            r.id_switches,
            r.fragmentations,
            e.frames,
            e.bad_frames.len()
        );
    }
    if !e.report.scored() {
        bail!(
            "{}: nothing could be scored ({}): no accuracy to report",
            input.path().display(),
            e.report.node_accuracy.reason.as_deref().unwrap_or("")
        );
    }
    Ok(())
}
