//! End to end with the real binary on loopback: the host's plumbing around `washout drive`.
//!
//! * A closed log pipe (`2>&1 | head -c 2000`), a closed stdout, closed stdout and stderr, and
//!   a stderr pipe nobody reads: the drive runs to its end, parks and exits 0; the lost log
//!   lines are counted in the summary.
//! * SIGKILL at several moments of a `record:FILE,sim` drive: the recording ends in a whole
//!   row, and its last row's wall-clock time is within 0.2 s of the kill.
//! * A control client reconnecting at once after the previous one closed is served, 60 of 60.
//!
//! The platform is the default IFV base with a fast engage (0.5 s) and a park position 5 cm
//! below neutral, to keep the tests short.
use crate::common;

use common::{free_tcp_port, wait_timeout};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::thread;
use std::time::{Duration, Instant};

use washout_live::summary::DriveSummary;

const EXE: &str = env!("CARGO_BIN_EXE_washout");

fn tmp(name: &str) -> PathBuf {
    common::tmp("drive_plumbing", name)
}

fn fast_platform_file(test: &str) -> PathBuf {
    common::fast_platform_file(tmp(&format!("{test}-platform.toml")))
}

/// Single-quoted for `sh`.
fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

/// The recording's rows as fields; panics on a torn last row or a row of the wrong width.
fn recording_rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    assert!(
        text.ends_with('\n'),
        "{}: torn last row {:?}",
        path.display(),
        text.lines().last()
    );
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows: Vec<Vec<String>> = lines
        .map(|l| {
            let f: Vec<String> = l.split(',').map(String::from).collect();
            assert_eq!(f.len(), header.len(), "{}: row {l:?}", path.display());
            f
        })
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column `{name}` in {header:?}"))
}

/// Checks of a finished drive of `--duration-s 3` that wrote `summary` and `recording`: it
/// drove its whole duration, and the base ended parked.
fn check_drove_and_parked(summary: &Path, recording: &Path) -> DriveSummary {
    let s: DriveSummary = serde_json::from_str(&std::fs::read_to_string(summary).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", summary.display()));
    let driven = s.drive_ticks as f64 / s.rate_hz;
    assert!(driven >= 3.0 - 1.5 / s.rate_hz, "drove {driven} s: {s:?}");
    assert_eq!(s.stroke_violations, 0);
    let (header, rows) = recording_rows(recording);
    let state = column(&header, "state");
    assert!(rows.iter().any(|r| r[state] == "engaged"), "never engaged");
    assert_eq!(rows.last().unwrap()[state], "parked", "ends parked");
    s
}

/// `washout drive --duration-s 3 ... 2>&1 | head -c 2000`, exactly as an operator would run it,
/// with the status line every 0.1 s so that many log lines meet the closed pipe while driving:
/// the drive drives its 3 s, parks and exits 0 (`PIPESTATUS`), the lost log lines and summary
/// lines are counted.
#[test]
fn a_closed_log_pipe_does_not_end_the_drive() {
    let platform = fast_platform_file("head");
    let summary = tmp("head-summary.json");
    let rec = tmp("head-rec.csv");
    let script = format!(
        "{exe} drive --duration-s 3 --status-every-s 0.1 --platform {platform} --rig record:{rec},sim \
         --summary-json {summary} 2>&1 | head -c 2000 >/dev/null; echo \"status ${{PIPESTATUS[0]}}\"",
        exe = quote(Path::new(EXE)),
        platform = quote(&platform),
        rec = quote(&rec),
        summary = quote(&summary),
    );
    let mut child = Command::new("bash")
        .args(["-c", &script])
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let status = wait_timeout(&mut child, Duration::from_secs(40)).expect("the drive ends");
    let mut out = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(status.success(), "bash: {status}\n{err}");
    assert_eq!(out.trim(), "status 0", "washout's own exit status\n{err}");
    let s = check_drove_and_parked(&summary, &rec);
    // More than 30 status lines and the summary went to the closed pipe.
    assert!(s.log_write_errors >= 10, "{s:?}");
    assert!(s.stdout_write_errors >= 1, "{s:?}");
}

/// Stdout's read end closed before the drive starts (stderr read by the test): the summary's
/// lines are refused, the drive exits 0 after parking, nothing panics, the logs are complete.
#[test]
fn a_closed_stdout_does_not_crash_the_summary() {
    let platform = fast_platform_file("stdout");
    let summary = tmp("stdout-summary.json");
    let rec = tmp("stdout-rec.csv");
    let mut child = Command::new(EXE)
        .args(["drive", "--duration-s", "3", "--rig"])
        .arg(format!("record:{},sim", rec.display()))
        .arg("--platform")
        .arg(&platform)
        .arg("--summary-json")
        .arg(&summary)
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut err_pipe = child.stderr.take().unwrap();
    let reader = thread::spawn(move || {
        let mut s = String::new();
        let _ = err_pipe.read_to_string(&mut s);
        s
    });
    let status = wait_timeout(&mut child, Duration::from_secs(40)).expect("the drive ends");
    let err = reader.join().unwrap();
    assert!(status.success(), "{status}\n{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("engaged: driving"), "{err}");
    let s = check_drove_and_parked(&summary, &rec);
    assert_eq!(s.log_write_errors, 0, "stderr was read: {s:?}");
    assert!(s.stdout_write_errors >= 1, "{s:?}");
}

/// Stdout and stderr pipes whose read ends the test closes before the drive starts: the same.
#[test]
fn closed_stdout_and_stderr_do_not_end_the_drive() {
    let platform = fast_platform_file("both");
    let summary = tmp("both-summary.json");
    let rec = tmp("both-rec.csv");
    let mut child = Command::new(EXE)
        .args([
            "drive",
            "--duration-s",
            "3",
            "--status-every-s",
            "0.1",
            "--rig",
        ])
        .arg(format!("record:{},sim", rec.display()))
        .arg("--platform")
        .arg(&platform)
        .arg("--summary-json")
        .arg(&summary)
        .env("RUST_LOG", "info")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    drop(child.stderr.take());
    let status = wait_timeout(&mut child, Duration::from_secs(40)).expect("the drive ends");
    assert!(status.success(), "{status}");
    let s = check_drove_and_parked(&summary, &rec);
    assert!(s.log_write_errors >= 30, "{s:?}");
    assert!(s.stdout_write_errors >= 1, "{s:?}");
}

/// A stderr pipe nobody reads (a stuck log shipper), the status line every tick: the pipe fills
/// within the drive, yet the drive runs its 3 s at its rate, parks and exits 0 (the log lines
/// still buffered at the exit are given up after a bounded wait).
#[test]
fn a_stderr_nobody_reads_does_not_stall_the_drive() {
    let platform = fast_platform_file("stuck");
    let summary = tmp("stuck-summary.json");
    let rec = tmp("stuck-rec.csv");
    let start = Instant::now();
    let mut child = Command::new(EXE)
        .args([
            "drive",
            "--duration-s",
            "3",
            "--status-every-s",
            "0.01",
            "--rig",
        ])
        .arg(format!("record:{},sim", rec.display()))
        .arg("--platform")
        .arg(&platform)
        .arg("--summary-json")
        .arg(&summary)
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let unread = child.stderr.take();
    let status = wait_timeout(&mut child, Duration::from_secs(30)).expect("the drive ends");
    let took = start.elapsed();
    // Then read what the pipe held: more than a pipe's worth was logged, so it was full.
    let mut held = Vec::new();
    unread.unwrap().read_to_end(&mut held).unwrap();
    assert!(status.success(), "{status}");
    let s = check_drove_and_parked(&summary, &rec);
    println!(
        "took {took:?}; lateness max {} µs, skipped {}; log write errors {}; the pipe held {} bytes",
        s.lateness_max_us,
        s.skipped,
        s.log_write_errors,
        held.len()
    );
    assert!(held.len() >= 60_000, "the pipe held {} bytes", held.len());
    assert!(s.lateness_max_us < 250_000, "{s:?}");
}

/// One `record:FILE,sim` drive killed with SIGKILL `after` the recorder started: (time lost, s,
/// an upper bound; rows). The recorder's start is bounded from below by the last moment the
/// file had no complete header (the recorder takes its clock after writing the header).
fn kill_recording_after(name: &str, after: Duration) -> (f64, usize) {
    let platform = fast_platform_file(name);
    let rec = tmp(&format!("{name}.csv"));
    let _ = std::fs::remove_file(&rec);
    let mut child = Command::new(EXE)
        .args(["drive", "--duration-s", "30", "--rig"])
        .arg(format!("record:{},sim", rec.display()))
        .arg("--platform")
        .arg(&platform)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let header = washout_rig::recorder::CSV_HEADER;
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut before_start = Instant::now();
    loop {
        let complete = std::fs::read(&rec)
            .map(|b| b.len() > header.len() && b.starts_with(header.as_bytes()))
            .unwrap_or(false);
        if complete {
            break;
        }
        before_start = Instant::now();
        assert!(before_start < deadline, "no recording at {}", rec.display());
        thread::sleep(Duration::from_micros(500));
    }
    thread::sleep((before_start + after).saturating_duration_since(Instant::now()));
    child.kill().unwrap();
    let killed = before_start.elapsed().as_secs_f64();
    let status = wait_timeout(&mut child, Duration::from_secs(10)).expect("killed");
    assert!(!status.success());
    let (header, rows) = recording_rows(&rec);
    let wall = column(&header, "wall_t");
    let last: f64 = rows.last().expect("rows")[wall].parse().unwrap();
    // Wall-clock time is monotonic.
    let mut prev = 0.0;
    for r in &rows {
        let w: f64 = r[wall].parse().unwrap();
        assert!(w >= prev, "wall_t {w} after {prev}");
        prev = w;
    }
    let _ = std::fs::remove_file(&rec);
    (killed - last, rows.len())
}

#[test]
fn a_killed_drive_loses_at_most_0_2_s_of_its_recording() {
    for (k, ms) in [180u64, 530, 1270, 2045].into_iter().enumerate() {
        let (lost, rows) = kill_recording_after(&format!("kill{k}"), Duration::from_millis(ms));
        println!(
            "SIGKILL {ms} ms after the recorder started: {rows} rows, at most {lost:.3} s lost"
        );
        assert!(rows > 0);
        assert!(
            lost <= 0.2,
            "killed at {ms} ms: {lost:.3} s of the recording lost ({rows} rows)"
        );
    }
}

/// A supervising script's pattern: 60 rounds of connect, `status`, read the answer, close and
/// connect again at once (0-5 ms later). Every round is served `ok`, none refused busy; then
/// `quit` ends the drive, exit 0, with 61 clients and no busy refusal in the summary.
#[test]
fn a_control_client_reconnecting_at_once_is_served_60_of_60() {
    let platform = fast_platform_file("reconnect");
    let summary = tmp("reconnect-summary.json");
    let addr = free_tcp_port();
    let mut child = Command::new(EXE)
        .args(["drive", "--duration-s", "60", "--rig", "sim", "--control"])
        .arg(addr.to_string())
        .arg("--platform")
        .arg(&platform)
        .arg("--summary-json")
        .arg(&summary)
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let err = BufReader::new(child.stderr.take().unwrap());
    let (tx, lines) = std::sync::mpsc::channel();
    thread::spawn(move || {
        for line in err.lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    let end = Instant::now() + Duration::from_secs(20);
    loop {
        let left = end.saturating_duration_since(Instant::now());
        let line = lines.recv_timeout(left).expect("control port listening");
        if line.contains("control port listening") {
            break;
        }
    }
    let ask = |cmd: &str| -> String {
        let mut c = TcpStream::connect(addr).unwrap();
        c.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        c.write_all(format!("{cmd}\n").as_bytes()).unwrap();
        let mut answer = String::new();
        let _ = BufReader::new(&c).read_line(&mut answer);
        answer
    };
    let (mut ok, mut busy, mut gaps) = (0, 0, Vec::new());
    let mut closed: Option<Instant> = None;
    for _ in 0..60 {
        if let Some(t) = closed {
            gaps.push(t.elapsed());
        }
        let answer = ask("status");
        closed = Some(Instant::now());
        if answer.starts_with("ok ") {
            ok += 1;
        } else if answer.starts_with("err busy") {
            busy += 1;
        }
    }
    let worst_gap = gaps.iter().max().copied().unwrap_or_default();
    println!("{ok} of 60 served, {busy} refused busy; longest reconnect gap {worst_gap:?}");
    let quit = ask("quit");
    let status = wait_timeout(&mut child, Duration::from_secs(20)).expect("the drive ends");
    assert!(status.success(), "{status}");
    assert_eq!((ok, busy), (60, 0));
    assert!(worst_gap < Duration::from_millis(5), "{worst_gap:?}");
    assert!(quit.starts_with("ok "), "{quit}");
    let s: DriveSummary =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(
        (s.control_clients, s.control_refused_busy),
        (61, 0),
        "{s:?}"
    );
}
