//! Helpers shared by the test tiers (`mod common;` in `tests/fast/main.rs` and
//! `tests/realtime/main.rs`, `use crate::common;` in their modules): temporary files, the
//! fast-engage platform file, waiting for a child process, a free loopback port, the emulated
//! base ([`Emu`]) and a drive child ([`DriveProc`]). Each test module uses only some of them.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read};
use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

/// The `washout` binary under test.
pub const EXE: &str = env!("CARGO_BIN_EXE_washout");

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

/// The value of a `key value` line.
pub fn counter(out: &str, key: &str) -> f64 {
    out.lines()
        .find_map(|l| l.strip_prefix(key).and_then(|v| v.strip_prefix(' ')))
        .unwrap_or_else(|| panic!("no `{key}` in\n{out}"))
        .trim()
        .parse()
        .unwrap_or_else(|_| panic!("`{key}` is not a number in\n{out}"))
}

/// `washout rig-emulator` on an ephemeral loopback port; its stdout (counters) and stderr
/// (warnings) are collected.
pub struct Emu {
    pub child: Child,
    pub addr: SocketAddr,
    rest: Option<JoinHandle<String>>,
    err: Option<JoinHandle<String>>,
}

impl Emu {
    pub fn start(platform: &Path, extra: &[&str]) -> Emu {
        let mut child = Command::new(EXE)
            .args(["rig-emulator", "--listen", "127.0.0.1:0", "--platform"])
            .arg(platform)
            .args(extra)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let err = child.stderr.take().unwrap();
        let err = Some(thread::spawn(move || read_all(err)));
        let mut first = String::new();
        out.read_line(&mut first).unwrap();
        let addr = first
            .trim()
            .strip_prefix("listening on ")
            .unwrap_or_else(|| panic!("unexpected first line {first:?}"))
            .parse()
            .unwrap();
        let rest = Some(thread::spawn(move || {
            read_all::<BufReader<ChildStdout>>(out)
        }));
        Emu {
            child,
            addr,
            rest,
            err,
        }
    }

    /// SIGTERM by pid; the counters it prints and its log.
    pub fn terminate(&mut self) -> (String, String) {
        let pid = self.child.id().to_string();
        let ok = Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success();
        assert!(ok, "kill -TERM {pid}");
        let status =
            wait_timeout(&mut self.child, Duration::from_secs(10)).expect("emulator exits");
        assert!(status.success(), "emulator: {status}");
        let out = self.rest.take().unwrap().join().unwrap();
        let err = self.err.take().unwrap().join().unwrap();
        (out, err)
    }
}

impl Drop for Emu {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A drive child with its stderr lines forwarded to a channel (and kept).
pub struct DriveProc {
    pub child: Child,
    pub lines: mpsc::Receiver<String>,
    pub stderr: Vec<String>,
    stdout: Option<JoinHandle<String>>,
    pub started: Instant,
}

impl DriveProc {
    pub fn start(args: &[&str], platform: &Path) -> DriveProc {
        let started = Instant::now();
        let mut child = Command::new(EXE)
            .arg("drive")
            .args(args)
            .arg("--platform")
            .arg(platform)
            .env("RUST_LOG", "info")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let err = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let out = child.stdout.take().unwrap();
        let stdout = Some(thread::spawn(move || read_all(out)));
        DriveProc {
            child,
            lines,
            stderr: Vec::new(),
            stdout,
            started,
        }
    }

    /// Wait for a stderr line containing `text`.
    pub fn wait_for(&mut self, text: &str, limit: Duration) {
        let end = Instant::now() + limit;
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    let hit = l.contains(text);
                    self.stderr.push(l);
                    if hit {
                        return;
                    }
                }
                Err(_) => break,
            }
        }
        panic!(
            "no `{text}` on the drive's stderr within {limit:?}:\n{}",
            self.stderr.join("\n")
        );
    }

    /// Wait for the exit: status, time since the start, stdout, stderr.
    pub fn finish(
        &mut self,
        limit: Duration,
    ) -> (std::process::ExitStatus, Duration, String, String) {
        let status = wait_timeout(&mut self.child, limit).unwrap_or_else(|| {
            panic!(
                "the drive did not exit within {limit:?}:\n{}",
                self.stderr.join("\n")
            )
        });
        let took = self.started.elapsed();
        let out = self.stdout.take().unwrap().join().unwrap();
        while let Ok(l) = self.lines.recv_timeout(Duration::from_millis(200)) {
            self.stderr.push(l);
        }
        (status, took, out, self.stderr.join("\n"))
    }
}

impl Drop for DriveProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A number after `key` on the summary line starting with `prefix`.
pub fn summary_number(out: &str, prefix: &str, key: &str) -> f64 {
    let line = out
        .lines()
        .find(|l| l.starts_with(prefix))
        .unwrap_or_else(|| panic!("no {prefix} line in\n{out}"));
    let i = line
        .find(key)
        .unwrap_or_else(|| panic!("`{key}` in {line}"))
        + key.len();
    line[i..]
        .trim_start()
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .next()
        .unwrap()
        .parse()
        .unwrap()
}
