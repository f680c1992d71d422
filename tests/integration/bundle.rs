//! `geomimic run` and `geomimic report` as a user runs them (issue 12): the bundle's layout,
//! links that resolve, metrics that agree with the tables and the analysis, the same bytes for
//! the same seed, a rebuild from disk, and bad input.

use std::path::{Path, PathBuf};

use sha2::Digest as _;

use crate::common::{fails, root, run_ok, tree};

fn planar() -> String {
    root()
        .join("analyses/planar-grasp.toml")
        .display()
        .to_string()
}

/// `geomimic run` of the planar grasp into `out` with `extra` options.
fn planar_run(out: &Path, extra: &[&str]) -> String {
    let out = out.display().to_string();
    let mut args = vec!["run", "--out", &out];
    let planar = planar();
    args.push(&planar);
    args.extend_from_slice(extra);
    run_ok(&args)
}

/// A small bundle: the planar grasp, 3 trials per strategy, the first 2 recorded.
fn small_run(out: &Path) -> String {
    planar_run(
        out,
        &["--trials", "3", "--record", "first:2", "--seed", "7"],
    )
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).expect("read")).expect("json")
}

fn csv(path: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(path)
        .expect("read")
        .lines()
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect()
}

/// `href="..."` targets of a page.
fn links(html: &str) -> Vec<String> {
    html.split("href=\"")
        .skip(1)
        .filter_map(|s| s.split('"').next())
        .map(|s| s.replace("&amp;", "&"))
        .collect()
}

#[test]
fn run_writes_the_bundle_of_design_with_links_that_resolve() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let reports = tmp.path().join("reports");
    let text = small_run(&reports);
    let b = reports.join("planar-grasp");
    assert!(text.contains("planar-grasp: "), "{text}");
    assert!(text.contains(&b.join("index.html").display().to_string()));
    // DESIGN's layout.
    for f in [
        "index.html",
        "README.md",
        "analysis.json",
        "metrics.json",
        "planar-grasp.rrd",
        "tables/determinants.csv",
        "tables/success.csv",
        "tables/trials.csv",
    ] {
        assert!(b.join(f).is_file(), "{f} missing");
    }
    for stem in [
        "determinants",
        "timelines",
        "ellipses",
        "demonstrations",
        "success",
        "replay",
    ] {
        for ext in ["svg", "png"] {
            assert!(
                b.join(format!("figures/{stem}.{ext}")).is_file(),
                "{stem}.{ext}"
            );
        }
    }
    assert!(b.join("runs/optimal/trial-0.mcap").is_file());
    assert!(b.join("runs/optimal/trial-1.mcap").is_file());
    assert!(!b.join("runs/optimal/trial-2.mcap").exists());
    assert!(reports.join("index.html").is_file());
    // No staging folder is left behind.
    let hidden: Vec<_> = std::fs::read_dir(&reports)
        .expect("read_dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");

    // Self-contained: every figure inline, nothing fetched, every link a file of the bundle.
    let html = std::fs::read_to_string(b.join("index.html")).expect("read");
    assert!(!html.contains("<img"), "figures are inline");
    let outside = html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    assert!(!outside.contains("http://") && !outside.contains("https://"));
    assert!(!html.contains("<script"));
    let figures = html.matches("<figure id=\"fig-").count();
    assert_eq!(figures, 6, "one figure element per figure");
    assert_eq!(html.matches("<svg").count(), figures);
    let targets = links(&html);
    assert!(targets.len() > 10, "{targets:?}");
    for t in &targets {
        assert!(!t.contains(".."), "{t} leaves the bundle");
        assert!(b.join(t).is_file(), "{t} does not resolve");
    }
    for t in [
        "tables/success.csv",
        "planar-grasp.rrd",
        "runs/optimal/trial-0.mcap",
    ] {
        assert!(targets.iter().any(|x| x == t), "no link to {t}");
    }
    assert!(html.contains("rerun reports/planar-grasp/planar-grasp.rrd"));
    // The README links the same files and images.
    let readme = std::fs::read_to_string(b.join("README.md")).expect("read");
    for t in readme
        .split("](")
        .skip(1)
        .filter_map(|s| s.split(')').next())
    {
        assert!(b.join(t).exists(), "README link {t} does not resolve");
    }
    assert!(readme.contains("![determinants](figures/determinants.png)"));
    // The reports index links the bundle.
    let index = std::fs::read_to_string(reports.join("index.html")).expect("read");
    assert!(links(&index).contains(&"planar-grasp/index.html".to_string()));
}

#[test]
fn metrics_agree_with_the_tables_the_analysis_and_the_recordings() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let reports = tmp.path().join("reports");
    let started = std::time::Instant::now();
    small_run(&reports);
    let wall = started.elapsed().as_secs_f64();
    let b = reports.join("planar-grasp");
    let m = json(&b.join("metrics.json"));
    let a = json(&b.join("analysis.json"));
    assert_eq!(m["name"], "planar-grasp");
    assert_eq!(m["criterion"], a["criterion"]);
    // Stages: as analysis.json has them.
    let stages = m["stages"].as_array().expect("stages");
    let astages = a["stages"].as_array().expect("stages");
    assert_eq!(stages.len(), astages.len());
    let det = csv(&b.join("tables/determinants.csv"));
    assert_eq!(
        det[0],
        [
            "stage",
            "phase_start",
            "phase_end",
            "system",
            "determinant",
            "metric_determinant",
            "selected",
            "reliable"
        ]
    );
    for (s, t) in stages.iter().zip(astages) {
        assert_eq!(s["index"], t["index"]);
        assert_eq!(s["phase_range"], t["phase_range"]);
        assert_eq!(s["selected"], t["selected"]);
        assert_eq!(s["winners"], t["winners"]);
        assert!(s["winners"]["metric"].is_string() && s["winners"]["paper"].is_string());
        // determinants.csv: one row per candidate, the selected one marked, the values of
        // analysis.json.
        let i = s["index"].as_u64().expect("index").to_string();
        let rows: Vec<&Vec<String>> = det[1..].iter().filter(|r| r[0] == i).collect();
        let cands = t["candidates"].as_array().expect("candidates");
        assert_eq!(rows.len(), cands.len());
        for (r, c) in rows.iter().zip(cands) {
            assert_eq!(r[3], c["name"].as_str().expect("system"));
            let d: f64 = r[4].parse().expect("determinant");
            let want = c["determinant"].as_f64().expect("determinant");
            assert!((d - want).abs() <= 1e-12 * want.abs(), "{d} vs {want}");
            assert_eq!(r[6] == "true", r[3] == s["selected"].as_str().expect("sel"));
        }
    }
    // Success: as tables/success.csv and as counted from tables/trials.csv.
    let success = csv(&b.join("tables/success.csv"));
    let trials = csv(&b.join("tables/trials.csv"));
    let ms = m["success"].as_array().expect("success");
    assert_eq!(ms.len(), success.len() - 1);
    for (c, row) in ms.iter().zip(&success[1..]) {
        assert_eq!(c["strategy"], row[0].as_str());
        assert_eq!(c["successes"].as_u64(), Some(row[1].parse().expect("n")));
        assert_eq!(c["trials"].as_u64(), Some(3));
        let counted = trials[1..]
            .iter()
            .filter(|r| r[0] == row[0] && r[3] == "true")
            .count() as u64;
        assert_eq!(c["successes"].as_u64(), Some(counted));
    }
    assert_eq!(m["trials"]["per_strategy"], 3);
    assert_eq!(m["trials"]["seed"], 7);
    assert_eq!(m["trials"]["controller"], "impedance");
    // Timings: the two parts and their breakdown, in seconds (not milliseconds): each
    // non-negative and together within the process's wall time as measured here.
    let timings = m["timings_s"].as_object().expect("timings_s");
    let keys: Vec<&str> = timings.keys().map(String::as_str).collect();
    assert_eq!(keys, ["analyze", "parts", "replay"]);
    let parts = m["timings_s"]["parts"].as_object().expect("parts");
    let mut names: Vec<&str> = parts.keys().map(String::as_str).collect();
    names.sort_unstable();
    assert_eq!(
        names,
        [
            "analysis_outputs",
            "read_and_analyse",
            "replay_figures",
            "rrd",
            "runs_thread_s",
            "tables",
            "trials"
        ]
    );
    let sub = |k: &str| parts[k].as_f64().expect("seconds");
    assert!(names.iter().all(|k| sub(k) >= 0.0), "{parts:?}");
    // Each part's rounding is at most half a millisecond.
    assert!(
        (sub("read_and_analyse") + sub("analysis_outputs")
            - m["timings_s"]["analyze"].as_f64().expect("s"))
        .abs()
            < 0.0021,
        "{parts:?}"
    );
    assert!(
        sub("trials") + sub("tables") + sub("replay_figures") + sub("rrd")
            <= m["timings_s"]["replay"].as_f64().expect("s") + 0.003,
        "{parts:?}"
    );
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()) as f64;
    assert!(
        sub("runs_thread_s") <= sub("trials") * threads + 0.001,
        "{parts:?}"
    );
    let part = |k: &str| m["timings_s"][k].as_f64().expect("seconds");
    assert!(part("analyze") >= 0.0 && part("replay") >= 0.0);
    assert!(
        part("analyze") + part("replay") <= wall,
        "{} s + {} s within {wall} s",
        part("analyze"),
        part("replay")
    );
    // Provenance: the version, and each recording's SHA-256 computed here.
    assert_eq!(m["provenance"]["geomimic"], env!("CARGO_PKG_VERSION"));
    assert!(
        m["provenance"]["command"]
            .as_str()
            .expect("command")
            .starts_with("geomimic run ")
    );
    let recs = m["provenance"]["recordings"].as_array().expect("recs");
    assert_eq!(recs.len(), a["takes"].as_array().expect("takes").len());
    for r in recs {
        let file = r["file"].as_str().expect("file");
        assert!(!file.contains(".."), "{file} is not normalised");
        let bytes = std::fs::read(file).expect("recording");
        let hex: String = sha2::Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        assert_eq!(r["sha256"], hex.as_str());
    }
}

/// The recording's chunks of an `.rrd`, decoded by Rerun's own decoder, and its recording
/// store ids (the blueprint's are [`rrd_blueprint`]'s).
pub fn rrd_chunks(path: &Path) -> (Vec<String>, Vec<rerun::log::Chunk>) {
    let (stores, chunks, _) = rrd_stores(path);
    (stores, chunks)
}

/// The recording store ids, the recording's chunks and the blueprint's chunks of an `.rrd`.
fn rrd_stores(path: &Path) -> (Vec<String>, Vec<rerun::log::Chunk>, Vec<rerun::log::Chunk>) {
    use rerun::external::re_log_encoding::DecoderApp;
    use rerun::log::LogMsg;
    let file = std::io::BufReader::new(std::fs::File::open(path).expect("open"));
    let mut stores = Vec::new();
    let (mut chunks, mut blueprint) = (Vec::new(), Vec::new());
    let is_blueprint = |id: &rerun::StoreId| id.kind() == rerun::StoreKind::Blueprint;
    for m in DecoderApp::decode_lazy(file) {
        match m.expect("decodes") {
            LogMsg::SetStoreInfo(s) if !is_blueprint(&s.info.store_id) => {
                stores.push(format!("{:?}", s.info.store_id))
            }
            LogMsg::SetStoreInfo(_) => {}
            LogMsg::ArrowMsg(id, a) => {
                let c = rerun::log::Chunk::from_arrow_msg(&a).expect("chunk");
                if is_blueprint(&id) {
                    blueprint.push(c);
                } else {
                    chunks.push(c);
                }
            }
            LogMsg::BlueprintActivationCommand(_) => {}
        }
    }
    (stores, chunks, blueprint)
}

/// A blueprint's view without its random id: class, name, origin and contents.
pub type BlueprintView = (String, String, String, Vec<String>);

/// The views of an `.rrd`'s blueprint, sorted, and the number of containers.
pub fn rrd_blueprint(path: &Path) -> (Vec<BlueprintView>, usize) {
    let (_, _, chunks) = rrd_stores(path);
    let mut views: std::collections::BTreeMap<String, [String; 3]> = Default::default();
    let mut contents: std::collections::BTreeMap<String, Vec<String>> = Default::default();
    let mut containers = std::collections::BTreeSet::new();
    let text = |c: &rerun::log::Chunk, field: &str| -> Vec<String> {
        c.component_descriptors()
            .filter(|d| d.component.as_str().ends_with(field))
            .flat_map(|d| {
                c.iter_slices::<String>(d.component)
                    .flatten()
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    for c in &chunks {
        let e = c.entity_path().to_string();
        if e.starts_with("/container/") {
            containers.insert(e.clone());
        }
        if let Some(view) = e.strip_prefix("/view/") {
            if let Some(id) = view.strip_suffix("/ViewContents") {
                contents.insert(id.to_string(), text(c, ":query"));
            } else if !view.contains('/') {
                let v = views.entry(view.to_string()).or_default();
                for (i, f) in [":class_identifier", ":display_name", ":space_origin"]
                    .iter()
                    .enumerate()
                {
                    if let Some(x) = text(c, f).into_iter().next() {
                        v[i] = x;
                    }
                }
            }
        }
    }
    let mut out: Vec<_> = views
        .into_iter()
        .map(|(id, [class, name, origin])| {
            (
                class,
                name,
                origin,
                contents.remove(&id).unwrap_or_default(),
            )
        })
        .collect();
    out.sort();
    (out, containers.len())
}

/// A bundle's files with the timings of `metrics.json` zeroed and each `.rrd` replaced by the
/// text of its decoded chunks (Rerun's encoder does not write the same bytes twice; see
/// `geomimic::report::rrd`).
fn without_timings(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    tree(dir)
        .into_iter()
        .map(|(p, bytes)| {
            if p.extension().is_some_and(|e| e == "rrd") {
                let (stores, chunks) = rrd_chunks(&dir.join(&p));
                assert!(
                    chunks.len() > 20,
                    "{}: {} chunks",
                    p.display(),
                    chunks.len()
                );
                let text = format!("{stores:?}\n{chunks:?}");
                (p, text.into_bytes())
            } else if p.file_name().is_some_and(|n| n == "metrics.json") {
                let mut v: serde_json::Value = serde_json::from_slice(&bytes).expect("json");
                v["timings_s"]["analyze"] = 0.0.into();
                v["timings_s"]["replay"] = 0.0.into();
                v["timings_s"]["parts"] = serde_json::Value::Null;
                (p, serde_json::to_vec(&v).expect("json"))
            } else {
                (p, bytes)
            }
        })
        .collect()
}

#[test]
fn same_seed_gives_the_same_bytes_and_report_rebuilds_them_from_disk() {
    let tmp = tempfile::tempdir().expect("tempdir");
    // Two runs of one command (the command is in the provenance, so the same --out).
    let a = tmp.path().join("a");
    let c = tmp.path().join("c");
    small_run(&a);
    std::fs::rename(&a, &c).expect("rename");
    small_run(&a);
    let first = without_timings(&a);
    assert!(first.len() > 20);
    // Everything is the same bytes, the .rrd the same chunks (ids, rows and values).
    assert_eq!(first, without_timings(&c));

    // `report` rebuilds the figures and pages from disk: remove them and compare.
    let b = a.join("planar-grasp");
    std::fs::remove_dir_all(b.join("figures")).expect("rm");
    std::fs::remove_file(b.join("index.html")).expect("rm");
    std::fs::remove_file(b.join("README.md")).expect("rm");
    std::fs::remove_file(b.join("planar-grasp.rrd")).expect("rm");
    let text = run_ok(&["report", &b.display().to_string(), "--rerun"]);
    assert!(text.contains("index.html"), "{text}");
    assert_eq!(without_timings(&a), first);

    // Another seed gives other trials.
    let d = tmp.path().join("d");
    planar_run(&d, &["--trials", "3", "--record", "first:2", "--seed", "8"]);
    assert_ne!(
        std::fs::read(d.join("planar-grasp/tables/trials.csv")).expect("read"),
        std::fs::read(a.join("planar-grasp/tables/trials.csv")).expect("read")
    );
}

#[test]
fn run_refuses_an_existing_bundle_and_force_replaces_it_as_a_whole() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let reports = tmp.path().join("reports");
    small_run(&reports);
    let b = reports.join("planar-grasp");
    let stray = b.join("runs/optimal/trial-9.mcap");
    std::fs::copy(b.join("runs/optimal/trial-0.mcap"), &stray).expect("copy");
    let before = std::fs::read(b.join("metrics.json")).expect("read");
    fails(
        &[
            "run",
            &planar(),
            "--trials",
            "3",
            "--out",
            &reports.display().to_string(),
        ],
        &["planar-grasp", "already exists", "--force"],
    );
    assert_eq!(std::fs::read(b.join("metrics.json")).expect("read"), before);
    planar_run(
        &reports,
        &["--trials", "2", "--record", "first:1", "--force"],
    );
    assert!(!stray.exists(), "the old bundle's files are gone");
    assert!(!b.join("runs/optimal/trial-1.mcap").exists());
    assert_eq!(json(&b.join("metrics.json"))["trials"]["per_strategy"], 2);
}

/// A bundle that fails mid-run while the one before it is still being finished on its own
/// thread: the one before is complete, the failing one leaves nothing, and the error names the
/// damaged file.
#[test]
fn a_failing_bundle_leaves_the_finished_one_before_it_whole() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let recs = tmp.path().join("recs");
    std::fs::create_dir(&recs).expect("mkdir");
    let source = root().join("recordings/planar-grasp");
    for i in 1..=6 {
        let name = format!("demo-{i}.mcap");
        std::fs::copy(source.join(&name), recs.join(&name)).expect("copy");
    }
    // The first recording is read before anything runs; the last one only by the analysis.
    let last = recs.join("demo-6.mcap");
    let bytes = std::fs::read(&last).expect("read");
    std::fs::write(&last, &bytes[..bytes.len() / 2]).expect("write");
    let toml = |name: &str, dir: &Path| {
        let file = tmp.path().join(format!("{name}.toml"));
        let text = std::fs::read_to_string(root().join("analyses/planar-grasp.toml"))
            .expect("read")
            .replace("name = \"planar-grasp\"", &format!("name = \"{name}\""))
            .replace(
                "recordings = [\"../recordings/planar-grasp\"]",
                &format!("recordings = [{:?}]", dir.display().to_string()),
            );
        assert!(text.contains(name), "{text}");
        std::fs::write(&file, text).expect("write");
        file.display().to_string()
    };
    let good = toml("aa-good", &source);
    let broken = toml("bb-broken", &recs);
    let reports = tmp.path().join("reports");
    fails(
        &[
            "run",
            &good,
            &broken,
            "--trials",
            "2",
            "--out",
            &reports.display().to_string(),
        ],
        &["bb-broken", "demo-6.mcap"],
    );
    let done = reports.join("aa-good");
    for f in ["metrics.json", "index.html", "README.md", "aa-good.rrd"] {
        assert!(done.join(f).is_file(), "{f} of the finished bundle");
    }
    let mut left: Vec<String> = std::fs::read_dir(&reports)
        .expect("read_dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(
        left,
        ["aa-good"],
        "no half-built bundle and no hidden folder"
    );
}

#[test]
fn report_and_run_name_what_is_wrong() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let missing = tmp.path().join("nothing");
    fails(
        &["report", &missing.display().to_string()],
        &["nothing", "not a folder"],
    );
    let reports = tmp.path().join("reports");
    small_run(&reports);
    let b = reports.join("planar-grasp");
    // A damaged metrics.json: the file and the place.
    let m = b.join("metrics.json");
    let text = std::fs::read_to_string(&m).expect("read");
    std::fs::write(&m, &text[..text.len() / 2]).expect("write");
    fails(
        &["report", &b.display().to_string()],
        &["metrics.json", "line"],
    );
    std::fs::write(&m, &text).expect("write");
    // A recording changed since the bundle was made.
    let v = json(&m);
    let rec = v["provenance"]["recordings"][0]["file"]
        .as_str()
        .expect("file")
        .to_string();
    let mut edited = v.clone();
    edited["provenance"]["recordings"][0]["sha256"] = "00".repeat(32).into();
    std::fs::write(&m, serde_json::to_vec(&edited).expect("json")).expect("write");
    fails(
        &["report", &b.display().to_string()],
        &[&rec, "sha256", "differs"],
    );
    std::fs::write(&m, &text).expect("write");
    fails(&["run", "--trials", "0", &planar()], &["--trials"]);
    fails(
        &["run", &tmp.path().join("none.toml").display().to_string()],
        &["none.toml"],
    );
}

#[test]
fn pages_need_every_figure_they_were_given() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let reports = tmp.path().join("reports");
    small_run(&reports);
    let b = reports.join("planar-grasp");
    // The planar sweep has no pushes, so no perturbation figure: asking for it is an error
    // naming the file; the figures present are read in page order.
    let e = geomimic::report::bundle::read_bundle(&b, &["replay", "perturbation"])
        .expect_err("no perturbation figure");
    assert!(
        matches!(&e, geomimic::Error::MissingFigure { path } if path.ends_with("figures/perturbation.svg")),
        "{e}"
    );
    std::fs::remove_file(b.join("figures/replay.svg")).expect("rm");
    assert!(matches!(
        geomimic::report::bundle::read_bundle(&b, &["replay"]),
        Err(geomimic::Error::MissingFigure { .. })
    ));
    let c = geomimic::report::bundle::read_bundle(&b, &[]).expect("bundle");
    let stems: Vec<&str> = c.figures.iter().map(|(s, _)| s.as_str()).collect();
    assert_eq!(
        stems,
        [
            "determinants",
            "timelines",
            "ellipses",
            "demonstrations",
            "success"
        ]
    );
    // `report` draws it again.
    run_ok(&["report", &b.display().to_string()]);
    assert!(b.join("figures/replay.svg").is_file());
}

/// The entity paths of an `.rrd`, decoded by Rerun's own decoder.
fn rrd_entities(path: &Path) -> std::collections::BTreeSet<String> {
    rrd_chunks(path)
        .1
        .iter()
        .map(|c| c.entity_path().to_string())
        .collect()
}

#[test]
fn analyze_and_replay_write_the_recording_with_rerun() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("reports");
    run_ok(&[
        "analyze",
        &planar(),
        "--out",
        &out.display().to_string(),
        "--rerun",
    ]);
    let b = out.join("planar-grasp");
    let e = rrd_entities(&b.join("planar-grasp.rrd"));
    for want in [
        "/world/object",
        "/world/demos/demo-1",
        "/world/stages/0",
        "/world/reference/polar",
    ] {
        assert!(e.contains(want), "{want} not in {e:?}");
    }
    assert!(!e.iter().any(|x| x.starts_with("/world/trials")), "{e:?}");
    // Without trials, the 3-D view alone.
    let (views, _) = rrd_blueprint(&b.join("planar-grasp.rrd"));
    assert_eq!(views.len(), 1, "{views:?}");
    assert_eq!((views[0].0.as_str(), views[0].2.as_str()), ("3D", "/world"));
    run_ok(&[
        "replay",
        &b.join("analysis.json").display().to_string(),
        "--trials",
        "1",
        "--strategies",
        "optimal",
        "--out",
        &b.display().to_string(),
        "--rerun",
        "--force",
    ]);
    let e = rrd_entities(&b.join("planar-grasp.rrd"));
    for want in [
        "/world/trials/optimal/0/trail",
        "/world/trials/optimal/0/tcp",
        "/world/trials/optimal/0/robot/planar_link1",
        "/world/trials/optimal/0/command",
        "/world/trials/optimal/0/force",
        "/plots/phase/optimal/0",
        "/plots/cost/optimal/0",
    ] {
        assert!(e.contains(want), "{want} not in {e:?}");
    }
    // The layout the viewer opens with: the 3-D view of world beside a panel per quantity.
    let (views, containers) = rrd_blueprint(&b.join("planar-grasp.rrd"));
    // The 3-D view's contents are written out (to leave robots out where there are several);
    // a panel's are the SDK's default.
    let view = |class: &str, name: &str, origin: &str| {
        let contents = if class == "3D" {
            "+ $origin/**"
        } else {
            "$origin/**"
        };
        (
            class.to_string(),
            name.to_string(),
            origin.to_string(),
            vec![contents.to_string()],
        )
    };
    assert_eq!(
        views,
        [
            view("3D", "world", "/world"),
            view("TimeSeries", "cost", "/plots/cost"),
            view("TimeSeries", "phase", "/plots/phase"),
            view("TimeSeries", "stage", "/plots/stage"),
            view("TimeSeries", "system", "/plots/system"),
        ]
    );
    assert_eq!(containers, 2, "a horizontal split and the stack of panels");
}
