//! [`Recorder`]: an [`Actuator`] that writes every setpoint and feedback sample to CSV, either
//! wrapping another backend or standing alone in front of an [`IdealRig`].
//!
//! # CSV format
//!
//! One header line, then one row per [`poll`](Actuator::poll):
//!
//! ```text
//! t,wall_t,state,sp_v1,...,sp_v6,sp_dv1,...,sp_dv6,fb_v1,...,fb_v6,faults
//! ```
//!
//! * `t` — nominal time of the sample, s: the sum of the `dt` passed to `poll` so far;
//! * `wall_t` — monotonic wall-clock time of the sample, s since the recorder was created
//!   (from [`Instant`], microsecond resolution): a stall of the process shows as a jump here
//!   while `t` advances by the nominal tick;
//! * `state` — [`RigState::name`] of the feedback, or `error` when `poll` failed (then the
//!   `fb_v*` columns are `NaN` and `faults` is 0);
//! * `sp_v1..6` — the latest setpoint sent before this poll, piston displacements, m;
//! * `sp_dv1..6` — its velocity feed-forward, m/s;
//! * `fb_v1..6` — measured displacements, m;
//! * `faults` — latched fault bits ([`Faults`]) as a decimal integer.
//!
//! Numbers other than `wall_t` are written with Rust's shortest round-trip formatting, so they
//! read back exactly.
//!
//! # Surviving a crash
//!
//! Each row is formatted into a fixed buffer ([`ROW_MAX`] bytes, enough for the longest
//! possible row) and appended to a fixed pending buffer that holds complete rows only; the
//! pending rows go to the file with one `write_all` at least every [`FLUSH_PERIOD`] of the
//! recorder's own (wall-clock) time, and before the pending buffer would overflow. The file
//! therefore only ever receives whole rows, and a process killed at any moment loses at most
//! the rows of the last [`FLUSH_PERIOD`] (plus one tick); what reached the file is in the
//! operating system's hands. Nothing is allocated per row.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use nalgebra::Vector6;
use washout_kinematics::{FkOptions, Platform, Pose, LEGS};

use crate::{Actuator, Faults, Feedback, RigError, RigState, Setpoint};

/// The CSV header written by [`Recorder`].
pub const CSV_HEADER: &str = "t,wall_t,state,sp_v1,sp_v2,sp_v3,sp_v4,sp_v5,sp_v6,sp_dv1,sp_dv2,sp_dv3,sp_dv4,sp_dv5,sp_dv6,fb_v1,fb_v2,fb_v3,fb_v4,fb_v5,fb_v6,faults";

/// Longest row, bytes: 20 numbers of at most 330 characters each (the longest `f64` in Rust's
/// positional formatting, sign included, is 327), commas, the state name, the faults and the
/// newline.
pub const ROW_MAX: usize = 8192;
/// Pending rows go to the file at least this often (recorder's wall-clock time).
pub const FLUSH_PERIOD: Duration = Duration::from_millis(50);
/// Capacity of the pending buffer, bytes.
const PENDING_MAX: usize = 1 << 16;

/// A perfect rig: engages and parks at once, its displacements equal the latest setpoint while
/// engaged and neutral otherwise. For dry runs (`record:FILE`).
#[derive(Debug, Clone)]
pub struct IdealRig {
    platform: Platform,
    state: RigState,
    displacement: Vector6<f64>,
    guess: Pose,
}

impl IdealRig {
    /// A parked ideal rig for `platform`.
    pub fn new(platform: &Platform) -> IdealRig {
        IdealRig {
            platform: platform.clone(),
            state: RigState::Parked,
            displacement: Vector6::zeros(),
            guess: Pose::NEUTRAL,
        }
    }
}

impl Actuator for IdealRig {
    fn name(&self) -> &'static str {
        "ideal"
    }
    fn engage(&mut self) -> Result<(), RigError> {
        self.state = RigState::Engaged;
        Ok(())
    }
    fn park(&mut self) -> Result<(), RigError> {
        self.state = RigState::Parked;
        self.displacement = Vector6::zeros();
        Ok(())
    }
    fn reset(&mut self) -> Result<(), RigError> {
        Err(RigError::InvalidTransition {
            request: "reset",
            state: self.state,
        })
    }
    fn send(&mut self, setpoint: &Setpoint) -> Result<(), RigError> {
        setpoint.check_finite()?;
        setpoint.check_range(self.platform.stroke_min, self.platform.stroke_max)?;
        if self.state == RigState::Engaged {
            self.displacement = setpoint.displacement;
        }
        Ok(())
    }
    fn poll(&mut self, dt: f64) -> Result<Feedback, RigError> {
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(RigError::BadTimeStep {
                dt,
                max: f64::INFINITY,
            });
        }
        let opts = FkOptions {
            max_iterations: 30,
            tolerance: 1e-9,
        };
        let pose = self
            .platform
            .forward_kinematics(&self.displacement, &self.guess, &opts)
            .ok()
            .map(|s| s.pose);
        if let Some(p) = pose {
            self.guess = p;
        }
        Ok(Feedback {
            state: self.state,
            displacement: self.displacement,
            pose,
            faults: Faults::NONE,
            fresh: true,
        })
    }
    fn state(&self) -> RigState {
        self.state
    }
}

/// CSV-recording backend (see the module documentation for the format).
pub struct Recorder {
    inner: Box<dyn Actuator>,
    sink: Sink,
    path: PathBuf,
    t: f64,
    start: Instant,
    last: Setpoint,
    rows: u64,
    /// One row being formatted.
    row: Box<[u8; ROW_MAX]>,
}

/// The file and its complete rows not yet written (written when dropped).
struct Sink {
    file: File,
    /// Capacity [`PENDING_MAX`], never grown.
    pending: Vec<u8>,
    last_flush: Instant,
}

impl Sink {
    fn write_pending(&mut self, now: Instant) -> std::io::Result<()> {
        self.last_flush = now;
        if self.pending.is_empty() {
            return Ok(());
        }
        // Whole rows only; on failure they are dropped rather than retried as a torn tail.
        let result = self.file.write_all(&self.pending);
        self.pending.clear();
        result
    }
}

impl Drop for Sink {
    fn drop(&mut self) {
        let _ = self.write_pending(Instant::now());
    }
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("inner", &self.inner.name())
            .field("path", &self.path)
            .field("t", &self.t)
            .field("rows", &self.rows)
            .field("pending_bytes", &self.sink.pending.len())
            .finish()
    }
}

impl Recorder {
    /// Record everything passing to and from `inner` into a new CSV file at `path`
    /// (created or truncated; the header is written at once). The wall-clock column counts
    /// from here.
    pub fn new(inner: Box<dyn Actuator>, path: impl AsRef<Path>) -> Result<Recorder, RigError> {
        let path = path.as_ref().to_path_buf();
        let mut file = File::create(&path)
            .map_err(|e| RigError::io(format!("create {}", path.display()), &e))?;
        file.write_all(format!("{CSV_HEADER}\n").as_bytes())
            .map_err(|e| RigError::io(format!("write {}", path.display()), &e))?;
        let now = Instant::now();
        Ok(Recorder {
            inner,
            sink: Sink {
                file,
                pending: Vec::with_capacity(PENDING_MAX),
                last_flush: now,
            },
            path,
            t: 0.0,
            start: now,
            last: Setpoint::NEUTRAL,
            rows: 0,
            row: Box::new([0; ROW_MAX]),
        })
    }

    /// Record in front of an [`IdealRig`] for `platform` (no hardware).
    pub fn standalone(platform: &Platform, path: impl AsRef<Path>) -> Result<Recorder, RigError> {
        Recorder::new(Box::new(IdealRig::new(platform)), path)
    }

    /// The file written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Rows recorded so far (not counting the header), pending ones included.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Write the pending rows to the file now.
    pub fn flush(&mut self) -> Result<(), RigError> {
        self.sink
            .write_pending(Instant::now())
            .map_err(|e| RigError::io(format!("write {}", self.path.display()), &e))
    }

    /// Flush and hand back the wrapped backend.
    pub fn into_inner(mut self) -> Result<Box<dyn Actuator>, RigError> {
        self.flush()?;
        Ok(self.inner)
    }

    /// Format one row into the row buffer; its length.
    fn format_row(
        &mut self,
        wall_t: f64,
        state: &str,
        fb: &Vector6<f64>,
        faults: Faults,
    ) -> std::io::Result<usize> {
        let mut o: &mut [u8] = &mut self.row[..];
        write!(o, "{},{:.6},{}", self.t, wall_t, state)?;
        for i in 0..LEGS {
            write!(o, ",{}", self.last.displacement[i])?;
        }
        for i in 0..LEGS {
            write!(o, ",{}", self.last.velocity[i])?;
        }
        for v in fb.iter() {
            write!(o, ",{v}")?;
        }
        writeln!(o, ",{}", faults.0)?;
        let left = o.len();
        Ok(ROW_MAX - left)
    }

    fn write_row(&mut self, state: &str, fb: &Vector6<f64>, faults: Faults) -> std::io::Result<()> {
        let now = Instant::now();
        let wall_t = now.duration_since(self.start).as_secs_f64();
        let n = self.format_row(wall_t, state, fb, faults)?;
        let sink = &mut self.sink;
        if sink.pending.len() + n > sink.pending.capacity() {
            sink.write_pending(now)?;
        }
        sink.pending.extend_from_slice(&self.row[..n]);
        if now.duration_since(sink.last_flush) >= FLUSH_PERIOD {
            sink.write_pending(now)?;
        }
        Ok(())
    }
}

impl Actuator for Recorder {
    fn name(&self) -> &'static str {
        "record"
    }
    fn engage(&mut self) -> Result<(), RigError> {
        self.inner.engage()
    }
    fn park(&mut self) -> Result<(), RigError> {
        self.inner.park()
    }
    fn reset(&mut self) -> Result<(), RigError> {
        self.inner.reset()
    }
    fn send(&mut self, setpoint: &Setpoint) -> Result<(), RigError> {
        self.last = *setpoint;
        self.inner.send(setpoint)
    }
    fn poll(&mut self, dt: f64) -> Result<Feedback, RigError> {
        let result = self.inner.poll(dt);
        if dt.is_finite() && dt >= 0.0 {
            self.t += dt;
        }
        let written = match &result {
            Ok(fb) => self.write_row(fb.state.name(), &fb.displacement, fb.faults),
            Err(_) => self.write_row("error", &Vector6::repeat(f64::NAN), Faults::NONE),
        };
        self.rows += 1;
        if let Err(e) = written {
            return Err(RigError::io(format!("write {}", self.path.display()), &e));
        }
        result
    }
    fn state(&self) -> RigState {
        self.inner.state()
    }
    fn link_counters(&self) -> Option<crate::LinkCounters> {
        self.inner.link_counters()
    }
}
