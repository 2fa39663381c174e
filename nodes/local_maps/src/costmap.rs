//! The rolling-window static layer: ray-traced clearing, obstacle marking, decay of cells not
//! seen for a while, returns on tracked people's legs left out, optional prior map.
//!
//! The window is axis-aligned in the fixed frame and snapped to whole cells of a global
//! lattice (`origin = origin_cell * resolution`), so moving it shifts cell contents exactly.
//! Each cell remembers when it was last observed; a cell unobserved for `persistence_s`
//! reverts to its background, the prior map's value under its centre or unknown.

use crate::params::CostmapParams;
use crate::raster;
use glam::DVec2;
use swan_common::grid::occupancy::{FREE, OCCUPIED, UNKNOWN};
use swan_common::{GridMap, Person, Pose2, Scan, Time};

/// One lidar scan with where it was taken.
#[derive(Clone, Copy, Debug)]
pub struct ScanInput<'a> {
    pub scan: &'a Scan,
    /// The lidar's mount pose in `base_link` (from `/tf_static`).
    pub mount_in_base: Pose2,
    /// The robot's pose in the fixed frame at the scan's stamp.
    pub robot_pose: Pose2,
}

/// What the last integration did with its beams.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ScanStats {
    pub scans_used: usize,
    /// Scans with a non-finite pose, mount or beam geometry.
    pub scans_rejected: usize,
    /// Returns that marked an obstacle cell inside the window.
    pub beams_marked: usize,
    /// Returns beyond `mark_max_range_m` (their ray still clears).
    pub beams_beyond_mark_range: usize,
    /// `+inf` or beyond `range_max`: cleared out to `no_return_clear_range_m`.
    pub beams_no_return: usize,
    /// NaN, `-inf`, non-positive or below `range_min`: ignored.
    pub beams_invalid: usize,
    /// Returns within `person_exclusion_radius_m` of a tracked person.
    pub beams_on_people: usize,
    /// Returns whose end point fell outside the window.
    pub marks_outside_window: usize,
}

const NEVER: i64 = i64::MIN;

#[derive(Clone, Debug)]
pub struct RollingCostmap {
    grid: GridMap<i8>,
    origin_cell: [i64; 2],
    /// Per cell, the stamp (ns) of its last observation, or `NEVER`.
    last_seen_ns: Vec<i64>,
    prior: Option<GridMap<i8>>,
    initialised: bool,
    marks: Vec<(usize, i64)>,
    shift_data: Vec<i8>,
    shift_seen: Vec<i64>,
}

impl RollingCostmap {
    /// An unplaced window; the first [`Self::recentre`] places it.
    pub fn new(params: &CostmapParams, frame_id: &str) -> Self {
        let (w, h) = params.cells();
        Self {
            grid: GridMap::new(frame_id, DVec2::ZERO, params.resolution_m, w, h, UNKNOWN),
            origin_cell: [0, 0],
            last_seen_ns: vec![NEVER; w * h],
            prior: None,
            initialised: false,
            marks: Vec::new(),
            shift_data: Vec::new(),
            shift_seen: Vec::new(),
        }
    }

    /// Whether the window matches `params` (size and resolution) and `frame_id`.
    pub fn matches(&self, params: &CostmapParams, frame_id: &str) -> bool {
        (self.grid.width, self.grid.height) == params.cells()
            && self.grid.resolution_m == params.resolution_m
            && self.grid.frame_id == frame_id
    }

    pub fn grid(&self) -> &GridMap<i8> {
        &self.grid
    }

    pub fn prior(&self) -> Option<&GridMap<i8>> {
        self.prior.as_ref()
    }

    /// Sets (or removes) the prior map. Cells never observed, or decayed, take its values.
    /// The caller ([`crate::LocalMapsState::set_prior_map`]) checks its frame and consistency.
    pub(crate) fn set_prior(&mut self, prior: Option<GridMap<i8>>) {
        self.prior = prior;
        if !self.initialised {
            return;
        }
        for iy in 0..self.grid.height {
            for ix in 0..self.grid.width {
                let i = self.grid.index(ix, iy);
                if self.last_seen_ns[i] == NEVER {
                    self.grid.data[i] = self.background(ix, iy);
                }
            }
        }
    }

    /// Forgets every observation (after a time jump, say); the window is placed again by the
    /// next [`Self::recentre`].
    pub fn reset(&mut self) {
        self.initialised = false;
        self.grid.data.fill(UNKNOWN);
        self.last_seen_ns.fill(NEVER);
    }

    fn background(&self, ix: usize, iy: usize) -> i8 {
        match &self.prior {
            Some(p) => p
                .at(self.grid.cell_centre(ix, iy))
                .map_or(UNKNOWN, |&v| v.clamp(UNKNOWN, OCCUPIED)),
            None => UNKNOWN,
        }
    }

    /// Moves the window so that `robot` lies in its centre cell, keeping the contents of the
    /// cells still inside. Returns the shift in cells. A non-finite `robot` leaves it in place.
    pub fn recentre(&mut self, robot: DVec2) -> (i64, i64) {
        if !robot.is_finite() {
            return (0, 0);
        }
        let res = self.grid.resolution_m;
        let (w, h) = (self.grid.width, self.grid.height);
        // Far beyond any real odometry, and keeps the i64 arithmetic below from overflowing.
        let cell = |v: f64| (v / res).floor().clamp(-1e15, 1e15) as i64;
        let new_origin = [
            cell(robot.x) - (w / 2) as i64,
            cell(robot.y) - (h / 2) as i64,
        ];
        if !self.initialised {
            self.initialised = true;
            self.set_origin(new_origin);
            self.last_seen_ns.fill(NEVER);
            for iy in 0..h {
                for ix in 0..w {
                    let i = self.grid.index(ix, iy);
                    self.grid.data[i] = self.background(ix, iy);
                }
            }
            return (0, 0);
        }
        let dx = new_origin[0] - self.origin_cell[0];
        let dy = new_origin[1] - self.origin_cell[1];
        if dx == 0 && dy == 0 {
            return (0, 0);
        }
        self.shift_data.clear();
        self.shift_data.extend_from_slice(&self.grid.data);
        self.shift_seen.clear();
        self.shift_seen.extend_from_slice(&self.last_seen_ns);
        self.set_origin(new_origin);
        for iy in 0..h {
            for ix in 0..w {
                let (ox, oy) = (ix as i64 + dx, iy as i64 + dy);
                let i = iy * w + ix;
                if (0..w as i64).contains(&ox) && (0..h as i64).contains(&oy) {
                    let j = oy as usize * w + ox as usize;
                    self.grid.data[i] = self.shift_data[j];
                    self.last_seen_ns[i] = self.shift_seen[j];
                } else {
                    self.grid.data[i] = self.background(ix, iy);
                    self.last_seen_ns[i] = NEVER;
                }
            }
        }
        (dx, dy)
    }

    fn set_origin(&mut self, origin_cell: [i64; 2]) {
        self.origin_cell = origin_cell;
        let res = self.grid.resolution_m;
        self.grid.origin_m = DVec2::new(origin_cell[0] as f64 * res, origin_cell[1] as f64 * res);
    }

    /// Reverts cells unobserved for longer than `persistence_s` at `now` to their background.
    pub fn decay(&mut self, params: &CostmapParams, now: Time) -> usize {
        let persist_ns = Time::from_secs_f64(params.persistence_s).nanos;
        let mut decayed = 0;
        for iy in 0..self.grid.height {
            for ix in 0..self.grid.width {
                let i = iy * self.grid.width + ix;
                let seen = self.last_seen_ns[i];
                if seen != NEVER && now.nanos.saturating_sub(seen) > persist_ns {
                    self.grid.data[i] = self.background(ix, iy);
                    self.last_seen_ns[i] = NEVER;
                    decayed += 1;
                }
            }
        }
        decayed
    }

    /// Ray-traces all `scans` (clearing) and then marks their returns, so that one scan's
    /// free space cannot erase the other's obstacles in the same update.
    pub fn integrate(
        &mut self,
        params: &CostmapParams,
        scans: &[ScanInput<'_>],
        people: &[Person],
    ) -> ScanStats {
        let mut stats = ScanStats::default();
        self.marks.clear();
        if !self.initialised {
            stats.scans_rejected = scans.len();
            return stats;
        }
        let exclusion2 = params.person_exclusion_radius_m * params.person_exclusion_radius_m;
        for input in scans {
            let scan = input.scan;
            let sensor = input.robot_pose.compose(&input.mount_in_base);
            let geometry_ok = sensor.is_finite()
                && input.robot_pose.is_finite()
                && input.mount_in_base.is_finite()
                && scan.angle_min_rad.is_finite()
                && scan.angle_increment_rad.is_finite()
                && !scan.range_min_m.is_nan()
                && !scan.range_max_m.is_nan();
            if !geometry_ok {
                stats.scans_rejected += 1;
                continue;
            }
            stats.scans_used += 1;
            let stamp = scan.stamp.nanos;
            let o = sensor.position();
            for (i, &r32) in scan.ranges_m.iter().enumerate() {
                let r = f64::from(r32);
                if r.is_nan() {
                    stats.beams_invalid += 1;
                    continue;
                }
                let no_return = r == f64::INFINITY || r > scan.range_max_m;
                if !no_return && (r < scan.range_min_m || r <= 0.0) {
                    stats.beams_invalid += 1;
                    continue;
                }
                let (s, c) = (sensor.yaw_rad + scan.beam_angle_rad(i)).sin_cos();
                let dir = DVec2::new(c, s);
                if no_return {
                    stats.beams_no_return += 1;
                    let len = params.no_return_clear_range_m.min(params.clear_max_range_m);
                    self.clear_ray(o, o + dir * len, false, stamp);
                    continue;
                }
                let end = o + dir * r;
                let on_person = people.iter().any(|p| {
                    p.position_m.is_finite() && (end - p.position_m).length_squared() <= exclusion2
                });
                let hit_in_clear_range = r <= params.clear_max_range_m;
                let clear_end = o + dir * r.min(params.clear_max_range_m);
                // The hit cell is kept out of clearing unless the hit is a leg: a leg's cell is
                // cleared so that marks made before the person was tracked go away.
                self.clear_ray(o, clear_end, hit_in_clear_range && !on_person, stamp);
                if on_person {
                    stats.beams_on_people += 1;
                } else if r > params.mark_max_range_m {
                    stats.beams_beyond_mark_range += 1;
                } else if let Some((ix, iy)) = self.grid.cell_of(end) {
                    self.marks.push((self.grid.index(ix, iy), stamp));
                    stats.beams_marked += 1;
                } else {
                    stats.marks_outside_window += 1;
                }
            }
        }
        for &(i, stamp) in &self.marks {
            self.grid.data[i] = OCCUPIED;
            self.last_seen_ns[i] = stamp;
        }
        stats
    }

    /// Marks free every cell of the window the ray `from -> to` passes through, the cell of
    /// `to` excepted when `keep_end`.
    fn clear_ray(&mut self, from: DVec2, to: DVec2, keep_end: bool, stamp: i64) {
        let res = self.grid.resolution_m;
        let (w, h) = (self.grid.width, self.grid.height);
        let a = (from - self.grid.origin_m) / res;
        let b = (to - self.grid.origin_m) / res;
        let end_cell = (b.x.floor() as i64, b.y.floor() as i64);
        let Some((s, e)) = raster::clip_to_box(a, b, w as f64, h as f64) else {
            return;
        };
        let data = &mut self.grid.data;
        let seen = &mut self.last_seen_ns;
        let end = (keep_end
            && (0..w as i64).contains(&end_cell.0)
            && (0..h as i64).contains(&end_cell.1))
        .then(|| end_cell.1 as usize * w + end_cell.0 as usize);
        raster::traverse_fast(s, e, w + h + 4, |ix, iy| {
            // Negative indices wrap to huge values and fail the bounds test.
            let (x, y) = (ix as usize, iy as usize);
            if x < w && y < h {
                let i = y * w + x;
                if Some(i) != end {
                    data[i] = FREE;
                    seen[i] = stamp;
                }
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> CostmapParams {
        CostmapParams {
            width_m: 4.0,
            height_m: 4.0,
            ..CostmapParams::default()
        }
    }

    /// A scan whose beams all read `r`, `n` beams over the full circle.
    fn ring(n: usize, r: f32, stamp: Time) -> Scan {
        Scan {
            stamp,
            frame_id: "laser".into(),
            angle_min_rad: -std::f64::consts::PI,
            angle_increment_rad: 2.0 * std::f64::consts::PI / n as f64,
            time_increment_s: 0.0,
            scan_time_s: 0.1,
            range_min_m: 0.05,
            range_max_m: 20.0,
            ranges_m: vec![r; n],
            intensities: vec![],
        }
    }

    fn one_beam(r: f32, stamp: Time) -> Scan {
        Scan {
            angle_min_rad: 0.0,
            angle_increment_rad: 0.01,
            ranges_m: vec![r],
            ..ring(1, r, stamp)
        }
    }

    fn at(m: &RollingCostmap, x: f64, y: f64) -> i8 {
        *m.grid().at(DVec2::new(x, y)).expect("inside")
    }

    fn integrate(
        m: &mut RollingCostmap,
        p: &CostmapParams,
        scan: &Scan,
        pose: Pose2,
        people: &[Person],
    ) -> ScanStats {
        m.integrate(
            p,
            &[ScanInput {
                scan,
                mount_in_base: Pose2::new(0.2, 0.0, 0.0),
                robot_pose: pose,
            }],
            people,
        )
    }

    #[test]
    fn marks_clears_and_keeps_unknown_behind() {
        let p = params();
        let mut m = RollingCostmap::new(&p, "odom");
        m.recentre(DVec2::ZERO);
        let s = integrate(&mut m, &p, &one_beam(1.0, Time::ZERO), Pose2::IDENTITY, &[]);
        assert_eq!(s.beams_marked, 1);
        // Lidar at x = 0.2, hit at x = 1.2.
        assert_eq!(at(&m, 1.25, 0.05), OCCUPIED);
        assert_eq!(at(&m, 0.65, 0.05), FREE);
        assert_eq!(at(&m, 0.25, 0.05), FREE);
        assert_eq!(at(&m, 1.45, 0.05), UNKNOWN);
        assert_eq!(at(&m, 0.65, 0.55), UNKNOWN);
    }

    #[test]
    fn no_return_clears_to_its_range_and_marks_nothing() {
        let mut p = params();
        p.no_return_clear_range_m = 1.0;
        let mut m = RollingCostmap::new(&p, "odom");
        m.recentre(DVec2::ZERO);
        let s = integrate(
            &mut m,
            &p,
            &one_beam(f32::INFINITY, Time::ZERO),
            Pose2::IDENTITY,
            &[],
        );
        assert_eq!((s.beams_no_return, s.beams_marked), (1, 0));
        // Lidar at x = 0.2: the cell holding the ray's end at x = 1.2 is cleared too.
        assert_eq!(at(&m, 1.25, 0.05), FREE);
        assert_eq!(at(&m, 1.35, 0.05), UNKNOWN);
        assert!(m.grid().data.iter().all(|&c| c != OCCUPIED));
        // Beyond range_max reads as no return too.
        let s = integrate(
            &mut m,
            &p,
            &one_beam(25.0, Time::ZERO),
            Pose2::IDENTITY,
            &[],
        );
        assert_eq!(s.beams_no_return, 1);
    }

    #[test]
    fn invalid_beams_and_scans_are_counted() {
        let p = params();
        let mut m = RollingCostmap::new(&p, "odom");
        m.recentre(DVec2::ZERO);
        let mut scan = ring(4, 1.0, Time::ZERO);
        scan.ranges_m = vec![f32::NAN, f32::NEG_INFINITY, 0.01, -1.0];
        let s = integrate(&mut m, &p, &scan, Pose2::IDENTITY, &[]);
        assert_eq!(s.beams_invalid, 4);
        assert!(m.grid().data.iter().all(|&c| c == UNKNOWN));
        let s = integrate(&mut m, &p, &scan, Pose2::new(f64::NAN, 0.0, 0.0), &[]);
        assert_eq!((s.scans_rejected, s.scans_used), (1, 0));
        scan.angle_increment_rad = f64::INFINITY;
        let s = integrate(&mut m, &p, &scan, Pose2::IDENTITY, &[]);
        assert_eq!(s.scans_rejected, 1);
    }

    #[test]
    fn legs_are_left_out_and_cleared() {
        let p = params();
        let mut m = RollingCostmap::new(&p, "odom");
        m.recentre(DVec2::ZERO);
        integrate(&mut m, &p, &one_beam(1.0, Time::ZERO), Pose2::IDENTITY, &[]);
        assert_eq!(at(&m, 1.25, 0.05), OCCUPIED);
        let person = Person {
            id: 3,
            position_m: DVec2::new(1.3, 0.1),
            velocity_mps: DVec2::ZERO,
            radius_m: 0.3,
            reliability: 1.0,
        };
        let s = integrate(
            &mut m,
            &p,
            &one_beam(1.0, Time::ZERO),
            Pose2::IDENTITY,
            &[person],
        );
        assert_eq!((s.beams_on_people, s.beams_marked), (1, 0));
        assert_eq!(at(&m, 1.25, 0.05), FREE);
    }

    #[test]
    fn clearing_does_not_erase_same_update_marks() {
        let p = params();
        let mut m = RollingCostmap::new(&p, "odom");
        m.recentre(DVec2::ZERO);
        // Rear lidar sees a wall at x = 1.2; the front one's ray passes through it further.
        let short = one_beam(1.0, Time::ZERO);
        let long = one_beam(1.5, Time::ZERO);
        let mount = Pose2::new(0.2, 0.0, 0.0);
        m.integrate(
            &p,
            &[
                ScanInput {
                    scan: &short,
                    mount_in_base: mount,
                    robot_pose: Pose2::IDENTITY,
                },
                ScanInput {
                    scan: &long,
                    mount_in_base: mount,
                    robot_pose: Pose2::IDENTITY,
                },
            ],
            &[],
        );
        assert_eq!(at(&m, 1.25, 0.05), OCCUPIED);
        assert_eq!(at(&m, 1.75, 0.05), OCCUPIED);
    }

    #[test]
    fn decay_after_persistence() {
        let p = params();
        let mut m = RollingCostmap::new(&p, "odom");
        m.recentre(DVec2::ZERO);
        integrate(
            &mut m,
            &p,
            &one_beam(1.0, Time::from_secs_f64(1.0)),
            Pose2::IDENTITY,
            &[],
        );
        assert_eq!(m.decay(&p, Time::from_secs_f64(1.0 + p.persistence_s)), 0);
        assert_eq!(at(&m, 1.25, 0.05), OCCUPIED);
        assert!(m.decay(&p, Time::from_secs_f64(1.1 + p.persistence_s)) > 0);
        assert_eq!(at(&m, 1.25, 0.05), UNKNOWN);
        assert_eq!(at(&m, 0.65, 0.05), UNKNOWN);
    }

    #[test]
    fn shift_keeps_world_contents() {
        let p = params();
        let mut m = RollingCostmap::new(&p, "odom");
        m.recentre(DVec2::ZERO);
        integrate(&mut m, &p, &one_beam(1.0, Time::ZERO), Pose2::IDENTITY, &[]);
        let before = m.grid().clone();
        assert_eq!(m.recentre(DVec2::new(0.73, -0.41)), (7, -5));
        for iy in 0..before.height {
            for ix in 0..before.width {
                let c = before.cell_centre(ix, iy);
                if let Some(&v) = m.grid().at(c) {
                    assert_eq!(v, before.data[before.index(ix, iy)], "cell at {c}");
                }
            }
        }
        // Cells that entered the window are unknown.
        assert_eq!(at(&m, 2.6, -2.4), UNKNOWN);
        // A jump beyond the window forgets everything.
        m.recentre(DVec2::new(50.0, 0.0));
        assert!(m.grid().data.iter().all(|&c| c == UNKNOWN));
    }

    #[test]
    fn prior_seeds_unobserved_cells() {
        let p = params();
        let mut m = RollingCostmap::new(&p, "odom");
        let mut prior = GridMap::new("odom", DVec2::new(-5.0, -5.0), 0.05, 200, 200, FREE);
        // A prior wall at x in [0.95, 1.15).
        for iy in 0..200 {
            for ix in 119..123 {
                *prior.get_mut(ix, iy).expect("in") = OCCUPIED;
            }
        }
        m.set_prior(Some(prior));
        m.recentre(DVec2::ZERO);
        assert_eq!(at(&m, 1.05, 0.5), OCCUPIED);
        assert_eq!(at(&m, 0.55, 0.5), FREE);
        // Observation overrides the prior; decay brings it back.
        integrate(&mut m, &p, &one_beam(1.5, Time::ZERO), Pose2::IDENTITY, &[]);
        assert_eq!(at(&m, 1.05, 0.05), FREE);
        m.decay(&p, Time::from_secs_f64(10.0));
        assert_eq!(at(&m, 1.05, 0.05), OCCUPIED);
        m.set_prior(None);
        assert_eq!(at(&m, 1.05, 0.05), UNKNOWN);
    }

    /// Guards the kept-out hit cell of a ray whose end lies beyond the window's right edge:
    /// its row-major index must not alias a cell of the next row (here the lidar's own cell).
    #[test]
    fn regression_hit_cell_outside_window_does_not_alias() {
        let p = params();
        let mut m = RollingCostmap::new(&p, "odom");
        m.recentre(DVec2::ZERO);
        // Window x in [-2, 2): the lidar at (-1.95, 0.15) is in cell (0, 21), the hit at
        // (2.05, 0.05) in cell (40, 20), one past the edge; 20 * 40 + 40 = 21 * 40 + 0.
        let target = DVec2::new(2.05, 0.05);
        let lidar = DVec2::new(-1.95, 0.15);
        let d = target - lidar;
        let scan = Scan {
            angle_min_rad: d.y.atan2(d.x),
            ..one_beam(d.length() as f32, Time::ZERO)
        };
        let s = m.integrate(
            &p,
            &[ScanInput {
                scan: &scan,
                mount_in_base: Pose2::new(lidar.x, lidar.y, 0.0),
                robot_pose: Pose2::IDENTITY,
            }],
            &[],
        );
        assert_eq!(s.marks_outside_window, 1);
        assert_eq!(at(&m, -1.95, 0.15), FREE);
    }

    #[test]
    fn full_ring_closes_a_room() {
        let p = params();
        let mut m = RollingCostmap::new(&p, "odom");
        m.recentre(DVec2::ZERO);
        let s = m.integrate(
            &p,
            &[ScanInput {
                scan: &ring(540, 1.5, Time::ZERO),
                mount_in_base: Pose2::IDENTITY,
                robot_pose: Pose2::IDENTITY,
            }],
            &[],
        );
        assert_eq!(s.beams_marked, 540);
        // Every cell well inside the circle is free, every cell well outside unknown.
        for iy in 0..m.grid().height {
            for ix in 0..m.grid().width {
                let c = m.grid().cell_centre(ix, iy);
                let v = m.grid().data[m.grid().index(ix, iy)];
                if c.length() < 1.3 {
                    assert_eq!(v, FREE, "{c}");
                } else if c.length() > 1.7 {
                    assert_eq!(v, UNKNOWN, "{c}");
                }
            }
        }
    }
}
