//! ROS 1 bags (format 2.0) read through `BagReader`: messages come out as ROS 2 CDR.
//!
//! The bags are built here, record by record, as rosbag writes them (a small writer below),
//! so every layout and kind of damage is covered without outside tools; the real recordings
//! in `../shared/data/real_lidar` are read too where that directory exists.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use proptest::prelude::*;
use serde::{Deserialize, Serialize};
use swan_bag::{BagError, BagReader, Filter, IssueKind, ReadReport};
use swan_common::Time;
use swan_msgs::RosMessage;
use swan_msgs::builtin_interfaces::{Duration as RosDuration, Time as RosTime};
use swan_msgs::geometry_msgs::{Point, Pose, PoseArray, Quaternion};
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::std_msgs::Header;

// ---------------------------------------------------------------------------------------
// A ROS 1 bag writer (test only): the layout rosbag 1.x writes.

const MAGIC: &[u8] = b"#ROSBAG V2.0\n";

fn field(out: &mut Vec<u8>, name: &str, value: &[u8]) {
    out.extend_from_slice(&((name.len() + 1 + value.len()) as u32).to_le_bytes());
    out.extend_from_slice(name.as_bytes());
    out.push(b'=');
    out.extend_from_slice(value);
}

fn header(fields: &[(&str, &[u8])]) -> Vec<u8> {
    let mut h = Vec::new();
    for (n, v) in fields {
        field(&mut h, n, v);
    }
    h
}

fn record(out: &mut Vec<u8>, fields: &[(&str, &[u8])], data: &[u8]) {
    let h = header(fields);
    out.extend_from_slice(&(h.len() as u32).to_le_bytes());
    out.extend_from_slice(&h);
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
}

fn ros_time(ns: u64) -> [u8; 8] {
    let mut b = [0u8; 8];
    b[..4].copy_from_slice(&((ns / 1_000_000_000) as u32).to_le_bytes());
    b[4..].copy_from_slice(&((ns % 1_000_000_000) as u32).to_le_bytes());
    b
}

#[derive(Clone)]
struct Conn {
    id: u32,
    topic: String,
    ty: String,
    def: String,
    latching: bool,
}

#[derive(Clone)]
struct Msg {
    conn: u32,
    t: u64,
    data: Vec<u8>,
}

#[derive(Clone)]
struct Spec {
    conns: Vec<Conn>,
    msgs: Vec<Msg>,
    per_chunk: usize,
    /// Compression of the chunk with this index (`none`, `lz4`, `bz2`).
    compression: fn(usize) -> &'static str,
    /// Whether the index section and the bag header's `index_pos` are written.
    closed: bool,
    /// The last chunk as rosbag leaves it on power loss: header with sizes 0, records after.
    unfinished_last: bool,
}

impl Spec {
    fn new(conns: Vec<Conn>, msgs: Vec<Msg>) -> Self {
        Self {
            conns,
            msgs,
            per_chunk: 3,
            compression: |_| "none",
            closed: true,
            unfinished_last: false,
        }
    }
}

/// Where things ended up in a built bag.
#[derive(Debug, Default)]
struct Layout {
    /// End offset of each message record (`None` inside a compressed chunk), in spec order.
    msg_ends: Vec<Option<usize>>,
    chunk_offsets: Vec<usize>,
    index_pos: usize,
}

fn compress(kind: &str, content: &[u8]) -> Vec<u8> {
    match kind {
        "none" => content.to_vec(),
        #[cfg(feature = "lz4")]
        "lz4" => {
            use std::io::Write;
            let mut enc = lz4_flex::frame::FrameEncoder::new(Vec::new());
            enc.write_all(content).expect("lz4");
            enc.finish().expect("lz4 finish")
        }
        // No bz2 encoder here: the bytes only have to be there.
        _ => content.iter().map(|b| b ^ 0x5a).collect(),
    }
}

fn connection_record(out: &mut Vec<u8>, c: &Conn) {
    let mut data = Vec::new();
    field(&mut data, "topic", c.topic.as_bytes());
    field(&mut data, "type", c.ty.as_bytes());
    field(&mut data, "md5sum", b"0123456789abcdef0123456789abcdef");
    field(&mut data, "message_definition", c.def.as_bytes());
    field(&mut data, "callerid", b"/recorder");
    if c.latching {
        field(&mut data, "latching", b"1");
    }
    record(
        out,
        &[
            ("op", &[0x07]),
            ("conn", &c.id.to_le_bytes()),
            ("topic", c.topic.as_bytes()),
        ],
        &data,
    );
}

fn bag_header(index_pos: u64, conns: u32, chunks: u32) -> Vec<u8> {
    let mut out = Vec::new();
    record(
        &mut out,
        &[
            ("index_pos", &index_pos.to_le_bytes()),
            ("conn_count", &conns.to_le_bytes()),
            ("chunk_count", &chunks.to_le_bytes()),
            ("op", &[0x03]),
        ],
        // rosbag pads the header record to 4096 bytes; a little padding is enough here.
        &[b' '; 24],
    );
    out
}

fn build(spec: &Spec) -> (Vec<u8>, Layout) {
    let base = MAGIC.len() + bag_header(0, 0, 0).len();
    let mut body = Vec::new();
    let mut layout = Layout::default();
    let mut written = HashSet::new();
    let mut infos = Vec::new();
    let groups: Vec<_> = spec.msgs.chunks(spec.per_chunk.max(1)).collect();
    for (ci, group) in groups.iter().enumerate() {
        let kind = (spec.compression)(ci);
        let mut content = Vec::new();
        let mut rel_ends = Vec::new();
        let mut index: BTreeMap<u32, Vec<(u64, u32)>> = BTreeMap::new();
        for m in group.iter() {
            if written.insert(m.conn)
                && let Some(c) = spec.conns.iter().find(|c| c.id == m.conn)
            {
                connection_record(&mut content, c);
            }
            let off = content.len() as u32;
            record(
                &mut content,
                &[
                    ("op", &[0x02]),
                    ("conn", &m.conn.to_le_bytes()),
                    ("time", &ros_time(m.t)),
                ],
                &m.data,
            );
            rel_ends.push(content.len());
            index.entry(m.conn).or_default().push((m.t, off));
        }
        let chunk_pos = base + body.len();
        layout.chunk_offsets.push(chunk_pos);
        let data = compress(kind, &content);
        let unfinished = spec.unfinished_last && ci + 1 == groups.len();
        let (size, data_len) = if unfinished {
            (0u32, 0u32)
        } else {
            (content.len() as u32, data.len() as u32)
        };
        let h = header(&[
            ("op", &[0x05]),
            ("compression", kind.as_bytes()),
            ("size", &size.to_le_bytes()),
        ]);
        body.extend_from_slice(&(h.len() as u32).to_le_bytes());
        body.extend_from_slice(&h);
        body.extend_from_slice(&data_len.to_le_bytes());
        let data_at = base + body.len();
        body.extend_from_slice(&data);
        for e in rel_ends {
            layout
                .msg_ends
                .push((kind == "none").then_some(data_at + e));
        }
        if unfinished {
            continue;
        }
        for (conn, entries) in &index {
            let mut d = Vec::new();
            for (t, off) in entries {
                d.extend_from_slice(&ros_time(*t));
                d.extend_from_slice(&off.to_le_bytes());
            }
            record(
                &mut body,
                &[
                    ("op", &[0x04]),
                    ("ver", &1u32.to_le_bytes()),
                    ("conn", &conn.to_le_bytes()),
                    ("count", &(entries.len() as u32).to_le_bytes()),
                ],
                &d,
            );
        }
        let lo = group.iter().map(|m| m.t).min().unwrap_or(0);
        let hi = group.iter().map(|m| m.t).max().unwrap_or(0);
        let counts: Vec<(u32, u32)> = index.iter().map(|(c, e)| (*c, e.len() as u32)).collect();
        infos.push((chunk_pos as u64, lo, hi, counts));
    }
    layout.index_pos = base + body.len();
    if spec.closed && !spec.unfinished_last {
        for c in &spec.conns {
            connection_record(&mut body, c);
        }
        for (pos, lo, hi, counts) in &infos {
            let mut d = Vec::new();
            for (c, n) in counts {
                d.extend_from_slice(&c.to_le_bytes());
                d.extend_from_slice(&n.to_le_bytes());
            }
            record(
                &mut body,
                &[
                    ("op", &[0x06]),
                    ("ver", &1u32.to_le_bytes()),
                    ("chunk_pos", &pos.to_le_bytes()),
                    ("start_time", &ros_time(*lo)),
                    ("end_time", &ros_time(*hi)),
                    ("count", &(counts.len() as u32).to_le_bytes()),
                ],
                &d,
            );
        }
    }
    let index_pos = if spec.closed && !spec.unfinished_last {
        layout.index_pos as u64
    } else {
        0
    };
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&bag_header(
        index_pos,
        spec.conns.len() as u32,
        infos.len() as u32,
    ));
    assert_eq!(out.len(), base);
    out.extend_from_slice(&body);
    (out, layout)
}

// ---------------------------------------------------------------------------------------
// ROS 1 serialization of the test messages.

#[derive(Default)]
struct W(Vec<u8>);

impl W {
    fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn i32(&mut self, v: i32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn i16(&mut self, v: i16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn i64(&mut self, v: i64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f32(&mut self, v: f32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn f64(&mut self, v: f64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
        self
    }
    fn header(&mut self, seq: u32, stamp: RosTime, frame: &str) -> &mut Self {
        self.u32(seq)
            .u32(stamp.sec as u32)
            .u32(stamp.nanosec)
            .string(frame)
    }
}

const HEADER_DEF: &str = "\
================================================================================
MSG: std_msgs/Header
# Standard metadata for higher-level stamped data types.
# sequence ID: consecutively increasing ID
uint32 seq
#Two-integer timestamp that is expressed as:
time stamp
#Frame this data is associated with
string frame_id
";

fn laser_scan_def() -> String {
    format!(
        "# Single scan from a planar laser range-finder\n\
         #\n\
         Header header            # timestamp in the header is the acquisition time of\n\
         \x20                        # the first ray in the scan.\n\
         float32 angle_min        # start angle of the scan [rad]\n\
         float32 angle_max        # end angle of the scan [rad]\n\
         float32 angle_increment  # angular distance between measurements [rad]\n\
         \n\
         float32 time_increment   # time between measurements [seconds]\n\
         float32 scan_time        # time between scans [seconds]\n\
         float32 range_min        # minimum range value [m]\n\
         float32 range_max        # maximum range value [m]\n\
         float32[] ranges         # range data [m]\n\
         float32[] intensities    # intensity data [device-specific units].\n\
         \n{HEADER_DEF}"
    )
}

fn pose_array_def() -> String {
    format!(
        "# An array of poses with a header for global reference.\n\nHeader header\n\n\
         Pose[] poses\n\n{HEADER_DEF}\n\
         ================================================================================\n\
         MSG: geometry_msgs/Pose\n# A pose\nPoint position\nQuaternion orientation\n\n\
         ================================================================================\n\
         MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n\n\
         ================================================================================\n\
         MSG: geometry_msgs/Quaternion\n\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
    )
}

fn ros1_scan(seq: u32, s: &LaserScan) -> Vec<u8> {
    let mut w = W::default();
    w.header(seq, s.header.stamp, &s.header.frame_id)
        .f32(s.angle_min)
        .f32(s.angle_max)
        .f32(s.angle_increment)
        .f32(s.time_increment)
        .f32(s.scan_time)
        .f32(s.range_min)
        .f32(s.range_max)
        .u32(s.ranges.len() as u32);
    for r in &s.ranges {
        w.f32(*r);
    }
    w.u32(s.intensities.len() as u32);
    for r in &s.intensities {
        w.f32(*r);
    }
    w.0
}

fn ros1_pose_array(seq: u32, p: &PoseArray) -> Vec<u8> {
    let mut w = W::default();
    w.header(seq, p.header.stamp, &p.header.frame_id)
        .u32(p.poses.len() as u32);
    for q in &p.poses {
        let (a, o) = (q.position, q.orientation);
        w.f64(a.x)
            .f64(a.y)
            .f64(a.z)
            .f64(o.x)
            .f64(o.y)
            .f64(o.z)
            .f64(o.w);
    }
    w.0
}

const T0: u64 = 1_393_615_836_559_500_455;

fn scan(i: usize, beams: usize) -> LaserScan {
    LaserScan {
        header: Header::new(
            RosTime::from_nanos((T0 + i as u64 * 133_000_000) as i64),
            "right_laser",
        ),
        angle_min: -2.0,
        angle_max: 2.0,
        angle_increment: 0.006_14,
        time_increment: 1.7e-5,
        scan_time: 0.133,
        range_min: 0.02,
        range_max: 11.0,
        ranges: (0..beams)
            .map(|b| 0.5 + (b * 7 + i) as f32 / 100.0)
            .collect(),
        intensities: (0..beams / 2).map(|b| b as f32).collect(),
    }
}

fn poses(i: usize) -> PoseArray {
    PoseArray {
        header: Header::new(RosTime::new(0, 0), "right_laser"),
        poses: (0..i % 3)
            .map(|k| Pose {
                position: Point {
                    x: 1.0 + k as f64,
                    y: -0.5 * i as f64,
                    z: 0.0,
                },
                orientation: Quaternion::IDENTITY,
            })
            .collect(),
    }
}

fn scan_conn(id: u32, topic: &str) -> Conn {
    Conn {
        id,
        topic: topic.into(),
        ty: "sensor_msgs/LaserScan".into(),
        def: laser_scan_def(),
        latching: false,
    }
}

fn pose_conn(id: u32, topic: &str) -> Conn {
    Conn {
        id,
        topic: topic.into(),
        ty: "geometry_msgs/PoseArray".into(),
        def: pose_array_def(),
        latching: false,
    }
}

/// `n` scans on conn 0 (`right_scan`) and `n` pose arrays on conn 1, interleaved.
fn scans_and_poses(n: usize, beams: usize) -> Spec {
    let mut msgs = Vec::new();
    for i in 0..n {
        let t = T0 + i as u64 * 133_000_000;
        msgs.push(Msg {
            conn: 0,
            t,
            data: ros1_scan(i as u32, &scan(i, beams)),
        });
        msgs.push(Msg {
            conn: 1,
            t: t + 1_000,
            data: ros1_pose_array(i as u32, &poses(i)),
        });
    }
    Spec::new(
        vec![
            scan_conn(0, "right_scan"),
            pose_conn(1, "/leg_cluster_positions"),
        ],
        msgs,
    )
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write bag");
    p
}

/// Topic, log time and CDR bytes of every message, and every issue (open and read).
fn read_all(path: &Path) -> (Vec<(String, i64, Vec<u8>)>, ReadReport) {
    let mut r = BagReader::open(path).expect("open");
    let mut report = r.report().clone();
    let mut it = r.messages(&Filter::all());
    let msgs = it
        .by_ref()
        .map(|m| (m.topic().to_owned(), m.log_time.nanos, m.data().to_vec()))
        .collect();
    report.issues.extend(it.report().issues.iter().cloned());
    (msgs, report)
}

fn kinds(report: &ReadReport) -> Vec<IssueKind> {
    report.issues.iter().map(|i| i.kind.clone()).collect()
}

// ---------------------------------------------------------------------------------------

#[test]
fn laser_scans_and_pose_arrays_come_out_as_ros2_cdr() {
    let tmp = tempfile::tempdir().expect("tmp");
    let path = write(tmp.path(), "scans.bag", &build(&scans_and_poses(7, 768)).0);
    let mut r = BagReader::open(&path).expect("open");
    assert!(r.report().is_clean(), "{}", r.report());
    assert_eq!(r.storage_identifier(), "rosbag1");
    let conns = r.connections();
    assert_eq!(conns.len(), 2);
    let sc = &conns[0];
    // Stored as `right_scan` (a relative ROS 1 name): ROS 2 names are absolute.
    assert_eq!(sc.topic, "/right_scan");
    assert_eq!(sc.type_name, "sensor_msgs/msg/LaserScan");
    assert_eq!(sc.message_encoding, "cdr");
    assert_eq!(sc.schema_encoding, "ros2msg");
    // The converted definition is exactly the ROS 2 one swan_msgs writes into MCAP schemas.
    assert_eq!(sc.definition, LaserScan::definition());
    assert_eq!(conns[1].type_name, "geometry_msgs/msg/PoseArray");
    assert_eq!(conns[1].definition, PoseArray::definition());

    let mut n = [0usize; 2];
    for m in r.messages(&Filter::all()) {
        assert_eq!(m.publish_time, m.log_time);
        if m.topic() == "/right_scan" {
            let s: LaserScan = m.decode().expect("decode scan");
            let want = scan(n[0], 768);
            assert_eq!(s, want);
            // Byte for byte what a ROS 2 publisher would have sent.
            assert_eq!(m.data(), swan_msgs::encode(&want).as_slice());
            assert_eq!(m.log_time.nanos, (T0 + n[0] as u64 * 133_000_000) as i64);
            n[0] += 1;
        } else {
            let p: PoseArray = m.decode().expect("decode poses");
            assert_eq!(p, poses(n[1]));
            assert_eq!(m.data(), swan_msgs::encode(&poses(n[1])).as_slice());
            n[1] += 1;
        }
    }
    assert_eq!(n, [7, 7]);

    let info = r.info();
    assert_eq!(info.storage_identifier, "rosbag1");
    assert_eq!(info.message_count, 14);
    let topics: Vec<_> = info
        .topics
        .iter()
        .map(|t| {
            (
                t.name.as_str(),
                t.type_name.as_str(),
                t.message_count,
                t.serialization_format.as_str(),
            )
        })
        .collect();
    assert_eq!(
        topics,
        [
            (
                "/leg_cluster_positions",
                "geometry_msgs/msg/PoseArray",
                7,
                "cdr"
            ),
            ("/right_scan", "sensor_msgs/msg/LaserScan", 7, "cdr"),
        ]
    );
    assert!((info.duration_s() - (6.0 * 0.133 + 1e-6)).abs() < 1e-9);
    assert!(info.to_string().contains("Storage id:        rosbag1"));
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Inner {
    name: String,
    t: RosTime,
    d: RosDuration,
    vals: Vec<f64>,
    flag: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Outer {
    header: Header,
    id: u8,
    inners: Vec<Inner>,
    pair: [Inner; 2],
    tags: Vec<String>,
    small: [i16; 3],
    big: i64,
    empty: Vec<Inner>,
    last: u8,
}

impl RosMessage for Outer {
    const PACKAGE: &'static str = "test_msgs";
    const NAME: &'static str = "Outer";
}

const OUTER_DEF: &str = "\
uint8 KIND_A=1   # a constant: takes no bytes
string GREETING=hello # all of it
Header header
byte id
Inner[] inners
Inner[2] pair
string[] tags
int16[3] small
int64 big
test_msgs/Inner[] empty
char last
================================================================================
MSG: test_msgs/Inner
string name
time t
duration d
float64[] vals
bool flag
================================================================================
MSG: std_msgs/Header
uint32 seq
time stamp
string frame_id
";

fn inner(k: usize) -> Inner {
    Inner {
        name: "x".repeat(k),
        t: RosTime::new(k as i32, 7),
        d: RosDuration::new(-(k as i32), 9),
        vals: (0..k).map(|v| v as f64 * 0.25).collect(),
        flag: k % 2 == 1,
    }
}

fn ros1_inner(w: &mut W, v: &Inner) {
    w.string(&v.name)
        .u32(v.t.sec as u32)
        .u32(v.t.nanosec)
        .i32(v.d.sec)
        .u32(v.d.nanosec)
        .u32(v.vals.len() as u32);
    for x in &v.vals {
        w.f64(*x);
    }
    w.u8(u8::from(v.flag));
}

#[test]
fn nested_and_fixed_arrays_strings_times_and_header_seq() {
    let want = Outer {
        header: Header::new(RosTime::new(12, 34), "odom"),
        id: 3,
        inners: (0..4).map(inner).collect(),
        pair: [inner(5), inner(2)],
        tags: vec!["a".into(), String::new(), "three".into()],
        small: [-1, 2, -3],
        big: -5_000_000_000,
        empty: Vec::new(),
        last: 200,
    };
    let mut w = W::default();
    w.header(99, want.header.stamp, &want.header.frame_id)
        .u8(want.id)
        .u32(want.inners.len() as u32);
    for v in &want.inners {
        ros1_inner(&mut w, v);
    }
    for v in &want.pair {
        ros1_inner(&mut w, v);
    }
    w.u32(want.tags.len() as u32);
    for t in &want.tags {
        w.string(t);
    }
    for s in want.small {
        w.i16(s);
    }
    w.i64(want.big).u32(0).u8(want.last);
    let spec = Spec::new(
        vec![Conn {
            id: 4,
            topic: "/outer".into(),
            ty: "test_msgs/Outer".into(),
            def: OUTER_DEF.into(),
            latching: true,
        }],
        vec![Msg {
            conn: 4,
            t: T0,
            data: w.0,
        }],
    );
    let tmp = tempfile::tempdir().expect("tmp");
    let path = write(tmp.path(), "outer.bag", &build(&spec).0);
    let mut r = BagReader::open(&path).expect("open");
    let c = r.connections()[0].clone();
    assert_eq!(c.type_name, "test_msgs/msg/Outer");
    assert!(
        c.definition.starts_with(
            "uint8 KIND_A=1\nstring GREETING=hello # all of it\nstd_msgs/Header header\n\
             int8 id\ntest_msgs/Inner[] inners\ntest_msgs/Inner[2] pair\nstring[] tags\n"
        ),
        "{}",
        c.definition
    );
    assert!(c.definition.contains(
        "MSG: test_msgs/Inner\nstring name\nbuiltin_interfaces/Time t\n\
         builtin_interfaces/Duration d\nfloat64[] vals\nbool flag\n"
    ));
    assert!(
        c.definition
            .contains("MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n")
    );
    assert!(!c.definition.contains("seq"), "{}", c.definition);
    // A latched ROS 1 topic is offered as transient local.
    let qos = c.qos();
    assert_eq!(qos.len(), 1);
    assert_eq!(qos[0], swan_bag::QosProfile::latched());

    let msgs: Vec<_> = r.messages(&Filter::all()).collect();
    assert_eq!(msgs.len(), 1);
    let got: Outer = msgs[0].decode().expect("decode");
    assert_eq!(got, want);
    assert_eq!(msgs[0].data(), swan_msgs::encode(&want).as_slice());
    // The header's seq (99) is gone: the stamp follows the encapsulation header.
    assert_eq!(&msgs[0].data()[4..12], &[12, 0, 0, 0, 34, 0, 0, 0]);
}

#[test]
fn messages_out_of_time_order_come_out_sorted_and_filtered() {
    let order = [50u64, 60, 70, 10, 20, 80, 30, 5, 65];
    let msgs: Vec<Msg> = order
        .iter()
        .enumerate()
        .map(|(i, &t)| Msg {
            conn: (i % 2) as u32,
            t: T0 + t * 1_000_000,
            data: if i % 2 == 0 {
                ros1_scan(i as u32, &scan(i, 4))
            } else {
                ros1_pose_array(i as u32, &poses(i))
            },
        })
        .collect();
    let mut spec = Spec::new(vec![scan_conn(0, "/scan"), pose_conn(1, "/poses")], msgs);
    spec.per_chunk = 3;
    let tmp = tempfile::tempdir().expect("tmp");
    let path = write(tmp.path(), "order.bag", &build(&spec).0);
    let (all, report) = read_all(&path);
    assert!(report.is_clean(), "{report}");
    let times: Vec<u64> = all
        .iter()
        .map(|(_, t, _)| (*t as u64 - T0) / 1_000_000)
        .collect();
    let mut sorted = order.to_vec();
    sorted.sort_unstable();
    assert_eq!(times, sorted);

    let mut r = BagReader::open(&path).expect("open");
    let ms = |ms: u64| Some(Time::from_nanos((T0 + ms * 1_000_000) as i64));
    let filter = Filter::all().topics(["/scan"]).window(ms(20), ms(65));
    let got: Vec<u64> = r
        .messages(&filter)
        .map(|m| (m.log_time.nanos as u64 - T0) / 1_000_000)
        .collect();
    assert_eq!(got, [20, 30, 50, 65]);
    // The sequence is the message's index in the file.
    let seqs: Vec<u32> = r.messages(&Filter::all()).map(|m| m.sequence).collect();
    assert_eq!(seqs, [7, 3, 4, 6, 0, 1, 8, 2, 5]);
}

/// The messages of the intact bag `spec` (topic, log time, CDR), in file order.
fn intact(spec: &Spec, dir: &Path) -> Vec<(String, i64, Vec<u8>)> {
    let path = write(dir, "intact.bag", &build(spec).0);
    let mut r = BagReader::open(&path).expect("open");
    let msgs: Vec<_> = r.messages(&Filter::all()).collect();
    let mut out: Vec<_> = msgs
        .iter()
        .map(|m| {
            (
                m.sequence,
                m.topic().to_owned(),
                m.log_time.nanos,
                m.data().to_vec(),
            )
        })
        .collect();
    out.sort_by_key(|m| m.0);
    out.into_iter().map(|(_, a, b, c)| (a, b, c)).collect()
}

#[test]
fn a_bag_cut_anywhere_reads_every_message_before_the_cut() {
    let spec = scans_and_poses(4, 3);
    let (bytes, layout) = build(&spec);
    let tmp = tempfile::tempdir().expect("tmp");
    let all = intact(&spec, tmp.path());
    assert_eq!(all.len(), 8);
    let path = tmp.path().join("cut.bag");
    for cut in 0..bytes.len() {
        std::fs::write(&path, &bytes[..cut]).expect("write");
        if cut < MAGIC.len() {
            assert!(
                matches!(BagReader::open(&path), Err(BagError::NotABag { .. })),
                "cut {cut}"
            );
            continue;
        }
        let (got, report) = read_all(&path);
        let expected: Vec<_> = layout
            .msg_ends
            .iter()
            .zip(&all)
            .filter(|(end, _)| end.is_some_and(|e| e <= cut))
            .map(|(_, m)| m.clone())
            .collect();
        let mut got_sorted = got.clone();
        got_sorted.sort_by_key(|m| m.1);
        let mut want_sorted = expected.clone();
        want_sorted.sort_by_key(|m| m.1);
        assert_eq!(got_sorted, want_sorted, "cut {cut}");
        if cut <= layout.index_pos {
            assert!(!report.is_clean(), "cut {cut}: damage not reported");
        }
        if cut < layout.index_pos {
            assert!(
                report.issues.iter().any(|i| matches!(
                    i.kind,
                    IssueKind::TruncatedRecord { .. }
                        | IssueKind::NoSummary
                        | IssueKind::BadRecord { opcode: 0x03, .. }
                )),
                "cut {cut}: {report}"
            );
        }
    }
}

#[test]
fn an_unfinished_chunk_as_rosbag_leaves_it_on_power_loss_is_read() {
    let mut spec = scans_and_poses(5, 16);
    spec.per_chunk = 4;
    spec.unfinished_last = true;
    let tmp = tempfile::tempdir().expect("tmp");
    let all = intact(
        &Spec {
            unfinished_last: false,
            ..spec.clone()
        },
        tmp.path(),
    );
    let path = write(tmp.path(), "crash.bag", &build(&spec).0);
    let (got, report) = read_all(&path);
    assert_eq!(got.len(), all.len());
    assert_eq!(kinds(&report), [IssueKind::NoSummary], "{report}");
    let info = BagReader::open(&path).expect("open").info();
    assert_eq!(info.message_count, 10);
}

#[test]
fn a_bz2_chunk_is_reported_by_file_and_compression_and_the_rest_read() {
    let mut spec = scans_and_poses(3, 8);
    spec.per_chunk = 2;
    spec.compression = |i| if i == 1 { "bz2" } else { "none" };
    let tmp = tempfile::tempdir().expect("tmp");
    let path = write(tmp.path(), "mixed.bag", &build(&spec).0);
    let (got, report) = read_all(&path);
    assert_eq!(got.len(), 4);
    let bz2 = report
        .issues
        .iter()
        .find(|i| {
            i.kind
                == IssueKind::UnsupportedCompression {
                    compression: "bz2".into(),
                }
        })
        .unwrap_or_else(|| panic!("no bz2 issue: {report}"));
    let text = bz2.to_string();
    assert!(text.contains("mixed.bag") && text.contains("bz2"), "{text}");
    assert!(bz2.skipped_bytes > 0);
    // The index says what the chunk held.
    assert!(
        kinds(&report).contains(&IssueKind::MessagesLost {
            topic: "/right_scan".into(),
            listed: 3,
            read: 2,
        }),
        "{report}"
    );
}

#[cfg(feature = "lz4")]
#[test]
fn lz4_chunks_are_read() {
    let mut spec = scans_and_poses(4, 32);
    spec.compression = |i| if i % 2 == 0 { "lz4" } else { "none" };
    let tmp = tempfile::tempdir().expect("tmp");
    let plain = intact(&scans_and_poses(4, 32), tmp.path());
    let path = write(tmp.path(), "lz4.bag", &build(&spec).0);
    let (mut got, report) = read_all(&path);
    assert!(report.is_clean(), "{report}");
    let mut want = plain;
    got.sort_by_key(|m| m.1);
    want.sort_by_key(|m| m.1);
    assert_eq!(got, want);
}

#[cfg(not(feature = "lz4"))]
#[test]
fn lz4_chunks_are_reported_without_the_feature() {
    let mut spec = scans_and_poses(2, 4);
    spec.compression = |_| "lz4";
    let tmp = tempfile::tempdir().expect("tmp");
    let path = write(tmp.path(), "lz4.bag", &build(&spec).0);
    let (got, report) = read_all(&path);
    assert!(got.is_empty());
    assert!(kinds(&report).contains(&IssueKind::UnsupportedCompression {
        compression: "lz4".into()
    }));
}

#[test]
fn garbage_is_not_a_bag_and_other_formats_say_why() {
    let tmp = tempfile::tempdir().expect("tmp");
    let garbage: Vec<u8> = (0..4000u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
        .collect();
    for (name, bytes) in [
        ("garbage.bag", garbage.as_slice()),
        ("empty.bag", b"".as_slice()),
        ("old.bag", b"#ROSRECORD V1.2\nsomething".as_slice()),
    ] {
        let p = write(tmp.path(), name, bytes);
        match BagReader::open(&p) {
            Err(BagError::NotABag { reason, .. }) => {
                if name == "old.bag" {
                    assert!(reason.contains("only format 2.0"), "{reason}");
                }
            }
            other => panic!("{name}: {other:?}"),
        }
    }
    // The magic and then garbage: a (damaged, empty) ROS 1 bag, not a panic.
    let mut b = MAGIC.to_vec();
    b.extend_from_slice(&garbage);
    let p = write(tmp.path(), "magic_then_garbage.bag", &b);
    let (got, report) = read_all(&p);
    assert!(got.is_empty());
    assert!(kinds(&report).contains(&IssueKind::Garbage), "{report}");
}

#[test]
fn garbage_over_a_chunk_header_resyncs_at_the_next_record() {
    let mut spec = scans_and_poses(6, 8);
    spec.per_chunk = 4;
    let (mut bytes, layout) = build(&spec);
    let tmp = tempfile::tempdir().expect("tmp");
    let all = intact(&spec, tmp.path());
    // Overwrite the second chunk's header (its length and fields).
    let at = layout.chunk_offsets[1];
    for b in &mut bytes[at..at + 30] {
        *b = 0xff;
    }
    let path = write(tmp.path(), "garbage.bag", &bytes);
    let (got, report) = read_all(&path);
    assert!(kinds(&report).contains(&IssueKind::Garbage), "{report}");
    // The first and third chunks, and (uncompressed) the records inside the damaged one.
    assert_eq!(got.len(), all.len(), "{report}");
    for m in &got {
        assert!(all.contains(m));
    }
}

/// The data length field of the chunk record at `chunk` in `bytes`.
fn chunk_data_len_at(bytes: &[u8], chunk: usize) -> usize {
    let hl = u32::from_le_bytes(bytes[chunk..chunk + 4].try_into().expect("4 bytes")) as usize;
    chunk + 4 + hl
}

#[test]
fn a_chunk_whose_length_is_damaged_does_not_cost_the_chunks_after_it() {
    let mut spec = scans_and_poses(6, 8);
    spec.per_chunk = 4;
    let (good, layout) = build(&spec);
    let tmp = tempfile::tempdir().expect("tmp");
    let all = intact(&spec, tmp.path());
    let at = chunk_data_len_at(&good, layout.chunk_offsets[1]);
    let len = u32::from_le_bytes(good[at..at + 4].try_into().expect("4 bytes"));
    // Past the end of the file, and a little too long (into the next records).
    for wrong in [u32::MAX - 7, len + 200, len + 1] {
        let mut bytes = good.clone();
        bytes[at..at + 4].copy_from_slice(&wrong.to_le_bytes());
        let path = write(tmp.path(), "len.bag", &bytes);
        let (got, report) = read_all(&path);
        assert!(!report.is_clean(), "{wrong}");
        assert_eq!(got.len(), all.len(), "{wrong}: {report}");
        for m in &got {
            assert!(all.contains(m), "{wrong}");
        }
    }
}

#[test]
fn resynchronising_over_hostile_bytes_stays_fast() {
    // Every offset looks like the start of a chunk header that never quite parses.
    let mut bytes = MAGIC.to_vec();
    while bytes.len() < 3 << 20 {
        bytes.extend_from_slice(&[8, 0, 0, 0, 4, 0, 0, 0, b'o', b'p', b'=', 5]);
    }
    let tmp = tempfile::tempdir().expect("tmp");
    let path = write(tmp.path(), "hostile.bag", &bytes);
    let t = std::time::Instant::now();
    let (got, report) = read_all(&path);
    assert!(got.is_empty());
    assert!(!report.is_clean());
    assert!(t.elapsed().as_secs_f64() < 10.0, "{:?}", t.elapsed());
}

/// `SWAN_BAG_WRITE_ROS1_SEED=<file>` writes the small ROS 1 bag the fuzz target starts from
/// (`fuzz/seeds/swan_ros1.bag`); otherwise does nothing.
#[test]
fn write_fuzz_seed_on_request() {
    if let Some(p) = std::env::var_os("SWAN_BAG_WRITE_ROS1_SEED") {
        let mut spec = scans_and_poses(3, 6);
        spec.per_chunk = 2;
        std::fs::write(p, build(&spec).0).expect("write seed");
    }
}

#[test]
fn data_that_does_not_match_its_definition_is_reported_per_topic() {
    let mut spec = scans_and_poses(3, 8);
    spec.conns.push(Conn {
        id: 2,
        topic: "/bad".into(),
        ty: "test_msgs/Pair".into(),
        def: "float64 a\nfloat64 b\n".into(),
        latching: false,
    });
    spec.conns.push(Conn {
        id: 3,
        topic: "/unparseable".into(),
        ty: "test_msgs/Odd".into(),
        def: "Missing thing\n".into(),
        latching: false,
    });
    for (i, conn) in [(0u64, 2u32), (1, 2), (2, 3), (3, 9)] {
        spec.msgs.push(Msg {
            conn,
            t: T0 + 10_000_000_000 + i,
            data: vec![1, 2, 3],
        });
    }
    spec.per_chunk = 100;
    let tmp = tempfile::tempdir().expect("tmp");
    let path = write(tmp.path(), "bad.bag", &build(&spec).0);
    let (got, report) = read_all(&path);
    assert_eq!(got.len(), 6, "{report}");
    let ks = kinds(&report);
    assert!(
        ks.iter().any(
            |k| matches!(k, IssueKind::Ros1Conversion { topic, messages: 2, reason, .. }
            if topic == "/bad" && reason.contains("ROS 1 data ends"))
        ),
        "{report}"
    );
    assert!(
        ks.iter().any(
            |k| matches!(k, IssueKind::Ros1Conversion { topic, messages: 1, reason, .. }
            if topic == "/unparseable" && reason.contains("definition unusable"))
        ),
        "{report}"
    );
    assert!(
        ks.iter().any(
            |k| matches!(k, IssueKind::BadRecord { opcode: 0x07, reason }
            if reason.contains("/unparseable"))
        ),
        "{report}"
    );
    assert!(
        ks.contains(&IssueKind::UnknownChannel {
            channel_id: 9,
            messages: 1
        }),
        "{report}"
    );
}

#[test]
fn recover_turns_a_ros1_bag_into_a_rosbag2_mcap_bag() {
    let tmp = tempfile::tempdir().expect("tmp");
    let src = write(tmp.path(), "src.bag", &build(&scans_and_poses(5, 20)).0);
    let dst = tmp.path().join("converted");
    let (meta, report) =
        swan_bag::recover(&src, &dst, swan_bag::WriterOptions::default()).expect("recover");
    assert!(report.is_clean(), "{report}");
    assert_eq!(meta.message_count, 10);
    let mut r = BagReader::open(&dst).expect("open converted");
    assert_eq!(r.storage_identifier(), "mcap");
    let scans: Vec<LaserScan> = r
        .messages(&Filter::all().topics(["/right_scan"]))
        .map(|m| m.decode().expect("decode"))
        .collect();
    assert_eq!(scans, (0..5).map(|i| scan(i, 20)).collect::<Vec<_>>());
    let c = r
        .connections()
        .into_iter()
        .find(|c| c.topic == "/leg_cluster_positions")
        .expect("poses");
    assert_eq!(c.definition, PoseArray::definition());
}

fn sample() -> (Spec, Vec<u8>) {
    let mut spec = scans_and_poses(3, 5);
    spec.per_chunk = 2;
    let bytes = build(&spec).0;
    (spec, bytes)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Whatever bytes are overwritten or cut off, opening and reading never panics, and a
    /// cut alone never yields a message that was not written.
    #[test]
    fn damaged_ros1_bags_never_panic(
        cut in proptest::option::of(0usize..10_000),
        edits in proptest::collection::vec((0usize..10_000, any::<u8>()), 0..10),
    ) {
        let (spec, good) = sample();
        let tmp = tempfile::tempdir().expect("tmp");
        let all = intact(&spec, tmp.path());
        let mut bytes = good.clone();
        for (at, v) in &edits {
            let n = bytes.len();
            bytes[at % n] = *v;
        }
        if let Some(c) = cut {
            bytes.truncate(c % (good.len() + 1));
        }
        let path = write(tmp.path(), "bad.bag", &bytes);
        if let Ok(mut r) = BagReader::open(&path) {
            let _ = r.info().to_string();
            let mut it = r.messages(&Filter::all());
            for m in it.by_ref() {
                let _ = m.decode::<LaserScan>();
                let _ = m.decode::<PoseArray>();
                if edits.is_empty() {
                    let key = (m.topic().to_owned(), m.log_time.nanos, m.data().to_vec());
                    prop_assert!(all.contains(&key));
                }
            }
            let _ = it.report().to_string();
        }
    }

    /// Any scan survives ROS 1 serialization and conversion byte for byte.
    #[test]
    fn any_laser_scan_converts_to_the_cdr_ros2_would_send(
        ranges in proptest::collection::vec(any::<f32>(), 0..40),
        intensities in proptest::collection::vec(any::<f32>(), 0..40),
        frame in "[a-z_/]{0,12}",
        sec in any::<i32>(),
        nanosec in 0u32..1_000_000_000,
        seq in any::<u32>(),
    ) {
        let want = LaserScan {
            header: Header::new(RosTime::new(sec, nanosec), frame),
            ranges,
            intensities,
            ..scan(0, 0)
        };
        let spec = Spec::new(
            vec![scan_conn(0, "/scan")],
            vec![Msg { conn: 0, t: T0, data: ros1_scan(seq, &want) }],
        );
        let tmp = tempfile::tempdir().expect("tmp");
        let path = write(tmp.path(), "one.bag", &build(&spec).0);
        let mut r = BagReader::open(&path).expect("open");
        let msgs: Vec<_> = r.messages(&Filter::all()).collect();
        prop_assert_eq!(msgs.len(), 1);
        let cdr = swan_msgs::encode(&want);
        prop_assert_eq!(msgs[0].data(), cdr.as_slice());
    }
}

// ---------------------------------------------------------------------------------------
// The real recordings (outside the repository; skipped where absent).

fn real_dir() -> Option<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/real_lidar");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "note: {} not found; real ROS 1 bags not checked",
            dir.display()
        );
        None
    }
}

#[test]
fn real_ros1_bags_read_completely() {
    let Some(dir) = real_dir() else {
        return;
    };
    const fn labels(n: u64) -> [(&'static str, u64); 3] {
        [
            ("/leg_cluster_positions", n),
            ("/training_scan", n),
            ("/visualization_marker_array", n),
        ]
    }
    const LABELS_1: [(&str, u64); 3] = labels(197);
    const LABELS_2: [(&str, u64); 3] = labels(83);
    const LABELS_3: [(&str, u64); 3] = labels(175);
    const LABELS_4: [(&str, u64); 3] = labels(295);
    // Counts per topic, from an independent walk of the files' records.
    let expected: &[(&str, &[(&str, u64)])] = &[
        ("demo_simple.bag", &[("/scan", 1265)]),
        (
            "negative_2.bag",
            &[
                ("/left_scan", 435),
                ("/rear_scan", 435),
                ("/right_scan", 434),
            ],
        ),
        ("positive_1.bag", &[("/right_scan", 400)]),
        ("positive_2.bag", &[("/right_scan", 243)]),
        ("positive_3.bag", &[("/right_scan", 345)]),
        ("positive_4.bag", &[("/right_scan", 307)]),
        ("positive_1_labels.bag", &LABELS_1),
        ("positive_2_labels.bag", &LABELS_2),
        ("positive_3_labels.bag", &LABELS_3),
        ("positive_4_labels.bag", &LABELS_4),
    ];
    for (name, counts) in expected {
        let path = dir.join(name);
        if !path.exists() {
            eprintln!("note: {} absent, skipped", path.display());
            continue;
        }
        let mut r = BagReader::open(&path).expect("open real bag");
        assert!(r.report().is_clean(), "{name}: {}", r.report());
        let info = r.info();
        eprintln!(
            "{name}: {} messages, {:.3} s",
            info.message_count,
            info.duration_s()
        );
        for t in &info.topics {
            eprintln!("  {} | {} | {}", t.name, t.type_name, t.message_count);
        }
        for (topic, n) in *counts {
            let t = info
                .topics
                .iter()
                .find(|t| t.name == *topic)
                .unwrap_or_else(|| panic!("{name}: no topic {topic}"));
            assert_eq!(t.message_count, *n, "{name} {topic}");
        }
        let mut read: BTreeMap<String, u64> = BTreeMap::new();
        let mut last = i64::MIN;
        let mut most_poses = 0;
        // ROS 1's Marker lacks the fields ROS 2 added: converted, but not swan_msgs' layout.
        let mut markers = [0usize; 2];
        let mut it = r.messages(&Filter::all());
        for m in it.by_ref() {
            assert!(m.log_time.nanos >= last, "{name}: out of order");
            last = m.log_time.nanos;
            *read.entry(m.topic().to_owned()).or_default() += 1;
            match m.connection.type_name.as_str() {
                "sensor_msgs/msg/LaserScan" => {
                    let s: LaserScan = m.decode().expect("decode scan");
                    let demo = *name == "demo_simple.bag";
                    assert_eq!(s.ranges.len(), if demo { 512 } else { 768 }, "{name}");
                    assert_eq!(s.range_max, if demo { 5.6 } else { 11.0 }, "{name}");
                    assert!((s.angle_increment - 0.352f32.to_radians()).abs() < 1e-5);
                    let frame = match m.topic() {
                        "/scan" => "laser".to_owned(),
                        "/training_scan" => "right_laser".to_owned(),
                        t => format!("{}_laser", t[1..].trim_end_matches("_scan")),
                    };
                    assert_eq!(s.header.frame_id, frame, "{name}");
                    if *name == "positive_1.bag" && read[m.topic()] == 1 {
                        // Values of the first scan, from an independent walk of the file.
                        assert_eq!(s.header.stamp, RosTime::new(1_393_615_837, 162_502_250));
                        assert_eq!(&s.ranges[..3], &[0.16f32, 0.16, 0.196]);
                        assert_eq!(s.ranges[767], 0.414f32);
                        assert!(s.intensities.is_empty());
                    }
                }
                "geometry_msgs/msg/PoseArray" => {
                    let p: PoseArray = m.decode().expect("decode poses");
                    assert_eq!(p.header.frame_id, "right_laser");
                    if *name == "positive_1_labels.bag" && most_poses == 0 && !p.poses.is_empty() {
                        // The first labelled leg, from an independent walk of the file.
                        assert_eq!(p.poses.len(), 1);
                        let a = p.poses[0].position;
                        assert_eq!(
                            (a.x, a.y, a.z),
                            (1.9888832569122314, 0.09764283150434494, 0.0)
                        );
                    }
                    most_poses = most_poses.max(p.poses.len());
                }
                "visualization_msgs/msg/MarkerArray" => {
                    let ok = m
                        .decode::<swan_msgs::visualization_msgs::MarkerArray>()
                        .is_ok();
                    markers[usize::from(!ok)] += 1;
                }
                _ => {}
            }
        }
        assert!(it.report().is_clean(), "{name}: {}", it.report());
        if most_poses > 0 {
            eprintln!("  at most {most_poses} poses in one PoseArray");
        }
        if markers != [0, 0] {
            eprintln!(
                "  MarkerArray: {} decode as swan_msgs' (ROS 2) layout, {} do not",
                markers[0], markers[1]
            );
        }
        let listed: BTreeMap<String, u64> = info
            .topics
            .iter()
            .map(|t| (t.name.clone(), t.message_count))
            .collect();
        assert_eq!(read, listed, "{name}");
    }
}
