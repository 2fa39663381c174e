//! A scene as a mapping run would leave it: the prior map the route planner plans on, made
//! from the scene itself (`swan sim --write-map`, and the in-process stack's route planner).

use swan_common::GridMap;
use swan_common::grid::occupancy::{FREE, OCCUPIED, UNKNOWN};

use crate::world::World;

/// Static edges and obstacle interiors occupied, the rest of the scene's bounds free, a 1 m
/// margin beyond them unknown; in frame `map`.
pub fn rasterise(world: &World, resolution_m: f64) -> GridMap<i8> {
    let margin_m = 1.0;
    let origin = world.bounds_min - margin_m;
    let size = world.bounds_max - world.bounds_min + 2.0 * margin_m;
    let (w, h) = (
        (size.x / resolution_m).ceil() as usize,
        (size.y / resolution_m).ceil() as usize,
    );
    let mut grid = GridMap::new("map", origin, resolution_m, w, h, UNKNOWN);
    // An edge passing within half a cell diagonal of the centre occupies the cell.
    let hit = resolution_m * std::f64::consts::FRAC_1_SQRT_2;
    for iy in 0..h {
        for ix in 0..w {
            let c = grid.cell_centre(ix, iy);
            let inside = c.cmpge(world.bounds_min).all() && c.cmple(world.bounds_max).all();
            let lo = c - hit;
            let hi = c + hit;
            let near_edge = world.segments_near(lo, hi).any(|s| s.distance(c) <= hit);
            let value = if near_edge || world.obstacle_containing(c).is_some() {
                OCCUPIED
            } else if inside {
                FREE
            } else {
                UNKNOWN
            };
            let i = grid.index(ix, iy);
            grid.data[i] = value;
        }
    }
    grid
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rasterised_scene_has_walls_and_free_space() {
        let world = crate::scenes::builtin("test3_indoor")
            .expect("built in")
            .expect("valid");
        let g = rasterise(&world, 0.1);
        let occupied = g.data.iter().filter(|&&v| v == OCCUPIED).count();
        let free = g.data.iter().filter(|&&v| v == FREE).count();
        assert!(
            occupied > 100 && free > occupied,
            "{occupied} occupied, {free} free"
        );
        for start in &world.starts {
            assert_eq!(g.at(start.position()), Some(&FREE), "start {start:?}");
        }
    }
}
