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
pub(crate) fn executor() -> (SkillExecutor<SimBackend>, [f64; 3], [f64; 3]) {
    let (exec, size) = executor_with("block_green");
    (exec, [0.4, 0.0, 0.5 * size[2]], size)
}

/// The standard tabletop's arm with one object of the library's box-shaped `kind` at
/// (0.4, 0), unturned (its first extent along x), named `block`; the executor and its size.
fn executor_with(kind: &str) -> (SkillExecutor<SimBackend>, [f64; 3]) {
    let file = assets().join("scenes/tabletop.toml");
    let mut scene = Scene::load(&file).unwrap();
    scene.objects.clear();
    let o = NewObject {
        name: "block",
        kind,
        position: &[0.4, 0.0],
        rpy: [0.0; 3],
        body: BodyKind::Dynamic,
    };
    scene
        .objects
        .push(scene.place_object(&file, "test", &o).unwrap());
    let size = match scene.library.get(kind).map(|k| &k.shape) {
        Some(stovsg_sim::Shape::Cuboid { half }) => (2.0 * *half).as_dvec3().to_array(),
        other => panic!("{kind} is not a box: {other:?}"),
    };
    let mut sim = SimScene::new(&scene).unwrap();
    sim.step_until(0.3);
    let model = sim.model.take().unwrap();
    let backend = SimBackend::new(sim.world, sim.arm.unwrap());
    let exec = SkillExecutor::new(backend, &model, SkillConfig::default());
    (exec, size)
}

/// Where the object named `block` rests: its box's bottom centre (m).
fn resting_at(exec: &SkillExecutor<SimBackend>) -> [f64; 3] {
    let id = exec.backend.world.find("block").unwrap().id;
    let st = exec.backend.world.state(id).unwrap();
    let c = (st.aabb_min + st.aabb_max) / 2.0;
    [c.x as f64, c.y as f64, st.aabb_min.z as f64]
}

#[test]
fn a_destination_crowded_by_a_neighbour_takes_the_free_spot_beside_it() {
    // A believed neighbour reaching 5 mm into where the block would stand at (0.4, 0.25): the
    // block goes down beside it instead, at the nearest spot (2.5 mm rings) where the block,
    // the fingers and the gripper's body clear it, within the search radius. Physics then lands
    // the block within a few millimetres of that spot (3.7 mm, measured: it is let go 1 cm above
    // the table and the opening fingers brush it).
    let (mut exec, c, size) = executor();
    let dest = [0.4, 0.25, 0.0];
    let near_face = dest[0] + 0.5 * size[0] - 0.005;
    let scene = SceneModel {
        table_z: 0.0,
        obstacles: vec![
            Obstacle::from_box("block", c, size, 0.0),
            Obstacle::from_box("neighbour", [near_face + 0.05, 0.25, 0.05], [0.1; 3], 0.0),
        ],
    };
    exec.set_scene(Some(scene));
    exec.approach(c, size).unwrap();
    exec.descend(c, size).unwrap();
    exec.grasp().unwrap();
    exec.lift().unwrap();
    exec.transport(dest)
        .expect("a free spot next to the destination");
    let spot = exec.placement_spot().expect("a spot, with a scene model");
    let aside = (spot[0] - dest[0]).hypot(spot[1] - dest[1]);
    let radius = SkillConfig::default().place_search_radius;
    assert!(
        aside > 0.0 && aside <= radius + 1e-9 && spot[0] < dest[0],
        "the spot {spot:?} is not beside the destination, away from the neighbour"
    );
    exec.place(dest).unwrap();
    exec.release().unwrap();
    exec.retreat().unwrap();
    let crowded = resting_at(&exec);
    let landed = (crowded[0] - spot[0]).hypot(crowded[1] - spot[1]);
    assert!(
        landed < 0.006,
        "the block rests at {crowded:?}, {landed:.4} m from its spot {spot:?}"
    );
    // The same pick and place with no neighbour believed goes down at the destination itself
    // (and lands 8 mm from it, measured), at least 1 cm further along +x.
    let (mut exec, c, size) = executor();
    exec.set_scene(Some(SceneModel {
        table_z: 0.0,
        obstacles: vec![Obstacle::from_box("block", c, size, 0.0)],
    }));
    exec.pick_and_place(c, size, dest).unwrap();
    let free = resting_at(&exec);
    assert!(
        crowded[0] < free[0] - 0.01,
        "crowded, the block rests at {crowded:?}; not, at {free:?}"
    );
}

#[test]
fn a_post_beside_a_long_objects_middle_moves_the_grasp_along_it() {
    // A sponge 9 cm along x, 6 cm across, and a believed 20 cm post beside it, 4 cm to −x of
    // its middle, where the gripper's body (13 cm across the fingers, 6 cm along x) would come
    // down: no turn of the wrist fits the fingers round the sponge's longer side, so the grasp
    // moves 1.5 cm along it, away from the post.
    // The placement then allows for the grasp point: the sponge lands on the destination.
    let post = Obstacle::from_box("post", [0.36, 0.07, 0.1], [0.02, 0.02, 0.2], 0.0);
    let dest = [0.4, 0.25, 0.0];
    let mut rests = Vec::new();
    for with_post in [true, false] {
        let (mut exec, size) = executor_with("sponge");
        let c = [0.4, 0.0, 0.5 * size[2]];
        let mut scene = SceneModel {
            table_z: 0.0,
            obstacles: vec![Obstacle::from_box("block", c, size, 0.0)],
        };
        if with_post {
            scene.obstacles.push(post.clone());
        }
        exec.set_scene(Some(scene));
        exec.approach(c, size).expect("a grasp along the sponge");
        exec.descend(c, size).unwrap();
        let q = exec.backend.current_joint_positions().unwrap();
        let tool = exec.kinematics().fk(&q).unwrap().translation.vector;
        let x = if with_post { 0.415 } else { 0.4 };
        assert!(
            (tool.x - x).abs() < 0.003 && tool.y.abs() < 0.003,
            "the grasp point is {tool:?}"
        );
        exec.grasp().unwrap();
        exec.lift().unwrap();
        exec.transport(dest).unwrap();
        exec.place(dest).unwrap();
        rests.push(resting_at(&exec));
        exec.release().unwrap();
        exec.retreat().unwrap();
    }
    // Where the sponge is put down does not depend on where it was held: 8 mm apart, measured
    // (held off its middle it tilts a little in the fingers); a placement that forgot the grasp
    // point would be 1.5 cm further off along x. (Let go, the sponge held off its middle, one
    // end pressed into the table, springs 1–2 cm aside, measured; that is physics after the
    // skills are done.)
    let (a, b) = (rests[0], rests[1]);
    assert!(
        (a[0] - b[0]).hypot(a[1] - b[1]) < 0.01,
        "held off its middle the sponge goes down at {a:?}, held at it at {b:?}"
    );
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
fn an_approach_blocked_at_the_travel_height_goes_over_the_wall() {
    // The tool above (0.4, 0.25) at the travel height (an approach there and back up, no model),
    // then a believed wall 30 cm tall between it and the block: at the travel height (fingertips
    // 22 cm up) the fingers would go through it; the approach rises over it, comes down on the
    // block's side and the pick goes on.
    let (mut exec, c, size) = executor();
    exec.approach([0.4, 0.25, 0.025], [0.05; 3]).unwrap();
    exec.retreat().unwrap();
    exec.set_scene(Some(scene_with_wall(0.30)));
    exec.approach(c, size).expect("over the wall");
    assert!(exec.avoided().contains(&"approach"), "{:?}", exec.avoided());
    exec.descend(c, size).unwrap();
    exec.grasp().unwrap();
    exec.lift().unwrap();
    // Without the way over, the same approach is refused: the wall beyond reach.
    let (mut exec, c, size) = executor();
    exec.approach([0.4, 0.25, 0.025], [0.05; 3]).unwrap();
    exec.retreat().unwrap();
    exec.set_scene(Some(scene_with_wall(1.2)));
    let err = exec.approach(c, size).unwrap_err();
    assert!(matches!(err, SkillError::WouldCollide { .. }), "{err}");
}

#[test]
fn a_transport_through_a_wall_beyond_reach_is_refused_before_it_moves() {
    // 1.2 m: higher than the arm reaches with the tool down.
    let (mut exec, _) = lifted(scene_with_wall(1.2));
    let before = exec.backend.current_joint_positions().unwrap();
    let err = exec.transport([0.4, 0.25, 0.0]).unwrap_err();
    // Standing over the destination at all puts the elbow in the wall: the search for a free
    // spot to put the block down, transport's first step, finds that before anything moves.
    assert!(
        matches!(&err, SkillError::WouldCollide { what: "place", detail } if detail.contains("would touch wall")),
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
        matches!(&err, SkillError::WouldCollide { what: "approach", detail } if detail.contains("no grasp clears")),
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

/// A box of only the block's top (its lower part unseen, as behind a low occluder) puts its
/// bottom in mid-air. The block rests on the table all the same, so the place lowers it to the
/// place clearance above the destination instead of pressing it into the table.
#[test]
fn a_block_seen_only_by_its_top_is_set_down_from_above_the_table() {
    let (mut exec, c, size) = executor();
    let (seen_c, seen_size) = ([c[0], c[1], 0.04], [size[0], size[1], 0.02]);
    exec.set_scene(Some(SceneModel {
        table_z: 0.0,
        obstacles: vec![Obstacle::from_box("block", seen_c, seen_size, 0.0)],
    }));
    exec.approach(seen_c, seen_size).unwrap();
    exec.descend(seen_c, seen_size).unwrap();
    exec.grasp().unwrap();
    exec.lift().unwrap();
    let destination = [0.4, 0.25, 0.0];
    exec.transport(destination).unwrap();
    exec.place(destination).unwrap();
    let err = exec.backend.tracking_error();
    assert!(
        err < 0.02,
        "the place pressed the block into the table (tracking error {err} rad)"
    );
    let bottom = resting_at(&exec)[2];
    assert!(
        (0.002..0.015).contains(&bottom),
        "held {bottom} m above the table at the end of the place"
    );
    exec.release().unwrap();
    exec.retreat().unwrap();
    let r = resting_at(&exec);
    let off = ((r[0] - destination[0]).powi(2) + (r[1] - destination[1]).powi(2)).sqrt();
    assert!(off < 0.01, "the block rests {off} m from the destination");
}
