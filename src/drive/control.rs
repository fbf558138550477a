//! The control interface of `washout drive`: a line protocol on a local TCP port.
//!
//! One client at a time (a second connection is answered `err busy` and closed). Commands,
//! one per line (ASCII, `\n` or `\r\n`, at most [`LINE_MAX`] bytes):
//!
//! | command | effect | answer |
//! |---|---|---|
//! | `mode classical` / `mode mpc` | bumpless switch of the cueing algorithm | `ok mode mpc` |
//! | `park` | wash out to neutral, then park (the drive keeps running) | `ok parking` |
//! | `engage` | engage again after a park | `ok engaging` |
//! | `status` | | `ok state=... mode=... ticks=...` |
//! | `quit` | wash out, park and end the drive | `ok quitting` |
//!
//! Every line is answered with exactly one line starting `ok ` or `err `. Sockets are
//! non-blocking and polled once per tick; reads go into a fixed buffer and answers are
//! formatted into a fixed buffer, so the steady state allocates nothing.
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};

use washout_cueing::Mode;

use crate::run::AppError;

/// Longest command line accepted, bytes.
pub const LINE_MAX: usize = 128;
const REPLY_MAX: usize = 512;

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
        (None, _) => return Err("empty command"),
        _ => return Err("unknown command (mode classical|mpc, park, engage, status, quit)"),
    };
    if words.next().is_some() {
        return Err("unexpected arguments");
    }
    Ok(cmd)
}

/// A fixed-size text buffer implementing [`std::fmt::Write`] (overlong text is cut).
struct LineBuf {
    buf: [u8; REPLY_MAX],
    len: usize,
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

/// The control server (see the module documentation).
#[derive(Debug)]
pub struct ControlServer {
    listener: TcpListener,
    client: Option<TcpStream>,
    rx: [u8; LINE_MAX],
    rx_len: usize,
    discarding: bool,
}

impl ControlServer {
    /// Listen on `addr` (non-blocking).
    pub fn bind(addr: SocketAddr) -> Result<ControlServer, AppError> {
        let listener = TcpListener::bind(addr)
            .map_err(|e| format!("cannot listen for control connections on {addr}: {e}"))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| format!("control socket: {e}"))?;
        Ok(ControlServer {
            listener,
            client: None,
            rx: [0; LINE_MAX],
            rx_len: 0,
            discarding: false,
        })
    }

    /// The address listened on.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.listener.local_addr().ok()
    }

    /// Accept a client and return the next complete command, if any (never blocks). Call
    /// [`reply`](ControlServer::reply) once for each command returned; call again for more.
    /// Malformed lines are answered here with `err ...`.
    pub fn poll(&mut self) -> Option<Command> {
        self.accept();
        loop {
            // A complete line already buffered?
            if let Some(end) = self.rx[..self.rx_len].iter().position(|&b| b == b'\n') {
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
                    Ok(cmd) => return Some(cmd),
                    Err(msg) => {
                        self.reply(false, format_args!("{msg}"));
                        continue;
                    }
                }
            }
            if self.rx_len == LINE_MAX {
                // Overlong line: answer once, drop it up to its newline.
                if !self.discarding {
                    self.reply(false, format_args!("line longer than {LINE_MAX} bytes"));
                }
                self.discarding = true;
                self.rx_len = 0;
            }
            let client = self.client.as_mut()?;
            match client.read(&mut self.rx[self.rx_len..]) {
                Ok(0) => {
                    self.drop_client();
                    return None;
                }
                Ok(n) => self.rx_len += n,
                Err(e) if e.kind() == ErrorKind::WouldBlock => return None,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => {
                    self.drop_client();
                    return None;
                }
            }
        }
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
            // read its answers is dropped.
            if c.write_all(bytes).is_err() {
                self.drop_client();
            }
        }
    }

    fn accept(&mut self) {
        loop {
            match self.listener.accept() {
                Ok((mut stream, peer)) => {
                    if self.client.is_some() {
                        let _ = stream.write_all(b"err busy: another client is connected\n");
                        continue;
                    }
                    if stream.set_nonblocking(true).is_err() {
                        continue;
                    }
                    let _ = stream.set_nodelay(true);
                    tracing::info!(%peer, "control client connected");
                    self.client = Some(stream);
                    self.rx_len = 0;
                    self.discarding = false;
                }
                Err(_) => return,
            }
        }
    }

    fn drop_client(&mut self) {
        if self.client.take().is_some() {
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
}
