//! Feeds arbitrary bytes to the decoder of every message type. Properties checked:
//! - decoding never panics, aborts or runs out of memory (libFuzzer's -rss_limit_mb);
//! - whatever decodes re-encodes, and the re-encoding decodes to the same message
//!   (compared by Debug form, so NaN payloads must survive bit for bit).

#![no_main]

use libfuzzer_sys::fuzz_target;
use swan_msgs::{RosMessage, decode, encode};

fn check<M: RosMessage>(data: &[u8]) {
    if let Ok(msg) = decode::<M>(data) {
        let bytes = encode(&msg);
        match decode::<M>(&bytes) {
            Ok(again) => assert_eq!(
                format!("{msg:?}"),
                format!("{again:?}"),
                "{}: re-encoding changed the message",
                M::type_name()
            ),
            Err(e) => panic!("{}: re-encoded message does not decode: {e}", M::type_name()),
        }
    }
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
