//! Large read-mostly arrays that graph walks index at random, kept in anonymous memory the kernel is
//! asked to back with transparent huge pages: a walk touches a random row per neighbour, and with 4 KiB
//! pages nearly every such touch also misses the TLB (hundreds of MB of codes and links span ~10^5 pages;
//! with 2 MiB pages a few hundred).

use std::marker::PhantomData;

use bytemuck::Pod;
use memmap2::MmapMut;

/// A fixed-length array of `T` in an anonymous mapping (huge pages advised where the OS has them).
pub struct HugeVec<T: Pod> {
    map: Option<MmapMut>,
    len: usize,
    _t: PhantomData<T>,
}

impl<T: Pod> HugeVec<T> {
    /// `len` zeroed elements.
    pub fn zeroed(len: usize) -> HugeVec<T> {
        let bytes = len * std::mem::size_of::<T>();
        if bytes == 0 {
            return HugeVec { map: None, len: 0, _t: PhantomData };
        }
        // An anonymous mapping fails only when the address space is exhausted, as an allocation would.
        let map = MmapMut::map_anon(bytes).expect("anonymous mapping for an index array");
        #[cfg(target_os = "linux")]
        // Advice only: where THP is off or unsupported the array simply stays on 4 KiB pages.
        let _ = map.advise(memmap2::Advice::HugePage);
        HugeVec { map: Some(map), len, _t: PhantomData }
    }

    /// Records `rows` of `src` (record r is `src[r·stride..(r + 1)·stride]`), in that order, back to back.
    pub fn gather(src: &[T], stride: usize, rows: &[u32]) -> HugeVec<T> {
        let mut v = HugeVec::zeroed(rows.len() * stride);
        for (rec, &r) in v.as_mut_slice().chunks_exact_mut(stride.max(1)).zip(rows) {
            let s = r as usize * stride;
            rec.copy_from_slice(&src[s..s + stride]);
        }
        v
    }

    /// A copy of `items`.
    pub fn from_slice(items: &[T]) -> HugeVec<T> {
        let mut v = HugeVec::zeroed(items.len());
        v.as_mut_slice().copy_from_slice(items);
        v
    }

    pub fn as_slice(&self) -> &[T] {
        match &self.map {
            // Anonymous mappings are page-aligned, so the cast is aligned for any `T`.
            Some(m) => &bytemuck::cast_slice(&m[..])[..self.len],
            None => &[],
        }
    }

    pub fn as_mut_slice(&mut self) -> &mut [T] {
        match &mut self.map {
            Some(m) => &mut bytemuck::cast_slice_mut(&mut m[..])[..self.len],
            None => &mut [],
        }
    }
}

impl<T: Pod> std::ops::Deref for HugeVec<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        self.as_slice()
    }
}

impl<T: Pod> std::ops::DerefMut for HugeVec<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        self.as_mut_slice()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_a_copy_and_empty_is_fine() {
        let v = HugeVec::from_slice(&[3u32, 1, 4, 1, 5]);
        assert_eq!(&v[..], &[3, 1, 4, 1, 5]);
        let e: HugeVec<u64> = HugeVec::from_slice(&[]);
        assert!(e.is_empty());
        let mut z: HugeVec<i8> = HugeVec::zeroed(3 << 20);
        assert!(z.iter().all(|&b| b == 0));
        z[(3 << 20) - 1] = 7;
        assert_eq!(z[(3 << 20) - 1], 7);
    }
}
