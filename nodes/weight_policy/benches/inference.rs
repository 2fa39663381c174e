//! One policy inference on one intra-op thread, as the node runs it at 1 Hz: the shipped model
//! (`train/models/weight_policy.onnx`) when it is there, else `SWAN_POLICY_MODEL`, else the
//! untrained fixture with the paper's architecture. Goal: under 1 ms. Needs the ONNX Runtime
//! library (`ORT_DYLIB_PATH`, or the cached test environment: tools/python-env.sh).
//! Besides criterion's wall-clock figure it prints this thread's on-CPU time per inference
//! (on a machine shared with other jobs, wall time includes time spent descheduled).

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::Instant;
use swan_local_maps::TENSOR_LEN;
use swan_weight_policy::Policy;

fn model() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    if let Some(p) = std::env::var_os("SWAN_POLICY_MODEL") {
        return PathBuf::from(p);
    }
    let shipped = root.join("train/models/weight_policy.onnx");
    if shipped.is_file() {
        return shipped;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/paper_arch_untrained.onnx")
}

fn thread_cpu_s() -> f64 {
    // CLOCK_THREAD_CPUTIME_ID through /proc would be slow; cpu-time is not a dependency here,
    // so read the thread's schedstat (nanoseconds on CPU), which Linux always has.
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

fn bench(c: &mut Criterion) {
    let path = model();
    let mut policy = match Policy::load(&path, None) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("inference bench: cannot load {}: {e}", path.display());
            std::process::exit(1);
        }
    };
    // A busy observation: a wall band, a plan, two people.
    let mut maps = vec![0.0f32; TENSOR_LEN];
    for (i, v) in maps.iter_mut().enumerate() {
        let (ch, row, col) = (i / 2500, (i / 50) % 50, i % 50);
        *v = match ch {
            0 if row < 4 => 0.5,
            0 if row == 25 && col > 25 => 1.0,
            1 if (row as i32 - 30).pow(2) + (col as i32 - 35).pow(2) < 9 => 0.5,
            1 if row == 30 && (35..45).contains(&col) => 1.0,
            _ => 0.0,
        };
    }
    let state = [0.6f32, 0.1, 0.98, 0.17, 0.2];
    // Warm up, then the on-CPU and wall figures over a fixed count.
    for _ in 0..20 {
        black_box(policy.infer(&maps, &state).expect("inference"));
    }
    let n = 500;
    let (cpu0, wall0) = (thread_cpu_s(), Instant::now());
    for _ in 0..n {
        black_box(policy.infer(&maps, &state).expect("inference"));
    }
    let cpu = (thread_cpu_s() - cpu0) / f64::from(n);
    let wall = wall0.elapsed().as_secs_f64() / f64::from(n);
    println!(
        "weight policy inference ({}, 1 intra-op thread, runtime {}): {:.3} ms wall, {:.3} ms on-CPU per inference (mean of {n}; goal < 1 ms)",
        path.display(),
        policy.runtime_library().display(),
        wall * 1e3,
        cpu * 1e3
    );
    c.bench_function("policy_inference_1_thread", |b| {
        b.iter(|| black_box(policy.infer(black_box(&maps), &state).expect("inference")))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
