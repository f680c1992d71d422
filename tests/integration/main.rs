//! geomimic's integration tests: one binary, one module per area.

mod cli;
mod common;
mod coords;
mod manifold;
mod select;
mod stats;
