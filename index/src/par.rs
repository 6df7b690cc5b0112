//! Running a search's few independent pieces of work (graph walks, a scan) on two or more cores.
//!
//! A search is called from the caller's own thread, not a rayon worker. `rayon::join` or a parallel
//! iterator from there hands *all* the work to the pool and blocks: a worker must wake, a second one must
//! wake to steal, and the caller must be woken at the end — on a busy VM each wake-up can cost a large
//! part of a millisecond. Here the caller works too: pieces are taken from a shared counter by the
//! caller and by `helpers` jobs spawned into the pool, so the caller never waits for a worker to start
//! before work begins, and takes every piece itself when the workers are slow to wake.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::prelude::*;

/// `work(0..n)`, in order. `inline`: the caller's thread takes part (see the module docs); else a rayon
/// parallel iterator. One piece runs on the caller's thread without the pool.
pub fn run_all<T: Send>(n: usize, inline: bool, work: impl Fn(usize) -> T + Sync) -> Vec<T> {
    if n <= 1 {
        return (0..n).map(work).collect();
    }
    if !inline {
        return (0..n).into_par_iter().map(&work).collect();
    }
    let next = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<T>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let take = || {
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            if i >= n {
                break;
            }
            let out = work(i);
            *slots[i].lock().expect("a piece of work panicked") = Some(out);
        }
    };
    let helpers = rayon::current_num_threads().saturating_sub(1).clamp(1, n - 1);
    rayon::in_place_scope(|s| {
        for _ in 0..helpers {
            s.spawn(|_| take());
        }
        take();
    });
    slots.into_iter().map(|m| m.into_inner().expect("a piece of work panicked").expect("every piece ran")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_piece_runs_once_in_order() {
        for inline in [true, false] {
            for n in [0, 1, 2, 7, 64] {
                let ran = AtomicUsize::new(0);
                let out = run_all(n, inline, |i| {
                    ran.fetch_add(1, Ordering::Relaxed);
                    i * 10
                });
                assert_eq!(out, (0..n).map(|i| i * 10).collect::<Vec<_>>(), "n={n} inline={inline}");
                assert_eq!(ran.load(Ordering::Relaxed), n);
            }
        }
    }
}
