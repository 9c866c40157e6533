//! Building plans end to end in the simulator.

use mason_build::{BuildConfig, Builder, ScriptedPlacer, default_plan};

#[test]
fn the_default_wall_is_built_within_5_mm_and_2_degrees() {
    let mut builder = Builder::new(BuildConfig::default()).unwrap();
    let report = builder.build(&default_plan(), &mut ScriptedPlacer::default(), &mut |_, _| {}).unwrap();
    println!("{}", report.to_markdown());
    assert!(report.success, "{}", report.to_markdown());
}
