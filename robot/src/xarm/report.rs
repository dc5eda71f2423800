//! Report frames pushed on the report ports (`xarm-protocol.md` §9): a u32 BE total length, then
//! state/mode, cmdnum, joints, TCP pose and torques (the common head, bytes 0–86), the "normal"
//! block (motor bits, error, warning, offsets, sensitivities, gravity; 145 bytes), and the
//! "rich" blocks (type, axes, firmware, speed limits, … ; 587 bytes). The "real" stream is the
//! head plus force readings (135 bytes).
//!
//! [`Report::decode`] keeps the frame's bytes, so fields this type does not model survive a
//! decode/encode round trip unchanged.

use super::wire::{f32_bytes, f32s};

/// Which report stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReportKind {
    /// Port 30001, 145 bytes.
    Normal,
    /// Port 30002, 587 bytes (the SDK's default).
    Rich,
    /// Port 30003, 135 bytes.
    Real,
}

impl ReportKind {
    /// Frame length.
    pub fn frame_len(self) -> usize {
        match self {
            ReportKind::Normal => 145,
            ReportKind::Rich => 587,
            ReportKind::Real => 135,
        }
    }

    /// The standard port.
    pub fn port(self) -> u16 {
        match self {
            ReportKind::Normal => 30001,
            ReportKind::Rich => 30002,
            ReportKind::Real => 30003,
        }
    }
}

/// Why bytes are not a report frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReportError {
    /// Fewer than 4 bytes, or a length field that is not a report length.
    #[error("bytes 0–3: frame length {0} is not 87, 135, 145 or 245–587")]
    Length(usize),
    /// The buffer is shorter than the length field says.
    #[error("frame says {want} bytes, {got} present")]
    Truncated {
        /// Length field.
        want: usize,
        /// Bytes present.
        got: usize,
    },
    /// A field outside the range the SDK accepts (it closes the socket on these).
    #[error("byte {offset}: {field} = {value} outside {range}")]
    Field {
        /// Offset.
        offset: usize,
        /// Field.
        field: &'static str,
        /// Value.
        value: u8,
        /// Accepted range.
        range: &'static str,
    },
}

/// One report frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// Which stream (by length).
    pub kind: ReportKind,
    /// State (1 moving, 2 idle, 3 paused, 4 stopped, 5 stopping).
    pub state: u8,
    /// Mode (0 position, 1 servo, …).
    pub mode: u8,
    /// Queued motion commands.
    pub cmdnum: u16,
    /// Joint angles (rad), J7 = 0 on an xArm 6.
    pub joints: [f32; 7],
    /// TCP pose: x, y, z (mm), roll, pitch, yaw (rad).
    pub pose: [f32; 6],
    /// Joint torques.
    pub torques: [f32; 7],
    /// Brake-released bits (normal/rich).
    pub brakes: u8,
    /// Motor-enabled bits (normal/rich).
    pub enabled: u8,
    /// Error code (normal/rich).
    pub error: u8,
    /// Warning code (normal/rich).
    pub warn: u8,
    /// Collision sensitivity 0–5 (normal/rich).
    pub collision_sensitivity: u8,
    /// Teach sensitivity 0–5 (normal/rich).
    pub teach_sensitivity: u8,
    /// Gravity direction (normal/rich).
    pub gravity: [f32; 3],
    /// Robot type (rich).
    pub robot_type: u8,
    /// Axis count (rich).
    pub axes: u8,
    /// Firmware text (rich, up to 30 bytes).
    pub firmware: String,
    /// TCP jerk, min acc, max acc, min speed, max speed (rich).
    pub tcp_limits: [f32; 5],
    /// Joint jerk, min acc, max acc, min speed, max speed (rich).
    pub joint_limits: [f32; 5],
    /// Rotation jerk and max acc (rich).
    pub rotation_limits: [f32; 2],
    /// Whether the controller is a simulation robot (rich byte 314; must be 0 for the SDK to
    /// send enable and gripper commands).
    pub is_simulation: bool,
    raw: Vec<u8>,
}

fn put(buf: &mut [u8], at: usize, bytes: &[u8]) {
    if let Some(dst) = buf.get_mut(at..at + bytes.len()) {
        dst.copy_from_slice(bytes);
    }
}

fn floats<const N: usize>(b: &[u8], at: usize) -> [f32; N] {
    let mut out = [0.0; N];
    if let Some(s) = b.get(at..at + 4 * N) {
        out.copy_from_slice(&f32s(s));
    }
    out
}

impl Report {
    /// An idle, enabled xArm 6 report of `kind` with the limit values of the protocol notes
    /// (fw text `v2.3.0`).
    pub fn new(kind: ReportKind) -> Self {
        Self {
            kind,
            state: 2,
            mode: 0,
            cmdnum: 0,
            joints: [0.0; 7],
            pose: [0.0; 6],
            torques: [0.0; 7],
            brakes: 0x3F,
            enabled: 0x3F,
            error: 0,
            warn: 0,
            collision_sensitivity: 3,
            teach_sensitivity: 3,
            gravity: [0.0, 0.0, -1.0],
            robot_type: 6,
            axes: 6,
            firmware: "v2.3.0".into(),
            tcp_limits: [10000.0, 1.0, 50000.0, 0.1, 1000.0],
            joint_limits: [20.0, 0.01, 20.0, 0.0001, std::f32::consts::PI],
            rotation_limits: [2.3, 2.7],
            is_simulation: false,
            raw: Vec::new(),
        }
    }

    /// Reads one frame. Checks what the SDK checks (length, state, mode, sensitivities).
    pub fn decode(b: &[u8]) -> Result<Self, ReportError> {
        let Some(head) = b.get(..4) else {
            return Err(ReportError::Length(b.len()));
        };
        let len = u32::from_be_bytes([head[0], head[1], head[2], head[3]]) as usize;
        let kind = match len {
            87 | 135 => ReportKind::Real,
            145 => ReportKind::Normal,
            245..=587 => ReportKind::Rich,
            _ => return Err(ReportError::Length(len)),
        };
        if b.len() < len {
            return Err(ReportError::Truncated {
                want: len,
                got: b.len(),
            });
        }
        let b = &b[..len];
        let mut r = Self::new(kind);
        r.raw = b.to_vec();
        r.state = b[4] & 0x0F;
        r.mode = b[4] >> 4;
        let check = |offset, field, value: u8, max: u8, range| {
            if value > max {
                Err(ReportError::Field {
                    offset,
                    field,
                    value,
                    range,
                })
            } else {
                Ok(())
            }
        };
        check(4, "state", r.state, 9, "0–9")?;
        check(4, "mode", r.mode, 11, "0–11")?;
        r.cmdnum = u16::from_be_bytes([b[5], b[6]]);
        r.joints = floats(b, 7);
        r.pose = floats(b, 35);
        r.torques = floats(b, 59);
        if kind == ReportKind::Real {
            return Ok(r);
        }
        r.brakes = b[87];
        r.enabled = b[88];
        r.error = b[89];
        r.warn = b[90];
        r.collision_sensitivity = b[131];
        r.teach_sensitivity = b[132];
        check(131, "collision sensitivity", b[131], 5, "0–5")?;
        check(132, "teach sensitivity", b[132], 5, "0–5")?;
        r.gravity = floats(b, 133);
        if kind == ReportKind::Normal {
            return Ok(r);
        }
        r.robot_type = b[145];
        r.axes = b[146];
        let fw = &b[151..181];
        let end = fw.iter().position(|c| *c == 0).unwrap_or(fw.len());
        r.firmware = String::from_utf8_lossy(&fw[..end]).into_owned();
        r.tcp_limits = floats(b, 181);
        r.joint_limits = floats(b, 201);
        r.rotation_limits = floats(b, 221);
        r.is_simulation = b.get(314).is_some_and(|x| *x != 0);
        Ok(r)
    }

    /// The frame's bytes (fields not modelled here keep the bytes they were decoded from).
    pub fn encode(&self) -> Vec<u8> {
        let len = if self.raw.is_empty() {
            self.kind.frame_len()
        } else {
            self.raw.len()
        };
        let mut b = if self.raw.is_empty() {
            vec![0u8; len]
        } else {
            self.raw.clone()
        };
        put(&mut b, 0, &(len as u32).to_be_bytes());
        b[4] = (self.mode << 4) | (self.state & 0x0F);
        put(&mut b, 5, &self.cmdnum.to_be_bytes());
        put(&mut b, 7, &f32_bytes(&self.joints));
        put(&mut b, 35, &f32_bytes(&self.pose));
        put(&mut b, 59, &f32_bytes(&self.torques));
        if self.kind == ReportKind::Real {
            return b;
        }
        b[87] = self.brakes;
        b[88] = self.enabled;
        b[89] = self.error;
        b[90] = self.warn;
        b[131] = self.collision_sensitivity;
        b[132] = self.teach_sensitivity;
        put(&mut b, 133, &f32_bytes(&self.gravity));
        if self.kind == ReportKind::Normal {
            return b;
        }
        b[145] = self.robot_type;
        b[146] = self.axes;
        if self.raw.is_empty() {
            b[147] = 0xAA;
            b[148] = 0x55;
        }
        let mut fw = self.firmware.as_bytes().to_vec();
        fw.resize(30, 0);
        put(&mut b, 151, &fw);
        put(&mut b, 181, &f32_bytes(&self.tcp_limits));
        put(&mut b, 201, &f32_bytes(&self.joint_limits));
        put(&mut b, 221, &f32_bytes(&self.rotation_limits));
        if let Some(x) = b.get_mut(314) {
            *x = self.is_simulation as u8;
        }
        b
    }
}
