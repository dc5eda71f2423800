//! The skill executor with a scene model (`SkillExecutor::set_scene`): every move is checked
//! against what the robot believes stands on the table before it is sent; a move that would
//! touch something is refused with the arm where it was. The walls here exist only in the
//! belief, so a refusal is the checker's doing, not a contact in physics.

use std::path::{Path, PathBuf};

use stovsg_robot::clearance::{Obstacle, SceneModel};
use stovsg_robot::{Arm, SkillConfig, SkillError, SkillExecutor};
use stovsg_robot_sim::sim_backend::max_error;
use stovsg_robot_sim::{SimBackend, SimScene};
use stovsg_sim::Scene;
use stovsg_sim::scene::{BodyKind, NewObject};

fn assets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

/// The standard tabletop's arm with one 5 cm block at (0.4, 0), an executor for it, and the
/// block's centre and size as the scene graph would ground them.
fn executor() -> (SkillExecutor<SimBackend>, [f64; 3], [f64; 3]) {
    let file = assets().join("scenes/tabletop.toml");
    let mut scene = Scene::load(&file).unwrap();
    scene.objects.clear();
    let o = NewObject {
        name: "block",
        kind: "block_green",
        position: &[0.4, 0.0],
        rpy: [0.0; 3],
        body: BodyKind::Dynamic,
    };
    scene
        .objects
        .push(scene.place_object(&file, "test", &o).unwrap());
    let mut sim = SimScene::new(&scene).unwrap();
    sim.step_until(0.3);
    let model = sim.model.take().unwrap();
    let backend = SimBackend::new(sim.world, sim.arm.unwrap());
    let exec = SkillExecutor::new(backend, &model, SkillConfig::default());
    (exec, [0.4, 0.0, 0.025], [0.05, 0.05, 0.05])
}

/// The block, and a wall `height` tall across the way from it to the destination at y = 0.25.
fn scene_with_wall(height: f64) -> SceneModel {
    SceneModel {
        table_z: 0.0,
        obstacles: vec![
            Obstacle::from_box("block", [0.4, 0.0, 0.025], [0.05; 3], 0.0),
            Obstacle::from_box("wall", [0.4, 0.125, 0.5 * height], [0.4, 0.02, height], 0.0),
        ],
    }
}

#[test]
fn a_pick_and_place_over_a_low_wall_passes_every_check() {
    let (mut exec, c, size) = executor();
    exec.set_scene(Some(scene_with_wall(0.12)));
    exec.pick_and_place(c, size, [0.4, 0.25, 0.0])
        .expect("every move clears the believed wall");
    // The block was put down where asked (it is no longer in the scene model's old place).
    assert!(
        exec.scene()
            .unwrap()
            .obstacles
            .iter()
            .all(|o| o.name != "block")
    );
    exec.home().expect("home clears it too");
}

/// The block picked and lifted by an executor that believes in `scene`.
fn lifted(scene: SceneModel) -> (SkillExecutor<SimBackend>, [f64; 3]) {
    let (mut exec, c, size) = executor();
    exec.set_scene(Some(scene));
    exec.approach(c, size).unwrap();
    exec.descend(c, size).unwrap();
    exec.grasp().unwrap();
    exec.lift().unwrap();
    (exec, c)
}

#[test]
fn a_transport_blocked_at_the_travel_height_goes_over_the_wall() {
    // 30 cm: the carried block's bottom would pass at the travel height (22 cm); the transport
    // rises over the wall and comes down. (At 45 cm the upper arm meets the wall on the
    // descent to the far side, and the place is refused.)
    let (mut exec, _) = lifted(scene_with_wall(0.30));
    exec.transport([0.4, 0.25, 0.0]).expect("over the wall");
    exec.place([0.4, 0.25, 0.0]).unwrap();
    exec.release().unwrap();
    exec.retreat().unwrap();
}

#[test]
fn a_transport_through_a_wall_beyond_reach_is_refused_before_it_moves() {
    // 1.2 m: higher than the arm reaches with the tool down.
    let (mut exec, _) = lifted(scene_with_wall(1.2));
    let before = exec.backend.current_joint_positions().unwrap();
    let err = exec.transport([0.4, 0.25, 0.0]).unwrap_err();
    assert!(
        matches!(&err, SkillError::WouldCollide { what: "transport", detail } if detail.contains("wall")),
        "{err}"
    );
    assert!(
        err.to_string()
            .starts_with("cannot reach without collision"),
        "{err}"
    );
    let after = exec.backend.current_joint_positions().unwrap();
    assert!(max_error(&before, &after) < 0.003, "the arm moved");
    // Without the scene model the same transport goes through (the wall is not in physics).
    exec.set_scene(None);
    exec.transport([0.4, 0.25, 0.0]).unwrap();
}

/// The block, and 6 cm walls 2 cm beyond its faces: `sides` of them, the two at ±x first.
fn boxed_in(c: [f64; 3], size: [f64; 3], sides: usize) -> SceneModel {
    let mut scene = SceneModel {
        table_z: 0.0,
        obstacles: vec![Obstacle::from_box("block", c, size, 0.0)],
    };
    for (dx, dy, sx, sy) in [
        (0.055, 0.0, 0.01, 0.13),
        (-0.055, 0.0, 0.01, 0.13),
        (0.0, 0.055, 0.13, 0.01),
        (0.0, -0.055, 0.13, 0.01),
    ]
    .into_iter()
    .take(sides)
    {
        scene.obstacles.push(Obstacle::from_box(
            "wall",
            [0.4 + dx, dy, 0.03],
            [sx, sy, 0.06],
            0.0,
        ));
    }
    scene
}

#[test]
fn a_block_walled_in_on_all_sides_is_refused_before_the_approach_moves() {
    let (mut exec, c, size) = executor();
    exec.set_scene(Some(boxed_in(c, size, 4)));
    let before = exec.backend.current_joint_positions().unwrap();
    let err = exec.approach(c, size).unwrap_err();
    assert!(
        matches!(&err, SkillError::WouldCollide { what: "approach", detail } if detail.contains("no grasp yaw")),
        "{err}"
    );
    let after = exec.backend.current_joint_positions().unwrap();
    assert!(max_error(&before, &after) < 0.003, "the arm moved");
}

#[test]
fn walls_across_one_axis_turn_the_grasp_to_the_other_and_the_pick_goes_on() {
    let (mut exec, c, size) = executor();
    // Walls at ±x: the first choice for a square block at yaw 0 closes along world x, which
    // would put the open fingers into them; the grasp turned a quarter, closing along y, clears.
    exec.set_scene(Some(boxed_in(c, size, 2)));
    exec.approach(c, size)
        .expect("a grasp closing along y clears the walls");
    exec.descend(c, size).expect("and so does its descent");
    exec.grasp().expect("the block is held");
    exec.lift().unwrap();
}
