//! The robot crate's integration tests, in one test binary (one link instead of one per file).

mod kinematics;
mod xarm_protocol;
