//! Draws every built-in scene (with its people at the start of an episode) and one example
//! episode per scene driven by a naive go-to-goal controller, as PNG and SVG.
//!
//! `cargo run -p swan-sim --release --example render_scenes -- nodes/sim/docs`

use anyhow::Context;
use std::path::PathBuf;
use swan_sim::render::{EpisodeTrack, Picture};
use swan_sim::robot::Command;
use swan_sim::scenes;
use swan_sim::sim::{EpisodeStatus, Sim, SimParams};

/// Heads straight for the goal, ignoring everything: shows what the scene does to a robot
/// that does not plan (its contacts are marked in the picture).
fn naive(state: &swan_sim::sim::SimState, max_steer: f64) -> Command {
    let pose = state.robot.pose;
    let to_goal = state.episode.goal - pose.position();
    let err = swan_common::wrap_angle(to_goal.y.atan2(to_goal.x) - pose.yaw_rad);
    Command {
        speed_mps: 1.0,
        steer_rad: (1.5 * err).clamp(-max_steer, max_steer),
    }
}

fn main() -> anyhow::Result<()> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "nodes/sim/docs".into()),
    );
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    for (file, _) in scenes::ALL {
        let name = file.trim_end_matches(".yaml");
        let world = scenes::builtin(name).context("built-in scene")??;
        let params = SimParams::default();
        let fp = params.robot.footprint;
        let max_steer = params.robot.max_steer_rad;
        let sim = Sim::new(params, world.clone())?;
        let mut state = sim.reset(1);
        let mut pic = Picture::scene(&world, &fp);
        pic.people(&state);
        let png = out.join(format!("{name}.png"));
        std::fs::write(&png, pic.rasterise(24.0)?.to_png()?)?;
        std::fs::write(out.join(format!("{name}.svg")), pic.to_svg())?;

        if name == "training" {
            // West end to east end: the naive controller cannot take the junction's corner.
            state = sim.reset_with_task(1, world.starts[0], world.goals[1]);
        }
        let mut track = EpisodeTrack::default();
        track.record(&state, &[]);
        while state.episode.status == EpisodeStatus::Running {
            let cmd = naive(&state, max_steer);
            let step = sim.step(&mut state, cmd, 0.1)?;
            track.record(&state, &step.events);
        }
        let pic = track.picture(&world, &fp, Some(&state), 10);
        let ep = out.join(format!("{name}_episode.png"));
        std::fs::write(&ep, pic.rasterise(24.0)?.to_png()?)?;
        let m = &state.episode.metrics;
        println!(
            "{name}: {} | episode {:?}: complete {} time {:.1} s distance {:.1} m active collisions {} contacts {} min person distance {:.2} m",
            png.display(),
            state.episode.status,
            m.complete,
            m.time_s,
            m.distance_m,
            m.active_collisions,
            m.contact_samples,
            m.min_person_distance_m
        );
    }
    Ok(())
}
