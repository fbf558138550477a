//! The limits every motion shares, scenario or recording: the tick rate, the duration and the
//! number of samples.
use std::path::Path;

use crate::error::{ParamError, ScenarioError};
use crate::trace::{compact, MAX_TICKS};

/// Longest accepted scenario or recording, s (2 h).
pub const MAX_DURATION_S: f64 = 7_200.0;

/// Lowest and highest accepted tick rate, Hz.
pub const RATE_RANGE_HZ: (f64, f64) = (1.0, 10_000.0);

/// Refuse a tick rate outside [`RATE_RANGE_HZ`].
pub(crate) fn check_rate(rate_hz: f64) -> Result<(), ParamError> {
    if !rate_ok(rate_hz) {
        return Err(ParamError::new(
            "rate_hz",
            compact(rate_hz),
            format!("must be in [{}, {}] Hz", RATE_RANGE_HZ.0, RATE_RANGE_HZ.1),
        ));
    }
    Ok(())
}

/// Whether `rate_hz` lies in [`RATE_RANGE_HZ`].
pub(crate) fn rate_ok(rate_hz: f64) -> bool {
    rate_hz.is_finite() && rate_hz >= RATE_RANGE_HZ.0 && rate_hz <= RATE_RANGE_HZ.1
}

/// Refuse a motion of `duration_s` at `rate_hz` that is longer than [`MAX_DURATION_S`] or has
/// more than [`MAX_TICKS`] samples; `path` names the file in the error.
pub(crate) fn check_ticks(duration_s: f64, rate_hz: f64, path: &Path) -> Result<(), ScenarioError> {
    if duration_s.is_nan() || duration_s > MAX_DURATION_S {
        return Err(ScenarioError::TooLong {
            path: path.to_path_buf(),
            duration_s: compact(duration_s),
            limit_s: MAX_DURATION_S,
        });
    }
    let ticks = (duration_s * rate_hz + 1e-9).floor() + 1.0;
    if ticks > MAX_TICKS as f64 {
        return Err(ScenarioError::TooManyTicks {
            path: path.to_path_buf(),
            ticks: compact(ticks),
            duration_s: compact(duration_s),
            rate_hz: compact(rate_hz),
            limit: MAX_TICKS,
        });
    }
    Ok(())
}
