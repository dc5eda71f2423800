//! Scenarios end to end: file validation, the closed loop, determinism, failures inside a sweep.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use stovsg_perception::learned::{Encoders, TextChoice};

use stovsg_episode::{EpisodeSpec, Outcome, PlannerChoice, run_episode};
use stovsg_scenario::Scenario;
use stovsg_sweep::suite::{self, Overrides};
use stovsg_sweep::{self as sweep, Shard};

fn workcell() -> PathBuf {
    stovsg_tests::repo_root().join("assets/scenes/workcell.toml")
}

fn scenario_text(body: &str) -> String {
    format!(
        "[scenario]\nname = \"t\"\nfamily = \"occlusion\"\nscene = \"{}\"\nseed = 3\n{body}",
        workcell().display()
    )
}

const GOOD: &str = r#"
[[object]]
name = "target"
kind = "block_red"
position = [0.46, -0.12]

[[object]]
name = "bowl"
kind = "bowl_white"
position = [0.30, 0.05]

[operator]
instruction = "Pick up the red block and put it in the bowl"
seen_for = 1.0
target = "target"
destination = "bowl"
"#;

fn load(dir: &Path, body: &str) -> Result<Scenario, String> {
    let p = dir.join("scenario.toml");
    std::fs::write(&p, scenario_text(body)).unwrap();
    Scenario::load(&p).map_err(|e| e.to_string())
}

#[test]
fn bad_scenario_files_are_rejected_with_precise_messages() {
    let dir = tempfile::tempdir().unwrap();
    load(dir.path(), GOOD).expect("the good file loads");
    let cases = [
        (
            GOOD.replace("kind = \"block_red\"", "kind = \"block_purple\""),
            // Lines 1–5 are the header, GOOD starts with a blank line: `kind` is line 9, column 8.
            vec![
                "scenario.toml:9:8",
                "object[0].kind",
                "unknown object `block_purple`",
            ],
        ),
        (
            format!("{GOOD}\n[[event]]\ntype = \"remove\"\nobject = \"target\"\nat = -1.0\n"),
            vec!["event[0].at", "before time 0", "-1.000 s"],
        ),
        (
            GOOD.replace("target = \"target\"", "target = \"mug\""),
            vec!["operator.target", "the target `mug` is not in the scene"],
        ),
        (
            format!("{GOOD}\n[link]\ndownlink = {{ model = \"fixed\", latency = -0.5 }}\n"),
            vec!["link.downlink", "latency", "-0.5 must be in [0, 60]"],
        ),
        (
            format!(
                "{GOOD}\n[[event]]\ntype = \"move\"\nobject = \"nothing\"\nat = 1.0\npath = [[0.4, 0.0]]\nspeed = 0.2\n"
            ),
            vec!["event[0].object", "no object `nothing`"],
        ),
        (
            format!("{GOOD}\n[[event]]\ntype = \"move\"\nobject = \"target\"\nat = 1.0\n"),
            vec!["event[0].path", "needs a `path`"],
        ),
    ];
    for (body, needles) in cases {
        let err = load(dir.path(), &body).expect_err("must be rejected");
        for n in needles {
            assert!(err.contains(n), "expected `{n}` in: {err}");
        }
        assert!(err.contains("scenario.toml:"), "{err}");
    }
}

#[test]
fn the_built_in_occlusion_scenario_separates_the_planners_and_repeats_byte_for_byte() {
    let path = stovsg_tests::repo_root().join("assets/scenarios/occlusion_after_command.toml");
    let s = Arc::new(Scenario::load(&path).unwrap());
    // The default encoders (MiniLM once scripts/fetch_models.sh has run).
    let encoders = Encoders::load(&TextChoice::Auto, None).unwrap();
    let spec = |planner| EpisodeSpec {
        scenario: s.clone(),
        planner,
        latency: None,
        seed: None,
        index: 0,
        record: None,
        encoders: encoders.clone(),
        detector: Default::default(),
        rerun: None,
        bag: None,
        full_frames: false,
    };
    let aware = run_episode(&spec(PlannerChoice::Grounded));
    let m = &aware.record.metrics;
    // Latency-aware: the hidden block is grounded, held and put in the bowl (the bowl is dragged
    // on the way out: see tests/outcomes.rs, which asserts the collateral).
    assert!(
        m.grounding.correct == Some(true)
            && m.grasp.instance.as_deref() == Some("target")
            && m.placement.ok == Some(true),
        "latency-aware: {m:#?}"
    );
    // The board hides the red block before the command lands: grounding at arrival finds none,
    // and the naive planner abstains where the scenario expects action.
    let naive = run_episode(&spec(PlannerChoice::Naive));
    assert_eq!(naive.record.metrics.outcome, Outcome::AbstainedWrongly);
    assert!(!naive.record.metrics.success);
    let again = run_episode(&spec(PlannerChoice::Grounded));
    assert_eq!(
        serde_json::to_string(&aware.record).unwrap(),
        serde_json::to_string(&again.record).unwrap(),
        "the same seed must give the same JSON line"
    );
}

/// A suite file named by a relative path (as a user types `stovsg sweep --suite my.toml`) finds
/// the scene its generated variants are built on, and gives the episodes the same file named by
/// its absolute path gives.
#[test]
fn a_suite_named_by_a_relative_path_gives_the_same_episodes() {
    // Integration tests run in the `tests` crate's folder.
    let relative = "../assets/scenarios/smoke.toml";
    assert!(Path::new(relative).is_file());
    let absolute = std::path::absolute(relative).unwrap();
    let load = |suite: &str| {
        suite::load(suite, &Overrides::default(), &Encoders::lexical())
            .unwrap_or_else(|e| panic!("{suite}: {e}"))
    };
    let (r, a) = (load(relative), load(&absolute.display().to_string()));
    assert!(r.episodes.len() >= 20, "{}", r.episodes.len());
    assert_eq!(r.episodes.len(), a.episodes.len());
    for (x, y) in r.episodes.iter().zip(&a.episodes) {
        assert_eq!(x.scenario.text, y.scenario.text, "episode {}", x.index);
    }
}

#[test]
fn a_failure_inside_one_episode_is_recorded_and_the_sweep_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("a_good.toml"), scenario_text(GOOD)).unwrap();
    // Valid at its own link, but at 5 s the event anchored to what the operator saw would start
    // before time 0: that episode fails at set-up, the other still runs.
    let bad = GOOD.replace("seen_for = 1.0", "issue_time = 2.0")
        + "\n[[event]]\ntype = \"remove\"\nobject = \"bowl\"\nfrom = \"seen\"\nat = 0.05\n";
    std::fs::write(dir.path().join("b_bad.toml"), scenario_text(&bad)).unwrap();
    let s = suite::load(
        &dir.path().display().to_string(),
        &Overrides {
            planners: Some(vec!["naive".into()]),
            latencies: Some(vec![5.0]),
            seeds: None,
            ..Default::default()
        },
        &Encoders::lexical(),
    )
    .unwrap();
    assert_eq!(s.episodes.len(), 2);
    let (records, _) = sweep::run(&s, Shard::all(), 2, &|_| {}).unwrap();
    assert_eq!(records.len(), 2);
    let bad = records
        .iter()
        .find(|r| r.config.source.ends_with("b_bad.toml"))
        .unwrap();
    assert_eq!(bad.metrics.outcome, Outcome::Error);
    let detail = bad.metrics.outcome_detail.as_deref().unwrap_or("");
    assert!(
        detail.contains("event[0].at") && detail.contains("before time 0"),
        "{detail}"
    );
    let good = records
        .iter()
        .find(|r| r.config.source.ends_with("a_good.toml"))
        .unwrap();
    assert_ne!(good.metrics.outcome, Outcome::Error, "{:?}", good.metrics);
    assert!(
        good.metrics.graph.frames > 50,
        "the good episode ran its loop"
    );
}

/// Validation knows time: an object rising into a spot another rests on at t = 0 is accepted
/// when the other has left by then (taken away, or moved elsewhere, ending before on the same or
/// an earlier anchor), and refused when it is still there, or might be at some latency.
#[test]
fn an_object_may_rise_into_a_spot_only_once_it_is_vacated() {
    let dir = tempfile::tempdir().unwrap();
    // A second block in the target's spot, rising at `appear` (anchor, s).
    let with = |leave: &str, appear: &str| {
        let objects = GOOD.replace(
            "[operator]",
            "[[object]]\nname = \"newcomer\"\nkind = \"block_blue\"\nposition = [0.47, -0.11]\n\n[operator]",
        );
        format!("{objects}{leave}\n[[event]]\ntype = \"appear\"\nobject = \"newcomer\"\n{appear}\n")
    };
    let remove = "\n[[event]]\ntype = \"remove\"\nobject = \"target\"\nat = 0.5\nduration = 0.4\n";
    let slide = |from: &str| {
        format!(
            "\n[[event]]\ntype = \"move\"\nobject = \"target\"\nfrom = \"{from}\"\nat = 0.2\npath = [[0.70, 0.20]]\nspeed = 0.5\n"
        )
    };
    // Taken away by 0.9 s, rising at 1.0 s.
    load(dir.path(), &with(remove, "at = 1.0")).expect("rises after the removal");
    // Slid 0.40 m at 0.5 m/s from 0.2 s (ends 1.0 s) on `start`; rising at seen + 1.0 s.
    load(
        dir.path(),
        &with(&slide("start"), "from = \"seen\"\nat = 1.0"),
    )
    .expect("rises after the move, on a later anchor");
    let refused = [
        // Rising while the removal is still under way.
        with(remove, "at = 0.6"),
        // Never vacated.
        with("", "at = 1.0"),
        // The move is anchored to the arrival, which comes after `seen` at any latency.
        with(&slide("arrival"), "from = \"seen\"\nat = 1.0"),
        // A move that ends on the same spot does not vacate it.
        with(
            "\n[[event]]\ntype = \"move\"\nobject = \"target\"\nat = 0.2\npath = [[0.60, -0.12], [0.46, -0.12]]\nspeed = 0.5\n",
            "at = 3.0",
        ),
    ];
    for body in refused {
        let err = load(dir.path(), &body).expect_err("must be refused");
        assert!(
            err.contains("object[2].position")
                && err.contains("`newcomer` at (0.470, -0.110) overlaps `target`"),
            "{err}"
        );
    }
}

#[test]
fn positions_are_checked_against_the_table_and_each_other_and_keys_point_at_their_line() {
    let dir = tempfile::tempdir().unwrap();
    // Lines 1–5 are the header and GOOD starts with a blank line: the target's `position` is
    // line 10, the bowl's line 15.
    let cases = [
        (
            GOOD.replace("position = [0.46, -0.12]", "position = [2.5, -0.12]"),
            vec![
                "scenario.toml:10:",
                "object[0].position",
                "(2.500, -0.120) is off the table",
                "give [x, y, z]",
            ],
        ),
        (
            GOOD.replace("position = [0.30, 0.05]", "position = [0.48, -0.10]"),
            vec![
                "scenario.toml:15:",
                "object[1].position",
                "`bowl` at (0.480, -0.100) overlaps `target`",
            ],
        ),
        (
            // A misspelled key: the error points at its own line (line 11), not its table's.
            GOOD.replace(
                "position = [0.46, -0.12]",
                "position = [0.46, -0.12]\nrpyy = [0, 0, 1]",
            ),
            vec!["scenario.toml:11:1", "unknown field `rpyy`"],
        ),
        (
            format!(
                "{GOOD}\n[[event]]\ntype = \"move\"\nobject = \"target\"\nat = 1.0\npath = [[0.4]]\nspeed = 0.2\n"
            ),
            vec!["event[0].path[0]", "expected [x, y]"],
        ),
    ];
    for (body, needles) in cases {
        let err = load(dir.path(), &body).expect_err("must be rejected");
        for n in needles {
            assert!(err.contains(n), "expected `{n}` in: {err}");
        }
        // The file and the field are named once.
        assert_eq!(err.matches("scenario.toml").count(), 1, "{err}");
    }
    // Objects raised off the table ([x, y, z]) are not checked: boards, hidden objects.
    load(
        dir.path(),
        &format!("{GOOD}\n[[object]]\nname = \"board\"\nkind = \"panel\"\nposition = [1.4, 0.0, 0.5]\nbody = \"kinematic\"\n"),
    )
    .expect("an object placed by its centre loads anywhere");
}

#[test]
fn a_move_keeps_the_object_turned_as_it_is_and_resting_on_the_table() {
    // A banana lying on its side slides along the table: its height stays that of the banana
    // on its side, not of the banana standing on end.
    let dir = tempfile::tempdir().unwrap();
    let body = GOOD.replace(
        "kind = \"block_red\"\nposition = [0.46, -0.12]",
        "kind = \"banana\"\nposition = [0.46, -0.12]\nrpy = [1.5708, 0.0, 0.4]",
    ) + "\n[[event]]\ntype = \"move\"\nobject = \"target\"\nat = 0.1\npath = [[0.50, -0.20]]\nspeed = 0.1\n";
    let s = load(dir.path(), &body).unwrap();
    let (down, up) = stovsg_episode::episode_link(&s, None);
    let scene = s.build(&down, &up).unwrap();
    let banana = scene.objects.iter().find(|o| o.name == "target").unwrap();
    let track = banana.motion.as_ref().expect("the move is scripted");
    let z0 = banana.pose.translation.z;
    for (t, pose) in track.keys() {
        assert!(
            (pose.translation.z - z0).abs() < 1e-4,
            "at {t:.2} s the banana is at z = {} (rests at {z0})",
            pose.translation.z
        );
        assert!(pose.rotation.angle_between(banana.pose.rotation) < 1e-4);
    }
    let end = track.keys().last().unwrap().1.translation;
    assert!((end.x - 0.50).abs() < 1e-5 && (end.y + 0.20).abs() < 1e-5);
}

#[test]
fn a_move_with_a_turn_ends_turned_about_the_vertical_and_still_resting() {
    // The banana lying on its side slides and turns by 0.8 rad: it stays lying at its height and
    // ends turned by the whole turn about the vertical.
    let dir = tempfile::tempdir().unwrap();
    let body = GOOD.replace(
        "kind = \"block_red\"\nposition = [0.46, -0.12]",
        "kind = \"banana\"\nposition = [0.46, -0.12]\nrpy = [1.5708, 0.0, 0.4]",
    ) + "\n[[event]]\ntype = \"move\"\nobject = \"target\"\nat = 0.1\npath = [[0.48, -0.16], [0.50, -0.20]]\nspeed = 0.1\nturn = 0.8\n";
    let s = load(dir.path(), &body).unwrap();
    let (down, up) = stovsg_episode::episode_link(&s, None);
    let scene = s.build(&down, &up).unwrap();
    let banana = scene.objects.iter().find(|o| o.name == "target").unwrap();
    let keys = banana.motion.as_ref().expect("the move is scripted").keys();
    let z0 = banana.pose.translation.z;
    for (t, pose) in keys {
        assert!(
            (pose.translation.z - z0).abs() < 1e-4,
            "at {t:.2} s: z {}",
            pose.translation.z
        );
    }
    let end = keys.last().unwrap().1.rotation;
    let expected = glam::Quat::from_rotation_z(0.8) * banana.pose.rotation;
    assert!(end.angle_between(expected) < 1e-4);
    // Halfway along the path (the first of two waypoints), half the turn.
    let mid = keys[keys.len() - 2].1.rotation;
    assert!(mid.angle_between(glam::Quat::from_rotation_z(0.4) * banana.pose.rotation) < 1e-4);
    // A turn on an event that does not move is refused, naming the field.
    let bad = GOOD.to_string()
        + "\n[[object]]\nname = \"board\"\nkind = \"panel\"\nposition = [1.4, 0.0, 0.5]\nbody = \"kinematic\"\n\n[[event]]\ntype = \"occlude\"\nobject = \"board\"\ntarget = \"target\"\nat = 0.1\nturn = 0.5\n";
    let err = load(dir.path(), &bad).expect_err("turn on an occlusion");
    assert!(err.contains("event[0].turn"), "{err}");
}

#[test]
fn an_occluder_shifted_across_the_line_of_sight_hides_part_of_the_target() {
    // A forearm lying across the line of sight (rpy roll 90°), on it and shifted 5 cm up.
    let dir = tempfile::tempdir().unwrap();
    let with = |shift: &str| {
        GOOD.to_string()
            + "\n[[object]]\nname = \"arm\"\nkind = \"forearm\"\nposition = [1.4, 0.0, 0.5]\nrpy = [1.5708, 0.0, 0.0]\nbody = \"kinematic\"\n\n[[event]]\ntype = \"occlude\"\nobject = \"arm\"\ntarget = \"target\"\nat = 0.1\nfraction = 0.4\n"
            + shift
    };
    let end = |body: &str| {
        let s = load(dir.path(), body).unwrap();
        let (down, up) = stovsg_episode::episode_link(&s, None);
        let scene = s.build(&down, &up).unwrap();
        let camera = scene.camera.world_from_camera.translation;
        let target = scene
            .objects
            .iter()
            .find(|o| o.name == "target")
            .unwrap()
            .pose;
        let arm = scene.objects.iter().find(|o| o.name == "arm").unwrap();
        let pose = *arm
            .motion
            .as_ref()
            .unwrap()
            .keys()
            .last()
            .map(|(_, p)| p)
            .unwrap();
        (camera, target.translation, pose)
    };
    let (camera, c, on) = end(&with(""));
    let ray = (camera - c).normalize();
    // On the line of sight, 40 % of the way, its length (body z) across it and level.
    assert!((on.translation - (c + (camera - c) * 0.4)).length() < 1e-4);
    let axis = on.rotation * glam::Vec3::Z;
    assert!(
        axis.dot(ray).abs() < 1e-4 && axis.z.abs() < 1e-4,
        "{axis:?}"
    );
    let (_, _, up) = end(&with("shift = 0.05\n"));
    let d = up.translation - on.translation;
    // Up across the line of sight: as much up as the camera's elevation leaves (cos 40° here).
    assert!(
        (d.length() - 0.05).abs() < 1e-4 && d.dot(ray).abs() < 1e-4,
        "{d:?}"
    );
    assert!(
        (d.z - 0.05 * (1.0 - ray.z * ray.z).sqrt()).abs() < 1e-4,
        "{d:?}"
    );
}
