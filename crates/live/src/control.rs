//! The control interface of `washout drive`: a line protocol on a local TCP port, one client
//! at a time (a second connection is answered `err busy` and closed). The commands and their
//! answers are specified in docs/live-operation.md, "Control port"; [`parse`] reads them, at
//! most [`LINE_MAX`] bytes a line (ASCII, `\n` or `\r\n`).
//!
//! Every line is answered with exactly one line starting `ok ` or `err `. Sockets are
//! non-blocking and polled once per tick; reads go into a fixed buffer and answers are
//! formatted into a fixed buffer, so the steady state allocates nothing.
//!
//! # Limits (no client can slow the loop)
//!
//! Each [`poll`](ControlServer::poll) does a bounded amount of work, whatever the client sends
//! ([`ControlLimits`]): at most `lines_per_poll` lines handled (valid or not: empty, unknown,
//! overlong and non-ASCII lines count alike), at most `bytes_per_poll` bytes read and at most
//! `accepts_per_poll` connections accepted. What a client sends beyond that waits in the
//! kernel's socket buffer (and finally blocks the client), not in the loop. A line longer than
//! [`LINE_MAX`] bytes is answered once with `err line longer than ...` and dropped up to its
//! newline. A client that sends no complete line for `idle_timeout` (default 10 s) is answered
//! `err idle ...` and disconnected, so an idle connection cannot hold the port. A client that
//! has closed its connection is released as soon as a new one arrives, even before its end of
//! stream was read: a new connection looks at the current client's socket first (without
//! consuming anything) and takes its place when that socket is at end of stream or failed.
//! When the current client still has unread bytes, the new connection waits (at most
//! [`PENDING_MAX`]) until those are handled: if the current client then turns out closed, the
//! new one is served, otherwise it is refused. A second client while one is connected gets one
//! line `err busy: another client is connected` and is closed; the first is not disturbed. A
//! client that does not read its answers (its receive buffer full) is disconnected.
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::time::{Duration, Instant};

use washout_cueing::Mode;

use crate::error::LiveError;

/// Longest command line accepted, bytes.
pub const LINE_MAX: usize = 128;
/// Longest wait of a new connection for the current client's unread bytes to be handled
/// before it is refused busy.
pub const PENDING_MAX: Duration = Duration::from_millis(100);
const REPLY_MAX: usize = 512;

/// The work bounds of a [`ControlServer`] (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControlLimits {
    /// Lines handled per poll, malformed ones included. Default 4.
    pub lines_per_poll: usize,
    /// Bytes read per poll. Default 512.
    pub bytes_per_poll: usize,
    /// Connections accepted (or refused busy) per poll. Default 2.
    pub accepts_per_poll: usize,
    /// A client without a complete line for this long is disconnected. Default 10 s.
    pub idle_timeout: Duration,
}

impl Default for ControlLimits {
    fn default() -> Self {
        ControlLimits {
            lines_per_poll: 4,
            bytes_per_poll: 512,
            accepts_per_poll: 2,
            idle_timeout: Duration::from_secs(10),
        }
    }
}

/// What the control port has seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ControlCounters {
    /// Clients served.
    pub clients: u64,
    /// Connections refused with `err busy`.
    pub refused_busy: u64,
    /// Clients disconnected for idling.
    pub idle_drops: u64,
    /// Valid commands.
    pub commands: u64,
    /// Lines answered with an error (empty, unknown, overlong, not ASCII).
    pub bad_lines: u64,
    /// Bytes read.
    pub bytes: u64,
}

/// A parsed command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// Switch the cueing algorithm.
    Mode(Mode),
    /// Wash out and park.
    Park,
    /// Engage after a park.
    Engage,
    /// Report the status.
    Status,
    /// End the drive.
    Quit,
    /// Emergency stop: the fastest return to neutral within the piston limits, then park and
    /// hold (the false-rotation band does not apply).
    Estop,
}

/// Parse one command line (surrounding white space ignored). `Err` carries the answer text.
pub fn parse(line: &str) -> Result<Command, &'static str> {
    let mut words = line.split_ascii_whitespace();
    let cmd = match (words.next(), words.next()) {
        (Some("mode"), Some("classical")) => Command::Mode(Mode::Classical),
        (Some("mode"), Some("mpc")) => Command::Mode(Mode::Mpc),
        (Some("mode"), _) => return Err("usage: mode classical|mpc"),
        (Some("park"), None) => Command::Park,
        (Some("engage"), None) => Command::Engage,
        (Some("status"), None) => Command::Status,
        (Some("quit"), None) => Command::Quit,
        (Some("estop"), None) => Command::Estop,
        (None, _) => return Err("empty command"),
        _ => return Err("unknown command (mode classical|mpc, park, engage, status, quit, estop)"),
    };
    if words.next().is_some() {
        return Err("unexpected arguments");
    }
    Ok(cmd)
}

/// A fixed-size text buffer implementing [`std::fmt::Write`] (overlong text is cut).
#[derive(Clone, Copy)]
struct LineBuf {
    buf: [u8; REPLY_MAX],
    len: usize,
}

/// A command's answer, `ok <text>` or `err <text>`, in a fixed buffer (no allocation): the drive
/// formats it once and hands it to whichever interface sent the command (the control port or
/// the operator console).
#[derive(Clone, Copy)]
pub struct Answer {
    ok: bool,
    text: LineBuf,
}

impl Default for Answer {
    fn default() -> Self {
        Answer {
            ok: false,
            text: LineBuf {
                buf: [0; REPLY_MAX],
                len: 0,
            },
        }
    }
}

impl std::fmt::Debug for Answer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}", if self.ok { "ok" } else { "err" }, self.text())
    }
}

impl Answer {
    /// Set the answer (replacing any earlier one).
    pub fn set(&mut self, ok: bool, text: std::fmt::Arguments<'_>) {
        use std::fmt::Write as _;
        self.ok = ok;
        self.text.len = 0;
        let _ = self.text.write_fmt(text);
    }

    /// `ok` or `err`.
    pub fn ok(&self) -> bool {
        self.ok
    }

    /// The text after `ok ` / `err ` (cut at a character boundary when overlong).
    pub fn text(&self) -> &str {
        let b = &self.text.buf[..self.text.len];
        match std::str::from_utf8(b) {
            Ok(s) => s,
            Err(e) => std::str::from_utf8(&b[..e.valid_up_to()]).unwrap_or(""),
        }
    }
}

impl std::fmt::Write for LineBuf {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        // Leave room for the newline.
        let room = REPLY_MAX - 1 - self.len;
        let n = s.len().min(room);
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}

/// The current client's socket, looked at before a new connection is served or refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Current {
    Gone,
    Alive,
    Unread,
}

/// The control server (see the module documentation).
#[derive(Debug)]
pub struct ControlServer {
    listener: TcpListener,
    client: Option<TcpStream>,
    /// A new connection waiting for the current client's unread bytes, and since when.
    pending: Option<(TcpStream, SocketAddr, Instant)>,
    rx: [u8; LINE_MAX],
    rx_len: usize,
    discarding: bool,
    limits: ControlLimits,
    last_line: Instant,
    counters: ControlCounters,
}

impl ControlServer {
    /// Listen on `addr` (non-blocking) with the default [`ControlLimits`].
    pub fn bind(addr: SocketAddr) -> Result<ControlServer, LiveError> {
        ControlServer::bind_with(addr, ControlLimits::default())
    }

    /// Listen on `addr` (non-blocking) with `limits`.
    pub fn bind_with(addr: SocketAddr, limits: ControlLimits) -> Result<ControlServer, LiveError> {
        if limits.lines_per_poll == 0
            || limits.bytes_per_poll == 0
            || limits.accepts_per_poll == 0
            || limits.idle_timeout.is_zero()
        {
            return Err(LiveError::ControlLimits(format!("{limits:?}")));
        }
        let listener = TcpListener::bind(addr).map_err(|e| {
            LiveError::io(
                format!("cannot listen for control connections on {addr}"),
                e,
            )
        })?;
        listener
            .set_nonblocking(true)
            .map_err(|e| LiveError::io("control socket", e))?;
        Ok(ControlServer {
            listener,
            client: None,
            pending: None,
            rx: [0; LINE_MAX],
            rx_len: 0,
            discarding: false,
            limits,
            last_line: Instant::now(),
            counters: ControlCounters::default(),
        })
    }

    /// The address listened on.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.listener.local_addr().ok()
    }

    /// Counters so far.
    pub fn counters(&self) -> ControlCounters {
        self.counters
    }

    /// Accept a client and return the next complete command, if any (never blocks, bounded
    /// work: see [`ControlLimits`]). Call [`reply`](ControlServer::reply) once for each command
    /// returned; call again for more. Malformed lines are answered here with `err ...`.
    pub fn poll(&mut self) -> Option<Command> {
        self.accept();
        if self.client.is_some() && self.last_line.elapsed() > self.limits.idle_timeout {
            let idle = self.limits.idle_timeout.as_secs_f64();
            self.reply(
                false,
                format_args!("idle for more than {idle} s without a command: closing"),
            );
            self.counters.idle_drops += 1;
            self.drop_client();
            return None;
        }
        let mut lines = 0usize;
        let mut bytes_left = self.limits.bytes_per_poll;
        loop {
            // A complete line already buffered?
            if let Some(end) = self.rx[..self.rx_len].iter().position(|&b| b == b'\n') {
                if lines == self.limits.lines_per_poll {
                    return None;
                }
                lines += 1;
                self.last_line = Instant::now();
                let parsed = match std::str::from_utf8(&self.rx[..end]) {
                    Ok(text) => parse(text.trim()),
                    Err(_) => Err("not ASCII"),
                };
                self.rx.copy_within(end + 1..self.rx_len, 0);
                self.rx_len -= end + 1;
                if self.discarding {
                    self.discarding = false;
                    continue;
                }
                match parsed {
                    Ok(cmd) => {
                        self.counters.commands += 1;
                        return Some(cmd);
                    }
                    Err(msg) => {
                        self.counters.bad_lines += 1;
                        self.reply(false, format_args!("{msg}"));
                        continue;
                    }
                }
            }
            if self.rx_len == LINE_MAX {
                // Overlong line: answer once, drop it up to its newline.
                if !self.discarding {
                    if lines == self.limits.lines_per_poll {
                        return None;
                    }
                    lines += 1;
                    self.counters.bad_lines += 1;
                    self.reply(false, format_args!("line longer than {LINE_MAX} bytes"));
                }
                self.discarding = true;
                self.rx_len = 0;
            }
            if bytes_left == 0 {
                return None;
            }
            let room = (LINE_MAX - self.rx_len).min(bytes_left);
            let client = self.client.as_mut()?;
            match client.read(&mut self.rx[self.rx_len..self.rx_len + room]) {
                Ok(0) => {
                    self.drop_client();
                    return None;
                }
                Ok(n) => {
                    self.rx_len += n;
                    bytes_left -= n;
                    self.counters.bytes += n as u64;
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => return None,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => {
                    self.drop_client();
                    return None;
                }
            }
        }
    }

    /// Answer the current client with `answer` (one line).
    pub fn answer(&mut self, answer: &Answer) {
        self.reply(answer.ok(), format_args!("{}", answer.text()));
    }

    /// Answer the current client with one line, `ok <text>` or `err <text>`.
    pub fn reply(&mut self, ok: bool, text: std::fmt::Arguments<'_>) {
        use std::fmt::Write as _;
        let mut line = LineBuf {
            buf: [0; REPLY_MAX],
            len: 0,
        };
        let _ = write!(line, "{} {}", if ok { "ok" } else { "err" }, text);
        line.buf[line.len] = b'\n';
        let bytes = &line.buf[..line.len + 1];
        if let Some(c) = self.client.as_mut() {
            // A short answer into an idle socket buffer does not block; a client that does not
            // read its answers (buffer full: a short or refused write) is dropped.
            if c.write_all(bytes).is_err() {
                self.drop_client();
            }
        }
    }

    fn accept(&mut self) {
        if let Some((stream, peer, since)) = self.pending.take() {
            match self.current_client() {
                Current::Gone => self.serve(stream, peer),
                Current::Unread if since.elapsed() < PENDING_MAX => {
                    self.pending = Some((stream, peer, since));
                }
                Current::Unread | Current::Alive => self.refuse(&stream, peer),
            }
        }
        for _ in 0..self.limits.accepts_per_poll {
            match self.listener.accept() {
                Ok((stream, peer)) => {
                    if stream.set_nonblocking(true).is_err() {
                        continue;
                    }
                    match self.current_client() {
                        Current::Gone => self.serve(stream, peer),
                        Current::Unread if self.pending.is_none() => {
                            self.pending = Some((stream, peer, Instant::now()));
                        }
                        Current::Unread | Current::Alive => self.refuse(&stream, peer),
                    }
                }
                Err(_) => return,
            }
        }
    }

    /// The current client as seen from its socket, without consuming anything: gone (none, at
    /// end of stream with nothing unread, or failed), alive with nothing unread, or with unread
    /// bytes (closed or not: only reading them tells).
    fn current_client(&mut self) -> Current {
        let Some(c) = self.client.as_ref() else {
            return Current::Gone;
        };
        if self.rx[..self.rx_len].contains(&b'\n') {
            // Complete lines read but not yet handled.
            return Current::Unread;
        }
        let mut probe = [0u8; 1];
        let state = loop {
            match c.peek(&mut probe) {
                Ok(0) => break Current::Gone,
                Ok(_) => break Current::Unread,
                Err(e) if e.kind() == ErrorKind::WouldBlock => break Current::Alive,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => break Current::Gone,
            }
        };
        if state == Current::Gone {
            self.drop_client();
        }
        state
    }

    fn serve(&mut self, stream: TcpStream, peer: SocketAddr) {
        let _ = stream.set_nodelay(true);
        tracing::info!(%peer, "control client connected");
        self.counters.clients += 1;
        self.client = Some(stream);
        self.rx_len = 0;
        self.discarding = false;
        self.last_line = Instant::now();
    }

    fn refuse(&mut self, stream: &TcpStream, peer: SocketAddr) {
        // One short line into a fresh socket, then closed (dropped by the caller).
        let mut s = stream;
        let _ = s.write_all(b"err busy: another client is connected\n");
        self.counters.refused_busy += 1;
        tracing::info!(%peer, "control client refused: busy");
    }

    fn drop_client(&mut self) {
        if let Some(c) = self.client.take() {
            let _ = c.shutdown(std::net::Shutdown::Both);
            tracing::info!("control client disconnected");
        }
        self.rx_len = 0;
        self.discarding = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{BufRead, BufReader};
    use std::time::{Duration, Instant};

    #[test]
    fn parses_every_command_and_rejects_others() {
        assert_eq!(parse("mode mpc"), Ok(Command::Mode(Mode::Mpc)));
        assert_eq!(
            parse("  mode   classical "),
            Ok(Command::Mode(Mode::Classical))
        );
        assert_eq!(parse("park"), Ok(Command::Park));
        assert_eq!(parse("engage"), Ok(Command::Engage));
        assert_eq!(parse("status"), Ok(Command::Status));
        assert_eq!(parse("quit"), Ok(Command::Quit));
        assert_eq!(parse("estop"), Ok(Command::Estop));
        assert!(parse("mode fast").is_err());
        assert!(parse("park now").is_err());
        assert!(parse("").is_err());
        assert!(parse("reboot").is_err());
    }

    /// Poll until a command arrives (bounded).
    fn next(server: &mut ControlServer) -> Option<Command> {
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline {
            if let Some(c) = server.poll() {
                return Some(c);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        None
    }

    #[test]
    fn answers_one_line_per_command_over_tcp() {
        let mut server = ControlServer::bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let addr = server.local_addr().unwrap();
        let mut client = TcpStream::connect(addr).unwrap();
        client
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        let mut reader = BufReader::new(client.try_clone().unwrap());
        // Two commands in one write, a bad one in between, and CR LF endings.
        client.write_all(b"mode mpc\r\nbogus\nstatus\n").unwrap();
        assert_eq!(next(&mut server), Some(Command::Mode(Mode::Mpc)));
        server.reply(true, format_args!("mode {}", Mode::Mpc));
        assert_eq!(next(&mut server), Some(Command::Status));
        server.reply(true, format_args!("state=driving"));
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        assert_eq!(line, "ok mode mpc\n");
        line.clear();
        reader.read_line(&mut line).unwrap();
        assert!(line.starts_with("err unknown command"), "{line}");
        line.clear();
        reader.read_line(&mut line).unwrap();
        assert_eq!(line, "ok state=driving\n");
        // An overlong line is answered once with an error and dropped; the next line works.
        let long = vec![b'x'; 3 * LINE_MAX];
        client.write_all(&long).unwrap();
        client.write_all(b"\nquit\n").unwrap();
        assert_eq!(next(&mut server), Some(Command::Quit));
        server.reply(true, format_args!("quitting"));
        line.clear();
        reader.read_line(&mut line).unwrap();
        assert!(line.starts_with("err line longer"), "{line}");
        line.clear();
        reader.read_line(&mut line).unwrap();
        assert_eq!(line, "ok quitting\n");
    }

    /// Read lines from `stream` in a thread until EOF; returns them.
    fn collect_lines(stream: TcpStream) -> std::thread::JoinHandle<Vec<String>> {
        std::thread::spawn(move || {
            stream
                .set_read_timeout(Some(Duration::from_secs(20)))
                .unwrap();
            BufReader::new(stream)
                .lines()
                .map_while(Result::ok)
                .collect()
        })
    }

    #[test]
    fn a_flood_of_bare_newlines_is_worked_off_in_bounded_steps() {
        // The defect: malformed lines were answered without limit inside one tick.
        let mut server = ControlServer::bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let limits = ControlLimits::default();
        let addr = server.local_addr().unwrap();
        let mut client = TcpStream::connect(addr).unwrap();
        let answers = collect_lines(client.try_clone().unwrap());
        let flood = vec![b'\n'; 20_000];
        client.write_all(&flood).unwrap();
        client.write_all(b"status\n").unwrap();
        // Let the bytes arrive, then one poll: bounded by the limits, whatever is queued.
        std::thread::sleep(Duration::from_millis(100));
        assert_eq!(server.poll(), None);
        let c = server.counters();
        assert_eq!(c.bad_lines, limits.lines_per_poll as u64, "{c:?}");
        assert!(c.bytes <= limits.bytes_per_poll as u64, "{c:?}");
        // Polling on works it off and reaches the command behind the flood.
        let mut polls = 1u64;
        let deadline = Instant::now() + Duration::from_secs(10);
        let cmd = loop {
            if let Some(cmd) = server.poll() {
                break cmd;
            }
            polls += 1;
            assert!(Instant::now() < deadline, "stuck: {:?}", server.counters());
        };
        assert_eq!(cmd, Command::Status);
        server.reply(true, format_args!("state=driving"));
        let c = server.counters();
        assert_eq!(c.bad_lines, 20_000, "{c:?}");
        // Never more than the limit per poll (`polls` failed polls, then the one returning).
        assert!(
            (polls + 1) * limits.lines_per_poll as u64 >= 20_001,
            "{polls} polls"
        );
        // The client closes its side: the server drops it, which ends the reader.
        client.shutdown(std::net::Shutdown::Write).unwrap();
        let deadline = Instant::now() + Duration::from_secs(2);
        while server.counters().clients == 1 && server.client.is_some() && Instant::now() < deadline
        {
            assert!(server.poll().is_none());
            std::thread::sleep(Duration::from_millis(1));
        }
        let lines = answers.join().unwrap();
        assert_eq!(lines.len(), 20_001);
        assert!(lines[..20_000].iter().all(|l| l == "err empty command"));
        assert_eq!(lines[20_000], "ok state=driving");
    }

    /// Poll until `pred` holds on the server (bounded); returns the commands polled meanwhile.
    fn poll_until(
        server: &mut ControlServer,
        pred: impl Fn(&ControlServer) -> bool,
    ) -> Vec<Command> {
        let mut cmds = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(2);
        while !pred(server) && Instant::now() < deadline {
            if let Some(c) = server.poll() {
                server.reply(true, format_args!("done"));
                cmds.push(c);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        cmds
    }

    #[test]
    fn a_closed_client_is_released_when_the_next_one_connects() {
        let mut server = ControlServer::bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let addr = server.local_addr().unwrap();
        for round in 0..20u64 {
            let mut c = TcpStream::connect(addr).unwrap();
            c.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
            c.write_all(b"status\n").unwrap();
            assert_eq!(next(&mut server), Some(Command::Status), "round {round}");
            server.reply(true, format_args!("round {round}"));
            let mut line = String::new();
            BufReader::new(&c).read_line(&mut line).unwrap();
            assert_eq!(line, format!("ok round {round}\n"));
            // Closed and, before the server has read its end of stream, a new connection.
            drop(c);
            let _next = TcpStream::connect(addr).unwrap();
            std::thread::sleep(Duration::from_millis(2));
            // One poll accepts it: the closed client does not hold the port.
            assert_eq!(server.poll(), None);
            assert_eq!(server.counters().clients, 2 * round + 2, "round {round}");
            assert_eq!(server.counters().refused_busy, 0, "round {round}");
            drop(_next);
            poll_until(&mut server, |s| s.client.is_none());
        }
    }

    #[test]
    fn lines_of_a_closed_client_are_handled_before_the_next_client_is_served() {
        let mut server = ControlServer::bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let addr = server.local_addr().unwrap();
        let mut first = TcpStream::connect(addr).unwrap();
        assert_eq!(poll_until(&mut server, |s| s.client.is_some()), vec![]);
        // Three commands and the end of stream (a half-close: the answers are still read), all
        // unread, when a second client connects.
        first.write_all(b"status\npark\nstatus\n").unwrap();
        first.shutdown(std::net::Shutdown::Write).unwrap();
        let first_lines = collect_lines(first);
        let mut second = TcpStream::connect(addr).unwrap();
        std::thread::sleep(Duration::from_millis(5));
        let cmds = poll_until(&mut server, |s| s.counters().clients == 2);
        assert_eq!(
            cmds,
            vec![Command::Status, Command::Park, Command::Status],
            "{:?}",
            server.counters()
        );
        assert_eq!(first_lines.join().unwrap(), vec!["ok done".to_string(); 3]);
        second.write_all(b"quit\n").unwrap();
        assert_eq!(next(&mut server), Some(Command::Quit));
        assert_eq!(server.counters().refused_busy, 0);
    }

    #[test]
    fn a_new_client_waiting_on_a_live_client_with_unread_bytes_is_refused() {
        let mut server = ControlServer::bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let addr = server.local_addr().unwrap();
        let mut first = TcpStream::connect(addr).unwrap();
        first
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        assert_eq!(poll_until(&mut server, |s| s.client.is_some()), vec![]);
        // Unread bytes in the kernel (a partial line) while a second client connects.
        first.write_all(b"sta").unwrap();
        let second = TcpStream::connect(addr).unwrap();
        let second_lines = collect_lines(second);
        std::thread::sleep(Duration::from_millis(5));
        assert_eq!(
            poll_until(&mut server, |s| s.counters().refused_busy == 1),
            vec![]
        );
        assert_eq!(
            second_lines.join().unwrap(),
            vec!["err busy: another client is connected".to_string()]
        );
        // The first still works.
        first.write_all(b"tus\n").unwrap();
        assert_eq!(next(&mut server), Some(Command::Status));
        assert_eq!(server.counters().clients, 1);
    }

    #[test]
    fn a_second_client_is_refused_and_an_idle_one_dropped() {
        let limits = ControlLimits {
            idle_timeout: Duration::from_millis(300),
            ..ControlLimits::default()
        };
        let mut server = ControlServer::bind_with("127.0.0.1:0".parse().unwrap(), limits).unwrap();
        let addr = server.local_addr().unwrap();
        let mut first = TcpStream::connect(addr).unwrap();
        first
            .set_read_timeout(Some(Duration::from_secs(2)))
            .unwrap();
        let mut first_rx = BufReader::new(first.try_clone().unwrap());
        first.write_all(b"status\n").unwrap();
        assert_eq!(next(&mut server), Some(Command::Status));
        server.reply(true, format_args!("one"));
        // A second client: one line `err busy ...`, then closed.
        let second = TcpStream::connect(addr).unwrap();
        let second_lines = collect_lines(second);
        let deadline = Instant::now() + Duration::from_secs(2);
        while server.counters().refused_busy == 0 && Instant::now() < deadline {
            server.poll();
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(
            second_lines.join().unwrap(),
            vec!["err busy: another client is connected".to_string()]
        );
        // The first is unharmed.
        first.write_all(b"quit\n").unwrap();
        assert_eq!(next(&mut server), Some(Command::Quit));
        server.reply(true, format_args!("two"));
        let mut line = String::new();
        first_rx.read_line(&mut line).unwrap();
        assert_eq!(line, "ok one\n");
        line.clear();
        first_rx.read_line(&mut line).unwrap();
        assert_eq!(line, "ok two\n");
        // Idle past the timeout (a partial line does not count as activity): told and dropped.
        first.write_all(b"sta").unwrap();
        let start = Instant::now();
        while server.counters().idle_drops == 0 && start.elapsed() < Duration::from_secs(2) {
            server.poll();
            std::thread::sleep(Duration::from_millis(5));
        }
        assert!(
            start.elapsed() >= Duration::from_millis(250),
            "{:?}",
            start.elapsed()
        );
        line.clear();
        first_rx.read_line(&mut line).unwrap();
        assert!(line.starts_with("err idle for more than 0.3 s"), "{line}");
        line.clear();
        assert_eq!(first_rx.read_line(&mut line).unwrap(), 0, "closed: {line}");
        // Now a new client is served.
        let mut third = TcpStream::connect(addr).unwrap();
        third.write_all(b"park\n").unwrap();
        assert_eq!(next(&mut server), Some(Command::Park));
        assert_eq!(server.counters().clients, 2);
    }
}
