//! The prior map of a scene, as `swan sim` gives it to the route planner: the scene's map file
//! (`params/maps/<scene>.yaml`) when there is one, else the scene rasterised at 5 cm (what
//! `swan sim --write-map` writes).

use std::path::{Path, PathBuf};

use swan_common::GridMap;
use swan_route_planner::MapError;
use swan_sim::world::World;

/// The resolution scenes are rasterised at for their prior map, m.
pub const RESOLUTION_M: f64 = 0.05;

/// Where a scene's map file would be: `DIR/maps/<scene name>.yaml`.
pub fn map_file(params_dir: &Path, scene_name: &str) -> PathBuf {
    params_dir.join("maps").join(format!("{scene_name}.yaml"))
}

/// The prior map of `world` (named `scene_name`), in frame `map_frame`.
pub fn prior_map(
    params_dir: Option<&Path>,
    scene_name: &str,
    world: &World,
    map_frame: &str,
) -> Result<GridMap<i8>, MapError> {
    if let Some(dir) = params_dir {
        let file = map_file(dir, scene_name);
        if file.is_file() {
            return swan_route_planner::load_map(&file, map_frame);
        }
    }
    let mut grid = swan_sim::prior_map::rasterise(world, RESOLUTION_M);
    grid.frame_id = map_frame.to_string();
    Ok(grid)
}
