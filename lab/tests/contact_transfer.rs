//! Contact transfer on real photos (DINOv2-S tokens) under known crop / scale / flip warps.

use raap_lab::warp_check::{WarpCase, quantile, standard_warps};
use raap_models::OnnxImageEncoder;
use raap_predictor::TransferOptions;

#[test]
fn transferred_points_land_near_their_warped_positions() {
    let enc = OnnxImageEncoder::default_dinov2().expect("DINOv2 installed (make setup)");
    let photos = raap_models::home::raap_home().unwrap().join("data/photos");
    let opts = TransferOptions::default();
    let (mut warped, mut flipped) = (Vec::new(), Vec::new());
    for name in ["chelsea.png", "coffee.png", "astronaut.png"] {
        let img = image::open(photos.join(name)).unwrap().to_rgb8();
        // Object-crop sized: ~224 px wide, as memory crops are.
        let img =
            image::imageops::resize(&img, 224, 224 * img.height() / img.width(), image::imageops::FilterType::Triangle);
        for warp in standard_warps() {
            let r = WarpCase::new(&enc, name, &img, warp).unwrap().errors(6, &opts).unwrap();
            let norm = r.errors_px.iter().map(|e| e / r.query_px_per_patch);
            eprintln!(
                "{name} {}: median {:.1} px, p90 {:.1} px ({:.1} px/patch, {} of {} via the mirror)",
                r.warp,
                quantile(&r.errors_px, 0.5),
                quantile(&r.errors_px, 0.9),
                r.query_px_per_patch,
                r.mirrored,
                r.errors_px.len()
            );
            if r.warp.contains("flip") { flipped.extend(norm) } else { warped.extend(norm) }
        }
    }
    // Tolerances in patch widths (the tokens' native resolution), from the measured errors (docs/BENCHMARKS.md,
    // Predictor): crop/scale median 0.47, p90 2.21; flip and crop+flip through the mirrored reference median
    // 0.18, p90 2.09 (one photo's crop+flip is not seen as mirrored). Without the mirror search flips are at
    // median ~4.8, p90 ~12 patches and fail here.
    for (what, v, med_max, p90_max) in [("crop/scale", &warped, 0.75, 3.0), ("flip", &flipped, 0.5, 3.0)] {
        let (med, p90) = (quantile(v, 0.5), quantile(v, 0.9));
        eprintln!("{what}: {} points, median {med:.2} patches, p90 {p90:.2} patches", v.len());
        assert!(med < med_max, "{what}: median error {med:.2} patches");
        assert!(p90 < p90_max, "{what}: p90 error {p90:.2} patches");
    }
}
