//! The real-hardware xArm 6 driver, an [`Arm`] with a [`Gripper`], over the controller's native TCP
//! protocol: connect and version check, clearing errors and warnings, enabling motion, mode and
//! state, joint trajectories as point-to-point MOVE_JOINT moves (the default) or as a MOVE_SERVOJ
//! stream in servo mode, joint and TCP read-back, the xArm Gripper through the RS485 passthrough,
//! and errors and warnings followed from the report stream.
//!
//! Safety: joint limits and the controller's speed and acceleration caps are checked before
//! anything is sent by [`crate::Limited`], which the skill executor puts around every arm it
//! drives (wrap the driver in it when sending trajectories yourself: `Limited::new(driver,
//! joint_limits(&model, MAX_JOINT_SPEED, MAX_JOINT_ACCEL))`); every request has a timeout; on a timeout, a controller error or a lost
//! connection the driver commands a stop (when it still can) and returns a typed error.

use std::io::{Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::arm::{Arm, Motion};
use crate::error::RobotError;
use crate::gripper::{FingerMotion, Gripper, GripperState};
use crate::model::RobotModel;
use crate::trajectory::JointTrajectory;

use super::command::{ALL_SERVOS, Command, MAX_JOINT_ACCEL, MAX_JOINT_SPEED, VersionInfo, reg};
use super::gripper::{self, ModbusRequest, addr};
use super::report::Report;
use super::wire::{
    FEEDBACK_REGISTER, FrameReader, PROTOCOL_V2, PROTOCOL_V3, RawFrame, Response, STATUS_ERROR,
    STATUS_INVALID, STATUS_NOT_READY, STATUS_WARNING, f32s,
};

/// How trajectories are sent.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MotionMode {
    /// Mode 0: the trajectory simplified to the fewest waypoints within `simplify` rad of it,
    /// queued as MOVE_JOINT moves at its speeds (the controller plans each segment).
    PointToPoint,
    /// Mode 1: every trajectory point streamed as MOVE_SERVOJ at its time (during the wait).
    Servo,
}

/// Driver settings.
#[derive(Clone, Debug)]
pub struct DriverConfig {
    /// Controller address.
    pub host: String,
    /// Command port (502 on a real controller).
    pub port: u16,
    /// Rich report port (30002).
    pub report_port: u16,
    /// Timeout of one request.
    pub timeout: Duration,
    /// Motion mode.
    pub motion: MotionMode,
    /// Largest deviation (rad) of the point-to-point polyline from the trajectory.
    pub simplify: f64,
}

impl DriverConfig {
    /// Settings for a controller at `host` on the standard ports.
    pub fn new(host: &str) -> Self {
        Self {
            host: host.into(),
            port: 502,
            report_port: 30002,
            timeout: Duration::from_secs(2),
            motion: MotionMode::PointToPoint,
            simplify: 0.002,
        }
    }
}

/// Why the driver failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum XArmError {
    /// A socket failed (connect, read, write) or the controller closed it.
    #[error("xArm {what}: connection lost: {message}")]
    Connection {
        /// What was being done.
        what: String,
        /// The OS message.
        message: String,
    },
    /// No answer in time.
    #[error("xArm register {register}: no answer within {timeout:?}")]
    Timeout {
        /// Register asked.
        register: u8,
        /// The timeout.
        timeout: Duration,
    },
    /// The answer does not follow the protocol.
    #[error("xArm register {register}: {message}")]
    Protocol {
        /// Register asked.
        register: u8,
        /// What is wrong.
        message: String,
    },
    /// The version string is not an xArm 6's.
    #[error(
        "xArm version `{0}`: not a 6-axis controller answering `<axes>,<type>,<SN>,<box SN>,v<x.y.z>`"
    )]
    Version(String),
    /// The controller reports an error (codes in `xarm-protocol.md` §5).
    #[error("xArm controller error {error} (warning {warn})")]
    Controller {
        /// Error code.
        error: u8,
        /// Warning code.
        warn: u8,
    },
    /// The arm was blocked and stopped: C31, "collision caused abnormal current". Motion is
    /// refused until the error is cleared, the motors enabled and the state set to 0.
    #[error(
        "xArm stopped by a collision (C31, warning {warn}): clear the error, enable, set state 0"
    )]
    Collision {
        /// Warning code.
        warn: u8,
    },
    /// The controller refused a motion because it is not ready (state ≥ 4 or motors off).
    #[error("xArm register {register}: not ready to move (state {state})")]
    NotReady {
        /// Register.
        register: u8,
        /// State then.
        state: u8,
    },
    /// The controller marked the command as failed (status bit 0x08).
    #[error("xArm register {0}: command refused by the controller")]
    Refused(u8),
}

impl XArmError {
    /// The error the controller's codes stand for: [`XArmError::Collision`] for C31, else
    /// [`XArmError::Controller`].
    pub fn from_codes(error: u8, warn: u8) -> Self {
        match error {
            31 => XArmError::Collision { warn },
            _ => XArmError::Controller { error, warn },
        }
    }
}

impl From<XArmError> for RobotError {
    fn from(e: XArmError) -> Self {
        match e {
            XArmError::Collision { .. } => RobotError::Collision(e.to_string()),
            e => RobotError::Controller(e.to_string()),
        }
    }
}

#[derive(Default)]
struct ReportSlot {
    latest: Option<Report>,
    frames: u64,
    lost: Option<String>,
}

/// The driver.
pub struct XArmDriver {
    cfg: DriverConfig,
    stream: TcpStream,
    reader: FrameReader,
    transaction: u16,
    protocol: u16,
    /// What the controller said it is.
    pub version: VersionInfo,
    names: Vec<String>,
    max_width: f64,
    report: Arc<Mutex<ReportSlot>>,
    stop_reports: Arc<AtomicBool>,
    goal: Option<Vec<f64>>,
    servo: Option<(JointTrajectory, bool)>,
    mode: u8,
    gripper_ready: bool,
    gripper_target: f64,
}

fn conn(what: &str, e: impl std::fmt::Display) -> XArmError {
    XArmError::Connection {
        what: what.into(),
        message: e.to_string(),
    }
}

fn connect(host: &str, port: u16, timeout: Duration) -> Result<TcpStream, XArmError> {
    let what = format!("connect to {host}:{port}");
    let addrs: Vec<_> = (host, port)
        .to_socket_addrs()
        .map_err(|e| conn(&what, e))?
        .collect();
    let mut last = String::from("no address");
    for a in addrs {
        match TcpStream::connect_timeout(&a, timeout) {
            Ok(s) => return Ok(s),
            Err(e) => last = e.to_string(),
        }
    }
    Err(conn(&what, last))
}

/// Connects to the command port afresh and sends SET_STATE(4) (stop), waiting for its answer: how
/// the driver stops the arm when its own connection is lost or stalled.
fn stop_over_new_connection(cfg: &DriverConfig, protocol: u16) -> Result<(), XArmError> {
    let mut s = connect(&cfg.host, cfg.port, cfg.timeout)?;
    let _ = s.set_nodelay(true);
    s.set_read_timeout(Some(cfg.timeout))
        .map_err(|e| conn("configure the socket", e))?;
    let stop = Command::SetState(4);
    let mut body = vec![stop.register()];
    body.extend(stop.params());
    let frame = RawFrame {
        transaction: 1,
        protocol,
        body,
    };
    s.write_all(&frame.encode())
        .map_err(|e| conn("send the stop", e))?;
    let mut reader = FrameReader::new();
    let mut buf = [0u8; 256];
    let deadline = Instant::now() + cfg.timeout;
    while Instant::now() < deadline {
        match s.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => reader.push(&buf[..n]),
            Err(e) => return Err(conn("wait for the stop's answer", e)),
        }
        while let Ok(Some(f)) = reader.next_frame() {
            if f.transaction == 1 && f.register() == reg::SET_STATE {
                return Ok(());
            }
        }
    }
    Err(XArmError::Timeout {
        register: reg::SET_STATE,
        timeout: cfg.timeout,
    })
}

/// Reads report frames into `slot` until told to stop or the stream fails.
fn read_reports(mut s: TcpStream, slot: Arc<Mutex<ReportSlot>>, stop: Arc<AtomicBool>) {
    let _ = s.set_read_timeout(Some(Duration::from_millis(200)));
    let mut buf: Vec<u8> = Vec::new();
    let mut chunk = [0u8; 2048];
    let mut silent = Instant::now();
    let fail = |why: String| {
        if let Ok(mut r) = slot.lock() {
            r.lost = Some(why);
        }
    };
    while !stop.load(Ordering::SeqCst) {
        match s.read(&mut chunk) {
            Ok(0) => return fail("the controller closed the report stream".into()),
            Ok(n) => {
                buf.extend_from_slice(&chunk[..n]);
                silent = Instant::now();
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                if silent.elapsed() > Duration::from_secs(4) {
                    return fail("no report frame for 4 s".into());
                }
                continue;
            }
            Err(e) => return fail(e.to_string()),
        }
        while buf.len() >= 4 {
            let len = u32::from_be_bytes([buf[0], buf[1], buf[2], buf[3]]) as usize;
            if !(87..=4096).contains(&len) {
                return fail(format!("report frame length {len}"));
            }
            if buf.len() < len {
                break;
            }
            let frame: Vec<u8> = buf.drain(..len).collect();
            match Report::decode(&frame) {
                Ok(r) => {
                    if let Ok(mut slot) = slot.lock() {
                        slot.latest = Some(r);
                        slot.frames += 1;
                    }
                }
                Err(e) => return fail(format!("bad report frame: {e}")),
            }
        }
    }
}

/// Douglas–Peucker in joint space: indices of the points kept so that the polyline through them
/// stays within `tol` (rad, per joint) of every trajectory point.
fn simplify(points: &[Vec<f64>], tol: f64) -> Vec<usize> {
    fn rec(p: &[Vec<f64>], a: usize, b: usize, tol: f64, out: &mut Vec<usize>) {
        let (mut worst, mut at) = (0.0, a);
        for i in a + 1..b {
            let s = (i - a) as f64 / (b - a) as f64;
            let d = p[i]
                .iter()
                .zip(&p[a])
                .zip(&p[b])
                .map(|((q, qa), qb)| (q - (qa + s * (qb - qa))).abs())
                .fold(0.0, f64::max);
            if d > worst {
                (worst, at) = (d, i);
            }
        }
        if worst > tol {
            rec(p, a, at, tol, out);
            out.push(at);
            rec(p, at, b, tol, out);
        }
    }
    if points.len() < 2 {
        return (0..points.len()).collect();
    }
    let mut out = vec![0];
    rec(points, 0, points.len() - 1, tol, &mut out);
    out.push(points.len() - 1);
    out
}

impl XArmDriver {
    /// Connects to the controller, checks its version, starts following its report stream, and
    /// readies it for motion (clears errors and warnings, enables the motors, position mode,
    /// state 0). `model` gives the joint names, limits and the gripper's stroke.
    pub fn connect(cfg: DriverConfig, model: &RobotModel) -> Result<Self, XArmError> {
        let stream = connect(&cfg.host, cfg.port, cfg.timeout)?;
        let _ = stream.set_nodelay(true);
        stream
            .set_read_timeout(Some(Duration::from_millis(20)))
            .map_err(|e| conn("configure the socket", e))?;
        let mut d = Self {
            stream,
            reader: FrameReader::new(),
            transaction: 0,
            protocol: PROTOCOL_V2,
            version: VersionInfo {
                axes: 0,
                robot_type: 0,
                robot_sn: String::new(),
                box_sn: String::new(),
                firmware: (0, 0, 0),
            },
            names: model.joint_names(),
            max_width: model.gripper.as_ref().map_or(0.0, |g| g.max_width()),
            report: Arc::new(Mutex::new(ReportSlot::default())),
            stop_reports: Arc::new(AtomicBool::new(false)),
            goal: None,
            servo: None,
            mode: 0,
            gripper_ready: false,
            gripper_target: 0.0,
            cfg,
        };
        let v = d.call(&Command::GetVersion)?;
        let end = v.data.iter().position(|b| *b == 0).unwrap_or(v.data.len());
        let text = String::from_utf8_lossy(&v.data[..end]).into_owned();
        d.version = VersionInfo::parse(&v.data).ok_or_else(|| XArmError::Version(text.clone()))?;
        if d.version.axes != 6 {
            return Err(XArmError::Version(text));
        }
        let (a, b, c) = d.version.firmware;
        if (a, b, c) >= (1, 8, 6) {
            d.protocol = PROTOCOL_V3;
        }
        let rs = connect(&d.cfg.host, d.cfg.report_port, d.cfg.timeout)?;
        let (slot, stop) = (d.report.clone(), d.stop_reports.clone());
        std::thread::spawn(move || read_reports(rs, slot, stop));
        d.ready()?;
        Ok(d)
    }

    /// Clears errors and warnings, enables every motor, selects position mode and state 0.
    pub fn ready(&mut self) -> Result<(), XArmError> {
        self.checked(&Command::CleanError)?;
        self.checked(&Command::CleanWarning)?;
        self.checked(&Command::MotionEnable {
            servo: ALL_SERVOS,
            enable: true,
        })?;
        self.set_mode(0)?;
        Ok(())
    }

    fn set_mode(&mut self, mode: u8) -> Result<(), XArmError> {
        self.checked(&Command::SetMode {
            mode,
            detection: Some(0),
        })?;
        self.checked(&Command::SetState(0))?;
        self.mode = mode;
        Ok(())
    }

    /// Report frames received so far.
    pub fn report_frames(&self) -> u64 {
        self.report.lock().map_or(0, |r| r.frames)
    }

    /// The newest report frame, if one has arrived.
    pub fn latest_report(&self) -> Option<Report> {
        self.report.lock().ok().and_then(|r| r.latest.clone())
    }

    /// Sends one request and waits for its answer (skipping feedback and stray frames).
    pub fn call(&mut self, cmd: &Command) -> Result<Response, XArmError> {
        let register = cmd.register();
        self.transaction = if self.transaction == u16::MAX {
            1
        } else {
            self.transaction + 1
        };
        let mut body = vec![register];
        body.extend(cmd.params());
        let frame = RawFrame {
            transaction: self.transaction,
            protocol: self.protocol,
            body,
        };
        self.stream
            .write_all(&frame.encode())
            .map_err(|e| conn(&format!("send register {register}"), e))?;
        let timeout = if register == reg::MOTION_EN {
            self.cfg.timeout.max(Duration::from_secs(5))
        } else {
            self.cfg.timeout
        };
        let deadline = Instant::now() + timeout;
        let mut buf = [0u8; 2048];
        loop {
            while let Some(f) = self.reader.next_frame().map_err(|e| XArmError::Protocol {
                register,
                message: e.to_string(),
            })? {
                if f.register() == FEEDBACK_REGISTER || f.transaction != self.transaction {
                    continue;
                }
                let r = Response::from_raw(&f).map_err(|e| XArmError::Protocol {
                    register,
                    message: e.to_string(),
                })?;
                if r.protocol != self.protocol || r.register != register {
                    return Err(XArmError::Protocol {
                        register,
                        message: format!(
                            "answer echoes protocol {} register {}",
                            r.protocol, r.register
                        ),
                    });
                }
                return Ok(r);
            }
            if Instant::now() > deadline {
                return Err(XArmError::Timeout { register, timeout });
            }
            match self.stream.read(&mut buf) {
                Ok(0) => {
                    return Err(conn(
                        &format!("wait for register {register}"),
                        "closed by the controller",
                    ));
                }
                Ok(n) => self.reader.push(&buf[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(e) => return Err(conn(&format!("wait for register {register}"), e)),
            }
        }
    }

    /// [`Self::call`], with the status byte checked: an error (0x40) is read and returned, a
    /// motion refused for not being ready (0x10) and a refused command (0x08) are errors,
    /// warnings (0x20) are logged.
    pub fn checked(&mut self, cmd: &Command) -> Result<Response, XArmError> {
        let r = self.call(cmd)?;
        let register = r.register;
        if r.status & STATUS_ERROR != 0 {
            let e = self.call(&Command::GetError)?;
            let (error, warn) = (
                e.data.first().copied().unwrap_or(0),
                e.data.get(1).copied().unwrap_or(0),
            );
            return Err(XArmError::from_codes(error, warn));
        }
        if r.status & STATUS_WARNING != 0 {
            tracing::warn!("xArm: controller warning after register {register}");
        }
        if cmd.is_motion() && r.status & STATUS_NOT_READY != 0 {
            let s = self.call(&Command::GetState)?;
            return Err(XArmError::NotReady {
                register,
                state: s.data.first().copied().unwrap_or(0),
            });
        }
        if r.status & STATUS_INVALID != 0 {
            return Err(XArmError::Refused(register));
        }
        Ok(r)
    }

    /// Sends a request without waiting for its answer (a late answer is skipped by its
    /// transaction id); errors are ignored.
    fn send_only(&mut self, cmd: &Command) {
        self.transaction = self.transaction.wrapping_add(1).max(1);
        let mut body = vec![cmd.register()];
        body.extend(cmd.params());
        let frame = RawFrame {
            transaction: self.transaction,
            protocol: self.protocol,
            body,
        };
        let _ = self.stream.write_all(&frame.encode());
    }

    /// Stops the arm (state 4, queue dropped) and makes it ready to take commands again.
    fn halt(&mut self) -> Result<(), XArmError> {
        self.call(&Command::SetState(4))?;
        self.call(&Command::SetState(0))?;
        self.goal = None;
        self.servo = None;
        Ok(())
    }

    /// Stops the arm when it can, and returns `e`: over the command connection, or, when that
    /// is lost or does not answer, over a fresh one (a controller keeps running the moves of a
    /// client that went away).
    fn stop_on(&mut self, e: XArmError) -> RobotError {
        let stopped = match e {
            XArmError::Connection { .. } => Err(e.clone()),
            XArmError::Timeout { .. } => {
                // The answer may never come: send the stop without waiting for it, then make
                // sure over a new connection.
                self.send_only(&Command::SetState(4));
                Err(e.clone())
            }
            _ => self.halt(),
        };
        if let Err(why) = stopped {
            self.goal = None;
            self.servo = None;
            match stop_over_new_connection(&self.cfg, self.protocol) {
                Ok(()) => tracing::warn!("xArm: `{why}`; stopped the arm over a new connection"),
                Err(stop) => tracing::error!("xArm: stopping after `{e}` failed: {stop}"),
            }
        }
        e.into()
    }

    fn report_error(&self) -> Result<(), XArmError> {
        let slot = self.report.lock().map_err(|_| conn("report", "poisoned"))?;
        if let Some(why) = &slot.lost {
            return Err(conn("follow the report stream", why));
        }
        if let Some(r) = &slot.latest
            && r.error != 0
        {
            return Err(XArmError::from_codes(r.error, r.warn));
        }
        Ok(())
    }

    /// The joint positions (rad). A read, so it answers while a fault stands: the controller
    /// sends valid data with the error bit set, and the fault is the business of motion.
    fn joints(&mut self) -> Result<Vec<f64>, XArmError> {
        let r = self.call(&Command::GetJointPos(None))?;
        let q = f32s(&r.data);
        if q.len() < self.names.len() {
            return Err(XArmError::Protocol {
                register: reg::GET_JOINT_POS,
                message: format!("{} bytes of joint data, expected 28", r.data.len()),
            });
        }
        Ok(q[..self.names.len()].iter().map(|v| *v as f64).collect())
    }

    /// The TCP pose: position (m) and roll, pitch, yaw (rad).
    pub fn tcp_pose(&mut self) -> Result<([f64; 3], [f64; 3]), XArmError> {
        let r = self.checked(&Command::GetTcpPose)?;
        let v = f32s(&r.data);
        if v.len() < 6 {
            return Err(XArmError::Protocol {
                register: reg::GET_TCP_POSE,
                message: format!("{} bytes of pose data, expected 24", r.data.len()),
            });
        }
        Ok((
            [
                v[0] as f64 / 1000.0,
                v[1] as f64 / 1000.0,
                v[2] as f64 / 1000.0,
            ],
            [v[3] as f64, v[4] as f64, v[5] as f64],
        ))
    }

    fn modbus(&mut self, req: ModbusRequest) -> Result<Vec<u8>, XArmError> {
        let r = self.checked(&Command::Rs485 {
            host: gripper::TOOL_HOST,
            pdu: req.encode(),
        })?;
        // The answer: host id, slave, function, then the function's payload.
        if r.data.len() < 3 || r.data[0] != gripper::TOOL_HOST {
            return Err(XArmError::Protocol {
                register: reg::RS485_RTU,
                message: format!("gripper answer {:02x?}", r.data),
            });
        }
        Ok(r.data[3..].to_vec())
    }

    fn gripper_write(&mut self, address: u16, values: Vec<u16>) -> Result<(), XArmError> {
        self.modbus(ModbusRequest::Write {
            slave: gripper::GRIPPER_SLAVE,
            address,
            values,
        })
        .map(|_| ())
    }

    fn gripper_read(&mut self, address: u16, count: u16) -> Result<Vec<u16>, XArmError> {
        let d = self.modbus(ModbusRequest::Read {
            slave: gripper::GRIPPER_SLAVE,
            address,
            count,
        })?;
        if d.first().copied() != Some(2 * count as u8) || d.len() != 1 + 2 * count as usize {
            return Err(XArmError::Protocol {
                register: reg::RS485_RTU,
                message: format!("gripper read of {count} registers answered {d:02x?}"),
            });
        }
        Ok(d[1..]
            .chunks_exact(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect())
    }

    fn gripper_setup(&mut self) -> Result<(), XArmError> {
        if self.gripper_ready {
            return Ok(());
        }
        let baud = self.checked(&Command::ToolRead {
            id: gripper::TOOL_HOST,
            address: 0x0A0B,
        })?;
        if baud.data.len() != 4 {
            return Err(XArmError::Protocol {
                register: reg::TGPIO_R16B,
                message: "tool baud rate answer is not 4 bytes".into(),
            });
        }
        self.gripper_write(addr::ENABLE, vec![1])?;
        self.gripper_write(addr::MODE, vec![0])?;
        self.gripper_write(addr::SPEED, vec![1500])?;
        self.gripper_ready = true;
        Ok(())
    }

    fn gripper_now(&mut self) -> Result<(f64, u16), XArmError> {
        let p = self.gripper_read(addr::POSITION, 2)?;
        let status = self.gripper_read(addr::STATUS, 1)?[0] & 0x03;
        let pulses = gripper::join_i32(p[0], p[1]);
        Ok((
            pulses as f64 / gripper::OPEN_PULSES as f64 * self.max_width,
            status,
        ))
    }

    fn send_points(&mut self, traj: &JointTrajectory) -> Result<(), XArmError> {
        if self.mode != 0 {
            self.set_mode(0)?;
        }
        let positions: Vec<Vec<f64>> = traj.points.iter().map(|p| p.positions.clone()).collect();
        let keep = simplify(&positions, self.cfg.simplify);
        for w in keep.windows(2) {
            let (a, b) = (w[0], w[1]);
            let seg = &traj.points[a..=b];
            let speed = seg
                .iter()
                .flat_map(|p| p.velocities.iter().map(|v| v.abs()))
                .fold(0.0, f64::max);
            let accel = seg
                .windows(2)
                .flat_map(|p| {
                    let dt = (p[1].time_from_start - p[0].time_from_start).max(1e-6);
                    p[1].velocities
                        .iter()
                        .zip(&p[0].velocities)
                        .map(move |(v1, v0)| (v1 - v0).abs() / dt)
                })
                .fold(0.0, f64::max);
            let mut joints = [0f32; 7];
            for (j, q) in joints.iter_mut().zip(&traj.points[b].positions) {
                *j = *q as f32;
            }
            self.checked(&Command::MoveJoint {
                joints,
                speed: speed.clamp(0.01, MAX_JOINT_SPEED) as f32,
                accel: accel.clamp(1.0, MAX_JOINT_ACCEL) as f32,
                mvtime: 0.0,
                check: None,
            })?;
        }
        Ok(())
    }

    fn stream_servo(&mut self, traj: &JointTrajectory) -> Result<(), XArmError> {
        if self.mode != 1 {
            self.set_mode(1)?;
        }
        let start = Instant::now();
        for p in &traj.points {
            let due = Duration::from_secs_f64(p.time_from_start);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            let mut joints = [0f32; 7];
            for (j, q) in joints.iter_mut().zip(&p.positions) {
                *j = *q as f32;
            }
            self.checked(&Command::MoveServoJ {
                joints,
                rest: [0.0; 3],
            })?;
        }
        Ok(())
    }

    fn wait(&mut self, tolerance: f64, timeout: f64) -> Result<(), RobotError> {
        let start = Instant::now();
        if let Some((traj, false)) = self.servo.take() {
            self.stream_servo(&traj).map_err(|e| self.stop_on(e))?;
            self.servo = Some((traj, true));
        }
        let Some(goal) = self.goal.clone() else {
            return Ok(());
        };
        loop {
            self.report_error().map_err(|e| self.stop_on(e))?;
            let state = self
                .checked(&Command::GetState)
                .map_err(|e| self.stop_on(e))?
                .data
                .first()
                .copied()
                .unwrap_or(0);
            let q = self.joints().map_err(|e| self.stop_on(e))?;
            let err = q
                .iter()
                .zip(&goal)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            if state != 1 && err <= tolerance {
                return Ok(());
            }
            if state >= 4 {
                return Err(self.stop_on(XArmError::NotReady {
                    register: reg::GET_STATE,
                    state,
                }));
            }
            if start.elapsed().as_secs_f64() > timeout {
                let _ = self.halt();
                return Err(RobotError::Timeout {
                    what: "joint trajectory on the xArm".into(),
                    timeout,
                    error: err,
                });
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for XArmDriver {
    fn drop(&mut self) {
        self.stop_reports.store(true, Ordering::SeqCst);
    }
}

impl Arm for XArmDriver {
    fn joint_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn current_joint_positions(&mut self) -> Result<Vec<f64>, RobotError> {
        self.joints().map_err(|e| self.stop_on(e))
    }

    fn send_joint_trajectory(&mut self, trajectory: JointTrajectory) -> Result<Motion, RobotError> {
        if trajectory.joint_names != self.names {
            return Err(RobotError::JointNames {
                expected: self.names.clone(),
                got: trajectory.joint_names.clone(),
            });
        }
        self.report_error().map_err(|e| self.stop_on(e))?;
        self.goal = trajectory.goal().map(|g| g.to_vec());
        let motion = Motion::of(&trajectory);
        match self.cfg.motion {
            MotionMode::PointToPoint => {
                self.send_points(&trajectory).map_err(|e| self.stop_on(e))?
            }
            MotionMode::Servo => self.servo = Some((trajectory, false)),
        }
        Ok(motion)
    }

    fn wait_until_reached(
        &mut self,
        _motion: Motion,
        tolerance: f64,
        timeout: f64,
    ) -> Result<(), RobotError> {
        // The driver follows the latest trajectory sent (a new one replaces the old).
        self.wait(tolerance, timeout)
    }

    fn stop(&mut self) -> Result<(), RobotError> {
        self.halt().map_err(RobotError::from)
    }

    fn clear_fault(&mut self) -> Result<(), RobotError> {
        self.goal = None;
        self.ready().map_err(RobotError::from)?;
        // The report stream still carries the old error until the controller's next frame: wait
        // for two more, so one was produced wholly after the clear.
        let seen = self.report_frames();
        let start = Instant::now();
        while self.report_frames() < seen + 2 {
            if start.elapsed() > Duration::from_secs(2) {
                return Err(RobotError::Controller(
                    "no report frame within 2 s of clearing the fault".into(),
                ));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.report_error().map_err(RobotError::from)
    }
}

impl Gripper for XArmDriver {
    fn gripper_move(&mut self, width: f64, _max_effort: f64) -> Result<FingerMotion, RobotError> {
        if self.max_width <= 0.0 {
            return Err(RobotError::NoGripper);
        }
        if !(0.0..=self.max_width + 1e-9).contains(&width) {
            return Err(RobotError::GripperRange {
                width,
                max: self.max_width,
            });
        }
        // The xArm Gripper has no force setting on this path; it closes with its own current
        // limit.
        self.gripper_setup().map_err(|e| self.stop_on(e))?;
        let pulses = (width / self.max_width * gripper::OPEN_PULSES as f64).round() as i32;
        self.gripper_write(addr::TARGET, gripper::split_i32(pulses).to_vec())
            .map_err(|e| self.stop_on(e))?;
        self.gripper_target = width;
        Ok(FingerMotion { width })
    }

    fn gripper_wait(
        &mut self,
        _motion: FingerMotion,
        timeout: f64,
    ) -> Result<GripperState, RobotError> {
        let start = Instant::now();
        let mut seen_moving = false;
        loop {
            let (width, status) = self.gripper_now().map_err(|e| self.stop_on(e))?;
            seen_moving |= status == 1;
            let reached = (width - self.gripper_target).abs() < 1.5e-3;
            let settled = status != 1 && (seen_moving || start.elapsed() > Duration::from_secs(1));
            if reached || settled {
                return Ok(GripperState {
                    width,
                    target: self.gripper_target,
                    holding: status == 2 || self.gripper_target < width - 2e-3,
                });
            }
            if start.elapsed().as_secs_f64() > timeout {
                return Err(RobotError::Timeout {
                    what: "xArm gripper".into(),
                    timeout,
                    error: (width - self.gripper_target).abs(),
                });
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn gripper_state(&mut self) -> Result<GripperState, RobotError> {
        let (width, status) = self.gripper_now().map_err(|e| self.stop_on(e))?;
        Ok(GripperState {
            width,
            target: self.gripper_target,
            holding: status == 2 || self.gripper_target < width - 2e-3,
        })
    }

    fn gripper_max_width(&self) -> f64 {
        self.max_width
    }
}

#[cfg(test)]
mod tests {
    use super::simplify;

    #[test]
    fn a_straight_joint_path_keeps_its_ends_and_a_bend_keeps_its_corner() {
        let line: Vec<Vec<f64>> = (0..=10).map(|i| vec![i as f64 * 0.1, 0.0]).collect();
        assert_eq!(simplify(&line, 1e-3), vec![0, 10]);
        let mut bend = line[..6].to_vec();
        bend.extend((1..=5).map(|i| vec![0.5, i as f64 * 0.1]));
        assert_eq!(simplify(&bend, 1e-3), vec![0, 5, 10]);
    }
}
