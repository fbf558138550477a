//! Helpers shared by the end-to-end test files (`mod common;` in each): temporary files, the
//! fast-engage platform file, waiting for a child process, a free loopback port. Each test file
//! uses only some of them.
#![allow(dead_code)]

use std::io::Read;
use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus};
use std::thread;
use std::time::{Duration, Instant};

/// A per-process file `name` in the test target's temporary folder `dir`.
pub fn tmp(dir: &str, name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{}-{name}", std::process::id()))
}

/// The default platform file with a fast engage (0.5 s) and a park position 5 cm below
/// neutral, with `edit` applied, written to `path`.
pub fn platform_file(path: PathBuf, edit: impl Fn(String) -> String) -> PathBuf {
    let mut out = String::new();
    for line in washout_kinematics::DEFAULT_PLATFORM_TOML.lines() {
        out.push_str(line);
        out.push('\n');
        if line.trim() == "[hydraulics]" {
            out.push_str("engage_time_s = 0.5\npark_displacement = -0.05\n");
        }
    }
    assert!(
        out.contains("engage_time_s = 0.5"),
        "the default platform file has a [hydraulics] table"
    );
    std::fs::write(&path, edit(out)).unwrap();
    path
}

/// [`platform_file`] unedited.
pub fn fast_platform_file(path: PathBuf) -> PathBuf {
    platform_file(path, |t| t)
}

/// Everything `r` yields until its end, as text (read errors end it).
pub fn read_all<R: Read>(mut r: R) -> String {
    let mut s = String::new();
    let _ = r.read_to_string(&mut s);
    s
}

/// The child's exit status, or `None` when it has not exited within `limit`.
pub fn wait_timeout(child: &mut Child, limit: Duration) -> Option<ExitStatus> {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        thread::sleep(Duration::from_millis(2));
    }
    None
}

/// A loopback TCP address that was free a moment ago.
pub fn free_tcp_port() -> SocketAddr {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
}
