//! `bench episode`: closed-loop episodes on one thread — the real-time factor and where the
//! time goes.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use stovsg_core::median;

/// Closed-loop episodes on one thread: real-time factor and where the time goes.
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeBench {
    /// Scenario name.
    pub scenario: String,
    /// Episodes run.
    pub runs: usize,
    /// Episodes per minute on one core.
    pub episodes_per_minute_one_core: f64,
    /// Median real-time factor (simulated over wall time).
    pub real_time_factor_median: f64,
    /// Simulated seconds per episode.
    pub simulated_s_per_episode: f64,
    /// Wall seconds per episode.
    pub wall_s_per_episode: f64,
    /// Share of the wall time in physics, rendering, perception and planning.
    pub share: EpisodeShare,
    /// Wall seconds per part, summed over the runs, with the parts' own parts.
    pub profile: stovsg_episode::Profile,
}

/// Where an episode's wall time goes (shares of the total).
#[derive(Clone, Debug, Serialize)]
pub struct EpisodeShare {
    /// Physics steps.
    pub physics: f64,
    /// Rendering frames.
    pub rendering: f64,
    /// Perception (the ST-OVSG update).
    pub perception: f64,
    /// Planning.
    pub planning: f64,
}

/// Runs `runs` episodes of `scenario` (seeds from the scenario's, one after another) with the
/// latency-aware planner; `full_frames` draws every frame in full (no compositing).
pub fn episode_bench(
    scenario: &Path,
    runs: usize,
    encoders: &stovsg_perception::learned::Encoders,
    full_frames: bool,
) -> anyhow::Result<EpisodeBench> {
    use stovsg_episode::{EpisodeSpec, PlannerChoice, run_episode};
    let s = std::sync::Arc::new(stovsg_scenario::Scenario::load(scenario)?);
    let runs = runs.max(1);
    let mut total = stovsg_episode::Profile::default();
    let mut rtf = Vec::new();
    let t0 = Instant::now();
    for k in 0..runs {
        let o = run_episode(&EpisodeSpec {
            scenario: s.clone(),
            planner: PlannerChoice::Grounded,
            latency: None,
            seed: Some(s.file.scenario.seed + k as u64),
            index: k,
            record: None,
            encoders: encoders.clone(),
            detector: Default::default(),
            rerun: None,
            bag: None,
            full_frames,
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
    let share = |x: f64| x / total.total.max(1e-9);
    Ok(EpisodeBench {
        scenario: s.file.scenario.name.clone(),
        runs,
        episodes_per_minute_one_core: runs as f64 / wall * 60.0,
        real_time_factor_median: median(rtf),
        simulated_s_per_episode: total.sim_time / runs as f64,
        wall_s_per_episode: total.total / runs as f64,
        share: EpisodeShare {
            physics: share(total.physics),
            rendering: share(total.rendering),
            perception: share(total.perception),
            planning: share(total.planning),
        },
        profile: total,
    })
}
