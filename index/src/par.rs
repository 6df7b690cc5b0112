//! Running a search's few independent pieces of work (graph walks, a scan) on two or more cores.
//!
//! A search is called from the caller's own thread, not a rayon worker. `rayon::join` or a parallel
//! iterator from there hands *all* the work to the pool and blocks: a worker must wake, a second one must
//! wake to steal, and the caller must be woken at the end — on a busy VM each wake-up can cost a large
//! part of a millisecond. Here the caller works too: pieces are taken from a shared counter by the
//! caller and by helper jobs sent to the pool, so the caller never waits for a worker to start before
//! work begins.
//!
//! Nor does it wait for one to start before it returns: when the caller has taken every piece, a helper
//! that has not started yet is called off and the caller returns at once (a scope would wait for the late
//! worker to wake only to find nothing left). Measured with `examples/tail_profile.rs` (1M rows, 33%
//! allowed, 5 × 400 searches, 2-core VM), scoped helpers → this: p50 0.51 → 0.42 ms, p99 1.12 → 0.77 ms,
//! slowest 4.7 → 1.2 ms; p99 of each query's fastest round 0.65 → 0.44 ms (so not only the tail waited).

use std::any::Any;
use std::sync::atomic::{AtomicU8, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

/// `work(0..n)`, in order, the caller's thread taking part (see the module docs). One piece runs on the
/// caller's thread without the pool. A panic in a piece reaches the caller.
pub fn run_all<T: Send>(n: usize, work: impl Fn(usize) -> T + Sync) -> Vec<T> {
    if n <= 1 {
        return (0..n).map(work).collect();
    }
    let pieces = Pieces { next: AtomicUsize::new(0), slots: (0..n).map(|_| Mutex::new(None)).collect(), work };
    let helpers = rayon::current_num_threads().saturating_sub(1).clamp(1, n - 1);
    let gates: Vec<Arc<Gate>> = (0..helpers).map(|_| Arc::new(Gate::default())).collect();
    {
        // Declared before any helper can start, so it also runs when the caller's own piece panics:
        // nothing may leave this block while a helper still reads `pieces`.
        let _join = Join(&gates);
        for gate in &gates {
            send_helper(Arc::clone(gate), &pieces);
        }
        pieces.take();
    }
    for gate in &gates {
        if let Some(payload) = gate.panic.lock().expect("gate lock").take() {
            std::panic::resume_unwind(payload);
        }
    }
    pieces
        .slots
        .into_iter()
        .map(|m| m.into_inner().expect("a piece of work panicked").expect("every piece ran"))
        .collect()
}

struct Pieces<T, F> {
    next: AtomicUsize,
    slots: Vec<Mutex<Option<T>>>,
    work: F,
}

impl<T, F: Fn(usize) -> T> Pieces<T, F> {
    /// Runs unclaimed pieces until none is left.
    fn take(&self) {
        loop {
            let i = self.next.fetch_add(1, Ordering::Relaxed);
            if i >= self.slots.len() {
                break;
            }
            let out = (self.work)(i);
            *self.slots[i].lock().expect("a piece of work panicked") = Some(out);
        }
    }
}

const IDLE: u8 = 0;
const RUNNING: u8 = 1;
/// Called off before it started, or finished: either way it no longer touches the caller's pieces.
const OVER: u8 = 2;

/// One helper job's state, shared with the caller (it outlives the call: a called-off job still runs
/// later on its worker, finds `OVER` and returns).
#[derive(Default)]
struct Gate {
    state: AtomicU8,
    panic: Mutex<Option<Box<dyn Any + Send>>>,
}

/// The caller's side: on drop, calls off each helper that has not started, and waits for those running.
struct Join<'g>(&'g [Arc<Gate>]);

impl Drop for Join<'_> {
    fn drop(&mut self) {
        for gate in self.0 {
            if gate.state.compare_exchange(IDLE, OVER, Ordering::AcqRel, Ordering::Acquire).is_ok() {
                continue;
            }
            // Running: it finishes the piece it holds (a fraction of a millisecond) and finds none left.
            let mut spins = 0u32;
            while gate.state.load(Ordering::Acquire) != OVER {
                spins += 1;
                if spins < 1 << 10 {
                    std::hint::spin_loop();
                } else {
                    std::thread::yield_now();
                }
            }
        }
    }
}

/// The caller's pieces, type-erased so the job sent to the pool is `'static`.
#[derive(Clone, Copy)]
struct Erased {
    pieces: *const (),
    take: unsafe fn(*const ()),
}

// SAFETY: `pieces` points to a `Pieces<T, F>` with `T: Send` and `F: Sync`, so `take` may run on another
// thread; it is dereferenced only while the gate holds `RUNNING`, during which the caller does not return.
unsafe impl Send for Erased {}

/// SAFETY: `p` must point to a live `Pieces<T, F>`.
unsafe fn take_erased<T: Send, F: Fn(usize) -> T + Sync>(p: *const ()) {
    unsafe { &*(p as *const Pieces<T, F>) }.take();
}

fn send_helper<T: Send, F: Fn(usize) -> T + Sync>(gate: Arc<Gate>, pieces: &Pieces<T, F>) {
    let erased = Erased { pieces: pieces as *const Pieces<T, F> as *const (), take: take_erased::<T, F> };
    rayon::spawn(move || {
        let erased = erased; // the whole (Send) struct, not its raw-pointer fields one by one
        if gate.state.compare_exchange(IDLE, RUNNING, Ordering::AcqRel, Ordering::Acquire).is_err() {
            return; // called off: the caller did every piece and may be gone
        }
        // SAFETY: RUNNING holds the caller in `Join::drop` until OVER is stored below, so `pieces` is live.
        let outcome =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| unsafe { (erased.take)(erased.pieces) }));
        if let Err(payload) = outcome {
            *gate.panic.lock().expect("gate lock") = Some(payload);
        }
        gate.state.store(OVER, Ordering::Release);
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_piece_runs_once_in_order() {
        for n in [0, 1, 2, 7, 64] {
            let ran = AtomicUsize::new(0);
            let out = run_all(n, |i| {
                ran.fetch_add(1, Ordering::Relaxed);
                i * 10
            });
            assert_eq!(out, (0..n).map(|i| i * 10).collect::<Vec<_>>(), "n={n}");
            assert_eq!(ran.load(Ordering::Relaxed), n);
        }
    }

    #[test]
    fn pieces_borrowing_the_callers_stack_stay_correct_over_many_calls() {
        // Helpers called off in one call run (as no-ops) during later ones; each call's results must be
        // its own.
        for call in 0..2_000usize {
            let base: Vec<usize> = (0..5).map(|i| call * 100 + i).collect();
            let out = run_all(base.len(), |i| {
                if i % 2 == 0 {
                    std::hint::black_box((0..200).sum::<usize>());
                }
                base[i] * 2
            });
            assert_eq!(out, base.iter().map(|b| b * 2).collect::<Vec<_>>(), "call {call}");
        }
    }

    #[test]
    fn a_panic_in_a_piece_reaches_the_caller() {
        for bad in [0usize, 3] {
            let got = std::panic::catch_unwind(|| {
                run_all(4, |i| {
                    std::thread::sleep(std::time::Duration::from_millis(2));
                    assert_ne!(i, bad, "piece {i} fails");
                    i
                })
            });
            assert!(got.is_err(), "piece {bad} panicked, so the call must");
        }
    }
}
