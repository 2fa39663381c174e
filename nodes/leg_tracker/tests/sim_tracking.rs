//! Regression guard for the whole tracker with the shipped model on the simulator's training
//! world: a 60 s run must keep the quality the evaluation command reports (with margin).

#[path = "../examples/support/simrun.rs"]
mod simrun;

use swan_leg_tracker::LegTrackerParams;

#[test]
fn shipped_model_tracks_the_training_world() {
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../params/scenes/training.yaml"
    );
    let world = simrun::load_scene(scene).expect("training scene loads");
    let mut scores = simrun::Scores::default();
    simrun::evaluate_run(
        &LegTrackerParams::default(),
        &simrun::SensorSetup::default(),
        world,
        11,
        60.0,
        &mut scores,
    )
    .expect("run");
    let near = scores.acc.summary().near;
    let smooth = scores.acc_smooth.summary().near;
    assert!(near.truth > 1000, "too little scored: {near:?}");
    assert!(near.mota >= 0.85, "{near:?}");
    assert!(near.precision >= 0.9 && near.recall >= 0.9, "{near:?}");
    assert!(smooth.velocity_error_mps < 0.25, "{smooth:?}");
}
