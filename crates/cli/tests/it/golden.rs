//! Golden image of the sample scene. Review `tests/golden/sample_scene.png` by eye; re-mint it
//! after an intended change with `MASON_BLESS=1 cargo test -p mason-cli --test it golden`.

use crate::mason;

#[test]
fn golden_sample_scene() {
    let golden = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/sample_scene.png");
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("scene.png");
    let out = mason(&["render", "--robot", "-o", png.to_str().unwrap(), "--width", "480", "--height", "360"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    if std::env::var_os("MASON_BLESS").is_some() {
        std::fs::copy(&png, golden).unwrap();
    }
    let expected = image::open(golden).expect("golden image missing: re-mint with MASON_BLESS=1").to_rgb8();
    let actual = image::open(&png).unwrap().to_rgb8();
    assert_eq!(expected.dimensions(), actual.dimensions());
    // Tolerance: at most 0.5 % of pixels may differ by more than 2/255 in any channel.
    let differing = expected
        .pixels()
        .zip(actual.pixels())
        .filter(|(a, b)| a.0.iter().zip(b.0).any(|(x, y)| x.abs_diff(y) > 2))
        .count();
    let share = differing as f64 / f64::from(expected.width() * expected.height());
    assert!(
        share <= 0.005,
        "{:.2} % of pixels differ from {golden}; if intended, re-mint with MASON_BLESS=1",
        share * 100.0
    );
}
