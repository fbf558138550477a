//! [`MoogLink`]: the [`Actuator`] backend that drives a Moog 6DOF2000E-compatible base (or the
//! [`Emulator`](crate::Emulator)) over UDP in length mode.
//!
//! # Handshake (host side)
//!
//! Every [`send`](Actuator::send) transmits exactly one 32-byte command frame; the word depends
//! on what was requested and on the machine state in the latest response:
//!
//! | request | base state | frame sent |
//! |---|---|---|
//! | any | no answer yet, or found in use (below) | `LENGTH_MODE` + neutral lengths (a probe that moves nothing) |
//! | `engage()` | not yet Standby/Engaged | `ENGAGE` + neutral lengths |
//! | `engage()` | Standby (engaging) | `NEW_POSITION` + neutral lengths (hold neutral until ENGAGED) |
//! | `park()` | not yet Parking/Idle | `PARK` + neutral lengths |
//! | `reset()` | still Fault | `RESET` + neutral lengths |
//! | none / done | Engaged | `NEW_POSITION` + the setpoint's lengths `v0 + v` |
//! | none / done | otherwise | `NEW_POSITION` + neutral lengths (keep-alive; a base ignores positions when not engaged) |
//!
//! A request is done once the base reports the state it leads to. The setpoint's velocity
//! feed-forward is not transmitted (length mode has no field for it).
//!
//! # One host per base
//!
//! Until the base has answered, the link sends only `LENGTH_MODE` probes (the mode it uses;
//! they move nothing), whatever was requested: a base is engaged only once its first answer has
//! shown it free. When that first answer reports the base Standby (engaging), Engaged or
//! Parking, another host is using it: [`poll`](Actuator::poll) returns
//! [`RigError::InvalidTransition`] with the request [`TAKE_OVER`] and the state reported, and
//! from then on the link sends nothing at all ([`send`](Actuator::send) returns the same error).
//! A base that answers Idle (parked), PowerUp/Disabled/Inhibited or a fault is free to engage.
//!
//! # Watchdog
//!
//! [`poll`](Actuator::poll) drains the socket without blocking. If no valid response arrived for
//! longer than [`LinkConfig::feedback_timeout`] after the latest valid one, `poll` returns
//! [`RigError::FeedbackLost`] and the state becomes [`RigState::Offline`] until a response
//! arrives again. Before the first response there is no watchdog (there was never feedback to
//! lose, and only probes were sent): `poll` reports [`RigState::Offline`] and the caller decides
//! how long to wait ([`LinkCounters::responses_ok`] stays 0; `washout drive` waits up to its
//! `--engage-timeout-s` and then reports that no base answered). Datagrams from any address other than
//! the base, of the wrong size or with bad content are ignored and counted ([`LinkCounters`]).
//!
//! # Pinning the peer
//!
//! [`LinkConfig::local_addr`] binds the link to a fixed local address and port (`washout drive
//! --rig moog://HOST:PORT?local=ADDR:PORT`), so the base can accept frames from that address
//! only (the emulator's `--allowed-peer`); responses from any address but the base's are
//! counted as `wrong_peer` (foreign) and ignored.

use std::io::ErrorKind;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

use nalgebra::Vector6;
use washout_kinematics::{FkOptions, Platform, Pose};

use crate::protocol::{
    displacements_from_lengths, lengths_from_displacements, CommandFrame, CommandWord,
    MachineState, ProtocolError, ResponseFrame,
};
use crate::{Actuator, Faults, Feedback, RigError, RigState, Setpoint};

/// The `request` of the [`RigError::InvalidTransition`] a link returns when the base's first
/// answer shows it in use by another host (see the module documentation).
pub const TAKE_OVER: &str = "take over a base that another host is using";

/// Settings of a [`MoogLink`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkConfig {
    /// No valid response for longer than this → [`RigError::FeedbackLost`]. Default 200 ms.
    pub feedback_timeout: Duration,
    /// Local address to bind; default `None`: the unspecified address of the base's family,
    /// ephemeral port.
    pub local_addr: Option<SocketAddr>,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            feedback_timeout: Duration::from_millis(200),
            local_addr: None,
        }
    }
}

/// Traffic counters of a [`MoogLink`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkCounters {
    /// Command frames sent.
    pub frames_sent: u64,
    /// Sends the operating system refused.
    pub send_errors: u64,
    /// Valid responses received (all of them, also those superseded within one poll).
    pub responses_ok: u64,
    /// Ignored: datagram not exactly 40 bytes.
    pub wrong_size: u64,
    /// Ignored: datagram from an address other than the base.
    pub wrong_peer: u64,
    /// Ignored: right size but unknown machine state or non-finite lengths.
    pub bad_content: u64,
    /// Receive errors reported by the OS for earlier sends (ICMP port unreachable).
    pub unreachable: u64,
    /// Polls that returned [`RigError::FeedbackLost`].
    pub feedback_lost: u64,
}

impl LinkCounters {
    /// Frames without a response so far, beyond the one that may still be on its way: a base
    /// answers every valid frame, so this counts frames or responses lost (or refused by the
    /// base as malformed). Responses arriving a tick late are not counted.
    pub fn lost(&self) -> u64 {
        self.frames_sent
            .saturating_sub(self.responses_ok)
            .saturating_sub(1)
    }

    /// Datagrams ignored as malformed (wrong size or content).
    pub fn malformed(&self) -> u64 {
        self.wrong_size + self.bad_content
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Request {
    None,
    Engage,
    Park,
    Reset,
}

/// UDP client backend for a Moog 6DOF2000E-compatible base (see the module documentation).
#[derive(Debug)]
pub struct MoogLink {
    socket: UdpSocket,
    peer: SocketAddr,
    platform: Platform,
    config: LinkConfig,
    request: Request,
    state: RigState,
    machine_state: Option<MachineState>,
    faults: Faults,
    displacement: Vector6<f64>,
    pose: Option<Pose>,
    guess: Pose,
    last_rx: Option<Instant>,
    /// The state of a base found in use by another host at its first answer.
    in_use: Option<RigState>,
    counters: LinkCounters,
    fk: FkOptions,
    neutral: [f32; 6],
}

impl MoogLink {
    /// Open a non-blocking UDP socket towards the base at `addr` (first resolved address).
    /// Nothing is sent until the first [`send`](Actuator::send).
    pub fn connect(
        addr: impl ToSocketAddrs,
        platform: &Platform,
        config: LinkConfig,
    ) -> Result<MoogLink, RigError> {
        let peer = addr
            .to_socket_addrs()
            .map_err(|e| RigError::io("resolve the motion base address", &e))?
            .next()
            .ok_or_else(|| {
                RigError::config("link.address", "(none)", "resolves to no socket address")
            })?;
        if config.feedback_timeout.is_zero() || config.feedback_timeout > Duration::from_secs(60) {
            return Err(RigError::config(
                "link.feedback_timeout",
                format!("{:?}", config.feedback_timeout),
                "must lie in (0, 60] s",
            ));
        }
        let local = config.local_addr.unwrap_or(if peer.is_ipv4() {
            SocketAddr::from(([0, 0, 0, 0], 0))
        } else {
            SocketAddr::from(([0u16; 8], 0))
        });
        let socket =
            UdpSocket::bind(local).map_err(|e| RigError::io(format!("bind {local}"), &e))?;
        socket
            .set_nonblocking(true)
            .map_err(|e| RigError::io("set the link socket non-blocking", &e))?;
        Ok(MoogLink {
            socket,
            peer,
            neutral: lengths_from_displacements(platform, &Vector6::zeros()),
            platform: platform.clone(),
            config,
            request: Request::None,
            state: RigState::Offline,
            machine_state: None,
            faults: Faults::NONE,
            displacement: Vector6::zeros(),
            pose: None,
            guess: Pose::NEUTRAL,
            last_rx: None,
            in_use: None,
            counters: LinkCounters::default(),
            fk: FkOptions {
                max_iterations: 30,
                tolerance: 1e-9,
            },
        })
    }

    /// The base's address.
    pub fn peer(&self) -> SocketAddr {
        self.peer
    }

    /// The local socket address (useful to configure an emulator's `allowed_peer`).
    pub fn local_addr(&self) -> Result<SocketAddr, RigError> {
        self.socket
            .local_addr()
            .map_err(|e| RigError::io("link local address", &e))
    }

    /// Traffic counters.
    pub fn counters(&self) -> LinkCounters {
        self.counters
    }

    /// The machine state of the latest valid response.
    pub fn machine_state(&self) -> Option<MachineState> {
        self.machine_state
    }

    /// The settings.
    pub fn config(&self) -> &LinkConfig {
        &self.config
    }

    fn frame_for(&mut self, setpoint: &Setpoint) -> CommandFrame {
        if self.machine_state.is_none() {
            // Nothing that moves the base before it has answered (and shown itself free).
            return CommandFrame {
                command: CommandWord::LengthMode,
                values: self.neutral,
            };
        }
        let s = self.state;
        // Drop requests that are complete (or can no longer complete).
        self.request = match self.request {
            Request::Engage if matches!(s, RigState::Engaged | RigState::Fault) => Request::None,
            Request::Park
                if matches!(s, RigState::Parking | RigState::Parked | RigState::Fault) =>
            {
                Request::None
            }
            Request::Reset if s != RigState::Fault && s != RigState::Offline => Request::None,
            r => r,
        };
        let neutral = self.neutral;
        let (command, values) = match self.request {
            Request::Engage if s == RigState::Engaging => (CommandWord::NewPosition, neutral),
            Request::Engage => (CommandWord::Engage, neutral),
            Request::Park => (CommandWord::Park, neutral),
            Request::Reset => (CommandWord::Reset, neutral),
            Request::None if s == RigState::Engaged => (
                CommandWord::NewPosition,
                lengths_from_displacements(&self.platform, &setpoint.displacement),
            ),
            Request::None => (CommandWord::NewPosition, neutral),
        };
        CommandFrame { command, values }
    }

    fn accept(&mut self, r: &ResponseFrame) {
        self.machine_state = Some(r.state);
        self.state = r.state.rig_state();
        self.faults = r.faults;
        self.displacement = displacements_from_lengths(&self.platform, &r.values);
        match self
            .platform
            .forward_kinematics(&self.displacement, &self.guess, &self.fk)
        {
            Ok(sol) => {
                self.pose = Some(sol.pose);
                self.guess = sol.pose;
            }
            Err(_) => self.pose = None,
        }
    }
}

impl Actuator for MoogLink {
    fn name(&self) -> &'static str {
        "moog"
    }

    fn engage(&mut self) -> Result<(), RigError> {
        match self.state {
            RigState::Fault | RigState::Parking => Err(RigError::InvalidTransition {
                request: "engage",
                state: self.state,
            }),
            RigState::Engaged => Ok(()),
            _ => {
                self.request = Request::Engage;
                Ok(())
            }
        }
    }

    fn park(&mut self) -> Result<(), RigError> {
        if !matches!(self.state, RigState::Parked | RigState::Parking) {
            self.request = Request::Park;
        }
        Ok(())
    }

    fn reset(&mut self) -> Result<(), RigError> {
        if self.state != RigState::Fault {
            return Err(RigError::InvalidTransition {
                request: "reset",
                state: self.state,
            });
        }
        self.request = Request::Reset;
        Ok(())
    }

    fn send(&mut self, setpoint: &Setpoint) -> Result<(), RigError> {
        setpoint.check_finite()?;
        setpoint.check_range(self.platform.stroke_min, self.platform.stroke_max)?;
        if let Some(state) = self.in_use {
            return Err(RigError::InvalidTransition {
                request: TAKE_OVER,
                state,
            });
        }
        let bytes = self.frame_for(setpoint).encode();
        match self.socket.send_to(&bytes, self.peer) {
            Ok(_) => self.counters.frames_sent += 1,
            // A full buffer or an unreachable peer: the watchdog reports a lasting failure.
            Err(_) => self.counters.send_errors += 1,
        }
        Ok(())
    }

    fn poll(&mut self, _dt: f64) -> Result<Feedback, RigError> {
        let mut buf = [0u8; 2048];
        let mut latest: Option<ResponseFrame> = None;
        // Bounded: at most this many datagrams are drained per poll.
        for _ in 0..4096 {
            match self.socket.recv_from(&mut buf) {
                Ok((n, from)) => {
                    if from != self.peer {
                        self.counters.wrong_peer += 1;
                        continue;
                    }
                    match ResponseFrame::decode(&buf[..n]) {
                        Ok(r) => {
                            // Every valid response counts (the loss figure compares them with
                            // the frames sent); only the newest is used.
                            self.counters.responses_ok += 1;
                            latest = Some(r);
                        }
                        Err(ProtocolError::WrongLength { .. }) => self.counters.wrong_size += 1,
                        Err(_) => self.counters.bad_content += 1,
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::ConnectionRefused | ErrorKind::ConnectionReset
                    ) =>
                {
                    self.counters.unreachable += 1;
                }
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(RigError::io("receive from the motion base", &e)),
            }
        }
        let now = Instant::now();
        let fresh = latest.is_some();
        if let Some(r) = latest {
            let first = self.machine_state.is_none();
            self.accept(&r);
            self.last_rx = Some(now);
            if first
                && matches!(
                    self.state,
                    RigState::Engaging | RigState::Engaged | RigState::Parking
                )
            {
                tracing::error!(peer = %self.peer, state = %self.state, "moog link: the base is already in use by another host; sending it nothing");
                self.in_use = Some(self.state);
            }
        }
        if let Some(state) = self.in_use {
            return Err(RigError::InvalidTransition {
                request: TAKE_OVER,
                state,
            });
        }
        if let Some(since) = self.last_rx {
            let elapsed = now.saturating_duration_since(since);
            if elapsed > self.config.feedback_timeout {
                self.counters.feedback_lost += 1;
                if self.state != RigState::Offline {
                    tracing::warn!(?elapsed, timeout = ?self.config.feedback_timeout, "moog link: feedback lost");
                }
                self.state = RigState::Offline;
                return Err(RigError::FeedbackLost {
                    elapsed,
                    timeout: self.config.feedback_timeout,
                });
            }
        }
        Ok(Feedback {
            state: self.state,
            displacement: self.displacement,
            pose: self.pose,
            faults: self.faults,
            fresh,
        })
    }

    fn state(&self) -> RigState {
        self.state
    }

    fn link_counters(&self) -> Option<LinkCounters> {
        Some(self.counters)
    }
}
