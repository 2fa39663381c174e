//! Arbitrary input never panics and never yields a non-finite trajectory.

use proptest::prelude::*;
use swan_common::grid::occupancy;
use swan_common::{DVec2, GridMap, Person, PlannerWeights, Pose2, Time};
use swan_st_planner::fields::ShapeField;
use swan_st_planner::{Goal, Planner, PlannerInput, PlannerState, RobotState, StPlannerParams};

/// Mostly ordinary values, sometimes extreme or non-finite ones.
fn num(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => lo..hi,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-1e12),
        1 => Just(0.0),
    ]
}

fn vec2(lo: f64, hi: f64) -> impl Strategy<Value = DVec2> {
    (num(lo, hi), num(lo, hi)).prop_map(|(x, y)| DVec2::new(x, y))
}

fn person() -> impl Strategy<Value = Person> {
    (vec2(-10.0, 10.0), vec2(-2.0, 2.0), num(0.0, 1.0)).prop_map(|(p, v, r)| Person {
        id: 0,
        position_m: p,
        velocity_mps: v,
        radius_m: r,
        reliability: 1.0,
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Two cycles with random (possibly corrupt) robot state, goal, people, weights, costmap
    /// and clock: no panic; any trajectory returned validates.
    #[test]
    fn update_never_panics(
        pose in (num(-5.0, 5.0), num(-5.0, 5.0), num(-4.0, 4.0)),
        vel in vec2(-2.0, 2.0),
        acc in vec2(-3.0, 3.0),
        goal in prop::option::of((vec2(-12.0, 12.0), prop::option::of(num(-4.0, 4.0)), num(0.0, 2.0))),
        people in prop::collection::vec(person(), 0..8),
        weights in prop::option::of(prop::array::uniform5(num(0.0, 100.0))),
        cells in prop::collection::vec(prop_oneof![Just(occupancy::FREE), Just(occupancy::OCCUPIED), Just(occupancy::UNKNOWN), Just(50i8)], 0..400),
        times in (num(-10.0, 10.0), num(-10.0, 10.0)),
        disc in (vec2(-6.0, 6.0), num(0.0, 2.0)),
    ) {
        let params = StPlannerParams::default();
        let robot = RobotState {
            pose: Pose2::new(pose.0, pose.1, pose.2),
            velocity_mps: vel,
            acceleration_mps2: acc,
        };
        let goal = goal.map(|(p, h, s)| Goal { position_m: p, heading_rad: h, speed_mps: s });
        let side = (cells.len() as f64).sqrt() as usize;
        let grid = GridMap {
            frame_id: "odom".into(),
            origin_m: DVec2::new(-10.0, -10.0),
            resolution_m: 20.0 / side.max(1) as f64,
            width: side,
            height: side,
            data: cells[..side * side].to_vec(),
        };
        let field = ShapeField::open().with_disc(disc.0, disc.1);
        let mut state = PlannerState::default();
        for (k, t) in [times.0, times.1].into_iter().enumerate() {
            let out = Planner::update(&params, &mut state, PlannerInput {
                now: Time::from_secs_f64(t),
                robot,
                goal,
                people: &people,
                people_stamp: Time::from_secs_f64(times.0),
                field: &field,
                costmap: Some(&grid),
                weights: weights.map(PlannerWeights::from_array).filter(|_| k == 1),
            });
            if let Some(tr) = &out.trajectory {
                prop_assert!(tr.validate().is_ok(), "{:?}", tr);
            }
            if out.status.success {
                prop_assert!(out.status.terms.is_finite() && out.status.cost.is_finite());
            }
        }
    }
}
