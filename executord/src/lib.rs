//! `raap-executord`: raap as a long-lived service on the robot. An HTTP/JSON API (bearer tokens with `read`
//! and `command` scopes, stored hashed) to plan from a 3D or 2D affordance, dry-run the plan against a safety
//! envelope, execute it only when it passed, and stop; one client at a time holds the command lease, kept
//! alive by heartbeats; every control cycle is checked against the envelope; every episode is an MCAP file
//! Foxglove opens. See docs/daemon.md.

pub mod api;
pub mod auth;
pub mod backend;
pub mod client;
pub mod envelope;
pub mod http;
pub mod perceive;
pub mod plan;
pub mod robot;
pub mod server;
pub mod state;
pub mod tls;

pub use envelope::{Envelope, Violation};
// The episode logs live in their own crate (raap-exec writes them too); the old paths stay.
pub use raap_mcaplog::{foxglove, log as mcaplog};
pub use server::{ServeOptions, serve};
