//! A flat copy of an hnsw_rs graph's links, searched over the index's own unit-vector matrix.
//!
//! hnsw_rs builds, grows and persists the graphs; its search is not used: it keeps its visited set in a
//! `HashMap`, allocates an `Arc` per candidate, takes a single greedy hop per upper layer, and with a
//! filter never stops early (it walks until the candidates run out). Here the links are compact arrays
//! (layer 0 as CSR), the visited set an epoch-stamped array, distances the AVX2 dot product.

use std::cell::RefCell;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::exact::{Scored, dot};
use crate::graph::Graph;
use crate::huge::HugeVec;
use crate::quant::{QuantMatrix, QuantQuery, prefetch_bytes};
use crate::quant4::{Quant4Matrix, Quant4Query};

/// The links of one graph; nodes are numbered 0.. in ascending row order.
pub struct Links {
    /// Node → row of the index matrix.
    rows: Vec<u32>,
    /// Whether node i is row i (a graph over every row): walks then skip the `rows` lookup.
    identity: bool,
    /// Layer 0 neighbours of node i: `nbrs0[i * width0..(i + 1) * width0]`, padded with `NONE`. A fixed
    /// stride lets a walk compute (and prefetch) a list's address without first reading an offset.
    width0: usize,
    nbrs0: HugeVec<u32>,
    /// Layers 1..: the few nodes of each, with their neighbours.
    upper: Vec<UpperLayer>,
    entry: u32,
    /// An evenly spaced sample of the nodes with their rows' int8 records back to back (see
    /// [`Links::entry_nodes`]).
    table: Option<Table>,
    /// 4-bit records in node order (graphs over a subset of the rows), see [`Links::attach_codes4`].
    codes4: Option<Quant4Matrix>,
}

/// Rows in a graph's entry table: a power of two, at most `ENTRY_TABLE_MAX` and at most the graph's rows.
/// Walks scan a prefix of it (sized by the planner), and every prefix is spread evenly over the rows.
pub const ENTRY_TABLE_MAX: usize = 4096;

/// A graph's entry table: nodes and their rows' int8 and 4-bit records, in table order.
struct Table {
    nodes: Vec<u32>,
    codes: QuantMatrix,
    codes4: Quant4Matrix,
}

/// The query codes an entry table is scanned with: int8, or 4-bit ones for walks that rank by 4 bits
/// (half the bytes of a scan that is a tenth of an unfiltered search; its best rows only seed the walk).
#[derive(Clone, Copy)]
pub enum TableQuery<'a> {
    Int8(&'a QuantQuery),
    Bits4(&'a Quant4Query),
}

/// One upper layer as sorted nodes and their neighbour lists back to back (a binary search over a few
/// thousand nodes stays in cache; a hash map per lookup hashed and chased a pointer per node).
struct UpperLayer {
    nodes: Vec<u32>,
    offsets: Vec<u32>,
    nbrs: Vec<u32>,
}

impl UpperLayer {
    fn of(mut lists: Vec<(u32, Vec<u32>)>) -> UpperLayer {
        lists.sort_unstable_by_key(|(n, _)| *n);
        let mut layer = UpperLayer { nodes: Vec::new(), offsets: vec![0], nbrs: Vec::new() };
        for (n, ids) in lists {
            layer.nodes.push(n);
            layer.nbrs.extend(ids);
            layer.offsets.push(layer.nbrs.len() as u32);
        }
        layer
    }

    fn neighbours(&self, node: u32) -> &[u32] {
        match self.nodes.binary_search(&node) {
            Ok(i) => &self.nbrs[self.offsets[i] as usize..self.offsets[i + 1] as usize],
            Err(_) => &[],
        }
    }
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
    /// Per-thread visited set, reused by every walk on that thread.
    static VISITED: RefCell<Visited> = RefCell::new(Visited::default());
}

impl Links {
    /// Copies the links of `graph` (whose data ids are rows of the index matrix).
    pub fn of(graph: &Graph) -> Links {
        let points: Vec<_> = graph.get_point_indexation().into_iter().collect();
        let mut rows: Vec<u32> = points.iter().map(|p| p.get_origin_id() as u32).collect();
        rows.sort_unstable();
        let node = |row: usize| rows.binary_search(&(row as u32)).expect("a linked row is a point") as u32;
        let mut lists0: Vec<Vec<u32>> = vec![Vec::new(); rows.len()];
        let mut upper: Vec<Vec<(u32, Vec<u32>)>> = Vec::new();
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
                        upper.resize_with(l, Vec::new);
                    }
                    upper[l - 1].push((me, ids));
                }
            }
        }
        let width0 = lists0.iter().map(Vec::len).max().unwrap_or(0).max(1);
        let mut nbrs0 = HugeVec::zeroed(rows.len() * width0);
        nbrs0.fill(NONE);
        for (i, l) in lists0.iter().enumerate() {
            nbrs0[i * width0..i * width0 + l.len()].copy_from_slice(l);
        }
        let identity = rows.iter().enumerate().all(|(i, &r)| i as u32 == r);
        let (top, Reverse(entry)) = best.unwrap_or((0, Reverse(0)));
        upper.truncate(top);
        let upper = upper.into_iter().map(UpperLayer::of).collect();
        Links { rows, identity, width0, nbrs0, upper, entry, table: None, codes4: None }
    }

    /// Copies the int8 and 4-bit records of a sample of this graph's rows from `quant` and `quant4` (the
    /// index's codes), for
    /// [`Links::entry_rows`]. The sample is evenly spaced in row order, and ordered by the bit-reversal of its
    /// position so that any prefix is evenly spaced too.
    pub fn attach_table(&mut self, quant: &QuantMatrix, quant4: &Quant4Matrix) {
        let n = self.rows.len();
        if n == 0 {
            self.table = None;
            return;
        }
        let size = ENTRY_TABLE_MAX.min(n);
        let size = if size.is_power_of_two() { size } else { size.next_power_of_two() / 2 };
        let bits = size.trailing_zeros();
        let nodes: Vec<u32> = (0..size)
            .map(|p| {
                let i = if bits == 0 { 0 } else { (p as u32).reverse_bits() >> (32 - bits) } as usize;
                (i * n / size) as u32
            })
            .collect();
        let rows: Vec<u32> = nodes.iter().map(|&i| self.rows[i as usize]).collect();
        let (codes, codes4) = (quant.subset(&rows), quant4.subset(&rows));
        self.table = Some(Table { nodes, codes, codes4 });
    }

    /// Copies the 4-bit records of this graph's rows from `quant4` (the index's codes) in node order, for a
    /// graph over a subset of the rows: a walk then reads a node's record directly, where mapping the node
    /// to its row first was a cache miss of its own on every neighbour (the profile's hottest load).
    pub fn attach_codes4(&mut self, quant4: &Quant4Matrix) {
        self.codes4 = (!self.identity && !self.rows.is_empty()).then(|| quant4.subset(&self.rows));
    }

    /// The 4-bit records in node order (graphs over a subset of the rows; see [`Links::attach_codes4`]).
    pub fn codes4(&self) -> Option<&Quant4Matrix> {
        self.codes4.as_ref()
    }

    /// The `count` nodes most similar to the query (by its codes `q`), best first, among the first
    /// `table_rows` of the entry table: seeds for layer 0 that replace the descent through the upper layers.
    /// A sequential scan of a sample reaches every cluster the sample covers; a descent follows a few paths
    /// that can end in the wrong one. Empty without a table.
    pub fn entry_nodes(&self, q: TableQuery, table_rows: usize, count: usize) -> Vec<u32> {
        let mut scored = self.table_scores(q, table_rows);
        if scored.is_empty() {
            return Vec::new();
        }
        let count = count.clamp(1, scored.len());
        scored.select_nth_unstable_by(count - 1, |a, b| b.0.total_cmp(&a.0));
        scored.truncate(count);
        scored.sort_unstable_by(|a, b| b.0.total_cmp(&a.0));
        let nodes = self.table_nodes();
        scored.into_iter().map(|(_, i)| nodes[i as usize]).collect()
    }

    /// The approximate similarity and table position of each of the first `table_rows` entries of the
    /// entry table (at least one; empty without a table), in table order.
    pub fn table_scores(&self, q: TableQuery, table_rows: usize) -> Vec<(f32, u32)> {
        let Some(t) = &self.table else { return Vec::new() };
        let m = table_rows.clamp(1, t.nodes.len()) as u32;
        match q {
            TableQuery::Int8(q) => (0..m).map(|i| (t.codes.sim(i, q), i)).collect(),
            TableQuery::Bits4(q) => (0..m).map(|i| (t.codes4.sim(i, q), i)).collect(),
        }
    }

    /// The entry table's nodes, in table order (empty without a table).
    pub fn table_nodes(&self) -> &[u32] {
        self.table.as_ref().map_or(&[], |t| &t.nodes)
    }

    /// Links of no graph.
    pub fn empty() -> Links {
        Links {
            rows: Vec::new(),
            identity: true,
            width0: 1,
            nbrs0: HugeVec::zeroed(0),
            upper: Vec::new(),
            entry: 0,
            table: None,
            codes4: None,
        }
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The node of `row`, if it is in this graph (a binary search unless the graph is over every row;
    /// callers that know a faster map use it, see `Index::seed_nodes`).
    pub fn node_of(&self, row: u32) -> Option<u32> {
        if self.identity {
            ((row as usize) < self.rows.len()).then_some(row)
        } else {
            self.rows.binary_search(&row).ok().map(|n| n as u32)
        }
    }

    /// The row of node `node`.
    pub fn row_of(&self, node: u32) -> u32 {
        if self.identity { node } else { self.rows[node as usize] }
    }

    /// The `ef` best rows found for the unit `q` (best first, exact similarities), by the HNSW walk: a beam
    /// of width `UPPER_EF` down through the upper layers (not hnsw_rs's single greedy hop: on well separated
    /// clusters one path often ends in the wrong cluster), its results seeding a beam of width `ef` on layer 0.
    pub fn search(&self, vectors: &[f32], dim: usize, q: &[f32], ef: usize) -> Vec<Scored> {
        let row = |r: u32| &vectors[r as usize * dim..(r as usize + 1) * dim];
        self.search_by(|r| dot(row(r), q), |r| prefetch_bytes(bytemuck::cast_slice(row(r))), &[], ef, UPPER_EF).0
    }

    /// [`Links::search`] ranking by `score(row)` (e.g. int8 similarities; the caller re-scores);
    /// `prefetch(row)` starts loading what `score(row)` will read. `upper_ef` is the beam width on the upper
    /// layers. `seed_nodes` (nodes of this graph; others are ignored), when there are any, seed layer 0
    /// directly (nodes already known to be near the query: the upper layers are skipped). Also returns how
    /// many rows were scored (the walk's cost, independent of the machine).
    pub fn search_by(
        &self,
        score: impl Fn(u32) -> f32,
        prefetch: impl Fn(u32),
        seed_nodes: &[u32],
        ef: usize,
        upper_ef: usize,
    ) -> (Vec<Scored>, u32) {
        if self.rows.is_empty() {
            return (Vec::new(), 0);
        }
        let row_of = |node: u32| if self.identity { node } else { self.rows[node as usize] };
        self.search_nodes(|n| score(row_of(n)), |n| prefetch(row_of(n)), seed_nodes, ef, upper_ef)
    }

    /// [`Links::search_by`] with `score` and `prefetch` taking nodes (for codes stored in node order).
    pub fn search_nodes(
        &self,
        score: impl Fn(u32) -> f32,
        prefetch: impl Fn(u32),
        seed_nodes: &[u32],
        ef: usize,
        upper_ef: usize,
    ) -> (Vec<Scored>, u32) {
        if self.rows.is_empty() {
            return (Vec::new(), 0);
        }
        let scored = std::cell::Cell::new(0u32);
        let sim = Walker {
            score: |node: u32| {
                scored.set(scored.get() + 1);
                score(node)
            },
            prefetch,
        };
        VISITED.with_borrow_mut(|visited| {
            visited.reserve(self.rows.len());
            let n = self.rows.len() as u32;
            let mut seeds: Vec<Cand> =
                seed_nodes.iter().filter(|&&s| s < n).map(|&s| Cand((sim.score)(s), s)).collect();
            seeds.sort_unstable_by(|a, b| b.cmp(a));
            seeds.dedup_by_key(|c| c.1);
            let upper: &[UpperLayer] = if seeds.is_empty() { &self.upper } else { &[] };
            if seeds.is_empty() {
                seeds.push(Cand((sim.score)(self.entry), self.entry));
            }
            for layer in upper.iter().rev() {
                seeds = beam(&seeds, upper_ef.max(1), |n| layer.neighbours(n), |_| {}, visited, &sim);
            }
            let nbrs0 = |n: u32| &self.nbrs0[n as usize * self.width0..(n as usize + 1) * self.width0];
            let found =
                beam(&seeds, ef.max(1), nbrs0, |n| prefetch_bytes(bytemuck::cast_slice(nbrs0(n))), visited, &sim)
                    .into_iter()
                    .map(|c| Scored { row: self.row_of(c.1), sim: c.0 })
                    .collect();
            (found, scored.get())
        })
    }
}

/// Padding of a layer-0 neighbour list.
const NONE: u32 = u32::MAX;

/// A visited set over a graph's nodes: a bit per node (at 1M nodes 125 KB, which stays in L2 cache where a
/// u32 stamp per node did not), cleared word by word after each beam.
#[derive(Default)]
struct Visited {
    bits: Vec<u64>,
    touched: Vec<u32>,
}

impl Visited {
    fn reserve(&mut self, nodes: usize) {
        let words = nodes.div_ceil(64);
        if self.bits.len() < words {
            self.bits.resize(words, 0);
        }
    }

    /// Marks `n`; true when it was not marked yet.
    #[inline]
    fn insert(&mut self, n: u32) -> bool {
        let (w, b) = ((n >> 6) as usize, 1u64 << (n & 63));
        let word = &mut self.bits[w];
        if *word & b != 0 {
            return false;
        }
        if *word == 0 {
            self.touched.push(w as u32);
        }
        *word |= b;
        true
    }

    fn clear(&mut self) {
        for &w in &self.touched {
            self.bits[w as usize] = 0;
        }
        self.touched.clear();
    }
}

/// Seeds of a global-graph walk (from the entry table; without it, the beam width on the upper layers).
/// 64, not 16: at 1M rows a 16-wide descent ends in the wrong cluster often enough to hold unfiltered
/// recall@10 at 0.969 (64: 0.984; docs/BENCHMARKS.md, Index); with the entry table 32 seeds scored about
/// as many rows as 64 at the same recall.
pub const UPPER_EF: usize = 64;

/// How a walk scores a node and starts loading one.
struct Walker<S, P> {
    score: S,
    prefetch: P,
}

/// Neighbours prefetched ahead of the one being scored: enough loads in flight to hide most of a cache
/// miss behind the scoring of the rows before it, few enough not to evict them.
/// Measured at 1M rows (six-line int8 records): 8 ahead scored as fast as 12–24 and faster than 2–6.
const PREFETCH_AHEAD: usize = 8;

/// The best `ef` nodes (best first) of a best-first walk from `seeds` over `nbrs` (lists end at `NONE`
/// or their end); `prefetch_nbrs(n)` starts loading node n's list. `visited` is empty on entry and on return.
fn beam<'a, S: Fn(u32) -> f32, P: Fn(u32)>(
    seeds: &[Cand],
    ef: usize,
    nbrs: impl Fn(u32) -> &'a [u32],
    prefetch_nbrs: impl Fn(u32),
    visited: &mut Visited,
    walker: &Walker<S, P>,
) -> Vec<Cand> {
    for s in seeds {
        visited.insert(s.1);
    }
    let mut candidates: BinaryHeap<Cand> = seeds.iter().copied().collect();
    let mut results: BinaryHeap<Reverse<Cand>> = seeds.iter().copied().map(Reverse).collect();
    while results.len() > ef {
        results.pop();
    }
    // The unvisited neighbours of the node being expanded (gathered first, so they can be prefetched).
    let mut fresh: Vec<u32> = Vec::with_capacity(128);
    while let Some(c) = candidates.pop() {
        if results.len() >= ef && c < results.peek().expect("non-empty").0 {
            break;
        }
        fresh.clear();
        for &nb in nbrs(c.1) {
            if nb == NONE {
                break;
            }
            if visited.insert(nb) {
                fresh.push(nb);
            }
        }
        // The next node to expand is likely the best candidate now: start loading its list.
        if let Some(next) = candidates.peek() {
            prefetch_nbrs(next.1);
        }
        fresh.iter().take(PREFETCH_AHEAD).for_each(|&nb| (walker.prefetch)(nb));
        for (i, &nb) in fresh.iter().enumerate() {
            if let Some(&ahead) = fresh.get(i + PREFETCH_AHEAD) {
                (walker.prefetch)(ahead);
            }
            let s = Cand((walker.score)(nb), nb);
            if results.len() < ef || s > results.peek().expect("non-empty").0 {
                candidates.push(s);
                results.push(Reverse(s));
                if results.len() > ef {
                    results.pop();
                }
            }
        }
    }
    visited.clear();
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

    fn sample_vectors(n: usize, dim: usize) -> Vec<f32> {
        let mut vectors: Vec<f32> = (0..n * dim).map(|i| ((i * 7919) % 1009) as f32 / 1009.0 - 0.5).collect();
        vectors.chunks_exact_mut(dim).for_each(|v| normalize(v, "v").unwrap());
        vectors
    }

    #[test]
    fn entry_table_prefixes_are_spread_and_its_best_rows_come_first() {
        let (n, dim) = (600, 16);
        let vectors = sample_vectors(n, dim);
        let rows: Vec<u32> = (0..n as u32).collect();
        let mut links = Links::of(&graph::build(&vectors, dim, &rows, GraphParams::default()));
        let (quant, quant4) = (QuantMatrix::of(&vectors, dim), Quant4Matrix::of(&vectors, dim));
        assert!(links.entry_nodes(TableQuery::Int8(&quant.query(&vectors[..dim])), 8, 2).is_empty(), "no table yet");
        links.attach_table(&quant, &quant4);
        let table = &links.table.as_ref().unwrap().nodes;
        assert_eq!(table.len(), 512, "the largest power of two within the rows");
        // Bit-reversed order: the first four nodes sit at 0, 1/2, 1/4, 3/4 of the nodes.
        assert_eq!(&table[..4], &[0, 300, 150, 450]);
        let mut sorted = table.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), 512, "no row twice");
        // The best 5 of the first 64 table rows, by int8 similarity, best first.
        let q = &vectors[77 * dim..78 * dim];
        let qq = quant.query(q);
        let got = links.entry_nodes(TableQuery::Int8(&qq), 64, 5);
        let mut want: Vec<(f32, u32)> = table[..64].iter().map(|&r| (quant.sim(r, &qq), r)).collect();
        want.sort_by(|a, b| b.0.total_cmp(&a.0));
        assert_eq!(got, want[..5].iter().map(|w| w.1).collect::<Vec<_>>());
        assert_eq!(links.entry_nodes(TableQuery::Int8(&qq), 10_000, 1_000).len(), 512, "clamped to the table");
        // By 4-bit codes: the best by those.
        let q4 = quant4.query(q);
        let mut want4: Vec<(f32, u32)> = table[..64].iter().map(|&r| (quant4.sim(r, &q4), r)).collect();
        want4.sort_by(|a, b| b.0.total_cmp(&a.0));
        let got4: Vec<f32> =
            links.entry_nodes(TableQuery::Bits4(&q4), 64, 5).iter().map(|&r| quant4.sim(r, &q4)).collect();
        assert_eq!(
            got4,
            want4[..5].iter().map(|w| w.0).collect::<Vec<_>>(),
            "the best 4-bit similarities (ties in any order)"
        );
    }

    #[test]
    fn seeded_walks_start_from_the_seeds_and_ignore_foreign_nodes() {
        let (n, dim) = (600, 16);
        let vectors = sample_vectors(n, dim);
        let rows: Vec<u32> = (0..n as u32).filter(|r| r % 2 == 0).collect();
        let links = Links::of(&graph::build(&vectors, dim, &rows, GraphParams::default()));
        let q = &vectors[10 * dim..11 * dim];
        let score = |r: u32| dot(&vectors[r as usize * dim..(r as usize + 1) * dim], q);
        let truth = scan_rows(&vectors, dim, [rows.as_slice()], q, 5);
        // Seeded with the true best row's node: the walk keeps it and scores fewer rows than a descent.
        let best = links.node_of(truth[0].row).expect("an even row is a node");
        assert_eq!(links.row_of(best), truth[0].row);
        assert_eq!(links.node_of(truth[0].row + 1), None, "odd rows are not in the graph");
        let (seeded, seeded_cost) = links.search_by(score, |_| {}, &[best, 999_999], 32, 16);
        let (descent, descent_cost) = links.search_by(score, |_| {}, &[], 32, 16);
        assert_eq!(seeded[0].row, truth[0].row);
        assert!(seeded.iter().all(|s| s.row % 2 == 0));
        assert!(seeded_cost > 0 && seeded_cost < descent_cost, "{seeded_cost} vs {descent_cost}");
        // Only nodes outside the graph: they are ignored and the walk descends as without seeds.
        let (foreign, foreign_cost) = links.search_by(score, |_| {}, &[300, 1_000], 32, 16);
        assert_eq!(
            foreign.iter().map(|s| s.row).collect::<Vec<_>>(),
            descent.iter().map(|s| s.row).collect::<Vec<_>>()
        );
        assert_eq!(foreign_cost, descent_cost);
    }

    #[test]
    fn node_ordered_4_bit_codes_score_like_their_rows_and_walk_the_same() {
        let (n, dim) = (600, 16);
        let vectors = sample_vectors(n, dim);
        let quant4 = Quant4Matrix::of(&vectors, dim);
        let q = &vectors[20 * dim..21 * dim];
        let qq = quant4.query(q);
        // Over every row (node = row): no copy.
        let all: Vec<u32> = (0..n as u32).collect();
        let mut full = Links::of(&graph::build(&vectors, dim, &all, GraphParams::default()));
        full.attach_codes4(&quant4);
        assert!(full.codes4().is_none());
        // Over the rows ≡ 1 mod 3: node i's record is its row's.
        let rows: Vec<u32> = (0..n as u32).filter(|r| r % 3 == 1).collect();
        let mut links = Links::of(&graph::build(&vectors, dim, &rows, GraphParams::default()));
        links.attach_codes4(&quant4);
        let c4 = links.codes4().expect("a subset graph gets its own copy");
        assert_eq!(c4.len(), rows.len());
        assert!((0..rows.len() as u32).all(|node| c4.sim(node, &qq) == quant4.sim(links.row_of(node), &qq)));
        let by_node = links.search_nodes(|node| c4.sim(node, &qq), |_| {}, &[], 32, 16);
        let by_row = links.search_by(|r| quant4.sim(r, &qq), |_| {}, &[], 32, 16);
        assert_eq!(by_node, by_row);
        assert!(by_node.0.iter().all(|s| s.row % 3 == 1), "results are rows, not nodes");
    }
}
