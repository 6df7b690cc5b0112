//! The HTTP/1.1 accept loop (hyper-util under axum's router), with a header read timeout: axum's own
//! `serve` sets no timer, so a client that sends half a request line and then nothing held its connection
//! for ever (the load drill found it). Here such a connection is closed after [`HEADER_READ_TIMEOUT`].

use std::future::Future;
use std::time::Duration;

use axum::Router;
use axum::serve::Listener;
use hyper_util::rt::{TokioExecutor, TokioIo, TokioTimer};
use hyper_util::server::conn::auto::Builder;
use hyper_util::service::TowerToHyperService;

/// How long a client has to send a request's headers once it started one (or opened the connection).
pub const HEADER_READ_TIMEOUT: Duration = Duration::from_secs(10);

/// Serves `router` on `listener` until `stop` resolves; connections in flight then finish on their own.
pub async fn serve<L: Listener>(mut listener: L, router: Router, stop: impl Future<Output = ()>) {
    let mut stop = std::pin::pin!(stop);
    loop {
        let (io, _) = tokio::select! {
            conn = listener.accept() => conn,
            () = &mut stop => return,
        };
        let service = TowerToHyperService::new(router.clone());
        tokio::spawn(async move {
            let mut builder = Builder::new(TokioExecutor::new());
            builder.http1().timer(TokioTimer::new()).header_read_timeout(HEADER_READ_TIMEOUT);
            if let Err(e) = builder.serve_connection_with_upgrades(TokioIo::new(io), service).await {
                tracing::debug!(error = %e, "connection");
            }
        });
    }
}
