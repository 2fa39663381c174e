//! Differential check of swan-msgs' decoder against cdr-encoding's deserializer (the one
//! ros2-client decodes with): on arbitrary bytes, for every message type, both must accept
//! or both reject, and what both accept must be the same message (compared by Debug form).

#![no_main]

use byteorder::{BigEndian, LittleEndian};
use libfuzzer_sys::fuzz_target;
use swan_msgs::{MAX_TRAILING_PADDING, RosMessage, decode};

/// cdr-encoding with the same header and trailing-bytes policy as `swan_msgs::decode`.
fn reference<M: RosMessage>(data: &[u8]) -> Option<M> {
    let (header, body) = data.split_first_chunk::<4>()?;
    let (msg, used) = match [header[0], header[1]] {
        [0, 1] => cdr_encoding::from_bytes::<M, LittleEndian>(body).ok()?,
        [0, 0] => cdr_encoding::from_bytes::<M, BigEndian>(body).ok()?,
        _ => return None,
    };
    (body.len() - used <= MAX_TRAILING_PADDING).then_some(msg)
}

fn check<M: RosMessage>(data: &[u8]) {
    let ours = decode::<M>(data).ok().map(|m| format!("{m:?}"));
    let theirs = reference::<M>(data).map(|m| format!("{m:?}"));
    assert_eq!(ours, theirs, "{}: decoders disagree", M::type_name());
}

macro_rules! check_all {
    ($($ty:ty),* $(,)?) => {
        fn check_all(data: &[u8]) {
            $(check::<$ty>(data);)*
        }
    };
}
swan_msgs::for_all_messages!(check_all);

fuzz_target!(|data: &[u8]| {
    check_all(data);
});
