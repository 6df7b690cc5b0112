//! Contact transfer on real photos (DINOv2-S tokens) under known crop / scale / flip warps.

use raap_models::OnnxImageEncoder;
use raap_predictor::warp_check::{check_photo, quantile, standard_warps};

#[test]
fn transferred_points_land_near_their_warped_positions() {
    let enc = OnnxImageEncoder::default_dinov2().expect("DINOv2 installed (make setup)");
    let photos = raap_models::home::raap_home().unwrap().join("data/photos");
    let mut all = Vec::new();
    for name in ["chelsea.png", "coffee.png", "astronaut.png"] {
        let img = image::open(photos.join(name)).unwrap().to_rgb8();
        // Object-crop sized: ~224 px wide, as memory crops are.
        let img =
            image::imageops::resize(&img, 224, 224 * img.height() / img.width(), image::imageops::FilterType::Triangle);
        for warp in standard_warps() {
            let r = check_photo(&enc, name, &img, warp, 6).unwrap();
            let norm: Vec<f32> = r.errors_px.iter().map(|e| e / r.query_px_per_patch).collect();
            eprintln!(
                "{name} {}: median {:.1} px, p90 {:.1} px ({:.1} px/patch)",
                r.warp,
                quantile(&r.errors_px, 0.5),
                quantile(&r.errors_px, 0.9),
                r.query_px_per_patch
            );
            // Flips are measured, not asserted: DINOv2's last-layer tokens carry absolute position, so a
            // mirrored image matches the unmirrored place (see docs/BENCHMARKS.md, Predictor).
            if r.warp != "flip" {
                all.extend(norm);
            }
        }
    }
    let (med, p90) = (quantile(&all, 0.5), quantile(&all, 0.9));
    eprintln!("all: {} points, median {med:.2} patches, p90 {p90:.2} patches", all.len());
    // Tolerance in patch widths (the tokens' native resolution): 1 patch median, 4 patches p90.
    assert!(med < 1.0, "median error {med:.2} patches");
    assert!(p90 < 4.0, "p90 error {p90:.2} patches");
}
