//! Live streaming (`--connect [URL]`, `--spawn`) as a user meets it without a viewer: a bad
//! URL fails before any work, a viewer that does not listen is one warning and the work goes
//! on. What arrives at a real receiver is checked in `.ci/run` with the PyPI `rerun --save`.

use crate::common::{geomimic, root};

/// A local port with nothing listening on it (bound, then released).
fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    l.local_addr().expect("addr").port()
}

#[test]
fn a_bad_connect_url_fails_before_any_work() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let analysis = root().join("analyses/planar-grasp.toml");
    for command in ["analyze", "replay"] {
        let out = tmp.path().join(command);
        let o = geomimic(&[
            command,
            &analysis.display().to_string(),
            "--out",
            &out.display().to_string(),
            "--connect",
            "ftp://somewhere",
        ]);
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{command}: {e}");
        assert!(
            e.contains("connect") && e.contains("ftp://somewhere"),
            "{e}"
        );
        assert!(!e.contains("panicked"), "{e}");
        assert!(!out.exists(), "{command} wrote {}", out.display());
    }
}

#[test]
fn without_a_viewer_listening_the_work_goes_on_with_one_warning() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let analysis = root().join("analyses/planar-grasp.toml");
    let url = format!("rerun+http://127.0.0.1:{}/proxy", free_port());
    let out = tmp.path().join("bundle");
    let o = geomimic(&[
        "replay",
        &analysis.display().to_string(),
        "--trials",
        "1",
        "--strategies",
        "optimal",
        "--out",
        &out.display().to_string(),
        "--rerun",
        "--connect",
        &url,
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert_eq!(e.matches("warning:").count(), 1, "{e}");
    assert!(e.contains(&url), "{e}");
    assert!(out.join("planar-grasp.rrd").is_file());
    assert!(out.join("tables/trials.csv").is_file());
}

#[test]
fn spawn_without_a_viewer_on_path_warns_once_and_goes_on() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let empty = tmp.path().join("bin");
    std::fs::create_dir(&empty).expect("mkdir");
    let out = tmp.path().join("out");
    let analysis = root().join("analyses/planar-grasp.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_geomimic"))
        .args([
            "analyze",
            &analysis.display().to_string(),
            "--out",
            &out.display().to_string(),
            "--spawn",
        ])
        .env("PATH", &empty)
        .output()
        .expect("run geomimic");
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert_eq!(e.matches("warning:").count(), 1, "{e}");
    assert!(out.join("planar-grasp/analysis.json").is_file());
}

#[test]
fn a_viewer_that_goes_away_loses_the_stream_with_one_warning_not_the_work() {
    // Something accepts TCP connections and closes them at once: it listens, but no gRPC
    // arrives. The SDK gives up after 5 s; the replay goes on and writes everything.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let port = listener.local_addr().expect("addr").port();
    std::thread::spawn(move || {
        for s in listener.incoming() {
            drop(s);
        }
    });
    let tmp = tempfile::tempdir().expect("tempdir");
    let analysis = root().join("analyses/planar-grasp.toml");
    let out = tmp.path().join("bundle");
    let o = geomimic(&[
        "replay",
        &analysis.display().to_string(),
        "--trials",
        "2",
        "--strategies",
        "optimal",
        "--record",
        "all",
        "--out",
        &out.display().to_string(),
        "--rerun",
        "--connect",
        &format!("rerun+http://127.0.0.1:{port}/proxy"),
    ]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{e}");
    assert_eq!(e.matches("warning:").count(), 1, "{e}");
    assert!(e.contains("going on without streaming"), "{e}");
    assert!(out.join("planar-grasp.rrd").is_file());
    assert!(out.join("runs/optimal/trial-1.mcap").is_file());
}
