//! The page of a comparison (`geomimic compare --out DIR`): `compare.html`, self-contained like
//! a bundle's page: the verdict, the difference table, success bars of both bundles side by
//! side and the overlaid trajectories of the worst trial pairs (inline SVG).

use std::fmt::Write as _;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::bundle::{STYLE, esc};
use super::figures::{DrawResult, legend, plane_chart, register_font, titled};
use crate::compare::{Comparison, TrialPair, strategy_label};
use crate::error::{Error, Result};
use crate::replay::sweep::SuccessCount;

const BASELINE: RGBColor = RGBColor(31, 119, 180);
const CANDIDATE: RGBColor = RGBColor(255, 127, 14);

fn svg_error(e: impl std::fmt::Display) -> Error {
    Error::Figure {
        path: "compare.html".into(),
        source: e.to_string().into(),
    }
}

/// Success of both bundles per strategy as grouped bars.
fn success_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    baseline: &[SuccessCount],
    candidate: &[SuccessCount],
) -> DrawResult<DB> {
    let area = titled(root, "successful trials: baseline and candidate")?;
    let n = baseline.len().max(1);
    let top = baseline
        .iter()
        .chain(candidate)
        .map(|c| c.trials)
        .max()
        .unwrap_or(1)
        .max(1) as f64;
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
        .label_style(("sans-serif", 14))
        .draw()?;
    for (k, b) in baseline.iter().enumerate() {
        let c = candidate.iter().find(|c| c.strategy == b.strategy);
        let x = k as f64;
        chart.draw_series([Rectangle::new(
            [(x + 0.12, 0.0), (x + 0.48, b.successes as f64)],
            BASELINE.filled(),
        )])?;
        if let Some(c) = c {
            chart.draw_series([Rectangle::new(
                [(x + 0.52, 0.0), (x + 0.88, c.successes as f64)],
                CANDIDATE.filled(),
            )])?;
        }
        let label = format!(
            "{} {}/{} -> {}",
            b.strategy,
            b.successes,
            b.trials,
            c.map_or("-".into(), |c| format!("{}/{}", c.successes, c.trials))
        );
        chart.draw_series([Text::new(
            label,
            (x + 0.05, -top * 0.06),
            ("sans-serif", 12).into_font(),
        )])?;
    }
    chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
        .label("baseline")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 10, y + 5)], BASELINE.filled()));
    chart
        .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
        .label("candidate")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 10, y + 5)], CANDIDATE.filled()));
    legend(&mut chart, SeriesLabelPosition::UpperRight, 0.9, 13)?;
    root.present()
}

/// One row per pair: the tool centre point of both trials in the x-y and x-z planes.
fn trajectories<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    pairs: &[&TrialPair],
) -> DrawResult<DB> {
    let area = titled(
        root,
        "largest deviations: baseline (blue) and candidate (orange), world frame",
    )?;
    let rows = area.split_evenly((pairs.len().max(1), 2));
    for (r, pair) in pairs.iter().enumerate() {
        for (c, (axis, label)) in [(1usize, "y (m)"), (2usize, "z (m)")].iter().enumerate() {
            let cell = &rows[r * 2 + c];
            let all = pair
                .baseline
                .pose
                .iter()
                .chain(&pair.candidate.pose)
                .map(|p| p.position);
            let mut chart = plane_chart(cell, all, *axis, "x (m)", label)?;
            for (track, colour) in [(&pair.baseline, BASELINE), (&pair.candidate, CANDIDATE)] {
                chart.draw_series(LineSeries::new(
                    track.pose.iter().map(|p| (p.position.x, p.position[*axis])),
                    colour.stroke_width(2),
                ))?;
            }
            if c == 0 {
                cell.draw(&Text::new(
                    format!("{} {}", strategy_label(pair.strategy), pair.name),
                    (70, 12),
                    ("sans-serif", 15).into_font(),
                ))?;
            }
        }
    }
    root.present()
}

fn svg<F>(size: (u32, u32), draw: F) -> Result<String>
where
    F: for<'a> FnOnce(&DrawingArea<SVGBackend<'a>, Shift>) -> DrawResult<SVGBackend<'a>>,
{
    register_font();
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        draw(&root).map_err(svg_error)?;
    }
    Ok(text)
}

/// `compare.html`: the verdict, the differences, success bars (bundles) and the worst three
/// trial pairs overlaid. `success` is `(baseline, candidate)` for bundles.
pub fn compare_html(
    title: &str,
    c: &Comparison,
    success: Option<(&[SuccessCount], &[SuccessCount])>,
    pairs: &[TrialPair],
) -> Result<String> {
    let mut o = String::new();
    let _ = write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>geomimic compare: {t}</title>\n<style>{STYLE}.bad{{color:#b00;font-weight:600}}\
         </style>\n</head>\n<body>\n<h1>{t}</h1>\n",
        t = esc(title)
    );
    let _ = write!(
        o,
        "<p id=\"verdict\" class=\"{}\">Verdict: <strong>{}</strong>",
        if c.verdict == crate::compare::Verdict::Regression {
            "bad"
        } else {
            ""
        },
        c.verdict.name()
    );
    if let Some(f) = &c.first_difference {
        let _ = write!(
            o,
            "; first difference <code>{}</code>: {} → {}",
            esc(&f.field),
            esc(&f.baseline.to_string()),
            esc(&f.candidate.to_string())
        );
    }
    let _ = writeln!(o, "</p>");
    let _ = writeln!(
        o,
        "<h2>Differences</h2>\n<table>\n<tr><th>field</th><th>baseline</th><th>candidate</th>\
         <th>test</th><th>tolerance</th><th>p</th><th>regression</th></tr>"
    );
    for d in &c.differences {
        let _ = writeln!(
            o,
            "<tr{}><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td></tr>",
            if d.regression { " class=\"bad\"" } else { "" },
            esc(&d.field),
            esc(&d.baseline.to_string()),
            esc(&d.candidate.to_string()),
            esc(&d.test),
            d.tolerance.map_or("-".into(), |t| t.to_string()),
            d.p_value.map_or("-".into(), |p| format!("{p:.4}")),
            if d.regression { "yes" } else { "no" }
        );
    }
    let _ = writeln!(o, "</table>");
    if let Some((b, cand)) = success {
        let _ = writeln!(
            o,
            "<h2>Success</h2>\n<figure data-figure=\"success\">\n{}\n</figure>",
            svg((900, 420), |r| success_bars(r, b, cand))?
        );
    }
    let mut worst: Vec<(&TrialPair, f64)> = pairs
        .iter()
        .filter_map(|p| {
            c.trials
                .iter()
                .find(|t| t.strategy == p.strategy && t.trial == p.name)
                .map(|t| (p, t.max_m))
        })
        .collect();
    worst.sort_by(|a, b| b.1.total_cmp(&a.1));
    let shown: Vec<&TrialPair> = worst.iter().take(3).map(|(p, _)| *p).collect();
    if !shown.is_empty() {
        let _ = writeln!(
            o,
            "<h2>Trials</h2>\n<figure data-figure=\"trajectories\">\n{}\n</figure>",
            svg((1100, 60 + 330 * shown.len() as u32), |r| trajectories(
                r, &shown
            ))?
        );
    }
    let _ = writeln!(
        o,
        "<table>\n<tr><th>strategy</th><th>trial</th><th>rms (m)</th><th>max (m)</th>\
         <th>rms (deg)</th><th>first exceeded (s)</th></tr>"
    );
    for t in &c.trials {
        let _ = writeln!(
            o,
            "<tr><td>{}</td><td>{}</td><td>{:.4}</td><td>{:.4}</td><td>{:.2}</td><td>{}</td></tr>",
            strategy_label(t.strategy),
            esc(&t.trial),
            t.rms_m,
            t.max_m,
            t.rms_deg,
            t.first_exceeded_s.map_or("-".into(), |s| format!("{s:.2}"))
        );
    }
    let _ = writeln!(o, "</table>\n</body>\n</html>");
    Ok(o)
}
