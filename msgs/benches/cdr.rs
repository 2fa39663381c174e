//! CDR encode + decode of a 1080-beam LaserScan (a 270 deg lidar at 0.25 deg): the hottest
//! message of the stack, two lidars at 10 Hz each. Goal: encode + decode under 5 us.
//!
//! Each case runs twice: wall time (criterion's default) and this thread's CPU time
//! (`*_cpu_time`), which on a shared, loaded machine leaves out the time the benchmark
//! thread was descheduled and so is the figure to compare against the goal there.

use std::hint::black_box;

use cpu_time::ThreadTime;
use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main};
use swan_msgs::builtin_interfaces::Time;
use swan_msgs::sensor_msgs::LaserScan;
use swan_msgs::std_msgs::Header;
use swan_msgs::{decode, encode, encode_into};

const BEAMS: usize = 1080;

fn scan() -> LaserScan {
    let angle_min = -135f32.to_radians();
    let angle_increment = 0.25f32.to_radians();
    LaserScan {
        header: Header::new(Time::new(1_700_000_000, 123_456_789), "laser_front"),
        angle_min,
        angle_max: angle_min + angle_increment * (BEAMS - 1) as f32,
        angle_increment,
        time_increment: 0.1 / BEAMS as f32,
        scan_time: 0.1,
        range_min: 0.05,
        range_max: 30.0,
        // Deterministic, varied ranges (no RNG needed): a room with a few close returns.
        ranges: (0..BEAMS)
            .map(|i| 2.0 + 8.0 * ((i as f32) * 0.013).sin().abs())
            .collect(),
        intensities: (0..BEAMS).map(|i| (i % 255) as f32).collect(),
    }
}

fn bench(c: &mut Criterion) {
    let msg = scan();
    let bytes = encode(&msg);
    let mut group = c.benchmark_group("laser_scan_1080");
    group.throughput(Throughput::Bytes(bytes.len() as u64));
    group.bench_function("encode", |b| b.iter(|| encode(black_box(&msg))));
    let mut buf = Vec::with_capacity(bytes.len());
    group.bench_function("encode_into_reused_buffer", |b| {
        b.iter(|| encode_into(black_box(&msg), &mut buf))
    });
    group.bench_function("decode", |b| {
        b.iter(|| decode::<LaserScan>(black_box(&bytes)))
    });
    group.bench_function("encode_decode", |b| {
        b.iter(|| decode::<LaserScan>(&encode(black_box(&msg))))
    });
    cpu_bench(&mut group, "encode_cpu_time", || {
        black_box(encode(black_box(&msg)));
    });
    cpu_bench(&mut group, "decode_cpu_time", || {
        black_box(decode::<LaserScan>(black_box(&bytes)).ok());
    });
    // Reference: the same bytes through cdr-encoding's deserializer (what ros2-client uses).
    cpu_bench(&mut group, "decode_with_cdr_encoding_cpu_time", || {
        black_box(
            cdr_encoding::from_bytes::<LaserScan, byteorder::LittleEndian>(black_box(&bytes[4..]))
                .ok(),
        );
    });
    cpu_bench(&mut group, "encode_decode_cpu_time", || {
        black_box(decode::<LaserScan>(&encode(black_box(&msg))).ok());
    });
    group.finish();
}

fn cpu_bench(group: &mut BenchmarkGroup<'_, WallTime>, name: &str, mut f: impl FnMut()) {
    group.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let start = ThreadTime::now();
            for _ in 0..iters {
                f();
            }
            start.elapsed()
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
