//! The xArm controller's behaviour in front of the simulated arm: the state machine
//! (`xarm-protocol.md` §5: boot in state 4 with the motors off; enable; `set_state(0)`; 1 while
//! moving, 2 idle; errors), the motion queue (point-to-point MOVE_JOINT moves executed one after
//! the other as synchronised trapezoids at the commanded speed and acceleration; MOVE_SERVOJ
//! set-points in servo mode), the status byte of every answer, report frames, and the gripper's
//! registers. The sockets are in [`super::emulator`]; this type is plain logic over a
//! [`SimBackend`], stepped by the caller.

use std::collections::VecDeque;

use crate::blocked::{BlockedMotion, Settle};
use crate::sim_backend::{SimBackend, max_error};
use stovsg_robot::kinematics::Kinematics;
use stovsg_robot::limits::JointLimit;
use stovsg_robot::model::RobotModel;
use stovsg_robot::trajectory::{JointTrajectory, TrajectoryPoint, joint_move};
use stovsg_robot::{Arm, Gripper};

use stovsg_robot::xarm::command::{ALL_SERVOS, Command, VersionInfo, reg};
use stovsg_robot::xarm::gripper::{self, ModbusRequest, addr};
use stovsg_robot::xarm::report::{Report, ReportKind};
use stovsg_robot::xarm::wire::{STATUS_ERROR, STATUS_INVALID, STATUS_NOT_READY, STATUS_WARNING};

pub use stovsg_robot::xarm::command::{MAX_JOINT_ACCEL, MAX_JOINT_SPEED};
/// Slowest joint speed a move is executed at (rad/s); slower requests are raised to it.
pub const MIN_JOINT_SPEED: f64 = 0.01;
/// Lowest joint acceleration a move is executed at (rad/s²).
pub const MIN_JOINT_ACCEL: f64 = 0.1;
/// Error code: joint limit.
pub const ERROR_JOINT_LIMIT: u8 = 23;
/// Error code: collision caused abnormal current (C31): the arm was blocked while moving.
pub const ERROR_COLLISION: u8 = 31;
pub use crate::blocked::{COLLISION_DWELL, COLLISION_TRACKING, SETTLE_TIME, SETTLE_TOLERANCE};
/// Motion commands queued at most (the SDK stalls at this count too).
pub const MAX_QUEUE: usize = 512;
/// Warning code: command cache full.
pub const WARN_CACHE_FULL: u8 = 11;
/// Warning code: command does not exist.
pub const WARN_NO_COMMAND: u8 = 13;
/// Gripper force per finger the emulator closes with (N); the protocol has no force register.
pub const GRIPPER_FORCE: f64 = 15.0;

#[derive(Clone, Debug)]
struct Move {
    goal: Vec<f64>,
    speed: f64,
    accel: f64,
}

#[derive(Clone, Debug, Default)]
struct GripperRegs {
    enabled: bool,
    mode: u16,
    speed: u16,
    target: i32,
    error: u16,
    /// Widths of the last 0.1 s (m), for "moving".
    history: VecDeque<f64>,
}

/// The controller.
pub struct Controller {
    /// The simulated arm and its world.
    pub backend: SimBackend,
    kin: Kinematics,
    limits: Vec<JointLimit>,
    /// What GET_VERSION answers.
    pub version: VersionInfo,
    /// What GET_ROBOT_SN answers: the robot's and the control box's full serial numbers.
    pub serials: (String, String),
    state: u8,
    mode: u8,
    enabled: bool,
    error: u8,
    warn: u8,
    queue: VecDeque<Move>,
    running: bool,
    target: Vec<f64>,
    last_servo: f64,
    gripper: GripperRegs,
    feedback_mask: u8,
    /// The collision check (C31) of the moves, with its sensitivity.
    blocked: BlockedMotion,
    /// When the last queued move's trajectory ended (s), while the arm settles on its goal.
    settling_since: Option<f64>,
}

fn limit_of(model: &RobotModel) -> Vec<JointLimit> {
    stovsg_robot::skills::joint_limits(model, MAX_JOINT_SPEED, MAX_JOINT_ACCEL)
}

impl Controller {
    /// A controller for the robot of the scene file `scene` (which must have a `[robot]`).
    pub fn from_scene(scene: &std::path::Path) -> Result<Self, stovsg_robot::error::ModelError> {
        let invalid = |message: String| stovsg_robot::error::ModelError::Invalid {
            file: scene.to_path_buf(),
            message,
        };
        let spec = stovsg_sim::Scene::load(scene).map_err(|e| invalid(e.to_string()))?;
        Self::for_scene(&spec)
    }

    /// A controller for the robot of a loaded scene (which must have a `[robot]`).
    pub fn for_scene(spec: &stovsg_sim::Scene) -> Result<Self, stovsg_robot::error::ModelError> {
        let sim = crate::scene_robot::SimScene::new(spec)?;
        let (Some(arm), Some(model)) = (sim.arm, sim.model) else {
            return Err(stovsg_robot::error::ModelError::Invalid {
                file: spec.source.clone(),
                message: "the scene has no [robot]".into(),
            });
        };
        let backend = SimBackend::new(sim.world, arm);
        Ok(Self::new(backend, &model))
    }

    /// A controller for the arm of `backend` (described by `model`), booted: state 4, motors off.
    pub fn new(mut backend: SimBackend, model: &RobotModel) -> Self {
        let limits = limit_of(model);
        let target = backend.current_joint_positions().unwrap_or_default();
        let open = backend.gripper_max_width();
        Self {
            backend,
            kin: Kinematics::new(model),
            limits,
            version: VersionInfo {
                axes: 6,
                robot_type: 6,
                robot_sn: "XI1304".into(),
                box_sn: "AC1304".into(),
                firmware: (2, 3, 0),
            },
            serials: ("XI1304A0B1C2D3".into(), "AC1304A0B1C2D3".into()),
            state: 4,
            mode: 0,
            enabled: false,
            error: 0,
            warn: 0,
            queue: VecDeque::new(),
            running: false,
            target,
            last_servo: 0.0,
            gripper: GripperRegs {
                speed: 1500,
                target: if open > 0.0 { gripper::OPEN_PULSES } else { 0 },
                ..Default::default()
            },
            feedback_mask: 0,
            blocked: BlockedMotion::default(),
            settling_since: None,
        }
    }

    /// Largest joint tracking error (rad) of the moves since boot or the last `clean_error`.
    pub fn tracking_peak(&self) -> f64 {
        self.blocked.peak()
    }

    /// The collision sensitivity (0 = off, 1–5).
    pub fn collision_sensitivity(&self) -> u8 {
        self.blocked.sensitivity()
    }

    /// State (1 moving, 2 idle, 3 paused, 4 stopped).
    pub fn state(&self) -> u8 {
        self.state
    }

    /// Error and warning codes.
    pub fn codes(&self) -> (u8, u8) {
        (self.error, self.warn)
    }

    /// Simulated time (s).
    pub fn sim_time(&self) -> f64 {
        self.backend.world.time()
    }

    /// The status byte of an answer (§3).
    pub fn status(&self) -> u8 {
        let mut s = 0;
        if !self.enabled || self.state >= 4 || self.error != 0 {
            s |= STATUS_NOT_READY;
        }
        if self.error != 0 {
            s |= STATUS_ERROR;
        }
        if self.warn != 0 {
            s |= STATUS_WARNING;
        }
        s
    }

    fn ready(&self) -> bool {
        self.enabled && self.error == 0 && self.state < 4
    }

    fn joints(&mut self) -> Vec<f64> {
        self.backend.current_joint_positions().unwrap_or_default()
    }

    fn pulses_to_width(&self, p: i32) -> f64 {
        p.clamp(0, gripper::OPEN_PULSES) as f64 / gripper::OPEN_PULSES as f64
            * self.backend.gripper_max_width()
    }

    fn gripper_pulses(&mut self) -> i32 {
        let w = self.backend.gripper_state().map(|s| s.width).unwrap_or(0.0);
        let max = self.backend.gripper_max_width().max(1e-9);
        (w / max * gripper::OPEN_PULSES as f64).round() as i32
    }

    fn gripper_moving(&self) -> bool {
        let h = &self.gripper.history;
        let span = h.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b))
            - h.iter().fold(f64::INFINITY, |a, b| a.min(*b));
        h.len() > 2 && span > 2e-4
    }

    /// Answers one request: (status byte, data). Motion requests that cannot run answer "not
    /// ready" and are not queued; a joint target outside the limits sets error 23.
    pub fn handle(&mut self, cmd: &Command) -> (u8, Vec<u8>) {
        let data = match cmd {
            Command::GetVersion => self.version.encode(),
            Command::GetRobotSn => {
                let mut v = self.serials.0.as_bytes().to_vec();
                v.push(0);
                v.extend(self.serials.1.as_bytes());
                v.resize(40, 0);
                v
            }
            Command::MotionEnable { servo, enable } => {
                if *servo == ALL_SERVOS || (1..=6).contains(servo) {
                    self.enabled = *enable;
                    if !enable {
                        self.halt();
                    }
                }
                vec![]
            }
            Command::SetState(s) => {
                match s {
                    0 if self.enabled && self.error == 0 => {
                        self.state = if self.running { 1 } else { 2 };
                    }
                    3 => self.state = 3,
                    4 | 6 => self.halt(),
                    _ => {}
                }
                vec![]
            }
            Command::GetState => vec![self.state],
            Command::GetCmdnum => (self.queue.len() as u16).to_be_bytes().to_vec(),
            Command::GetError => vec![self.error, self.warn],
            Command::CleanError => {
                self.error = 0;
                self.blocked.reset();
                vec![]
            }
            Command::CleanWarning => {
                self.warn = 0;
                vec![]
            }
            Command::SetMode { mode, .. } => {
                if *mode != self.mode {
                    self.halt_motion();
                    self.mode = *mode;
                }
                vec![]
            }
            Command::MoveJoint {
                joints,
                speed,
                accel,
                ..
            } => {
                let status = self.status();
                if !self.ready() || self.mode != 0 {
                    return (status | STATUS_NOT_READY, vec![]);
                }
                if self.queue.len() >= MAX_QUEUE {
                    self.warn = WARN_CACHE_FULL;
                    return (self.status() | STATUS_INVALID, vec![]);
                }
                self.queue_move(joints, *speed as f64, *accel as f64);
                vec![]
            }
            Command::MoveServoJ { joints, .. } => {
                if !self.ready() || self.mode != 1 {
                    return (self.status() | STATUS_NOT_READY, vec![]);
                }
                self.servo_to(joints);
                vec![]
            }
            Command::MoveLine { .. } | Command::MoveRelative { .. } | Command::MoveHome(_) => {
                // Accepted but not executed: the skills drive the arm in joint space.
                if !self.ready() {
                    return (self.status() | STATUS_NOT_READY, vec![]);
                }
                self.warn = WARN_NO_COMMAND;
                return (self.status() | STATUS_INVALID, vec![]);
            }
            Command::SetLimit { .. } | Command::SetFeedbackType(_) => {
                if let Command::SetFeedbackType(m) = cmd {
                    self.feedback_mask = *m;
                }
                vec![]
            }
            Command::GetTcpPose => {
                let q = self.joints();
                let pose = match self.kin.fk(&q) {
                    Ok(t) => {
                        let p = t.translation.vector * 1000.0;
                        let (r, pi, y) = t.rotation.euler_angles();
                        [p.x, p.y, p.z, r, pi, y].map(|v| v as f32)
                    }
                    Err(_) => [0.0; 6],
                };
                stovsg_robot::xarm::wire::f32_bytes(&pose)
            }
            Command::GetJointPos(num) => {
                let mut q: Vec<f32> = self.joints().iter().map(|v| *v as f32).collect();
                q.resize(7, 0.0);
                if *num == Some(3) {
                    q.resize(21, 0.0);
                }
                stovsg_robot::xarm::wire::f32_bytes(&q)
            }
            Command::ToolRead { id, address } => {
                // The tool bus baud rate index: 11 = 2 Mbaud (what the SDK expects).
                let v: i32 = if *id == gripper::TOOL_HOST && *address == 0x0A0B {
                    11
                } else {
                    0
                };
                v.to_be_bytes().to_vec()
            }
            Command::ToolWrite { .. } => vec![],
            Command::Rs485 { host, pdu } => match self.modbus(*host, pdu) {
                Some(d) => d,
                None => return (self.status() | STATUS_INVALID, vec![*host]),
            },
            Command::Other { register, params } if *register == reg::SET_COLLIS_SENS => {
                match params.first() {
                    Some(v) if *v <= 5 => self.blocked.set_sensitivity(*v),
                    _ => return (self.status() | STATUS_INVALID, vec![]),
                }
                vec![]
            }
            Command::Other { register, .. } => {
                // Answered (the SDK waits 2 s on silence), flagged as unknown.
                tracing::debug!("emulator: register {register} is not emulated");
                if *register != reg::FEEDBACK_CHECK {
                    return (self.status() | STATUS_INVALID, vec![]);
                }
                vec![]
            }
        };
        (self.status(), data)
    }

    fn queue_move(&mut self, joints: &[f32; 7], speed: f64, accel: f64) {
        let base = self
            .queue
            .back()
            .map(|m| m.goal.clone())
            .unwrap_or_else(|| self.target.clone());
        let goal: Vec<f64> = (0..self.limits.len())
            .map(|k| {
                let j = joints[k];
                if j.is_finite() {
                    j as f64
                } else {
                    base.get(k).copied().unwrap_or(0.0)
                }
            })
            .collect();
        if goal
            .iter()
            .zip(&self.limits)
            .any(|(q, l)| l.check(*q).is_err())
        {
            self.error = ERROR_JOINT_LIMIT;
            self.halt();
            return;
        }
        let speed = if speed.is_finite() && speed > 0.0 {
            speed.clamp(MIN_JOINT_SPEED, MAX_JOINT_SPEED)
        } else {
            MAX_JOINT_SPEED / 4.0
        };
        let accel = if accel.is_finite() && accel > 0.0 {
            accel.clamp(MIN_JOINT_ACCEL, MAX_JOINT_ACCEL)
        } else {
            MAX_JOINT_ACCEL / 4.0
        };
        self.queue.push_back(Move { goal, speed, accel });
        if self.state == 2 {
            self.state = 1;
        }
    }

    fn servo_to(&mut self, joints: &[f32; 7]) {
        let now = self.sim_time();
        let q0 = self.joints();
        let goal: Vec<f64> = (0..self.limits.len())
            .map(|k| {
                if joints[k].is_finite() {
                    (joints[k] as f64).clamp(self.limits[k].lower, self.limits[k].upper)
                } else {
                    q0[k]
                }
            })
            .collect();
        // Reach the set-point by the time the next one is due (the spacing of the last two).
        let dt = (now - self.last_servo).clamp(0.004, 0.1);
        self.last_servo = now;
        let names = self.backend.joint_names();
        let traj = JointTrajectory {
            joint_names: names,
            points: vec![
                TrajectoryPoint {
                    positions: q0.clone(),
                    velocities: vec![0.0; q0.len()],
                    time_from_start: 0.0,
                },
                TrajectoryPoint {
                    velocities: vec![0.0; q0.len()],
                    positions: goal.clone(),
                    time_from_start: dt,
                },
            ],
        };
        self.backend.arm.follow(&self.backend.world, traj);
        self.target = goal;
    }

    fn halt_motion(&mut self) {
        self.queue.clear();
        self.running = false;
        self.settling_since = None;
        let _ = self.backend.stop();
        self.target = self.joints();
    }

    fn halt(&mut self) {
        self.halt_motion();
        self.state = 4;
    }

    fn modbus(&mut self, host: u8, pdu: &[u8]) -> Option<Vec<u8>> {
        let req = ModbusRequest::decode(pdu).ok()?;
        let mut out = vec![host];
        match req {
            ModbusRequest::Write {
                slave,
                address,
                values,
            } if slave == gripper::GRIPPER_SLAVE => {
                match (address, values.as_slice()) {
                    (addr::ENABLE, [v]) => self.gripper.enabled = *v != 0,
                    (addr::MODE, [v]) => self.gripper.mode = *v,
                    (addr::CLEAR_ERROR, [_]) => self.gripper.error = 0,
                    (addr::SPEED, [v]) => self.gripper.speed = *v,
                    (addr::TARGET, [hi, lo]) => {
                        let p = gripper::join_i32(*hi, *lo).clamp(-10, gripper::OPEN_PULSES);
                        self.gripper.target = p;
                        if self.gripper.enabled {
                            let w = self.pulses_to_width(p);
                            let _ = self.backend.gripper_move(w, GRIPPER_FORCE);
                            self.gripper.history.clear();
                        }
                    }
                    _ => return None,
                }
                out.extend([slave, gripper::WRITE]);
                out.extend(address.to_be_bytes());
                out.extend((values.len() as u16).to_be_bytes());
            }
            ModbusRequest::Read {
                slave,
                address,
                count,
            } if slave == gripper::GRIPPER_SLAVE => {
                let regs: Vec<u16> = match (address, count) {
                    (addr::STATUS, 1) => {
                        let moving = self.gripper_moving();
                        let s = self.backend.gripper_state().ok()?;
                        vec![if moving {
                            1
                        } else if s.holding {
                            2
                        } else {
                            0
                        }]
                    }
                    (addr::ERROR, 1) => vec![self.gripper.error],
                    (addr::ENABLE, 1) => vec![self.gripper.enabled as u16],
                    (addr::MODE, 1) => vec![self.gripper.mode],
                    (addr::SPEED, 1) => vec![self.gripper.speed],
                    (addr::TARGET, 2) => gripper::split_i32(self.gripper.target).to_vec(),
                    (addr::POSITION, 2) => gripper::split_i32(self.gripper_pulses()).to_vec(),
                    (addr::VERSION, 3) => vec![3, 4, 3],
                    (a, 1) if a == addr::VERSION + 1 => vec![4],
                    (a, 1) if a == addr::VERSION + 2 => vec![3],
                    (addr::VERSION, 1) => vec![3],
                    _ => return None,
                };
                out.extend([slave, gripper::READ, (2 * regs.len()) as u8]);
                for r in regs {
                    out.extend(r.to_be_bytes());
                }
            }
            _ => return None,
        }
        Some(out)
    }

    /// One physics step, then the motion queue and the gripper's bookkeeping.
    pub fn tick(&mut self) {
        self.backend.step();
        let now = self.sim_time();
        let finished = match self.backend.arm.trajectory() {
            Some((traj, t0)) => now - t0 > traj.duration(),
            None => true,
        };
        if self.running && self.watch_tracking(now) {
            return;
        }
        if finished && self.mode == 0 && self.state != 3 {
            if let Some(m) = self.queue.pop_front() {
                let q0 = self.joints();
                let limits: Vec<JointLimit> = self
                    .limits
                    .iter()
                    .map(|l| JointLimit {
                        velocity: m.speed,
                        acceleration: m.accel,
                        ..*l
                    })
                    .collect();
                let names = self.backend.joint_names();
                // Sampled every 10 ms (the arm interpolates between samples).
                let traj = joint_move(&names, &limits, &q0, &m.goal, 0.01);
                self.backend.arm.follow(&self.backend.world, traj);
                self.target = m.goal;
                self.running = true;
                self.settling_since = None;
            } else if self.running && self.settled(now) {
                self.running = false;
                if self.state == 1 {
                    self.state = 2;
                }
            }
        }
        if self.running && self.state == 2 {
            self.state = 1;
        }
        let w = self.backend.gripper_state().map(|s| s.width).unwrap_or(0.0);
        let window = (0.1 / self.backend.world.timestep()).ceil() as usize;
        self.gripper.history.push_back(w);
        while self.gripper.history.len() > window.max(1) {
            self.gripper.history.pop_front();
        }
    }

    /// Whether the finished move's arm is on its goal (or, with the check off, has had its
    /// settling time); short of it after [`SETTLE_TIME`], the arm is blocked: C31.
    fn settled(&mut self, now: f64) -> bool {
        let off = max_error(&self.joints(), &self.target);
        let ended = *self.settling_since.get_or_insert(now);
        match self.blocked.settle(off, now - ended) {
            Settle::Settled => {
                self.settling_since = None;
                true
            }
            Settle::Settling => false,
            Settle::Blocked(why) => {
                self.settling_since = None;
                self.collide(&why);
                false
            }
        }
    }

    /// The collision check of a running move: the joints against where the trajectory has them
    /// now (its goal once it has ended). Blocked beyond the sensitivity's limit for
    /// [`COLLISION_DWELL`], the arm stops with error 31 in state 4, as the controller does; true
    /// then.
    fn watch_tracking(&mut self, now: f64) -> bool {
        let Some((traj, t0)) = self.backend.arm.trajectory() else {
            return false;
        };
        let (want, _) = traj.sample(now - t0);
        let err = max_error(&self.joints(), &want);
        match self.blocked.track(err, self.backend.world.timestep()) {
            Some(why) => {
                self.collide(&why);
                true
            }
            None => false,
        }
    }

    /// The arm was blocked: error 31, stopped in state 4.
    fn collide(&mut self, why: &str) {
        tracing::warn!("emulator: {why}: C31");
        self.error = ERROR_COLLISION;
        self.halt();
    }

    /// The report frame of `kind` for now.
    pub fn report(&mut self, kind: ReportKind) -> Report {
        let mut r = Report::new(kind);
        r.state = self.state;
        r.mode = self.mode;
        r.cmdnum = self.queue.len() as u16;
        let q = self.joints();
        for (d, s) in r.joints.iter_mut().zip(&q) {
            *d = *s as f32;
        }
        if let Ok(t) = self.kin.fk(&q) {
            let p = t.translation.vector * 1000.0;
            let (a, b, c) = t.rotation.euler_angles();
            r.pose = [p.x, p.y, p.z, a, b, c].map(|v| v as f32);
        }
        let bits = if self.enabled { 0x3F } else { 0 };
        r.brakes = bits;
        r.enabled = bits;
        r.error = self.error;
        r.collision_sensitivity = self.blocked.sensitivity();
        r.warn = self.warn;
        let (a, b, c) = self.version.firmware;
        r.firmware = format!("v{a}.{b}.{c}");
        r
    }
}
