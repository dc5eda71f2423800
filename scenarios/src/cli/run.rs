//! `stovsg run`: one scenario episode in closed loop, its metrics stage by stage, and optionally
//! its plan run again on an xArm controller (real or `stovsg emulator`).

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow, bail};
use clap::ValueEnum;
use stovsg_episode::{self as episode, EpisodeOutcome};
use stovsg_robot::xarm::driver::MotionMode;
use stovsg_robot::xarm::{DriverConfig, XArmDriver};
use stovsg_robot::{RobotModel, SkillConfig, SkillExecutor};

use super::Globals;
use super::common::{DetectorOpts, PlannerOpts, assets_root, fmt_m};

/// Where the plan runs after the closed-loop episode.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Backend {
    /// Only the simulated arm of the episode.
    Sim,
    /// Also the xArm controller at --xarm-host.
    Xarm,
}

/// Options of `run`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Scenario file (TOML).
    scenario: PathBuf,
    #[command(flatten)]
    planner: PlannerOpts,
    #[command(flatten)]
    detector: DetectorOpts,
    /// Fixed one-way latency for both directions (s), replacing the scenario's link.
    #[arg(long)]
    latency: Option<f64>,
    /// Episode seed, replacing the scenario's.
    #[arg(long)]
    seed: Option<u64>,
    /// Also write the frames, their ground truth and a per-step log to this folder.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Also write a Rerun recording of the episode (`.rrd`; open it with `rerun FILE`).
    #[arg(long)]
    rerun: Option<PathBuf>,
    /// Also write the camera's frames and their ground truth as a ROS 2 bag (MCAP).
    #[arg(long)]
    bag: Option<PathBuf>,
    /// Print the JSON record instead of a summary.
    #[arg(long)]
    json: bool,
    /// Draw every frame in full instead of over the renderer's cached static background (the
    /// frames are the same, pixel for pixel; a check of that, and the timing baseline).
    #[arg(long)]
    full_frames: bool,
    /// Where the plan runs after the closed-loop episode: `sim` (only the simulated arm) or
    /// `xarm` (then also on the xArm controller at --xarm-host, real or `stovsg emulator`).
    #[arg(long, value_enum, default_value = "sim")]
    backend: Backend,
    /// The xArm controller's address (with --backend xarm).
    #[arg(long)]
    xarm_host: Option<String>,
    /// Its command port.
    #[arg(long, default_value_t = 502)]
    xarm_port: u16,
    /// Its rich report port.
    #[arg(long, default_value_t = 30002)]
    xarm_report_port: u16,
    /// Stream trajectories in servo mode instead of point-to-point moves.
    #[arg(long)]
    xarm_servo: bool,
}

/// Runs the episode (and the plan on the xArm) and prints the record.
pub(super) fn run(a: Args, g: &Globals) -> Result<()> {
    let planner = a.planner.choice()?;
    let xarm = match (a.backend, &a.xarm_host) {
        (Backend::Sim, _) => None,
        (Backend::Xarm, Some(host)) => Some(DriverConfig {
            port: a.xarm_port,
            report_port: a.xarm_report_port,
            motion: if a.xarm_servo {
                MotionMode::Servo
            } else {
                MotionMode::PointToPoint
            },
            ..DriverConfig::new(host)
        }),
        (Backend::Xarm, None) => bail!("--backend xarm needs --xarm-host"),
    };
    let (encoders, detector) = (g.encoders()?, a.detector.choice()?);
    let spec = episode::spec_for_file(&a.scenario, |scenario| episode::EpisodeSpec {
        scenario,
        planner,
        latency: a.latency,
        seed: a.seed,
        index: 0,
        record: a.record,
        encoders,
        detector,
        rerun: a.rerun,
        bag: a.bag,
        full_frames: a.full_frames,
    })?;
    let out = episode::run_episode(&spec);
    if let Some(cfg) = xarm {
        on_xarm(&out, cfg)?;
    }
    if a.json {
        outln!("{}", serde_json::to_string(&out.record)?);
        Ok(())
    } else {
        print_summary(&out)
    }
}

/// Runs the episode's plan on the xArm controller `cfg` names.
fn on_xarm(out: &EpisodeOutcome, cfg: DriverConfig) -> Result<()> {
    let m = &out.record.metrics;
    let plan = out.plan.clone().ok_or_else(|| {
        anyhow!(
            "no plan to run on the xArm ({}): {}",
            m.outcome.name(),
            m.outcome_detail.clone().unwrap_or_default()
        )
    })?;
    let model = RobotModel::xarm6(&assets_root()?)?;
    let host = cfg.host.clone();
    let driver = XArmDriver::connect(cfg, &model)
        .with_context(|| format!("connecting to the xArm at {host}"))?;
    let mut exec = SkillExecutor::new(driver, &model, SkillConfig::default());
    // Each skill's end is logged, so a stop names the skill it happened in.
    let result = stovsg_episode::execute_and_home(&plan, &mut exec);
    match &result {
        Ok(()) => outln!("xArm at {host}: the plan ran to its end"),
        Err(e) => outln!("xArm at {host}: the plan stopped: {e}"),
    }
    result.with_context(|| format!("running the plan on the xArm at {host}"))
}

/// The record, stage by stage, for people.
fn print_summary(out: &EpisodeOutcome) -> Result<()> {
    let m = &out.record.metrics;
    let c = &out.record.config;
    outln!(
        "{} [{}] planner {} latency {:.2} s seed {}",
        c.scenario,
        c.family,
        c.planner,
        c.latency,
        c.seed
    );
    outln!("  \"{}\"", c.instruction);
    outln!(
        "  outcome {} (success {}, expected to {:?}){}",
        m.outcome.name(),
        m.success,
        m.expect,
        m.outcome_detail
            .as_ref()
            .map(|d| format!(" — {d}"))
            .unwrap_or_default()
    );
    if let Some(a) = &m.abstained {
        outln!("  abstained: {} — {}", a.reason.name(), a.detail);
    }
    let g = &m.grounding;
    outln!(
        "  grounding: track {} = `{}` (meant `{}`, correct {:?}), centroid error {}, size error {}",
        g.track.map_or("-".into(), |t| t.to_string()),
        g.instance.as_deref().unwrap_or("-"),
        m.intended,
        g.correct,
        fmt_m(g.error_m),
        fmt_m(g.size_error_m)
    );
    outln!(
        "  grasp: held {} ({}); placement: ok {:?}, error {}",
        m.grasp.held,
        m.grasp.instance.as_deref().unwrap_or("-"),
        m.placement.ok,
        fmt_m(m.placement.error_m)
    );
    for c in &m.collateral {
        outln!(
            "  collateral: `{}` moved {:.3} m{}",
            c.name,
            c.displacement_m,
            if c.lost { ", lost off the table" } else { "" }
        );
    }
    let t = &m.timings;
    let at = |x: Option<f64>| x.map_or("-".into(), |x| format!("{x:.2}"));
    outln!(
        "  issued {:.2} s (seeing the frame of {}), arrived {:.2} s, executed {}–{}, end {:.2} s",
        t.issued_at,
        t.seen_capture
            .map(|x| format!("{x:.2} s"))
            .unwrap_or("none".into()),
        t.arrived_at,
        at(t.execution_start),
        at(t.execution_end),
        t.end
    );
    let acc = |v: Option<f64>| v.map_or("none".into(), |v| format!("{v:.3}"));
    outln!(
        "  graph over {} frames: node {}, recall {}, spatial {}, temporal {}",
        m.graph.frames,
        acc(m.graph.node_accuracy),
        acc(m.graph.object_recall),
        acc(m.graph.spatial_accuracy),
        acc(m.graph.temporal_accuracy)
    );
    let p = &out.profile;
    outln!(
        "  wall {:.2} s for {:.2} s simulated (real-time factor {:.1}): physics {:.2}, rendering {:.2}, perception {:.2}, planning {:.3}",
        p.total,
        p.sim_time,
        p.sim_time / p.total.max(1e-9),
        p.physics,
        p.rendering,
        p.perception,
        p.planning
    );
    Ok(())
}
