//! Read-and-decode throughput of LaserScan-sized messages (1080 beams, 4.4 kB each) from a
//! zstd-compressed bag built inside the benchmark: open the bag, read every message in
//! log-time order and decode it with swan_msgs. Target: >= 200 MB/s of serialized messages.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use swan_bag::{BagReader, BagWriter, Filter, QosProfile, WriterOptions};
use swan_common::Time;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::std_msgs::Header;

const SCANS: usize = 6000;
const BEAMS: usize = 1080;

fn scan(i: usize) -> LaserScan {
    // Millimetre-quantised pseudo-random ranges: about as compressible as real lidar returns
    // (a smooth pattern would flatter the decompressor).
    let ranges = (0..BEAMS)
        .map(|b| {
            let mut x = (i * BEAMS + b) as u64 ^ 0x9E37_79B9_7F4A_7C15;
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            0.05 + (x % 30_000) as f32 * 0.001
        })
        .collect();
    LaserScan {
        header: Header {
            frame_id: "laser_front".into(),
            ..Default::default()
        },
        angle_min: -2.356,
        angle_max: 2.356,
        angle_increment: 4.712 / BEAMS as f32,
        time_increment: 0.0,
        scan_time: 0.025,
        range_min: 0.05,
        range_max: 30.0,
        ranges,
        intensities: Vec::new(),
    }
}

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let bag = dir.path().join("scans");
    let mut w = BagWriter::create(
        &bag,
        WriterOptions {
            sync_chunks: false,
            ..Default::default()
        },
    )
    .expect("create bag");
    let qos = [QosProfile::sensor_data()];
    for i in 0..SCANS {
        let t = Time::from_nanos(1_700_000_000_000_000_000 + i as i64 * 25_000_000);
        w.write("/scan_front", &qos, t, &scan(i)).expect("write");
    }
    w.close().expect("close");

    let size: u64 = std::fs::read_dir(&bag)
        .expect("ls")
        .flatten()
        .filter_map(|e| e.metadata().ok())
        .map(|m| m.len())
        .sum();
    let mut reader = BagReader::open(&bag).expect("open");
    let bytes: usize = reader
        .messages(&Filter::all())
        .map(|m| m.data().len())
        .sum();
    eprintln!("{SCANS} scans, {bytes} message bytes, bag {size} bytes on disk");
    let mut group = c.benchmark_group("read_decode");
    group.throughput(Throughput::Bytes(bytes as u64));
    group.sample_size(10);
    group.bench_function("laserscan_1080_zstd", |b| {
        b.iter(|| {
            let mut reader = BagReader::open(&bag).expect("open");
            let mut beams = 0usize;
            for m in reader.messages(&Filter::all()) {
                let s: LaserScan = m.decode().expect("decode");
                beams += s.ranges.len();
            }
            assert_eq!(beams, SCANS * BEAMS);
        })
    });
    // The same without decoding: what a player forwarding raw CDR pays.
    group.bench_function("laserscan_1080_zstd_raw", |b| {
        b.iter(|| {
            let mut reader = BagReader::open(&bag).expect("open");
            let n: usize = reader
                .messages(&Filter::all())
                .map(|m| m.data().len())
                .sum();
            assert_eq!(n, bytes);
        })
    });
    group.finish();
}

/// Recording cost: encode-free raw writes of the same scans into a new zstd bag, chunks
/// synced as on the robot. The paper's rates need about 0.6 MB/s (two scans at 40 Hz plus
/// odometry).
fn bench_write(c: &mut Criterion) {
    let scans: Vec<Vec<u8>> = (0..600).map(|i| swan_msgs::encode(&scan(i))).collect();
    let bytes: usize = scans.iter().map(Vec::len).sum();
    let tmp = tempfile::tempdir().expect("temp dir");
    let mut n = 0;
    let mut group = c.benchmark_group("write");
    group.throughput(Throughput::Bytes(bytes as u64));
    group.sample_size(10);
    group.bench_function("laserscan_1080_zstd_synced", |b| {
        b.iter(|| {
            n += 1;
            let mut w =
                BagWriter::create(tmp.path().join(format!("w{n}")), WriterOptions::default())
                    .expect("create");
            let id = w
                .add_topic(swan_bag::TopicSpec::for_message::<LaserScan>(
                    "/scan_front",
                    vec![QosProfile::sensor_data()],
                ))
                .expect("topic");
            for (i, s) in scans.iter().enumerate() {
                let t = Time::from_nanos(1_700_000_000_000_000_000 + i as i64 * 25_000_000);
                w.write_raw(id, t, t, s).expect("write");
            }
            w.close().expect("close");
        })
    });
    group.finish();
}

criterion_group!(benches, bench, bench_write);
criterion_main!(benches);
