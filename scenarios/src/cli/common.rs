//! What several commands share: the global options (encoders, assets), the planner options, and
//! built-in asset paths as defaults.

use std::path::PathBuf;

use anyhow::Result;
use clap::ValueEnum;
use stovsg_episode::{DetectorChoice, PlannerChoice};
use stovsg_perception::learned::{Encoders, TextChoice};
use stovsg_planner::LvlmConfig;
use stovsg_scenario::assets;

/// Options every command takes.
#[derive(clap::Args)]
pub(crate) struct Globals {
    /// Text encoder: auto (MiniLM when `models/all-MiniLM-L6-v2` is there, else lexical),
    /// lexical, minilm, or a sentence-transformers ONNX folder.
    #[arg(long, global = true, default_value = "auto")]
    pub text_encoder: TextChoice,
    /// A CLIP-like image encoder's TOML configuration (default: the colour histogram).
    #[arg(long, global = true)]
    pub clip: Option<PathBuf>,
    /// The assets folder (suites, scenes, objects, URDF); default `STOVSG_ASSETS`, a folder
    /// beside the executable, or the copy built into it.
    #[arg(long, global = true)]
    pub assets: Option<PathBuf>,
}

impl Globals {
    /// The encoders the command line asks for.
    pub(crate) fn encoders(&self) -> Result<Encoders> {
        Ok(Encoders::load(&self.text_encoder, self.clip.as_deref())?)
    }
}

/// `path` if given, else the built-in asset `relative` (e.g. `scenes/tabletop.toml`).
pub(super) fn or_builtin(path: Option<PathBuf>, relative: &str) -> Result<PathBuf> {
    match path {
        Some(p) => Ok(p),
        None => Ok(assets::path(relative)?),
    }
}

/// The assets root.
pub(super) fn assets_root() -> Result<PathBuf> {
    Ok(assets::root()?)
}

/// Which planner.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub(super) enum PlannerKind {
    /// Latency-aware grounding in the frame the operator saw.
    #[value(alias = "latency-aware", alias = "aware")]
    Grounded,
    /// Grounding in the newest frame at receive time.
    Naive,
    /// The grounded planner fed only the task subgraph JSON (the CI stand-in for an LVLM).
    Subgraph,
    /// A vision-language model on an OpenAI-compatible server, given the task subgraph.
    Lvlm,
    /// The same model given only the image and the instruction (no scene graph): the baseline
    /// without ST-OVSG, scored by plan similarity, never executed.
    LvlmRaw,
}

impl PlannerKind {
    /// The planner's name in suites and records.
    pub(super) fn name(self) -> &'static str {
        match self {
            PlannerKind::Grounded => "grounded",
            PlannerKind::Naive => "naive",
            PlannerKind::Subgraph => "subgraph",
            PlannerKind::Lvlm => "lvlm",
            PlannerKind::LvlmRaw => "lvlm-raw",
        }
    }
}

/// The planner options of `run` and `plan`.
#[derive(clap::Args, Clone)]
pub(super) struct PlannerOpts {
    /// Which planner.
    #[arg(long, value_enum, default_value = "grounded")]
    pub planner: PlannerKind,
    /// OpenAI-compatible base URL for `--planner lvlm` (default `STOVSG_LVLM_URL` or
    /// http://127.0.0.1:8000/v1).
    #[arg(long)]
    pub lvlm_url: Option<String>,
    /// Model name for `--planner lvlm` (default `STOVSG_LVLM_MODEL`).
    #[arg(long)]
    pub lvlm_model: Option<String>,
}

impl PlannerOpts {
    /// The planner these options name.
    pub(super) fn choice(&self) -> Result<PlannerChoice> {
        Ok(match self.planner {
            PlannerKind::Grounded => PlannerChoice::Grounded,
            PlannerKind::Naive => PlannerChoice::Naive,
            PlannerKind::Subgraph => PlannerChoice::Subgraph,
            PlannerKind::Lvlm | PlannerKind::LvlmRaw => {
                let cfg = lvlm_config(&self.lvlm_url, &self.lvlm_model)?;
                if matches!(self.planner, PlannerKind::Lvlm) {
                    PlannerChoice::Lvlm(cfg)
                } else {
                    PlannerChoice::LvlmRaw(cfg)
                }
            }
        })
    }
}

/// What the skills check their moves against (`--scene-model`): one type for every command, each
/// taking the values that apply to it ([`SceneModelArg::parser`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum SceneModelArg {
    /// The robot's scene graph at execution start.
    Perceived,
    /// Every object's box from the simulator's truth (the pick benchmark, which perceives
    /// nothing).
    Truth,
    /// Moves are not checked.
    None,
}

impl SceneModelArg {
    /// A parser taking only `values` (a command's subset): any other value is a usage error that
    /// names them.
    pub(crate) fn parser(
        values: &'static [&'static str],
    ) -> impl clap::builder::TypedValueParser<Value = SceneModelArg> {
        use clap::builder::TypedValueParser;
        clap::builder::PossibleValuesParser::new(values.iter().copied())
            .map(|s| <SceneModelArg as ValueEnum>::from_str(&s, false).expect("a variant's name"))
    }

    /// The scenario crate's source of the model (`None` for `truth`, which episodes do not
    /// take: their parsers leave it out).
    pub(crate) fn source(self) -> Option<stovsg_scenario::SceneModelSource> {
        match self {
            SceneModelArg::Perceived => Some(stovsg_scenario::SceneModelSource::Perceived),
            SceneModelArg::None => Some(stovsg_scenario::SceneModelSource::None),
            SceneModelArg::Truth => None,
        }
    }
}

/// Which detector perception runs in episodes.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub(super) enum DetectorKind {
    /// The simulator's ground truth, with the scenario's detector noise.
    Gt,
    /// The detection–description LVLM on an OpenAI-compatible server.
    Lvlm,
}

/// The detector options of `run` and `sweep`.
#[derive(clap::Args, Clone)]
pub(super) struct DetectorOpts {
    /// Which detector every processed frame goes to.
    #[arg(long, value_enum, default_value = "gt")]
    pub detector: DetectorKind,
    /// OpenAI-compatible base URL for `--detector lvlm` (default `STOVSG_LVLM_URL`).
    #[arg(long)]
    pub detector_url: Option<String>,
    /// Model name for `--detector lvlm` (default `STOVSG_LVLM_MODEL`).
    #[arg(long)]
    pub detector_model: Option<String>,
}

impl DetectorOpts {
    /// The detector these options name.
    pub(super) fn choice(&self) -> Result<DetectorChoice> {
        Ok(match self.detector {
            DetectorKind::Gt => DetectorChoice::GroundTruth,
            DetectorKind::Lvlm => {
                DetectorChoice::Lvlm(lvlm_config(&self.detector_url, &self.detector_model)?)
            }
        })
    }
}

/// The server settings from `STOVSG_LVLM_*`, with the URL and model of the command line when
/// given.
pub(super) fn lvlm_config(url: &Option<String>, model: &Option<String>) -> Result<LvlmConfig> {
    let mut cfg = LvlmConfig::from_env()?;
    if let Some(u) = url {
        cfg.base_url = u.clone();
    }
    if let Some(m) = model {
        cfg.model = m.clone();
    }
    Ok(cfg)
}

/// Formats an optional length in metres.
pub(super) fn fmt_m(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.3} m")).unwrap_or("-".into())
}
