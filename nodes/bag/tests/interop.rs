//! Interoperability with independent implementations: bags written here are read by Python
//! `rosbags` (AnyReader) and by `mcap` + `mcap-ros2-support`; bags written by `rosbags` are
//! read here.

mod common;

use common::*;
use serde_json::Value;
use swan_bag::{BagError, BagReader, BagWriter, Filter, QosProfile, TopicSpec, WriterOptions};
use swan_msgs::geometry_msgs::Twist;
use swan_msgs::sensor_msgs::LaserScan;

const WIDGET_DEF: &str = "string name\nint32 id\n";

/// CDR of acme_msgs/Widget{name, id}, which Swan has no type for.
fn widget_cdr(name: &str, id: i32) -> Vec<u8> {
    let mut b = vec![0, 1, 0, 0];
    b.extend_from_slice(&(name.len() as u32 + 1).to_le_bytes());
    b.extend_from_slice(name.as_bytes());
    b.push(0);
    while b.len() % 4 != 0 {
        b.push(0);
    }
    b.extend_from_slice(&id.to_le_bytes());
    b
}

fn check_python_view(list: &[Value], reader: &str, scans: usize, twists: usize, widgets: usize) {
    let on = |topic: &str| -> Vec<&Value> { list.iter().filter(|m| m["topic"] == topic).collect() };
    let s = on("/scan");
    let c = on("/cmd_vel");
    let w = on("/widget");
    assert_eq!(
        (s.len(), c.len(), w.len()),
        (scans, twists, widgets),
        "{reader}: counts"
    );
    for (i, m) in s.iter().enumerate() {
        assert_eq!(m["type"], "sensor_msgs/msg/LaserScan", "{reader}");
        assert_eq!(
            m["log_time"].as_i64(),
            Some(scan_time(i).nanos),
            "{reader}: scan {i} time"
        );
        let want = scan(i, 16);
        let ranges: Vec<f32> = m["msg"]["ranges"]
            .as_array()
            .expect("ranges")
            .iter()
            .map(|v| v.as_f64().expect("float") as f32)
            .collect();
        assert_eq!(ranges, want.ranges, "{reader}: scan {i} ranges");
        assert_eq!(m["msg"]["header"]["frame_id"], "laser_front", "{reader}");
        assert_eq!(
            m["msg"]["header"]["stamp"]["nanosec"].as_u64(),
            Some(want.header.stamp.nanosec as u64),
            "{reader}"
        );
    }
    for (j, m) in c.iter().enumerate() {
        assert_eq!(
            m["msg"]["linear"]["x"].as_f64(),
            Some(j as f64 / 8.0),
            "{reader}"
        );
        assert_eq!(
            m["msg"]["angular"]["z"].as_f64(),
            Some(-(j as f64) / 16.0),
            "{reader}"
        );
    }
    for (k, m) in w.iter().enumerate() {
        assert_eq!(m["msg"]["name"], format!("w{k}").as_str(), "{reader}");
        assert_eq!(m["msg"]["id"].as_i64(), Some(k as i64), "{reader}");
    }
    let times: Vec<i64> = list
        .iter()
        .map(|m| m["log_time"].as_i64().unwrap_or(-1))
        .collect();
    let mut sorted = times.clone();
    sorted.sort_unstable();
    assert_eq!(times, sorted, "{reader}: not in log-time order");
}

fn write_swan_bag(dir: &std::path::Path, options: WriterOptions) {
    let mut w = BagWriter::create(dir, options).expect("create");
    let widget = w
        .add_topic(TopicSpec {
            name: "/widget".into(),
            type_name: "acme_msgs/msg/Widget".into(),
            definition: WIDGET_DEF.into(),
            qos: vec![QosProfile::latched()],
            type_description_hash: String::new(),
        })
        .expect("add widget");
    // In log-time order, as a recorder receives them: rosbags and mcap_ros2 read split files
    // one after the other, so only a time-ordered bag reads time-ordered there.
    let mut events: Vec<(swan_common::Time, u8, usize)> = (0..30)
        .map(|i| (scan_time(i), 0, i))
        .chain((0..20).map(|j| (twist_time(j), 1, j)))
        .chain((0..5).map(|k| (scan_time(k * 6), 2, k)))
        .collect();
    events.sort_by_key(|e| (e.0, e.1));
    for (t, kind, n) in events {
        match kind {
            0 => w.write("/scan", &[QosProfile::sensor_data()], t, &scan(n, 16)),
            1 => w.write("/cmd_vel", &[QosProfile::reliable()], t, &twist(n)),
            _ => w.write_raw(widget, t, t, &widget_cdr(&format!("w{n}"), n as i32)),
        }
        .expect("write");
    }
    w.close().expect("close");
}

#[test]
fn bags_written_here_read_by_rosbags_and_mcap_ros2() {
    let tmp = tempfile::tempdir().expect("tmp");
    for (name, options) in [
        ("zstd", WriterOptions::default()),
        (
            "plain_split",
            WriterOptions {
                compression: swan_bag::ChunkCompression::None,
                chunk_size_bytes: 2048,
                split_size_bytes: Some(4096),
                ..Default::default()
            },
        ),
        (
            "duration_split",
            WriterOptions {
                split_duration_ns: Some(1_000_000_000),
                ..Default::default()
            },
        ),
    ] {
        let dir = tmp.path().join(name);
        write_swan_bag(&dir, options);
        let files = BagReader::open(&dir).expect("open").files().len();
        if name != "zstd" {
            assert!(files > 1, "{name}: expected split files, got {files}");
        }
        let out: Value =
            serde_json::from_str(&interop(&["read", dir.to_str().expect("utf8")])).expect("json");
        for reader in ["rosbags", "mcap_ros2"] {
            let list = out[reader].as_array().expect("list");
            check_python_view(list, &format!("{name}/{reader}"), 30, 20, 5);
        }
    }
}

#[test]
fn reads_bags_written_by_rosbags() {
    let tmp = tempfile::tempdir().expect("tmp");
    // MCAP plain and zstd, and rosbag2's SQLite storage (schema version 9).
    for (storage, zstd) in [("mcap", false), ("mcap", true), ("sqlite3", false)] {
        let dir = tmp
            .path()
            .join(format!("{storage}_{}", if zstd { "zstd" } else { "plain" }));
        let mut args = vec!["write", dir.to_str().expect("utf8"), storage];
        if zstd {
            args.push("zstd");
        }
        interop(&args);
        let mut r = BagReader::open(&dir).expect("open rosbags bag");
        let is_db3 = r
            .files()
            .iter()
            .all(|(p, _)| p.extension().is_some_and(|e| e == "db3"));
        assert_eq!(is_db3, storage == "sqlite3", "{:?}", r.files());
        assert!(r.report().is_clean(), "{}", r.report());
        let info = r.info();
        assert_eq!(info.message_count, 55, "{info}");
        let msgs: Vec<_> = r.messages(&Filter::all()).collect();
        assert_eq!(msgs.len(), 55);
        assert!(msgs.windows(2).all(|w| w[0].log_time <= w[1].log_time));
        let scans: Vec<LaserScan> = msgs
            .iter()
            .filter(|m| m.topic() == "/scan")
            .map(|m| m.decode().expect("decode scan"))
            .collect();
        assert_eq!(scans.len(), 30);
        for (i, s) in scans.iter().enumerate() {
            assert_eq!(*s, scan(i, 16), "scan {i}");
        }
        let twists: Vec<Twist> = msgs
            .iter()
            .filter(|m| m.topic() == "/cmd_vel")
            .map(|m| m.decode().expect("decode twist"))
            .collect();
        assert_eq!(twists, (0..20).map(twist).collect::<Vec<_>>());
        // The unknown type is readable raw, and typed decoding refuses it by name.
        let widgets: Vec<_> = msgs.iter().filter(|m| m.topic() == "/widget").collect();
        assert_eq!(widgets.len(), 5);
        assert_eq!(widgets[0].connection.type_name, "acme_msgs/msg/Widget");
        assert_eq!(widgets[2].data(), widget_cdr("w2", 2).as_slice());
        assert!(matches!(
            widgets[0].decode::<LaserScan>(),
            Err(BagError::TypeMismatch { .. })
        ));
        let scan_conn = &msgs
            .iter()
            .find(|m| m.topic() == "/scan")
            .expect("scan")
            .connection;
        assert_eq!(scan_conn.qos(), vec![QosProfile::sensor_data()]);
        assert!(
            scan_conn.definition.contains("float32[] ranges"),
            "{storage}: {}",
            scan_conn.definition
        );
        // A window and a topic filter select the same messages as in MCAP.
        let t5 = scan_time(5);
        let t9 = scan_time(9);
        let windowed: Vec<_> = r
            .messages(&Filter::all().topics(["/scan"]).window(Some(t5), Some(t9)))
            .collect();
        assert_eq!(windowed.len(), 5, "{storage}");
        assert_eq!(windowed[0].log_time, t5);
    }
}

/// A `.db3` file alone (no metadata.yaml) reads like the bag; damaged or foreign SQLite files
/// are a clear error naming what is wrong, never a panic.
#[test]
fn db3_files_and_bad_db3_input() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("db3");
    interop(&["write", dir.to_str().expect("utf8"), "sqlite3"]);
    let db3 = std::fs::read_dir(&dir)
        .expect("ls")
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|e| e == "db3"))
        .expect("a .db3 file");
    let mut bare = BagReader::open(&db3).expect("a bare .db3 file");
    assert_eq!(bare.messages(&Filter::all()).count(), 55);

    let not_a_bag = |p: &std::path::Path, want: &str| match BagReader::open(p) {
        Err(BagError::NotABag { reason, .. }) => {
            assert!(reason.contains(want), "{}: {reason}", p.display())
        }
        other => panic!("{}: expected NotABag, got {other:?}", p.display()),
    };
    // An SQLite database of something else.
    let foreign = tmp.path().join("foreign.db3");
    {
        let db = rusqlite::Connection::open(&foreign).expect("create");
        db.execute_batch("CREATE TABLE topics (id INTEGER PRIMARY KEY, name TEXT);")
            .expect("schema");
    }
    not_a_bag(&foreign, "table `topics` has no column `type`");
    let no_messages = tmp.path().join("no_messages.db3");
    {
        let db = rusqlite::Connection::open(&no_messages).expect("create");
        db.execute_batch(
            "CREATE TABLE topics (id INTEGER PRIMARY KEY, name TEXT, type TEXT, \
             serialization_format TEXT);",
        )
        .expect("schema");
    }
    not_a_bag(&no_messages, "no `messages` table");

    // Damaged: every page after the first overwritten, and the file cut in half. Either the
    // open fails naming SQLite, or what could not be read is in the report.
    let bytes = std::fs::read(&db3).expect("read");
    let mut garbage = bytes.clone();
    for (i, b) in garbage.iter_mut().enumerate().skip(4096) {
        *b = (i * 7 + 13) as u8;
    }
    for (name, data) in [
        ("garbage", garbage),
        ("cut", bytes[..bytes.len() / 2].to_vec()),
    ] {
        let p = tmp.path().join(format!("{name}.db3"));
        std::fs::write(&p, data).expect("write");
        match BagReader::open(&p) {
            Err(BagError::NotABag { reason, .. }) => {
                assert!(reason.contains("SQLite"), "{name}: {reason}")
            }
            Err(e) => panic!("{name}: unexpected error {e}"),
            Ok(mut r) => {
                let open_clean = r.report().is_clean();
                let mut m = r.messages(&Filter::all());
                let n = m.by_ref().count();
                assert!(
                    !(open_clean && m.report().is_clean() && n == 55),
                    "{name}: damage went unnoticed"
                );
            }
        }
    }
}

/// A recording cut by power loss has no summary, which rosbags cannot read; after
/// `swan_bag::recover` both independent readers read every flushed message.
#[test]
fn recovered_power_loss_bag_reads_in_independent_tools() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cut = tmp.path().join("cut");
    let mut w = BagWriter::create(&cut, WriterOptions::default()).expect("create");
    for i in 0..30 {
        w.write(
            "/scan",
            &[QosProfile::sensor_data()],
            scan_time(i),
            &scan(i, 16),
        )
        .expect("scan");
        if i < 20 {
            w.write(
                "/cmd_vel",
                &[QosProfile::reliable()],
                twist_time(i),
                &twist(i),
            )
            .expect("twist");
        }
    }
    w.flush().expect("flush");
    w.write(
        "/scan",
        &[QosProfile::sensor_data()],
        scan_time(30),
        &scan(30, 16),
    )
    .expect("unflushed");
    std::mem::forget(w);
    let fixed = tmp.path().join("fixed");
    let (meta, report) =
        swan_bag::recover(&cut, &fixed, WriterOptions::default()).expect("recover");
    assert!(
        report
            .issues
            .iter()
            .any(|i| i.kind == swan_bag::IssueKind::NoSummary)
    );
    assert_eq!(meta.message_count, 50);
    let out: Value =
        serde_json::from_str(&interop(&["read", fixed.to_str().expect("utf8")])).expect("json");
    for reader in ["rosbags", "mcap_ros2"] {
        check_python_view(out[reader].as_array().expect("list"), reader, 30, 20, 0);
    }
}
