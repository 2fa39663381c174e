//! Evaluates the whole tracker against simulator ground truth and prints CLEAR-MOT figures.
//!
//! ```text
//! cargo run -p swan-leg-tracker --example evaluate_leg_tracker --release -- \
//!     [--scene path/to/scene.yaml|junction|open31]... [--runs 3] [--seconds 60] [--seed 7] \
//!     [--set tracking.process_noise_m2ps3=2.0]... [--single] [--resolution-deg 0.25] \
//!     [--rate 25] [--range-max 5.6] [--noise 0.02] [--mixed 0.3]
//! ```
//!
//! `--single` keeps only the front lidar; the lidar options change both lidars (rates must
//! divide the 50 Hz physics rate); `--mixed` adds mixed pixels at that share of depth edges.
//! Without `--scene`, the paper's four scenes of `params/scenes/` (training world, test
//! scenes 1-3). `junction` and `open31` are the generated scenes the training program uses.
//!
//! ```text
//! ```
//!
//! Each run drives the robot (exact odometry, 0.8 m/s) between a start and a goal of the
//! scene through a `swan-sim` crowd, with the two default lidars (541 beams over 270 deg,
//! 10 Hz, 1 cm noise, scan phases 37 ms apart), and feeds every scan to the tracker as it
//! arrives. At every front-lidar scan the confirmed people are compared with the simulator's
//! people (`metrics::MotAccumulator`, 0.5 m match threshold): a person hit by fewer than 3
//! beams in the latest scans of both lidars is not visible and counts neither as a miss nor,
//! if tracked, as a false positive. Within 5 m of the robot and beyond are reported apart;
//! velocity error is over matches whose track is older than 1 s, against two truths: the
//! simulator's instantaneous velocity (which carries the social-force model's random
//! fluctuation force, jitter no sensor can see) and the person's displacement over the last
//! 0.5 s (what a tracker can measure). The first 2 s are not scored (tracks are being born).

use anyhow::{Context, Result, bail};
use swan_leg_tracker::LegTrackerParams;
use swan_leg_tracker::metrics::RegionMetrics;

#[path = "support/simrun.rs"]
mod simrun;

struct Args {
    scenes: Vec<String>,
    runs: u64,
    seconds: f64,
    seed: u64,
    resolution_deg: Option<f64>,
    rate_hz: Option<f64>,
    range_max_m: Option<f64>,
    noise_m: Option<f64>,
    mixed: f64,
    single: bool,
    /// `key=value` overrides of the tracker parameters (dotted keys, JSON or plain values).
    overrides: Vec<(String, String)>,
}

fn parse_args() -> Result<Args> {
    let mut a = Args {
        scenes: Vec::new(),
        runs: 3,
        seconds: 60.0,
        seed: 7,
        overrides: Vec::new(),
        resolution_deg: None,
        rate_hz: None,
        range_max_m: None,
        noise_m: None,
        mixed: 0.0,
        single: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        if k == "--single" {
            a.single = true;
            continue;
        }
        let v = it.next().with_context(|| format!("{k} needs a value"))?;
        match k.as_str() {
            "--scene" => a.scenes.push(v),
            "--runs" => a.runs = v.parse().context("--runs")?,
            "--seconds" => a.seconds = v.parse().context("--seconds")?,
            "--seed" => a.seed = v.parse().context("--seed")?,
            "--resolution-deg" => a.resolution_deg = Some(v.parse().context("--resolution-deg")?),
            "--rate" => a.rate_hz = Some(v.parse().context("--rate")?),
            "--range-max" => a.range_max_m = Some(v.parse().context("--range-max")?),
            "--noise" => a.noise_m = Some(v.parse().context("--noise")?),
            "--mixed" => a.mixed = v.parse().context("--mixed")?,
            "--set" => {
                let (key, value) = v.split_once('=').context("--set needs key=value")?;
                a.overrides.push((key.to_string(), value.to_string()));
            }
            _ => bail!("unknown argument {k} (see the doc comment)"),
        }
    }
    if a.scenes.is_empty() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../params/scenes");
        a.scenes = ["training", "test1_obstacles", "test2_crowd", "test3_indoor"]
            .iter()
            .map(|s| format!("{dir}/{s}.yaml"))
            .collect();
    }
    Ok(a)
}

impl Args {
    fn sensors(&self) -> Result<simrun::SensorSetup> {
        let mut s = simrun::SensorSetup::default();
        if self.single {
            s.lidars.truncate(1);
        }
        for l in &mut s.lidars {
            if let Some(r) = self.resolution_deg {
                l.beams = (l.fov_rad / r.to_radians()).round() as i64 + 1;
            }
            if let Some(r) = self.rate_hz {
                l.rate_hz = r;
            }
            if let Some(r) = self.range_max_m {
                l.range_max_m = r;
            }
            if let Some(n) = self.noise_m {
                l.range_noise_std_m = n;
            }
            l.check().map_err(|e| {
                anyhow::anyhow!("lidar {} = {}: allowed {}", e.key, e.value, e.allowed)
            })?;
        }
        s.mixed_pixel_probability = self.mixed;
        Ok(s)
    }
}

fn print_region(name: &str, r: &RegionMetrics) {
    println!(
        "  {name:<7} MOTA {:6.3}  MOTP {:5.3} m  precision {:5.3}  recall {:5.3}  \
         IDSW {:4} ({:5.2}/min)  vel.err {:5.3} m/s (n={})  GT {}  FP {}  FN {}",
        r.mota,
        r.motp_m,
        r.precision,
        r.recall,
        r.id_switches,
        r.id_switches_per_min,
        r.velocity_error_mps,
        r.velocity_samples,
        r.truth,
        r.false_positives,
        r.misses
    );
}

fn main() -> Result<()> {
    let args = parse_args()?;
    let params = with_overrides(&args.overrides)?;
    let sensors = args.sensors()?;
    for scene in &args.scenes {
        let mut scores = simrun::Scores::default();
        for run_i in 0..args.runs {
            let world = simrun::load_scene(scene)?;
            simrun::evaluate_run(
                &params,
                &sensors,
                world,
                args.seed + run_i,
                args.seconds,
                &mut scores,
            )?;
        }
        let s = scores.acc.summary();
        let name = std::path::Path::new(scene)
            .file_stem()
            .map_or(scene.clone(), |s| s.to_string_lossy().into_owned());
        println!(
            "scene {name}: {} runs x {} s, {} scored frames, mean update {:.1} us (one scan)",
            args.runs,
            args.seconds,
            s.frames,
            scores.update_us as f64 / scores.updates.max(1) as f64
        );
        print_region("<=5m", &s.near);
        print_region(">5m", &s.far);
        print_region("all", &s.all);
        let v = scores.acc_smooth.summary();
        println!(
            "  velocity error against 0.5 s displacement: <=5m {:.3} m/s, >5m {:.3} m/s, all {:.3} m/s",
            v.near.velocity_error_mps, v.far.velocity_error_mps, v.all.velocity_error_mps
        );
    }
    Ok(())
}

fn with_overrides(overrides: &[(String, String)]) -> Result<LegTrackerParams> {
    use swan_common::params::NodeParams;
    let mut v = serde_json::to_value(LegTrackerParams::default())?;
    for (key, value) in overrides {
        let mut node = &mut v;
        for part in key.split('.') {
            node = node
                .get_mut(part)
                .with_context(|| format!("unknown parameter {key}"))?;
        }
        *node = serde_json::from_str(value)
            .unwrap_or_else(|_| serde_json::Value::String(value.clone()));
    }
    let p: LegTrackerParams = serde_json::from_value(v).context("parameter overrides")?;
    p.validate()
        .map_err(|e| anyhow::anyhow!("{} = {}: allowed {}", e.key, e.value, e.allowed))?;
    Ok(p)
}
