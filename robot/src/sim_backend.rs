//! The simulated arm behind the [`RobotBackend`] trait: waiting steps the world.

use stovsg_sim::{InstanceId, SimWorld};

use crate::backend::{GripperState, RobotBackend, RobotError};
use crate::limits::JointLimit;
use crate::sim_arm::SimArm;
use crate::trajectory::JointTrajectory;

/// Something that watches every physics step (a camera that renders at its rate, a metrics probe).
pub type StepObserver = Box<dyn FnMut(&SimWorld) + Send>;

/// A [`SimArm`] in its [`SimWorld`], commanded through [`RobotBackend`].
pub struct SimBackend {
    /// The world; the scene keeps evolving while the arm moves.
    pub world: SimWorld,
    /// The arm.
    pub arm: SimArm,
    limits: Vec<JointLimit>,
    observer: Option<StepObserver>,
}

impl SimBackend {
    /// Wraps a world and the arm spawned in it; `limits` are checked on every trajectory.
    pub fn new(world: SimWorld, arm: SimArm, limits: Vec<JointLimit>) -> Self {
        Self {
            world,
            arm,
            limits,
            observer: None,
        }
    }

    /// Calls `observer` after every physics step.
    pub fn set_observer(&mut self, observer: StepObserver) {
        self.observer = Some(observer);
    }

    /// One physics step with the arm's controller.
    pub fn step(&mut self) {
        self.arm.pre_step(&mut self.world);
        self.world.step();
        if let Some(o) = &mut self.observer {
            o(&self.world);
        }
    }

    /// Steps for `seconds`.
    pub fn run_for(&mut self, seconds: f64) {
        let end = self.world.time() + seconds;
        while self.world.time() + 0.5 * self.world.timestep() < end {
            self.step();
        }
    }

    /// The body both fingers touch, if any (ground truth; a real gripper cannot tell).
    pub fn grasped(&self) -> Option<InstanceId> {
        self.arm.grasped(&self.world)
    }

    fn joint_error(&self, goal: &[f64]) -> f64 {
        self.arm
            .joint_positions(&self.world)
            .iter()
            .zip(goal)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }
}

impl RobotBackend for SimBackend {
    fn joint_names(&self) -> Vec<String> {
        self.arm.joint_names().to_vec()
    }

    fn current_joint_positions(&mut self) -> Result<Vec<f64>, RobotError> {
        Ok(self.arm.joint_positions(&self.world))
    }

    fn send_joint_trajectory(&mut self, trajectory: JointTrajectory) -> Result<(), RobotError> {
        if trajectory.joint_names != self.arm.joint_names() {
            return Err(RobotError::JointNames {
                expected: self.arm.joint_names().to_vec(),
                got: trajectory.joint_names.clone(),
            });
        }
        trajectory.validate(&self.limits)?;
        self.arm.follow(&self.world, trajectory);
        Ok(())
    }

    fn wait_until_reached(&mut self, tolerance: f64, timeout: f64) -> Result<(), RobotError> {
        let start = self.world.time();
        let mut worst: f64 = 0.0;
        loop {
            if let Some((traj, t0)) = self.arm.trajectory() {
                let (want, _) = traj.sample(self.world.time() - t0);
                worst = worst.max(self.joint_error(&want));
                if std::env::var("PICK_TRACE").is_ok() {
                    let fc = self.arm.finger_contacts(&self.world);
                    if fc.iter().any(|c| !c.is_empty()) {
                        let links: Vec<_> = self.arm.links().iter().filter(|(_, id)| !self.world.state(*id).map(|s| s.contacts.iter().all(|c| self.arm.is_robot(*c))).unwrap_or(true)).map(|(n, _)| n.clone()).collect();
                        if let (Some(fid), Some(oid)) = (self.arm.links().iter().find(|(n, _)| n == "left_finger").map(|l| l.1), fc[0].first()) {
                            let ph = self.world.physics();
                            let c1 = &ph.colliders[self.world.collider_handle(fid).unwrap()];
                            let c2 = &ph.colliders[self.world.collider_handle(*oid).unwrap()];
                            let d = stovsg_sim::rapier3d::parry::query::distance(c1.position(), c1.shape(), c2.position(), c2.shape());
                            let a1 = c1.compute_aabb();
                            let st = self.world.state(fid).unwrap();
                            eprintln!("    finger linvel {:?} angvel {:?}", st.linvel, st.angvel);
                            if let Some(pair) = ph.narrow_phase.contact_pair(self.world.collider_handle(fid).unwrap(), self.world.collider_handle(*oid).unwrap()) {
                                if let stovsg_sim::rapier3d::geometry::PairContacts::Rigid(r) = &pair.contacts {
                                    for m in &r.manifolds {
                                        let ds: Vec<f32> = m.points.iter().map(|p| p.dist).collect();
                                        let sc: Vec<f32> = m.data.solver_contacts.iter().map(|c| c.dist).collect();
                                        eprintln!("    manifold dists {ds:?} solver {sc:?} normal {:?}", m.data.normal);
                                    }
                                }
                            }
                            eprintln!("    distance {d:?} finger aabb {:?}..{:?} shape {:?}", a1.mins, a1.maxs, c1.shape().shape_type());
                        }
                        let lf = self.arm.link_pose(&self.world, "left_finger").unwrap();
                        let rf = self.arm.link_pose(&self.world, "right_finger").unwrap();
                        let o = fc.iter().flatten().next().and_then(|id| self.world.pose(*id)).map(|p| p.translation);
                        eprintln!("    t={:.3} finger contacts {fc:?} links touching {links:?} lf {:?} rf {:?} obj {o:?} width {:.4}", self.world.time() - t0, lf.translation, rf.translation, self.arm.gripper_width(&self.world));
                    }
                }
            }
            let done = match self.arm.trajectory() {
                Some((traj, t0)) => {
                    let goal = traj.goal().unwrap_or(&[]).to_vec();
                    (self.world.time() - t0 > traj.duration()).then_some(goal)
                }
                None => Some(self.arm.joint_positions(&self.world)),
            };
            let goal = done.unwrap_or_default();
            let err = if goal.is_empty() { f64::INFINITY } else { self.joint_error(&goal) };
            if err <= tolerance {
                if std::env::var("PICK_TRACE").is_ok() {
                    eprintln!("  tracking: worst joint error {worst:.4} rad");
                }
                return Ok(());
            }
            if self.world.time() - start > timeout {
                return Err(RobotError::Timeout {
                    what: "joint trajectory".into(),
                    timeout,
                    error: err,
                });
            }
            self.step();
        }
    }

    fn stop(&mut self) -> Result<(), RobotError> {
        self.arm.stop(&self.world);
        Ok(())
    }

    fn gripper_move(&mut self, width: f64, max_effort: f64) -> Result<(), RobotError> {
        let max = self.arm.gripper_max_width();
        if max <= 0.0 {
            return Err(RobotError::NoGripper);
        }
        if !(0.0..=max + 1e-9).contains(&width) {
            return Err(RobotError::GripperRange { width, max });
        }
        self.arm.command_gripper(width, max_effort);
        Ok(())
    }

    fn gripper_wait(&mut self, timeout: f64) -> Result<GripperState, RobotError> {
        // Done when the opening reaches the target, or has changed by less than 0.3 mm over the
        // last 0.1 s (stalled on an object).
        let start = self.world.time();
        let window = (0.1 / self.world.timestep()).ceil() as usize;
        let mut history = std::collections::VecDeque::with_capacity(window + 1);
        loop {
            self.step();
            let s = self.gripper_state()?;
            history.push_back(s.width);
            if history.len() > window {
                history.pop_front();
            }
            let stalled = history.len() == window
                && history.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b))
                    - history.iter().fold(f64::INFINITY, |a, b| a.min(*b))
                    < 3e-4;
            if (s.width - s.target).abs() < 1e-3 || stalled {
                return Ok(s);
            }
            if self.world.time() - start > timeout {
                return Err(RobotError::Timeout {
                    what: "gripper".into(),
                    timeout,
                    error: (s.width - s.target).abs(),
                });
            }
        }
    }

    fn gripper_state(&mut self) -> Result<GripperState, RobotError> {
        let width = self.arm.gripper_width(&self.world);
        let target = self.arm.gripper_target();
        Ok(GripperState {
            width,
            target,
            holding: target < width - 2e-3,
        })
    }
}
