//! The arm and gripper in the Rapier world: a reduced-coordinate multibody rooted at a fixed base,
//! with acceleration-based joint motors that track a time-parameterised joint trajectory, and
//! force-limited prismatic finger motors that grasp by friction.
//!
//! The real xArm controller compensates gravity; here the arm links have gravity switched off
//! (gravity scale 0), which models perfect compensation. Fingers are in their own collision group
//! (they touch the table and objects); the other links touch objects only.
//!
//! The arm sleeps like any resting body: once it has held still on its hold position (within
//! [`SLEEP_TOLERANCE`]) for Rapier's sleep time (0.5 s below the sleep velocities), its
//! multibody leaves the solver, which is most of a physics step's cost (its mass matrix and LU
//! factors are rebuilt every substep while awake). A trajectory or a gripper command wakes it on
//! its first step, as does contact with a body that moves (Rapier's island wake-up) or a
//! scripted body coming into reach ([`SimWorld::step`]).
//! Asleep, the controller does nothing: the motor targets stay as they were and the servo's
//! integral offsets are frozen, so a knock that wakes it finds the servo as it left it.

use std::collections::HashMap;
use std::sync::Arc;

use glam::{Mat3, Quat, Vec3};
use stovsg_core::Pose;
use stovsg_sim::rapier3d::math::Pose as RPose;
use stovsg_sim::rapier3d::prelude::*;
use stovsg_sim::{BodyKind, BodyRole, InstanceId, InstanceSpec, Shape, SimWorld, TriMesh, groups};

use stovsg_robot::error::ModelError;
use stovsg_robot::kinematics::Kinematics;
use stovsg_robot::model::{RobotModel, to_pose};
use stovsg_robot::trajectory::JointTrajectory;

/// Joint errors (rad) below which the servo's integral action works: the sag of a loaded joint
/// (up to about 0.008 rad), not the error of a blocked or lagging one.
pub const INTEGRAL_BAND: f64 = 0.012;

/// The arm may sleep only with every joint this close to where it holds (rad): the skills'
/// waits ask for 2 mrad, the xArm controller's settle check 0.5°.
pub const SLEEP_TOLERANCE: f64 = 1e-3;

/// How much earlier (s) the trajectory is sampled for the step about to be taken, so that the
/// servo follows it alike on however many substeps Rapier gives the arm in that step.
///
/// Rapier's joint motor is an implicit spring-damper solved once per substep of `h/n`, its
/// target held for the whole step: its backward-Euler update runs ahead of the continuous
/// servo by about half a substep, so fewer substeps run ahead by more. Sampling the trajectory
/// `(h/2)·(1/n − 1/N)` earlier on `n` substeps puts the servo about where it is on the scene's
/// full `N` (`solver_iterations`); on `N` it is exactly zero. (In a single-joint model of the
/// update, `scripts/substep_lead_model.py`, the best shift found by search is within 0.005 h of
/// it for 1, 2 and 3 substeps against 4.) In the arm's free move at full joint speed against 4
/// substeps, it takes 1 substep from 5.6 to 1.1 mrad apart and 2 substeps from 1.8 to 0.3 mrad
/// (the servo itself lags by 8.2 mrad).
fn substep_lead(world: &mut SimWorld) -> f64 {
    let (n, full) = (world.chain_substeps(), world.solver_iterations());
    if n >= full {
        return 0.0;
    }
    0.5 * world.timestep() * (1.0 / n as f64 - 1.0 / full as f64)
}

/// Motor gains of the simulated arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmGains {
    /// Arm joint stiffness (acceleration-based: 1/s²).
    pub stiffness: f32,
    /// Arm joint damping (1/s).
    pub damping: f32,
    /// Finger position stiffness (N/m).
    pub finger_stiffness: f32,
    /// Finger damping (N·s/m).
    pub finger_damping: f32,
    /// Finger closing/opening speed of the commanded position (m/s).
    pub finger_speed: f64,
    /// Integral gain of the arm joints' servo (1/s) while the arm holds a position: an offset
    /// added to the motor target grows by `integral × error × dt`, so a joint under a steady
    /// load (gravity, a held object) settles on its target as a servo with integral action
    /// does, instead of sagging by load / stiffness (up to about 0.008 rad here). The offset is
    /// frozen while a trajectory runs (no wind-up on tracking lag) and kept across moves.
    pub integral: f64,
    /// Bound on the integral offset of each joint (rad).
    pub integral_limit: f64,
}

impl Default for ArmGains {
    fn default() -> Self {
        Self {
            stiffness: 50000.0,
            damping: 450.0,
            finger_stiffness: 4000.0,
            finger_damping: 60.0,
            finger_speed: 0.08,
            integral: 10.0,
            integral_limit: 0.03,
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct FingerJoint {
    handle: MultibodyJointHandle,
    multiplier: f64,
    offset: f64,
}

/// The simulated arm: handles into the world's multibody and the controller state.
pub struct SimArm {
    joint_names: Vec<String>,
    joints: Vec<MultibodyJointHandle>,
    fingers: Vec<FingerJoint>,
    finger_ids: Vec<InstanceId>,
    links: Vec<(String, InstanceId)>,
    trajectory: Option<(JointTrajectory, f64)>,
    hold: Vec<f64>,
    /// The servo's integral offsets (rad), one per arm joint.
    offsets: Vec<f64>,
    finger_goal: f64,
    /// The fingers' position setpoint (half-opening, m): it ramps towards `finger_goal` at the
    /// finger speed.
    finger_command: f64,
    /// Whether the setpoint restarts from the fingers' actual position on the next step (a new
    /// goal was commanded).
    finger_restart: bool,
    finger_force: f32,
    finger_max: f64,
    /// Motor gains.
    pub gains: ArmGains,
}

fn colour_of(model: &RobotModel, link: &urdf_rs::Link) -> [f32; 3] {
    let from = |m: &urdf_rs::Material| {
        m.color
            .as_ref()
            .map(|c| [c.rgba[0] as f32, c.rgba[1] as f32, c.rgba[2] as f32])
    };
    for v in &link.visual {
        if let Some(m) = &v.material {
            if let Some(c) = from(m) {
                return c;
            }
            if let Some(c) = model
                .urdf
                .materials
                .iter()
                .find(|g| g.name == m.name)
                .and_then(from)
            {
                return c;
            }
        }
    }
    [0.6, 0.6, 0.62]
}

fn urdf_pose(p: &urdf_rs::Pose) -> Pose {
    let xyz = [p.xyz[0] as f32, p.xyz[1] as f32, p.xyz[2] as f32];
    let rpy = [p.rpy[0] as f32, p.rpy[1] as f32, p.rpy[2] as f32];
    Pose::from_xyz_rpy(xyz, rpy)
}

fn geometry_shape(
    model: &RobotModel,
    link: &str,
    g: &urdf_rs::Geometry,
) -> Result<Shape, ModelError> {
    Ok(match g {
        urdf_rs::Geometry::Box { size } => Shape::Cuboid {
            half: Vec3::new(size[0] as f32, size[1] as f32, size[2] as f32) / 2.0,
        },
        urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
            radius: *radius as f32,
            half_height: *length as f32 / 2.0,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Shape::Capsule {
            radius: *radius as f32,
            half_height: (*length / 2.0 + *radius) as f32,
        },
        urdf_rs::Geometry::Sphere { radius } => Shape::Sphere {
            radius: *radius as f32,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let resolved = model.resolve_mesh(filename);
            let s = scale
                .as_ref()
                .map(|s| Vec3::new(s[0] as f32, s[1] as f32, s[2] as f32))
                .unwrap_or(Vec3::ONE);
            let mesh = TriMesh::load(&resolved, s).map_err(|message| ModelError::Mesh {
                file: model.source.clone(),
                link: link.to_string(),
                filename: filename.clone(),
                resolved: resolved.clone(),
                message,
            })?;
            Shape::Mesh(Arc::new(mesh))
        }
    })
}

fn compound(parts: Vec<(Pose, Shape)>) -> Option<Shape> {
    match parts.len() {
        0 => None,
        1 if parts[0].0 == Pose::IDENTITY => parts.into_iter().next().map(|p| p.1),
        _ => Some(Shape::Compound(parts)),
    }
}

/// The rotation taking Rapier's joint x axis onto a URDF joint axis.
fn axis_frame(axis: [f64; 3]) -> Quat {
    let a = Vec3::new(axis[0] as f32, axis[1] as f32, axis[2] as f32).normalize_or(Vec3::Z);
    Quat::from_rotation_arc(Vec3::X, a)
}

fn rpose(p: &Pose) -> RPose {
    RPose::from_parts(p.translation, p.rotation)
}

impl SimArm {
    /// Builds the robot of `model` into `world` with its base at `base` (world frame) and the arm
    /// at joint values `q0`; the gripper starts open.
    pub fn spawn(
        world: &mut SimWorld,
        model: &RobotModel,
        base: Pose,
        q0: &[f64],
    ) -> Result<SimArm, ModelError> {
        let mut b = LinkBuilder::new(model, base, q0)?;
        let root = model
            .urdf
            .links
            .iter()
            .find(|l| !model.urdf.joints.iter().any(|j| j.child.link == l.name))
            .ok_or_else(|| b.invalid("no root link".into()))?;
        let root_body = b
            .add(world, root, true)?
            .ok_or_else(|| b.invalid(format!("root link `{}` could not be built", root.name)))?;
        b.bodies.insert(root.name.clone(), root_body);
        let handles = b.join_tree(world)?;
        let invalid = |message: String| b.invalid(message);
        let joints: Vec<MultibodyJointHandle> = model
            .arm_joints
            .iter()
            .map(|j| {
                handles
                    .get(&j.name)
                    .copied()
                    .ok_or_else(|| invalid(format!("arm joint `{}` has no body", j.name)))
            })
            .collect::<Result<_, _>>()?;
        let bodies = &b.bodies;
        let mut fingers = Vec::new();
        let mut finger_ids = Vec::new();
        let mut finger_max = 0.0;
        if let Some(g) = &model.gripper {
            finger_max = g.joint.upper;
            for (name, multiplier, offset) in
                std::iter::once((g.joint.name.clone(), 1.0, 0.0)).chain(g.mimics.iter().cloned())
            {
                if let Some(h) = handles.get(&name) {
                    fingers.push(FingerJoint {
                        handle: *h,
                        multiplier,
                        offset,
                    });
                    let child = &model
                        .urdf
                        .joints
                        .iter()
                        .find(|j| j.name == name)
                        .expect("joint")
                        .child
                        .link;
                    if let Some((_, id)) = bodies.get(child) {
                        finger_ids.push(*id);
                    }
                }
            }
        }
        couple_fingers(world, &fingers);
        let links = b.links;
        let mut arm = SimArm {
            joint_names: model.joint_names(),
            joints,
            fingers,
            finger_ids,
            links,
            trajectory: None,
            hold: q0.to_vec(),
            offsets: vec![0.0; q0.len()],
            finger_goal: finger_max,
            finger_command: finger_max,
            finger_restart: false,
            finger_force: 40.0,
            finger_max,
            gains: ArmGains::default(),
        };
        arm.set_configuration(world, q0, finger_max);
        world.refresh_queries();
        Ok(arm)
    }

    /// Puts the multibody at joint values `q` and finger opening `half_width` (no dynamics).
    fn set_configuration(&mut self, world: &mut SimWorld, q: &[f64], half_width: f64) {
        let phys = world.physics_mut();
        let mut targets: Vec<(MultibodyJointHandle, f32, bool)> = self
            .joints
            .iter()
            .zip(q)
            .map(|(h, v)| (*h, *v as f32, false))
            .collect();
        for f in &self.fingers {
            targets.push((
                f.handle,
                (f.multiplier * half_width + f.offset) as f32,
                true,
            ));
        }
        for (h, v, linear) in &targets {
            if let Some(l) = phys
                .multibody_joints
                .get_mut(*h)
                .and_then(|(mb, link)| mb.link_mut(link))
            {
                let now = if *linear {
                    l.joint.coords()[0]
                } else {
                    l.joint.coords()[3]
                };
                l.joint.apply_displacement(&[v - now]);
            }
        }
        if let Some((mb, _)) = self
            .joints
            .first()
            .and_then(|h| phys.multibody_joints.get_mut(*h))
        {
            mb.forward_kinematics(&phys.bodies, true);
            mb.update_rigid_bodies(&mut phys.bodies, true);
        }
    }

    /// Arm joint names.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// Instance ids of the robot's links (link name, id), base first.
    pub fn links(&self) -> &[(String, InstanceId)] {
        &self.links
    }

    /// Whether `id` is one of the robot's bodies.
    pub fn is_robot(&self, id: InstanceId) -> bool {
        self.links.iter().any(|(_, l)| *l == id)
    }

    fn coord(world: &SimWorld, h: MultibodyJointHandle, index: usize) -> f64 {
        world
            .physics()
            .multibody_joints
            .get(h)
            .and_then(|(mb, link)| mb.link(link).map(|l| l.joint.coords()[index] as f64))
            .unwrap_or(0.0)
    }

    /// Current arm joint positions (rad).
    pub fn joint_positions(&self, world: &SimWorld) -> Vec<f64> {
        self.joints
            .iter()
            .map(|h| Self::coord(world, *h, 3))
            .collect()
    }

    /// Current opening between the finger pads (m): the sum of both fingers' travel.
    pub fn gripper_width(&self, world: &SimWorld) -> f64 {
        // Contact softness lets the fingers sink a fraction of a millimetre into each other when
        // closed on nothing; an opening is never negative nor wider than the stroke.
        let w: f64 = self
            .fingers
            .iter()
            .map(|f| Self::coord(world, f.handle, 0))
            .sum();
        w.clamp(0.0, self.gripper_max_width().max(0.0))
    }

    /// The instance ids of the gripper's fingers (empty without a gripper).
    pub fn finger_ids(&self) -> &[InstanceId] {
        &self.finger_ids
    }

    /// Widest opening (m).
    pub fn gripper_max_width(&self) -> f64 {
        2.0 * self.finger_max
    }

    /// The commanded opening (m).
    pub fn gripper_target(&self) -> f64 {
        2.0 * self.finger_goal
    }

    /// Starts following a trajectory from the world's current time.
    pub fn follow(&mut self, world: &SimWorld, trajectory: JointTrajectory) {
        if let Some(goal) = trajectory.goal() {
            self.hold = goal.to_vec();
        }
        self.trajectory = Some((trajectory, world.time()));
    }

    /// The trajectory in progress and its start time, if any.
    pub fn trajectory(&self) -> Option<&(JointTrajectory, f64)> {
        self.trajectory.as_ref()
    }

    /// The joint positions the arm holds once its trajectory has ended (its goal) or it was
    /// stopped (where it stopped) (rad).
    pub fn hold_target(&self) -> &[f64] {
        &self.hold
    }

    /// Holds the current joint positions (and forgets the servo's integral offsets, which
    /// belonged to the held position before).
    pub fn stop(&mut self, world: &SimWorld) {
        self.trajectory = None;
        self.hold = self.joint_positions(world);
        self.offsets.iter_mut().for_each(|o| *o = 0.0);
    }

    /// Commands an opening `width` (m, clamped to the stroke) with at most `force` newtons per finger.
    ///
    /// A new opening moves the fingers from where they are, as a real gripper's position servo
    /// does: closed on an object, the setpoint has run on past the fingers (to the goal), and
    /// ramping back from there would keep squeezing the object for as long as the ramp takes to
    /// pass them.
    pub fn command_gripper(&mut self, width: f64, force: f64) {
        let goal = (width / 2.0).clamp(0.0, self.finger_max);
        if goal != self.finger_goal {
            self.finger_restart = true;
        }
        self.finger_goal = goal;
        self.finger_force = force.max(0.0) as f32;
    }

    /// The bodies each finger touches (robot links excluded).
    pub fn finger_contacts(&self, world: &SimWorld) -> Vec<Vec<InstanceId>> {
        self.finger_ids
            .iter()
            .map(|id| self.touching(world, *id))
            .collect()
    }

    fn touching(&self, world: &SimWorld, id: InstanceId) -> Vec<InstanceId> {
        let mut c = world.contacts(id);
        c.retain(|o| !self.is_robot(*o));
        c
    }

    /// The body both fingers touch, if one does.
    pub fn grasped(&self, world: &SimWorld) -> Option<InstanceId> {
        let [a, b] = self.finger_ids[..] else {
            return None;
        };
        let (ta, tb) = (self.touching(world, a), self.touching(world, b));
        ta.into_iter().find(|x| tb.contains(x))
    }

    /// One physics step of `world` with this arm's controller: the one way to step a world
    /// that has an arm (every loop, the episode's included, steps through here).
    pub fn step(&mut self, world: &mut SimWorld) {
        self.pre_step(world);
        world.step();
    }

    /// Sets the motor targets for the step about to be taken (see [`Self::step`]).
    fn pre_step(&mut self, world: &mut SimWorld) {
        let dt = world.timestep();
        // Commanded or still short of where it holds, the arm is kept awake (Rapier would put a
        // servo creeping the last fraction of a degree to sleep, and the move would never end);
        // holding there, it may sleep, and asleep it needs no targets.
        // The joints, read once: holding (no trajectory), both checks below need them.
        let q = self
            .trajectory
            .is_none()
            .then(|| self.joint_positions(world));
        if std::mem::take(&mut self.finger_restart) {
            self.finger_command = (0.5 * self.gripper_width(world)).clamp(0.0, self.finger_max);
        }
        let commanded = (self.finger_goal - self.finger_command).abs() > 1e-9
            || q.as_ref().is_none_or(|q| {
                q.iter()
                    .zip(&self.hold)
                    .any(|(q, h)| (q - h).abs() > SLEEP_TOLERANCE)
            });
        if commanded {
            self.wake(world);
        } else if self.asleep(world) {
            return;
        }
        let t = world.time() + dt;
        let (pos, vel) = match &self.trajectory {
            Some((traj, start)) => {
                let r = traj.sample(t - start - substep_lead(world));
                if t - start > traj.duration() {
                    self.trajectory = None;
                }
                r
            }
            None => {
                // Holding: integral action on the error from the held position.
                let q = q.unwrap_or_else(|| self.joint_positions(world));
                let (ki, lim) = (self.gains.integral, self.gains.integral_limit);
                for ((o, want), now) in self.offsets.iter_mut().zip(&self.hold).zip(&q) {
                    // Winding up only on sag-sized errors (a larger one is a blocked or
                    // still-moving joint, and integrating it would wind up the push); unwinding
                    // always (an offset kept from another load can itself cause a large error).
                    let e = want - now;
                    if e.abs() < INTEGRAL_BAND || e * *o < 0.0 {
                        *o = (*o + ki * e * dt).clamp(-lim, lim);
                    }
                }
                (self.hold.clone(), vec![0.0; self.hold.len()])
            }
        };
        // The finger command moves towards the goal at the finger speed.
        let step = self.gains.finger_speed * dt;
        self.finger_command += (self.finger_goal - self.finger_command).clamp(-step, step);
        let g = self.gains;
        let phys = world.physics_mut();
        for ((h, (p, v)), o) in self
            .joints
            .iter()
            .zip(pos.iter().zip(&vel))
            .zip(&self.offsets)
        {
            if let Some(l) = phys
                .multibody_joints
                .get_mut(*h)
                .and_then(|(mb, link)| mb.link_mut(link))
            {
                l.joint.data.set_motor(
                    JointAxis::AngX,
                    (p + o) as f32,
                    *v as f32,
                    g.stiffness,
                    g.damping,
                );
            }
        }
        let moving = (self.finger_goal - self.finger_command).abs() > 1e-9;
        let fv = if moving {
            (self.finger_goal - self.finger_command).signum() * self.gains.finger_speed
        } else {
            0.0
        };
        for f in &self.fingers {
            if let Some(l) = phys
                .multibody_joints
                .get_mut(f.handle)
                .and_then(|(mb, link)| mb.link_mut(link))
            {
                let target = f.multiplier * self.finger_command + f.offset;
                l.joint.data.set_motor(
                    JointAxis::LinX,
                    target as f32,
                    (f.multiplier * fv) as f32,
                    g.finger_stiffness,
                    g.finger_damping,
                );
                l.joint
                    .data
                    .set_motor_max_force(JointAxis::LinX, self.finger_force);
            }
        }
    }

    /// Whether the arm's multibody sleeps (held still long enough, nothing moving near it; the
    /// links sleep and wake together, as one island).
    pub fn asleep(&self, world: &SimWorld) -> bool {
        self.links.iter().skip(1).any(|(_, id)| {
            world
                .body_handle(*id)
                .and_then(|h| world.physics().bodies.get(h))
                .is_some_and(|b| b.is_dynamic() && b.is_sleeping())
        })
    }

    /// Wakes every link and restarts their sleep timers (called each step while commanded, so a
    /// slow move is never taken for rest).
    fn wake(&self, world: &mut SimWorld) {
        for (_, id) in &self.links {
            if let Some(h) = world.body_handle(*id)
                && let Some(b) = world.physics_mut().bodies.get_mut(h)
            {
                b.wake_up(true);
            }
        }
    }

    /// Pose of a link body (world frame).
    pub fn link_pose(&self, world: &SimWorld, link: &str) -> Option<Pose> {
        let id = self.links.iter().find(|(n, _)| n == link)?.1;
        world.pose(id)
    }
}

/// The arm's bodies being built, link by link, from its URDF: the links' poses at the initial
/// joint values, which links are fingers, and what was built so far.
struct LinkBuilder<'a> {
    model: &'a RobotModel,
    base: Pose,
    /// World poses of the links at the initial joint values.
    frames: HashMap<String, Pose>,
    finger_links: Vec<String>,
    robot: String,
    /// Built links by name: their body and instance.
    bodies: HashMap<String, (RigidBodyHandle, InstanceId)>,
    /// Built links in order, with their instances.
    links: Vec<(String, InstanceId)>,
}

impl<'a> LinkBuilder<'a> {
    fn new(model: &'a RobotModel, base: Pose, q0: &[f64]) -> Result<Self, ModelError> {
        let invalid = |message: String| ModelError::Invalid {
            file: model.source.clone(),
            message,
        };
        let kin = Kinematics::new(model);
        let frames: HashMap<String, Pose> = kin
            .fk_links(q0)
            .map_err(|e| invalid(format!("initial joint values: {e}")))?
            .into_iter()
            .map(|(n, iso)| (n, base.compose(&to_pose(&iso))))
            .collect();
        let finger_names: Vec<String> = model
            .gripper
            .iter()
            .flat_map(|g| {
                std::iter::once(g.joint.name.clone()).chain(g.mimics.iter().map(|m| m.0.clone()))
            })
            .collect();
        let finger_links: Vec<String> = model
            .urdf
            .joints
            .iter()
            .filter(|j| finger_names.contains(&j.name))
            .map(|j| j.child.link.clone())
            .collect();
        Ok(Self {
            model,
            base,
            frames,
            finger_links,
            robot: model.urdf.name.clone(),
            bodies: HashMap::new(),
            links: Vec::new(),
        })
    }

    /// An error about the model's file.
    fn invalid(&self, message: String) -> ModelError {
        ModelError::Invalid {
            file: self.model.source.clone(),
            message,
        }
    }

    /// Builds `link` as a body (`fixed` for the root); `None` for a bare frame (e.g. `tcp`).
    fn add(
        &mut self,
        world: &mut SimWorld,
        link: &urdf_rs::Link,
        fixed: bool,
    ) -> Result<Option<(RigidBodyHandle, InstanceId)>, ModelError> {
        let bare =
            link.visual.is_empty() && link.collision.is_empty() && link.inertial.mass.value <= 0.0;
        if bare && fixed {
            return Ok(Some(self.bare_root(world, link)));
        }
        let (model, base, robot) = (self.model, self.base, &self.robot);
        let invalid = |message: String| ModelError::Invalid {
            file: model.source.clone(),
            message,
        };
        let frames = &self.frames;
        let finger_links = &self.finger_links;
        let links = &mut self.links;
        let mut visuals = Vec::new();
        for v in &link.visual {
            visuals.push((
                urdf_pose(&v.origin),
                geometry_shape(model, &link.name, &v.geometry)?,
            ));
        }
        let mut collisions = Vec::new();
        for c in &link.collision {
            collisions.push((
                urdf_pose(&c.origin),
                geometry_shape(model, &link.name, &c.geometry)?,
            ));
        }
        let mass = link.inertial.mass.value;
        let shape = compound(visuals);
        if shape.is_none() && collisions.is_empty() && mass <= 0.0 {
            return Ok(None); // a bare frame (e.g. `tcp`)
        }
        let is_finger = finger_links.contains(&link.name);
        let pose = frames.get(&link.name).copied().unwrap_or(base);
        let inertial = &link.inertial;
        let io = urdf_pose(&inertial.origin);
        let i = &inertial.inertia;
        let tensor = Mat3::from_cols_array(&[
            i.ixx as f32,
            i.ixy as f32,
            i.ixz as f32,
            i.ixy as f32,
            i.iyy as f32,
            i.iyz as f32,
            i.ixz as f32,
            i.iyz as f32,
            i.izz as f32,
        ]);
        let r = Mat3::from_quat(io.rotation);
        let mprops = MassProperties::with_inertia_matrix(
            io.translation,
            (mass as f32).max(0.01),
            r * tensor * r.transpose(),
        );
        let body = if fixed {
            RigidBodyBuilder::fixed()
        } else {
            RigidBodyBuilder::dynamic()
                .gravity_scale(0.0)
                .additional_mass_properties(mprops)
        }
        .pose(rpose(&pose));
        let groups_of = if is_finger {
            InteractionGroups::new(groups::FINGERS, groups::OBJECTS, InteractionTestMode::And)
        } else {
            InteractionGroups::new(groups::ARM, groups::OBJECTS, InteractionTestMode::And)
        };
        let coll_shape = compound(collisions).or_else(|| shape.clone());
        let collider = match &coll_shape {
            Some(s) => s
                .collider(fixed)
                .map_err(|m| invalid(format!("link `{}`: {m}", link.name)))?,
            None => ColliderBuilder::ball(0.001),
        }
        .density(0.0)
        .friction(if is_finger { 1.2 } else { 0.5 })
        .friction_combine_rule(CoefficientCombineRule::Max)
        .collision_groups(groups_of);
        let spec = InstanceSpec {
            name: format!("{robot}/{}", link.name),
            label: if is_finger || link.name.contains("gripper") {
                "gripper".into()
            } else {
                "robot arm".into()
            },
            synonyms: vec!["robot".into(), robot.clone()],
            shape: shape
                .or(coll_shape)
                .unwrap_or(Shape::Sphere { radius: 0.001 }),
            colour: colour_of(model, link),
            mass: mass as f32,
            friction: 0.5,
            body_kind: if fixed {
                BodyKind::Fixed
            } else {
                BodyKind::Dynamic
            },
            role: BodyRole::RobotLink,
            interior: None,
        };
        let id = world.add_custom(spec, body, collider, None);
        links.push((link.name.clone(), id));
        Ok(Some((world.body_handle(id).expect("just added"), id)))
    }

    /// A bare root frame (e.g. `world`): a fixed body that draws and touches nothing.
    fn bare_root(
        &mut self,
        world: &mut SimWorld,
        link: &urdf_rs::Link,
    ) -> (RigidBodyHandle, InstanceId) {
        let (base, robot, frames, links) = (self.base, &self.robot, &self.frames, &mut self.links);
        // A bare root frame (e.g. `world`): a fixed body that draws and touches nothing.
        let pose = frames.get(&link.name).copied().unwrap_or(base);
        let spec = InstanceSpec {
            name: format!("{robot}/{}", link.name),
            label: "robot base".into(),
            synonyms: vec![],
            shape: Shape::Compound(Vec::new()),
            colour: [0.0; 3],
            mass: 0.0,
            friction: 0.0,
            body_kind: BodyKind::Fixed,
            role: BodyRole::RobotLink,
            interior: None,
        };
        let collider = ColliderBuilder::ball(0.001)
            .collision_groups(InteractionGroups::none())
            .sensor(true);
        let id = world.add_custom(
            spec,
            RigidBodyBuilder::fixed().pose(rpose(&pose)),
            collider,
            None,
        );
        links.push((link.name.clone(), id));
        (world.body_handle(id).expect("just added"), id)
    }

    /// The joints in tree order (repeated until every joint whose parent exists is placed), each
    /// child link built and joined to its parent in the multibody.
    fn join_tree(
        &mut self,
        world: &mut SimWorld,
    ) -> Result<HashMap<String, MultibodyJointHandle>, ModelError> {
        let model = self.model;
        let mut pending: Vec<&urdf_rs::Joint> = model.urdf.joints.iter().collect();
        let mut handles: HashMap<String, MultibodyJointHandle> = HashMap::new();
        while !pending.is_empty() {
            let before = pending.len();
            let mut rest = Vec::new();
            for j in pending {
                let Some(&(parent, _)) = self.bodies.get(&j.parent.link) else {
                    rest.push(j);
                    continue;
                };
                let link = model
                    .urdf
                    .links
                    .iter()
                    .find(|l| l.name == j.child.link)
                    .expect("checked at load");
                let Some((child, id)) = self.add(world, link, false)? else {
                    continue;
                };
                self.bodies.insert(link.name.clone(), (child, id));
                let h = world
                    .physics_mut()
                    .multibody_joints
                    .insert(parent, child, joint_of(j), true)
                    .ok_or_else(|| {
                        self.invalid(format!(
                            "joint `{}` could not join the multibody (a loop?)",
                            j.name
                        ))
                    })?;
                handles.insert(j.name.clone(), h);
            }
            if rest.len() == before {
                break;
            }
            pending = rest;
        }
        Ok(handles)
    }
}

/// The multibody joint of a URDF joint: its axis as the joint frame's x, its limits, and its
/// motor model (force-based for a prismatic finger, acceleration-based for the arm).
fn joint_of(j: &urdf_rs::Joint) -> GenericJoint {
    let origin = urdf_pose(&j.origin);
    let rx = axis_frame(j.axis.xyz.0);
    let f1 = origin.compose(&Pose::new(Vec3::ZERO, rx));
    let f2 = Pose::new(Vec3::ZERO, rx);
    let (mask, axis) = match j.joint_type {
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
            (JointAxesMask::LOCKED_REVOLUTE_AXES, Some(JointAxis::AngX))
        }
        urdf_rs::JointType::Prismatic => {
            (JointAxesMask::LOCKED_PRISMATIC_AXES, Some(JointAxis::LinX))
        }
        _ => (JointAxesMask::LOCKED_FIXED_AXES, None),
    };
    let mut b = GenericJointBuilder::new(mask)
        .local_frame1(rpose(&f1))
        .local_frame2(rpose(&f2))
        .contacts_enabled(false);
    if let Some(ax) = axis {
        if matches!(
            j.joint_type,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Prismatic
        ) {
            b = b.limits(ax, [j.limit.lower as f32, j.limit.upper as f32]);
        }
        let model_kind = if ax == JointAxis::LinX {
            MotorModel::ForceBased
        } else {
            MotorModel::AccelerationBased
        };
        b = b.motor_model(ax, model_kind);
    }
    b.build()
}

/// Mimic joints are holonomic couplings of the multibody (q_mimic = k·q_driver + offset), as in
/// the real gripper's linkage, so the fingers stay symmetric; each finger's motor pushes with at most
/// the grip force.
fn couple_fingers(world: &mut SimWorld, fingers: &[FingerJoint]) {
    if let Some(driver) = fingers.first().copied() {
        let phys = world.physics_mut();
        let driver_link = phys.multibody_joints.get(driver.handle).map(|(_, l)| l);
        for f in fingers.iter().skip(1) {
            let mimic_link = phys.multibody_joints.get(f.handle).map(|(_, l)| l);
            if let (Some(l1), Some(l2), Some((mb, _))) = (
                driver_link,
                mimic_link,
                phys.multibody_joints.get_mut(driver.handle),
            ) {
                mb.add_dof_coupling(MultibodyDofCoupling {
                    link1: l1,
                    dof1: 0,
                    axis1: 0,
                    link2: l2,
                    dof2: 0,
                    axis2: 0,
                    coeff: f.multiplier as f32,
                    offset: f.offset as f32,
                });
            }
        }
    }
}
