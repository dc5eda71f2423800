//! Sharding a sweep (`--shard i/n`: every n-th episode from the i-th) and what a sweep's folder
//! says about itself (`sweep.json`), with the fingerprint that tells shards of one sweep apart
//! from another's.

use serde::{Deserialize, Serialize};
use stovsg_episode::EpisodeSpec;

use crate::SweepError;
use crate::suite::Gate;

/// One shard of a sweep: episodes with `index % count == index_of_shard`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This shard (0-based).
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// The whole sweep.
    pub fn all() -> Shard {
        Shard { index: 0, count: 1 }
    }
}

/// What a sweep folder says about itself (`sweep.json`), so shards can be merged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepInfo {
    /// Suite name.
    pub suite: String,
    /// Episodes in the whole suite.
    pub total_episodes: usize,
    /// This folder's shard.
    pub shard: Shard,
    /// The gate.
    pub gate: Option<Gate>,
    /// A hash of every episode's key, seed and latency: folders with different ones are not
    /// shards (or parts) of one sweep.
    #[serde(default)]
    pub fingerprint: String,
    /// The command line that ran the sweep (after the program name), for `--resume`.
    #[serde(default)]
    pub command: Vec<String>,
}

/// The fingerprint of a suite's episodes (see [`SweepInfo::fingerprint`]).
pub fn fingerprint(episodes: &[EpisodeSpec]) -> String {
    let mut h = crc32fast::Hasher::new();
    for e in episodes {
        h.update(
            format!(
                "{}|{:?}|{:?}\n",
                crate::journal::episode_key(e),
                e.seed,
                e.latency
            )
            .as_bytes(),
        );
    }
    format!("{}-{:08x}", episodes.len(), h.finalize())
}

impl std::str::FromStr for Shard {
    type Err = SweepError;

    /// Parses `i/n` (0 ≤ i < n).
    fn from_str(s: &str) -> Result<Shard, SweepError> {
        let bad = |message: String| SweepError::Shard {
            shard: s.to_string(),
            message,
        };
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected i/n, e.g. 0/4".into()))?;
        let number = |x: &str| {
            x.trim()
                .parse::<usize>()
                .map_err(|_| bad(format!("`{x}` is not a number")))
        };
        let (index, count) = (number(i)?, number(n)?);
        if count == 0 || index >= count {
            return Err(bad("need 0 ≤ i < n".into()));
        }
        Ok(Shard { index, count })
    }
}
