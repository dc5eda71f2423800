//! The grounded planner on small hand-built graphs: instruction families, and the four adversarial
//! situations of the paper's latency experiment, in both modes. Latency-aware must pick the track
//! the operator meant; naive grounds in the newest frame and must fail where it should.

use glam::Vec3;
use stovsg_perception::frame_graph::{FrameGraph, Node, SpatialEdge};
use stovsg_perception::graph::SceneGraph;
use stovsg_perception::spatial::Relation;
use stovsg_perception::tracking::TrackId;
use stovsg_perception::visibility::{Unseen, Visibility};
use stovsg_planner::{
    AbstainReason, Action, Decision, Destination, GroundedPlanner, Mode, PlaceRelation, Plan,
    Workspace, validate,
};

/// A colour histogram (4 bins per channel) of one colour.
fn hist(rgb: [u8; 3]) -> Vec<f32> {
    let mut h = vec![0.0; 64];
    let l = |c: u8| (c as usize * 4 / 256).min(3);
    h[(l(rgb[0]) * 4 + l(rgb[1])) * 4 + l(rgb[2])] = 1.0;
    h
}

const RED: [u8; 3] = [200, 20, 20];
const BLUE: [u8; 3] = [20, 40, 200];
const ORANGE: [u8; 3] = [240, 120, 10];
const SKIN: [u8; 3] = [200, 150, 120];

fn node(track: u64, label: &str, at: [f32; 2], rgb: [u8; 3]) -> Node {
    Node {
        track: TrackId(track),
        label: label.into(),
        score: 0.9,
        bbox: [0; 4],
        centroid: Vec3::new(at[0], at[1], 0.05),
        size: Vec3::splat(0.08),
        footprint: None,
        points: vec![],
        f_img: hist(rgb),
        colour: None,
        f_txt: vec![],
        observed_at: 0.0,
        gt_id: None,
    }
}

fn frame(n: u64, t: f64, nodes: Vec<Node>, spatial: Vec<(u64, Relation, u64)>) -> FrameGraph {
    FrameGraph {
        frame: n,
        capture_time: t,
        latency: 0.5,
        nodes,
        temporal: vec![],
        spatial: spatial
            .into_iter()
            .map(|(a, r, b)| SpatialEdge {
                subject: TrackId(a),
                relation: r,
                object: TrackId(b),
                proposed: false,
            })
            .collect(),
        skipped: vec![],
        unseen: vec![],
        camera: None,
    }
}

/// The plan of a decision to act (panics on an abstention).
fn act(d: Decision) -> Plan {
    match d {
        Decision::Act(p) => p,
        Decision::Abstain(a) => panic!("abstained: {a:?}"),
    }
}

fn picked(p: &stovsg_planner::Plan) -> (TrackId, Vec3) {
    match &p.actions[0] {
        Action::Pick {
            target, centroid, ..
        } => (*target, *centroid),
        a => panic!("first action is {a:?}"),
    }
}

/// Issued at 1.0 s (the operator then saw frame 0, which arrived at 0.5 s); received at 2.0 s
/// (the newest frame, 1, arrived at 1.5 s).
fn plans(g: &SceneGraph, instruction: &str) -> (Plan, Decision) {
    let aware = act(GroundedPlanner::new(Mode::LatencyAware)
        .plan(g, instruction, 1.0, 2.0)
        .unwrap());
    let naive = GroundedPlanner::new(Mode::Naive)
        .plan(g, instruction, 1.0, 2.0)
        .unwrap();
    (aware, naive)
}

#[test]
fn target_occluded_after_issue() {
    // Frame 1: the red mug is hidden; only the blue one is seen.
    let g = SceneGraph::new(vec![
        frame(
            0,
            0.0,
            vec![
                node(1, "mug", [0.4, 0.1], RED),
                node(2, "mug", [0.5, -0.2], BLUE),
            ],
            vec![],
        ),
        frame(1, 1.0, vec![node(2, "mug", [0.5, -0.2], BLUE)], vec![]),
    ]);
    let (aware, naive) = plans(&g, "Pick up the red mug");
    // Latency-aware: the red mug, at its last known pose.
    assert_eq!(picked(&aware), (TrackId(1), Vec3::new(0.4, 0.1, 0.05)));
    // Naive: there is no red mug in the newest frame.
    assert!(
        matches!(&naive, Decision::Abstain(a) if a.reason == AbstainReason::NotFound),
        "{naive:?}"
    );
}

#[test]
fn target_moved_after_issue() {
    // "the mug next to the bowl": after issue, mug 1 is carried away and mug 2 put by the bowl.
    let g = SceneGraph::new(vec![
        frame(
            0,
            0.0,
            vec![
                node(1, "mug", [0.4, 0.1], RED),
                node(2, "mug", [0.6, -0.3], RED),
                node(3, "bowl", [0.4, 0.2], BLUE),
            ],
            vec![(1, Relation::NextTo, 3)],
        ),
        frame(
            1,
            1.0,
            vec![
                node(1, "mug", [0.3, -0.3], RED),
                node(2, "mug", [0.45, 0.2], RED),
                node(3, "bowl", [0.4, 0.2], BLUE),
            ],
            vec![(2, Relation::NextTo, 3)],
        ),
    ]);
    let (aware, naive) = plans(&g, "grab the mug next to the bowl");
    // Latency-aware: mug 1, where it is now.
    assert_eq!(picked(&aware), (TrackId(1), Vec3::new(0.3, -0.3, 0.05)));
    assert_eq!(picked(&act(naive)).0, TrackId(2));
}

#[test]
fn same_class_lookalike_added_after_issue() {
    // After issue a second red mug appears (listed first in the newest frame).
    let g = SceneGraph::new(vec![
        frame(0, 0.0, vec![node(1, "mug", [0.4, 0.1], RED)], vec![]),
        frame(
            1,
            1.0,
            vec![
                node(7, "mug", [0.55, -0.1], RED),
                node(1, "mug", [0.4, 0.1], RED),
            ],
            vec![],
        ),
    ]);
    let (aware, naive) = plans(&g, "take the red mug");
    assert_eq!(picked(&aware).0, TrackId(1));
    assert_eq!(picked(&act(naive)).0, TrackId(7));
}

#[test]
fn landmark_moved_after_issue() {
    // The paper's demo: "grasp the orange next to the hand, then place it in the hand"; the hand
    // moves from orange B to orange A after the command is issued.
    let g = SceneGraph::new(vec![
        frame(
            0,
            0.0,
            vec![
                node(1, "orange", [0.5, 0.2], ORANGE),
                node(2, "orange", [0.5, -0.2], ORANGE),
                node(5, "hand", [0.5, -0.12], SKIN),
            ],
            vec![(2, Relation::NextTo, 5)],
        ),
        frame(
            1,
            1.0,
            vec![
                node(1, "orange", [0.5, 0.2], ORANGE),
                node(2, "orange", [0.5, -0.2], ORANGE),
                node(5, "hand", [0.5, 0.12], SKIN),
            ],
            vec![(1, Relation::NextTo, 5)],
        ),
    ]);
    let (aware, naive) = plans(
        &g,
        "Grasp the orange next to the hand, then place it in the hand",
    );
    assert_eq!(picked(&aware).0, TrackId(2));
    // The destination is the hand where it is now.
    match &aware.actions[1] {
        Action::Place {
            destination:
                Destination::Object {
                    track,
                    centroid,
                    relation,
                    ..
                },
        } => {
            assert_eq!((*track, *relation), (TrackId(5), PlaceRelation::In));
            assert!((centroid.y - 0.12).abs() < 1e-6);
        }
        a => panic!("{a:?}"),
    }
    assert_eq!(picked(&act(naive)).0, TrackId(1));
    validate(
        &aware,
        &[TrackId(1), TrackId(2), TrackId(5)],
        &Workspace::default(),
    )
    .unwrap();
}

#[test]
fn instruction_families_ground_alike() {
    let mut g = SceneGraph::new(vec![frame(
        0,
        0.0,
        vec![
            node(1, "mug", [0.4, 0.1], RED),
            node(2, "coffee mug", [0.5, -0.2], BLUE),
            node(3, "bowl", [0.4, 0.3], BLUE),
            Node {
                size: Vec3::new(0.3, 0.2, 0.012),
                ..node(4, "tray", [0.6, 0.0], BLUE)
            },
            Node {
                size: Vec3::splat(0.03),
                ..node(6, "ball", [0.3, 0.0], RED)
            },
            node(8, "ball", [0.35, -0.1], RED),
        ],
        vec![(1, Relation::LeftOf, 2)],
    )]);
    g.aliases = [("bowl".to_string(), vec!["basin".to_string()])].into();
    for mode in [Mode::LatencyAware, Mode::Naive] {
        let p = GroundedPlanner::new(mode);
        for (instruction, track) in [
            ("pick up the blue mug", 2),
            ("grasp the red coffee mug", 1),
            ("Grab the mug left of the blue mug", 1),
            ("fetch the small ball", 6),
            ("collect the big ball", 8),
            ("take the coffee mug and put it on the tray", 2),
            ("move the red mug into the bowl", 1),
            ("drop the blue mug in the bowl", 2),
            ("Put the blue mug on the tray", 2),
            ("move the small ball in the bowl", 6),
            ("Put the mug left of the blue mug in the basin", 1),
        ] {
            let plan = act(p
                .plan(&g, instruction, 1.0, 1.0)
                .unwrap_or_else(|e| panic!("{instruction}: {e}")));
            assert_eq!(picked(&plan).0, TrackId(track), "{instruction}");
        }
        // A place verb's last "in"/"on" starts the destination, named by its label or an alias.
        for (instruction, dest, relation) in [
            ("Put the red mug in the basin", 3, PlaceRelation::In),
            ("put the blue mug on the tray", 4, PlaceRelation::On),
            (
                "Move the mug left of the blue mug in the bowl",
                3,
                PlaceRelation::In,
            ),
        ] {
            let plan = act(p.plan(&g, instruction, 1.0, 1.0).unwrap());
            assert!(
                matches!(
                    &plan.actions[1],
                    Action::Place {
                        destination: Destination::Object { track, relation: r, .. }
                    } if *track == TrackId(dest) && *r == relation
                ),
                "{instruction}: {:?}",
                plan.actions
            );
        }
        let plan = act(p
            .plan(&g, "take the coffee mug and put it on the tray", 1.0, 1.0)
            .unwrap());
        assert!(matches!(
            &plan.actions[1],
            Action::Place {
                destination: Destination::Object {
                    track: TrackId(4),
                    relation: PlaceRelation::On,
                    ..
                }
            }
        ));
        assert!(p.plan(&g, "sing a song", 1.0, 1.0).is_err());
        // Nothing matches: an abstention, not an error.
        assert!(matches!(
            p.plan(&g, "pick up the giraffe", 1.0, 1.0),
            Ok(Decision::Abstain(a)) if a.reason == AbstainReason::NotFound
        ));
        // Before the capture no planner has a frame; at 0.1 s the operator still has none (the
        // frame reaches them at 0.5 s), while the robot, where the naive planner grounds, has it.
        assert!(p.plan(&g, "pick up the mug", -0.1, -0.1).is_err());
        assert_eq!(
            p.plan(&g, "pick up the mug", 0.1, 0.1).is_err(),
            mode == Mode::LatencyAware
        );
    }
    // Through the trait, plans come validated.
    use stovsg_planner::{PlanRequest, Planner};
    let mut p = GroundedPlanner::new(Mode::LatencyAware);
    let req = PlanRequest {
        instruction: "pick up the blue mug",
        issued_at: 1.0,
        received_at: 1.0,
        graph: &g,
        frames_png: &[],
    };
    assert_eq!(
        picked(&act(Planner::plan(&mut p, &req).unwrap())).0,
        TrackId(2)
    );
    assert_eq!(Planner::name(&p), "grounded-latencyaware");
}

#[test]
fn temporal_words_pick_the_one_that_moved() {
    // Two red mugs; mug 3 was slid 20 cm before the command.
    let g = SceneGraph::new(vec![
        frame(
            0,
            0.0,
            vec![
                node(1, "mug", [0.4, 0.1], RED),
                node(3, "mug", [0.5, -0.3], RED),
            ],
            vec![],
        ),
        frame(
            1,
            0.4,
            vec![
                node(1, "mug", [0.4, 0.1], RED),
                node(3, "mug", [0.5, -0.1], RED),
            ],
            vec![],
        ),
    ]);
    for mode in [Mode::LatencyAware, Mode::Naive] {
        let p = act(GroundedPlanner::new(mode)
            .plan(&g, "grab the mug that just moved", 1.0, 2.0)
            .unwrap());
        assert_eq!(picked(&p).0, TrackId(3), "{mode:?}");
    }
}

/// Frame 0 (seen by the operator) has the red mug (track 1) and a bowl; in frames 1 and 2 the
/// robot's depth sees the mug's place empty (`vacated`), and `others` are in view.
fn removed_mug(others: Vec<Node>, evidence: Visibility) -> SceneGraph {
    let mut frames = vec![frame(
        0,
        0.0,
        vec![
            node(1, "mug", [0.4, 0.1], RED),
            node(5, "bowl", [0.5, 0.3], BLUE),
        ],
        vec![],
    )];
    for (n, t) in [(1, 0.2), (2, 0.4)] {
        let mut nodes = vec![node(5, "bowl", [0.5, 0.3], BLUE)];
        nodes.extend(others.clone());
        let mut f = frame(n, t, nodes, vec![]);
        f.unseen.push(Unseen {
            track: TrackId(1),
            visibility: evidence,
        });
        frames.push(f);
    }
    SceneGraph::new(frames)
}

#[test]
fn a_removed_referent_is_abstained_on_unless_its_class_is_still_there() {
    let instruction = "pick up the red mug and put it in the bowl";
    let aware = GroundedPlanner::new(Mode::LatencyAware);
    // Taken away: its place is seen empty in the newest two frames, nothing else is a mug.
    let g = removed_mug(vec![node(7, "ball", [0.3, -0.2], RED)], Visibility::Vacated);
    match aware.plan(&g, instruction, 0.6, 0.5).unwrap() {
        Decision::Abstain(a) => {
            assert_eq!(a.reason, AbstainReason::NotFound);
            assert!(
                a.detail.contains("track 1") && a.detail.contains("empty"),
                "{}",
                a.detail
            );
        }
        d => panic!("acted on a removed mug: {d:?}"),
    }
    // Hidden behind something instead: its last known place is still the answer.
    let g = removed_mug(vec![], Visibility::Occluded);
    let p = act(aware.plan(&g, instruction, 0.6, 0.5).unwrap());
    assert_eq!(picked(&p).0, TrackId(1));
    // By 0.3 s only one empty frame had been captured: not yet evidence enough.
    let g = removed_mug(vec![], Visibility::Vacated);
    assert_eq!(
        picked(&act(aware.plan(&g, instruction, 0.6, 0.3).unwrap())).0,
        TrackId(1)
    );
    // Another red mug in view stands in for it, and the note says so.
    let g = removed_mug(vec![node(9, "mug", [0.3, -0.2], RED)], Visibility::Vacated);
    let p = act(aware.plan(&g, instruction, 0.6, 0.5).unwrap());
    assert_eq!(picked(&p).0, TrackId(9));
    assert!(
        p.grounding[0].why.contains("in its stead"),
        "{}",
        p.grounding[0].why
    );
    // A larger red mug the operator saw beside it is not what "the small red mug" meant: when
    // the small one is taken away, abstain rather than take the other.
    let big = || Node {
        size: Vec3::splat(0.12),
        ..node(8, "mug", [0.3, -0.2], RED)
    };
    let mut g = removed_mug(vec![big()], Visibility::Vacated);
    g.frames[0].nodes.push(big());
    let small = "pick up the small red mug and put it in the bowl";
    assert_eq!(
        picked(&act(aware.plan(&g, small, 0.6, 0.3).unwrap())).0,
        TrackId(1)
    );
    match aware.plan(&g, small, 0.6, 0.5).unwrap() {
        Decision::Abstain(a) => assert_eq!(a.reason, AbstainReason::NotFound),
        d => panic!("took the mug the operator did not mean: {d:?}"),
    }
}

#[test]
fn notes_state_the_matched_label_and_its_score() {
    let g = SceneGraph::new(vec![frame(
        0,
        0.0,
        vec![
            node(1, "mug", [0.4, 0.1], RED),
            node(5, "bowl", [0.5, 0.3], BLUE),
        ],
        vec![],
    )]);
    let p = act(GroundedPlanner::new(Mode::LatencyAware)
        .plan(&g, "pick up the mug and put it in the bowl", 1.0, 1.0)
        .unwrap());
    assert_eq!(p.grounding.len(), 2);
    assert!(
        p.grounding[0]
            .why
            .starts_with("`mug` matched track label `mug` (similarity 1.00)"),
        "{}",
        p.grounding[0].why
    );
    assert!(
        p.grounding[1]
            .why
            .contains("track label `bowl` (similarity 1.00)"),
        "{}",
        p.grounding[1].why
    );
}

#[test]
fn a_missing_referent_abstains_and_an_alias_grounds_on_its_label() {
    // A banana and an orange; the detector's vocabulary says "tangerine" is the orange.
    let mut g = SceneGraph::new(vec![frame(
        0,
        0.0,
        vec![
            node(1, "banana", [0.4, 0.1], ORANGE),
            node(2, "orange", [0.5, -0.2], ORANGE),
        ],
        vec![],
    )]);
    g.aliases
        .insert("orange".into(), vec!["tangerine".into(), "mandarin".into()]);
    g.aliases.insert("banana".into(), vec![]);
    for mode in [Mode::LatencyAware, Mode::Naive] {
        let p = GroundedPlanner::new(mode);
        // No apple: the planner does not ground "apple" on another class.
        match p.plan(&g, "pick up the apple", 1.0, 1.0).unwrap() {
            Decision::Abstain(a) => {
                assert_eq!(a.reason, AbstainReason::NotFound, "{a:?}");
                assert!(a.detail.contains("floor"), "{}", a.detail);
            }
            Decision::Act(p) => panic!("grounded a missing apple: {p:?}"),
        }
        // The alias: the orange, whatever the encoder thinks of the word.
        let plan = act(p.plan(&g, "pick up the tangerine", 1.0, 1.0).unwrap());
        assert_eq!(picked(&plan).0, TrackId(2));
        assert!(
            plan.grounding[0]
                .why
                .contains("matched track label `orange` (similarity 1.00)"),
            "{}",
            plan.grounding[0].why
        );
    }
    // Two labels the referent matches about as well: ambiguous, not a guess.
    let t = stovsg_planner::ClassThresholds {
        floor: 0.5,
        margin: 0.1,
    };
    let ranked = vec![("cup".to_string(), 0.7), ("mug".to_string(), 0.65)];
    assert!(matches!(
        t.decide(&ranked),
        stovsg_planner::ClassDecision::Ambiguous(..)
    ));
    let ranked = vec![("mug".to_string(), 0.99), ("cup".to_string(), 0.97)];
    assert_eq!(
        t.decide(&ranked),
        stovsg_planner::ClassDecision::Match("mug".into()),
        "an exact match needs no margin"
    );
}

#[test]
fn a_target_wider_than_the_gripper_is_abstained_on_before_moving() {
    // A 9 cm box (8.5 cm stroke, 5 mm to spare): cannot grasp; a 6 cm one: a plan.
    let wide = Node {
        size: Vec3::new(0.09, 0.12, 0.05),
        ..node(1, "box", [0.4, 0.1], BLUE)
    };
    let narrow = Node {
        size: Vec3::new(0.06, 0.12, 0.05),
        ..node(2, "block", [0.5, -0.1], RED)
    };
    let g = SceneGraph::new(vec![frame(0, 0.0, vec![wide, narrow], vec![])]);
    let mut p = GroundedPlanner::new(Mode::LatencyAware);
    p.gripper = Some(stovsg_planner::GraspFit {
        max_width: 0.085,
        margin: 0.005,
    });
    match p.plan(&g, "pick up the box", 1.0, 1.0).unwrap() {
        Decision::Abstain(a) => {
            assert_eq!(a.reason, AbstainReason::CannotGrasp, "{a:?}");
            assert!(a.detail.contains("wider than the gripper"), "{}", a.detail);
            assert!(a.detail.contains("0.090 m"), "{}", a.detail);
        }
        Decision::Act(p) => panic!("planned to grasp a box wider than the stroke: {p:?}"),
    }
    let plan = act(p.plan(&g, "pick up the block", 1.0, 1.0).unwrap());
    assert_eq!(picked(&plan).0, TrackId(2));
}

#[test]
fn colour_words_are_judged_by_the_mean_colour_of_the_pixels() {
    // A shaded red block's pixels fall in histogram bins whose centres average to orange; its
    // pixels' mean colour is red. A blue block next to it is blue by both.
    let mut shaded = vec![0.0f32; 64];
    for (k, v) in [(32, 0.19f32), (36, 0.7), (53, 0.64)] {
        shaded[k] = v;
    }
    let block = Node {
        f_img: shaded.clone(),
        colour: Some([186, 76, 68]),
        ..node(1, "block", [0.4, 0.1], RED)
    };
    let blue = Node {
        colour: Some(BLUE),
        ..node(2, "block", [0.5, -0.1], BLUE)
    };
    let g = SceneGraph::new(vec![frame(0, 0.0, vec![block.clone(), blue], vec![])]);
    let p = GroundedPlanner::new(Mode::Naive);
    for (instruction, track) in [("pick up the red block", 1), ("pick up the blue block", 2)] {
        assert_eq!(
            picked(&act(p.plan(&g, instruction, 1.0, 1.0).unwrap())).0,
            TrackId(track),
            "{instruction}"
        );
    }
    // By the histogram alone the red block reads orange, so "red" finds none.
    let mut g = g;
    g.frames[0].nodes[0].colour = None;
    assert!(matches!(
        p.plan(&g, "pick up the red block", 1.0, 1.0),
        Ok(Decision::Abstain(_))
    ));
}

#[test]
fn size_words_compare_each_track_over_its_recent_views() {
    // The small ball (3 cm) reads larger than the big one (8 cm) in the newest frame alone, as a
    // noisy box can; over its views it is the smaller.
    let frames: Vec<FrameGraph> = (0..5)
        .map(|k| {
            let small = if k == 4 { 0.09 } else { 0.03 };
            frame(
                k,
                0.1 * k as f64,
                vec![
                    Node {
                        size: Vec3::splat(small),
                        ..node(6, "ball", [0.3, 0.0], RED)
                    },
                    node(8, "ball", [0.35, -0.1], RED),
                ],
                vec![],
            )
        })
        .collect();
    let g = SceneGraph::new(frames);
    let p = GroundedPlanner::new(Mode::Naive);
    for (instruction, track) in [("fetch the small ball", 6), ("fetch the big ball", 8)] {
        assert_eq!(
            picked(&act(p.plan(&g, instruction, 1.0, 1.0).unwrap())).0,
            TrackId(track),
            "{instruction}"
        );
    }
}
