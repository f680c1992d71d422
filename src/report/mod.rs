//! Figures of an analysis and of the controllers (plotters), each written as SVG and PNG.
//!
//! Text uses DejaVu Sans, embedded in the binary and registered with plotters before anything
//! is drawn, so no system font library is needed.

/// Draws a figure with `$draw(&root, ...)` into `$dir/$stem.svg` and `.png`.
macro_rules! render {
    ($files:expr, $dir:expr, $stem:expr, $size:expr, $draw:ident ( $($arg:expr),* )) => {{
        let svg = $dir.join(format!("{}.svg", $stem));
        let png = $dir.join(format!("{}.png", $stem));
        $draw(&SVGBackend::new(&svg, $size).into_drawing_area(), $($arg),*)
            .map_err(|e| figure_error(&svg, e))?;
        $draw(&BitMapBackend::new(&png, $size).into_drawing_area(), $($arg),*)
            .map_err(|e| figure_error(&png, e))?;
        $files.extend([svg, png]);
    }};
}
pub(crate) use render;

pub mod bundle;
pub mod compare_page;
mod figures;
mod guide;
mod reaching;
mod replay;
pub mod rrd;
pub mod sweep;

pub use figures::{FigureInput, write_figures};
pub use guide::{guide_facts, guide_page, write_guide_figure};
pub use reaching::{ReachPanel, write_reaching_figure};
pub use replay::{write_replay_figures, write_success_figure};
