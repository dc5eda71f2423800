//! Physics ground truth: determinism, resting contacts, scripted kinematic motion.

use stovsg_sim::{InstanceId, Scene, SimWorld};
use stovsg_tests::{small_scene, tabletop, temp_scene};

#[test]
fn physics_is_deterministic_and_objects_come_to_rest_on_the_table() {
    let scene = Scene::load(&tabletop()).unwrap();
    let run = || {
        let mut w = SimWorld::from_scene(&scene).unwrap();
        w.step_until(1.5);
        w
    };
    let (a, b) = (run(), run());
    assert_eq!(a.steps(), 360);
    assert_eq!(a.states(), b.states());
    let table = InstanceId(1);
    for s in a.states().iter().skip(1) {
        assert!(
            s.contacts.contains(&table),
            "{} does not touch the table: {:?}",
            s.name,
            s.contacts
        );
        assert!(
            s.linvel.length() < 0.01,
            "{} still moves at {} m/s",
            s.name,
            s.linvel.length()
        );
        assert!(
            s.aabb_min.z > -1e-3,
            "{} sank into the table (min z {})",
            s.name,
            s.aabb_min.z
        );
        assert!(
            s.aabb_min.z < 2e-3,
            "{} floats (min z {})",
            s.name,
            s.aabb_min.z
        );
        let c = s.pose.translation;
        assert!(c.cmpge(s.aabb_min).all() && c.cmple(s.aabb_max).all());
    }
}

const PUSH_OBJECTS: &str = r#"
[[object]]
name = "pusher"
kind = "block_green"
position = [-0.2, 0.0]
body = "kinematic"
motion = [{ t = 1.0, position = [-0.2, 0.0] }, { t = 2.0, position = [0.1, 0.0] }]
[[object]]
name = "target"
kind = "sponge"
position = [0.0, 0.0]
"#;

#[test]
fn kinematic_bodies_follow_their_script_and_push_what_is_in_the_way() {
    let (_dir, path) = temp_scene(&small_scene("push", PUSH_OBJECTS));
    let scene = Scene::load(&path).unwrap();
    let mut w = SimWorld::from_scene(&scene).unwrap();
    let pusher = w.find("pusher").unwrap().id;
    let target = w.find("target").unwrap().id;
    let track = w.instance(pusher).unwrap().motion.clone().unwrap();
    let start = w.pose(target).unwrap().translation;
    let mut touched = false;
    for k in 1..=600 {
        w.step();
        let p = w.pose(pusher).unwrap().translation;
        let expected = track.sample(w.time()).translation;
        assert!(
            (p - expected).length() < 1e-5,
            "step {k}: pusher at {p}, script says {expected}"
        );
        touched |= w.state(target).unwrap().contacts.contains(&pusher);
        // Substeps (`SimWorld::update_substeps`): a kinematic body asks for none beyond Rapier's
        // base count (asking would put every awake body on the full count), a dynamic one for
        // the full `solver_iterations` (4 = the base 1 + 3).
        let asked =
            |id| w.physics().bodies[w.body_handle(id).unwrap()].additional_solver_iterations();
        assert_eq!((asked(pusher), asked(target)), (0, 3), "step {k}");
    }
    assert!(touched, "the pusher never touched the target");
    let moved = w.pose(target).unwrap().translation - start;
    assert!(moved.x > 0.03, "target moved only {moved}");
    assert!(w.state(InstanceId(99)).is_err());
    let vel = w.state(pusher).unwrap().linvel;
    assert!(
        vel.length() < 1e-3,
        "pusher should have stopped, moves at {vel}"
    );
}

const DROP_OBJECTS: &str = r#"
[[object]]
name = "ball"
kind = "tennis_ball"
position = [0.0, 0.0, 0.5]
"#;

#[test]
fn a_dropped_ball_falls_under_gravity_and_lands_on_the_table() {
    let (_dir, path) = temp_scene(&small_scene("drop", DROP_OBJECTS));
    let scene = Scene::load(&path).unwrap();
    let mut w = SimWorld::from_scene(&scene).unwrap();
    let ball = w.find("ball").unwrap().id;
    // Free fall for 0.2 s: z = 0.5 - g t² / 2, to within the integrator's first-order error.
    w.step_until(0.2);
    let z = w.pose(ball).unwrap().translation.z;
    let expected = 0.5 - 0.5 * 9.81 * 0.2 * 0.2;
    assert!(
        (z - expected).abs() < 0.005,
        "after 0.2 s z = {z}, free fall gives {expected}"
    );
    let v = w.state(ball).unwrap().linvel.z;
    assert!((v + 9.81 * 0.2).abs() < 0.05, "vz = {v}");
    w.step_until(2.0);
    let s = w.state(ball).unwrap();
    assert!(
        (s.pose.translation.z - 0.033).abs() < 1e-3,
        "rests at z = {}",
        s.pose.translation.z
    );
    assert_eq!(s.contacts, vec![InstanceId(1)]);
}

#[test]
fn a_scripted_body_pushes_an_object_that_has_long_come_to_rest() {
    // Resting bodies fall asleep in the physics engine; a kinematic body moving into one must
    // still push it, not pass through it.
    let objects = PUSH_OBJECTS
        .replace("t = 1.0", "t = 5.0")
        .replace("t = 2.0", "t = 6.0");
    let (_dir, path) = temp_scene(&small_scene("push_late", &objects));
    let scene = Scene::load(&path).unwrap();
    let mut w = SimWorld::from_scene(&scene).unwrap();
    let target = w.find("target").unwrap().id;
    w.step_until(4.9);
    assert!(
        w.state(target).unwrap().sleeping,
        "the target should be asleep by now"
    );
    let start = w.pose(target).unwrap().translation;
    w.step_until(7.0);
    let moved = w.pose(target).unwrap().translation - start;
    assert!(moved.x > 0.03, "target moved only {moved}");
    assert!(
        moved.z.abs() < 0.01 && moved.x < 0.35,
        "pushed along the table, not flung: moved {moved}"
    );
}
