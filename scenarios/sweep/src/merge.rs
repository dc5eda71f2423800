//! Merging the output folders of a sharded sweep: the same sweep (fingerprint, suite, size), each
//! episode once (or the same in every shard that has it).

use std::collections::BTreeMap;
use std::path::PathBuf;

use stovsg_episode::EpisodeRecord;

use crate::SweepError;
use crate::{Shard, SweepInfo};

/// Reads shard folders and returns their info (shared) and all records.
pub fn read_shards(dirs: &[PathBuf]) -> Result<(SweepInfo, Vec<EpisodeRecord>), SweepError> {
    let mut info: Option<SweepInfo> = None;
    let mut records: BTreeMap<usize, EpisodeRecord> = BTreeMap::new();
    for d in dirs {
        let f = d.join("sweep.json");
        let text = std::fs::read_to_string(&f).map_err(|e| SweepError::File {
            file: f.clone(),
            message: e.to_string(),
        })?;
        let i: SweepInfo = serde_json::from_str(&text).map_err(|e| SweepError::File {
            file: f.clone(),
            message: e.to_string(),
        })?;
        if let Some(first) = &info
            && !first.fingerprint.is_empty()
            && !i.fingerprint.is_empty()
            && first.fingerprint != i.fingerprint
        {
            return Err(SweepError::Mismatch(format!(
                "{} is a shard of another sweep of `{}`: its episodes (scenarios, planners, \
                 seeds, latencies) differ, fingerprint {} against {}",
                d.display(),
                i.suite,
                i.fingerprint,
                first.fingerprint
            )));
        }
        if let Some(first) = &info
            && (first.suite != i.suite || first.total_episodes != i.total_episodes)
        {
            return Err(SweepError::Mismatch(format!(
                "{} is a shard of `{}` ({} episodes), not of `{}` ({} episodes)",
                d.display(),
                i.suite,
                i.total_episodes,
                first.suite,
                first.total_episodes
            )));
        }
        info.get_or_insert(i);
        let f = d.join("episodes.jsonl");
        let text = std::fs::read_to_string(&f).map_err(|e| SweepError::File {
            file: f.clone(),
            message: e.to_string(),
        })?;
        for (k, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let r: EpisodeRecord = serde_json::from_str(line).map_err(|e| SweepError::File {
                file: f.clone(),
                message: format!("line {}: {e}", k + 1),
            })?;
            if let Some(old) = records.get(&r.index)
                && old != &r
            {
                return Err(SweepError::Mismatch(format!(
                    "episode {} differs between shards ({}: line {})",
                    r.index,
                    f.display(),
                    k + 1
                )));
            }
            records.insert(r.index, r);
        }
    }
    let mut info = info.ok_or_else(|| SweepError::Mismatch("no folders to merge".into()))?;
    info.shard = Shard::all();
    Ok((info, records.into_values().collect()))
}
