//! Draws generated worlds (`swan_sim::procgen`) with their people at the start of an episode,
//! as PNG: `procgen_FAMILY_SEED.png` for seeds `0..N` of each family.
//!
//! `cargo run -p swan-sim --release --example render_procgen -- OUT_DIR [N]`

use anyhow::Context;
use std::path::PathBuf;
use swan_sim::procgen::{Family, generate};
use swan_sim::render::Picture;
use swan_sim::sim::{Sim, SimParams};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().context("usage: render_procgen OUT_DIR [N]")?);
    let n: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(3);
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    for family in Family::ALL {
        for seed in 0..n {
            let world = generate(Some(family), seed);
            let params = SimParams::default();
            let fp = params.robot.footprint;
            let sim = Sim::new(params, world.clone())?;
            let state = sim.reset(seed);
            let mut pic = Picture::scene(&world, &fp);
            pic.people(&state);
            let path = out.join(format!("procgen_{}_{seed}.png", family.as_str()));
            std::fs::write(&path, pic.rasterise(20.0)?.to_png()?)?;
            println!("{}: {}", path.display(), world.description);
        }
    }
    Ok(())
}
