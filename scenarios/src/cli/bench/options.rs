//! The options of `stovsg bench`, one subcommand per benchmark.

use std::path::PathBuf;

use clap::Subcommand;

use crate::cli::common::SceneModelArg;

/// The benchmarks.
#[derive(Subcommand)]
pub(crate) enum Command {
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
        /// The scene model the executor checks its moves against: `truth` (every object's box
        /// from the simulator; the default, as episodes check theirs against the perceived
        /// scene), or `none` (the moves unchecked).
        #[arg(long, default_value = "truth", value_parser = SceneModelArg::parser(&["none", "truth"]))]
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

pub(super) const TABLETOP: &str = "scenes/tabletop.toml";

/// `bench pick --clutter`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum ClutterArg {
    /// Distractors at least 0.2 m from the target and the destination.
    Sparse,
    /// Distractors 3-10 cm from them, and a tall one between.
    Dense,
}

/// `bench physics --sleeping`.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub(crate) enum SleepingArg {
    /// Sleeping on, then off.
    Both,
    /// Only with Rapier's sleeping on.
    On,
    /// Only with sleeping off for every body.
    Off,
}
