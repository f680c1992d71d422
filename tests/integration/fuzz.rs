//! The fuzz targets of `benches/fuzz` in a short fixed-seed run, and the inputs that once
//! crashed a parser (`tests/fuzz/regressions/<target>/`), each refused with a message.

#[path = "../../benches/fuzz/targets.rs"]
mod targets;

use std::path::PathBuf;

use targets::{Outcome, Scratch, not_finite, targets};

/// Inputs per target in `cargo test` (the README gives the command for a million).
const SHORT_RUN: u64 = 3_000;

#[test]
fn every_seed_input_is_read() {
    let scratch = Scratch::new();
    for t in targets() {
        for (k, seed) in t.corpus.iter().enumerate() {
            assert_eq!(
                t.run(&scratch, seed),
                Ok(Outcome::Read),
                "{} seed {k}: {}",
                t.name,
                t.explain(&scratch, seed)
            );
        }
    }
}

#[test]
fn a_short_fixed_seed_run_of_every_target_finds_nothing() {
    let all = targets();
    let names: Vec<&str> = all.iter().map(|t| t.name).collect();
    assert_eq!(
        names,
        [
            "mcap",
            "take",
            "run",
            "ros2-bag",
            "cdr",
            "csv",
            "parquet",
            "robot-csv",
            "aruco",
            "analysis-toml",
            "analysis-json",
            "urdf",
            "tolerances"
        ]
    );
    // Two threads, a target each at a time.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let findings = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..2 {
            s.spawn(|| {
                let scratch = Scratch::new();
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some(t) = all.get(k) else { break };
                    let (mut read, mut refused) = (0, 0);
                    for i in 0..SHORT_RUN {
                        match t.run(&scratch, &t.input(0, i)) {
                            Ok(Outcome::Read) => read += 1,
                            Ok(Outcome::Refused) => refused += 1,
                            Err(f) => findings.lock().expect("findings").push((t.name, i, f)),
                        }
                    }
                    // Both kinds of outcome occur: the mutations reach past the first check.
                    assert!(
                        read > 0 && refused > 0,
                        "{}: {read} read, {refused} refused",
                        t.name
                    );
                }
            });
        }
    });
    let findings = findings.into_inner().expect("findings");
    assert!(findings.is_empty(), "{findings:#?}");
}

/// The same index gives the same input, another seed another.
#[test]
fn inputs_are_made_again_from_their_index() {
    for t in targets() {
        assert_eq!(t.input(3, 17), t.input(3, 17), "{}", t.name);
        let differ = (0..20).any(|i| t.input(3, i) != t.input(4, i));
        assert!(differ, "{}", t.name);
    }
}

#[test]
fn the_output_check_finds_nan_and_infinities_outside_strings() {
    assert!(not_finite("Pose { x: 1.0, y: NaN }").is_some());
    assert!(not_finite("[0.5, -inf]").is_some());
    assert!(not_finite("[inf]").is_some());
    assert!(not_finite("Take { topic: \"NaN inf\", v: 1.0, info: 2 }").is_none());
    assert!(not_finite("Name(\"a \\\" NaN\")").is_none());
    assert!(not_finite("Infinity { nano: 3 }").is_none());
}

/// Every committed input that crashed a parser: read or refused, with the message expected.
#[test]
fn inputs_that_once_crashed_are_refused_with_a_message() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz/regressions");
    let expected: &[(&str, &str, &str)] = &[
        // (target, file, text in what the target says)
        (
            "mcap",
            "chunk-claims-exabytes.mcap",
            "its header says 2484643538981054845",
        ),
        (
            "mcap",
            "string-claims-4-gib.mcap",
            "`profile` needs 4294967295 bytes",
        ),
        (
            "run",
            "attachment-shorter-than-its-header.mcap",
            "Attachment record: `media_type`",
        ),
        (
            "ros2-bag",
            "chunk-claims-exabytes.mcap",
            "its header says 2484643538981054845",
        ),
        (
            "urdf",
            "cycle-beside-the-tree.urdf",
            "the joints form a cycle through link",
        ),
        (
            "parquet",
            "polars-asserts-on-a-page-offset.parquet",
            "is damaged",
        ),
        (
            "parquet",
            "quaternion-whose-square-overflows.parquet",
            "read",
        ),
        (
            "parquet",
            "polars-asserts-on-a-value-count.parquet",
            "is damaged",
        ),
        (
            "parquet",
            "time-column-shorter-than-the-table.parquet",
            "damaged",
        ),
        (
            "parquet",
            "page-claims-negative-values.parquet",
            "page at 4: -58 values in 102 bytes",
        ),
    ];
    let all = targets();
    let scratch = Scratch::new();
    let mut seen = 0;
    for dir in std::fs::read_dir(&root).expect("regressions") {
        let dir = dir.expect("entry").path();
        let name = dir
            .file_name()
            .expect("name")
            .to_string_lossy()
            .into_owned();
        let t = all
            .iter()
            .find(|t| t.name == name)
            .unwrap_or_else(|| panic!("no target `{name}`"));
        for f in std::fs::read_dir(&dir).expect("files") {
            let f = f.expect("entry").path();
            let file = f.file_name().expect("name").to_string_lossy().into_owned();
            let input = std::fs::read(&f).expect("input");
            let r = t.run(&scratch, &input);
            assert!(r.is_ok(), "{name}/{file}: {r:?}");
            let said = t.explain(&scratch, &input);
            let (_, _, text) = expected
                .iter()
                .find(|(n, fl, _)| *n == name && *fl == file)
                .unwrap_or_else(|| panic!("{name}/{file} has no expected message here"));
            assert!(said.contains(text), "{name}/{file}: {said}");
            seen += 1;
        }
    }
    assert_eq!(seen, expected.len());
}
