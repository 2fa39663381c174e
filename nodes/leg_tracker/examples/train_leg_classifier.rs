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
//!
//! With `--real DIR` (a folder of recordings in the layout of `../shared/data/real_lidar`:
//! `positive_N.bag` with `positive_N_labels.bag`, and people-free `negative_*.bag`), the real
//! clusters join the simulated ones: in a labelled scan, returns within 0.2 m of a labelled leg
//! are that leg's, every other cluster (chair and desk legs, cables, walls) is a negative; every
//! cluster of a people-free recording is a negative. Each domain is balanced by class, then the
//! real samples get `--real-share` (default 0.5) of the total weight, so that a few thousand
//! real clusters are not drowned by the simulator's. Before the shipped model is trained on
//! everything, each labelled recording is held out in turn (leave one recording out: trained
//! on the simulator, the other labelled recordings and the people-free ones) and the tracker
//! with that model is scored on the held-out recording (`labelled::PerceptionEval`, 0.5 m);
//! for the people-free recordings the `rear_scan` topic is held out the same way. Those
//! figures go into the model file's provenance and are printed.

use anyhow::{Context, Result, bail};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use swan_common::Pose2;
use swan_leg_tracker::LegTrackerNodeParams;
use swan_leg_tracker::classifier::{Confusion, Sample, TrainConfig, train};
use swan_leg_tracker::labelled::{PerceptionEval, PerceptionEvalParams, PerceptionReport};
use swan_leg_tracker::training::{
    BeamLabel, add_mixed_pixels, balance, beam_labels_from_legs, labelled_clusters, samples,
};
use swan_sim::crowd::CrowdParams;
use swan_sim::lidar::LidarParams;

#[path = "support/realbags.rs"]
mod realbags;
#[path = "support/simrun.rs"]
mod simrun;
use swan_leg_tracker::{LegClassifier, LegTrackerParams};

struct Args {
    out: String,
    episodes: usize,
    seed: u64,
    real: Option<PathBuf>,
    real_share: f64,
    /// Where to write each leave-one-out model (`<held-out>.json`), for tuning the tracker on
    /// recordings its classifier has not seen.
    cv_dir: Option<PathBuf>,
    trees: usize,
    depth: usize,
}

fn parse_args() -> Result<Args> {
    let mut a = Args {
        out: "nodes/leg_tracker/models/leg_classifier.json".into(),
        episodes: 240,
        seed: 1,
        real: None,
        real_share: 0.5,
        cv_dir: None,
        trees: TrainConfig::default().trees,
        depth: TrainConfig::default().max_depth,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let v = it.next().with_context(|| format!("{k} needs a value"))?;
        match k.as_str() {
            "--out" => a.out = v,
            "--episodes" => a.episodes = v.parse().context("--episodes")?,
            "--seed" => a.seed = v.parse().context("--seed")?,
            "--real" => a.real = Some(v.into()),
            "--cv-dir" => a.cv_dir = Some(v.into()),
            "--trees" => a.trees = v.parse().context("--trees")?,
            "--depth" => a.depth = v.parse().context("--depth")?,
            "--real-share" => {
                a.real_share = v.parse().context("--real-share")?;
                if !(0.0..1.0).contains(&a.real_share) {
                    bail!("--real-share {v}: a fraction in [0, 1)");
                }
            }
            _ => bail!(
                "unknown argument {k} (known: --out, --episodes, --seed, --real, --real-share, --cv-dir, --trees, --depth)"
            ),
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

/// The real recordings of a folder.
struct Real {
    /// (name, labelled scans, every scan of the recording with its topic).
    labelled: Vec<(String, Vec<realbags::LabelledScan>, PathBuf)>,
    /// (name, topic, scans) of the people-free recordings.
    negatives: Vec<(String, String, Vec<swan_common::Scan>)>,
}

const LABELLED_TOPIC: &str = "/right_scan";
const NEGATIVE_TOPICS: [&str; 3] = ["/left_scan", "/right_scan", "/rear_scan"];
/// The people-free topic held out for the false-detection figure.
const HELD_OUT_NEGATIVE: &str = "/rear_scan";

fn load_real(dir: &Path) -> Result<Real> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .with_context(|| dir.display().to_string())?
        .flatten()
        .filter_map(|e| e.file_name().into_string().ok())
        .collect();
    names.sort();
    let mut real = Real {
        labelled: Vec::new(),
        negatives: Vec::new(),
    };
    for n in &names {
        if let Some(stem) = n.strip_suffix("_labels.bag") {
            let l = realbags::labelled_scans(&dir.join(n))?;
            real.labelled
                .push((stem.to_string(), l, dir.join(format!("{stem}.bag"))));
        } else if n.starts_with("negative") && n.ends_with(".bag") {
            for t in NEGATIVE_TOPICS {
                let scans = realbags::scans(&dir.join(n), t)?;
                if !scans.is_empty() {
                    real.negatives.push((n.clone(), t.to_string(), scans));
                }
            }
        }
    }
    if real.labelled.is_empty() {
        bail!("--real {}: no *_labels.bag there", dir.display());
    }
    Ok(real)
}

/// Samples of labelled real scans (legs by position) and of people-free ones (all negative).
fn real_samples(
    params: &LegTrackerParams,
    labelled: &[&realbags::LabelledScan],
    negatives: &[&swan_common::Scan],
) -> Vec<Sample> {
    let mut out = Vec::new();
    for l in labelled {
        let labels = beam_labels_from_legs(&l.scan, &l.legs_m, 0.2);
        let c = labelled_clusters(params, &l.scan, &labels, Pose2::IDENTITY, Pose2::IDENTITY);
        out.extend(samples(&c));
    }
    for scan in negatives {
        let labels = vec![BeamLabel::Static; scan.ranges_m.len()];
        let c = labelled_clusters(params, scan, &labels, Pose2::IDENTITY, Pose2::IDENTITY);
        out.extend(samples(&c));
    }
    out
}

/// Balances each domain by class, then gives the real one `real_share` of the total weight.
fn combine(mut sim: Vec<Sample>, mut real: Vec<Sample>, real_share: f64) -> Vec<Sample> {
    balance(&mut sim);
    if real.is_empty() || real_share <= 0.0 {
        return sim;
    }
    balance(&mut real);
    let (ws, wr) = (
        sim.iter().map(|s| s.weight).sum::<f64>(),
        real.iter().map(|s| s.weight).sum::<f64>(),
    );
    let k = real_share / (1.0 - real_share) * ws / wr.max(1e-12);
    for r in &mut real {
        r.weight *= k;
    }
    sim.extend(real);
    sim
}

/// The tracker with `model` on a recording, scored against its labels (people-free: every
/// scan labelled empty, static filter off because the robot moves with no odometry).
fn score(
    model: &LegClassifier,
    scans: &[swan_common::Scan],
    labels: Option<&std::collections::HashMap<i64, swan_leg_tracker::labelled::ScanLabels>>,
) -> Result<PerceptionReport> {
    let path = std::env::temp_dir().join(format!("swan-leg-cv-{}.json", std::process::id()));
    std::fs::write(&path, model.to_json())?;
    let mut node = LegTrackerNodeParams::default();
    node.tracker.classifier.model_path = path.display().to_string();
    // The recordings' lidar stands alone: no robot body around it.
    node.tracker.input.disable_self_filter();
    if labels.is_none() {
        node.tracker.static_map.enabled = false;
    }
    let mut ev = PerceptionEval::new(node, PerceptionEvalParams::default())?;
    let empty = swan_leg_tracker::labelled::ScanLabels::default();
    for s in scans {
        let l = match labels {
            Some(m) => m.get(&s.stamp.nanos),
            None => Some(&empty),
        };
        ev.on_scan(s, l);
    }
    std::fs::remove_file(&path).ok();
    Ok(ev.report())
}

fn figures(r: &PerceptionReport) -> serde_json::Value {
    serde_json::json!({
        "scored_scans": r.scored_scans,
        "recall": r.recall,
        "precision": r.precision,
        "false_people_per_scan": r.false_people_per_scan,
        "mota": r.mot.mota,
        "leg_recall": r.legs.recall,
        "leg_precision": r.legs.precision,
        "false_legs_per_scan": r.legs.false_per_scan,
    })
}

/// Leave one recording out: per labelled recording, a model trained without it, scored on it;
/// and the people-free `rear_scan` held out likewise.
fn cross_validate(
    params: &LegTrackerParams,
    sim: &[Sample],
    real: &Real,
    args: &Args,
    cfg: &TrainConfig,
) -> Result<serde_json::Value> {
    let mut out = serde_json::Map::new();
    let negatives_in: Vec<&swan_common::Scan> = real
        .negatives
        .iter()
        .filter(|(_, t, _)| t != HELD_OUT_NEGATIVE)
        .flat_map(|(_, _, s)| s.iter())
        .collect();
    for (k, (name, _, bag)) in real.labelled.iter().enumerate() {
        let others: Vec<&realbags::LabelledScan> = real
            .labelled
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != k)
            .flat_map(|(_, (_, l, _))| l.iter())
            .collect();
        let set = combine(
            sim.to_vec(),
            real_samples(params, &others, &negatives_in),
            args.real_share,
        );
        let model = train(&set, cfg, serde_json::Value::Null);
        if let Some(d) = &args.cv_dir {
            std::fs::create_dir_all(d)?;
            std::fs::write(d.join(format!("{name}.json")), model.to_json())?;
        }
        let scans = realbags::scans(bag, LABELLED_TOPIC)?;
        let labels = realbags::labels_by_stamp(&real.labelled[k].1, 0.8);
        let r = score(&model, &scans, Some(&labels))?;
        println!(
            "held out {name}: recall {:.3} precision {:.3} false people/scan {:.3} MOTA {:.3} | legs recall {:.3} precision {:.3} ({} scored scans)",
            r.recall,
            r.precision,
            r.false_people_per_scan,
            r.mot.mota,
            r.legs.recall,
            r.legs.precision,
            r.scored_scans
        );
        out.insert(name.clone(), figures(&r));
    }
    let all_labelled: Vec<&realbags::LabelledScan> = real
        .labelled
        .iter()
        .flat_map(|(_, l, _)| l.iter())
        .collect();
    let set = combine(
        sim.to_vec(),
        real_samples(params, &all_labelled, &negatives_in),
        args.real_share,
    );
    let model = train(&set, cfg, serde_json::Value::Null);
    for (name, topic, scans) in real
        .negatives
        .iter()
        .filter(|(_, t, _)| t == HELD_OUT_NEGATIVE)
    {
        let r = score(&model, scans, None)?;
        println!(
            "held out {name} {topic} (people-free, {} scans): {:.3} false legs/scan, {:.3} false people/scan",
            r.scored_scans, r.legs.false_per_scan, r.false_people_per_scan
        );
        out.insert(format!("{name}:{topic}"), figures(&r));
    }
    Ok(serde_json::Value::Object(out))
}

fn main() -> Result<()> {
    let args = parse_args()?;
    let params = LegTrackerParams::default();
    let sim_set = dataset(&params, args.episodes, args.seed)?;
    let test_set = dataset(&params, (args.episodes / 4).max(1), args.seed + 1000)?;
    let real = args.real.as_deref().map(load_real).transpose()?;
    let cfg = TrainConfig {
        trees: args.trees,
        max_depth: args.depth,
        ..TrainConfig::default()
    };
    let cv = match &real {
        Some(r) => Some(cross_validate(&params, &sim_set, r, &args, &cfg)?),
        None => None,
    };
    let real_set = real.as_ref().map_or_else(Vec::new, |r| {
        let l: Vec<&realbags::LabelledScan> =
            r.labelled.iter().flat_map(|(_, l, _)| l.iter()).collect();
        let n: Vec<&swan_common::Scan> =
            r.negatives.iter().flat_map(|(_, _, s)| s.iter()).collect();
        real_samples(&params, &l, &n)
    });
    let pos = sim_set.iter().filter(|s| s.is_leg).count();
    let real_pos = real_set.iter().filter(|s| s.is_leg).count();
    println!(
        "training samples: simulator {} ({} legs), real {} ({} legs); simulator held-out: {}",
        sim_set.len(),
        pos,
        real_set.len(),
        real_pos,
        test_set.len()
    );
    let (n_sim, n_real) = (sim_set.len(), real_set.len());
    let train_set = combine(sim_set, real_set, args.real_share);
    let provisional = train(&train_set, &cfg, serde_json::Value::Null);
    let c = Confusion::of(&provisional, &test_set, params.classifier.leg_threshold);
    println!(
        "simulator held-out at p >= {}: precision {:.3} recall {:.3} accuracy {:.3} ({c:?})",
        params.classifier.leg_threshold,
        c.precision(),
        c.recall(),
        c.accuracy()
    );
    let provenance = serde_json::json!({
        "made_by": format!(
            "cargo run -p swan-leg-tracker --example train_leg_classifier --release -- {}",
            std::env::args().skip(1).collect::<Vec<_>>().join(" ")
        ),
        "source": "swan-sim labelled lidar scans, randomised episodes (see the example's doc comment), and the real recordings of --real",
        "episodes": args.episodes,
        "seed": args.seed,
        "train_samples_simulator": n_sim,
        "train_legs_simulator": pos,
        "train_samples_real": n_real,
        "train_legs_real": real_pos,
        "real_share": if n_real > 0 { args.real_share } else { 0.0 },
        "real_recordings": real.as_ref().map(|r| {
            let mut v: Vec<String> = r.labelled.iter().map(|(n, l, _)| format!("{n}_labels.bag ({} labelled scans)", l.len())).collect();
            v.extend(r.negatives.iter().map(|(n, t, s)| format!("{n} {t} ({} scans, people-free)", s.len())));
            v
        }),
        "config": cfg,
        "held_out_simulator": {
            "samples": test_set.len(),
            "threshold": params.classifier.leg_threshold,
            "precision": c.precision(),
            "recall": c.recall(),
            "accuracy": c.accuracy(),
        },
        "leave_one_recording_out": cv,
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
