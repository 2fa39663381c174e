//! Serde for `uint8[]` / `int8[]` sequences (grid cells, image and mesh bytes) as one run of
//! bytes: CDR's `sequence<octet>` is a u32 count then the raw bytes, which is exactly what
//! cdr-encoding's `serialize_bytes`/`deserialize_byte_buf` write and read, in one copy
//! instead of a call per element (a 200x200 costmap is 40 000 of them). The decoder checks
//! the count against the remaining input before copying.
//!
//! Human-readable formats (JSON, YAML) get a plain sequence of numbers, signed for `int8[]`.

use std::fmt;

use serde::de::{Deserializer, SeqAccess, Visitor};
use serde::ser::Serializer;
use serde::{Deserialize, Serialize};

/// An element type whose CDR form is one octet.
pub trait Octet: Copy + Serialize + for<'de> Deserialize<'de> {
    fn from_octet(octet: u8) -> Self;
    /// The values as bytes if no conversion is needed, else `None`.
    fn as_octets(values: &[Self]) -> Option<&[u8]>;
    fn to_octets(values: &[Self]) -> Vec<u8>;
    fn from_octets(octets: Vec<u8>) -> Vec<Self>;
}

impl Octet for u8 {
    fn from_octet(octet: u8) -> Self {
        octet
    }
    fn as_octets(values: &[u8]) -> Option<&[u8]> {
        Some(values)
    }
    fn to_octets(values: &[u8]) -> Vec<u8> {
        values.to_vec()
    }
    fn from_octets(octets: Vec<u8>) -> Vec<u8> {
        octets
    }
}

impl Octet for i8 {
    fn from_octet(octet: u8) -> Self {
        i8::from_le_bytes([octet])
    }
    fn as_octets(_: &[i8]) -> Option<&[u8]> {
        None
    }
    fn to_octets(values: &[i8]) -> Vec<u8> {
        values.iter().map(|v| v.to_le_bytes()[0]).collect()
    }
    fn from_octets(octets: Vec<u8>) -> Vec<i8> {
        octets.into_iter().map(|o| i8::from_le_bytes([o])).collect()
    }
}

pub fn serialize<S: Serializer, T: Octet>(values: &[T], serializer: S) -> Result<S::Ok, S::Error> {
    if serializer.is_human_readable() {
        return serializer.collect_seq(values);
    }
    // u8 needs no conversion; i8 costs one vectorisable copy, still far below per-element calls.
    let converted: Vec<u8>;
    let bytes: &[u8] = match T::as_octets(values) {
        Some(bytes) => bytes,
        None => {
            converted = T::to_octets(values);
            &converted
        }
    };
    serializer.serialize_bytes(bytes)
}

pub fn deserialize<'de, D: Deserializer<'de>, T: Octet>(
    deserializer: D,
) -> Result<Vec<T>, D::Error> {
    struct OctetVisitor<T>(std::marker::PhantomData<T>);

    impl<'de, T: Octet> Visitor<'de> for OctetVisitor<T> {
        type Value = Vec<T>;

        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a sequence of octets")
        }

        fn visit_bytes<E: serde::de::Error>(self, bytes: &[u8]) -> Result<Vec<T>, E> {
            Ok(bytes.iter().map(|&b| T::from_octet(b)).collect())
        }

        fn visit_byte_buf<E: serde::de::Error>(self, bytes: Vec<u8>) -> Result<Vec<T>, E> {
            Ok(T::from_octets(bytes))
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
            let mut out = Vec::new();
            while let Some(value) = seq.next_element()? {
                out.push(value);
            }
            Ok(out)
        }
    }

    if deserializer.is_human_readable() {
        deserializer.deserialize_seq(OctetVisitor(std::marker::PhantomData))
    } else {
        deserializer.deserialize_byte_buf(OctetVisitor(std::marker::PhantomData))
    }
}
