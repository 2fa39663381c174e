//! Bounds-checked parsing of the MCAP records the reader needs. Every read returns `None`
//! past the end instead of panicking: the input is whatever was on the disk.

use std::collections::BTreeMap;

pub(crate) const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
pub(crate) const SQLITE_MAGIC: &[u8; 16] = b"SQLite format 3\0";

pub(crate) mod op {
    pub const HEADER: u8 = 0x01;
    pub const FOOTER: u8 = 0x02;
    pub const SCHEMA: u8 = 0x03;
    pub const CHANNEL: u8 = 0x04;
    pub const MESSAGE: u8 = 0x05;
    pub const CHUNK: u8 = 0x06;
    pub const CHUNK_INDEX: u8 = 0x08;
    pub const STATISTICS: u8 = 0x0B;
    pub const DATA_END: u8 = 0x0F;
    /// Highest opcode the spec defines; 0x10..=0x7F are reserved, 0x80.. are private.
    pub const LAST_DEFINED: u8 = 0x0F;
}

/// Opcode and length prefix of every record.
pub(crate) const RECORD_PREFIX: u64 = 9;
/// channel (2) + sequence (4) + log time (8) + publish time (8).
pub(crate) const MESSAGE_HEADER: usize = 22;
/// Footer body: summary start, summary offset start, CRC.
pub(crate) const FOOTER_BODY: u64 = 20;

#[derive(Debug, Clone, Copy)]
pub(crate) struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, pos: 0 }
    }
    pub fn pos(&self) -> usize {
        self.pos
    }
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.pos
    }
    pub fn bytes(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.pos.checked_add(n)?;
        let s = self.buf.get(self.pos..end)?;
        self.pos = end;
        Some(s)
    }
    fn array<const N: usize>(&mut self) -> Option<[u8; N]> {
        self.bytes(N)?.try_into().ok()
    }
    pub fn u8(&mut self) -> Option<u8> {
        Some(self.array::<1>()?[0])
    }
    pub fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes(self.array()?))
    }
    pub fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.array()?))
    }
    pub fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.array()?))
    }
    /// A `u32`-prefixed byte string.
    pub fn sized(&mut self) -> Option<&'a [u8]> {
        let n = self.u32()? as usize;
        self.bytes(n)
    }
    pub fn string(&mut self) -> Option<String> {
        std::str::from_utf8(self.sized()?).ok().map(str::to_owned)
    }
    pub fn string_map(&mut self) -> Option<BTreeMap<String, String>> {
        let mut inner = Cursor::new(self.sized()?);
        let mut map = BTreeMap::new();
        while inner.remaining() > 0 {
            let k = inner.string()?;
            let v = inner.string()?;
            map.insert(k, v);
        }
        Some(map)
    }
}

#[derive(Debug, Clone)]
pub(crate) struct SchemaRecord {
    pub id: u16,
    pub name: String,
    pub encoding: String,
    pub data: Vec<u8>,
}

pub(crate) fn schema(body: &[u8]) -> Option<SchemaRecord> {
    let mut c = Cursor::new(body);
    Some(SchemaRecord {
        id: c.u16()?,
        name: c.string()?,
        encoding: c.string()?,
        data: c.sized()?.to_vec(),
    })
}

#[derive(Debug, Clone)]
pub(crate) struct ChannelRecord {
    pub id: u16,
    pub schema_id: u16,
    pub topic: String,
    pub message_encoding: String,
    pub metadata: BTreeMap<String, String>,
}

pub(crate) fn channel(body: &[u8]) -> Option<ChannelRecord> {
    let mut c = Cursor::new(body);
    Some(ChannelRecord {
        id: c.u16()?,
        schema_id: c.u16()?,
        topic: c.string()?,
        message_encoding: c.string()?,
        metadata: c.string_map()?,
    })
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct MessageHeader {
    pub channel_id: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub publish_time: u64,
}

pub(crate) fn message_header(body: &[u8]) -> Option<MessageHeader> {
    let mut c = Cursor::new(body);
    Some(MessageHeader {
        channel_id: c.u16()?,
        sequence: c.u32()?,
        log_time: c.u64()?,
        publish_time: c.u64()?,
    })
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ChunkHeader {
    pub start: u64,
    pub end: u64,
    pub uncompressed_size: u64,
    pub crc: u32,
    pub compression: String,
    pub compressed_size: u64,
    /// Offset of the compressed records from the start of the chunk body.
    pub data_offset: usize,
}

/// Parses the fixed part of a chunk body; `None` if it does not fit or the compression name is
/// implausible (longer than 32 bytes or not UTF-8).
pub(crate) fn chunk_header(body: &[u8]) -> Option<ChunkHeader> {
    let mut c = Cursor::new(body);
    let start = c.u64()?;
    let end = c.u64()?;
    let uncompressed_size = c.u64()?;
    let crc = c.u32()?;
    let name_len = c.u32()?;
    if name_len > 32 {
        return None;
    }
    let compression = std::str::from_utf8(c.bytes(name_len as usize)?)
        .ok()?
        .to_owned();
    let compressed_size = c.u64()?;
    Some(ChunkHeader {
        start,
        end,
        uncompressed_size,
        crc,
        compression,
        compressed_size,
        data_offset: c.pos(),
    })
}

#[derive(Debug, Clone)]
pub(crate) struct ChunkIndexRecord {
    pub start: u64,
    pub end: u64,
    pub chunk_offset: u64,
    pub chunk_length: u64,
    pub channels: Vec<u16>,
}

pub(crate) fn chunk_index(body: &[u8]) -> Option<ChunkIndexRecord> {
    let mut c = Cursor::new(body);
    let start = c.u64()?;
    let end = c.u64()?;
    let chunk_offset = c.u64()?;
    let chunk_length = c.u64()?;
    let mut offsets = Cursor::new(c.sized()?);
    let mut channels = Vec::new();
    while offsets.remaining() > 0 {
        channels.push(offsets.u16()?);
        offsets.u64()?;
    }
    Some(ChunkIndexRecord {
        start,
        end,
        chunk_offset,
        chunk_length,
        channels,
    })
}

#[derive(Debug, Clone, Default)]
pub(crate) struct StatisticsRecord {
    pub message_count: u64,
    pub channel_counts: BTreeMap<u16, u64>,
}

pub(crate) fn statistics(body: &[u8]) -> Option<StatisticsRecord> {
    let mut c = Cursor::new(body);
    let message_count = c.u64()?;
    c.u16()?; // schemas
    c.u32()?; // channels
    c.u32()?; // attachments
    c.u32()?; // metadata
    c.u32()?; // chunks
    c.u64()?; // start
    c.u64()?; // end
    let mut counts = Cursor::new(c.sized()?);
    let mut channel_counts = BTreeMap::new();
    while counts.remaining() > 0 {
        let id = counts.u16()?;
        let n = counts.u64()?;
        channel_counts.insert(id, n);
    }
    Some(StatisticsRecord {
        message_count,
        channel_counts,
    })
}

/// A record found in a buffer: offset, opcode, body.
pub(crate) type RawRecord<'a> = (usize, u8, &'a [u8]);
/// A record that does not fit its buffer: offset, opcode, declared length.
pub(crate) type Overrun = (usize, u8, u64);

/// Splits a buffer of records; the second value is the first record that does not fit.
pub(crate) fn records(buf: &[u8]) -> (Vec<RawRecord<'_>>, Option<Overrun>) {
    let mut out = Vec::new();
    let mut c = Cursor::new(buf);
    loop {
        let at = c.pos();
        if c.remaining() == 0 {
            return (out, None);
        }
        let (Some(opcode), Some(len)) = (c.u8(), c.u64()) else {
            return (out, Some((at, 0, 0)));
        };
        let Some(body) = usize::try_from(len).ok().and_then(|n| c.bytes(n)) else {
            return (out, Some((at, opcode, len)));
        };
        out.push((at, opcode, body));
    }
}
