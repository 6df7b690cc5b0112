//! A flat copy of an hnsw_rs graph's links, searched over the index's own unit-vector matrix.
//!
//! hnsw_rs builds, grows and persists the graphs; its search is not used: it keeps its visited set in a
//! `HashMap`, allocates an `Arc` per candidate, takes a single greedy hop per upper layer, and with a
//! filter never stops early (it walks until the candidates run out). Here the links are compact arrays
//! (layer 0 as CSR), the visited set an epoch-stamped array, distances the AVX2 dot product.

use std::cell::RefCell;
use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use crate::exact::{Scored, dot};
use crate::graph::Graph;

/// The links of one graph; nodes are numbered 0.. in ascending row order.
pub struct Links {
    /// Node → row of the index matrix.
    rows: Vec<u32>,
    /// Layer 0 neighbours of node i: `nbrs0[offsets0[i]..offsets0[i + 1]]`.
    offsets0: Vec<u32>,
    nbrs0: Vec<u32>,
    /// Layers 1..: node → neighbours (few nodes, so maps).
    upper: Vec<HashMap<u32, Vec<u32>>>,
    entry: u32,
}

/// A candidate: similarity, node (ordered by similarity, then node, so heaps are deterministic).
#[derive(Clone, Copy, PartialEq)]
struct Cand(f32, u32);

impl Eq for Cand {}

impl Ord for Cand {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0).then_with(|| o.1.cmp(&self.1))
    }
}

impl PartialOrd for Cand {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

thread_local! {
    /// Per-thread visited stamps and the current stamp (one bump per search instead of clearing).
    static VISITED: RefCell<(Vec<u32>, u32)> = const { RefCell::new((Vec::new(), 0)) };
}

impl Links {
    /// Copies the links of `graph` (whose data ids are rows of the index matrix).
    pub fn of(graph: &Graph) -> Links {
        let points: Vec<_> = graph.get_point_indexation().into_iter().collect();
        let mut rows: Vec<u32> = points.iter().map(|p| p.get_origin_id() as u32).collect();
        rows.sort_unstable();
        let node = |row: usize| rows.binary_search(&(row as u32)).expect("a linked row is a point") as u32;
        let mut lists0: Vec<Vec<u32>> = vec![Vec::new(); rows.len()];
        let mut upper: Vec<HashMap<u32, Vec<u32>>> = Vec::new();
        // The entry point: a point of the top level (the lowest node among them, to be deterministic).
        let mut best: Option<(usize, Reverse<u32>)> = None;
        for p in &points {
            let me = node(p.get_origin_id());
            let layers = p.get_neighborhood_id();
            // hnsw_rs stores a point in the layer of its level (its highest layer).
            let level = p.get_point_id().0 as usize;
            best = best.max(Some((level, Reverse(me))));
            for (l, nbrs) in layers.iter().enumerate() {
                let ids: Vec<u32> = nbrs.iter().map(|n| node(n.get_origin_id())).collect();
                if l == 0 {
                    lists0[me as usize] = ids;
                } else if l <= level {
                    if upper.len() < l {
                        upper.resize_with(l, HashMap::new);
                    }
                    upper[l - 1].insert(me, ids);
                }
            }
        }
        let mut offsets0 = Vec::with_capacity(rows.len() + 1);
        offsets0.push(0u32);
        let mut nbrs0 = Vec::new();
        for l in lists0 {
            nbrs0.extend(l);
            offsets0.push(nbrs0.len() as u32);
        }
        let (top, Reverse(entry)) = best.unwrap_or((0, Reverse(0)));
        upper.truncate(top);
        Links { rows, offsets0, nbrs0, upper, entry }
    }

    /// Links of no graph.
    pub fn empty() -> Links {
        Links { rows: Vec::new(), offsets0: vec![0], nbrs0: Vec::new(), upper: Vec::new(), entry: 0 }
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The `ef` best rows found for the unit `q` (best first, exact similarities), by the HNSW walk: a beam
    /// of width `UPPER_EF` down through the upper layers (not hnsw_rs's single greedy hop: on well separated
    /// clusters one path often ends in the wrong cluster), its results seeding a beam of width `ef` on layer 0.
    pub fn search(&self, vectors: &[f32], dim: usize, q: &[f32], ef: usize) -> Vec<Scored> {
        self.search_by(|r| dot(&vectors[r as usize * dim..(r as usize + 1) * dim], q), ef, UPPER_EF)
    }

    /// [`Links::search`] ranking by `score(row)` (e.g. int8 similarities; the caller re-scores).
    /// `upper_ef` is the beam width on the upper layers.
    pub fn search_by(&self, score: impl Fn(u32) -> f32, ef: usize, upper_ef: usize) -> Vec<Scored> {
        if self.rows.is_empty() {
            return Vec::new();
        }
        let sim = |node: u32| score(self.rows[node as usize]);
        VISITED.with_borrow_mut(|(stamps, epoch)| {
            if stamps.len() < self.rows.len() {
                stamps.resize(self.rows.len(), 0);
            }
            let mut next_epoch = || {
                *epoch = epoch.wrapping_add(1);
                if *epoch == 0 {
                    stamps.iter_mut().for_each(|s| *s = 0);
                    *epoch = 1;
                }
                *epoch
            };
            let mut seeds = vec![Cand(sim(self.entry), self.entry)];
            let mut epochs: Vec<u32> = (0..=self.upper.len()).map(|_| next_epoch()).collect();
            for layer in self.upper.iter().rev() {
                let e = epochs.pop().expect("one epoch per layer");
                seeds =
                    beam(&seeds, upper_ef.max(1), |n| layer.get(&n).map_or(&[][..], Vec::as_slice), stamps, e, &sim);
            }
            let e = epochs.pop().expect("one epoch per layer");
            let nbrs0 =
                |n: u32| &self.nbrs0[self.offsets0[n as usize] as usize..self.offsets0[n as usize + 1] as usize];
            beam(&seeds, ef.max(1), nbrs0, stamps, e, &sim)
                .into_iter()
                .map(|c| Scored { row: self.rows[c.1 as usize], sim: c.0 })
                .collect()
        })
    }
}

/// Beam width on the global graph's upper layers.
/// 64, not 16: at 1M rows a 16-wide descent ends in the wrong cluster often enough to hold unfiltered
/// recall@10 at 0.969 (64: 0.984, and 0.995 with `refine_tasks` 2; docs/BENCHMARKS.md, Index).
pub const UPPER_EF: usize = 64;

/// The best `ef` nodes (best first) of a best-first walk from `seeds` over `nbrs`; `stamps[n] == epoch`
/// marks visited nodes.
fn beam<'a>(
    seeds: &[Cand],
    ef: usize,
    nbrs: impl Fn(u32) -> &'a [u32],
    stamps: &mut [u32],
    epoch: u32,
    sim: &impl Fn(u32) -> f32,
) -> Vec<Cand> {
    for s in seeds {
        stamps[s.1 as usize] = epoch;
    }
    let mut candidates: BinaryHeap<Cand> = seeds.iter().copied().collect();
    let mut results: BinaryHeap<Reverse<Cand>> = seeds.iter().copied().map(Reverse).collect();
    while results.len() > ef {
        results.pop();
    }
    while let Some(c) = candidates.pop() {
        if results.len() >= ef && c < results.peek().expect("non-empty").0 {
            break;
        }
        for &nb in nbrs(c.1) {
            let stamp = &mut stamps[nb as usize];
            if *stamp == epoch {
                continue;
            }
            *stamp = epoch;
            let s = Cand(sim(nb), nb);
            if results.len() < ef || s > results.peek().expect("non-empty").0 {
                candidates.push(s);
                results.push(Reverse(s));
                if results.len() > ef {
                    results.pop();
                }
            }
        }
    }
    let mut out: Vec<Cand> = results.into_iter().map(|Reverse(c)| c).collect();
    out.sort_unstable_by(|a, b| b.cmp(a));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact::{normalize, scan_rows};
    use crate::graph::{self, GraphParams};

    #[test]
    fn finds_what_the_exact_scan_finds_on_a_subset_graph() {
        let dim = 16;
        let mut vectors: Vec<f32> = (0..600 * dim).map(|i| ((i * 7919) % 1009) as f32 / 1009.0 - 0.5).collect();
        vectors.chunks_exact_mut(dim).for_each(|v| normalize(v, "v").unwrap());
        // A graph over the odd rows only: nodes map back to those rows.
        let rows: Vec<u32> = (0..600).filter(|r| r % 2 == 1).collect();
        let g = graph::build(&vectors, dim, &rows, GraphParams::default());
        let links = Links::of(&g);
        assert_eq!(links.len(), 300);
        let (mut hit, mut want) = (0, 0);
        for r in (0..600).step_by(37) {
            let q = &vectors[r * dim..(r + 1) * dim];
            let truth = scan_rows(&vectors, dim, [rows.as_slice()], q, 5);
            let got = links.search(&vectors, dim, q, 64);
            assert!(got.len() >= 5 && got.iter().all(|s| s.row % 2 == 1));
            assert!(got.windows(2).all(|w| w[0].sim >= w[1].sim));
            want += truth.len();
            hit += got[..5].iter().filter(|s| truth.iter().any(|t| t.row == s.row)).count();
        }
        assert!(hit as f64 / want as f64 >= 0.95, "recall {hit}/{want}");
    }
}
