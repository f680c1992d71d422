//! The shared-control figure (paper Fig. 19): the first switching trial's path seen from above with the
//! objects, their references and the guides' stiffness directions, and its recognised object
//! and distance over time.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::figures::{DrawResult, PlaneChart, figure_error, legend, prepare, titled};
use crate::error::Result;
use crate::object::Shape;
use crate::shared_control::summary::GuideSummary;
use crate::shared_control::{GuideObject, GuideRun, Stiffness};

/// One colour per object.
fn object_colour(i: usize) -> RGBColor {
    [
        RGBColor(214, 39, 40),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
    ][i % 4]
}

const NONE: RGBColor = RGBColor(150, 150, 150);
/// A stiffness of this many N/cm is drawn this long (m).
const STIFFNESS_SCALE: f64 = 0.004;

/// The footprint outline of an object (world x-y).
fn footprint(o: &GuideObject<'_>) -> Vec<(f64, f64)> {
    let c = o.world_t_object.position;
    let local: Vec<nalgebra::Vector3<f64>> = match o.shape {
        Shape::Sphere { radius } | Shape::Cylinder { radius, .. } => (0..=72)
            .map(|i| {
                let t = i as f64 / 72.0 * std::f64::consts::TAU;
                nalgebra::Vector3::new(radius * t.cos(), radius * t.sin(), 0.0)
            })
            .collect(),
        Shape::Box { half } => [
            (-1.0, -1.0),
            (1.0, -1.0),
            (1.0, 1.0),
            (-1.0, 1.0),
            (-1.0, -1.0),
        ]
        .iter()
        .map(|(a, b)| nalgebra::Vector3::new(a * half[0], b * half[1], 0.0))
        .collect(),
        Shape::None => Vec::new(),
    };
    local
        .iter()
        .map(|p| {
            let w = o.world_t_object.orientation * p;
            (c.x + w.x, c.y + w.y)
        })
        .collect()
}

fn guide_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    objects: &[GuideObject<'_>],
    frames: &[String],
    index: usize,
    run: &GuideRun,
    twin: &GuideRun,
    stiffness: &[Stiffness],
) -> DrawResult<DB> {
    let area = titled(
        root,
        &format!(
            "Shared control, trial {index}: the operator heads to {}",
            run.plan
                .goals
                .iter()
                .map(|g| frames[g.object].as_str())
                .collect::<Vec<_>>()
                .join(", then ")
        ),
    )?;
    let (left, right) = area.split_horizontally(560);
    top_view(&left, objects, frames, run, twin, stiffness)?;
    let (upper, lower) = right.split_vertically(240);
    let t1 = run.samples.last().map_or(1.0, |s| s.t).max(1e-3);
    intention_timeline(&upper, frames, objects.len(), run, t1)?;
    distance_timeline(&lower, run, t1)?;
    root.present()?;
    Ok(())
}

/// The guide figure's top view: the objects' footprints and references, the compliant twin
/// (dashed grey), the guided path coloured by the recognised object, the operator's goals
/// (crosses) and the probed stiffness directions (segments as long as the stiffness).
fn top_view<DB: DrawingBackend>(
    left: &DrawingArea<DB, Shift>,
    objects: &[GuideObject<'_>],
    frames: &[String],
    run: &GuideRun,
    twin: &GuideRun,
    stiffness: &[Stiffness],
) -> DrawResult<DB> {
    let (cx, cy, span) = top_view_square(objects, run, twin);
    let mut chart = ChartBuilder::on(left)
        .caption("From above (robot frame)", ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(
            (cx - span / 2.0)..(cx + span / 2.0),
            (cy - span / 2.0)..(cy + span / 2.0),
        )?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 12))
        .draw()?;
    for (i, o) in objects.iter().enumerate() {
        let colour = object_colour(i);
        chart
            .draw_series(LineSeries::new(footprint(o), colour.stroke_width(2)))?
            .label(format!("{} (reference thin)", frames[i]))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2))
            });
        let path: Vec<(f64, f64)> = o
            .path
            .iter()
            .map(|(_, p)| {
                let w = o.world_t_object.transform(p);
                (w.x, w.y)
            })
            .collect();
        chart.draw_series(LineSeries::new(path, colour.mix(0.5).stroke_width(1)))?;
    }
    // The compliant twin, dashed grey.
    let twin_path: Vec<(f64, f64)> = twin
        .samples
        .iter()
        .map(|s| (s.ee_world.position.x, s.ee_world.position.y))
        .collect();
    chart
        .draw_series(DashedLineSeries::new(twin_path, 4, 4, NONE.stroke_width(1)))?
        .label("without guides")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], NONE.stroke_width(1)));
    // The guided path, coloured by the recognised object.
    for w in run.samples.windows(2) {
        let colour = w[0].intention.object.map_or(NONE, object_colour);
        chart.draw_series(LineSeries::new(
            [
                (w[0].ee_world.position.x, w[0].ee_world.position.y),
                (w[1].ee_world.position.x, w[1].ee_world.position.y),
            ],
            colour.stroke_width(3),
        ))?;
    }
    chart
        .draw_series(std::iter::once(PathElement::new(
            Vec::<(f64, f64)>::new(),
            BLACK.stroke_width(3),
        )))?
        .label("with guides (colour: recognised object)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(3)));
    for g in &run.plan.goals {
        chart.draw_series(std::iter::once(Cross::new(
            (g.position[0], g.position[1]),
            6,
            object_colour(g.object).stroke_width(2),
        )))?;
    }
    stiffness_segments(&mut chart, objects, stiffness)?;
    legend(&mut chart, SeriesLabelPosition::UpperLeft, 0.8, 12)?;
    Ok(())
}

/// The square the top view shows: its centre and side, 10 % beyond the paths and the
/// references, at least 11 cm.
fn top_view_square(
    objects: &[GuideObject<'_>],
    run: &GuideRun,
    twin: &GuideRun,
) -> (f64, f64, f64) {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for s in run.samples.iter().chain(&twin.samples) {
        xs.push(s.ee_world.position.x);
        ys.push(s.ee_world.position.y);
    }
    for o in objects {
        for (_, p) in &o.path {
            let w = o.world_t_object.transform(p);
            xs.push(w.x);
            ys.push(w.y);
        }
    }
    let lo = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (x0, x1, y0, y1) = (lo(&xs), hi(&xs), lo(&ys), hi(&ys));
    let span = (x1 - x0).max(y1 - y0).max(0.1) * 1.1;
    (0.5 * (x0 + x1), 0.5 * (y0 + y1), span)
}

/// The probed stiffness directions: a segment along each, centred where it was probed, as long
/// as the stiffness (`STIFFNESS_SCALE` m per N/cm).
fn stiffness_segments<DB: DrawingBackend>(
    chart: &mut PlaneChart<'_, DB>,
    objects: &[GuideObject<'_>],
    stiffness: &[Stiffness],
) -> DrawResult<DB> {
    for st in stiffness {
        let Some(i) = objects.iter().position(|o| o.skill.name == st.object) else {
            continue;
        };
        let o = &objects[i];
        let at = o.world_t_object.transform(&nalgebra::Vector3::from(st.at));
        let u = o.world_t_object.orientation * nalgebra::Vector3::from(st.axis);
        let half = 0.5 * STIFFNESS_SCALE * st.newton_per_cm.max(0.0);
        chart.draw_series(LineSeries::new(
            [
                (at.x - u.x * half, at.y - u.y * half),
                (at.x + u.x * half, at.y + u.y * half),
            ],
            BLACK.stroke_width(2),
        ))?;
    }
    Ok(())
}

/// The recognised object over time (dots, every fifth sample) and the operator's goal (line):
/// a row for each of the `n` objects, named by `frames`, and one for none.
fn intention_timeline<DB: DrawingBackend>(
    upper: &DrawingArea<DB, Shift>,
    frames: &[String],
    n: usize,
    run: &GuideRun,
    t1: f64,
) -> DrawResult<DB> {
    let mut chart = ChartBuilder::on(upper)
        .caption(
            "Recognised object (dots) and operator's goal (line)",
            ("sans-serif", 14),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..t1, -1.5..(n as f64 - 0.5))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_labels(n + 1)
        .y_label_formatter(&|v: &f64| {
            let k = v.round();
            if (v - k).abs() > 0.01 {
                String::new()
            } else if k < 0.0 {
                "none".into()
            } else {
                frames.get(k as usize).cloned().unwrap_or_default()
            }
        })
        .label_style(("sans-serif", 12))
        .draw()?;
    chart.draw_series(LineSeries::new(
        run.samples.iter().map(|s| (s.t, s.heading_to as f64)),
        BLACK.stroke_width(1),
    ))?;
    chart.draw_series(run.samples.iter().step_by(5).map(|s| {
        let (y, c) = s
            .intention
            .object
            .map_or((-1.0, NONE), |i| (i as f64, object_colour(i)));
        Circle::new((s.t, y), 2, c.filled())
    }))?;
    Ok(())
}

/// The distance to the nearest reference over time (paper eq. 18), coloured by the recognised
/// object, with the recognition threshold.
fn distance_timeline<DB: DrawingBackend>(
    lower: &DrawingArea<DB, Shift>,
    run: &GuideRun,
    t1: f64,
) -> DrawResult<DB> {
    let dmax = run
        .samples
        .iter()
        .map(|s| s.intention.distance)
        .fold(0.0f64, f64::max)
        .max(0.2);
    let mut chart = ChartBuilder::on(lower)
        .caption(
            "Distance to the nearest reference (eq. 18)",
            ("sans-serif", 14),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(90)
        .build_cartesian_2d(0.0..t1, 0.0..dmax * 1.05)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("m")
        .label_style(("sans-serif", 12))
        .draw()?;
    for w in run.samples.windows(2) {
        let colour = w[0].intention.object.map_or(NONE, object_colour);
        chart.draw_series(LineSeries::new(
            [
                (w[0].t, w[0].intention.distance),
                (w[1].t, w[1].intention.distance),
            ],
            colour.stroke_width(2),
        ))?;
    }
    {
        let th = run.threshold;
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, th), (t1, th)],
                4,
                4,
                BLACK.stroke_width(1),
            ))?
            .label("threshold")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(1)));
        legend(&mut chart, SeriesLabelPosition::UpperRight, 0.8, 12)?;
    }
    Ok(())
}

/// Writes `guide.svg` and `guide.png` into `dir`: the first trial in which the operator
/// switches objects (else the first) with the guides, and its compliant twin. Nothing for no
/// trials.
pub fn write_guide_figure(
    dir: &Path,
    objects: &[GuideObject<'_>],
    frames: &[String],
    runs: &[(GuideRun, GuideRun)],
    stiffness: &[Stiffness],
) -> Result<Vec<PathBuf>> {
    // The first trial in which the operator switches objects (as in the paper), else the first.
    let Some((index, (run, twin))) = runs
        .iter()
        .enumerate()
        .find(|(_, (g, _))| g.plan.goals.len() > 1)
        .or_else(|| runs.iter().enumerate().next())
    else {
        return Ok(Vec::new());
    };
    prepare(dir)?;
    let mut files = Vec::new();
    super::render!(
        files,
        dir,
        "guide",
        (1180, 600),
        guide_figure(objects, frames, index, run, twin, stiffness)
    );
    Ok(files)
}

/// The guided trials' page (`index.html`, self-contained): `facts` as a definition list, the
/// figure `svg` inline, each `(title, csv)` table, and links to `files` (relative paths).
pub fn guide_page(
    title: &str,
    facts: &[(String, String)],
    svg: &str,
    tables: &[(&str, &str)],
    files: &[String],
) -> String {
    use super::bundle::{STYLE, esc, svg_body};
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>geomimic: {t}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{t}</h1>\n",
        t = esc(title)
    );
    let _ = writeln!(o, "<dl id=\"summary\">");
    for (k, v) in facts {
        let _ = writeln!(o, "<dt>{}</dt><dd>{}</dd>", esc(k), esc(v));
    }
    let _ = writeln!(o, "</dl>");
    let _ = writeln!(
        o,
        "<figure id=\"fig-guide\" data-figure=\"guide\">{}<figcaption>Shared control (paper Fig. 19): the path from \
         above coloured by the recognised object, its twin without guides dashed, the \
         references thin, the guides' stiffness directions black; the recognised object and the \
         distance over time.</figcaption></figure>",
        svg_body(svg)
    );
    for (name, csv) in tables {
        let _ = writeln!(o, "<h2>{}</h2>\n<table>", esc(name));
        for (k, line) in csv.lines().enumerate() {
            let cell = if k == 0 { "th" } else { "td" };
            let _ = write!(o, "<tr>");
            for c in split_csv(line) {
                let _ = write!(o, "<{cell}>{}</{cell}>", esc(&c));
            }
            let _ = writeln!(o, "</tr>");
        }
        let _ = writeln!(o, "</table>");
    }
    let _ = writeln!(o, "<h2>Files</h2>\n<ul>");
    for f in files {
        let _ = writeln!(o, "<li><a href=\"{0}\">{0}</a></li>", esc(f));
    }
    let _ = writeln!(o, "</ul>\n</body>\n</html>");
    o
}

/// The fields of a CSV line (double quotes around a field that holds commas, `""` for a quote).
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

/// The page's summary lines of a guide bundle.
pub fn guide_facts(s: &GuideSummary) -> Vec<(String, String)> {
    let mut f = vec![
        (
            "Objects".to_string(),
            s.setup
                .objects
                .iter()
                .map(|x| {
                    format!(
                        "{} ({}) at ({:.3}, {:.3}, {:.3}) m",
                        x.frame, x.analysis, x.position[0], x.position[1], x.position[2]
                    )
                })
                .collect::<Vec<_>>()
                .join("; "),
        ),
        (
            "Trials".into(),
            format!(
                "{}, seed {}, lookahead {}, threshold {} m",
                s.trials, s.setup.seed, s.setup.lookahead, s.setup.threshold
            ),
        ),
        (
            "Operator".into(),
            serde_json::to_string(&s.setup.operator).unwrap_or_default(),
        ),
        (
            "Success".into(),
            format!(
                "with the guides {}/{}, without {}/{}",
                s.guided_successes, s.trials, s.compliant_successes, s.trials
            ),
        ),
        (
            "Operator's effort".into(),
            format!(
                "{:.1} N s with the guides, {:.1} N s without (mean integral of |f| dt)",
                s.mean_guided_effort_ns, s.mean_compliant_effort_ns
            ),
        ),
    ];
    if let Some(share) = s.mean_intention_share {
        f.push((
            "Intention".into(),
            format!(
                "the recognised object is the operator's {:.1} % of the time after the first \
                 20 % of each approach{}",
                100.0 * share,
                s.largest_switch_delay_s
                    .map(|d| format!("; switches recognised within {d:.2} s"))
                    .unwrap_or_default()
            ),
        ));
    }
    f
}
