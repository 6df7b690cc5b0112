//! RAM's `<task>_new.pkl` memory: fixtures written by real Python pickle + numpy in the released layout (one
//! demonstration per file) and by our byte-compatible writer; crop offsets, trajectories and refusals checked.

use std::path::Path;
use std::process::Command;

use image::{GrayImage, Luma, Rgb, RgbImage};
use raap_formats::pickle::{NumpyModule, Value, pickle_protocol4, unpickle};
use raap_formats::ram_pkl::{
    Layout, entries_to_value, entry_to_value, make_entry, read_candidates, read_entries, write_ram_pkl,
    write_ram_pkl_lists,
};
use raap_formats::test_support::numpy_python;

fn textured(w: u32, h: u32) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| Rgb([(x * 7 + y * 3) as u8, (x * 5 + y * 11) as u8, (x * 13 + y) as u8]))
}

fn boxed_mask(w: u32, h: u32, b: [u32; 4]) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| Luma([if x >= b[0] && x < b[2] && y >= b[1] && y < b[3] { 255 } else { 0 }]))
}

fn close(got: [f32; 2], want: [f64; 2]) -> bool {
    (f64::from(got[0]) - want[0]).abs() < 1e-4 && (f64::from(got[1]) - want[1]).abs() < 1e-4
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
    // The released layout: one file per demonstration.
    let pkl_a = dir.path().join("droid/open_the_drawer/open_the_drawer_new.pkl");
    write_ram_pkl(&pkl_a, &a, NumpyModule::Core).unwrap();
    write_ram_pkl(&dir.path().join("HOI4D/open_the_drawer/open_the_drawer_new.pkl"), &b, NumpyModule::Core).unwrap();
    let cands: Vec<_> = read_candidates(dir.path()).unwrap().map(Result::unwrap).collect();
    assert_eq!(cands.len(), 2);
    // Sorted by path: HOI4D before droid.
    for (c, crop, traj) in [(&cands[1], crop_a, &traj_a[..]), (&cands[0], crop_b, &traj_b[..])] {
        assert_eq!(c.crop_hint, Some(crop));
        assert_eq!(c.task, "open the drawer");
        assert_eq!(c.source, raap_schemas::Source::RamPkl);
        for (got, want) in c.trajectory_px.iter().zip(traj) {
            assert!(close(*got, *want), "{got:?} {want:?}");
        }
        assert_eq!(c.mask.as_ref().unwrap().dimensions(), c.frame.dimensions());
    }
    assert_eq!(cands[1].episode_id, "droid/open_the_drawer/open_the_drawer_new.pkl:ep/a");
    assert_eq!(cands[1].episode_path, pkl_a.display().to_string());
    assert_eq!(cands[1].mask.as_ref().unwrap().get_pixel(121, 61).0, [255]);
    assert_eq!(cands[1].mask.as_ref().unwrap().get_pixel(119, 61).0, [0]);
    let (layout, back) = read_entries(&pkl_a).unwrap();
    assert_eq!(layout, Layout::OneDemonstration);
    assert_eq!(back.into_iter().map(Result::unwrap).collect::<Vec<_>>(), vec![a.clone()]);

    // The lists layout: one item per demonstration, ids carry the index.
    let lists = dir.path().join("lists/t_new.pkl");
    write_ram_pkl_lists(&lists, &[a.clone(), b], NumpyModule::Core).unwrap();
    let (layout, back) = read_entries(&lists).unwrap();
    assert_eq!((layout, back.len()), (Layout::ParallelLists, 2));
    let cands: Vec<_> = read_candidates(&lists).unwrap().map(Result::unwrap).collect();
    assert_eq!(cands[1].episode_id, "t_new.pkl#1:ep/b");
    assert_eq!(cands[0].crop_hint, Some(crop_a));
}

#[test]
fn bad_demonstrations_and_files_are_per_file_errors() {
    let dir = tempfile::tempdir().unwrap();
    let (good, _) =
        make_entry(textured(200, 150), &boxed_mask(200, 150, [50, 50, 90, 90]), &[[60.0, 60.0]], "g").unwrap();
    let mut alien = good.clone();
    alien.masked_img =
        RgbImage::from_fn(alien.masked_img.width(), alien.masked_img.height(), |x, _| Rgb([x as u8, 1, 250]));
    let mut empty = good.clone();
    empty.traj.clear();
    let t = dir.path().join("t");
    write_ram_pkl(&t.join("alien_new.pkl"), &alien, NumpyModule::Core).unwrap();
    write_ram_pkl(&t.join("good_new.pkl"), &good, NumpyModule::Core).unwrap();
    write_ram_pkl(&t.join("empty_new.pkl"), &empty, NumpyModule::Core).unwrap();
    // A pickle naming os.system, and a truncated one, in the same folder: each one error, the rest go on.
    std::fs::write(t.join("evil_new.pkl"), b"\x80\x02cos\nsystem\nX\x02\x00\x00\x00ls\x85R.").unwrap();
    let full = pickle_protocol4(&entry_to_value(&good), NumpyModule::Core, true);
    std::fs::write(t.join("cut_new.pkl"), &full[..full.len() / 2]).unwrap();
    // The lists layout: a bad item is that item's error.
    write_ram_pkl_lists(&t.join("lists_new.pkl"), &[alien, good.clone()], NumpyModule::Core).unwrap();
    let got: Vec<_> = read_candidates(dir.path()).unwrap().collect();
    let errors: Vec<String> = got.iter().filter_map(|r| r.as_ref().err().map(|e| e.to_string())).collect();
    assert_eq!(got.len(), 7, "{errors:?}");
    assert_eq!(got.iter().filter(|r| r.is_ok()).count(), 2, "{errors:?}");
    assert!(errors.iter().any(|e| e.contains("cut_new.pkl: pickle: truncated")), "{errors:?}");
    assert!(
        errors.iter().any(|e| e.contains("evil_new.pkl: pickle:") && e.contains("`os.system` refused")),
        "{errors:?}"
    );
    assert!(
        errors.iter().any(|e| e.contains("alien_new.pkl: masked_img: masked_img does not occur in img")),
        "{errors:?}"
    );
    assert!(errors.iter().any(|e| e.contains("lists_new.pkl#0: masked_img: masked_img does not occur")), "{errors:?}");
    assert!(errors.iter().any(|e| e.contains("empty_new.pkl: traj: no points")), "{errors:?}");

    // Dicts that fit neither layout: the keys found and the types expected are named.
    let write = |name: &str, v: &Value| {
        std::fs::write(dir.path().join(name), pickle_protocol4(v, NumpyModule::Core, true)).unwrap();
        read_entries(&dir.path().join(name)).unwrap_err().to_string()
    };
    let s = |x: &str| Value::Str(x.into());
    let e = write("few.pkl", &Value::Dict(vec![(s("img"), Value::List(vec![])), (s("label"), Value::Int(3))]));
    assert!(e.contains("few.pkl: layout: fits no RAM layout: found img: list, label: int"), "{e}");
    assert!(e.contains("img: numpy.ndarray uint8 H×W×3") && e.contains("name: str"), "{e}");
    let mut v = entry_to_value(&good);
    if let Value::Dict(items) = &mut v {
        items[0].1 = s("frame.png");
    }
    let e = write("str_img.pkl", &v);
    assert!(e.contains("found img: str, traj: list, masked_img: numpy.ndarray"), "{e}");
    let e = write("top.pkl", &Value::List(vec![]));
    assert!(e.contains("top.pkl: layout: expected a dict at the top level, found list"), "{e}");
    let mut lists = entries_to_value(&[good.clone(), good]);
    if let Value::Dict(items) = &mut lists {
        items[4].1 = Value::List(vec![s("one")]);
    }
    let e = write("short.pkl", &lists);
    assert!(e.contains("short.pkl: name: has 1 items, `img` has 2"), "{e}");
    assert!(read_candidates(&dir.path().join("nope")).is_err());
}

/// Pickles that Python's `pickle` wrote with numpy arrays, in the released layout.
#[test]
fn pickles_written_by_real_python_and_numpy() {
    let py = numpy_python();
    let dir = tempfile::tempdir().unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/make_ram_pkl.py");
    let out = Command::new(&py).arg(&script).arg(dir.path()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let truth: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("truth.json")).unwrap()).unwrap();
    let demos = truth["demonstrations"].as_array().unwrap();
    let xy = |v: &serde_json::Value| [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()];
    for t in demos {
        let pkl = dir.path().join(t["file"].as_str().unwrap());
        let cands: Vec<_> = read_candidates(&pkl).unwrap().map(Result::unwrap).collect();
        assert_eq!(cands.len(), 1, "one demonstration per file");
        let c = &cands[0];
        let crop: Vec<u32> = t["crop"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect();
        assert_eq!(c.crop_hint.unwrap().to_vec(), crop);
        assert_eq!(c.task, t["task"].as_str().unwrap());
        assert!(c.episode_id.ends_with(t["name"].as_str().unwrap()));
        let size = xy(&t["size"]);
        assert_eq!(c.frame.dimensions(), (size[0] as u32, size[1] as u32));
        let traj = t["traj_frame"].as_array().unwrap();
        assert_eq!(c.trajectory_px.len(), traj.len());
        for (got, want) in c.trajectory_px.iter().zip(traj) {
            assert!(close(*got, xy(want)), "{got:?} {want:?}");
        }
    }
    assert_eq!(demos[0]["size"], serde_json::json!([1280, 720]), "a real DROID frame's size");
    let first = dir.path().join(demos[0]["file"].as_str().unwrap());
    // Other protocols decode to the same tree.
    let reference = unpickle(&std::fs::read(&first).unwrap()).unwrap();
    for proto in [2, 3, 5] {
        let v = unpickle(&std::fs::read(dir.path().join(format!("proto{proto}.pkl"))).unwrap()).unwrap();
        assert_eq!(v, reference, "protocol {proto}");
    }
    // Our writer produces the very bytes CPython wrote.
    let numpy_major: u32 = truth["numpy"].as_str().unwrap().split('.').next().unwrap().parse().unwrap();
    let flavour = if numpy_major >= 2 { NumpyModule::UnderscoreCore } else { NumpyModule::Core };
    let (_, entries) = read_entries(&first).unwrap();
    let entry = entries.into_iter().next().unwrap().unwrap();
    let ours = pickle_protocol4(&entry_to_value(&entry), flavour, true);
    assert!(ours == std::fs::read(&first).unwrap(), "our pickle differs from CPython's");
    // Python's parallel lists read as two demonstrations.
    let (layout, lists) = read_entries(&dir.path().join("lists.pkl")).unwrap();
    assert_eq!((layout, lists.len()), (Layout::ParallelLists, 2));
    assert_eq!(lists[0].as_ref().unwrap(), &entry);
    let e = read_entries(&dir.path().join("neither.pkl")).unwrap_err().to_string();
    assert!(e.contains("found img: str, traj: list, name: int"), "{e}");
    // os.system pickled by Python (spelled posix.system on Linux) is refused by name.
    let e = read_entries(&dir.path().join("evil.pkl")).unwrap_err().to_string();
    assert!(e.contains("system` refused"), "{e}");
}
