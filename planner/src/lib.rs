//! # stovsg-planner
//!
//! Planners turn an operator's instruction and the ST-OVSG into a grounded, validated plan. Today:
//! the plan schema and its validation (`plan`), the deterministic grounded planner in its
//! latency-aware and naive modes (`grounded`) over what it asks of a scene (`scene`: the full
//! graph or a task subgraph answers it), the same planner fed only the task subgraph JSON
//! (`subgraph_planner`, the CI stand-in for an LVLM, which also answers chat completions), the
//! LVLM planner for OpenAI-compatible servers with and without the subgraph (`lvlm`) over the
//! shared chat client (`chat`), the detection–description detector on the same client
//! (`lvlm_detector`, perception's `Detector` trait), and the plan-similarity metric
//! (`similarity`).

pub mod chat;
pub mod grounded;
pub mod lvlm;
pub mod lvlm_detector;
pub mod plan;
pub mod planner;
pub mod scene;
pub mod serve;
pub mod similarity;
pub mod subgraph_planner;

pub use chat::{ChatClient, LvlmConfig, LvlmError};
pub use grounded::{ClassDecision, ClassThresholds, GraspFit, GroundError, GroundedPlanner, Mode};
pub use lvlm::LvlmPlanner;
pub use lvlm_detector::{DescConfig, LvlmDetector};
pub use plan::{
    AbstainReason, Abstention, Action, Decision, Destination, Grounding, PlaceRelation, Plan,
    PlanError, Workspace, validate,
};
pub use planner::{PlanRequest, Planner, PlannerError};
pub use subgraph_planner::{SubgraphPlanError, SubgraphPlanner, SubgraphScene};
