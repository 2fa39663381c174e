//! Pictures of scenes and episodes, as PNG (a small rasteriser of our own) or SVG, from one
//! display list. No text: a 1 m grid (darker every 5 m) gives the scale.
//!
//! Colours: walls black, obstacles grey, pedestrian routes pale blue, people blue (body
//! outline and the two legs), robot starts green, goals red, the robot's path dark blue with
//! its footprint every second, contacts orange and active collisions red.

use crate::sim::{ContactWith, Event, SimState};
use crate::world::World;
use std::fmt::Write as _;
use swan_common::{DVec2, Footprint, Pose2};

pub type Rgb = [u8; 3];

/// Largest image `rasterise` makes (about 100 MB of RGB).
pub const MAX_PIXELS: usize = 32_000_000;

pub const WALL: Rgb = [20, 20, 20];
pub const OBSTACLE: Rgb = [150, 150, 150];
pub const ROUTE: Rgb = [170, 200, 240];
pub const PERSON: Rgb = [40, 90, 200];
pub const START: Rgb = [30, 150, 60];
pub const GOAL: Rgb = [210, 30, 30];
pub const PATH: Rgb = [20, 40, 120];
pub const CONTACT: Rgb = [250, 150, 20];
pub const COLLISION: Rgb = [230, 0, 0];
const GRID: Rgb = [235, 235, 235];
const GRID5: Rgb = [205, 205, 205];

/// One thing to draw, in world coordinates (metres).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    Polygon {
        points: Vec<DVec2>,
        fill: Rgb,
    },
    Polyline {
        points: Vec<DVec2>,
        width_m: f64,
        colour: Rgb,
    },
    Disc {
        centre: DVec2,
        radius_m: f64,
        fill: Rgb,
    },
    Ring {
        centre: DVec2,
        radius_m: f64,
        width_m: f64,
        colour: Rgb,
    },
}

/// A picture: world bounds plus a display list, drawn in order.
#[derive(Clone, Debug, PartialEq)]
pub struct Picture {
    pub min: DVec2,
    pub max: DVec2,
    pub shapes: Vec<Shape>,
}

impl Picture {
    /// An empty picture of the scene's bounds with the grid.
    pub fn new(min: DVec2, max: DVec2) -> Self {
        let mut p = Picture {
            min,
            max,
            shapes: Vec::new(),
        };
        let (x0, x1) = (min.x.ceil() as i64, max.x.floor() as i64);
        let (y0, y1) = (min.y.ceil() as i64, max.y.floor() as i64);
        for x in x0..=x1 {
            let c = if x % 5 == 0 { GRID5 } else { GRID };
            p.line(
                DVec2::new(x as f64, min.y),
                DVec2::new(x as f64, max.y),
                0.03,
                c,
            );
        }
        for y in y0..=y1 {
            let c = if y % 5 == 0 { GRID5 } else { GRID };
            p.line(
                DVec2::new(min.x, y as f64),
                DVec2::new(max.x, y as f64),
                0.03,
                c,
            );
        }
        p
    }

    pub fn line(&mut self, a: DVec2, b: DVec2, width_m: f64, colour: Rgb) {
        self.shapes.push(Shape::Polyline {
            points: vec![a, b],
            width_m,
            colour,
        });
    }

    pub fn footprint(&mut self, fp: &Footprint, pose: &Pose2, width_m: f64, colour: Rgb) {
        let mut c = fp.corners_at(pose).to_vec();
        c.push(c[0]);
        // A nose line shows the heading.
        let nose = pose.transform_point(DVec2::new(fp.front_m, 0.0));
        let mid = pose.transform_point(fp.centre());
        self.shapes.push(Shape::Polyline {
            points: c,
            width_m,
            colour,
        });
        self.line(mid, nose, width_m, colour);
    }

    /// Walls, obstacles, routes, robot starts and goals.
    pub fn scene(world: &World, footprint: &Footprint) -> Self {
        let mut p = Picture::new(world.bounds_min, world.bounds_max);
        for r in &world.routes {
            let mut pts = r.points.clone();
            if r.mode == crate::world::RouteMode::Loop {
                pts.push(pts[0]);
            }
            for q in &r.points {
                p.shapes.push(Shape::Disc {
                    centre: *q,
                    radius_m: 0.1,
                    fill: ROUTE,
                });
            }
            p.shapes.push(Shape::Polyline {
                points: pts,
                width_m: 0.05,
                colour: ROUTE,
            });
        }
        for o in &world.obstacles {
            p.shapes.push(Shape::Polygon {
                points: o.clone(),
                fill: OBSTACLE,
            });
        }
        for w in &world.walls {
            p.shapes.push(Shape::Polyline {
                points: w.clone(),
                width_m: 0.1,
                colour: WALL,
            });
        }
        for s in &world.starts {
            p.footprint(footprint, s, 0.06, START);
        }
        for g in &world.goals {
            p.shapes.push(Shape::Ring {
                centre: *g,
                radius_m: 0.35,
                width_m: 0.08,
                colour: GOAL,
            });
            p.shapes.push(Shape::Disc {
                centre: *g,
                radius_m: 0.08,
                fill: GOAL,
            });
        }
        p
    }

    /// People as body outlines and legs, as they stand in `state`.
    pub fn people(&mut self, state: &SimState) {
        for q in &state.crowd.people {
            self.shapes.push(Shape::Ring {
                centre: q.position_m,
                radius_m: q.radius_m,
                width_m: 0.03,
                colour: PERSON,
            });
            for (leg, r) in q.legs_m.iter().zip(q.leg_radius_m) {
                self.shapes.push(Shape::Disc {
                    centre: *leg,
                    radius_m: r,
                    fill: PERSON,
                });
            }
        }
    }

    /// Draws the picture at `px_per_m` into an RGB image (row-major, top row = max y).
    /// Refuses images over [`MAX_PIXELS`] (scene bounds come from files).
    pub fn rasterise(&self, px_per_m: f64) -> Result<Image, RenderError> {
        let size = (self.max - self.min) * px_per_m;
        if !(size.x.is_finite() && size.y.is_finite()) || size.x * size.y > MAX_PIXELS as f64 {
            return Err(RenderError::TooLarge {
                width_px: size.x,
                height_px: size.y,
            });
        }
        let (w, h) = (
            size.x.ceil().max(1.0) as usize,
            size.y.ceil().max(1.0) as usize,
        );
        let mut img = Image {
            width: w,
            height: h,
            pixels: vec![[255, 255, 255]; w * h],
        };
        let to_px =
            |p: DVec2| DVec2::new((p.x - self.min.x) * px_per_m, (self.max.y - p.y) * px_per_m);
        for s in &self.shapes {
            match s {
                Shape::Polygon { points, fill } => {
                    let pts: Vec<DVec2> = points.iter().map(|p| to_px(*p)).collect();
                    img.fill_polygon(&pts, *fill);
                }
                Shape::Polyline {
                    points,
                    width_m,
                    colour,
                } => {
                    let hw = (0.5 * width_m * px_per_m).max(0.5);
                    for pair in points.windows(2) {
                        let (a, b) = (to_px(pair[0]), to_px(pair[1]));
                        let n = (b - a).perp().normalize_or_zero() * hw;
                        img.fill_polygon(&[a + n, b + n, b - n, a - n], *colour);
                    }
                    if hw > 1.0 {
                        for p in points {
                            img.fill_disc(to_px(*p), hw, 0.0, *colour);
                        }
                    }
                }
                Shape::Disc {
                    centre,
                    radius_m,
                    fill,
                } => img.fill_disc(to_px(*centre), (radius_m * px_per_m).max(0.7), 0.0, *fill),
                Shape::Ring {
                    centre,
                    radius_m,
                    width_m,
                    colour,
                } => {
                    let r = radius_m * px_per_m;
                    let hw = (0.5 * width_m * px_per_m).max(0.6);
                    img.fill_disc(to_px(*centre), r + hw, (r - hw).max(0.0), *colour);
                }
            }
        }
        Ok(img)
    }

    /// The picture as an SVG document (1 unit = 1 m, y up via a flip).
    pub fn to_svg(&self) -> String {
        let size = self.max - self.min;
        let mut s = String::new();
        let col = |c: &Rgb| format!("rgb({},{},{})", c[0], c[1], c[2]);
        let pts = |p: &[DVec2]| {
            p.iter()
                .map(|q| format!("{:.3},{:.3}", q.x, q.y))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let _ = writeln!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{:.0}" height="{:.0}" viewBox="0 0 {:.3} {:.3}">"#,
            size.x * 40.0,
            size.y * 40.0,
            size.x,
            size.y
        );
        let _ = writeln!(
            s,
            r#"<rect width="100%" height="100%" fill="white"/><g transform="matrix(1 0 0 -1 {:.3} {:.3})">"#,
            -self.min.x, self.max.y
        );
        for sh in &self.shapes {
            let _ = match sh {
                Shape::Polygon { points, fill } => {
                    writeln!(
                        s,
                        r#"<polygon points="{}" fill="{}"/>"#,
                        pts(points),
                        col(fill)
                    )
                }
                Shape::Polyline {
                    points,
                    width_m,
                    colour,
                } => writeln!(
                    s,
                    r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="{width_m}" stroke-linejoin="round" stroke-linecap="round"/>"#,
                    pts(points),
                    col(colour)
                ),
                Shape::Disc {
                    centre,
                    radius_m,
                    fill,
                } => writeln!(
                    s,
                    r#"<circle cx="{:.3}" cy="{:.3}" r="{radius_m}" fill="{}"/>"#,
                    centre.x,
                    centre.y,
                    col(fill)
                ),
                Shape::Ring {
                    centre,
                    radius_m,
                    width_m,
                    colour,
                } => writeln!(
                    s,
                    r#"<circle cx="{:.3}" cy="{:.3}" r="{radius_m}" fill="none" stroke="{}" stroke-width="{width_m}"/>"#,
                    centre.x,
                    centre.y,
                    col(colour)
                ),
            };
        }
        s.push_str("</g></svg>\n");
        s
    }
}

/// An RGB raster.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<Rgb>,
}

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("PNG encoding failed: {0}")]
    Png(#[from] png::EncodingError),
    #[error("image of {width_px} x {height_px} pixels is too large (at most {MAX_PIXELS} pixels)")]
    TooLarge { width_px: f64, height_px: f64 },
}

impl Image {
    pub fn get(&self, x: usize, y: usize) -> Option<Rgb> {
        (x < self.width && y < self.height).then(|| self.pixels[y * self.width + x])
    }

    /// Even-odd scanline fill, sampling pixel centres.
    fn fill_polygon(&mut self, pts: &[DVec2], c: Rgb) {
        if pts.len() < 3 {
            return;
        }
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.y), hi.max(p.y))
            });
        let y0 = (lo - 0.5).ceil().max(0.0) as usize;
        let y1 = ((hi - 0.5).floor()).min(self.height as f64 - 1.0);
        if y1 < 0.0 {
            return;
        }
        let mut xs = Vec::new();
        for y in y0..=(y1 as usize) {
            let yc = y as f64 + 0.5;
            xs.clear();
            for i in 0..pts.len() {
                let (a, b) = (pts[i], pts[(i + 1) % pts.len()]);
                if (a.y > yc) != (b.y > yc) {
                    xs.push(a.x + (yc - a.y) / (b.y - a.y) * (b.x - a.x));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                let x0 = (pair[0] - 0.5).ceil().max(0.0) as usize;
                let x1 = (pair[1] - 0.5).floor().min(self.width as f64 - 1.0);
                if x1 < 0.0 {
                    continue;
                }
                for x in x0..=(x1 as usize) {
                    self.pixels[y * self.width + x] = c;
                }
            }
        }
    }

    /// Fills the annulus `inner <= |p - centre| <= outer` (a disc when `inner` is 0).
    fn fill_disc(&mut self, centre: DVec2, outer: f64, inner: f64, c: Rgb) {
        let x0 = (centre.x - outer).floor().max(0.0) as usize;
        let y0 = (centre.y - outer).floor().max(0.0) as usize;
        let x1 = (centre.x + outer).ceil().min(self.width as f64 - 1.0);
        let y1 = (centre.y + outer).ceil().min(self.height as f64 - 1.0);
        if x1 < 0.0 || y1 < 0.0 {
            return;
        }
        for y in y0..=(y1 as usize) {
            for x in x0..=(x1 as usize) {
                let d = (DVec2::new(x as f64 + 0.5, y as f64 + 0.5) - centre).length();
                if d <= outer && d >= inner {
                    self.pixels[y * self.width + x] = c;
                }
            }
        }
    }

    /// PNG bytes (8-bit RGB).
    pub fn to_png(&self) -> Result<Vec<u8>, RenderError> {
        let too_large = || RenderError::TooLarge {
            width_px: self.width as f64,
            height_px: self.height as f64,
        };
        let w = u32::try_from(self.width).map_err(|_| too_large())?;
        let h = u32::try_from(self.height).map_err(|_| too_large())?;
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, w, h);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_compression(png::Compression::High);
            let mut wr = enc.write_header()?;
            let flat: Vec<u8> = self.pixels.iter().flatten().copied().collect();
            wr.write_image_data(&flat)?;
        }
        Ok(out)
    }
}

/// What an episode picture needs, sampled while the episode runs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpisodeTrack {
    pub robot: Vec<Pose2>,
    /// One track per person, by index.
    pub people: Vec<Vec<DVec2>>,
    /// Where contacts began: robot position and whether active.
    pub contacts: Vec<(DVec2, bool)>,
    pub goal: Option<DVec2>,
}

impl EpisodeTrack {
    /// Adds the current state (call at a steady rate, e.g. every 0.1 s) and the step's events.
    pub fn record(&mut self, state: &SimState, events: &[Event]) {
        self.goal = Some(state.episode.goal);
        self.robot.push(state.robot.pose);
        if self.people.len() < state.crowd.people.len() {
            self.people.resize(state.crowd.people.len(), Vec::new());
        }
        for (t, p) in self.people.iter_mut().zip(&state.crowd.people) {
            t.push(p.position_m);
        }
        for e in events {
            if let Event::ContactStart { active, with, .. } = e {
                let at = match with {
                    ContactWith::Person(id) => state
                        .crowd
                        .people
                        .iter()
                        .find(|p| p.id == *id)
                        .map(|p| p.position_m),
                    ContactWith::Static(_) => None,
                };
                self.contacts
                    .push((at.unwrap_or(state.robot.pose.position()), *active));
            }
        }
    }

    /// Scene, people tracks, the robot's path with its footprint every `footprint_every`
    /// samples, contacts, and the people where the episode ended.
    pub fn picture(
        &self,
        world: &World,
        footprint: &Footprint,
        final_state: Option<&SimState>,
        footprint_every: usize,
    ) -> Picture {
        let mut p = Picture::scene(world, footprint);
        for t in &self.people {
            if t.len() > 1 {
                p.shapes.push(Shape::Polyline {
                    points: t.clone(),
                    width_m: 0.04,
                    colour: [120, 160, 230],
                });
            }
        }
        if let Some(s) = final_state {
            p.people(s);
        }
        for (i, pose) in self.robot.iter().enumerate() {
            if footprint_every > 0 && i % footprint_every == 0 {
                p.footprint(footprint, pose, 0.03, [120, 130, 170]);
            }
        }
        if self.robot.len() > 1 {
            p.shapes.push(Shape::Polyline {
                points: self.robot.iter().map(Pose2::position).collect(),
                width_m: 0.08,
                colour: PATH,
            });
        }
        if let Some(last) = self.robot.last() {
            p.footprint(footprint, last, 0.06, PATH);
        }
        for (at, active) in &self.contacts {
            p.shapes.push(Shape::Ring {
                centre: *at,
                radius_m: 0.45,
                width_m: 0.1,
                colour: if *active { COLLISION } else { CONTACT },
            });
        }
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rasteriser_fills_what_it_should() {
        let mut p = Picture {
            min: DVec2::ZERO,
            max: DVec2::new(10.0, 5.0),
            shapes: Vec::new(),
        };
        p.shapes.push(Shape::Polygon {
            points: vec![
                DVec2::new(1.0, 1.0),
                DVec2::new(3.0, 1.0),
                DVec2::new(3.0, 2.0),
                DVec2::new(1.0, 2.0),
            ],
            fill: OBSTACLE,
        });
        p.shapes.push(Shape::Disc {
            centre: DVec2::new(7.0, 3.0),
            radius_m: 1.0,
            fill: GOAL,
        });
        let img = p.rasterise(10.0).expect("small picture");
        assert_eq!((img.width, img.height), (100, 50));
        // Row 0 is the top (y = 5 m): the box spans rows 30..40, columns 10..30.
        assert_eq!(img.get(20, 35), Some(OBSTACLE));
        assert_eq!(img.get(20, 25), Some([255, 255, 255]));
        assert_eq!(img.get(35, 35), Some([255, 255, 255]));
        assert_eq!(img.get(70, 20), Some(GOAL));
        assert_eq!(img.get(70, 8), Some([255, 255, 255]));
        let filled = img.pixels.iter().filter(|c| **c == GOAL).count() as f64;
        assert!(
            (filled - std::f64::consts::PI * 100.0).abs() < 15.0,
            "{filled}"
        );
        let png = img.to_png().expect("png");
        assert_eq!(&png[1..4], b"PNG");
        let svg = p.to_svg();
        let huge = Picture {
            min: DVec2::splat(-1e6),
            max: DVec2::splat(1e6),
            shapes: Vec::new(),
        };
        assert!(matches!(
            huge.rasterise(24.0),
            Err(RenderError::TooLarge { .. })
        ));
        assert!(svg.starts_with("<svg") && svg.contains("<polygon") && svg.contains("<circle"));
    }
}
