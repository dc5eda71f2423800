//! Running a shard of a suite's episodes in parallel (rayon), one thread per job.

use rayon::prelude::*;
use stovsg_episode::{EpisodeOutcome, EpisodeRecord, Profile, run_episode};

use crate::Shard;
use crate::suite::Suite;

/// Runs the shard's episodes of `suite` on `jobs` threads, calling `progress` after each.
pub fn run(
    suite: &Suite,
    shard: Shard,
    jobs: usize,
    progress: &(dyn Fn(&EpisodeOutcome) + Sync),
) -> Result<(Vec<EpisodeRecord>, Profile), crate::SweepError> {
    run_except(suite, shard, jobs, &Default::default(), progress)
}

/// [`run`], leaving out the episodes whose index is in `done` (already recorded).
pub fn run_except(
    suite: &Suite,
    shard: Shard,
    jobs: usize,
    done: &std::collections::HashSet<usize>,
    progress: &(dyn Fn(&EpisodeOutcome) + Sync),
) -> Result<(Vec<EpisodeRecord>, Profile), crate::SweepError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.max(1))
        .build()?;
    let mine: Vec<_> = suite
        .episodes
        .iter()
        .filter(|e| e.index % shard.count == shard.index && !done.contains(&e.index))
        .collect();
    let outcomes: Vec<EpisodeOutcome> = pool.install(|| {
        mine.par_iter()
            .map(|e| {
                let o = run_episode(e);
                progress(&o);
                o
            })
            .collect()
    });
    // Each worker's renderer goes now, not in a thread-local destructor racing the process's exit.
    pool.broadcast(|_| stovsg_episode::release_renderer());
    let mut total = Profile::default();
    for o in &outcomes {
        total.add(&o.profile);
    }
    Ok((outcomes.into_iter().map(|o| o.record).collect(), total))
}
