//! Mutation fuzzing of every parser on stable Rust.
//!
//! ```text
//! cargo bench --bench fuzz -- [--target NAME,...] [--count 1000000] [--seed 0] [--jobs 2]
//!                             [--chunk 20000] [--time-limit-s 10] [--list]
//! cargo bench --bench fuzz -- --explain TARGET FROM TO    (what the target says of each input)
//! ```
//!
//! Each target's inputs (see `targets.rs`) run in child processes of this program, a chunk of
//! indices each, so that an abort or a hang ends one child, not the run. A child announces every
//! index before running it; when it dies, the last index it announced is the input that killed
//! it, and the run goes on after it. Per input:
//! - a panic is caught and reported;
//! - allocation is capped at what was allocated before the input plus 256 MiB plus 1,024 times
//!   the input's length (the global allocator refuses beyond it, which aborts the child);
//! - a watchdog thread ends the child after `--time-limit-s` seconds on one input (a hang);
//! - no NaN or infinity may reach an output.
//!
//! Every finding is written to `target/fuzz-findings/<target>/<seed>-<index>.bin` with the
//! reason; the exit code is 1 if there was any. Regression inputs (fixed crashes) live in
//! `tests/fuzz/regressions/<target>/` and are read by the integration tests.

use std::io::{BufRead, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

mod targets;

#[global_allocator]
static ALLOC: cap::Cap<std::alloc::System> = cap::Cap::new(std::alloc::System, usize::MAX);

/// Allocation allowed per input beyond what was allocated before it: this plus 1,024 bytes per
/// input byte.
const ALLOC_BASE: usize = 256 << 20;
const ALLOC_PER_BYTE: usize = 1024;

struct Options {
    targets: Vec<String>,
    count: u64,
    seed: u64,
    jobs: usize,
    chunk: u64,
    time_limit: Duration,
    child: Option<(String, u64, u64)>,
}

fn usage(msg: &str) -> ! {
    eprintln!("fuzz: {msg}");
    eprintln!(
        "usage: cargo bench --bench fuzz -- [--target NAME,...] [--count N] [--seed S] \
         [--jobs J] [--chunk K] [--time-limit-s T] [--list]"
    );
    std::process::exit(2)
}

fn parse_options() -> Options {
    let mut o = Options {
        targets: Vec::new(),
        count: 10_000,
        seed: 0,
        jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
        chunk: 20_000,
        time_limit: Duration::from_secs(10),
        child: None,
    };
    let mut args = std::env::args().skip(1);
    let num = |v: Option<String>, name: &str| -> u64 {
        v.and_then(|s| s.replace('_', "").parse().ok())
            .unwrap_or_else(|| usage(&format!("{name} needs a whole number")))
    };
    while let Some(a) = args.next() {
        match a.as_str() {
            // cargo bench passes --bench to every harness.
            "--bench" => {}
            "--list" => {
                for t in targets::targets() {
                    println!("{:<14} {} seed inputs  {}", t.name, t.corpus.len(), t.about);
                }
                std::process::exit(0);
            }
            "--target" => {
                o.targets = args
                    .next()
                    .unwrap_or_else(|| usage("--target needs names"))
                    .split(',')
                    .map(str::to_string)
                    .collect()
            }
            "--count" => o.count = num(args.next(), "--count"),
            "--seed" => o.seed = num(args.next(), "--seed"),
            "--jobs" => o.jobs = num(args.next(), "--jobs").max(1) as usize,
            "--chunk" => o.chunk = num(args.next(), "--chunk").max(1),
            "--time-limit-s" => {
                o.time_limit = Duration::from_secs(num(args.next(), "--time-limit-s"))
            }
            "--explain" => {
                let name = args
                    .next()
                    .unwrap_or_else(|| usage("--explain needs a target"));
                let from = num(args.next(), "--explain FROM");
                let to = num(args.next(), "--explain TO");
                let all = targets::targets();
                let t = all
                    .iter()
                    .find(|t| t.name == name)
                    .unwrap_or_else(|| usage(&format!("unknown target `{name}`")));
                let scratch = targets::Scratch::new();
                for i in from..to {
                    println!("{i}: {}", t.explain(&scratch, &t.input(o.seed, i)));
                }
                std::process::exit(0);
            }
            "--child" => {
                let name = args
                    .next()
                    .unwrap_or_else(|| usage("--child needs a target"));
                let from = num(args.next(), "--child FROM");
                let to = num(args.next(), "--child TO");
                o.child = Some((name, from, to));
            }
            other => usage(&format!("unknown argument `{other}`")),
        }
    }
    o
}

fn main() {
    let o = parse_options();
    if let Some((name, from, to)) = &o.child {
        child(name, o.seed, *from, *to, o.time_limit);
    }
    parent(&o);
}

/// Runs inputs `from..to` of one target; prints `at I` before each, `finding I KIND MESSAGE`
/// for each finding and `done READ REFUSED` at the end.
fn child(name: &str, seed: u64, from: u64, to: u64, limit: Duration) -> ! {
    std::panic::set_hook(Box::new(|_| {}));
    let all = targets::targets();
    let Some(target) = all.into_iter().find(|t| t.name == name) else {
        usage(&format!("unknown target `{name}`"))
    };
    let scratch = targets::Scratch::new();
    static CURRENT: AtomicU64 = AtomicU64::new(u64::MAX);
    static STARTED_MS: AtomicU64 = AtomicU64::new(0);
    let epoch = Instant::now();
    std::thread::spawn(move || {
        loop {
            std::thread::sleep(Duration::from_millis(50));
            let i = CURRENT.load(Ordering::SeqCst);
            let started = STARTED_MS.load(Ordering::SeqCst);
            let now = epoch.elapsed().as_millis() as u64;
            if i != u64::MAX && now.saturating_sub(started) > limit.as_millis() as u64 {
                let mut out = std::io::stdout().lock();
                let _ = writeln!(out, "hang\t{i}");
                let _ = out.flush();
                std::process::exit(3);
            }
        }
    });
    let (mut read, mut refused) = (0u64, 0u64);
    let stdout = std::io::stdout();
    for i in from..to {
        let input = target.input(seed, i);
        {
            let mut out = stdout.lock();
            let _ = writeln!(out, "at\t{i}");
            let _ = out.flush();
        }
        STARTED_MS.store(epoch.elapsed().as_millis() as u64, Ordering::SeqCst);
        CURRENT.store(i, Ordering::SeqCst);
        let bound = ALLOC.allocated() + ALLOC_BASE + ALLOC_PER_BYTE * input.len();
        let _ = ALLOC.set_limit(bound);
        let r = target.run(&scratch, &input);
        let _ = ALLOC.set_limit(usize::MAX);
        CURRENT.store(u64::MAX, Ordering::SeqCst);
        match r {
            Ok(targets::Outcome::Read) => read += 1,
            Ok(targets::Outcome::Refused) => refused += 1,
            Err(f) => {
                let text = format!("{f:?}").replace(['\t', '\n'], " ");
                let mut out = stdout.lock();
                let _ = writeln!(out, "finding\t{i}\t{text}");
                let _ = out.flush();
            }
        }
    }
    let mut out = stdout.lock();
    let _ = writeln!(out, "done\t{read}\t{refused}");
    let _ = out.flush();
    std::process::exit(0)
}

#[derive(Default)]
struct Tally {
    run: u64,
    read: u64,
    refused: u64,
    findings: Vec<(u64, String)>,
}

/// Runs `from..to` in children until done, restarting after an input that ends a child.
fn run_range(name: &str, o: &Options, mut from: u64, to: u64, tally: &Mutex<Tally>) {
    let exe = std::env::current_exe().expect("own path");
    while from < to {
        let mut child = Command::new(&exe)
            .args([
                "--child",
                name,
                &from.to_string(),
                &to.to_string(),
                "--seed",
                &o.seed.to_string(),
                "--time-limit-s",
                &o.time_limit.as_secs().to_string(),
            ])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start a child");
        let stdout = child.stdout.take().expect("child stdout");
        let mut last = None;
        let mut done = None;
        let mut hang = None;
        let mut findings = Vec::new();
        for line in std::io::BufReader::new(stdout).lines() {
            let Ok(line) = line else { break };
            let mut f = line.splitn(3, '\t');
            match (f.next(), f.next(), f.next()) {
                (Some("at"), Some(i), _) => last = i.parse::<u64>().ok(),
                (Some("finding"), Some(i), Some(m)) => {
                    if let Ok(i) = i.parse() {
                        findings.push((i, m.to_string()));
                    }
                }
                (Some("hang"), Some(i), _) => hang = i.parse::<u64>().ok(),
                (Some("done"), Some(r), Some(x)) => {
                    done = Some((r.parse::<u64>().unwrap_or(0), x.parse::<u64>().unwrap_or(0)))
                }
                _ => {}
            }
        }
        let mut stderr = String::new();
        if let Some(mut e) = child.stderr.take() {
            let _ = std::io::Read::read_to_string(&mut e, &mut stderr);
        }
        let status = child.wait().expect("wait for a child");
        let mut t = tally.lock().expect("tally");
        t.findings.extend(findings.iter().cloned());
        let failed_at = if let Some((r, x)) = done {
            t.read += r;
            t.refused += x;
            t.run += to - from;
            None
        } else if let Some(i) = hang {
            Some((i, format!("Hang (over {} s)", o.time_limit.as_secs())))
        } else {
            let i = last.unwrap_or(from);
            let why = stderr
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("")
                .to_string();
            Some((i, format!("Abort ({status}): {why}")))
        };
        match failed_at {
            None => return,
            Some((i, why)) => {
                // The inputs before `i` ran; count them as the child did not get to say.
                t.run += i + 1 - from;
                t.findings.push((i, why));
                from = i + 1;
            }
        }
    }
}

fn parent(o: &Options) {
    let all = targets::targets();
    for n in &o.targets {
        if !all.iter().any(|t| t.name == n) {
            usage(&format!("unknown target `{n}` (see --list)"));
        }
    }
    let chosen: Vec<&targets::Target> = all
        .iter()
        .filter(|t| o.targets.is_empty() || o.targets.iter().any(|n| n == t.name))
        .collect();
    let findings_dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-findings");
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    println!(
        "{:<14} {:>9} {:>9} {:>9} {:>8} {:>9} {:>10}",
        "target", "inputs", "read", "refused", "findings", "seconds", "inputs/s"
    );
    let mut any = false;
    for t in chosen {
        let start = Instant::now();
        let tally = Mutex::new(Tally::default());
        let chunks: Vec<(u64, u64)> = (0..o.count)
            .step_by(o.chunk as usize)
            .map(|a| (a, (a + o.chunk).min(o.count)))
            .collect();
        let next = AtomicU64::new(0);
        std::thread::scope(|s| {
            for _ in 0..o.jobs {
                s.spawn(|| {
                    loop {
                        let k = next.fetch_add(1, Ordering::SeqCst) as usize;
                        let Some(&(a, b)) = chunks.get(k) else { break };
                        run_range(t.name, o, a, b, &tally);
                        if terminal {
                            let done = tally.lock().map(|t| t.run).unwrap_or(0);
                            eprint!("\r{}: {done}/{} inputs", t.name, o.count);
                        }
                    }
                });
            }
        });
        if terminal {
            eprint!("\r\x1b[K");
        }
        let mut tally = tally.into_inner().expect("tally");
        tally.findings.sort();
        let secs = start.elapsed().as_secs_f64();
        println!(
            "{:<14} {:>9} {:>9} {:>9} {:>8} {:>9.1} {:>10.0}",
            t.name,
            tally.run,
            tally.read,
            tally.refused,
            tally.findings.len(),
            secs,
            tally.run as f64 / secs.max(1e-9)
        );
        for (i, why) in &tally.findings {
            any = true;
            let dir = findings_dir.join(t.name);
            let _ = std::fs::create_dir_all(&dir);
            let file = dir.join(format!("{}-{i}.bin", o.seed));
            let _ = std::fs::write(&file, t.input(o.seed, *i));
            let _ = std::fs::write(file.with_extension("txt"), format!("{why}\n"));
            println!("  input {i}: {why}\n    -> {}", file.display());
        }
    }
    std::process::exit(i32::from(any));
}
