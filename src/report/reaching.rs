//! The reaching figure (paper Fig. 4, and Fig. 5 with several weightings): point-mass
//! trajectories from several starts to one target, one 3-D panel per system (columns) and
//! weighting (rows), with marks of the gripper's approach axis along each path.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use super::figures::{DrawResult, figure_error, prepare, system_colour, titled};
use crate::coords::{Pose3, System};
use crate::error::Result;

/// One panel: the trajectories of one system under one weighting.
#[derive(Debug, Clone, Copy)]
pub struct ReachPanel<'a> {
    /// The system the motions were planned in.
    pub system: System,
    /// The final precision's diagonal.
    pub q: &'a [f64],
    /// One list of poses per start, the start first.
    pub trajectories: &'a [Vec<Pose3>],
}

/// Length of the approach-axis marks, as a fraction of the panel's extent.
const MARK: f64 = 0.06;

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    target: &Pose3,
    p: &ReachPanel<'_>,
    with_q: bool,
) -> DrawResult<DB> {
    let (mut lo, mut hi) = (target.position, target.position);
    for t in p.trajectories {
        for x in t {
            lo = lo.inf(&x.position);
            hi = hi.sup(&x.position);
        }
    }
    let extent = (hi - lo).max().max(1e-3);
    let pad = 0.08 * extent;
    let caption = if with_q {
        let q: Vec<String> = p.q.iter().map(|v| format!("{v}")).collect();
        format!("{}, q = ({})", p.system.name(), q.join(", "))
    } else {
        p.system.name().to_string()
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 17))
        .margin(8)
        .build_cartesian_3d(
            (lo.x - pad)..(hi.x + pad),
            (lo.z - pad)..(hi.z + pad),
            (lo.y - pad)..(hi.y + pad),
        )?;
    chart.with_projection(|mut pb| {
        pb.yaw = 0.6;
        pb.pitch = 0.35;
        pb.scale = 0.85;
        pb.into_matrix()
    });
    chart
        .configure_axes()
        .label_style(("sans-serif", 11))
        .light_grid_style(BLACK.mix(0.08))
        .max_light_lines(3)
        .draw()?;
    let colour = system_colour(p.system.name());
    // Plot axes: x, z up, y into the page.
    let at = |v: nalgebra::Vector3<f64>| (v.x, v.z, v.y);
    for t in p.trajectories {
        chart.draw_series(LineSeries::new(
            t.iter().map(|x| at(x.position)),
            colour.stroke_width(2),
        ))?;
        // Approach axis (gripper z) at ten points along the path.
        let every = (t.len() / 10).max(1);
        for x in t.iter().step_by(every) {
            let tip = x.position + x.orientation * nalgebra::Vector3::z() * (MARK * extent);
            chart.draw_series(LineSeries::new(
                [at(x.position), at(tip)],
                BLACK.mix(0.6).stroke_width(1),
            ))?;
        }
        if let Some(s) = t.first() {
            chart.draw_series(std::iter::once(Circle::new(
                at(s.position),
                3,
                colour.filled(),
            )))?;
        }
    }
    let tip = target.position + target.orientation * nalgebra::Vector3::z() * (2.0 * MARK * extent);
    chart.draw_series(LineSeries::new(
        [at(target.position), at(tip)],
        BLACK.stroke_width(3),
    ))?;
    chart.draw_series(std::iter::once(Cross::new(
        at(target.position),
        7,
        BLACK.stroke_width(3),
    )))?;
    Ok(())
}

fn reaching<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    target: &Pose3,
    panels: &[ReachPanel<'_>],
    rows: usize,
) -> DrawResult<DB> {
    let title = if rows > 1 {
        "Point-mass reaching on each system's manifold, by final precision (Fig. 5); z up"
    } else {
        "Point-mass reaching on each system's manifold (Fig. 4): starts (dots), target (cross), approach axes; z up"
    };
    let body = titled(root, title)?;
    let cols = panels.len().div_ceil(rows.max(1));
    for (area, p) in body.split_evenly((rows.max(1), cols)).iter().zip(panels) {
        panel(area, target, p, rows > 1)?;
    }
    Ok(())
}

/// Writes `reaching.svg` and `reaching.png` into `dir` (created if missing): `panels` in
/// row-major order, `rows` rows (one per weighting). Returns the files.
pub fn write_reaching_figure(
    dir: &Path,
    target: &Pose3,
    panels: &[ReachPanel<'_>],
    rows: usize,
) -> Result<Vec<PathBuf>> {
    prepare(dir)?;
    let cols = panels.len().div_ceil(rows.max(1)) as u32;
    let size = (380 * cols.max(1), 40 + 380 * rows.max(1) as u32);
    let mut files = Vec::new();
    super::render!(files, dir, "reaching", size, reaching(target, panels, rows));
    Ok(files)
}
