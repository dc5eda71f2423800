//! The destination as a first-class referent, end to end: taken away before the command arrives
//! (an abstention naming it, the arm still), slid and then partly hidden behind the target (placed
//! in it where it is now); and a target out of the arm's reach, refused before the arm moves.
//! (A failed place setting the object back is tested in `stovsg-episode`'s `plan_skills`, where
//! the scene model can hold a wall no object in the library makes.)

use std::path::PathBuf;

use stovsg_episode::{EndState, EpisodeMetrics, Outcome, PlannerChoice};
use stovsg_planner::AbstainReason;

fn run(body: &str, planner: PlannerChoice) -> EpisodeMetrics {
    let scene: PathBuf = stovsg_tests::repo_root().join("assets/scenes/workcell.toml");
    stovsg_tests::run_scenario_body(&scene, "destination", 5, body, planner)
}

/// An apple, a white bowl, and a green bowl elsewhere.
const SCENE: &str = r#"
[[object]]
name = "target"
kind = "apple"
position = [0.46, -0.12]

[[object]]
name = "bowl"
kind = "bowl_white"
position = [0.30, 0.10]

[[object]]
name = "other_bowl"
kind = "bowl_green"
position = [0.55, 0.22]
"#;

/// The operator's table (`expect` a TOML line or two) and a fixed link.
fn operator(instruction: &str, expect: &str, latency: f64) -> String {
    format!(
        "
[operator]
instruction = \"{instruction}\"
seen_for = 1.0
target = \"target\"
destination = \"bowl\"
{expect}

[link]
downlink = {{ model = \"fixed\", latency = {latency} }}
uplink = {{ model = \"fixed\", latency = {latency} }}
"
    )
}

#[test]
fn a_destination_taken_away_is_abstained_on_naming_it_and_the_other_bowl_is_not_used() {
    let remove = "\n[[event]]\ntype = \"remove\"\nobject = \"bowl\"\nfrom = \"seen\"\nat = 0.05\n";
    let body = format!(
        "{SCENE}{remove}{}",
        operator(
            "Pick up the apple and put it in the white bowl",
            "expect = \"abstain\"\nreason = \"not_found\"",
            1.0
        )
    );
    for planner in [PlannerChoice::Grounded, PlannerChoice::Subgraph] {
        let m = run(&body, planner.clone());
        assert_eq!(
            m.outcome,
            Outcome::AbstainedCorrectly,
            "{planner:?}: {m:#?}"
        );
        let a = m.abstained.as_ref().unwrap();
        assert_eq!(a.reason, AbstainReason::NotFound);
        assert!(
            a.detail.contains("`the white bowl`") && a.detail.contains("is gone"),
            "{}",
            a.detail
        );
        assert_eq!(m.timings.execution_start, None, "the arm must not move");
        assert_eq!(m.end_state, EndState::Idle);
    }
}

#[test]
fn a_destination_slid_behind_the_target_is_placed_in_where_it_is_now() {
    // The bowl slides 28 cm at 0.3 m/s to rest behind the apple from the camera (at 1.55, 0.35),
    // which hides its near side: the place goes to the bowl's new spot.
    let slide = "\n[[event]]\ntype = \"move\"\nobject = \"bowl\"\nfrom = \"seen\"\nat = 0.05\npath = [[0.322, -0.182]]\nspeed = 0.3\n";
    let body = format!(
        "{SCENE}{slide}{}",
        operator("Pick up the apple and put it in the white bowl", "", 1.0)
    );
    for planner in [PlannerChoice::Grounded, PlannerChoice::Naive] {
        let m = run(&body, planner.clone());
        assert_eq!(m.outcome, Outcome::Success, "{planner:?}: {m:#?}");
        assert_eq!(m.placement.ok, Some(true));
    }
}

#[test]
fn a_target_beyond_reach_is_refused_before_the_arm_moves() {
    // The apple at the table's far corner (in view, inside the plan's workspace box, beyond the
    // arm's reach): the skills' own IK refuses the plan's poses before anything moves.
    let body = format!(
        "{}{}",
        SCENE.replace("position = [0.46, -0.12]", "position = [0.66, -0.46]"),
        operator(
            "Pick up the apple and put it in the white bowl",
            "expect = \"abstain\"\nreason = \"cannot_reach\"",
            0.5
        )
    );
    let m = run(&body, PlannerChoice::Grounded);
    assert_eq!(m.outcome, Outcome::AbstainedCorrectly, "{m:#?}");
    let a = m.abstained.as_ref().unwrap();
    assert_eq!(a.reason, AbstainReason::CannotReach);
    assert!(
        a.detail.contains("cannot reach the plan's pre-grasp pose"),
        "{}",
        a.detail
    );
    assert!(!m.grasp.held && m.collateral.is_empty(), "{m:#?}");
    assert_eq!(m.end_state, EndState::Idle);
}
