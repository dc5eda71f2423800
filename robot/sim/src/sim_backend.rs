//! The simulated arm as an [`Arm`] with a [`Gripper`]: commands take effect at once, and waiting
//! steps the world ([`SimBackend::step`], the one entry point that steps the world with the arm).
//!
//! The waits are conditions checked after each step ([`JointWait`], [`FingerWait`]), so a caller
//! that owns the loop (the episode, which also renders and perceives every step) steps the world
//! itself and asks the condition, instead of blocking in here.

use std::collections::VecDeque;

use stovsg_sim::{InstanceId, SimWorld};

use crate::blocked::{BlockedMotion, Settle};
use crate::sim_arm::SimArm;
use stovsg_robot::arm::{Arm, Motion};
use stovsg_robot::error::RobotError;
use stovsg_robot::gripper::{FingerMotion, Gripper, GripperState};
use stovsg_robot::trajectory::JointTrajectory;

/// A [`SimArm`] in its [`SimWorld`].
pub struct SimBackend {
    /// The world; the scene keeps evolving while the arm moves.
    pub world: SimWorld,
    /// The arm.
    pub arm: SimArm,
    /// Collision sensitivity of the blocked-motion check of every wait (0 = off, 1–5; default
    /// 3, the xArm controller's).
    pub collision_sensitivity: u8,
    tracking_error: f64,
}

/// Waiting for the trajectory in progress to end within a tolerance of its goal, watching it for
/// blocked motion as the xArm controller does ([`BlockedMotion`]): a blocked arm ends the wait
/// with [`RobotError::Collision`] (and [`SimBackend::check_joints`] stops it there).
#[derive(Clone, Debug)]
pub struct JointWait {
    tolerance: f64,
    timeout: f64,
    start: f64,
    blocked: BlockedMotion,
    /// When the wait first saw the arm without a trajectory (s).
    ended: Option<f64>,
    /// Largest joint error (rad) from the commanded trajectory so far.
    pub tracking_error: f64,
}

impl JointWait {
    /// Starts waiting now (`timeout` seconds of simulated time), with the collision check at
    /// `sensitivity` (0 = off, 1–5, the controller's default 3).
    pub fn new(world: &SimWorld, tolerance: f64, timeout: f64, sensitivity: u8) -> Self {
        Self {
            tolerance,
            timeout,
            start: world.time(),
            blocked: BlockedMotion::new(sensitivity),
            ended: None,
            tracking_error: 0.0,
        }
    }

    /// Checks the condition before the next step: `Some` when the wait is over (reached, blocked
    /// or timed out), `None` to step on.
    pub fn check(&mut self, arm: &SimArm, world: &SimWorld) -> Option<Result<(), RobotError>> {
        let now = world.time();
        let q = arm.joint_positions(world);
        let (goal, since_end) = match arm.trajectory() {
            Some((traj, t0)) => {
                let (want, _) = traj.sample(now - t0);
                let err = max_error(&q, &want);
                self.tracking_error = self.tracking_error.max(err);
                if let Some(why) = self.blocked.track(err, world.timestep()) {
                    return Some(Err(RobotError::Collision(why)));
                }
                return self.timed_out(now, max_error(&q, traj.goal().unwrap_or(&[])));
            }
            // The trajectory has ended (the arm holds its goal) or the arm was stopped (it holds
            // where it stopped).
            None => {
                let ended = *self.ended.get_or_insert(now);
                (arm.hold_target().to_vec(), now - ended)
            }
        };
        let off = if goal.is_empty() {
            f64::INFINITY
        } else {
            max_error(&q, &goal)
        };
        if off <= self.tolerance {
            return Some(Ok(()));
        }
        if let Settle::Blocked(why) = self.blocked.settle(off, since_end) {
            return Some(Err(RobotError::Collision(why)));
        }
        self.timed_out(now, off)
    }

    fn timed_out(&self, now: f64, error: f64) -> Option<Result<(), RobotError>> {
        (now - self.start > self.timeout).then(|| {
            Err(RobotError::Timeout {
                what: "joint trajectory".into(),
                timeout: self.timeout,
                error,
            })
        })
    }
}

/// Waiting for the fingers to reach their target or stall on an object: done when the opening
/// reaches the target, or has changed by less than 0.3 mm over the last 0.1 s.
#[derive(Clone, Debug)]
pub struct FingerWait {
    timeout: f64,
    start: f64,
    window: usize,
    history: VecDeque<f64>,
}

impl FingerWait {
    /// Starts waiting now (`timeout` seconds of simulated time).
    pub fn new(world: &SimWorld, timeout: f64) -> Self {
        let window = (0.1 / world.timestep()).ceil() as usize;
        Self {
            timeout,
            start: world.time(),
            window,
            history: VecDeque::with_capacity(window + 1),
        }
    }

    /// Checks the condition after a step: `Some` when the wait is over, `None` to step on.
    pub fn check(
        &mut self,
        arm: &SimArm,
        world: &SimWorld,
    ) -> Option<Result<GripperState, RobotError>> {
        let s = gripper_state(arm, world);
        self.history.push_back(s.width);
        if self.history.len() > self.window {
            self.history.pop_front();
        }
        let stalled = self.history.len() == self.window
            && self
                .history
                .iter()
                .fold(f64::NEG_INFINITY, |a, b| a.max(*b))
                - self.history.iter().fold(f64::INFINITY, |a, b| a.min(*b))
                < 3e-4;
        if (s.width - s.target).abs() < 1e-3 || stalled {
            return Some(Ok(s));
        }
        if world.time() - self.start > self.timeout {
            return Some(Err(RobotError::Timeout {
                what: "gripper".into(),
                timeout: self.timeout,
                error: (s.width - s.target).abs(),
            }));
        }
        None
    }
}

/// The largest difference between two joint vectors (rad).
pub fn max_error(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

fn gripper_state(arm: &SimArm, world: &SimWorld) -> GripperState {
    let width = arm.gripper_width(world);
    let target = arm.gripper_target();
    GripperState {
        width,
        target,
        holding: target < width - 2e-3,
    }
}

impl SimBackend {
    /// Wraps a world and the arm spawned in it.
    pub fn new(world: SimWorld, arm: SimArm) -> Self {
        Self {
            world,
            arm,
            collision_sensitivity: crate::blocked::DEFAULT_SENSITIVITY,
            tracking_error: 0.0,
        }
    }

    /// One physics step with the arm's controller.
    pub fn step(&mut self) {
        self.arm.step(&mut self.world);
    }

    /// Steps for `seconds`.
    pub fn run_for(&mut self, seconds: f64) {
        let end = self.world.time() + seconds;
        while self.world.time() + 0.5 * self.world.timestep() < end {
            self.step();
        }
    }

    /// A wait for the trajectory in progress, with this backend's collision sensitivity.
    pub fn joint_wait(&self, tolerance: f64, timeout: f64) -> JointWait {
        JointWait::new(&self.world, tolerance, timeout, self.collision_sensitivity)
    }

    /// Checks `wait` before the next step (`None` to step on); a blocked arm is stopped where it
    /// is, as the controller stops it.
    pub fn check_joints(&mut self, wait: &mut JointWait) -> Option<Result<(), RobotError>> {
        let r = wait.check(&self.arm, &self.world)?;
        if matches!(r, Err(RobotError::Collision(_))) {
            self.arm.stop(&self.world);
        }
        self.tracking_error = wait.tracking_error;
        Some(r)
    }

    /// Largest joint error (rad) from the commanded trajectory during the last wait.
    pub fn tracking_error(&self) -> f64 {
        self.tracking_error
    }

    /// The body both fingers touch, if any (ground truth; a real gripper cannot tell).
    pub fn grasped(&self) -> Option<InstanceId> {
        self.arm.grasped(&self.world)
    }
}

impl Arm for SimBackend {
    fn joint_names(&self) -> Vec<String> {
        self.arm.joint_names().to_vec()
    }

    fn current_joint_positions(&mut self) -> Result<Vec<f64>, RobotError> {
        Ok(self.arm.joint_positions(&self.world))
    }

    fn send_joint_trajectory(&mut self, trajectory: JointTrajectory) -> Result<Motion, RobotError> {
        if trajectory.joint_names != self.arm.joint_names() {
            return Err(RobotError::JointNames {
                expected: self.arm.joint_names().to_vec(),
                got: trajectory.joint_names.clone(),
            });
        }
        let motion = Motion::of(&trajectory);
        self.arm.follow(&self.world, trajectory);
        Ok(motion)
    }

    fn wait_until_reached(
        &mut self,
        _motion: Motion,
        tolerance: f64,
        timeout: f64,
    ) -> Result<(), RobotError> {
        let mut w = self.joint_wait(tolerance, timeout);
        loop {
            if let Some(r) = self.check_joints(&mut w) {
                return r;
            }
            self.step();
        }
    }

    fn stop(&mut self) -> Result<(), RobotError> {
        self.arm.stop(&self.world);
        Ok(())
    }
}

impl Gripper for SimBackend {
    fn gripper_max_width(&self) -> f64 {
        self.arm.gripper_max_width()
    }

    fn gripper_move(&mut self, width: f64, max_effort: f64) -> Result<FingerMotion, RobotError> {
        let max = self.arm.gripper_max_width();
        if max <= 0.0 {
            return Err(RobotError::NoGripper);
        }
        if !(0.0..=max + 1e-9).contains(&width) {
            return Err(RobotError::GripperRange { width, max });
        }
        self.arm.command_gripper(width, max_effort);
        Ok(FingerMotion { width })
    }

    fn gripper_wait(
        &mut self,
        _motion: FingerMotion,
        timeout: f64,
    ) -> Result<GripperState, RobotError> {
        let mut w = FingerWait::new(&self.world, timeout);
        loop {
            self.step();
            if let Some(r) = w.check(&self.arm, &self.world) {
                return r;
            }
        }
    }

    fn gripper_state(&mut self) -> Result<GripperState, RobotError> {
        Ok(gripper_state(&self.arm, &self.world))
    }
}
