//! `stovsg bench …`: the benchmarks behind BENCHMARKS.md.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Subcommand;
use indicatif::{ProgressBar, ProgressStyle};
use stovsg_scenarios::bench;

use super::Globals;
use super::common::{assets_root, or_builtin};

/// The benchmarks.
#[derive(Subcommand)]
pub enum Command {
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
    /// The xArm soak: our driver and (given a Python with xarm-python-sdk) UFACTORY's SDK take
    /// turns to connect, move and disconnect against one emulator; this process's memory,
    /// threads and file descriptors are printed as it goes.
    Soak {
        /// How long to loop (s).
        #[arg(long, default_value_t = 300.0)]
        seconds: f64,
        /// A Python with xarm-python-sdk (e.g. `.venv/bin/python`); without it, the driver alone.
        #[arg(long)]
        python: Option<PathBuf>,
        /// The SDK client script.
        #[arg(long, default_value = "scripts/xarm_soak_client.py")]
        sdk_client: PathBuf,
        /// Emulator time scale.
        #[arg(long, default_value_t = 4.0)]
        time_scale: f64,
        /// Exit non-zero unless flat: threads and descriptors back at the baseline, resident
        /// memory within `--rss-slack` MiB over the second half, no cycle failed.
        #[arg(long)]
        assert: bool,
        /// Resident-memory growth allowed over the second half with `--assert` (MiB).
        #[arg(long, default_value_t = 4.0)]
        rss_slack: f64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Text encoders: open-vocabulary query ranks over the object library and time per label;
    /// image encoders: time per mask.
    Encoders {
        /// Scene rendered for the image-encoder timing (default: the built-in tabletop).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Closed-loop episodes: real-time factor and where the time goes, on one thread.
    Episode {
        /// Scenario file (default: the built-in occlusion-after-command scenario).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Episodes to run (one after another, on one core).
        #[arg(long, default_value_t = 5)]
        runs: usize,
        /// Also print where the time goes inside rendering and perception (per frame).
        #[arg(long)]
        profile: bool,
        /// Draw every frame in full instead of over the cached static background (the baseline
        /// of the compositing; the frames are the same).
        #[arg(long)]
        full_frames: bool,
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
        /// The table: `sparse` (distractors 0.2 m away) or `dense` (up to 6 within 3-10 cm of
        /// the target and the destination, a tall one on the way).
        #[arg(long, value_enum, default_value = "sparse")]
        clutter: ClutterArg,
        /// The scene model the executor checks its moves against: `none`, or `truth` (every
        /// object's box from the simulator).
        #[arg(long, value_enum, default_value = "none")]
        scene_model: SceneModelArg,
        /// Print one JSON object instead of a summary.
        #[arg(long)]
        json: bool,
    },
    /// Physics steps per second of the standard scene with the arm moving.
    Physics {
        /// Scene file (TOML) with a [robot] (default: the built-in tabletop).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Steps timed.
        #[arg(long, default_value_t = 5000)]
        steps: u32,
        /// Which runs to take: sleeping `on`, `off`, or `both` (one alone, e.g. to profile it).
        #[arg(long, value_enum, default_value = "both")]
        sleeping: SleepingArg,
        /// Substeps for the arm while none of its links is near anything (default: the scene's
        /// `free_chain_iterations`); e.g. the scene's `solver_iterations` to time every step
        /// on the full count.
        #[arg(long)]
        free_chain_iterations: Option<usize>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Perception speed: graph update for 50 objects, lifting a frame, a 100×100 assignment.
    Graph {
        /// Scene file for the lifting benchmark (default: the built-in tabletop).
        #[arg(long)]
        scene: Option<PathBuf>,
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
    /// Renderer throughput at 640×480, 848×480 and 1280×720, every frame drawn whole (no
    /// compositing) and all three images read back.
    Render {
        /// Scene file (TOML; default: the built-in tabletop).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Timed frames per size.
        #[arg(long, default_value_t = 300)]
        frames: u32,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
    },
}

const TABLETOP: &str = "scenes/tabletop.toml";

/// `bench pick --clutter`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum ClutterArg {
    /// Distractors at least 0.2 m from the target and the destination.
    Sparse,
    /// Distractors 3-10 cm from them, and a tall one between.
    Dense,
}

/// `bench physics --sleeping`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum SleepingArg {
    /// Sleeping on, then off.
    Both,
    /// Only with Rapier's sleeping on.
    On,
    /// Only with sleeping off for every body.
    Off,
}

/// `bench pick --scene-model`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum SceneModelArg {
    /// Moves are not checked.
    None,
    /// Every object's box from the simulator's truth.
    Truth,
}

/// Runs a benchmark and prints its figures.
pub fn run(c: Command, g: &Globals) -> Result<()> {
    match c {
        Command::Render {
            scene,
            frames,
            json,
        } => render(or_builtin(scene, TABLETOP)?, frames, json),
        Command::Episode {
            scenario,
            runs,
            profile,
            full_frames,
            json,
        } => {
            let path = or_builtin(scenario, "scenarios/occlusion_after_command.toml")?;
            let b = bench::episode_bench(&path, runs, &g.encoders()?, full_frames)?;
            if json {
                outln!("{}", serde_json::to_string(&b)?);
                return Ok(());
            }
            outln!(
                "{}: {} episodes of {:.1} s simulated, {:.2} s wall each (one core)",
                b.scenario,
                b.runs,
                b.simulated_s_per_episode,
                b.wall_s_per_episode
            );
            outln!(
                "  real-time factor (median) {:.1}, {:.1} episodes per minute",
                b.real_time_factor_median,
                b.episodes_per_minute_one_core
            );
            outln!(
                "  time: physics {:.0} %, rendering {:.0} %, perception {:.0} %, planning {:.1} %",
                100.0 * b.share.physics,
                100.0 * b.share.rendering,
                100.0 * b.share.perception,
                100.0 * b.share.planning
            );
            if profile {
                print_profile(&b.profile, b.runs)?;
            }
            Ok(())
        }
        Command::Pick {
            trials,
            seed,
            clutter,
            scene_model,
            json,
        } => {
            use stovsg_robot_sim::pick_bench::{Clutter, PickOptions};
            let options = PickOptions {
                clutter: match clutter {
                    ClutterArg::Sparse => Clutter::Sparse,
                    ClutterArg::Dense => Clutter::Dense,
                },
                scene_model: matches!(scene_model, SceneModelArg::Truth),
            };
            pick(trials, seed, options, json)
        }
        Command::Physics {
            scene,
            steps,
            sleeping,
            free_chain_iterations,
            json,
        } => {
            let runs = match sleeping {
                SleepingArg::Both => bench::SleepRuns::Both,
                SleepingArg::On => bench::SleepRuns::On,
                SleepingArg::Off => bench::SleepRuns::Off,
            };
            let b = bench::physics_bench(
                &or_builtin(scene, TABLETOP)?,
                steps.max(1),
                runs,
                free_chain_iterations,
            )?;
            if json {
                outln!("{}", serde_json::to_string(&b)?);
            } else {
                outln!(
                    "physics: scene `{}`, {} bodies, dt {:.5} s, {} steps with the arm moving, {} substeps in contact, {} for the arm near nothing",
                    b.scene,
                    b.bodies,
                    b.timestep,
                    b.steps,
                    b.solver_iterations,
                    b.free_chain_iterations
                );
                for (name, run) in [("sleeping on", &b.sleeping), ("sleeping off", &b.no_sleep)] {
                    if let Some(r) = run {
                        let a = &r.awake_at_end;
                        outln!(
                            "  {name}: {:.0} steps/s; the arm on its free substeps in {} of {} steps; its links' clearance measured {} times; awake at the end: {} of {} dynamic bodies ({} of them the arm's links), {} touching contact pairs with a body awake",
                            r.steps_per_s,
                            r.free_chain_steps,
                            b.steps,
                            r.clearance_measurements,
                            a.awake_bodies,
                            a.dynamic_bodies,
                            a.awake_arm_links,
                            a.awake_contact_pairs
                        );
                    }
                }
            }
            Ok(())
        }
        Command::Xarm {
            trials,
            time_scale,
            json,
        } => xarm(trials, time_scale, json),
        Command::Soak {
            seconds,
            python,
            sdk_client,
            time_scale,
            assert,
            rss_slack,
            json,
        } => {
            let cfg = stovsg_scenarios::soak::SoakConfig {
                seconds,
                python,
                sdk_client,
                time_scale,
            };
            soak(&cfg, assert.then_some(rss_slack), json)
        }
        Command::Encoders { scene, json } => encoders(or_builtin(scene, TABLETOP)?, json, g),
        Command::Graph { scene, json } => {
            let b = bench::graph_bench(&or_builtin(scene, TABLETOP)?)?;
            if json {
                outln!("{}", serde_json::to_string(&b)?);
            } else {
                outln!(
                    "graph update ({} objects): {:.3} ms; lifting a 640x480 frame ({} masks): {:.3} ms ({:.3} ms without the depth filter); 100x100 assignment: {:.0} µs",
                    b.objects,
                    b.update_ms,
                    b.lifted_masks,
                    b.lift_frame_ms,
                    b.lift_frame_unfiltered_ms,
                    b.assignment_100_us
                );
            }
            Ok(())
        }
        Command::Ik { poses, seed, json } => {
            let b = bench::ik_bench(&assets_root()?, poses.max(1), seed)?;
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
            Ok(())
        }
    }
}

fn render(scene: PathBuf, frames: u32, json: bool) -> Result<()> {
    if frames == 0 {
        bail!("--frames must be at least 1");
    }
    let b = bench::render_bench(&scene, frames)?;
    if json {
        outln!("{}", serde_json::to_string(&b)?);
        return Ok(());
    }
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
    Ok(())
}

fn pick(
    trials: usize,
    seed: u64,
    options: stovsg_robot_sim::pick_bench::PickOptions,
    json: bool,
) -> Result<()> {
    if trials == 0 {
        bail!("--trials must be at least 1");
    }
    let bar = ProgressBar::new(trials as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} trials {elapsed}")
            .context("progress bar template")?,
    );
    let r =
        stovsg_robot_sim::pick_bench::run_options(&assets_root()?, trials, seed, options, |n| {
            bar.set_position(n as u64)
        })?;
    bar.finish_and_clear();
    if json {
        outln!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    outln!(
        "pick-and-place: {}/{} succeeded ({:.1} %), largest slip in transport {:.1} mm, {:.1} other objects on the table per trial",
        r.successes,
        r.trials,
        100.0 * r.success_rate,
        1e3 * r.max_slip,
        r.mean_distractors
    );
    for (cause, n) in &r.failures {
        outln!("  {n:>4} × {cause}");
    }
    if options.scene_model {
        outln!(
            "scene model checks: {} trials abstained before a move that would collide; {} that acted disturbed another object > 1 cm; one move's check {:.2} ms median, {:.2} ms 95th percentile",
            r.abstentions,
            r.collateral,
            1e3 * r.check_time_median,
            1e3 * r.check_time_p95
        );
        let avoided: Vec<String> = r
            .avoided
            .iter()
            .map(|(skill, n)| format!("{skill} in {n}"))
            .collect();
        outln!(
            "collisions avoided by another way (trials): {}",
            if avoided.is_empty() {
                "none".to_string()
            } else {
                avoided.join(", ")
            }
        );
        outln!(
            "planning time per skill and trial (checks and searches), median / 95th percentile:"
        );
        for (skill, p) in &r.planning {
            outln!(
                "  {skill:<10} {:>7.2} ms / {:>7.2} ms ({} trials)",
                1e3 * p.median,
                1e3 * p.p95,
                p.count
            );
        }
    } else {
        outln!(
            "{} trials that acted disturbed another object > 1 cm",
            r.collateral
        );
    }
    let pct = |t: &stovsg_robot_sim::pick_bench::Tally| {
        format!(
            "{}/{} ({:.1} %)",
            t.successes,
            t.trials,
            100.0 * t.successes as f64 / t.trials.max(1) as f64
        )
    };
    outln!(
        "by grasp width (wide-ish: {:.0} mm or more across the narrower side, of the 85 mm stroke):",
        1e3 * stovsg_robot_sim::pick_bench::WIDE_FROM
    );
    for (w, t) in &r.by_width {
        outln!("  {w:<10} {}", pct(t));
    }
    outln!("by object:");
    for (o, t) in &r.by_object {
        outln!("  {o:<14} {}", pct(t));
    }
    Ok(())
}

fn xarm(trials: usize, time_scale: f64, json: bool) -> Result<()> {
    let b = bench::xarm_bench(&assets_root()?, trials.max(1), time_scale)?;
    if json {
        outln!("{}", serde_json::to_string(&b)?);
        return Ok(());
    }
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
    Ok(())
}

/// The episode profile as a table: seconds per episode, milliseconds per frame.
fn print_profile(p: &stovsg_scenarios::metrics::Profile, runs: usize) -> Result<()> {
    let st = &p.stages;
    let frames = st.frames.max(1) as f64;
    let runs = runs.max(1) as f64;
    let stages = st.detector + st.lifting + st.features + st.association + st.relations;
    outln!("| part | s per episode | ms per perceived frame | share |");
    outln!("|---|---|---|---|");
    for (name, v) in [
        ("physics", p.physics),
        ("rendering", p.rendering),
        ("  renderer (colour, depth, ids, read back)", p.render),
        ("  sensor model", p.noise),
        (
            "  the rest (frame bookkeeping)",
            p.rendering - p.render - p.noise,
        ),
        ("perception", p.perception),
        ("  detector", st.detector),
        ("  lifting", st.lifting),
        ("  features", st.features),
        ("  association", st.association),
        ("  relations", st.relations),
        ("  graph evaluation and the rest", p.perception - stages),
        ("planning", p.planning),
        ("total", p.total),
    ] {
        outln!(
            "| {name} | {:.3} | {:.2} | {:.1} % |",
            v / runs,
            1e3 * v / frames,
            100.0 * v / p.total.max(1e-9)
        );
    }
    outln!(
        "({} perceived frames per episode)",
        (st.frames as f64 / runs).round()
    );
    let f = &p.frames;
    outln!(
        "(rendered frames per episode: {:.0} drawn whole, {:.0} redrawing the static background, {:.0} over it, reading back {:.1} % of the image on average)",
        f.full as f64 / runs,
        f.rebuilt as f64 / runs,
        f.reused as f64 / runs,
        100.0 * f.reused_pixels as f64 / f.reused_image_pixels.max(1) as f64
    );
    Ok(())
}

fn soak(cfg: &stovsg_scenarios::soak::SoakConfig, slack: Option<f64>, json: bool) -> Result<()> {
    let bar = ProgressBar::new((cfg.seconds * 10.0) as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {elapsed}/{duration} {msg}")
            .expect("a valid template"),
    );
    let r = stovsg_scenarios::soak::run(&assets_root()?, cfg, |s| {
        bar.set_position((s.t * 10.0) as u64);
        bar.set_message(format!(
            "{} cycles, {:.1} MiB, {} threads, {} fds",
            s.cycles, s.rss_mib, s.threads, s.fds
        ));
    })?;
    bar.finish_and_clear();
    if json {
        outln!("{}", serde_json::to_string(&r)?);
    } else {
        outln!(
            "xArm soak, {:.0} s: {} driver and {} SDK cycles (connect, move there and back, disconnect), {} failed",
            r.seconds,
            r.driver_cycles,
            r.sdk_cycles,
            r.failures.len()
        );
        outln!("| sample | t (s) | cycles | resident (MiB) | threads | fds |");
        outln!("|---|---|---|---|---|---|");
        for (name, s) in [("first", r.first), ("middle", r.middle), ("last", r.last)] {
            outln!(
                "| {name} | {:.0} | {} | {:.1} | {} | {} |",
                s.t,
                s.cycles,
                s.rss_mib,
                s.threads,
                s.fds
            );
        }
        outln!(
            "peak: {:.1} MiB, {} threads",
            r.peak_rss_mib,
            r.peak_threads
        );
        for f in &r.failures {
            outln!("failed: {f}");
        }
    }
    if let Some(slack) = slack
        && let Some(why) = r.not_flat(slack)
    {
        bail!("the soak is not flat: {why}");
    }
    Ok(())
}

fn encoders(scene: PathBuf, json: bool, g: &Globals) -> Result<()> {
    use stovsg_perception::features::{ColourHistogram, LexicalEncoder};
    use stovsg_perception::learned::{SentenceEncoder, models_dir};
    use stovsg_scenarios::encoder_bench as eb;
    let library = assets_root()?.join("objects/everyday.toml");
    let labels = eb::library_labels(&library)?;
    let lexical = LexicalEncoder::default();
    let mut text = vec![eb::text_report(&lexical, &labels)?];
    let mut classes = vec![eb::class_calibration(&lexical, &library)?];
    match SentenceEncoder::load(&models_dir().join("all-MiniLM-L6-v2")) {
        Ok(m) => {
            text.push(eb::text_report(&m, &labels)?);
            classes.push(eb::class_calibration(&m, &library)?);
        }
        Err(e) => tracing::warn!("MiniLM not benchmarked: {e}"),
    }
    let mut visual = vec![eb::visual_report(&ColourHistogram::default(), &scene)?];
    if g.clip.is_some() {
        visual.push(eb::visual_report(g.encoders()?.visual.as_ref(), &scene)?);
    }
    if json {
        outln!(
            "{}",
            serde_json::json!({"text": text, "classes": classes, "visual": visual})
        );
        return Ok(());
    }
    for c in &classes {
        outln!(
            "{}: class matching at floor {:.2}, margin {:.2}: {} of {} absent referents matched another label (highest similarity {:.2}); {} of {} paraphrases missed (lowest similarity to their label {:.2})",
            c.encoder,
            c.floor,
            c.margin,
            c.false_matches,
            c.absent.len(),
            c.absent_max,
            c.misses,
            c.paraphrases.len(),
            c.paraphrase_min
        );
        for (q, best, s, d) in c.absent.iter().filter(|a| a.2 >= c.floor - 0.1) {
            outln!("  absent {q:?}: closest `{best}` {s:.2} -> {d}");
        }
        for (q, want, best, s, d) in &c.paraphrases {
            outln!("  {q:?} ({want}): {s:.2}, best `{best}` -> {d}");
        }
    }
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
            let top: Vec<String> = q.top.iter().map(|(l, s)| format!("{l} {s:.2}")).collect();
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
    Ok(())
}
