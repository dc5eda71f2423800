//! `stovsg emulator`: the xArm controller's TCP protocol in front of a scene's simulated arm.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use stovsg_episode as episode;
use stovsg_robot::xarm::ReportKind;
use stovsg_robot_sim::xarm::{Controller, Emulator, EmulatorConfig};
use stovsg_scenario::Scenario;

use super::common::or_builtin;

/// The report stream.
#[derive(Clone, Copy, ValueEnum)]
enum ReportType {
    /// Port 30002, the SDK's default.
    Rich,
    /// Port 30001.
    Normal,
    /// Port 30003.
    Real,
}

/// Options of `emulator`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Address to bind (loopback unless told otherwise).
    #[arg(long, default_value = "127.0.0.1")]
    bind: std::net::IpAddr,
    /// Command port (the controller's is 502, which needs privileges below 1024).
    #[arg(long, default_value_t = 502)]
    port: u16,
    /// Report port (default: the standard port of the report type: 30001/30002/30003).
    #[arg(long)]
    report_port: Option<u16>,
    /// Report stream.
    #[arg(long, value_enum, default_value = "rich")]
    report_type: ReportType,
    /// Report frames per second.
    #[arg(long, default_value_t = 10.0)]
    report_hz: f64,
    /// Scene with a [robot] (default: the built-in tabletop).
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Or a scenario file: its scene with its objects (and scripted events, from time 0).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Simulated seconds per wall-clock second.
    #[arg(long, default_value_t = 1.0)]
    time_scale: f64,
    /// Clients per port.
    #[arg(long, default_value_t = 4)]
    max_clients: usize,
    /// Stop after this many seconds (default: run until killed).
    #[arg(long)]
    duration: Option<f64>,
}

/// Serves until killed or `--duration` is over.
pub(super) fn run(a: Args) -> Result<()> {
    let kind = match a.report_type {
        ReportType::Rich => ReportKind::Rich,
        ReportType::Normal => ReportKind::Normal,
        ReportType::Real => ReportKind::Real,
    };
    if !(a.time_scale.is_finite() && a.time_scale > 0.0) {
        bail!(
            "--time-scale: expected a positive number, got {}",
            a.time_scale
        );
    }
    let (controller, source) = match &a.scenario {
        Some(path) => {
            let s = Scenario::load(path)?;
            let (down, up) = episode::episode_link(&s, None);
            let spec = s.build(&down, &up)?;
            (Controller::for_scene(&spec)?, path.display().to_string())
        }
        None => {
            let scene = or_builtin(a.scene, "scenes/tabletop.toml")?;
            (Controller::from_scene(&scene)?, scene.display().to_string())
        }
    };
    let cfg = EmulatorConfig {
        bind: a.bind,
        port: a.port,
        report_port: a.report_port.unwrap_or(kind.port()),
        report_kind: kind,
        report_hz: a.report_hz,
        max_clients: a.max_clients,
        time_scale: a.time_scale,
    };
    let em = Emulator::start(controller, &cfg).with_context(|| {
        format!(
            "binding {}:{} and {}:{}",
            a.bind, a.port, a.bind, cfg.report_port
        )
    })?;
    outln!(
        "xArm emulator: commands on {}, {:?} reports on {} ({} Hz), scene {}, time scale {}",
        em.command_addr,
        kind,
        em.report_addr,
        a.report_hz,
        source,
        a.time_scale
    );
    let t0 = std::time::Instant::now();
    while a.duration.is_none_or(|d| t0.elapsed().as_secs_f64() < d) {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let c = em.shutdown();
    outln!("stopped at {:.2} s simulated", c.sim_time());
    Ok(())
}
