//! The operator console cannot be locked: end to end over loopback with the real binary
//! (`washout drive --rig sim --http 127.0.0.1:PORT`).
//!
//! * `slow_and_unauthenticated_clients_do_not_lock_the_operator_out`: with a token, 16
//!   connections trickling a request one byte every 1 to 4 s and 16 clients reconnecting to
//!   `/events` without the token; the operator's `park` (and `status`) over `POST /cmd` with the
//!   token is answered within 1 s every time, the trickling connections are closed by the
//!   whole-request deadline, the loop keeps its 100 Hz. Then wrong tokens are throttled (`429`
//!   after the burst, the right token too from that address until its penalty has passed).
//! * `event_streams_leave_room_for_commands`: without a token (loopback), 16 clients that do
//!   read `/events` get at most 8 streams at once, the rest `503`; beside them the trickling
//!   connections and 80 connections that send nothing (more than the 64 the console lets wait:
//!   the oldest are closed early); the operator's commands are still answered within 1 s.
use crate::common;

use common::free_tcp_port;
use std::io::{BufRead, BufReader, ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

const EXE: &str = env!("CARGO_BIN_EXE_washout");

fn tmp(name: &str) -> PathBuf {
    common::tmp("console_lock", name)
}

fn fast_platform_file(test: &str) -> PathBuf {
    common::fast_platform_file(tmp(&format!("{test}-platform.toml")))
}
const TOKEN: &str = "operator-token-0123456789";
/// The console's whole-request deadline (`REQUEST_DEADLINE`, docs/live-operation.md).
const DEADLINE: Duration = Duration::from_secs(2);
/// The console's cap on event streams (`MAX_STREAMS`, docs/live-operation.md).
const MAX_STREAMS: usize = 8;
/// The operator's answer must come within this.
const ANSWER_LIMIT: Duration = Duration::from_secs(1);
/// Every loop of every thread in these tests ends by this time after its start.
const HARD_LIMIT: Duration = Duration::from_secs(40);

/// A drive child with its stderr lines forwarded to a channel.
struct DriveProc {
    child: Child,
    lines: mpsc::Receiver<String>,
    stderr: Vec<String>,
    stdout: Option<JoinHandle<String>>,
}

impl DriveProc {
    fn start(web: SocketAddr, token: Option<&str>, platform: &Path) -> DriveProc {
        let web = web.to_string();
        let mut d = DriveProc::spawn(&["--duration-s", "60", "--http", &web], token, platform);
        d.wait_for("operator console listening", Duration::from_secs(20));
        d
    }

    /// The same drive without the console, for `seconds` of driving: the loop's schedule on
    /// this machine at this time, without the attack.
    fn control(seconds: &str, platform: &Path) -> DriveProc {
        DriveProc::spawn(&["--duration-s", seconds], None, platform)
    }

    fn spawn(args: &[&str], token: Option<&str>, platform: &Path) -> DriveProc {
        let mut cmd = Command::new(EXE);
        cmd.args(["drive", "--rig", "sim", "--loop"])
            .args(args)
            .arg("--platform")
            .arg(platform)
            .env("RUST_LOG", "info")
            .env_remove("WASHOUT_HTTP_TOKEN")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        if let Some(t) = token {
            cmd.env("WASHOUT_HTTP_TOKEN", t);
        }
        let mut child = cmd.spawn().unwrap();
        let err = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let stdout = Some(thread::spawn(move || {
            let mut s = String::new();
            let _ = out.read_to_string(&mut s);
            s
        }));
        DriveProc {
            child,
            lines,
            stderr: Vec::new(),
            stdout,
        }
    }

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

    /// Wait for the exit; the status and stdout.
    fn finish(&mut self, limit: Duration) -> (std::process::ExitStatus, String) {
        let end = Instant::now() + limit;
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            assert!(Instant::now() < end, "the drive does not exit");
            thread::sleep(Duration::from_millis(10));
        };
        (status, self.stdout.take().unwrap().join().unwrap())
    }
}

impl Drop for DriveProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The status code of an HTTP response head (`HTTP/1.1 NNN ...`).
fn status_of(raw: &[u8]) -> Option<u16> {
    let text = std::str::from_utf8(raw.get(..12)?).ok()?;
    text.strip_prefix("HTTP/1.1 ")?.get(..3)?.parse().ok()
}

/// One request on a fresh connection, read to the server's close; the status, the body and
/// the time from before the connect to the end of the answer.
fn request(
    web: SocketAddr,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: &str,
) -> (u16, String, Duration) {
    let t = Instant::now();
    let mut s = TcpStream::connect(web).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let auth = token.map_or(String::new(), |t| format!("Authorization: Bearer {t}\r\n"));
    let req = format!(
        "{method} {path} HTTP/1.1\r\nHost: {web}\r\n{auth}Content-Length: {}\r\n\r\n{body}",
        body.len()
    );
    s.write_all(req.as_bytes()).unwrap();
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    let took = t.elapsed();
    let text = String::from_utf8_lossy(&raw).into_owned();
    let code = status_of(&raw).unwrap_or_else(|| panic!("no status in {text:?}"));
    let body = text
        .split_once("\r\n\r\n")
        .map_or("", |(_, b)| b)
        .to_string();
    (code, body, took)
}

/// A `status` answer's `key=value`.
fn field<'a>(status: &'a str, key: &str) -> &'a str {
    status
        .split_whitespace()
        .find_map(|kv| kv.strip_prefix(key)?.strip_prefix('='))
        .unwrap_or_else(|| panic!("no {key}= in {status:?}"))
}

/// What the attackers saw.
#[derive(Default)]
struct Seen {
    /// Slow connections the server closed.
    slow_closed: AtomicU64,
    /// Their longest life from connect to the server's close, ms.
    slow_longest_ms: AtomicU64,
    /// Responses to the event clients by status class.
    ok: AtomicU64,
    unauthorized: AtomicU64,
    unavailable: AtomicU64,
    other: AtomicU64,
    /// Event streams open at once now, and at most.
    streams_now: AtomicUsize,
    streams_max: AtomicUsize,
}

/// Sixteen connections each sending a request one byte every 1 to 4 s (never complete within
/// the deadline), reconnecting when the server closes them.
fn slowloris(web: SocketAddr, stop: &Arc<AtomicBool>, seen: &Arc<Seen>) -> Vec<JoinHandle<()>> {
    (0..16u64)
        .map(|i| {
            let (stop, seen) = (Arc::clone(stop), Arc::clone(seen));
            thread::spawn(move || {
                let period = Duration::from_millis(1000 + 200 * i);
                let text = format!("GET /events HTTP/1.1\r\nHost: {web}\r\nX-Pad: ");
                let end = Instant::now() + HARD_LIMIT;
                while !stop.load(Ordering::Relaxed) && Instant::now() < end {
                    let Ok(mut s) = TcpStream::connect(web) else {
                        thread::sleep(Duration::from_millis(50));
                        continue;
                    };
                    s.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
                    let born = Instant::now();
                    let mut next_byte = born;
                    let mut k = 0usize;
                    let mut buf = [0u8; 512];
                    let closed = loop {
                        if stop.load(Ordering::Relaxed) || Instant::now() >= end {
                            break false;
                        }
                        if Instant::now() >= next_byte {
                            let b = text.as_bytes()[k % text.len()];
                            if s.write_all(&[b]).is_err() {
                                break true;
                            }
                            k += 1;
                            next_byte += period;
                        }
                        match s.read(&mut buf) {
                            Ok(0) => break true,
                            Ok(_) => {}
                            Err(e)
                                if matches!(
                                    e.kind(),
                                    ErrorKind::WouldBlock | ErrorKind::TimedOut
                                ) => {}
                            Err(_) => break true,
                        }
                    };
                    if closed {
                        seen.slow_closed.fetch_add(1, Ordering::Relaxed);
                        let ms = born.elapsed().as_millis() as u64;
                        seen.slow_longest_ms.fetch_max(ms, Ordering::Relaxed);
                    }
                }
            })
        })
        .collect()
}

/// Sixteen clients asking for `/events` (with no token), reading a stream while they get one,
/// reconnecting 20 ms after any other answer.
fn event_clients(web: SocketAddr, stop: &Arc<AtomicBool>, seen: &Arc<Seen>) -> Vec<JoinHandle<()>> {
    (0..16)
        .map(|_| {
            let (stop, seen) = (Arc::clone(stop), Arc::clone(seen));
            thread::spawn(move || {
                let req = format!("GET /events HTTP/1.1\r\nHost: {web}\r\n\r\n");
                let end = Instant::now() + HARD_LIMIT;
                while !stop.load(Ordering::Relaxed) && Instant::now() < end {
                    let Ok(mut s) = TcpStream::connect(web) else {
                        thread::sleep(Duration::from_millis(50));
                        continue;
                    };
                    s.set_read_timeout(Some(Duration::from_millis(100)))
                        .unwrap();
                    if s.write_all(req.as_bytes()).is_err() {
                        continue;
                    }
                    let mut head = Vec::new();
                    let mut buf = [0u8; 4096];
                    let mut streaming = false;
                    while !stop.load(Ordering::Relaxed) && Instant::now() < end {
                        match s.read(&mut buf) {
                            Ok(0) => break,
                            Ok(n) => {
                                if streaming {
                                    continue;
                                }
                                head.extend_from_slice(&buf[..n]);
                                let Some(code) = status_of(&head) else {
                                    continue;
                                };
                                let c = match code {
                                    200 => &seen.ok,
                                    401 => &seen.unauthorized,
                                    503 => &seen.unavailable,
                                    _ => &seen.other,
                                };
                                c.fetch_add(1, Ordering::Relaxed);
                                if code == 200 {
                                    streaming = true;
                                    let now = seen.streams_now.fetch_add(1, Ordering::SeqCst) + 1;
                                    seen.streams_max.fetch_max(now, Ordering::SeqCst);
                                } else {
                                    head.clear();
                                }
                            }
                            Err(e)
                                if matches!(
                                    e.kind(),
                                    ErrorKind::WouldBlock | ErrorKind::TimedOut
                                ) => {}
                            Err(_) => break,
                        }
                    }
                    if streaming {
                        seen.streams_now.fetch_sub(1, Ordering::SeqCst);
                    }
                    thread::sleep(Duration::from_millis(20));
                }
            })
        })
        .collect()
}

/// Connections that send nothing, `n` kept open at once (a new one for each the server
/// closes): more than the console's 64 waiting connections, so that it must close the oldest.
/// Returns how many the server closed before its 2 s deadline (evicted), and how many in all.
fn idle_flood(web: SocketAddr, n: usize, stop: &Arc<AtomicBool>) -> JoinHandle<(u64, u64)> {
    let stop = Arc::clone(stop);
    thread::spawn(move || {
        let end = Instant::now() + HARD_LIMIT;
        let mut open: Vec<(TcpStream, Instant)> = Vec::new();
        let (mut early, mut all) = (0u64, 0u64);
        let mut buf = [0u8; 64];
        while !stop.load(Ordering::Relaxed) && Instant::now() < end {
            open.retain_mut(|(s, born)| match s.read(&mut buf) {
                Err(e) if e.kind() == ErrorKind::WouldBlock => true,
                _ => {
                    all += 1;
                    early += u64::from(born.elapsed() < DEADLINE - Duration::from_millis(100));
                    false
                }
            });
            while open.len() < n {
                let Ok(s) = TcpStream::connect(web) else {
                    break;
                };
                s.set_nonblocking(true).unwrap();
                open.push((s, Instant::now()));
            }
            thread::sleep(Duration::from_millis(20));
        }
        (early, all)
    })
}

/// Poll `/state` until the drive is `driving`.
fn wait_driving(web: SocketAddr, token: Option<&str>) {
    let end = Instant::now() + Duration::from_secs(20);
    loop {
        let (code, body, _) = request(web, "GET", "/state", token, "");
        assert_eq!(code, 200, "{body}");
        if body.contains("\"state\":\"driving\"") {
            return;
        }
        assert!(Instant::now() < end, "not driving: {body}");
        thread::sleep(Duration::from_millis(100));
    }
}

/// The operator, under attack: `park` then `status` over the console, `rounds` times about a
/// second apart; every answer `200 ok ...` within [`ANSWER_LIMIT`]. Returns the answer times
/// and the loop's tick rate between the first and the last `status`.
fn operator_parks(web: SocketAddr, token: Option<&str>, rounds: usize) -> (Vec<Duration>, f64) {
    let mut times = Vec::new();
    let mut first: Option<(Instant, f64)> = None;
    let mut last = None;
    let mut states = Vec::new();
    for round in 0..rounds {
        let (code, body, took) = request(web, "POST", "/cmd", token, "park");
        assert_eq!(code, 200, "park {round}: {body}");
        assert!(body.starts_with("ok park"), "park {round}: {body}");
        times.push(took);
        let (code, body, took) = request(web, "POST", "/cmd", token, "status");
        let at = Instant::now();
        assert_eq!(code, 200, "status {round}: {body}");
        times.push(took);
        let ticks: f64 = field(&body, "ticks").parse().unwrap();
        first.get_or_insert((at, ticks));
        last = Some((at, ticks));
        states.push(field(&body, "state").to_string());
        println!(
            "round {round}: park and status answered, state {}",
            states[round]
        );
        thread::sleep(Duration::from_millis(1000));
    }
    assert!(
        states
            .iter()
            .all(|s| ["washing-out", "parking", "parked"].contains(&s.as_str())),
        "{states:?}"
    );
    // The controlled stop washes the tilt out at 2.7 deg/s, so parking may take longer than
    // the rounds: the operator's status keeps being answered until the drive is parked.
    let end = Instant::now() + Duration::from_secs(30);
    while states.last().map(String::as_str) != Some("parked") {
        assert!(Instant::now() < end, "not parked within 30 s: {states:?}");
        thread::sleep(Duration::from_millis(250));
        let (code, body, took) = request(web, "POST", "/cmd", token, "status");
        assert_eq!(code, 200, "status: {body}");
        times.push(took);
        states.push(field(&body, "state").to_string());
    }
    assert!(
        states
            .iter()
            .all(|s| ["washing-out", "parking", "parked"].contains(&s.as_str())),
        "{states:?}"
    );
    let ((t0, n0), (t1, n1)) = (first.unwrap(), last.unwrap());
    let rate = (n1 - n0) / (t1 - t0).as_secs_f64();
    (times, rate)
}

/// A drive summary's ticks and skipped deadlines.
fn schedule(out: &str) -> (f64, f64) {
    let line = |p: &str| {
        out.lines()
            .find(|l| l.starts_with(p))
            .unwrap_or_else(|| panic!("no `{p}` line in\n{out}"))
    };
    let ticks: f64 = line("drive summary:")
        .split_whitespace()
        .nth(2)
        .and_then(|n| n.parse().ok())
        .unwrap();
    let skipped: f64 = line("timing:")
        .rsplit("skipped ")
        .next()
        .and_then(|v| v.trim().parse().ok())
        .unwrap();
    println!("{}\n{}", line("drive summary:"), line("timing:"));
    if let Some(c) = out.lines().find(|l| l.starts_with("console:")) {
        println!("{c}");
    }
    (ticks, skipped)
}

/// The loop kept its schedule under attack: the attacked drive ticked for the whole time it
/// ran (at least `span_min` s, from its console's first line to the answer to `quit`; at most
/// `span_max` s, from before its start to its exit) at 100 Hz but for its skipped deadlines,
/// and it skipped no larger a share of them than the control drive that ran beside it without
/// a console (at most twice its share plus 2 points: two identical drives on one shared machine
/// differ by that much; a loop starved by the console would skip far more).
fn check_schedule(attacked: &str, control: &str, span_min: f64, span_max: f64) {
    let (ticks, skipped) = schedule(attacked);
    let (c_ticks, c_skipped) = schedule(control);
    let share = skipped / (ticks + skipped);
    let c_share = c_skipped / (c_ticks + c_skipped);
    println!(
        "attacked drive: {ticks} ticks + {skipped} skipped over {span_min:.2} to {span_max:.2} s \
         ({:.1} % skipped); control drive {:.1} % skipped",
        100.0 * share,
        100.0 * c_share
    );
    let scheduled = ticks + skipped;
    assert!(
        scheduled >= 100.0 * span_min - 2.0 && scheduled <= 100.0 * span_max + 2.0,
        "{scheduled} deadlines for {span_min:.2} to {span_max:.2} s at 100 Hz"
    );
    assert!(
        share <= 2.0 * c_share + 0.02,
        "skipped {:.1} % under attack, {:.1} % without",
        100.0 * share,
        100.0 * c_share
    );
}

fn assert_answer_times(times: &[Duration]) {
    let worst = times.iter().max().copied().unwrap_or_default();
    println!(
        "operator answers: {} in {:?} ms, worst {:.1} ms",
        times.len(),
        times.iter().map(|t| t.as_millis()).collect::<Vec<_>>(),
        worst.as_secs_f64() * 1e3
    );
    assert!(
        times.iter().all(|&t| t < ANSWER_LIMIT),
        "an answer took longer than {ANSWER_LIMIT:?}: {times:?}"
    );
}

#[test]
fn slow_and_unauthenticated_clients_do_not_lock_the_operator_out() {
    let platform = fast_platform_file("token");
    let web = free_tcp_port();
    let started = Instant::now();
    let mut drive = DriveProc::start(web, Some(TOKEN), &platform);
    let listening = Instant::now();
    wait_driving(web, Some(TOKEN));

    let stop = Arc::new(AtomicBool::new(false));
    let seen = Arc::new(Seen::default());
    let mut control = DriveProc::control("8", &platform);
    let mut attackers = slowloris(web, &stop, &seen);
    attackers.extend(event_clients(web, &stop, &seen));
    // Let them take hold: every trickling connection is open, some already timed out.
    thread::sleep(Duration::from_millis(1500));
    let (times, rate) = operator_parks(web, Some(TOKEN), 7);
    stop.store(true, Ordering::Relaxed);
    for a in attackers {
        a.join().unwrap();
    }
    assert_answer_times(&times);
    println!("loop rate under attack (status ticks): {rate:.1} Hz");
    assert!(rate >= 90.0, "{rate:.1} Hz");

    // The trickling connections were closed by the whole-request deadline, not kept alive by
    // their bytes (one at least every 4 s).
    let closed = seen.slow_closed.load(Ordering::Relaxed);
    let longest = seen.slow_longest_ms.load(Ordering::Relaxed);
    println!("slow connections closed by the server: {closed}, longest life {longest} ms");
    assert!(closed >= 16 * 3, "{closed}");
    assert!(
        longest <= (DEADLINE + Duration::from_millis(700)).as_millis() as u64,
        "{longest} ms"
    );
    // Without the token the event clients got 401 and nothing else.
    let n = |a: &AtomicU64| a.load(Ordering::Relaxed);
    println!(
        "event clients: 401 x{} · 200 x{} · 503 x{} · other x{}",
        n(&seen.unauthorized),
        n(&seen.ok),
        n(&seen.unavailable),
        n(&seen.other)
    );
    assert!(n(&seen.unauthorized) >= 100, "{}", n(&seen.unauthorized));
    assert_eq!(
        n(&seen.ok) + n(&seen.unavailable) + n(&seen.other),
        0,
        "only 401 without the token"
    );

    // Wrong tokens: the burst of ten is compared, then the address is refused 429 (the right
    // token from it too) until a second has passed.
    let t = Instant::now();
    let mut codes = Vec::new();
    for i in 0..30 {
        let wrong = format!("wrong-token-guess-{i:04}");
        codes.push(request(web, "GET", "/state", Some(&wrong), "").0);
    }
    let guessing = t.elapsed();
    let compared = codes.iter().filter(|&&c| c == 401).count();
    let throttled = codes.iter().filter(|&&c| c == 429).count();
    println!("30 wrong tokens in {guessing:?}: 401 x{compared}, 429 x{throttled}");
    assert_eq!(compared + throttled, 30, "{codes:?}");
    assert!((10..=11).contains(&compared), "{codes:?}");
    assert!(codes[..10].iter().all(|&c| c == 401), "{codes:?}");
    let (code, body, _) = request(web, "POST", "/cmd", Some(TOKEN), "status");
    assert_eq!(
        code, 429,
        "the right token while the address is throttled: {body}"
    );
    thread::sleep(Duration::from_millis(1100));
    let (code, body, took) = request(web, "POST", "/cmd", Some(TOKEN), "quit");
    assert_eq!(code, 200, "{body}");
    assert!(took < ANSWER_LIMIT, "{took:?}");
    let span_min = (listening.elapsed() - took).as_secs_f64();

    let (status, out) = drive.finish(Duration::from_secs(20));
    assert!(status.success(), "{status}\n{out}");
    let span_max = started.elapsed().as_secs_f64();
    let (c_status, c_out) = control.finish(Duration::from_secs(20));
    assert!(c_status.success(), "control drive: {c_status}\n{c_out}");
    check_schedule(&out, &c_out, span_min, span_max);
}

#[test]
fn event_streams_leave_room_for_commands() {
    let platform = fast_platform_file("streams");
    let web = free_tcp_port();
    let started = Instant::now();
    let mut drive = DriveProc::start(web, None, &platform);
    let listening = Instant::now();
    wait_driving(web, None);

    let stop = Arc::new(AtomicBool::new(false));
    let seen = Arc::new(Seen::default());
    let mut control = DriveProc::control("6", &platform);
    let mut attackers = event_clients(web, &stop, &seen);
    attackers.extend(slowloris(web, &stop, &seen));
    let idle = idle_flood(web, 80, &stop);
    thread::sleep(Duration::from_millis(1500));
    let (times, rate) = operator_parks(web, None, 5);
    let (code, body, took) = request(web, "GET", "/state", None, "");
    let state_busy = (code, took);
    stop.store(true, Ordering::Relaxed);
    for a in attackers {
        a.join().unwrap();
    }
    let (evicted, idle_closed) = idle.join().unwrap();
    assert_answer_times(&times);
    println!("idle connections closed by the server: {idle_closed}, {evicted} before the deadline");
    assert!(evicted > 0, "the waiting connections were not capped");
    println!("loop rate beside 16 event clients (status ticks): {rate:.1} Hz");
    assert!(rate >= 90.0, "{rate:.1} Hz");
    let n = |a: &AtomicU64| a.load(Ordering::Relaxed);
    let most = seen.streams_max.load(Ordering::SeqCst);
    println!(
        "event clients: 200 x{} · 503 x{} · 401 x{} · other x{}; streams at once at most {most}",
        n(&seen.ok),
        n(&seen.unavailable),
        n(&seen.unauthorized),
        n(&seen.other)
    );
    assert_eq!(most, MAX_STREAMS, "streams at once");
    assert!(n(&seen.unavailable) > 0);
    assert_eq!(n(&seen.unauthorized) + n(&seen.other), 0);
    // The page's other requests still have their slots beside the streams.
    assert_eq!(state_busy.0, 200, "{body}");
    assert!(state_busy.1 < ANSWER_LIMIT, "{:?}", state_busy.1);

    let (code, body, took) = request(web, "POST", "/cmd", None, "quit");
    assert_eq!(code, 200, "{body}");
    assert!(took < ANSWER_LIMIT, "{took:?}");
    let span_min = (listening.elapsed() - took).as_secs_f64();
    let (status, out) = drive.finish(Duration::from_secs(20));
    assert!(status.success(), "{status}\n{out}");
    let span_max = started.elapsed().as_secs_f64();
    let (c_status, c_out) = control.finish(Duration::from_secs(20));
    assert!(c_status.success(), "control drive: {c_status}\n{c_out}");
    check_schedule(&out, &c_out, span_min, span_max);
}
