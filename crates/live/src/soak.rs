//! The live loop's reliability suite on loopback (`washout soak`).
//!
//! It starts `washout rig-emulator` (peer-pinned to the link) and `washout drive` (pinned link
//! address, input bound to one sender, control port, recording) as child processes of the
//! `washout` binary named in [`SoakConfig::exe`], with a lossy UDP hop between the drive and the
//! base, and for `duration_s` seconds:
//!
//! * **the real sender** streams WVM1 vehicle motion at 100 Hz (sinusoidal surge, sway, yaw);
//! * **hostile input**: `hostile_rate` datagrams/s to the input port from a foreign socket
//!   (far-ahead sequence numbers, 40 m/s² motion, a third with random payload bytes);
//! * **foreign link traffic**: per hostile tick one PARK frame and one NEW POSITION frame
//!   (+0.2 m) straight to the base (its peer check must refuse them) and one short datagram to
//!   the drive's link socket;
//! * **link faults**: the hop drops `drop_burst` consecutive base responses every
//!   `drop_every_s` (the drive must count them lost and keep driving);
//! * **control-port abuse**: every second a client writes 20 kB of garbage lines and a second
//!   client connects (refused busy); every `switch_every_s` the owner switches the mode
//!   between classical and MPC (both algorithms run under the same abuse).
//!
//! Then it reports ([`SoakReport`]) what was injected and what detected it, the drive's load
//! (late ticks, lateness, solve times, with the machine's load average), the datagram counters, setpoint violations
//! (the recording against the stroke, the commands' false rotation against 3 deg/s) and the
//! drive's memory growth after the first minute (or first quarter of a shorter soak), and the
//! checks that failed (docs/live-operation.md, "Soak").
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

use serde::Serialize;
use washout_kinematics::Platform;
use washout_rig::protocol::{CommandFrame, CommandWord};

use crate::error::LiveError;
use crate::formats::wvm::MotionPacket;
use crate::load::LoadError;
use crate::summary::DriveSummary;
use crate::timing::seconds_option;

/// The settings of a soak (the options of `washout soak`).
#[derive(Debug, Clone, PartialEq)]
pub struct SoakConfig {
    /// The `washout` binary whose `rig-emulator` and `drive` commands are soaked.
    pub exe: PathBuf,
    /// Length of the soak after the base has engaged, s (at most 86400).
    pub duration_s: f64,
    /// Platform file of the drive and the base; `None`: the embedded IFV base.
    pub platform: Option<PathBuf>,
    /// Controller configuration of the drive; `None`: the embedded default.
    pub config: Option<PathBuf>,
    /// Hostile datagrams per second to each target (input, base, link socket); 0 = none.
    pub hostile_rate: f64,
    /// Base responses dropped in a row per link fault (0 = no link faults).
    pub drop_burst: u32,
    /// Seconds between link faults.
    pub drop_every_s: f64,
    /// Seconds between the owner's mode switches on the control port (0 = stay classical).
    pub switch_every_s: f64,
    /// The emulated base's watchdog, ms.
    pub watchdog_ms: u64,
    /// Where the recording and the drive's summary are written (created if missing).
    pub dir: PathBuf,
}

/// Why a soak could not run to its report.
#[derive(Debug, thiserror::Error)]
pub enum SoakError {
    /// A setting, or the platform file.
    #[error(transparent)]
    Setup(#[from] LiveError),
    /// A socket, a child process or a file of the soak.
    #[error("soak: {what}: {source}")]
    Io {
        /// What was attempted.
        what: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The emulator's first line was not its address.
    #[error("soak: the emulator said {0:?}, not its address")]
    EmulatorAddress(String),
    /// The emulator ignored SIGTERM.
    #[error("soak: the emulator did not exit within 10 s of SIGTERM")]
    EmulatorExit,
    /// The drive did not log an expected line in time.
    #[error("soak: the drive did not log `{text}` within {limit:?}")]
    NoLogLine {
        /// The text awaited.
        text: String,
        /// How long.
        limit: Duration,
    },
    /// The drive did not end after the soak.
    #[error("soak: the drive did not end within {0:?} of the soak")]
    DriveDidNotEnd(Duration),
    /// The drive's summary does not parse.
    #[error("soak: the drive's summary {}: {source}", path.display())]
    Summary {
        /// The file.
        path: PathBuf,
        /// Cause.
        source: serde_json::Error,
    },
    /// The recording does not read.
    #[error("soak: recording {}: {problem}", path.display())]
    Recording {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
}

/// Longest soak, s.
const MAX_SOAK_S: f64 = 86_400.0;
/// Largest allowed growth of the drive's resident memory after the first minute, kB.
pub const MAX_GROWTH_KB: i64 = 1024;
/// Tolerated false rotation rate of a command, deg/s (the perception threshold plus rounding).
const FALSE_RATE_LIMIT_DEG_S: f64 = 3.01;

/// What was injected (counted by the soak's own threads).
#[derive(Debug, Default, Serialize)]
pub struct Injected {
    /// WVM1 packets sent by the real sender.
    pub real_packets: u64,
    /// Hostile datagrams sent to the input port.
    pub hostile_input: u64,
    /// PARK and position frames sent to the base from a foreign port.
    pub foreign_base_frames: u64,
    /// Datagrams sent to the drive's link socket from a foreign port.
    pub foreign_link_datagrams: u64,
    /// Base responses the hop dropped.
    pub dropped_responses: u64,
    /// Bursts of dropped responses.
    pub link_faults: u64,
    /// Garbage floods on the control port.
    pub control_floods: u64,
    /// Mode switches the owner got answered `ok`.
    pub mode_switches_sent: u64,
}

/// The soak's findings (`washout soak` prints them and writes them as `soak.json`).
#[derive(Debug, Serialize)]
pub struct SoakReport {
    /// Length of the soak, s.
    pub duration_s: f64,
    /// The machine's load average at the start (1, 5, 15 min).
    pub load_avg_start: String,
    /// ... and at the end.
    pub load_avg_end: String,
    /// What was injected.
    pub injected: Injected,
    /// The drive's own summary (`--summary-json`).
    pub drive: DriveSummary,
    /// The emulator's counters (`key value` lines it prints on SIGTERM).
    pub base: Vec<(String, String)>,
    /// Rows of the drive's recording.
    pub recorded_rows: u64,
    /// Recorded setpoints outside the stroke.
    pub recorded_violations: u64,
    /// The drive's resident memory at the mark, kB.
    pub rss_mark_kb: Option<u64>,
    /// Its largest value after the mark, kB.
    pub rss_max_after_mark_kb: Option<u64>,
    /// Growth after the mark, kB.
    pub memory_growth_kb: i64,
    /// The checks that failed (empty: passed).
    pub failures: Vec<String>,
}

/// Check the settings, run the soak and give its report (its `failures` empty when it passed).
pub fn run(cfg: &SoakConfig) -> Result<SoakReport, SoakError> {
    let (duration, drop_every) = check(cfg)?;
    let platform = match &cfg.platform {
        Some(p) => Platform::from_file(p).map_err(|e| LiveError::Load(LoadError::Platform(e)))?,
        None => Platform::default_ifv(),
    };
    std::fs::create_dir_all(&cfg.dir).map_err(|e| {
        LiveError::io(
            format!("cannot create the soak directory {}", cfg.dir.display()),
            e,
        )
    })?;
    soak(cfg, duration, drop_every, &platform)
}

/// The settings within their limits: the soak's duration and the interval of the link faults.
fn check(cfg: &SoakConfig) -> Result<(Duration, Duration), LiveError> {
    let duration = seconds_option("--duration-s", cfg.duration_s, MAX_SOAK_S)?;
    if !(cfg.hostile_rate.is_finite() && (0.0..=1000.0).contains(&cfg.hostile_rate)) {
        return Err(LiveError::setting(
            "--hostile-rate",
            cfg.hostile_rate,
            "must lie in [0, 1000] /s",
        ));
    }
    let drop_every = seconds_option("--drop-every-s", cfg.drop_every_s, MAX_SOAK_S)?;
    if !(cfg.switch_every_s == 0.0 || (1.0..=MAX_SOAK_S).contains(&cfg.switch_every_s)) {
        return Err(LiveError::setting(
            "--switch-every-s",
            cfg.switch_every_s,
            format!("must be 0 (no switches) or lie in [1, {MAX_SOAK_S}] s"),
        ));
    }
    if cfg.drop_burst > 50 {
        return Err(LiveError::setting(
            "--drop-burst",
            cfg.drop_burst,
            "at most 50 responses (a longer gap is a lost base, which ends the drive)",
        ));
    }
    Ok((duration, drop_every))
}

/// The sockets of the soak, all on loopback.
struct Addresses {
    /// The drive's pinned link socket.
    link_local: SocketAddr,
    /// The drive's input port.
    input: SocketAddr,
    /// The control port.
    control: SocketAddr,
}

fn io_err(what: &str, e: std::io::Error) -> SoakError {
    SoakError::Io {
        what: what.to_string(),
        source: e,
    }
}

fn free_udp() -> Result<SocketAddr, SoakError> {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map_err(|e| io_err("bind a loopback UDP port", e))
}

fn soak(
    args: &SoakConfig,
    duration: Duration,
    drop_every: Duration,
    platform: &Platform,
) -> Result<SoakReport, SoakError> {
    let (exe, dir) = (&args.exe, &args.dir);
    let addrs = Addresses {
        link_local: free_udp()?,
        input: free_udp()?,
        control: TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map_err(|e| io_err("bind a loopback TCP port", e))?,
    };
    let real = UdpSocket::bind("127.0.0.1:0").map_err(|e| io_err("bind the sender", e))?;
    let hop = Hop::bind()?;
    let mut base = Base::start(exe, args, hop.upstream_addr()?)?;
    let csv = dir.join("recording.csv");
    let summary_path = dir.join("drive-summary.json");
    let real_addr = real.local_addr().map_err(|e| io_err("sender address", e))?;
    let mut drive = DriveChild::start(
        exe,
        args,
        &addrs,
        (hop.downstream_addr()?, real_addr),
        &csv,
        &summary_path,
    )?;
    let load_avg_start = load_avg();
    let stop = Arc::new(AtomicBool::new(false));
    let counts = Arc::new(Counts::default());
    let hop_threads = hop.run(
        base.addr,
        addrs.link_local,
        args,
        drop_every,
        &stop,
        &counts,
    )?;
    drive.wait_for("engaged: driving", Duration::from_secs(60))?;
    let end = Instant::now() + duration;
    let workers = vec![
        spawn_sender(real, addrs.input, end, &counts),
        spawn_attacker(args.hostile_rate, &addrs, base.addr, end, &counts),
        spawn_abuser(addrs.control, end, &counts),
        spawn_owner(addrs.control, args.switch_every_s, end, &counts),
    ];
    let (mark, max_after) = watch_memory(drive.child.id(), duration, args.switch_every_s, end);
    for w in workers {
        let _ = w.join();
    }
    let status = drive.finish(Duration::from_secs(90))?;
    stop.store(true, Ordering::Relaxed);
    for t in hop_threads {
        let _ = t.join();
    }
    let base_counters = base.terminate()?;
    let drive_summary = read_summary(&summary_path)?;
    let (rows, violations) = check_recording(&csv, platform)?;
    let memory_growth_kb = match (mark, max_after) {
        (Some(a), Some(b)) => b as i64 - a as i64,
        _ => 0,
    };
    let mut report = SoakReport {
        duration_s: duration.as_secs_f64(),
        load_avg_start,
        load_avg_end: load_avg(),
        injected: counts.snapshot(),
        drive: drive_summary,
        base: base_counters,
        recorded_rows: rows,
        recorded_violations: violations,
        rss_mark_kb: mark,
        rss_max_after_mark_kb: max_after,
        memory_growth_kb,
        failures: Vec::new(),
    };
    report.failures = checks(&report, status.success());
    Ok(report)
}

/// The pass/fail checks of a soak (empty = passed).
fn checks(r: &SoakReport, drive_ok: bool) -> Vec<String> {
    let mut f = Vec::new();
    let base = |k: &str| {
        r.base
            .iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v.as_str())
            .unwrap_or("?")
    };
    if !drive_ok {
        f.push("the drive exited with an error".to_string());
    }
    for k in ["watchdog_trips", "range_faults"] {
        if base(k) != "0" {
            f.push(format!("base {k} = {} (must be 0)", base(k)));
        }
    }
    if base("state") != "parked" {
        f.push(format!("base ended {} (must be parked)", base("state")));
    }
    let d = &r.drive;
    if r.recorded_violations > 0 || d.stroke_violations > 0 {
        f.push(format!(
            "setpoints outside the stroke: {} recorded, {} counted by the drive",
            r.recorded_violations, d.stroke_violations
        ));
    }
    if d.max_false_rate_deg_s > FALSE_RATE_LIMIT_DEG_S {
        f.push(format!(
            "false rotation {:.3} deg/s over {FALSE_RATE_LIMIT_DEG_S} deg/s",
            d.max_false_rate_deg_s
        ));
    }
    if d.input_accepted > r.injected.real_packets {
        f.push(format!(
            "{} input datagrams accepted, only {} sent by the real sender",
            d.input_accepted, r.injected.real_packets
        ));
    }
    if r.injected.foreign_base_frames > 0 && base("wrong_peer") == "0" {
        f.push("the base's peer check refused no foreign frame".to_string());
    }
    if r.memory_growth_kb >= MAX_GROWTH_KB {
        f.push(format!(
            "the drive's memory grew by {} kB after the mark (limit {MAX_GROWTH_KB} kB)",
            r.memory_growth_kb
        ));
    }
    f
}

/// Counters shared by the soak's threads.
#[derive(Default)]
struct Counts {
    real_packets: AtomicU64,
    hostile_input: AtomicU64,
    foreign_base_frames: AtomicU64,
    foreign_link_datagrams: AtomicU64,
    dropped_responses: AtomicU64,
    link_faults: AtomicU64,
    control_floods: AtomicU64,
    mode_switches_sent: AtomicU64,
}

impl Counts {
    fn snapshot(&self) -> Injected {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        Injected {
            real_packets: g(&self.real_packets),
            hostile_input: g(&self.hostile_input),
            foreign_base_frames: g(&self.foreign_base_frames),
            foreign_link_datagrams: g(&self.foreign_link_datagrams),
            dropped_responses: g(&self.dropped_responses),
            link_faults: g(&self.link_faults),
            control_floods: g(&self.control_floods),
            mode_switches_sent: g(&self.mode_switches_sent),
        }
    }
}

fn add(a: &AtomicU64, n: u64) {
    a.fetch_add(n, Ordering::Relaxed);
}

/// The lossy hop between the drive and the base: frames pass, responses pass except the dropped
/// bursts.
struct Hop {
    /// The drive's side (the drive's `moog://` address).
    down: UdpSocket,
    /// The base's side (the base's pinned peer).
    up: UdpSocket,
}

impl Hop {
    fn bind() -> Result<Hop, SoakError> {
        let bind = || UdpSocket::bind("127.0.0.1:0").map_err(|e| io_err("bind the hop", e));
        Ok(Hop {
            down: bind()?,
            up: bind()?,
        })
    }

    fn downstream_addr(&self) -> Result<SocketAddr, SoakError> {
        self.down.local_addr().map_err(|e| io_err("hop address", e))
    }

    fn upstream_addr(&self) -> Result<SocketAddr, SoakError> {
        self.up.local_addr().map_err(|e| io_err("hop address", e))
    }

    /// Forward both ways until `stop`: frames from the drive's link socket only, to the base;
    /// responses from the base only, to the drive, but `--drop-burst` in a row every
    /// `drop_every`.
    fn run(
        self,
        base: SocketAddr,
        drive: SocketAddr,
        args: &SoakConfig,
        drop_every: Duration,
        stop: &Arc<AtomicBool>,
        counts: &Arc<Counts>,
    ) -> Result<Vec<JoinHandle<()>>, SoakError> {
        let tick = Some(Duration::from_millis(50));
        for s in [&self.down, &self.up] {
            s.set_read_timeout(tick)
                .map_err(|e| io_err("hop timeout", e))?;
        }
        let (down2, up2) = (
            self.down.try_clone().map_err(|e| io_err("hop socket", e))?,
            self.up.try_clone().map_err(|e| io_err("hop socket", e))?,
        );
        let s1 = Arc::clone(stop);
        let frames = thread::spawn(move || {
            let mut buf = [0u8; 2048];
            while !s1.load(Ordering::Relaxed) {
                if let Ok((n, from)) = self.down.recv_from(&mut buf) {
                    if from == drive {
                        let _ = self.up.send_to(&buf[..n], base);
                    }
                }
            }
        });
        let (s2, c2, burst) = (Arc::clone(stop), Arc::clone(counts), args.drop_burst);
        let responses = thread::spawn(move || {
            let mut buf = [0u8; 2048];
            let mut next_fault = Instant::now() + drop_every;
            let mut to_drop = 0u32;
            while !s2.load(Ordering::Relaxed) {
                let Ok((n, from)) = up2.recv_from(&mut buf) else {
                    continue;
                };
                if from != base {
                    continue;
                }
                if burst > 0 && Instant::now() >= next_fault {
                    next_fault += drop_every;
                    to_drop = burst;
                    add(&c2.link_faults, 1);
                }
                if to_drop > 0 {
                    to_drop -= 1;
                    add(&c2.dropped_responses, 1);
                } else {
                    let _ = down2.send_to(&buf[..n], drive);
                }
            }
        });
        Ok(vec![frames, responses])
    }
}

/// The emulated base as a child process.
struct Base {
    child: Child,
    addr: SocketAddr,
    rest: Option<JoinHandle<String>>,
}

impl Base {
    fn start(exe: &Path, args: &SoakConfig, peer: SocketAddr) -> Result<Base, SoakError> {
        let mut cmd = Command::new(exe);
        cmd.args(["rig-emulator", "--listen", "127.0.0.1:0", "--allowed-peer"])
            .arg(peer.to_string())
            .args(["--watchdog-ms", &args.watchdog_ms.to_string()]);
        if let Some(p) = args.platform.as_deref() {
            cmd.arg("--platform").arg(p);
        }
        let mut child = cmd
            .env("RUST_LOG", "error")
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| io_err("start the emulator", e))?;
        let mut out = BufReader::new(child.stdout.take().expect("piped"));
        let mut first = String::new();
        out.read_line(&mut first)
            .map_err(|e| io_err("read the emulator's address", e))?;
        let addr = first
            .trim()
            .strip_prefix("listening on ")
            .and_then(|a| a.parse().ok())
            .ok_or_else(|| SoakError::EmulatorAddress(first.clone()))?;
        let rest = thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            s
        });
        Ok(Base {
            child,
            addr,
            rest: Some(rest),
        })
    }

    /// SIGTERM, then the counters it prints as `key value` lines.
    fn terminate(&mut self) -> Result<Vec<(String, String)>, SoakError> {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        wait_timeout(&mut self.child, Duration::from_secs(10)).ok_or(SoakError::EmulatorExit)?;
        let out = self.rest.take().map(|t| t.join().unwrap_or_default());
        Ok(out
            .unwrap_or_default()
            .lines()
            .filter_map(|l| l.split_once(' '))
            .map(|(k, v)| (k.to_string(), v.trim().to_string()))
            .collect())
    }
}

impl Drop for Base {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn wait_timeout(child: &mut Child, limit: Duration) -> Option<std::process::ExitStatus> {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        thread::sleep(Duration::from_millis(5));
    }
    None
}

/// The drive as a child process; its log lines are passed to stderr and watched.
struct DriveChild {
    child: Child,
    lines: mpsc::Receiver<String>,
}

impl DriveChild {
    fn start(
        exe: &Path,
        args: &SoakConfig,
        a: &Addresses,
        (base, sender): (SocketAddr, SocketAddr),
        csv: &Path,
        summary: &Path,
    ) -> Result<DriveChild, SoakError> {
        let rig = format!(
            "record:{},moog://{base}?local={}",
            csv.display(),
            a.link_local
        );
        let mut cmd = Command::new(exe);
        cmd.arg("drive")
            .args(["--rig", &rig, "--udp-input", &a.input.to_string()])
            .args(["--input-peer", &sender.to_string()])
            .args(["--control", &a.control.to_string()])
            .args(["--duration-s", &args.duration_s.to_string()])
            .args(["--status-every-s", "10", "--summary-json"])
            .arg(summary);
        if let Some(p) = args.platform.as_deref() {
            cmd.arg("--platform").arg(p);
        }
        if let Some(c) = args.config.as_deref() {
            cmd.arg("--config").arg(c);
        }
        let mut child = cmd
            .env("RUST_LOG", "info")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| io_err("start the drive", e))?;
        let err = child.stderr.take().expect("piped");
        let (tx, lines) = mpsc::channel();
        thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                eprintln!("drive: {line}");
                let _ = tx.send(line);
            }
        });
        Ok(DriveChild { child, lines })
    }

    fn wait_for(&mut self, text: &str, limit: Duration) -> Result<(), SoakError> {
        let end = Instant::now() + limit;
        while let Some(left) = end.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(l) if l.contains(text) => return Ok(()),
                Ok(_) => {}
                Err(_) => break,
            }
        }
        Err(SoakError::NoLogLine {
            text: text.to_string(),
            limit,
        })
    }

    fn finish(&mut self, limit: Duration) -> Result<std::process::ExitStatus, SoakError> {
        wait_timeout(&mut self.child, limit).ok_or(SoakError::DriveDidNotEnd(limit))
    }
}

impl Drop for DriveChild {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The real sender: 100 Hz WVM1, sinusoidal accelerations and yaw rate.
fn spawn_sender(real: UdpSocket, to: SocketAddr, end: Instant, c: &Arc<Counts>) -> JoinHandle<()> {
    let c = Arc::clone(c);
    thread::spawn(move || {
        let mut seq = 0u32;
        let start = Instant::now();
        while Instant::now() < end {
            let t = seq as f64 * 0.01;
            let p = MotionPacket {
                seq,
                t,
                accel: [2.0 * (0.5 * t).sin(), 1.5 * (0.7 * t).sin(), 0.0],
                omega: [0.0, 0.0, 0.1 * (0.3 * t).sin()],
            };
            if real.send_to(&p.encode(), to).is_ok() {
                add(&c.real_packets, 1);
            }
            seq = seq.wrapping_add(1);
            sleep_until(start + Duration::from_millis(10 * seq as u64));
        }
    })
}

fn sleep_until(t: Instant) {
    if let Some(d) = t.checked_duration_since(Instant::now()) {
        thread::sleep(d);
    }
}

/// Hostile input, foreign frames to the base and datagrams to the drive's link socket.
fn spawn_attacker(
    rate: f64,
    a: &Addresses,
    base: SocketAddr,
    end: Instant,
    c: &Arc<Counts>,
) -> JoinHandle<()> {
    let (c, input, link) = (Arc::clone(c), a.input, a.link_local);
    thread::spawn(move || {
        let Ok(evil) = UdpSocket::bind("127.0.0.1:0") else {
            return;
        };
        if rate <= 0.0 {
            return;
        }
        let period = Duration::from_secs_f64(1.0 / rate);
        let park = CommandFrame {
            command: CommandWord::Park,
            values: [0.0; 6],
        }
        .encode();
        let position = CommandFrame {
            command: CommandWord::NewPosition,
            values: [0.2; 6],
        }
        .encode();
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let start = Instant::now();
        let mut k = 0u32;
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
            add(&c.hostile_input, evil.send_to(&b, input).is_ok() as u64);
            let frame = if k % 2 == 0 { &park } else { &position };
            add(
                &c.foreign_base_frames,
                evil.send_to(frame, base).is_ok() as u64,
            );
            add(
                &c.foreign_link_datagrams,
                evil.send_to(&b[..40], link).is_ok() as u64,
            );
            k += 1;
            sleep_until(start + period.mul_f64(k as f64));
        }
    })
}

/// Control-port abuse: every second a flood of garbage lines and a refused second client.
fn spawn_abuser(ctl: SocketAddr, end: Instant, c: &Arc<Counts>) -> JoinHandle<()> {
    let c = Arc::clone(c);
    thread::spawn(move || {
        let garbage: Vec<u8> = (0..20_000u32)
            .map(|i| {
                if i % 37 == 0 {
                    b'\n'
                } else {
                    b'x' + (i % 3) as u8
                }
            })
            .collect();
        while Instant::now() + Duration::from_secs(1) < end {
            if let Ok(mut s) = TcpStream::connect(ctl) {
                let _ = s.set_write_timeout(Some(Duration::from_millis(200)));
                let _ = s.write_all(&garbage);
                let _ = TcpStream::connect(ctl);
                add(&c.control_floods, 1);
                thread::sleep(Duration::from_millis(700));
            }
            thread::sleep(Duration::from_millis(300));
        }
    })
}

/// The owner: switches the mode every `every_s` (retrying while the abuser holds the port).
fn spawn_owner(ctl: SocketAddr, every_s: f64, end: Instant, c: &Arc<Counts>) -> JoinHandle<()> {
    let c = Arc::clone(c);
    thread::spawn(move || {
        if every_s <= 0.0 {
            return;
        }
        let every = Duration::from_secs_f64(every_s);
        let mut next = Instant::now() + every;
        let mut mpc = true;
        while next + Duration::from_secs(2) < end {
            sleep_until(next);
            next += every;
            let cmd = if mpc {
                "mode mpc\n"
            } else {
                "mode classical\n"
            };
            let deadline = Instant::now() + Duration::from_secs(3);
            while Instant::now() < deadline {
                if command(ctl, cmd).is_some_and(|a| a.starts_with("ok")) {
                    add(&c.mode_switches_sent, 1);
                    mpc = !mpc;
                    break;
                }
                thread::sleep(Duration::from_millis(50));
            }
        }
    })
}

/// One command on a fresh connection; the answer line.
fn command(ctl: SocketAddr, cmd: &str) -> Option<String> {
    let mut s = TcpStream::connect(ctl).ok()?;
    s.set_read_timeout(Some(Duration::from_millis(500))).ok()?;
    s.write_all(cmd.as_bytes()).ok()?;
    let mut line = String::new();
    BufReader::new(s).read_line(&mut line).ok()?;
    Some(line.trim().to_string())
}

/// Resident memory of a process, kB (Linux `/proc`; `None` elsewhere).
fn rss_kb(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// The drive's memory at the mark and its largest value after, sampled every 200 ms until
/// `end`. The mark is one minute in (a quarter of a shorter soak), and at least 1.5 mode-switch
/// periods in (so that both algorithms have run and touched their memory), at most half-way.
fn watch_memory(
    pid: u32,
    duration: Duration,
    switch_every_s: f64,
    end: Instant,
) -> (Option<u64>, Option<u64>) {
    let warm = Duration::from_secs_f64(1.5 * switch_every_s).min(duration / 2);
    let mark_at = end - duration + (duration / 4).min(Duration::from_secs(60)).max(warm);
    let (mut mark, mut max_after) = (None, None::<u64>);
    while Instant::now() < end {
        thread::sleep(Duration::from_millis(200));
        let now = rss_kb(pid);
        if Instant::now() >= mark_at {
            if mark.is_none() {
                mark = now;
            } else if let Some(v) = now {
                max_after = Some(max_after.map_or(v, |m| m.max(v)));
            }
        }
    }
    (mark, max_after.or(mark))
}

fn load_avg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "?".to_string())
}

fn read_summary(path: &Path) -> Result<DriveSummary, SoakError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        io_err(
            &format!("cannot read the drive's summary {}", path.display()),
            e,
        )
    })?;
    serde_json::from_str(&text).map_err(|source| SoakError::Summary {
        path: path.to_path_buf(),
        source,
    })
}

/// Rows of the recording and the setpoints in it outside the stroke.
fn check_recording(csv: &Path, platform: &Platform) -> Result<(u64, u64), SoakError> {
    let err = |e: &dyn std::fmt::Display| SoakError::Recording {
        path: csv.to_path_buf(),
        problem: e.to_string(),
    };
    let mut r = csv::Reader::from_path(csv).map_err(|e| err(&e))?;
    let header = r.headers().map_err(|e| err(&e))?.clone();
    let cols: Vec<usize> = (1..=6)
        .map(|i| header.iter().position(|h| h == format!("sp_v{i}")))
        .collect::<Option<_>>()
        .ok_or_else(|| err(&"no sp_v1..6 columns"))?;
    let (mut rows, mut bad) = (0u64, 0u64);
    for rec in r.records() {
        let rec = rec.map_err(|e| err(&e))?;
        rows += 1;
        let outside = cols.iter().any(|&i| {
            rec.get(i)
                .and_then(|v| v.parse::<f64>().ok())
                .is_none_or(|v| !(platform.stroke_min..=platform.stroke_max).contains(&v))
        });
        bad += outside as u64;
    }
    Ok((rows, bad))
}
