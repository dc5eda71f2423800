//! # stovsg-planner
//!
//! Planners turn an operator's instruction and the ST-OVSG into a grounded, validated plan. Today:
//! the plan schema and its validation (`plan`), the deterministic grounded planner in its
//! latency-aware and naive modes (`grounded`), the LVLM planner for OpenAI-compatible servers
//! (`lvlm`), and the plan-similarity metric (`similarity`).

pub mod grounded;
pub mod lvlm;
pub mod plan;
pub mod planner;
pub mod similarity;

pub use grounded::{GroundError, GroundedPlanner, Mode};
pub use lvlm::{LvlmConfig, LvlmError, LvlmPlanner};
pub use plan::{
    Action, Destination, Grounding, PlaceRelation, Plan, PlanError, Workspace, validate,
};
pub use planner::{PlanRequest, Planner, PlannerError};
