//! Framing of the command port ("private Modbus-TCP", `xarm-protocol.md` §2): a 6-byte big-endian
//! header (transaction id, protocol id, length of what follows), then the register byte and the
//! parameters (requests) or the register, a status byte and the data (responses). Feedback
//! frames are responses whose register byte is 0xFF (§7).
//!
//! [`FrameReader`] splits a byte stream into frames whatever the TCP segmentation; it never
//! panics on any input: a length it cannot accept is an error, after which the stream cannot be
//! re-synchronised and the connection should be closed.

/// Protocol id of the SDK's heartbeat frame.
pub const PROTOCOL_HEARTBEAT: u16 = 1;
/// Protocol id before the switch (and for fw < 1.8.6).
pub const PROTOCOL_V2: u16 = 2;
/// Protocol id after connect with fw ≥ 1.8.6.
pub const PROTOCOL_V3: u16 = 3;
/// Largest length field accepted (the biggest frame the protocol needs is well below).
pub const MAX_LENGTH: usize = 1024;
/// The register byte of a feedback frame.
pub const FEEDBACK_REGISTER: u8 = 0xFF;

/// Why bytes are not a frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// The length field is zero or larger than [`MAX_LENGTH`].
    #[error("byte 4: length field {0} outside 1..={MAX_LENGTH}")]
    Length(usize),
    /// A protocol id this codec does not speak.
    #[error("byte 2: protocol id {0} (expected 1, 2 or 3)")]
    Protocol(u16),
    /// A response too short for its register and status byte.
    #[error("response of {0} bytes after the header has no status byte")]
    NoStatus(usize),
    /// A feedback frame of the wrong length.
    #[error("feedback frame of {0} bytes after the header, expected 15")]
    FeedbackLength(usize),
}

/// One frame as it travels: header fields and the bytes after the length field.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RawFrame {
    /// Transaction id.
    pub transaction: u16,
    /// Protocol id.
    pub protocol: u16,
    /// Everything after the length field (register first).
    pub body: Vec<u8>,
}

impl RawFrame {
    /// The frame's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(6 + self.body.len());
        out.extend_from_slice(&self.transaction.to_be_bytes());
        out.extend_from_slice(&self.protocol.to_be_bytes());
        out.extend_from_slice(&(self.body.len() as u16).to_be_bytes());
        out.extend_from_slice(&self.body);
        out
    }

    /// The register byte (0 for an empty body).
    pub fn register(&self) -> u8 {
        self.body.first().copied().unwrap_or(0)
    }
}

/// Splits a byte stream into [`RawFrame`]s.
#[derive(Debug, Default)]
pub struct FrameReader {
    buf: Vec<u8>,
}

impl FrameReader {
    /// An empty reader.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes received but not yet part of a whole frame.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// The next whole frame, `None` when more bytes are needed.
    pub fn next_frame(&mut self) -> Result<Option<RawFrame>, WireError> {
        if self.buf.len() < 6 {
            return Ok(None);
        }
        let protocol = u16::from_be_bytes([self.buf[2], self.buf[3]]);
        let len = u16::from_be_bytes([self.buf[4], self.buf[5]]) as usize;
        if protocol > PROTOCOL_V3 {
            return Err(WireError::Protocol(protocol));
        }
        if len == 0 || len > MAX_LENGTH {
            return Err(WireError::Length(len));
        }
        if self.buf.len() < 6 + len {
            return Ok(None);
        }
        let transaction = u16::from_be_bytes([self.buf[0], self.buf[1]]);
        let body = self.buf[6..6 + len].to_vec();
        self.buf.drain(..6 + len);
        Ok(Some(RawFrame {
            transaction,
            protocol,
            body,
        }))
    }
}

/// A response: the register echoed, the status byte, the data.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Response {
    /// Transaction id (echoed).
    pub transaction: u16,
    /// Protocol id (echoed).
    pub protocol: u16,
    /// Register (echoed).
    pub register: u8,
    /// Status byte (§3): see the `STATUS_*` masks.
    pub status: u8,
    /// Data.
    pub data: Vec<u8>,
}

/// Status bit: execution failed / result invalid.
pub const STATUS_INVALID: u8 = 0x08;
/// Status bit: not ready to move.
pub const STATUS_NOT_READY: u8 = 0x10;
/// Status bit: an uncleared warning.
pub const STATUS_WARNING: u8 = 0x20;
/// Status bit: an uncleared error.
pub const STATUS_ERROR: u8 = 0x40;

impl Response {
    /// Reads a response from a frame (not a feedback frame).
    pub fn from_raw(f: &RawFrame) -> Result<Self, WireError> {
        if f.body.len() < 2 {
            return Err(WireError::NoStatus(f.body.len()));
        }
        Ok(Self {
            transaction: f.transaction,
            protocol: f.protocol,
            register: f.body[0],
            status: f.body[1],
            data: f.body[2..].to_vec(),
        })
    }

    /// As a frame.
    pub fn to_raw(&self) -> RawFrame {
        let mut body = vec![self.register, self.status];
        body.extend_from_slice(&self.data);
        RawFrame {
            transaction: self.transaction,
            protocol: self.protocol,
            body,
        }
    }
}

/// A feedback frame (§7): a queued motion started or finished.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Feedback {
    /// Transaction id of the motion command.
    pub transaction: u16,
    /// Protocol id.
    pub protocol: u16,
    /// Status byte.
    pub status: u8,
    /// 1 started, 2 finished or discarded, 4 trigger.
    pub kind: u8,
    /// Register of the command.
    pub register: u8,
    /// Task id.
    pub task: u16,
    /// 0 ok, 1 failure, 2 discarded.
    pub code: u8,
    /// Controller time (µs).
    pub time_us: u64,
}

impl Feedback {
    /// Reads a feedback frame (register byte 0xFF, 15 bytes after the header).
    pub fn from_raw(f: &RawFrame) -> Result<Self, WireError> {
        let b = &f.body;
        if b.len() != 15 {
            return Err(WireError::FeedbackLength(b.len()));
        }
        let mut t = [0u8; 8];
        t.copy_from_slice(&b[7..15]);
        Ok(Self {
            transaction: f.transaction,
            protocol: f.protocol,
            status: b[1],
            kind: b[2],
            register: b[3],
            task: u16::from_be_bytes([b[4], b[5]]),
            code: b[6],
            time_us: u64::from_be_bytes(t),
        })
    }

    /// As a frame.
    pub fn to_raw(&self) -> RawFrame {
        let mut body = vec![FEEDBACK_REGISTER, self.status, self.kind, self.register];
        body.extend_from_slice(&self.task.to_be_bytes());
        body.push(self.code);
        body.extend_from_slice(&self.time_us.to_be_bytes());
        RawFrame {
            transaction: self.transaction,
            protocol: self.protocol,
            body,
        }
    }
}

/// Little-endian f32s from bytes (as many whole values as there are).
pub fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// Bytes of little-endian f32s.
pub fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}
