//! End-to-end tests across the crates, in one test binary (one link instead of one per file).

mod bag_roundtrip;
mod compute_clocks;
mod destination;
mod graph_accuracy;
mod inputs_never_panic;
mod learned_encoders;
mod lvlm_detector;
mod lvlm_planner;
mod lying_shape;
mod official_urdf;
mod outcomes;
mod perception_occlusion;
mod plan_execution;
mod recording_roundtrip;
mod render_truth;
mod scenarios;
mod schemas;
mod sensor_model;
mod serve_planner;
mod world_truth;
