//! `stovsg render`: a scene's RGB-D frames (colour, z16 depth, instance ids) into a folder.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};
use stovsg_formats::render_scene::{RenderJob, run as render};

use super::common::or_builtin;

/// On or off.
#[derive(Clone, Copy, ValueEnum)]
enum OnOff {
    On,
    Off,
}

/// Options of `render`.
#[derive(clap::Args)]
pub(crate) struct Args {
    /// Scene file (TOML; default: the built-in tabletop).
    #[arg(long)]
    scene: Option<PathBuf>,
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
    /// Also write the frames, camera info, TF and ground truth as a ROS 2 bag (MCAP) here.
    #[arg(long)]
    bag: Option<PathBuf>,
}

/// Renders the frames.
pub(super) fn run(a: Args) -> Result<()> {
    if a.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let job = RenderJob {
        scene: or_builtin(a.scene, "scenes/tabletop.toml")?,
        out: a.out.clone(),
        frames: a.frames,
        size: a.width.zip(a.height),
        noise: matches!(a.noise, OnOff::On),
        seed: a.seed,
        bag: a.bag.clone(),
    };
    let bar = ProgressBar::new(a.frames).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames {elapsed}")
            .context("progress bar template")?,
    );
    let manifest = render(&job, |done, _| bar.set_position(done))?;
    bar.finish_and_clear();
    outln!(
        "wrote {} frames ({}x{}) to {}",
        manifest.frames.len(),
        manifest.intrinsics.width,
        manifest.intrinsics.height,
        a.out.display()
    );
    if let Some(b) = &a.bag {
        outln!("wrote the ROS 2 bag {}", b.display());
    }
    Ok(())
}
