//! # stovsg-planner
//!
//! Planners turn an operator's instruction and the ST-OVSG into a grounded, validated plan. Today:
//! the plan schema and its validation (`plan`); the planner trait, the deterministic latency-aware
//! and naive grounded planners, and the LVLM planner arrive with the rest of issue 5.

pub mod plan;

pub use plan::{
    Action, Destination, Grounding, PlaceRelation, Plan, PlanError, Workspace, validate,
};
