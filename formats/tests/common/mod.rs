//! The synthetic DROID episode lives in the crate (`test_support::synthetic`), shared with the fuzzers' seeds.
#![allow(unused_imports)]

pub use raap_formats::test_support::synthetic::*;
