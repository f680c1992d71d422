//! Temporary files left behind by killed writers.
//!
//! Every file is written as `.NAME.PID.tmp` beside its destination and renamed when complete
//! ([`temporary`]). A process killed with `kill -9` cannot remove its temporary file; the
//! next write into the same folder does: [`temporary`] removes every `.NAME.PID.tmp` whose
//! process no longer runs, once per folder and process, and says so on standard error.
//! Whether a process runs is read from `/proc/PID`; where there is no `/proc`, nothing is
//! removed. Files of running processes (including this one) are never touched.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Folders already swept by this process.
static SWEPT: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());

/// The temporary name a file (or bundle folder) bound for `dest` is built under,
/// `.NAME.PID.tmp` beside it, after sweeping the folder of stale ones ([`sweep`]).
pub fn temporary(dest: &Path) -> PathBuf {
    let dir = dest
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = dest
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "file".into());
    let first = SWEPT
        .lock()
        .map(|mut s| s.insert(dir.to_path_buf()))
        .unwrap_or(false);
    if first {
        for s in sweep(dir) {
            eprintln!(
                "note: removed {}, left by process {} which no longer runs",
                s.path.display(),
                s.pid
            );
        }
    }
    dir.join(format!(".{name}.{}.tmp", std::process::id()))
}

/// A temporary file removed by [`sweep`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stale {
    /// The file or folder removed.
    pub path: PathBuf,
    /// The process that wrote it.
    pub pid: u32,
}

/// The writer's process id in a temporary name `.NAME.PID.tmp`, if it is one.
pub fn temporary_pid(file_name: &str) -> Option<u32> {
    let rest = file_name.strip_prefix('.')?.strip_suffix(".tmp")?;
    let (name, pid) = rest.rsplit_once('.')?;
    if name.is_empty() || pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Whether process `pid` runs, or `None` where this cannot be told (no `/proc`).
fn running(pid: u32) -> Option<bool> {
    let proc = Path::new("/proc");
    proc.join("self")
        .exists()
        .then(|| proc.join(pid.to_string()).exists())
}

/// Removes from `dir` the temporary files and folders of processes that no longer run; returns
/// what was removed, sorted. Anything that cannot be read or removed is left alone.
pub fn sweep(dir: &Path) -> Vec<Stale> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut removed = Vec::new();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(temporary_pid) else {
            continue;
        };
        if pid == std::process::id() || running(pid) != Some(false) {
            continue;
        }
        let path = entry.path();
        let gone = match entry.file_type() {
            Ok(t) if t.is_dir() => std::fs::remove_dir_all(&path),
            Ok(_) => std::fs::remove_file(&path),
            Err(e) => Err(e),
        };
        if gone.is_ok() {
            removed.push(Stale { path, pid });
        }
    }
    removed.sort_by(|a, b| a.path.cmp(&b.path));
    removed
}
