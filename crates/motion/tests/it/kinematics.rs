use glamx::Pose3 as Pose;
use mason_motion::{Chain, Kinematics, wrap};
use proptest::prelude::*;

/// Position and rotation error; the angle from the relative rotation's vector part (glam's
/// `angle_between` goes through acos and cannot resolve less than about 1 mrad in f32).
fn pose_error(a: &Pose, b: &Pose) -> (f32, f32) {
    let relative = a.rotation.inverse() * b.rotation;
    (a.translation.distance(b.translation), 2.0 * relative.xyz().length().asin())
}

#[test]
fn the_bundled_arm_is_matched_to_the_ur10_table() {
    let k = Kinematics::bundled();
    assert_eq!(k.analytic().map(|s| s.model), Some("UR10"));
}

#[test]
fn a_chain_that_is_no_ur_arm_gets_no_closed_form() {
    let mut chain = Chain::bundled();
    // Lengthen the forearm: no table reproduces it any more.
    chain.joints[3].previous_from_joint.translation.z += 0.05;
    assert!(Kinematics::new(chain).analytic().is_none());
}

#[test]
fn a_generic_pose_has_eight_solutions() {
    let k = Kinematics::bundled();
    let q = [0.3, -1.2, 1.4, -1.9, -1.4, 0.7];
    let mut solutions = vec![];
    assert_eq!(k.solve_all(&k.forward(&q), &mut solutions), 8);
    let distinct = solutions.iter().filter(|s| solutions.iter().filter(|t| t == s).count() == 1).count();
    assert_eq!(distinct, 8, "{solutions:?}");
}

#[test]
fn a_pose_out_of_reach_has_no_solution() {
    let k = Kinematics::bundled();
    let far = Pose::from_translation(glam::Vec3::new(2.0, 0.0, 0.5));
    assert_eq!(k.solve_all(&far, &mut vec![]), 0);
    assert!(k.nearest(&far, &[0.0; 6]).is_none());
}

#[test]
fn the_numerical_solver_converges_from_a_nearby_seed() {
    let chain = Chain::bundled();
    let q = [0.3f32, -1.2, 1.4, -1.9, -1.4, 0.7];
    let goal = chain.forward(&q);
    let seed: Vec<f32> = q.iter().map(|v| v + 0.15).collect();
    let solution = chain.inverse_numerical(&goal, &seed).expect("converges");
    let (dp, dr) = pose_error(&chain.forward(&solution), &goal);
    assert!(dp < 2e-5 && dr < 2e-4, "{dp} m {dr} rad");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// FK(IK(x)) = x for every returned solution, and the configuration the pose came from is
    /// among them.
    #[test]
    fn every_solution_reaches_the_pose(q in prop::array::uniform6(-3.1f32..3.1)) {
        let k = Kinematics::bundled();
        let goal = k.forward(&q);
        let mut solutions = vec![];
        k.solve_all(&goal, &mut solutions);
        // At the wrist singularity itself θ6 is taken from the hint rather than the pose, and with
        // the wrist offset d5 that can leave no solution (found by proptest: θ5 = 0 exactly).
        prop_assert!(!solutions.is_empty() || q[4].sin().abs() < 1e-3, "no solution for {:?}", q);
        // Near the wrist singularity (sin θ5 → 0) θ6 is found by dividing by sin θ5: an f32 pose
        // then carries errors of about 1e-7 / |sin θ5|.
        let singular = q[4].sin().abs() < 0.01;
        let (position_tolerance, angle_tolerance) = if singular { (1e-3, 1e-2) } else { (2e-5, 1e-4) };
        for s in &solutions {
            let (dp, dr) = pose_error(&k.forward(s), &goal);
            prop_assert!(dp < position_tolerance && dr < angle_tolerance, "solution {:?}: {} m, {} rad", s, dp, dr);
        }
        // At the shoulder singularity (the wrist centre near the cylinder of radius d4 about the
        // base axis) the two shoulder branches meet and θ1 is ill-conditioned in f32: their θ1
        // lie within a few hundredths of each other (found by proptest: 0.0036 rad apart).
        let shoulder_singular = solutions.iter().any(|a| {
            solutions.iter().any(|b| (1e-6..0.05).contains(&wrap(f64::from(a[0] - b[0])).abs()))
        });
        let regular = q[4].sin().abs() > 0.05 && !shoulder_singular;
        // Away from the wrist singularity (θ5 ≈ 0, π) and the shoulder's, the original is one of them.
        if regular {
            let found = solutions.iter().any(|s| {
                s.iter().zip(&q).all(|(a, b)| wrap(f64::from(a - b)).abs() < 1e-3)
            });
            prop_assert!(found, "{:?} not among {:?}", q, solutions);
        }
        // The nearest solution to the original is the original.
        if regular {
            let nearest = k.nearest(&goal, &q).unwrap();
            for (a, b) in nearest.iter().zip(&q) {
                prop_assert!((a - b).abs() < 1e-3, "{:?} vs {:?}", nearest, q);
            }
        }
    }
}
