//! The sweep's journal: `episodes.jsonl` grows by one flushed line per finished episode, so a sweep
//! killed part-way (a CI time-out, a pre-empted job) loses only the episodes that were running, and
//! `stovsg sweep --resume OUT` runs the rest.
//!
//! Each line is one [`EpisodeRecord`]; its key is the episode's index in the suite, checked on
//! resume against the suite's scenario and planner at that index ([`episode_key`]). A last line
//! cut short by the kill is dropped (and its episode run again); a damaged line anywhere else is
//! an error naming it.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use stovsg_episode::{EpisodeRecord, EpisodeSpec};

use crate::SweepError;

/// The key of an episode: index, scenario and planner (what a record must match to stand for it).
pub fn episode_key(spec: &EpisodeSpec) -> String {
    format!(
        "{}/{}/{}",
        spec.index,
        spec.scenario.file.scenario.name,
        spec.planner.name()
    )
}

/// The key a record stands for.
pub fn record_key(r: &EpisodeRecord) -> String {
    format!("{}/{}/{}", r.index, r.config.scenario, r.config.planner)
}

/// An `episodes.jsonl` being appended to.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: Mutex<std::fs::File>,
}

impl Journal {
    /// Starts an empty journal at `path`.
    pub fn create(path: &Path) -> Result<Self, SweepError> {
        let io = |source| SweepError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::create(path).map_err(io)?;
        Ok(Self {
            path: path.to_path_buf(),
            file: Mutex::new(file),
        })
    }

    /// Opens the journal at `path` to go on: returns the records already there (checked against
    /// `episodes`, the suite's specs by index) and drops a last line cut short.
    pub fn resume(
        path: &Path,
        episodes: &[EpisodeSpec],
    ) -> Result<(Self, Vec<EpisodeRecord>), SweepError> {
        let io = |source| SweepError::Io {
            path: path.to_path_buf(),
            source,
        };
        let bytes = std::fs::read(path).map_err(io)?;
        let mut records = Vec::new();
        let mut good = 0;
        let mut at = 0;
        let mut line = 0;
        while at < bytes.len() {
            line += 1;
            let end = bytes[at..].iter().position(|b| *b == b'\n').map(|k| at + k);
            let text = &bytes[at..end.unwrap_or(bytes.len())];
            // A line that is not UTF-8 fails to parse as JSON too (serde_json checks it).
            let parsed = serde_json::from_slice::<EpisodeRecord>(text);
            match (parsed, end) {
                (Ok(r), Some(end)) => {
                    let want = episodes.get(r.index).map(episode_key);
                    if want.as_deref() != Some(record_key(&r).as_str()) {
                        return Err(SweepError::Line {
                            file: path.to_path_buf(),
                            line,
                            message: format!(
                                "episode {} is not this suite's ({} here, {} in the suite); \
                                 resume with the sweep's own arguments",
                                r.index,
                                record_key(&r),
                                want.as_deref().unwrap_or("no such episode")
                            ),
                        });
                    }
                    records.push(r);
                    at = end + 1;
                    good = at;
                }
                // The last line, without its newline: the kill cut it. Its episode runs again.
                (_, None) => break,
                (Err(e), Some(_)) => {
                    return Err(SweepError::Line {
                        file: path.to_path_buf(),
                        line,
                        message: format!("not an episode record: {e}"),
                    });
                }
            }
        }
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io)?;
        file.set_len(good as u64).map_err(io)?;
        let mut file = file;
        std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0)).map_err(io)?;
        Ok((
            Self {
                path: path.to_path_buf(),
                file: Mutex::new(file),
            },
            records,
        ))
    }

    /// Appends one record as a line, written and flushed to the OS in one call.
    pub fn append(&self, r: &EpisodeRecord) -> Result<(), SweepError> {
        let mut line = serde_json::to_vec(r).map_err(|e| SweepError::Io {
            path: self.path.clone(),
            source: std::io::Error::other(e),
        })?;
        line.push(b'\n');
        let mut f = self.file.lock().unwrap_or_else(|p| p.into_inner());
        f.write_all(&line)
            .and_then(|()| f.flush())
            .map_err(|source| SweepError::Io {
                path: self.path.clone(),
                source,
            })
    }
}
