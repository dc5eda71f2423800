//! The simulated arm as an [`Arm`] with a [`Gripper`]: commands take effect at once, and waiting
//! steps the world ([`SimBackend::step`], the one entry point that steps the world with the arm).
//!
//! The waits are conditions checked after each step ([`JointWait`], [`FingerWait`]), so a caller
//! that owns the loop (the episode, which also renders and perceives every step) steps the world
//! itself and asks the condition, instead of blocking in here.

use std::collections::VecDeque;

use stovsg_sim::{InstanceId, SimWorld};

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
    tracking_error: f64,
}

/// Waiting for the trajectory in progress to end within a tolerance of its goal.
#[derive(Clone, Debug)]
pub struct JointWait {
    tolerance: f64,
    timeout: f64,
    start: f64,
    /// Largest joint error (rad) from the commanded trajectory so far.
    pub tracking_error: f64,
}

impl JointWait {
    /// Starts waiting now (`timeout` seconds of simulated time).
    pub fn new(world: &SimWorld, tolerance: f64, timeout: f64) -> Self {
        Self {
            tolerance,
            timeout,
            start: world.time(),
            tracking_error: 0.0,
        }
    }

    /// Checks the condition before the next step: `Some` when the wait is over (reached, or timed
    /// out), `None` to step on.
    pub fn check(&mut self, arm: &SimArm, world: &SimWorld) -> Option<Result<(), RobotError>> {
        if let Some((traj, t0)) = arm.trajectory() {
            let (want, _) = traj.sample(world.time() - t0);
            self.tracking_error = self.tracking_error.max(joint_error(arm, world, &want));
        }
        let done = match arm.trajectory() {
            Some((traj, t0)) => {
                let goal = traj.goal().unwrap_or(&[]).to_vec();
                (world.time() - t0 > traj.duration()).then_some(goal)
            }
            None => Some(arm.joint_positions(world)),
        };
        let goal = done.unwrap_or_default();
        let err = if goal.is_empty() {
            f64::INFINITY
        } else {
            joint_error(arm, world, &goal)
        };
        if err <= self.tolerance {
            return Some(Ok(()));
        }
        if world.time() - self.start > self.timeout {
            return Some(Err(RobotError::Timeout {
                what: "joint trajectory".into(),
                timeout: self.timeout,
                error: err,
            }));
        }
        None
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

fn joint_error(arm: &SimArm, world: &SimWorld, goal: &[f64]) -> f64 {
    arm.joint_positions(world)
        .iter()
        .zip(goal)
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
        let mut w = JointWait::new(&self.world, tolerance, timeout);
        let result = loop {
            if let Some(r) = w.check(&self.arm, &self.world) {
                break r;
            }
            self.step();
        };
        self.tracking_error = w.tracking_error;
        result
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
