//! The `stovsg` command line.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use stovsg_scenarios::{bench, episode, graph_cmd, render_cmd, robot_cmd, suite, sweep};

fn fmt_m(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.3} m")).unwrap_or("-".into())
}

/// `println!` that stops quietly when stdout is closed (e.g. piped into `head`).
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write;
        if let Err(e) = writeln!(std::io::stdout(), $($t)*) {
            if e.kind() == std::io::ErrorKind::BrokenPipe {
                std::process::exit(0);
            }
            return Err(e.into());
        }
    }};
}

/// Latency-robust teleoperation testbed: simulated tabletop, RGB-D camera, ST-OVSG.
#[derive(Parser)]
#[command(name = "stovsg", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Text encoder: auto (MiniLM when `models/all-MiniLM-L6-v2` is there, else lexical),
    /// lexical, minilm, or a sentence-transformers ONNX folder.
    #[arg(long, global = true, default_value = "auto")]
    text_encoder: String,
    /// A CLIP-like image encoder's TOML configuration (default: the colour histogram).
    #[arg(long, global = true)]
    clip: Option<PathBuf>,
}

/// The encoders the command line asks for.
fn encoders(cli_text: &str, clip: Option<&Path>) -> Result<stovsg_perception::learned::Encoders> {
    let choice: stovsg_perception::learned::TextChoice =
        cli_text.parse().map_err(anyhow::Error::msg)?;
    Ok(stovsg_perception::learned::Encoders::load(&choice, clip)?)
}

#[derive(Clone, Copy, ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(Subcommand)]
enum Command {
    /// Print the text encoder's embeddings of phrases (and their cosine similarities).
    Embed {
        /// Phrases.
        #[arg(required = true)]
        texts: Vec<String>,
        /// Print JSON: the encoder's name and every embedding.
        #[arg(long)]
        json: bool,
    },
    /// Run one scenario episode in closed loop and print its metrics.
    Run {
        /// Scenario file (TOML).
        scenario: PathBuf,
        /// Planner: grounded (latency-aware), naive, or lvlm (configured by STOVSG_LVLM_*).
        #[arg(long, default_value = "grounded")]
        planner: String,
        /// Fixed one-way latency for both directions (s), replacing the scenario's link.
        #[arg(long)]
        latency: Option<f64>,
        /// Episode seed, replacing the scenario's.
        #[arg(long)]
        seed: Option<u64>,
        /// Also write the frames, their ground truth and a per-step log to this folder.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Print the JSON record instead of a summary.
        #[arg(long)]
        json: bool,
        /// Where the plan runs after the closed-loop episode: `sim` (only the simulated arm) or
        /// `xarm` (then also on the xArm controller at --xarm-host, real or `stovsg emulator`).
        #[arg(long, default_value = "sim")]
        backend: String,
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
    },
    /// Serve the xArm controller's TCP protocol (command and report ports) in front of the
    /// simulated arm of a scene, for the xArm driver or UFACTORY's Python SDK.
    Emulator {
        /// Address to bind (loopback unless told otherwise).
        #[arg(long, default_value = "127.0.0.1")]
        bind: std::net::IpAddr,
        /// Command port (the controller's is 502, which needs privileges below 1024).
        #[arg(long, default_value_t = 502)]
        port: u16,
        /// Report port (default: the standard port of the report type: 30001/30002/30003).
        #[arg(long)]
        report_port: Option<u16>,
        /// Report stream: rich (the SDK's default), normal or real.
        #[arg(long, default_value = "rich")]
        report_type: String,
        /// Report frames per second.
        #[arg(long, default_value_t = 10.0)]
        report_hz: f64,
        /// Scene with a [robot].
        #[arg(long, default_value = "assets/scenes/tabletop.toml")]
        scene: PathBuf,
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
    },
    /// Run a suite of episodes in parallel and write per-episode JSON lines, summaries and plots.
    Sweep {
        /// A built-in suite name (`ci`, `paper`), a suite file, or a folder of scenario files.
        #[arg(long)]
        suite: String,
        /// Planners, comma-separated (default: the suite's).
        #[arg(long, value_delimiter = ',')]
        planners: Option<Vec<String>>,
        /// One-way latencies (s), comma-separated, replacing the suite's (controls keep theirs).
        #[arg(long, value_delimiter = ',')]
        latencies: Option<Vec<f64>>,
        /// Episode seeds per scenario × latency × planner (default: the suite's).
        #[arg(long)]
        seeds: Option<u32>,
        /// Parallel episodes (default: the number of cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Run only shard i of n (`i/n`, 0-based): every n-th episode from the i-th.
        #[arg(long)]
        shard: Option<String>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Print the summary as JSON.
        #[arg(long)]
        json: bool,
        /// Exit non-zero when the suite's gate fails.
        #[arg(long)]
        assert: bool,
    },
    /// Merge the output folders of a sharded sweep into one summary.
    Merge {
        /// Shard output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Exit non-zero when the gate fails.
        #[arg(long)]
        assert: bool,
    },
    /// Write randomised scenario variants of a family as TOML files.
    Generate {
        /// Family: occlusion, moved_target, moved_reference, distractor, control.
        #[arg(long)]
        family: String,
        /// Number of variants.
        #[arg(long, default_value_t = 10)]
        count: usize,
        /// Generator seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Base scene.
        #[arg(long, default_value = "assets/scenes/workcell.toml")]
        scene: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Render a scene's RGB-D frames (colour, z16 depth, instance ids) into a folder.
    Render {
        /// Scene file (TOML).
        #[arg(long, default_value = "assets/scenes/tabletop.toml")]
        scene: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "out/render")]
        out: PathBuf,
        /// Number of frames at the camera's rate.
        #[arg(long, default_value_t = 30)]
        frames: u64,
        /// Image width (with --height; D435i-like intrinsics for that size).
        #[arg(long, requires = "height")]
        width: Option<u32>,
        /// Image height.
        #[arg(long, requires = "width")]
        height: Option<u32>,
        /// RealSense-like sensor noise.
        #[arg(long, value_enum, default_value = "on")]
        noise: OnOff,
        /// Seed (default: the scene's).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
    /// The arm's kinematics.
    Robot {
        #[command(subcommand)]
        what: RobotCommand,
    },
    /// A grounded plan for a command, from a saved scene graph.
    Plan {
        #[command(flatten)]
        cmd: CommandOpts,
        /// Time the command reached the robot (s); default: the issue time.
        #[arg(long, allow_negative_numbers = true)]
        received_at: Option<f64>,
        /// Which planner.
        #[arg(long, value_enum, default_value = "grounded")]
        planner: PlannerKind,
        /// OpenAI-compatible base URL for `--planner lvlm` (default `STOVSG_LVLM_URL` or
        /// http://127.0.0.1:8000/v1).
        #[arg(long)]
        lvlm_url: Option<String>,
        /// Model name for `--planner lvlm` (default `STOVSG_LVLM_MODEL`).
        #[arg(long)]
        lvlm_model: Option<String>,
    },
    /// The spatio-temporal open-vocabulary scene graph of a recording.
    Graph {
        #[command(subcommand)]
        what: GraphCommand,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum PlannerKind {
    /// Latency-aware grounding in the frame the operator saw.
    Grounded,
    /// Grounding in the newest frame at receive time.
    Naive,
    /// A vision-language model on an OpenAI-compatible server, given the task subgraph.
    Lvlm,
}

#[derive(Subcommand)]
enum GraphCommand {
    /// Build the graph of a recording folder (as `stovsg render` writes) and save it as JSON.
    Build {
        /// Recording folder.
        #[arg(long)]
        frames: PathBuf,
        /// Output file.
        #[arg(long, default_value = "graph.json")]
        out: PathBuf,
        /// Detector: gt (the recording's ground truth with the noise model) or lvlm (the
        /// detection–description model on the server of STOVSG_LVLM_*).
        #[arg(long, default_value = "gt")]
        detector: String,
    },
    /// Build the graph and score it against the recording's truth.json.
    Eval {
        /// Recording folder.
        #[arg(long)]
        frames: PathBuf,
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

/// A command to plan or query, on a saved scene graph.
#[derive(clap::Args, Clone)]
struct CommandOpts {
    /// A graph saved by `graph build`.
    #[arg(long)]
    graph: PathBuf,
    /// The instruction.
    #[arg(long)]
    command: String,
    /// Issue time τ_u on the operator's side (s).
    #[arg(long, allow_negative_numbers = true)]
    issued_at: f64,
}

#[derive(clap::Args, Clone)]
struct ModelOpts {
    /// URDF file (default: assets/robots/xarm6/xarm6.urdf).
    #[arg(long)]
    urdf: Option<PathBuf>,
    /// Folder that `package://` mesh paths resolve against (default: the URDF's folder).
    #[arg(long)]
    package_root: Option<PathBuf>,
    /// Link whose pose FK prints and IK solves for (link6 is the flange; tcp the gripper's tool point).
    #[arg(long, default_value = "link6")]
    tool_link: String,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum RobotCommand {
    /// Forward kinematics: the pose of the tool link (default link6) and of every link, base frame.
    Fk {
        /// Joint values j1 … j6 (rad).
        #[arg(num_args = 6, allow_negative_numbers = true, required = true)]
        joints: Vec<f64>,
        #[command(flatten)]
        model: ModelOpts,
    },
    /// Inverse kinematics for a pose of the tool link: position (m) and quaternion x y z w.
    Ik {
        /// x y z qx qy qz qw.
        #[arg(num_args = 7, allow_negative_numbers = true, required = true)]
        pose: Vec<f64>,
        /// Joint values to start from (and stay near), j1 … j6 (rad).
        #[arg(long, num_args = 6, allow_negative_numbers = true)]
        seed: Option<Vec<f64>>,
        #[command(flatten)]
        model: ModelOpts,
    },
}

#[derive(Subcommand)]
enum BenchCommand {
    /// The xArm driver against the emulator on loopback: request round trip, report rate, and
    /// pick-and-place trials through TCP next to the same trials on the simulated arm.
    Xarm {
        /// Pick-and-place trials each way.
        #[arg(long, default_value_t = 12)]
        trials: usize,
        /// Emulator time scale for the TCP trials.
        #[arg(long, default_value_t = 4.0)]
        time_scale: f64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Text encoders: open-vocabulary query ranks over the object library and time per label;
    /// image encoders: time per mask.
    Encoders {
        /// Scene rendered for the image-encoder timing.
        #[arg(long, default_value = "assets/scenes/tabletop.toml")]
        scene: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Closed-loop episodes: real-time factor and where the time goes, on one thread.
    Episode {
        /// Scenario file.
        #[arg(long, default_value = "assets/scenarios/occlusion_after_command.toml")]
        scenario: PathBuf,
        /// Episodes to run (one after another, on one core).
        #[arg(long, default_value_t = 5)]
        runs: usize,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Randomised pick-and-place trials of everyday objects in physics.
    Pick {
        /// Number of trials.
        #[arg(long, default_value_t = 100)]
        trials: usize,
        /// Seed of the trial generator.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print one JSON object instead of a summary.
        #[arg(long)]
        json: bool,
    },
    /// Physics steps per second of the standard scene with the arm moving.
    Physics {
        /// Scene file (TOML) with a [robot].
        #[arg(long, default_value = "assets/scenes/tabletop.toml")]
        scene: PathBuf,
        /// Steps timed.
        #[arg(long, default_value_t = 5000)]
        steps: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Perception speed: graph update for 50 objects, lifting a frame, a 100×100 assignment.
    Graph {
        /// Scene file for the lifting benchmark.
        #[arg(long, default_value = "assets/scenes/tabletop.toml")]
        scene: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// IK success rate and solve time over random reachable poses.
    Ik {
        /// Poses.
        #[arg(long, default_value_t = 1000)]
        poses: usize,
        /// Seed.
        #[arg(long, default_value_t = 42)]
        seed: u64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Renderer throughput at 640×480, 848×480 and 1280×720, all three images read back.
    Render {
        /// Scene file (TOML).
        #[arg(long, default_value = "assets/scenes/tabletop.toml")]
        scene: PathBuf,
        /// Timed frames per size.
        #[arg(long, default_value_t = 300)]
        frames: u32,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let enc = || encoders(&cli.text_encoder, cli.clip.as_deref());
    match cli.command {
        Command::Sweep {
            suite,
            planners,
            latencies,
            seeds,
            jobs,
            shard,
            out,
            json,
            assert,
        } => {
            let overrides = suite::Overrides {
                planners,
                latencies,
                seeds,
            };
            let suite = suite::load(&suite, &overrides, &enc()?)?;
            let shard = match shard {
                Some(s) => sweep::Shard::parse(&s).map_err(anyhow::Error::msg)?,
                None => sweep::Shard::all(),
            };
            let jobs = jobs.unwrap_or_else(|| {
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1)
            });
            let mine = suite
                .episodes
                .iter()
                .filter(|e| e.index % shard.count == shard.index)
                .count();
            let bar = ProgressBar::new(mine as u64);
            bar.set_style(
                ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} episodes, {elapsed} elapsed, eta {eta} {msg}",
                )
                .expect("valid template"),
            );
            let failures = std::sync::atomic::AtomicUsize::new(0);
            let t0 = std::time::Instant::now();
            let (mut records, profile) = sweep::run(&suite, shard, jobs, &|o| {
                if !o.record.metrics.success {
                    let n = failures.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    bar.set_message(format!("({n} failed)"));
                }
                bar.inc(1);
            })?;
            bar.finish_and_clear();
            let wall = t0.elapsed().as_secs_f64();
            let info = sweep::SweepInfo {
                suite: suite.name.clone(),
                total_episodes: suite.episodes.len(),
                shard,
                gate: suite.gate.clone(),
            };
            let summary = sweep::write_outputs(&out, &info, &mut records)
                .with_context(|| format!("writing {}", out.display()))?;
            let timing = serde_json::json!({
                "wall_s": wall, "jobs": jobs, "episodes": records.len(),
                "episodes_per_minute": records.len() as f64 / wall * 60.0,
                "simulated_s": profile.sim_time, "profile_s": profile,
            });
            std::fs::write(
                out.join("timing.json"),
                serde_json::to_string_pretty(&timing)?,
            )?;
            if json {
                outln!("{}", serde_json::to_string(&summary)?);
            } else {
                outln!("{}", sweep::markdown(&summary));
                outln!(
                    "{} episodes in {:.0} s on {} jobs ({:.0} per minute); results in {}",
                    records.len(),
                    wall,
                    jobs,
                    records.len() as f64 / wall * 60.0,
                    out.display()
                );
            }
            if assert && !summary.gate_pass {
                bail!(
                    "the gate of suite `{}` failed (see {})",
                    info.suite,
                    out.join("summary.md").display()
                );
            }
        }
        Command::Merge { dirs, out, assert } => {
            let (info, mut records) = sweep::read_shards(&dirs)?;
            let summary = sweep::write_outputs(&out, &info, &mut records)
                .with_context(|| format!("writing {}", out.display()))?;
            outln!("{}", sweep::markdown(&summary));
            if records.len() != info.total_episodes {
                outln!(
                    "warning: {} of the suite's {} episodes are present",
                    records.len(),
                    info.total_episodes
                );
            }
            if assert && (!summary.gate_pass || records.len() != info.total_episodes) {
                bail!(
                    "the gate of suite `{}` failed or shards are missing",
                    info.suite
                );
            }
        }
        Command::Generate {
            family,
            count,
            seed,
            scene,
            out,
        } => {
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let scene = scene
                .canonicalize()
                .with_context(|| format!("{}", scene.display()))?;
            for k in 0..count {
                let s = stovsg_scenarios::generator::generate(&family, seed, k, &scene)?;
                let f = out.join(format!("{}.toml", s.file.scenario.name));
                std::fs::write(&f, &s.text).with_context(|| format!("writing {}", f.display()))?;
                outln!("{}", f.display());
            }
        }
        Command::Emulator {
            bind,
            port,
            report_port,
            report_type,
            report_hz,
            scene,
            scenario,
            time_scale,
            max_clients,
            duration,
        } => {
            use stovsg_robot::xarm::ReportKind;
            use stovsg_robot_sim::xarm::{Controller, Emulator, EmulatorConfig};
            let kind = match report_type.as_str() {
                "rich" => ReportKind::Rich,
                "normal" => ReportKind::Normal,
                "real" => ReportKind::Real,
                other => bail!("--report-type: `{other}` is not rich, normal or real"),
            };
            if !(time_scale.is_finite() && time_scale > 0.0) {
                bail!("--time-scale: expected a positive number, got {time_scale}");
            }
            let (controller, source) = match &scenario {
                Some(path) => {
                    let s = stovsg_scenarios::scenario::Scenario::load(path)?;
                    let (down, up) = episode::episode_link(&s, None);
                    let spec = s.build(&down, &up)?;
                    (Controller::for_scene(&spec)?, path.display().to_string())
                }
                None => (Controller::from_scene(&scene)?, scene.display().to_string()),
            };
            let cfg = EmulatorConfig {
                bind,
                port,
                report_port: report_port.unwrap_or(kind.port()),
                report_kind: kind,
                report_hz,
                max_clients,
                time_scale,
            };
            let em = Emulator::start(controller, &cfg)
                .with_context(|| format!("binding {bind}:{port} and {bind}:{}", cfg.report_port))?;
            outln!(
                "xArm emulator: commands on {}, {:?} reports on {} ({} Hz), scene {}, time scale {}",
                em.command_addr,
                kind,
                em.report_addr,
                report_hz,
                source,
                time_scale
            );
            let t0 = std::time::Instant::now();
            while duration.is_none_or(|d| t0.elapsed().as_secs_f64() < d) {
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
            let c = em.shutdown();
            outln!("stopped at {:.2} s simulated", c.sim_time());
        }
        Command::Run {
            scenario,
            planner,
            latency,
            seed,
            record,
            json,
            backend,
            xarm_host,
            xarm_port,
            xarm_report_port,
            xarm_servo,
        } => {
            let planner = episode::PlannerChoice::parse(&planner).map_err(anyhow::Error::msg)?;
            let xarm = match (backend.as_str(), xarm_host) {
                ("sim", _) => None,
                ("xarm", Some(host)) => Some(stovsg_robot::xarm::DriverConfig {
                    port: xarm_port,
                    report_port: xarm_report_port,
                    motion: if xarm_servo {
                        stovsg_robot::xarm::driver::MotionMode::Servo
                    } else {
                        stovsg_robot::xarm::driver::MotionMode::PointToPoint
                    },
                    ..stovsg_robot::xarm::DriverConfig::new(&host)
                }),
                ("xarm", None) => bail!("--backend xarm needs --xarm-host"),
                (other, _) => bail!("--backend: `{other}` is not sim or xarm"),
            };
            let out = episode::run_file(&scenario, planner, latency, seed, record, enc()?)?;
            if let Some(cfg) = xarm {
                let plan = out.plan.clone().ok_or_else(|| {
                    anyhow::anyhow!(
                        "no plan to run on the xArm ({}): {}",
                        out.record.metrics.outcome.name(),
                        out.record
                            .metrics
                            .outcome_detail
                            .clone()
                            .unwrap_or_default()
                    )
                })?;
                let model = stovsg_robot::RobotModel::xarm6(&assets())?;
                let host = cfg.host.clone();
                let driver = stovsg_robot::xarm::XArmDriver::connect(cfg, &model)
                    .with_context(|| format!("connecting to the xArm at {host}"))?;
                let mut exec = stovsg_robot::SkillExecutor::new(
                    driver,
                    &model,
                    stovsg_robot::SkillConfig::default(),
                );
                let result =
                    stovsg_scenarios::execute::execute(&plan, &mut exec).and_then(|()| exec.home());
                match &result {
                    Ok(()) => outln!("xArm at {host}: the plan ran to its end"),
                    Err(e) => outln!("xArm at {host}: the plan stopped: {e}"),
                }
                result.with_context(|| format!("running the plan on the xArm at {host}"))?;
            }
            if json {
                outln!("{}", serde_json::to_string(&out.record)?);
            } else {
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
                outln!(
                    "  issued {:.2} s (seeing the frame of {}), arrived {:.2} s, executed {}–{}, end {:.2} s",
                    t.issued_at,
                    t.seen_capture
                        .map(|x| format!("{x:.2} s"))
                        .unwrap_or("none".into()),
                    t.arrived_at,
                    t.execution_start
                        .map(|x| format!("{x:.2}"))
                        .unwrap_or("-".into()),
                    t.execution_end
                        .map(|x| format!("{x:.2}"))
                        .unwrap_or("-".into()),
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
            }
        }
        Command::Render {
            scene,
            out,
            frames,
            width,
            height,
            noise,
            seed,
        } => {
            if frames == 0 {
                bail!("--frames must be at least 1");
            }
            let job = render_cmd::RenderJob {
                scene,
                out: out.clone(),
                frames,
                size: width.zip(height),
                noise: matches!(noise, OnOff::On),
                seed,
            };
            let bar = ProgressBar::new(frames).with_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} frames {elapsed}")
                    .context("progress bar template")?,
            );
            let manifest = render_cmd::run(&job, |done, _| bar.set_position(done))?;
            bar.finish_and_clear();
            outln!(
                "wrote {} frames ({}x{}) to {}",
                manifest.frames.len(),
                manifest.intrinsics.width,
                manifest.intrinsics.height,
                out.display()
            );
        }
        Command::Bench {
            what:
                BenchCommand::Render {
                    scene,
                    frames,
                    json,
                },
        } => {
            if frames == 0 {
                bail!("--frames must be at least 1");
            }
            let b = bench::render_bench(&scene, frames)?;
            if json {
                outln!("{}", serde_json::to_string(&b)?);
            } else {
                outln!(
                    "renderer on {} ({}, {}), scene `{}` with {} instances",
                    b.adapter.name,
                    b.adapter.backend,
                    b.adapter.device_type,
                    b.scene,
                    b.instances
                );
                outln!("{:>10} {:>10} {:>12}", "size", "frames/s", "median ms");
                for r in &b.results {
                    outln!(
                        "{:>10} {:>10.1} {:>12.2}",
                        format!("{}x{}", r.width, r.height),
                        r.fps,
                        r.median_ms
                    );
                }
            }
        }
        Command::Bench {
            what:
                BenchCommand::Episode {
                    scenario,
                    runs,
                    json,
                },
        } => {
            let s = std::sync::Arc::new(stovsg_scenarios::scenario::Scenario::load(&scenario)?);
            let mut total = stovsg_scenarios::metrics::Profile::default();
            let mut rtf = Vec::new();
            let encoders = enc()?;
            let t0 = std::time::Instant::now();
            for k in 0..runs.max(1) {
                let o = episode::run_episode(&episode::EpisodeSpec {
                    scenario: s.clone(),
                    planner: episode::PlannerChoice::Grounded,
                    latency: None,
                    seed: Some(s.file.scenario.seed + k as u64),
                    index: k,
                    record: None,
                    encoders: encoders.clone(),
                });
                if !o.record.metrics.success {
                    tracing::warn!(
                        "run {k}: {} ({:?})",
                        o.record.metrics.outcome.name(),
                        o.record.metrics.outcome_detail
                    );
                }
                rtf.push(o.profile.sim_time / o.profile.total.max(1e-9));
                total.add(&o.profile);
            }
            let wall = t0.elapsed().as_secs_f64();
            rtf.sort_by(f64::total_cmp);
            let share = |x: f64| x / total.total.max(1e-9);
            let b = serde_json::json!({
                "scenario": s.file.scenario.name,
                "runs": runs.max(1),
                "episodes_per_minute_one_core": runs.max(1) as f64 / wall * 60.0,
                "real_time_factor_median": rtf[rtf.len() / 2],
                "simulated_s_per_episode": total.sim_time / runs.max(1) as f64,
                "wall_s_per_episode": total.total / runs.max(1) as f64,
                "share": {
                    "physics": share(total.physics),
                    "rendering": share(total.rendering),
                    "perception": share(total.perception),
                    "planning": share(total.planning),
                },
            });
            if json {
                outln!("{}", serde_json::to_string(&b)?);
            } else {
                outln!(
                    "{}: {} episodes of {:.1} s simulated, {:.2} s wall each (one core)",
                    s.file.scenario.name,
                    runs.max(1),
                    total.sim_time / runs.max(1) as f64,
                    total.total / runs.max(1) as f64
                );
                outln!(
                    "  real-time factor (median) {:.1}, {:.1} episodes per minute",
                    rtf[rtf.len() / 2],
                    runs.max(1) as f64 / wall * 60.0
                );
                outln!(
                    "  time: physics {:.0} %, rendering {:.0} %, perception {:.0} %, planning {:.1} %",
                    100.0 * share(total.physics),
                    100.0 * share(total.rendering),
                    100.0 * share(total.perception),
                    100.0 * share(total.planning)
                );
            }
        }
        Command::Bench {
            what: BenchCommand::Pick { trials, seed, json },
        } => {
            if trials == 0 {
                bail!("--trials must be at least 1");
            }
            let bar = ProgressBar::new(trials as u64).with_style(
                ProgressStyle::with_template("{bar:40} {pos}/{len} trials {elapsed}")
                    .context("progress bar template")?,
            );
            let r = stovsg_robot_sim::pick_bench::run(&assets(), trials, seed, |n| {
                bar.set_position(n as u64)
            })?;
            bar.finish_and_clear();
            if json {
                outln!("{}", serde_json::to_string(&r)?);
            } else {
                outln!(
                    "pick-and-place: {}/{} succeeded ({:.1} %), largest slip in transport {:.1} mm",
                    r.successes,
                    r.trials,
                    100.0 * r.success_rate,
                    1e3 * r.max_slip
                );
                for (cause, n) in &r.failures {
                    outln!("  {n:>4} × {cause}");
                }
            }
        }
        Command::Bench {
            what: BenchCommand::Physics { scene, steps, json },
        } => {
            let b = bench::physics_bench(&scene, steps.max(1))?;
            if json {
                outln!("{}", serde_json::to_string(&b)?);
            } else {
                outln!(
                    "physics: scene `{}`, {} bodies, dt {:.5} s, arm moving: {:.0} steps/s (sleeping on), {:.0} steps/s (sleeping off)",
                    b.scene,
                    b.bodies,
                    b.timestep,
                    b.steps_per_s,
                    b.steps_per_s_no_sleep
                );
            }
        }
        Command::Embed { texts, json } => {
            let e = enc()?;
            let vs: Vec<Vec<f32>> = texts
                .iter()
                .map(|t| e.text.encode(t))
                .collect::<Result<_, _>>()?;
            if json {
                let items: Vec<_> = texts
                    .iter()
                    .zip(&vs)
                    .map(|(t, v)| serde_json::json!({"text": t, "embedding": v}))
                    .collect();
                outln!(
                    "{}",
                    serde_json::json!({"encoder": e.text.name(), "dim": vs[0].len(), "embeddings": items})
                );
            } else {
                outln!("encoder: {} ({} dimensions)", e.text.name(), vs[0].len());
                for (t, v) in texts.iter().zip(&vs) {
                    let head: Vec<String> = v.iter().take(6).map(|x| format!("{x:+.4}")).collect();
                    outln!("{t:?}: [{}, ...]", head.join(", "));
                }
                if texts.len() > 1 {
                    outln!("cosine similarity:");
                    for (i, a) in vs.iter().enumerate() {
                        let row: Vec<String> = vs
                            .iter()
                            .map(|b| format!("{:6.3}", stovsg_perception::tracking::cosine(a, b)))
                            .collect();
                        outln!("  {:>3} {}  {:?}", i, row.join(" "), texts[i]);
                    }
                }
            }
        }
        Command::Bench {
            what:
                BenchCommand::Xarm {
                    trials,
                    time_scale,
                    json,
                },
        } => {
            let b = bench::xarm_bench(&assets(), trials.max(1), time_scale)?;
            if json {
                outln!("{}", serde_json::to_string(&b)?);
            } else {
                outln!(
                    "xArm driver <-> emulator on loopback: GET_STATE round trip median {:.0} µs (p95 {:.0} µs); {:.0} report frames/s",
                    b.round_trip_us,
                    b.round_trip_p95_us,
                    b.report_hz
                );
                outln!(
                    "pick and place, {} trials: direct {} ok ({:.1} s simulated, {:.2} s wall each), through TCP {} ok ({:.1} s simulated, {:.2} s wall each at time scale {}); {} outcomes differ",
                    b.trials,
                    b.direct_successes,
                    b.direct_sim_s_per_trial,
                    b.direct_s_per_trial,
                    b.tcp_successes,
                    b.tcp_sim_s_per_trial,
                    b.tcp_s_per_trial,
                    b.time_scale,
                    b.differing_outcomes
                );
            }
        }
        Command::Bench {
            what: BenchCommand::Encoders { scene, json },
        } => {
            use stovsg_perception::learned::{SentenceEncoder, models_dir};
            use stovsg_scenarios::encoder_bench as eb;
            let labels = eb::library_labels(&assets().join("objects/everyday.toml"))?;
            let mut text = vec![eb::text_report(
                &stovsg_perception::features::LexicalEncoder::default(),
                &labels,
            )?];
            match SentenceEncoder::load(&models_dir().join("all-MiniLM-L6-v2")) {
                Ok(m) => text.push(eb::text_report(&m, &labels)?),
                Err(e) => tracing::warn!("MiniLM not benchmarked: {e}"),
            }
            let mut visual = vec![eb::visual_report(
                &stovsg_perception::features::ColourHistogram::default(),
                &scene,
            )?];
            if cli.clip.is_some() {
                visual.push(eb::visual_report(enc()?.visual.as_ref(), &scene)?);
            }
            if json {
                outln!("{}", serde_json::json!({"text": text, "visual": visual}));
            } else {
                for r in &text {
                    outln!(
                        "{} ({} d): {:.3} ms per new label, {:.2} µs cached; {} of {} queries rank the intended label first (mean rank {:.2})",
                        r.encoder,
                        r.dim,
                        r.label_ms,
                        r.cached_label_us,
                        r.top1,
                        r.queries.len(),
                        r.mean_rank
                    );
                    for q in &r.queries {
                        let top: Vec<String> =
                            q.top.iter().map(|(l, s)| format!("{l} {s:.2}")).collect();
                        outln!(
                            "  {:34} -> {:7} rank {:2}   top: {}",
                            format!("{:?}", q.query),
                            q.intended,
                            q.rank,
                            top.join(", ")
                        );
                    }
                }
                for r in &visual {
                    outln!(
                        "{}: {:.3} ms per mask ({} masks)",
                        r.encoder,
                        r.mask_ms,
                        r.masks
                    );
                }
            }
        }
        Command::Bench {
            what: BenchCommand::Graph { scene, json },
        } => {
            let b = bench::graph_bench(&scene, Path::new("."))?;
            if json {
                outln!("{}", serde_json::to_string(&b)?);
            } else {
                outln!(
                    "graph update ({} objects): {:.3} ms; lifting a 640x480 frame ({} masks): {:.3} ms; 100x100 assignment: {:.0} µs",
                    b.objects,
                    b.update_ms,
                    b.lifted_masks,
                    b.lift_frame_ms,
                    b.assignment_100_us
                );
            }
        }
        Command::Bench {
            what: BenchCommand::Ik { poses, seed, json },
        } => {
            let b = bench::ik_bench(&assets(), poses.max(1), seed)?;
            if json {
                outln!("{}", serde_json::to_string(&b)?);
            } else {
                outln!(
                    "IK: {}/{} solved to 0.1 mm / 1 mrad; median {:.0} µs, p95 {:.0} µs",
                    b.solved,
                    b.poses,
                    b.median_us,
                    b.p95_us
                );
            }
        }
        Command::Plan {
            cmd:
                CommandOpts {
                    graph,
                    command,
                    issued_at,
                },
            received_at,
            planner,
            lvlm_url,
            lvlm_model,
        } => {
            let g = graph_cmd::load_graph(&graph)?;
            let e = enc()?;
            let mut planner: Box<dyn stovsg_planner::Planner> = match planner {
                PlannerKind::Grounded => Box::new(stovsg_planner::GroundedPlanner::with_encoder(
                    stovsg_planner::Mode::LatencyAware,
                    Box::new(e.text.clone()),
                )),
                PlannerKind::Naive => Box::new(stovsg_planner::GroundedPlanner::with_encoder(
                    stovsg_planner::Mode::Naive,
                    Box::new(e.text.clone()),
                )),
                PlannerKind::Lvlm => {
                    let mut cfg = stovsg_planner::LvlmConfig::from_env()?;
                    if let Some(u) = lvlm_url {
                        cfg.base_url = u;
                    }
                    if let Some(m) = lvlm_model {
                        cfg.model = m;
                    }
                    Box::new(
                        stovsg_planner::LvlmPlanner::new(cfg)?
                            .with_encoders(e.text.clone(), e.image_text.clone()),
                    )
                }
            };
            // Plans come validated from the trait; an abstention is printed as
            // `{"abstain": {"reason": …, "detail": …}}`.
            let decision = planner.plan(&stovsg_planner::PlanRequest {
                instruction: &command,
                issued_at,
                received_at: received_at.unwrap_or(issued_at),
                graph: &g,
                frames_png: &[],
            })?;
            match decision {
                stovsg_planner::Decision::Act(plan) => {
                    outln!("{}", serde_json::to_string_pretty(&plan)?)
                }
                stovsg_planner::Decision::Abstain(a) => outln!(
                    "{}",
                    serde_json::to_string_pretty(&serde_json::json!({ "abstain": a }))?
                ),
            }
        }
        Command::Graph {
            what:
                GraphCommand::Build {
                    frames,
                    out,
                    detector,
                },
        } => {
            let lvlm = match detector.as_str() {
                "gt" => None,
                "lvlm" => Some(stovsg_planner::LvlmConfig::from_env()?),
                other => bail!("--detector: unknown detector `{other}` (gt or lvlm)"),
            };
            let built = graph_cmd::build(&frames, &enc()?, lvlm.as_ref())?;
            std::fs::write(&out, serde_json::to_string(&built)?)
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
        }
        Command::Graph {
            what: GraphCommand::Eval { frames, json },
        } => {
            let e = graph_cmd::eval(&frames, &enc()?, None)?;
            if json {
                outln!("{}", serde_json::to_string(&e)?);
            } else {
                let r = &e.report;
                let acc = |a: &stovsg_perception::eval::Accuracy| match a.value {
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
                    frames.display(),
                    e.report.node_accuracy.reason.as_deref().unwrap_or("")
                );
            }
        }
        Command::Graph {
            what:
                GraphCommand::Query {
                    cmd:
                        CommandOpts {
                            graph,
                            command,
                            issued_at,
                        },
                },
        } => {
            let s = graph_cmd::query(&graph, &command, issued_at, &enc()?)?;
            outln!("{}", serde_json::to_string_pretty(&s)?);
        }
        Command::Robot {
            what: RobotCommand::Fk { joints, model },
        } => {
            let m = robot_cmd::load(&to_args(&model), &assets())?;
            let out = robot_cmd::fk(&m, &joints)?;
            if model.json {
                outln!("{}", serde_json::to_string(&out)?);
            } else {
                print_pose(&out.tool)?;
                outln!("links:");
                for l in &out.links {
                    print_pose(l)?;
                }
            }
        }
        Command::Robot {
            what: RobotCommand::Ik { pose, seed, model },
        } => {
            let m = robot_cmd::load(&to_args(&model), &assets())?;
            let seed = seed.unwrap_or_else(|| stovsg_robot::SkillConfig::default().home);
            let p: [f64; 7] = pose
                .as_slice()
                .try_into()
                .context("expected 7 values: x y z qx qy qz qw")?;
            let q = robot_cmd::ik(&m, p, &seed)?;
            if model.json {
                outln!(
                    "{}",
                    serde_json::json!({ "joints": q, "joint_names": m.joint_names() })
                );
            } else {
                outln!(
                    "{}",
                    q.iter()
                        .map(|v| format!("{v:.6}"))
                        .collect::<Vec<_>>()
                        .join(" ")
                );
            }
        }
    }
    Ok(())
}

/// The assets folder: `STOVSG_ASSETS`, or `assets/` under the working directory.
fn assets() -> PathBuf {
    std::env::var_os("STOVSG_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("assets"))
}

fn to_args(m: &ModelOpts) -> robot_cmd::ModelArgs {
    robot_cmd::ModelArgs {
        urdf: m.urdf.clone(),
        package_root: m.package_root.clone(),
        tool_link: m.tool_link.clone(),
    }
}

fn print_pose(p: &robot_cmd::PoseOut) -> Result<()> {
    outln!(
        "{:<14} position {:>10.6} {:>10.6} {:>10.6}  quaternion xyzw {:>9.6} {:>9.6} {:>9.6} {:>9.6}",
        p.link,
        p.position[0],
        p.position[1],
        p.position[2],
        p.quaternion_xyzw[0],
        p.quaternion_xyzw[1],
        p.quaternion_xyzw[2],
        p.quaternion_xyzw[3]
    );
    Ok(())
}
