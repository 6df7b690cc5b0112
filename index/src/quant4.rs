//! A 4-bit copy of the unit-vector matrix for graph walks: half the int8 copy's bytes (384 dimensions are
//! three cache lines, not six). Walks are bound by the cache lines they load, so a walk ranks candidates
//! by these coarser similarities and its results are re-scored in int8 and then f32 (`Index::rescore`).

use crate::huge::HugeVec;
use crate::quant::prefetch_bytes;

/// Step of the 16-level uniform quantiser in standard deviations: the mean-squared-error optimum for a
/// Gaussian (Max, 1960: 0.3352σ, range ±2.68σ).
const STEP_SIGMAS: f32 = 0.3352;

/// Dimensions per 32-byte block: low nibbles hold the first 32, high nibbles the next 32, so one AVX2
/// load and two masks yield two code vectors in dimension order.
const BLOCK_DIMS: usize = 64;

/// Rows quantised per dimension to 16 levels centred on the dimension's mean: code c of dimension d stands
/// for `mean_d + (c − 7.5)·step_d`, `step_d` = [`STEP_SIGMAS`] standard deviations of d over all rows.
pub struct Quant4Matrix {
    /// Bytes per row: `dim` padded to a multiple of [`BLOCK_DIMS`], halved, rounded up to a cache line.
    stride: usize,
    mean: Vec<f32>,
    step: Vec<f32>,
    bytes: HugeVec<u8>,
}

/// A query in the same code: `offset + scale · Σ_d codes_d · row_code_d` approximates the cosine.
pub struct Quant4Query {
    /// The query's weights `q_d · step_d` in 8 bits, padded with zeros to whole blocks.
    codes: Vec<i8>,
    scale: f32,
    offset: f32,
}

impl Quant4Query {
    /// A placeholder for searches that do not walk by 4-bit codes.
    pub fn none() -> Quant4Query {
        Quant4Query { codes: Vec::new(), scale: 0.0, offset: 0.0 }
    }
}

impl Quant4Matrix {
    /// Codes of every row of `vectors` (row-major, width `dim`).
    pub fn of(vectors: &[f32], dim: usize) -> Quant4Matrix {
        let padded = dim.max(1).next_multiple_of(BLOCK_DIMS);
        let stride = (padded / 2).next_multiple_of(64);
        let rows = vectors.len() / dim.max(1);
        let (mut sum, mut sq) = (vec![0.0f64; dim], vec![0.0f64; dim]);
        for v in vectors.chunks_exact(dim.max(1)) {
            for ((s, q), &x) in sum.iter_mut().zip(&mut sq).zip(v) {
                *s += f64::from(x);
                *q += f64::from(x) * f64::from(x);
            }
        }
        let n = rows.max(1) as f64;
        let mean: Vec<f32> = sum.iter().map(|s| (s / n) as f32).collect();
        let step: Vec<f32> = sum
            .iter()
            .zip(&sq)
            .map(|(s, q)| ((q / n - (s / n).powi(2)).max(0.0).sqrt() as f32) * STEP_SIGMAS)
            .collect();
        let mut bytes = HugeVec::zeroed(rows * stride);
        for (v, rec) in vectors.chunks_exact(dim.max(1)).zip(bytes.chunks_exact_mut(stride)) {
            for (d, &x) in v.iter().enumerate() {
                let c = if step[d] > 0.0 { ((x - mean[d]) / step[d] + 8.0).floor().clamp(0.0, 15.0) as u8 } else { 8 };
                let (byte, high) = nibble_of(d);
                rec[byte] |= if high { c << 4 } else { c };
            }
        }
        Quant4Matrix { stride, mean, step, bytes }
    }

    fn record(&self, row: u32) -> &[u8] {
        let s = row as usize * self.stride;
        &self.bytes[s..s + self.stride]
    }

    /// A matrix of the records of `rows` (in that order), scored with the same query codes.
    pub fn subset(&self, rows: &[u32]) -> Quant4Matrix {
        let bytes = HugeVec::gather(&self.bytes, self.stride, rows);
        Quant4Matrix { stride: self.stride, mean: self.mean.clone(), step: self.step.clone(), bytes }
    }

    /// Rows held.
    pub fn len(&self) -> usize {
        self.bytes.len() / self.stride
    }

    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.bytes.len()
    }

    /// Starts loading row `row` into cache (see `QuantMatrix::prefetch`).
    #[inline]
    pub fn prefetch(&self, row: u32) {
        let s = row as usize * self.stride;
        if s + self.stride <= self.bytes.len() {
            prefetch_bytes(&self.bytes[s..s + self.stride]);
        }
    }

    /// The query with each dimension's step folded in, in 8 bits (the 4-bit rows' error is far larger
    /// than the query's rounding).
    pub fn query(&self, q: &[f32]) -> Quant4Query {
        let w: Vec<f32> = q.iter().zip(&self.step).map(|(x, s)| x * s).collect();
        let max = w.iter().fold(0.0f32, |m, x| m.max(x.abs()));
        let scale = if max > 0.0 { max / 127.0 } else { 0.0 };
        let mut codes = vec![0i8; self.stride * 2];
        for (c, x) in codes.iter_mut().zip(&w) {
            *c = if scale > 0.0 { (x / scale).round().clamp(-127.0, 127.0) as i8 } else { 0 };
        }
        let centre: f32 = q.iter().zip(&self.mean).map(|(x, m)| x * m).sum();
        // Codes are offset by 7.5 levels (code 8 is the mean plus half a step).
        let code_sum: i32 = codes.iter().map(|&c| i32::from(c)).sum();
        let offset = centre - 7.5 * scale * code_sum as f32;
        Quant4Query { codes, scale, offset }
    }

    /// Approximate similarity of row `row` and the query.
    #[inline]
    pub fn sim(&self, row: u32, q: &Quant4Query) -> f32 {
        q.offset + q.scale * dot_u4_i8(self.record(row), &q.codes) as f32
    }
}

/// Where dimension d's code lives: (byte of the record, in its high nibble).
fn nibble_of(d: usize) -> (usize, bool) {
    let (block, within) = (d / BLOCK_DIMS, d % BLOCK_DIMS);
    (block * 32 + within % 32, within >= 32)
}

/// Σ_d code_d · w_d over a record of 4-bit codes (unsigned, in nibble order) and weights in dimension
/// order (one per nibble, `2 · record.len()`): AVX2 when the CPU has it, else portable.
#[inline]
pub fn dot_u4_i8(record: &[u8], w: &[i8]) -> i32 {
    debug_assert_eq!(record.len() * 2, w.len());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2.
        return unsafe { dot_u4_i8_avx2(record, w) };
    }
    dot_u4_i8_portable(record, w)
}

fn dot_u4_i8_portable(record: &[u8], w: &[i8]) -> i32 {
    let mut sum = 0i32;
    for (b, block) in record.chunks(32).enumerate() {
        for (j, &byte) in block.iter().enumerate() {
            let d = b * BLOCK_DIMS + j;
            sum += i32::from(byte & 0x0F) * i32::from(w[d]) + i32::from(byte >> 4) * i32::from(w[d + 32]);
        }
    }
    sum
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dot_u4_i8_avx2(record: &[u8], w: &[i8]) -> i32 {
    use std::arch::x86_64::*;
    let blocks = record.len() / 32;
    let (pr, pw) = (record.as_ptr(), w.as_ptr());
    let (mask, ones) = (_mm256_set1_epi8(0x0F), _mm256_set1_epi16(1));
    let mut acc = _mm256_setzero_si256();
    for b in 0..blocks {
        // SAFETY (loads): block b is bytes [32b, 32b + 32) of the record and weights [64b, 64b + 64).
        let (v, w_lo, w_hi) = unsafe {
            (
                _mm256_loadu_si256(pr.add(32 * b).cast::<__m256i>()),
                _mm256_loadu_si256(pw.add(64 * b).cast::<__m256i>()),
                _mm256_loadu_si256(pw.add(64 * b + 32).cast::<__m256i>()),
            )
        };
        let lo = _mm256_and_si256(v, mask);
        let hi = _mm256_and_si256(_mm256_srli_epi16(v, 4), mask);
        // Codes ≤ 15 and |w| ≤ 127: a pair sum is at most 3 810, two of them 7 620 (no i16 saturation).
        let p = _mm256_add_epi16(_mm256_maddubs_epi16(lo, w_lo), _mm256_maddubs_epi16(hi, w_hi));
        acc = _mm256_add_epi32(acc, _mm256_madd_epi16(p, ones));
    }
    let lanes: [i32; 8] = unsafe { std::mem::transmute(acc) };
    lanes.iter().sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact::{dot, normalize};

    fn vectors(n: usize, dim: usize) -> Vec<f32> {
        let mut v: Vec<f32> = (0..n * dim).map(|i| ((i * 7919) % 2003) as f32 / 2003.0 - 0.5).collect();
        v.chunks_exact_mut(dim).for_each(|r| normalize(r, "v").unwrap());
        v
    }

    #[test]
    fn records_are_half_the_int8_ones_and_the_kernels_agree() {
        let dim = 384;
        let v = vectors(40, dim);
        let m = Quant4Matrix::of(&v, dim);
        assert_eq!((m.stride, m.len(), m.bytes() % 64), (192, 40, 0), "three cache lines a row");
        let q = m.query(&v[..dim]);
        for r in 0..40u32 {
            assert_eq!(dot_u4_i8(m.record(r), &q.codes), dot_u4_i8_portable(m.record(r), &q.codes));
        }
        // A dimension count that is not a multiple of the block pads with zero weights.
        let odd = 100;
        let v = vectors(10, odd);
        let m = Quant4Matrix::of(&v, odd);
        assert_eq!(m.stride, 64);
        let q = m.query(&v[odd..2 * odd]);
        assert!(q.codes[odd..].iter().all(|&c| c == 0));
        assert_eq!(dot_u4_i8(m.record(3), &q.codes), dot_u4_i8_portable(m.record(3), &q.codes));
    }

    #[test]
    fn similarities_approximate_the_exact_ones_and_keep_the_top_ranks() {
        use rand::{SeedableRng, rngs::StdRng};
        use rand_distr::{Distribution, Normal};
        // Clustered unit rows (8 centres, noise like the benchmark's): what a walk needs is that a
        // query's exact top 10 stay among its 4-bit top 64 (the rows a walk returns and re-scores).
        let (dim, n) = (384, 4000);
        let mut rng = StdRng::seed_from_u64(7);
        let normal = Normal::new(0.0f32, 1.0).unwrap();
        let centres: Vec<Vec<f32>> = (0..8).map(|_| (0..dim).map(|_| normal.sample(&mut rng)).collect()).collect();
        let mut v = Vec::with_capacity(n * dim);
        for i in 0..n {
            let mut r: Vec<f32> = centres[i % 8].iter().map(|c| c / 19.6 + 0.06 * normal.sample(&mut rng)).collect();
            normalize(&mut r, "r").unwrap();
            v.extend(r);
        }
        let m = Quant4Matrix::of(&v, dim);
        let exact = |r: usize, q: &[f32]| dot(&v[r * dim..(r + 1) * dim], q);
        let (mut sq, mut count) = (0.0f64, 0);
        for qi in (0..n).step_by(97) {
            let q = &v[qi * dim..(qi + 1) * dim];
            let qq = m.query(q);
            let mut by_exact: Vec<usize> = (0..n).collect();
            by_exact.sort_by(|&a, &b| exact(b, q).total_cmp(&exact(a, q)));
            let mut by_4bit = by_exact.clone();
            by_4bit.sort_by(|&a, &b| m.sim(b as u32, &qq).total_cmp(&m.sim(a as u32, &qq)));
            let kept = &by_4bit[..64];
            assert!(by_exact[..10].iter().all(|r| kept.contains(r)), "query {qi}: a top-10 row fell out of the top 64");
            for r in (0..n).step_by(13) {
                sq += f64::from(m.sim(r as u32, &qq) - exact(r, q)).powi(2);
                count += 1;
            }
        }
        let rms = (sq / count as f64).sqrt();
        assert!(rms < 0.01, "4-bit similarities off by {rms} (rms)");
        // A dimension constant over all rows (zero spread) contributes its mean exactly.
        let mut c = vectors(5, 64);
        c.chunks_exact_mut(64).for_each(|r| r[0] = 0.5);
        let m = Quant4Matrix::of(&c, 64);
        let qq = m.query(&c[..64]);
        assert!((m.sim(0, &qq) - dot(&c[..64], &c[..64])).abs() < 0.05);
    }
}
