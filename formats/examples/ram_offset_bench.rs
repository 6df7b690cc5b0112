//! Times RAM's crop offset search (`find_crop_offset`) on full 1280×720 DROID-sized frames and prints a
//! Markdown table. Run: `cargo run --release -p raap-formats --example ram_offset_bench [REPEATS]`.

use std::time::Instant;

use image::{GrayImage, Luma, Rgb, RgbImage};
use raap_formats::ram_pkl::{find_crop_offset, make_entry};
use rand::{Rng, SeedableRng};

fn main() {
    let repeats: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(5);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(25);
    let noise = RgbImage::from_fn(1280, 720, |_, _| Rgb(rng.random()));
    // A smooth frame: neighbouring offsets differ little, so wrong offsets are rejected later.
    let smooth = RgbImage::from_fn(1280, 720, |x, y| {
        let v = |a: f32, b: f32| (127.0 + 100.0 * (x as f32 / a).sin() * (y as f32 / b).cos()) as u8;
        Rgb([v(90.0, 70.0), v(60.0, 110.0), v(130.0, 50.0)])
    });
    let flat = RgbImage::from_pixel(1280, 720, Rgb([128, 128, 128]));
    let cases: [(&str, &RgbImage, [u32; 4]); 5] = [
        ("noise, mug-sized object, centre", &noise, [610, 300, 790, 460]),
        ("noise, small object, bottom right", &noise, [1150, 640, 1200, 700]),
        ("smooth, drawer-sized object", &smooth, [300, 250, 700, 500]),
        ("smooth, small object, bottom right", &smooth, [1150, 640, 1200, 700]),
        ("flat grey (every offset is exact: no offset can be told)", &flat, [610, 300, 790, 460]),
    ];
    println!("| frame and object | crop (px) | median ms | max ms | offset found |");
    println!("|---|---|---|---|---|");
    for (name, frame, b) in cases {
        let mask = GrayImage::from_fn(1280, 720, |x, y| {
            Luma([if x >= b[0] && x < b[2] && y >= b[1] && y < b[3] { 255 } else { 0 }])
        });
        let (entry, crop) = make_entry(frame.clone(), &mask, &[[0.0, 0.0]], "bench").unwrap();
        let mut ms: Vec<f64> = Vec::new();
        let mut found = (0, 0);
        for _ in 0..repeats {
            let t = Instant::now();
            found = find_crop_offset(&entry.img, &entry.masked_img).unwrap();
            ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
        ms.sort_by(f64::total_cmp);
        let ok = if std::ptr::eq(frame, &flat) {
            "one of the equal ones"
        } else if found == (crop[0], crop[1]) {
            "right"
        } else {
            "WRONG"
        };
        let (w, h) = entry.masked_img.dimensions();
        println!("| {name} | {w}×{h} | {:.1} | {:.1} | {ok} |", ms[ms.len() / 2], ms[ms.len() - 1]);
    }
}
