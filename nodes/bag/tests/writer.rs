//! The writer's bag layout, splitting, metadata and errors; the reader's filters and info.

mod common;

use common::*;
use swan_bag::{
    BagError, BagMetadata, BagReader, BagWriter, ChunkCompression, Filter, QosProfile, TopicSpec,
    WriterOptions,
};
use swan_common::Time;
use swan_msgs::geometry_msgs::Twist;
use swan_msgs::sensor_msgs::LaserScan;

#[test]
fn metadata_yaml_has_the_rosbag2_v9_layout() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("run");
    write_standard_bag(&dir, WriterOptions::default(), 30, 20);
    let text = std::fs::read_to_string(dir.join("metadata.yaml")).expect("metadata.yaml");
    for key in [
        "rosbag2_bagfile_information:",
        "version: 9",
        "storage_identifier: mcap",
        "relative_file_paths:",
        "- run_0.mcap",
        "nanoseconds_since_epoch: 1700000000000000000",
        "message_count: 50",
        "topics_with_message_count:",
        "serialization_format: cdr",
        "offered_qos_profiles:",
        "reliability: best_effort",
        "type_description_hash:",
        "compression_format: ''",
        "compression_mode: ''",
        "files:",
        "ros_distro: jazzy",
    ] {
        assert!(text.contains(key), "metadata.yaml lacks {key:?}:\n{text}");
    }
    let m = BagMetadata::read(&dir).expect("parse");
    // Scans end at 2.9 s, twists at 2.9 s (19 * 0.15 + 0.05).
    assert_eq!(m.duration.nanoseconds, 2_900_000_000);
    let scan = m
        .topics_with_message_count
        .iter()
        .find(|t| t.topic_metadata.name == "/scan")
        .expect("/scan listed");
    assert_eq!(scan.message_count, 30);
    assert_eq!(scan.topic_metadata.type_name, "sensor_msgs/msg/LaserScan");
    assert_eq!(
        scan.topic_metadata.offered_qos_profiles,
        vec![QosProfile::sensor_data()]
    );
    // The same QoS is in the MCAP channel metadata (rosbags matches the two).
    let r = BagReader::open(&dir).expect("open");
    let conn = r
        .connections()
        .into_iter()
        .find(|c| c.topic == "/scan")
        .expect("channel");
    assert_eq!(conn.qos(), vec![QosProfile::sensor_data()]);
    assert_eq!(conn.schema_encoding, "ros2msg");
    assert!(
        conn.definition.starts_with("std_msgs/Header header"),
        "{}",
        conn.definition
    );
    assert!(conn.definition.contains("MSG: std_msgs/Header"));
}

#[test]
fn splits_by_size_and_duration_and_reads_across_files_in_order() {
    let tmp = tempfile::tempdir().expect("tmp");
    for (name, opts) in [
        (
            "size",
            WriterOptions {
                compression: ChunkCompression::None,
                chunk_size_bytes: 2048,
                split_size_bytes: Some(4096),
                sync_chunks: false,
                ..Default::default()
            },
        ),
        (
            "duration",
            WriterOptions {
                split_duration_ns: Some(500_000_000),
                sync_chunks: false,
                ..Default::default()
            },
        ),
    ] {
        let dir = tmp.path().join(name);
        write_standard_bag(&dir, opts, 60, 40);
        let m = BagMetadata::read(&dir).expect("metadata");
        assert!(m.files.len() > 2, "{name}: {} files", m.files.len());
        assert_eq!(m.relative_file_paths.len(), m.files.len());
        assert_eq!(m.files.iter().map(|f| f.message_count).sum::<u64>(), 100);
        for (k, f) in m.files.iter().enumerate() {
            assert_eq!(f.path, format!("{name}_{k}.mcap"));
            assert!(dir.join(&f.path).exists());
        }
        if name == "duration" {
            assert!(m.files.iter().all(|f| f.duration.nanoseconds < 500_000_000));
        }
        let mut r = BagReader::open(&dir).expect("open");
        assert!(r.report().is_clean(), "{}", r.report());
        let msgs: Vec<_> = r.messages(&Filter::all()).collect();
        assert_eq!(msgs.len(), 100);
        assert!(msgs.windows(2).all(|w| w[0].log_time <= w[1].log_time));
        let scans: Vec<LaserScan> = msgs
            .iter()
            .filter(|m| m.topic() == "/scan")
            .map(|m| m.decode().expect("decode"))
            .collect();
        assert_eq!(scans, (0..60).map(|i| scan(i, 16)).collect::<Vec<_>>());
    }
}

#[test]
fn topic_filter_and_time_window() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    write_standard_bag(
        &dir,
        WriterOptions {
            chunk_size_bytes: 2000,
            ..Default::default()
        },
        60,
        40,
    );
    let mut r = BagReader::open(&dir).expect("open");
    let twists: Vec<Twist> = r
        .messages(&Filter::all().topics(["/cmd_vel"]))
        .map(|m| m.decode().expect("twist"))
        .collect();
    assert_eq!(twists, (0..40).map(twist).collect::<Vec<_>>());
    // Scans 10..=20 lie in [1.0 s, 2.0 s]; twists j with 0.15 j + 0.05 in it: j = 7..=13.
    let window = Filter::all().window(Some(scan_time(10)), Some(scan_time(20)));
    let msgs: Vec<_> = r.messages(&window).collect();
    let n_scan = msgs.iter().filter(|m| m.topic() == "/scan").count();
    let n_twist = msgs.iter().filter(|m| m.topic() == "/cmd_vel").count();
    assert_eq!((n_scan, n_twist), (11, 7));
    assert!(
        msgs.iter()
            .all(|m| m.log_time >= scan_time(10) && m.log_time <= scan_time(20))
    );
}

#[test]
fn info_matches_ros2_bag_info_layout() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    write_standard_bag(&dir, WriterOptions::default(), 30, 20);
    let info = BagReader::open(&dir).expect("open").info();
    assert_eq!(info.message_count, 50);
    assert_eq!(info.start, Some(Time::from_nanos(T0)));
    assert!((info.duration_s() - 2.9).abs() < 1e-9);
    let text = info.to_string();
    for line in [
        "Files:             bag_0.mcap",
        "Storage id:        mcap",
        "ROS Distro:        jazzy",
        "Duration:          2.900000000s",
        "Start:             Nov 14 2023 22:13:20.000000000 (1700000000.000000000)",
        "End:               Nov 14 2023 22:13:22.900000000 (1700000002.900000000)",
        "Messages:          50",
        "Topic information: Topic: /cmd_vel | Type: geometry_msgs/msg/Twist | Count: 20 | Serialization Format: cdr",
        "                   Topic: /scan | Type: sensor_msgs/msg/LaserScan | Count: 30 | Serialization Format: cdr",
    ] {
        assert!(text.contains(line), "info lacks {line:?}:\n{text}");
    }
}

#[test]
fn raw_topic_with_unknown_definition_round_trips() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).expect("create");
    let id = w
        .add_topic(TopicSpec {
            name: "/vendor/blob".into(),
            type_name: "vendor_msgs/msg/Blob".into(),
            definition: String::new(),
            qos: vec![],
            type_description_hash: String::new(),
        })
        .expect("add");
    let payloads: Vec<Vec<u8>> = (0..5u8).map(|i| vec![0, 1, 0, 0, i, i, i, i]).collect();
    for (i, p) in payloads.iter().enumerate() {
        let t = Time::from_nanos(T0 + i as i64);
        w.write_raw(id, t, Time::from_nanos(T0 - 1000 + i as i64), p)
            .expect("write");
    }
    w.close().expect("close");
    let mut r = BagReader::open(&dir).expect("open");
    let got: Vec<_> = r.messages(&Filter::all()).collect();
    assert_eq!(got.len(), 5);
    for (i, m) in got.iter().enumerate() {
        assert_eq!(m.data(), payloads[i].as_slice());
        assert_eq!(m.publish_time, Time::from_nanos(T0 - 1000 + i as i64));
        assert_eq!(m.sequence, i as u32);
        assert_eq!(m.connection.type_name, "vendor_msgs/msg/Blob");
    }
    assert!(matches!(
        got[0].decode::<Twist>(),
        Err(BagError::TypeMismatch { .. })
    ));
}

#[test]
fn writer_rejects_bad_input_with_the_offending_values() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    let mut w = BagWriter::create(&dir, WriterOptions::default()).expect("create");
    w.write("/x", &[], Time::from_nanos(1), &twist(0))
        .expect("twist");
    match w.write("/x", &[], Time::from_nanos(2), &scan(0, 4)) {
        Err(BagError::TopicTypeConflict {
            topic,
            existing,
            requested,
        }) => {
            assert_eq!(topic, "/x");
            assert_eq!(existing, "geometry_msgs/msg/Twist");
            assert_eq!(requested, "sensor_msgs/msg/LaserScan");
        }
        other => panic!("expected a type conflict, got {other:?}"),
    }
    assert!(matches!(
        w.write("/x", &[], Time::from_nanos(-5), &twist(1)),
        Err(BagError::NegativeTime { nanos: -5 })
    ));
    assert!(matches!(
        w.add_topic(TopicSpec::for_message::<Twist>("no_slash", vec![])),
        Err(BagError::BadTopicName { .. })
    ));
    // A refused message does not poison the writer.
    w.write("/x", &[], Time::from_nanos(3), &twist(2))
        .expect("still usable");
    let m = w.close().expect("close");
    assert_eq!(m.message_count, 2);
    assert!(matches!(
        BagWriter::create(&dir, WriterOptions::default()),
        Err(BagError::AlreadyExists { .. })
    ));
    let bad = WriterOptions {
        split_size_bytes: Some(10),
        ..Default::default()
    };
    match BagWriter::create(tmp.path().join("b2"), bad) {
        Err(BagError::BadOption { name, value, .. }) => {
            assert_eq!((name, value.as_str()), ("split_size_bytes", "10"));
        }
        other => panic!("expected BadOption, got {other:?}"),
    }
}

#[test]
fn dropping_the_writer_closes_the_bag() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = tmp.path().join("bag");
    {
        let mut w = BagWriter::create(&dir, WriterOptions::default()).expect("create");
        for i in 0..7 {
            w.write(
                "/scan",
                &[QosProfile::sensor_data()],
                scan_time(i),
                &scan(i, 8),
            )
            .expect("write");
        }
    }
    let mut r = BagReader::open(&dir).expect("open");
    assert!(r.report().is_clean(), "{}", r.report());
    assert_eq!(r.messages(&Filter::all()).count(), 7);
    assert_eq!(BagMetadata::read(&dir).expect("metadata").message_count, 7);
}
