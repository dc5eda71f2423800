//! `bench xarm`: the xArm driver against the emulator on loopback — request round trips, the
//! report rate, and pick-and-place trials through TCP beside the same trials on the simulated arm.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

/// `stovsg bench xarm`: the xArm driver against the emulator on loopback.
#[derive(Clone, Debug, Serialize)]
pub struct XArmBench {
    /// Median round trip of GET_STATE through the driver and emulator (µs).
    pub round_trip_us: f64,
    /// 95th percentile of it (µs).
    pub round_trip_p95_us: f64,
    /// Report frames the driver received per second.
    pub report_hz: f64,
    /// Pick-and-place trials run each way.
    pub trials: usize,
    /// Successes on the simulated arm directly.
    pub direct_successes: usize,
    /// Successes through TCP (driver + emulator).
    pub tcp_successes: usize,
    /// Trials whose outcome (success or failure cause) differs between the two.
    pub differing_outcomes: usize,
    /// Emulator time scale of the TCP trials.
    pub time_scale: f64,
    /// Wall seconds per trial, direct.
    pub direct_s_per_trial: f64,
    /// Wall seconds per trial, through TCP.
    pub tcp_s_per_trial: f64,
    /// Simulated seconds per trial, direct.
    pub direct_sim_s_per_trial: f64,
    /// Simulated seconds per trial, through TCP (point-to-point segments, polling).
    pub tcp_sim_s_per_trial: f64,
}

/// Times request round trips and runs `trials` pick-and-place trials both ways.
pub fn xarm_bench(assets: &Path, trials: usize, time_scale: f64) -> anyhow::Result<XArmBench> {
    use stovsg_robot::xarm::command::Command;
    use stovsg_robot::xarm::driver::MotionMode;
    use stovsg_robot::xarm::{DriverConfig, XArmDriver};
    use stovsg_robot_sim::pick_bench;
    use stovsg_robot_sim::xarm::pick::trial_through_emulator;
    use stovsg_robot_sim::xarm::{Controller, Emulator, EmulatorConfig};
    let model = stovsg_robot::RobotModel::xarm6(assets)?;
    let c = Controller::from_scene(&assets.join("scenes/tabletop.toml"))?;
    let em = Emulator::start(
        c,
        &EmulatorConfig {
            port: 0,
            report_port: 0,
            ..EmulatorConfig::default()
        },
    )?;
    let mut d = XArmDriver::connect(
        DriverConfig {
            port: em.command_addr.port(),
            report_port: em.report_addr.port(),
            ..DriverConfig::new("127.0.0.1")
        },
        &model,
    )?;
    let mut times = Vec::new();
    for _ in 0..1000 {
        let t = Instant::now();
        d.call(&Command::GetState)?;
        times.push(t.elapsed().as_secs_f64() * 1e6);
    }
    let round_trip = stovsg_core::Percentiles::of(times);
    let (round_trip_us, round_trip_p95_us) = (round_trip.median, round_trip.p95);
    // Report rate: frames counted over two seconds.
    let n0 = d.report_frames();
    std::thread::sleep(std::time::Duration::from_secs(2));
    let frames = (d.report_frames() - n0) as f64 / 2.0;
    drop(d);
    drop(em);
    let t = Instant::now();
    let direct = pick_bench::run(assets, trials, 1, |_| {})?;
    let direct_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let tcp = pick_bench::run_with(
        assets,
        trials,
        1,
        |_| {},
        |trial, model| trial_through_emulator(trial, model, time_scale, MotionMode::PointToPoint),
    )?;
    let tcp_s = t.elapsed().as_secs_f64();
    let mean_sim = |r: &pick_bench::PickReport| {
        r.results.iter().map(|t| t.sim_time).sum::<f64>() / r.results.len().max(1) as f64
    };
    let differing = direct
        .results
        .iter()
        .zip(&tcp.results)
        .filter(|(a, b)| a.success != b.success || a.failure != b.failure)
        .count();
    Ok(XArmBench {
        round_trip_us,
        round_trip_p95_us,
        report_hz: frames,
        trials,
        direct_successes: direct.successes,
        tcp_successes: tcp.successes,
        differing_outcomes: differing,
        time_scale,
        direct_s_per_trial: direct_s / trials.max(1) as f64,
        tcp_s_per_trial: tcp_s / trials.max(1) as f64,
        direct_sim_s_per_trial: mean_sim(&direct),
        tcp_sim_s_per_trial: mean_sim(&tcp),
    })
}
