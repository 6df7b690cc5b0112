//! The mutations: what a damaged or hostile file looks like at the byte level. Bit flips and interesting
//! values break fields; lengths overwritten with huge or negative values test every size read from a file;
//! truncation, deletion, duplication and splices between seeds break framing; numbers inside text formats
//! (JSON, TOML) are swapped for extreme ones.

use rand::Rng;
use rand::seq::IndexedRandom;

/// Values that break assumptions about sizes and counts, as they would appear in little- or big-endian fields.
const INTERESTING_U64: &[u64] = &[
    0,
    1,
    0x7f,
    0x80,
    0xff,
    0x7fff,
    0xffff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    0x1_0000_0000,
    0x7fff_ffff_ffff_ffff,
    u64::MAX,
];

/// Numbers spliced into text formats in place of one that was there.
const INTERESTING_TEXT: &[&str] =
    &["0", "-1", "1e308", "-1e308", "4294967296", "18446744073709551616", "NaN", "1.5", "99999999999", "\"x\"", "null"];

/// One to four stacked mutations of `data`; `others` are the target's other seeds, for splices.
pub fn mutate(rng: &mut impl Rng, data: &[u8], others: &[Vec<u8>]) -> Vec<u8> {
    let mut out = data.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        mutate_once(rng, &mut out, others);
    }
    out
}

fn mutate_once(rng: &mut impl Rng, out: &mut Vec<u8>, others: &[Vec<u8>]) {
    if out.is_empty() {
        out.extend((0..rng.random_range(1..16)).map(|_| rng.random::<u8>()));
        return;
    }
    let len = out.len();
    match rng.random_range(0..10) {
        0 => {
            let i = rng.random_range(0..len);
            out[i] ^= 1 << rng.random_range(0..8);
        }
        1 => {
            let i = rng.random_range(0..len);
            out[i] = *[0u8, 1, 0x7f, 0x80, 0xff].choose(rng).unwrap();
        }
        2 => {
            // A 2-, 4- or 8-byte field overwritten with an interesting value, either byte order.
            let width = *[2usize, 4, 8].choose(rng).unwrap();
            if len >= width {
                let i = rng.random_range(0..=len - width);
                let v = *INTERESTING_U64.choose(rng).unwrap();
                let bytes = if rng.random() { v.to_le_bytes() } else { v.to_be_bytes() };
                let src = if rng.random() { &bytes[..width] } else { &bytes[8 - width..] };
                out[i..i + width].copy_from_slice(src);
            }
        }
        3 => out.truncate(rng.random_range(0..len)),
        4 => {
            let a = rng.random_range(0..len);
            let b = (a + rng.random_range(1..=64.min(len - a))).min(len);
            out.drain(a..b);
        }
        5 => {
            let a = rng.random_range(0..len);
            let b = (a + rng.random_range(1..=256.min(len - a))).min(len);
            let chunk = out[a..b].to_vec();
            let at = rng.random_range(0..=out.len());
            out.splice(at..at, chunk);
        }
        6 => {
            let at = rng.random_range(0..=len);
            let junk: Vec<u8> = (0..rng.random_range(1..32)).map(|_| rng.random()).collect();
            out.splice(at..at, junk);
        }
        7 => {
            if let Some(other) = others.choose(rng).filter(|o| !o.is_empty()) {
                let cut = rng.random_range(0..len);
                let from = rng.random_range(0..other.len());
                out.truncate(cut);
                out.extend_from_slice(&other[from..]);
            }
        }
        _ => replace_number(rng, out),
    }
}

/// Replaces one run of ASCII digits (with its sign and fraction) by an interesting text number.
fn replace_number(rng: &mut impl Rng, out: &mut Vec<u8>) {
    let starts: Vec<usize> =
        (0..out.len()).filter(|&i| out[i].is_ascii_digit() && (i == 0 || !out[i - 1].is_ascii_digit())).collect();
    let Some(&start) = starts.choose(rng) else {
        let i = rng.random_range(0..out.len());
        out[i] = rng.random();
        return;
    };
    let start = if start > 0 && out[start - 1] == b'-' { start - 1 } else { start };
    let mut end = start + 1;
    while end < out.len() && (out[end].is_ascii_digit() || matches!(out[end], b'.' | b'e' | b'E' | b'+' | b'-')) {
        end += 1;
    }
    let with = INTERESTING_TEXT.choose(rng).unwrap().as_bytes().to_vec();
    out.splice(start..end, with);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn mutations_change_the_input_and_are_seeded() {
        let seed = b"{\"fps\": 15, \"events\": [1.0, 2.5]}".to_vec();
        let run = |s: u64| {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(s);
            (0..50).map(|_| mutate(&mut rng, &seed, &[])).collect::<Vec<_>>()
        };
        let a = run(7);
        assert_eq!(a, run(7), "same seed, same inputs");
        assert_ne!(a, run(8));
        assert!(a.iter().filter(|m| **m != seed).count() >= 45, "almost every mutation changes the input");
    }

    #[test]
    fn numbers_in_text_are_replaced() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut v = b"{\"n\": 15}".to_vec();
        replace_number(&mut rng, &mut v);
        let s = String::from_utf8(v).unwrap();
        assert!(!s.contains("15") && s.starts_with("{\"n\": ") && s.ends_with('}'), "{s}");
    }
}
