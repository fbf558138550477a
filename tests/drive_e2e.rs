//! End-to-end over loopback with the real binaries: `washout rig-emulator` as a child process
//! and `washout drive` onto it through the Moog UDP link.
//!
//! * `drive_follows_and_switches_mode_over_the_link`: a 10 s drive with a `mode mpc` switch on
//!   the control port half-way; the recorded setpoints and feedback (`record:FILE,moog://...`)
//!   stay within the stroke and the emulated cylinders follow the setpoints; the emulator's
//!   own counters (printed on SIGTERM) show no ignored frame, no fault and displacements within
//!   the stroke.
//! * `drive_stops_when_the_base_dies`: the emulator is killed mid-drive; the drive must exit
//!   non-zero with a clear message within 0.5 s (the link's feedback timeout is 200 ms).
//! * `emulator_cli_ignores_bad_datagrams`: truncated, oversized and NaN frames and a frame from
//!   an unconfigured peer are ignored and counted by the emulator process, which still answers
//!   a good frame afterwards.
//!
//! The platform is the default IFV base with a fast engage (0.5 s) and a park position 5 cm
//! below neutral, to keep the tests short.
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::mpsc;
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use washout_kinematics::Platform;
use washout_rig::protocol::{lengths_from_displacements, CommandFrame, CommandWord, ResponseFrame};

const EXE: &str = env!("CARGO_BIN_EXE_washout");

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("drive_e2e");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{}-{name}", std::process::id()))
}

/// The default platform file with a fast engage, written to a temporary file.
fn fast_platform_file(test: &str) -> PathBuf {
    let text = washout_kinematics::DEFAULT_PLATFORM_TOML;
    assert!(
        text.trim_end().lines().any(|l| l.trim() == "[hydraulics]"),
        "the default platform file has a [hydraulics] table"
    );
    let mut out = String::new();
    for line in text.lines() {
        out.push_str(line);
        out.push('\n');
        if line.trim() == "[hydraulics]" {
            out.push_str("engage_time_s = 0.5\npark_displacement = -0.05\n");
        }
    }
    let path = tmp(&format!("{test}-platform.toml"));
    std::fs::write(&path, out).unwrap();
    path
}

struct Emu {
    child: Child,
    addr: SocketAddr,
    rest: Option<JoinHandle<String>>,
}

impl Emu {
    fn start(platform: &Path, extra: &[&str]) -> Emu {
        let mut child = Command::new(EXE)
            .args(["rig-emulator", "--listen", "127.0.0.1:0", "--platform"])
            .arg(platform)
            .args(extra)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut first = String::new();
        out.read_line(&mut first).unwrap();
        let addr = first
            .trim()
            .strip_prefix("listening on ")
            .unwrap_or_else(|| panic!("unexpected first line {first:?}"))
            .parse()
            .unwrap();
        let rest = thread::spawn(move || read_all(out));
        Emu {
            child,
            addr,
            rest: Some(rest),
        }
    }

    /// SIGTERM by pid, then the counters it prints.
    fn terminate(&mut self) -> (bool, String) {
        let pid = self.child.id().to_string();
        let ok = Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success();
        assert!(ok, "kill -TERM {pid}");
        let status =
            wait_timeout(&mut self.child, Duration::from_secs(10)).expect("emulator exits");
        let out = self.rest.take().unwrap().join().unwrap();
        (status.success(), out)
    }
}

impl Drop for Emu {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn read_all(mut r: BufReader<ChildStdout>) -> String {
    let mut s = String::new();
    let _ = r.read_to_string(&mut s);
    s
}

fn wait_timeout(child: &mut Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if let Some(s) = child.try_wait().unwrap() {
            return Some(s);
        }
        thread::sleep(Duration::from_millis(2));
    }
    None
}

/// The value of a `key value` line.
fn counter(out: &str, key: &str) -> f64 {
    out.lines()
        .find_map(|l| l.strip_prefix(key).and_then(|v| v.strip_prefix(' ')))
        .unwrap_or_else(|| panic!("no `{key}` in\n{out}"))
        .trim()
        .parse()
        .unwrap_or_else(|_| panic!("`{key}` is not a number in\n{out}"))
}

fn free_tcp_port() -> SocketAddr {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
}

/// A drive child with its stderr lines forwarded to a channel (and kept).
struct DriveProc {
    child: Child,
    lines: mpsc::Receiver<String>,
    stderr: Vec<String>,
    stdout: Option<JoinHandle<String>>,
}

impl DriveProc {
    fn start(args: &[&str], platform: &Path) -> DriveProc {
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
        let out = BufReader::new(child.stdout.take().unwrap());
        let stdout = Some(thread::spawn(move || read_all(out)));
        DriveProc {
            child,
            lines,
            stderr: Vec::new(),
            stdout,
        }
    }

    /// Wait for a stderr line containing `text`.
    fn wait_for(&mut self, text: &str, limit: Duration) {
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

    fn finish(&mut self, limit: Duration) -> (std::process::ExitStatus, String, String) {
        let status = wait_timeout(&mut self.child, limit).expect("the drive exits");
        let out = self.stdout.take().unwrap().join().unwrap();
        while let Ok(l) = self.lines.recv_timeout(Duration::from_millis(200)) {
            self.stderr.push(l);
        }
        (status, out, self.stderr.join("\n"))
    }
}

impl Drop for DriveProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One control command over a fresh line, one answer line.
fn control(stream: &mut TcpStream, reader: &mut BufReader<TcpStream>, cmd: &str) -> String {
    stream.write_all(cmd.as_bytes()).unwrap();
    stream.write_all(b"\n").unwrap();
    let mut line = String::new();
    reader.read_line(&mut line).unwrap();
    line.trim_end().to_string()
}

#[test]
fn drive_follows_and_switches_mode_over_the_link() {
    let platform_file = fast_platform_file("follow");
    let platform = Platform::from_file(&platform_file).unwrap();
    let mut emu = Emu::start(&platform_file, &[]);
    let csv = tmp("drive.csv");
    let ctl = free_tcp_port();
    let rig = format!("record:{},moog://{}", csv.display(), emu.addr);
    let mut drive = DriveProc::start(
        &[
            "--rig",
            &rig,
            "--loop",
            "--duration-s",
            "10",
            "--mode",
            "classical",
            "--control",
            &ctl.to_string(),
        ],
        &platform_file,
    );
    drive.wait_for("engaged: driving", Duration::from_secs(20));
    let engaged_at = Instant::now();
    let mut stream = TcpStream::connect(ctl).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    let s = control(&mut stream, &mut reader, "status");
    assert!(
        s.starts_with("ok state=driving") && s.contains("mode=classical"),
        "{s}"
    );
    // Half-way through the drive (during the lane change of the second pass is fine too).
    thread::sleep(Duration::from_secs(5).saturating_sub(engaged_at.elapsed()));
    let r = control(&mut stream, &mut reader, "mode mpc");
    assert_eq!(r, "ok mode mpc");
    let r = control(&mut stream, &mut reader, "mode fast");
    assert!(r.starts_with("err "), "{r}");
    thread::sleep(Duration::from_millis(500));
    let s = control(&mut stream, &mut reader, "status");
    assert!(s.contains("mode=mpc") && s.contains("switches=1"), "{s}");
    drop(reader);
    drop(stream);

    let (status, out, err) = drive.finish(Duration::from_secs(40));
    println!("{out}");
    assert!(status.success(), "drive failed: {status}\n{err}");
    assert!(out.contains("final mode mpc · mode switches 1"), "{out}");
    assert!(err.contains("cueing switched (bumpless)"), "{err}");

    let (ok, counters) = emu.terminate();
    println!("{counters}");
    assert!(ok, "the emulator exits 0 on SIGTERM");
    assert!(counter(&counters, "frames_ok") > 1000.0);
    assert_eq!(counter(&counters, "ignored"), 0.0);
    assert_eq!(counter(&counters, "range_faults"), 0.0);
    assert_eq!(counter(&counters, "watchdog_trips"), 0.0);
    assert!(counters.contains("state parked"), "{counters}");
    assert!(counter(&counters, "displacement_min") >= platform.stroke_min - 1e-9);
    assert!(counter(&counters, "displacement_max") <= platform.stroke_max + 1e-9);

    check_recording(&csv, &platform);
}

/// Setpoints and feedback of the recording: within the stroke, and the feedback follows the
/// setpoints while engaged.
fn check_recording(csv: &Path, platform: &Platform) {
    let text = std::fs::read_to_string(csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let sp: Vec<usize> = (1..=6).map(|i| col(&format!("sp_v{i}"))).collect();
    let fb: Vec<usize> = (1..=6).map(|i| col(&format!("fb_v{i}"))).collect();
    let state = col("state");
    let (mut engaged, mut worst, mut sq, mut n, mut sp_max) = (0usize, 0.0f64, 0.0, 0usize, 0.0f64);
    let mut prev: Option<Vec<f64>> = None;
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| f[i].parse::<f64>().unwrap();
        if f[state] == "error" {
            panic!("a poll failed during the drive: {line}");
        }
        let s: Vec<f64> = sp.iter().map(|&i| num(i)).collect();
        for &v in &s {
            assert!(
                v >= platform.stroke_min && v <= platform.stroke_max,
                "setpoint {v}: {line}"
            );
        }
        if f[state] != "offline" {
            for &i in &fb {
                let v = num(i);
                assert!(
                    v >= platform.stroke_min - 1e-6 && v <= platform.stroke_max + 1e-6,
                    "{line}"
                );
            }
        }
        if f[state] == "engaged" {
            engaged += 1;
            // The feedback is the emulator's state when it answered this tick's frame, about
            // one tick behind the setpoint: compare with the previous tick's setpoint.
            if let Some(p) = &prev {
                for (j, &i) in fb.iter().enumerate() {
                    let e = num(i) - p[j];
                    worst = worst.max(e.abs());
                    sq += e * e;
                    n += 1;
                    sp_max = sp_max.max(p[j].abs());
                }
            }
            prev = Some(s);
        } else {
            prev = None;
        }
    }
    let rms = (sq / n.max(1) as f64).sqrt();
    println!(
        "engaged rows {engaged}: |setpoint| max {:.1} mm, tracking error rms {:.2} mm, max {:.2} mm",
        1e3 * sp_max,
        1e3 * rms,
        1e3 * worst
    );
    assert!(engaged >= 900, "only {engaged} engaged rows");
    assert!(sp_max > 0.02, "the drive hardly moved: {sp_max} m");
    // Position loop Kp = 40/s without feed-forward (length mode): a lag error of about
    // v / Kp (0.1 m/s -> 2.5 mm) plus a tick of transport and jitter.
    assert!(
        rms < 0.1 * sp_max,
        "rms {rms} m vs setpoint amplitude {sp_max} m"
    );
    assert!(worst < 0.03, "worst tracking error {worst} m");
}

#[test]
fn drive_stops_when_the_base_dies() {
    let platform_file = fast_platform_file("killed");
    let mut emu = Emu::start(&platform_file, &[]);
    let rig = format!("moog://{}", emu.addr);
    let mut drive = DriveProc::start(
        &["--rig", &rig, "--loop", "--duration-s", "30"],
        &platform_file,
    );
    drive.wait_for("engaged: driving", Duration::from_secs(20));
    thread::sleep(Duration::from_millis(1000));
    emu.child.kill().unwrap();
    let killed = Instant::now();
    let status = wait_timeout(&mut drive.child, Duration::from_secs(10)).expect("the drive exits");
    let latency = killed.elapsed();
    let (_, out, err) = drive.finish(Duration::from_secs(1));
    println!("drive exited {latency:?} after the emulator was killed ({status})\n{out}");
    assert!(!status.success(), "the drive must fail: {status}");
    assert!(
        err.contains("error: motion base feedback lost: no feedback from the motion base for"),
        "{err}"
    );
    let warn_lines = err
        .lines()
        .filter(|l| l.contains("motion base feedback lost:"))
        .count();
    assert_eq!(
        warn_lines, 2,
        "one log line and the final error line:\n{err}"
    );
    assert!(
        latency < Duration::from_millis(500),
        "detected after {latency:?}"
    );
    assert!(
        latency >= Duration::from_millis(200),
        "faster than the timeout: {latency:?}"
    );
}

#[test]
fn emulator_cli_ignores_bad_datagrams() {
    let platform_file = fast_platform_file("bad");
    let platform = Platform::from_file(&platform_file).unwrap();
    let host = UdpSocket::bind("127.0.0.1:0").unwrap();
    host.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let host_addr = host.local_addr().unwrap().to_string();
    let mut emu = Emu::start(&platform_file, &["--allowed-peer", &host_addr]);
    let good = CommandFrame {
        command: CommandWord::NewPosition,
        values: lengths_from_displacements(&platform, &nalgebra::Vector6::zeros()),
    }
    .encode();
    let mut nan = good;
    nan[8..12].copy_from_slice(&f32::NAN.to_be_bytes());
    assert!(CommandFrame::decode(&nan).is_err());
    let mut long = good.to_vec();
    long.push(0);
    host.send_to(&good[..31], emu.addr).unwrap();
    host.send_to(&long, emu.addr).unwrap();
    host.send_to(&nan, emu.addr).unwrap();
    let stranger = UdpSocket::bind("127.0.0.1:0").unwrap();
    stranger.send_to(&good, emu.addr).unwrap();
    // None of these is answered; the good frame from the host is.
    thread::sleep(Duration::from_millis(100));
    host.send_to(&good, emu.addr).unwrap();
    let mut buf = [0u8; 128];
    let (n, from) = host
        .recv_from(&mut buf)
        .expect("an answer to the good frame");
    assert_eq!(from, emu.addr);
    let r = ResponseFrame::decode(&buf[..n]).unwrap();
    assert_eq!(r.state.rig_state(), washout_rig::RigState::Parked);
    stranger
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    assert!(
        stranger.recv_from(&mut buf).is_err(),
        "the stranger got an answer"
    );

    let (ok, counters) = emu.terminate();
    assert!(ok);
    assert_eq!(counter(&counters, "wrong_size"), 2.0, "{counters}");
    assert_eq!(counter(&counters, "non_finite"), 1.0, "{counters}");
    assert_eq!(counter(&counters, "wrong_peer"), 1.0, "{counters}");
    assert_eq!(counter(&counters, "ignored"), 4.0, "{counters}");
    assert_eq!(counter(&counters, "frames_ok"), 1.0, "{counters}");
    assert_eq!(counter(&counters, "responses_sent"), 1.0, "{counters}");
}

/// A fault reported by the base stops the drive with one clear line: the emulator is given a
/// platform whose stroke is only ±5 cm, so the MPC's lane-change setpoints (inside the drive's
/// own ±33 cm) are out of its range, it latches CMD_RANGE_ERR and faults; the drive must say so and
/// exit non-zero.
#[test]
fn drive_stops_on_a_base_fault() {
    let platform_file = fast_platform_file("fault");
    let narrow = tmp("fault-narrow-platform.toml");
    let text = std::fs::read_to_string(&platform_file)
        .unwrap()
        .replace("stroke_min = -0.33", "stroke_min = -0.05")
        .replace("stroke_max = 0.33", "stroke_max = 0.05");
    assert!(text.contains("stroke_max = 0.05"));
    std::fs::write(&narrow, text).unwrap();
    let emu = Emu::start(&narrow, &[]);
    let rig = format!("moog://{}", emu.addr);
    // The MPC uses about 60 % of the stroke on the lane change, far beyond ±5 cm.
    let mut drive = DriveProc::start(
        &[
            "--rig",
            &rig,
            "--mode",
            "mpc",
            "--loop",
            "--duration-s",
            "30",
        ],
        &platform_file,
    );
    let status = wait_timeout(&mut drive.child, Duration::from_secs(25)).expect("the drive exits");
    let (_, out, err) = drive.finish(Duration::from_secs(1));
    println!("{out}");
    assert!(
        !status.success(),
        "the drive must fail on a base fault: {status}"
    );
    assert!(err.contains("motion base fault"), "{err}");
    assert!(err.contains("CMD_RANGE_ERR"), "the fault is named: {err}");
    drop(emu);
}

/// Live UDP vehicle input through the CLI: packets of a sustained 2 m/s² forward acceleration
/// move the platform (recorded setpoints leave neutral), a wrong-magic, a NaN and a duplicate
/// packet are rejected and counted by kind, and after the sender stops the input goes stale
/// (counted) while the drive keeps running and washes out.
#[test]
fn drive_takes_live_udp_input() {
    use washout::drive::input::MotionPacket;
    let platform_file = fast_platform_file("udp");
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let input = format!("127.0.0.1:{port}");
    let rec = tmp("udp-record.csv");
    let rig = format!("record:{}", rec.display());
    let mut drive = DriveProc::start(
        &["--udp-input", &input, "--rig", &rig, "--duration-s", "4"],
        &platform_file,
    );
    drive.wait_for("engaged: driving", Duration::from_secs(10));
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut seq = 0u32;
    let packet = |seq: u32, ax: f64| MotionPacket {
        seq,
        t: seq as f64 * 0.01,
        accel: [ax, 0.0, 0.0],
        omega: [0.0; 3],
    };
    for k in 0..150 {
        seq += 1;
        tx.send_to(&packet(seq, 2.0).encode(), &input).unwrap();
        if k == 50 {
            let mut bad = packet(seq + 1, 2.0).encode();
            bad[0] ^= 0xff; // wrong magic
            tx.send_to(&bad, &input).unwrap();
            tx.send_to(&packet(seq + 1, f64::NAN).encode(), &input)
                .unwrap();
            tx.send_to(&packet(seq, 2.0).encode(), &input).unwrap(); // duplicate
        }
        thread::sleep(Duration::from_millis(10));
    }
    let (status, out, err) = drive.finish(Duration::from_secs(20));
    assert!(status.success(), "{status}\n{err}");
    let line = out
        .lines()
        .find(|l| l.starts_with("input:"))
        .unwrap_or_else(|| panic!("no input line in\n{out}"));
    let num = |key: &str| -> u64 {
        let i = line
            .find(key)
            .unwrap_or_else(|| panic!("`{key}` in {line}"))
            + key.len();
        line[i..]
            .trim_start()
            .split(|c: char| !c.is_ascii_digit())
            .next()
            .unwrap()
            .parse()
            .unwrap()
    };
    assert!(num("accepted") >= 100, "{line}");
    assert_eq!(num("magic"), 1, "{line}");
    assert_eq!(num("non-finite"), 1, "{line}");
    assert_eq!(num("order"), 1, "{line}");
    assert!(
        num("stale ticks") >= 100,
        "the input must go stale after the sender stops: {line}"
    );
    // The recorded setpoints left neutral while the packets came.
    let csv = std::fs::read_to_string(&rec).unwrap();
    let mut max_sp: f64 = 0.0;
    for l in csv.lines().skip(1) {
        let f: Vec<&str> = l.split(',').collect();
        for v in &f[2..8] {
            if let Ok(x) = v.parse::<f64>() {
                max_sp = max_sp.max(x.abs());
            }
        }
    }
    assert!(max_sp > 0.001, "setpoints never left neutral: {max_sp} m");
}

/// A base that answers every datagram but never leaves standby: the drive gives up after
/// `--engage-timeout-s`, says so with the state it saw, and commands park before it exits.
#[test]
fn drive_gives_up_when_the_base_never_engages() {
    let platform = Platform::default_ifv();
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(50)))
        .unwrap();
    let addr = sock.local_addr().unwrap();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop2 = stop.clone();
    let parked =
        lengths_from_displacements(&platform, &nalgebra::Vector6::repeat(platform.stroke_min));
    let base: JoinHandle<Vec<CommandWord>> = thread::spawn(move || {
        let mut seen = Vec::new();
        let mut buf = [0u8; 256];
        while !stop2.load(std::sync::atomic::Ordering::Relaxed) {
            let Ok((n, peer)) = sock.recv_from(&mut buf) else {
                continue;
            };
            if let Ok(cmd) = CommandFrame::decode(&buf[..n]) {
                seen.push(cmd.command);
            }
            let reply = ResponseFrame {
                faults: washout_rig::Faults::NONE,
                discrete_io: 0,
                state: washout_rig::protocol::MachineState::Standby,
                values: parked,
            };
            let _ = sock.send_to(&reply.encode(), peer);
        }
        seen
    });
    let started = Instant::now();
    let mut child = Command::new(EXE)
        .args([
            "drive",
            "--rig",
            &format!("moog://{addr}"),
            "--engage-timeout-s",
            "1",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let status = wait_timeout(&mut child, Duration::from_secs(10));
    let took = started.elapsed();
    if status.is_none() {
        let _ = child.kill();
    }
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let seen = base.join().unwrap();
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    let status = status.unwrap_or_else(|| panic!("the drive did not give up within 10 s: {err}"));
    assert!(!status.success(), "the drive must fail: {err}");
    assert!(
        err.contains("did not engage within 1 s") && err.contains("state"),
        "{err}"
    );
    assert!(
        took >= Duration::from_millis(950) && took < Duration::from_secs(10),
        "gave up after {took:?}"
    );
    assert!(
        seen.contains(&CommandWord::Engage),
        "engage requested: {seen:?}"
    );
    assert_eq!(
        seen.last(),
        Some(&CommandWord::Park),
        "park last: {:?}",
        &seen[seen.len().saturating_sub(5)..]
    );
}

fn poll_state(
    stream: &mut TcpStream,
    reader: &mut BufReader<TcpStream>,
    state: &str,
    limit: Duration,
) -> String {
    let end = Instant::now() + limit;
    loop {
        let s = control(stream, reader, "status");
        if s.starts_with(&format!("ok state={state} ")) {
            return s;
        }
        assert!(
            Instant::now() < end,
            "no `state={state}` within {limit:?}: last {s}"
        );
        thread::sleep(Duration::from_millis(50));
    }
}

/// `park` on the control port washes out and parks while the drive keeps running; `engage`
/// brings the base back and the drive continues; `quit` parks and ends it with success.
#[test]
fn drive_parks_and_engages_again_on_the_control_port() {
    let platform_file = fast_platform_file("park");
    let mut emu = Emu::start(&platform_file, &[]);
    let ctl = free_tcp_port();
    let rig = format!("moog://{}", emu.addr);
    let mut drive = DriveProc::start(
        &["--rig", &rig, "--loop", "--control", &ctl.to_string()],
        &platform_file,
    );
    drive.wait_for("engaged: driving", Duration::from_secs(20));
    let mut stream = TcpStream::connect(ctl).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut reader = BufReader::new(stream.try_clone().unwrap());
    assert_eq!(
        control(&mut stream, &mut reader, "engage"),
        "ok engaged already"
    );
    assert_eq!(control(&mut stream, &mut reader, "park"), "ok parking");
    let s = poll_state(&mut stream, &mut reader, "parked", Duration::from_secs(20));
    assert!(s.contains("rig=parked"), "{s}");
    assert_eq!(
        control(&mut stream, &mut reader, "park"),
        "ok parked already"
    );
    assert_eq!(control(&mut stream, &mut reader, "engage"), "ok engaging");
    let s = poll_state(&mut stream, &mut reader, "driving", Duration::from_secs(20));
    assert!(s.contains("rig=engaged"), "{s}");
    assert_eq!(control(&mut stream, &mut reader, "quit"), "ok quitting");
    drop(reader);
    drop(stream);
    let (status, out, err) = drive.finish(Duration::from_secs(30));
    println!("{out}");
    assert!(status.success(), "drive failed: {status}\n{err}");
    assert!(
        err.contains("park requested") && err.contains("engage requested"),
        "{err}"
    );
    let (ok, counters) = emu.terminate();
    assert!(ok, "{counters}");
    assert!(counters.contains("state parked"), "{counters}");
    assert_eq!(counter(&counters, "range_faults"), 0.0);
}

/// The `timing:` line's maximum lateness, µs.
fn max_lateness_us(summary: &str) -> f64 {
    let line = summary
        .lines()
        .find(|l| l.starts_with("timing:"))
        .unwrap_or_else(|| panic!("no timing line in\n{summary}"));
    let after = line.split("max ").nth(1).expect("max field");
    after.split(' ').next().unwrap().parse().unwrap()
}

/// The defect: 500 KB of bare newlines on the control port made a tick 409 ms late and let the
/// base's watchdog fault; an idle client blocked everyone. Now the flood is worked off a few
/// lines per tick (and its client dropped once it stops reading answers), a second client is
/// refused busy, and the drive keeps its rate and ends normally.
#[test]
fn control_flood_and_idle_client_leave_the_loop_alone() {
    let platform_file = fast_platform_file("flood");
    let mut emu = Emu::start(&platform_file, &[]);
    let ctl = free_tcp_port();
    let rig = format!("moog://{}", emu.addr);
    let mut drive = DriveProc::start(
        &[
            "--rig",
            &rig,
            "--loop",
            "--duration-s",
            "5",
            "--control",
            &ctl.to_string(),
        ],
        &platform_file,
    );
    drive.wait_for("engaged: driving", Duration::from_secs(20));
    let flood = TcpStream::connect(ctl).unwrap();
    flood
        .set_write_timeout(Some(Duration::from_secs(8)))
        .unwrap();
    let writer = thread::spawn(move || {
        let mut flood = flood;
        let chunk = vec![b'\n'; 4096];
        let mut sent = 0usize;
        while sent < 500_000 {
            match flood.write(&chunk) {
                Ok(n) => sent += n,
                Err(_) => break,
            }
        }
        // Kept open (never reading the answers): a closed client would be dropped at once.
        (sent, flood)
    });
    thread::sleep(Duration::from_millis(200));
    // An idle second client: refused at once, with one line.
    let idle = TcpStream::connect(ctl).unwrap();
    idle.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut line = String::new();
    BufReader::new(idle).read_line(&mut line).unwrap();
    assert_eq!(line, "err busy: another client is connected\n");
    let (sent, flood) = writer.join().unwrap();
    let (status, out, err) = drive.finish(Duration::from_secs(30));
    drop(flood);
    println!("flood client wrote {sent} bytes\n{out}");
    assert!(status.success(), "drive failed: {status}\n{err}");
    let max_us = max_lateness_us(&out);
    assert!(max_us < 50_000.0, "a tick {max_us} µs late:\n{out}");
    assert!(out.contains("refused busy 1"), "{out}");
    let (ok, counters) = emu.terminate();
    assert!(ok);
    assert_eq!(counter(&counters, "watchdog_trips"), 0.0, "{counters}");
    assert!(counters.contains("state parked"), "{counters}");
}

/// The defect: position frames from a foreign port moved the base while the drive's setpoint
/// was elsewhere, and the drive exited 0. Now the tracking monitor sees the feedback leave the
/// band of its setpoints within 100 ms, and the drive parks the base and fails.
#[test]
fn a_foreign_position_frame_is_detected_and_the_drive_parks() {
    let platform_file = fast_platform_file("foreign");
    let platform = Platform::from_file(&platform_file).unwrap();
    let mut emu = Emu::start(&platform_file, &[]);
    let rig = format!("moog://{}", emu.addr);
    let mut drive = DriveProc::start(
        &["--rig", &rig, "--loop", "--duration-s", "20"],
        &platform_file,
    );
    drive.wait_for("engaged: driving", Duration::from_secs(20));
    thread::sleep(Duration::from_millis(500));
    let evil = UdpSocket::bind("127.0.0.1:0").unwrap();
    let frame = CommandFrame {
        command: CommandWord::NewPosition,
        values: lengths_from_displacements(&platform, &nalgebra::Vector6::repeat(0.245)),
    }
    .encode();
    let (stop_tx, stop_rx) = mpsc::channel::<()>();
    let addr = emu.addr;
    let sender = thread::spawn(move || {
        let mut n = 0u32;
        // 200 Hz for at most 3 s.
        while n < 600 && stop_rx.try_recv().is_err() {
            evil.send_to(&frame, addr).unwrap();
            n += 1;
            thread::sleep(Duration::from_millis(5));
        }
        n
    });
    let started = Instant::now();
    drive.wait_for("does not follow its setpoints", Duration::from_secs(3));
    let detected = started.elapsed();
    let _ = stop_tx.send(());
    let frames = sender.join().unwrap();
    let (status, out, err) = drive.finish(Duration::from_secs(5));
    println!("detected {detected:?} after the first of {frames} foreign frames\n{out}");
    assert!(!status.success(), "the drive must fail: {status}");
    assert!(
        err.contains("error: the motion base does not follow its setpoints: leg"),
        "{err}"
    );
    assert!(detected < Duration::from_millis(100), "{detected:?}");
    // The drive asked for a park and the base took it.
    thread::sleep(Duration::from_millis(100));
    let (_, counters) = emu.terminate();
    assert!(
        counters.contains("state parking") || counters.contains("state parked"),
        "{counters}"
    );
}

/// With the link pinned (`?local=`) and the base checking its peer (`--allowed-peer`), foreign
/// PARK frames are refused by the base and the drive runs to its end.
#[test]
fn a_pinned_link_is_not_parked_by_a_foreign_port() {
    let platform_file = fast_platform_file("pinned");
    let local = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let mut emu = Emu::start(&platform_file, &["--allowed-peer", &local.to_string()]);
    let rig = format!("moog://{}?local={local}", emu.addr);
    let mut drive = DriveProc::start(&["--rig", &rig, "--duration-s", "3"], &platform_file);
    drive.wait_for("engaged: driving", Duration::from_secs(20));
    let evil = UdpSocket::bind("127.0.0.1:0").unwrap();
    let park = CommandFrame {
        command: CommandWord::Park,
        values: [0.0; 6],
    }
    .encode();
    for _ in 0..50 {
        evil.send_to(&park, emu.addr).unwrap();
        thread::sleep(Duration::from_millis(2));
    }
    let (status, out, err) = drive.finish(Duration::from_secs(30));
    println!("{out}");
    assert!(status.success(), "drive failed: {status}\n{err}");
    let (_, counters) = emu.terminate();
    assert_eq!(counter(&counters, "wrong_peer"), 50.0, "{counters}");
    assert!(counters.contains("state parked"), "{counters}");
}

/// The defect: absurd time options panicked ("cannot convert float seconds to Duration",
/// "overflow when adding duration to instant", exit 101). Now each is a clear error naming the
/// option, the value (compactly) and the limit, exit 1.
#[test]
fn absurd_time_options_are_errors_not_panics() {
    for (cmd, opt, value) in [
        ("drive", "--status-every-s", "1e300"),
        ("drive", "--status-every-s", "1e19"),
        ("drive", "--engage-timeout-s", "1e300"),
        ("drive", "--duration-s", "-1"),
        ("drive", "--duration-s", "NaN"),
        ("drive", "--status-every-s", "0"),
        ("rig-emulator", "--duration-s", "1e300"),
        ("rig-emulator", "--duration-s", "1e19"),
        ("rig-emulator", "--duration-s", "0"),
    ] {
        let mut c = Command::new(EXE);
        c.arg(cmd);
        if cmd == "drive" {
            c.args(["--rig", "sim"]);
        } else {
            c.args(["--listen", "127.0.0.1:0"]);
        }
        let out = c
            .arg(format!("{opt}={value}"))
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{cmd} {opt} {value}: {err}");
        assert!(err.contains(&format!("error: {opt} ")), "{err}");
        assert!(err.contains("at most 2592000 s"), "{err}");
        assert!(err.len() < 200, "{err}");
    }
}

/// Resident memory of a process, kB (Linux `/proc`; `None` elsewhere).
fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// The reliability soak: a live drive on loopback (pinned link, bound input, control port)
/// under fuzzed and hostile input, control-port abuse and foreign link datagrams, for
/// `WASHOUT_SOAK_S` seconds (default 20; e.g. 3600 for the hour of the acceptance). Prints the
/// load held, the faults injected and what caught them, the datagram counters, the late ticks
/// and the memory growth; asserts the drive ends normally, every recorded setpoint and feedback
/// within the stroke, no base fault, and memory growth under 1 MB after the first quarter.
#[test]
fn soak_with_fuzzed_input_control_abuse_and_link_faults() {
    use washout::drive::input::MotionPacket;
    let seconds: u64 = std::env::var("WASHOUT_SOAK_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let platform_file = fast_platform_file("soak");
    let platform = Platform::from_file(&platform_file).unwrap();
    let free_udp = || {
        UdpSocket::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
    };
    let link_local = free_udp();
    let input_addr = free_udp();
    let real = UdpSocket::bind("127.0.0.1:0").unwrap();
    // The base's watchdog at 2 s instead of 0.5 s: on the shared 2-core development machine
    // (load 6, CPU pressure 94 %) the drive was once starved of the CPU for 525 ms, which a
    // 0.5 s watchdog turns into a fault that says nothing about the software; the lateness is
    // reported in the summary either way.
    let mut emu = Emu::start(
        &platform_file,
        &[
            "--allowed-peer",
            &link_local.to_string(),
            "--watchdog-ms",
            "2000",
        ],
    );
    let ctl = free_tcp_port();
    let csv = tmp("soak.csv");
    let rig = format!(
        "record:{},moog://{}?local={link_local}",
        csv.display(),
        emu.addr
    );
    let mut drive = DriveProc::start(
        &[
            "--rig",
            &rig,
            "--udp-input",
            &input_addr.to_string(),
            "--input-peer",
            &real.local_addr().unwrap().to_string(),
            "--control",
            &ctl.to_string(),
            "--duration-s",
            &seconds.to_string(),
            "--status-every-s",
            "5",
        ],
        &platform_file,
    );
    drive.wait_for("engaged: driving", Duration::from_secs(20));
    let start = Instant::now();
    let end = start + Duration::from_secs(seconds);
    let pid = drive.child.id();
    // The real sender: 100 Hz, sinusoidal accelerations.
    let sender = thread::spawn(move || {
        let mut seq = 0u32;
        while Instant::now() < end {
            let t = seq as f64 * 0.01;
            let p = MotionPacket {
                seq,
                t,
                accel: [2.0 * (0.5 * t).sin(), 1.5 * (0.7 * t).sin(), 0.0],
                omega: [0.0, 0.0, 0.1 * (0.3 * t).sin()],
            };
            let _ = real.send_to(&p.encode(), input_addr);
            seq = seq.wrapping_add(1);
            thread::sleep(Duration::from_millis(10));
        }
        seq as u64
    });
    // Hostile input, foreign link datagrams: 100/s each (more would starve the other tests'
    // processes on a 2-core machine; `WASHOUT_SOAK_S` runs are meant to run alone).
    let emu_addr = emu.addr;
    let attacker = thread::spawn(move || {
        let evil = UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let (mut input_sent, mut link_sent) = (0u64, 0u64);
        let park = CommandFrame {
            command: CommandWord::Park,
            values: [0.0; 6],
        }
        .encode();
        while Instant::now() < end {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let mut b = MotionPacket {
                seq: (x >> 32) as u32,
                t: 0.0,
                accel: [40.0, -40.0, 0.0],
                omega: [0.0; 3],
            }
            .encode();
            if x % 3 == 0 {
                for (i, byte) in b.iter_mut().enumerate().skip(8) {
                    *byte = (x >> (i % 56)) as u8;
                }
            }
            let _ = evil.send_to(&b, input_addr);
            let _ = evil.send_to(&park, emu_addr);
            let _ = evil.send_to(&b[..40], link_local);
            input_sent += 1;
            link_sent += 2;
            thread::sleep(Duration::from_millis(10));
        }
        (input_sent, link_sent)
    });
    // Control-port abuse: every second a flood of garbage lines, a refused second client.
    let abuser = thread::spawn(move || {
        let mut floods = 0u64;
        while Instant::now() + Duration::from_secs(1) < end {
            if let Ok(mut c) = TcpStream::connect(ctl) {
                let _ = c.set_write_timeout(Some(Duration::from_millis(200)));
                let garbage: Vec<u8> = (0..20_000u32)
                    .map(|i| {
                        if i % 37 == 0 {
                            b'\n'
                        } else {
                            b'x' + (i % 3) as u8
                        }
                    })
                    .collect();
                let _ = c.write_all(&garbage);
                let _ = TcpStream::connect(ctl);
                floods += 1;
                thread::sleep(Duration::from_millis(900));
            }
        }
        floods
    });
    let mut rss_after_quarter = None;
    while Instant::now() < end {
        if rss_after_quarter.is_none() && start.elapsed() > Duration::from_secs(seconds / 4) {
            rss_after_quarter = rss_kb(pid);
        }
        thread::sleep(Duration::from_millis(200));
    }
    let rss_end = rss_kb(pid);
    let packets = sender.join().unwrap();
    let (input_sent, link_sent) = attacker.join().unwrap();
    let floods = abuser.join().unwrap();
    let (status, out, err) = drive.finish(Duration::from_secs(30));
    let (ok, counters) = emu.terminate();
    let growth_kb = match (rss_after_quarter, rss_end) {
        (Some(a), Some(b)) => b as i64 - a as i64,
        _ => 0,
    };
    println!(
        "soak {seconds} s: real packets {packets}, hostile input datagrams {input_sent}, foreign link datagrams {link_sent}, control floods {floods}, memory growth after the first quarter {growth_kb} kB\n{out}\nemulator:\n{counters}"
    );
    assert!(status.success(), "drive failed: {status}\n{err}");
    assert!(ok);
    assert_eq!(counter(&counters, "watchdog_trips"), 0.0, "{counters}");
    assert_eq!(counter(&counters, "range_faults"), 0.0, "{counters}");
    assert!(counter(&counters, "wrong_peer") > 0.0, "{counters}");
    assert!(counters.contains("state parked"), "{counters}");
    assert!(out.contains("late ticks"), "{out}");
    assert!(growth_kb < 1024, "memory grew by {growth_kb} kB");
    check_recording(&csv, &platform);
}

/// Recorded setpoints (engaged rows) against an offline run's piston displacements, both at
/// 100 Hz: per 1 s window of the recording the RMS difference over the six legs at the window's
/// best offset into the offline run (the drive engages before the sender starts, and a deadline
/// the loaded machine made the drive skip shifts the rest of the recording by a tick), over all
/// windows, relative to the offline amplitude. Returns (relative RMS, amplitude).
fn relative_rms_windowed(recording: &Path, offline: &Path) -> (f64, f64) {
    let read = |p: &Path, cols: &[String], engaged_only: bool| {
        let text = std::fs::read_to_string(p).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let idx: Vec<usize> = cols
            .iter()
            .map(|c| header.iter().position(|h| h == c).unwrap())
            .collect();
        let state = header.iter().position(|h| *h == "state");
        lines
            .filter_map(|l| {
                let f: Vec<&str> = l.split(',').collect();
                let keep = !engaged_only || state.is_some_and(|i| f[i] == "engaged");
                keep.then(|| {
                    idx.iter()
                        .map(|&i| f[i].parse::<f64>().unwrap())
                        .collect::<Vec<f64>>()
                })
            })
            .collect::<Vec<_>>()
    };
    let sp: Vec<String> = (1..=6).map(|i| format!("sp_v{i}")).collect();
    let v: Vec<String> = (1..=6).map(|i| format!("v{i}")).collect();
    let rec = read(recording, &sp, true);
    let off = read(offline, &v, false);
    const W: usize = 100;
    let (mut sq, mut n) = (0.0, 0usize);
    let mut start = 0;
    while start + W <= rec.len() {
        let lo = start.saturating_sub(250);
        let hi = (start + 50).min(off.len().saturating_sub(W));
        let best = (lo..=hi)
            .map(|o| {
                (0..W)
                    .map(|i| {
                        (0..6)
                            .map(|j| (rec[start + i][j] - off[o + i][j]).powi(2))
                            .sum::<f64>()
                    })
                    .sum::<f64>()
            })
            .fold(f64::INFINITY, f64::min);
        sq += best;
        n += 6 * W;
        start += W;
    }
    let amp = off.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    ((sq / n.max(1) as f64).sqrt() / amp, amp)
}

/// The `send_*` tests run one at a time: each is two real-time processes.
static SEND_TESTS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A number after `key` on the summary line starting with `prefix`.
fn summary_number(out: &str, prefix: &str, key: &str) -> f64 {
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

/// One `washout send` into `washout drive`: (relative RMS against the offline run, amplitude,
/// deadlines the drive skipped, the drive's stdout).
fn send_once(format: &str, mode: &str, preview: bool, attempt: usize) -> (f64, f64, f64, String) {
    let name = format!("send-{format}-{attempt}");
    let platform_file = fast_platform_file(&name);
    let scenario =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/scenarios/double-lane-change-80.toml");
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    let url = format!("{format}://{addr}");
    let rec = tmp(&format!("{name}.csv"));
    let rig = format!("record:{}", rec.display());
    let mut drive = DriveProc::start(
        &[
            "--udp-input",
            &url,
            "--rig",
            &rig,
            "--mode",
            mode,
            "--duration-s",
            "6",
        ],
        &platform_file,
    );
    drive.wait_for("engaged: driving", Duration::from_secs(10));
    let mut send = Command::new(EXE);
    send.args([
        "send",
        "--format",
        format,
        "--to",
        &addr,
        "--duration-s",
        "5",
    ])
    .arg("--scenario")
    .arg(&scenario);
    if preview {
        send.args(["--preview-s", "2"]);
    }
    let sent = send.output().unwrap();
    assert!(
        sent.status.success(),
        "{}",
        String::from_utf8_lossy(&sent.stderr)
    );
    let (status, out, err) = drive.finish(Duration::from_secs(30));
    assert!(status.success(), "{status}\n{err}");
    let off_dir = tmp(&format!("{name}-offline"));
    let mut run = Command::new(EXE);
    run.args(["run", "--mode", mode, "--no-plots", "--platform"])
        .arg(&platform_file)
        .arg("--scenario")
        .arg(&scenario)
        .arg("--out")
        .arg(&off_dir);
    if preview {
        run.args(["--preview-s", "2"]);
    }
    let ran = run.output().unwrap();
    assert!(
        ran.status.success(),
        "{}",
        String::from_utf8_lossy(&ran.stderr)
    );
    let (rel, amp) = relative_rms_windowed(&rec, &off_dir.join("timeseries.csv"));
    let skipped = summary_number(&out, "timing:", "skipped");
    println!(
        "{format} {mode} preview {preview} attempt {attempt}: relative rms {rel:.3}, amplitude {:.1} mm, skipped {skipped}\n{out}",
        1e3 * amp
    );
    (rel, amp, skipped, out)
}

/// Deadlines a drive may skip and still count as undisturbed real time.
const UNDISTURBED_SKIPS: f64 = 20.0;

/// Issue 12 acceptance: `washout send` in one format into `washout drive --udp-input
/// FORMAT://ADDR --rig record:FILE`; the recorded setpoints follow an offline `washout run` of
/// the same drive (the ISO double lane change, first 5 s) within `tol` relative RMS (README,
/// "`washout send`"), and the preview channel carried the preview when sent. A real-time test:
/// when the machine is so loaded that the drive skipped more than 20 deadlines it is tried again
/// (up to 3 times); if every attempt was disturbed, the bound is 2.5 · `tol`.
fn send_into_drive_matches_offline(format: &str, mode: &str, preview: bool, tol: f64) {
    let _one = SEND_TESTS.lock().unwrap_or_else(|e| e.into_inner());
    let mut attempt = 0;
    let (rel, amp, skipped, out) = loop {
        let r = send_once(format, mode, preview, attempt);
        attempt += 1;
        if r.2 <= UNDISTURBED_SKIPS || attempt == 3 {
            break r;
        }
    };
    let bound = if skipped <= UNDISTURBED_SKIPS {
        tol
    } else {
        2.5 * tol
    };
    assert!(amp > 0.01, "the drive hardly moved: {amp} m");
    assert!(
        rel < bound,
        "{format}: relative rms {rel} >= {bound}\n{out}"
    );
    assert!(summary_number(&out, "input:", "accepted") >= 400.0, "{out}");
    assert_eq!(summary_number(&out, "input:", "rejected"), 0.0, "{out}");
    if preview {
        let used = summary_number(&out, "preview:", "used ticks");
        let least = if skipped <= UNDISTURBED_SKIPS {
            300.0
        } else {
            100.0
        };
        assert!(
            used >= least,
            "the preview was used on {used} ticks only\n{out}"
        );
        assert_eq!(summary_number(&out, "preview:", "refused"), 0.0, "{out}");
    }
}

#[test]
fn send_wvm1_with_preview_into_an_mpc_drive_matches_offline() {
    send_into_drive_matches_offline("wvm1", "mpc", true, 0.25);
}

#[test]
fn send_outsim_with_preview_into_a_drive_matches_offline() {
    send_into_drive_matches_offline("outsim", "classical", true, 0.10);
}

#[test]
fn send_beamng_into_a_drive_matches_offline() {
    send_into_drive_matches_offline("beamng", "classical", false, 0.10);
}
