//! The MCAP record stream of one bag file: records read in order through `mcap`'s sans-io linear
//! reader, chunks decompressed (zstd, lz4) within a size limit, and each message returned with
//! its channel's topic, schema and encoding.

use std::collections::HashMap;

/// Why the record stream stopped: the container is malformed or truncated.
#[derive(Debug)]
pub(super) struct RecordError(String);

impl std::fmt::Display for RecordError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl From<String> for RecordError {
    fn from(s: String) -> Self {
        RecordError(s)
    }
}

impl From<&str> for RecordError {
    fn from(s: &str) -> Self {
        RecordError(s.to_string())
    }
}

impl From<mcap::McapError> for RecordError {
    fn from(e: mcap::McapError) -> Self {
        RecordError(e.to_string())
    }
}

/// Largest decompressed chunk or record accepted: a thousand times the file, at least 64 MiB and
/// at most 4 GiB (a damaged length field must not make the reader allocate exabytes).
pub(super) fn record_limit(file_len: usize) -> usize {
    file_len.saturating_mul(1000).clamp(64 << 20, 4 << 30)
}

/// One message of a bag with what its channel says about it.
pub(super) struct RawMsg {
    pub(super) topic: String,
    pub(super) schema: Option<String>,
    pub(super) encoding: String,
    pub(super) log_time: u64,
    pub(super) data: Vec<u8>,
}

/// The messages of one MCAP file in file order: `mcap`'s sans-I/O reader walks the records with a
/// bound on their sizes; chunks are unpacked here, in one bounded call to zstd or lz4 and checked
/// against their CRC, so damaged compressed data is an error, never a long or unbounded loop.
pub(super) struct Messages<'a> {
    reader: mcap::sans_io::linear_reader::LinearReader,
    buf: &'a [u8],
    limit: usize,
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, (String, u16, String)>,
    /// The unpacked records of the chunk being read, and where the next one starts.
    chunk: Vec<u8>,
    at: usize,
    failed: bool,
}

/// Decompresses a chunk's records into at most `size` bytes.
fn unpack(
    header: &mcap::records::ChunkHeader,
    data: &[u8],
    limit: usize,
) -> Result<Vec<u8>, RecordError> {
    let size = usize::try_from(header.uncompressed_size)
        .ok()
        .filter(|s| *s <= limit)
        .ok_or_else(|| {
            format!(
                "a chunk claims {} uncompressed bytes, over the limit of {limit}",
                header.uncompressed_size
            )
        })?;
    let out = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size).map_err(|e| format!("zstd chunk: {e}"))?,
        "lz4" => {
            use std::io::Read;
            let mut out = Vec::new();
            lz4::Decoder::new(data)
                .map_err(|e| format!("lz4 chunk: {e}"))?
                .take(size as u64)
                .read_to_end(&mut out)
                .map_err(|e| format!("lz4 chunk: {e}"))?;
            out
        }
        c => {
            return Err(RecordError::from(format!(
                "chunk compression `{c}` is not zstd, lz4 or none"
            )));
        }
    };
    if out.len() != size {
        return Err(RecordError::from(format!(
            "a chunk unpacks to {} bytes, its header says {size}",
            out.len()
        )));
    }
    if header.uncompressed_crc != 0 && crc32fast::hash(&out) != header.uncompressed_crc {
        return Err(RecordError::from("a chunk fails its CRC check"));
    }
    Ok(out)
}

impl<'a> Messages<'a> {
    pub(super) fn new(buf: &'a [u8]) -> Self {
        let limit = record_limit(buf.len());
        let options = mcap::sans_io::linear_reader::LinearReaderOptions::default()
            .with_record_length_limit(limit)
            .with_emit_chunks(true);
        Self {
            reader: mcap::sans_io::linear_reader::LinearReader::new_with_options(options),
            buf,
            limit,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            chunk: Vec::new(),
            at: 0,
            failed: false,
        }
    }

    /// The next record of the chunk being read: (opcode, body).
    fn chunk_record(&mut self) -> Option<Result<(u8, std::ops::Range<usize>), RecordError>> {
        let rest = self.chunk.len() - self.at;
        if rest == 0 {
            return None;
        }
        if rest < 9 {
            return Some(Err(RecordError::from(format!(
                "{rest} stray bytes at the end of a chunk"
            ))));
        }
        let op = self.chunk[self.at];
        let mut len = [0u8; 8];
        len.copy_from_slice(&self.chunk[self.at + 1..self.at + 9]);
        let len = u64::from_le_bytes(len);
        let body = self.at + 9;
        match usize::try_from(len)
            .ok()
            .filter(|l| *l <= self.chunk.len() - body)
        {
            Some(l) => {
                self.at = body + l;
                Some(Ok((op, body..body + l)))
            }
            None => Some(Err(RecordError::from(format!(
                "a record in a chunk claims {len} bytes, past the chunk's end"
            )))),
        }
    }

    /// Handles one record; a message comes back.
    fn take(&mut self, record: mcap::records::Record<'_>) -> Result<Option<RawMsg>, RecordError> {
        use mcap::records::Record;
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                self.channels
                    .insert(c.id, (c.topic, c.schema_id, c.message_encoding));
            }
            Record::Message { header, data } => {
                let Some((topic, schema, encoding)) = self.channels.get(&header.channel_id) else {
                    return Err(RecordError::from(format!(
                        "a message on channel {} that no channel record declared",
                        header.channel_id
                    )));
                };
                return Ok(Some(RawMsg {
                    topic: topic.clone(),
                    schema: self.schemas.get(schema).cloned(),
                    encoding: encoding.clone(),
                    log_time: header.log_time,
                    data: data.into_owned(),
                }));
            }
            _ => {}
        }
        Ok(None)
    }

    fn step(&mut self) -> Option<Result<RawMsg, RecordError>> {
        use mcap::sans_io::linear_reader::LinearReadEvent;
        loop {
            if let Some(r) = self.chunk_record() {
                let got = r.and_then(|(op, body)| {
                    let chunk = std::mem::take(&mut self.chunk);
                    let out = mcap::parse_record(op, &chunk[body])
                        .map_err(RecordError::from)
                        .and_then(|rec| self.take(rec.into_owned()));
                    self.chunk = chunk;
                    out
                });
                match got {
                    Ok(Some(m)) => return Some(Ok(m)),
                    Ok(None) => continue,
                    Err(e) => return Some(Err(e)),
                }
            }
            let record = match self.reader.next_event()? {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(self.buf.len());
                    self.reader.insert(n).copy_from_slice(&self.buf[..n]);
                    self.reader.notify_read(n);
                    self.buf = &self.buf[n..];
                    continue;
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    mcap::parse_record(opcode, data).map(|r| r.into_owned())
                }
                Err(e) => Err(e),
            };
            let record = match record {
                Ok(r) => r,
                Err(e) => return Some(Err(e.into())),
            };
            if let mcap::records::Record::Chunk { header, data } = &record {
                match unpack(header, data, self.limit) {
                    Ok(c) => {
                        self.chunk = c;
                        self.at = 0;
                    }
                    Err(e) => return Some(Err(e)),
                }
                continue;
            }
            match self.take(record) {
                Ok(Some(m)) => return Some(Ok(m)),
                Ok(None) => {}
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

impl Iterator for Messages<'_> {
    type Item = Result<RawMsg, RecordError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let out = self.step();
        if matches!(out, Some(Err(_))) {
            self.failed = true;
        }
        out
    }
}
