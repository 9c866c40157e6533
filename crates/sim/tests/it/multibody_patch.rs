//! The vendored rapier's path-column mass matrix (`vendor/README.md`) on a multibody unlike the
//! arm: a free-floating root, two branches, revolute, prismatic and spherical joints with motors
//! and limits, spinning as it falls under rapier's default gravity (along −y, so past the ground
//! slab's side rather than onto it). Its digest was minted with the unpatched rapier3d 0.36.1
//! from crates.io, so the patch must reproduce upstream's results bit for bit.

use rapier3d::prelude::*;
use sha2::{Digest, Sha256};

use crate::assert_golden_digest;

/// Steps the scene for `steps` physics steps of 1/240 s; returns the SHA-256 (hex) over the bits
/// of every body's pose and velocity and every link's joint coordinates and velocities.
fn run(steps: usize) -> String {
    digest(&simulate(steps))
}

/// The scene after `steps` physics steps of 1/240 s.
fn simulate(steps: usize) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.integration_parameters.dt = 1.0 / 240.0;
    world.insert(
        RigidBodyBuilder::fixed(),
        ColliderBuilder::cuboid(5.0, 5.0, 0.5).translation(Vector::new(0.0, 0.0, -0.5)),
    );
    let link = |world: &mut PhysicsWorld, at: Vector, half: Vector| {
        world
            .insert(
                RigidBodyBuilder::dynamic().translation(at).angvel(Vector::new(0.3, -0.2, 0.5)),
                ColliderBuilder::cuboid(half.x, half.y, half.z).density(800.0),
            )
            .0
    };
    let root = link(&mut world, Vector::new(0.0, 0.0, 1.0), Vector::new(0.2, 0.15, 0.1));
    let arm_a = link(&mut world, Vector::new(0.4, 0.0, 1.0), Vector::new(0.15, 0.05, 0.05));
    let arm_b = link(&mut world, Vector::new(0.8, 0.0, 1.0), Vector::new(0.1, 0.04, 0.04));
    let arm_c = link(&mut world, Vector::new(1.1, 0.0, 1.0), Vector::new(0.06, 0.06, 0.06));
    let leg_a = link(&mut world, Vector::new(-0.4, 0.0, 1.0), Vector::new(0.15, 0.05, 0.05));
    let leg_b = link(&mut world, Vector::new(-0.8, 0.0, 1.0), Vector::new(0.15, 0.05, 0.05));

    let revolute = RevoluteJointBuilder::new(Vector::Z)
        .local_anchor1(Vector::new(0.2, 0.0, 0.0))
        .local_anchor2(Vector::new(-0.2, 0.0, 0.0))
        .motor_velocity(1.5, 50.0);
    let prismatic = PrismaticJointBuilder::new(Vector::X)
        .local_anchor1(Vector::new(0.15, 0.0, 0.0))
        .local_anchor2(Vector::new(-0.25, 0.0, 0.0))
        .limits([-0.05, 0.1])
        .motor_position(0.08, 200.0, 20.0);
    let spherical = SphericalJointBuilder::new()
        .local_anchor1(Vector::new(0.1, 0.0, 0.0))
        .local_anchor2(Vector::new(-0.2, 0.0, 0.0));
    let hip = RevoluteJointBuilder::new(Vector::Y)
        .local_anchor1(Vector::new(-0.2, 0.0, 0.0))
        .local_anchor2(Vector::new(0.2, 0.0, 0.0))
        .limits([-0.8, 0.8])
        .motor_position(0.4, 100.0, 10.0);
    let knee = RevoluteJointBuilder::new(Vector::X)
        .local_anchor1(Vector::new(-0.2, 0.0, 0.0))
        .local_anchor2(Vector::new(0.2, 0.0, 0.0));
    for (parent, child, joint) in [
        (root, arm_a, GenericJoint::from(revolute)),
        (arm_a, arm_b, prismatic.into()),
        (arm_b, arm_c, spherical.into()),
        (root, leg_a, hip.into()),
        (leg_a, leg_b, knee.into()),
    ] {
        world.insert_multibody_joint(parent, child, joint).expect("a tree");
    }
    for _ in 0..steps {
        world.step();
    }
    world
}

fn digest(world: &PhysicsWorld) -> String {
    let mut h = Sha256::new();
    let mut put = |values: &[f32]| values.iter().for_each(|v| h.update(v.to_bits().to_le_bytes()));
    for (_, rb) in world.bodies.iter() {
        let p = rb.position();
        put(&p.translation.to_array());
        put(&p.rotation.to_array());
        put(&rb.linvel().to_array());
        put(&rb.angvel().to_array());
    }
    let multibody = world.multibody_joints.multibodies().next().expect("one multibody");
    for link in multibody.links() {
        put(&link.joint.coords());
    }
    put(multibody.generalized_velocity().as_slice());
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn branching_multibody_matches_upstream_rapier() {
    assert_golden_digest(
        "branching_multibody",
        &run(480),
        "the multibody's motion differs from upstream rapier 0.36.1's (minted without vendor/'s patch)",
    );
}

#[test]
fn the_scene_falls_freely_while_its_motors_turn_its_joints() {
    // A digest of a scene that never moved, or flew off, would match any patch. Under rapier's
    // default gravity (9.81 m/s² along −y) the multibody falls freely for the 2 s: ½ g t² = 19.6 m
    // along −y, with nothing to touch; its motors turn its joints meanwhile.
    let world = simulate(480);
    let multibody = world.multibody_joints.multibodies().next().expect("one multibody");
    let root = &world.bodies[multibody.link(0).expect("a root link").rigid_body_handle()];
    let fallen = -root.translation().y;
    assert!((18.5..20.5).contains(&fallen), "the root fell {fallen} m along −y in 2 s: expected about 19.6 m");
    assert!(
        (root.linvel().y + 9.81 * 2.0).abs() < 1.0,
        "the root's velocity {:?}: expected −19.6 m/s along y",
        root.linvel()
    );
    let turned = multibody.links().skip(1).map(|l| l.joint.coords().iter().map(|c| c.abs()).sum::<f32>()).sum::<f32>();
    assert!(turned > 0.1, "the joints' coordinates sum to {turned}: the motors did not move them");
    assert_ne!(run(0), run(480));
}
