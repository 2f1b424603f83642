//! The integration tests, built as one binary: one link of the dependency
//! tree instead of one per file, which keeps a cold `cargo test --release`
//! within its time and disk. Each module is one subject (the table in
//! docs/architecture.md, "The tests"); run one with its path as the filter,
//! `cargo test --release --test suite validate::`. `tests/no_alloc.rs` stays
//! a binary of its own: it installs a counting global allocator.

mod common;

mod budget;
mod claims;
mod cli;
mod closed;
mod continuation;
mod docs;
mod ends;
mod export;
mod fuzz;
mod layers;
mod live;
mod loads;
mod periodic;
mod physics;
mod progress;
mod recordings;
mod render;
mod resume;
mod schedules;
mod schema;
mod settle;
mod slurm;
mod stability;
mod stokes;
mod sweep;
mod throughput;
mod validate;
mod viewer;
