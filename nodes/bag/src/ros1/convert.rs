//! ROS 1 serialization to CDR (little endian, with the 4-byte encapsulation header), driven by
//! a compiled [`Schema`].
//!
//! ROS 1 packs every value without padding: numbers little endian, strings as `u32` length
//! then bytes (no NUL), variable arrays as `u32` count then elements, time and duration as
//! two 32-bit fields. CDR aligns each primitive to its size (time and duration: 4), counted
//! from the first byte after the encapsulation header, and counts a string's NUL terminator
//! in its length. Both are little endian, so runs of fixed-size primitives are copied whole.
//!
//! Never panics and never allocates by a length read from the data: every run is checked
//! against the remaining input before it is copied, and the output may not exceed four times
//! the input plus 4 KiB (more than any real message needs; only arrays of empty types could
//! grow past it).

use swan_msgs::CDR_LE_HEADER;

use super::msgdef::{Count, Elem, Prim, Schema};

/// Where and why a conversion failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct ConvertError {
    /// Field path, e.g. `poses[3].position.x`.
    pub path: String,
    pub reason: String,
}

impl std::fmt::Display for ConvertError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.path.is_empty() {
            f.write_str(&self.reason)
        } else {
            write!(f, "{}: {}", self.path, self.reason)
        }
    }
}

fn fail<T>(reason: String) -> Result<T, ConvertError> {
    Err(ConvertError {
        path: String::new(),
        reason,
    })
}

/// Prefixes the field path of an error from inside `name` (element `index` of an array).
fn within(mut e: ConvertError, name: &str, index: Option<usize>) -> ConvertError {
    let mut p = name.to_owned();
    if let Some(i) = index {
        p.push_str(&format!("[{i}]"));
    }
    if !e.path.is_empty() {
        if !e.path.starts_with('[') {
            p.push('.');
        }
        p.push_str(&e.path);
    }
    e.path = p;
    e
}

struct Converter<'a, 'o> {
    schema: &'a Schema,
    src: &'a [u8],
    pos: usize,
    out: &'o mut Vec<u8>,
    /// Offset in `out` of the first byte after the encapsulation header.
    base: usize,
    /// Length `out` may not exceed.
    limit: usize,
}

impl<'a> Converter<'a, '_> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], ConvertError> {
        let src = self.src;
        match self
            .pos
            .checked_add(n)
            .and_then(|end| src.get(self.pos..end))
        {
            Some(s) => {
                self.pos += n;
                Ok(s)
            }
            None => fail(format!(
                "ROS 1 data ends at byte {}, {n} more needed",
                self.src.len()
            )),
        }
    }

    fn u32(&mut self) -> Result<u32, ConvertError> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// Pads to `align` and checks that `n` more bytes fit the output limit.
    fn prepare(&mut self, align: usize, n: usize) -> Result<(), ConvertError> {
        let rel = self.out.len() - self.base;
        let pad = (align - rel % align) % align;
        if self.out.len().saturating_add(pad).saturating_add(n) > self.limit {
            return fail(format!(
                "converted message would exceed {} bytes (input {} bytes)",
                self.limit - self.base + 4,
                self.src.len()
            ));
        }
        self.out.resize(self.out.len() + pad, 0);
        Ok(())
    }

    fn message(&mut self, index: usize) -> Result<(), ConvertError> {
        let schema = self.schema;
        let ty = &schema.types[index];
        if ty.is_empty() {
            self.prepare(1, 1)?;
            self.out.push(0);
        }
        for f in &ty.fields {
            let r = if f.dropped {
                match f.elem {
                    Elem::Prim(p) if f.count == Count::One && p.size() > 0 => {
                        self.take(p.size()).map(|_| ())
                    }
                    _ => fail("only a fixed-size scalar can be dropped".into()),
                }
            } else {
                match f.count {
                    Count::One => self.elements(f.elem, 1),
                    Count::Fixed(n) => self.elements(f.elem, n),
                    Count::Seq => self.u32().and_then(|n| {
                        self.prepare(4, 4)?;
                        self.out.extend_from_slice(&n.to_le_bytes());
                        self.elements(f.elem, n as usize)
                    }),
                }
            };
            r.map_err(|e| within(e, &f.name, None))?;
        }
        Ok(())
    }

    fn elements(&mut self, elem: Elem, n: usize) -> Result<(), ConvertError> {
        match elem {
            Elem::Prim(Prim::String) => {
                for i in 0..n {
                    let r = self.u32().and_then(|len| {
                        let s = self.take(len as usize)?;
                        let counted = len.checked_add(1).ok_or_else(|| ConvertError {
                            path: String::new(),
                            reason: "string too long for CDR".into(),
                        })?;
                        self.prepare(4, 4 + s.len() + 1)?;
                        self.out.extend_from_slice(&counted.to_le_bytes());
                        self.out.extend_from_slice(s);
                        self.out.push(0);
                        Ok(())
                    });
                    r.map_err(|e| ConvertError {
                        path: if n == 1 { e.path } else { format!("[{i}]") },
                        reason: e.reason,
                    })?;
                }
                Ok(())
            }
            Elem::Prim(p) => {
                let Some(total) = n.checked_mul(p.size()) else {
                    return fail(format!("{n} elements of {} bytes", p.size()));
                };
                let bytes = self.take(total)?;
                if n > 0 {
                    self.prepare(p.align(), total)?;
                    self.out.extend_from_slice(bytes);
                }
                Ok(())
            }
            Elem::Msg(index) => {
                for i in 0..n {
                    self.message(index)
                        .map_err(|e| if n == 1 { e } else { within(e, "", Some(i)) })?;
                }
                Ok(())
            }
        }
    }
}

/// Appends the CDR form (encapsulation header included) of the ROS 1 message `src` to `out`.
/// On error `out` may hold a partial message: the caller truncates it.
pub(crate) fn to_cdr(schema: &Schema, src: &[u8], out: &mut Vec<u8>) -> Result<(), ConvertError> {
    out.extend_from_slice(&CDR_LE_HEADER);
    let base = out.len();
    let limit = base
        .saturating_add(src.len().saturating_mul(4))
        .saturating_add(4096);
    let mut c = Converter {
        schema,
        src,
        pos: 0,
        out,
        base,
        limit,
    };
    c.message(0)?;
    let left = src.len() - c.pos;
    if left > 0 {
        return fail(format!(
            "{left} byte(s) left after the message: the definition does not match the data"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::msgdef::parse;
    use super::*;

    fn convert(ty: &str, def: &str, src: &[u8]) -> Result<Vec<u8>, String> {
        let s = parse(ty, def).expect("definition");
        let mut out = Vec::new();
        to_cdr(&s, src, &mut out).map_err(|e| e.to_string())?;
        Ok(out)
    }

    #[test]
    fn aligns_primitives_after_the_header() {
        let mut src = vec![7u8];
        src.extend_from_slice(&1.5f64.to_le_bytes());
        src.extend_from_slice(&3u16.to_le_bytes());
        src.extend_from_slice(&2u32.to_le_bytes());
        src.extend_from_slice(b"hi");
        let out = convert("p/T", "uint8 a\nfloat64 b\nuint16 c\nstring s\n", &src).expect("ok");
        let mut want = CDR_LE_HEADER.to_vec();
        want.push(7);
        want.extend_from_slice(&[0; 7]);
        want.extend_from_slice(&1.5f64.to_le_bytes());
        want.extend_from_slice(&3u16.to_le_bytes());
        want.extend_from_slice(&[0; 2]);
        want.extend_from_slice(&3u32.to_le_bytes());
        want.extend_from_slice(b"hi\0");
        assert_eq!(out, want);
    }

    #[test]
    fn arrays_of_nested_types() {
        let def = "Inner[] xs\nuint8[2] tail\n===\nMSG: p/Inner\nuint8 k\nfloat32[] v\n";
        let mut src = 2u32.to_le_bytes().to_vec();
        for k in 0..2u8 {
            src.push(k);
            src.extend_from_slice(&1u32.to_le_bytes());
            src.extend_from_slice(&f32::from(k).to_le_bytes());
        }
        src.extend_from_slice(&[9, 9]);
        let out = convert("p/T", def, &src).expect("ok");
        let mut want = CDR_LE_HEADER.to_vec();
        want.extend_from_slice(&2u32.to_le_bytes());
        // k=0 at 4, pad to 8, count, value; k=1 at 16, pad, count, value; tail at 28.
        want.extend_from_slice(&[0, 0, 0, 0]);
        want.extend_from_slice(&1u32.to_le_bytes());
        want.extend_from_slice(&0f32.to_le_bytes());
        want.extend_from_slice(&[1, 0, 0, 0]);
        want.extend_from_slice(&1u32.to_le_bytes());
        want.extend_from_slice(&1f32.to_le_bytes());
        want.extend_from_slice(&[9, 9]);
        assert_eq!(out, want);
    }

    #[test]
    fn short_and_long_data_are_errors_with_the_field() {
        let def = "Inner[] xs\n===\nMSG: p/Inner\nfloat64 v\n";
        let mut src = 3u32.to_le_bytes().to_vec();
        src.extend_from_slice(&[0; 16]);
        let e = convert("p/T", def, &src).expect_err("short");
        assert!(e.starts_with("xs[2].v: ROS 1 data ends"), "{e}");
        src.extend_from_slice(&[0; 9]);
        let e = convert("p/T", def, &src).expect_err("long");
        assert!(e.contains("1 byte(s) left"), "{e}");
        // A forged count cannot allocate: it runs out of input first.
        let e = convert("p/T", "float64[] v\n", &u32::MAX.to_le_bytes()).expect_err("count");
        assert!(e.starts_with("v: ROS 1 data ends"), "{e}");
    }

    #[test]
    fn arrays_of_empty_types_are_bounded() {
        let def = "E[] xs\n===\nMSG: p/E\n";
        let e = convert("p/T", def, &u32::MAX.to_le_bytes()).expect_err("bounded");
        assert!(e.contains("would exceed"), "{e}");
        let out = convert("p/T", def, &2u32.to_le_bytes()).expect("two empties");
        assert_eq!(&out[4..], &[2, 0, 0, 0, 0, 0]);
    }
}
