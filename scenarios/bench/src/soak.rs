//! The xArm soak: one emulator, and clients that connect, move and disconnect in a loop, taking
//! turns — our driver (in this process) and, when a Python with UFACTORY's SDK is given, the
//! official SDK (`scripts/xarm_soak_client.py`, a process per cycle). This process's resident
//! memory, thread count and open file descriptors are sampled after every cycle, so a leak per
//! connection (a thread, a socket, a buffer) shows as growth. Each client moves from the start
//! pose to its target in `assets/scenes/tabletop_moves.toml` and back: free moves (a test drives
//! them in the scene), so a cycle fails only when the link does.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::Serialize;

/// What to run.
#[derive(Clone, Debug)]
pub struct SoakConfig {
    /// How long to loop (s).
    pub seconds: f64,
    /// A Python with xarm-python-sdk; `None` runs the driver alone.
    pub python: Option<PathBuf>,
    /// The SDK client script.
    pub sdk_client: PathBuf,
    /// Emulator time scale.
    pub time_scale: f64,
}

/// This process, once.
#[derive(Clone, Copy, Debug, Default, Serialize, PartialEq)]
pub struct Sample {
    /// Seconds since the start.
    pub t: f64,
    /// Cycles done.
    pub cycles: usize,
    /// Resident memory (MiB).
    pub rss_mib: f64,
    /// Threads.
    pub threads: usize,
    /// Open file descriptors.
    pub fds: usize,
}

/// The soak's result.
#[derive(Clone, Debug, Serialize)]
pub struct SoakReport {
    /// Seconds looped.
    pub seconds: f64,
    /// Driver cycles (connect, move, disconnect).
    pub driver_cycles: usize,
    /// SDK cycles.
    pub sdk_cycles: usize,
    /// Cycles that failed, with why (the first few).
    pub failures: Vec<String>,
    /// After the first cycle of each client (the baseline).
    pub first: Sample,
    /// Half-way.
    pub middle: Sample,
    /// After the last cycle.
    pub last: Sample,
    /// Largest resident memory seen (MiB).
    pub peak_rss_mib: f64,
    /// Most threads seen.
    pub peak_threads: usize,
}

impl SoakReport {
    /// Why the run is not flat, if it is not: threads or descriptors above the baseline at the
    /// end, or resident memory grown by more than `rss_slack_mib` over the second half.
    pub fn not_flat(&self, rss_slack_mib: f64) -> Option<String> {
        let mut why = Vec::new();
        if self.last.threads > self.first.threads {
            why.push(format!(
                "threads {} -> {}",
                self.first.threads, self.last.threads
            ));
        }
        if self.last.fds > self.first.fds {
            why.push(format!(
                "file descriptors {} -> {}",
                self.first.fds, self.last.fds
            ));
        }
        let grown = self.last.rss_mib - self.middle.rss_mib;
        if grown > rss_slack_mib {
            why.push(format!(
                "resident memory {:.1} -> {:.1} MiB over the second half",
                self.middle.rss_mib, self.last.rss_mib
            ));
        }
        if !self.failures.is_empty() {
            why.push(format!("{} cycles failed", self.failures.len()));
        }
        (!why.is_empty()).then(|| why.join("; "))
    }
}

/// This process now (Linux `/proc/self`; zeros elsewhere).
pub fn sample(t: f64, cycles: usize) -> Sample {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| -> f64 {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.0)
    };
    let fds = std::fs::read_dir("/proc/self/fd").map_or(0, |d| d.count());
    Sample {
        t,
        cycles,
        rss_mib: field("VmRSS:") / 1024.0,
        threads: field("Threads:") as usize,
        fds,
    }
}

/// One driver cycle: connect, a joint move to `goal` and back, disconnect.
fn driver_cycle(
    cfg: &stovsg_robot::xarm::DriverConfig,
    model: &stovsg_robot::RobotModel,
    goal: &[f64],
) -> anyhow::Result<()> {
    use stovsg_robot::Arm;
    use stovsg_robot::skills::joint_limits;
    use stovsg_robot::trajectory::joint_move;
    let mut d = stovsg_robot::xarm::XArmDriver::connect(cfg.clone(), model)?;
    let limits = joint_limits(model, 1.0, 10.0);
    let q0 = d.current_joint_positions()?;
    for (from, to) in [(q0.as_slice(), goal), (goal, q0.as_slice())] {
        let traj = joint_move(&d.joint_names(), &limits, from, to, 0.01);
        let m = d.send_joint_trajectory(traj)?;
        d.wait_until_reached(m, 0.5f64.to_radians(), 20.0)?;
    }
    Ok(())
}

/// Runs the soak, calling `progress` with each sample.
pub fn run(
    assets: &Path,
    cfg: &SoakConfig,
    mut progress: impl FnMut(&Sample),
) -> anyhow::Result<SoakReport> {
    use stovsg_robot_sim::xarm::check_moves::{CheckMoves, radians};
    use stovsg_robot_sim::xarm::{Controller, Emulator, EmulatorConfig};
    let model = stovsg_robot::RobotModel::xarm6(assets)?;
    // The targets first: a bad moves file stops the soak before anything starts.
    let moves = CheckMoves::load(&assets.join(CheckMoves::ASSET))?;
    let goal = radians(&moves.soak.driver);
    let c = Controller::from_scene(&assets.join("scenes/tabletop.toml"))?;
    // The SDK chooses its report parser by the port number: the rich stream must be on 30002.
    let report_port = if cfg.python.is_some() { 30002 } else { 0 };
    let em = Emulator::start(
        c,
        &EmulatorConfig {
            port: 0,
            report_port,
            time_scale: cfg.time_scale,
            ..EmulatorConfig::default()
        },
    )?;
    let driver_cfg = stovsg_robot::xarm::DriverConfig {
        port: em.command_addr.port(),
        report_port: em.report_addr.port(),
        ..stovsg_robot::xarm::DriverConfig::new("127.0.0.1")
    };
    let start = Instant::now();
    let (mut driver_cycles, mut sdk_cycles) = (0, 0);
    let mut failures = Vec::new();
    let mut samples: Vec<Sample> = Vec::new();
    let mut first = None;
    let mut i = 0usize;
    while start.elapsed().as_secs_f64() < cfg.seconds {
        let sdk_turn = cfg.python.is_some() && i % 2 == 1;
        let r = if sdk_turn {
            sdk_cycles += 1;
            sdk_cycle(cfg, em.command_addr.port(), &moves.soak.sdk)
        } else {
            driver_cycles += 1;
            driver_cycle(&driver_cfg, &model, &goal)
        };
        if let Err(e) = r {
            tracing::warn!("soak cycle {i}: {e:#}");
            if failures.len() < 5 {
                failures.push(format!("cycle {i}: {e:#}"));
            }
        }
        i += 1;
        // Clients' threads end within a few hundred ms of a disconnect (the driver's report
        // reader polls every 200 ms, the emulator's client threads every 100 ms).
        std::thread::sleep(Duration::from_millis(400));
        let s = sample(start.elapsed().as_secs_f64(), i);
        progress(&s);
        if first.is_none() && (i >= 2 || cfg.python.is_none()) {
            first = Some(s);
        }
        samples.push(s);
    }
    drop(em);
    let last = samples.last().copied().unwrap_or_default();
    let middle = samples.get(samples.len() / 2).copied().unwrap_or_default();
    Ok(SoakReport {
        seconds: start.elapsed().as_secs_f64(),
        driver_cycles,
        sdk_cycles,
        failures,
        first: first.unwrap_or(last),
        middle,
        last,
        peak_rss_mib: samples.iter().map(|s| s.rss_mib).fold(0.0, f64::max),
        peak_threads: samples.iter().map(|s| s.threads).max().unwrap_or(0),
    })
}

/// One SDK cycle: the client script in a process of its own, given 60 s, moving to `target`
/// (degrees) and back.
fn sdk_cycle(
    cfg: &SoakConfig,
    port: u16,
    target: &stovsg_robot_sim::xarm::check_moves::JointDegrees,
) -> anyhow::Result<()> {
    let python = cfg.python.as_ref().expect("an SDK turn has a Python");
    let target = target.map(|d| d.to_string()).join(",");
    let mut child = std::process::Command::new(python)
        .arg(&cfg.sdk_client)
        .args(["127.0.0.1", &port.to_string(), &target])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .map_err(|e| anyhow::anyhow!("{}: {e}", python.display()))?;
    // Read stderr as it comes, so a chatty client never blocks on a full pipe.
    let stderr = child.stderr.take().map(|mut e| {
        std::thread::spawn(move || {
            use std::io::Read;
            let mut err = String::new();
            let _ = e.read_to_string(&mut err);
            err
        })
    });
    let t = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        if t.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            let _ = child.wait();
            anyhow::bail!("{} did not finish in 60 s", cfg.sdk_client.display());
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let err = stderr.and_then(|h| h.join().ok()).unwrap_or_default();
    if !status.success() {
        let tail: String = err.lines().last().unwrap_or("").chars().take(300).collect();
        anyhow::bail!("{} exited with {status}: {tail}", cfg.sdk_client.display());
    }
    Ok(())
}
