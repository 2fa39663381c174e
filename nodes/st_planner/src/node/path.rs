//! The global path (`/plan`) and the local goal taken along it.

use glam::DVec2;

use crate::planner::Goal;

/// A path to follow, with the robot's progress along it.
#[derive(Debug, Clone, PartialEq)]
pub struct PathFollower {
    frame_id: String,
    points: Vec<DVec2>,
    /// Arc length at each point.
    cum_m: Vec<f64>,
    /// How far along the path the robot has come (never decreases).
    progress_m: Option<f64>,
    /// The goal handed out last (kept while the new one is within `goal_change_m`).
    held: Option<(DVec2, Goal)>,
}

impl PathFollower {
    /// `None` for an empty path (which cancels navigation). Repeated points are merged.
    pub fn new(frame_id: String, points: Vec<DVec2>) -> Option<Self> {
        let mut pts: Vec<DVec2> = Vec::with_capacity(points.len());
        for p in points {
            if pts.last().is_none_or(|q: &DVec2| (*q - p).length() > 1e-6) {
                pts.push(p);
            }
        }
        if pts.is_empty() {
            return None;
        }
        let mut cum = Vec::with_capacity(pts.len());
        let mut s = 0.0;
        for (i, p) in pts.iter().enumerate() {
            if i > 0 {
                s += (*p - pts[i - 1]).length();
            }
            cum.push(s);
        }
        Some(Self {
            frame_id,
            points: pts,
            cum_m: cum,
            progress_m: None,
            held: None,
        })
    }

    pub fn frame_id(&self) -> &str {
        &self.frame_id
    }

    pub fn points(&self) -> &[DVec2] {
        &self.points
    }

    pub fn length_m(&self) -> f64 {
        self.cum_m.last().copied().unwrap_or(0.0)
    }

    /// Forgets the progress (time went back: the robot may be anywhere along the path again).
    pub fn restart(&mut self) {
        self.progress_m = None;
        self.held = None;
    }

    fn point_at(&self, s: f64) -> DVec2 {
        let s = s.clamp(0.0, self.length_m());
        if self.points.len() == 1 {
            return self.points[0];
        }
        let i = self
            .cum_m
            .partition_point(|&c| c <= s)
            .clamp(1, self.points.len() - 1);
        let (a, b) = (self.points[i - 1], self.points[i]);
        let span = self.cum_m[i] - self.cum_m[i - 1];
        let f = if span > 0.0 {
            (s - self.cum_m[i - 1]) / span
        } else {
            0.0
        };
        a + (b - a) * f.clamp(0.0, 1.0)
    }

    /// Projects `robot` (path frame) onto the path: the first time over all of it, later
    /// forward from the progress so far, at most `window_m` ahead.
    fn advance(&mut self, robot: DVec2, window_m: f64) -> f64 {
        let (from, to) = match self.progress_m {
            Some(p) => (p, p + window_m),
            None => (0.0, f64::INFINITY),
        };
        let mut best = (f64::INFINITY, self.progress_m.unwrap_or(0.0));
        for i in 1..self.points.len() {
            if self.cum_m[i] < from || self.cum_m[i - 1] > to {
                continue;
            }
            let (a, b) = (self.points[i - 1], self.points[i]);
            let ab = b - a;
            let f = ((robot - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
            let d = (a + ab * f - robot).length();
            let s = (self.cum_m[i - 1] + f * ab.length()).max(from);
            if d < best.0 - 1e-9 {
                best = (d, s);
            }
        }
        let s = best.1.max(self.progress_m.unwrap_or(0.0));
        self.progress_m = Some(s);
        s
    }

    /// The local goal (path frame) for a robot at `robot` (path frame): `lookahead_m` ahead of
    /// its projection, passed at `speed_mps` along the path; the path's end (a stop) when that
    /// is closer. A new goal within `hold_m` of the last one keeps the last one, so the
    /// core is not replanned for every centimetre the goal slides.
    pub fn local_goal(
        &mut self,
        robot: DVec2,
        lookahead_m: f64,
        speed_mps: f64,
        hold_m: f64,
    ) -> Goal {
        let s = self.advance(robot, lookahead_m);
        let len = self.length_m();
        let goal = if s + lookahead_m >= len - 1e-9 {
            Goal::stop_at(*self.points.last().unwrap_or(&DVec2::ZERO))
        } else {
            let at = s + lookahead_m;
            let p = self.point_at(at);
            let q = self.point_at((at + 0.5).min(len));
            let dir = q - p;
            Goal {
                position_m: p,
                heading_rad: (dir.length() > 1e-6).then(|| dir.y.atan2(dir.x)),
                speed_mps: if dir.length() > 1e-6 { speed_mps } else { 0.0 },
            }
        };
        if let Some((pos, held)) = self.held
            && (pos - goal.position_m).length() <= hold_m
            && (held.speed_mps > 0.0) == (goal.speed_mps > 0.0)
        {
            return held;
        }
        self.held = Some((goal.position_m, goal));
        goal
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_goal_advances_along_the_path_and_stops_at_its_end() {
        let pts: Vec<DVec2> = (0..=200).map(|i| DVec2::new(i as f64 * 0.1, 0.0)).collect();
        let mut f = PathFollower::new("map".into(), pts).expect("test input");
        let g = f.local_goal(DVec2::new(0.0, 0.3), 7.0, 1.0, 0.2);
        assert!(
            (g.position_m - DVec2::new(7.0, 0.0)).length() < 1e-9,
            "{g:?}"
        );
        assert_eq!(g.heading_rad, Some(0.0));
        assert_eq!(g.speed_mps, 1.0);
        // A small step keeps the held goal; a larger one moves it.
        assert_eq!(f.local_goal(DVec2::new(0.1, 0.0), 7.0, 1.0, 0.2), g);
        let g2 = f.local_goal(DVec2::new(3.0, 0.0), 7.0, 1.0, 0.2);
        assert!((g2.position_m.x - 10.0).abs() < 1e-9);
        // Progress never goes back.
        let g3 = f.local_goal(DVec2::new(1.0, 0.0), 7.0, 1.0, 0.2);
        assert_eq!(g3, g2);
        // At most the lookahead is searched ahead per cycle (no jumps to a distant loop of the path).
        let g4 = f.local_goal(DVec2::new(14.0, 0.0), 7.0, 1.0, 0.2);
        assert!((g4.position_m.x - 17.0).abs() < 0.15, "{g4:?}");
        let end = f.local_goal(DVec2::new(14.0, 0.0), 7.0, 1.0, 0.2);
        assert_eq!(end, Goal::stop_at(DVec2::new(20.0, 0.0)));
        // Restarted (time went back), the robot is projected over the whole path again.
        f.restart();
        let again = f.local_goal(DVec2::new(1.0, 0.0), 7.0, 1.0, 0.2);
        assert!((again.position_m.x - 8.0).abs() < 1e-9, "{again:?}");
    }

    #[test]
    fn an_empty_path_is_none_and_repeated_points_merge() {
        assert!(PathFollower::new("map".into(), Vec::new()).is_none());
        let f = PathFollower::new("map".into(), vec![DVec2::ZERO, DVec2::ZERO, DVec2::X])
            .expect("two distinct points");
        assert_eq!(f.points().len(), 2);
        assert!((f.length_m() - 1.0).abs() < 1e-12);
    }
}
