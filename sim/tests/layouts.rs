//! Every layout the generator writes is read back by the `raap-formats` readers the ingest uses, and what
//! they extract agrees with the ground truth.
#![cfg(feature = "formats")]

use nalgebra::Vector2;
use raap_formats::droid::DroidOptions;
use raap_geometry::{angle_deg_f64, dominant_direction};
use raap_sim::generate::{GenerateConfig, Layout, generate};
use raap_sim::{GroundTruth, RobotFiles, Task};

fn direction(traj: &[[f32; 2]]) -> [f64; 2] {
    let pts: Vec<_> = traj.iter().map(|p| p.map(f64::from)).collect();
    dominant_direction(&pts, 3.0).expect("trajectory long enough")
}

#[test]
fn readers_read_every_layout_written() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_path_buf();
    let cfg = GenerateConfig {
        tasks: vec![Task::PickupMug, Task::OpenDrawer],
        episodes: 1,
        seed: 7,
        out: out.clone(),
        layouts: vec![Layout::Gt, Layout::DroidRlds, Layout::DroidRaw, Layout::Hoi4d],
        sheet: true,
        distractors: 0,
    };
    let report = generate(&cfg, &RobotFiles::locate().unwrap(), |_| {}).unwrap();
    assert_eq!(report.episodes.len(), 2, "{:?}", report.failures);
    assert!(out.join("sheet.png").is_file() && out.join("splits.json").is_file());
    let gt = |id: &str| -> GroundTruth {
        serde_json::from_str(&std::fs::read_to_string(out.join("gt").join(id).join("gt.json")).unwrap()).unwrap()
    };
    let gts = [gt("pickup_mug_000007"), gt("open_drawer_000007")];
    assert!(gts.iter().all(|g| g.split.as_deref() == Some("train")));

    // DROID RLDS has no intrinsics: give the reader the ones the ground truth records (DroidOptions' flag).
    for (layout, cands) in [
        (
            "rlds",
            raap_formats::droid::rlds::read_candidates(
                &out.join("droid_rlds"),
                &DroidOptions { intrinsics: Some(gts[0].intrinsics), ..Default::default() },
            )
            .unwrap()
            .collect::<Vec<_>>(),
        ),
        (
            "raw",
            raap_formats::droid::raw::read_candidates(&out.join("droid_raw"), &DroidOptions::default())
                .unwrap()
                .collect::<Vec<_>>(),
        ),
    ] {
        assert_eq!(cands.len(), 2, "{layout}");
        for c in cands {
            let c = c.unwrap_or_else(|e| panic!("{layout}: {e}"));
            let g = gts.iter().find(|g| g.instruction == c.task).unwrap_or_else(|| panic!("{layout}: task {}", c.task));
            let err = angle_deg_f64(direction(&c.trajectory_px), g.direction_px);
            assert!(err < 5.0, "{layout} {}: read direction off by {err:.1}°", g.task);
            let first = Vector2::new(f64::from(c.trajectory_px[0][0]), f64::from(c.trajectory_px[0][1]));
            let d = (first - Vector2::from(g.contact_px)).norm();
            assert!(d < 8.0, "{layout} {}: read contact {first:?} is {d:.1} px from {:?}", g.task, g.contact_px);
            assert_eq!((c.frame.width(), c.frame.height()), (320, 240));
        }
    }

    // HOI4D: only the pick-up of a HOI4D category (mug) is written; its mask-based trajectory rises.
    let cands: Vec<_> =
        raap_formats::hoi4d::read_candidates(&out.join("hoi4d"), &Default::default()).unwrap().collect();
    assert_eq!(cands.len(), 1);
    let c = cands.into_iter().next().unwrap().unwrap();
    assert_eq!(c.object_category.as_deref(), Some("Mug"));
    let k = c.intrinsics.expect("intrin.npy read");
    assert!((k.fx - gts[0].intrinsics.fx).abs() < 1e-9);
    assert!(c.depth_mm.is_some() && c.mask.is_some());
    let err = angle_deg_f64(direction(&c.trajectory_px), gts[0].direction_px);
    assert!(err < 20.0, "HOI4D mask-centroid direction off by {err:.1}°");
}
