//! Trains the leg classifier and writes the model file.
//!
//! ```text
//! cargo run -p swan-leg-tracker --example train_leg_classifier --release -- \
//!     [--out nodes/leg_tracker/models/leg_classifier.json] [--scenes 4000] [--seed 1]
//! ```
//!
//! Labelled scans come from randomised scenes so that the model generalises beyond one
//! simulator or one lidar: angular resolution 0.25-0.5 deg, rates 7.5-40 Hz, maximum ranges
//! 5.6-30 m, range noise 3-30 mm, mixed pixels at depth edges, leg radii 4-9 cm (bare legs
//! to wide trousers), skirts and coats (one wide arc), people walking at any gait phase and
//! people standing still, corridors, boxes (corners), pillars and thin posts. Clusters are
//! labelled from which beam hit a person (see `training::samples`), with the tracker's own
//! segmentation and features. A held-out set from another seed gives the figures written
//! into the model's provenance.

use anyhow::{Context, Result, bail};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use swan_common::{DVec2, Pose2, Time};
use swan_leg_tracker::classifier::{Confusion, Sample, TrainConfig, train};
use swan_leg_tracker::synth::{Circle, Lidar, World, cast, legs};
use swan_leg_tracker::training::{BeamLabel, balance, labelled_clusters, samples};
use swan_leg_tracker::{LegClassifier, LegTrackerParams};

struct Args {
    out: String,
    scenes: usize,
    seed: u64,
}

fn parse_args() -> Result<Args> {
    let mut a = Args {
        out: "nodes/leg_tracker/models/leg_classifier.json".into(),
        scenes: 4000,
        seed: 1,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let v = it.next().with_context(|| format!("{k} needs a value"))?;
        match k.as_str() {
            "--out" => a.out = v,
            "--scenes" => a.scenes = v.parse().context("--scenes")?,
            "--seed" => a.seed = v.parse().context("--seed")?,
            _ => bail!("unknown argument {k} (known: --out, --scenes, --seed)"),
        }
    }
    Ok(a)
}

/// One random scene around a robot at the origin, and the lidar that looks at it.
fn scene(rng: &mut ChaCha8Rng) -> (World, Lidar) {
    let mut w = World::default();
    // A corridor or a room edge at a random orientation.
    let yaw = rng.random_range(-PI..PI);
    let rot = |p: DVec2| DVec2::from_angle(yaw).rotate(p);
    let half = rng.random_range(1.2..5.0);
    let len = 40.0;
    for side in [-1.0, 1.0] {
        if rng.random_bool(0.85) {
            w.walls.push((
                rot(DVec2::new(-len, side * half)),
                rot(DVec2::new(len, side * half)),
            ));
        }
    }
    // Boxes (corners, short walls), pillars and thin posts: the usual false-leg sources.
    for _ in 0..rng.random_range(0..5) {
        let c = DVec2::from_angle(rng.random_range(-PI..PI)) * rng.random_range(1.0..10.0);
        let s = rng.random_range(0.2..1.5);
        let a = rng.random_range(0.0..PI);
        let q: Vec<DVec2> = (0..4)
            .map(|k| c + DVec2::from_angle(a + k as f64 * PI / 2.0) * s * 0.7)
            .collect();
        for k in 0..4 {
            w.walls.push((q[k], q[(k + 1) % 4]));
        }
    }
    for _ in 0..rng.random_range(0..3) {
        let c = DVec2::from_angle(rng.random_range(-PI..PI)) * rng.random_range(1.0..10.0);
        let r = if rng.random_bool(0.5) {
            rng.random_range(0.12..0.3)
        } else {
            rng.random_range(0.01..0.025)
        };
        w.circles.push(Circle {
            centre_m: c,
            radius_m: r,
            label: BeamLabel::Static,
        });
    }
    for id in 0..rng.random_range(1..14u64) {
        let c = DVec2::from_angle(rng.random_range(-PI..PI)) * rng.random_range(0.8..12.0);
        let heading = DVec2::from_angle(rng.random_range(-PI..PI));
        if rng.random_bool(0.15) {
            // Skirt or long coat: one wide arc, legs hidden inside.
            w.circles.push(Circle {
                centre_m: c,
                radius_m: rng.random_range(0.15..0.3),
                label: BeamLabel::Person(id),
            });
            continue;
        }
        let standing = rng.random_bool(0.25);
        let stride = if standing {
            rng.random_range(0.0..0.25)
        } else {
            rng.random_range(0.3..0.9)
        };
        let phase = rng.random_range(-PI..PI);
        let radius = rng.random_range(0.04..0.09);
        w.circles
            .extend(legs(id, c, heading, phase, stride, radius));
    }
    let max_range = [5.6, 8.0, 12.0, 20.0, 30.0][rng.random_range(0..5)];
    let lidar = Lidar {
        fov_rad: rng.random_range(200.0f64..360.0).to_radians(),
        increment_rad: rng.random_range(0.25f64..0.5).to_radians(),
        range_max_m: max_range,
        rate_hz: rng.random_range(7.5..40.0),
        range_noise_std_m: rng.random_range(0.003..0.03),
        mixed_pixel_probability: rng.random_range(0.0..0.6),
    };
    (w, lidar)
}

fn dataset(params: &LegTrackerParams, scenes: usize, seed: u64) -> Vec<Sample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for k in 0..scenes {
        let (w, lidar) = scene(&mut rng);
        let mount = Pose2::new(0.8, 0.3, rng.random_range(-PI..PI));
        let robot = Pose2::new(0.0, 0.0, 0.0);
        let stamp = Time::from_secs_f64(k as f64 * 0.1);
        let (s, labels) = cast(&w, robot, mount, "laser", stamp, &lidar, &mut rng);
        out.extend(samples(&labelled_clusters(
            params, &s, &labels, mount, robot,
        )));
    }
    out
}

fn main() -> Result<()> {
    let args = parse_args()?;
    let params = LegTrackerParams::default();
    let mut train_set = dataset(&params, args.scenes, args.seed);
    let test_set = dataset(&params, args.scenes / 4, args.seed + 1000);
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
        "source": "swan_leg_tracker::synth randomised scenes (see the example's doc comment)",
        "scenes": args.scenes,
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
