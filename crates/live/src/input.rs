//! Vehicle-motion input of `washout drive`: a scenario replayed in real time ([`Replay`]), or a
//! live UDP stream from a vehicle simulator ([`UdpInput`]) in one of the [`crate::formats`],
//! with the host's preview beside it.
//!
//! The rules a UDP stream is held to are specified in docs/protocols.md ("UDP vehicle input",
//! "Simulator inputs"): every datagram of another size, magic or key, with a non-finite or
//! implausible value, from a source other than the bound sender, out of order or too far ahead
//! is rejected and counted ([`InputCounters`]); the newest valid packet of a tick is used; the
//! input is bound to one sender until its stream goes stale; and a stale input (nothing
//! accepted for the timeout, also before the first packet) gives the vehicle at rest
//! ([`VehicleMotion::at_rest`]), so the algorithm's own washout brings the platform smoothly
//! back to neutral.
use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use nalgebra::Vector3;
use washout_cueing::VehicleMotion;
use washout_scenario::{VehicleTrace, MAX_ACCEL, MAX_OMEGA};

use crate::error::LiveError;
use crate::formats::beamng::decode_beamng;
use crate::formats::key::InputKey;
use crate::formats::outsim::decode_outsim;
use crate::formats::packet::{AxisMap, PacketError, RawMotion};
use crate::formats::preview_wire::{decode_preview, is_preview, MAX_PREVIEW_LEN};
use crate::formats::url::InputFormat;
use crate::formats::wvm::{MotionPacket, MAX_SEQ_JUMP};
use crate::preview::{
    PreviewChannel, PreviewCounters, PreviewFrame, PreviewState, PreviewTick, MAX_SAMPLES,
};

/// Counters of the vehicle input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InputCounters {
    /// Packets accepted.
    pub accepted: u64,
    /// Rejected: wrong size.
    pub wrong_size: u64,
    /// Rejected: wrong magic.
    pub bad_magic: u64,
    /// Rejected: NaN or infinite field.
    pub non_finite: u64,
    /// Rejected: value beyond the plausibility range.
    pub out_of_range: u64,
    /// Rejected: sequence number not newer than the last accepted one.
    pub out_of_order: u64,
    /// Rejected: sequence number more than [`MAX_SEQ_JUMP`] ahead of the last accepted one.
    pub seq_jump: u64,
    /// Rejected: from a source other than the bound sender.
    pub foreign: u64,
    /// Rejected: unauthenticated (`WVM1` with a key configured, `WVM2` without).
    pub unauthenticated: u64,
    /// Rejected: `WVM2` with a wrong tag.
    pub bad_tag: u64,
    /// Sequence numbers skipped between consecutive accepted packets (lost or dropped).
    pub seq_gaps: u64,
    /// Times the input was bound to a sender (the first, and each resynchronisation).
    pub bindings: u64,
    /// Ticks on which the input was stale (the vehicle at rest was used).
    pub stale_ticks: u64,
    /// Preview datagrams (`WVP1`/`WVP2`) handed to the preview channel.
    pub previews: u64,
    /// Preview datagrams refused: malformed, unauthenticated, not newer than the last, while
    /// no motion stream is bound, from a format without time stamps, or refused by the channel.
    pub preview_rejected: u64,
    /// The preview channel's ticks with the preview inconsistent with the measured motion
    /// ([`PreviewCounters::inconsistent_ticks`]).
    pub preview_inconsistent_ticks: u64,
    /// The preview channel's broken promises ([`PreviewCounters::broken_promises`]).
    pub preview_broken_promises: u64,
}

impl InputCounters {
    /// All rejected packets.
    pub fn rejected(&self) -> u64 {
        self.wrong_size
            + self.bad_magic
            + self.non_finite
            + self.out_of_range
            + self.out_of_order
            + self.seq_jump
            + self.foreign
            + self.unauthenticated
            + self.bad_tag
    }
}

/// What the input gives for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputSample {
    /// The vehicle motion to cue (the vehicle at rest when stale).
    pub motion: VehicleMotion,
    /// True when no valid input arrived within the timeout.
    pub stale: bool,
    /// True when a scenario replay has reached its end (and does not loop).
    pub finished: bool,
}

/// A scenario replayed in real time: the sample at drive time `t` by linear interpolation.
#[derive(Debug, Clone)]
pub struct Replay {
    trace: VehicleTrace,
    looped: bool,
}

impl Replay {
    /// Replay `trace`; `looped` repeats it from the start after its end.
    pub fn new(trace: VehicleTrace, looped: bool) -> Result<Replay, LiveError> {
        if trace.is_empty() || !(trace.dt.is_finite() && trace.dt > 0.0) {
            return Err(LiveError::EmptyScenario);
        }
        Ok(Replay { trace, looped })
    }

    /// Duration of one pass, s.
    pub fn duration(&self) -> f64 {
        (self.trace.len() - 1) as f64 * self.trace.dt
    }

    /// The sample at drive time `t` (s, from the start of the replay).
    pub fn at(&self, t: f64) -> InputSample {
        let n = self.trace.len();
        let d = self.duration();
        let (t, finished) = if self.looped && d > 0.0 {
            (t.rem_euclid(d + self.trace.dt), false)
        } else {
            (t, t > d)
        };
        let x = (t / self.trace.dt).max(0.0);
        let i = (x.floor() as usize).min(n - 1);
        let j = (i + 1).min(n - 1);
        let w = (x - i as f64).clamp(0.0, 1.0);
        let lerp = |a: &[f64; 3], b: &[f64; 3]| {
            Vector3::new(
                a[0] + w * (b[0] - a[0]),
                a[1] + w * (b[1] - a[1]),
                a[2] + w * (b[2] - a[2]),
            )
        };
        let motion = if finished {
            VehicleMotion::at_rest()
        } else {
            VehicleMotion::from_acceleration(
                lerp(&self.trace.accel[i], &self.trace.accel[j]),
                lerp(&self.trace.omega[i], &self.trace.omega[j]),
            )
        };
        InputSample {
            motion,
            stale: false,
            finished,
        }
    }
}

/// Settings of a [`UdpInput`].
#[derive(Debug, Clone)]
pub struct InputConfig {
    /// Input older than this is stale (`--input-timeout-ms`).
    pub timeout: Duration,
    /// Accept packets only from this sender (`--input-peer`); `None`: bind to the first valid
    /// sender until it goes stale.
    pub peer: Option<SocketAddr>,
    /// Require authenticated `WVM2` packets with this key (`--input-key`).
    pub key: Option<InputKey>,
    /// The telemetry format decoded ([`crate::formats`]).
    pub format: InputFormat,
    /// Its channels → our vehicle frame.
    pub map: AxisMap,
}

impl InputConfig {
    /// Any sender, no key.
    pub fn open(timeout: Duration) -> InputConfig {
        InputConfig {
            timeout,
            peer: None,
            key: None,
            format: InputFormat::Wvm1,
            map: AxisMap::identity(),
        }
    }
}

/// The last accepted packet.
#[derive(Debug, Clone, Copy)]
struct Last {
    at: Instant,
    /// The sender's time stamp (NaN when the format has none).
    t: f64,
    seq: u32,
    from: SocketAddr,
    motion: VehicleMotion,
}

/// A live UDP stream of [`MotionPacket`]s (see the module documentation).
#[derive(Debug)]
pub struct UdpInput {
    socket: UdpSocket,
    timeout: Duration,
    peer: Option<SocketAddr>,
    key: Option<InputKey>,
    format: InputFormat,
    map: AxisMap,
    last: Option<Last>,
    /// The preview channel and its decode buffer; the local epoch of its clock.
    preview: Option<Box<PreviewChannel>>,
    preview_buf: Vec<[f64; 6]>,
    preview_seq: Option<u32>,
    epoch: Instant,
    counters: InputCounters,
    was_stale: bool,
}

impl UdpInput {
    /// Bind `addr` (non-blocking), any sender, no key.
    pub fn bind(addr: SocketAddr, timeout: Duration) -> Result<UdpInput, LiveError> {
        UdpInput::bind_with(addr, InputConfig::open(timeout))
    }

    /// Bind `addr` (non-blocking) with `config`.
    pub fn bind_with(addr: SocketAddr, config: InputConfig) -> Result<UdpInput, LiveError> {
        let socket = UdpSocket::bind(addr).map_err(|e| {
            LiveError::io(format!("cannot bind the vehicle input socket {addr}"), e)
        })?;
        socket
            .set_nonblocking(true)
            .map_err(|e| LiveError::io("vehicle input socket", e))?;
        Ok(UdpInput {
            socket,
            timeout: config.timeout,
            peer: config.peer,
            key: config.key,
            format: config.format,
            map: config.map,
            last: None,
            preview: None,
            preview_buf: vec![[0.0; 6]; MAX_SAMPLES],
            preview_seq: None,
            epoch: Instant::now(),
            counters: InputCounters::default(),
            was_stale: true,
        })
    }

    /// The sender the input is bound to now, if any.
    pub fn bound_peer(&self) -> Option<SocketAddr> {
        self.peer.or(self.last.map(|l| l.from))
    }

    /// The bound address.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.socket.local_addr().ok()
    }

    /// Counters so far.
    pub fn counters(&self) -> InputCounters {
        let mut c = self.counters;
        if let Some(p) = self.preview.as_ref().map(|p| p.counters()) {
            c.preview_inconsistent_ticks = p.inconsistent_ticks;
            c.preview_broken_promises = p.broken_promises;
        }
        c
    }

    /// Drain the socket (never blocks) and give this tick's motion at time `now`.
    pub fn poll(&mut self, now: Instant) -> InputSample {
        let mut buf = [0u8; MAX_PREVIEW_LEN + 1];
        for _ in 0..1024 {
            match self.socket.recv_from(&mut buf) {
                Ok((n, from)) => self.accept(&buf[..n], from, now),
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(_) => {}
            }
        }
        let fresh = self.live(now);
        let stale = fresh.is_none();
        if stale != self.was_stale {
            if stale {
                tracing::warn!(timeout = ?self.timeout, "vehicle input stale: washing out to neutral");
            } else {
                tracing::info!("vehicle input live");
            }
            self.was_stale = stale;
        }
        if stale {
            self.counters.stale_ticks += 1;
        }
        InputSample {
            motion: fresh.map_or_else(VehicleMotion::at_rest, |l| l.motion),
            stale,
            finished: false,
        }
    }

    /// The last accepted packet if it is not stale at `now`.
    fn live(&self, now: Instant) -> Option<Last> {
        self.last
            .filter(|l| now.saturating_duration_since(l.at) <= self.timeout)
    }

    /// A simulator's packet in our frame, validated as a `WVM1` packet is; `false`: its sequence
    /// number is not a packet counter (OutSim's is its time in ms), so gaps are not counted.
    fn mapped(map: &AxisMap, r: RawMotion) -> Result<(MotionPacket, bool), PacketError> {
        let (accel, omega) = map.apply(&r.channels);
        if accel.iter().any(|a| a.abs() > MAX_ACCEL) || omega.iter().any(|w| w.abs() > MAX_OMEGA) {
            return Err(PacketError::OutOfRange);
        }
        Ok((
            MotionPacket {
                seq: r.seq.unwrap_or(0),
                t: r.t.unwrap_or(f64::NAN),
                accel,
                omega,
            },
            false,
        ))
    }

    /// Enable the preview channel: `WVP1` datagrams from the bound sender are taken.
    pub fn enable_preview(&mut self, channel: PreviewChannel) {
        self.preview = Some(Box::new(channel));
    }

    /// The preview channel's counters, when enabled.
    pub fn preview_counters(&self) -> Option<PreviewCounters> {
        self.preview.as_ref().map(|p| p.counters())
    }

    fn accept_preview(&mut self, bytes: &[u8], live: bool, now: Instant) {
        let c = &mut self.counters;
        let Some(channel) = self.preview.as_mut() else {
            return c.preview_rejected += 1;
        };
        // Only beside a live motion stream whose packets carry the sender's time.
        if !live || self.format == InputFormat::BeamNg {
            return c.preview_rejected += 1;
        }
        let Ok(h) = decode_preview(bytes, self.key.as_ref(), &mut self.preview_buf) else {
            return c.preview_rejected += 1;
        };
        if self
            .preview_seq
            .is_some_and(|last| (h.seq.wrapping_sub(last) as i32) <= 0)
        {
            return c.preview_rejected += 1;
        }
        let frame = PreviewFrame {
            t0: h.t0,
            interval: h.interval,
            samples: &self.preview_buf[..h.count],
        };
        let local = now.saturating_duration_since(self.epoch).as_secs_f64();
        match channel.offer(&frame, local) {
            Ok(()) => {
                self.preview_seq = Some(h.seq);
                c.previews += 1;
            }
            Err(_) => c.preview_rejected += 1,
        }
    }

    /// This tick's preview for the measured motion `measured` at `now` (after [`Self::poll`]):
    /// the sender's time is the last motion packet's time plus the local time since it came.
    pub fn preview_tick(&mut self, now: Instant, measured: &VehicleMotion) -> PreviewTick<'_> {
        let local = now.saturating_duration_since(self.epoch).as_secs_f64();
        let sender = self.last.and_then(|l| {
            l.t.is_finite()
                .then(|| l.t + now.saturating_duration_since(l.at).as_secs_f64())
        });
        match self.preview.as_mut() {
            Some(ch) => ch.tick(sender, local, measured),
            None => PreviewTick {
                preview: &[],
                weight: 0.0,
                state: PreviewState::None,
            },
        }
    }

    fn accept(&mut self, bytes: &[u8], from: SocketAddr, now: Instant) {
        let c = &mut self.counters;
        // The source first: a foreign sender costs no MAC computation.
        let live = self
            .last
            .filter(|l| now.saturating_duration_since(l.at) <= self.timeout);
        let bound = self.peer.or(live.map(|l| l.from));
        if bound.is_some_and(|b| b != from) {
            return c.foreign += 1;
        }
        if is_preview(bytes) {
            return self.accept_preview(bytes, live.is_some(), now);
        }
        let map = self.map;
        let decoded = match self.format {
            InputFormat::Wvm1 => {
                MotionPacket::decode_with(bytes, self.key.as_ref()).map(|p| (p, true))
            }
            InputFormat::BeamNg => decode_beamng(bytes).and_then(|r| Self::mapped(&map, r)),
            InputFormat::OutSim => decode_outsim(bytes).and_then(|r| Self::mapped(&map, r)),
        };
        let (p, counted) = match decoded {
            Ok(p) => p,
            Err(PacketError::WrongSize) => return c.wrong_size += 1,
            Err(PacketError::BadMagic) => return c.bad_magic += 1,
            Err(PacketError::NonFinite) => return c.non_finite += 1,
            Err(PacketError::OutOfRange) => return c.out_of_range += 1,
            Err(PacketError::Unauthenticated) => return c.unauthenticated += 1,
            Err(PacketError::BadTag) => return c.bad_tag += 1,
        };
        match live {
            // A format without a sequence number (BeamNG) cannot be checked for order.
            Some(_) if self.format == InputFormat::BeamNg => {}
            Some(l) => {
                let step = p.seq.wrapping_sub(l.seq);
                if (step as i32) <= 0 {
                    return c.out_of_order += 1;
                }
                if step > MAX_SEQ_JUMP {
                    return c.seq_jump += 1;
                }
                if counted {
                    c.seq_gaps += u64::from(step - 1);
                }
            }
            None => {
                c.bindings += 1;
                let previous = self.last.map(|l| l.from);
                if previous.is_some_and(|p| p != from) {
                    tracing::warn!(%from, previous = ?previous, "vehicle input: bound to a new sender after the stream went stale");
                } else {
                    tracing::info!(%from, seq = p.seq, "vehicle input: bound to sender");
                }
            }
        }
        c.accepted += 1;
        if self.last.is_none_or(|l| l.from != from) {
            self.preview_seq = None;
        }
        self.last = Some(Last {
            at: now,
            t: p.t,
            seq: p.seq,
            from,
            motion: p.motion(),
        });
    }
}

/// The input of a drive.
#[derive(Debug)]
pub enum Input {
    /// Scenario replay.
    Replay(Replay),
    /// Live UDP stream.
    Udp(Box<UdpInput>),
}

impl Input {
    /// This tick's sample: drive time `t` (s) for a replay, wall-clock `now` for UDP.
    pub fn sample(&mut self, t: f64, now: Instant) -> InputSample {
        match self {
            Input::Replay(r) => r.at(t),
            Input::Udp(u) => u.poll(now),
        }
    }

    /// This tick's preview (none for a replay).
    pub fn preview_tick(&mut self, now: Instant, measured: &VehicleMotion) -> PreviewTick<'_> {
        match self {
            Input::Replay(_) => PreviewTick {
                preview: &[],
                weight: 0.0,
                state: PreviewState::None,
            },
            Input::Udp(u) => u.preview_tick(now, measured),
        }
    }

    /// The preview channel's counters (UDP input with the channel enabled).
    pub fn preview_counters(&self) -> Option<PreviewCounters> {
        match self {
            Input::Replay(_) => None,
            Input::Udp(u) => u.preview_counters(),
        }
    }

    /// Input counters (all zero for a replay).
    pub fn counters(&self) -> InputCounters {
        match self {
            Input::Replay(_) => InputCounters::default(),
            Input::Udp(u) => u.counters(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::wvm::tests::{key, packet};

    #[test]
    fn udp_input_orders_counts_and_goes_stale() {
        let timeout = Duration::from_millis(100);
        let mut input = UdpInput::bind("127.0.0.1:0".parse().unwrap(), timeout).unwrap();
        let to = input.local_addr().unwrap();
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let t0 = Instant::now();
        // Nothing yet: stale, at rest.
        let s = input.poll(t0);
        assert!(s.stale);
        assert_eq!(s.motion, VehicleMotion::at_rest());
        for seq in [10u32, 11, 11, 9, 12] {
            tx.send_to(&packet(seq).encode(), to).unwrap();
        }
        tx.send_to(&[0u8; 12], to).unwrap();
        // Loopback delivery is quick but not instantaneous: poll until everything arrived.
        let deadline = Instant::now() + Duration::from_secs(2);
        let mut s = input.poll(t0);
        while input.counters().accepted + input.counters().rejected() < 6
            && Instant::now() < deadline
        {
            std::thread::sleep(Duration::from_millis(1));
            s = input.poll(t0);
        }
        let c = input.counters();
        assert_eq!(c.accepted, 3, "{c:?}"); // 10, 11, 12
        assert_eq!(c.out_of_order, 2, "{c:?}"); // the duplicate 11 and the late 9
        assert_eq!(c.wrong_size, 1, "{c:?}");
        assert!(!s.stale);
        assert_eq!(s.motion, packet(12).motion());
        // 150 ms later without packets: stale, at rest; then an old sequence number resyncs.
        let later = t0 + Duration::from_millis(150);
        let s = input.poll(later);
        assert!(s.stale);
        assert_eq!(s.motion, VehicleMotion::at_rest());
        input.accept(&packet(3).encode(), tx.local_addr().unwrap(), later);
        assert_eq!(input.counters().accepted, 4);
        assert!(!input.poll(later).stale);
    }

    /// Poll until `n` datagrams have been counted (accepted or rejected).
    fn drain(input: &mut UdpInput, n: u64, now: Instant) -> InputSample {
        let deadline = Instant::now() + Duration::from_secs(2);
        let mut s = input.poll(now);
        while input.counters().accepted + input.counters().rejected() < n
            && Instant::now() < deadline
        {
            std::thread::sleep(Duration::from_millis(1));
            s = input.poll(now);
        }
        s
    }

    #[test]
    fn a_second_sender_cannot_take_over_or_lock_out() {
        // The defect: a second sender with sequence = real + 2^30 drove the platform while the
        // real sender's packets were rejected as out of order.
        let timeout = Duration::from_millis(100);
        let mut input = UdpInput::bind("127.0.0.1:0".parse().unwrap(), timeout).unwrap();
        let to = input.local_addr().unwrap();
        let real = UdpSocket::bind("127.0.0.1:0").unwrap();
        let evil = UdpSocket::bind("127.0.0.1:0").unwrap();
        let t0 = Instant::now();
        real.send_to(&packet(100).encode(), to).unwrap();
        drain(&mut input, 1, t0);
        assert_eq!(input.bound_peer(), Some(real.local_addr().unwrap()));
        let hostile = MotionPacket {
            accel: [40.0, 40.0, 0.0],
            ..packet(100 + (1 << 30))
        };
        for k in 0..20u32 {
            evil.send_to(&hostile.encode(), to).unwrap();
            real.send_to(&packet(101 + k).encode(), to).unwrap();
        }
        let s = drain(&mut input, 41, t0);
        let c = input.counters();
        assert_eq!(c.accepted, 21, "{c:?}");
        assert_eq!(c.foreign, 20, "{c:?}");
        assert_eq!(c.out_of_order, 0, "{c:?}");
        assert_eq!(s.motion, packet(120).motion());
        // The bound sender itself jumping far ahead (e.g. a forged source on the network):
        // refused, the stream continues.
        real.send_to(&hostile.encode(), to).unwrap();
        real.send_to(&packet(121).encode(), to).unwrap();
        let s = drain(&mut input, 43, t0);
        let c = input.counters();
        assert_eq!((c.seq_jump, c.accepted), (1, 22), "{c:?}");
        assert_eq!(s.motion, packet(121).motion());
        // A gap of 3 lost packets is counted.
        real.send_to(&packet(125).encode(), to).unwrap();
        drain(&mut input, 44, t0);
        assert_eq!(input.counters().seq_gaps, 3);
        // Once the real stream is stale the binding is released: the next valid sender binds
        // (documented resynchronisation), with any sequence number.
        let later = t0 + Duration::from_millis(150);
        evil.send_to(&packet(5).encode(), to).unwrap();
        drain(&mut input, 45, later);
        assert_eq!(input.bound_peer(), Some(evil.local_addr().unwrap()));
        assert_eq!(input.counters().bindings, 2);
    }

    #[test]
    fn a_configured_peer_is_the_only_sender_even_when_stale() {
        let real = UdpSocket::bind("127.0.0.1:0").unwrap();
        let evil = UdpSocket::bind("127.0.0.1:0").unwrap();
        let config = InputConfig {
            timeout: Duration::from_millis(100),
            peer: Some(real.local_addr().unwrap()),
            key: Some(key()),
            ..InputConfig::open(Duration::from_millis(100))
        };
        let mut input = UdpInput::bind_with("127.0.0.1:0".parse().unwrap(), config).unwrap();
        let to = input.local_addr().unwrap();
        let t0 = Instant::now();
        // Stale from the start: the foreign sender still cannot bind, with or without a tag.
        evil.send_to(&packet(1).encode_authenticated(&key()), to)
            .unwrap();
        evil.send_to(&packet(2).encode(), to).unwrap();
        // The real sender: plain WVM1 refused (a key is configured), WVM2 accepted.
        real.send_to(&packet(3).encode(), to).unwrap();
        real.send_to(&packet(4).encode_authenticated(&key()), to)
            .unwrap();
        let s = drain(&mut input, 4, t0);
        let c = input.counters();
        assert_eq!(
            (c.foreign, c.unauthenticated, c.accepted),
            (2, 1, 1),
            "{c:?}"
        );
        assert!(!s.stale);
        assert_eq!(s.motion, packet(4).motion());
    }

    #[test]
    fn beamng_stream_is_validated_and_counted_as_wvm1() {
        let fmt = InputFormat::BeamNg;
        let config = InputConfig {
            format: fmt,
            map: fmt.default_map(),
            ..InputConfig::open(Duration::from_millis(100))
        };
        let mut input = UdpInput::bind_with("127.0.0.1:0".parse().unwrap(), config).unwrap();
        let to = input.local_addr().unwrap();
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        // BNG1 by hand: magic, 21 f32; accY is field 7 (byte 32), accX field 6 (byte 28).
        let bng = |acc_x: f32, acc_y: f32| {
            let mut b = b"BNG1".to_vec();
            for i in 0..21 {
                let v = match i {
                    6 => acc_x,
                    7 => acc_y,
                    _ => 0.0,
                };
                b.extend_from_slice(&v.to_le_bytes());
            }
            b
        };
        let t0 = Instant::now();
        tx.send_to(&bng(0.0, 60.0), to).unwrap(); // 60 m/s²: out of range
        tx.send_to(&packet(1).encode(), to).unwrap(); // a WVM1 packet: wrong size here
        tx.send_to(&bng(0.0, 6.0), to).unwrap(); // braking
        let s = drain(&mut input, 3, t0);
        let c = input.counters();
        assert_eq!(
            (c.out_of_range, c.wrong_size, c.accepted),
            (1, 1, 1),
            "{c:?}"
        );
        assert!(
            (s.motion.specific_force.x + 6.0).abs() < 1e-6,
            "{:?}",
            s.motion
        );
        // No sequence number: every later packet of the bound sender is taken in arrival order.
        tx.send_to(&bng(2.0, 0.0), to).unwrap();
        let s = drain(&mut input, 4, t0);
        assert_eq!(input.counters().accepted, 2);
        assert!((s.motion.specific_force.y - 2.0).abs() < 1e-6);
    }

    #[test]
    fn replay_interpolates_and_ends_or_loops() {
        let mut tr = VehicleTrace::zeros(0.1, 3);
        tr.accel[1] = [1.0, 0.0, 0.0];
        tr.accel[2] = [3.0, 0.0, 0.0];
        let r = Replay::new(tr.clone(), false).unwrap();
        let ax = |s: InputSample| s.motion.specific_force.x;
        assert!((ax(r.at(0.05)) - 0.5).abs() < 1e-12);
        assert!((ax(r.at(0.15)) - 2.0).abs() < 1e-12);
        assert!(!r.at(0.2).finished);
        assert!(r.at(0.21).finished);
        assert_eq!(r.at(0.21).motion, VehicleMotion::at_rest());
        let l = Replay::new(tr, true).unwrap();
        // Period 0.3 s: t = 0.35 is t = 0.05 of the second pass.
        assert!((ax(l.at(0.35)) - 0.5).abs() < 1e-9);
        assert!(!l.at(10.0).finished);
    }
}
