//! Report bundles (DESIGN "Report bundles and comparisons"): `metrics.json`,
//! `tables/determinants.csv`, the bundle's `index.html` and `README.md`, and
//! `reports/index.html` linking every bundle.
//!
//! The pages are a pure function of the files of the bundle (read back with [`read_bundle`]),
//! so that `geomimic run` and `geomimic report` (which rebuilds them from disk) write the same
//! bytes. Timings live only in `metrics.json`; everything else is the same for the same seed.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::metrics::Metrics;
use crate::replay::sweep::SuccessCount;
use crate::skill::Skill;

/// `tables/determinants.csv`: one row per stage and candidate system,
/// `stage,phase_start,phase_end,system,determinant,metric_determinant,selected,reliable`: the
/// determinant of the stage's covariance in that system (eq. 11), the same with angular
/// position coordinates scaled by the mean radius, whether it was selected, and whether the
/// determinant is reliable (its Fréchet mean converged, [`crate::skill::StageFit::reliable`]).
/// A candidate whose fit failed has empty determinant and reliability cells.
pub fn determinants_csv(skill: &Skill) -> String {
    let mut o = String::from(
        "stage,phase_start,phase_end,system,determinant,metric_determinant,selected,reliable\n",
    );
    for s in &skill.stages {
        for c in &s.candidates {
            let (d, m, r) =
                c.fit
                    .as_ref()
                    .map_or((String::new(), String::new(), String::new()), |f| {
                        (
                            number(f.determinant),
                            number(f.metric_determinant),
                            f.reliable().to_string(),
                        )
                    });
            let _ = writeln!(
                o,
                "{},{},{},{},{},{},{},{}",
                s.index,
                s.phase_range[0],
                s.phase_range[1],
                c.system.name(),
                d,
                m,
                c.system == s.selected,
                r
            );
        }
    }
    o
}

/// A finite number as Rust prints it (shortest round trip), else an empty cell.
fn number(x: f64) -> String {
    if x.is_finite() {
        format!("{x:e}")
    } else {
        String::new()
    }
}

/// The figures of a bundle in page order: `(stem, caption)`.
pub const FIGURES: [(&str, &str); 7] = [
    (
        "determinants",
        "Determinant of each stage's covariance in every candidate system (eq. 11, log scale); \
         the selected system is outlined (paper Fig. 6, 8).",
    ),
    (
        "timelines",
        "Demonstrations over phase in the selected systems, the stage strip and the first \
         optimal trial dashed (paper Fig. 11).",
    ),
    (
        "ellipses",
        "Each stage's Gaussian (1 sd) in its selected system, mapped back to Cartesian space, \
         over the demonstrations (paper Fig. 6, 8).",
    ),
    (
        "demonstrations",
        "The demonstrations in the object frame, coloured by stage.",
    ),
    (
        "success",
        "Successful trials per strategy out of the trials run (paper Table 4).",
    ),
    (
        "replay",
        "Recorded trials of every strategy in the object frame: green succeeded, red failed; \
         strokes show the approach axis (paper Fig. 12).",
    ),
    (
        "perturbation",
        "Pushed trials solid, their unpushed twins dashed, the push in cyan (paper Fig. 7b, 14, \
         17).",
    ),
];

/// What a bundle holds, read back from disk: the input of its pages.
#[derive(Debug, Clone)]
pub struct BundleContents {
    /// The bundle folder.
    pub dir: PathBuf,
    /// `metrics.json`.
    pub metrics: Metrics,
    /// `analysis.json`.
    pub skill: Skill,
    /// `(stem, SVG text)` of the figures present, in [`FIGURES`] order.
    pub figures: Vec<(String, String)>,
    /// Files under `tables/`, sorted, relative to the bundle.
    pub tables: Vec<String>,
    /// Files under `runs/`, sorted, relative to the bundle.
    pub runs: Vec<String>,
    /// `<name>.rrd` if present.
    pub rrd: Option<String>,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Files under `dir/sub` (recursively) relative to `dir`, `/`-separated and sorted.
fn files_under(dir: &Path, sub: &str) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let mut stack = vec![dir.join(sub)];
    while let Some(d) = stack.pop() {
        if !d.exists() {
            continue;
        }
        for e in std::fs::read_dir(&d).map_err(io(&d))? {
            let p = e.map_err(io(&d))?.path();
            if p.is_dir() {
                stack.push(p);
            } else if let Ok(rel) = p.strip_prefix(dir) {
                let rel = rel.to_string_lossy().replace('\\', "/");
                // Temporary files of a write in progress are not part of the bundle.
                if !rel.ends_with(".tmp") {
                    out.push(rel);
                }
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Reads what the pages of the bundle at `dir` show. `metrics.json` and `analysis.json` must
/// exist; `required` figures must too (the others are shown when present).
pub fn read_bundle(dir: &Path, required: &[&str]) -> Result<BundleContents> {
    let metrics = Metrics::read(&dir.join("metrics.json"))?;
    let skill = Skill::read(&dir.join("analysis.json"))?;
    let mut figures = Vec::new();
    for (stem, _) in FIGURES {
        let path = dir.join("figures").join(format!("{stem}.svg"));
        if !path.exists() {
            if required.contains(&stem) {
                return Err(Error::MissingFigure { path });
            }
            continue;
        }
        let text = std::fs::read_to_string(&path).map_err(io(&path))?;
        figures.push((stem.to_string(), text));
    }
    let rrd = format!("{}.rrd", metrics.name);
    Ok(BundleContents {
        dir: dir.to_path_buf(),
        tables: files_under(dir, "tables")?,
        runs: files_under(dir, "runs")?,
        rrd: dir.join(&rrd).exists().then_some(rrd),
        metrics,
        skill,
        figures,
    })
}

/// Text with `&`, `<`, `>` and `"` escaped for HTML.
pub(crate) fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            _ => o.push(c),
        }
    }
    o
}

fn caption(stem: &str) -> &'static str {
    FIGURES
        .iter()
        .find(|(s, _)| *s == stem)
        .map_or("", |(_, c)| c)
}

/// The object as a reader names it: `chips_can (cylinder: height=0.25, radius=0.0375)`.
fn object_text(skill: &Skill) -> String {
    let o = &skill.object;
    let dims: Vec<String> = o
        .dimensions
        .iter()
        .map(|(k, v)| format!("{k}={v} m"))
        .collect();
    let name = if o.name.is_empty() { "object" } else { &o.name };
    let mut t = format!("{name} ({}", o.primitive.name());
    if !dims.is_empty() {
        let _ = write!(t, ": {}", dims.join(", "));
    }
    t.push(')');
    if let Some(h) = &o.hinge {
        let _ = write!(
            t,
            ", hinge at ({}, {}, {}) m about ({}, {}, {}), radius {} m, opening {} deg",
            h.point[0],
            h.point[1],
            h.point[2],
            h.axis[0],
            h.axis[1],
            h.axis[2],
            h.radius,
            h.opening_deg
        );
    }
    t
}

/// The stage table's columns and one row per stage: index, phase range, samples, selected
/// system, both criteria's winners and the candidates whose Fréchet mean did not converge (their
/// determinants are unreliable; the same table in the page and the README).
pub const STAGE_COLUMNS: [&str; 7] = [
    "stage",
    "phase",
    "samples",
    "selected",
    "metric winner",
    "paper winner",
    "unreliable (mean not converged)",
];

/// One row of the stage table ([`STAGE_COLUMNS`]).
pub fn stage_cells(st: &crate::skill::Stage) -> [String; 7] {
    let unreliable: Vec<&str> = st
        .candidates
        .iter()
        .filter(|c| c.fit.as_ref().is_some_and(|f| !f.reliable()))
        .map(|c| c.system.name())
        .collect();
    [
        st.index.to_string(),
        format!("{:.2} - {:.2}", st.phase_range[0], st.phase_range[1]),
        st.samples.to_string(),
        st.selected.name().into(),
        st.metric_winner.name().into(),
        st.paper_winner.name().into(),
        if unreliable.is_empty() {
            "-".into()
        } else {
            unreliable.join(", ")
        },
    ]
}

fn rate(c: &SuccessCount) -> String {
    if c.trials == 0 {
        "-".into()
    } else {
        format!("{:.0} %", 100.0 * c.successes as f64 / c.trials as f64)
    }
}

/// The pages' style sheet (bundles, the reports index, comparisons).
pub(crate) const STYLE: &str = "body{font-family:system-ui,-apple-system,'DejaVu Sans',sans-serif;\
max-width:1200px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}\
h1{margin-bottom:.2em}h2{margin-top:1.8em;border-bottom:1px solid #ddd}\
table{border-collapse:collapse;margin:.6em 0}th,td{border:1px solid #ccc;padding:.25em .6em;\
text-align:left}th{background:#f4f4f4}td.num{text-align:right;font-variant-numeric:tabular-nums}\
figure{margin:1.2em 0}figure svg{max-width:100%;height:auto;display:block}\
figcaption{color:#555;font-size:.92em}code{background:#f4f4f4;padding:0 .25em}\
dl{display:grid;grid-template-columns:max-content auto;gap:.2em 1em}dt{font-weight:600}\
dd{margin:0;word-break:break-all}.selected{font-weight:600}td a{white-space:nowrap}";

/// The bundle's `index.html`: self-contained (figures inline as SVG, no scripts, no network).
pub fn index_html(b: &BundleContents) -> String {
    let m = &b.metrics;
    let s = &b.skill;
    let mut o = String::new();
    let _ = write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>geomimic: {name}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n\
         <h1>{name}</h1>\n",
        name = esc(&m.name)
    );
    provenance(&mut o, m, s);
    stage_table(&mut o, s);
    let _ = writeln!(o, "<h2 id=\"analysis\">Analysis</h2>");
    for stem in ["determinants", "timelines", "ellipses", "demonstrations"] {
        figure(&mut o, b, stem);
    }
    success_table(&mut o, m);
    figure(&mut o, b, "success");
    let _ = writeln!(o, "<h2 id=\"replay\">Replayed trials</h2>");
    figure(&mut o, b, "replay");
    figure(&mut o, b, "perturbation");
    file_list(&mut o, b);
    let _ = writeln!(o, "</body>\n</html>");
    o
}

/// The provenance list and the recordings with their SHA-256.
fn provenance(o: &mut String, m: &Metrics, s: &Skill) {
    let _ = writeln!(o, "<dl id=\"provenance\">");
    let mut row = |k: &str, v: String| {
        let _ = writeln!(o, "<dt>{}</dt><dd>{}</dd>", esc(k), v);
    };
    row(
        "Dataset",
        format!(
            "{} ({} takes, {}-D)",
            esc(if s.task.is_empty() { "-" } else { &s.task }),
            s.takes.len(),
            s.dimension
        ),
    );
    row("Object", esc(&object_text(s)));
    row(
        "Analysis",
        format!("<code>{}</code>", esc(&m.provenance.analysis)),
    );
    row("Criterion", format!("<code>{}</code>", m.criterion.name()));
    row(
        "Trials",
        format!(
            "{} per strategy, seed {}, controller <code>{}</code>",
            m.trials.per_strategy,
            m.trials.seed,
            m.trials.controller.name()
        ),
    );
    row("geomimic", esc(&m.provenance.geomimic));
    row(
        "Command",
        format!("<code>{}</code>", esc(&m.provenance.command)),
    );
    let _ = writeln!(o, "</dl>");
    let _ = writeln!(
        o,
        "<details><summary>Recordings ({}) and their SHA-256</summary>\n<table>\n\
         <tr><th>file</th><th>sha256</th></tr>",
        m.provenance.recordings.len()
    );
    for r in &m.provenance.recordings {
        let _ = writeln!(
            o,
            "<tr><td><code>{}</code></td><td><code>{}</code></td></tr>",
            esc(&r.file),
            esc(&r.sha256)
        );
    }
    let _ = writeln!(o, "</table>\n</details>");
}

/// The stages and their selected systems.
fn stage_table(o: &mut String, s: &Skill) {
    let _ = writeln!(
        o,
        "<h2 id=\"stages\">Stages and selected systems</h2>\n<table>\n<tr>{}</tr>",
        STAGE_COLUMNS.map(|c| format!("<th>{c}</th>")).concat()
    );
    for st in &s.stages {
        let c = stage_cells(st);
        let _ = writeln!(
            o,
            "<tr><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>\
             <td class=\"selected\">{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            c[0], c[1], c[2], c[3], c[4], c[5], c[6]
        );
    }
    let _ = writeln!(o, "</table>");
}

/// Figure `stem` inline with its caption and links, if the bundle has it.
fn figure(o: &mut String, b: &BundleContents, stem: &str) {
    if let Some((_, svg)) = b.figures.iter().find(|(s, _)| s == stem) {
        let _ = writeln!(
            o,
            "<figure id=\"fig-{stem}\" data-figure=\"{stem}\">\n{}\n<figcaption>{} \
             <a href=\"figures/{stem}.svg\">SVG</a> · <a href=\"figures/{stem}.png\">PNG</a>\
             </figcaption>\n</figure>",
            svg_body(svg),
            esc(caption(stem))
        );
    }
}

/// Table 4's row of the bundle: each strategy's successes.
fn success_table(o: &mut String, m: &Metrics) {
    let _ = writeln!(
        o,
        "<h2 id=\"success\">Success (Table 4)</h2>\n<table>\n<tr><th>strategy</th>\
         <th>successes</th><th>trials</th><th>rate</th></tr>"
    );
    for c in &m.success {
        let _ = writeln!(
            o,
            "<tr><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td>\
             <td class=\"num\">{}</td></tr>",
            c.strategy.name(),
            c.successes,
            c.trials,
            rate(c)
        );
    }
    let _ = writeln!(o, "</table>");
}

/// The files: analysis, metrics, README, tables, the recording and the recorded runs.
fn file_list(o: &mut String, b: &BundleContents) {
    let m = &b.metrics;
    let _ = writeln!(o, "<h2 id=\"files\">Files</h2>\n<ul>");
    let link = |o: &mut String, f: &str| {
        let _ = writeln!(o, "<li><a href=\"{0}\">{0}</a></li>", esc(f));
    };
    for f in ["analysis.json", "metrics.json", "README.md"] {
        link(o, f);
    }
    for f in &b.tables {
        link(o, f);
    }
    if let Some(rrd) = &b.rrd {
        let _ = writeln!(
            o,
            "<li><a href=\"{0}\">{0}</a>: open with <code>rerun reports/{1}/{0}</code></li>",
            esc(rrd),
            esc(&m.name)
        );
    }
    let _ = writeln!(o, "</ul>");
    if !b.runs.is_empty() {
        let _ = writeln!(
            o,
            "<details><summary>Recorded trials ({} MCAP robot runs)</summary>\n<ul>",
            b.runs.len()
        );
        for f in &b.runs {
            link(o, f);
        }
        let _ = writeln!(o, "</ul>\n</details>");
    }
}

/// An SVG file's text for inlining: without an XML declaration, trimmed.
pub(crate) fn svg_body(svg: &str) -> &str {
    let t = svg.trim();
    match t.strip_prefix("<?xml") {
        Some(rest) => rest.split_once("?>").map_or(t, |(_, r)| r.trim_start()),
        None => t,
    }
}

/// The bundle's `README.md`: the page's content in Markdown (figures as PNG images).
pub fn readme_md(b: &BundleContents) -> String {
    let m = &b.metrics;
    let s = &b.skill;
    let mut o = String::new();
    let _ = writeln!(o, "# {}\n", m.name);
    let _ = writeln!(
        o,
        "- Dataset: {} ({} takes, {}-D)",
        if s.task.is_empty() { "-" } else { &s.task },
        s.takes.len(),
        s.dimension
    );
    let _ = writeln!(o, "- Object: {}", object_text(s));
    let _ = writeln!(o, "- Analysis: `{}`", m.provenance.analysis);
    let _ = writeln!(o, "- Criterion: `{}`", m.criterion);
    let _ = writeln!(
        o,
        "- Trials: {} per strategy, seed {}, controller `{}`",
        m.trials.per_strategy, m.trials.seed, m.trials.controller
    );
    let _ = writeln!(o, "- geomimic: {}", m.provenance.geomimic);
    let _ = writeln!(o, "- Command: `{}`\n", m.provenance.command);
    let _ = writeln!(o, "| recording | sha256 |\n|---|---|");
    for r in &m.provenance.recordings {
        let _ = writeln!(o, "| `{}` | `{}` |", r.file, r.sha256);
    }
    let _ = writeln!(
        o,
        "\n## Stages and selected systems\n\n| {} |\n|---:|---:|---:|---|---|---|---|",
        STAGE_COLUMNS.join(" | ")
    );
    for st in &s.stages {
        let mut c = stage_cells(st);
        c[3] = format!("**{}**", c[3]);
        let _ = writeln!(o, "| {} |", c.join(" | "));
    }
    let figure = |o: &mut String, stem: &str| {
        if b.figures.iter().any(|(s, _)| s == stem) {
            let _ = writeln!(
                o,
                "\n![{stem}](figures/{stem}.png)\n\n{} ([SVG](figures/{stem}.svg))",
                caption(stem)
            );
        }
    };
    let _ = writeln!(o, "\n## Analysis");
    for stem in ["determinants", "timelines", "ellipses", "demonstrations"] {
        figure(&mut o, stem);
    }
    let _ = writeln!(
        o,
        "\n## Success (Table 4)\n\n| strategy | successes | trials | rate |\n|---|---:|---:|---:|"
    );
    for c in &m.success {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} |",
            c.strategy,
            c.successes,
            c.trials,
            rate(c)
        );
    }
    figure(&mut o, "success");
    let _ = writeln!(o, "\n## Replayed trials");
    figure(&mut o, "replay");
    figure(&mut o, "perturbation");
    let _ = writeln!(o, "\n## Files\n");
    for f in ["analysis.json", "metrics.json", "index.html"] {
        let _ = writeln!(o, "- [{f}]({f})");
    }
    for f in &b.tables {
        let _ = writeln!(o, "- [{f}]({f})");
    }
    if let Some(rrd) = &b.rrd {
        let _ = writeln!(
            o,
            "- [{rrd}]({rrd}): open with `rerun reports/{}/{rrd}`",
            m.name
        );
    }
    if !b.runs.is_empty() {
        let _ = writeln!(
            o,
            "- {} recorded trials (MCAP robot runs) under [runs/](runs/)",
            b.runs.len()
        );
    }
    o
}

/// `reports/index.html`: one row per bundle (sorted by name) with its headline: the selected
/// system of each stage, the success of `optimal` and of the best single system.
pub fn reports_index_html(bundles: &[Metrics]) -> String {
    let mut o = String::new();
    let _ = write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <title>geomimic reports</title>\n<style>{STYLE}</style>\n</head>\n<body>\n\
         <h1>geomimic reports</h1>\n<table>\n<tr><th>bundle</th><th>selected systems by stage\
         </th><th>optimal</th><th>best single system</th><th>trials</th></tr>\n"
    );
    let mut sorted: Vec<&Metrics> = bundles.iter().collect();
    sorted.sort_by(|a, b| a.name.cmp(&b.name));
    for m in sorted {
        let systems: Vec<&str> = m.stages.iter().map(|s| s.selected.name()).collect();
        let count = |c: Option<&SuccessCount>| {
            c.map_or("-".to_string(), |c| format!("{}/{}", c.successes, c.trials))
        };
        let best = m.best_single().map_or("-".to_string(), |c| {
            format!("{} {}/{}", c.strategy.name(), c.successes, c.trials)
        });
        let _ = writeln!(
            o,
            "<tr><td><a href=\"{0}/index.html\">{0}</a></td><td>{1}</td>\
             <td class=\"num\">{2}</td><td>{3}</td><td>{4} per strategy, seed {5}, {6}</td></tr>",
            esc(&m.name),
            esc(&systems.join(" → ")),
            count(m.optimal()),
            best,
            m.trials.per_strategy,
            m.trials.seed,
            m.trials.controller.name()
        );
    }
    let _ = writeln!(o, "</table>\n</body>\n</html>");
    o
}
