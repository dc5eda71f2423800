//! # stovsg-episode
//!
//! One closed-loop episode and its verdict:
//! - `spec.rs`: what an episode is ([`EpisodeSpec`], [`PlannerChoice`], [`DetectorChoice`]) and
//!   [`run_episode`];
//! - `run.rs`: the loop, phase by phase (set up, observe, plan, execute, settle, judge); it owns
//!   the world and steps it in one place;
//! - `remote.rs`: the robot's side fed every step (camera, perception, downlink, grasp watch);
//! - `arm_worker.rs`: the skill executor on its own thread, a client of the loop;
//! - `plan_skills.rs`: a plan's grounded actions as the robot crate's skill calls ([`execute`]);
//! - `scene_model.rs`: the skills' collision model built from the perceived graph;
//! - `judge.rs` and `record.rs`: who decides the outcome — the stage verdicts read from the
//!   simulator's truth, and the record with its outcome precedence ([`Outcome`]; `record::decide`);
//! - `error.rs`: [`EpisodeError`], set-up and internal failures (recorded as the `error` outcome).

mod arm_worker;
mod error;
mod judge;
mod plan_skills;
mod record;
mod remote;
mod run;
mod scene_model;
mod spec;

pub use error::EpisodeError;
pub use plan_skills::{
    NEXT_TO_GAP, check_reach, destination_point, execute, execute_and_home, execute_with,
};
pub use record::{
    ClockRecord, Collateral, ComponentTimes, ComputeRecord, DetectorFailures, EndState,
    EpisodeConfig, EpisodeMetrics, EpisodeRecord, GraphScores, GraspStage, GroundingStage, Outcome,
    PlacementStage, Profile, SubgraphRecall, Timings,
};
pub use remote::release_renderer;
pub use scene_model::from_graph as scene_model_from_graph;
pub use spec::{
    DetectorChoice, EpisodeOutcome, EpisodeSpec, PlannerChoice, episode_link,
    ground_truth_detector, not_objects, run_episode, spec_for_file,
};
pub use stovsg_scenario::Expect;
