//! The latency link between the remote robot and the local operator: each direction (downlink:
//! camera frames to the operator; uplink: commands to the robot) delays every message by a
//! latency drawn from a model. Every draw comes from a ChaCha8 generator seeded explicitly and
//! keyed by the message index, so a message's delay does not depend on what was sent before it —
//! except for the bursty model, whose good/bad state is a Markov chain over messages.

use std::path::Path;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::LatencyError;

/// How one direction of the link delays messages (seconds).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum LatencyModel {
    /// The same delay for every message.
    Fixed {
        /// Delay (s).
        latency: f64,
    },
    /// A base delay plus uniform jitter in [0, jitter].
    Uniform {
        /// Base delay (s).
        latency: f64,
        /// Largest extra delay (s).
        jitter: f64,
    },
    /// Gilbert–Elliott: a two-state Markov chain over messages, good (delay `good`) and bad
    /// (delay `bad`), switching good→bad with probability `p_gb` and bad→good with `p_bg` per
    /// message, plus uniform jitter.
    GilbertElliott {
        /// Delay in the good state (s).
        good: f64,
        /// Delay in the bad state (s).
        bad: f64,
        /// Good→bad switch probability per message.
        p_gb: f64,
        /// Bad→good switch probability per message.
        p_bg: f64,
        /// Extra uniform jitter (s).
        #[serde(default)]
        jitter: f64,
    },
    /// Delays read from a trace (one per message, cycled).
    Trace {
        /// The delays (s).
        delays: Vec<f64>,
    },
    /// A trace in a text file (one delay in seconds per line, `#` comments), relative to the file
    /// that names it; [`LatencyModel::resolve`] reads it into a `Trace`.
    TraceFile {
        /// The file.
        file: std::path::PathBuf,
    },
}

fn check(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), LatencyError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(LatencyError::Invalid {
            field: field.into(),
            message: format!("{v} must be in [{lo}, {hi}]"),
        })
    }
}

impl LatencyModel {
    /// Checks the parameters (delays 0–60 s, probabilities in [0, 1], a non-empty trace).
    pub fn validate(&self) -> Result<(), LatencyError> {
        match self {
            LatencyModel::Fixed { latency } => check("latency", *latency, 0.0, 60.0),
            LatencyModel::Uniform { latency, jitter } => {
                check("latency", *latency, 0.0, 60.0)?;
                check("jitter", *jitter, 0.0, 60.0)
            }
            LatencyModel::GilbertElliott {
                good,
                bad,
                p_gb,
                p_bg,
                jitter,
            } => {
                check("good", *good, 0.0, 60.0)?;
                check("bad", *bad, 0.0, 60.0)?;
                check("p_gb", *p_gb, 0.0, 1.0)?;
                check("p_bg", *p_bg, 0.0, 1.0)?;
                check("jitter", *jitter, 0.0, 60.0)
            }
            LatencyModel::TraceFile { file } => Err(LatencyError::Invalid {
                field: "file".into(),
                message: format!("trace file {} was not read", file.display()),
            }),
            LatencyModel::Trace { delays } => {
                if delays.is_empty() {
                    return Err(LatencyError::Invalid {
                        field: "delays".into(),
                        message: "the trace is empty".into(),
                    });
                }
                for (k, d) in delays.iter().enumerate() {
                    check(&format!("delays[{k}]"), *d, 0.0, 60.0)?;
                }
                Ok(())
            }
        }
    }

    /// The model with any trace file read (paths relative to `base`).
    pub fn resolve(&self, base: &Path) -> Result<Self, LatencyError> {
        match self {
            LatencyModel::TraceFile { file } => Self::from_trace_file(&base.join(file)),
            m => Ok(m.clone()),
        }
    }

    /// The smallest delay the model can give (s): the scenarios anchor their events to it.
    pub fn min_delay(&self) -> f64 {
        match self {
            LatencyModel::Fixed { latency } | LatencyModel::Uniform { latency, .. } => *latency,
            LatencyModel::GilbertElliott { good, bad, .. } => good.min(*bad),
            LatencyModel::Trace { delays } => delays.iter().copied().fold(f64::INFINITY, f64::min),
            LatencyModel::TraceFile { .. } => 0.0,
        }
    }

    /// The mean delay (s), for reports: the stationary mix for Gilbert–Elliott.
    pub fn mean_delay(&self) -> f64 {
        match self {
            LatencyModel::Fixed { latency } => *latency,
            LatencyModel::Uniform { latency, jitter } => latency + jitter / 2.0,
            LatencyModel::GilbertElliott {
                good,
                bad,
                p_gb,
                p_bg,
                jitter,
            } => {
                let bad_share = if p_gb + p_bg > 0.0 {
                    p_gb / (p_gb + p_bg)
                } else {
                    0.0
                };
                good * (1.0 - bad_share) + bad * bad_share + jitter / 2.0
            }
            LatencyModel::Trace { delays } => {
                delays.iter().sum::<f64>() / delays.len().max(1) as f64
            }
            LatencyModel::TraceFile { .. } => 0.0,
        }
    }

    /// A trace model from a text file: one delay in seconds per line; `#` starts a comment.
    pub fn from_trace_file(path: &Path) -> Result<Self, LatencyError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| LatencyError::Trace {
            file: file.clone(),
            line: 0,
            message: e.to_string(),
        })?;
        let mut delays = Vec::new();
        for (k, line) in text.lines().enumerate() {
            let s = line.split('#').next().unwrap_or("").trim();
            if s.is_empty() {
                continue;
            }
            let d: f64 = s.parse().map_err(|_| LatencyError::Trace {
                file: file.clone(),
                line: k + 1,
                message: format!("`{s}` is not a delay in seconds"),
            })?;
            if !(d.is_finite() && (0.0..=60.0).contains(&d)) {
                return Err(LatencyError::Trace {
                    file: file.clone(),
                    line: k + 1,
                    message: format!("delay {d} s must be in [0, 60]"),
                });
            }
            delays.push(d);
        }
        let m = LatencyModel::Trace { delays };
        m.validate().map_err(|e| LatencyError::Trace {
            file,
            line: 0,
            message: e.to_string(),
        })?;
        Ok(m)
    }
}

/// One direction of the link, seeded: delays for messages 0, 1, 2, … in order.
#[derive(Clone, Debug)]
pub struct Channel {
    model: LatencyModel,
    seed: u64,
    bad: bool,
    next: u64,
}

impl Channel {
    /// A channel with a validated model and a seed.
    pub fn new(model: LatencyModel, seed: u64) -> Result<Self, LatencyError> {
        model.validate()?;
        Ok(Self {
            model,
            seed,
            bad: false,
            next: 0,
        })
    }

    /// The delay of the next message (s).
    pub fn next_delay(&mut self) -> f64 {
        let n = self.next;
        self.next += 1;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(n);
        match &self.model {
            LatencyModel::Fixed { latency } => *latency,
            LatencyModel::Uniform { latency, jitter } => latency + rng.random_range(0.0..=*jitter),
            LatencyModel::GilbertElliott {
                good,
                bad,
                p_gb,
                p_bg,
                jitter,
            } => {
                let flip = rng.random_bool(if self.bad { *p_bg } else { *p_gb });
                if flip {
                    self.bad = !self.bad;
                }
                (if self.bad { *bad } else { *good }) + rng.random_range(0.0..=*jitter)
            }
            LatencyModel::Trace { delays } => delays[(n as usize) % delays.len()],
            // `Channel::new` validates, and an unread trace file does not validate.
            LatencyModel::TraceFile { .. } => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn models_give_their_delays_and_are_reproducible() {
        let mut c = Channel::new(LatencyModel::Fixed { latency: 0.5 }, 1).unwrap();
        assert_eq!((c.next_delay(), c.next_delay()), (0.5, 0.5));
        let draw = |seed| {
            let mut c = Channel::new(
                LatencyModel::Uniform {
                    latency: 0.2,
                    jitter: 0.1,
                },
                seed,
            )
            .unwrap();
            (0..1000).map(|_| c.next_delay()).collect::<Vec<_>>()
        };
        let a = draw(3);
        assert_eq!(a, draw(3));
        assert_ne!(a, draw(4));
        assert!(a.iter().all(|d| (0.2..=0.3).contains(d)));
        let mean = a.iter().sum::<f64>() / a.len() as f64;
        assert!((mean - 0.25).abs() < 0.005, "{mean}");
        let mut t = Channel::new(
            LatencyModel::Trace {
                delays: vec![0.1, 0.3],
            },
            0,
        )
        .unwrap();
        assert_eq!(
            (t.next_delay(), t.next_delay(), t.next_delay()),
            (0.1, 0.3, 0.1)
        );
    }

    #[test]
    fn gilbert_elliott_spends_the_stationary_share_in_the_bad_state() {
        // Stationary bad share = p_gb / (p_gb + p_bg) = 0.05 / 0.25 = 0.2; bursts last 1/p_bg = 5.
        let mut c = Channel::new(
            LatencyModel::GilbertElliott {
                good: 0.1,
                bad: 1.0,
                p_gb: 0.05,
                p_bg: 0.2,
                jitter: 0.0,
            },
            9,
        )
        .unwrap();
        let d: Vec<f64> = (0..20000).map(|_| c.next_delay()).collect();
        let bad = d.iter().filter(|x| **x == 1.0).count() as f64 / d.len() as f64;
        assert!((bad - 0.2).abs() < 0.02, "bad share {bad}");
        let bursts = d.windows(2).filter(|w| w[0] == 0.1 && w[1] == 1.0).count();
        let mean_burst = d.iter().filter(|x| **x == 1.0).count() as f64 / bursts as f64;
        assert!((mean_burst - 5.0).abs() < 0.6, "mean burst {mean_burst}");
    }

    #[test]
    fn bad_parameters_and_traces_are_named() {
        assert!(Channel::new(LatencyModel::Fixed { latency: -1.0 }, 0).is_err());
        let e = Channel::new(
            LatencyModel::GilbertElliott {
                good: 0.1,
                bad: 1.0,
                p_gb: 1.5,
                p_bg: 0.2,
                jitter: 0.0,
            },
            0,
        )
        .unwrap_err();
        assert!(e.to_string().starts_with("p_gb"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("trace.txt");
        std::fs::write(&f, "# delays\n0.12\n0.15 # spike below\nfast\n").unwrap();
        let e = LatencyModel::from_trace_file(&f).unwrap_err().to_string();
        assert!(
            e.contains("trace.txt") && e.contains("line 4") && e.contains("fast"),
            "{e}"
        );
        std::fs::write(&f, "0.12\n0.5\n").unwrap();
        assert_eq!(
            LatencyModel::from_trace_file(&f).unwrap(),
            LatencyModel::Trace {
                delays: vec![0.12, 0.5]
            }
        );
        let toml_text =
            "model = \"gilbert_elliott\"\ngood = 0.1\nbad = 0.8\np_gb = 0.02\np_bg = 0.3\n";
        let m: LatencyModel = toml::from_str(toml_text).unwrap();
        assert!(matches!(m, LatencyModel::GilbertElliott { .. }));
    }
}
