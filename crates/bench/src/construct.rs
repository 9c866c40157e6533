//! The motion and construction benchmark (`mason bench motion`): analytic IK solves, collision
//! checks in the default build's finished scene, and the default build itself.

use std::time::Instant;

use crate::median;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

use mason_construct::ConstructError;

/// IK solves per second over `pose_count` random reachable poses, collision checks per second of the
/// same configurations (up to 50,000) against the station and the four blocks of the default
/// wall, and the default build with the scripted placer: `runs` runs each, medians reported, as
/// the report `mason bench motion` prints.
pub fn motion(runs: usize, pose_count: usize) -> Result<serde_json::Value, ConstructError> {
    if runs == 0 || pose_count == 0 {
        return Err(ConstructError::Config(format!("runs = {runs}, poses = {pose_count}: expected positive counts")));
    }
    let kinematics = mason_motion::Kinematics::bundled();
    let chain = kinematics.chain().clone();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let configurations: Vec<Vec<f32>> =
        (0..pose_count).map(|_| (0..6).map(|_| rng.random_range(-3.1f32..3.1)).collect()).collect();
    let poses: Vec<_> = configurations.iter().map(|q| kinematics.forward(q)).collect();
    let mut solutions = Vec::with_capacity(8);
    let mut ik = vec![];
    let mut found = 0usize;
    for _ in 0..runs {
        let started = Instant::now();
        found = poses.iter().map(|p| kinematics.solve_all(p, &mut solutions)).sum();
        ik.push(pose_count as f64 / started.elapsed().as_secs_f64());
    }
    // Collision checks in the default build's finished scene: station and four blocks.
    let checker = mason_motion::CollisionChecker::new(&chain, 0.01);
    let mut scene = mason_motion::Scene::with_ground();
    scene.obstacles.push(mason_construct::StationConfig::default().obstacle());
    let part = mason_model::PartType::default();
    for step in mason_construct::default_plan().steps() {
        scene.obstacles.push(mason_motion::Obstacle {
            name: "part".into(),
            half_extents: part.half_extents_m(),
            pose: glamx::Pose3::from_parts(step.position_m, step.orientation),
        });
    }
    let checks = configurations.len().min(50_000);
    let mut collision = vec![];
    let mut free = 0;
    for _ in 0..runs {
        let started = Instant::now();
        free = configurations[..checks].iter().filter(|q| checker.check(q, &scene, &[]).is_none()).count();
        collision.push(checks as f64 / started.elapsed().as_secs_f64());
    }
    // The default build, without pictures.
    let mut build_wall = vec![];
    let mut planning_ms = vec![];
    let mut report = None;
    for _ in 0..runs {
        let mut builder = mason_construct::Builder::new(mason_construct::BuildConfig::default())?;
        let started = Instant::now();
        let r =
            builder.build(&mason_construct::default_plan(), &mut mason_construct::ScriptedPlacer, &mut |_, _| {})?;
        build_wall.push(started.elapsed().as_secs_f64());
        planning_ms.extend(r.steps.iter().map(|s| s.planning_ms));
        report = Some(r);
    }
    let report = report.expect("at least one run");
    let out = json!({
        "ik": {"solver": kinematics.analytic().map(|s| s.model), "solves_per_s": median(ik),
               "solutions_per_pose": found as f64 / pose_count as f64},
        "collision_checks_per_s": median(collision),
        "collision_free_fraction": free as f64 / checks as f64,
        "default_build": {
            "steps": report.steps_total, "succeeded": report.steps_succeeded,
            "max_position_error_mm": report.max_position_error_mm,
            "sim_s": report.sim_s, "wall_s": median(build_wall),
            "planning_ms_per_step": median(planning_ms),
        },
    });
    Ok(out)
}
