//! The skill executor of an episode, as a client of the episode's loop.
//!
//! The executor is the same blocking code that drives a real xArm: it sends a trajectory and
//! waits on it. In an episode it runs on a thread of its own against [`LoopArm`], an [`Arm`] and
//! [`Gripper`] whose every call is a [`Request`] to the episode's loop, which answers it against
//! the simulated arm. The loop owns the world: it answers immediate requests at once, and for a
//! wait it steps the world (rendering and perceiving as always) until the wait's condition holds.
//! Only one side runs at a time, so the episode is as deterministic as a single thread.
//!
//! To the loop the executor is a state machine: [`Worker::next`] gives the request it is blocked
//! on (or its end), and [`Worker::answer`] lets it run to the next one.

use std::sync::mpsc::{Receiver, Sender, channel};

use stovsg_planner::Plan;
use stovsg_robot::arm::{Arm, Motion};
use stovsg_robot::clearance::SceneModel;
use stovsg_robot::error::RobotError;
use stovsg_robot::gripper::{FingerMotion, Gripper, GripperState};
use stovsg_robot::trajectory::JointTrajectory;
use stovsg_robot::{RobotModel, SkillConfig, SkillError, SkillExecutor};

use crate::judge::skill_stop;
use crate::plan_skills::execute_with;
use crate::record::ExecStop;

/// What the executor asks of the loop.
pub(crate) enum Request {
    /// Something of the arm or the gripper.
    Arm(ArmRequest),
    /// A skill of the plan finished (`ok` whether it succeeded): may the plan go on?
    SkillDone {
        /// Its name.
        skill: &'static str,
        /// Whether it succeeded.
        ok: bool,
    },
    /// The plan is over with this result: go home?
    PlanDone(Result<(), ExecStop>),
}

/// What the executor asks of the arm or the gripper.
pub(crate) enum ArmRequest {
    /// The joint positions now.
    Positions,
    /// Start following a trajectory.
    Send(JointTrajectory),
    /// Step until the trajectory in progress is done (or the timeout).
    WaitJoints {
        /// Joint tolerance (rad).
        tolerance: f64,
        /// Simulated seconds.
        timeout: f64,
    },
    /// Stop the arm.
    Stop,
    /// Start a finger move.
    GripperMove {
        /// Opening (m).
        width: f64,
        /// Force per finger (N).
        effort: f64,
    },
    /// Step until the fingers are done (or the timeout).
    WaitFingers {
        /// Simulated seconds.
        timeout: f64,
    },
    /// The gripper now.
    GripperState,
}

/// The loop's answer.
pub(crate) enum Reply {
    /// To `Positions`.
    Positions(Vec<f64>),
    /// To `Send`.
    Sent(Result<Motion, RobotError>),
    /// To `WaitJoints` and `Stop`.
    Done(Result<(), RobotError>),
    /// To `GripperMove`.
    Fingers(Result<FingerMotion, RobotError>),
    /// To `WaitFingers` and `GripperState`.
    Gripper(Result<GripperState, RobotError>),
    /// To `SkillDone`: go on, or stop with this reason (the deadline).
    Proceed(Option<String>),
    /// To `PlanDone`: whether to go home.
    Home(bool),
}

/// The arm and gripper as the executor's thread sees them.
pub(crate) struct LoopArm {
    names: Vec<String>,
    max_width: f64,
    to_loop: Sender<Request>,
    from_loop: Receiver<Reply>,
}

/// The loop ended the conversation (it failed, or the episode is over).
fn gone() -> RobotError {
    RobotError::Controller("the episode's loop is gone".into())
}

impl LoopArm {
    fn ask(&self, r: Request) -> Result<Reply, RobotError> {
        self.to_loop.send(r).map_err(|_| gone())?;
        self.from_loop.recv().map_err(|_| gone())
    }

    /// After a skill: may the plan go on (`None`), or why not.
    fn skill_done(&self, skill: &'static str, ok: bool) -> Option<String> {
        match self.ask(Request::SkillDone { skill, ok }) {
            Ok(Reply::Proceed(stop)) => stop,
            _ => Some("the episode's loop is gone".into()),
        }
    }
}

fn unexpected() -> RobotError {
    RobotError::Controller("unexpected answer from the episode's loop".into())
}

impl Arm for LoopArm {
    fn joint_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn current_joint_positions(&mut self) -> Result<Vec<f64>, RobotError> {
        match self.ask(Request::Arm(ArmRequest::Positions))? {
            Reply::Positions(q) => Ok(q),
            _ => Err(unexpected()),
        }
    }

    fn send_joint_trajectory(&mut self, trajectory: JointTrajectory) -> Result<Motion, RobotError> {
        match self.ask(Request::Arm(ArmRequest::Send(trajectory)))? {
            Reply::Sent(r) => r,
            _ => Err(unexpected()),
        }
    }

    fn wait_until_reached(
        &mut self,
        _motion: Motion,
        tolerance: f64,
        timeout: f64,
    ) -> Result<(), RobotError> {
        match self.ask(Request::Arm(ArmRequest::WaitJoints { tolerance, timeout }))? {
            Reply::Done(r) => r,
            _ => Err(unexpected()),
        }
    }

    fn stop(&mut self) -> Result<(), RobotError> {
        match self.ask(Request::Arm(ArmRequest::Stop))? {
            Reply::Done(r) => r,
            _ => Err(unexpected()),
        }
    }
}

impl Gripper for LoopArm {
    fn gripper_max_width(&self) -> f64 {
        self.max_width
    }

    fn gripper_move(&mut self, width: f64, effort: f64) -> Result<FingerMotion, RobotError> {
        match self.ask(Request::Arm(ArmRequest::GripperMove { width, effort }))? {
            Reply::Fingers(r) => r,
            _ => Err(unexpected()),
        }
    }

    fn gripper_wait(
        &mut self,
        _motion: FingerMotion,
        timeout: f64,
    ) -> Result<GripperState, RobotError> {
        match self.ask(Request::Arm(ArmRequest::WaitFingers { timeout }))? {
            Reply::Gripper(r) => r,
            _ => Err(unexpected()),
        }
    }

    fn gripper_state(&mut self) -> Result<GripperState, RobotError> {
        match self.ask(Request::Arm(ArmRequest::GripperState))? {
            Reply::Gripper(r) => r,
            _ => Err(unexpected()),
        }
    }
}

/// Why a running plan stopped.
enum Stop {
    Skill(SkillError),
    Timeout(String),
}

impl From<SkillError> for Stop {
    fn from(e: SkillError) -> Self {
        Stop::Skill(e)
    }
}

/// The executor's side: runs `plan` skill by skill (asking after each whether to go on), reports
/// the result, and goes home when told.
fn run(plan: &Plan, arm: LoopArm, model: &RobotModel, scene: Option<SceneModel>) {
    let mut exec = SkillExecutor::new(arm, model, SkillConfig::default());
    exec.set_scene(scene);
    let result = execute_with(plan, &mut exec, |skill, exec, result| {
        match exec.backend.skill_done(skill, result.is_ok()) {
            Some(why) if result.is_ok() => Err(Stop::Timeout(why)),
            _ => Ok(()),
        }
    })
    .map_err(|s| match s {
        Stop::Skill(e) => skill_stop(&e),
        Stop::Timeout(d) => ExecStop::Timeout(d),
    });
    let home = matches!(
        exec.backend.ask(Request::PlanDone(result)),
        Ok(Reply::Home(true))
    );
    if home {
        // Going home is not judged: its failure changes nothing in the record.
        let _ = exec.home();
    }
}

/// The loop's handle on the executor's thread.
pub(crate) struct Worker {
    to_worker: Sender<Reply>,
    from_worker: Receiver<Request>,
}

impl Worker {
    /// Starts the executor for `plan` on the arm of `model` (joint `names`, gripper stroke
    /// `max_width`) on a thread of `scope`, checking its moves against `scene` if given.
    pub(crate) fn start<'scope, 'env>(
        scope: &'scope std::thread::Scope<'scope, 'env>,
        plan: &'env Plan,
        model: &'env RobotModel,
        names: Vec<String>,
        max_width: f64,
        scene: Option<SceneModel>,
    ) -> Self {
        let (to_loop, from_worker) = channel();
        let (to_worker, from_loop) = channel();
        let arm = LoopArm {
            names,
            max_width,
            to_loop,
            from_loop,
        };
        scope.spawn(move || run(plan, arm, model, scene));
        Self {
            to_worker,
            from_worker,
        }
    }

    /// The request the executor is blocked on; `None` once it has finished (or died).
    pub(crate) fn next(&self) -> Option<Request> {
        self.from_worker.recv().ok()
    }

    /// Answers the pending request, letting the executor run to its next one.
    pub(crate) fn answer(&self, r: Reply) {
        // A send fails only when the executor has died, which `next` reports.
        let _ = self.to_worker.send(r);
    }
}
