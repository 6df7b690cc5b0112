//! An int8 copy of the unit-vector matrix for graph walks: a quarter of the f32 matrix's bytes, so a walk
//! that reads a random row per neighbour moves a quarter of the memory. Walks rank candidates by these
//! approximate similarities; their results are re-scored exactly in f32 before anyone sees them.

use crate::huge::HugeVec;

/// Each row scaled so its largest |component| is 127, rounded, and followed by the f32 that undoes the
/// scaling: one contiguous record per row, so scoring a row touches one run of cache lines, not two.
pub struct QuantMatrix {
    dim: usize,
    /// Bytes per row: `dim` codes, the scale (4 bytes), padding to a multiple of 4.
    stride: usize,
    bytes: HugeVec<u8>,
}

/// A query in the same code.
pub struct QuantQuery {
    codes: Vec<i8>,
    scale: f32,
}

fn quantize(v: &[f32], out: &mut [i8]) -> f32 {
    let max = v.iter().fold(0.0f32, |m, x| m.max(x.abs()));
    if max == 0.0 {
        out.iter_mut().for_each(|c| *c = 0);
        return 0.0;
    }
    let s = 127.0 / max;
    for (c, x) in out.iter_mut().zip(v) {
        *c = (x * s).round().clamp(-127.0, 127.0) as i8;
    }
    1.0 / s
}

impl QuantMatrix {
    /// Codes of every row of `vectors` (row-major, width `dim`).
    pub fn of(vectors: &[f32], dim: usize) -> QuantMatrix {
        let stride = (dim + 4).next_multiple_of(4);
        let rows = vectors.len() / dim.max(1);
        let mut bytes = HugeVec::zeroed(rows * stride);
        let mut codes = vec![0i8; dim];
        for (v, rec) in vectors.chunks_exact(dim.max(1)).zip(bytes.chunks_exact_mut(stride)) {
            let scale = quantize(v, &mut codes);
            rec[..dim].copy_from_slice(bytemuck::cast_slice(&codes));
            rec[dim..dim + 4].copy_from_slice(&scale.to_le_bytes());
        }
        QuantMatrix { dim, stride, bytes }
    }

    fn record(&self, row: u32) -> &[u8] {
        let s = row as usize * self.stride;
        &self.bytes[s..s + self.stride]
    }

    /// A matrix of the records of `rows` (in that order), for sequential scans of a sample.
    pub fn subset(&self, rows: &[u32]) -> QuantMatrix {
        let mut bytes = Vec::with_capacity(rows.len() * self.stride);
        rows.iter().for_each(|&r| bytes.extend_from_slice(self.record(r)));
        QuantMatrix { dim: self.dim, stride: self.stride, bytes: HugeVec::from_slice(&bytes) }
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
        bytemuck::cast_slice(&self.record(row)[..self.dim])
    }

    /// Asks the CPU to start loading row `row` into cache (a walk issues this a few neighbours ahead of
    /// scoring, so the loads of several rows overlap instead of queueing).
    #[inline]
    pub fn prefetch(&self, row: u32) {
        let s = row as usize * self.stride;
        if s + self.stride <= self.bytes.len() {
            prefetch_bytes(&self.bytes[s..s + self.stride]);
        }
    }

    pub fn query(&self, q: &[f32]) -> QuantQuery {
        let mut codes = vec![0i8; self.dim];
        let scale = quantize(q, &mut codes);
        QuantQuery { codes, scale }
    }

    /// Approximate similarity of row `row` and the query.
    #[inline]
    pub fn sim(&self, row: u32, q: &QuantQuery) -> f32 {
        let rec = self.record(row);
        let scale = f32::from_le_bytes(rec[self.dim..self.dim + 4].try_into().expect("4 bytes"));
        dot_i8(bytemuck::cast_slice(&rec[..self.dim]), &q.codes) as f32 * scale * q.scale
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

/// Integer dot product: AVX2 when the CPU has it (checked at run time), else portable.
#[inline]
pub fn dot_i8(a: &[i8], b: &[i8]) -> i32 {
    debug_assert_eq!(a.len(), b.len());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU supports AVX2.
        return unsafe { dot_i8_avx2(a, b) };
    }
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
    lanes.iter().sum::<i32>() + a[i..n].iter().zip(&b[i..n]).map(|(&x, &y)| i32::from(x) * i32::from(y)).sum::<i32>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact::{dot, normalize};

    #[test]
    fn int8_dot_matches_the_scalar_one_and_approximates_f32() {
        let dim = 385; // a tail beyond the 32-wide loop
        let mut vectors: Vec<f32> = (0..20 * dim).map(|i| ((i * 7919) % 2003) as f32 / 2003.0 - 0.5).collect();
        vectors.chunks_exact_mut(dim).for_each(|v| normalize(v, "v").unwrap());
        let m = QuantMatrix::of(&vectors, dim);
        let q = &vectors[3 * dim..4 * dim];
        let qq = m.query(q);
        for r in 0..20u32 {
            let codes = m.codes(r);
            let scalar: i32 = codes.iter().zip(&qq.codes).map(|(&x, &y)| i32::from(x) * i32::from(y)).sum();
            assert_eq!(dot_i8(codes, &qq.codes), scalar);
            let exact = dot(&vectors[r as usize * dim..(r as usize + 1) * dim], q);
            assert!((m.sim(r, &qq) - exact).abs() < 0.01, "row {r}: {} vs {exact}", m.sim(r, &qq));
        }
        assert!(m.bytes() < vectors.len() * 4 / 3);
    }
}
