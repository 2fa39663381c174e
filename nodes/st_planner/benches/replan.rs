//! One replan in a scene-2 situation (paper: open, obstacle-free, 31 pedestrians): 31 people
//! within 10 m of the robot, a local goal 6-10 m ahead, an open analytic field and an open
//! costmap for the front end.
//!
//! - `replan/cold`: a fresh planner's first plan (front end + optimisation).
//! - `replan/warm`: a replan triggered by new weights 0.1 s into the previous plan (shifted
//!   warm start).
//!
//! Besides criterion's medians, the bench prints the median and p99 of warm and cold replans
//! over 200 different scenes, since criterion reports no tail percentiles.

use criterion::{BatchSize, Criterion, criterion_group};
use std::hint::black_box;
use std::time::Instant;
use swan_common::{DVec2, GridMap, Person, PlannerWeights, Pose2, Time};
use swan_st_planner::fields::{ShapeField, rasterize};
use swan_st_planner::{Goal, Planner, PlannerInput, PlannerState, RobotState, StPlannerParams};

/// Deterministic xorshift so the bench needs no RNG crate.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

struct Scene {
    people: Vec<Person>,
    goal: Goal,
    robot: RobotState,
}

fn scene(seed: u64) -> Scene {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ (seed.wrapping_mul(0x2545_F491_4F6C_DD1D) | 1));
    let goal_dist = rng.range(6.0, 10.0);
    let goal_dir = rng.range(-0.5, 0.5);
    let mut people = Vec::new();
    while people.len() < 31 {
        let p = DVec2::new(rng.range(-10.0, 10.0), rng.range(-10.0, 10.0));
        // Within 10 m, and not already touching the robot.
        if p.length() > 10.0 || p.length() < 1.8 {
            continue;
        }
        let heading = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
        let speed = rng.range(0.3, 1.3);
        people.push(Person {
            id: people.len() as u64,
            position_m: p,
            velocity_mps: DVec2::from_angle(heading) * speed,
            radius_m: 0.3,
            reliability: 1.0,
        });
    }
    Scene {
        people,
        goal: Goal::stop_at(DVec2::from_angle(goal_dir) * goal_dist),
        robot: RobotState {
            pose: Pose2::new(0.0, 0.0, 0.0),
            velocity_mps: DVec2::new(0.6, 0.0),
            acceleration_mps2: DVec2::ZERO,
        },
    }
}

fn input<'a>(
    s: &'a Scene,
    field: &'a ShapeField,
    grid: &'a GridMap<i8>,
    now: Time,
    weights: Option<PlannerWeights>,
) -> PlannerInput<'a> {
    PlannerInput {
        now,
        robot: s.robot,
        goal: Some(s.goal),
        people: &s.people,
        people_stamp: now,
        field,
        costmap: Some(grid),
        weights,
    }
}

fn warm_state(
    params: &StPlannerParams,
    s: &Scene,
    field: &ShapeField,
    grid: &GridMap<i8>,
) -> PlannerState {
    let mut state = PlannerState::default();
    let _ = Planner::update(params, &mut state, input(s, field, grid, Time::ZERO, None));
    state
}

/// The robot 0.1 s into the plan, exactly on it.
fn advanced(s: &Scene, state: &PlannerState) -> Scene {
    let mut robot = s.robot;
    if let Some(tr) = state.trajectory() {
        let st = tr.eval_rel(0.1);
        robot.pose = Pose2::new(
            st.position_m.x,
            st.position_m.y,
            st.velocity_mps.y.atan2(st.velocity_mps.x),
        );
        robot.velocity_mps = st.velocity_mps;
        robot.acceleration_mps2 = st.acceleration_mps2;
    }
    Scene {
        people: s
            .people
            .iter()
            .map(|p| Person {
                position_m: p.predict(0.1),
                ..p.clone()
            })
            .collect(),
        goal: s.goal,
        robot,
    }
}

const NEW_WEIGHTS: PlannerWeights = PlannerWeights {
    w_time: 1.2,
    w_feasibility: 0.9,
    w_yaw_rate: 1.1,
    w_static: 1.0,
    w_dynamic: 1.3,
};

fn percentiles(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.99), v[v.len() - 1])
}

fn tail_report(params: &StPlannerParams, field: &ShapeField, grid: &GridMap<i8>) {
    let mut warm = Vec::new();
    let mut cold = Vec::new();
    let mut iters = Vec::new();
    let mut failures = 0;
    for seed in 0..200 {
        let s = scene(seed);
        let t0 = Instant::now();
        let state = warm_state(params, &s, field, grid);
        cold.push(t0.elapsed().as_secs_f64() * 1e3);
        let s2 = advanced(&s, &state);
        let mut st = state.clone();
        let t0 = Instant::now();
        let out = Planner::update(
            params,
            &mut st,
            input(
                &s2,
                field,
                grid,
                Time::from_secs_f64(0.1),
                Some(NEW_WEIGHTS),
            ),
        );
        warm.push(t0.elapsed().as_secs_f64() * 1e3);
        iters.push(out.status.iterations as f64);
        if !out.status.success {
            failures += 1;
            eprintln!("seed {seed}: warm replan failed: {}", out.status.message());
        }
    }
    let (wm, w99, wmax) = percentiles(warm);
    let (cm, c99, cmax) = percentiles(cold);
    let (im, i99, _) = percentiles(iters);
    eprintln!(
        "scene-2 over 200 scenes: warm median {wm:.2} ms, p99 {w99:.2} ms, max {wmax:.2} ms; \
         cold median {cm:.2} ms, p99 {c99:.2} ms, max {cmax:.2} ms; \
         warm iterations median {im}, p99 {i99}; failed warm replans {failures}"
    );
}

fn bench(c: &mut Criterion) {
    let params = StPlannerParams::default();
    let field = ShapeField::open();
    let grid = rasterize(&field, DVec2::new(-12.0, -12.0), 0.1, 240, 240);
    let s = scene(7);
    let mut g = c.benchmark_group("replan");
    g.bench_function("cold", |b| {
        b.iter(|| {
            let mut state = PlannerState::default();
            black_box(Planner::update(
                &params,
                &mut state,
                input(&s, &field, &grid, Time::ZERO, None),
            ))
        })
    });
    let state = warm_state(&params, &s, &field, &grid);
    let s2 = advanced(&s, &state);
    g.bench_function("warm", |b| {
        b.iter_batched(
            || state.clone(),
            |mut st| {
                black_box(Planner::update(
                    &params,
                    &mut st,
                    input(
                        &s2,
                        &field,
                        &grid,
                        Time::from_secs_f64(0.1),
                        Some(NEW_WEIGHTS),
                    ),
                ))
            },
            BatchSize::SmallInput,
        )
    });
    g.finish();
    tail_report(&params, &field, &grid);
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
