//! The planner's parameters: one struct, ROS 2 layout `st_planner: ros__parameters: {...}`.

use serde::{Deserialize, Serialize};
use swan_common::params::{NodeParams, Violation, check_positive, check_range, check_range_int};
use swan_common::{Footprint, PlannerWeights};

/// Every tunable of the planner core. Thresholds default to the paper's (section IV).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StPlannerParams {
    /// Robot rectangle relative to `base_link` (the rear-axle centre, which is the flat output
    /// the trajectory describes).
    pub footprint: Footprint,
    /// Distance between the axles, metres (sets the turning radius with `max_steer_rad`).
    pub wheelbase_m: f64,
    /// Largest front-wheel steering angle, radians.
    pub max_steer_rad: f64,
    /// Speed above which the feasibility cost starts, m/s (paper: 1.0; 0.6 on the real robot).
    pub v_th_mps: f64,
    /// Acceleration above which the feasibility cost starts, m/s^2.
    pub a_th_mps2: f64,
    /// Yaw rate above which the yaw-rate cost starts, rad/s.
    pub yaw_rate_th_radps: f64,
    /// Clearance to static obstacles below which `J_s` starts, metres.
    pub d_static_th_m: f64,
    /// Clearance between the footprint and a pedestrian below which `J_h` starts, metres.
    pub d_dynamic_th_m: f64,
    /// Weights used until the policy sends some (the paper's balanced baseline: all 1).
    pub default_weights: PlannerWeights,
    /// Pedestrian shape for `J_h` and the collision check: 0 = the exact disc of the person's
    /// radius; 3..=32 = a regular polygon of that many sides circumscribing the disc (the
    /// paper's polygons; exact separating-axis distance).
    pub pedestrian_polygon_sides: i64,
    /// Base scales: the objective is `J_u + sum_k w_k * scale_k * J_k`, so weights of 1 give
    /// the balanced planner. See the README for how they were chosen.
    pub scales: CostScales,
    /// Width of the cubic part of the smoothed L1 penalty, in the penalty's own unit.
    pub smooth_l1_eps: f64,
    /// Extra slope of the obstacle penalties where the footprint actually overlaps an obstacle
    /// (`J += k * L1(hard_clearance_m - d)` on top of the paper's `L1(d_th - d)`); 0 gives the
    /// paper's term alone.
    pub collision_penalty_factor: f64,
    /// Clearance below which the steeper obstacle penalty starts, metres.
    pub hard_clearance_m: f64,
    /// Speed that regularises the flat-output yaw rate and curvature near standstill, m/s:
    /// `yaw_rate = cross(v, a) / (|v|^2 + eps^2)`.
    pub yaw_rate_speed_eps_mps: f64,
    /// Below this speed the footprint's heading is frozen at its last value (no gradient
    /// through the heading), m/s.
    pub heading_speed_eps_mps: f64,
    /// The start velocity is at least this along the robot's heading, m/s, so that the flat
    /// output's heading at the start is the robot's yaw even from standstill.
    pub min_start_speed_mps: f64,
    /// Number of circles covering the footprint for the static-obstacle cost (0 = automatic:
    /// 1.5 per footprint width, 3 for the default robot).
    pub static_circles: i64,
    /// Penalty samples per piece (trapezoidal quadrature).
    pub samples_per_piece: i64,
    /// Pieces of about this length along the initial path, metres.
    pub piece_length_m: f64,
    /// Most pieces in one trajectory.
    pub max_pieces: i64,
    /// Shortest piece duration the virtual-time map allows, seconds.
    pub min_piece_duration_s: f64,
    /// L-BFGS settings.
    pub solver: SolverParams,
    /// A* front end settings.
    pub front_end: FrontEndParams,
    /// Replanning and fallback settings.
    pub replan: ReplanParams,
}

/// Base scale of each weighted cost term.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostScales {
    /// Cost per second of total duration.
    pub time_per_s: f64,
    /// Cost per unit of the feasibility integral (speed^2, acceleration^2, curvature^2 excess, times s).
    pub feasibility: f64,
    /// Cost per unit of the yaw-rate integral ((rad/s)^2 excess times s).
    pub yaw_rate: f64,
    /// Cost per unit of the static-obstacle integral (metres of missing clearance times s).
    pub static_obstacle: f64,
    /// Cost per unit of the pedestrian integral (metres of missing clearance times s).
    pub dynamic_obstacle: f64,
}

impl Default for CostScales {
    fn default() -> Self {
        Self {
            time_per_s: 20.0,
            feasibility: 10.0,
            yaw_rate: 10.0,
            static_obstacle: 100.0,
            dynamic_obstacle: 100.0,
        }
    }
}

/// L-BFGS with a Lewis-Overton line search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverParams {
    /// Iteration cap per solve.
    pub max_iterations: i64,
    /// Pairs kept in the L-BFGS memory.
    pub memory: i64,
    /// Stop when the gradient's infinity norm is below this (relative to max(1, |x|_inf)).
    pub gradient_tolerance: f64,
    /// Stop when the objective's relative decrease over `past_iterations` is below this.
    pub relative_decrease_tolerance: f64,
    /// Iterations spanned by the relative-decrease test.
    pub past_iterations: i64,
    /// Trial steps per line search before it gives up.
    pub max_line_search_steps: i64,
    /// Armijo (sufficient decrease) constant of the weak Wolfe conditions.
    pub armijo_c1: f64,
    /// Curvature constant of the weak Wolfe conditions.
    pub wolfe_c2: f64,
}

impl Default for SolverParams {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            memory: 8,
            gradient_tolerance: 1e-5,
            relative_decrease_tolerance: 1e-5,
            past_iterations: 3,
            max_line_search_steps: 40,
            armijo_c1: 1e-4,
            wolfe_c2: 0.9,
        }
    }
}

/// A* on the local costmap.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrontEndParams {
    /// Costmap values at or above this are obstacles (0 free .. 100 occupied).
    pub occupied_threshold: i64,
    /// Whether unknown cells (-1) may be crossed.
    pub unknown_is_free: bool,
    /// Node expansions before A* stops and returns the best partial path.
    pub max_expansions: i64,
    /// Extra clearance added to the robot's half width when inflating obstacles, metres.
    pub inflation_margin_m: f64,
    /// Clearance beyond the inflation the path keeps where there is room, metres: A* pays
    /// extra for cells closer than this to the inflated obstacles, and line-of-sight
    /// shortening never brings the path closer to them than the A* path was (up to this).
    /// Without it the path grazes every corner at the inflation margin, a few millimetres
    /// outside the planner's collision margin by the covering circles.
    pub preferred_clearance_m: f64,
    /// Extra cost per metre of a step at no preferred clearance at all, as a multiple of its
    /// length (falling linearly to 0 at `preferred_clearance_m`); 0 plans shortest paths.
    pub clearance_cost: f64,
}

impl Default for FrontEndParams {
    fn default() -> Self {
        Self {
            occupied_threshold: 65,
            unknown_is_free: true,
            max_expansions: 40_000,
            inflation_margin_m: 0.05,
            preferred_clearance_m: 0.3,
            clearance_cost: 2.0,
        }
    }
}

/// When to replan and what to do when planning fails.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplanParams {
    /// Replan from the measured state when the robot is farther than this from the plan, metres.
    pub tracking_error_m: f64,
    /// Replan at least this often, seconds (0 disables periodic replanning).
    pub period_s: f64,
    /// Step of the collision check of a plan, seconds.
    pub collision_check_dt_s: f64,
    /// How far ahead a plan is checked against fresh perception, seconds.
    pub collision_horizon_s: f64,
    /// Clearance from static obstacles below which the footprint counts as colliding, metres.
    /// The tracker's stop zone widens the footprint by its `lateral_margin_m` (5 cm), so a plan
    /// passing a jamb closer than that is one the tracker will not drive: the same 5 cm here.
    pub collision_margin_m: f64,
    /// Clearance from people below which the footprint counts as colliding, metres. People
    /// move and are predicted at constant velocity; a margin here turns many plans in a crowd
    /// into failures and braking (scene 2: more collisions with 5 cm, not fewer).
    pub people_collision_margin_m: f64,
    /// The goal counts as reached within this distance, metres.
    pub goal_tolerance_m: f64,
    /// ... and below this speed, m/s.
    pub goal_speed_tolerance_mps: f64,
    /// A goal farther than this from the current plan's goal is a new goal, metres.
    pub goal_change_m: f64,
    /// A new goal within this distance of the previous one is still warm-started from the
    /// previous plan (with the new end), metres; farther, the front end runs again.
    pub warm_goal_shift_m: f64,
    /// Deceleration of the braking trajectory, m/s^2.
    pub brake_decel_mps2: f64,
    /// Back-out recovery: after this many failed replans in a row against static obstacles
    /// (the robot at rest, e.g. stopped at a jamb pointing into the wall, where a forward-only
    /// car has no collision-free way on), the robot reverses along a short arc chosen to turn
    /// its heading toward the way on, then plans forward again. 0 disables it.
    pub recovery_after_failures: u32,
    /// Length of the back-out arc, metres (a half-length arc is tried when it does not fit).
    pub recovery_distance_m: f64,
    /// Peak speed while backing out, m/s.
    pub recovery_speed_mps: f64,
    /// Stall recovery: the robot within `stall_distance_m` of where it stood this long while
    /// it had a forward plan (not braking) and the goal was not reached, seconds, counts as
    /// blocked and backs out as above. It catches the tracker's safety stop holding the robot
    /// for an obstacle the plan passes closer than the tracker's stop zone allows (a door
    /// jamb beside the bumper), which no replan changes. 0 disables it.
    pub stall_timeout_s: f64,
    /// Movement that ends a stall, metres.
    pub stall_distance_m: f64,
    /// Blocked recovery: the robot within `stall_distance_m` of where it stood this long while
    /// every replan failed (it holds a braking plan) and the goal was not reached, seconds,
    /// backs out as above, if the arc is clear of people. It breaks the doorway standoff: a
    /// person waiting to come through a door the robot stands in, whose predicted path every
    /// forward plan must squeeze past, which waiting never ends. Not after `Unreachable`
    /// (the robot stands where the way ends; backing out would only shuttle). Longer than
    /// `stall_timeout_s` so that people crossing in front pass before it. 0 disables it.
    pub blocked_timeout_s: f64,
}

impl Default for ReplanParams {
    fn default() -> Self {
        Self {
            tracking_error_m: 0.3,
            period_s: 1.0,
            collision_check_dt_s: 0.05,
            collision_horizon_s: 3.0,
            collision_margin_m: 0.05,
            people_collision_margin_m: 0.0,
            goal_tolerance_m: 0.3,
            goal_speed_tolerance_mps: 0.1,
            goal_change_m: 0.2,
            warm_goal_shift_m: 1.0,
            brake_decel_mps2: 1.5,
            recovery_after_failures: 5,
            recovery_distance_m: 0.8,
            recovery_speed_mps: 0.3,
            stall_timeout_s: 5.0,
            stall_distance_m: 0.1,
            blocked_timeout_s: 8.0,
        }
    }
}

impl Default for StPlannerParams {
    fn default() -> Self {
        Self {
            // The delivery robot the simulator models (swan-sim's robot defaults).
            footprint: Footprint {
                front_m: 0.85,
                rear_m: 0.2,
                width_m: 0.7,
            },
            wheelbase_m: 0.65,
            max_steer_rad: 0.6,
            v_th_mps: 1.0,
            a_th_mps2: 1.0,
            yaw_rate_th_radps: 0.2,
            d_static_th_m: 1.0,
            d_dynamic_th_m: 1.0,
            default_weights: PlannerWeights::default(),
            pedestrian_polygon_sides: 0,
            scales: CostScales::default(),
            smooth_l1_eps: 1e-2,
            collision_penalty_factor: 20.0,
            hard_clearance_m: 0.1,
            yaw_rate_speed_eps_mps: 0.1,
            heading_speed_eps_mps: 0.05,
            min_start_speed_mps: 0.05,
            static_circles: 0,
            samples_per_piece: 16,
            piece_length_m: 1.5,
            max_pieces: 12,
            min_piece_duration_s: 0.05,
            solver: SolverParams::default(),
            front_end: FrontEndParams::default(),
            replan: ReplanParams::default(),
        }
    }
}

impl StPlannerParams {
    /// Largest flat-output curvature the steering allows, 1/m.
    pub fn max_curvature_per_m(&self) -> f64 {
        self.max_steer_rad.tan() / self.wheelbase_m
    }
}

impl NodeParams for StPlannerParams {
    fn validate(&self) -> Result<(), Violation> {
        let f = &self.footprint;
        check_range("footprint.front_m", f.front_m, -5.0, 5.0)?;
        check_range("footprint.rear_m", f.rear_m, -5.0, 5.0)?;
        if f.length_m().is_nan() || f.length_m() <= 0.0 {
            return Err(Violation::new(
                "footprint.front_m",
                f.front_m,
                format!("front_m + rear_m > 0 (rear_m = {})", f.rear_m),
            ));
        }
        check_range("footprint.width_m", f.width_m, 1e-3, 5.0)?;
        check_positive("wheelbase_m", self.wheelbase_m)?;
        check_range("max_steer_rad", self.max_steer_rad, 1e-3, 1.5)?;
        check_positive("v_th_mps", self.v_th_mps)?;
        check_positive("a_th_mps2", self.a_th_mps2)?;
        check_positive("yaw_rate_th_radps", self.yaw_rate_th_radps)?;
        check_range("d_static_th_m", self.d_static_th_m, 0.0, 10.0)?;
        check_range("d_dynamic_th_m", self.d_dynamic_th_m, 0.0, 10.0)?;
        for (name, w) in PlannerWeights::NAMES
            .iter()
            .zip(self.default_weights.to_array())
        {
            check_range(&format!("default_weights.{name}"), w, 0.0, 1e3)?;
        }
        if self.pedestrian_polygon_sides != 0 {
            check_range_int(
                "pedestrian_polygon_sides",
                self.pedestrian_polygon_sides,
                3,
                32,
            )?;
        }
        let s = &self.scales;
        check_range("scales.time_per_s", s.time_per_s, 0.0, 1e6)?;
        check_range("scales.feasibility", s.feasibility, 0.0, 1e6)?;
        check_range("scales.yaw_rate", s.yaw_rate, 0.0, 1e6)?;
        check_range("scales.static_obstacle", s.static_obstacle, 0.0, 1e6)?;
        check_range("scales.dynamic_obstacle", s.dynamic_obstacle, 0.0, 1e6)?;
        check_range("smooth_l1_eps", self.smooth_l1_eps, 1e-9, 1.0)?;
        check_range(
            "collision_penalty_factor",
            self.collision_penalty_factor,
            0.0,
            1e4,
        )?;
        check_range("hard_clearance_m", self.hard_clearance_m, 0.0, 2.0)?;
        check_range(
            "yaw_rate_speed_eps_mps",
            self.yaw_rate_speed_eps_mps,
            1e-4,
            1.0,
        )?;
        check_range(
            "heading_speed_eps_mps",
            self.heading_speed_eps_mps,
            1e-4,
            1.0,
        )?;
        check_range("min_start_speed_mps", self.min_start_speed_mps, 0.0, 1.0)?;
        check_range_int("static_circles", self.static_circles, 0, 16)?;
        check_range_int("samples_per_piece", self.samples_per_piece, 2, 128)?;
        check_range("piece_length_m", self.piece_length_m, 0.1, 20.0)?;
        check_range_int("max_pieces", self.max_pieces, 1, 64)?;
        check_range("min_piece_duration_s", self.min_piece_duration_s, 1e-3, 1.0)?;
        let o = &self.solver;
        check_range_int("solver.max_iterations", o.max_iterations, 1, 100_000)?;
        check_range_int("solver.memory", o.memory, 1, 64)?;
        check_range("solver.gradient_tolerance", o.gradient_tolerance, 0.0, 1.0)?;
        check_range(
            "solver.relative_decrease_tolerance",
            o.relative_decrease_tolerance,
            0.0,
            1.0,
        )?;
        check_range_int("solver.past_iterations", o.past_iterations, 1, 100)?;
        check_range_int(
            "solver.max_line_search_steps",
            o.max_line_search_steps,
            1,
            200,
        )?;
        check_range("solver.armijo_c1", o.armijo_c1, 1e-12, 0.5)?;
        if !(o.wolfe_c2 > o.armijo_c1 && o.wolfe_c2 < 1.0) {
            return Err(Violation::new(
                "solver.wolfe_c2",
                o.wolfe_c2,
                format!("(armijo_c1 = {}, 1)", o.armijo_c1),
            ));
        }
        let fe = &self.front_end;
        check_range_int(
            "front_end.occupied_threshold",
            fe.occupied_threshold,
            1,
            100,
        )?;
        check_range_int("front_end.max_expansions", fe.max_expansions, 1, 10_000_000)?;
        check_range(
            "front_end.inflation_margin_m",
            fe.inflation_margin_m,
            0.0,
            2.0,
        )?;
        check_range(
            "front_end.preferred_clearance_m",
            fe.preferred_clearance_m,
            0.0,
            2.0,
        )?;
        check_range("front_end.clearance_cost", fe.clearance_cost, 0.0, 100.0)?;

        let r = &self.replan;
        check_positive("replan.tracking_error_m", r.tracking_error_m)?;
        check_range("replan.period_s", r.period_s, 0.0, 3600.0)?;
        check_range(
            "replan.collision_check_dt_s",
            r.collision_check_dt_s,
            1e-3,
            1.0,
        )?;
        check_range(
            "replan.collision_horizon_s",
            r.collision_horizon_s,
            0.0,
            60.0,
        )?;
        check_range("replan.collision_margin_m", r.collision_margin_m, -1.0, 2.0)?;
        check_range(
            "replan.people_collision_margin_m",
            r.people_collision_margin_m,
            -1.0,
            2.0,
        )?;
        check_positive("replan.goal_tolerance_m", r.goal_tolerance_m)?;
        check_range(
            "replan.goal_speed_tolerance_mps",
            r.goal_speed_tolerance_mps,
            0.0,
            10.0,
        )?;
        check_positive("replan.goal_change_m", r.goal_change_m)?;
        check_range("replan.warm_goal_shift_m", r.warm_goal_shift_m, 0.0, 100.0)?;
        check_positive("replan.brake_decel_mps2", r.brake_decel_mps2)?;
        check_range(
            "replan.recovery_distance_m",
            r.recovery_distance_m,
            0.05,
            5.0,
        )?;
        check_range("replan.recovery_speed_mps", r.recovery_speed_mps, 0.01, 2.0)?;
        check_range("replan.stall_timeout_s", r.stall_timeout_s, 0.0, 600.0)?;
        check_range("replan.stall_distance_m", r.stall_distance_m, 0.0, 10.0)?;
        check_range("replan.blocked_timeout_s", r.blocked_timeout_s, 0.0, 600.0)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swan_common::params::load;

    #[test]
    fn defaults_are_valid_and_load() {
        StPlannerParams::default()
            .validate()
            .expect("defaults valid");
        let loaded = load::<StPlannerParams>("st_planner", "/", &[], &[]).expect("loads");
        assert_eq!(loaded.params, StPlannerParams::default());
    }

    /// The dumped defaults (what `--dump-params` writes) load back to the same struct.
    #[test]
    fn dumped_defaults_round_trip() {
        let text = swan_common::params::dump_yaml("st_planner", &StPlannerParams::default())
            .expect("dumps");
        let path = std::env::temp_dir().join(format!("st_planner_{}.yaml", std::process::id()));
        std::fs::write(&path, text).expect("writes");
        let loaded = load::<StPlannerParams>("st_planner", "/", std::slice::from_ref(&path), &[]);
        let _ = std::fs::remove_file(&path);
        assert_eq!(loaded.expect("loads").params, StPlannerParams::default());
    }

    #[test]
    fn overrides_and_violations_name_the_key() {
        let loaded = load::<StPlannerParams>(
            "st_planner",
            "/",
            &[],
            &[("solver.max_iterations".into(), "50".into())],
        )
        .expect("loads");
        assert_eq!(loaded.params.solver.max_iterations, 50);
        let err = load::<StPlannerParams>(
            "st_planner",
            "/",
            &[],
            &[("replan.brake_decel_mps2".into(), "-1.0".into())],
        )
        .expect_err("negative deceleration rejected");
        assert!(err.to_string().contains("replan.brake_decel_mps2"), "{err}");
        let mut p = StPlannerParams::default();
        p.solver.wolfe_c2 = 1e-5;
        assert_eq!(
            p.validate().map_err(|v| v.key),
            Err("solver.wolfe_c2".to_string())
        );
    }
}
