//! [`Emulator`]: a stand-alone emulated Moog 6DOF2000E-compatible base — a [`SimRig`] behind the
//! UDP protocol of [`protocol`](crate::protocol), length mode.
//!
//! # Behaviour
//!
//! * Every valid 32-byte command frame is answered with one 40-byte response frame to its
//!   sender (latched faults, discrete I/O 0, machine state, measured lengths `v0 + v`).
//! * `ENGAGE` engages from Idle; `PARK` and `DISABLE` park; `RESET` clears a fault;
//!   `NEW_POSITION` sets the setpoint when Engaged (ignored otherwise: the base follows its own
//!   engage/park ramps); `START` and `LENGTH_MODE` are accepted without effect; `DOF_MODE`,
//!   `MDA_MODE` and `INHIBIT` are not emulated (answered, counted as unsupported).
//!   No velocity is transmitted, so the rig runs without feed-forward.
//! * Latched faults like a real base: a `NEW_POSITION` length outside the stroke (by more than
//!   1 µm, the `f32` rounding) latches `CMD_RANGE_ERR` and faults; when Engaging or Engaged and no
//!   valid frame arrives for [`EmulatorConfig::watchdog_timeout`], `WATCHDOG` latches and the
//!   base ramps to park. A fault is reported as `FAULT2` (recoverable with `RESET`).
//! * Ignored without an answer and counted: datagrams of the wrong size, with NaN/infinite
//!   floats, with an unknown command word, or from an address other than
//!   [`EmulatorConfig::allowed_peer`] when that is set. Nothing a datagram contains can panic it.
//! * One host at a time ([`EmulatorConfig::bind_first_host`], the default): the sender (address
//!   and port) of the first valid frame becomes the bound host; datagrams from any other sender
//!   are ignored without an answer, counted (`foreign_host`) and logged at warn level (the first
//!   at once, then at most one line per second with the number ignored since the last). The
//!   binding lasts for the emulator's life unless [`EmulatorConfig::release_host_after`] is set:
//!   then it is released when the bound host has sent no valid frame for that long and the base
//!   is neither engaging nor engaged (parked, parking or faulted; an engaged base whose host
//!   falls silent trips its watchdog and parks first), and the next valid frame binds its sender.
//! * Time: the rig is advanced by the wall-clock time elapsed, at least every
//!   [`EmulatorConfig::poll_interval`].

use std::io::ErrorKind;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nalgebra::Vector6;
use washout_kinematics::Platform;

use crate::protocol::{
    displacements_from_lengths, lengths_from_displacements, CommandFrame, CommandWord,
    MachineState, ProtocolError, ResponseFrame,
};
use crate::{Actuator, Faults, RigError, RigState, Setpoint, SimRig};

/// Tolerance on the stroke check of received lengths, m (covers `f32` rounding).
pub const RANGE_TOLERANCE: f64 = 1e-6;

/// Settings of an [`Emulator`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatorConfig {
    /// Only datagrams from this address are accepted (others are counted as `wrong_peer`).
    /// Default `None`: any sender, subject to `bind_first_host`.
    pub allowed_peer: Option<SocketAddr>,
    /// Serve only the sender of the first valid frame (see the module documentation). Default
    /// `true`.
    pub bind_first_host: bool,
    /// Release the bound host after it has been silent this long while the base is neither
    /// engaging nor engaged. Default `None`: never.
    pub release_host_after: Option<Duration>,
    /// Host stream silent for longer than this while Engaging/Engaged → `WATCHDOG` fault.
    /// Default 500 ms.
    pub watchdog_timeout: Duration,
    /// Longest wait for a datagram before the rig is advanced anyway. Default 1 ms.
    pub poll_interval: Duration,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        EmulatorConfig {
            allowed_peer: None,
            bind_first_host: true,
            release_host_after: None,
            watchdog_timeout: Duration::from_millis(500),
            poll_interval: Duration::from_millis(1),
        }
    }
}

/// Counters of an [`Emulator`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EmulatorCounters {
    /// Valid command frames processed (each answered).
    pub frames_ok: u64,
    /// Responses sent.
    pub responses_sent: u64,
    /// Responses the OS refused to send.
    pub send_errors: u64,
    /// Ignored: datagram not exactly 32 bytes.
    pub wrong_size: u64,
    /// Ignored: a NaN or infinite float.
    pub non_finite: u64,
    /// Ignored: unknown command word.
    pub unknown_command: u64,
    /// Ignored: sender is not the allowed peer.
    pub wrong_peer: u64,
    /// Ignored: sender is not the bound host.
    pub foreign_host: u64,
    /// Hosts bound (the first, and each after a release).
    pub host_bindings: u64,
    /// Valid frames with a command that is not emulated (DOF_MODE, MDA_MODE, INHIBIT).
    pub unsupported_command: u64,
    /// `CMD_RANGE_ERR` faults latched.
    pub range_faults: u64,
    /// `WATCHDOG` faults latched.
    pub watchdog_trips: u64,
}

impl EmulatorCounters {
    /// All ignored datagrams.
    pub fn ignored(&self) -> u64 {
        self.wrong_size
            + self.non_finite
            + self.unknown_command
            + self.wrong_peer
            + self.foreign_host
    }
}

/// A snapshot of the emulated base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmulatorStatus {
    /// Counters.
    pub counters: EmulatorCounters,
    /// Lifecycle state of the rig.
    pub state: RigState,
    /// Latched faults.
    pub faults: Faults,
    /// Cylinder displacements `v`, m.
    pub displacement: Vector6<f64>,
    /// Cylinder speeds, m/s.
    pub velocity: Vector6<f64>,
    /// Simulated time, s.
    pub time: f64,
    /// The sender of the latest valid frame.
    pub host: Option<SocketAddr>,
    /// The bound host, if any (see the module documentation).
    pub bound_host: Option<SocketAddr>,
}

/// A shareable view of a running [`Emulator`] (cheap to clone, for tests and monitors).
#[derive(Debug, Clone)]
pub struct EmulatorHandle(Arc<Mutex<EmulatorStatus>>);

impl EmulatorHandle {
    /// The latest status (updated at least every `poll_interval` while running).
    pub fn snapshot(&self) -> EmulatorStatus {
        *self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// An emulated base listening on a UDP socket (see the module documentation).
#[derive(Debug)]
pub struct Emulator {
    socket: UdpSocket,
    local: SocketAddr,
    rig: SimRig,
    config: EmulatorConfig,
    counters: EmulatorCounters,
    host: Option<SocketAddr>,
    bound: Option<SocketAddr>,
    last_frame: Option<Instant>,
    /// The last warning about an ignored sender, and the datagrams ignored since.
    ignored_warned: Option<Instant>,
    ignored_since_warning: u64,
    status: Arc<Mutex<EmulatorStatus>>,
}

/// Shortest interval between two warnings about ignored senders.
const IGNORED_WARNING_INTERVAL: Duration = Duration::from_secs(1);

impl Emulator {
    /// Bind `addr` and emulate `platform` with the parameters of its `[hydraulics]` table.
    pub fn bind(
        addr: impl ToSocketAddrs,
        platform: &Platform,
        config: EmulatorConfig,
    ) -> Result<Emulator, RigError> {
        Emulator::with_rig(addr, SimRig::new(platform)?, config)
    }

    /// Bind `addr` and put `rig` behind it.
    pub fn with_rig(
        addr: impl ToSocketAddrs,
        rig: SimRig,
        config: EmulatorConfig,
    ) -> Result<Emulator, RigError> {
        if config.watchdog_timeout.is_zero() {
            return Err(RigError::config(
                "emulator.watchdog_timeout",
                "0 s",
                "must be positive",
            ));
        }
        if config.poll_interval.is_zero() || config.poll_interval > Duration::from_millis(100) {
            return Err(RigError::config(
                "emulator.poll_interval",
                format!("{:?}", config.poll_interval),
                "must lie in (0, 100] ms",
            ));
        }
        if config.release_host_after.is_some_and(|d| d.is_zero()) {
            return Err(RigError::config(
                "emulator.release_host_after",
                "0 s",
                "must be positive",
            ));
        }
        let socket =
            UdpSocket::bind(addr).map_err(|e| RigError::io("bind the emulator socket", &e))?;
        socket
            .set_read_timeout(Some(config.poll_interval))
            .map_err(|e| RigError::io("set the emulator read timeout", &e))?;
        let local = socket
            .local_addr()
            .map_err(|e| RigError::io("emulator local address", &e))?;
        let status = EmulatorStatus {
            counters: EmulatorCounters::default(),
            state: rig.state(),
            faults: rig.faults(),
            displacement: rig.displacement(),
            velocity: rig.velocity(),
            time: rig.time(),
            host: None,
            bound_host: None,
        };
        Ok(Emulator {
            socket,
            local,
            rig,
            config,
            counters: EmulatorCounters::default(),
            host: None,
            bound: None,
            last_frame: None,
            ignored_warned: None,
            ignored_since_warning: 0,
            status: Arc::new(Mutex::new(status)),
        })
    }

    /// The address it listens on (with the real port when bound to port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// A handle to watch the emulator from another thread.
    pub fn handle(&self) -> EmulatorHandle {
        EmulatorHandle(Arc::clone(&self.status))
    }

    /// Accept datagrams only from `peer` (or from anyone with `None`); takes effect at once.
    pub fn set_allowed_peer(&mut self, peer: Option<SocketAddr>) {
        self.config.allowed_peer = peer;
    }

    /// The counters so far.
    pub fn counters(&self) -> EmulatorCounters {
        self.counters
    }

    /// The simulated rig.
    pub fn rig(&self) -> &SimRig {
        &self.rig
    }

    /// Serve for `duration` (blocking), then return the counters.
    pub fn run_for(&mut self, duration: Duration) -> Result<EmulatorCounters, RigError> {
        let never = AtomicBool::new(false);
        self.run(Some(Instant::now() + duration), &never)
    }

    /// Serve until `stop` becomes true (blocking; checked at least every `poll_interval`), then
    /// return the counters.
    pub fn run_until(&mut self, stop: &AtomicBool) -> Result<EmulatorCounters, RigError> {
        self.run(None, stop)
    }

    fn run(
        &mut self,
        deadline: Option<Instant>,
        stop: &AtomicBool,
    ) -> Result<EmulatorCounters, RigError> {
        let mut buf = [0u8; 2048];
        let mut last = Instant::now();
        loop {
            let now = Instant::now();
            if stop.load(Ordering::Relaxed) || deadline.is_some_and(|d| now >= d) {
                break;
            }
            let received = match self.socket.recv_from(&mut buf) {
                Ok((n, from)) => Some((n, from)),
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                    ) =>
                {
                    None
                }
                // ICMP "port unreachable" for an earlier response: the host went away.
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::ConnectionRefused | ErrorKind::ConnectionReset
                    ) =>
                {
                    None
                }
                Err(e) => return Err(RigError::io("emulator receive", &e)),
            };
            let now = Instant::now();
            self.advance(now.saturating_duration_since(last).as_secs_f64())?;
            last = now;
            if let Some((n, from)) = received {
                self.handle_datagram(&buf[..n], from, now);
            }
            self.check_watchdog(now);
            self.publish();
        }
        self.publish();
        Ok(self.counters)
    }

    fn advance(&mut self, dt: f64) -> Result<(), RigError> {
        self.rig
            .poll(dt.min(crate::sim_rig::MAX_POLL_DT))
            .map(|_| ())
    }

    fn check_watchdog(&mut self, now: Instant) {
        if matches!(self.rig.state(), RigState::Engaging | RigState::Engaged) {
            let silent = self
                .last_frame
                .map_or(Duration::MAX, |t| now.saturating_duration_since(t));
            if silent > self.config.watchdog_timeout {
                self.rig.trip(Faults::WATCHDOG);
                self.counters.watchdog_trips += 1;
                tracing::warn!(timeout = ?self.config.watchdog_timeout, "emulator: host stream stopped, WATCHDOG fault latched");
            }
        }
    }

    /// A warning about an ignored sender: the first at once, then at most one per
    /// [`IGNORED_WARNING_INTERVAL`] with the number ignored since the last.
    fn warn_ignored(&mut self, from: SocketAddr, now: Instant, why: &'static str) {
        self.ignored_since_warning += 1;
        let due = self
            .ignored_warned
            .is_none_or(|t| now.saturating_duration_since(t) >= IGNORED_WARNING_INTERVAL);
        if due {
            tracing::warn!(
                %from,
                bound = ?self.bound.or(self.config.allowed_peer),
                ignored = self.ignored_since_warning,
                foreign_host_total = self.counters.foreign_host,
                wrong_peer_total = self.counters.wrong_peer,
                "emulator: ignored datagrams from a sender it does not serve ({why})"
            );
            self.ignored_warned = Some(now);
            self.ignored_since_warning = 0;
        }
    }

    /// Release the bound host when [`EmulatorConfig::release_host_after`] allows it.
    fn release_host_if_due(&mut self, now: Instant) {
        let (Some(bound), Some(after)) = (self.bound, self.config.release_host_after) else {
            return;
        };
        let silent = self
            .last_frame
            .map_or(Duration::MAX, |t| now.saturating_duration_since(t));
        if silent >= after && !matches!(self.rig.state(), RigState::Engaging | RigState::Engaged) {
            tracing::warn!(host = %bound, ?silent, state = %self.rig.state(), "emulator: bound host released (silent, base not engaged)");
            self.bound = None;
        }
    }

    fn handle_datagram(&mut self, bytes: &[u8], from: SocketAddr, now: Instant) {
        if self.config.allowed_peer.is_some_and(|p| p != from) {
            self.counters.wrong_peer += 1;
            self.warn_ignored(from, now, "not the allowed peer");
            return;
        }
        if self.config.bind_first_host && self.config.allowed_peer.is_none() {
            self.release_host_if_due(now);
            if self.bound.is_some_and(|b| b != from) {
                self.counters.foreign_host += 1;
                self.warn_ignored(from, now, "another host is bound");
                return;
            }
        }
        let frame = match CommandFrame::decode(bytes) {
            Ok(f) => f,
            Err(ProtocolError::WrongLength { .. }) => {
                self.counters.wrong_size += 1;
                return;
            }
            Err(ProtocolError::NonFinite { .. }) => {
                self.counters.non_finite += 1;
                return;
            }
            Err(_) => {
                self.counters.unknown_command += 1;
                return;
            }
        };
        if self.config.bind_first_host && self.config.allowed_peer.is_none() && self.bound.is_none()
        {
            self.bound = Some(from);
            self.counters.host_bindings += 1;
            tracing::info!(host = %from, "emulator: bound to host (frames from any other are ignored)");
        }
        self.counters.frames_ok += 1;
        self.last_frame = Some(now);
        self.host = Some(from);
        // Lifecycle requests that do not apply in the current state are ignored, as a base does.
        match frame.command {
            CommandWord::Engage => {
                let _ = self.rig.engage();
            }
            CommandWord::Park | CommandWord::Disable => {
                let _ = self.rig.park();
            }
            CommandWord::Reset => {
                if self.rig.state() == RigState::Fault {
                    let _ = self.rig.reset();
                }
            }
            CommandWord::NewPosition => {
                if self.rig.state() == RigState::Engaged {
                    self.new_position(&frame.values);
                }
            }
            CommandWord::Start | CommandWord::LengthMode => {}
            CommandWord::DofMode | CommandWord::MdaMode | CommandWord::Inhibit => {
                self.counters.unsupported_command += 1;
            }
        }
        let response = ResponseFrame {
            faults: self.rig.faults(),
            discrete_io: 0,
            state: MachineState::from_rig_state(self.rig.state()),
            values: lengths_from_displacements(self.rig.platform(), &self.rig.displacement()),
        };
        // Publish first, so that a host that has the response also sees its effect in the status.
        self.publish();
        match self.socket.send_to(&response.encode(), from) {
            Ok(_) => self.counters.responses_sent += 1,
            Err(_) => self.counters.send_errors += 1,
        }
    }

    fn new_position(&mut self, lengths: &[f32; 6]) {
        let p = self.rig.platform();
        let (lo, hi) = (p.stroke_min, p.stroke_max);
        let mut v = displacements_from_lengths(p, lengths);
        // Values within the f32 rounding of a stroke end are taken as the end itself.
        for x in v.iter_mut() {
            if *x < lo && *x >= lo - RANGE_TOLERANCE {
                *x = lo;
            } else if *x > hi && *x <= hi + RANGE_TOLERANCE {
                *x = hi;
            }
        }
        if let Err(RigError::CommandRange { .. }) = self.rig.send(&Setpoint::hold(v)) {
            self.counters.range_faults += 1;
            tracing::warn!("emulator: command out of range, CMD_RANGE_ERR fault latched");
        }
    }

    fn publish(&self) {
        let mut s = self.status.lock().unwrap_or_else(|e| e.into_inner());
        *s = EmulatorStatus {
            counters: self.counters,
            state: self.rig.state(),
            faults: self.rig.faults(),
            displacement: self.rig.displacement(),
            velocity: self.rig.velocity(),
            time: self.rig.time(),
            host: self.host,
            bound_host: self.bound,
        };
    }
}
