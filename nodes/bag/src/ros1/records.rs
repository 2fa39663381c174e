//! Bounds-checked parsing of ROS 1 bag records (format 2.0). A record is
//! `header_len: u32, header, data_len: u32, data`; the header is a run of fields, each
//! `field_len: u32` then `name=value` bytes. Every read returns an error or `None` past the end
//! instead of panicking: the input is whatever was on the disk.

/// The first bytes of a ROS 1 bag, format 2.0.
pub(crate) const MAGIC: &[u8; 13] = b"#ROSBAG V2.0\n";

pub(crate) mod op {
    pub const MESSAGE: u8 = 0x02;
    pub const BAG_HEADER: u8 = 0x03;
    pub const INDEX: u8 = 0x04;
    pub const CHUNK: u8 = 0x05;
    pub const CHUNK_INFO: u8 = 0x06;
    pub const CONNECTION: u8 = 0x07;
}

/// Largest record header the reader accepts. Headers hold a handful of short fields (op,
/// connection id, time, topic, compression, ...); anything larger is damage, not a header.
pub(crate) const MAX_HEADER: u32 = 1 << 20;

fn u32_at(buf: &[u8], at: usize) -> Option<u32> {
    let end = at.checked_add(4)?;
    Some(u32::from_le_bytes(buf.get(at..end)?.try_into().ok()?))
}

/// The fields of a record header, in file order.
#[derive(Debug, Clone, Default)]
pub(crate) struct Fields<'a> {
    items: Vec<(&'a [u8], &'a [u8])>,
}

impl<'a> Fields<'a> {
    /// Parses a whole header; the error says what does not fit.
    pub fn parse(buf: &'a [u8]) -> Result<Self, String> {
        let mut items = Vec::new();
        let mut at = 0usize;
        while at < buf.len() {
            let len = u32_at(buf, at).ok_or("header field length cut off")? as usize;
            let start = at + 4;
            let field = start
                .checked_add(len)
                .and_then(|end| buf.get(start..end))
                .ok_or_else(|| {
                    format!(
                        "header field of {len} bytes at {at} runs past the header ({} bytes)",
                        buf.len()
                    )
                })?;
            let eq = field
                .iter()
                .position(|&b| b == b'=')
                .ok_or("header field without '='")?;
            items.push((&field[..eq], &field[eq + 1..]));
            at = start + len;
        }
        Ok(Self { items })
    }

    pub fn get(&self, name: &str) -> Option<&'a [u8]> {
        self.items
            .iter()
            .find(|(n, _)| *n == name.as_bytes())
            .map(|(_, v)| *v)
    }

    pub fn op(&self) -> Option<u8> {
        match self.get("op")? {
            [b] => Some(*b),
            _ => None,
        }
    }

    pub fn u32(&self, name: &str) -> Option<u32> {
        Some(u32::from_le_bytes(self.get(name)?.try_into().ok()?))
    }

    pub fn u64(&self, name: &str) -> Option<u64> {
        Some(u64::from_le_bytes(self.get(name)?.try_into().ok()?))
    }

    /// A ROS time field (`secs: u32, nsecs: u32`) as nanoseconds since the epoch.
    pub fn time(&self, name: &str) -> Option<u64> {
        let v = self.get(name)?;
        let secs = u32_at(v, 0)?;
        let nsecs = u32_at(v, 4)?;
        (v.len() == 8).then(|| time_ns(secs, nsecs))
    }

    pub fn str(&self, name: &str) -> Option<&'a str> {
        std::str::from_utf8(self.get(name)?).ok()
    }
}

/// `secs.nsecs` as nanoseconds (saturating on a damaged `nsecs`).
pub(crate) fn time_ns(secs: u32, nsecs: u32) -> u64 {
    u64::from(secs) * 1_000_000_000 + u64::from(nsecs)
}

/// Why the records of a buffer stop before its end.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Damage {
    /// A length runs past the end: `declared` bytes wanted, `available` there.
    Truncated { declared: u64, available: u64 },
    /// Bytes that are not a record (implausible header length, unparseable header).
    Malformed(String),
}

/// One record of an in-memory buffer (a chunk's content).
#[derive(Debug, Clone)]
pub(crate) struct Record<'a> {
    /// Offset of the record in the buffer.
    pub at: usize,
    pub fields: Fields<'a>,
    pub op: u8,
    /// Offset of the data in the buffer.
    pub data_at: usize,
    pub data: &'a [u8],
}

/// Splits a buffer of whole records. Stops at the first record that does not fit or does
/// not parse, and returns where and why.
pub(crate) fn records(buf: &[u8]) -> (Vec<Record<'_>>, Option<(usize, Damage)>) {
    let mut out = Vec::new();
    let mut at = 0usize;
    while at < buf.len() {
        match record_at(buf, at) {
            Ok(r) => {
                at = r.data_at + r.data.len();
                out.push(r);
            }
            Err(d) => return (out, Some((at, d))),
        }
    }
    (out, None)
}

fn record_at(buf: &[u8], at: usize) -> Result<Record<'_>, Damage> {
    let left = (buf.len() - at) as u64;
    let truncated = |declared: u64, available: u64| Damage::Truncated {
        declared,
        available,
    };
    let hl = u32_at(buf, at).ok_or(truncated(4, left))?;
    if hl > MAX_HEADER {
        return Err(Damage::Malformed(format!("header length {hl}")));
    }
    let h_at = at + 4;
    let h_end = h_at + hl as usize;
    let header = buf
        .get(h_at..h_end)
        .ok_or(truncated(u64::from(hl), left.saturating_sub(4)))?;
    let fields = Fields::parse(header).map_err(Damage::Malformed)?;
    let op = fields
        .op()
        .ok_or_else(|| Damage::Malformed("header has no op field".into()))?;
    let dl = u32_at(buf, h_end).ok_or(truncated(u64::from(hl) + 8, left))?;
    let data_at = h_end + 4;
    let data = data_at
        .checked_add(dl as usize)
        .and_then(|end| buf.get(data_at..end))
        .ok_or(truncated(
            u64::from(dl),
            (buf.len().saturating_sub(data_at)) as u64,
        ))?;
    Ok(Record {
        at,
        fields,
        op,
        data_at,
        data,
    })
}

/// Largest header a resynchronising scan accepts: chunk, message and connection headers
/// are a few dozen bytes (a connection's holds its topic name).
pub(crate) const RESYNC_MAX_HEADER: usize = 4096;

/// Whether a message, chunk or connection record plausibly starts at `at` of `buf`: a
/// header length within bounds, followed by at most 16 fields, each with a short name and
/// `=`, that fill the header exactly and include the fields its op needs. Returns the
/// header's length. Costs at most a few hundred byte comparisons, whatever the input.
pub(crate) fn plausible(buf: &[u8], at: usize) -> Option<usize> {
    const MAX_FIELDS: usize = 16;
    const MAX_NAME: usize = 32;
    let hl = u32_at(buf, at)? as usize;
    if !(8..=RESYNC_MAX_HEADER).contains(&hl) {
        return None;
    }
    let header = buf.get(at + 4..at + 4 + hl)?;
    let mut pos = 0;
    let mut fields = 0;
    while pos < hl {
        let len = u32_at(header, pos)? as usize;
        let field = header.get(pos + 4..(pos + 4).checked_add(len)?)?;
        if !field.iter().take(MAX_NAME).any(|&b| b == b'=') {
            return None;
        }
        fields += 1;
        if fields > MAX_FIELDS {
            return None;
        }
        pos += 4 + len;
    }
    let f = Fields::parse(header).ok()?;
    let ok = match f.op()? {
        op::MESSAGE => f.u32("conn").is_some() && f.time("time").is_some(),
        op::CHUNK => f.str("compression").is_some() && f.u32("size").is_some(),
        op::CONNECTION => f.u32("conn").is_some() && f.get("topic").is_some(),
        _ => false,
    };
    ok.then_some(hl)
}

/// The content of a connection record's data: itself a header of fields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ConnectionInfo {
    pub type_name: String,
    pub definition: String,
    pub latching: bool,
}

impl ConnectionInfo {
    pub fn parse(data: &[u8]) -> Result<Self, String> {
        let f = Fields::parse(data)?;
        let text = |name: &str| {
            f.get(name)
                .map(|v| String::from_utf8_lossy(v).into_owned())
                .unwrap_or_default()
        };
        let type_name = text("type");
        if type_name.is_empty() {
            return Err("connection has no message type".into());
        }
        Ok(Self {
            type_name,
            definition: text("message_definition"),
            latching: f.get("latching") == Some(b"1"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field(out: &mut Vec<u8>, name: &str, value: &[u8]) {
        out.extend_from_slice(&((name.len() + 1 + value.len()) as u32).to_le_bytes());
        out.extend_from_slice(name.as_bytes());
        out.push(b'=');
        out.extend_from_slice(value);
    }

    fn record(out: &mut Vec<u8>, header: &[u8], data: &[u8]) {
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(header);
        out.extend_from_slice(&(data.len() as u32).to_le_bytes());
        out.extend_from_slice(data);
    }

    #[test]
    fn splits_records_and_stops_at_a_cut() {
        let mut h = Vec::new();
        field(&mut h, "op", &[op::MESSAGE]);
        field(&mut h, "conn", &3u32.to_le_bytes());
        field(&mut h, "time", &[1, 0, 0, 0, 2, 0, 0, 0]);
        let mut buf = Vec::new();
        record(&mut buf, &h, b"abc");
        record(&mut buf, &h, b"defg");
        let (rs, bad) = records(&buf);
        assert!(bad.is_none());
        assert_eq!(rs.len(), 2);
        assert_eq!(rs[1].data, b"defg");
        assert_eq!(rs[0].fields.u32("conn"), Some(3));
        assert_eq!(rs[0].fields.time("time"), Some(1_000_000_002));
        let len1 = 4 + h.len() + 4 + 3;
        for cut in 0..buf.len() {
            let (rs, bad) = records(&buf[..cut]);
            assert_eq!(rs.len(), usize::from(cut >= len1), "cut {cut}");
            assert_eq!(bad.is_some(), cut != 0 && cut != len1, "cut {cut}");
        }
    }

    #[test]
    fn bad_fields_are_errors() {
        assert!(Fields::parse(&[5, 0, 0, 0, b'a']).is_err());
        assert!(Fields::parse(&[1, 0, 0, 0, b'a']).is_err());
        assert!(Fields::parse(&[0xff, 0xff, 0xff, 0xff]).is_err());
        let f = Fields::parse(&[3, 0, 0, 0, b'a', b'=', b'b']).expect("one field");
        assert_eq!(f.get("a"), Some(&b"b"[..]));
        assert_eq!(f.op(), None);
    }
}
