//! The `stovsg` command line.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use stovsg_scenarios::{bench, render_cmd};

/// Latency-robust teleoperation testbed: simulated tabletop, RGB-D camera, ST-OVSG.
#[derive(Parser)]
#[command(name = "stovsg", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(Subcommand)]
enum Command {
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
}

#[derive(Subcommand)]
enum BenchCommand {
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

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match cli.command {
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
            println!(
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
                println!("{}", serde_json::to_string(&b)?);
            } else {
                println!(
                    "renderer on {} ({}, {}), scene `{}` with {} instances",
                    b.adapter.name, b.adapter.backend, b.adapter.device_type, b.scene, b.instances
                );
                println!("{:>10} {:>10} {:>12}", "size", "frames/s", "median ms");
                for r in &b.results {
                    println!(
                        "{:>10} {:>10.1} {:>12.2}",
                        format!("{}x{}", r.width, r.height),
                        r.fps,
                        r.median_ms
                    );
                }
            }
        }
    }
    Ok(())
}
