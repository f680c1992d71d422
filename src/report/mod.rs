//! Figures of an analysis (plotters), each written as SVG and PNG.
//!
//! Text uses DejaVu Sans, embedded in the binary and registered with plotters before anything
//! is drawn, so no system font library is needed.

mod figures;

pub use figures::{FigureInput, write_figures};
