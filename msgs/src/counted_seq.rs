//! Deserialize a CDR sequence into a `Vec` reserved from its declared count. cdr-encoding
//! gives serde no size hint, so a plain `Vec` grows by doubling (ten reallocations and copies
//! for a 1080-beam scan); this reads the u32 count itself, through `deserialize_tuple` (which
//! in CDR reads no prefix), and reserves up to [`MAX_RESERVE`] elements from it. The cap keeps
//! a forged count from allocating more than the input could hold: past it the Vec grows only
//! as elements actually decode. Encoding is serde's own `Vec` (count, then elements).
//!
//! Human-readable formats get plain `Vec` deserialization.

use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

/// Most elements reserved up front from a declared count.
pub const MAX_RESERVE: usize = 4096;

pub fn serialize<S: Serializer, T: Serialize>(
    values: &[T],
    serializer: S,
) -> Result<S::Ok, S::Error> {
    serializer.collect_seq(values)
}

pub fn deserialize<'de, D, T>(deserializer: D) -> Result<Vec<T>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    struct CountedVisitor<T>(PhantomData<T>);

    impl<'de, T: Deserialize<'de>> Visitor<'de> for CountedVisitor<T> {
        type Value = Vec<T>;

        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a u32 count followed by that many elements")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
            let count: u32 = seq
                .next_element()?
                .ok_or_else(|| de::Error::invalid_length(0, &self))?;
            let count = count as usize;
            let mut out = Vec::with_capacity(count.min(MAX_RESERVE));
            for index in 0..count {
                let element = seq
                    .next_element()?
                    .ok_or_else(|| de::Error::invalid_length(index, &self))?;
                out.push(element);
            }
            Ok(out)
        }
    }

    if deserializer.is_human_readable() {
        Vec::deserialize(deserializer)
    } else {
        // The tuple is never read to its length: the visitor stops after `count` elements.
        deserializer.deserialize_tuple(usize::MAX, CountedVisitor(PhantomData))
    }
}
