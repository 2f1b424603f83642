//! ibrod: the generalized immersed boundary method for a Kirchhoff rod with
//! intrinsic curvature and twist in a periodic viscous fluid (Lim, Phys.
//! Fluids 22, 2010; Lim, Ferent, Wang & Peskin, SIAM J. Sci. Comput. 31, 2008).
//!
//! Layers, in one direction: the physics ([`grid`], [`fluid`], [`ib`],
//! [`rod`], [`stokes`], [`model`]); the [`simulation`] (clock, stop criteria, guard,
//! recorders); the front ends (scene files, studies, CLI).
#![warn(missing_docs)]

pub mod checkpoint;
pub mod diagnostics;
pub mod error;
pub mod fluid;
pub mod grid;
pub mod ib;
pub mod interrupt;
pub mod model;
pub mod output;
pub mod playback;
pub mod record;
pub mod render;
pub mod rod;
pub mod run;
pub mod scene;
pub mod settle;
pub mod simulation;
pub mod start;
pub mod stokes;
pub mod time_step;

pub mod study;
#[cfg(test)]
mod testing;
