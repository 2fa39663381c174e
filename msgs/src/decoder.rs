//! The CDR deserializer behind [`crate::decode`]: plain CDR as cdr-encoding writes it, read
//! with the same rules (the fuzz target `decode_differential` checks both agree on arbitrary
//! input), but faster on the hot path and with exact error offsets:
//! - primitives are read with one bounds check and a fixed-size load, no `io::Read`;
//! - sequences tell serde their length, capped by what the remaining input could hold
//!   (every element takes at least one byte), so `Vec`s are allocated once, and a forged
//!   count cannot make serde reserve more than the input's size in elements.
//!
//! Only what ROS messages use is supported: numbers, bool, strings, byte runs, sequences,
//! fixed arrays (tuples) and structs. Options, maps, enums and chars are not ROS 2 types and
//! are rejected as `Unsupported`.

use std::marker::PhantomData;

use byteorder::ByteOrder;
use serde::de::{self, DeserializeSeed, SeqAccess, Visitor};

/// A decoding failure; offsets count from the first byte after the encapsulation header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum DeError {
    /// The read that starts at `offset` runs past the end.
    Eof {
        offset: usize,
    },
    BadBool {
        value: u8,
        offset: usize,
    },
    BadUtf8 {
        valid_up_to: usize,
        offset: usize,
    },
    Unsupported {
        what: &'static str,
        offset: usize,
    },
    Custom(String),
}

impl std::fmt::Display for DeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DeError::Eof { offset } => write!(f, "input ends inside the value at {offset}"),
            DeError::BadBool { value, offset } => write!(f, "bool {value} at {offset}"),
            DeError::BadUtf8 {
                valid_up_to,
                offset,
            } => write!(f, "string at {offset} not UTF-8 after {valid_up_to} bytes"),
            DeError::Unsupported { what, offset } => {
                write!(f, "{what} is not a ROS 2 type (at {offset})")
            }
            DeError::Custom(message) => f.write_str(message),
        }
    }
}

impl std::error::Error for DeError {}

impl de::Error for DeError {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        DeError::Custom(msg.to_string())
    }
}

pub(crate) struct Reader<'de, BO> {
    input: &'de [u8],
    pos: usize,
    order: PhantomData<BO>,
}

impl<'de, BO: ByteOrder> Reader<'de, BO> {
    pub(crate) fn new(input: &'de [u8]) -> Self {
        Self {
            input,
            pos: 0,
            order: PhantomData,
        }
    }

    /// Bytes consumed so far.
    pub(crate) fn position(&self) -> usize {
        self.pos
    }

    fn take(&mut self, count: usize) -> Result<&'de [u8], DeError> {
        let end = self
            .pos
            .checked_add(count)
            .filter(|&end| end <= self.input.len())
            .ok_or(DeError::Eof { offset: self.pos })?;
        let bytes = &self.input[self.pos..end];
        self.pos = end;
        Ok(bytes)
    }

    fn take_array<const N: usize>(&mut self) -> Result<[u8; N], DeError> {
        // CDR aligns each primitive to its own size (a power of two), counted from the body's
        // start. `pos <= input.len() <= isize::MAX`, so rounding up cannot overflow.
        let start = (self.pos + (N - 1)) & !(N - 1);
        match self.input.get(start..).and_then(<[u8]>::first_chunk::<N>) {
            Some(bytes) => {
                self.pos = start + N;
                Ok(*bytes)
            }
            None => Err(DeError::Eof { offset: self.pos }),
        }
    }

    fn read_u32(&mut self) -> Result<u32, DeError> {
        Ok(BO::read_u32(&self.take_array::<4>()?))
    }

    fn read_length_prefixed(&mut self) -> Result<&'de [u8], DeError> {
        let len = self.read_u32()? as usize;
        self.take(len)
    }

    fn unsupported(&self, what: &'static str) -> DeError {
        DeError::Unsupported {
            what,
            offset: self.pos,
        }
    }
}

macro_rules! multibyte {
    ($deserialize:ident, $visit:ident, $read:ident, $n:literal) => {
        fn $deserialize<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
            let bytes = self.take_array::<$n>()?;
            visitor.$visit(BO::$read(&bytes))
        }
    };
}

macro_rules! unsupported {
    ($($method:ident: $what:literal),* $(,)?) => {
        $(
            fn $method<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, DeError> {
                Err(self.unsupported($what))
            }
        )*
    };
}

impl<'de, BO: ByteOrder> de::Deserializer<'de> for &mut Reader<'de, BO> {
    type Error = DeError;

    multibyte!(deserialize_i16, visit_i16, read_i16, 2);
    multibyte!(deserialize_u16, visit_u16, read_u16, 2);
    multibyte!(deserialize_i32, visit_i32, read_i32, 4);
    multibyte!(deserialize_u32, visit_u32, read_u32, 4);
    multibyte!(deserialize_i64, visit_i64, read_i64, 8);
    multibyte!(deserialize_u64, visit_u64, read_u64, 8);
    multibyte!(deserialize_f32, visit_f32, read_f32, 4);
    multibyte!(deserialize_f64, visit_f64, read_f64, 8);

    unsupported! {
        deserialize_any: "a self-described value",
        deserialize_ignored_any: "an ignored value",
        deserialize_char: "char",
        deserialize_option: "an optional value",
        deserialize_unit: "unit",
        deserialize_map: "a map",
        deserialize_identifier: "an identifier",
    }

    fn deserialize_bool<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        let offset = self.pos;
        match self.take(1)?[0] {
            0 => visitor.visit_bool(false),
            1 => visitor.visit_bool(true),
            value => Err(DeError::BadBool { value, offset }),
        }
    }

    fn deserialize_i8<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_i8(i8::from_le_bytes([self.take(1)?[0]]))
    }

    fn deserialize_u8<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_u8(self.take(1)?[0])
    }

    fn deserialize_str<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        let bytes = self.read_length_prefixed()?;
        // The count includes the NUL terminator; like cdr-encoding, drop the last byte
        // without checking it, and accept a count of 0 (IntercomDDS sends that for "").
        let text = bytes.split_last().map_or(bytes, |(_, text)| text);
        match std::str::from_utf8(text) {
            Ok(text) => visitor.visit_borrowed_str(text),
            Err(e) => Err(DeError::BadUtf8 {
                valid_up_to: e.valid_up_to(),
                offset: self.pos,
            }),
        }
    }

    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_str(visitor)
    }

    fn deserialize_bytes<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_borrowed_bytes(self.read_length_prefixed()?)
    }

    fn deserialize_byte_buf<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        self.deserialize_bytes(visitor)
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        visitor.visit_unit()
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        let count = self.read_u32()? as usize;
        // Each element takes at least one byte, so more than the remaining bytes cannot be
        // there: the hint, and so serde's reservation, never exceeds the input's size.
        let hint = count.min(self.input.len() - self.pos);
        visitor.visit_seq(Elements {
            reader: self,
            left: count,
            hint,
        })
    }

    fn deserialize_tuple<V: Visitor<'de>>(
        self,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        let hint = len.min(self.input.len() - self.pos);
        visitor.visit_seq(Elements {
            reader: self,
            left: len,
            hint,
        })
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, DeError> {
        self.deserialize_tuple(len, visitor)
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, DeError> {
        self.deserialize_tuple(fields.len(), visitor)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        _visitor: V,
    ) -> Result<V::Value, DeError> {
        Err(self.unsupported("an enum"))
    }

    fn is_human_readable(&self) -> bool {
        false
    }
}

struct Elements<'a, 'de, BO> {
    reader: &'a mut Reader<'de, BO>,
    left: usize,
    hint: usize,
}

impl<'de, BO: ByteOrder> SeqAccess<'de> for Elements<'_, 'de, BO> {
    type Error = DeError;

    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, DeError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        seed.deserialize(&mut *self.reader).map(Some)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.hint)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use byteorder::{BigEndian, LittleEndian};
    use serde::Deserialize;

    #[test]
    fn primitives_align_to_their_size_from_the_body_start() {
        // u8 at 0, padding to 2, u16 at 2, padding to 8, f64 at 8.
        let bytes = [
            7, 0xee, 0x34, 0x12, 0xee, 0xee, 0xee, 0xee, 0, 0, 0, 0, 0, 0, 0xf0, 0x3f,
        ];
        let mut reader = Reader::<LittleEndian>::new(&bytes);
        let value = <(u8, u16, f64)>::deserialize(&mut reader).expect("aligned input");
        assert_eq!(value, (7, 0x1234, 1.0));
        assert_eq!(reader.position(), 16);
    }

    #[test]
    fn big_endian_numbers() {
        let bytes = [0x12, 0x34, 0x56, 0x78];
        let mut reader = Reader::<BigEndian>::new(&bytes);
        assert_eq!(u32::deserialize(&mut reader), Ok(0x1234_5678));
    }

    #[test]
    fn sequence_hint_never_exceeds_the_remaining_bytes() {
        struct Hint;
        impl<'de> Visitor<'de> for Hint {
            type Value = Option<usize>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a sequence")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Option<usize>, A::Error> {
                Ok(seq.size_hint())
            }
        }
        let bytes = [0xff, 0xff, 0xff, 0xff, 1, 2, 3];
        let mut reader = Reader::<LittleEndian>::new(&bytes);
        let hint = de::Deserializer::deserialize_seq(&mut reader, Hint).expect("count reads");
        assert_eq!(hint, Some(3));
    }

    #[test]
    fn non_ros_types_are_rejected_not_guessed() {
        let bytes = [1, 0, 0, 0, 5, 0, 0, 0];
        let mut reader = Reader::<LittleEndian>::new(&bytes);
        assert!(matches!(
            Option::<u32>::deserialize(&mut reader),
            Err(DeError::Unsupported { offset: 0, .. })
        ));
    }

    #[test]
    fn a_length_past_the_end_is_eof_at_the_value() {
        let bytes = [9, 0, 0, 0, b'a'];
        let mut reader = Reader::<LittleEndian>::new(&bytes);
        assert_eq!(
            String::deserialize(&mut reader),
            Err(DeError::Eof { offset: 4 })
        );
    }
}
