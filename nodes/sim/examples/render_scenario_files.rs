//! Draws every scene file of a folder (walls, obstacles, routes, the robot at its start and the
//! people at the start of seed 1's episode) as PNG, for the scenario suite's docs.
//!
//! `cargo run -p swan-sim --release --example render_scenario_files -- params/scenarios docs/img/scenarios`

use anyhow::Context;
use std::path::PathBuf;
use swan_sim::render::Picture;
use swan_sim::sim::{Sim, SimParams};
use swan_sim::world::World;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(args.next().unwrap_or_else(|| "params/scenarios".into()));
    let out = PathBuf::from(args.next().unwrap_or_else(|| "docs/img/scenarios".into()));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let files = swan_sim::scenes::scene_files(&dir)
        .with_context(|| format!("reading {}", dir.display()))?;
    for f in files {
        let world = World::load(&f)?;
        let params = SimParams::default();
        let fp = params.robot.footprint;
        let sim = Sim::new(params, world.clone())?;
        let state = sim.reset(1);
        let mut pic = Picture::scene(&world, &fp);
        pic.people(&state);
        let png = out.join(format!("{}.png", world.name));
        // About 600 pixels across, whatever the scene's size.
        let width_m = (world.bounds_max - world.bounds_min).x;
        let px_per_m = (600.0 / width_m).clamp(20.0, 60.0);
        std::fs::write(&png, pic.rasterise(px_per_m)?.to_png()?)?;
        println!(
            "{}: {} people -> {}",
            world.name,
            state.crowd.people.len(),
            png.display()
        );
    }
    Ok(())
}
