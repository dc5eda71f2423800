//! Collision checking of the arm's motions against a model of the scene (issue 20, first part).
//!
//! The scene is what the robot believes: boxes (a centre, half extents and a yaw about world z,
//! as the ST-OVSG nodes' boxes and footprints give them) and the table top. The arm is its URDF's
//! collision geometry: cylinders, boxes and spheres fixed to links, the fingers placed at the
//! opening asked for, and optionally an object carried in the gripper. Shapes and intersection
//! tests come from `parry3d` (the version Rapier uses, so one geometry library serves the
//! simulator and the robot); poses from the robot's own forward kinematics.
//!
//! Pairs that touch at the reference configuration (the base standing on the table, the
//! fingers on the palm) are allowed, as MoveIt's setup assistant allows the pairs it finds in
//! contact in its sampled configurations: every other contact is a collision.

use glam::{Quat, Vec3};
use k::nalgebra as na;
use parry3d::math::Pose;
use parry3d::query::intersection_test;
use parry3d::shape::{Ball, Cuboid, Cylinder, SharedShape};

use crate::kinematics::{Isometry, Kinematics};
use crate::model::RobotModel;
use crate::trajectory::JointTrajectory;

/// A box in the world the arm must not touch: an object of the scene model.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// What it is (a node's label or name), for reports.
    pub name: String,
    /// Centre (m, world frame).
    pub centre: [f64; 3],
    /// Half extents along its own axes (m).
    pub half_extents: [f64; 3],
    /// Rotation of its axes about world z (rad).
    pub yaw: f64,
    /// The vertices of a convex hull that stands for it instead of the box, relative to
    /// `centre` (m, world axes); empty: the box.
    pub hull: Vec<[f32; 3]>,
}

impl Obstacle {
    /// A box of `size` (full extents, m) centred at `centre`, turned by `yaw` about world z.
    pub fn from_box(name: &str, centre: [f64; 3], size: [f64; 3], yaw: f64) -> Self {
        Self {
            name: name.to_string(),
            centre,
            half_extents: size.map(|s| 0.5 * s.max(0.0)),
            yaw,
            hull: Vec::new(),
        }
    }

    /// The box of [`Self::from_box`], standing for the convex hull of `points` (world, m) and
    /// of their shadows straight down on the table at `table_z` instead (an object stands on
    /// what is under it): tighter than the box round a diagonal or a round object. Fewer than
    /// four points, or points all in a plane, keep the box.
    pub fn with_hull_of(mut self, points: &[[f64; 3]], table_z: f64) -> Self {
        let c = self.centre;
        let local = |p: [f64; 3], z: f64| {
            Vec3::new(
                (p[0] - c[0]) as f32,
                (p[1] - c[1]) as f32,
                (z - c[2]) as f32,
            )
        };
        let all: Vec<Vec3> = points
            .iter()
            .flat_map(|p| [local(*p, p[2]), local(*p, table_z)])
            .collect();
        if all.len() >= 8
            && let Some(h) = parry3d::shape::ConvexPolyhedron::from_convex_hull(&all)
        {
            self.hull = h.points().iter().map(|v| v.to_array()).collect();
        }
        self
    }

    /// Whether its footprint (the box seen from above) holds the point `x`, `y` (m, world).
    pub fn footprint_holds(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let (s, c) = self.yaw.sin_cos();
        let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
        u.abs() <= self.half_extents[0] && v.abs() <= self.half_extents[1]
    }

    /// Its shape grown by `grow` (m), posed in the world.
    fn shape(&self, grow: f64) -> (Pose, SharedShape) {
        let at = Vec3::new(
            self.centre[0] as f32,
            self.centre[1] as f32,
            self.centre[2] as f32,
        );
        if !self.hull.is_empty() {
            let pts: Vec<Vec3> = self.hull.iter().map(|v| Vec3::from_array(*v)).collect();
            if let Some(s) = SharedShape::round_convex_hull(&pts, grow as f32) {
                return (Pose::from_translation(at), s);
            }
        }
        let h = self.half_extents.map(|v| (v + grow) as f32);
        (
            Pose::from_parts(at, Quat::from_rotation_z(self.yaw as f32)),
            SharedShape::new(Cuboid::new(Vec3::from_array(h))),
        )
    }
}

/// The scene as the robot believes it: the table top and the objects on it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneModel {
    /// Height of the table top (m); the table fills everything below it.
    pub table_z: f64,
    /// The objects.
    pub obstacles: Vec<Obstacle>,
}

/// What a configuration touches.
#[derive(Clone, Debug, PartialEq)]
pub struct Hit {
    /// The robot's link (or `carried object`).
    pub link: String,
    /// The obstacle's name, or `table`.
    pub obstacle: String,
    /// Joint values where it happens.
    pub q: Vec<f64>,
}

impl std::fmt::Display for Hit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} would touch {}", self.link, self.obstacle)
    }
}

/// An object held in the gripper, as a box fixed to the tool frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Carried {
    /// Centre in the tool frame (m).
    pub centre_in_tool: [f64; 3],
    /// Half extents along the tool frame's axes (m).
    pub half_extents: [f64; 3],
}

/// One collision shape of the robot, fixed to a link.
struct Part {
    link: String,
    local: Pose,
    shape: SharedShape,
}

/// The robot's collision geometry, ready to be posed by its kinematics.
pub struct ArmGeometry {
    parts: Vec<Part>,
    /// The gripper's finger joints and their multipliers and offsets (value = k·half width + c).
    fingers: Vec<(String, f64, f64)>,
    tool_link: String,
}

fn to_pose(iso: &Isometry) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.into_inner();
    Pose::from_parts(
        Vec3::new(t.x as f32, t.y as f32, t.z as f32),
        Quat::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize(),
    )
}

impl ArmGeometry {
    /// The collision elements of every link of `model` (meshes are skipped: the project's xArm
    /// describes its links with primitives; a mesh-only link is not checked).
    pub fn new(model: &RobotModel) -> Self {
        let mut parts = Vec::new();
        for link in &model.urdf.links {
            for c in &link.collision {
                let o = &c.origin;
                let origin = na::Isometry3::from_parts(
                    na::Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
                    na::UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
                );
                let mut local = to_pose(&origin);
                let shape = match &c.geometry {
                    urdf_rs::Geometry::Box { size } => SharedShape::new(Cuboid::new(Vec3::new(
                        0.5 * size[0] as f32,
                        0.5 * size[1] as f32,
                        0.5 * size[2] as f32,
                    ))),
                    urdf_rs::Geometry::Cylinder { radius, length } => {
                        // parry's cylinders run along y, URDF's along z.
                        local *=
                            Pose::from_rotation(Quat::from_rotation_x(std::f32::consts::FRAC_PI_2));
                        SharedShape::new(Cylinder::new(0.5 * *length as f32, *radius as f32))
                    }
                    urdf_rs::Geometry::Sphere { radius } => {
                        SharedShape::new(Ball::new(*radius as f32))
                    }
                    _ => continue,
                };
                parts.push(Part {
                    link: link.name.clone(),
                    local,
                    shape,
                });
            }
        }
        let fingers = model
            .gripper
            .as_ref()
            .map(|g| {
                std::iter::once((g.joint.name.clone(), 1.0, 0.0))
                    .chain(g.mimics.iter().cloned())
                    .collect()
            })
            .unwrap_or_default();
        Self {
            parts,
            fingers,
            tool_link: model.tool_link.clone(),
        }
    }
}

/// Checks configurations and joint trajectories of one arm against a scene model.
pub struct Checker<'a> {
    kin: &'a Kinematics,
    arm: &'a ArmGeometry,
    /// Clearance kept from every obstacle (m): they are grown by it.
    pub margin: f64,
    /// Largest joint change between two checked configurations of a trajectory (rad).
    pub max_step: f64,
    /// Per part: whether it may touch the table (it does at the reference configuration).
    allowed_table: Vec<bool>,
}

impl<'a> Checker<'a> {
    /// A checker for `arm` posed by `kin`; the parts touching the table top at `reference` (the
    /// home configuration, fingers open) may touch it (the base stands on it).
    pub fn new(kin: &'a Kinematics, arm: &'a ArmGeometry, table_z: f64, reference: &[f64]) -> Self {
        let mut c = Self {
            kin,
            arm,
            margin: 0.005,
            max_step: 0.02,
            allowed_table: vec![false; arm.parts.len()],
        };
        if let Ok(poses) = c.part_poses(reference, 0.0) {
            let (tp, table) = table_shape(table_z, 0.0);
            c.allowed_table = poses
                .iter()
                .zip(&arm.parts)
                .map(|(p, part)| touches(p, &*part.shape, &tp, &*table))
                .collect();
        }
        c
    }

    /// World poses of every part at `q` with the fingers at `half_width`.
    fn part_poses(&self, q: &[f64], half_width: f64) -> Result<Vec<Pose>, Hit> {
        let fingers: Vec<(&str, f64)> = self
            .arm
            .fingers
            .iter()
            .map(|(n, k, c)| (n.as_str(), k * half_width + c))
            .collect();
        let links = self.kin.fk_links_with(q, &fingers).map_err(|e| Hit {
            link: "arm".into(),
            obstacle: format!("its joint limits ({e})"),
            q: q.to_vec(),
        })?;
        Ok(self
            .arm
            .parts
            .iter()
            .map(|part| {
                links
                    .iter()
                    .find(|(n, _)| *n == part.link)
                    .map(|(_, iso)| to_pose(iso) * part.local)
                    .unwrap_or(Pose::IDENTITY)
            })
            .collect())
    }

    /// The first contact of configuration `q` (fingers at `half_width`, an object maybe
    /// carried) with `scene`, leaving out the obstacle named `ignore` (the one being grasped).
    /// The carried object is checked against the obstacles, not the table.
    pub fn check(
        &self,
        scene: &SceneModel,
        q: &[f64],
        half_width: f64,
        ignore: Option<&str>,
        carried: Option<&Carried>,
    ) -> Result<(), Hit> {
        let prepared = self.prepare(scene, ignore);
        self.first_contact(&prepared, q, half_width, carried, &[])
    }

    /// [`Self::check`] against shapes prepared once ([`Self::prepare`]) for many configurations.
    pub fn check_prepared(
        &self,
        scene: &Prepared,
        q: &[f64],
        half_width: f64,
        carried: Option<&Carried>,
    ) -> Result<(), Hit> {
        self.first_contact(scene, q, half_width, carried, &[])
    }

    /// The scene's shapes, grown by the margin, without the obstacle named `ignore`: built once
    /// for all the configurations checked against them.
    pub fn prepare<'s>(&self, scene: &'s SceneModel, ignore: Option<&str>) -> Prepared<'s> {
        Prepared {
            table: table_shape(scene.table_z, self.margin),
            obstacles: scene
                .obstacles
                .iter()
                .enumerate()
                .filter(|(_, o)| Some(o.name.as_str()) != ignore)
                .map(|(k, o)| {
                    let (pose, shape) = o.shape(self.margin);
                    (k, o, pose, shape)
                })
                .collect(),
        }
    }

    /// [`Self::check`], except that the pairs in `tolerated` (with their depths of
    /// penetration at the start of a motion) may stay in contact as long as they get no deeper.
    fn first_contact(
        &self,
        scene: &Prepared,
        q: &[f64],
        half_width: f64,
        carried: Option<&Carried>,
        tolerated: &[(Pair, f32)],
    ) -> Result<(), Hit> {
        self.for_each_contact(
            scene,
            q,
            half_width,
            carried,
            |pair, depth, link, obstacle| {
                let allowed = tolerated
                    .iter()
                    .any(|(p, d)| *p == pair && d.is_finite() && depth() <= d + DEEPER_TOLERANCE);
                if allowed {
                    Ok(())
                } else {
                    Err(Hit {
                        link: link.to_string(),
                        obstacle: obstacle.to_string(),
                        q: q.to_vec(),
                    })
                }
            },
        )
    }

    /// Calls `f` on every pair in contact at `q` (the arm's parts with the table, where not
    /// allowed, and with the obstacles other than `ignore`; the carried object with the
    /// obstacles), with a function giving its depth of penetration (m, 0 when only touching)
    /// and the names of both; stops at the first error `f` returns.
    fn for_each_contact(
        &self,
        scene: &Prepared,
        q: &[f64],
        half_width: f64,
        carried: Option<&Carried>,
        mut f: impl FnMut(Pair, &dyn Fn() -> f32, &str, &str) -> Result<(), Hit>,
    ) -> Result<(), Hit> {
        let poses = self.part_poses(q, half_width)?;
        let (tp, table) = &scene.table;
        let obstacles = &scene.obstacles;
        let parts = poses.iter().zip(&self.arm.parts).zip(&self.allowed_table);
        for (i, ((pose, part), allowed)) in parts.enumerate() {
            if !allowed && touches(pose, &*part.shape, tp, &**table) {
                let depth = || penetration(pose, &*part.shape, tp, &**table);
                f((i, TABLE), &depth, &part.link, "table")?;
            }
            for (k, o, op, os) in obstacles {
                if touches(pose, &*part.shape, op, &**os) {
                    let depth = || penetration(pose, &*part.shape, op, &**os);
                    f((i, *k), &depth, &part.link, &o.name)?;
                }
            }
        }
        if let Some(c) = carried {
            let tool = self
                .kin
                .fk_links(q)
                .ok()
                .and_then(|l| l.into_iter().find(|(n, _)| *n == self.arm.tool_link))
                .map(|(_, iso)| to_pose(&iso))
                .unwrap_or(Pose::IDENTITY);
            let local = Pose::from_translation(Vec3::new(
                c.centre_in_tool[0] as f32,
                c.centre_in_tool[1] as f32,
                c.centre_in_tool[2] as f32,
            ));
            let shape = Cuboid::new(Vec3::from_array(c.half_extents.map(|v| v as f32)));
            // Against the obstacles only: lifting it off the table and putting it down on it
            // are the skills' own business.
            let pose = tool * local;
            for (k, o, op, os) in obstacles {
                if touches(&pose, &shape, op, &**os) {
                    let depth = || penetration(&pose, &shape, op, &**os);
                    f((CARRIED, *k), &depth, "carried object", &o.name)?;
                }
            }
        }
        Ok(())
    }

    /// The pairs in contact at `q`, with their depths of penetration.
    fn contacts(
        &self,
        scene: &Prepared,
        q: &[f64],
        half_width: f64,
        carried: Option<&Carried>,
    ) -> Result<Vec<(Pair, f32)>, Hit> {
        let mut found = Vec::new();
        self.for_each_contact(scene, q, half_width, carried, |pair, depth, _, _| {
            found.push((pair, depth()));
            Ok(())
        })?;
        Ok(found)
    }

    /// Of the grasp yaws `yaws` (rad about world z, tool pointing down), those at which the arm
    /// with its fingers open to `open_half_width` reaches the tool point `at` without touching
    /// anything but the obstacle `target`: the yaws a grasp of it can use. IK is seeded at `seed`.
    pub fn clear_grasp_yaws(
        &self,
        scene: &SceneModel,
        target: &str,
        at: [f64; 3],
        yaws: &[f64],
        open_half_width: f64,
        seed: &[f64],
    ) -> Vec<f64> {
        yaws.iter()
            .copied()
            .filter(|yaw| {
                let r = na::UnitQuaternion::from_axis_angle(&na::Vector3::z_axis(), *yaw)
                    * na::UnitQuaternion::from_axis_angle(
                        &na::Vector3::x_axis(),
                        std::f64::consts::PI,
                    );
                let pose = Isometry::from_parts(na::Translation3::new(at[0], at[1], at[2]), r);
                self.kin.ik(&pose, seed).is_ok_and(|q| {
                    self.check(scene, &q, open_half_width, Some(target), None)
                        .is_ok()
                })
            })
            .collect()
    }

    /// The first contact along `traj`, sampled so that no joint moves more than
    /// [`Self::max_step`] between two checked configurations (both ends included).
    pub fn check_trajectory(
        &self,
        scene: &SceneModel,
        traj: &JointTrajectory,
        half_width: f64,
        ignore: Option<&str>,
        carried: Option<&Carried>,
    ) -> Result<(), Hit> {
        let pts = &traj.points;
        let Some(first) = pts.first() else {
            return Ok(());
        };
        // Where the arm is now it already is: what the model has it touching there (a box
        // drawn round a held object next to a neighbour, an estimate a little too large) may
        // stay in contact, as long as the motion takes it no deeper.
        let scene = self.prepare(scene, ignore);
        let tolerated = self.contacts(&scene, &first.positions, half_width, carried)?;
        for w in pts.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            let span = a
                .positions
                .iter()
                .zip(&b.positions)
                .map(|(x, y)| (y - x).abs())
                .fold(0.0, f64::max);
            let n = (span / self.max_step.max(1e-6)).ceil().max(1.0) as usize;
            for i in 1..=n {
                let t = a.time_from_start
                    + (b.time_from_start - a.time_from_start) * i as f64 / n as f64;
                let (q, _) = traj.sample(t);
                self.first_contact(&scene, &q, half_width, carried, &tolerated)?;
            }
        }
        Ok(())
    }
}

/// The table as a slab 1 m thick under its top, grown by `grow`, 20 m wide.
fn table_shape(table_z: f64, grow: f64) -> (Pose, SharedShape) {
    (
        Pose::from_translation(Vec3::new(0.0, 0.0, (table_z - 0.5 + grow) as f32)),
        SharedShape::new(Cuboid::new(Vec3::new(10.0, 10.0, 0.5))),
    )
}

/// A scene model's shapes, posed and grown, ready to check configurations against
/// ([`Checker::prepare`]).
pub struct Prepared<'s> {
    /// The table slab.
    table: (Pose, SharedShape),
    /// The obstacles checked, each with its index in the scene model.
    obstacles: Vec<(usize, &'s Obstacle, Pose, SharedShape)>,
}

/// A pair that may touch: a part of the arm (its index) or [`CARRIED`], and an obstacle (its
/// index in the scene model) or [`TABLE`].
type Pair = (usize, usize);

/// The carried object, in a [`Pair`].
const CARRIED: usize = usize::MAX;

/// The table, in a [`Pair`].
const TABLE: usize = usize::MAX;

/// How much deeper (m) a contact present at the start of a motion may get along it before it
/// counts as a collision (the depth of sampled configurations wavers by less).
const DEEPER_TOLERANCE: f32 = 0.001;

/// How deep two touching shapes interpenetrate (m, ≥ 0); infinite when parry cannot say (such
/// a contact is never tolerated).
fn penetration(
    p1: &Pose,
    s1: &dyn parry3d::shape::Shape,
    p2: &Pose,
    s2: &dyn parry3d::shape::Shape,
) -> f32 {
    match parry3d::query::contact(p1, s1, p2, s2, 0.0) {
        Ok(Some(c)) => (-c.dist).max(0.0),
        Ok(None) => 0.0,
        Err(_) => f32::INFINITY,
    }
}

fn touches(
    p1: &Pose,
    s1: &dyn parry3d::shape::Shape,
    p2: &Pose,
    s2: &dyn parry3d::shape::Shape,
) -> bool {
    intersection_test(p1, s1, p2, s2)
        .map(|r| r.intersecting)
        .unwrap_or(true)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skills::SkillConfig;

    fn xarm() -> RobotModel {
        let assets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets");
        RobotModel::xarm6(&assets).expect("the project's xArm 6")
    }

    /// Joint values with the tool pointing down at `p` (the skills' tool orientation at yaw 0).
    fn down_at(kin: &Kinematics, p: [f64; 3]) -> Vec<f64> {
        let target = na::Isometry3::from_parts(
            na::Translation3::new(p[0], p[1], p[2]),
            na::UnitQuaternion::from_axis_angle(&na::Vector3::x_axis(), std::f64::consts::PI),
        );
        kin.ik(&target, &SkillConfig::default().home)
            .expect("reachable")
    }

    #[test]
    fn the_arm_at_home_over_an_empty_table_touches_nothing() {
        let model = xarm();
        let (kin, arm) = (Kinematics::new(&model), ArmGeometry::new(&model));
        let home = SkillConfig::default().home;
        let c = Checker::new(&kin, &arm, 0.0, &home);
        assert!(
            c.allowed_table.iter().any(|a| *a),
            "the base stands on the table"
        );
        assert!(!c.allowed_table.iter().all(|a| *a));
        let scene = SceneModel::default();
        assert_eq!(c.check(&scene, &home, 0.04, None, None), Ok(()));
    }

    #[test]
    fn fingers_pushed_into_the_table_are_a_collision() {
        let model = xarm();
        let (kin, arm) = (Kinematics::new(&model), ArmGeometry::new(&model));
        let c = Checker::new(&kin, &arm, 0.0, &SkillConfig::default().home);
        let scene = SceneModel::default();
        // The tool point 2 cm above the table: the fingertips reach 2 cm below it.
        let q = down_at(&kin, [0.4, 0.0, 0.01]);
        let err = c.check(&scene, &q, 0.04, None, None).unwrap_err();
        assert_eq!(err.obstacle, "table", "{err}");
        assert!(err.link.contains("finger"), "{err}");
        let q = down_at(&kin, [0.4, 0.0, 0.10]);
        assert_eq!(c.check(&scene, &q, 0.04, None, None), Ok(()));
    }

    #[test]
    fn a_bottle_beside_the_target_meets_the_open_fingers_but_not_closed_ones() {
        let model = xarm();
        let (kin, arm) = (Kinematics::new(&model), ArmGeometry::new(&model));
        let c = Checker::new(&kin, &arm, 0.0, &SkillConfig::default().home);
        // A 5 cm cube at (0.4, 0) and a bottle 5.5 cm from its centre across the closing axis.
        let target = Obstacle::from_box("cube", [0.4, 0.0, 0.025], [0.05; 3], 0.0);
        let q = down_at(&kin, [0.4, 0.0, 0.045]);
        // With the executor's tool orientation at yaw 0 the fingers open along world y: a
        // bottle 4 cm wide whose near side is 4 cm from the cube's centre, 8.5 cm tall (just
        // under the palm; a taller one meets the palm, 13 cm wide, whatever the fingers do).
        let bottle = Obstacle::from_box("bottle", [0.4, 0.06, 0.0425], [0.04, 0.04, 0.085], 0.0);
        let scene = SceneModel {
            table_z: 0.0,
            obstacles: vec![target, bottle],
        };
        let open = c.check(&scene, &q, 0.0425, Some("cube"), None).unwrap_err();
        assert_eq!(open.obstacle, "bottle", "{open}");
        assert_eq!(c.check(&scene, &q, 0.02, Some("cube"), None), Ok(()));
        // Not ignoring the target: the closed fingers are inside it.
        assert!(c.check(&scene, &q, 0.02, None, None).is_err());
        // Twice as tall, it meets the palm even with the fingers closed.
        let mut tall = scene.clone();
        tall.obstacles[1] = Obstacle::from_box("bottle", [0.4, 0.06, 0.1], [0.04, 0.04, 0.2], 0.0);
        assert!(c.check(&tall, &q, 0.02, Some("cube"), None).is_err());
    }

    #[test]
    fn a_wall_between_pick_and_place_is_met_along_the_low_path_and_cleared_above_it() {
        use crate::skills::joint_limits;
        use crate::trajectory::joint_move;
        let model = xarm();
        let (kin, arm) = (Kinematics::new(&model), ArmGeometry::new(&model));
        let c = Checker::new(&kin, &arm, 0.0, &SkillConfig::default().home);
        let wall = Obstacle::from_box("wall", [0.4, 0.0, 0.1], [0.3, 0.02, 0.2], 0.0);
        let scene = SceneModel {
            table_z: 0.0,
            obstacles: vec![wall],
        };
        let limits = joint_limits(&model, 1.0, 4.0);
        let names = model.joint_names();
        let (a, b) = (
            down_at(&kin, [0.4, -0.15, 0.12]),
            down_at(&kin, [0.4, 0.15, 0.12]),
        );
        assert_eq!(c.check(&scene, &a, 0.04, None, None), Ok(()));
        assert_eq!(c.check(&scene, &b, 0.04, None, None), Ok(()));
        let low = joint_move(&names, &limits, &a, &b, 0.01);
        let hit = c
            .check_trajectory(&scene, &low, 0.04, None, None)
            .unwrap_err();
        assert_eq!(hit.obstacle, "wall", "{hit}");
        // Through a via point 40 cm up, both legs are clear.
        let via = down_at(&kin, [0.4, 0.0, 0.40]);
        for (x, y) in [(&a, &via), (&via, &b)] {
            let leg = joint_move(&names, &limits, x, y, 0.01);
            let r = c.check_trajectory(&scene, &leg, 0.04, None, None);
            assert_eq!(r, Ok(()), "a leg over the wall");
        }
    }

    #[test]
    fn a_carried_object_is_checked_with_the_arm() {
        let model = xarm();
        let (kin, arm) = (Kinematics::new(&model), ArmGeometry::new(&model));
        let c = Checker::new(&kin, &arm, 0.0, &SkillConfig::default().home);
        let scene = SceneModel {
            table_z: 0.0,
            obstacles: vec![Obstacle::from_box("box", [0.4, 0.0, 0.05], [0.1; 3], 0.0)],
        };
        // The tool 20 cm up: the arm clears the 10 cm box, a 12 cm tall object hanging 6 cm
        // below the tool point does not.
        let q = down_at(&kin, [0.4, 0.0, 0.2]);
        assert_eq!(c.check(&scene, &q, 0.04, None, None), Ok(()));
        let held = Carried {
            centre_in_tool: [0.0, 0.0, 0.06],
            half_extents: [0.03, 0.03, 0.06],
        };
        let hit = c.check(&scene, &q, 0.03, None, Some(&held)).unwrap_err();
        assert_eq!(
            (hit.link.as_str(), hit.obstacle.as_str()),
            ("carried object", "box")
        );
    }

    #[test]
    fn a_contact_where_the_motion_starts_may_stay_but_not_deepen() {
        use crate::skills::joint_limits;
        use crate::trajectory::joint_move;
        let model = xarm();
        let (kin, arm) = (Kinematics::new(&model), ArmGeometry::new(&model));
        let c = Checker::new(&kin, &arm, 0.0, &SkillConfig::default().home);
        let limits = joint_limits(&model, 1.0, 4.0);
        let names = model.joint_names();
        // A held 4 cm cube just lifted off the table at (0.4, 0), its box believed to overlap a
        // 4 cm tall neighbour by 1 cm (with the margin): as a box drawn round a round object
        // would. The fingers beside the cube overlap it too.
        let held = Carried {
            centre_in_tool: [0.0, 0.0, 0.02],
            half_extents: [0.02; 3],
        };
        let neighbour = Obstacle::from_box("neighbour", [0.4, 0.065, 0.02], [0.1, 0.1, 0.04], 0.0);
        let scene = SceneModel {
            table_z: 0.0,
            obstacles: vec![neighbour],
        };
        let start = down_at(&kin, [0.4, 0.0, 0.045]);
        let hit = c
            .check(&scene, &start, 0.02, None, Some(&held))
            .unwrap_err();
        assert_eq!(hit.obstacle, "neighbour");
        // Straight up: the overlap stays as it was until the cube clears the neighbour's top.
        let up = down_at(&kin, [0.4, 0.0, 0.25]);
        let lift = joint_move(&names, &limits, &start, &up, 0.01);
        assert_eq!(
            c.check_trajectory(&scene, &lift, 0.02, None, Some(&held)),
            Ok(())
        );
        // Sideways into the neighbour: deeper, a collision.
        let into = down_at(&kin, [0.4, 0.03, 0.045]);
        let push = joint_move(&names, &limits, &start, &into, 0.01);
        let hit = c
            .check_trajectory(&scene, &push, 0.02, None, Some(&held))
            .unwrap_err();
        assert_eq!(hit.obstacle, "neighbour", "{hit}");
        // A contact that was not there at the start is one, however shallow.
        let clear = down_at(&kin, [0.4, -0.05, 0.045]);
        assert_eq!(c.check(&scene, &clear, 0.02, None, Some(&held)), Ok(()));
        let back = joint_move(&names, &limits, &clear, &start, 0.01);
        assert!(
            c.check_trajectory(&scene, &back, 0.02, None, Some(&held))
                .is_err()
        );
    }

    #[test]
    fn a_target_boxed_in_on_all_sides_has_no_clear_grasp_and_a_free_one_has_every_yaw() {
        let model = xarm();
        let (kin, arm) = (Kinematics::new(&model), ArmGeometry::new(&model));
        let home = SkillConfig::default().home;
        let c = Checker::new(&kin, &arm, 0.0, &home);
        let cube = Obstacle::from_box("cube", [0.4, 0.0, 0.025], [0.05; 3], 0.0);
        let yaws: Vec<f64> = (0..9).map(|k| (k as f64 * 10.0).to_radians()).collect();
        let free = SceneModel {
            table_z: 0.0,
            obstacles: vec![cube.clone()],
        };
        let at = [0.4, 0.0, 0.045];
        assert_eq!(
            c.clear_grasp_yaws(&free, "cube", at, &yaws, 0.0425, &home),
            yaws
        );
        // Four 6 cm walls 2 cm beyond the cube's faces.
        let mut boxed = free.clone();
        for (dx, dy, sx, sy) in [
            (0.055, 0.0, 0.01, 0.13),
            (-0.055, 0.0, 0.01, 0.13),
            (0.0, 0.055, 0.13, 0.01),
            (0.0, -0.055, 0.13, 0.01),
        ] {
            boxed.obstacles.push(Obstacle::from_box(
                "wall",
                [0.4 + dx, dy, 0.03],
                [sx, sy, 0.06],
                0.0,
            ));
        }
        assert!(
            c.clear_grasp_yaws(&boxed, "cube", at, &yaws, 0.0425, &home)
                .is_empty()
        );
        // Two walls only, across y: the grasps closing along x are clear, those along y not.
        let mut two = free.clone();
        two.obstacles.extend(boxed.obstacles[3..].iter().cloned());
        let clear = c.clear_grasp_yaws(&two, "cube", at, &yaws, 0.0425, &home);
        assert!(
            clear.contains(&yaws[8]) && !clear.contains(&yaws[0]),
            "{clear:?}"
        );
    }
}
