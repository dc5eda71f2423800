//! # stovsg-scenario
//!
//! What a scenario is, and where scenarios come from:
//! - `scenario.rs`: the file schema ([`ScenarioFile`] and its tables) and loading, with errors
//!   that name the file, line, column and field ([`ScenarioError`]);
//! - `validate.rs`: every field checked, step by step, the objects placed;
//! - `occupancy.rs`: when a spot on the table is taken (an object appearing where another has
//!   left);
//! - `build.rs`: the simulated [`Scene`](stovsg_sim::Scene) over a link, the events compiled to
//!   keyframed motions and pushes;
//! - [`generator`]: randomised adversarial variants of each family, one file per family;
//! - [`assets`]: where the built-in suites, scenarios, scenes, objects, URDF and schemas are found;
//! - `error.rs`: [`ScenarioError`], naming the file, line, column and field at fault.
//!
//! Nothing here runs an episode: the operator's side of a scenario ([`Expect`], [`OperatorSpec`])
//! is data the episode crate reads.

pub mod assets;
mod build;
mod error;
pub mod generator;
mod occupancy;
mod scenario;
mod validate;

pub use error::ScenarioError;
pub use scenario::{
    Anchor, Anchors, DEFAULT_FRACTION, DEFAULT_SLIDE, EventKind, EventSpec, Expect, HIDDEN_DEPTH,
    Header, LinkSpec, ObjectSpec, OperatorSpec, REMOVE_HEIGHT, Scenario, ScenarioFile,
    SceneModelSource, SkillsSpec, Tolerances, WINDOW_SHARE, line_col,
};
