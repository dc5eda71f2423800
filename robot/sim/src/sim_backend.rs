//! The simulated arm behind the [`RobotBackend`] trait: waiting steps the world.

use stovsg_sim::{InstanceId, SimWorld};

use crate::sim_arm::SimArm;
use stovsg_robot::backend::{GripperState, RobotBackend, RobotError};
use stovsg_robot::limits::JointLimit;
use stovsg_robot::trajectory::JointTrajectory;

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
    tracking_error: f64,
}

impl SimBackend {
    /// Wraps a world and the arm spawned in it; `limits` are checked on every trajectory.
    pub fn new(world: SimWorld, arm: SimArm, limits: Vec<JointLimit>) -> Self {
        Self {
            world,
            arm,
            limits,
            observer: None,
            tracking_error: 0.0,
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

    /// Largest joint error (rad) from the commanded trajectory during the last wait.
    pub fn tracking_error(&self) -> f64 {
        self.tracking_error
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
        self.tracking_error = 0.0;
        loop {
            if let Some((traj, t0)) = self.arm.trajectory() {
                let (want, _) = traj.sample(self.world.time() - t0);
                self.tracking_error = self.tracking_error.max(self.joint_error(&want));
            }
            let done = match self.arm.trajectory() {
                Some((traj, t0)) => {
                    let goal = traj.goal().unwrap_or(&[]).to_vec();
                    (self.world.time() - t0 > traj.duration()).then_some(goal)
                }
                None => Some(self.arm.joint_positions(&self.world)),
            };
            let goal = done.unwrap_or_default();
            let err = if goal.is_empty() {
                f64::INFINITY
            } else {
                self.joint_error(&goal)
            };
            if err <= tolerance {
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

    fn gripper_max_width(&self) -> f64 {
        self.arm.gripper_max_width()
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
