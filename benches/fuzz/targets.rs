//! Fuzz targets: every input geomimic reads, with its seed corpus, its mutations and what must
//! hold of its outcome. Shared by the fuzz driver (`cargo bench --bench fuzz`) and the short
//! fixed-seed run of the integration tests.
//!
//! An input is the seed corpus entry `i % corpus.len()` changed by one to four mutations drawn
//! from a generator seeded with `(seed, target, i)`, so any input is made again from its index
//! alone. Mutations are byte-level (bit flips, interesting integers of 1 to 8 bytes written over
//! length fields, splices, insertions, deletions, truncation) and, for text, token-level
//! (numbers replaced by `nan`, `1e999`, `-0`, `18446744073709551616`..., lines deleted,
//! duplicated or swapped, structural characters inserted); for URDF, joints re-parented (cycles).
//! MCAP seeds come zstd-compressed, LZ4-compressed and uncompressed (with the chunk CRC left
//! out, so that damaged JSON messages reach the JSON parser).
//!
//! The outcome must be `Ok` or `Err` with a message: no panic, and no NaN or infinity in an
//! output (checked on the `Debug` text of what was read, outside string literals).

#![allow(dead_code)]

use std::io::Write as _;
use std::path::{Path, PathBuf};

use geomimic::rng::Rng;

/// What went wrong with one input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Finding {
    /// The parser panicked.
    Panic(String),
    /// A number that is not finite reached an output.
    NotFinite(String),
    /// An error without a message.
    EmptyError,
}

/// The outcome of one input that did not go wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Read.
    Read,
    /// Refused with an error.
    Refused,
}

/// How a target's inputs are mutated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Binary: byte-level mutations.
    Binary,
    /// Text: byte-level and token-level mutations.
    Text,
    /// URDF: text mutations and re-parented joints.
    Urdf,
}

/// A fuzz target.
pub struct Target {
    /// Its name (`--target`).
    pub name: &'static str,
    /// What it reads.
    pub about: &'static str,
    /// Seed inputs.
    pub corpus: Vec<Vec<u8>>,
    /// How inputs are mutated.
    pub kind: Kind,
    run: fn(&Scratch, &[u8]) -> Result<Option<String>, String>,
}

/// A private folder for the targets that read files (`/dev/shm` where it exists).
pub struct Scratch {
    dir: PathBuf,
    root: PathBuf,
}

impl Scratch {
    /// A new folder, removed on drop.
    pub fn new() -> Self {
        let base = if Path::new("/dev/shm").is_dir() {
            PathBuf::from("/dev/shm")
        } else {
            std::env::temp_dir()
        };
        let dir = base
            .join(format!(
                "geomimic-fuzz-{}-{:?}",
                std::process::id(),
                std::thread::current().id()
            ))
            .to_string_lossy()
            .replace(['(', ')'], "")
            .into();
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch folder");
        Self {
            dir,
            root: PathBuf::from(env!("CARGO_MANIFEST_DIR")),
        }
    }

    /// Writes `bytes` as `name` in the folder (replacing it) and returns its path.
    fn file(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.dir.join(name);
        let mut f = std::fs::File::create(&p).expect("scratch file");
        f.write_all(bytes).expect("scratch write");
        p
    }

    /// An empty output folder.
    fn out(&self) -> PathBuf {
        let p = self.dir.join("out");
        let _ = std::fs::remove_dir_all(&p);
        p
    }
}

impl Default for Scratch {
    fn default() -> Self {
        Self::new()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn read(root: &Path, rel: &str) -> Vec<u8> {
    std::fs::read(root.join(rel)).unwrap_or_else(|e| panic!("seed {rel}: {e}"))
}

/// Checks the `Debug` text of an output for NaN and infinities outside string literals.
pub fn not_finite(debug: &str) -> Option<String> {
    let mut outside = String::with_capacity(debug.len());
    let mut in_str = false;
    let mut escaped = false;
    for c in debug.chars() {
        if in_str {
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == '"' {
                in_str = false;
            }
        } else if c == '"' {
            in_str = true;
            outside.push(' ');
        } else {
            outside.push(c);
        }
    }
    let bytes = outside.as_bytes();
    for word in ["NaN", "inf"] {
        for (i, _) in outside.match_indices(word) {
            let before = i.checked_sub(1).map(|k| bytes[k]);
            let after = bytes.get(i + word.len()).copied();
            let alnum = |b: Option<u8>| b.is_some_and(|b| b.is_ascii_alphanumeric() || b == b'_');
            if !alnum(before) && !alnum(after) {
                let from = i.saturating_sub(60);
                let to = (i + 20).min(outside.len());
                return Some(format!(
                    "{word} in the output: ...{}...",
                    outside.get(from..to).unwrap_or(word)
                ));
            }
        }
    }
    None
}

fn check<T: std::fmt::Debug>(r: geomimic::Result<T>) -> Result<Option<String>, String> {
    match r {
        Ok(v) => Ok(not_finite(&format!("{v:?}"))),
        Err(e) => Err(e.to_string()),
    }
}

/// The MCAP file `bytes` with every chunk rewritten by `recode` (compression name, records
/// decompressed, CRC) into (compression name, bytes, CRC).
fn rechunk(bytes: &[u8], recode: impl Fn(&[u8], u32) -> (&'static str, Vec<u8>, u32)) -> Vec<u8> {
    let mut out = bytes[..8].to_vec();
    let mut pos = 8;
    while pos + 9 <= bytes.len() {
        let op = bytes[pos];
        let len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("len")) as usize;
        if pos + 9 + len > bytes.len() {
            break;
        }
        let body = &bytes[pos + 9..pos + 9 + len];
        if op == 0x06 {
            let usize_ = u64::from_le_bytes(body[16..24].try_into().expect("size"));
            let crc = u32::from_le_bytes(body[24..28].try_into().expect("crc"));
            let clen = u32::from_le_bytes(body[28..32].try_into().expect("len")) as usize;
            let compression = &body[32..32 + clen];
            let rec = &body[32 + clen + 8..];
            let plain = match compression {
                b"zstd" => zstd::bulk::decompress(rec, usize_ as usize).expect("zstd seed"),
                b"" => rec.to_vec(),
                _ => panic!("seed chunk compression"),
            };
            let (name, data, crc) = recode(&plain, crc);
            let mut b = body[..24].to_vec();
            b.extend_from_slice(&crc.to_le_bytes());
            b.extend_from_slice(&(name.len() as u32).to_le_bytes());
            b.extend_from_slice(name.as_bytes());
            b.extend_from_slice(&(data.len() as u64).to_le_bytes());
            b.extend_from_slice(&data);
            out.push(op);
            out.extend_from_slice(&(b.len() as u64).to_le_bytes());
            out.extend_from_slice(&b);
        } else {
            out.extend_from_slice(&bytes[pos..pos + 9 + len]);
        }
        pos += 9 + len;
    }
    out.extend_from_slice(&bytes[pos..]);
    out
}

/// An MCAP seed as written (zstd), with LZ4 chunks, and with uncompressed chunks without CRC.
fn mcap_variants(bytes: Vec<u8>) -> Vec<Vec<u8>> {
    let lz4 = rechunk(&bytes, |plain, crc| {
        let mut e = lz4::EncoderBuilder::new()
            .build(Vec::new())
            .expect("lz4 encoder");
        e.write_all(plain).expect("lz4");
        let (data, r) = e.finish();
        r.expect("lz4 finish");
        ("lz4", data, crc)
    });
    let plain = rechunk(&bytes, |plain, _| ("", plain.to_vec(), 0));
    vec![bytes, lz4, plain]
}

/// The CDR payloads of the messages of a ROS 2 bag.
fn cdr_payloads(bag: &[u8]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    geomimic::store::scan_bytes(Path::new("bag.mcap"), bag, |m| {
        if out.len() < 8 {
            out.push(m.data.to_vec());
        }
        Ok(())
    })
    .expect("seed bag");
    out
}

/// Every target, in a fixed order.
pub fn targets() -> Vec<Target> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let demo = read(&root, "recordings/grasp-3d/baseball-demo-1.mcap");
    let planar = read(&root, "recordings/planar-grasp/demo-1.mcap");
    let run = read(
        &root,
        "reports/baselines/planar-grasp/runs/optimal/trial-0.mcap",
    );
    let bag = read(&root, "tests/fixtures/ros2/joint_states.mcap");
    let analysis =
        String::from_utf8(read(&root, "analyses/planar-grasp.toml")).expect("analysis text");
    let analysis = analysis.replace(
        "../recordings",
        &root.join("recordings").display().to_string(),
    );
    let corpus = |rel: &str| read(&root, &format!("tests/fuzz/corpus/{rel}"));
    vec![
        Target {
            name: "mcap",
            about: "MCAP store reader: framing, records, chunk decompression (zstd, LZ4), metadata, attachments",
            corpus: [mcap_variants(demo.clone()), mcap_variants(run.clone())].concat(),
            kind: Kind::Binary,
            run: |_, b| {
                let s = geomimic::store::scan_bytes(Path::new("fuzz.mcap"), b, |_| Ok(()));
                // Damage is reported as warnings on what was read before it.
                match s {
                    Ok(s) if !s.warnings.is_empty() => Err(s.warnings.join("; ")),
                    s => check(s),
                }
            },
        },
        Target {
            name: "take",
            about: "demonstration recordings: JSON pose, transform and joint messages, provenance metadata",
            corpus: [mcap_variants(demo), mcap_variants(planar)].concat(),
            kind: Kind::Binary,
            run: |s, b| match geomimic::store::read_take(&s.file("take.mcap", b)) {
                Ok(t) if !t.warnings.is_empty() => not_finite(&format!("{t:?}"))
                    .map_or(Err(t.warnings.join("; ")), |bad| Ok(Some(bad))),
                t => check(t),
            },
        },
        Target {
            name: "run",
            about: "recorded robot runs: /replay/state, /robot/ee_pose, trial metadata, the URDF attachment",
            corpus: mcap_variants(run),
            kind: Kind::Binary,
            run: |s, b| check(geomimic::replay::runs::read_run(&s.file("trial-0.mcap", b))),
        },
        Target {
            name: "ros2-bag",
            about: "ROS 2 bags (MCAP, CDR sensor_msgs/JointState) ingested as robot runs",
            corpus: vec![bag.clone()],
            kind: Kind::Binary,
            run: |s, b| robot(s, &s.file("bag.mcap", b)),
        },
        Target {
            name: "cdr",
            about: "CDR sensor_msgs/JointState messages",
            corpus: cdr_payloads(&bag),
            kind: Kind::Binary,
            // The decoder hands raw values on; the bag target checks what reaches a recording.
            run: |_, b| {
                geomimic::ingest::decode_joint_state(b)
                    .map(|_| None)
                    .map_err(|e| format!("CDR: {e}"))
            },
        },
        Target {
            name: "csv",
            about: "demonstration tables in CSV, ingested as recordings",
            corpus: vec![corpus("demos.csv")],
            kind: Kind::Text,
            run: |s, b| demos(s, "demos.csv", b),
        },
        Target {
            name: "parquet",
            about: "demonstration tables in Parquet, ingested as recordings",
            corpus: vec![corpus("demos.parquet")],
            kind: Kind::Binary,
            run: |s, b| demos(s, "demos.parquet", b),
        },
        Target {
            name: "robot-csv",
            about: "robot runs as joint tables (CSV), forward kinematics to recordings",
            corpus: vec![corpus("robot.csv")],
            kind: Kind::Text,
            run: |s, b| robot(s, &s.file("run.csv", b)),
        },
        Target {
            name: "aruco",
            about: "ArUco marker tracks (CSV), the hand in the object frame",
            corpus: vec![corpus("aruco.csv")],
            kind: Kind::Text,
            run: |s, b| {
                let input = s.file("aruco.csv", b);
                let out = s.out();
                let opts = geomimic::ingest::MarkerOptions {
                    hand: 7,
                    object: 3,
                    hand_offset: geomimic::coords::Pose3 {
                        position: nalgebra::Vector3::zeros(),
                        orientation: nalgebra::UnitQuaternion::identity(),
                    },
                    task: String::new(),
                    object_spec: None,
                    force: true,
                };
                match geomimic::ingest::ingest_markers(&input, &out, &opts) {
                    Ok(r) => {
                        let rec = geomimic::store::recording_files(std::slice::from_ref(&out))
                            .map_err(|e| e.to_string())?;
                        for f in &rec {
                            if let Some(bad) = check(geomimic::store::read_take(f))? {
                                return Ok(Some(bad));
                            }
                        }
                        Ok(not_finite(&format!("{r:?}")))
                    }
                    Err(e) => Err(e.to_string()),
                }
            },
        },
        Target {
            name: "analysis-toml",
            about: "analysis files (TOML) with their validation",
            corpus: vec![analysis.into_bytes()],
            kind: Kind::Text,
            run: |s, b| {
                check(geomimic::skill::AnalysisSettings::from_file(
                    &s.file("fuzz.toml", b),
                ))
            },
        },
        Target {
            name: "analysis-json",
            about: "stored skills (analysis.json)",
            corpus: vec![read(&root, "reports/baselines/planar-grasp/analysis.json")],
            kind: Kind::Text,
            run: |_, b| {
                check(geomimic::skill::Skill::from_json(
                    b,
                    Path::new("analysis.json"),
                ))
            },
        },
        Target {
            name: "urdf",
            about: "URDF robots: joints, limits, the tree, forward kinematics at zero",
            corpus: vec![
                read(&root, "src/robot/panda.urdf"),
                read(&root, "src/robot/planar_arm.urdf"),
            ],
            kind: Kind::Urdf,
            run: |_, b| {
                let text = std::str::from_utf8(b).map_err(|e| format!("not UTF-8: {e}"))?;
                let robot = geomimic::robot::Robot::from_urdf_str(text, "fuzz.urdf")
                    .map_err(|e| e.to_string())?;
                let chain = robot
                    .chain(robot.default_frame())
                    .map_err(|e| e.to_string())?;
                // Zero need not be within the limits (the Panda's joint 4); the unchecked
                // kinematics runs at any configuration.
                let s = chain.forward_unchecked(&vec![0.0; chain.dof()], true);
                Ok(not_finite(&format!(
                    "{:?}",
                    (s.position, s.rotation, s.jacobian)
                )))
            },
        },
        Target {
            name: "tolerances",
            about: "comparison tolerance files (TOML)",
            corpus: vec![corpus("tolerances.toml")],
            kind: Kind::Text,
            run: |s, b| {
                check(geomimic::compare::Tolerances::from_file(
                    &s.file("tolerances.toml", b),
                ))
            },
        },
    ]
}

/// A robot run (ROS 2 bag or joint table) ingested with the built-in Panda, then read back.
fn robot(s: &Scratch, input: &Path) -> Result<Option<String>, String> {
    let opts = geomimic::ingest::RobotOptions {
        urdf: None,
        frame: None,
        topic: None,
        task: String::new(),
        object: None,
        sort: false,
        force: true,
    };
    match geomimic::ingest::ingest_robot(input, &s.out(), &opts) {
        Ok(rec) => check(geomimic::store::read_take(&rec)),
        Err(e) => Err(e.to_string()),
    }
}

fn demos(s: &Scratch, name: &str, b: &[u8]) -> Result<Option<String>, String> {
    let input = s.file(name, b);
    let out = s.out();
    let opts = geomimic::ingest::DemoOptions {
        demo_column: Some("demo".into()),
        force: true,
        ..Default::default()
    };
    let opts = if name.ends_with(".parquet") {
        geomimic::ingest::DemoOptions {
            demo_column: None,
            ..opts
        }
    } else {
        opts
    };
    match geomimic::ingest::ingest_demos(&input, &out, &opts) {
        Ok(files) => {
            for f in &files {
                if let Some(bad) = check(geomimic::store::read_take(f))? {
                    return Ok(Some(bad));
                }
            }
            Ok(None)
        }
        Err(e) => Err(e.to_string()),
    }
}

impl Target {
    /// Input `index` of the run seeded `seed`.
    pub fn input(&self, seed: u64, index: u64) -> Vec<u8> {
        let mut h = seed ^ 0x6a09_e667_f3bc_c908;
        for b in self.name.bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
        let mut rng = Rng::new(h ^ index.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        let mut data = self.corpus[(index % self.corpus.len() as u64) as usize].clone();
        let n = 1 + (rng.next_u64() % 4) as usize;
        for _ in 0..n {
            mutate(&mut data, self.kind, &mut rng);
        }
        data
    }

    /// What the target says of one input: its output's check or its error.
    pub fn explain(&self, scratch: &Scratch, input: &[u8]) -> String {
        match (self.run)(scratch, input) {
            Ok(None) => "read".into(),
            Ok(Some(bad)) => bad,
            Err(e) => format!("refused: {e}"),
        }
    }

    /// Runs one input: its outcome, or what went wrong.
    pub fn run(&self, scratch: &Scratch, input: &[u8]) -> Result<Outcome, Finding> {
        let r =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| (self.run)(scratch, input)));
        match r {
            Ok(Ok(None)) => Ok(Outcome::Read),
            Ok(Ok(Some(bad))) => Err(Finding::NotFinite(bad)),
            Ok(Err(e)) if e.trim().is_empty() => Err(Finding::EmptyError),
            Ok(Err(_)) => Ok(Outcome::Refused),
            Err(p) => Err(Finding::Panic(
                p.downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "panic".into()),
            )),
        }
    }
}

fn below(rng: &mut Rng, n: usize) -> usize {
    if n == 0 {
        0
    } else {
        (rng.next_u64() % n as u64) as usize
    }
}

const INTERESTING: [u64; 14] = [
    0,
    1,
    2,
    7,
    8,
    0x7f,
    0xff,
    0x7fff,
    0xffff,
    0x7fff_ffff,
    0xffff_ffff,
    0x8000_0000_0000_0000,
    0xffff_ffff_ffff_ffff,
    0x0000_0100_0000_0000,
];

const NUMBERS: [&str; 18] = [
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e999",
    "-1e999",
    "1e308",
    "-0",
    "0",
    "1e-320",
    "18446744073709551616",
    "-1",
    "",
    "3.0.0",
    "0x10",
    "9999999999",
    "1e5",
    "true",
];

const STRUCTURAL: [&[u8]; 16] = [
    b",",
    b"\n",
    b"\"",
    b"=",
    b"[",
    b"]",
    b"{",
    b"}",
    b"<",
    b">",
    b"/>",
    b"\0",
    b"\xff",
    b"\xef\xbb\xbf",
    b"\r\n",
    b"#",
];

/// One mutation of `data`.
fn mutate(data: &mut Vec<u8>, kind: Kind, rng: &mut Rng) {
    let choices = match kind {
        Kind::Binary => 8,
        Kind::Text => 13,
        Kind::Urdf => 14,
    };
    let len = data.len();
    match below(rng, choices) {
        // A bit flip.
        0 if len > 0 => {
            let i = below(rng, len);
            data[i] ^= 1 << below(rng, 8);
        }
        // A random byte.
        1 if len > 0 => {
            let i = below(rng, len);
            data[i] = rng.next_u64() as u8;
        }
        // An interesting integer of 1, 2, 4 or 8 bytes written over the data (length fields).
        2 if len > 0 => {
            let w = [1usize, 2, 4, 8][below(rng, 4)];
            let mut v = INTERESTING[below(rng, INTERESTING.len())];
            if rng.next_u64().is_multiple_of(2) {
                v = v.wrapping_add(below(rng, 16) as u64).wrapping_sub(8);
            }
            let i = below(rng, len);
            let bytes = v.to_le_bytes();
            let n = w.min(len - i);
            data[i..i + n].copy_from_slice(&bytes[..n]);
        }
        // Eight bytes copied from elsewhere in the input.
        3 if len > 8 => {
            let from = below(rng, len - 8);
            let to = below(rng, len - 8);
            let chunk: Vec<u8> = data[from..from + 8].to_vec();
            data[to..to + 8].copy_from_slice(&chunk);
        }
        // Truncation.
        4 => {
            let at = below(rng, len + 1);
            data.truncate(at);
        }
        // Random bytes inserted.
        5 => {
            let at = below(rng, len + 1);
            let n = 1 + below(rng, 16);
            let bytes: Vec<u8> = (0..n).map(|_| rng.next_u64() as u8).collect();
            data.splice(at..at, bytes);
        }
        // A range deleted.
        6 if len > 0 => {
            let at = below(rng, len);
            let n = 1 + below(rng, 64.min(len - at));
            data.drain(at..at + n);
        }
        // A range repeated.
        7 if len > 0 => {
            let at = below(rng, len);
            let n = 1 + below(rng, 256.min(len - at));
            let copy: Vec<u8> = data[at..at + n].to_vec();
            data.splice(at..at, copy);
        }
        // Text: a number replaced.
        8 | 9 => {
            let starts: Vec<usize> = (0..len)
                .filter(|&i| {
                    data[i].is_ascii_digit() && (i == 0 || !data[i - 1].is_ascii_alphanumeric())
                })
                .collect();
            if !starts.is_empty() {
                let s = starts[below(rng, starts.len())];
                let mut e = s;
                while e < len && (data[e].is_ascii_digit() || b".eE-+".contains(&data[e])) {
                    e += 1;
                }
                let with = NUMBERS[below(rng, NUMBERS.len())].as_bytes().to_vec();
                data.splice(s..e, with);
            }
        }
        // Text: a line deleted, repeated or swapped with another.
        10 | 11 => {
            let mut lines: Vec<Vec<u8>> = data.split(|&b| b == b'\n').map(<[u8]>::to_vec).collect();
            let n = lines.len();
            let i = below(rng, n);
            match below(rng, 3) {
                0 => {
                    lines.remove(i);
                }
                1 => {
                    let l = lines[i].clone();
                    lines.insert(i, l);
                }
                _ => lines.swap(i, below(rng, n)),
            }
            *data = lines.join(&b'\n');
        }
        // Text: a structural character inserted.
        12 => {
            let at = below(rng, len + 1);
            let s = STRUCTURAL[below(rng, STRUCTURAL.len())];
            data.splice(at..at, s.iter().copied());
        }
        // URDF: a joint's parent link replaced by another joint's child (cycles, two roots).
        13 => {
            let text = String::from_utf8_lossy(data).into_owned();
            let parents: Vec<(usize, usize)> = spans(&text, "<parent link=\"");
            let children: Vec<(usize, usize)> = spans(&text, "<child link=\"");
            if !parents.is_empty() && !children.is_empty() {
                let (ps, pe) = parents[below(rng, parents.len())];
                let (cs, ce) = children[below(rng, children.len())];
                let child = text[cs..ce].to_string();
                let mut t = text.clone();
                t.replace_range(ps..pe, &child);
                *data = t.into_bytes();
            }
        }
        _ => {}
    }
}

/// The spans of the values following each `prefix` up to the next quote.
fn spans(text: &str, prefix: &str) -> Vec<(usize, usize)> {
    text.match_indices(prefix)
        .filter_map(|(i, _)| {
            let s = i + prefix.len();
            text[s..].find('"').map(|e| (s, s + e))
        })
        .collect()
}
