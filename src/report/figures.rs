use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::coords::{Dimension, Pose2, Pose3, System};
use crate::error::{Error, Result};
use crate::select::Criterion;
use crate::skill::{Skill, StageCandidate, TakeData, planar};

/// What the figures draw: the analysis and the demonstrations it was made from.
pub struct FigureInput<'a> {
    /// The analysis.
    pub analysis: &'a Skill,
    /// The takes it was made from, in the order of `analysis.takes`.
    pub demos: &'a [TakeData],
    /// A replayed trial, `(phase, pose in the object frame)` per sample: drawn dashed over
    /// phase in the timelines (paper Fig. 11).
    pub trial: Option<&'a [(f64, Pose3)]>,
}

static FONT: Once = Once::new();

pub(super) fn register_font() {
    FONT.call_once(|| {
        // The bytes are a valid TrueType font shipped by the `dejavu` crate.
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Registers the font and creates the figures' folder `dir` (and its parents).
pub(super) fn prepare(dir: &Path) -> Result<()> {
    register_font();
    std::fs::create_dir_all(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })
}

/// One colour per candidate system, in their reporting order ([`System::candidates`](crate::coords::System::candidates)).
pub(super) fn system_colour(name: &str) -> RGBColor {
    match name {
        "cartesian" => RGBColor(31, 119, 180),
        "cylindrical-x" => RGBColor(255, 127, 14),
        "cylindrical-y" => RGBColor(44, 160, 44),
        "cylindrical-z" => RGBColor(214, 39, 40),
        "spherical" => RGBColor(148, 103, 189),
        "polar" => RGBColor(214, 39, 40),
        _ => RGBColor(90, 90, 90),
    }
}

/// A strategy's colour: its system's, dark grey for `optimal`.
pub(super) fn strategy_colour(s: crate::skill::Strategy) -> RGBColor {
    match s {
        crate::skill::Strategy::Optimal => RGBColor(40, 40, 40),
        crate::skill::Strategy::System(n) => system_colour(n.name()),
    }
}

pub(super) fn stage_colour(i: usize) -> RGBColor {
    [
        RGBColor(228, 26, 28),
        RGBColor(55, 126, 184),
        RGBColor(77, 175, 74),
        RGBColor(255, 127, 0),
        RGBColor(152, 78, 163),
        RGBColor(166, 86, 40),
    ][i % 6]
}

pub(super) fn figure_error(
    path: &Path,
    e: impl std::error::Error + Send + Sync + 'static,
) -> Error {
    Error::Figure {
        path: path.to_path_buf(),
        source: Box::new(e),
    }
}

/// Clears the figure to white and draws its title; returns the area below the title.
pub(super) fn titled<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
) -> std::result::Result<DrawingArea<DB, Shift>, DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    root.titled(title, ("sans-serif", 22))
}

/// Fills `root` white and writes `lines` centred at its top, the first at 22 px and the rest
/// at 16 px (a title too long for a narrow figure, such as the planar arm's one panel per
/// row, broken into its parts); returns the area below them.
pub(super) fn titled_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    lines: &[&str],
) -> std::result::Result<DrawingArea<DB, Shift>, DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let size = |i: usize| if i == 0 { 22 } else { 16 };
    let height: u32 = (0..lines.len()).map(|i| size(i) + 8).sum::<u32>() + 8;
    let (top, rest) = root.split_vertically(height);
    let centre = (top.dim_in_pixel().0 / 2) as i32;
    let mut y = 6;
    for (i, line) in lines.iter().enumerate() {
        let style = TextStyle::from(("sans-serif", size(i)).into_font()).pos(
            plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Top,
            ),
        );
        top.draw(&Text::new(line.to_string(), (centre, y), style))?;
        y += (size(i) + 8) as i32;
    }
    Ok(rest)
}

/// Draws the series labels of `chart` in a box at `position`: white at `opacity`, black
/// border, `font` px text.
pub(super) fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
    opacity: f64,
    font: u32,
) -> DrawResult<DB> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(opacity))
        .border_style(BLACK)
        .label_font(("sans-serif", font))
        .draw()
}

pub(super) type DrawResult<DB> =
    std::result::Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Paper Fig. 10: the determinant of every candidate in every stage, on a log scale, the
/// selected one outlined.
fn determinants<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, a: &Skill) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let metric = a.criterion == Criterion::Metric;
    let values: Vec<f64> = a
        .stages
        .iter()
        .flat_map(|s| {
            s.candidates
                .iter()
                .filter_map(|c| plotted_determinant(c, metric))
        })
        .filter(|v| *v > 0.0)
        .collect();
    let axis = DecadeAxis::new(&values);
    let n = a.stages.len();
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "{}: covariance determinants per stage ({} criterion)",
                a.name,
                a.criterion.name()
            ),
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0f64..n as f64, axis.lo..axis.hi)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .x_desc("stage")
        .y_desc(if metric {
            "det of the metric-scaled covariance (log scale)"
        } else {
            "det of the covariance (log scale)"
        })
        .y_labels(axis.decades + 1)
        .y_label_formatter(&|v| axis.label(*v))
        .label_style(("sans-serif", 14))
        .draw()?;
    determinant_bars(&mut chart, root, a, metric, axis.lo)?;
    determinant_keys(&mut chart, root, a, axis.lo, axis.hi)?;
    legend(&mut chart, SeriesLabelPosition::UpperRight, 0.8, 14)?;
    root.present()
}

/// The determinant a candidate is selected by: of the metric-scaled covariance under the
/// metric criterion, else of the covariance; `None` without a fit.
fn plotted_determinant(c: &StageCandidate, metric: bool) -> Option<f64> {
    c.fit.as_ref().map(|f| {
        if metric {
            f.metric_determinant
        } else {
            f.determinant
        }
    })
}

/// A log10 axis of whole decades from below the smallest value to above the largest, each
/// decade labelled (every second or third one when there are many).
struct DecadeAxis {
    lo: f64,
    hi: f64,
    decades: usize,
    /// Every how many decades a label is written.
    step: usize,
}

impl DecadeAxis {
    fn new(values: &[f64]) -> Self {
        let lo_v = values
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
            .max(1e-300);
        let hi_v = values.iter().copied().fold(0.0, f64::max).max(lo_v);
        let lo = lo_v.log10().floor() - 1.0;
        let hi = (hi_v.log10().ceil() + 1.0).max(lo + 2.0);
        let decades = (hi - lo).round() as usize;
        Self {
            lo,
            hi,
            decades,
            step: decades.div_ceil(12).max(1),
        }
    }

    /// The label at `v`: `1e<k>` at a labelled decade, else nothing.
    fn label(&self, v: f64) -> String {
        let k = v.round();
        if (v - k).abs() < 1e-6 && ((k - self.lo).round() as usize).is_multiple_of(self.step) {
            format!("1e{k}")
        } else {
            String::new()
        }
    }
}

/// Each stage's group of bars, one per candidate from the axis' bottom `lo` to its
/// determinant, the selected one outlined, `?` over an unreliable one; the stage's label
/// centred under its group.
fn determinant_bars<DB: DrawingBackend>(
    chart: &mut PlaneChart<'_, DB>,
    root: &DrawingArea<DB, Shift>,
    a: &Skill,
    metric: bool,
    lo: f64,
) -> DrawResult<DB> {
    let m = a.stages.first().map_or(1, |s| s.candidates.len());
    // Each stage's label centred under its group of bars.
    let style = ("sans-serif", 15).into_font().into_text_style(root).pos(
        plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Top,
        ),
    );
    for (i, stage) in a.stages.iter().enumerate() {
        let (x, y) = chart.backend_coord(&(i as f64 + 0.5, lo));
        root.draw(&Text::new(
            format!("stage {} ({})", stage.index, stage.selected.name()),
            (x, y + 6),
            style.clone(),
        ))?;
    }
    for (s, stage) in a.stages.iter().enumerate() {
        for (j, c) in stage.candidates.iter().enumerate() {
            let Some(v) = plotted_determinant(c, metric).filter(|v| *v > 0.0) else {
                continue;
            };
            let x0 = s as f64 + (j as f64 + 0.5) / (m as f64 + 1.0);
            let x1 = x0 + 0.9 / (m as f64 + 1.0);
            let top = v.log10();
            let colour = system_colour(c.system.name());
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x0, lo), (x1, top)],
                colour.filled(),
            )))?;
            if c.system == stage.selected {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x0, lo), (x1, top)],
                    BLACK.stroke_width(3),
                )))?;
            }
            // A determinant whose mean did not converge is marked `?` above its bar.
            if c.fit.as_ref().is_some_and(|f| !f.reliable()) {
                let (x, y) = chart.backend_coord(&(0.5 * (x0 + x1), top));
                root.draw(&Text::new("?", (x, y - 18), style.clone()))?;
            }
        }
    }
    Ok(())
}

/// The note on unreliable determinants, where there are any, and a legend entry per
/// candidate.
fn determinant_keys<DB: DrawingBackend>(
    chart: &mut PlaneChart<'_, DB>,
    root: &DrawingArea<DB, Shift>,
    a: &Skill,
    lo: f64,
    hi: f64,
) -> DrawResult<DB> {
    if a.stages
        .iter()
        .flat_map(|s| &s.candidates)
        .any(|c| c.fit.as_ref().is_some_and(|f| !f.reliable()))
    {
        let (x, y) = chart.backend_coord(&(0.0, hi));
        root.draw(&Text::new(
            "? the Frechet mean did not converge: determinant unreliable",
            (x + 8, y + 6),
            ("sans-serif", 14).into_font().into_text_style(root),
        ))?;
    }
    // Legend: one entry per candidate.
    if let Some(first) = a.stages.first() {
        for c in &first.candidates {
            let colour = system_colour(c.system.name());
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(0.0, lo), (0.0, lo)],
                    colour.filled(),
                )))?
                .label(c.system.name())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                });
        }
    }
    Ok(())
}

pub(super) type PlaneChart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A panel of coordinate 0 (labelled `x_label`) against coordinate `axis` (1 or 2, labelled
/// `label`) of `points`, its range fitted to them with a 5 % margin (widened to one scale on
/// both axes when both are lengths), its mesh and axis labels drawn.
pub(super) fn plane_chart<'a, DB: DrawingBackend>(
    panel: &'a DrawingArea<DB, Shift>,
    points: impl Iterator<Item = nalgebra::Vector3<f64>>,
    axis: usize,
    x_label: &str,
    label: &str,
) -> std::result::Result<PlaneChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let lengths = x_label.ends_with("(m)") && label.ends_with("(m)");
    scaled_chart(panel, points, axis, x_label, label, lengths)
}

fn scaled_chart<'a, DB: DrawingBackend>(
    panel: &'a DrawingArea<DB, Shift>,
    points: impl Iterator<Item = nalgebra::Vector3<f64>>,
    axis: usize,
    x_label: &str,
    label: &str,
    equal: bool,
) -> std::result::Result<PlaneChart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let (mut xlo, mut xhi, mut ylo, mut yhi) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in points {
        xlo = xlo.min(p.x);
        xhi = xhi.max(p.x);
        ylo = ylo.min(p[axis]);
        yhi = yhi.max(p[axis]);
    }
    if !(xlo.is_finite() && ylo.is_finite()) {
        (xlo, xhi, ylo, yhi) = (-1.0, 1.0, -1.0, 1.0);
    }
    let pad = 0.05 * (xhi - xlo).max(yhi - ylo).max(1e-3);
    (xlo, xhi, ylo, yhi) = (xlo - pad, xhi + pad, ylo - pad, yhi + pad);
    // Equal scale on both axes (a circle stays a circle): widen the range that has fewer
    // metres per pixel about its centre.
    let (w, h) = panel.dim_in_pixel();
    let (w, h) = ((w as f64 - 75.0).max(50.0), (h as f64 - 55.0).max(50.0));
    let (sx, sy) = ((xhi - xlo) / w, (yhi - ylo) / h);
    if equal && sx > sy {
        let c = 0.5 * (ylo + yhi);
        (ylo, yhi) = (c - 0.5 * sx * h, c + 0.5 * sx * h);
    } else if equal {
        let c = 0.5 * (xlo + xhi);
        (xlo, xhi) = (c - 0.5 * sy * w, c + 0.5 * sy * w);
    }
    let mut chart = ChartBuilder::on(panel)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(xlo..xhi, ylo..yhi)?;
    let xf = tick_formatter(xhi - xlo);
    let yf = tick_formatter(yhi - ylo);
    chart
        .configure_mesh()
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&xf)
        .y_label_formatter(&yf)
        .x_desc(x_label)
        .y_desc(label)
        .label_style(("sans-serif", 14))
        .draw()?;
    Ok(chart)
}

/// Tick labels for an axis spanning `range`: as many decimals as a tick step of about a
/// sixth of the range needs, and `0` never printed as `-0.00`.
pub(super) fn tick_formatter(range: f64) -> impl Fn(&f64) -> String {
    let step = (range / 6.0).abs().max(1e-12);
    let decimals = (-step.log10().floor()).clamp(0.0, 6.0) as usize;
    move |v: &f64| {
        let t = format!("{v:.decimals$}");
        if t.trim_start_matches('-')
            .chars()
            .all(|c| c == '0' || c == '.')
        {
            t.trim_start_matches('-').to_string()
        } else {
            t
        }
    }
}

/// Paper Fig. 9: the demonstrations in the object frame, coloured by stage, in the x-y and
/// x-z planes.
fn demonstrations<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput<'_>,
) -> DrawResult<DB> {
    let a = input.analysis;
    let titled = titled(
        root,
        &format!("{}: demonstrations by stage (object frame)", a.name),
    )?;
    let (key, body) = titled.split_vertically(KEY_HEIGHT);
    stage_key(&key, a)?;
    let panels = body.split_evenly((1, 2));
    // The plotted points of each take: positions; for planar analyses the second panel shows
    // the heading over phase instead of the (empty) x-z plane.
    let planar_heading = a.dimension.is_planar();
    let phases: Vec<Vec<f64>> = input.demos.iter().map(TakeData::phases).collect();
    let points: Vec<Vec<nalgebra::Vector3<f64>>> = input
        .demos
        .iter()
        .map(|d| {
            d.samples
                .iter()
                .map(|(_, p)| {
                    if planar_heading {
                        // (x, y, heading)
                        nalgebra::Vector3::new(p.position.x, p.position.y, planar(p).heading)
                    } else {
                        p.position
                    }
                })
                .collect()
        })
        .collect();
    let layout: [(usize, &str, &str); 2] = if planar_heading {
        [(1, "x (m)", "y (m)"), (2, "phase", "heading (rad)")]
    } else {
        [(1, "x (m)", "y (m)"), (2, "x (m)", "z (m)")]
    };
    for (k, (panel, (axis, x_label, label))) in panels.iter().zip(layout).enumerate() {
        // (first coordinate, second) of sample i of take d in this panel.
        let at = |d: usize, i: usize, p: &nalgebra::Vector3<f64>| -> (f64, f64) {
            if planar_heading && k == 1 {
                (phases[d][i], p.z)
            } else {
                (p.x, p[axis])
            }
        };
        let extent = points
            .iter()
            .enumerate()
            .flat_map(|(d, ps)| ps.iter().enumerate().map(move |(i, p)| (d, i, p)));
        let mut chart = plane_chart(
            panel,
            extent.map(|(d, i, p)| {
                let (u, v) = at(d, i, p);
                nalgebra::Vector3::new(u, v, v)
            }),
            axis,
            x_label,
            label,
        )?;
        for (d, ps) in points.iter().enumerate() {
            let stages = a
                .assignments
                .get(d)
                .map(|x| x.stage.as_slice())
                .unwrap_or(&[]);
            chart.draw_series(
                ps.iter()
                    .enumerate()
                    .zip(stages)
                    .map(|((i, p), s)| Circle::new(at(d, i, p), 2, stage_colour(*s).filled())),
            )?;
        }
    }
    root.present()
}

/// Height of the stage key under a figure's title, pixels.
const KEY_HEIGHT: u32 = 30;

/// The stages' colours and systems in one row, centred in `area` (above the panels, so the
/// key never covers data).
fn stage_key<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, a: &Skill) -> DrawResult<DB> {
    let font = ("sans-serif", 15).into_font().color(&BLACK);
    let labels: Vec<(usize, String)> = a
        .stages
        .iter()
        .map(|s| {
            (
                s.index,
                format!("stage {} ({})", s.index, s.selected.name()),
            )
        })
        .collect();
    let widths: Vec<i32> = labels
        .iter()
        .map(|(_, l)| {
            area.estimate_text_size(l, &font)
                .map_or(120, |(w, _)| w as i32)
                + 40
        })
        .collect();
    let (w, h) = area.dim_in_pixel();
    let mut x = (w as i32 - widths.iter().sum::<i32>()).max(0) / 2;
    let y = h as i32 / 2;
    for ((i, label), width) in labels.iter().zip(widths) {
        area.draw(&Circle::new((x + 8, y), 6, stage_colour(*i).filled()))?;
        area.draw(&Text::new(label.clone(), (x + 20, y - 8), font.clone()))?;
        x += width;
    }
    Ok(())
}

/// Scalar coordinates of a point of `system` for plotting. 3-D (position only): Cartesian
/// x, y, z; cylindrical r, theta, h; spherical r, polar angle, azimuth. 2-D: Cartesian x, y,
/// heading; polar r, theta, heading - theta.
fn plot_coords(system: &str, dimension: Dimension, point: &[f64]) -> [f64; 3] {
    match (system, dimension) {
        ("cartesian", Dimension::Planar) => [point[0], point[1], point[3].atan2(point[2])],
        ("polar", _) => [point[0], point[2].atan2(point[1]), point[4].atan2(point[3])],
        ("cartesian", _) => [point[0], point[1], point[2]],
        ("spherical", _) => [
            point[0],
            point[3].clamp(-1.0, 1.0).acos(),
            point[2].atan2(point[1]),
        ],
        _ => [point[0], point[2].atan2(point[1]), point[3]],
    }
}

/// Whether plotted coordinate `row` of [`plot_coords`] is an angle on a circle (wraps at pi).
fn is_angle(system: &str, dimension: Dimension, row: usize) -> bool {
    match (system, dimension) {
        ("cartesian", Dimension::Planar) => row == 2,
        ("polar", _) => row >= 1,
        ("cartesian", _) => false,
        ("spherical", _) => row == 2,
        _ => row == 1,
    }
}

fn coord_labels(system: &str, dimension: Dimension) -> [String; 3] {
    match (system, dimension) {
        ("cartesian", Dimension::Planar) => {
            ["x (m)".into(), "y (m)".into(), "heading (rad)".into()]
        }
        ("polar", _) => [
            "r (m)".into(),
            "theta (rad)".into(),
            "heading - theta (rad)".into(),
        ],
        ("cartesian", _) => ["x (m)".into(), "y (m)".into(), "z (m)".into()],
        ("spherical", _) => [
            "r (m)".into(),
            "polar angle (rad)".into(),
            "azimuth (rad)".into(),
        ],
        (s, _) => {
            let axis = s.trim_start_matches("cylindrical-");
            ["r (m)".into(), "theta (rad)".into(), format!("{axis} (m)")]
        }
    }
}

/// A demonstrated pose as a point of `system` (`None` where it cannot be represented).
fn demo_point(system: &str, dimension: Dimension, p: &Pose3) -> Option<Vec<f64>> {
    let sys: System = system.parse().ok()?;
    if dimension.is_planar() {
        sys.encode2(&planar(p)).ok()
    } else {
        sys.encode3(p).ok()
    }
}

/// Paper Fig. 11: the references over phase in `cartesian`, the most selected cylindrical
/// system and `spherical` (2-D: `cartesian` and `polar`), mean and one standard deviation,
/// the demonstrations behind them, and a strip with the system selected at each phase.
fn timelines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput<'_>,
) -> DrawResult<DB> {
    let a = input.analysis;
    let titled = titled(root, &format!("{}: references over phase", a.name))?;
    let (grid, strip) = titled.split_vertically(titled.dim_in_pixel().1.saturating_sub(70));
    let systems = timeline_systems(a);
    let cells = grid.split_evenly((3, systems.len().max(1)));
    let phases: Vec<Vec<f64>> = input.demos.iter().map(TakeData::phases).collect();
    let dimension = a.dimension;
    for (col, system) in systems.iter().enumerate() {
        let Some(r) = system.parse().ok().and_then(|sys| a.reference(sys)) else {
            continue;
        };
        let demo_coords: Vec<Vec<(f64, [f64; 3])>> = input
            .demos
            .iter()
            .zip(&phases)
            .map(|(d, ph)| {
                d.samples
                    .iter()
                    .zip(ph.iter().copied())
                    .filter_map(|((_, p), s)| {
                        let pt = demo_point(system, dimension, p)?;
                        Some((s, plot_coords(system, dimension, &pt)))
                    })
                    .collect()
            })
            .collect();
        let panel = TimelinePanel {
            system,
            dimension,
            reference: r,
            demos: &demo_coords,
            trial: input.trial,
            labels: coord_labels(system, dimension),
        };
        for row in 0..3 {
            panel.draw(&cells[row * systems.len() + col], row)?;
        }
    }
    selection_strip(&strip, a, input.trial.is_some())?;
    root.present()
}

/// The systems of the timelines: Cartesian, every cylindrical system some stage selected
/// (cylindrical-z when none is), spherical; polar in 2-D. Only those with a reference.
fn timeline_systems(a: &Skill) -> Vec<&'static str> {
    let selected = |c: &str| a.precision.selected.iter().any(|s| s.name() == c);
    let mut cylinders: Vec<&str> = ["cylindrical-x", "cylindrical-y", "cylindrical-z"]
        .into_iter()
        .filter(|c| selected(c))
        .collect();
    if cylinders.is_empty() {
        cylinders.push("cylindrical-z");
    }
    let shown: Vec<&str> = if a.dimension.is_planar() {
        vec!["cartesian", "polar"]
    } else {
        std::iter::once("cartesian")
            .chain(cylinders)
            .chain(std::iter::once("spherical"))
            .collect()
    };
    shown
        .into_iter()
        .filter(|s| s.parse().is_ok_and(|sys| a.reference(sys).is_some()))
        .collect()
}

/// One column of the timelines: a system's reference and the demonstrations in its
/// coordinates.
struct TimelinePanel<'a> {
    system: &'a str,
    dimension: Dimension,
    reference: &'a crate::skill::Reference,
    /// Per take, `(phase, plotted coordinates)` per sample.
    demos: &'a [Vec<(f64, [f64; 3])>],
    trial: Option<&'a [(f64, Pose3)]>,
    labels: [String; 3],
}

impl TimelinePanel<'_> {
    /// Plotted coordinate `row` over phase in `cell`: the demonstrations (grey dots), the
    /// reference's mean (thick) and one standard deviation (thin), the replayed trial (dashed).
    fn draw<DB: DrawingBackend>(
        &self,
        cell: &DrawingArea<DB, Shift>,
        row: usize,
    ) -> DrawResult<DB> {
        let (system, dimension, r) = (self.system, self.dimension, self.reference);
        let mut mean: Vec<(f64, f64)> = r
            .phase
            .iter()
            .zip(&r.mean)
            .map(|(t, m)| (*t, plot_coords(system, dimension, m.as_slice())[row]))
            .collect();
        // Angles are shown within pi of the reference's circular mean, so that a
        // coordinate near +-pi does not jump across the panel.
        let centre = is_angle(system, dimension, row).then(|| {
            let (s, c) = mean
                .iter()
                .fold((0.0, 0.0), |(s, c), (_, v)| (s + v.sin(), c + v.cos()));
            s.atan2(c)
        });
        let wrap = |v: f64| match centre {
            Some(c) => {
                c + (v - c + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI
            }
            None => v,
        };
        for m in &mut mean {
            m.1 = wrap(m.1);
        }
        let demo_row: Vec<Vec<(f64, f64)>> = self
            .demos
            .iter()
            .map(|d| d.iter().map(|(t, c)| (*t, wrap(c[row]))).collect())
            .collect();
        let sd = self.standard_deviation(row);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (_, v) in demo_row.iter().flatten() {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        for ((_, m), s) in mean.iter().zip(&sd) {
            lo = lo.min(m - s);
            hi = hi.max(m + s);
        }
        if !(lo.is_finite() && hi.is_finite()) {
            return Ok(());
        }
        let pad = 0.05 * (hi - lo).max(1e-6);
        let mut chart = ChartBuilder::on(cell)
            .margin(6)
            .caption(
                if row == 0 {
                    system.to_string()
                } else {
                    String::new()
                },
                ("sans-serif", 16),
            )
            .x_label_area_size(if row == 2 { 30 } else { 12 })
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..1f64, (lo - pad)..(hi + pad))?;
        let yf = tick_formatter(hi - lo + 2.0 * pad);
        chart
            .configure_mesh()
            .y_labels(7)
            .y_label_formatter(&yf)
            .x_desc(if row == 2 { "phase" } else { "" })
            .y_desc(self.labels[row].as_str())
            .label_style(("sans-serif", 12))
            .draw()?;
        for d in &demo_row {
            chart.draw_series(
                d.iter()
                    .map(|p| Circle::new(*p, 1, RGBColor(170, 170, 170).filled())),
            )?;
        }
        let colour = system_colour(system);
        let upper: Vec<(f64, f64)> = mean
            .iter()
            .zip(&sd)
            .map(|((t, m), s)| (*t, m + s))
            .collect();
        let lower: Vec<(f64, f64)> = mean
            .iter()
            .zip(&sd)
            .map(|((t, m), s)| (*t, m - s))
            .collect();
        chart.draw_series(LineSeries::new(upper, colour.mix(0.5).stroke_width(1)))?;
        chart.draw_series(LineSeries::new(lower, colour.mix(0.5).stroke_width(1)))?;
        chart.draw_series(LineSeries::new(mean, colour.stroke_width(3)))?;
        if let Some(trial) = self.trial {
            // The replayed trial, clipped to the panel's range.
            let points: Vec<(f64, f64)> = trial
                .iter()
                .filter_map(|(s, p)| {
                    let pt = demo_point(system, dimension, p)?;
                    let v = wrap(plot_coords(system, dimension, &pt)[row]);
                    Some((*s, v.clamp(lo - pad, hi + pad)))
                })
                .collect();
            chart.draw_series(DashedLineSeries::new(points, 8, 5, BLACK.stroke_width(2)))?;
        }
        Ok(())
    }

    /// The reference's standard deviation of plotted coordinate `row` at each grid phase: the
    /// tangent coordinate's (spherical: the two S^2 coordinates share the angles; their mean
    /// variance is shown).
    fn standard_deviation(&self, row: usize) -> Vec<f64> {
        self.reference
            .covariance
            .iter()
            .map(|c| {
                let v = match (self.system, row) {
                    ("spherical", 1 | 2) if self.dimension == Dimension::Spatial => {
                        0.5 * (c[(1, 1)] + c[(2, 2)])
                    }
                    _ => c[(row, row)],
                };
                v.max(0.0).sqrt()
            })
            .collect()
    }
}

/// The strip of the system selected at each phase, its key to the right of it (not over it);
/// the key names the replayed trial's dashes where one is drawn.
fn selection_strip<DB: DrawingBackend>(
    strip: &DrawingArea<DB, Shift>,
    a: &Skill,
    with_trial: bool,
) -> DrawResult<DB> {
    let (bar, key) = strip.split_horizontally(strip.dim_in_pixel().0.saturating_sub(230));
    let mut chart = ChartBuilder::on(&bar)
        .margin(6)
        .x_label_area_size(25)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..1f64, 0f64..1f64)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .y_labels(0)
        .x_desc("phase (selected system)")
        .label_style(("sans-serif", 12))
        .draw()?;
    let p = &a.precision.phase;
    for (i, s) in a.precision.selected.iter().enumerate() {
        let x0 = if i == 0 { 0.0 } else { 0.5 * (p[i - 1] + p[i]) };
        let x1 = if i + 1 == p.len() {
            1.0
        } else {
            0.5 * (p[i] + p[i + 1])
        };
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x0, 0.0), (x1, 1.0)],
            system_colour(s.name()).filled(),
        )))?;
    }
    let mut seen: Vec<&str> = Vec::new();
    for s in &a.precision.selected {
        if !seen.contains(&s.name()) {
            seen.push(s.name());
        }
    }
    for (k, s) in seen.iter().enumerate() {
        let y = 10 + 18 * k as i32;
        key.draw(&Rectangle::new(
            [(12, y), (26, y + 12)],
            system_colour(s).filled(),
        ))?;
        key.draw(&Text::new(s.to_string(), (32, y), ("sans-serif", 13)))?;
    }
    if with_trial {
        let y = 10 + 18 * seen.len() as i32;
        key.draw(&PathElement::new(
            vec![(12, y + 6), (26, y + 6)],
            BLACK.stroke_width(2),
        ))?;
        key.draw(&Text::new(
            "replayed trial (dashed)".to_string(),
            (32, y),
            ("sans-serif", 13),
        ))?;
    }
    Ok(())
}

/// Points `Exp_mu(L u)` of a stage's Gaussian in `system`, for the unit directions `u` over its
/// `dimension` position coordinates (orientation coordinates at 0), `Sigma_pos = L L^T` the
/// position block of `cov`: its one-standard-deviation shell, as points of the system's
/// manifold. Empty when the system or the factor is unavailable.
fn shell_points(
    system: &str,
    dimension: Dimension,
    mean: &[f64],
    cov: &nalgebra::DMatrix<f64>,
    directions: impl Iterator<Item = Vec<f64>>,
) -> (Option<System>, Vec<Vec<f64>>) {
    use crate::manifold::Manifold;
    let Ok(sys) = system.parse::<System>() else {
        return (None, Vec::new());
    };
    let Ok(m) = sys.manifold(dimension) else {
        return (None, Vec::new());
    };
    let d = dimension.get();
    let pos = cov.view((0, 0), (d, d)).into_owned() + nalgebra::DMatrix::identity(d, d) * 1e-12;
    let Some(chol) = pos.cholesky() else {
        return (None, Vec::new());
    };
    let l = chol.l();
    let points = directions
        .map(|u| {
            let c = &l * nalgebra::DVector::from_vec(u);
            let mut coords = vec![0.0; m.dim()];
            coords[..d].copy_from_slice(c.as_slice());
            m.exp_coords(mean, &coords)
        })
        .collect();
    (Some(sys), points)
}

/// The one-standard-deviation shell of a 3-D stage's Gaussian in its own system, mapped back
/// to Cartesian positions ([`shell_points`] over a 24 x 48 grid of directions).
pub(super) fn shell(
    system: &str,
    mean: &[f64],
    cov: &nalgebra::DMatrix<f64>,
) -> Vec<nalgebra::Vector3<f64>> {
    let directions = (0..24).flat_map(|i| {
        let polar = std::f64::consts::PI * (i as f64 + 0.5) / 24.0;
        (0..48).map(move |j| {
            let az = 2.0 * std::f64::consts::PI * j as f64 / 48.0;
            vec![polar.sin() * az.cos(), polar.sin() * az.sin(), polar.cos()]
        })
    });
    let (Some(sys), points) = shell_points(system, Dimension::Spatial, mean, cov, directions)
    else {
        return Vec::new();
    };
    points
        .iter()
        .filter_map(|p| sys.decode3(p).ok().map(|p| p.position))
        .collect()
}

/// Paper Fig. 6 and 8: each stage's Gaussian in its selected system, mapped back into the
/// Cartesian x-y and x-z planes, over the demonstrations.
fn ellipses<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput<'_>,
) -> DrawResult<DB> {
    let a = input.analysis;
    let titled = titled(
        root,
        &format!(
            "{}: stage Gaussians (1 sd) in their systems, in Cartesian space",
            a.name
        ),
    )?;
    let shells: Vec<(usize, &str, Vec<nalgebra::Vector3<f64>>)> = a
        .stages
        .iter()
        .filter_map(|s| {
            let f = s.fit(s.selected)?;
            Some((
                s.index,
                s.selected.name(),
                shell(s.selected.name(), f.mean.as_slice(), &f.covariance),
            ))
        })
        .collect();
    let (key, body) = titled.split_vertically(KEY_HEIGHT);
    stage_key(&key, a)?;
    for (panel, (axis, label)) in body
        .split_evenly((1, 2))
        .iter()
        .zip([(1usize, "y (m)"), (2usize, "z (m)")])
    {
        let all = input
            .demos
            .iter()
            .flat_map(|d| d.samples.iter())
            .map(|(_, p)| p.position)
            .chain(shells.iter().flat_map(|s| s.2.iter().copied()));
        let mut chart = plane_chart(panel, all, axis, "x (m)", label)?;
        for d in input.demos {
            chart.draw_series(d.samples.iter().map(|(_, p)| {
                Circle::new(
                    (p.position.x, p.position[axis]),
                    1,
                    RGBColor(160, 160, 160).filled(),
                )
            }))?;
        }
        for (i, _, pts) in &shells {
            let colour = stage_colour(*i);
            chart.draw_series(
                pts.iter()
                    .map(|p| Circle::new((p.x, p[axis]), 1, colour.mix(0.35).filled())),
            )?;
        }
    }
    root.present()
}

/// The one-standard-deviation ellipse of a planar stage's Gaussian in its own system, mapped
/// back to poses ([`shell_points`] over 97 directions closing the circle).
pub(super) fn planar_ellipse(
    system: &str,
    mean: &[f64],
    cov: &nalgebra::DMatrix<f64>,
) -> Vec<Pose2> {
    let directions = (0..=96).map(|i| {
        let a = std::f64::consts::TAU * i as f64 / 96.0;
        vec![a.cos(), a.sin()]
    });
    let (Some(sys), points) = shell_points(system, Dimension::Planar, mean, cov, directions) else {
        return Vec::new();
    };
    points.iter().filter_map(|p| sys.decode2(p).ok()).collect()
}

/// Paper Fig. 6 and 8 for planar analyses: each stage's Gaussian as a one-standard-deviation
/// ellipse, in the Cartesian plane (left) and in polar coordinates theta-r (right), over the
/// demonstrations. Solid: the stage's selected system; dashed-thin: the other candidate,
/// mapped into the same plane, so that one sees which fits the data's shape.
fn planar_ellipses<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput<'_>,
) -> DrawResult<DB> {
    let a = input.analysis;
    let titled = titled(
        root,
        &format!(
            "{}: stage Gaussians (1 sd), Cartesian plane and polar coordinates",
            a.name
        ),
    )?;
    let curves = ellipse_curves(a);
    let demos: Vec<Vec<Pose2>> = input
        .demos
        .iter()
        .map(|d| d.samples.iter().map(|(_, p)| planar(p)).collect())
        .collect();
    let panels = titled.split_evenly((1, 2));
    for (panel, plane) in panels.iter().zip([Plane::Cartesian, Plane::Polar]) {
        plane_panel(panel, plane, a, &demos, &curves)?;
    }
    root.present()
}

/// A stage's Gaussian in one candidate system, as a planar ellipse.
struct EllipseCurve<'a> {
    stage: usize,
    system: &'a str,
    selected: bool,
    /// The one-standard-deviation ellipse's poses.
    poses: Vec<Pose2>,
}

/// The ellipse of every fitted candidate of every stage.
fn ellipse_curves(a: &Skill) -> Vec<EllipseCurve<'_>> {
    let mut curves = Vec::new();
    for s in &a.stages {
        for c in &s.candidates {
            if let Some(f) = &c.fit {
                curves.push(EllipseCurve {
                    stage: s.index,
                    system: c.system.name(),
                    selected: c.system == s.selected,
                    poses: planar_ellipse(c.system.name(), f.mean.as_slice(), &f.covariance),
                });
            }
        }
    }
    curves
}

/// The two planes of the planar ellipses figure.
#[derive(Clone, Copy, PartialEq)]
enum Plane {
    /// x-y.
    Cartesian,
    /// theta-r, where theta wraps at pi.
    Polar,
}

impl Plane {
    /// A pose's point in the plane (`None` at the polar origin).
    fn project(self, p: &Pose2) -> Option<(f64, f64)> {
        match self {
            Plane::Cartesian => Some((p.position.x, p.position.y)),
            Plane::Polar => {
                let r = p.position.norm();
                (r > crate::coords::MIN_RADIUS).then(|| (p.position.y.atan2(p.position.x), r))
            }
        }
    }

    /// The axes' labels.
    fn labels(self) -> (&'static str, &'static str) {
        match self {
            Plane::Cartesian => ("x (m)", "y (m)"),
            Plane::Polar => ("theta (rad)", "r (m)"),
        }
    }

    /// A curve's points in the plane, split where theta wraps (jumps by more than pi).
    fn pieces(self, poses: &[Pose2]) -> Vec<Vec<(f64, f64)>> {
        let mut pieces: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for xy in poses.iter().filter_map(|p| self.project(p)) {
            if let Some(last) = pieces.last().and_then(|p| p.last())
                && self == Plane::Polar
                && (xy.0 - last.0).abs() > std::f64::consts::PI
            {
                pieces.push(Vec::new());
            }
            if let Some(p) = pieces.last_mut() {
                p.push(xy);
            }
        }
        pieces
    }
}

/// One panel of the planar ellipses figure: the demonstrations coloured by stage, every
/// candidate's ellipse (the selected thick), the legend in the Cartesian panel.
fn plane_panel<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    plane: Plane,
    a: &Skill,
    demos: &[Vec<Pose2>],
    curves: &[EllipseCurve<'_>],
) -> DrawResult<DB> {
    let (mut xlo, mut xhi, mut ylo, mut yhi) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in demos
        .iter()
        .flatten()
        .chain(curves.iter().flat_map(|c| c.poses.iter()))
        .filter_map(|p| plane.project(p))
    {
        xlo = xlo.min(x);
        xhi = xhi.max(x);
        ylo = ylo.min(y);
        yhi = yhi.max(y);
    }
    if !(xlo.is_finite() && ylo.is_finite()) {
        (xlo, xhi, ylo, yhi) = (-1.0, 1.0, -1.0, 1.0);
    }
    let (px, py) = (0.05 * (xhi - xlo).max(1e-3), 0.05 * (yhi - ylo).max(1e-3));
    let mut chart = ChartBuilder::on(panel)
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d((xlo - px)..(xhi + px), (ylo - py)..(yhi + py))?;
    let (xd, yd) = plane.labels();
    chart
        .configure_mesh()
        .x_desc(xd)
        .y_desc(yd)
        .label_style(("sans-serif", 14))
        .draw()?;
    for (d, poses) in demos.iter().enumerate() {
        let stages = a
            .assignments
            .get(d)
            .map(|x| x.stage.as_slice())
            .unwrap_or(&[]);
        chart.draw_series(poses.iter().zip(stages).filter_map(|(p, s)| {
            let (x, y) = plane.project(p)?;
            Some(Circle::new((x, y), 2, stage_colour(*s).mix(0.4).filled()))
        }))?;
    }
    for c in curves {
        let colour = stage_colour(c.stage);
        let style = if c.selected {
            colour.stroke_width(3)
        } else {
            colour.mix(0.6).stroke_width(1)
        };
        for (i, piece) in plane.pieces(&c.poses).into_iter().enumerate() {
            let series = chart.draw_series(LineSeries::new(piece, style))?;
            if i == 0 && plane == Plane::Cartesian {
                series
                    .label(format!(
                        "stage {}: {}{}",
                        c.stage,
                        c.system,
                        if c.selected { " (selected)" } else { "" }
                    ))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], style));
            }
        }
    }
    if plane == Plane::Cartesian {
        legend(&mut chart, SeriesLabelPosition::LowerLeft, 0.8, 12)?;
    }
    Ok(())
}

/// Writes `timelines` (SVG and PNG) into `dir`; returns the files.
pub(super) fn write_timelines(dir: &Path, input: &FigureInput<'_>) -> Result<Vec<PathBuf>> {
    register_font();
    let mut files = Vec::new();
    render!(files, dir, "timelines", (1400, 960), timelines(input));
    Ok(files)
}

/// Writes the figures into `dir` (created if missing); returns the files. The four figures
/// are drawn in parallel (each is the same bytes whichever thread draws it); the files and the
/// first error are in the order below.
pub fn write_figures(dir: &Path, input: &FigureInput<'_>) -> Result<Vec<PathBuf>> {
    prepare(dir)?;
    let determinants_and_demonstrations = || -> Result<Vec<PathBuf>> {
        let mut files = Vec::new();
        render!(
            files,
            dir,
            "determinants",
            (1000, 560),
            determinants(input.analysis)
        );
        render!(
            files,
            dir,
            "demonstrations",
            (1200, 560),
            demonstrations(input)
        );
        Ok(files)
    };
    let ellipses_figure = || -> Result<Vec<PathBuf>> {
        let mut files = Vec::new();
        if input.analysis.dimension == Dimension::Spatial {
            render!(files, dir, "ellipses", (1200, 560), ellipses(input));
        } else {
            render!(files, dir, "ellipses", (1300, 600), planar_ellipses(input));
        }
        Ok(files)
    };
    let (timelines, (first, ellipses)) = rayon::join(
        || write_timelines(dir, input),
        || rayon::join(determinants_and_demonstrations, ellipses_figure),
    );
    let mut files = first?;
    files.extend(timelines?);
    files.extend(ellipses?);
    Ok(files)
}
