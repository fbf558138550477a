//! CSV recordings: round trip, resampling against hand-computed interpolation, and every kind
//! of bad input rejected with line and column named.

mod common;

use std::path::Path;

use common::temp_path;
use washout_scenario::{
    parse_csv, read_csv, to_csv_string, write_csv, write_csv_with, ScenarioError, VehicleTrace,
};

const HEADER: &str = "t,ax,ay,az,wx,wy,wz\n";

fn awkward_trace() -> VehicleTrace {
    let dt = 0.01;
    let mut tr = VehicleTrace::zeros(dt, 257);
    for k in 0..tr.len() {
        let t = tr.t[k];
        tr.accel[k] = [(3.1 * t).sin() / 3.0, -(t * t) / 7.0, 1e-7 * t + 0.1];
        tr.omega[k] = [
            (0.7 * t).cos() * 0.013,
            -1.0 / (k as f64 + 3.0),
            2.0f64.sqrt() * 0.1,
        ];
    }
    tr
}

#[test]
fn round_trip_is_exact_with_shortest_formatting() {
    let tr = awkward_trace();
    let path = temp_path("roundtrip.csv");
    write_csv(&path, &tr).unwrap();
    let back = read_csv(&path, 100.0).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(back.len(), tr.len());
    assert_eq!(back.dt, tr.dt);
    for k in 0..tr.len() {
        assert_eq!(back.t[k], tr.t[k], "t at {k}");
        assert_eq!(back.channels(k), tr.channels(k), "sample {k}");
    }
}

#[test]
fn round_trip_with_decimals_and_comments_is_within_rounding() {
    let tr = awkward_trace();
    let path = temp_path("roundtrip4.csv");
    write_csv_with(&path, &tr, Some(4), &["a provenance note", "second line"]).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("# a provenance note\n# second line\nt,ax,ay,az,wx,wy,wz\n"));
    let back = read_csv(&path, 100.0).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(back.len(), tr.len());
    for k in 0..tr.len() {
        for (a, b) in back.channels(k).iter().zip(tr.channels(k)) {
            assert!((a - b).abs() <= 0.5e-4 + 1e-12, "sample {k}: {a} vs {b}");
        }
    }
}

#[test]
fn non_uniform_recording_is_resampled_linearly() {
    // Recorded at t = 5.00, 5.02, 5.05, 5.09 s (shifted to 0, 0.02, 0.05, 0.09).
    let text = "t,ax,ay,az,wx,wy,wz\n\
                5.00, 0, 0, 0, 0, 0, 0.0\n\
                5.02, 2, 0, 0, 0, 0, 0.1\n\
                5.05,-1, 0, 0, 0, 0, 0.4\n\
                5.09, 3, 0, 0, 0, 0, 0.0\n";
    let tr = parse_csv(text, Path::new("nu.csv"), 100.0).unwrap();
    // By hand: ax between the samples at 0.02 (2) and 0.05 (-1) falls 1 per 0.01 s, between
    // 0.05 (-1) and 0.09 (3) it rises 1 per 0.01 s.
    let ax = [0.0, 1.0, 2.0, 1.0, 0.0, -1.0, 0.0, 1.0, 2.0, 3.0];
    let wz = [0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.3, 0.2, 0.1, 0.0];
    assert_eq!(tr.len(), 10);
    for k in 0..10 {
        assert!((tr.t[k] - 0.01 * k as f64).abs() < 1e-12);
        assert!(
            (tr.accel[k][0] - ax[k]).abs() < 1e-9,
            "ax[{k}] = {}",
            tr.accel[k][0]
        );
        assert!(
            (tr.omega[k][2] - wz[k]).abs() < 1e-9,
            "wz[{k}] = {}",
            tr.omega[k][2]
        );
    }
    // At 50 Hz: ticks 0, 0.02, 0.04, 0.06, 0.08 (the last 0.01 s is less than a tick).
    let tr = parse_csv(text, Path::new("nu.csv"), 50.0).unwrap();
    let got: Vec<f64> = tr.accel.iter().map(|a| a[0]).collect();
    let want = [0.0, 2.0, 0.0, 0.0, 2.0];
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-9, "{got:?}");
    }
}

#[test]
fn whitespace_bom_crlf_and_missing_final_newline_are_accepted() {
    let text = "\u{feff}# note\r\n t , ax,ay ,az,wx,wy,wz \r\n0,1,2,3,0.1,0.2,0.3\r\n 0.5 ,1,2,3,0.1,0.2,0.3";
    let tr = parse_csv(text, Path::new("ok.csv"), 10.0).unwrap();
    assert_eq!(tr.len(), 6);
    assert_eq!(tr.channels(5), [1.0, 2.0, 3.0, 0.1, 0.2, 0.3]);
}

fn err(text: &str) -> (ScenarioError, String) {
    let e = parse_csv(text, Path::new("bad.csv"), 100.0).unwrap_err();
    let msg = e.to_string();
    (e, msg)
}

fn rows(lines: &[&str]) -> String {
    let mut s = HEADER.to_string();
    for l in lines {
        s.push_str(l);
        s.push('\n');
    }
    s
}

const OK0: &str = "0.00,0,0,0,0,0,0";
const OK1: &str = "0.01,0,0,0,0,0,0";

#[test]
fn wrong_header_names_line_and_column() {
    let (e, m) = err("t,ax,ay,az,wx,wz,wy\n0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n");
    assert!(
        matches!(
            e,
            ScenarioError::CsvHeader {
                line: 1,
                column: 6,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        m.contains("bad.csv:1: column 6: header field `wz`, expected `wy`"),
        "{m}"
    );

    let (e, m) = err("t,ax,ay,az,wx,wy\n");
    assert!(
        matches!(
            e,
            ScenarioError::CsvHeader {
                line: 1,
                column: 7,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(m.contains("header field ``, expected `wz`"), "{m}");

    let (e, m) = err("# c1\n# c2\nt,ax,ay,az,wx,wy,wz,extra\n");
    assert!(
        matches!(
            e,
            ScenarioError::CsvHeader {
                line: 3,
                column: 8,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        m.contains("bad.csv:3: column 8: header field `extra`, expected `(none)`"),
        "{m}"
    );

    let (e, m) = err("time,ax,ay,az,wx,wy,wz\n");
    assert!(
        m.contains("bad.csv:1: column 1: header field `time`, expected `t`"),
        "{m}: {e:?}"
    );

    let (e, m) = err("");
    assert!(
        matches!(e, ScenarioError::CsvHeader { line: 1, .. }),
        "{e:?}"
    );
    assert!(m.contains("expected `t`"), "{m}");
}

#[test]
fn missing_and_extra_fields_name_line_and_column() {
    let (e, m) = err(&rows(&[OK0, "0.01,0,0,0,0,0"]));
    assert!(
        matches!(
            e,
            ScenarioError::CsvFieldCount {
                line: 3,
                found: 6,
                expected: 7,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        m.contains("bad.csv:3: 6 fields, expected 7: missing column 7 (`wz`)"),
        "{m}"
    );

    let (_, m) = err(&rows(&[OK0, "0.01,0,0"]));
    assert!(
        m.contains("bad.csv:3: 3 fields, expected 7: missing column 4 (`az`)"),
        "{m}"
    );

    let (e, m) = err(&rows(&[OK0, OK1, "0.02,0,0,0,0,0,0,9"]));
    assert!(
        matches!(
            e,
            ScenarioError::CsvFieldCount {
                line: 4,
                found: 8,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        m.contains("bad.csv:4: 8 fields, expected 7: extra column 8 (`9`) after `wz`"),
        "{m}"
    );

    // A blank line inside the data is not skipped.
    let (_, m) = err(&rows(&[OK0, "", OK1]));
    assert!(
        m.contains("bad.csv:3: 1 fields, expected 7: missing column 2 (`ax`)"),
        "{m}"
    );
}

#[test]
fn non_numeric_fields_name_line_and_column() {
    let (e, m) = err(&rows(&[OK0, "0.01,0,abc,0,0,0,0"]));
    assert!(
        matches!(&e, ScenarioError::CsvNotNumber { line: 3, column: 3, name, value, .. } if name == "ay" && value == "abc"),
        "{e:?}"
    );
    assert!(
        m.contains("bad.csv:3: column 3 (`ay`): `abc` is not a number"),
        "{m}"
    );

    let (_, m) = err(&rows(&[OK0, OK1, "0.02,0,0,0,,0,0"]));
    assert!(
        m.contains("bad.csv:4: column 5 (`wx`): `` is not a number"),
        "{m}"
    );

    let (_, m) = err(&rows(&["0.0s,0,0,0,0,0,0", OK1]));
    assert!(
        m.contains("bad.csv:2: column 1 (`t`): `0.0s` is not a number"),
        "{m}"
    );

    // A comment after the header is data: rejected, not skipped.
    let (_, m) = err(&rows(&[OK0, "# late comment", OK1]));
    assert!(m.contains("bad.csv:3: 1 fields, expected 7"), "{m}");
    let (_, m) = err(&rows(&[OK0, "# late,0,0,0,0,0,0", OK1]));
    assert!(
        m.contains("bad.csv:3: column 1 (`t`): `# late` is not a number"),
        "{m}"
    );
}

#[test]
fn nan_and_infinity_are_rejected() {
    let (e, m) = err(&rows(&[OK0, "0.01,0,0,0,NaN,0,0"]));
    assert!(
        matches!(
            e,
            ScenarioError::CsvNotFinite {
                line: 3,
                column: 5,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        m.contains("bad.csv:3: column 5 (`wx`): `NaN` is not finite"),
        "{m}"
    );

    let (_, m) = err(&rows(&["inf,0,0,0,0,0,0", OK1]));
    assert!(
        m.contains("bad.csv:2: column 1 (`t`): `inf` is not finite"),
        "{m}"
    );

    let (_, m) = err(&rows(&[OK0, "0.01,0,0,-infinity,0,0,0"]));
    assert!(
        m.contains("bad.csv:3: column 4 (`az`): `-infinity` is not finite"),
        "{m}"
    );
}

#[test]
fn absurd_values_are_rejected_with_the_limit() {
    let (e, m) = err(&rows(&[OK0, "0.01,60,0,0,0,0,0"]));
    assert!(
        matches!(e, ScenarioError::CsvOutOfRange { line: 3, column: 2, value, limit, .. } if value == 60.0 && limit == 50.0),
        "{e:?}"
    );
    assert!(
        m.contains("bad.csv:3: column 2 (`ax`): |60| exceeds the limit 50 m/s^2"),
        "{m}"
    );

    let (_, m) = err(&rows(&[OK0, "0.01,0,0,0,0,0,-12.5"]));
    assert!(
        m.contains("bad.csv:3: column 7 (`wz`): |-12.5| exceeds the limit 10 rad/s"),
        "{m}"
    );

    // The limits themselves are accepted.
    let ok = rows(&["0,50,-50,50,10,-10,10", "0.01,0,0,0,0,0,0"]);
    assert!(parse_csv(&ok, Path::new("ok.csv"), 100.0).is_ok());
}

#[test]
fn unsorted_duplicate_and_gapped_times_are_rejected() {
    let (e, m) = err(&rows(&[OK0, OK1, "0.01,1,0,0,0,0,0"]));
    assert!(matches!(e, ScenarioError::CsvTime { line: 4, .. }), "{e:?}");
    assert!(
        m.contains("bad.csv:4: column 1 (`t`): t = 0.01 after t = 0.01: duplicate time"),
        "{m}"
    );

    let (_, m) = err(&rows(&[OK0, "0.02,0,0,0,0,0,0", OK1]));
    assert!(
        m.contains("bad.csv:4: column 1 (`t`): t = 0.01 after t = 0.02: not increasing"),
        "{m}"
    );

    let (_, m) = err(&rows(&[OK0, "1.5,0,0,0,0,0,0"]));
    assert!(
        m.contains(
            "bad.csv:3: column 1 (`t`): t = 1.5 after t = 0: gap of 1.5 s exceeds the limit 1 s"
        ),
        "{m}"
    );

    // A gap of exactly 1 s is allowed.
    assert!(parse_csv(&rows(&[OK0, "1.0,0,0,0,0,0,0"]), Path::new("ok.csv"), 100.0).is_ok());
}

#[test]
fn fewer_than_two_rows_are_rejected() {
    let (e, m) = err(&rows(&[OK0]));
    assert!(
        matches!(
            e,
            ScenarioError::CsvTooShort {
                rows: 1,
                limit: 2,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(m.contains("bad.csv: 1 data rows, at least 2 needed"), "{m}");
    let (_, m) = err(HEADER);
    assert!(m.contains("bad.csv: 0 data rows"), "{m}");
}

#[test]
fn bad_rate_and_missing_file_are_errors() {
    // The rate is the caller's argument (e.g. `--rate`): the message blames the rate, not the
    // file's `rate_hz`, and prints an absurd value compactly.
    let e = parse_csv(&rows(&[OK0, OK1]), Path::new("r.csv"), 0.0).unwrap_err();
    assert_eq!(e.to_string(), "tick rate 0 Hz is outside [1, 10000] Hz");
    let e = parse_csv(&rows(&[OK0, OK1]), Path::new("r.csv"), 1e300).unwrap_err();
    assert_eq!(e.to_string(), "tick rate 1e300 Hz is outside [1, 10000] Hz");
    let e = read_csv(Path::new("/nonexistent/dir/x.csv"), 100.0).unwrap_err();
    assert!(matches!(e, ScenarioError::Io { .. }), "{e:?}");
    assert!(e.to_string().contains("/nonexistent/dir/x.csv"), "{e}");
}

#[test]
fn long_recordings_at_high_rates_are_refused_before_allocating() {
    // The defect: 3,600 rows 1 s apart (about 94 KB) at 10 kHz asked for 1.7 GB.
    let mut text = String::from("t,ax,ay,az,wx,wy,wz\n");
    for k in 0..3600 {
        text.push_str(&format!("{k}.0,0.1,0.2,0.0,0.0,0.0,0.01\n"));
    }
    let e = parse_csv(&text, Path::new("hour.csv"), 10_000.0).unwrap_err();
    assert!(matches!(e, ScenarioError::TooManyTicks { .. }), "{e:?}");
    let m = e.to_string();
    assert!(
        m.starts_with("hour.csv: 3599 s at 10000 Hz is 35990001 ticks, more than the 10000000"),
        "{m}"
    );
    // The same file at 100 Hz is fine: 359,901 samples.
    assert_eq!(
        parse_csv(&text, Path::new("hour.csv"), 100.0)
            .unwrap()
            .len(),
        359_901
    );
    // Longer than 2 h: refused while reading, naming the line's time.
    let mut long = String::from("t,ax,ay,az,wx,wy,wz\n");
    for k in 0..7300 {
        long.push_str(&format!("{k}.0,0,0,0,0,0,0\n"));
    }
    let e = parse_csv(&long, Path::new("long.csv"), 1.0).unwrap_err();
    assert_eq!(
        e.to_string(),
        "long.csv: the motion lasts 7201 s, longer than the 7200 s accepted"
    );
}

#[test]
fn csv_text_has_the_documented_header_and_one_row_per_sample() {
    let tr = VehicleTrace::zeros(0.5, 3);
    let text = to_csv_string(&tr, Some(1));
    assert_eq!(text, "t,ax,ay,az,wx,wy,wz\n0.0,0.0,0.0,0.0,0.0,0.0,0.0\n0.5,0.0,0.0,0.0,0.0,0.0,0.0\n1.0,0.0,0.0,0.0,0.0,0.0,0.0\n");
}
