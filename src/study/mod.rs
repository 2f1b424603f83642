//! The studies built on runs of a scene ([`crate::run`]): sweeps,
//! bisections of the critical twist, convergence, validation against the
//! paper, stability maps, benchmarks and the closed-ring studies.

pub mod bench;
pub mod calibrate;
pub mod converge;
pub mod critical;
pub mod results;
pub mod ring;
pub mod stability;
pub mod sweep;
pub mod sweep_plot;
pub mod validate;
