//! The integration tests: one binary (one link, one run), a module per part of the contract and
//! the helpers they share. Run one part with its module path, e.g.
//! `cargo test --release --test integration http::`.

mod helpers;

mod cli;
mod db_table;
mod formats_page;
mod gemaps_opensmile;
mod gemaps_shared;
mod http;
mod http_engine;
mod http_rigs;
mod motion_bvh;
mod motion_retarget;
mod pipeline;
mod pitch_praat;
mod segment_uci;
mod timing_peaks;
mod unity_client;
