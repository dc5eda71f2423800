//! The IK skill executor: grounded pick-and-place skills on any [`Arm`] with a [`Gripper`].
//!
//! Skills take world-frame arguments in metres (a centroid and an axis-aligned size, as the
//! planner grounds them) and turn them into tool poses, IK solutions and limit-respecting joint
//! trajectories. The tool points straight down; the fingers close across the object's narrower
//! horizontal extent.

use k::nalgebra as na;

use crate::arm::Arm;
use crate::clearance::{ArmGeometry, Carried, Checker, SceneModel};
use crate::error::KinematicsError;
use crate::error::RobotError;
use crate::gripper::Gripper;
use crate::kinematics::{Isometry, Kinematics};
use crate::limited::Limited;
use crate::limits::JointLimit;
use crate::model::RobotModel;
use crate::trajectory::{JointTrajectory, joint_move, timed_path};

/// Settings of the skills.
#[derive(Clone, Debug, PartialEq)]
pub struct SkillConfig {
    /// Height of the pre-grasp pose above the object's top (m).
    pub approach_height: f64,
    /// Lift above the grasp height (m).
    pub lift_height: f64,
    /// Height above the table that the fingertips, or the bottom of a carried object, keep while
    /// travelling between places (m): clear of the tallest object on the table.
    pub travel_height: f64,
    /// Tool speed on straight-line moves (m/s).
    pub cartesian_speed: f64,
    /// Tool acceleration on straight-line moves (m/s²).
    pub cartesian_accel: f64,
    /// Joint speed limit (rad/s), at most the xArm's π.
    pub joint_speed: f64,
    /// Joint acceleration limit (rad/s²), at most the xArm's 20.
    pub joint_accel: f64,
    /// Grip force per finger (N).
    pub grasp_force: f64,
    /// Joint speed limit while carrying an object (rad/s).
    pub carry_joint_speed: f64,
    /// Joint acceleration limit while carrying an object (rad/s²).
    pub carry_joint_accel: f64,
    /// Extra opening beyond the object's width before closing (m).
    pub open_margin: f64,
    /// Height of the table top in the world (m).
    pub table_z: f64,
    /// Lowest the fingertips may go above the table (m).
    pub fingertip_clearance: f64,
    /// Distance from the tool point down to the fingertips (m).
    pub fingertip_below_tcp: f64,
    /// Distance from the tool point up to the gripper body (the palm), which must stay above an
    /// object's top (m).
    pub palm_above_tcp: f64,
    /// Height (m) above the destination surface at which a held object's estimated bottom is
    /// released: the estimate of where its bottom is errs by up to a centimetre, and an object
    /// lowered onto the surface early stops the arm short of its target (a real arm reports it).
    pub place_clearance: f64,
    /// With a scene model, how far from the destination (m) a held object may be put down
    /// when the destination itself has no room for it (the wrist is turned first).
    pub place_search_radius: f64,
    /// Joint tolerance for arrival (rad).
    pub tolerance: f64,
    /// Home joint positions.
    pub home: Vec<f64>,
}

impl Default for SkillConfig {
    fn default() -> Self {
        Self {
            approach_height: 0.08,
            lift_height: 0.05,
            travel_height: 0.22,
            cartesian_speed: 0.15,
            cartesian_accel: 0.6,
            joint_speed: std::f64::consts::PI,
            joint_accel: 20.0,
            grasp_force: 15.0,
            carry_joint_speed: 1.2,
            carry_joint_accel: 4.0,
            open_margin: 0.04,
            table_z: 0.0,
            fingertip_clearance: 0.006,
            fingertip_below_tcp: 0.02,
            palm_above_tcp: 0.052,
            place_clearance: 0.01,
            place_search_radius: 0.02,
            tolerance: 0.002,
            home: vec![0.0, -0.6, -1.0, 0.0, 1.6, 0.0],
        }
    }
}

/// Why a skill failed.
#[derive(Debug, thiserror::Error)]
pub enum SkillError {
    /// IK found no joint values for a pose within reach.
    #[error("{what}: IK failed for ({:.3}, {:.3}, {:.3}): {source}", at[0], at[1], at[2])]
    IkFailed {
        /// Which pose.
        what: &'static str,
        /// Where (m).
        at: [f64; 3],
        /// Why.
        source: KinematicsError,
    },
    /// A pose the tool cannot reach.
    #[error("{what}: the tool cannot reach ({:.3}, {:.3}, {:.3}): {source}", at[0], at[1], at[2])]
    Unreachable {
        /// Which pose.
        what: &'static str,
        /// Where (m).
        at: [f64; 3],
        /// Why.
        source: KinematicsError,
    },
    /// The object is wider than the gripper opens.
    #[error("object width {width:.3} m exceeds the gripper's opening {max:.3} m")]
    TooWide {
        /// Width across the closing axis (m).
        width: f64,
        /// Widest opening (m).
        max: f64,
    },
    /// The fingers closed on nothing.
    #[error("grasp missed: the fingers closed to {width:.4} m")]
    GraspMissed {
        /// Final opening (m).
        width: f64,
    },
    /// The object fell out while moving.
    #[error("object dropped during {during}")]
    ObjectDropped {
        /// The skill that noticed.
        during: &'static str,
    },
    /// The arm was blocked during a move and stopped (the xArm's C31).
    #[error("collision during {what}: {detail}")]
    Collision {
        /// Which move.
        what: &'static str,
        /// What the arm reported.
        detail: String,
    },
    /// The move, checked against the scene model before it was sent, would touch something: the
    /// arm did not move (an abstention: "cannot reach without collision").
    #[error("cannot reach without collision: {what}: {detail}")]
    WouldCollide {
        /// Which move.
        what: &'static str,
        /// What would touch what.
        detail: String,
    },
    /// A pose of the plan, checked before anything moves, is beyond the arm's reach at every
    /// turn of the tool about the vertical.
    #[error("cannot reach the plan's {what} pose at ({:.3}, {:.3}, {:.3}) at any turn of the tool: {source}", at[0], at[1], at[2])]
    OutOfReach {
        /// Which pose.
        what: &'static str,
        /// Where the tool point would be (m).
        at: [f64; 3],
        /// Why (the last turn tried).
        source: KinematicsError,
    },
    /// Nothing is held, but the skill needs an object.
    #[error("{0} needs a grasped object")]
    NotHolding(&'static str),
    /// A skill failed with the object in the gripper, and setting it back down where it was
    /// picked failed too: the arm holds it still where it stopped.
    #[error(
        "{failure}; setting the object back where it was picked failed too ({set_back}): the arm holds it where it stopped"
    )]
    NotSetBack {
        /// The failure that stopped the plan.
        failure: Box<SkillError>,
        /// Why the object could not be set back.
        set_back: Box<SkillError>,
    },
    /// The backend failed.
    #[error(transparent)]
    Robot(#[from] RobotError),
}

#[derive(Clone, Copy, Debug)]
struct Held {
    /// Height of the tool point above the object's bottom when grasped (m).
    tcp_above_bottom: f64,
    /// Opening before the grasp (m).
    open_width: f64,
    /// The object's centre from the tool point in the tool frame's x and y (m): zero for a
    /// grasp at the centroid.
    centre_in_tool: [f64; 2],
}

impl Held {
    /// Where the tool point goes (x, y; `p`'s z kept) for the object's centre to be over `p`
    /// with the tool turned to `yaw`.
    fn tool_over(&self, p: [f64; 3], yaw: f64) -> [f64; 3] {
        // The tool frame's x and y in the world, pointing down: (cos ψ, sin ψ) and
        // (sin ψ, −cos ψ).
        let [ox, oy] = self.centre_in_tool;
        let (s, c) = yaw.sin_cos();
        [p[0] - (c * ox + s * oy), p[1] - (s * ox - c * oy), p[2]]
    }
}

/// How far below the object's own top, and at most how far above its seen bottom, an obstacle's
/// top must be to count as what the object rests on (m).
const SUPPORT_MARGIN: f64 = 0.01;

/// Spacing (m) of the rings of spots around a destination that has no room.
const PLACE_RING: f64 = 0.0025;

/// A grasp the approach settled on.
#[derive(Clone, Copy, Debug)]
struct GraspChoice {
    /// Tool yaw (rad).
    yaw: f64,
    /// The object's extent across the fingers (m).
    across: f64,
    /// Its extent along the tool's x (m).
    along: f64,
    /// The grasp point's offset from the centroid (world x, y; m).
    offset: [f64; 2],
    /// Opening beyond the width across the fingers (m).
    open_margin: f64,
    /// Whether it is another grasp than the executor's first choice, taken because that one
    /// would collide.
    avoided: bool,
}

/// Room the open fingers need beyond an object's width (m): an object wider than the stroke less
/// this is too wide to grasp.
pub const GRASP_MARGIN: f64 = 0.005;

/// The tool height (m) at which the fingertips are `h` above the table.
/// How far above the tallest obstacle a carried object's bottom passes on a transport that goes
/// over the obstacles (m).
const VIA_CLEARANCE: f64 = 0.03;

fn tcp_for_tips(c: &SkillConfig, h: f64) -> f64 {
    c.table_z + h + c.fingertip_below_tcp
}

/// Pick-and-place skills over an arm with a gripper.
pub struct SkillExecutor<B: Arm + Gripper> {
    /// The robot, behind the executor's joint limits.
    pub backend: Limited<B>,
    kin: Kinematics,
    limits: Vec<JointLimit>,
    names: Vec<String>,
    max_width: f64,
    /// Settings.
    pub config: SkillConfig,
    yaw: f64,
    held: Option<Held>,
    placed_top: Option<f64>,
    /// What the robot believes is on the table; when set, every move is checked against it
    /// before it is sent ([`Self::set_scene`]).
    scene: Option<SceneModel>,
    geometry: ArmGeometry,
    /// Half the commanded finger opening (m).
    opening: f64,
    /// The object approached (centroid, size) and whether it is in the fingers.
    focus: Option<([f64; 3], [f64; 3], bool)>,
    /// Where the held object is being put, from transport to the end of the retreat.
    destination: Option<[f64; 3]>,
    /// Where it goes down, with a scene model: the destination, or the free spot next to it
    /// that [`Self::transport`] chose.
    spot: Option<[f64; 3]>,
    /// The box (centre, full size; world axes) of the object the held one goes into or onto,
    /// as the plan has it, while a transport or place to it runs.
    destination_object: Option<([f64; 3], [f64; 3])>,
    /// Wall seconds of every check of a move against the scene model.
    check_times: Vec<f64>,
    /// Wall seconds of each search and check with the scene model, by skill.
    planning_times: Vec<(&'static str, f64)>,
    /// Where the grasp point is from the centroid of the object approached (world x, y; m).
    grasp_offset: [f64; 2],
    /// The skills that took another way than their first because the scene model said the
    /// first would collide, in order.
    avoided: Vec<&'static str>,
    /// The skill being carried out, for the planning times.
    skill: &'static str,
}

/// The tool yaws that grip as `yaw` does (the fingers are symmetric): it, and half a turn
/// either way.
fn same_grip(yaw: f64) -> [f64; 3] {
    [yaw, yaw - std::f64::consts::PI, yaw + std::f64::consts::PI]
}

/// How far the joints turn from `q0` to `q` (rad, summed).
fn joint_turn(q: &[f64], q0: &[f64]) -> f64 {
    q.iter().zip(q0).map(|(a, b)| (a - b).abs()).sum()
}

/// The tool pose for a tool point at `p` pointing down, turned by `yaw` about world z.
fn tool_pose_at(p: [f64; 3], yaw: f64) -> Isometry {
    let r = na::UnitQuaternion::from_axis_angle(&na::Vector3::z_axis(), yaw)
        * na::UnitQuaternion::from_axis_angle(&na::Vector3::x_axis(), std::f64::consts::PI);
    Isometry::from_parts(na::Translation3::new(p[0], p[1], p[2]), r)
}

/// The xArm limits a model's joints get: the URDF position limits, speed ≤ `speed`, acceleration `accel`.
pub fn joint_limits(model: &RobotModel, speed: f64, accel: f64) -> Vec<JointLimit> {
    model
        .arm_joints
        .iter()
        .map(|j| JointLimit {
            lower: j.lower,
            upper: j.upper,
            velocity: if j.velocity > 0.0 {
                j.velocity.min(speed)
            } else {
                speed
            },
            acceleration: accel,
        })
        .collect()
}

impl<B: Arm + Gripper> SkillExecutor<B> {
    /// An executor for `backend` driving the arm of `model`; every trajectory is checked against
    /// the model's joint limits (speed and acceleration capped by `config`) before it is sent.
    pub fn new(backend: B, model: &RobotModel, config: SkillConfig) -> Self {
        let limits = joint_limits(
            model,
            config
                .joint_speed
                .min(crate::xarm::command::MAX_JOINT_SPEED),
            config
                .joint_accel
                .min(crate::xarm::command::MAX_JOINT_ACCEL),
        );
        Self {
            backend: Limited::new(backend, limits.clone()),
            kin: Kinematics::new(model),
            limits,
            names: model.joint_names(),
            max_width: model.gripper.as_ref().map(|g| g.max_width()).unwrap_or(0.0),
            config,
            yaw: 0.0,
            held: None,
            placed_top: None,
            scene: None,
            geometry: ArmGeometry::new(model),
            opening: model.gripper.as_ref().map(|g| g.joint.upper).unwrap_or(0.0),
            focus: None,
            destination: None,
            spot: None,
            destination_object: None,
            planning_times: Vec::new(),
            grasp_offset: [0.0, 0.0],
            avoided: Vec::new(),
            skill: "",
            check_times: Vec::new(),
        }
    }

    /// Wall seconds each check of a move against the scene model took, in order.
    pub fn check_times(&self) -> &[f64] {
        &self.check_times
    }

    /// Wall seconds of planning with the scene model, in order, each with the skill it was for
    /// (the one carried out: `transport` also for its search of a free spot to put the object
    /// down): the checks of [`Self::check_times`] and the searches.
    pub fn planning_times(&self) -> &[(&'static str, f64)] {
        &self.planning_times
    }

    /// The collisions the scene model avoided, in order: each skill that took another way
    /// than its first because the first would have collided (`approach`: another grasp yaw,
    /// point or opening; `transport`: over the obstacles; `place`: another spot, wrist turn or
    /// release opening).
    pub fn avoided(&self) -> &[&'static str] {
        &self.avoided
    }

    /// Sets the scene model every move is checked against (`None`: moves are not checked).
    /// In episodes it comes from the scene graph's nodes at execution time, never from the
    /// simulator's truth. A move that would touch an obstacle, the table, or (while carrying)
    /// make the carried object touch an obstacle is refused before it is sent
    /// ([`SkillError::WouldCollide`]). The object being picked is left out of the check, and so,
    /// while placing, is whatever stands under the destination (the bowl it goes into).
    pub fn set_scene(&mut self, scene: Option<SceneModel>) {
        self.scene = scene;
    }

    /// The scene model in use.
    pub fn scene(&self) -> Option<&SceneModel> {
        self.scene.as_ref()
    }

    /// Checks `traj` against the scene model, as the executor is about to send it.
    fn check_motion(
        &mut self,
        what: &'static str,
        traj: &JointTrajectory,
    ) -> Result<(), SkillError> {
        let t0 = std::time::Instant::now();
        let r = self.check_against_scene(what, traj);
        if self.scene.is_some() {
            let dt = t0.elapsed().as_secs_f64();
            self.check_times.push(dt);
            self.planning_times.push((self.skill, dt));
        }
        r
    }

    /// The scene model as the next move sees it: without the object being picked (and, while
    /// placing, what stands under the destination), and the carried object, if one is held.
    fn effective_scene(&self) -> Option<(SceneModel, Option<Carried>)> {
        let focus = self.focus.map(|(c, size, _)| (c, size));
        let scene = self.scene_without(focus, self.destination, self.destination_object)?;
        let carried = match (self.focus, self.held) {
            // The object hangs below the tool point, its bottom `tcp_above_bottom` below; the
            // focus size is along the tool's x and y (the fingers close along y).
            (Some((_, size, true)), Some(h)) => Some(Carried {
                centre_in_tool: [
                    h.centre_in_tool[0],
                    h.centre_in_tool[1],
                    h.tcp_above_bottom - 0.5 * size[2],
                ],
                half_extents: size.map(|v| 0.5 * v),
            }),
            _ => None,
        };
        Some((scene, carried))
    }

    /// The scene model without the obstacle at `focus` (a centroid and a size: the one whose
    /// centre is within half its longer side of the centroid) and what the object goes into or
    /// onto at `destination` or is the destination `object` ([`under_destination`]); `None`
    /// without a scene model.
    fn scene_without(
        &self,
        focus: Option<([f64; 3], [f64; 3])>,
        destination: Option<[f64; 3]>,
        object: Option<([f64; 3], [f64; 3])>,
    ) -> Option<SceneModel> {
        let scene = self.scene.as_ref()?;
        let horizontal =
            |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        let under = destination.map(|d| under_destination(&scene.obstacles, d, object));
        let obstacles = scene
            .obstacles
            .iter()
            .enumerate()
            .filter(|(k, o)| {
                let is_focus = focus.is_some_and(|(c, size)| {
                    horizontal(o.centre, c) < 0.5 * size[0].max(size[1]).max(0.01)
                });
                let is_destination = under.as_ref().is_some_and(|u| u[*k]);
                !is_focus && !is_destination
            })
            .map(|(_, o)| o.clone())
            .collect();
        Some(SceneModel {
            table_z: scene.table_z,
            obstacles,
        })
    }

    fn checker(&self) -> Checker<'_> {
        let table_z = self
            .scene
            .as_ref()
            .map(|s| s.table_z)
            .unwrap_or(self.config.table_z);
        Checker::new(&self.kin, &self.geometry, table_z, &self.config.home)
    }

    fn check_against_scene(
        &self,
        what: &'static str,
        traj: &JointTrajectory,
    ) -> Result<(), SkillError> {
        let Some((effective, carried)) = self.effective_scene() else {
            return Ok(());
        };
        self.checker()
            .check_trajectory(&effective, traj, self.opening, None, carried.as_ref())
            .map_err(|hit| SkillError::WouldCollide {
                what,
                detail: hit.to_string(),
            })
    }

    /// The kinematics used.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kin
    }

    /// The tool pose for a tool point at `p` pointing down with the executor's yaw.
    fn tool_pose(&self, p: [f64; 3]) -> Isometry {
        tool_pose_at(p, self.yaw)
    }

    fn solve(&self, what: &'static str, p: [f64; 3], seed: &[f64]) -> Result<Vec<f64>, SkillError> {
        self.kin
            .ik(&self.tool_pose(p), seed)
            .map_err(|source| SkillError::Unreachable {
                what,
                at: p,
                source,
            })
    }

    fn timeout(&self, duration: f64) -> f64 {
        duration * 1.5 + 1.0
    }

    /// Sends `traj` and waits for it; a blocked arm is [`SkillError::Collision`] naming `what`.
    fn follow(&mut self, what: &'static str, traj: JointTrajectory) -> Result<(), SkillError> {
        self.check_motion(what, &traj)?;
        let timeout = self.timeout(traj.duration());
        let motion = self.backend.send_joint_trajectory(traj)?;
        match self
            .backend
            .wait_until_reached(motion, self.config.tolerance, timeout)
        {
            Err(RobotError::Collision(detail)) => Err(SkillError::Collision { what, detail }),
            r => Ok(r?),
        }
    }

    /// The joint limits while carrying an object (slower).
    fn carry_limits(&self) -> Vec<JointLimit> {
        self.limits
            .iter()
            .map(|l| JointLimit {
                velocity: l.velocity.min(self.config.carry_joint_speed),
                acceleration: l.acceleration.min(self.config.carry_joint_accel),
                ..*l
            })
            .collect()
    }

    /// A joint-space move of the tool to `p` (slower while carrying).
    fn move_to(
        &mut self,
        what: &'static str,
        p: [f64; 3],
        carrying: bool,
    ) -> Result<(), SkillError> {
        let q0 = self.backend.current_joint_positions()?;
        let q1 = self.solve(what, p, &q0)?;
        let limits = if carrying {
            self.carry_limits()
        } else {
            self.limits.clone()
        };
        let traj = joint_move(&self.names, &limits, &q0, &q1, 0.01);
        self.follow(what, traj)
    }

    /// A straight-line move of the tool from where it is to `p`.
    fn line_to(&mut self, what: &'static str, p: [f64; 3]) -> Result<(), SkillError> {
        let q0 = self.backend.current_joint_positions()?;
        let traj = self.line_path(what, &q0, p, self.yaw)?;
        self.follow(what, traj)
    }

    /// The trajectory of a straight-line move of the tool from where it is at `q0` to `p`,
    /// pointing down at `yaw` (what [`Self::line_to`] sends): waypoints 1 cm apart, timed.
    fn line_path(
        &self,
        what: &'static str,
        q0: &[f64],
        p: [f64; 3],
        yaw: f64,
    ) -> Result<JointTrajectory, SkillError> {
        let start = self.kin.fk(q0).map_err(|source| SkillError::Unreachable {
            what,
            at: p,
            source,
        })?;
        let a = start.translation.vector;
        let b = na::Vector3::new(p[0], p[1], p[2]);
        let length = (b - a).norm();
        let n = ((length / 0.01).ceil() as usize).max(1);
        let mut waypoints = vec![q0.to_vec()];
        let mut distances = vec![0.0];
        for i in 1..=n {
            let s = i as f64 / n as f64;
            let x = a + (b - a) * s;
            let q = self
                .kin
                .ik(
                    &tool_pose_at([x.x, x.y, x.z], yaw),
                    waypoints.last().expect("seeded"),
                )
                .map_err(|source| SkillError::Unreachable {
                    what,
                    at: p,
                    source,
                })?;
            waypoints.push(q);
            distances.push(length * s);
        }
        Ok(timed_path(
            &self.names,
            &self.limits,
            &waypoints,
            &distances,
            self.config.cartesian_speed,
            self.config.cartesian_accel,
        ))
    }

    fn tool_position(&mut self) -> Result<na::Vector3<f64>, SkillError> {
        let q = self.backend.current_joint_positions()?;
        let t = self.kin.fk(&q).map_err(|source| SkillError::Unreachable {
            what: "current pose",
            at: [0.0; 3],
            source,
        })?;
        Ok(t.translation.vector)
    }

    fn grasp_z(&self, centroid: [f64; 3], size: [f64; 3]) -> f64 {
        let c = &self.config;
        let lowest = c.table_z + c.fingertip_clearance + c.fingertip_below_tcp;
        let bottom = centroid[2] - size[2] / 2.0;
        let top = centroid[2] + size[2] / 2.0;
        // Pads centred on low objects and at most 6 cm above the bottom of taller ones, but with
        // the palm clear of the top (tall objects are taken near the top).
        centroid[2]
            .min(bottom + 0.06)
            .max(top - c.palm_above_tcp + 0.008)
            .max(lowest)
    }

    /// Where the bottom of the object at `centroid` (full `size`) is (m): on what it rests, with
    /// a scene model (the table, or the highest obstacle top under its centroid that is below
    /// the object's own top), however much of its bottom the camera saw (a box of only its top
    /// half puts its bottom in mid-air); without one, the bottom of its box.
    fn resting_bottom(&self, centroid: [f64; 3], size: [f64; 3]) -> f64 {
        let seen = centroid[2] - size[2] / 2.0;
        let Some(scene) = &self.scene else {
            return seen;
        };
        let top = centroid[2] + size[2] / 2.0;
        scene
            .obstacles
            .iter()
            .filter(|o| o.footprint_holds(centroid[0], centroid[1]))
            .map(|o| o.centre[2] + o.half_extents[2])
            .filter(|t| *t < top - SUPPORT_MARGIN && *t <= seen + SUPPORT_MARGIN)
            .fold(scene.table_z, f64::max)
    }

    /// Moves above the object (centroid and full size in metres, world frame, axis-aligned), opens
    /// the gripper across its narrower horizontal side.
    pub fn approach(&mut self, centroid: [f64; 3], size: [f64; 3]) -> Result<(), SkillError> {
        self.approach_oriented(centroid, size, 0.0)
    }

    /// As [`SkillExecutor::approach`] for a footprint turned by `yaw` (rad) about the world z axis:
    /// `size` holds the extents along the footprint's own x and y (and z).
    pub fn approach_oriented(
        &mut self,
        centroid: [f64; 3],
        size: [f64; 3],
        yaw: f64,
    ) -> Result<(), SkillError> {
        self.skill = "approach";
        let width = size[0].min(size[1]);
        if width + GRASP_MARGIN > self.max_width {
            return Err(SkillError::TooWide {
                width,
                max: self.max_width,
            });
        }
        // Closing axis is the tool's y, which points along world (sin ψ, −cos ψ) when pointing down.
        let q0 = self.backend.current_joint_positions()?;
        let narrow_first = size[0] <= size[1];
        let base = yaw
            + if narrow_first {
                std::f64::consts::FRAC_PI_2
            } else {
                0.0
            };
        let top = centroid[2] + size[2] / 2.0;
        let pre_z = top + self.config.approach_height;
        let long = size[0].max(size[1]);
        let grasp_z = self.grasp_z(centroid, size);
        // The direction of the footprint's longer side (world xy).
        let long_axis = if narrow_first {
            [-yaw.sin(), yaw.cos()]
        } else {
            [yaw.cos(), yaw.sin()]
        };
        let choice = match self.scene.is_some() {
            // ψ and ψ + π grip alike: the one with the smaller wrist turn.
            false => GraspChoice {
                yaw: self.smallest_turn(base, [centroid[0], centroid[1], pre_z], &q0),
                across: width,
                along: long,
                offset: [0.0, 0.0],
                open_margin: self.config.open_margin,
                avoided: false,
            },
            true => {
                let t0 = std::time::Instant::now();
                let found =
                    self.clear_grasp(centroid, size, base, width, long, long_axis, grasp_z, &q0);
                self.planning_times
                    .push((self.skill, t0.elapsed().as_secs_f64()));
                found?
            }
        };
        let GraspChoice {
            yaw: grasp_yaw,
            across,
            along,
            offset,
            open_margin,
            avoided,
        } = choice;
        if avoided {
            self.avoided.push("approach");
        }
        self.yaw = grasp_yaw;
        let at = [centroid[0] + offset[0], centroid[1] + offset[1]];
        let pre = [at[0], at[1], pre_z];
        let open = (across + open_margin).min(self.max_width);
        let fingers = self.backend.gripper_move(open, self.config.grasp_force)?;
        self.opening = open / 2.0;
        self.focus = Some((centroid, [along, across, size[2]], false));
        self.grasp_offset = offset;
        // Travel high, then come straight down to the pre-grasp pose.
        let travel = tcp_for_tips(&self.config, self.config.travel_height).max(pre[2]);
        self.rise_to(travel)?;
        let travel = self.reachable_height(pre[0], pre[1], travel, pre[2]);
        match self.move_to("approach", [pre[0], pre[1], travel], false) {
            // Over what stands in the way at the travel height, the fingertips clear of it.
            Err(SkillError::WouldCollide { .. }) if self.scene.is_some() => {
                if !avoided {
                    self.avoided.push("approach");
                }
                let tips = self.config.fingertip_below_tcp;
                self.over_the_obstacles("approach", [pre[0], pre[1], travel], travel, tips, false)?;
            }
            r => r?,
        }
        self.line_to("approach", pre)?;
        self.backend.gripper_wait(fingers, 2.0)?;
        // The object's centre seen from the tool point, in the tool frame (x along the tool's
        // x, y along its closing axis; the tool's z points down, so y is mirrored).
        let (sn, cs) = grasp_yaw.sin_cos();
        let (dx, dy) = (-offset[0], -offset[1]);
        self.held = Some(Held {
            tcp_above_bottom: self.grasp_z(centroid, size) - self.resting_bottom(centroid, size),
            open_width: open,
            centre_in_tool: [cs * dx + sn * dy, -(-sn * dx + cs * dy)],
        });
        Ok(())
    }

    /// Of the tool yaws `yaw`, `yaw − π` and `yaw + π`, the one whose IK solution at `at`
    /// (seeded at `q0`) turns the joints least from `q0`; `yaw` when none is reachable.
    fn smallest_turn(&self, yaw: f64, at: [f64; 3], q0: &[f64]) -> f64 {
        let mut best: Option<(f64, f64)> = None;
        for y in same_grip(yaw) {
            let Ok(q) = self.kin.ik(&tool_pose_at(at, y), q0) else {
                continue;
            };
            let cost = joint_turn(&q, q0);
            if best.is_none_or(|(_, c)| cost < c) {
                best = Some((y, cost));
            }
        }
        best.map(|b| b.0).unwrap_or(yaw)
    }

    /// With a scene model: the grasp whose pre-grasp and grasp poses, fingers open, clear the
    /// neighbours. In order of preference: the full finger opening before a narrower one (1 cm
    /// each side); the centroid before points along the longer side (1.5 cm steps, the fingers
    /// kept 2.5 cm inside its ends); the grasp the executor takes without a scene model (across
    /// the narrower side), then across the longer side where it fits, then the turns between, in
    /// steps of 15° (where the box's extent across the fingers fits them); and among those the
    /// smallest wrist turn. With nothing in the way this is the grasp taken without a model.
    #[allow(clippy::too_many_arguments)]
    fn clear_grasp(
        &self,
        centroid: [f64; 3],
        size: [f64; 3],
        base: f64,
        width: f64,
        long: f64,
        long_axis: [f64; 2],
        grasp_z: f64,
        q0: &[f64],
    ) -> Result<GraspChoice, SkillError> {
        let top = centroid[2] + size[2] / 2.0;
        let reach = (0.5 * long - 0.025).max(0.0);
        let mut offsets = vec![0.0];
        for k in 1..=2 {
            let s = 0.015 * k as f64;
            if s <= reach {
                offsets.extend([s, -s]);
            }
        }
        let checker = self.checker();
        let Some(model) = self.scene_without(Some((centroid, [long, width, size[2]])), None, None)
        else {
            return Err(SkillError::WouldCollide {
                what: "approach",
                detail: "no grasp clears the neighbours (none reachable)".into(),
            });
        };
        let scene = checker.prepare(&model, None);
        let mut blocked: Option<String> = None;
        // The smallest wrist turn among the blocked grasps that the executor would have chosen
        // from without a scene model (the first tier at the centroid, fingers fully open).
        let mut first_blocked: Option<f64> = None;
        for margin in [
            self.config.open_margin,
            0.02_f64.min(self.config.open_margin),
        ] {
            for s in &offsets {
                let offset = [s * long_axis[0], s * long_axis[1]];
                let at = [centroid[0] + offset[0], centroid[1] + offset[1]];
                // The grasp across the narrower side, as without a scene model; then across
                // the longer one where it fits; then the turns between.
                let tiers: [&[usize]; 3] = [&[0], &[6], &[1, 2, 3, 4, 5, 7, 8, 9, 10, 11]];
                for (t, tier) in tiers.into_iter().enumerate() {
                    let first = t == 0 && *s == 0.0 && margin == self.config.open_margin;
                    let mut best: Option<(f64, GraspChoice)> = None;
                    for &k in tier {
                        // θ from the grasp across the narrower side; the box's extents across
                        // and along the fingers at that turn.
                        let theta = k as f64 * std::f64::consts::PI / 12.0;
                        let (st, ct) = (theta.sin().abs(), theta.cos().abs());
                        let across = width * ct + long * st;
                        let along = width * st + long * ct;
                        if across + GRASP_MARGIN > self.max_width {
                            continue;
                        }
                        let open = (across + margin).min(self.max_width);
                        let g = base + theta;
                        for yaw in same_grip(g) {
                            let ik = |p: [f64; 3], seed: &[f64]| {
                                self.kin.ik(&tool_pose_at(p, yaw), seed)
                            };
                            let Ok(q) = ik([at[0], at[1], top + self.config.approach_height], q0)
                            else {
                                continue;
                            };
                            let Ok(q_grasp) = ik([at[0], at[1], grasp_z], &q) else {
                                continue;
                            };
                            // The wrist turn.
                            let cost = joint_turn(&q, q0);
                            let hit = [&q, &q_grasp].into_iter().find_map(|c| {
                                checker.check_prepared(&scene, c, open / 2.0, None).err()
                            });
                            if let Some(hit) = hit {
                                if first && first_blocked.is_none_or(|c| cost < c) {
                                    first_blocked = Some(cost);
                                }
                                blocked.get_or_insert(hit.to_string());
                                continue;
                            }
                            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                                let choice = GraspChoice {
                                    yaw,
                                    across,
                                    along,
                                    offset,
                                    open_margin: margin,
                                    avoided: false,
                                };
                                best = Some((cost, choice));
                            }
                        }
                    }
                    if let Some((cost, mut choice)) = best {
                        // Another way than the first: a later tier, point or opening, or a
                        // blocked grasp with a smaller wrist turn.
                        choice.avoided = !first || first_blocked.is_some_and(|c| c < cost);
                        return Ok(choice);
                    }
                }
            }
        }
        Err(SkillError::WouldCollide {
            what: "approach",
            detail: format!(
                "no grasp clears the neighbours ({})",
                blocked.unwrap_or_else(|| "none reachable".into())
            ),
        })
    }

    /// Goes straight down to the grasp height for the object approached.
    pub fn descend(&mut self, centroid: [f64; 3], size: [f64; 3]) -> Result<(), SkillError> {
        self.skill = "descend";
        let z = self.grasp_z(centroid, size);
        let o = match self.focus {
            Some((c, _, _)) if c == centroid => self.grasp_offset,
            _ => [0.0, 0.0],
        };
        self.line_to("descend", [centroid[0] + o[0], centroid[1] + o[1], z])
    }

    /// Closes the fingers; fails when they close on nothing.
    pub fn grasp(&mut self) -> Result<(), SkillError> {
        self.skill = "grasp";
        let s = self.backend.gripper_close(self.config.grasp_force, 2.0)?;
        self.opening = s.width / 2.0;
        if !s.holding {
            return Err(SkillError::GraspMissed { width: s.width });
        }
        if let Some(f) = &mut self.focus {
            f.2 = true;
        }
        // Release opens wider than the object really is, not than it was estimated to be.
        if let Some(h) = &mut self.held {
            h.open_width = h
                .open_width
                .max(s.width + self.config.open_margin)
                .min(self.max_width);
        }
        Ok(())
    }

    fn check_holding(&mut self, during: &'static str) -> Result<(), SkillError> {
        if !self.backend.gripper_state()?.holding {
            return Err(SkillError::ObjectDropped { during });
        }
        Ok(())
    }

    /// The highest tool height up to `wanted` (and not below `floor`) that the arm reaches above
    /// (x, y): near the edge of the workspace the arm cannot travel as high as it would like.
    fn reachable_height(&self, x: f64, y: f64, wanted: f64, floor: f64) -> f64 {
        self.reachable_height_at(x, y, wanted, floor, self.yaw)
    }

    /// [`Self::reachable_height`] with the tool turned to `yaw`.
    fn reachable_height_at(&self, x: f64, y: f64, wanted: f64, floor: f64, yaw: f64) -> f64 {
        let seed = self.config.home.clone();
        let mut z = wanted;
        while z > floor {
            if self.kin.ik(&tool_pose_at([x, y, z], yaw), &seed).is_ok() {
                return z;
            }
            z -= 0.02;
        }
        floor
    }

    /// Goes straight up to tool height `z` (or as high as the arm reaches) if the tool is below it.
    fn rise_to(&mut self, z: f64) -> Result<(), SkillError> {
        let p = self.tool_position()?;
        let z = self.reachable_height(p.x, p.y, z, p.z);
        if p.z < z - 1e-3 {
            self.line_to("rise", [p.x, p.y, z])?;
        }
        Ok(())
    }

    /// Lifts the held object straight up until its bottom is at the travel height.
    pub fn lift(&mut self) -> Result<(), SkillError> {
        self.skill = "lift";
        let held = self.held.ok_or(SkillError::NotHolding("lift"))?;
        let p = self.tool_position()?;
        let wanted = (p.z + self.config.lift_height)
            .max(self.config.table_z + self.config.travel_height + held.tcp_above_bottom);
        let z = self.reachable_height(p.x, p.y, wanted, p.z + self.config.lift_height);
        self.line_to("lift", [p.x, p.y, z])?;
        self.check_holding("lift")
    }

    /// Carries the held object at the travel height to above `destination` (where its bottom
    /// centre is to go).
    pub fn transport(&mut self, destination: [f64; 3]) -> Result<(), SkillError> {
        self.transport_into(destination, None)
    }

    /// As [`SkillExecutor::transport`], into or onto `object` (its box as the plan has it:
    /// centre and full size, world axes), which the held object and the fingers may then touch
    /// however much of it the scene model saw.
    pub fn transport_into(
        &mut self,
        destination: [f64; 3],
        object: Option<([f64; 3], [f64; 3])>,
    ) -> Result<(), SkillError> {
        self.skill = "transport";
        self.destination_object = object;
        let held = self.held.ok_or(SkillError::NotHolding("transport"))?;
        self.destination = Some(destination);
        self.spot = None;
        let destination = if self.scene.is_some() {
            let t0 = std::time::Instant::now();
            let found = self.free_placement(destination, held);
            self.planning_times
                .push((self.skill, t0.elapsed().as_secs_f64()));
            let (spot, yaw, release) = found?;
            if spot != destination || yaw != self.yaw || release < held.open_width {
                self.avoided.push("place");
            }
            self.yaw = yaw;
            self.spot = Some(spot);
            if let Some(h) = &mut self.held {
                h.open_width = release;
            }
            spot
        } else {
            destination
        };
        // The tool goes where the object's centre ends up over the spot.
        let destination = held.tool_over(destination, self.yaw);
        let p = self.tool_position()?;
        let z = self.descent_top(destination, &held, p.z, self.yaw);
        match self.move_to("transport", [destination[0], destination[1], z], true) {
            // Over the obstacles in between: straight up to a height that clears the tallest
            // of them with the held object, across, and straight down.
            Err(SkillError::WouldCollide { .. }) if self.scene.is_some() => {
                self.avoided.push("transport");
                self.over_the_obstacles("transport", destination, z, held.tcp_above_bottom, true)?;
            }
            r => r?,
        }
        self.check_holding("transport")
    }

    /// The tool height from which the held object goes down to a spot with the tool over it at
    /// `tool` (turned to `yaw`): the lift height above the spot, or the height the tool is at
    /// (`now_z`) if that is higher, as far as the arm reaches.
    fn descent_top(&self, tool: [f64; 3], held: &Held, now_z: f64, yaw: f64) -> f64 {
        let floor = tool[2] + held.tcp_above_bottom + self.config.lift_height;
        self.reachable_height_at(tool[0], tool[1], floor.max(now_z), floor, yaw)
    }

    /// A move of the tool from where it is to above `to` (x, y) at height `z` that goes over
    /// the scene model's obstacles instead of through them: straight up to a height that clears
    /// the tallest of them by [`VIA_CLEARANCE`] with whatever hangs `hang` below the tool point
    /// (the fingertips, or a held object's bottom), across, and straight down. The move across
    /// is checked before anything moves.
    fn over_the_obstacles(
        &mut self,
        what: &'static str,
        to: [f64; 3],
        z: f64,
        hang: f64,
        carrying: bool,
    ) -> Result<(), SkillError> {
        let tallest = self
            .effective_scene()
            .map(|(scene, _)| {
                scene
                    .obstacles
                    .iter()
                    .map(|o| o.centre[2] + o.half_extents[2])
                    .fold(scene.table_z, f64::max)
            })
            .unwrap_or(self.config.table_z);
        let p = self.tool_position()?;
        let via = (tallest + hang + VIA_CLEARANCE).max(z);
        // From as high as the arm reaches above here to as high above `to`.
        let top = self.reachable_height(p.x, p.y, via, p.z);
        let over = self.reachable_height(to[0], to[1], top, z);
        let q_now = self.backend.current_joint_positions()?;
        let q_top = self.solve(what, [p.x, p.y, top], &q_now)?;
        let q_over = self.solve(what, [to[0], to[1], over], &q_top)?;
        let limits = if carrying {
            self.carry_limits()
        } else {
            self.limits.clone()
        };
        let across = joint_move(&self.names, &limits, &q_top, &q_over, 0.01);
        self.check_motion(what, &across)?;
        self.rise_to(top)?;
        self.move_to(what, [to[0], to[1], over], carrying)?;
        if over > z + 1e-3 {
            self.line_to(what, [to[0], to[1], z])?;
        }
        Ok(())
    }

    /// Lowers the held object straight down until its bottom is at `destination`'s height, or
    /// until it touches down first: a guarded move. The object's bottom can be lower than the
    /// grasp estimated (a size misjudged, a slip in the fingers), and then the descent presses it
    /// into the surface until the arm's collision detection stops the arm; that stop is the
    /// contact, so the fault is cleared ([`Arm::clear_fault`]) and the object is placed where it
    /// stands. A stop on any other move is a failure.
    pub fn place(&mut self, destination: [f64; 3]) -> Result<(), SkillError> {
        self.skill = "place";
        let held = self.held.ok_or(SkillError::NotHolding("place"))?;
        // The spot transport chose for this destination, if it chose one.
        let destination = match (self.destination, self.spot) {
            (Some(d), Some(spot)) if d == destination => spot,
            _ => destination,
        };
        let destination = held.tool_over(destination, self.yaw);
        let z = destination[2] + held.tcp_above_bottom + self.config.place_clearance;
        match self.line_to("place", [destination[0], destination[1], z]) {
            Ok(()) => self.placed_top = Some(z),
            Err(SkillError::Collision { detail, .. }) => {
                tracing::debug!("place: touched down early ({detail})");
                self.backend.clear_fault()?;
                self.placed_top = Some(self.tool_position()?.z);
            }
            Err(e) => return Err(e),
        }
        Ok(())
    }

    /// The spot within [`SkillConfig::place_search_radius`] of `destination`, the wrist yaw
    /// and the release opening at which the held object, checked against the scene model, goes
    /// down from where [`Self::transport`] leaves it (along the very path [`Self::place`] will
    /// send), is let go (the fingers opening) and the open fingers back up, clear of the
    /// neighbours:
    /// the destination itself at the current yaw if it is free, else the nearest spot (rings
    /// 2.5 mm apart), each with the smallest wrist turn (steps of 15°, up to 90° either way), and the
    /// usual opening before a narrower one. None free: [`SkillError::WouldCollide`] ("place"),
    /// before anything moves.
    fn free_placement(
        &mut self,
        destination: [f64; 3],
        held: Held,
    ) -> Result<([f64; 3], f64, f64), SkillError> {
        let Some((scene, carried)) = self.effective_scene() else {
            return Ok((destination, self.yaw, held.open_width));
        };
        let q0 = self.backend.current_joint_positions()?;
        let now_z = self.tool_position()?.z;
        let yaw0 = self.yaw;
        let place_z = destination[2] + held.tcp_above_bottom + self.config.place_clearance;
        let mut spots = vec![destination];
        let rings = (self.config.place_search_radius / PLACE_RING).floor() as usize;
        for ring in 1..=rings {
            let r = PLACE_RING * ring as f64;
            let n = 8 * ring;
            for k in 0..n {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                spots.push([
                    destination[0] + r * a.cos(),
                    destination[1] + r * a.sin(),
                    destination[2],
                ]);
            }
        }
        let turns = std::iter::once(0).chain((1..=6).flat_map(|k| [k, -k]));
        let turns: Vec<f64> = turns
            .map(|k| yaw0 + k as f64 * std::f64::consts::PI / 12.0)
            .collect();
        let checker = self.checker();
        let prepared = checker.prepare(&scene, None);
        let mut blocked = None;
        for spot in &spots {
            for &yaw in &turns {
                let tool = held.tool_over(*spot, yaw);
                let top_z = self.descent_top(tool, &held, now_z, yaw);
                let ik = |z: f64| self.kin.ik(&tool_pose_at([tool[0], tool[1], z], yaw), &q0);
                let (Ok(q_place), Ok(q_top)) = (ik(place_z), ik(top_z)) else {
                    continue;
                };
                // The ends first (cheap), then the way down as the place will send it.
                let ends = [
                    checker.check_prepared(&prepared, &q_top, self.opening, carried.as_ref()),
                    checker.check_prepared(&prepared, &q_place, self.opening, carried.as_ref()),
                ];
                if let Some(hit) = ends.into_iter().find_map(Result::err) {
                    blocked.get_or_insert(hit.to_string());
                    continue;
                }
                let Ok(down) = self.line_path("place", &q_top, [tool[0], tool[1], place_z], yaw)
                else {
                    continue;
                };
                if let Err(hit) =
                    checker.check_trajectory(&scene, &down, self.opening, None, carried.as_ref())
                {
                    blocked.get_or_insert(hit.to_string());
                    continue;
                }
                let q_down = down.points.last().map_or(q_place, |p| p.positions.clone());
                // Let go with the fingers opened as usual, or, with neighbours close, 1 cm
                // each side beyond the grip; and back up from there with them open.
                let narrow = (2.0 * self.opening + 0.02).min(held.open_width);
                for open in [held.open_width, narrow] {
                    let release = checker.check_prepared(&prepared, &q_down, open / 2.0, None);
                    let up = release.and_then(|()| {
                        match self.line_path("retreat", &q_down, [tool[0], tool[1], top_z], yaw) {
                            Ok(up) => checker.check_trajectory(&scene, &up, open / 2.0, None, None),
                            Err(_) => Ok(()),
                        }
                    });
                    match up {
                        Ok(()) => return Ok((*spot, yaw, open)),
                        Err(hit) => {
                            blocked.get_or_insert(hit.to_string());
                        }
                    }
                }
            }
        }
        Err(SkillError::WouldCollide {
            what: "place",
            detail: format!(
                "no free spot within {:.0} mm of the destination ({})",
                self.config.place_search_radius * 1e3,
                blocked.unwrap_or_else(|| "none reachable".into())
            ),
        })
    }

    /// Opens the fingers.
    pub fn release(&mut self) -> Result<(), SkillError> {
        self.skill = "release";
        let open = self.held.map(|h| h.open_width).unwrap_or(self.max_width);
        let fingers = self.backend.gripper_move(open, self.config.grasp_force)?;
        self.opening = open / 2.0;
        self.backend.gripper_wait(fingers, 2.0)?;
        self.held = None;
        // The object is no longer where the scene model had it: drop that entry.
        if let (Some((c, size, _)), Some(scene)) = (self.focus.take(), &mut self.scene) {
            let r = 0.5 * size[0].max(size[1]).max(0.01);
            scene.obstacles.retain(|o| {
                ((o.centre[0] - c[0]).powi(2) + (o.centre[1] - c[1]).powi(2)).sqrt() >= r
            });
        }
        Ok(())
    }

    /// Checks, before anything moves, that the tool reaches pointing down at `at` (the tool
    /// point, m) at some turn about the vertical (every 15°: the skills may turn a grasp to
    /// clear its neighbours), by the skills' own IK seeded at the arm's joints now.
    pub fn check_reach(&mut self, what: &'static str, at: [f64; 3]) -> Result<(), SkillError> {
        let q0 = self.backend.current_joint_positions()?;
        let mut last = None;
        for k in 0..12 {
            let yaw = k as f64 * std::f64::consts::PI / 12.0;
            match self.kin.ik(&tool_pose_at(at, yaw), &q0) {
                Ok(_) => return Ok(()),
                Err(e) => last = Some(e),
            }
        }
        Err(SkillError::OutOfReach {
            what,
            at,
            source: last.expect("twelve turns tried"),
        })
    }

    /// The tool-point heights (m) a pick of an object (centroid and full size, m) goes through:
    /// the pre-grasp pose above its top, and the grasp.
    pub fn pick_heights(&self, centroid: [f64; 3], size: [f64; 3]) -> (f64, f64) {
        (
            centroid[2] + size[2] / 2.0 + self.config.approach_height,
            self.grasp_z(centroid, size),
        )
    }

    /// The tool-point height (m) at which an object picked at `centroid` with `size` is set down
    /// with its bottom at `bottom` (m).
    pub fn place_height(&self, centroid: [f64; 3], size: [f64; 3], bottom: f64) -> f64 {
        bottom + self.grasp_z(centroid, size) - (centroid[2] - size[2] / 2.0)
    }

    /// Whether an object is between the fingers (grasped, not yet released).
    pub fn holding(&self) -> bool {
        self.held.is_some()
    }

    /// Sets the held object back down with its bottom centre at `at` (where it was picked, after
    /// a later skill failed with it in the gripper): carried there at the travel height, lowered
    /// with the guarded descent, released, the tool withdrawn; every move checked against the
    /// scene model as any place is (the spot it left is free).
    pub fn set_back(&mut self, at: [f64; 3]) -> Result<(), SkillError> {
        self.transport_into(at, None)?;
        self.place(at)?;
        self.release()?;
        self.retreat()
    }

    /// Where the held object goes down (m, its bottom centre), as [`Self::transport`] chose it
    /// with a scene model: the destination, or the free spot beside it. None without a scene
    /// model (it goes down at the destination itself), before a transport and after the retreat.
    pub fn placement_spot(&self) -> Option<[f64; 3]> {
        self.spot
    }

    /// Backs straight up to the travel height, clear of what was just placed.
    pub fn retreat(&mut self) -> Result<(), SkillError> {
        self.skill = "retreat";
        self.placed_top = None;
        let r = self.retreat_up();
        self.destination = None;
        self.destination_object = None;
        self.spot = None;
        r
    }

    fn retreat_up(&mut self) -> Result<(), SkillError> {
        let p = self.tool_position()?;
        let wanted = tcp_for_tips(&self.config, self.config.travel_height)
            .max(p.z + self.config.lift_height);
        let z = self.reachable_height(p.x, p.y, wanted, p.z + self.config.lift_height);
        self.line_to("retreat", [p.x, p.y, z])
    }

    /// Joint move to the home configuration, after rising to the travel height.
    pub fn home(&mut self) -> Result<(), SkillError> {
        self.skill = "home";
        self.rise_to(tcp_for_tips(&self.config, self.config.travel_height))?;
        let q0 = self.backend.current_joint_positions()?;
        let traj = joint_move(&self.names, &self.limits, &q0, &self.config.home, 0.01);
        self.follow("home", traj)
    }

    /// The whole sequence: approach, descend, grasp, lift, transport, place, release, retreat.
    pub fn pick_and_place(
        &mut self,
        centroid: [f64; 3],
        size: [f64; 3],
        destination: [f64; 3],
    ) -> Result<(), SkillError> {
        self.approach(centroid, size)?;
        self.descend(centroid, size)?;
        self.grasp()?;
        self.lift()?;
        self.transport(destination)?;
        self.place(destination)?;
        self.release()?;
        self.retreat()
    }
}

/// Which of `obstacles` the object placed at `destination` (its bottom centre, world frame)
/// goes into or onto, and so may touch: every one whose footprint holds the point's xy, and, with
/// the destination `object`'s box from the plan (centre, full size, world axes), every one whose
/// centre lies in that box's footprint. The second rule is for a destination the scene model saw
/// only in part (its far side hidden, or cut by the arm in the newest frame): its footprint can
/// stop short of the point the plan chose from a fuller view, and the place then steered clear
/// of the very bowl it was to put the object in.
pub fn under_destination(
    obstacles: &[crate::clearance::Obstacle],
    destination: [f64; 3],
    object: Option<([f64; 3], [f64; 3])>,
) -> Vec<bool> {
    obstacles
        .iter()
        .map(|o| {
            let holds = o.footprint_holds(destination[0], destination[1]);
            let is_object = object.is_some_and(|(oc, size)| {
                (o.centre[0] - oc[0]).abs() <= 0.5 * size[0]
                    && (o.centre[1] - oc[1]).abs() <= 0.5 * size[1]
            });
            holds || is_object
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clearance::Obstacle;

    #[test]
    fn a_destination_seen_in_part_is_still_the_destination_and_its_neighbours_stay() {
        // A bowl 16 cm wide seen only on its near side (as in the standard episode's newest
        // frame): its box ends short of the centre the plan chose from a fuller view. A block
        // stands 9 cm from that centre, a cup beside the bowl.
        let bowl = Obstacle::from_box("bowl#4", [0.296, 0.058, 0.028], [0.16, 0.066, 0.057], 0.0);
        let block = Obstacle::from_box("block#2", [0.30, -0.09, 0.03], [0.05, 0.05, 0.06], 0.0);
        let cup = Obstacle::from_box("cup#7", [0.40, 0.02, 0.03], [0.08, 0.08, 0.06], 0.0);
        let dest = [0.302, 0.023, 0.004];
        let all = [block.clone(), bowl, cup];
        // The plan's bowl: centre and size from the view it was grounded in.
        let planned = Some(([0.302, 0.023, 0.027], [0.165, 0.154, 0.057]));
        assert_eq!(
            under_destination(&all, dest, planned),
            vec![false, true, false]
        );
        // Without the plan's box only what holds the point counts: the partial bowl does not.
        assert_eq!(
            under_destination(&all, dest, None),
            vec![false, false, false]
        );
        // A table spot with a neighbour right beside it: the neighbour stays an obstacle.
        let beside = Obstacle::from_box("block#3", [0.34, 0.023, 0.03], [0.05, 0.05, 0.06], 0.0);
        assert_eq!(under_destination(&[beside], dest, None), vec![false]);
    }
}
