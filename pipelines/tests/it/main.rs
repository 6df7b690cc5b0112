//! raap-pipelines' integration tests, in one binary: each test binary links all of lance and datafusion
//! (~0.4 GB in a debug build), so one binary instead of six saves gigabytes of disk and minutes of linking.

mod analysts;
mod deploy;
mod drills;
mod publish;
mod run;
mod s3;
mod scale;
mod support;
mod vector_index;
