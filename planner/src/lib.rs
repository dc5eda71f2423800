//! # stovsg-planner
//!
//! Planners turn an operator's instruction and the ST-OVSG into a grounded, validated plan. Today:
//! the plan schema and its validation (`plan`) and the deterministic grounded planner in its
//! latency-aware and naive modes (`grounded`); the planner trait over LVLM servers arrives with the
//! rest of issue 5.

pub mod grounded;
pub mod plan;
pub mod similarity;

pub use grounded::{GroundError, GroundedPlanner, Mode};
pub use plan::{
    Action, Destination, Grounding, PlaceRelation, Plan, PlanError, Workspace, validate,
};
