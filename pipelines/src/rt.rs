//! Lance's API is async; raap's binaries are not. One runtime per call site keeps the library synchronous.

use std::future::Future;

/// Runs `fut` to completion on a multi-thread runtime (Lance spawns I/O and CPU tasks on it).
pub fn block_on<F: Future>(fut: F) -> F::Output {
    tokio::runtime::Builder::new_multi_thread().enable_all().build().expect("a tokio runtime").block_on(fut)
}
