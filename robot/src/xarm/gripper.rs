//! The xArm Gripper on the tool RS485 bus (`xarm-protocol.md` §8): Modbus-RTU PDUs without CRC
//! inside register 124, host id 9, gripper slave 8, 16-bit big-endian registers, 32-bit values
//! as two registers (high word first). Positions are pulses: 0 closed, 850 fully open.

/// Host id of the robot-side (tool) RS485 bus.
pub const TOOL_HOST: u8 = 9;
/// Modbus slave id of the gripper.
pub const GRIPPER_SLAVE: u8 = 8;
/// Modbus function: read holding registers.
pub const READ: u8 = 0x03;
/// Modbus function: write multiple registers.
pub const WRITE: u8 = 0x10;
/// Pulses of the fully open gripper.
pub const OPEN_PULSES: i32 = 850;

/// Gripper registers.
pub mod addr {
    /// Status: bits 0–1 = 0 stopped, 1 moving, 2 object gripped.
    pub const STATUS: u16 = 0x0000;
    /// Error code.
    pub const ERROR: u16 = 0x000F;
    /// Enable.
    pub const ENABLE: u16 = 0x0100;
    /// Mode.
    pub const MODE: u16 = 0x0101;
    /// Write 1 to clear the error.
    pub const CLEAR_ERROR: u16 = 0x0109;
    /// Position speed (r/min).
    pub const SPEED: u16 = 0x0303;
    /// Target position, two registers.
    pub const TARGET: u16 = 0x0700;
    /// Current position, two registers.
    pub const POSITION: u16 = 0x0702;
    /// Firmware version major, minor, patch.
    pub const VERSION: u16 = 0x0801;
}

/// A request PDU to the gripper.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ModbusRequest {
    /// Read `count` registers from `address`.
    Read {
        /// Slave.
        slave: u8,
        /// First register.
        address: u16,
        /// Registers.
        count: u16,
    },
    /// Write `values` from `address`.
    Write {
        /// Slave.
        slave: u8,
        /// First register.
        address: u16,
        /// Register values.
        values: Vec<u16>,
    },
}

/// Why a PDU is not a request this codec knows.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("Modbus PDU byte {byte}: {message}")]
pub struct ModbusError {
    /// Byte offset in the PDU.
    pub byte: usize,
    /// What is wrong.
    pub message: String,
}

impl ModbusRequest {
    /// The PDU bytes (no CRC).
    pub fn encode(&self) -> Vec<u8> {
        match self {
            ModbusRequest::Read {
                slave,
                address,
                count,
            } => {
                let mut v = vec![*slave, READ];
                v.extend(address.to_be_bytes());
                v.extend(count.to_be_bytes());
                v
            }
            ModbusRequest::Write {
                slave,
                address,
                values,
            } => {
                let mut v = vec![*slave, WRITE];
                v.extend(address.to_be_bytes());
                v.extend((values.len() as u16).to_be_bytes());
                v.push((2 * values.len()) as u8);
                for x in values {
                    v.extend(x.to_be_bytes());
                }
                v
            }
        }
    }

    /// Reads a PDU.
    pub fn decode(p: &[u8]) -> Result<Self, ModbusError> {
        let err = |byte, message: &str| ModbusError {
            byte,
            message: message.into(),
        };
        if p.len() < 6 {
            return Err(err(p.len(), "PDU shorter than 6 bytes"));
        }
        let (slave, func) = (p[0], p[1]);
        let address = u16::from_be_bytes([p[2], p[3]]);
        let count = u16::from_be_bytes([p[4], p[5]]);
        match func {
            READ if p.len() == 6 => Ok(ModbusRequest::Read {
                slave,
                address,
                count,
            }),
            READ => Err(err(6, "a read takes exactly 6 bytes")),
            WRITE => {
                let n = *p.get(6).ok_or_else(|| err(6, "no byte count"))? as usize;
                if n != 2 * count as usize || p.len() != 7 + n {
                    return Err(err(6, "byte count does not match the register count"));
                }
                let values = p[7..]
                    .chunks_exact(2)
                    .map(|c| u16::from_be_bytes([c[0], c[1]]))
                    .collect();
                Ok(ModbusRequest::Write {
                    slave,
                    address,
                    values,
                })
            }
            _ => Err(err(1, "function is neither 0x03 nor 0x10")),
        }
    }
}

/// The two registers of a 32-bit value, high word first.
pub fn split_i32(v: i32) -> [u16; 2] {
    let u = v as u32;
    [(u >> 16) as u16, u as u16]
}

/// A 32-bit value from two registers, high word first.
pub fn join_i32(hi: u16, lo: u16) -> i32 {
    (((hi as u32) << 16) | lo as u32) as i32
}
