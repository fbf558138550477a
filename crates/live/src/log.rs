//! The log path to stderr: whole log lines are copied into a fixed buffer under a short lock
//! and written out by a writer thread of their own, so a log call never waits for stderr.
//! When stderr refuses a write (a closed pipe, a full disk) the lines are counted in
//! [`crate::summary::LOG_WRITE_ERRORS`] and logging goes on; the process never
//! panics for it. When the buffer is full (stderr slower than the log), a real-time process
//! drops the line (counted the same way) and any other waits for room. Nothing is allocated
//! per line.
use std::io::Write;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard, OnceLock};
use std::time::{Duration, Instant};

/// Bytes of log held for the writer thread.
pub const CAPACITY: usize = 1 << 18;
/// The longest wait at exit for the buffered lines to reach stderr.
pub const EXIT_FLUSH: Duration = Duration::from_secs(2);
/// The longest wait for room of a process that is not real-time.
const ROOM_WAIT: Duration = Duration::from_secs(2);

struct Shared {
    /// Lines not yet taken by the writer thread (capacity [`CAPACITY`], never grown).
    buf: Vec<u8>,
    /// The writer thread is writing a batch.
    busy: bool,
}

/// A log buffer and the counter of its lost lines.
pub struct Log {
    shared: Mutex<Shared>,
    /// Signals new lines (to the writer) and a finished batch (to waiters for room or flush).
    changed: Condvar,
    realtime: bool,
    /// A writer thread runs; without one, lines go to stderr directly.
    threaded: AtomicBool,
    lost: &'static AtomicU64,
}

static LOG: OnceLock<Log> = OnceLock::new();

/// Install the process's log: `tracing` events to stderr, filtered by `RUST_LOG` (default
/// `info`), through [`Writer`] ([`start`]): never panics and never blocks the caller on a broken
/// stderr; with `realtime`, not on a slow one either.
pub fn install(realtime: bool) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    start(realtime);
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(|| Writer)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .log_internal_errors(false)
        .init();
}

/// Set up the process's log and start its writer thread on stderr.
pub fn start(realtime: bool) {
    let log = Log::new(realtime, &crate::summary::LOG_WRITE_ERRORS);
    if LOG.set(log).is_ok() {
        if let Some(log) = LOG.get() {
            log.spawn_writer(std::io::stderr);
        }
    }
}

/// Wait (at most `limit`) until the process's log lines handed over so far are written or
/// refused.
pub fn flush(limit: Duration) {
    if let Some(log) = LOG.get() {
        log.flush(limit);
    }
}

fn lines(bytes: &[u8]) -> u64 {
    bytes.iter().filter(|&&b| b == b'\n').count().max(1) as u64
}

impl Log {
    /// A log buffer of [`CAPACITY`] bytes; refused and dropped lines are counted in `lost`.
    pub fn new(realtime: bool, lost: &'static AtomicU64) -> Log {
        Log {
            shared: Mutex::new(Shared {
                buf: Vec::with_capacity(CAPACITY),
                busy: false,
            }),
            changed: Condvar::new(),
            realtime,
            threaded: AtomicBool::new(false),
            lost,
        }
    }

    /// Start the writer thread on the output `open` gives (in the thread).
    pub fn spawn_writer<W: Write>(&'static self, open: impl FnOnce() -> W + Send + 'static) {
        let spawned = std::thread::Builder::new()
            .name("log-writer".into())
            .spawn(move || self.writer_thread(open()));
        self.threaded.store(spawned.is_ok(), Ordering::Release);
    }

    fn lock(&self) -> MutexGuard<'_, Shared> {
        self.shared.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn note_lost(&self, bytes: &[u8]) {
        self.lost.fetch_add(lines(bytes), Ordering::Relaxed);
    }

    /// Write `bytes` to stderr now, counting a failure.
    fn direct(&self, bytes: &[u8]) {
        if std::io::stderr().lock().write_all(bytes).is_err() {
            self.note_lost(bytes);
        }
    }

    fn writer_thread(&self, mut out: impl Write) {
        let mut batch: Vec<u8> = Vec::with_capacity(CAPACITY);
        loop {
            {
                let mut s = self.lock();
                s.busy = false;
                self.changed.notify_all();
                while s.buf.is_empty() {
                    s = self.changed.wait(s).unwrap_or_else(|e| e.into_inner());
                }
                std::mem::swap(&mut s.buf, &mut batch);
                s.busy = true;
            }
            if out.write_all(&batch).and_then(|()| out.flush()).is_err() {
                self.note_lost(&batch);
            }
            batch.clear();
        }
    }

    /// Hand `bytes` (whole lines) to the writer thread.
    pub fn push(&self, bytes: &[u8]) {
        if bytes.len() > CAPACITY || !self.threaded.load(Ordering::Acquire) {
            return self.direct(bytes);
        }
        let mut s = self.lock();
        let deadline = Instant::now() + ROOM_WAIT;
        while s.buf.len() + bytes.len() > CAPACITY {
            if self.realtime || Instant::now() >= deadline {
                drop(s);
                self.note_lost(bytes);
                return;
            }
            s = self
                .changed
                .wait_timeout(s, Duration::from_millis(50))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        s.buf.extend_from_slice(bytes);
        self.changed.notify_all();
    }

    /// Wait (at most `limit`) until every line handed over so far is written or refused.
    pub fn flush(&self, limit: Duration) {
        let deadline = Instant::now() + limit;
        let mut s = self.lock();
        while !s.buf.is_empty() || s.busy {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return;
            }
            s = self
                .changed
                .wait_timeout(s, left)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }
}

/// The process log's [`Write`]: each `write` call is one or more whole lines (tracing
/// formats an event into one buffer and writes it at once). Never fails.
pub struct Writer;

impl Write for Writer {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match LOG.get() {
            Some(log) => log.push(buf),
            None => {
                if std::io::stderr().lock().write_all(buf).is_err() {
                    crate::summary::LOG_WRITE_ERRORS.fetch_add(lines(buf), Ordering::Relaxed);
                }
            }
        }
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::mpsc;

    fn leak<T>(t: T) -> &'static T {
        Box::leak(Box::new(t))
    }

    /// An output that fails every write, like a closed pipe.
    struct Broken;
    impl Write for Broken {
        fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
            Err(std::io::ErrorKind::BrokenPipe.into())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    /// An output that blocks until released, like a full pipe nobody reads; then collects.
    struct Stuck {
        release: mpsc::Receiver<()>,
        got: std::sync::Arc<Mutex<Vec<u8>>>,
    }
    impl Write for Stuck {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            let _ = self.release.recv_timeout(Duration::from_secs(10));
            self.got.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn lines_refused_by_the_output_are_counted_and_logging_goes_on() {
        let lost = leak(AtomicU64::new(0));
        let log = leak(Log::new(true, lost));
        log.spawn_writer(|| Broken);
        for k in 0..100 {
            log.push(format!("line {k}\n").as_bytes());
            if k % 10 == 0 {
                log.flush(Duration::from_secs(2));
            }
        }
        log.flush(Duration::from_secs(2));
        assert_eq!(lost.load(Ordering::Relaxed), 100);
    }

    #[test]
    fn a_realtime_log_never_waits_for_a_stuck_output() {
        let lost = leak(AtomicU64::new(0));
        let log = leak(Log::new(true, lost));
        let (tx, rx) = mpsc::channel();
        let got = std::sync::Arc::new(Mutex::new(Vec::new()));
        let sink = Stuck {
            release: rx,
            got: got.clone(),
        };
        log.spawn_writer(move || sink);
        // 1000 lines of 1 KiB: four times the buffer, the output stuck all along.
        let mut line = [b'x'; 1024];
        line[1023] = b'\n';
        let start = Instant::now();
        let mut slowest = Duration::ZERO;
        for _ in 0..1000 {
            let t = Instant::now();
            log.push(&line);
            slowest = slowest.max(t.elapsed());
        }
        let took = start.elapsed();
        assert!(took < Duration::from_millis(500), "{took:?}");
        assert!(slowest < Duration::from_millis(50), "{slowest:?}");
        // Kept: the batch the writer holds and a full buffer; the rest dropped and counted.
        let dropped = lost.load(Ordering::Relaxed) as usize;
        assert!(
            (1000 - dropped) * 1024 >= CAPACITY,
            "{dropped} lines dropped"
        );
        assert!(
            (1000 - dropped) * 1024 <= 2 * CAPACITY,
            "{dropped} lines dropped"
        );
        // Released: what was kept arrives, in whole lines.
        for _ in 0..10 {
            let _ = tx.send(());
        }
        log.flush(Duration::from_secs(5));
        let got = got.lock().unwrap();
        assert_eq!(got.len(), (1000 - dropped) * 1024);
        assert!(got.chunks(1024).all(|c| c == line));
    }

    #[test]
    fn a_batch_log_waits_for_room_and_loses_nothing() {
        let lost = leak(AtomicU64::new(0));
        let log = leak(Log::new(false, lost));
        let got = std::sync::Arc::new(Mutex::new(Vec::new()));
        let g = got.clone();
        // A slow output: 2 ms per write.
        struct Slow(std::sync::Arc<Mutex<Vec<u8>>>);
        impl Write for Slow {
            fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
                std::thread::sleep(Duration::from_millis(2));
                self.0.lock().unwrap().extend_from_slice(b);
                Ok(b.len())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        log.spawn_writer(move || Slow(g));
        let mut line = [b'y'; 4096];
        line[4095] = b'\n';
        for _ in 0..200 {
            log.push(&line);
        }
        log.flush(Duration::from_secs(5));
        assert_eq!(lost.load(Ordering::Relaxed), 0);
        assert_eq!(got.lock().unwrap().len(), 200 * 4096);
    }
}
