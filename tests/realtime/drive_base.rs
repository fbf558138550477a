//! One host per motion base, and plausibility limits, end to end over loopback with the real
//! binary: `washout rig-emulator` as a child process and `washout drive` onto it.
//!
//! * A second drive against a base that a first drive has engaged is refused with a message,
//!   and the first drive completes and parks (exit 0): against the emulator's default binding
//!   to its first host (the second drive's frames are ignored, logged and counted; it reports
//!   that no base answered) and against a base without a peer check (`--any-host`: the second
//!   drive sees the base engaged in its first answer and refuses it before sending ENGAGE).
//! * `--release-host-s`: a new host is served once the first has gone silent with the base
//!   parked.
//! * No base at the address: "no base answered at ADDR" after `--engage-timeout-s`, not a
//!   feedback-lost error after 200 ms.
//! * Implausible platform values and safety options are refused with the value, the plausible
//!   range and the override, and accepted with a warning when overridden.
use crate::common;

use common::{counter, DriveProc, Emu, EXE};
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::thread::{self};
use std::time::Duration;

fn tmp(name: &str) -> PathBuf {
    common::tmp("drive_base", name)
}

fn platform_file(test: &str, edit: impl Fn(String) -> String) -> PathBuf {
    common::platform_file(tmp(&format!("{test}-platform.toml")), edit)
}

fn fast_platform_file(test: &str) -> PathBuf {
    platform_file(test, |t| t)
}

/// The first drive ended as it should: exit 0, parked, no fault of any kind.
#[track_caller]
fn completed_normally(status: std::process::ExitStatus, out: &str, err: &str) {
    assert!(status.success(), "the first drive failed: {status}\n{err}");
    for bad in [
        "left the engaged state",
        "does not follow its setpoints",
        "feedback lost",
        "motion base fault",
    ] {
        assert!(
            !err.contains(bad),
            "`{bad}` in the first drive's log:\n{err}"
        );
    }
    assert!(err.contains("parked"), "{err}");
    assert!(out.contains("rig moog (parked)"), "{out}");
}

#[test]
fn a_second_drive_is_refused_by_the_bound_base_and_the_first_is_unaffected() {
    let platform = fast_platform_file("bound");
    let mut emu = Emu::start(&platform, &[]);
    let rig = format!("moog://{}", emu.addr);
    let mut first = DriveProc::start(&["--rig", &rig, "--loop", "--duration-s", "4"], &platform);
    first.wait_for("engaged: driving", Duration::from_secs(20));
    let mut second = DriveProc::start(&["--rig", &rig, "--engage-timeout-s", "1"], &platform);
    let (status, took, _, err) = second.finish(Duration::from_secs(10));
    println!("second drive, {took:?}:\n{err}");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("error: no base answered at {rig} within 1 s")),
        "{err}"
    );
    assert!(err.contains("a base serving another host"), "{err}");
    assert!(took >= Duration::from_millis(950), "gave up after {took:?}");
    let (status, _, out, err) = first.finish(Duration::from_secs(30));
    completed_normally(status, &out, &err);
    // Once the first drive has gone, the base still serves it only (the default binding).
    let mut third = DriveProc::start(&["--rig", &rig, "--engage-timeout-s", "1"], &platform);
    let (status, _, _, err) = third.finish(Duration::from_secs(10));
    assert!(!status.success());
    assert!(err.contains("no base answered at"), "{err}");
    let (counters, log) = emu.terminate();
    println!("{counters}\n{log}");
    assert!(counters.contains("state parked"), "{counters}");
    assert_eq!(counter(&counters, "host_bindings"), 1.0, "{counters}");
    assert_eq!(counter(&counters, "range_faults"), 0.0, "{counters}");
    assert_eq!(counter(&counters, "watchdog_trips"), 0.0, "{counters}");
    // About 100 frames a second from each refused drive, all ignored, logged (rate-limited).
    let foreign = counter(&counters, "foreign_host");
    assert!(foreign >= 150.0, "{counters}");
    let warnings = log
        .lines()
        .filter(|l| l.contains("WARN") && l.contains("another host is bound"))
        .count();
    assert!(
        (2..=6).contains(&warnings),
        "{warnings} warnings for {foreign} ignored frames:\n{log}"
    );
}

#[test]
fn a_base_found_engaged_is_refused_before_engage_and_the_first_drive_is_unaffected() {
    let platform = fast_platform_file("anyhost");
    // A base that answers anyone, as one without a peer check does.
    let mut emu = Emu::start(&platform, &["--any-host"]);
    let rig = format!("moog://{}", emu.addr);
    let mut first = DriveProc::start(&["--rig", &rig, "--loop", "--duration-s", "3"], &platform);
    first.wait_for("engaged: driving", Duration::from_secs(20));
    thread::sleep(Duration::from_millis(300));
    let mut second = DriveProc::start(&["--rig", &rig], &platform);
    let (status, took, out, err) = second.finish(Duration::from_secs(10));
    println!("second drive, {took:?}:\n{err}\n{out}");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "error: refusing the motion base at {rig}: it answered engaged before this drive asked it to engage, so another host is using it"
        )),
        "{err}"
    );
    // Refused at its first answer: a probe per tick until then (usually one or two), nothing
    // after it.
    assert!(took < Duration::from_secs(1), "refused after {took:?}");
    let link = out
        .lines()
        .find_map(|l| l.strip_prefix("link: frames sent "))
        .unwrap_or_else(|| panic!("no link line in\n{out}"));
    let (sent, rest) = link.split_once(" · responses ").unwrap();
    let sent: u64 = sent.parse().unwrap();
    let answered: u64 = rest.split(' ').next().unwrap().parse().unwrap();
    assert!(
        answered >= 1 && sent <= answered + 3,
        "sent {sent}, answered {answered}: {link}"
    );
    let (status, _, out, err) = first.finish(Duration::from_secs(30));
    completed_normally(status, &out, &err);
    let (counters, _) = emu.terminate();
    assert!(counters.contains("state parked"), "{counters}");
    assert_eq!(counter(&counters, "range_faults"), 0.0, "{counters}");
    assert_eq!(counter(&counters, "watchdog_trips"), 0.0, "{counters}");
    assert_eq!(counter(&counters, "foreign_host"), 0.0, "{counters}");
}

#[test]
fn a_released_base_serves_the_next_host() {
    let platform = fast_platform_file("release");
    let mut emu = Emu::start(&platform, &["--release-host-s", "0.3"]);
    let rig = format!("moog://{}", emu.addr);
    for _ in 0..2 {
        let mut d = DriveProc::start(&["--rig", &rig, "--duration-s", "1"], &platform);
        let (status, _, out, err) = d.finish(Duration::from_secs(30));
        completed_normally(status, &out, &err);
        // Silent for longer than the release time, the base parked.
        thread::sleep(Duration::from_millis(500));
    }
    let (counters, log) = emu.terminate();
    assert_eq!(counter(&counters, "host_bindings"), 2.0, "{counters}");
    assert_eq!(counter(&counters, "foreign_host"), 0.0, "{counters}");
    assert!(log.contains("bound host released"), "{log}");
}

#[test]
fn no_base_answered_after_the_engage_timeout_not_feedback_lost() {
    let platform = fast_platform_file("nobase");
    let addr = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let rig = format!("moog://{addr}");
    let mut d = DriveProc::start(&["--rig", &rig, "--engage-timeout-s", "1"], &platform);
    let (status, took, _, err) = d.finish(Duration::from_secs(10));
    println!("gave up after {took:?}:\n{err}");
    assert_eq!(status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("error: no base answered at {rig} within 1 s")),
        "{err}"
    );
    assert!(!err.contains("feedback lost"), "{err}");
    assert!(
        took >= Duration::from_millis(950) && took < Duration::from_secs(5),
        "gave up after {took:?}"
    );
}

/// `washout drive --rig sim` with `args` for 0.3 s of driving: exit status and stderr.
fn sim_drive(platform: &Path, args: &[&str]) -> (std::process::ExitStatus, String) {
    let mut all = vec!["--rig", "sim", "--duration-s", "0.3"];
    all.extend_from_slice(args);
    let mut d = DriveProc::start(&all, platform);
    let (status, _, _, err) = d.finish(Duration::from_secs(30));
    (status, err)
}

#[test]
fn implausible_platform_values_are_refused_unless_allowed_with_a_warning() {
    let bad = platform_file("implausible", |t| {
        t.replace("max_speed = 0.6", "max_speed = 1e6")
    });
    let (status, err) = sim_drive(&bad, &[]);
    assert_eq!(status.code(), Some(1), "{err}");
    for part in [
        format!("platform file {}", bad.display()),
        "`actuators.max_speed` = 1000000 m/s".to_string(),
        "plausible range (0, 1.5] m/s".to_string(),
        "allow_implausible = [\"actuators.max_speed\"]".to_string(),
    ] {
        assert!(err.contains(&part), "`{part}` missing:\n{err}");
    }
    // The emulator loads platform files the same way.
    let out = Command::new(EXE)
        .args(["rig-emulator", "--listen", "127.0.0.1:0", "--platform"])
        .arg(&bad)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{e}");
    assert!(e.contains("`actuators.max_speed` = 1000000 m/s"), "{e}");

    let allowed = platform_file("allowed", |t| {
        format!(
            "allow_implausible = [\"actuators.max_speed\"]\n{}",
            t.replace("max_speed = 0.6", "max_speed = 1e6")
        )
    });
    let (status, err) = sim_drive(&allowed, &[]);
    assert!(status.success(), "{err}");
    let warning = err
        .lines()
        .find(|l| l.contains("IMPLAUSIBLE platform value"))
        .unwrap_or_else(|| panic!("no warning:\n{err}"));
    assert!(warning.contains("WARN"), "{warning}");
    assert!(warning.contains("actuators.max_speed"), "{warning}");
    assert!(warning.contains("1000000 m/s"), "{warning}");
}

#[test]
fn implausible_safety_options_are_refused_unless_allowed_with_a_warning() {
    let platform = fast_platform_file("options");
    let cases = [
        ("input-timeout-ms", "60000", "60000", "1..=1000 ms"),
        ("track-error-m", "1.0", "1", "(0, 0.0825] m"),
        ("track-ticks", "4000000000", "4000000000", "0..=100 ticks"),
        ("track-lag-ms", "2000", "2000", "1..=1000 ms"),
    ];
    for (option, value, shown, range) in cases {
        let (status, err) = sim_drive(&platform, &[&format!("--{option}"), value]);
        assert_eq!(status.code(), Some(1), "{err}");
        for part in [
            format!("error: --{option} {shown}: outside the plausible range {range}"),
            format!("add `--allow-implausible {option}`"),
        ] {
            assert!(err.contains(&part), "`{part}` missing:\n{err}");
        }
    }
    // All four at once, each allowed deliberately: the drive runs, with one warning each.
    let mut args: Vec<String> = Vec::new();
    for (option, value, _, _) in cases {
        args.push(format!("--{option}"));
        args.push(value.to_string());
    }
    let names: Vec<&str> = cases.iter().map(|c| c.0).collect();
    args.push("--allow-implausible".into());
    args.push(names.join(","));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (status, err) = sim_drive(&platform, &args);
    assert!(status.success(), "{err}");
    for (option, _, shown, range) in cases {
        let line = err
            .lines()
            .find(|l| l.contains("IMPLAUSIBLE safety option") && l.contains(&format!("--{option}")))
            .unwrap_or_else(|| panic!("no warning for --{option}:\n{err}"));
        assert!(
            line.contains("WARN") && line.contains(shown) && line.contains(range),
            "{line}"
        );
    }
    // Allowing one does not allow another; an unknown name is an error.
    let (status, err) = sim_drive(
        &platform,
        &[
            "--input-timeout-ms",
            "60000",
            "--allow-implausible",
            "track-ticks",
        ],
    );
    assert_eq!(status.code(), Some(1));
    assert!(err.contains("--input-timeout-ms 60000: outside"), "{err}");
    let (status, err) = sim_drive(&platform, &["--allow-implausible", "rate"]);
    assert_eq!(status.code(), Some(1));
    assert!(
        err.contains("--allow-implausible rate: not an option with a plausible range"),
        "{err}"
    );
}
