//! `bench episode`: the real-time factor and where an episode's time goes.

use std::path::Path;

use anyhow::Result;

use crate::cli::Globals;

/// Runs `runs` episodes of `path` on one core and prints the figures (and the profile).
pub(super) fn episode(
    path: &Path,
    runs: usize,
    profile: bool,
    full_frames: bool,
    json: bool,
    g: &Globals,
) -> Result<()> {
    let b = stovsg_bench::episode_bench(path, runs, &g.encoders()?, full_frames)?;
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

/// The episode profile as a table: seconds per episode, milliseconds per frame.
fn print_profile(p: &stovsg_episode::Profile, runs: usize) -> Result<()> {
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
