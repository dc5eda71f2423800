//! One episode per outcome, each built so that it ends in that outcome, with the stage fields that
//! explain it: a removed target expecting abstention, a bystander shoved during execution, an
//! object swept off the table, a grasp that never lifts its object, a grasp knocked loose
//! while carried, a look-alike taken instead.

use std::path::PathBuf;

use stovsg_episode::{EpisodeMetrics, Outcome, PlannerChoice};
use stovsg_scenario::Scenario;

fn workcell() -> PathBuf {
    stovsg_tests::repo_root().join("assets/scenes/workcell.toml")
}

/// Runs a scenario (the `[scenario]` header is added) with `planner`; the lexical encoder keeps
/// the test independent of the fetched models.
fn run(body: &str, planner: PlannerChoice) -> EpisodeMetrics {
    run_in(&workcell(), body, planner)
}

/// As [`run`], in the scene file `scene`.
fn run_in(scene: &std::path::Path, body: &str, planner: PlannerChoice) -> EpisodeMetrics {
    stovsg_tests::run_scenario_body(scene, "outcome", 4, body, planner)
}

fn run_file(p: &std::path::Path, planner: PlannerChoice) -> EpisodeMetrics {
    stovsg_tests::run_scenario(Scenario::load(p).unwrap_or_else(|e| panic!("{e}")), planner)
}

const BLOCK_AND_BOWL: &str = r#"
[[object]]
name = "target"
kind = "apple"
position = [0.46, -0.12]

[[object]]
name = "bowl"
kind = "bowl_white"
position = [0.30, 0.10]
"#;

#[test]
fn a_target_taken_away_before_arrival_is_abstained_on_and_the_arm_stays_still() {
    let body = format!(
        "{BLOCK_AND_BOWL}
[[event]]
type = \"remove\"
object = \"target\"
from = \"seen\"
at = 0.05

[operator]
instruction = \"Pick up the apple and put it in the bowl\"
seen_for = 1.0
target = \"target\"
destination = \"bowl\"
expect = \"abstain\"

[link]
downlink = {{ model = \"fixed\", latency = 1.0 }}
uplink = {{ model = \"fixed\", latency = 1.0 }}
"
    );
    let m = run(&body, PlannerChoice::Grounded);
    assert_eq!(m.outcome, Outcome::AbstainedCorrectly, "{m:#?}");
    assert!(m.success);
    let a = m.abstained.as_ref().unwrap();
    assert_eq!(a.reason, stovsg_planner::AbstainReason::NotFound);
    assert!(a.detail.contains("empty"), "{}", a.detail);
    assert_eq!(m.grounding.track, None);
    assert!(!m.grasp.held && m.collateral.is_empty());
    assert_eq!(m.timings.execution_start, None, "the arm must not move");
    // The same scene expecting action: abstaining is then the failure.
    let m = run(
        &body.replace("expect = \"abstain\"", "expect = \"act\""),
        PlannerChoice::Grounded,
    );
    assert_eq!(m.outcome, Outcome::AbstainedWrongly);
    assert!(!m.success);
}

#[test]
fn a_bystander_shoved_during_execution_is_collateral_damage() {
    // While the arm works, a scripted board shoves a mug about 10 cm along the table: the pick and the
    // placement are right, the scene is not left as it was.
    let body = format!(
        r#"{BLOCK_AND_BOWL}
[[object]]
name = "mug"
kind = "mug_blue"
position = [0.75, -0.40]

{PUSHER}
path = [[0.75, -0.45, 0.1]]
duration = 1.0
{APPLE_TO_BOWL}"#
    );
    let m = run(&body, PlannerChoice::Grounded);
    assert_eq!(m.grounding.correct, Some(true), "{m:#?}");
    assert!(m.grasp.held && m.grasp.instance.as_deref() == Some("target"));
    assert_eq!(m.placement.ok, Some(true));
    assert_eq!(m.outcome, Outcome::CollateralDamage, "{m:#?}");
    let mug = m.collateral.iter().find(|c| c.name == "mug").unwrap();
    assert!(
        (0.04..0.15).contains(&mug.displacement_m) && !mug.lost,
        "{mug:?}"
    );
    assert_eq!(m.collateral.len(), 1, "{:?}", m.collateral);
    assert!(!m.success);
}

#[test]
fn a_body_off_the_table_is_frozen_and_lost_not_falling_forever() {
    // A ball beyond the table's edge (the table spans ±0.5 m) falls: half a metre below the top
    // it is frozen and listed as lost. (That a lost body makes the outcome `object_lost` is the
    // precedence test in scenarios/episode/src/record.rs.)
    let (_dir, path) = stovsg_tests::temp_scene(&stovsg_tests::small_scene(
        "edge",
        "[[object]]\nname = \"ball\"\nkind = \"tennis_ball\"\nposition = [0.0, 0.7, 0.3]\n",
    ));
    let scene = stovsg_sim::Scene::load(&path).unwrap();
    let mut world = stovsg_sim::SimWorld::from_scene(&scene).unwrap();
    let ball = world.find("ball").unwrap().id;
    world.step_until(3.0);
    assert_eq!(world.lost(), &[ball]);
    let z = world.pose(ball).unwrap().translation.z;
    assert!(
        (z - (world.table_top() - stovsg_sim::world::LOST_DEPTH)).abs() < 0.05,
        "frozen at z = {z}"
    );
    world.step_until(4.0);
    assert_eq!(
        world.pose(ball).unwrap().translation.z,
        z,
        "it stays frozen"
    );
}

#[test]
fn fingers_on_an_object_that_does_not_lift_are_not_a_grasp() {
    // The target is fixed in place: the fingers close on it, but it never leaves the table.
    let body = format!(
        "{}
[operator]
instruction = \"Pick up the apple and put it in the bowl\"
seen_for = 1.0
target = \"target\"
destination = \"bowl\"
",
        BLOCK_AND_BOWL.replace(
            "position = [0.46, -0.12]",
            "position = [0.46, -0.12]\nbody = \"kinematic\""
        )
    );
    let m = run(&body, PlannerChoice::Grounded);
    assert_eq!(m.grounding.correct, Some(true), "{m:#?}");
    assert!(!m.grasp.held, "{:?}", m.grasp);
    assert_eq!(m.outcome, Outcome::GraspMissed, "{m:#?}");
}

#[test]
fn a_look_alike_taken_instead_is_a_wrong_target_at_the_grounding_stage() {
    // The paper's demo: the naive planner grounds "the orange next to the hand" in the newest
    // frame, where the hand is by orange B; the operator meant orange A.
    let path = stovsg_tests::repo_root().join("assets/scenarios/demo_hand_oranges.toml");
    let m = run_file(&path, PlannerChoice::Naive);
    assert_eq!(m.outcome, Outcome::WrongTarget, "{m:#?}");
    assert_eq!(m.grounding.correct, Some(false));
    assert_eq!(m.grounding.instance.as_deref(), Some("orange_b"));
    assert!(m.grounding.error_m.unwrap() > 0.2);
    // The latency-aware planner takes orange A and puts it in the hand.
    let m = run_file(&path, PlannerChoice::Grounded);
    assert_eq!(m.outcome, Outcome::Success, "{m:#?}");
    assert_eq!(m.grounding.instance.as_deref(), Some("orange_a"));
    assert_eq!(m.grasp.instance.as_deref(), Some("orange_a"));
    assert_eq!(m.placement.ok, Some(true));
}

/// A board standing across the table's far side, moved along -y from 2 s after the command's
/// arrival (while the arm works); the `path` and `duration` lines follow.
const PUSHER: &str = r#"
[[object]]
name = "pusher"
kind = "panel"
position = [0.75, -0.32, 0.1]
rpy = [0.0, 0.0, 1.5708]
body = "kinematic"

[[event]]
type = "move"
object = "pusher"
from = "arrival"
at = 2.0"#;

const APPLE_TO_BOWL: &str = r#"
[operator]
instruction = "Pick up the apple and put it in the bowl"
seen_for = 1.0
target = "target"
destination = "bowl"

[link]
downlink = { model = "fixed", latency = 0.5 }
uplink = { model = "fixed", latency = 0.5 }
"#;

#[test]
fn a_bystander_knocked_off_the_table_during_execution_is_an_object_lost() {
    // While the arm carries the apple, a scripted board sweeps a ball over the table's edge
    // (y = -0.6 m): the pick itself succeeds, the episode does not.
    let body = format!(
        r#"{BLOCK_AND_BOWL}
[[object]]
name = "ball"
kind = "tennis_ball"
position = [0.75, -0.45]

{PUSHER}
path = [[0.75, -0.85, 0.1]]
duration = 1.0
{APPLE_TO_BOWL}"#
    );
    let m = run(&body, PlannerChoice::Grounded);
    assert_eq!(m.outcome, Outcome::ObjectLost, "{m:#?}");
    assert_eq!(m.grounding.correct, Some(true));
    assert!(m.grasp.held && m.grasp.instance.as_deref() == Some("target"));
    assert_eq!(m.placement.ok, Some(true), "the apple itself was placed");
    let ball = m.collateral.iter().find(|c| c.name == "ball").unwrap();
    assert!(ball.lost && ball.displacement_m > 0.5, "{ball:?}");
    let detail = m.outcome_detail.as_deref().unwrap_or_default();
    assert!(detail.contains("ball"), "{detail}");
    assert!(!m.success);
}

#[test]
fn a_grasp_knocked_loose_while_carried_is_dropped_not_missed() {
    // The apple is grasped and lifted clear (held), then a person's hand bumps it out of the
    // fingers (a push of 8 m/s sideways, 2 m/s up, 4 s after the command's arrival: anywhere from
    // 3.4 s to 4.6 s it lands during the lift or the transport).
    let push = r#"
[[event]]
type = "push"
object = "target"
from = "arrival"
at = 4.0
velocity = [0.0, -8.0, 2.0]
"#;
    let body = format!("{BLOCK_AND_BOWL}{push}{APPLE_TO_BOWL}");
    let m = run(&body, PlannerChoice::Grounded);
    assert_eq!(m.grounding.correct, Some(true), "{m:#?}");
    assert!(m.grasp.held && m.grasp.instance.as_deref() == Some("target"));
    assert_eq!(m.outcome, Outcome::Dropped, "{m:#?}");
    let detail = m.outcome_detail.as_deref().unwrap_or_default();
    assert!(detail.contains("dropped during"), "{detail}");
    assert_eq!(m.placement.ok, Some(false));
    // Without the bump the same episode succeeds.
    let m = run(
        &format!("{BLOCK_AND_BOWL}{APPLE_TO_BOWL}"),
        PlannerChoice::Grounded,
    );
    assert_eq!(m.outcome, Outcome::Success, "{m:#?}");
}

#[test]
fn a_target_walled_in_by_tall_boxes_is_refused_before_the_arm_moves_with_a_perceived_scene_model() {
    // The apple stands between three cracker boxes (21 cm tall) 3 cm from it, on the sides and
    // behind it (the camera's side open, so it is seen): the gripper's body, 13 cm across the
    // fingers and 6 cm along them, comes down at no turn between them. With the scene model
    // perceived (the robot's scene graph at execution start) the executor refuses before any
    // trajectory is sent: an abstention, `cannot_reach`, nothing moved or held.
    let walls: String = [
        (0.48, -0.023, 1.57),
        (0.48, -0.217, 1.57),
        (0.363, -0.12, 0.0),
    ]
        .iter()
        .enumerate()
        .map(|(k, (x, y, yaw))| {
            format!(
                "\n[[object]]\nname = \"wall_{k}\"\nkind = \"cracker_box\"\nposition = [{x}, {y}]\nrpy = [0.0, 0.0, {yaw}]\n"
            )
        })
        .collect();
    let body =
        format!("{BLOCK_AND_BOWL}{walls}\n[skills]\nscene_model = \"perceived\"\n{APPLE_TO_BOWL}");
    let m = run(&body, PlannerChoice::Grounded);
    assert_eq!(m.outcome, Outcome::AbstainedWrongly, "{m:#?}");
    let a = m.abstained.as_ref().unwrap();
    assert_eq!(a.reason, stovsg_planner::AbstainReason::CannotReach);
    assert!(
        a.detail
            .starts_with("cannot reach without collision: approach"),
        "{}",
        a.detail
    );
    assert!(!m.grasp.held && m.collateral.is_empty(), "{m:#?}");
}
