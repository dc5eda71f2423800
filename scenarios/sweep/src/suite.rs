//! Suites: which scenarios a sweep runs, with which planners and latencies, and the gate it must
//! pass.
//!
//! A suite is TOML (the built-in ones are `assets/scenarios/<name>.toml`):
//!
//! ```toml
//! [suite]
//! name = "ci"
//! planners = ["grounded", "naive"]
//! seed = 2026                  # generator seed
//! scene = "../scenes/workcell.toml"
//!
//! [[generate]]                 # randomised variants of a family (see `generator`)
//! family = "occlusion"
//! variants = 10
//! latencies = [0.25, 0.5, 1, 2, 5]   # one-way, both directions (s)
//!
//! [[file]]                     # a scenario file, at its own link unless latencies are given
//! path = "demo_hand_oranges.toml"
//!
//! [gate]
//! aware_min_overall = 0.95
//! aware_min_family = 0.90
//! naive_max_adversarial = 0.50
//! control_min = 0.95
//! abstention = ["removed_target", "removed_destination", "out_of_reach"]
//! changed_world = ["moved_destination"]   # gated for latency-aware, no naive ceiling
//! aware_at_least_naive = true            # latency-aware >= naive in every family above
//! ```
//!
//! A folder instead of a suite file runs every scenario file in it at its own link.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};
use stovsg_episode::{EpisodeSpec, PlannerChoice};
use stovsg_latency::{ClockSpec, ComputeSpec, ComputeTime, SyncMode};
use stovsg_perception::learned::Encoders;
use stovsg_scenario::{Scenario, generator};

use crate::SweepError;

/// The `[suite]` table.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteHeader {
    /// Name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Planners each episode runs with.
    #[serde(default = "default_planners")]
    pub planners: Vec<String>,
    /// Seed of the generator.
    #[serde(default)]
    pub seed: u64,
    /// Base scene of generated variants, relative to the suite file.
    #[serde(default = "default_scene")]
    pub scene: PathBuf,
    /// Episode seeds per (scenario, latency, planner).
    #[serde(default = "one")]
    pub repeats: u32,
}

fn default_planners() -> Vec<String> {
    vec!["grounded".into(), "naive".into()]
}
fn default_scene() -> PathBuf {
    "../scenes/workcell.toml".into()
}
fn one() -> u32 {
    1
}

/// Generated variants of a family.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerateSpec {
    /// Family (see [`generator::FAMILIES`]).
    pub family: String,
    /// Number of variants.
    pub variants: usize,
    /// One-way latencies (s) each variant runs at.
    pub latencies: Vec<f64>,
    /// Compute latency the variants run with (see [`stovsg_latency`]).
    #[serde(default)]
    pub compute: Option<ComputeSpec>,
    /// Clocks the variants run with (see [`stovsg_latency`]).
    #[serde(default)]
    pub clocks: Option<ClockSpec>,
}

/// A scenario file in a suite.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileSpec {
    /// The file, relative to the suite file.
    pub path: PathBuf,
    /// One-way latencies (s); empty: the file's own link.
    #[serde(default)]
    pub latencies: Vec<f64>,
    /// Compute latency instead of the file's.
    #[serde(default)]
    pub compute: Option<ComputeSpec>,
    /// Clocks instead of the file's.
    #[serde(default)]
    pub clocks: Option<ClockSpec>,
}

/// The thresholds a sweep must meet (`--assert`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    /// Least success of the latency-aware planner over the adversarial families.
    pub aware_min_overall: f64,
    /// Least success of the latency-aware planner in every adversarial family.
    pub aware_min_family: f64,
    /// Most success of the naive planner in every adversarial family.
    pub naive_max_adversarial: f64,
    /// Least success of every planner on the control family.
    pub control_min: f64,
    /// The adversarial families.
    #[serde(default = "adversarial")]
    pub adversarial: Vec<String>,
    /// Families where the right answer is to abstain: the latency-aware planner must reach
    /// `aware_min_family` there (no ceiling for the naive one, which cannot see the referent either).
    #[serde(default = "abstention")]
    pub abstention: Vec<String>,
    /// Families where the scene changed in a way the newest frame shows as well (the
    /// destination slid): the latency-aware planner must reach `aware_min_family` there; a naive
    /// planner can get them right too, so it has no ceiling.
    #[serde(default)]
    pub changed_world: Vec<String>,
    /// The control families.
    #[serde(default = "controls")]
    pub control: Vec<String>,
    /// Whether, in every family of the gate, the latency-aware planner must succeed at least as
    /// often as the naive one (latency-aware means never worse than looking at the present).
    #[serde(default)]
    pub aware_at_least_naive: bool,
    /// Least success of the `subgraph` planner in every adversarial and abstention family (and
    /// `control_min` on the controls); unchecked when absent.
    #[serde(default)]
    pub subgraph_min_family: Option<f64>,
    /// Least share of the adversarial episodes whose task subgraph holds the intended target
    /// (of those whose operator scene held it); unchecked when absent.
    #[serde(default)]
    pub subgraph_recall_min: Option<f64>,
}

impl Gate {
    /// The families held to `aware_min_family` (and the subgraph planner's floor): adversarial,
    /// abstention, changed-world.
    pub fn gated(&self) -> impl Iterator<Item = &String> {
        self.adversarial
            .iter()
            .chain(&self.abstention)
            .chain(&self.changed_world)
    }
}

fn adversarial() -> Vec<String> {
    ["occlusion", "moved_target", "moved_reference", "distractor"]
        .map(String::from)
        .to_vec()
}
fn abstention() -> Vec<String> {
    generator::ABSTENTION_FAMILIES
        .iter()
        .map(|(f, _)| f.to_string())
        .collect()
}
fn controls() -> Vec<String> {
    vec!["control".into()]
}

/// A suite file.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuiteFile {
    /// Header.
    pub suite: SuiteHeader,
    /// Generated families.
    #[serde(default)]
    pub generate: Vec<GenerateSpec>,
    /// Scenario files.
    #[serde(default)]
    pub file: Vec<FileSpec>,
    /// The gate.
    pub gate: Option<Gate>,
}

/// Overrides from the command line.
#[derive(Clone, Debug, Default)]
pub struct Overrides {
    /// Planners instead of the suite's.
    pub planners: Option<Vec<String>>,
    /// Latencies instead of the suite's, for every non-control entry.
    pub latencies: Option<Vec<f64>>,
    /// Episode seeds per cell instead of the suite's repeats.
    pub seeds: Option<u32>,
    /// An axis over the detector's time per frame (s, fixed; 0 is free): every scenario runs at
    /// each.
    pub detector_times: Option<Vec<f64>>,
    /// An axis over the clocks' offset (s): every scenario runs at each, with `clock_sync`.
    pub clock_offsets: Option<Vec<f64>>,
    /// How the offset is estimated on the `clock_offsets` axis (default NTP).
    pub clock_sync: Option<SyncMode>,
    /// An axis over the operator clock's drift (ppm).
    pub clock_drifts: Option<Vec<f64>>,
    /// An axis over the link's jitter around the sweep's latency (s).
    pub link_jitters: Option<Vec<f64>>,
    /// The detector of every episode (default: the ground truth).
    pub detector: Option<stovsg_episode::DetectorChoice>,
    /// Write a Rerun recording of every episode into this folder (`<index>.rrd`).
    pub rerun_dir: Option<PathBuf>,
    /// What the skills check their moves against in every episode, instead of each scenario's
    /// `[skills] scene_model`.
    pub scene_model: Option<stovsg_scenario::SceneModelSource>,
}

/// A suite expanded into episodes.
pub struct Suite {
    /// Name.
    pub name: String,
    /// The gate, if the suite has one.
    pub gate: Option<Gate>,
    /// The episodes, in a fixed order (their index is their position).
    pub episodes: Vec<EpisodeSpec>,
}

/// Where the built-in suites live: `scenarios/` of the assets root (see [`crate::assets`]).
pub fn builtin_dir() -> Result<PathBuf, SweepError> {
    stovsg_scenario::assets::path("scenarios").map_err(|e| SweepError::File {
        file: PathBuf::from("scenarios"),
        message: e.to_string(),
    })
}

fn err(file: &Path, message: impl Into<String>) -> SweepError {
    SweepError::File {
        file: file.to_path_buf(),
        message: message.into(),
    }
}

/// Resolves `--suite`: a built-in name, a suite file or a folder of scenario files.
/// Episodes use `encoders` for their features and planners.
pub fn load(suite: &str, o: &Overrides, encoders: &Encoders) -> Result<Suite, SweepError> {
    let p = PathBuf::from(suite);
    if p.is_dir() {
        return from_folder(&p, o, encoders);
    }
    let builtin = if p.is_file() {
        PathBuf::new()
    } else {
        builtin_dir()?.join(format!("{suite}.toml"))
    };
    let path = if p.is_file() {
        p
    } else if builtin.is_file() {
        builtin
    } else {
        return Err(err(
            &p,
            format!(
                "no suite file or folder `{suite}`, and no built-in suite {}",
                builtin.display()
            ),
        ));
    };
    let text = std::fs::read_to_string(&path).map_err(|e| err(&path, e.to_string()))?;
    let file: SuiteFile = toml::from_str(&text).map_err(|e| {
        let at = e
            .span()
            .map(|s| {
                let (line, column) = stovsg_scenario::line_col(&text, s.start);
                format!("{line}:{column}: ")
            })
            .unwrap_or_default();
        err(&path, format!("{at}{}", e.message().trim()))
    })?;
    from_file(&path, file, o, encoders)
}

fn planners(names: &[String], file: &Path) -> Result<Vec<PlannerChoice>, SweepError> {
    if names.is_empty() {
        return Err(err(file, "no planners"));
    }
    names
        .iter()
        .map(|n| PlannerChoice::parse(n).map_err(|e| err(file, e.to_string())))
        .collect()
}

fn check_latencies(file: &Path, l: &[f64]) -> Result<(), SweepError> {
    for v in l {
        if !(v.is_finite() && (0.0..=60.0).contains(v)) {
            return Err(err(file, format!("latency {v} s must be in [0, 60]")));
        }
    }
    Ok(())
}

fn from_file(
    path: &Path,
    f: SuiteFile,
    o: &Overrides,
    encoders: &Encoders,
) -> Result<Suite, SweepError> {
    let base = path.parent().unwrap_or(Path::new("."));
    let planners = planners(o.planners.as_ref().unwrap_or(&f.suite.planners), path)?;
    let repeats = o.seeds.unwrap_or(f.suite.repeats).max(1);
    let controls = f
        .gate
        .as_ref()
        .map(|g| g.control.clone())
        .unwrap_or_else(controls);
    let scene = base.join(&f.suite.scene);
    let mut cells: Vec<(Arc<Scenario>, Vec<Option<f64>>)> = Vec::new();
    for g in &f.generate {
        if g.variants == 0 {
            return Err(err(
                path,
                format!("generate `{}`: variants must be ≥ 1", g.family),
            ));
        }
        let latencies = match (&o.latencies, controls.contains(&g.family)) {
            (Some(l), false) => l.clone(),
            _ => g.latencies.clone(),
        };
        check_latencies(path, &latencies)?;
        if latencies.is_empty() {
            return Err(err(path, format!("generate `{}`: no latencies", g.family)));
        }
        for k in 0..g.variants {
            let mut s = generator::generate(&g.family, f.suite.seed, k, &scene)?;
            with_settings(&mut s, g.compute, g.clocks, path)?;
            cells.push((Arc::new(s), latencies.iter().map(|l| Some(*l)).collect()));
        }
    }
    for fs in &f.file {
        let mut s = Scenario::load(&base.join(&fs.path))?;
        with_settings(&mut s, fs.compute, fs.clocks, path)?;
        let latencies = match (&o.latencies, controls.contains(&s.file.scenario.family)) {
            (Some(l), false) => l.clone(),
            _ => fs.latencies.clone(),
        };
        check_latencies(path, &latencies)?;
        let l = if latencies.is_empty() {
            vec![None]
        } else {
            latencies.iter().map(|l| Some(*l)).collect()
        };
        cells.push((Arc::new(s), l));
    }
    let cells = axes(cells, o, path)?;
    Ok(Suite {
        name: f.suite.name,
        gate: f.gate,
        episodes: expand(&cells, &planners, repeats, encoders, o),
    })
}

fn from_folder(dir: &Path, o: &Overrides, encoders: &Encoders) -> Result<Suite, SweepError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| err(dir, e.to_string()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let planners = planners(o.planners.as_ref().unwrap_or(&default_planners()), dir)?;
    let mut cells = Vec::new();
    for f in files {
        // Suite files in the folder are not scenarios.
        let text = std::fs::read_to_string(&f).map_err(|e| err(&f, e.to_string()))?;
        if text.lines().any(|l| l.trim() == "[suite]") {
            continue;
        }
        let s = Scenario::from_toml(&f, &text)?;
        let l = match &o.latencies {
            Some(l) if s.file.scenario.family != "control" => {
                check_latencies(dir, l)?;
                l.iter().map(|v| Some(*v)).collect()
            }
            _ => vec![None],
        };
        cells.push((Arc::new(s), l));
    }
    if cells.is_empty() {
        return Err(err(dir, "no scenario files (*.toml) in the folder"));
    }
    let cells = axes(cells, o, dir)?;
    Ok(Suite {
        name: dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "folder".into()),
        gate: None,
        episodes: expand(&cells, &planners, o.seeds.unwrap_or(1).max(1), encoders, o),
    })
}

/// A scenario's compute latency and clocks replaced by a suite entry's, checked.
fn with_settings(
    s: &mut Scenario,
    compute: Option<ComputeSpec>,
    clocks: Option<ClockSpec>,
    file: &Path,
) -> Result<(), SweepError> {
    if let Some(c) = compute {
        c.validate().map_err(|e| err(file, e.to_string()))?;
        s.file.compute = c;
    }
    if let Some(c) = clocks {
        c.validate().map_err(|e| err(file, e.to_string()))?;
        s.file.clocks = c;
    }
    Ok(())
}

type Cells = Vec<(Arc<Scenario>, Vec<Option<f64>>)>;

/// Every cell once per value of an axis, the scenario changed by `set` (which may refuse a
/// value).
fn vary(
    cells: Cells,
    values: Option<&Vec<f64>>,
    set: impl Fn(&mut Scenario, f64) -> Result<(), SweepError>,
) -> Result<Cells, SweepError> {
    let Some(values) = values else {
        return Ok(cells);
    };
    let mut out = Vec::new();
    for (s, l) in &cells {
        for x in values {
            let mut v = (**s).clone();
            set(&mut v, *x)?;
            out.push((Arc::new(v), l.clone()));
        }
    }
    Ok(out)
}

/// Every cell at each value of the command line's axes: detector time, clock offset, clock
/// drift, link jitter.
fn axes(cells: Cells, o: &Overrides, file: &Path) -> Result<Cells, SweepError> {
    let clocks = |v: &Scenario, change: &dyn Fn(&mut ClockSpec)| {
        let mut c = ClockSpec {
            sync: o.clock_sync.unwrap_or(v.file.clocks.sync),
            ..v.file.clocks
        };
        change(&mut c);
        c
    };
    let cells = vary(cells, o.detector_times.as_ref(), |v, t| {
        let detector = if t == 0.0 {
            ComputeTime::None
        } else {
            ComputeTime::Fixed { seconds: t }
        };
        let compute = ComputeSpec {
            detector,
            ..v.file.compute
        };
        with_settings(v, Some(compute), None, file)
    })?;
    let cells = vary(cells, o.clock_offsets.as_ref(), |v, x| {
        let c = clocks(v, &|c| c.offset = x);
        with_settings(v, None, Some(c), file)
    })?;
    let cells = vary(cells, o.clock_drifts.as_ref(), |v, d| {
        let c = clocks(v, &|c| c.drift_ppm = d);
        with_settings(v, None, Some(c), file)
    })?;
    let mut cells = vary(cells, o.link_jitters.as_ref(), |v, j| {
        if !(j.is_finite() && j >= 0.0) {
            return Err(err(file, format!("link jitter {j} s must be ≥ 0")));
        }
        v.file.link.jitter = j;
        v.file.link.jitter_swept = true;
        Ok(())
    })?;
    if let Some(source) = o.scene_model {
        for (s, _) in &mut cells {
            Arc::make_mut(s).file.skills.scene_model = source;
        }
    }
    Ok(cells)
}

fn expand(
    cells: &[(Arc<Scenario>, Vec<Option<f64>>)],
    planners: &[PlannerChoice],
    repeats: u32,
    encoders: &Encoders,
    o: &Overrides,
) -> Vec<EpisodeSpec> {
    let mut out = Vec::new();
    for (s, latencies) in cells {
        for l in latencies {
            for r in 0..repeats {
                for p in planners {
                    let seed = (r > 0).then(|| s.file.scenario.seed.wrapping_add(r as u64 * 7919));
                    out.push(EpisodeSpec {
                        scenario: s.clone(),
                        planner: p.clone(),
                        latency: *l,
                        seed,
                        index: out.len(),
                        record: None,
                        encoders: encoders.clone(),
                        detector: o.detector.clone().unwrap_or_default(),
                        rerun: o
                            .rerun_dir
                            .as_ref()
                            .map(|d| d.join(format!("{}.rrd", out.len()))),
                        bag: None,
                        full_frames: false,
                    });
                }
            }
        }
    }
    out
}
