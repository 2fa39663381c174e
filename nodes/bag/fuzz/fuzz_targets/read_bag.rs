//! Feeds arbitrary bytes to the bag reader as a bare `.mcap` file: open, info, read and decode
//! every message. Any panic, abort or memory blow-up is a bug.
#![no_main]

use libfuzzer_sys::fuzz_target;
use swan_bag::{BagReader, Filter, ReadOptions};
use swan_msgs::sensor_msgs::LaserScan;

fuzz_target!(|data: &[u8]| {
    // The reader works on files (it seeks and reads ranges), so each input goes to one.
    let dir = std::env::temp_dir().join(format!("swan-bag-fuzz-{}", std::process::id()));
    if std::fs::create_dir_all(&dir).is_err() {
        return;
    }
    let path = dir.join("input.mcap");
    if std::fs::write(&path, data).is_err() {
        return;
    }
    // A small record limit keeps libFuzzer's memory limit for real leaks and blow-ups.
    let options = ReadOptions {
        max_record_bytes: 16 << 20,
        ..ReadOptions::default()
    };
    if let Ok(mut reader) = BagReader::open_with(&path, options) {
        let _ = reader.info().to_string();
        let mut messages = reader.messages(&Filter::all());
        for m in messages.by_ref() {
            let _ = m.decode::<LaserScan>();
        }
        let _ = messages.report().to_string();
    }
});
