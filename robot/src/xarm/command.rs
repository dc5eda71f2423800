//! The command-port registers and their parameter encodings (`xarm-protocol.md` §6): angles in
//! rad, lengths in mm, speeds in rad/s or mm/s at the wire (f32 little-endian), header and u16
//! values big-endian. [`Command`] is a typed request; [`Command::decode`] reads one from a
//! register and its parameters, and never panics.

use super::wire::{f32_bytes, f32s};

/// Joint speed cap of the controller (rad/s).
pub const MAX_JOINT_SPEED: f64 = std::f64::consts::PI;
/// Joint acceleration cap of the controller (rad/s²).
pub const MAX_JOINT_ACCEL: f64 = 20.0;

/// Register codes.
pub mod reg {
    /// GET_VERSION.
    pub const GET_VERSION: u8 = 1;
    /// GET_ROBOT_SN.
    pub const GET_ROBOT_SN: u8 = 2;
    /// MOTION_EN.
    pub const MOTION_EN: u8 = 11;
    /// SET_STATE.
    pub const SET_STATE: u8 = 12;
    /// GET_STATE.
    pub const GET_STATE: u8 = 13;
    /// GET_CMDNUM.
    pub const GET_CMDNUM: u8 = 14;
    /// GET_ERROR.
    pub const GET_ERROR: u8 = 15;
    /// CLEAN_ERR.
    pub const CLEAN_ERR: u8 = 16;
    /// CLEAN_WAR.
    pub const CLEAN_WAR: u8 = 17;
    /// SET_MODE.
    pub const SET_MODE: u8 = 19;
    /// MOVE_LINE.
    pub const MOVE_LINE: u8 = 21;
    /// MOVE_JOINT.
    pub const MOVE_JOINT: u8 = 23;
    /// MOVE_HOME.
    pub const MOVE_HOME: u8 = 25;
    /// MOVE_SERVOJ (servo streaming, mode 1).
    pub const MOVE_SERVOJ: u8 = 29;
    /// SET_TCP_JERK.
    pub const SET_TCP_JERK: u8 = 31;
    /// SET_TCP_MAXACC.
    pub const SET_TCP_MAXACC: u8 = 32;
    /// SET_JOINT_JERK.
    pub const SET_JOINT_JERK: u8 = 33;
    /// SET_JOINT_MAXACC.
    pub const SET_JOINT_MAXACC: u8 = 34;
    /// GET_TCP_POSE.
    pub const GET_TCP_POSE: u8 = 41;
    /// GET_JOINT_POS.
    pub const GET_JOINT_POS: u8 = 42;
    /// MOVE_RELATIVE.
    pub const MOVE_RELATIVE: u8 = 83;
    /// RS485_RTU (tool Modbus passthrough).
    pub const RS485_RTU: u8 = 124;
    /// TGPIO_W16B.
    pub const TGPIO_W16B: u8 = 127;
    /// TGPIO_R16B.
    pub const TGPIO_R16B: u8 = 128;
    /// SET_COLLIS_SENS: collision sensitivity 0–5 (one byte).
    pub const SET_COLLIS_SENS: u8 = 37;
    /// FEEDBACK_CHECK.
    pub const FEEDBACK_CHECK: u8 = 253;
    /// SET_FEEDBACK_TYPE.
    pub const SET_FEEDBACK_TYPE: u8 = 254;
}

/// Servo id meaning "every joint" in MOTION_EN.
pub const ALL_SERVOS: u8 = 8;

/// A typed request.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// The version string.
    GetVersion,
    /// The serial numbers.
    GetRobotSn,
    /// Enable (or disable) servo `servo` (1–7, 8 = all).
    MotionEnable {
        /// Servo id.
        servo: u8,
        /// On or off.
        enable: bool,
    },
    /// Request state 0 (go), 3 (pause), 4 (stop) or 6 (decelerate and stop).
    SetState(u8),
    /// The state.
    GetState,
    /// Queued motion commands.
    GetCmdnum,
    /// Error and warning codes.
    GetError,
    /// Clear the error.
    CleanError,
    /// Clear the warning.
    CleanWarning,
    /// Set the mode; `detection` is present for fw ≥ 1.10.0 (2-byte form).
    SetMode {
        /// Mode (0 position, 1 servo, …).
        mode: u8,
        /// The second byte of the ≥ 1.10.0 form.
        detection: Option<u8>,
    },
    /// Point-to-point joint move: 7 joints (rad; +inf = keep), speed (rad/s), acceleration
    /// (rad/s²), move time.
    MoveJoint {
        /// J1..J7 (J7 = 0 on an xArm 6).
        joints: [f32; 7],
        /// Speed.
        speed: f32,
        /// Acceleration.
        accel: f32,
        /// Move time (0).
        mvtime: f32,
        /// "Only check" type when present.
        check: Option<u8>,
    },
    /// Servo streaming target (mode 1): 7 joints, then speed, acceleration and time (unused).
    MoveServoJ {
        /// J1..J7.
        joints: [f32; 7],
        /// The three trailing floats.
        rest: [f32; 3],
    },
    /// Linear move: pose (mm, rad), speed, acceleration, mvtime, and (fw ≥ 1.11.100) radius and
    /// flags.
    MoveLine {
        /// x, y, z (mm), roll, pitch, yaw (rad).
        pose: [f32; 6],
        /// mm/s.
        speed: f32,
        /// mm/s².
        accel: f32,
        /// Move time.
        mvtime: f32,
        /// Blend radius (−1 none) and the 3 flag bytes, present in the ≥ 1.11.100 form.
        extended: Option<(f32, [u8; 3])>,
    },
    /// Relative move: 7 deltas, speed, accel, mvtime, radius, is-joint, is-axis-angle.
    MoveRelative {
        /// The 11 floats.
        values: [f32; 11],
        /// is_joint_motion.
        joint: bool,
        /// is_axis_angle.
        axis_angle: bool,
    },
    /// Go home: speed, acceleration, move time.
    MoveHome([f32; 3]),
    /// One-float limit setters (TCP jerk, TCP max acc, joint jerk, joint max acc).
    SetLimit {
        /// The register.
        register: u8,
        /// The value.
        value: f32,
    },
    /// The TCP pose.
    GetTcpPose,
    /// Joint angles (`num` = 1 with `is_real`, 3 for position/velocity/effort).
    GetJointPos(Option<u8>),
    /// Tool RS485 Modbus-RTU passthrough: host id and PDU without CRC.
    Rs485 {
        /// 9 = tool bus, 11 = control box.
        host: u8,
        /// The PDU [slave, function, …].
        pdu: Vec<u8>,
    },
    /// Tool register read (16 bit): id and address.
    ToolRead {
        /// Board id.
        id: u8,
        /// Address.
        address: u16,
    },
    /// Tool register write (16 bit): id, address, value (f32).
    ToolWrite {
        /// Board id.
        id: u8,
        /// Address.
        address: u16,
        /// Value.
        value: f32,
    },
    /// Latch the feedback mask.
    SetFeedbackType(u8),
    /// Any other register, kept as bytes.
    Other {
        /// Register.
        register: u8,
        /// Parameters.
        params: Vec<u8>,
    },
}

/// Why parameters do not fit their register.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("register {register}: {got} parameter bytes, expected {expected}")]
pub struct ParamError {
    /// Register.
    pub register: u8,
    /// Bytes present.
    pub got: usize,
    /// What the register takes.
    pub expected: &'static str,
}

fn arr<const N: usize>(v: &[f32]) -> [f32; N] {
    let mut a = [0.0; N];
    a.iter_mut().zip(v).for_each(|(d, s)| *d = *s);
    a
}

impl Command {
    /// The register of this command.
    pub fn register(&self) -> u8 {
        use reg::*;
        match self {
            Command::GetVersion => GET_VERSION,
            Command::GetRobotSn => GET_ROBOT_SN,
            Command::MotionEnable { .. } => MOTION_EN,
            Command::SetState(_) => SET_STATE,
            Command::GetState => GET_STATE,
            Command::GetCmdnum => GET_CMDNUM,
            Command::GetError => GET_ERROR,
            Command::CleanError => CLEAN_ERR,
            Command::CleanWarning => CLEAN_WAR,
            Command::SetMode { .. } => SET_MODE,
            Command::MoveJoint { .. } => MOVE_JOINT,
            Command::MoveServoJ { .. } => MOVE_SERVOJ,
            Command::MoveLine { .. } => MOVE_LINE,
            Command::MoveRelative { .. } => MOVE_RELATIVE,
            Command::MoveHome(_) => MOVE_HOME,
            Command::SetLimit { register, .. } => *register,
            Command::GetTcpPose => GET_TCP_POSE,
            Command::GetJointPos(_) => GET_JOINT_POS,
            Command::Rs485 { .. } => RS485_RTU,
            Command::ToolRead { .. } => TGPIO_R16B,
            Command::ToolWrite { .. } => TGPIO_W16B,
            Command::SetFeedbackType(_) => SET_FEEDBACK_TYPE,
            Command::Other { register, .. } => *register,
        }
    }

    /// Whether the SDK treats this as a motion call (status bit 0x10 fails it).
    pub fn is_motion(&self) -> bool {
        matches!(
            self,
            Command::MoveJoint { .. }
                | Command::MoveServoJ { .. }
                | Command::MoveLine { .. }
                | Command::MoveRelative { .. }
                | Command::MoveHome(_)
        )
    }

    /// The parameter bytes.
    pub fn params(&self) -> Vec<u8> {
        match self {
            Command::GetVersion
            | Command::GetRobotSn
            | Command::GetState
            | Command::GetCmdnum
            | Command::GetError
            | Command::CleanError
            | Command::CleanWarning
            | Command::GetTcpPose => vec![],
            Command::MotionEnable { servo, enable } => vec![*servo, *enable as u8],
            Command::SetState(s) => vec![*s],
            Command::SetMode { mode, detection } => {
                let mut v = vec![*mode];
                v.extend(detection);
                v
            }
            Command::MoveJoint {
                joints,
                speed,
                accel,
                mvtime,
                check,
            } => {
                let mut v = f32_bytes(joints);
                v.extend(f32_bytes(&[*speed, *accel, *mvtime]));
                v.extend(check);
                v
            }
            Command::MoveServoJ { joints, rest } => {
                let mut v = f32_bytes(joints);
                v.extend(f32_bytes(rest));
                v
            }
            Command::MoveLine {
                pose,
                speed,
                accel,
                mvtime,
                extended,
            } => {
                let mut v = f32_bytes(pose);
                v.extend(f32_bytes(&[*speed, *accel, *mvtime]));
                if let Some((radius, flags)) = extended {
                    v.extend(f32_bytes(&[*radius]));
                    v.extend(flags);
                }
                v
            }
            Command::MoveRelative {
                values,
                joint,
                axis_angle,
            } => {
                let mut v = f32_bytes(values);
                v.extend([*joint as u8, *axis_angle as u8]);
                v
            }
            Command::MoveHome(v) => f32_bytes(v),
            Command::SetLimit { value, .. } => f32_bytes(&[*value]),
            Command::GetJointPos(num) => num.iter().copied().collect(),
            Command::Rs485 { host, pdu } => {
                let mut v = vec![*host];
                v.extend(pdu);
                v
            }
            Command::ToolRead { id, address } => {
                let mut v = vec![*id];
                v.extend(address.to_be_bytes());
                v
            }
            Command::ToolWrite { id, address, value } => {
                let mut v = vec![*id];
                v.extend(address.to_be_bytes());
                v.extend(value.to_le_bytes());
                v
            }
            Command::SetFeedbackType(m) => vec![*m],
            Command::Other { params, .. } => params.clone(),
        }
    }

    /// Reads a request from its register and parameters. Unknown registers become
    /// [`Command::Other`]; a known register with parameters of a length it never takes is an
    /// error.
    pub fn decode(register: u8, p: &[u8]) -> Result<Command, ParamError> {
        use reg::*;
        let bad = |expected: &'static str| ParamError {
            register,
            got: p.len(),
            expected,
        };
        let f = f32s(p);
        Ok(match register {
            GET_VERSION => Command::GetVersion,
            GET_ROBOT_SN => Command::GetRobotSn,
            GET_STATE => Command::GetState,
            GET_CMDNUM => Command::GetCmdnum,
            GET_ERROR => Command::GetError,
            CLEAN_ERR => Command::CleanError,
            CLEAN_WAR => Command::CleanWarning,
            GET_TCP_POSE => Command::GetTcpPose,
            MOTION_EN => match p {
                [servo, enable] => Command::MotionEnable {
                    servo: *servo,
                    enable: *enable != 0,
                },
                _ => return Err(bad("2")),
            },
            SET_STATE => match p {
                [s] => Command::SetState(*s),
                _ => return Err(bad("1")),
            },
            SET_MODE => match p {
                [m] => Command::SetMode {
                    mode: *m,
                    detection: None,
                },
                [m, d] => Command::SetMode {
                    mode: *m,
                    detection: Some(*d),
                },
                _ => return Err(bad("1 or 2")),
            },
            MOVE_JOINT => match p.len() {
                40 | 41 => Command::MoveJoint {
                    joints: arr(&f[..7]),
                    speed: f[7],
                    accel: f[8],
                    mvtime: f[9],
                    check: p.get(40).copied(),
                },
                _ => return Err(bad("40 or 41")),
            },
            MOVE_SERVOJ => match p.len() {
                40 => Command::MoveServoJ {
                    joints: arr(&f[..7]),
                    rest: arr(&f[7..10]),
                },
                _ => return Err(bad("40")),
            },
            MOVE_LINE => match p.len() {
                36 => Command::MoveLine {
                    pose: arr(&f[..6]),
                    speed: f[6],
                    accel: f[7],
                    mvtime: f[8],
                    extended: None,
                },
                43 | 44 => Command::MoveLine {
                    pose: arr(&f[..6]),
                    speed: f[6],
                    accel: f[7],
                    mvtime: f[8],
                    extended: Some((f[9], [p[40], p[41], p[42]])),
                },
                _ => return Err(bad("36, 43 or 44")),
            },
            MOVE_RELATIVE => match p.len() {
                46 => Command::MoveRelative {
                    values: arr(&f[..11]),
                    joint: p[44] != 0,
                    axis_angle: p[45] != 0,
                },
                _ => return Err(bad("46")),
            },
            MOVE_HOME => match p.len() {
                12 => Command::MoveHome(arr(&f)),
                _ => return Err(bad("12")),
            },
            SET_TCP_JERK | SET_TCP_MAXACC | SET_JOINT_JERK | SET_JOINT_MAXACC => match p.len() {
                4 => Command::SetLimit {
                    register,
                    value: f[0],
                },
                _ => return Err(bad("4")),
            },
            GET_JOINT_POS => match p {
                [] => Command::GetJointPos(None),
                [n] => Command::GetJointPos(Some(*n)),
                _ => return Err(bad("0 or 1")),
            },
            RS485_RTU => match p {
                [host, pdu @ ..] if !pdu.is_empty() => Command::Rs485 {
                    host: *host,
                    pdu: pdu.to_vec(),
                },
                _ => return Err(bad("at least 2")),
            },
            TGPIO_R16B => match p {
                [id, a, b] => Command::ToolRead {
                    id: *id,
                    address: u16::from_be_bytes([*a, *b]),
                },
                _ => return Err(bad("3")),
            },
            TGPIO_W16B => match p {
                [id, a, b, v0, v1, v2, v3] => Command::ToolWrite {
                    id: *id,
                    address: u16::from_be_bytes([*a, *b]),
                    value: f32::from_le_bytes([*v0, *v1, *v2, *v3]),
                },
                _ => return Err(bad("7")),
            },
            SET_FEEDBACK_TYPE => match p {
                [m] => Command::SetFeedbackType(*m),
                _ => return Err(bad("1")),
            },
            _ => Command::Other {
                register,
                params: p.to_vec(),
            },
        })
    }
}

/// Parsed GET_VERSION string `"<axis>,<type>,<robot SN>,<box SN>,v<major>.<minor>.<patch>"`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct VersionInfo {
    /// Axis count.
    pub axes: u8,
    /// Robot type.
    pub robot_type: u8,
    /// Robot serial number.
    pub robot_sn: String,
    /// Control box serial number.
    pub box_sn: String,
    /// Firmware version.
    pub firmware: (u32, u32, u32),
}

impl VersionInfo {
    /// Parses the 40-byte NUL-padded answer.
    pub fn parse(data: &[u8]) -> Option<Self> {
        let end = data.iter().position(|b| *b == 0).unwrap_or(data.len());
        let text = std::str::from_utf8(&data[..end]).ok()?;
        let parts: Vec<&str> = text.split(',').collect();
        if parts.len() < 5 {
            return None;
        }
        let v: Vec<u32> = parts[4]
            .trim()
            .trim_start_matches('v')
            .split('.')
            .map(|x| x.parse().ok())
            .collect::<Option<_>>()?;
        if v.len() != 3 {
            return None;
        }
        Some(Self {
            axes: parts[0].trim().parse().ok()?,
            robot_type: parts[1].trim().parse().ok()?,
            robot_sn: parts[2].into(),
            box_sn: parts[3].into(),
            firmware: (v[0], v[1], v[2]),
        })
    }

    /// The 40-byte answer.
    pub fn encode(&self) -> Vec<u8> {
        let (a, b, c) = self.firmware;
        let text = format!(
            "{},{},{},{},v{a}.{b}.{c}",
            self.axes, self.robot_type, self.robot_sn, self.box_sn
        );
        let mut v = text.into_bytes();
        v.resize(40, 0);
        v
    }
}
