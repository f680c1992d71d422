//! geomimic's integration tests: one binary, one module per area.

// Index loops read like the formulas they check.
#![allow(clippy::needless_range_loop)]

mod analyze;
mod bundle;
mod cli;
mod common;
mod compare;
mod control;
mod coords;
mod fuzz;
mod generate;
mod gmm;
mod gmr;
mod guide;
mod ingest;
mod live;
mod manifold;
mod placement;
mod replay;
mod replay_cli;
mod robot;
mod ros2;
mod select;
mod skill;
mod stats;
mod store;
mod sweep;
