//! Shape from the track, orientation from the view, end to end: a can lying on its side, at rest
//! broadside to the camera (its hidden side completed as deep as it is thick, not as deep as it
//! is long), and turned a quarter turn where it lies after the operator saw it (seen end-on
//! then): grasped across its diameter by every planner, latency-aware or not.

use std::path::PathBuf;

use stovsg_episode::{EpisodeMetrics, Outcome, PlannerChoice};

fn run(body: &str, planner: PlannerChoice) -> EpisodeMetrics {
    let scene: PathBuf = stovsg_tests::repo_root().join("assets/scenes/workcell.toml");
    stovsg_tests::run_scenario_body(&scene, "lying_shape", 3, body, planner)
}

/// A can lying broadside to the camera (its axis about world y), a tray and an apple; `event`
/// added as it is.
fn body(event: &str) -> String {
    format!(
        r#"
[[object]]
name = "target"
kind = "soda_can"
position = [0.52, 0.12]
rpy = [0.0, 1.5708, 1.87]

[[object]]
name = "tray"
kind = "tray"
position = [0.30, -0.10]

[[object]]
name = "apple"
kind = "apple"
position = [0.60, -0.18]
{event}
[operator]
instruction = "Pick up the can and put it on the tray"
seen_for = 1.5
target = "target"
destination = "tray"
relation = "on"

[link]
downlink = {{ model = "fixed", latency = 1.0 }}
uplink = {{ model = "fixed", latency = 1.0 }}
"#
    )
}

/// The narrower side of the pick's footprint in the record's plan (m).
fn grasped_across(m: &EpisodeMetrics) -> f64 {
    let plan = m.plan.as_ref().expect("a plan");
    let e = &plan["actions"][0]["footprint"]["extents"];
    let side = |k: usize| {
        e[k].as_f64()
            .unwrap_or_else(|| panic!("no footprint in {plan}"))
    };
    side(0).min(side(1))
}

#[test]
fn a_can_lying_broadside_is_grasped_across_its_diameter() {
    let m = run(&body(""), PlannerChoice::Grounded);
    assert_eq!(m.outcome, Outcome::Success, "{m:#?}");
    let w = grasped_across(&m);
    assert!(
        (0.05..0.08).contains(&w),
        "across {w} m (the can is 0.066 m)"
    );
}

#[test]
fn a_can_lying_turned_where_it_lies_is_grasped_across_its_diameter() {
    // A quarter turn (end-on to the camera after it), 2 cm of travel, just after the operator's
    // frame.
    let turn = r#"
[[event]]
type = "move"
object = "target"
from = "seen"
at = 0.05
path = [[0.54, 0.12]]
duration = 0.8
turn = -1.5708
"#;
    for planner in [
        PlannerChoice::Grounded,
        PlannerChoice::Subgraph,
        PlannerChoice::Naive,
    ] {
        let m = run(&body(turn), planner.clone());
        assert_eq!(m.outcome, Outcome::Success, "{planner:?}: {m:#?}");
        let w = grasped_across(&m);
        assert!(
            (0.04..0.08).contains(&w),
            "{planner:?}: across {w} m (the can is 0.066 m)"
        );
    }
}
