//! The replay figures (paper Fig. 7b, 11, 12, 14, 17), drawn from the recorded trials of a
//! bundle ([`crate::replay::runs`]): `replay` (every recorded trial of each strategy in the
//! object frame, the approach axis as arrows, the object drawn), `perturbation` (pushed trials
//! solid, their unperturbed twins dashed, the push marked) and `timelines` with the first
//! recorded `optimal` trial dashed over phase.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::figures::{
    DrawResult, FigureInput, figure_error, legend, plane_chart, prepare, titled, titled_lines,
    write_timelines,
};
use crate::coords::{Dimension, Pose3};
use crate::error::Result;
use crate::object::Shape;
use crate::replay::runs::RecordedRun;
use crate::replay::sweep::SuccessCount;
use crate::skill::{Skill, Strategy, TakeData};

const SUCCESS: RGBColor = RGBColor(44, 160, 44);
const FAILURE: RGBColor = RGBColor(214, 39, 40);
const PUSH: RGBColor = RGBColor(0, 190, 220);
/// Length of the drawn approach axis, metres.
const ARROW: f64 = 0.04;
/// An arrow every this many samples (and at the last one).
const ARROW_EVERY: usize = 40;

/// The planes of the panels: (horizontal axis, vertical axis, labels).
fn planes(dimension: Dimension) -> Vec<(usize, usize, &'static str, &'static str)> {
    if dimension.is_planar() {
        vec![(0, 1, "x (m)", "y (m)")]
    } else {
        vec![
            (0, 1, "x (m)", "y (m)"),
            (0, 2, "x (m)", "z (m)"),
            (1, 2, "y (m)", "z (m)"),
        ]
    }
}

/// The object's outline in the plane of axes `(a, b)`: a closed polyline.
fn outline(shape: &Shape, a: usize, b: usize) -> Vec<(f64, f64)> {
    let circle = |r: f64| -> Vec<(f64, f64)> {
        (0..=72)
            .map(|i| {
                let t = i as f64 / 72.0 * std::f64::consts::TAU;
                (r * t.cos(), r * t.sin())
            })
            .collect()
    };
    let rect = |u: f64, v: f64| vec![(-u, -v), (u, -v), (u, v), (-u, v), (-u, -v)];
    match *shape {
        Shape::Sphere { radius } => circle(radius),
        Shape::Cylinder { radius, height } => {
            if b == 2 {
                rect(radius, 0.5 * height)
            } else {
                circle(radius)
            }
        }
        Shape::Box { half } => rect(half[a], half[b]),
        Shape::None => Vec::new(),
    }
}

/// The gripper's approach axis (its z) in the object frame.
fn approach(p: &Pose3) -> nalgebra::Vector3<f64> {
    p.orientation * nalgebra::Vector3::z()
}

/// One row of panels: `runs` in each plane, with the object.
fn panel_row<DB: DrawingBackend>(
    cells: &[DrawingArea<DB, Shift>],
    dimension: Dimension,
    shape: Option<&Shape>,
    runs: &[&RecordedRun],
    extent: &[nalgebra::Vector3<f64>],
    dashed_twins: bool,
) -> DrawResult<DB> {
    for (cell, (a, b, la, lb)) in cells.iter().zip(planes(dimension)) {
        let pts = extent
            .iter()
            .map(|p| nalgebra::Vector3::new(p[a], p[b], p[b]));
        let mut chart = plane_chart(cell, pts, 1, la, lb)?;
        if let Some(s) = shape {
            chart.draw_series(LineSeries::new(outline(s, a, b), BLACK.stroke_width(2)))?;
        }
        // Twins over their pushed runs, so that the dashes show.
        let mut ordered: Vec<&&RecordedRun> = runs.iter().collect();
        ordered.sort_by_key(|r| !r.perturbed);
        for run in ordered {
            let colour = if dashed_twins {
                if run.perturbed { FAILURE } else { BLACK }
            } else if run.success {
                SUCCESS
            } else {
                FAILURE
            };
            let path: Vec<(f64, f64)> = run
                .samples
                .iter()
                .map(|s| (s.ee_object.position[a], s.ee_object.position[b]))
                .collect();
            if dashed_twins && !run.perturbed {
                chart.draw_series(DashedLineSeries::new(path, 6, 4, colour.stroke_width(2)))?;
            } else {
                chart.draw_series(LineSeries::new(path, colour.stroke_width(2)))?;
            }
            let last = run.samples.len().saturating_sub(1);
            for (i, s) in run.samples.iter().enumerate() {
                if i % ARROW_EVERY != 0 && i != last {
                    continue;
                }
                let p = s.ee_object.position;
                let z = approach(&s.ee_object) * ARROW;
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(p[a], p[b]), (p[a] + z[a], p[b] + z[b])],
                    colour.mix(0.7).stroke_width(if i == last { 3 } else { 1 }),
                )))?;
            }
            if dashed_twins && run.perturbed {
                chart.draw_series(run.samples.iter().filter(|s| s.pushed).map(|s| {
                    Circle::new(
                        (s.ee_object.position[a], s.ee_object.position[b]),
                        3,
                        PUSH.filled(),
                    )
                }))?;
            }
        }
    }
    Ok(())
}

/// Every position a set of runs visits plus the object's extent.
fn extent(runs: &[&RecordedRun], shape: Option<&Shape>) -> Vec<nalgebra::Vector3<f64>> {
    let mut pts: Vec<nalgebra::Vector3<f64>> = runs
        .iter()
        .flat_map(|r| r.samples.iter().map(|s| s.ee_object.position))
        .collect();
    if let Some(s) = shape {
        let h = nalgebra::Vector3::from_fn(|i, _| s.half_extent(&nalgebra::Vector3::ith(i, 1.0)));
        pts.push(h);
        pts.push(-h);
    }
    pts
}

/// The rows of a figure: each strategy of `order` with its runs: the unpushed ones (`pushed`
/// false), or all of a strategy that has a pushed run (`pushed` true).
fn rows<'a>(
    order: &'a [Strategy],
    runs: &'a [RecordedRun],
    pushed: bool,
) -> Vec<(&'a Strategy, Vec<&'a RecordedRun>)> {
    order
        .iter()
        .map(|s| {
            let mine: Vec<&RecordedRun> = runs
                .iter()
                .filter(|r| &r.strategy == s && (pushed || !r.perturbed))
                .collect();
            (s, mine)
        })
        .filter(|(_, r)| {
            if pushed {
                r.iter().any(|x| x.perturbed)
            } else {
                !r.is_empty()
            }
        })
        .collect()
}

/// Paper Fig. 12 (`pushed` false): each strategy's unpushed recorded trials in the object frame,
/// green for a success, red for a failure; Fig. 7b, 14, 17 (`pushed` true): pushed trials (red,
/// the push in cyan) over their unpushed twins (black, dashed). One row per strategy.
fn trials_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    skill: &Skill,
    order: &[Strategy],
    runs: &[RecordedRun],
    pushed: bool,
) -> DrawResult<DB> {
    let shape = Shape::from_spec(&skill.object).ok();
    let title: [&str; 2] = if pushed {
        [
            "pushed trials (solid, push in cyan)",
            "and their unpushed twins (dashed)",
        ]
    } else {
        [
            "recorded trials in the object frame",
            "green: success, red: failure; lines: approach axis",
        ]
    };
    let area = titled_lines(root, &[&skill.name, title[0], title[1]])?;
    let rows = rows(order, runs, pushed);
    let all: Vec<&RecordedRun> = rows.iter().flat_map(|(_, r)| r.iter().copied()).collect();
    let ext = extent(&all, shape.as_ref());
    let cols = planes(skill.dimension).len();
    let bands = area.split_evenly((rows.len().max(1), 1));
    for (band, (strategy, rs)) in bands.iter().zip(&rows) {
        let (label, body) = band.split_horizontally(110);
        let middle = (band.dim_in_pixel().1 / 2) as i32;
        label.draw(&Text::new(strategy.name(), (6, middle), ("sans-serif", 16)))?;
        if !pushed {
            let ok = rs.iter().filter(|r| r.success).count();
            label.draw(&Text::new(
                format!("{ok}/{} ok", rs.len()),
                (6, middle + 20),
                ("sans-serif", 13),
            ))?;
        }
        let cells = body.split_evenly((1, cols));
        panel_row(&cells, skill.dimension, shape.as_ref(), rs, &ext, pushed)?;
        if let (true, Some(cell)) = (pushed, cells.first()) {
            // A legend in the first panel of the row.
            let mut chart = ChartBuilder::on(cell)
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(55)
                .build_cartesian_2d(0f64..1f64, 0f64..1f64)?;
            for (name, colour) in [("pushed", FAILURE), ("twin", BLACK), ("push", PUSH)] {
                chart
                    .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
                    .label(name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
                    });
            }
            legend(&mut chart, SeriesLabelPosition::UpperRight, 0.8, 12)?;
        }
    }
    root.present()
}

/// Writes `replay` (and `perturbation` when a run was pushed, and `timelines` with the first
/// recorded `optimal` trial over phase) into `dir`, from `runs` (as [`read_runs`] gives
/// them); `order` is the strategies' column order. Returns the files.
///
/// [`read_runs`]: crate::replay::runs::read_runs
pub fn write_replay_figures(
    dir: &Path,
    skill: &Skill,
    demos: &[TakeData],
    order: &[Strategy],
    runs: &[RecordedRun],
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    if runs.is_empty() {
        return Ok(files);
    }
    prepare(dir)?;
    let cols = planes(skill.dimension).len() as u32;
    let size = |pushed: bool| {
        let n = rows(order, runs, pushed).len().max(1) as u32;
        (110 + 380 * cols, 60 + 300 * n)
    };
    render!(
        files,
        dir,
        "replay",
        size(false),
        trials_figure(skill, order, runs, false)
    );
    if runs.iter().any(|r| r.perturbed) {
        render!(
            files,
            dir,
            "perturbation",
            size(true),
            trials_figure(skill, order, runs, true)
        );
    }
    let first = runs
        .iter()
        .filter(|r| r.strategy == Strategy::Optimal && !r.perturbed)
        .min_by_key(|r| r.trial);
    if let Some(run) = first {
        let trial: Vec<(f64, Pose3)> = run.samples.iter().map(|s| (s.phase, s.ee_object)).collect();
        files.extend(write_timelines(
            dir,
            &FigureInput {
                analysis: skill,
                demos,
                trial: Some(&trial),
            },
        )?);
    }
    Ok(files)
}

/// The success figure (paper Table 4 as bars): successes of each strategy out of its trials.
fn success_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    name: &str,
    counts: &[SuccessCount],
) -> DrawResult<DB> {
    let area = titled(root, &format!("{name}: successful trials per strategy"))?;
    let n = counts.len().max(1);
    let top = counts.iter().map(|c| c.trials).max().unwrap_or(1).max(1) as f64;
    let mut chart = ChartBuilder::on(&area)
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..n as f64, 0f64..top * 1.12)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc("successful trials")
        // Whole trials only: no repeated `2, 2` from rounding ticks at 1.5 and 2.
        .y_labels((top as usize + 1).min(11))
        .y_label_formatter(&|v| {
            if (v - v.round()).abs() < 1e-9 {
                format!("{v:.0}")
            } else {
                String::new()
            }
        })
        .label_style(("sans-serif", 14))
        .draw()?;
    let centred = |size: u32, v: plotters::style::text_anchor::VPos| {
        ("sans-serif", size).into_font().into_text_style(&area).pos(
            plotters::style::text_anchor::Pos::new(plotters::style::text_anchor::HPos::Center, v),
        )
    };
    for (i, c) in counts.iter().enumerate() {
        let (strategy, ok, trials) = (c.strategy, c.successes, c.trials);
        let x0 = i as f64 + 0.15;
        let x1 = i as f64 + 0.85;
        let colour = super::figures::strategy_colour(strategy);
        chart.draw_series(std::iter::once(Rectangle::new(
            [(x0, 0.0), (x1, ok as f64)],
            colour.filled(),
        )))?;
        let (x, y) = chart.backend_coord(&(i as f64 + 0.5, ok as f64));
        // Backend coordinates: drawn on the root area.
        root.draw(&Text::new(
            format!("{ok}/{trials}"),
            (x, y - 4),
            centred(15, plotters::style::text_anchor::VPos::Bottom),
        ))?;
        let (x, y) = chart.backend_coord(&(i as f64 + 0.5, 0.0));
        root.draw(&Text::new(
            strategy.name(),
            (x, y + 6),
            centred(14, plotters::style::text_anchor::VPos::Top),
        ))?;
    }
    root.present()
}

/// Writes `success` (SVG and PNG) into `dir`: `(strategy, successes, trials)` in column order.
pub fn write_success_figure(
    dir: &Path,
    name: &str,
    counts: &[SuccessCount],
) -> Result<Vec<PathBuf>> {
    prepare(dir)?;
    let mut files = Vec::new();
    let width = 160 + 120 * counts.len().max(1) as u32;
    render!(
        files,
        dir,
        "success",
        (width, 460),
        success_figure(name, counts)
    );
    Ok(files)
}
