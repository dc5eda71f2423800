//! Runs a validated plan on the skill executor: the planner's grounded actions become the robot
//! crate's skill calls (approach, descend, grasp, lift, transport, place, release, retreat).

use stovsg_planner::{Action, Destination, PlaceRelation, Plan};
use stovsg_robot::{Arm, Gripper, SkillError, SkillExecutor};

/// Clearance between an object placed next to another and that other (m).
pub const NEXT_TO_GAP: f64 = 0.03;

/// Where the bottom centre of a held object of `held_size` goes for a destination.
pub fn destination_point(d: &Destination, held_size: [f64; 3], table_z: f64) -> [f64; 3] {
    match d {
        Destination::Point { point } => [
            point.x as f64,
            point.y as f64,
            (point.z as f64).max(table_z),
        ],
        Destination::Object {
            centroid,
            size,
            relation,
            ..
        } => {
            let (c, s) = (centroid.as_dvec3(), size.as_dvec3());
            match relation {
                // Into a container: onto its floor, taken as its bottom plus a tenth of its height.
                PlaceRelation::In => [c.x, c.y, c.z - s.z / 2.0 + 0.1 * s.z],
                PlaceRelation::On => [c.x, c.y, c.z + s.z / 2.0],
                // Beside it, towards the robot's left, clear by NEXT_TO_GAP.
                PlaceRelation::NextTo => [
                    c.x,
                    c.y + s.y / 2.0 + held_size[1] / 2.0 + NEXT_TO_GAP,
                    table_z,
                ],
            }
        }
    }
}

/// Executes `plan`: first every pose checked within reach ([`check_reach`]); a pick is
/// approach + descend + grasp + lift; a place is transport + place + release + retreat. The plan
/// must have been validated.
pub fn execute<B: Arm + Gripper>(
    plan: &Plan,
    exec: &mut SkillExecutor<B>,
) -> Result<(), SkillError> {
    execute_with(plan, exec, |_, _, _| Ok(()))
}

/// Executes `plan` on an arm other than the episode's (the real xArm through its driver), each
/// skill's end logged under its name, then sends the arm home when the plan ran to its end.
pub fn execute_and_home<B: Arm + Gripper>(
    plan: &Plan,
    exec: &mut SkillExecutor<B>,
) -> Result<(), SkillError> {
    execute_with(plan, exec, |skill, _, r| {
        match r {
            Ok(()) => tracing::info!(skill, "skill done"),
            Err(e) => tracing::warn!(skill, "skill failed: {e}"),
        }
        Ok::<(), SkillError>(())
    })?;
    exec.home()
}

/// [`execute`] with `after` called after every skill with the skill's name and result (before a
/// failure stops the plan), so a caller can record what happened or stop the plan itself (a
/// deadline) by returning an error.
///
/// Failing safe: when `transport` or `place` fails with the object still in the gripper (no
/// free spot, a collision stop), the object is set back down where it was picked
/// ([`SkillExecutor::set_back`], reported to `after` as `set_back`) and the plan's error
/// returned; when that fails too, the arm stops where it is, holding the object, and the error
/// is [`SkillError::NotSetBack`].
pub fn execute_with<B, E>(
    plan: &Plan,
    exec: &mut SkillExecutor<B>,
    mut after: impl FnMut(&'static str, &mut SkillExecutor<B>, &Result<(), SkillError>) -> Result<(), E>,
) -> Result<(), E>
where
    B: Arm + Gripper,
    E: From<SkillError>,
{
    // A skill's result, after `after` has had its say (its error stops the plan at once).
    let mut step = |name: &'static str,
                    exec: &mut SkillExecutor<B>,
                    skill: &dyn Fn(&mut SkillExecutor<B>) -> Result<(), SkillError>|
     -> Result<Result<(), SkillError>, E> {
        let r = skill(exec);
        after(name, exec, &r)?;
        Ok(r)
    };
    // Every pose of the plan within reach before anything moves.
    step("check_reach", exec, &|e| check_reach(plan, e))??;
    let mut held = [0.0; 3];
    // Where the held object was picked (its bottom centre), to set it back there.
    let mut picked_at = None;
    for a in &plan.actions {
        match a {
            Action::Pick {
                centroid,
                size,
                footprint,
                ..
            } => {
                let (c, s) = (centroid.as_dvec3().to_array(), size.as_dvec3().to_array());
                // Across the oriented footprint when there is one, else the axis-aligned box.
                let (along, yaw) = match footprint {
                    Some(f) => (
                        [f.extents[0] as f64, f.extents[1] as f64, s[2]],
                        f.yaw as f64,
                    ),
                    None => (s, 0.0),
                };
                step("approach", exec, &|e| e.approach_oriented(c, along, yaw))??;
                step("descend", exec, &|e| e.descend(c, s))??;
                step("grasp", exec, &|e| e.grasp())??;
                step("lift", exec, &|e| e.lift())??;
                held = s;
                picked_at = Some([c[0], c[1], (c[2] - s[2] / 2.0).max(exec.config.table_z)]);
            }
            Action::Place { destination } => {
                let p = destination_point(destination, held, exec.config.table_z);
                // Into or onto an object: the skills may touch it, however much of it they saw.
                let object = match destination {
                    Destination::Object {
                        centroid,
                        size,
                        relation: PlaceRelation::In | PlaceRelation::On,
                        ..
                    } => Some((centroid.as_dvec3().to_array(), size.as_dvec3().to_array())),
                    _ => None,
                };
                let mut r = step("transport", exec, &|e| e.transport_into(p, object))?;
                if r.is_ok() {
                    r = step("place", exec, &|e| e.place(p))?;
                }
                if let Err(failure) = r {
                    // Failing safe: an object still in the gripper (not dropped) goes back
                    // where it was picked; if even that fails, the arm holds still and the
                    // error says so.
                    let dropped = matches!(failure, SkillError::ObjectDropped { .. });
                    if let (true, false, Some(at)) = (exec.holding(), dropped, picked_at) {
                        let back = step("set_back", exec, &|e| e.set_back(at))?;
                        if let Err(e) = back {
                            return Err(SkillError::NotSetBack {
                                failure: Box::new(failure),
                                set_back: Box::new(e),
                            }
                            .into());
                        }
                    }
                    return Err(failure.into());
                }
                step("release", exec, &|e| e.release())??;
                step("retreat", exec, &|e| e.retreat())??;
            }
        }
    }
    Ok(())
}

/// Checks that the tool reaches each pose of `plan` (the pre-grasp and grasp poses of a pick,
/// and the put-down of a place) at some turn, with the skills' own IK and heights, before
/// anything moves: [`SkillError::OutOfReach`] names the first that it does not.
pub fn check_reach<B: Arm + Gripper>(
    plan: &Plan,
    exec: &mut SkillExecutor<B>,
) -> Result<(), SkillError> {
    let mut picked = None;
    for a in &plan.actions {
        match a {
            Action::Pick { centroid, size, .. } => {
                let (c, s) = (centroid.as_dvec3().to_array(), size.as_dvec3().to_array());
                let (pre, grasp) = exec.pick_heights(c, s);
                exec.check_reach("pre-grasp", [c[0], c[1], pre])?;
                exec.check_reach("grasp", [c[0], c[1], grasp])?;
                picked = Some((c, s));
            }
            Action::Place { destination } => {
                let Some((c, s)) = picked else { continue };
                let p = destination_point(destination, s, exec.config.table_z);
                let z = exec.place_height(c, s, p[2]);
                exec.check_reach("put-down", [p[0], p[1], z])?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use stovsg_perception::tracking::TrackId;

    #[test]
    fn destinations_on_hand_computed_values() {
        let bowl = Destination::Object {
            track: TrackId(3),
            centroid: Vec3::new(0.3, -0.1, 0.025),
            size: Vec3::new(0.16, 0.16, 0.05),
            relation: PlaceRelation::In,
        };
        let p = destination_point(&bowl, [0.07; 3], 0.0);
        assert!((p[2] - 0.005).abs() < 1e-6 && (p[0] - 0.3).abs() < 1e-6);
        let tray = Destination::Object {
            track: TrackId(4),
            centroid: Vec3::new(0.5, 0.0, 0.006),
            size: Vec3::new(0.3, 0.2, 0.012),
            relation: PlaceRelation::On,
        };
        assert!((destination_point(&tray, [0.07; 3], 0.0)[2] - 0.012).abs() < 1e-6);
        let beside = Destination::Object {
            track: TrackId(4),
            centroid: Vec3::new(0.5, 0.0, 0.05),
            size: Vec3::new(0.1, 0.1, 0.1),
            relation: PlaceRelation::NextTo,
        };
        // y = 0 + 0.05 + 0.035 + 0.03.
        assert!((destination_point(&beside, [0.07; 3], 0.0)[1] - 0.115).abs() < 1e-6);
    }

    /// A place that cannot be carried out with the object in the gripper (the scene model
    /// believes a wall 1.5 m tall stands between the pick and the destination: no way across)
    /// sets the object back down where it was picked: the plan's error is returned, the gripper
    /// is empty, and the block rests within 2 cm of where it stood.
    #[test]
    fn a_failed_place_sets_the_object_back_where_it_was_picked() {
        use stovsg_robot::clearance::{Obstacle, SceneModel};
        use stovsg_robot::{SkillConfig, SkillExecutor};
        use stovsg_robot_sim::{SimBackend, SimScene};
        use stovsg_sim::Scene;
        use stovsg_sim::scene::{BodyKind, NewObject};
        let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../assets/scenes/tabletop.toml");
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
        let mut exec = SkillExecutor::new(backend, &model, SkillConfig::default());
        let (c, size) = ([0.4, 0.0, 0.025], [0.05; 3]);
        let dest = [0.4, 0.25, 0.0];
        exec.set_scene(Some(SceneModel {
            table_z: 0.0,
            obstacles: vec![
                Obstacle::from_box("block", c, size, 0.0),
                // Between the block and the destination, higher than the arm reaches.
                Obstacle::from_box("wall", [0.4, 0.125, 0.75], [0.4, 0.04, 1.5], 0.0),
            ],
        }));
        let plan = Plan {
            schema: stovsg_planner::plan::SCHEMA.into(),
            planner: "test".into(),
            instruction: "put the block there".into(),
            actions: vec![
                Action::Pick {
                    target: TrackId(1),
                    centroid: Vec3::new(0.4, 0.0, 0.025),
                    size: Vec3::splat(0.05),
                    footprint: None,
                },
                Action::Place {
                    destination: Destination::Point {
                        point: Vec3::new(dest[0] as f32, dest[1] as f32, 0.0),
                    },
                },
            ],
            grounding: vec![],
        };
        let mut skills = Vec::new();
        let r = execute_with(&plan, &mut exec, |name, _, r| {
            skills.push((name, r.is_ok()));
            Ok::<(), SkillError>(())
        });
        assert!(r.is_err(), "the place must fail: {skills:?}");
        assert_eq!(skills.last(), Some(&("set_back", true)), "{skills:?}");
        assert!(!exec.holding());
        let t = exec.backend.world.time();
        exec.backend.world.step_until(t + 1.0);
        let id = exec.backend.world.find("block").unwrap().id;
        let at = exec.backend.world.pose(id).unwrap().translation;
        let off = (at.x - 0.4).hypot(at.y);
        assert!(
            off < 0.02 && at.z < 0.03,
            "the block rests at {at:?}, {off} m off"
        );
    }
}
