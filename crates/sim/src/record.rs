//! The time-series record of an offline run: one [`TickRecord`] per control tick, written as
//! `timeseries.csv` (header = the field names, in field order; values in `{:.6e}`). The struct is
//! the one definition of the columns: their names, their order and their meaning (docs/commands.md,
//! "`washout run`").
use std::path::Path;

use serde::{Deserialize, Serialize, Serializer};

fn sci<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    s.collect_str(&format_args!("{v:.6e}"))
}

macro_rules! tick_record {
    ($(#[doc = $doc:literal] [$($name:ident),+]),* $(,)?) => {
        /// One row of `timeseries.csv` (SI units; see docs/commands.md, "`washout run`", for each column).
        #[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
        pub struct TickRecord {
            $($(#[doc = $doc] #[serde(serialize_with = "sci")] pub $name: f64,)+)*
        }

        impl TickRecord {
            /// The column names, in order.
            pub const COLUMNS: &'static [&'static str] = &[$($(stringify!($name)),+),*];
        }
    };
}

tick_record! {
    /// Time, s.
    [t],
    /// Vehicle acceleration without gravity, vehicle frame, m/s².
    [in_ax, in_ay, in_az],
    /// Vehicle angular velocity, rad/s.
    [in_wx, in_wy, in_wz],
    /// Commanded pose: offset of O2 from neutral, m.
    [x, y, z],
    /// Commanded pose angles (`R = Rz(yaw) Ry(pitch) Rx(roll)`), rad.
    [roll, pitch, yaw],
    /// Piston displacements from neutral by the true inverse kinematics (eq. 6), m.
    [v1, v2, v3, v4, v5, v6],
    /// Specific force felt at the driver's head in the cab, `R^T (a_head - g)`, m/s².
    [sim_fx, sim_fy, sim_fz],
    /// Angular velocity of the cab, cab axes, rad/s.
    [sim_wx, sim_wy, sim_wz],
    /// Vehicle specific force `f = a + (0, 0, G)`, m/s².
    [ref_fx, ref_fy, ref_fz],
    /// Perceived specific force, vehicle (otolith model output).
    [pref_fx, pref_fy, pref_fz],
    /// Perceived specific force, simulator (otolith model output).
    [psim_fx, psim_fy, psim_fz],
    /// Perceived angular velocity, vehicle (canal model output), rad/s.
    [pref_wx, pref_wy, pref_wz],
    /// Perceived angular velocity, simulator (canal model output), rad/s.
    [psim_wx, psim_wy, psim_wz],
    /// Controller compute time of the tick, µs.
    [tick_us],
    /// 1 if the controller fell back on this tick (MPC), else 0.
    [fallback],
    /// Largest fraction of a stroke used by any leg (1 = at a limit).
    [max_stroke_fraction],
    /// Platform rotation rate beyond the vehicle's own, largest axis, deg/s.
    [false_rate_deg_s],
    /// Largest piston speed, m/s.
    [piston_speed_max],
}

impl TickRecord {
    /// The piston displacements `v1 … v6`, m.
    pub fn displacements(&self) -> [f64; 6] {
        [self.v1, self.v2, self.v3, self.v4, self.v5, self.v6]
    }
}

/// Write `timeseries.csv`: the header [`TickRecord::COLUMNS`], one row per tick.
pub fn write_timeseries(path: &Path, rows: &[TickRecord]) -> Result<(), csv::Error> {
    let mut w = csv::Writer::from_path(path)?;
    for r in rows {
        w.serialize(r)?;
    }
    w.flush()?;
    Ok(())
}

/// Read a `timeseries.csv` written by [`write_timeseries`].
pub fn read_timeseries(path: &Path) -> Result<Vec<TickRecord>, csv::Error> {
    csv::Reader::from_path(path)?.deserialize().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_and_values_round_trip() {
        let dir = std::env::temp_dir().join(format!("washout-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("ts.csv");
        let rows = [
            TickRecord {
                t: 0.01,
                psim_fy: -1.25,
                v6: 0.3,
                ..TickRecord::default()
            },
            TickRecord {
                t: 0.02,
                fallback: 1.0,
                ..TickRecord::default()
            },
        ];
        write_timeseries(&path, &rows).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), TickRecord::COLUMNS.join(","));
        let first: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(first.len(), 45);
        assert_eq!(first[0], "1.000000e-2");
        assert_eq!(
            first[TickRecord::COLUMNS
                .iter()
                .position(|c| *c == "psim_fy")
                .unwrap()],
            "-1.250000e0"
        );
        assert_eq!(read_timeseries(&path).unwrap(), rows);
        std::fs::remove_dir_all(&dir).ok();
    }
}
