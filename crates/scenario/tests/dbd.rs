//! The real drives converted from the Driver Behavior Dataset: the converted output against
//! the data set's labels, and the committed CSVs against the converter.
//!
//! The raw data lives outside the repository at `<repo>/../shared/data/driver-behavior-dataset`.
//! When it is missing the tests fail if the environment variable `CI` is set, and otherwise
//! print a skip line. The three trips are read and converted once per test binary.

mod common;

use std::path::PathBuf;
use std::sync::OnceLock;

use common::{convert_once, drives_dir, scenarios_dir};
use washout_scenario::dbd::{self, Conversion, Event, EventKind, Options, Trip};
use washout_scenario::{read_csv, Scenario};

const TRIPS: [&str; 3] = ["17", "20", "21"];

fn data_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../../shared/data/driver-behavior-dataset"
    ))
}

struct Converted {
    name: &'static str,
    trip: Trip,
    conv: Conversion,
}

fn trips() -> Option<&'static [Converted]> {
    static TRIPS_ONCE: OnceLock<Option<Vec<Converted>>> = OnceLock::new();
    convert_once(&TRIPS_ONCE, &data_dir(), |dir| {
        TRIPS
            .iter()
            .map(|&name| {
                let (trip, conv) = dbd::convert_dir(&dir.join(name), &Options::default())
                    .unwrap_or_else(|e| panic!("{e}"));
                Converted { name, trip, conv }
            })
            .collect()
    })
}

macro_rules! trips_or_skip {
    () => {
        match trips() {
            Some(t) => t,
            None => {
                println!(
                    "skipped: no Driver Behavior Dataset at {}",
                    data_dir().display()
                );
                return;
            }
        }
    };
}

fn onset(c: &Converted, e: &Event) -> [f64; 6] {
    dbd::window_mean(&c.conv.trace, e.start_s - 1.0, e.start_s + 1.0).expect("event in the trip")
}

fn full(c: &Converted, e: &Event) -> [f64; 6] {
    dbd::window_mean(&c.conv.trace, e.start_s, e.end_s).expect("event in the trip")
}

#[test]
fn committed_drives_match_the_converter() {
    let trips = trips_or_skip!();
    for c in trips {
        let file = drives_dir().join(format!("real-dbd-{}.csv", c.name));
        let got = read_csv(&file, 50.0).unwrap_or_else(|e| panic!("{e}"));
        let want = &c.conv.trace;
        assert_eq!(
            got.len(),
            want.len(),
            "{}: regenerate with `cargo run --release -- convert-dbd` (see problems/scenarios/README.md)",
            file.display()
        );
        for k in 0..got.len() {
            for (a, b) in got.channels(k).iter().zip(want.channels(k)) {
                assert!(
                    (a - b).abs() <= 0.5e-4 + 1e-9,
                    "{} sample {k}: csv {a} vs converter {b}",
                    file.display()
                );
            }
        }
        // The scenario plays it at 100 Hz from the trip start.
        let sc = Scenario::from_file(&scenarios_dir().join(format!("real-dbd-{}.toml", c.name)))
            .unwrap();
        let tr = sc.sample().unwrap();
        assert_eq!(tr.len(), 2 * got.len() - 1);
        assert!((tr.duration() - got.duration()).abs() < 1e-9);
    }
}

#[test]
fn braking_decelerates_and_acceleration_accelerates_along_x() {
    let trips = trips_or_skip!();
    for c in trips {
        let (mut lat2, mut lon, mut count) = (0.0, 0.0, 0);
        for e in &c.trip.events {
            let Some(sign) = e.kind.longitudinal_sign() else {
                continue;
            };
            let m = onset(c, e);
            println!(
                "trip {} {:22} {:6.1} s: onset ax {:6.2} ay {:6.2} m/s^2; labelled window ax {:6.2}",
                c.name,
                e.kind.label(),
                e.start_s,
                m[0],
                m[1],
                full(c, e)[0]
            );
            assert!(
                sign * m[0] > 0.2,
                "trip {} {} at {} s: ax {}",
                c.name,
                e.kind.label(),
                e.start_s,
                m[0]
            );
            lat2 += m[1] * m[1];
            lon += sign * m[0];
            count += 1;
        }
        if count == 0 {
            continue;
        }
        let ratio = (lat2 / count as f64).sqrt() / (lon / count as f64);
        println!(
            "trip {}: {count} straight events, rms ay / mean |ax| = {ratio:.3}",
            c.name
        );
        assert!(ratio < 0.2, "trip {}: {ratio}", c.name);
    }
}

#[test]
fn turns_yaw_and_accelerate_towards_their_side() {
    let trips = trips_or_skip!();
    let mut seen = 0;
    for c in trips {
        for e in &c.trip.events {
            let sign = match e.kind {
                EventKind::LeftTurn => 1.0,
                EventKind::RightTurn => -1.0,
                _ => continue,
            };
            let (f, o) = (full(c, e), onset(c, e));
            println!(
                "trip {} {:26} {:6.1} s: wz {:6.3} rad/s, ay {:6.2} m/s^2 (onset {:6.2})",
                c.name,
                e.kind.label(),
                e.start_s,
                f[5],
                f[1],
                o[1]
            );
            let what = format!("trip {} {} at {} s", c.name, e.kind.label(), e.start_s);
            assert!(sign * f[5] > 0.05, "{what}: wz {}", f[5]);
            assert!(sign * f[1] > 0.0, "{what}: ay {}", f[1]);
            assert!(sign * o[1] > 0.3, "{what}: onset ay {}", o[1]);
            seen += 1;
        }
    }
    assert_eq!(seen, 12, "trip 20 has six left and six right turns");
}

#[test]
fn lane_changes_go_first_to_their_side_then_back() {
    let trips = trips_or_skip!();
    let mut seen = 0;
    for c in trips {
        let tr = &c.conv.trace;
        for e in &c.trip.events {
            let sign = match e.kind {
                EventKind::LaneChangeLeft => 1.0,
                EventKind::LaneChangeRight => -1.0,
                _ => continue,
            };
            // Extremes of sign * ay in [start - 1, end + 1]: the move towards the side, then
            // the one back.
            let ks: Vec<usize> = (0..tr.len())
                .filter(|&k| tr.t[k] >= e.start_s - 1.0 && tr.t[k] <= e.end_s + 1.0)
                .collect();
            let side = |k: &usize| sign * tr.accel[*k][1];
            let towards = *ks
                .iter()
                .max_by(|a, b| side(a).total_cmp(&side(b)))
                .unwrap();
            let back = *ks
                .iter()
                .min_by(|a, b| side(a).total_cmp(&side(b)))
                .unwrap();
            println!(
                "trip {} {:30} {:6.1} s: ay {:6.2} at {:6.1} s, then {:6.2} at {:6.1} s",
                c.name,
                e.kind.label(),
                e.start_s,
                tr.accel[towards][1],
                tr.t[towards],
                tr.accel[back][1],
                tr.t[back]
            );
            let what = format!("trip {} {} at {} s", c.name, e.kind.label(), e.start_s);
            assert!(tr.t[towards] < tr.t[back], "{what}: wrong order");
            assert!(
                side(&towards) > 0.4 && side(&back) < -0.4,
                "{what}: too weak"
            );
            seen += 1;
        }
    }
    assert_eq!(seen, 6, "two lane changes in trip 17, four in trip 21");
}

#[test]
fn training_trip_heading_holds_on_events_it_did_not_see() {
    // Each straight-line event of trip 17 with its own samples held out of the heading
    // estimate: the lateral residual says how well the rest of the drive fixes the heading.
    let trips = trips_or_skip!();
    let c = &trips[0];
    assert_eq!(c.name, "17");
    let (mut lat2, mut lon, mut count) = (0.0, 0.0, 0);
    for e in &c.trip.events {
        let Some(sign) = e.kind.longitudinal_sign() else {
            continue;
        };
        let held = dbd::convert_holding_out(
            &c.trip,
            &Options::default(),
            &[(e.start_s - 3.0, e.end_s + 3.0)],
        )
        .unwrap();
        let m = dbd::window_mean(&held.trace, e.start_s - 1.0, e.start_s + 1.0).unwrap();
        assert!(
            sign * m[0] > 0.2,
            "{} at {} s: {m:?}",
            e.kind.label(),
            e.start_s
        );
        lat2 += m[1] * m[1];
        lon += sign * m[0];
        count += 1;
    }
    let ratio = (lat2 / count as f64).sqrt() / (lon / count as f64);
    println!("trip 17 held out: {count} events, rms ay / mean |ax| = {ratio:.3}");
    assert_eq!(count, 12);
    assert!(ratio < 0.1, "{ratio}");
}
