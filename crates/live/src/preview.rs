//! The preview channel: the host's prediction of the vehicle's motion over the next seconds, fed
//! to the MPC in place of its own (causal) prediction while it is fresh and consistent with the
//! measured motion, and faded out (no jump) otherwise. Used by the live loop (`WVP1` datagrams,
//! `washout drive`) and offline (`washout run --preview-s`), the same code either way.
//!
//! # Time
//!
//! A preview ([`PreviewFrame`]) is a run of samples at `t0 + i · interval` on the **sender's
//! clock** (the clock of the motion packets' time stamps). Each tick the caller gives the
//! sender's time now (live: the last motion packet's time plus the local time since it arrived;
//! offline: the trace time) and the local time (for the age of the preview). The preview handed
//! to the cueing algorithm is resampled on the tick grid: element `i` is the preview at sender
//! time `now + (i + 1) · dt`, linearly interpolated, the first sample before `t0` and the last
//! one after the preview's end.
//!
//! # Use and fallback
//!
//! Each tick the preview is
//! * **stale** when no preview arrived for `timeout_s` (local time), or the sender's time now
//!   lies outside `[t0 − interval, t_end]` (a preview from the future or wholly in the past);
//! * **inconsistent** when its value at the sender's time now differs from the measured motion
//!   by more than `tol_f + rel_f · |f|` in any specific-force axis (m/s², `|f|` the measured
//!   magnitude of that axis without gravity) or `tol_w + rel_w · |ω|` in any angular-velocity
//!   axis (rad/s), or when the same difference low-passed over `filter_s` exceeds
//!   `avg_tol_f` / `avg_tol_w` `+ avg_rel ·` the low-passed measured value (a preview off by a
//!   steady factor or offset): the host's prediction does not describe what is happening;
//!   or when one of its **promises** was broken this tick (below);
//! * **used** otherwise, once it has been consistent for `settle_s` plus `distrust_gain` times
//!   the time it was recently inconsistent (that time decays with a 10 s time constant while it
//!   agrees). A preview that lags the drive disagrees at every onset and then agrees while the
//!   motion is steady, wrong only about when the motion will end, which no check can see
//!   before it ends; the longer settling keeps such a preview out for a while after each
//!   disagreement. A preview ahead of the drive agrees while the vehicle is still at rest and
//!   shows a manoeuvre's start early, which no check sees until the preview's onset: `settle_s`
//!   keeps it out for that long (the measured costs and gains of these settings:
//!   docs/protocols.md, "Preview channel").
//!
//! # Promises
//!
//! Each tick with a fresh preview, for each horizon `a` of `promise_ahead_s` (default 0.1,
//! 0.25, 0.5 and 1.0 s) the channel keeps the range (per channel, min and max) the preview
//! spans over sender times `[now + a − w, now + a + w]` (`w` = `promise_window_s`, 0.1 s: a
//! preview early or late by up to `w` keeps its promises), when the preview reaches `now + a`.
//! When the sender's time reaches `now + a` the measured motion must lie within that range
//! widened by the tolerance of the instantaneous check (`tol_f + rel_f · |f|`, `tol_w + rel_w ·
//! |ω|`, of the measured value); otherwise the promise is **broken** (counted), and the tick is
//! inconsistent. Promises are kept in fixed rings (one per horizon, `a / dt + 8` entries),
//! checked whether or not the preview is still fresh, and discarded when the sender's clock
//! runs back by more than 0.25 s (a restarted sender). A preview that promises a motion that
//! does not come is found at the first horizon `a` with `a − w` at or beyond the promise's
//! lead: a surge promised from 0.3 s ahead on, after 0.5 s, the end of the first settling, so
//! such a preview is never used. After a broken promise the preview is used again only after
//! it has been consistent (now, filtered, and every promise due kept) for `recover_s` (1 s,
//! the longest horizon: every promise made after the last broken one has been checked) plus
//! the distrust term, instead of `settle_s`.
//!
//! # Bound
//!
//! What a preview alone can ask of the MPC is bounded before the vehicle's own motion
//! confirms it. The samples up to `cap_after_s` (1 s, the longest promise) ahead are held to
//! account by the promises: a lie there is caught before the first use if it starts less
//! than 0.4 s ahead, and otherwise within its horizon plus 0.1 s, after which the weight falls
//! within `blend_s`. Each sample further ahead given to the algorithm is clamped per channel
//! to the span between
//! the measured value `m` and zero, widened by `cap_f` (0.3 m/s², force axes) or `cap_w`
//! (0.03 rad/s, rate axes) plus `cap_gain` (2) times the measured motion's departure from its
//! own low-pass (time constant `confirm_s`, 0.5 s) in that direction: `[min(m, 0) − cap −
//! gain · max(0, lp − m), max(m, 0) + cap + gain · max(0, m − lp)]`. A preview may always
//! predict the motion ending (towards zero); with the vehicle steady it may lead it by the cap
//! only, and as the vehicle starts to move the way the preview says, the bound opens. With the
//! vehicle at rest a lie of any size beyond 1 s so asks for at most 0.3 m/s² (under 2 deg of
//! tilt coordination) and 0.03 rad/s. The near samples are not clamped: clamped, they would be
//! a wrong prediction at every reversal of the motion. Ticks on which the cap acted are
//! counted (`limited_ticks`); the promises compare the host's unclamped prediction.
//!
//! The weight of the preview against the algorithm's own prediction
//! ([`washout_cueing::CueingAlgorithm::set_preview_weight`]) moves towards 1 while it is used and
//! towards 0 otherwise, by at most `dt / blend_s` per tick, so the reference the MPC tracks
//! never jumps when a preview starts, stops or is found wrong. While the weight falls the last
//! preview keeps being resampled (its last sample held).
//!
//! No allocation after [`PreviewChannel::new`].
use nalgebra::Vector3;
use washout_cueing::VehicleMotion;
use washout_kinematics::G;
use washout_scenario::{MAX_ACCEL, MAX_OMEGA};

/// Most samples in one preview.
pub const MAX_SAMPLES: usize = 128;
/// Number of horizons at which promises are kept ([`PreviewConfig::promise_ahead_s`]).
pub const PROMISE_OFFSETS: usize = 4;
/// Longest promise horizon, s.
pub const MAX_PROMISE_S: f64 = 5.0;
/// A sender time this far behind the last one (a restarted sender) discards the promises, s.
const CLOCK_BACK_S: f64 = 0.25;
/// Time constant of the decay of the distrust while the preview agrees, s.
const DISTRUST_DECAY_S: f64 = 10.0;
/// Shortest and longest sample interval of a preview, s.
pub const INTERVAL_RANGE: (f64, f64) = (1e-3, 1.0);

/// Settings of the preview channel (../../../docs/protocols.md, "Preview channel").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreviewConfig {
    /// A preview older than this (local time since it arrived) is stale, s.
    pub timeout_s: f64,
    /// Absolute tolerance of the consistency check on each specific-force axis, m/s².
    pub tol_f: f64,
    /// Relative tolerance on each specific-force axis (share of the measured value).
    pub rel_f: f64,
    /// Absolute tolerance on each angular-velocity axis, rad/s.
    pub tol_w: f64,
    /// Relative tolerance on each angular-velocity axis.
    pub rel_w: f64,
    /// Time for the weight to go from 0 to 1 (or back), s.
    pub blend_s: f64,
    /// Extra settling time per second the preview was recently inconsistent with the measured
    /// motion (that time decays with a 10 s time constant while it agrees).
    pub distrust_gain: f64,
    /// A preview must be consistent this long before it is used (again), s.
    pub settle_s: f64,
    /// Time constant of the filtered (slow) consistency check, s.
    pub filter_s: f64,
    /// Absolute tolerance of the filtered check on each specific-force axis, m/s².
    pub avg_tol_f: f64,
    /// Absolute tolerance of the filtered check on each angular-velocity axis, rad/s.
    pub avg_tol_w: f64,
    /// Relative tolerance of the filtered check (share of the filtered measured value).
    pub avg_rel: f64,
    /// How far ahead each preview's predictions are kept and later compared with the motion
    /// that then arrives ("promises"), s; 0 switches an entry off.
    pub promise_ahead_s: [f64; PROMISE_OFFSETS],
    /// Time tolerance of that comparison: the measured motion is compared with the range the
    /// promise spanned over `± promise_window_s` about its due time, s.
    pub promise_window_s: f64,
    /// After a broken promise the preview must be consistent at least this long (instead of
    /// `settle_s`, plus the distrust term) before it is used again, s.
    pub recover_s: f64,
    /// Largest deviation of the preview given to the MPC from the measured specific force, per
    /// axis, beyond the span between the measured value and zero, while the measured motion
    /// does not move that way, m/s².
    pub cap_f: f64,
    /// The same for each angular-velocity axis, rad/s.
    pub cap_w: f64,
    /// The cap grows by this times the measured motion's departure from its low-passed value
    /// in the same direction.
    pub cap_gain: f64,
    /// Time constant of that low-pass, s.
    pub confirm_s: f64,
    /// The cap applies to the samples more than this far ahead (the nearer ones are held to
    /// account by the promises), s.
    pub cap_after_s: f64,
}

impl Default for PreviewConfig {
    fn default() -> Self {
        PreviewConfig {
            timeout_s: 0.25,
            tol_f: 0.3,
            rel_f: 0.2,
            tol_w: 0.03,
            rel_w: 0.2,
            blend_s: 0.3,
            distrust_gain: 0.5,
            settle_s: 0.5,
            filter_s: 0.5,
            avg_tol_f: 0.1,
            avg_tol_w: 0.01,
            avg_rel: 0.1,
            promise_ahead_s: [0.1, 0.25, 0.5, 1.0],
            promise_window_s: 0.1,
            recover_s: 1.0,
            cap_f: 0.3,
            cap_w: 0.03,
            cap_gain: 2.0,
            confirm_s: 0.5,
            cap_after_s: 1.0,
        }
    }
}

impl PreviewConfig {
    /// Check every setting, and the tick `dt` and horizon `horizon_s` (s) of a channel, in
    /// this order; the first one out of its range is the error.
    fn check(&self, dt: f64, horizon_s: f64) -> Result<(), PreviewConfigError> {
        self.consistency_ranges(dt, horizon_s)
            .iter()
            .try_for_each(in_range)?;
        for a in self.promise_ahead_s {
            if a != 0.0 {
                in_range(&(
                    "promise_ahead_s",
                    a,
                    dt,
                    MAX_PROMISE_S,
                    "each must be 0 (off) or lie in [dt, 5] s",
                ))?;
            }
        }
        self.bound_ranges().iter().try_for_each(in_range)
    }

    /// The ranges of the tick, the horizon and the settings of the consistency check.
    fn consistency_ranges(&self, dt: f64, horizon_s: f64) -> [Range; 14] {
        [
            ("dt", dt, 1e-4, 1.0, "must lie in [1e-4, 1] s"),
            ("horizon_s", horizon_s, dt, 30.0, "must lie in [dt, 30] s"),
            (
                "timeout_s",
                self.timeout_s,
                1e-3,
                10.0,
                "must lie in [1e-3, 10] s",
            ),
            ("tol_f", self.tol_f, 0.0, 100.0, "must lie in [0, 100] m/s²"),
            ("rel_f", self.rel_f, 0.0, 10.0, "must lie in [0, 10]"),
            ("tol_w", self.tol_w, 0.0, 10.0, "must lie in [0, 10] rad/s"),
            ("rel_w", self.rel_w, 0.0, 10.0, "must lie in [0, 10]"),
            (
                "blend_s",
                self.blend_s,
                1e-3,
                10.0,
                "must lie in [1e-3, 10] s",
            ),
            (
                "settle_s",
                self.settle_s,
                0.0,
                10.0,
                "must lie in [0, 10] s",
            ),
            (
                "distrust_gain",
                self.distrust_gain,
                0.0,
                100.0,
                "must lie in [0, 100]",
            ),
            (
                "filter_s",
                self.filter_s,
                1e-3,
                10.0,
                "must lie in [1e-3, 10] s",
            ),
            (
                "avg_tol_f",
                self.avg_tol_f,
                0.0,
                100.0,
                "must lie in [0, 100] m/s²",
            ),
            (
                "avg_tol_w",
                self.avg_tol_w,
                0.0,
                10.0,
                "must lie in [0, 10] rad/s",
            ),
            ("avg_rel", self.avg_rel, 0.0, 10.0, "must lie in [0, 10]"),
        ]
    }

    /// The ranges of the settings of the promises and the bound.
    fn bound_ranges(&self) -> [Range; 7] {
        [
            (
                "promise_window_s",
                self.promise_window_s,
                0.0,
                1.0,
                "must lie in [0, 1] s",
            ),
            (
                "recover_s",
                self.recover_s,
                0.0,
                10.0,
                "must lie in [0, 10] s",
            ),
            ("cap_f", self.cap_f, 0.0, 100.0, "must lie in [0, 100] m/s²"),
            ("cap_w", self.cap_w, 0.0, 20.0, "must lie in [0, 20] rad/s"),
            (
                "cap_gain",
                self.cap_gain,
                0.0,
                100.0,
                "must lie in [0, 100]",
            ),
            (
                "confirm_s",
                self.confirm_s,
                1e-3,
                10.0,
                "must lie in [1e-3, 10] s",
            ),
            (
                "cap_after_s",
                self.cap_after_s,
                0.0,
                MAX_PROMISE_S,
                "must lie in [0, 5] s",
            ),
        ]
    }
}

/// `Ok` when the value of `range` is finite and in it.
fn in_range(&(name, value, lo, hi, limit): &Range) -> Result<(), PreviewConfigError> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(PreviewConfigError::Setting { name, value, limit })
    }
}

/// A setting's name, its value, its range and the range in words.
type Range = (&'static str, f64, f64, f64, &'static str);

/// One preview as sent: samples `[ax, ay, az, wx, wy, wz]` (vehicle frame, acceleration
/// without gravity m/s², angular velocity rad/s) at sender times `t0 + i · interval`.
#[derive(Debug, Clone, Copy)]
pub struct PreviewFrame<'a> {
    /// Sender time of the first sample, s.
    pub t0: f64,
    /// Sample interval, s.
    pub interval: f64,
    /// The samples (1 to [`MAX_SAMPLES`]).
    pub samples: &'a [[f64; 6]],
}

/// Why a preview was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PreviewReject {
    /// No sample or more than [`MAX_SAMPLES`].
    #[error("a preview needs 1 to {MAX_SAMPLES} samples")]
    Count,
    /// The interval is outside [`INTERVAL_RANGE`] or `t0` not finite.
    #[error("preview interval or start time out of range")]
    Time,
    /// A NaN or infinite sample.
    #[error("non-finite preview sample")]
    NonFinite,
    /// A sample beyond the input limits (50 m/s², 10 rad/s).
    #[error("preview sample out of range")]
    OutOfRange,
}

/// What the channel is doing this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PreviewState {
    /// No preview received yet.
    None,
    /// Too old, or not covering the sender's time now.
    Stale,
    /// It disagrees with the measured motion.
    Inconsistent,
    /// Consistent, but not yet for `settle_s`.
    Settling,
    /// Used.
    Used,
}

/// Counters of the preview channel.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PreviewCounters {
    /// Previews accepted.
    pub accepted: u64,
    /// Previews refused by [`PreviewChannel::offer`].
    pub rejected: u64,
    /// Ticks with a preview used (state [`PreviewState::Used`]).
    pub used_ticks: u64,
    /// Ticks on which a received preview was stale.
    pub stale_ticks: u64,
    /// Ticks on which the preview disagreed with the measured motion (now, filtered, or a
    /// broken promise).
    pub inconsistent_ticks: u64,
    /// Promises (a preview's value at one horizon, see [`PreviewConfig::promise_ahead_s`])
    /// compared with the motion that then arrived.
    pub promises_checked: u64,
    /// Of those, the ones the measured motion broke.
    pub broken_promises: u64,
    /// Ticks on which the deviation cap limited the preview given to the MPC.
    pub limited_ticks: u64,
}

/// This tick's preview for the cueing algorithm.
#[derive(Debug, Clone, Copy)]
pub struct PreviewTick<'a> {
    /// The preview on the tick grid (`[0]` one tick ahead); empty when there is none.
    pub preview: &'a [VehicleMotion],
    /// Its weight against the algorithm's own prediction, [0, 1].
    pub weight: f64,
    /// The channel's state.
    pub state: PreviewState,
}

/// Error building a [`PreviewChannel`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PreviewConfigError {
    /// A setting out of its range.
    #[error("preview setting {name} = {value}: {limit}")]
    Setting {
        /// Key.
        name: &'static str,
        /// Value given.
        value: f64,
        /// The allowed range.
        limit: &'static str,
    },
}

/// One kept prediction: the range a preview spanned about sender time `due`.
#[derive(Debug, Clone, Copy)]
struct Promise {
    due: f64,
    lo: [f64; 6],
    hi: [f64; 6],
}

/// The promises of one horizon in order of their due time (a ring, fixed capacity).
#[derive(Debug, Clone)]
struct Promises {
    buf: Vec<Promise>,
    head: usize,
    len: usize,
}

impl Promises {
    fn new(capacity: usize) -> Promises {
        let none = Promise {
            due: 0.0,
            lo: [0.0; 6],
            hi: [0.0; 6],
        };
        Promises {
            buf: vec![none; capacity.max(1)],
            head: 0,
            len: 0,
        }
    }

    fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
    }

    /// Append; when full the oldest is dropped unchecked.
    fn push(&mut self, p: Promise) {
        let cap = self.buf.len();
        if self.len == cap {
            self.head = (self.head + 1) % cap;
            self.len -= 1;
        }
        self.buf[(self.head + self.len) % cap] = p;
        self.len += 1;
    }

    /// The oldest promise if it is due at sender time `t`.
    fn pop_due(&mut self, t: f64) -> Option<Promise> {
        let p = self.buf[self.head];
        if self.len == 0 || p.due > t {
            return None;
        }
        self.head = (self.head + 1) % self.buf.len();
        self.len -= 1;
        Some(p)
    }
}

/// The preview channel (see the module documentation).
#[derive(Debug, Clone)]
pub struct PreviewChannel {
    cfg: PreviewConfig,
    dt: f64,
    t0: f64,
    interval: f64,
    n: usize,
    samples: Vec<[f64; 6]>,
    received_at: Option<f64>,
    weight: f64,
    consistent_since: Option<f64>,
    /// Recent time the preview spent inconsistent with the measured motion, s (decays while it
    /// agrees): it lengthens the settling time.
    distrust_s: f64,
    out: Vec<VehicleMotion>,
    counters: PreviewCounters,
    /// Filtered difference preview − measured and filtered measured motion, per channel.
    lp_err: [f64; 6],
    lp_meas: [f64; 6],
    /// Kept predictions per horizon of [`PreviewConfig::promise_ahead_s`].
    promises: [Promises; PROMISE_OFFSETS],
    /// A promise was broken since the preview was last used: recovery takes `recover_s`.
    broken: bool,
    /// The last sender time seen (a restarted sender's clock runs back).
    last_sender: Option<f64>,
    /// Measured motion (acceleration without gravity, rates), low-passed over `confirm_s`.
    lp_confirm: [f64; 6],
}

impl PreviewChannel {
    /// For tick `dt` (s), handing the algorithm `horizon_s` of preview per tick.
    pub fn new(
        cfg: PreviewConfig,
        dt: f64,
        horizon_s: f64,
    ) -> Result<PreviewChannel, PreviewConfigError> {
        cfg.check(dt, horizon_s)?;
        let ticks = (horizon_s / dt).ceil() as usize;
        // One promise per tick and horizon, each kept until due (a margin for jitter).
        let promises = cfg.promise_ahead_s.map(|a| {
            Promises::new(if a > 0.0 {
                (a / dt).ceil() as usize + 8
            } else {
                1
            })
        });
        Ok(PreviewChannel {
            cfg,
            dt,
            t0: 0.0,
            interval: 1.0,
            n: 0,
            samples: vec![[0.0; 6]; MAX_SAMPLES],
            received_at: None,
            weight: 0.0,
            consistent_since: None,
            distrust_s: 0.0,
            out: vec![VehicleMotion::at_rest(); ticks],
            counters: PreviewCounters::default(),
            lp_err: [0.0; 6],
            lp_meas: [0.0; 6],
            promises,
            broken: false,
            last_sender: None,
            lp_confirm: [0.0; 6],
        })
    }

    /// The settings.
    pub fn config(&self) -> &PreviewConfig {
        &self.cfg
    }

    /// Counters so far.
    pub fn counters(&self) -> PreviewCounters {
        self.counters
    }

    /// The weight of the last tick.
    pub fn weight(&self) -> f64 {
        self.weight
    }

    /// Forget the preview and set the weight to 0 (a restart of the drive).
    pub fn reset(&mut self) {
        self.n = 0;
        self.received_at = None;
        self.weight = 0.0;
        self.consistent_since = None;
        self.distrust_s = 0.0;
        self.lp_err = [0.0; 6];
        self.lp_meas = [0.0; 6];
        self.promises.iter_mut().for_each(Promises::clear);
        self.broken = false;
        self.last_sender = None;
        self.lp_confirm = [0.0; 6];
    }

    /// Take a new preview received at local time `local_now` (s); it replaces the previous one.
    pub fn offer(&mut self, frame: &PreviewFrame<'_>, local_now: f64) -> Result<(), PreviewReject> {
        let r = Self::validate(frame);
        if let Err(e) = r {
            self.counters.rejected += 1;
            return Err(e);
        }
        let n = frame.samples.len();
        self.samples[..n].copy_from_slice(frame.samples);
        self.n = n;
        self.t0 = frame.t0;
        self.interval = frame.interval;
        self.received_at = Some(local_now);
        self.counters.accepted += 1;
        Ok(())
    }

    fn validate(frame: &PreviewFrame<'_>) -> Result<(), PreviewReject> {
        if frame.samples.is_empty() || frame.samples.len() > MAX_SAMPLES {
            return Err(PreviewReject::Count);
        }
        let (lo, hi) = INTERVAL_RANGE;
        if !(frame.t0.is_finite() && frame.interval >= lo && frame.interval <= hi) {
            return Err(PreviewReject::Time);
        }
        if frame.samples.iter().flatten().any(|x| !x.is_finite()) {
            return Err(PreviewReject::NonFinite);
        }
        if frame.samples.iter().any(|s| {
            s[..3].iter().any(|a| a.abs() > MAX_ACCEL) || s[3..].iter().any(|w| w.abs() > MAX_OMEGA)
        }) {
            return Err(PreviewReject::OutOfRange);
        }
        Ok(())
    }

    /// The preview's sample at sender time `t`, interpolated, held beyond both ends.
    fn at(&self, t: f64) -> [f64; 6] {
        let x = ((t - self.t0) / self.interval).max(0.0);
        let i = (x.floor() as usize).min(self.n - 1);
        let j = (i + 1).min(self.n - 1);
        let w = (x - i as f64).clamp(0.0, 1.0);
        let (a, b) = (&self.samples[i], &self.samples[j]);
        let mut s = [0.0; 6];
        for c in 0..6 {
            s[c] = a[c] + w * (b[c] - a[c]);
        }
        s
    }

    /// One tick: the sender's time now (`None` when unknown), the local time now (s) and the
    /// measured vehicle motion; gives the preview on the tick grid and its weight.
    pub fn tick(
        &mut self,
        sender_now: Option<f64>,
        local_now: f64,
        measured: &VehicleMotion,
    ) -> PreviewTick<'_> {
        let have = self.n > 0;
        let now = sender_now.filter(|t| t.is_finite());
        let meas = measured_channels(measured);
        let g = self.dt / (self.cfg.confirm_s + self.dt);
        for (lp, m) in self.lp_confirm.iter_mut().zip(meas) {
            *lp += g * (m - *lp);
        }
        let broken_now = now.is_some_and(|t| self.check_promises(t, &meas));
        let fresh = match (self.received_at, now) {
            (Some(at), Some(t)) if have => {
                local_now - at <= self.cfg.timeout_s
                    && t >= self.t0 - self.interval
                    && t <= self.t_end()
            }
            _ => false,
        };
        let state = match now {
            _ if !have => PreviewState::None,
            Some(t) if fresh => self.judge(t, local_now, measured, broken_now),
            _ => {
                self.consistent_since = None;
                PreviewState::Stale
            }
        };
        if broken_now {
            self.broken = true;
        }
        match state {
            PreviewState::Used => {
                self.broken = false;
                self.counters.used_ticks += 1;
            }
            PreviewState::Stale => self.counters.stale_ticks += 1,
            PreviewState::Inconsistent => self.counters.inconsistent_ticks += 1,
            _ => {}
        }
        if let Some(t) = now.filter(|_| fresh) {
            self.keep_promises(t);
        }
        let target = if state == PreviewState::Used {
            1.0
        } else {
            0.0
        };
        let step = self.dt / self.cfg.blend_s;
        self.weight += (target - self.weight).clamp(-step, step);
        let preview: &[VehicleMotion] = match now {
            Some(t) if have && self.weight > 0.0 => {
                self.resample(t, &meas);
                &self.out
            }
            _ => {
                // Nothing to resample (the sender's time is unknown): the weight must not act.
                if now.is_none() {
                    self.weight = 0.0;
                }
                &[]
            }
        };
        PreviewTick {
            preview,
            weight: if preview.is_empty() { 0.0 } else { self.weight },
            state,
        }
    }

    /// The state of a fresh preview at sender time `t` and local time `local_now`: used once
    /// it has agreed with the `measured` motion (and kept its promises) long enough, settling
    /// before, inconsistent when it disagrees or `broken_now`.
    fn judge(
        &mut self,
        t: f64,
        local_now: f64,
        measured: &VehicleMotion,
        broken_now: bool,
    ) -> PreviewState {
        let agrees = self.consistent(t, measured);
        if agrees && !broken_now {
            let since = *self.consistent_since.get_or_insert(local_now);
            self.distrust_s *= 1.0 - self.dt / DISTRUST_DECAY_S;
            let base = if self.broken {
                self.cfg.settle_s.max(self.cfg.recover_s)
            } else {
                self.cfg.settle_s
            };
            let settle = base + self.cfg.distrust_gain * self.distrust_s;
            if local_now - since >= settle {
                PreviewState::Used
            } else {
                PreviewState::Settling
            }
        } else {
            self.consistent_since = None;
            self.distrust_s += self.dt;
            PreviewState::Inconsistent
        }
    }

    /// Resample the preview on the tick grid after sender time `t` into `out`, the samples
    /// beyond `cap_after_s` clamped to the bound of the measured channels `meas`.
    fn resample(&mut self, t: f64, meas: &[f64; 6]) {
        let (lo, hi) = self.cap_bounds(meas);
        let mut limited = false;
        let from = (self.cfg.cap_after_s / self.dt - 1e-9).floor().max(0.0) as usize;
        for i in 0..self.out.len() {
            let mut s = self.at(t + (i + 1) as f64 * self.dt);
            for c in (0..6).filter(|_| i >= from) {
                let v = s[c].clamp(lo[c], hi[c]);
                limited |= v != s[c];
                s[c] = v;
            }
            self.out[i] = VehicleMotion::from_acceleration(
                Vector3::new(s[0], s[1], s[2]),
                Vector3::new(s[3], s[4], s[5]),
            );
        }
        self.counters.limited_ticks += limited as u64;
    }

    /// Sender time of the preview's last sample.
    fn t_end(&self) -> f64 {
        self.t0 + (self.n - 1) as f64 * self.interval
    }

    /// Compare the promises due at sender time `t` with the measured motion `meas`; true when
    /// one was broken. A clock that ran back (a restarted sender) discards them unchecked.
    fn check_promises(&mut self, t: f64, meas: &[f64; 6]) -> bool {
        if self.last_sender.is_some_and(|last| t < last - CLOCK_BACK_S) {
            self.promises.iter_mut().for_each(Promises::clear);
        }
        self.last_sender = Some(t);
        let c = &self.cfg;
        let mut broken = false;
        for ring in self.promises.iter_mut() {
            while let Some(p) = ring.pop_due(t + 0.5 * self.dt) {
                self.counters.promises_checked += 1;
                let kept = (0..6).all(|i| {
                    let (tol, rel) = if i < 3 {
                        (c.tol_f, c.rel_f)
                    } else {
                        (c.tol_w, c.rel_w)
                    };
                    let slack = tol + rel * meas[i].abs();
                    meas[i] >= p.lo[i] - slack && meas[i] <= p.hi[i] + slack
                });
                if !kept {
                    self.counters.broken_promises += 1;
                    broken = true;
                }
            }
        }
        broken
    }

    /// Keep this tick's promises: for each horizon `a` the range of the preview over
    /// `[t + a − w, t + a + w]` (`w` = `promise_window_s`), when the preview reaches `t + a`.
    fn keep_promises(&mut self, t: f64) {
        let w = self.cfg.promise_window_s;
        for j in 0..PROMISE_OFFSETS {
            let a = self.cfg.promise_ahead_s[j];
            let due = t + a;
            if a <= 0.0 || due > self.t_end() {
                continue;
            }
            let (mut lo, mut hi) = (self.at(due - w), self.at(due - w));
            let mut widen = |s: &[f64; 6]| {
                for c in 0..6 {
                    lo[c] = lo[c].min(s[c]);
                    hi[c] = hi[c].max(s[c]);
                }
            };
            widen(&self.at(due + w));
            // The preview is linear between samples: its extremes over the window are at the
            // window's ends or at the samples inside it.
            let first = ((due - w - self.t0) / self.interval).ceil().max(0.0) as usize;
            let last = ((due + w - self.t0) / self.interval).floor();
            if last >= 0.0 {
                let last = (last as usize).min(self.n - 1);
                for s in self.samples.iter().take(last + 1).skip(first) {
                    widen(s);
                }
            }
            self.promises[j].push(Promise { due, lo, hi });
        }
    }

    /// Bounds of the preview given to the MPC, per channel: the span between the measured
    /// value and zero, widened by the cap plus `cap_gain` times the measured motion's
    /// departure from its low-pass in that direction.
    fn cap_bounds(&self, meas: &[f64; 6]) -> ([f64; 6], [f64; 6]) {
        let (mut lo, mut hi) = ([0.0; 6], [0.0; 6]);
        for c in 0..6 {
            let cap = if c < 3 {
                self.cfg.cap_f
            } else {
                self.cfg.cap_w
            };
            let d = meas[c] - self.lp_confirm[c];
            hi[c] = meas[c].max(0.0) + cap + self.cfg.cap_gain * d.max(0.0);
            lo[c] = meas[c].min(0.0) - cap - self.cfg.cap_gain * (-d).max(0.0);
        }
        (lo, hi)
    }

    /// Is the preview at sender time `t` within the tolerances of the measured motion, both
    /// now and filtered (a preview off by a steady factor or offset passes the instantaneous
    /// check on small motions but not the filtered one)? Updates the filters.
    fn consistent(&mut self, t: f64, m: &VehicleMotion) -> bool {
        let p = self.at(t);
        let meas = measured_channels(m);
        let g = self.dt / (self.cfg.filter_s + self.dt);
        for c in 0..6 {
            self.lp_err[c] += g * (p[c] - meas[c] - self.lp_err[c]);
            self.lp_meas[c] += g * (meas[c] - self.lp_meas[c]);
        }
        let c = &self.cfg;
        (0..6).all(|i| {
            let (tol, rel, avg_tol) = if i < 3 {
                (c.tol_f, c.rel_f, c.avg_tol_f)
            } else {
                (c.tol_w, c.rel_w, c.avg_tol_w)
            };
            (p[i] - meas[i]).abs() <= tol + rel * meas[i].abs()
                && self.lp_err[i].abs() <= avg_tol + c.avg_rel * self.lp_meas[i].abs()
        })
    }
}

/// The measured motion as preview channels: acceleration without gravity, angular velocity.
fn measured_channels(m: &VehicleMotion) -> [f64; 6] {
    let a = m.specific_force - Vector3::new(0.0, 0.0, G);
    let w = m.angular_velocity;
    [a.x, a.y, a.z, w.x, w.y, w.z]
}

/// Builds the previews a host would send from a drive it knows in advance (`washout send
/// --preview-s`, `washout run --preview-s`): at sender time `t`, `count` samples of `source` at
/// `t + shift_s + i · interval`, each scaled by `scale` (a shift or a scale other than 0 and 1
/// makes a deliberately wrong preview, for tests). No allocation after [`PreviewMaker::new`].
#[derive(Debug, Clone)]
pub struct PreviewMaker {
    source: washout_scenario::VehicleTrace,
    interval: f64,
    count: usize,
    shift_s: f64,
    scale: f64,
    /// A lie: `lie_surge` added to the surge of every sample from `lie_ahead_s` ahead on.
    lie_surge: f64,
    lie_ahead_s: f64,
    buf: Vec<[f64; 6]>,
}

impl PreviewMaker {
    /// `window_s` of preview (0 < window ≤ 30 s) in [`MAX_SAMPLES`] − 1 intervals at most and no
    /// finer than 0.02 s.
    pub fn new(
        source: washout_scenario::VehicleTrace,
        window_s: f64,
        shift_s: f64,
        scale: f64,
    ) -> Result<PreviewMaker, PreviewConfigError> {
        if !(window_s.is_finite() && window_s > 0.0 && window_s <= 30.0) {
            return Err(PreviewConfigError::Setting {
                name: "preview_s",
                value: window_s,
                limit: "must lie in (0, 30] s",
            });
        }
        for (name, value) in [("preview_shift_s", shift_s), ("preview_scale", scale)] {
            if !(value.is_finite() && value.abs() <= 30.0) {
                return Err(PreviewConfigError::Setting {
                    name,
                    value,
                    limit: "must be finite, |x| <= 30",
                });
            }
        }
        if source.is_empty() {
            return Err(PreviewConfigError::Setting {
                name: "preview source samples",
                value: 0.0,
                limit: "needs at least one sample",
            });
        }
        let interval = (window_s / (MAX_SAMPLES - 1) as f64).max(0.02);
        let count = (window_s / interval).round() as usize + 1;
        Ok(PreviewMaker {
            source,
            interval,
            count: count.min(MAX_SAMPLES),
            shift_s,
            scale,
            lie_surge: 0.0,
            lie_ahead_s: 0.0,
            buf: vec![[0.0; 6]; MAX_SAMPLES],
        })
    }

    /// Make every preview lie (for tests of the channel's defences): `surge` m/s² added to the
    /// surge (x) of every sample `ahead_s` or more ahead of the preview's start, a motion that
    /// the drive never delivers. `surge` in [−50, 50] m/s², `ahead_s` in [0, 30] s.
    pub fn with_lie(
        mut self,
        ahead_s: f64,
        surge: f64,
    ) -> Result<PreviewMaker, PreviewConfigError> {
        if !(surge.is_finite() && surge.abs() <= MAX_ACCEL) {
            return Err(PreviewConfigError::Setting {
                name: "preview_lie_surge",
                value: surge,
                limit: "must lie in [-50, 50] m/s²",
            });
        }
        if !(ahead_s.is_finite() && (0.0..=30.0).contains(&ahead_s)) {
            return Err(PreviewConfigError::Setting {
                name: "preview_lie_ahead_s",
                value: ahead_s,
                limit: "must lie in [0, 30] s",
            });
        }
        self.lie_surge = surge;
        self.lie_ahead_s = ahead_s;
        Ok(self)
    }

    /// The sample interval, s.
    pub fn interval(&self) -> f64 {
        self.interval
    }

    /// The preview at sender time `t` (the source's own time axis, from 0).
    pub fn at(&mut self, t: f64) -> PreviewFrame<'_> {
        self.frame(t, t)
    }

    /// The preview stamped with sender time `t0` of the source from its time `source_t` (a
    /// looping sender whose clock runs on while the drive restarts).
    pub fn frame(&mut self, t0: f64, source_t: f64) -> PreviewFrame<'_> {
        let t = source_t;
        let tr = &self.source;
        let n = tr.len();
        for i in 0..self.count {
            let x = ((t + self.shift_s + i as f64 * self.interval) / tr.dt).max(0.0);
            let k = (x.floor() as usize).min(n - 1);
            let l = (k + 1).min(n - 1);
            let w = (x - k as f64).clamp(0.0, 1.0);
            for c in 0..3 {
                let a = tr.accel[k][c] + w * (tr.accel[l][c] - tr.accel[k][c]);
                let o = tr.omega[k][c] + w * (tr.omega[l][c] - tr.omega[k][c]);
                self.buf[i][c] = (self.scale * a).clamp(-MAX_ACCEL, MAX_ACCEL);
                self.buf[i][3 + c] = (self.scale * o).clamp(-MAX_OMEGA, MAX_OMEGA);
            }
            if self.lie_surge != 0.0 && i as f64 * self.interval >= self.lie_ahead_s - 1e-9 {
                self.buf[i][0] = (self.buf[i][0] + self.lie_surge).clamp(-MAX_ACCEL, MAX_ACCEL);
            }
        }
        PreviewFrame {
            t0,
            interval: self.interval,
            samples: &self.buf[..self.count],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.01;

    /// Offer `samples` from `t0` every `interval` (sender's clock) at local time `local`; the
    /// frame must be accepted.
    fn offer(ch: &mut PreviewChannel, t0: f64, interval: f64, samples: &[[f64; 6]], local: f64) {
        ch.offer(
            &PreviewFrame {
                t0,
                interval,
                samples,
            },
            local,
        )
        .unwrap();
    }

    fn motion(ax: f64, wz: f64) -> VehicleMotion {
        VehicleMotion::from_acceleration(Vector3::new(ax, 0.0, 0.0), Vector3::new(0.0, 0.0, wz))
    }

    /// A ramp `ax(t) = t` (m/s² per s) sampled every 0.1 s from `t0`.
    fn ramp(t0: f64, n: usize) -> Vec<[f64; 6]> {
        (0..n)
            .map(|i| [t0 + 0.1 * i as f64, 0.0, 0.0, 0.0, 0.0, 0.0])
            .collect()
    }

    fn channel() -> PreviewChannel {
        PreviewChannel::new(PreviewConfig::default(), DT, 1.0).unwrap()
    }

    /// Time alignment: element i is the preview at sender time now + (i + 1) dt, interpolated
    /// between samples, whatever the preview's start and the local clock.
    #[test]
    fn the_preview_is_resampled_at_the_senders_time() {
        let mut ch = PreviewChannel::new(
            PreviewConfig {
                settle_s: 0.0,
                blend_s: DT,
                ..PreviewConfig::default()
            },
            DT,
            1.0,
        )
        .unwrap();
        let s = ramp(10.0, 30); // sender times 10.0 .. 12.9, ax = t
        offer(&mut ch, 10.0, 0.1, &s, 500.0);
        // The sender is at 10.237 s; the local clock reads 500.05 s (a different epoch).
        let tick = ch.tick(Some(10.237), 500.05, &motion(10.237, 0.0));
        assert_eq!(tick.state, PreviewState::Used);
        assert_eq!(tick.weight, 1.0);
        assert_eq!(tick.preview.len(), 100);
        for (i, m) in tick.preview.iter().enumerate() {
            let t = (10.237 + (i + 1) as f64 * DT).min(12.9);
            assert!((m.specific_force.x - t).abs() < 1e-9, "element {i}");
        }
    }

    /// Staleness: a preview older than the timeout, or not covering the sender's time, is not
    /// used; the weight falls by dt / blend_s per tick (no jump) and the last preview is still
    /// resampled while it falls.
    #[test]
    fn a_stale_preview_fades_out_without_a_jump() {
        // A settling time of 0.2 s (the default is 0.5 s), so the weight rises within 0.4 s.
        let cfg = PreviewConfig {
            settle_s: 0.2,
            ..PreviewConfig::default()
        };
        let mut ch = PreviewChannel::new(cfg, DT, 1.0).unwrap();
        let s = ramp(0.0, 30);
        offer(&mut ch, 0.0, 0.1, &s, 0.0);
        // Consistent from the start: settling for 0.2 s, then the weight rises 1/30 per tick.
        let mut prev = 0.0;
        let mut t = 0.0;
        for k in 0..40 {
            t = k as f64 * DT;
            if k % 10 == 0 {
                // Re-sent every 0.1 s (the same prediction).
                offer(&mut ch, 0.0, 0.1, &s, t);
            }
            let tick = ch.tick(Some(t), t, &motion(t, 0.0));
            if t < 0.2 - 1e-9 {
                assert_eq!(tick.state, PreviewState::Settling, "tick {k}");
            } else if t > 0.2 + 1e-9 {
                assert_eq!(tick.state, PreviewState::Used, "tick {k}");
            }
            assert!(tick.weight - prev <= DT / 0.3 + 1e-12);
            prev = tick.weight;
        }
        assert!(prev > 0.5 && prev < 1.0, "{prev}");
        // The same preview once more at t, then nothing: stale 0.25 s later (local time).
        let offered = t;
        offer(&mut ch, 0.0, 0.1, &s, offered);
        let mut stale_at = None;
        for k in 40..240 {
            t = k as f64 * DT;
            let tick = ch.tick(Some(t), t, &motion(t, 0.0));
            if tick.state == PreviewState::Stale && stale_at.is_none() {
                stale_at = Some(t);
            }
            assert!(prev - tick.weight <= DT / 0.3 + 1e-12, "tick {k}: a jump");
            if tick.weight > 0.0 {
                assert_eq!(tick.preview.len(), 100);
            }
            prev = tick.weight;
        }
        let at = stale_at.expect("goes stale");
        assert!((at - offered - 0.25).abs() <= 1.5 * DT, "stale at {at}");
        assert_eq!(prev, 0.0);
        assert!(ch.counters().stale_ticks > 150);
        // A fresh preview wholly in the past (the sender's time beyond its end) is stale too.
        offer(&mut ch, 0.0, 0.1, &s, t);
        assert_eq!(
            ch.tick(Some(5.0), t, &motion(5.0, 0.0)).state,
            PreviewState::Stale
        );
        // An unknown sender time: no preview at all.
        let tick = ch.tick(None, t, &motion(0.0, 0.0));
        assert!(tick.preview.is_empty());
        assert_eq!(tick.weight, 0.0);
    }

    /// A preview that disagrees with what then happens: the host predicts braking that does not
    /// come. While its present agrees it is used; once the measured motion departs from it by
    /// more than the tolerance it is dropped (weight falling, no jump), and it is used again
    /// only after agreeing for settle_s.
    #[test]
    fn a_preview_that_disagrees_with_what_happens_is_dropped() {
        let mut ch = PreviewChannel::new(
            PreviewConfig {
                settle_s: 0.0,
                ..PreviewConfig::default()
            },
            DT,
            1.0,
        )
        .unwrap();
        // Predicted: ax = 0 until 0.5 s, then −4 m/s² (braking); re-sent every 50 ms.
        let predicted = |t: f64| if t < 0.495 { 0.0 } else { -4.0 };
        let mut buf = vec![[0.0; 6]; 21];
        let mut weights = Vec::new();
        let mut states = Vec::new();
        for k in 0..150 {
            let t = k as f64 * DT;
            if k % 5 == 0 {
                for (i, s) in buf.iter_mut().enumerate() {
                    s[0] = predicted(t + 0.05 * i as f64);
                }
                offer(&mut ch, t, 0.05, &buf, t);
            }
            // What happens: no braking at all.
            let tick = ch.tick(Some(t), t, &motion(0.0, 0.0));
            weights.push(tick.weight);
            states.push(tick.state);
        }
        // Used before 0.5 s (anticipating), inconsistent from 0.5 s on.
        assert_eq!(states[40], PreviewState::Used);
        assert!(weights[45] > 0.99, "{}", weights[45]);
        assert!(states[50..]
            .iter()
            .all(|s| *s == PreviewState::Inconsistent));
        assert_eq!(*weights.last().unwrap(), 0.0);
        for w in weights.windows(2) {
            assert!((w[1] - w[0]).abs() <= DT / 0.3 + 1e-12);
        }
        assert!(ch.counters().inconsistent_ticks >= 100);
        // A relative tolerance: a preview 10 % off a large value is consistent, 40 % is not.
        let mut ch = channel();
        let s = [[5.5, 0.0, 0.0, 0.0, 0.0, 0.0]; 3];
        offer(&mut ch, 0.0, 0.1, &s, 0.0);
        assert_eq!(
            ch.tick(Some(0.0), 0.0, &motion(5.0, 0.0)).state,
            PreviewState::Settling
        );
        let s = [[7.0, 0.0, 0.0, 0.0, 0.0, 0.0]; 3];
        offer(&mut ch, 0.0, 0.1, &s, 0.0);
        assert_eq!(
            ch.tick(Some(0.0), 0.0, &motion(5.0, 0.0)).state,
            PreviewState::Inconsistent
        );
    }

    #[test]
    fn bad_previews_are_refused_and_counted() {
        let mut ch = channel();
        let ok = [[0.0; 6]; 4];
        fn bad(samples: &[[f64; 6]], t0: f64, interval: f64) -> PreviewFrame<'_> {
            PreviewFrame {
                t0,
                interval,
                samples,
            }
        }
        let mut nan = ok;
        nan[2][4] = f64::NAN;
        let mut big = ok;
        big[1][0] = 60.0;
        let too_many = vec![[0.0; 6]; MAX_SAMPLES + 1];
        assert_eq!(
            ch.offer(&bad(&[], 0.0, 0.1), 0.0),
            Err(PreviewReject::Count)
        );
        assert_eq!(
            ch.offer(&bad(&too_many, 0.0, 0.1), 0.0),
            Err(PreviewReject::Count)
        );
        assert_eq!(ch.offer(&bad(&ok, 0.0, 0.0), 0.0), Err(PreviewReject::Time));
        assert_eq!(
            ch.offer(&bad(&ok, f64::NAN, 0.1), 0.0),
            Err(PreviewReject::Time)
        );
        assert_eq!(
            ch.offer(&bad(&nan, 0.0, 0.1), 0.0),
            Err(PreviewReject::NonFinite)
        );
        assert_eq!(
            ch.offer(&bad(&big, 0.0, 0.1), 0.0),
            Err(PreviewReject::OutOfRange)
        );
        assert_eq!(ch.counters().rejected, 6);
        assert_eq!(
            ch.tick(Some(0.0), 0.0, &motion(0.0, 0.0)).state,
            PreviewState::None
        );
        assert!(PreviewChannel::new(PreviewConfig::default(), DT, f64::NAN).is_err());
        let e = PreviewChannel::new(
            PreviewConfig {
                blend_s: 0.0,
                ..PreviewConfig::default()
            },
            DT,
            2.0,
        )
        .unwrap_err();
        assert!(e.to_string().contains("blend_s = 0"), "{e}");
    }

    #[test]
    fn the_maker_samples_the_drive_ahead_with_shift_and_scale() {
        let mut tr = washout_scenario::VehicleTrace::zeros(0.01, 500);
        for k in 0..500 {
            tr.accel[k][1] = 0.01 * k as f64; // ay = t
        }
        let mut m = PreviewMaker::new(tr.clone(), 2.0, 0.0, 1.0).unwrap();
        assert!((m.interval() - 0.02).abs() < 1e-12);
        let f = m.at(1.0);
        assert_eq!(f.samples.len(), 101);
        assert!((f.samples[50][1] - 2.0).abs() < 1e-9);
        // Past the drive's end the last sample is held.
        assert!((f.samples[100][1] - 3.0).abs() < 1e-9);
        let mut wrong = PreviewMaker::new(tr, 2.0, 0.5, 1.5).unwrap();
        let f = wrong.at(1.0);
        assert!((f.samples[0][1] - 1.5 * 1.5).abs() < 1e-9);
        assert_eq!(f.t0, 1.0);
    }
    /// A preview scaled by 1.5 on a steady 1 m/s² passes the instantaneous check (0.5 ≤ 0.3 +
    /// 0.2 · 1) but not the filtered one, and is dropped within about a filter time constant.
    #[test]
    fn a_steadily_scaled_preview_is_dropped_by_the_filtered_check() {
        // The filtered check alone (no promises kept).
        let mut ch = PreviewChannel::new(
            PreviewConfig {
                promise_ahead_s: [0.0; PROMISE_OFFSETS],
                ..PreviewConfig::default()
            },
            DT,
            1.0,
        )
        .unwrap();
        let s = [[1.5, 0.0, 0.0, 0.0, 0.0, 0.0]; 101];
        let mut first_inconsistent = None;
        for k in 0..200 {
            let t = k as f64 * DT;
            if k % 5 == 0 {
                offer(&mut ch, t, 0.02, &s, t);
            }
            let tick = ch.tick(Some(t), t, &motion(1.0, 0.0));
            if tick.state == PreviewState::Inconsistent && first_inconsistent.is_none() {
                first_inconsistent = Some(t);
            }
        }
        let at = first_inconsistent.expect("dropped");
        // lp_err = 0.5 (1 − e^{−t/τ}) exceeds 0.1 + 0.1 lp_meas = 0.1 + 0.1 (1 − e^{−t/τ}) when
        // 0.4 (1 − e^{−t/τ}) > 0.1: t > τ ln(4/3) = 0.144 s (discrete filter: a tick or two more).
        assert!((at - 0.144).abs() < 0.03, "{at}");
        assert_eq!(ch.weight(), 0.0);
    }

    /// After a disagreement the preview settles for `settle_s` plus `distrust_gain` times the
    /// time it disagreed (decaying by `1 - dt/10 s` per agreeing tick): a preview that says
    /// ax = 3 m/s² while the vehicle holds 0 for 0.3 s, then agrees, is used again only after
    /// the longer settling (computed here tick by tick from the counted disagreement), and
    /// without the gain after `settle_s`.
    #[test]
    fn a_preview_that_disagreed_settles_longer() {
        let mut first_used = Vec::new();
        for gain in [0.0, 2.0] {
            // The check of the present alone (no promises kept, see the tests below for those).
            let cfg = PreviewConfig {
                distrust_gain: gain,
                promise_ahead_s: [0.0; PROMISE_OFFSETS],
                ..PreviewConfig::default()
            };
            let mut ch = PreviewChannel::new(cfg, DT, 1.0).unwrap();
            let (mut inconsistent, mut last_bad, mut used) = (0, None, None);
            for k in 0..600usize {
                let t = k as f64 * DT;
                let wrong = (100..130).contains(&k);
                let buf = vec![[if wrong { 3.0 } else { 0.0 }, 0.0, 0.0, 0.0, 0.0, 0.0]; 21];
                offer(&mut ch, t, 0.05, &buf, t);
                let tick = ch.tick(Some(t), t, &motion(0.0, 0.0));
                if tick.state == PreviewState::Inconsistent {
                    inconsistent += 1;
                    last_bad = Some(k);
                } else if tick.state == PreviewState::Used && last_bad.is_some() && used.is_none() {
                    used = Some(k);
                }
            }
            let (last_bad, used) = (last_bad.unwrap(), used.unwrap());
            assert!(inconsistent >= 30, "{inconsistent}");
            // The expected first tick: consistent from `c`, used at the first k with
            // (k - c) dt >= settle_s + gain * distrust(k).
            let c = last_bad + 1;
            let mut distrust = inconsistent as f64 * DT;
            let mut k = c;
            loop {
                distrust *= 1.0 - DT / 10.0;
                if (k - c) as f64 * DT >= cfg.settle_s + gain * distrust - 1e-12 {
                    break;
                }
                k += 1;
            }
            assert!(
                used.abs_diff(k) <= 1,
                "gain {gain}: used at {used}, expected {k}"
            );
            first_used.push(used - c);
        }
        // Without the gain: settle_s (0.5 s = 50 ticks); with it about 2 x 30 ticks more.
        let settle = (PreviewConfig::default().settle_s / DT).round() as usize;
        assert_eq!(settle, 50);
        assert!(
            (settle - 1..=settle + 1).contains(&first_used[0]),
            "{first_used:?}"
        );
        assert!(first_used[1] >= first_used[0] + 55, "{first_used:?}");
    }

    /// A lying preview: every preview (2 s, re-sent every 50 ms) shows the vehicle at rest now
    /// and +5 m/s² surge from 0.3 s ahead on; the vehicle stays at rest. Its present agrees, so
    /// it settles; the first promise it cannot keep is the one 0.5 s ahead (its window
    /// `[0.4, 0.6]` s ahead lies wholly in the lie; the 0.25 s one spans the lie's start, the
    /// 0.1 s one precedes it), made at 0 s and due at 0.5 s, the tick on which the 0.5 s
    /// settling would have ended: the preview is never used. From then on every due 0.5 s
    /// promise (from 1.0 s also every 1.0 s one) is broken. Once it stops lying it is used
    /// again only after its last broken promise (the 1.0 s one of its last lying tick) plus
    /// `recover_s` and the distrust term.
    #[test]
    fn a_promise_that_never_arrives_is_flagged_and_the_preview_dropped() {
        let mut ch = channel();
        let lie = |ahead: f64| if ahead >= 0.3 - 1e-9 { 5.0 } else { 0.0 };
        let mut buf = vec![[0.0; 6]; 101];
        let (mut states, mut weights) = (Vec::new(), Vec::new());
        let lying = 300;
        for k in 0..900usize {
            let t = k as f64 * DT;
            if k % 5 == 0 {
                for (i, s) in buf.iter_mut().enumerate() {
                    s[0] = if k < lying { lie(0.02 * i as f64) } else { 0.0 };
                }
                offer(&mut ch, t, 0.02, &buf, t);
            }
            let tick = ch.tick(Some(t), t, &motion(0.0, 0.0));
            states.push(tick.state);
            weights.push(tick.weight);
            if k == lying - 1 {
                // Hand-counted: promises due by tick 299 at 0.1 / 0.25 / 0.5 / 1.0 s (10, 25,
                // 50, 100 ticks): made on ticks 0..=289, 0..=274, 0..=249, 0..=199.
                let c = ch.counters();
                assert_eq!(c.promises_checked, 290 + 275 + 250 + 200);
                assert_eq!(c.broken_promises, 250 + 200);
                assert_eq!(c.inconsistent_ticks, 250);
                assert_eq!(c.used_ticks, 0);
            }
        }
        assert!(states[..50].iter().all(|s| *s == PreviewState::Settling));
        assert!(states[50..400]
            .iter()
            .all(|s| *s == PreviewState::Inconsistent));
        assert!(weights[..400].iter().all(|w| *w == 0.0));
        // The last lying 1.0 s promise (made on tick 299) is due on tick 399; consistent from
        // tick 400 on, used once recover_s (1.0 s) plus 0.5 times the distrust (350 ticks of
        // disagreement, decaying by 1 − dt/10 s per agreeing tick) have passed.
        let cfg = PreviewConfig::default();
        let mut distrust = 350.0 * DT;
        let mut k = 400usize;
        loop {
            distrust *= 1.0 - DT / 10.0;
            if (k - 400) as f64 * DT >= cfg.recover_s + cfg.distrust_gain * distrust - 1e-12 {
                break;
            }
            k += 1;
        }
        let used = states
            .iter()
            .position(|s| *s == PreviewState::Used)
            .unwrap();
        assert!(used.abs_diff(k) <= 1, "used at {used}, expected {k}");
        assert!(states[400..used]
            .iter()
            .all(|s| *s == PreviewState::Settling));
        // Longer than recover_s alone: the distrust adds about 1.4 s.
        assert!(used - 400 > 200, "{used}");
        // The lying promises due after tick 299: 0.5 s ones until tick 349, 1.0 s ones until 399.
        assert_eq!(ch.counters().broken_promises, 250 + 200 + 50 + 100);
    }

    /// A truthful preview on a sender clock 1000 s ahead of the local one, 40 ms late (it shows
    /// the drive 40 ms behind), of a braking ramp (0 to −6 m/s² at 5 m/s³ from 1 s, then held)
    /// keeps every promise: the measured value lies within the range the preview spanned
    /// over ±0.1 s about each due time. Used from the end of the settling on; every promise
    /// that came due was checked.
    #[test]
    fn a_truthful_shifted_preview_keeps_its_promises() {
        let mut ch = channel();
        let drive = |t: f64| -(5.0 * (t - 1.0)).clamp(0.0, 6.0);
        let epoch = 1000.0;
        let mut buf = vec![[0.0; 6]; 101];
        let mut first_used = None;
        for k in 0..500usize {
            let t = k as f64 * DT;
            if k % 5 == 0 {
                for (i, s) in buf.iter_mut().enumerate() {
                    s[0] = drive(t - 0.04 + 0.02 * i as f64);
                }
                offer(&mut ch, epoch + t, 0.02, &buf, t);
            }
            let tick = ch.tick(Some(epoch + t), t, &motion(drive(t), 0.0));
            assert_ne!(tick.state, PreviewState::Inconsistent, "tick {k}");
            if tick.state == PreviewState::Used && first_used.is_none() {
                first_used = Some(k);
            }
        }
        let c = ch.counters();
        assert_eq!(c.broken_promises, 0);
        assert_eq!(c.inconsistent_ticks, 0);
        // Due by tick 499: made on ticks 0..=489, 0..=474, 0..=449, 0..=399.
        assert_eq!(c.promises_checked, 490 + 475 + 450 + 400);
        assert_eq!(first_used, Some(50));
        assert_eq!(c.used_ticks, 450);
    }

    /// The cap: the preview given to the MPC stays within the span between the measured value
    /// and zero widened by `cap_f` (here on every sample, with promises off and no settling, so
    /// the weight is 1 at once), and the bound grows by `cap_gain` times the measured motion's departure from
    /// its low-pass, computed here by hand.
    #[test]
    fn the_cap_bounds_what_the_motion_has_not_confirmed() {
        let cfg = PreviewConfig {
            settle_s: 0.0,
            blend_s: DT,
            promise_ahead_s: [0.0; PROMISE_OFFSETS],
            cap_after_s: 0.0,
            ..PreviewConfig::default()
        };
        let mut ch = PreviewChannel::new(cfg, DT, 1.0).unwrap();
        // +5 m/s² surge and 0.5 rad/s yaw from 0.3 s ahead; now at rest.
        let s: Vec<[f64; 6]> = (0..51)
            .map(|i| {
                if i >= 15 {
                    [5.0, 0.0, 0.0, 0.0, 0.0, 0.5]
                } else {
                    [0.0; 6]
                }
            })
            .collect();
        let max = |tick: &PreviewTick<'_>| {
            tick.preview.iter().fold((0.0f64, 0.0f64), |(f, w), m| {
                (f.max(m.specific_force.x), w.max(m.angular_velocity.z))
            })
        };
        offer(&mut ch, 0.0, 0.02, &s, 0.0);
        let tick = ch.tick(Some(0.0), 0.0, &motion(0.0, 0.0));
        assert_eq!(tick.state, PreviewState::Used);
        assert_eq!(tick.weight, 1.0);
        let (f, w) = max(&tick);
        assert!((f - cfg.cap_f).abs() < 1e-12, "{f}");
        assert!((w - cfg.cap_w).abs() < 1e-12, "{w}");
        assert_eq!(ch.counters().limited_ticks, 1);
        // The vehicle starts to move: ax 1 m/s² now (the preview agrees now). The low-pass
        // (gain g = dt / (confirm_s + dt)) went 0 → g · 1 this tick: the bound is
        // 1 + cap_f + cap_gain · (1 − g).
        let s2: Vec<[f64; 6]> = s
            .iter()
            .map(|x| [x[0].max(1.0), 0.0, 0.0, 0.0, 0.0, 0.0])
            .collect();
        offer(&mut ch, DT, 0.02, &s2, DT);
        let tick = ch.tick(Some(DT), DT, &motion(1.0, 0.0));
        let g = DT / (cfg.confirm_s + DT);
        let (f, _) = max(&tick);
        let bound = 1.0 + cfg.cap_f + cfg.cap_gain * (1.0 - g);
        assert!((f - bound).abs() < 1e-9, "{f} vs {bound}");
        // A preview of the motion ending (towards zero) is never limited: braking at −4 m/s²
        // predicted to end, 0 from 0.3 s ahead.
        let mut ch = PreviewChannel::new(cfg, DT, 1.0).unwrap();
        let s3: Vec<[f64; 6]> = (0..51)
            .map(|i| [if i >= 15 { 0.0 } else { -4.0 }, 0.0, 0.0, 0.0, 0.0, 0.0])
            .collect();
        offer(&mut ch, 0.0, 0.02, &s3, 0.0);
        let tick = ch.tick(Some(0.0), 0.0, &motion(-4.0, 0.0));
        assert_eq!(tick.state, PreviewState::Used);
        let top = tick
            .preview
            .iter()
            .map(|m| m.specific_force.x)
            .fold(f64::MIN, f64::max);
        assert_eq!(top, 0.0);
        assert_eq!(ch.counters().limited_ticks, 0);
    }
}
