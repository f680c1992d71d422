//! The figure and page of a parameter sweep (`geomimic sweep`): the success rate against the
//! grid's first key with its 95 % Wilson interval, one line per analysis and strategy, one
//! panel per combination of the other keys' values.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::bundle::{STYLE, esc, svg_body};
use super::figures::{DrawResult, figure_error, legend, prepare, titled};
use crate::error::{Error, Result};
use crate::skill::Strategy;

/// One key of the grid as the figure needs it: its name and its values as text, and as
/// numbers where every value is one.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepAxis {
    /// The dotted key.
    pub key: String,
    /// Each value as written in the tables.
    pub labels: Vec<String>,
    /// Each value as a number, where all are numbers.
    pub numbers: Option<Vec<f64>>,
}

/// One row of the sweep's table as the figure needs it.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepPoint {
    /// The analysis.
    pub analysis: String,
    /// The strategy.
    pub strategy: Strategy,
    /// The index of the cell's value of each key.
    pub at: Vec<usize>,
    /// Successes and trials.
    pub successes: usize,
    /// Trials.
    pub trials: usize,
    /// The 95 % Wilson interval.
    pub interval: (f64, f64),
}

/// Whether the first axis is drawn on a log scale: positive numbers spanning more than a
/// factor of 10.
fn log_scale(axis: &SweepAxis) -> bool {
    axis.numbers.as_ref().is_some_and(|v| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        lo > 0.0 && hi / lo > 10.0
    })
}

/// The horizontal position of value `i` of the first axis: its log10 or its number, or its
/// index for values that are not all numbers.
fn x_of(axis: &SweepAxis, i: usize) -> f64 {
    match &axis.numbers {
        Some(v) if log_scale(axis) => v[i].log10(),
        Some(v) => v[i],
        None => i as f64,
    }
}

/// The panels: every combination of the values of the keys after the first, in order (one
/// panel without them).
fn panels(axes: &[SweepAxis]) -> Vec<Vec<usize>> {
    let mut out = vec![Vec::new()];
    for a in axes.iter().skip(1) {
        out = out
            .into_iter()
            .flat_map(|p| {
                (0..a.labels.len()).map(move |i| {
                    let mut q = p.clone();
                    q.push(i);
                    q
                })
            })
            .collect();
    }
    out
}

/// The colours of the lines when several analyses share a panel (Tableau 10).
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The markers of the analyses, in order: circle, triangle, square, cross.
fn marker<DB: DrawingBackend>(
    analysis: usize,
    at: (f64, f64),
    colour: RGBColor,
) -> DynElement<'static, DB, (f64, f64)> {
    match analysis % 4 {
        0 => Circle::new(at, 5, colour.filled()).into_dyn(),
        1 => TriangleMarker::new(at, 6, colour.filled()).into_dyn(),
        2 => Rectangle::new([at, at], colour.filled()).into_dyn(),
        _ => Cross::new(at, 5, colour.stroke_width(2)).into_dyn(),
    }
}

/// What every panel of the figure shares: the first axis, its positions and range, the
/// analyses and the lines (analysis, strategy) in the order of the points.
struct Layout<'a> {
    first: &'a SweepAxis,
    xs: Vec<f64>,
    lo: f64,
    hi: f64,
    analyses: Vec<&'a str>,
    lines: Vec<(&'a str, Strategy)>,
}

impl<'a> Layout<'a> {
    fn new(first: &'a SweepAxis, points: &'a [SweepPoint]) -> Self {
        let xs: Vec<f64> = (0..first.labels.len()).map(|i| x_of(first, i)).collect();
        let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut analyses: Vec<&str> = Vec::new();
        let mut lines: Vec<(&str, Strategy)> = Vec::new();
        for p in points {
            if !analyses.contains(&p.analysis.as_str()) {
                analyses.push(&p.analysis);
            }
            if !lines.contains(&(p.analysis.as_str(), p.strategy)) {
                lines.push((&p.analysis, p.strategy));
            }
        }
        Self {
            first,
            xs,
            lo,
            hi,
            analyses,
            lines,
        }
    }

    /// The offset of `line` at one value, so that the lines' intervals do not hide each other.
    fn dodge(&self, line: usize) -> f64 {
        let span = (self.hi - self.lo).max(1.0);
        (line as f64 - (self.lines.len() as f64 - 1.0) / 2.0) * 0.012 * span
    }

    /// Line `line`'s colour: the strategy's own with one analysis, a colour per line with more.
    fn colour(&self, line: usize) -> RGBColor {
        if self.analyses.len() > 1 {
            PALETTE[line % PALETTE.len()]
        } else {
            super::figures::strategy_colour(self.lines[line].1)
        }
    }
}

fn sweep_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    axes: &[SweepAxis],
    points: &[SweepPoint],
) -> DrawResult<DB> {
    let area = titled(root, "Success rate per cell (95 % Wilson intervals)")?;
    let Some(first) = axes.first() else {
        return root.present();
    };
    let layout = Layout::new(first, points);
    let panels = panels(axes);
    let cols = panels.len().clamp(1, 3);
    let cells = area.split_evenly((panels.len().div_ceil(cols), cols));
    for (panel, cell) in panels.iter().zip(&cells) {
        let caption: Vec<String> = axes
            .iter()
            .skip(1)
            .zip(panel)
            .map(|(a, &i)| format!("{} = {}", a.key, a.labels[i]))
            .collect();
        draw_panel(root, cell, &layout, &caption.join(", "), panel, points)?;
    }
    root.present()
}

/// One panel: the cells whose other keys have the values `panel`, every line.
fn draw_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    cell: &DrawingArea<DB, Shift>,
    layout: &Layout<'_>,
    caption: &str,
    panel: &[usize],
    points: &[SweepPoint],
) -> DrawResult<DB> {
    let first = layout.first;
    let (lo, hi) = (layout.lo, layout.hi);
    let pad = if hi > lo { 0.08 * (hi - lo) } else { 0.5 };
    let x_desc = if log_scale(first) {
        format!("{} (log scale)", first.key)
    } else {
        first.key.clone()
    };
    let mut chart = ChartBuilder::on(cell)
        .caption(caption, ("sans-serif", 16))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d((lo - pad)..(hi + pad), -0.02f64..1.02)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_desc(x_desc)
        .y_desc("success rate")
        .x_labels(0)
        .y_labels(11)
        .label_style(("sans-serif", 13))
        .draw()?;
    // The values themselves label the axis (a log axis has no ticks of its own).
    let below = ("sans-serif", 13).into_font().into_text_style(cell).pos(
        plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Top,
        ),
    );
    for (x, label) in layout.xs.iter().zip(&first.labels) {
        let (px, py) = chart.backend_coord(&(*x, -0.02));
        root.draw(&Text::new(label.clone(), (px, py + 4), below.clone()))?;
    }
    for (line, &(analysis, strategy)) in layout.lines.iter().enumerate() {
        let mut mine: Vec<(f64, &SweepPoint)> = points
            .iter()
            .filter(|p| p.analysis == analysis && p.strategy == strategy && p.at[1..] == *panel)
            .map(|p| (x_of(first, p.at[0]) + layout.dodge(line), p))
            .collect();
        mine.sort_by(|a, b| a.0.total_cmp(&b.0));
        let label = if layout.analyses.len() > 1 {
            format!("{analysis}: {strategy}")
        } else {
            strategy.to_string()
        };
        let a = layout
            .analyses
            .iter()
            .position(|n| *n == analysis)
            .unwrap_or(0);
        draw_line(&mut chart, &mine, layout.colour(line), a, label)?;
    }
    legend(&mut chart, SeriesLabelPosition::LowerRight, 0.8, 12)
}

/// One line of a panel: the success rates at `points` (x, point) joined, their intervals and
/// the markers of analysis `a`.
fn draw_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    points: &[(f64, &SweepPoint)],
    colour: RGBColor,
    a: usize,
    label: String,
) -> DrawResult<DB> {
    let rate = |p: &SweepPoint| p.successes as f64 / p.trials.max(1) as f64;
    chart
        .draw_series(LineSeries::new(
            points.iter().map(|(x, p)| (*x, rate(p))),
            colour.stroke_width(2),
        ))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2)));
    chart.draw_series(points.iter().map(|(x, p)| {
        ErrorBar::new_vertical(*x, p.interval.0, rate(p), p.interval.1, colour.filled(), 8)
    }))?;
    chart.draw_series(
        points
            .iter()
            .map(|(x, p)| marker::<DB>(a, (*x, rate(p)), colour)),
    )?;
    Ok(())
}

/// Writes `figures/sweep.svg` and `.png` into `dir`; returns both.
pub fn write_sweep_figure(
    dir: &Path,
    axes: &[SweepAxis],
    points: &[SweepPoint],
) -> Result<Vec<PathBuf>> {
    let figures = dir.join("figures");
    prepare(&figures)?;
    let n = panels(axes).len();
    let (cols, rows) = (n.min(3) as u32, n.div_ceil(3) as u32);
    let size = ((80 + 460 * cols.max(1)).max(760), 60 + 380 * rows.max(1));
    let mut files = Vec::new();
    super::render!(files, figures, "sweep", size, sweep_figure(axes, points));
    Ok(files)
}

/// The sweep's page, self-contained: what ran, the figure (inline SVG from `dir`), the table
/// and links to the files.
pub fn sweep_page(
    dir: &Path,
    title: &str,
    facts: &[(String, String)],
    csv: &str,
    files: &[String],
) -> Result<String> {
    use std::fmt::Write as _;
    let svg_path = dir.join("figures/sweep.svg");
    let svg = std::fs::read_to_string(&svg_path).map_err(|source| Error::Io {
        path: svg_path,
        source,
    })?;
    let t = esc(title);
    let mut o = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>geomimic sweep: {t}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{t}</h1>\n<ul>\n"
    );
    for (k, v) in facts {
        let _ = writeln!(o, "<li>{}: {}</li>", esc(k), esc(v));
    }
    o.push_str("</ul>\n<figure id=\"fig-sweep\" data-figure=\"sweep\">");
    o.push_str(svg_body(&svg));
    o.push_str("<figcaption>Success rate of each strategy against the grid's first key, one panel per value of the others; the bars are 95 % Wilson intervals.</figcaption></figure>\n<table>\n");
    for (i, line) in csv.lines().enumerate() {
        let tag = if i == 0 { "th" } else { "td" };
        o.push_str("<tr>");
        for cell in line.split(',') {
            let _ = write!(o, "<{tag}>{}</{tag}>", esc(cell));
        }
        o.push_str("</tr>\n");
    }
    o.push_str("</table>\n<h2>Files</h2>\n<ul>\n");
    for f in files {
        let _ = writeln!(o, "<li><a href=\"{0}\">{0}</a></li>", esc(f));
    }
    o.push_str("</ul>\n</body>\n</html>\n");
    Ok(o)
}
