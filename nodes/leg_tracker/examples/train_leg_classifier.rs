//! Trains the leg classifier on labelled simulator scans and writes the model file.
//!
//! ```text
//! cargo run -p swan-leg-tracker --example train_leg_classifier --release -- \
//!     [--out nodes/leg_tracker/models/leg_classifier.json] [--episodes 240] [--seed 1]
//! ```
//!
//! Each episode is a `swan-sim` run (social-force crowd with swinging legs, two lidars with
//! per-beam labels, a robot driving through) in a random scene: corridors and halls of
//! random width with boxes (most episodes), the junction world, or the open 31-person area.
//! Randomised per episode for generalisation beyond this simulator: angular resolution
//! 0.25-0.5 deg, maximum range 5.6-30 m, lidar rate 10 or 25 Hz, range noise 3-30 mm, mixed
//! pixels added at depth edges, leg radius 4.5-9 cm and leg spacing (bare legs to wide
//! trousers), skirts and coats (wide, nearly merged leg circles), long pauses at route ends
//! (people standing still), robot speed 0-1.2 m/s. Clusters are labelled from which beam hit
//! a person (see `training::samples`), with the tracker's own segmentation and features.
//! Episodes from a second seed give the held-out figures written into the model file.

use anyhow::{Context, Result, bail};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use swan_common::Pose2;
use swan_leg_tracker::classifier::{Confusion, Sample, TrainConfig, train};
use swan_leg_tracker::training::{add_mixed_pixels, balance, labelled_clusters, samples};
use swan_sim::crowd::CrowdParams;
use swan_sim::lidar::LidarParams;

#[path = "support/simrun.rs"]
mod simrun;
use swan_leg_tracker::{LegClassifier, LegTrackerParams};

struct Args {
    out: String,
    episodes: usize,
    seed: u64,
}

fn parse_args() -> Result<Args> {
    let mut a = Args {
        out: "nodes/leg_tracker/models/leg_classifier.json".into(),
        episodes: 240,
        seed: 1,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let v = it.next().with_context(|| format!("{k} needs a value"))?;
        match k.as_str() {
            "--out" => a.out = v,
            "--episodes" => a.episodes = v.parse().context("--episodes")?,
            "--seed" => a.seed = v.parse().context("--seed")?,
            _ => bail!("unknown argument {k} (known: --out, --episodes, --seed)"),
        }
    }
    Ok(a)
}

/// One episode's simulator settings.
fn episode(
    rng: &mut ChaCha8Rng,
) -> Result<(swan_sim::world::World, CrowdParams, Vec<LidarParams>, f64)> {
    let u: f64 = rng.random();
    let spec = if u < 0.7 {
        simrun::random_scene(rng)
    } else if u < 0.85 {
        simrun::junction_scene()
    } else {
        simrun::open31_scene()
    };
    let world = swan_sim::world::World::from_spec(&spec, std::path::Path::new("(generated)"))?;
    let mut crowd = CrowdParams::default();
    if rng.random_bool(0.15) {
        // Skirt or coat: wide leg circles almost on top of each other, little swing.
        crowd.leg_radius_mean_m = rng.random_range(0.15..0.22);
        crowd.leg_radius_spread_m = 0.01;
        crowd.leg_lateral_offset_m = rng.random_range(0.0..0.05);
        crowd.leg_swing_fraction = rng.random_range(0.05..0.3);
    } else {
        crowd.leg_radius_mean_m = rng.random_range(0.045..0.09);
        crowd.leg_radius_spread_m = rng.random_range(0.0..0.02);
        crowd.leg_lateral_offset_m = rng.random_range(0.07..0.14);
        crowd.leg_swing_fraction = rng.random_range(0.3..0.9);
    }
    crowd.desired_speed_mean_mps = rng.random_range(0.7..1.5);
    crowd.pause_max_s = rng.random_range(0.5..10.0);
    let inc = rng.random_range(0.25f64..0.5).to_radians();
    let fov = 270f64.to_radians();
    let range_max = [5.6, 10.0, 20.0, 30.0][rng.random_range(0..4)];
    let rate = if rng.random_bool(0.7) { 10.0 } else { 25.0 };
    let noise = rng.random_range(0.003..0.03);
    let lidars = [LidarParams::default_front(), LidarParams::default_rear()]
        .into_iter()
        .map(|l| LidarParams {
            fov_rad: fov,
            beams: (fov / inc).round() as i64 + 1,
            range_max_m: range_max,
            range_noise_std_m: noise,
            rate_hz: rate,
            ..l
        })
        .collect();
    Ok((world, crowd, lidars, rng.random_range(0.0..1.2)))
}

fn dataset(params: &LegTrackerParams, episodes: usize, seed: u64) -> Result<Vec<Sample>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for e in 0..episodes {
        let (world, crowd, lidars, speed) = episode(&mut rng)?;
        let mixed = rng.random_range(0.0..0.5);
        let mounts: Vec<Pose2> = lidars.iter().map(LidarParams::mount_pose).collect();
        let mut run = simrun::SimRun::new(world, crowd, lidars, speed, seed * 100_000 + e as u64);
        let mut k = 0usize;
        while run.t_s < 8.0 {
            for ls in run.step() {
                k += 1;
                // Skip the first second (people placed, not yet walking) and keep every
                // fourth scan, so that consecutive samples are not near-copies.
                if run.t_s < 1.0 || !k.is_multiple_of(4) {
                    continue;
                }
                let i = if ls.scan.frame_id == "laser_front" {
                    0
                } else {
                    1
                };
                let mut scan = ls.scan;
                let mut labels = simrun::tracker_labels(&ls.labels);
                add_mixed_pixels(&mut scan, &mut labels, mixed, &mut rng);
                let c = labelled_clusters(params, &scan, &labels, mounts[i], run.robot);
                out.extend(samples(&c));
            }
        }
    }
    Ok(out)
}

fn main() -> Result<()> {
    let args = parse_args()?;
    let params = LegTrackerParams::default();
    let mut train_set = dataset(&params, args.episodes, args.seed)?;
    let test_set = dataset(&params, (args.episodes / 4).max(1), args.seed + 1000)?;
    let pos = train_set.iter().filter(|s| s.is_leg).count();
    println!(
        "training samples: {} ({} legs, {} other); held-out: {}",
        train_set.len(),
        pos,
        train_set.len() - pos,
        test_set.len()
    );
    balance(&mut train_set);
    let cfg = TrainConfig::default();
    let provisional = train(&train_set, &cfg, serde_json::Value::Null);
    let c = Confusion::of(&provisional, &test_set, params.classifier.leg_threshold);
    println!(
        "held-out at p >= {}: precision {:.3} recall {:.3} accuracy {:.3} ({c:?})",
        params.classifier.leg_threshold,
        c.precision(),
        c.recall(),
        c.accuracy()
    );
    let provenance = serde_json::json!({
        "made_by": "cargo run -p swan-leg-tracker --example train_leg_classifier --release",
        "source": "swan-sim labelled lidar scans, randomised episodes (see the example's doc comment)",
        "episodes": args.episodes,
        "seed": args.seed,
        "train_samples": train_set.len(),
        "train_legs": pos,
        "config": cfg,
        "held_out": {
            "samples": test_set.len(),
            "threshold": params.classifier.leg_threshold,
            "precision": c.precision(),
            "recall": c.recall(),
            "accuracy": c.accuracy(),
        },
    });
    let model = LegClassifier {
        provenance,
        ..provisional
    };
    let json = model.to_json();
    // Round-trip through the loader so that a model that cannot be loaded is never written.
    LegClassifier::from_json(&json, &args.out).context("the trained model does not load")?;
    std::fs::write(&args.out, json + "\n").with_context(|| format!("writing {}", args.out))?;
    println!("wrote {}", args.out);
    Ok(())
}
