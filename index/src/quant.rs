//! An int8 copy of the unit-vector matrix for graph walks: a quarter of the f32 matrix's bytes, so a walk
//! that reads a random row per neighbour moves a quarter of the memory. Walks rank candidates by these
//! approximate similarities; their results are re-scored exactly in f32 before anyone sees them.

use crate::huge::HugeVec;

/// Rows quantised per dimension: component d of every row is scaled by `127 / max |x_d|` (its largest
/// magnitude over all rows) and rounded. The scale then belongs to the dimension, not the row, and folds
/// into the query (see [`QuantMatrix::query`]), so a row's record is its codes alone: 384 codes are six
/// cache lines on a 64-byte boundary, where codes plus a per-row scale spanned seven or eight (walks are
/// bound by the cache lines they load: docs/BENCHMARKS.md, Index).
pub struct QuantMatrix {
    dim: usize,
    /// Bytes per row: `dim` codes padded to a multiple of 64 (records start on cache-line boundaries).
    stride: usize,
    /// Per dimension, the value of one code step (`max |x_d| / 127`; 0 for a dimension that is 0 in every row).
    step: Vec<f32>,
    bytes: HugeVec<u8>,
}

/// A query in the same code: `codes · row codes · scale` approximates the cosine similarity.
/// Folding the steps in multiplies a dimension's query weight by its range, so where a few dimensions are
/// large in every row (real embeddings have some) 8-bit codes would round the other weights to zero: such
/// a query gets 16-bit codes. Others keep 8-bit ones, whose dot product is cheaper (1M rows, unfiltered:
/// p50 5–8% lower, docs/BENCHMARKS.md, Index).
pub struct QuantQuery {
    codes: QueryCodes,
    scale: f32,
}

enum QueryCodes {
    I8(Vec<i8>),
    I16(Vec<i16>),
}

/// Largest estimated error (standard deviation, in cosine) of similarities from 8-bit query codes.
const QUERY_I8_MAX_ERROR: f32 = 1e-3;

/// `v` scaled so its largest |component| is `top` and rounded; returns the value of one step.
fn quantize_query(v: &[f32], top: f32) -> (Vec<i16>, f32) {
    let max = v.iter().fold(0.0f32, |m, x| m.max(x.abs()));
    if max == 0.0 {
        return (vec![0; v.len()], 0.0);
    }
    let s = top / max;
    (v.iter().map(|x| (x * s).round().clamp(-top, top) as i16).collect(), 1.0 / s)
}

impl QuantMatrix {
    /// Codes of every row of `vectors` (row-major, width `dim`).
    pub fn of(vectors: &[f32], dim: usize) -> QuantMatrix {
        let stride = dim.next_multiple_of(64).max(64);
        let rows = vectors.len() / dim.max(1);
        let mut max = vec![0.0f32; dim];
        for v in vectors.chunks_exact(dim.max(1)) {
            max.iter_mut().zip(v).for_each(|(m, x)| *m = m.max(x.abs()));
        }
        let step: Vec<f32> = max.iter().map(|&m| m / 127.0).collect();
        let inv: Vec<f32> = step.iter().map(|&s| if s > 0.0 { 1.0 / s } else { 0.0 }).collect();
        let mut bytes = HugeVec::zeroed(rows * stride);
        for (v, rec) in vectors.chunks_exact(dim.max(1)).zip(bytes.chunks_exact_mut(stride)) {
            for ((c, x), i) in rec.iter_mut().zip(v).zip(&inv) {
                *c = ((x * i).round().clamp(-127.0, 127.0) as i8) as u8;
            }
        }
        QuantMatrix { dim, stride, step, bytes }
    }

    fn codes_of(&self, row: u32) -> &[i8] {
        let s = row as usize * self.stride;
        bytemuck::cast_slice(&self.bytes[s..s + self.dim])
    }

    /// A matrix of the records of `rows` (in that order), for sequential scans of a sample.
    pub fn subset(&self, rows: &[u32]) -> QuantMatrix {
        let bytes = HugeVec::gather(&self.bytes, self.stride, rows);
        QuantMatrix { dim: self.dim, stride: self.stride, step: self.step.clone(), bytes }
    }

    /// Rows held.
    pub fn len(&self) -> usize {
        self.bytes.len() / self.stride
    }

    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    #[cfg(test)]
    fn codes(&self, row: u32) -> &[i8] {
        self.codes_of(row)
    }

    /// Asks the CPU to start loading row `row` into cache (a walk issues this a few neighbours ahead of
    /// scoring, so the loads of several rows overlap instead of queueing).
    #[inline]
    pub fn prefetch(&self, row: u32) {
        let s = row as usize * self.stride;
        if s + self.dim <= self.bytes.len() {
            prefetch_bytes(&self.bytes[s..s + self.dim]);
        }
    }

    /// The query with each dimension's step folded in (`q_d · step_d`), quantised on its own scale: in 8
    /// bits where that is accurate enough, else as finely as 16 bits allow while a dot product with 8-bit
    /// row codes cannot overflow an i32.
    pub fn query(&self, q: &[f32]) -> QuantQuery {
        let folded: Vec<f32> = q.iter().zip(&self.step).map(|(x, s)| x * s).collect();
        let (codes8, scale8) = quantize_query(&folded, 127.0);
        // The error a row sees is Σ c_d·(w_d − ŵ_d) over its codes c_d, whose spread is about 127/3 (a
        // dimension's largest code is 127): its standard deviation is about 42·‖w − ŵ‖.
        let residual: f32 = folded.iter().zip(&codes8).map(|(w, &c)| (w - f32::from(c) * scale8).powi(2)).sum();
        if 42.0 * residual.sqrt() <= QUERY_I8_MAX_ERROR {
            let codes = QueryCodes::I8(codes8.iter().map(|&c| c as i8).collect());
            return QuantQuery { codes, scale: scale8 };
        }
        let top = (i32::MAX as f32 / (127.0 * self.dim.max(1) as f32)).min(32_767.0).floor();
        let (codes, scale) = quantize_query(&folded, top);
        QuantQuery { codes: QueryCodes::I16(codes), scale }
    }

    /// Approximate similarity of row `row` and the query.
    #[inline]
    pub fn sim(&self, row: u32, q: &QuantQuery) -> f32 {
        let dot = match &q.codes {
            QueryCodes::I8(c) => dot_i8(self.codes_of(row), c),
            QueryCodes::I16(c) => dot_i8_i16(self.codes_of(row), c),
        };
        dot as f32 * q.scale
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.bytes.len()
    }
}

/// Prefetches every cache line of `bytes` (a no-op off x86-64).
#[inline]
pub fn prefetch_bytes(bytes: &[u8]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        const LINE: usize = 64;
        let (start, end) = (bytes.as_ptr() as usize, bytes.as_ptr() as usize + bytes.len());
        let mut line = start & !(LINE - 1);
        while line < end {
            // SAFETY: prefetch is a hint; it never faults, and `line` lies within or just before `bytes`'s
            // first cache line.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(line as *const i8) };
            line += LINE;
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = bytes;
}

/// Integer dot product of 8-bit codes: AVX2 when the CPU has it (checked at run time), else portable.
#[inline]
pub fn dot_i8(a: &[i8], b: &[i8]) -> i32 {
    debug_assert_eq!(a.len(), b.len());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2.
        return unsafe { dot_i8_avx2(a, b) };
    }
    dot_i8_portable(a, b)
}

fn dot_i8_portable(a: &[i8], b: &[i8]) -> i32 {
    a.iter().zip(b).map(|(&x, &y)| i32::from(x) * i32::from(y)).sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dot_i8_avx2(a: &[i8], b: &[i8]) -> i32 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let ones = _mm256_set1_epi16(1);
    let mut acc = _mm256_setzero_si256();
    let mut i = 0;
    // SAFETY (loads): i + 32 <= n, within both slices.
    while i + 32 <= n {
        let (x, y) = unsafe {
            (_mm256_loadu_si256(pa.add(i).cast::<__m256i>()), _mm256_loadu_si256(pb.add(i).cast::<__m256i>()))
        };
        // maddubs multiplies unsigned by signed bytes: |x| times y with x's sign moved onto y. Codes lie in
        // [-127, 127], so a pair sum is at most 2·127² < 2^15 (no saturation).
        let prod = _mm256_maddubs_epi16(_mm256_sign_epi8(x, x), _mm256_sign_epi8(y, x));
        acc = _mm256_add_epi32(acc, _mm256_madd_epi16(prod, ones));
        i += 32;
    }
    let lanes: [i32; 8] = unsafe { std::mem::transmute(acc) };
    lanes.iter().sum::<i32>() + dot_i8_portable(&a[i..n], &b[i..n])
}

/// Integer dot product of 8-bit and 16-bit codes: AVX2 when the CPU has it (checked at run time), else
/// portable. The caller keeps the sum within an i32 (see [`QuantMatrix::query`]).
#[inline]
pub fn dot_i8_i16(a: &[i8], b: &[i16]) -> i32 {
    debug_assert_eq!(a.len(), b.len());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2.
        return unsafe { dot_i8_i16_avx2(a, b) };
    }
    dot_i8_i16_portable(a, b)
}

fn dot_i8_i16_portable(a: &[i8], b: &[i16]) -> i32 {
    a.iter().zip(b).map(|(&x, &y)| i32::from(x) * i32::from(y)).sum()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dot_i8_i16_avx2(a: &[i8], b: &[i16]) -> i32 {
    use std::arch::x86_64::*;
    let n = a.len().min(b.len());
    let (pa, pb) = (a.as_ptr(), b.as_ptr());
    let mut acc = [_mm256_setzero_si256(); 2];
    let mut i = 0;
    // SAFETY (loads): i + 32 <= n, within both slices (16 bytes of `a`, 16 i16 of `b` per half).
    while i + 32 <= n {
        for (j, acc) in acc.iter_mut().enumerate() {
            let (x, y) = unsafe {
                (
                    _mm256_cvtepi8_epi16(_mm_loadu_si128(pa.add(i + 16 * j).cast::<__m128i>())),
                    _mm256_loadu_si256(pb.add(i + 16 * j).cast::<__m256i>()),
                )
            };
            // Products of 16-bit pairs summed into 32-bit lanes.
            *acc = _mm256_add_epi32(*acc, _mm256_madd_epi16(x, y));
        }
        i += 32;
    }
    let lanes: [i32; 8] = unsafe { std::mem::transmute(_mm256_add_epi32(acc[0], acc[1])) };
    lanes.iter().sum::<i32>() + dot_i8_i16_portable(&a[i..n], &b[i..n])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact::{dot, normalize};

    #[test]
    fn records_are_cache_line_aligned_and_scales_belong_to_dimensions() {
        let dim = 384;
        // Dimension 0 is 0 in every row; dimension 1 carries a large component in every row.
        let mut vectors: Vec<f32> = (0..50 * dim).map(|i| ((i * 7919) % 2003) as f32 / 2003.0 - 0.5).collect();
        for v in vectors.chunks_exact_mut(dim) {
            v[0] = 0.0;
            v[1] = 20.0;
            normalize(v, "v").unwrap();
        }
        let m = QuantMatrix::of(&vectors, dim);
        assert_eq!(m.stride, 384, "six cache lines, no per-row scale");
        assert_eq!(m.bytes() % 64, 0);
        assert_eq!(m.codes(7).as_ptr() as usize % 64, 0, "records start on a cache line");
        assert!((0..50).all(|r| m.codes(r)[0] == 0), "an all-zero dimension has zero codes");
        assert_eq!(m.step[0], 0.0);
        let sub = m.subset(&[9, 2]);
        assert_eq!((sub.len(), sub.codes(0), sub.codes(1)), (2, m.codes(9), m.codes(2)));
        let q = &vectors[5 * dim..6 * dim];
        let (qq, sq) = (m.query(q), sub.query(q));
        assert!(matches!(qq.codes, QueryCodes::I16(_)), "8 bits would drop the small dimensions");
        for r in 0..50u32 {
            let exact = dot(&vectors[r as usize * dim..(r as usize + 1) * dim], q);
            assert!((m.sim(r, &qq) - exact).abs() < 0.01, "row {r}: {} vs {exact}", m.sim(r, &qq));
        }
        assert_eq!(sub.sim(0, &sq), m.sim(9, &qq), "a subset scores with the same steps");
    }

    #[test]
    fn int8_dot_matches_the_scalar_one_and_approximates_f32() {
        // The largest codes at a wide dimension do not overflow.
        let wide = 4096;
        let m = QuantMatrix::of(&vec![1.0 / (wide as f32).sqrt(); 2 * wide], wide);
        let qq = m.query(&vec![1.0 / (wide as f32).sqrt(); wide]);
        assert!((m.sim(1, &qq) - 1.0).abs() < 1e-3, "{}", m.sim(1, &qq));
        let dim = 385; // a tail beyond the 32-wide loop
        let mut vectors: Vec<f32> = (0..20 * dim).map(|i| ((i * 7919) % 2003) as f32 / 2003.0 - 0.5).collect();
        vectors.chunks_exact_mut(dim).for_each(|v| normalize(v, "v").unwrap());
        let m = QuantMatrix::of(&vectors, dim);
        let q = &vectors[3 * dim..4 * dim];
        let qq = m.query(q);
        assert!(matches!(qq.codes, QueryCodes::I8(_)), "evenly spread components: 8 bits suffice");
        let q16: Vec<i16> = (0..dim).map(|i| (i as i16 * 37) % 2001 - 1000).collect();
        let q8: Vec<i8> = q16.iter().map(|&c| (c / 8) as i8).collect();
        for r in 0..20u32 {
            let codes = m.codes(r);
            assert_eq!(dot_i8(codes, &q8), dot_i8_portable(codes, &q8));
            assert_eq!(dot_i8_i16(codes, &q16), dot_i8_i16_portable(codes, &q16));
            let exact = dot(&vectors[r as usize * dim..(r as usize + 1) * dim], q);
            assert!((m.sim(r, &qq) - exact).abs() < 0.01, "row {r}: {} vs {exact}", m.sim(r, &qq));
        }
        assert!(m.bytes() < vectors.len() * 4 / 3);
        assert_eq!(dot_i8(&[-127; 3], &[127; 3]), -3 * 127 * 127);
    }
}
