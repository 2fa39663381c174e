//! Canned scenarios with expected outcomes: a head-on pedestrian in a corridor, a crossing
//! pedestrian, a narrow door, a dead end; extreme weights; malformed input; the replanning
//! triggers and fallbacks.

use swan_common::{
    DVec2, DistanceField, GridMap, Person, PlannerWeights, PolyTrajectory, Pose2, Time,
};
use swan_st_planner::cost::MovingDisc;
use swan_st_planner::fields::{ShapeField, rasterize};
use swan_st_planner::planner::{PlanSource, first_collision};
use swan_st_planner::{
    FailureReason, Goal, Planner, PlannerInput, PlannerState, ReplanReason, RobotState,
    StPlannerParams,
};

fn robot_at(x: f64, y: f64, yaw: f64, speed: f64) -> RobotState {
    RobotState {
        pose: Pose2::new(x, y, yaw),
        velocity_mps: DVec2::from_angle(yaw) * speed,
        acceleration_mps2: DVec2::ZERO,
    }
}

fn person(id: u64, x: f64, y: f64, vx: f64, vy: f64) -> Person {
    Person {
        id,
        position_m: DVec2::new(x, y),
        velocity_mps: DVec2::new(vx, vy),
        radius_m: 0.3,
        reliability: 1.0,
    }
}

struct World {
    field: ShapeField,
    grid: GridMap<i8>,
    people: Vec<Person>,
}

impl World {
    fn new(field: ShapeField, people: Vec<Person>) -> Self {
        let grid = rasterize(&field, DVec2::new(-3.0, -6.0), 0.1, 180, 120);
        Self {
            field,
            grid,
            people,
        }
    }

    fn input(&self, now: Time, robot: RobotState, goal: Option<Goal>) -> PlannerInput<'_> {
        PlannerInput {
            now,
            robot,
            goal,
            people: &self.people,
            people_stamp: Time::ZERO,
            field: &self.field,
            costmap: Some(&self.grid),
            weights: None,
        }
    }

    fn discs_at(&self, t: f64) -> Vec<(u64, MovingDisc)> {
        self.people
            .iter()
            .map(|p| {
                (
                    p.id,
                    MovingDisc {
                        position_m: p.predict(t),
                        velocity_mps: p.velocity_mps,
                        radius_m: p.radius_m,
                    },
                )
            })
            .collect()
    }
}

fn corridor() -> ShapeField {
    // 3 m wide corridor along x.
    ShapeField::open()
        .with_box(DVec2::new(-3.0, 1.5), DVec2::new(15.0, 2.5))
        .with_box(DVec2::new(-3.0, -2.5), DVec2::new(15.0, -1.5))
}

/// Follows the plan perfectly at 10 Hz, people walking at constant velocity; returns the
/// robot's final state, the smallest footprint clearance to people and to walls seen, and the
/// number of failed replans.
fn closed_loop(
    params: &StPlannerParams,
    world: &World,
    mut robot: RobotState,
    goal: Goal,
    seconds: f64,
) -> (RobotState, f64, f64, u32, bool) {
    let mut state = PlannerState::default();
    let fp = swan_st_planner::cost::FootprintModel::new(params);
    let mut min_person = f64::INFINITY;
    let mut min_wall = f64::INFINITY;
    let mut failures = 0;
    let mut reached = false;
    let dt = 0.1;
    let steps = (seconds / dt) as usize;
    for k in 0..steps {
        let now = Time::from_secs_f64(k as f64 * dt);
        let out = Planner::update(params, &mut state, world.input(now, robot, Some(goal)));
        if out.status.replan_reason.is_some() && !out.status.success {
            failures += 1;
        }
        if out.status.goal_reached {
            reached = true;
            break;
        }
        let tr = out.trajectory.expect("a plan or a braking trajectory");
        let st = tr.eval(now + dt);
        let yaw = if st.velocity_mps.length() > 0.05 {
            st.velocity_mps.y.atan2(st.velocity_mps.x)
        } else {
            robot.pose.yaw_rad
        };
        robot = RobotState {
            pose: Pose2::new(st.position_m.x, st.position_m.y, yaw),
            velocity_mps: st.velocity_mps,
            acceleration_mps2: st.acceleration_mps2,
        };
        let t = (k + 1) as f64 * dt;
        let h = robot.pose.heading();
        for p in &world.people {
            let (d, _, _) = fp.disc_distance(robot.pose.position(), h, p.predict(t), p.radius_m);
            min_person = min_person.min(d);
        }
        for c in robot_corners(params, &robot.pose) {
            min_wall = min_wall.min(world.field.distance_and_gradient(c).0);
        }
    }
    (robot, min_person, min_wall, failures, reached)
}

fn robot_corners(params: &StPlannerParams, pose: &Pose2) -> Vec<DVec2> {
    // Corners and edge midpoints of the true rectangle.
    let c = params.footprint.corners_at(pose);
    let mut out = c.to_vec();
    for i in 0..4 {
        out.push(0.5 * (c[i] + c[(i + 1) % 4]));
    }
    out
}

fn assert_plan_clear(params: &StPlannerParams, world: &World, tr: &PolyTrajectory, heading: DVec2) {
    tr.validate().expect("valid trajectory");
    let c = first_collision(
        params,
        tr,
        0.0,
        tr.duration_s(),
        heading,
        &world.discs_at(0.0),
        &world.field,
    );
    assert!(c.is_none(), "plan collides: {c:?}");
}

/// A straight constant-velocity line from `from` to `to` over `seconds`.
fn line(from: DVec2, to: DVec2, seconds: f64) -> PolyTrajectory {
    let v = (to - from) / seconds;
    PolyTrajectory {
        start_time: Time::ZERO,
        pieces: vec![swan_common::PolyPiece {
            duration_s: seconds,
            coeffs: [
                [from.x, v.x, 0.0, 0.0, 0.0, 0.0],
                [from.y, v.y, 0.0, 0.0, 0.0, 0.0],
            ],
        }],
    }
}

#[test]
fn a_body_starting_just_inside_the_margin_may_plan_its_way_out_but_not_closer_or_along() {
    // A wall whose face is at y = 1.0; the robot faces +x. With the covering circles (0.39 m
    // radius) at y = 0.6 the circles' clearance is 0.01 m, inside the 0.05 m margin.
    let params = StPlannerParams::default();
    let field = ShapeField::open().with_box(DVec2::new(-5.0, 1.0), DVec2::new(5.0, 3.0));
    let fp = swan_st_planner::cost::FootprintModel::new(&params);
    let y0 = 1.0 - fp.circle_radius_m - 0.01;
    let start = DVec2::new(0.0, y0);
    let check = |tr: &PolyTrajectory| first_collision(&params, tr, 0.0, 3.0, DVec2::X, &[], &field);
    // Away from the wall, forwards at a slant: out of the margin, accepted.
    let away = line(start, DVec2::new(2.0, y0 - 0.5), 2.0);
    assert!(check(&away).is_none(), "{:?}", check(&away));
    // Along the wall: never leaves the margin, rejected (at its end).
    let along = line(start, DVec2::new(2.0, y0), 2.0);
    let c = check(&along).expect("never out of the margin");
    assert!(c.time_s > 1.9 && c.with_person.is_none(), "{c:?}");
    // Toward the wall (3 cm inside the margin; the slant alone takes the front circle 3.4 cm
    // closer): rejected where it gets closer than the start less the grid ripple.
    let start3 = DVec2::new(0.0, 1.0 - fp.circle_radius_m - 0.03);
    let toward = line(start3, DVec2::new(2.0, start3.y + 0.1), 2.0);
    let c = check(&toward).expect("closer than the start");
    assert!(
        c.time_s > 0.3 && c.time_s < 1.0 && c.clearance_m < -0.03,
        "{c:?}"
    );
    // Deeper than the escape floor (5 cm in): every plan fails, away or not.
    let deep = DVec2::new(0.0, 1.0 - fp.circle_radius_m + 0.05);
    let out = line(deep, DVec2::new(2.0, deep.y - 0.8), 2.0);
    assert!(check(&out).is_some());
    // Outside the margin the plain rule holds: a plan that enters it is rejected.
    let clear = DVec2::new(0.0, 0.0);
    let into = line(clear, DVec2::new(2.0, 1.0 - fp.circle_radius_m - 0.02), 2.0);
    assert!(check(&into).is_some());
}

#[test]
fn head_on_pedestrian_in_corridor() {
    let params = StPlannerParams::default();
    let world = World::new(corridor(), vec![person(1, 7.0, 0.0, -1.0, 0.0)]);
    let goal = Goal::stop_at(DVec2::new(10.0, 0.0));
    let robot = robot_at(0.0, 0.0, 0.0, 0.5);
    let mut state = PlannerState::default();
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::ZERO, robot, Some(goal)),
    );
    assert!(out.status.success, "{:?}", out.status);
    assert_eq!(out.status.replan_reason, Some(ReplanReason::Initial));
    let tr = out.trajectory.expect("plan");
    assert_plan_clear(&params, &world, &tr, DVec2::X);
    let end = tr.eval_rel(tr.duration_s()).position_m;
    assert!((end - goal.position_m).length() < 1e-6);

    let (last, min_person, min_wall, failures, reached) =
        closed_loop(&params, &world, robot, goal, 25.0);
    assert!(reached, "goal not reached, robot at {:?}", last.pose);
    assert!(
        min_person > 0.0,
        "touched the pedestrian: clearance {min_person}"
    );
    assert!(min_wall > 0.0, "touched the wall: clearance {min_wall}");
    assert_eq!(failures, 0);

    // The same with the paper's polygon pedestrians (octagons).
    let params = StPlannerParams {
        pedestrian_polygon_sides: 8,
        ..Default::default()
    };
    let (last, min_person, _, failures, reached) = closed_loop(&params, &world, robot, goal, 25.0);
    assert!(
        reached && failures == 0,
        "octagons: robot at {:?}",
        last.pose
    );
    assert!(
        min_person > 0.0,
        "octagons: touched the pedestrian: {min_person}"
    );
}

#[test]
fn crossing_pedestrian() {
    let params = StPlannerParams::default();
    // Walks across the robot's straight line, arriving where the robot would be at ~5 s.
    let world = World::new(ShapeField::open(), vec![person(1, 5.0, -4.5, 0.0, 0.9)]);
    let goal = Goal::stop_at(DVec2::new(10.0, 0.0));
    let robot = robot_at(0.0, 0.0, 0.0, 0.5);
    let (last, min_person, _, failures, reached) = closed_loop(&params, &world, robot, goal, 25.0);
    assert!(reached, "goal not reached, robot at {:?}", last.pose);
    assert!(
        min_person > 0.0,
        "touched the pedestrian: clearance {min_person}"
    );
    assert_eq!(failures, 0);
}

#[test]
fn narrow_door() {
    let params = StPlannerParams::default();
    // A wall at x in [4, 4.3] with a 1.0 m door at y in [-0.2, 0.8]; the robot is 0.6 m wide
    // and starts off the door's axis.
    let field = ShapeField::open()
        .with_box(DVec2::new(4.0, 0.8), DVec2::new(4.3, 6.0))
        .with_box(DVec2::new(4.0, -6.0), DVec2::new(4.3, -0.2));
    let world = World::new(field, vec![]);
    let goal = Goal::stop_at(DVec2::new(8.0, 0.3));
    let robot = robot_at(0.0, -1.0, 0.0, 0.0);
    let mut state = PlannerState::default();
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::ZERO, robot, Some(goal)),
    );
    assert!(out.status.success, "{:?}", out.status);
    assert_eq!(out.status.front_end_reached_goal, Some(true));
    assert_plan_clear(&params, &world, &out.trajectory.expect("plan"), DVec2::X);
    let (last, _, min_wall, _, reached) = closed_loop(&params, &world, robot, goal, 30.0);
    assert!(reached, "goal not reached, robot at {:?}", last.pose);
    assert!(
        min_wall > 0.0,
        "touched the door frame: clearance {min_wall}"
    );
}

#[test]
fn dead_end_stops_short_without_collision() {
    let params = StPlannerParams::default();
    // The corridor is closed at x = 6; the goal lies behind the wall.
    let field = corridor().with_box(DVec2::new(6.0, -2.5), DVec2::new(6.5, 2.5));
    let world = World::new(field, vec![]);
    let goal = Goal::stop_at(DVec2::new(9.0, 0.0));
    let robot = robot_at(0.0, 0.0, 0.0, 0.5);
    let mut state = PlannerState::default();
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::ZERO, robot, Some(goal)),
    );
    assert!(out.status.success, "{:?}", out.status);
    assert_eq!(out.status.front_end_reached_goal, Some(false));
    let tr = out.trajectory.expect("plan");
    assert_plan_clear(&params, &world, &tr, DVec2::X);
    let end = tr.eval_rel(tr.duration_s()).position_m;
    assert!(end.x < 6.0 - 0.3, "ends at {end}, in or behind the wall");
    let (last, _, min_wall, _, _) = closed_loop(&params, &world, robot, goal, 20.0);
    assert!(min_wall > 0.0, "touched the wall: clearance {min_wall}");
    assert!(
        last.velocity_mps.length() < 0.05,
        "still moving at {:?}",
        last.velocity_mps
    );
}

#[test]
fn extreme_weights_never_nan_or_panic() {
    let params = StPlannerParams::default();
    let world = World::new(
        corridor(),
        vec![
            person(1, 6.0, 0.2, -0.8, 0.0),
            person(2, 4.0, -1.0, 0.0, 0.5),
        ],
    );
    let goal = Goal::stop_at(DVec2::new(10.0, 0.0));
    let robot = robot_at(0.0, 0.0, 0.0, 0.8);
    for &w in &[0.0, 1e-3, 10.0, 100.0] {
        let mut sets = vec![PlannerWeights::uniform(w)];
        for k in 0..5 {
            let mut a = [1.0; 5];
            a[k] = w;
            sets.push(PlannerWeights::from_array(a));
        }
        for weights in sets {
            let mut state = PlannerState::new(weights);
            let out = Planner::update(
                &params,
                &mut state,
                world.input(Time::ZERO, robot, Some(goal)),
            );
            let tr = out.trajectory.expect("a plan or a braking trajectory");
            tr.validate().expect("finite trajectory");
            if out.status.success {
                assert!(
                    out.status.terms.is_finite(),
                    "{weights:?}: {:?}",
                    out.status.terms
                );
                assert!(out.status.cost.is_finite());
            } else {
                assert!(matches!(
                    out.status.source,
                    PlanSource::Braking | PlanSource::KeptPrevious
                ));
            }
        }
    }
}

#[test]
fn malformed_input_is_handled() {
    let params = StPlannerParams::default();
    let mut world = World::new(ShapeField::open(), vec![]);
    let goal = Goal::stop_at(DVec2::new(5.0, 0.0));
    let mut state = PlannerState::default();

    // No goal yet: nothing to do.
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::ZERO, robot_at(0.0, 0.0, 0.0, 0.0), None),
    );
    assert_eq!(out.status.source, PlanSource::None);
    assert!(out.trajectory.is_none());

    // NaN robot state: rejected, counted, nothing planned.
    let mut bad = robot_at(0.0, 0.0, 0.0, 0.0);
    bad.velocity_mps.x = f64::NAN;
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::ZERO, bad, Some(goal)),
    );
    assert_eq!(out.status.rejected_inputs, 1);
    assert!(out.trajectory.is_none());

    // Empty people, valid state: plans.
    let robot = robot_at(0.0, 0.0, 0.0, 0.0);
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::ZERO, robot, Some(goal)),
    );
    assert!(out.status.success, "{:?}", out.status);

    // NaN person, NaN weights and a NaN goal: dropped and rejected, the plan stands.
    world.people = vec![person(3, f64::NAN, 0.0, 0.0, 0.0)];
    let mut input = world.input(
        Time::from_secs_f64(0.1),
        robot,
        Some(Goal::stop_at(DVec2::new(f64::NAN, 1.0))),
    );
    input.weights = Some(PlannerWeights::uniform(f64::NAN));
    let out = Planner::update(&params, &mut state, input);
    assert_eq!(out.status.dropped_people, 1);
    assert_eq!(out.status.rejected_inputs, 2);
    assert_eq!(out.status.weights, PlannerWeights::default());
    assert!(out.trajectory.is_some());

    // Goal == start at rest: reached, no replan.
    let mut state = PlannerState::default();
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::ZERO, robot, Some(Goal::stop_at(DVec2::ZERO))),
    );
    assert!(out.status.goal_reached);
    assert!(out.status.replan_reason.is_none());

    // Goal == start while moving: a finite plan that comes back to it.
    let mut state = PlannerState::default();
    let moving = robot_at(0.0, 0.0, 0.0, 0.8);
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::ZERO, moving, Some(Goal::stop_at(DVec2::ZERO))),
    );
    let tr = out.trajectory.expect("plan");
    tr.validate().expect("finite");

    // A malformed costmap is reported and the straight-line guess used.
    let mut w2 = World::new(ShapeField::open(), vec![]);
    w2.grid.data.clear();
    let mut state = PlannerState::default();
    let out = Planner::update(&params, &mut state, w2.input(Time::ZERO, robot, Some(goal)));
    assert!(out.status.front_end_error.is_some());
    assert!(out.status.success, "{:?}", out.status);
}

#[test]
fn replans_on_weights_collision_and_tracking_error() {
    let params = StPlannerParams::default();
    let mut world = World::new(ShapeField::open(), vec![]);
    let goal = Goal::stop_at(DVec2::new(8.0, 0.0));
    let robot = robot_at(0.0, 0.0, 0.0, 0.5);
    let mut state = PlannerState::default();
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::ZERO, robot, Some(goal)),
    );
    assert!(out.status.success);
    let tr = out.trajectory.expect("plan");
    let on_plan = |t: f64| {
        let st = tr.eval_rel(t);
        RobotState {
            pose: Pose2::new(
                st.position_m.x,
                st.position_m.y,
                st.velocity_mps.y.atan2(st.velocity_mps.x),
            ),
            velocity_mps: st.velocity_mps,
            acceleration_mps2: st.acceleration_mps2,
        }
    };

    // Nothing new: no replan.
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::from_secs_f64(0.1), on_plan(0.1), None),
    );
    assert_eq!(out.status.replan_reason, None);
    assert_eq!(out.status.source, PlanSource::Unchanged);

    assert!(!out.status.weights_received && out.status.message().contains("default_weights"));

    // New weights: a warm-started replan.
    let mut input = world.input(Time::from_secs_f64(0.2), on_plan(0.2), None);
    input.weights = Some(PlannerWeights::uniform(0.5));
    let out = Planner::update(&params, &mut state, input);
    assert_eq!(out.status.replan_reason, Some(ReplanReason::NewWeights));
    assert!(out.status.weights_received);
    assert!(
        out.status.warm_started && out.status.success,
        "{:?}",
        out.status
    );
    let tr2 = out.trajectory.expect("plan");

    // A person steps onto the plan: predicted collision, replanned around.
    let p = tr2.eval_rel(2.0).position_m;
    world.people = vec![person(9, p.x, p.y, 0.0, 0.0)];
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::from_secs_f64(0.3), robot_from(&tr2, 0.1), None),
    );
    assert_eq!(
        out.status.replan_reason,
        Some(ReplanReason::PredictedCollision)
    );
    assert!(out.status.success, "{:?}", out.status);

    // The local goal slides 0.6 m along the path: a new goal, still warm-started, ending there.
    let moved = Goal::stop_at(DVec2::new(8.6, 0.0));
    let out = Planner::update(
        &params,
        &mut state,
        world.input(
            Time::from_secs_f64(0.35),
            robot_from(out.trajectory.as_ref().expect("plan"), 0.05),
            Some(moved),
        ),
    );
    assert_eq!(out.status.replan_reason, Some(ReplanReason::NewGoal));
    assert!(
        out.status.warm_started && out.status.success,
        "{:?}",
        out.status
    );
    let tr3 = out.trajectory.clone().expect("plan");
    assert!((tr3.eval_rel(tr3.duration_s()).position_m - moved.position_m).length() < 1e-6);

    // The robot is pushed 0.5 m off the plan: tracking error.
    let mut off = robot_from(out.trajectory.as_ref().expect("plan"), 0.1);
    off.pose.y_m += 0.5;
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::from_secs_f64(0.4), off, None),
    );
    assert_eq!(out.status.replan_reason, Some(ReplanReason::TrackingError));
    let st0 = out.trajectory.expect("plan").eval_rel(0.0);
    assert!(
        (st0.position_m - off.pose.position()).length() < 1e-9,
        "starts from the measured state"
    );
}

fn robot_from(tr: &PolyTrajectory, t: f64) -> RobotState {
    let st = tr.eval_rel(t);
    RobotState {
        pose: Pose2::new(
            st.position_m.x,
            st.position_m.y,
            st.velocity_mps.y.atan2(st.velocity_mps.x),
        ),
        velocity_mps: st.velocity_mps,
        acceleration_mps2: st.acceleration_mps2,
    }
}

#[test]
fn failure_keeps_previous_plan_or_brakes() {
    let params = StPlannerParams::default();
    // No costmap, so the front end cannot move a goal out of an obstacle: the optimised plan
    // ends in the obstacle and is rejected.
    let field = ShapeField::open().with_disc(DVec2::new(6.0, 3.0), 1.0);
    let mut world = World::new(field, vec![]);
    let robot = robot_at(0.0, 0.0, 0.0, 0.5);
    let mut state = PlannerState::default();
    let mut input = world.input(Time::ZERO, robot, Some(Goal::stop_at(DVec2::new(6.0, 0.0))));
    input.costmap = None;
    let out = Planner::update(&params, &mut state, input);
    assert!(out.status.success);
    let tr = out.trajectory.expect("plan");

    let mut input = world.input(
        Time::from_secs_f64(0.1),
        robot_from(&tr, 0.1),
        Some(Goal::stop_at(DVec2::new(6.0, 3.0))),
    );
    input.costmap = None;
    let out = Planner::update(&params, &mut state, input);
    assert_eq!(out.status.replan_reason, Some(ReplanReason::NewGoal));
    assert!(
        matches!(out.status.failure, Some(FailureReason::InCollision { .. })),
        "{:?}",
        out.status
    );
    assert_eq!(out.status.source, PlanSource::KeptPrevious);
    assert_eq!(out.trajectory.as_ref(), Some(&tr));

    // A person now stands on the kept plan too: brake.
    let p = tr.eval_rel(1.5).position_m;
    world.people = vec![person(4, p.x, p.y, 0.0, 0.0)];
    let robot_now = robot_from(&tr, 0.2);
    let mut input = world.input(Time::from_secs_f64(0.2), robot_now, None);
    input.costmap = None;
    let out = Planner::update(&params, &mut state, input);
    assert_eq!(out.status.source, PlanSource::Braking, "{:?}", out.status);
    let msg = out.status.message();
    assert!(
        msg.contains("source=braking") && msg.contains("person 4"),
        "{msg}"
    );
    assert!(out.status.consecutive_failures >= 2);
    let br = out.trajectory.expect("braking trajectory");
    let end = br.eval_rel(br.duration_s());
    assert!(end.velocity_mps.length() < 1e-9);
    let decel = br.eval_rel(0.0).acceleration_mps2.length();
    assert!(
        (decel - params.replan.brake_decel_mps2).abs() < 1e-9
            || robot_now.velocity_mps.length() < 1e-3
    );
}

/// Peak speed and acceleration of the first plan from rest to a goal 12 m ahead in the open.
fn peak_speed_accel(weights: PlannerWeights) -> (f64, f64) {
    let params = StPlannerParams::default();
    let world = World::new(ShapeField::open(), vec![]);
    let mut state = PlannerState::new(weights);
    let out = Planner::update(
        &params,
        &mut state,
        world.input(
            Time::ZERO,
            robot_at(0.0, 0.0, 0.0, 0.0),
            Some(Goal::stop_at(DVec2::new(12.0, 0.0))),
        ),
    );
    assert!(out.status.success, "{:?}", out.status);
    let tr = out.trajectory.expect("plan");
    (0..=400).fold((0.0f64, 0.0f64), |(v, a), k| {
        let st = tr.eval_rel(tr.duration_s() * k as f64 / 400.0);
        (
            v.max(st.velocity_mps.length()),
            a.max(st.acceleration_mps2.length()),
        )
    })
}

/// The base scales make all weights = 1 a balanced planner: it cruises near `v_th` and
/// accelerates near `a_th`; a larger time weight buys speed, a larger feasibility weight holds
/// the thresholds tighter.
#[test]
fn balanced_weights_cruise_near_thresholds() {
    let (v1, a1) = peak_speed_accel(PlannerWeights::default());
    assert!((0.95..1.3).contains(&v1), "peak speed {v1}");
    assert!((0.8..1.2).contains(&a1), "peak acceleration {a1}");
    let (v_fast, _) = peak_speed_accel(PlannerWeights::from_array([2.0, 1.0, 1.0, 1.0, 1.0]));
    assert!(v_fast > v1 + 0.2, "w_time = 2: {v_fast} vs {v1}");
    let (v_slow, a_slow) = peak_speed_accel(PlannerWeights::from_array([1.0, 2.0, 1.0, 1.0, 1.0]));
    assert!(
        v_slow < v1 && v_slow < 1.05 && a_slow < 1.05,
        "w_feasibility = 2: {v_slow}, {a_slow}"
    );
}

/// A distance field that answers NaN everywhere (a corrupt map).
struct NanField;
impl DistanceField for NanField {
    fn distance_and_gradient(&self, _p: DVec2) -> (f64, DVec2) {
        (f64::NAN, DVec2::new(f64::NAN, f64::NAN))
    }
}

#[test]
fn corrupt_field_and_clock_jumps_do_not_panic() {
    let params = StPlannerParams::default();
    let world = World::new(ShapeField::open(), vec![person(1, 4.0, 1.0, 0.0, -0.3)]);
    let goal = Goal::stop_at(DVec2::new(6.0, 0.0));
    let robot = robot_at(0.0, 0.0, 0.0, 0.6);
    let mut state = PlannerState::default();
    let mut input = world.input(Time::from_secs_f64(5.0), robot, Some(goal));
    input.field = &NanField;
    let out = Planner::update(&params, &mut state, input);
    // Nothing can be shown collision-free against a NaN map: brake.
    assert_eq!(out.status.source, PlanSource::Braking, "{:?}", out.status);
    out.trajectory.expect("braking").validate().expect("finite");

    // A sane map again, then the clock jumps back by 5 s: replanned, finite.
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::from_secs_f64(5.1), robot, None),
    );
    assert!(out.status.success, "{:?}", out.status);
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::from_secs_f64(0.1), robot, None),
    );
    assert!(out.status.replan_reason.is_some(), "{:?}", out.status);
    out.trajectory.expect("plan").validate().expect("finite");
}

/// A local goal taken 8 m ahead along a straight global path in a corridor, passed at `v_th`
/// along the path, then the final goal at rest: the robot reaches it without touching a wall,
/// and most replans are warm-started.
#[test]
fn sliding_local_goal_along_a_path() {
    let params = StPlannerParams::default();
    let field = ShapeField::open()
        .with_box(DVec2::new(-3.0, 1.5), DVec2::new(40.0, 2.5))
        .with_box(DVec2::new(-3.0, -2.5), DVec2::new(40.0, -1.5));
    let people = vec![person(1, 14.0, 0.3, -0.6, 0.0)];
    let mut robot = robot_at(0.0, 0.0, 0.0, 0.0);
    let mut state = PlannerState::default();
    let (mut warm, mut replans) = (0, 0);
    let mut reached = false;
    for k in 0..500 {
        let now = Time::from_secs_f64(k as f64 * 0.1);
        let ahead = robot.pose.x_m + 8.0;
        let goal = if ahead < 25.0 {
            Goal {
                position_m: DVec2::new(ahead, 0.0),
                heading_rad: Some(0.0),
                speed_mps: params.v_th_mps,
            }
        } else {
            Goal::stop_at(DVec2::new(25.0, 0.0))
        };
        let out = Planner::update(
            &params,
            &mut state,
            PlannerInput {
                now,
                robot,
                goal: Some(goal),
                people: &people,
                people_stamp: Time::ZERO,
                field: &field,
                costmap: None,
                weights: None,
            },
        );
        if out.status.replan_reason.is_some() {
            replans += 1;
            warm += usize::from(out.status.warm_started);
        }
        if out.status.goal_reached && goal.speed_mps == 0.0 {
            reached = true;
            break;
        }
        let st = out.trajectory.expect("plan").eval(now + 0.1);
        let yaw = if st.velocity_mps.length() > 0.05 {
            st.velocity_mps.y.atan2(st.velocity_mps.x)
        } else {
            robot.pose.yaw_rad
        };
        robot = RobotState {
            pose: Pose2::new(st.position_m.x, st.position_m.y, yaw),
            velocity_mps: st.velocity_mps,
            acceleration_mps2: st.acceleration_mps2,
        };
        for c in robot_corners(&params, &robot.pose) {
            assert!(
                field.distance_and_gradient(c).0 > 0.0,
                "touched a wall at {:?}",
                robot.pose
            );
        }
        let t = (k + 1) as f64 * 0.1;
        let fp = swan_st_planner::cost::FootprintModel::new(&params);
        let (d, _, _) = fp.disc_distance(
            robot.pose.position(),
            robot.pose.heading(),
            people[0].predict(t),
            0.3,
        );
        assert!(d > 0.0, "touched the pedestrian at {:?}", robot.pose);
    }
    assert!(reached, "final goal not reached: robot at {:?}", robot.pose);
    assert!(
        warm * 2 > replans,
        "only {warm} of {replans} replans warm-started"
    );
}

/// A local goal beyond the costmap's edge: the front end leaves the map toward it and the
/// plan ends at the goal (nothing is known out there), instead of stopping at the edge.
#[test]
fn goal_outside_the_costmap_is_planned_to() {
    let params = StPlannerParams::default();
    let world = World::new(
        ShapeField::open().with_disc(DVec2::new(5.0, 0.0), 0.5),
        vec![],
    );
    // The costmap spans x in [-3, 15]; the goal is 3 m beyond it.
    let goal = Goal::stop_at(DVec2::new(18.0, 1.0));
    let mut state = PlannerState::default();
    let out = Planner::update(
        &params,
        &mut state,
        world.input(Time::ZERO, robot_at(0.0, 0.0, 0.0, 0.5), Some(goal)),
    );
    assert!(out.status.success, "{:?}", out.status);
    assert_eq!(out.status.front_end_reached_goal, Some(true));
    let tr = out.trajectory.expect("plan");
    assert!((tr.eval_rel(tr.duration_s()).position_m - goal.position_m).length() < 1e-6);
    assert_plan_clear(&params, &world, &tr, DVec2::X);
}

/// A goal behind a robot at rest: the plan turns forward within the steering limit instead of
/// reversing through a cusp (which the paper's cost alone prefers: a line has no curvature).
#[test]
fn goal_behind_turns_forward() {
    let params = StPlannerParams::default();
    let world = World::new(ShapeField::open(), vec![]);
    for goal in [DVec2::new(-4.0, 0.0), DVec2::new(-1.5, 0.3)] {
        let mut state = PlannerState::default();
        let out = Planner::update(
            &params,
            &mut state,
            world.input(
                Time::ZERO,
                robot_at(0.0, 0.0, 0.0, 0.0),
                Some(Goal::stop_at(goal)),
            ),
        );
        assert!(out.status.success, "{goal}: {:?}", out.status);
        let tr = out.trajectory.expect("plan");
        assert_eq!(
            swan_st_planner::planner::first_reversal(&tr, &params),
            None,
            "{goal}"
        );
        let mut kappa_max: f64 = 0.0;
        for k in 0..=500 {
            let st = tr.eval_rel(tr.duration_s() * k as f64 / 500.0);
            let (v, a) = (st.velocity_mps, st.acceleration_mps2);
            if v.length() > 0.3 {
                kappa_max = kappa_max.max(v.perp_dot(a).abs() / v.length().powi(3));
            }
        }
        // Soft limit: a modest excess over tan(max_steer) / wheelbase.
        assert!(
            kappa_max < 1.5 * params.max_curvature_per_m(),
            "{goal}: curvature {kappa_max}"
        );
    }
}

/// The scene-3 doorway (1.5 m wide in a 0.3 m wall at x = 0) with the robot stopped before it
/// at an angle, nose toward the wall above the door: where the DDS closed loop used to stall.
fn scene3_door() -> World {
    let field = ShapeField::open()
        .with_box(DVec2::new(-0.15, 0.75), DVec2::new(0.15, 5.0))
        .with_box(DVec2::new(-0.15, -5.0), DVec2::new(0.15, -0.75));
    World::new(field, vec![])
}

/// Follows the plan perfectly at 10 Hz, forwards or backwards (the body's yaw stays
/// continuous: a velocity against the heading is reversing). Returns the final state,
/// the smallest wall clearance seen, whether the goal was reached and how many cycles
/// reversed.
fn closed_loop_with_reversing(
    params: &StPlannerParams,
    world: &World,
    mut robot: RobotState,
    goal: Goal,
    seconds: f64,
) -> (RobotState, f64, bool, u32) {
    let mut state = PlannerState::default();
    let mut min_wall = f64::INFINITY;
    let mut reversing = 0;
    let dt = 0.1;
    for k in 0..(seconds / dt) as usize {
        let now = Time::from_secs_f64(k as f64 * dt);
        let out = Planner::update(params, &mut state, world.input(now, robot, Some(goal)));
        if out.status.goal_reached {
            return (robot, min_wall, true, reversing);
        }
        reversing += u32::from(out.status.recovering);
        let tr = out.trajectory.expect("a plan or a braking trajectory");
        let st = tr.eval(now + dt);
        let mut yaw = robot.pose.yaw_rad;
        if st.velocity_mps.length() > 0.05 {
            let v = st.velocity_mps;
            let backwards = v.dot(robot.pose.heading()) < 0.0;
            let along = if backwards { -v } else { v };
            yaw = along.y.atan2(along.x);
        }
        robot = RobotState {
            pose: Pose2::new(st.position_m.x, st.position_m.y, yaw),
            velocity_mps: st.velocity_mps,
            acceleration_mps2: st.acceleration_mps2,
        };
        for c in robot_corners(params, &robot.pose) {
            min_wall = min_wall.min(world.field.distance_and_gradient(c).0);
        }
    }
    (robot, min_wall, false, reversing)
}

/// The planner's first cycle from a fresh state, at time zero.
fn first_cycle(
    params: &StPlannerParams,
    world: &World,
    robot: RobotState,
    goal: Goal,
) -> swan_st_planner::PlannerOutput {
    let mut state = PlannerState::default();
    Planner::update(
        params,
        &mut state,
        world.input(Time::ZERO, robot, Some(goal)),
    )
}

/// 0.8 m before the wall on the door's axis, turned 43 degrees toward the wall above it: the
/// body clears everything (by 0.17 m), but the covering circles reach the jamb and no forward
/// arc of a car with a 0.95 m turning radius gets through.
const DOOR_START: (f64, f64, f64) = (-0.8, 0.0, 0.75);

#[test]
fn stopped_at_a_door_at_an_angle_backs_out_and_goes_through() {
    let params = StPlannerParams::default();
    let world = scene3_door();
    let goal = Goal::stop_at(DVec2::new(3.0, 0.5));
    let (x, y, yaw) = DOOR_START;
    let robot = robot_at(x, y, yaw, 0.0);
    // The situation: no forward plan from here is collision-free.
    let out = first_cycle(&params, &world, robot, goal);
    assert!(
        matches!(
            out.status.failure,
            Some(FailureReason::InCollision {
                with_person: None,
                ..
            })
        ),
        "{:?}",
        out.status
    );
    let (last, min_wall, reached, reversing) =
        closed_loop_with_reversing(&params, &world, robot, goal, 40.0);
    assert!(reached, "goal not reached, robot at {:?}", last.pose);
    assert!(reversing > 0, "reached without backing out");
    assert!(
        min_wall > 0.0,
        "touched the door frame: clearance {min_wall}"
    );
}

#[test]
fn without_the_back_out_the_robot_stays_stuck_at_the_door() {
    let mut params = StPlannerParams::default();
    params.replan.recovery_after_failures = 0;
    // The blocked timeout backs out too (after 8 s instead of 5 failures).
    params.replan.blocked_timeout_s = 0.0;
    let world = scene3_door();
    let goal = Goal::stop_at(DVec2::new(3.0, 0.5));
    let (x, y, yaw) = DOOR_START;
    let (last, min_wall, reached, reversing) =
        closed_loop_with_reversing(&params, &world, robot_at(x, y, yaw, 0.0), goal, 20.0);
    assert!(!reached && reversing == 0, "{:?}", last.pose);
    assert!(min_wall > 0.0, "clearance {min_wall}");
    assert!((last.pose.position() - DVec2::new(x, y)).length() < 0.3);
}

#[test]
fn no_back_out_while_a_person_blocks_the_way() {
    // Failures against a person in the way, not touching the robot, are waited out, not
    // backed away from (0.35 m between the bumper and the person).
    let params = StPlannerParams::default();
    let world = World::new(corridor(), vec![person(1, 1.5, 0.0, 0.0, 0.0)]);
    let goal = Goal::stop_at(DVec2::new(8.0, 0.0));
    let mut state = PlannerState::default();
    let robot = robot_at(0.0, 0.0, 0.0, 0.0);
    for k in 0..30 {
        let now = Time::from_secs_f64(k as f64 * 0.1);
        let out = Planner::update(&params, &mut state, world.input(now, robot, Some(goal)));
        assert!(!out.status.recovering, "cycle {k}: {:?}", out.status);
    }
}

#[test]
fn a_person_pressed_against_the_bumper_in_a_doorway_is_backed_away_from() {
    // Facing the door, a person standing in it with their body against the bumper (0.15 m
    // overlap): neither can pass. The robot backs away from them, never toward a wall, and
    // then waits clear of them instead of pushing.
    let params = StPlannerParams::default();
    let mut world = scene3_door();
    world.people = vec![person(1, -0.3, 0.0, 0.0, 0.0)];
    let goal = Goal::stop_at(DVec2::new(3.0, 0.0));
    let fp = swan_st_planner::cost::FootprintModel::new(&params);
    let clearance = |r: &RobotState| {
        fp.person_distance(
            r.pose.position(),
            r.pose.heading(),
            DVec2::new(-0.3, 0.0),
            0.3,
        )
        .0
    };
    let start = robot_at(-1.3, 0.0, 0.0, 0.0);
    assert!(clearance(&start) < 0.0);
    let (last, min_wall, reached, reversing) =
        closed_loop_with_reversing(&params, &world, start, goal, 10.0);
    assert!(!reached);
    assert!(reversing > 0, "did not back away, robot at {:?}", last.pose);
    assert!(clearance(&last) > 0.1, "still against the person: {last:?}");
    assert!(
        min_wall > 0.0,
        "touched the door frame: clearance {min_wall}"
    );
}

#[test]
fn start_in_collision_fails_at_once_without_optimising() {
    let params = StPlannerParams::default();
    let goal = Some(Goal::stop_at(DVec2::new(8.0, 0.0)));
    // The robot's nose inside the corridor's wall (at rest, yaw 90 degrees, 1.4 m from the wall
    // plane at y = 1.5): its footprint overlaps the wall.
    let world = World::new(corridor(), vec![]);
    let robot = robot_at(0.0, 1.2, std::f64::consts::FRAC_PI_2, 0.0);
    let mut state = PlannerState::default();
    let out = Planner::update(&params, &mut state, world.input(Time::ZERO, robot, goal));
    assert_eq!(out.status.replan_reason, Some(ReplanReason::Initial));
    match out.status.failure {
        Some(FailureReason::InCollision {
            time_s,
            with_person: None,
            clearance_m,
            ..
        }) => {
            assert_eq!(time_s, 0.0);
            assert!(clearance_m < params.replan.collision_margin_m);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        out.status.iterations, 0,
        "no optimisation: {:?}",
        out.status
    );
    assert_eq!(out.status.source, PlanSource::Braking);

    // A person standing on the robot's front, in the open: the same, naming the person.
    let robot = robot_at(0.0, 0.0, 0.0, 0.0);
    let world = World::new(corridor(), vec![person(7, 0.6, 0.0, 0.0, 0.0)]);
    let mut state = PlannerState::default();
    let out = Planner::update(&params, &mut state, world.input(Time::ZERO, robot, goal));
    assert!(
        matches!(
            out.status.failure,
            Some(FailureReason::InCollision {
                with_person: Some(7),
                time_s: 0.0,
                ..
            })
        ),
        "{:?}",
        out.status
    );
    assert_eq!(out.status.iterations, 0);

    // Clear of both (the person 3 m ahead, off the path's side): it plans.
    let world = World::new(corridor(), vec![person(7, 3.0, -1.0, 0.0, 0.0)]);
    let mut state = PlannerState::default();
    let out = Planner::update(&params, &mut state, world.input(Time::ZERO, robot, goal));
    assert!(out.status.success, "{:?}", out.status);
    assert!(out.status.iterations > 0);
}

/// Holds the robot at `robot` (as the tracker's safety stop would) for `seconds` at 10 Hz;
/// returns the time of the first `Stalled` replan and its trajectory.
fn held_in_place(
    params: &StPlannerParams,
    world: &World,
    robot: RobotState,
    goal: Goal,
    seconds: f64,
) -> Option<(f64, PolyTrajectory)> {
    let mut state = PlannerState::default();
    for k in 0..(seconds / 0.1) as usize {
        let now = Time::from_secs_f64(k as f64 * 0.1);
        let out = Planner::update(params, &mut state, world.input(now, robot, Some(goal)));
        assert!(!out.status.goal_reached);
        if out.status.replan_reason == Some(ReplanReason::Stalled) {
            assert!(
                out.status.recovering && out.status.success,
                "{:?}",
                out.status
            );
            return Some((now.as_secs_f64(), out.trajectory.expect("back-out arc")));
        }
    }
    None
}

#[test]
fn held_at_rest_with_a_forward_plan_backs_out_after_the_stall_timeout() {
    let params = StPlannerParams::default();
    let timeout = params.replan.stall_timeout_s;
    assert!(timeout > 0.0);
    let world = World::new(corridor(), vec![]);
    let goal = Goal::stop_at(DVec2::new(10.0, 0.0));
    let robot = robot_at(0.0, 0.0, 0.0, 0.0);
    let (t, tr) = held_in_place(&params, &world, robot, goal, timeout + 3.0).expect("stalled");
    assert!(
        t >= timeout - 1e-9 && t <= timeout + 0.25,
        "stall detected at {t} s (timeout {timeout} s)"
    );
    // The arc reverses: its velocity points against the robot's heading.
    let mid = tr.eval_rel(0.5 * tr.duration_s());
    assert!(
        mid.velocity_mps.dot(robot.pose.heading()) < -0.05,
        "{mid:?}"
    );

    // Disabled: never.
    let mut off = params.clone();
    off.replan.stall_timeout_s = 0.0;
    assert!(held_in_place(&off, &world, robot, goal, timeout + 3.0).is_none());

    // A person standing just behind the robot: no room to back out, so no stall recovery.
    let blocked = World::new(corridor(), vec![person(3, -0.7, 0.0, 0.0, 0.0)]);
    assert!(held_in_place(&params, &blocked, robot, goal, timeout + 3.0).is_none());
}

#[test]
fn blocked_in_front_of_a_door_by_a_person_standing_in_it_backs_out_after_the_blocked_timeout() {
    // The doorway standoff: a person waits in the door the robot faces, every plan fails
    // against them (not touching the robot: no back-out for that), and neither moves.
    // Waiting is right for `blocked_timeout_s`; then the robot backs away and opens the door.
    let params = StPlannerParams::default();
    let timeout = params.replan.blocked_timeout_s;
    assert!(timeout > params.replan.stall_timeout_s);
    let mut world = scene3_door();
    world.people = vec![person(4, 0.4, 0.0, 0.0, 0.0)];
    let goal = Goal::stop_at(DVec2::new(3.0, 0.0));
    let robot = robot_at(-1.6, 0.0, 0.0, 0.0);
    let out = first_cycle(&params, &world, robot, goal);
    // Around the person into a jamb, or into the person: it fails either way.
    assert!(
        matches!(out.status.failure, Some(FailureReason::InCollision { .. })),
        "{:?}",
        out.status
    );
    let (t, tr) = held_in_place(&params, &world, robot, goal, timeout + 3.0).expect("blocked");
    assert!(
        t >= timeout - 1e-9 && t <= timeout + 0.25,
        "backed out at {t} s (blocked timeout {timeout} s)"
    );
    let end = tr.eval_rel(tr.duration_s()).position_m;
    assert!(end.x < robot.pose.x_m - 0.3, "away from the door: {end:?}");

    // Disabled: it waits.
    let mut off = params.clone();
    off.replan.blocked_timeout_s = 0.0;
    assert!(held_in_place(&off, &world, robot, goal, timeout + 3.0).is_none());
}

#[test]
fn a_robot_that_follows_its_plan_never_stalls() {
    let params = StPlannerParams::default();
    let world = World::new(corridor(), vec![]);
    let goal = Goal::stop_at(DVec2::new(12.0, 0.0));
    let mut state = PlannerState::default();
    let mut robot = robot_at(0.0, 0.0, 0.0, 0.0);
    let mut reached = false;
    for k in 0..300 {
        let now = Time::from_secs_f64(k as f64 * 0.1);
        let out = Planner::update(&params, &mut state, world.input(now, robot, Some(goal)));
        assert_ne!(out.status.replan_reason, Some(ReplanReason::Stalled));
        if out.status.goal_reached {
            reached = true;
            break;
        }
        let tr = out.trajectory.expect("plan");
        robot = robot_from(&tr, secs(now) + 0.1 - secs(tr.start_time));
    }
    assert!(reached);
}

fn secs(t: Time) -> f64 {
    t.as_secs_f64()
}

#[test]
fn at_the_nearest_point_to_an_unreachable_goal_it_waits_without_shuttling() {
    let params = StPlannerParams::default();
    // The goal inside the corridor's wall: the plan ends at the reachable point nearest to it.
    let world = World::new(corridor(), vec![]);
    let goal = Goal::stop_at(DVec2::new(5.0, 2.0));
    let mut state = PlannerState::default();
    let mut robot = robot_at(0.0, 0.0, 0.0, 0.0);
    let mut arrived: Option<DVec2> = None;
    for k in 0..300 {
        let now = Time::from_secs_f64(k as f64 * 0.1);
        let out = Planner::update(&params, &mut state, world.input(now, robot, Some(goal)));
        assert!(
            !out.status.recovering,
            "backs out at {:.1} s from {:?}: {:?}",
            secs(now),
            robot.pose,
            out.status
        );
        let tr = out.trajectory.expect("plan");
        let next = robot_from(&tr, secs(now) + 0.1 - secs(tr.start_time));
        // At rest the body keeps its yaw (the velocity's direction is noise there).
        let yaw = if next.velocity_mps.length() > 0.05 {
            next.pose.yaw_rad
        } else {
            robot.pose.yaw_rad
        };
        robot = RobotState {
            pose: Pose2::new(next.pose.x_m, next.pose.y_m, yaw),
            ..next
        };
        if k == 100 {
            arrived = Some(robot.pose.position());
        }
    }
    // Near the goal's x by 10 s, and still there (at rest) 20 s later.
    let at = arrived.expect("10 s");
    assert!(
        at.x > 3.5 && (at - DVec2::new(5.0, 2.0)).length() < 1.8,
        "{at:?}"
    );
    assert!(
        (robot.pose.position() - at).length() < 0.05,
        "{:?}",
        robot.pose
    );
    assert!(robot.velocity_mps.length() < 0.05);
}
