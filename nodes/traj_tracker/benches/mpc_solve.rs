//! One MPC solve (goal: median under 1 ms on one core), one whole tracker cycle, and what an
//! approach after an obstacle stop adds to a cycle (the bisection for the clear speed).
//! Each is timed twice: wall clock, and this thread's on-CPU time (`*_cpu_time`), which on a
//! machine shared with other jobs leaves out the time spent descheduled.
//!
//! `cargo bench -p swan-traj-tracker --bench mpc_solve`

use cpu_time::ThreadTime;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use swan_common::{DVec2, PolyTrajectory, Pose2, Time};
use swan_traj_tracker::model::{Input, NX, State};
use swan_traj_tracker::safety::{self, ZoneMotion};
use swan_traj_tracker::tracker::{ObstaclePoints, Odometry, TrackerInput, TrackerState, update};
use swan_traj_tracker::{Mpc, RefPoint, TrajTrackerParams, reference, scenarios};

/// The S-curve at 1 m/s, sampled mid-bend, with the robot slightly off the reference.
fn problem(
    params: &TrajTrackerParams,
) -> (PolyTrajectory, State, Vec<RefPoint>, Vec<State>, Vec<Input>) {
    let traj = scenarios::s_curve(Pose2::IDENTITY, 1.0, 0.4, 8.0, 2.0, 1.0).expect("trajectory");
    let n = params.horizon();
    let mut refs = Vec::new();
    reference::sample(params, &traj, 3.0, params.mpc.step_s, n + 1, 0.0, &mut refs);
    let r0 = refs[0];
    let off = r0.position_m + DVec2::new(-r0.yaw_rad.sin(), r0.yaw_rad.cos()) * 0.05;
    let x0 = [
        off.x,
        off.y,
        r0.yaw_rad + 0.05,
        0.95,
        r0.turn,
        0.95,
        r0.turn,
    ];
    let lin_x: Vec<State> = refs[..n]
        .iter()
        .map(|r| {
            [
                r.position_m.x,
                r.position_m.y,
                r.yaw_rad,
                r.speed_mps,
                r.turn,
                r.speed_mps,
                r.turn,
            ]
        })
        .collect();
    let lin_u = vec![[0.0; 2]; n];
    assert_eq!(x0.len(), NX);
    (traj, x0, refs, lin_x, lin_u)
}

/// Registers `f` twice: timed by the wall clock and by this thread's CPU time.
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

fn bench(c: &mut Criterion) {
    let params = TrajTrackerParams::default();
    let (traj, x0, refs, lin_x, lin_u) = problem(&params);

    // As in operation: the solver object is kept and its data updated in place.
    let mut mpc = Mpc::new(&params);
    wall_and_cpu(c, "mpc_solve_n20", || {
        let sol = mpc
            .solve(&params, black_box(&x0), &refs, &lin_x, &lin_u)
            .expect("solves");
        black_box(sol.inputs[0]);
    });
    // What the reuse saves: a new solver (allocation, symbolic factorisation) every solve.
    wall_and_cpu(c, "mpc_solve_n20_rebuilt", || {
        let mut fresh = Mpc::new(&params);
        let sol = fresh
            .solve(&params, black_box(&x0), &refs, &lin_x, &lin_u)
            .expect("solves");
        black_box(sol.inputs[0]);
    });

    // A whole cycle: inputs, reference, MPC and the obstacle zone over two lidars' worth of
    // points (720, a ring 3 m out: none in the zone, all of them checked), on the S-curve.
    let points: Vec<DVec2> = (0..720)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 720.0;
            DVec2::new(3.0 * a.cos(), 3.0 * a.sin())
        })
        .collect();
    // The approach's bisection over the same points plus a jamb edge 0.5 m past the bumper,
    // on a gentle arc: the zone is checked about ten times.
    let mut with_jamb = points.clone();
    let front = params.safety.footprint.front_m;
    with_jamb.extend((0..20).map(|i| DVec2::new(front + 0.5, -0.5 + 0.05 * i as f64)));
    let arc = ZoneMotion {
        speed_mps: 1.0,
        curvature_1pm: 0.3,
        yaw_rate_radps: 0.0,
    };
    // As the tracker approaches: without the near-field cone.
    let approach = params.safety.approach_zone();
    let probe = safety::clear_speed_mps(&approach, &arc, 1.1, 0.05, &with_jamb);
    assert!(probe > 0.0 && probe < 1.1, "the jamb must limit the speed");
    wall_and_cpu(c, "approach_clear_speed_740_points", || {
        black_box(safety::clear_speed_mps(
            &approach,
            &arc,
            1.1,
            0.05,
            black_box(&with_jamb),
        ));
    });

    let mut state = TrackerState::new();
    let mut t = 3.0;
    let mut cycle: u64 = 0;
    let dt = params.period_s();
    wall_and_cpu(c, "tracker_update_720_points", || {
        let now = Time::from_secs_f64(t);
        // Resent every 0.5 s, as the planner replans: never stale.
        let send = cycle.is_multiple_of(25);
        cycle += 1;
        let ref_now = traj.eval(now);
        let v = ref_now.velocity_mps;
        let obs = ObstaclePoints {
            stamp: now,
            points_m: points.clone(),
            covers_behind: true,
        };
        let out = update(
            &params,
            &mut state,
            TrackerInput {
                now,
                odom: Some(Odometry {
                    stamp: now,
                    pose: Pose2::new(ref_now.position_m.x, ref_now.position_m.y, v.y.atan2(v.x)),
                    speed_mps: v.length(),
                    yaw_rate_radps: 0.0,
                }),
                trajectory: send.then(|| traj.clone()),
                obstacles: Some(&obs),
                people: None,
            },
        );
        assert!(
            out.debug.solve.is_some(),
            "the benchmark must measure tracking cycles"
        );
        t += dt;
        if t > 15.0 {
            t = 3.0;
            cycle = 0;
            state = TrackerState::new();
        }
        black_box(out.cmd_vel);
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
