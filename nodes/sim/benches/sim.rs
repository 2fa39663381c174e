//! Simulated seconds per wall second: the whole simulator (physics 50 Hz, contacts and
//! odometry 50 Hz, both lidars at 10 Hz with 541 beams), and one lidar scan alone.
//! Criterion reports the wall time of one simulated second; real-time factor = 1 s / that.

use cpu_time::ThreadTime;
use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use std::hint::black_box;
use std::path::Path;
use swan_common::Time;
use swan_sim::lidar::{Lidar, LidarParams};
use swan_sim::robot::Command;
use swan_sim::scenes;
use swan_sim::sim::{Sim, SimParams};
use swan_sim::world::World;

fn bench_scene(c: &mut Criterion, name: &str, text: &str) {
    let world = World::from_yaml(text, Path::new(name)).expect("scene");
    let sim = Sim::new(SimParams::default(), world).expect("sim");
    let mut state = sim.reset(7);
    // Warm the crowd up so people are spread along their routes and walking.
    for _ in 0..50 {
        sim.step(&mut state, Command::STOP, 0.1).expect("step");
    }
    let mut i = 0u64;
    let mut one_second = move || {
        for _ in 0..10 {
            i += 1;
            let cmd = Command {
                speed_mps: 0.8,
                steer_rad: 0.2 * ((i as f64) * 0.05).sin(),
            };
            let out = sim.step(&mut state, cmd, 0.1).expect("step");
            black_box(out);
        }
        // Keep the run in a busy, representative state rather than a finished episode.
        if state.episode.status != swan_sim::sim::EpisodeStatus::Running {
            state = sim.reset(i);
        }
    };
    wall_and_cpu(c, &format!("sim_1s/{name}"), &mut one_second);
}

/// Registers `f` twice: timed by the wall clock, and by this thread's CPU time (`_cpu_time`),
/// which on a machine shared with other jobs is the figure that means something.
fn wall_and_cpu(c: &mut Criterion, name: &str, mut f: impl FnMut()) {
    c.bench_function(name, |b| b.iter(&mut f));
    c.bench_function(&format!("{name}_cpu_time"), |b| {
        b.iter_custom(|iters| {
            let t0 = ThreadTime::now();
            for _ in 0..iters {
                f();
            }
            t0.elapsed()
        })
    });
}

fn bench_lidar(c: &mut Criterion) {
    let world = World::from_yaml(scenes::TRAINING, Path::new("training")).expect("scene");
    let sim = Sim::new(SimParams::default(), world.clone()).expect("sim");
    let mut state = sim.reset(7);
    sim.step(&mut state, Command::STOP, 5.0).expect("step");
    let lidar = Lidar::new(LidarParams::default_front());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let pose = state.robot.pose;
    wall_and_cpu(c, "lidar_scan_541/training", || {
        black_box(lidar.scan(&world, &state.crowd.people, &pose, &mut rng, Time::ZERO));
    });
}

fn benches(c: &mut Criterion) {
    bench_scene(c, "training", scenes::TRAINING);
    bench_scene(c, "test2_crowd", scenes::TEST2_CROWD);
    bench_scene(c, "test1_obstacles", scenes::TEST1_OBSTACLES);
    bench_scene(c, "test3_indoor", scenes::TEST3_INDOOR);
    bench_lidar(c);
}

criterion_group!(sim_benches, benches);
criterion_main!(sim_benches);
