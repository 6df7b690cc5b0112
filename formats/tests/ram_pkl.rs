//! RAM's `<task>_new.pkl` memory: fixtures written by real Python pickle + numpy (when a Python with numpy
//! is found) and by our byte-compatible writer; crop offsets, trajectories and refusals checked.

use std::path::Path;
use std::process::Command;

use image::{GrayImage, Luma, Rgb, RgbImage};
use raap_formats::pickle::{NumpyModule, Value, pickle_protocol4, unpickle};
use raap_formats::ram_pkl::{self, entries_to_value, make_entry, read_candidates, read_entries, write_ram_pkl};

fn textured(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| Rgb([(x * 7 + y * 3) as u8, (x * 5 + y * 11) as u8, (x * 13 + y) as u8]))
}

fn boxed_mask(w: u32, h: u32, b: [u32; 4]) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| Luma([if x >= b[0] && x < b[2] && y >= b[1] && y < b[3] { 255 } else { 0 }]))
}

#[test]
fn our_writer_round_trips_with_crop_offsets() {
    let dir = tempfile::tempdir().unwrap();
    let traj_a = [[150.0, 85.0], [160.5, 80.25], [171.0, 75.5]];
    let (a, crop_a) =
        make_entry(textured(320, 180), &boxed_mask(320, 180, [120, 60, 180, 110]), &traj_a, "ep/a").unwrap();
    // Near the top-left corner on a flat image: the crop is clipped, and the margin rule picks the offset
    // among the many equally good matches.
    let flat = RgbImage::from_pixel(300, 200, Rgb([90, 90, 90]));
    let traj_b = [[30.0, 20.0], [30.0, 60.0]];
    let (b, crop_b) = make_entry(flat, &boxed_mask(300, 200, [10, 5, 60, 40]), &traj_b, "ep/b").unwrap();
    assert_eq!(crop_a, [20, 0, 280, 180]);
    assert_eq!(crop_b, [0, 0, 160, 140]);
    let pkl = dir.path().join("open_the_drawer/open_the_drawer_new.pkl");
    write_ram_pkl(&pkl, &[a.clone(), b], NumpyModule::Core).unwrap();
    let cands: Vec<_> = read_candidates(dir.path()).unwrap().map(Result::unwrap).collect();
    assert_eq!(cands.len(), 2);
    for (c, crop, traj) in [(&cands[0], crop_a, &traj_a[..]), (&cands[1], crop_b, &traj_b[..])] {
        assert_eq!(c.crop_hint, Some(crop));
        assert_eq!(c.task, "open the drawer");
        assert_eq!(c.source, raap_schemas::Source::RamPkl);
        for (got, want) in c.trajectory_px.iter().zip(traj) {
            assert!(
                (got[0] as f64 - want[0]).abs() < 1e-4 && (got[1] as f64 - want[1]).abs() < 1e-4,
                "{got:?} {want:?}"
            );
        }
        let mask = c.mask.as_ref().unwrap();
        assert_eq!(mask.dimensions(), c.frame.dimensions());
    }
    assert!(cands[0].episode_id.contains("#0:ep/a"), "{}", cands[0].episode_id);
    assert_eq!(cands[0].mask.as_ref().unwrap().get_pixel(121, 61).0, [255]);
    assert_eq!(cands[0].mask.as_ref().unwrap().get_pixel(119, 61).0, [0]);
    // Entries read back equal what was written.
    let back: Vec<_> = read_entries(&pkl).unwrap().into_iter().map(Result::unwrap).collect();
    assert_eq!(back[0], a);
}

#[test]
fn bad_entries_and_files_are_per_item_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (good, _) =
        make_entry(textured(200, 150), &boxed_mask(200, 150, [50, 50, 90, 90]), &[[60.0, 60.0]], "g").unwrap();
    let mut alien = good.clone();
    alien.masked_img =
        RgbImage::from_fn(alien.masked_img.width(), alien.masked_img.height(), |x, _| Rgb([x as u8, 1, 250]));
    let mut empty = good.clone();
    empty.traj.clear();
    write_ram_pkl(&dir.path().join("t/t_new.pkl"), &[alien, good.clone(), empty], NumpyModule::Core).unwrap();
    // A pickle naming os.system, and a truncated one, in the same folder: each one error, the rest go on.
    std::fs::write(dir.path().join("t/evil_new.pkl"), b"\x80\x02cos\nsystem\nX\x02\x00\x00\x00ls\x85R.").unwrap();
    let full = pickle_protocol4(&entries_to_value(&[good]), NumpyModule::Core, true);
    std::fs::write(dir.path().join("t/cut_new.pkl"), &full[..full.len() / 2]).unwrap();
    let got: Vec<_> = read_candidates(dir.path()).unwrap().collect();
    let errors: Vec<String> = got.iter().filter_map(|r| r.as_ref().err().map(|e| e.to_string())).collect();
    assert_eq!(got.len(), 5, "{errors:?}");
    assert_eq!(got.iter().filter(|r| r.is_ok()).count(), 1);
    assert!(errors.iter().any(|e| e.contains("cut_new.pkl: pickle: truncated")), "{errors:?}");
    assert!(
        errors.iter().any(|e| e.contains("evil_new.pkl: pickle:") && e.contains("`os.system` refused")),
        "{errors:?}"
    );
    assert!(
        errors.iter().any(|e| e.contains("t_new.pkl#0: masked_img: masked_img does not occur in img")),
        "{errors:?}"
    );
    assert!(errors.iter().any(|e| e.contains("t_new.pkl#2: traj: no points")), "{errors:?}");
    // A dict without the layout's keys.
    let other =
        pickle_protocol4(&Value::Dict(vec![(Value::Str("img".into()), Value::List(vec![]))]), NumpyModule::Core, true);
    std::fs::write(dir.path().join("x_new.pkl"), other).unwrap();
    let e = read_entries(&dir.path().join("x_new.pkl")).unwrap_err().to_string();
    assert!(e.contains("traj: missing list `traj`"), "{e}");
    assert!(read_candidates(&dir.path().join("nope")).is_err());
}

/// A Python with numpy: `RAAP_NUMPY_PYTHON`, else `python3` if it imports numpy.
fn numpy_python() -> Option<String> {
    let candidates = std::env::var("RAAP_NUMPY_PYTHON").into_iter().chain(["python3".to_string()]);
    candidates
        .into_iter()
        .find(|py| Command::new(py).args(["-c", "import numpy"]).output().is_ok_and(|o| o.status.success()))
}

#[test]
fn pickles_written_by_real_python_and_numpy() {
    let Some(py) = numpy_python() else {
        eprintln!("SKIPPED pickles_written_by_real_python_and_numpy: no Python with numpy (set RAAP_NUMPY_PYTHON)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/make_ram_pkl.py");
    let out = Command::new(&py).arg(&script).arg(dir.path()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let truth: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("truth.json")).unwrap()).unwrap();
    let pkl = dir.path().join("pick_up_the_mug/pick_up_the_mug_new.pkl");
    let cands: Vec<_> = read_candidates(&pkl).unwrap().map(Result::unwrap).collect();
    let entries = truth["entries"].as_array().unwrap();
    assert_eq!(cands.len(), entries.len());
    for (c, t) in cands.iter().zip(entries) {
        let crop: Vec<u32> = t["crop"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect();
        assert_eq!(c.crop_hint.unwrap().to_vec(), crop);
        assert_eq!(c.task, "pick up the mug");
        assert!(c.episode_id.ends_with(t["name"].as_str().unwrap()));
        let traj = t["traj_frame"].as_array().unwrap();
        assert_eq!(c.trajectory_px.len(), traj.len());
        for (got, want) in c.trajectory_px.iter().zip(traj) {
            assert!((got[0] as f64 - want[0].as_f64().unwrap()).abs() < 1e-4);
            assert!((got[1] as f64 - want[1].as_f64().unwrap()).abs() < 1e-4);
        }
    }
    // Other protocols decode to the same tree.
    let reference = unpickle(&std::fs::read(&pkl).unwrap()).unwrap();
    for proto in [2, 3, 5] {
        let v = unpickle(&std::fs::read(dir.path().join(format!("proto{proto}.pkl"))).unwrap()).unwrap();
        assert_eq!(v, reference, "protocol {proto}");
    }
    // Our writer produces the very bytes CPython wrote.
    let numpy_major: u32 = truth["numpy"].as_str().unwrap().split('.').next().unwrap().parse().unwrap();
    let flavour = if numpy_major >= 2 { NumpyModule::UnderscoreCore } else { NumpyModule::Core };
    let entries: Vec<_> = read_entries(&pkl).unwrap().into_iter().map(Result::unwrap).collect();
    let ours = pickle_protocol4(&entries_to_value(&entries), flavour, true);
    assert!(ours == std::fs::read(&pkl).unwrap(), "our pickle differs from CPython's");
    // os.system pickled by Python (spelled posix.system on Linux) is refused by name.
    let e = read_entries(&dir.path().join("evil.pkl")).unwrap_err().to_string();
    assert!(e.contains("system` refused"), "{e}");
    let _ = ram_pkl::CROP_MARGIN_PX;
}
