//! A signal delivered twice at once counts once. GNU `timeout` sends its signal to its child and
//! then to the child's process group, so robotd gets two copies within microseconds: the run
//! must still stop cleanly, writing its report and event log, and exit 128 + the signal. Only
//! a second signal that comes well after the first (a person pressing Ctrl-C again) ends the
//! run at once, without them.

mod common;

use std::process::Command;
use std::time::Duration;

/// `timeout -s SIG after` around a long wave with a report into `dir`: the exit code.
fn run_under_timeout(signal: &str, after: &str, dir: &std::path::Path) -> i32 {
    let state = dir.with_extension("state");
    Command::new("timeout")
        .args([
            "--preserve-status",
            "-s",
            signal,
            after,
            env!("CARGO_BIN_EXE_robotd"),
        ])
        .args(["--log-level", "error"])
        .env("ROBOTD_DATA", common::repo())
        .env("ROBOTD_STATE", &state)
        .args(["run", "--robot", "mybot-ksr", "--task", "wave"])
        .args(["--duration", "600", "--report"])
        .arg(dir)
        .status()
        .expect("timeout runs robotd")
        .code()
        .unwrap_or(-1)
}

#[test]
fn a_signal_delivered_twice_through_timeout_still_writes_the_report_every_time() {
    let root = common::scratch("signals-timeout");
    for i in 0..20 {
        let (signal, code) = if i % 4 == 3 {
            ("TERM", 143)
        } else {
            ("INT", 130)
        };
        let dir = root.join(format!("try-{i}"));
        let got = run_under_timeout(signal, "1.5", &dir);
        // timeout passes on the child's status: 128 + the signal after a clean stop.
        assert_eq!(got, code, "try {i} (SIG{signal})");
        let report: serde_json::Value = serde_json::from_slice(
            &std::fs::read(dir.join("report.json"))
                .unwrap_or_else(|e| panic!("try {i} (SIG{signal}): no report.json: {e}")),
        )
        .unwrap();
        assert_eq!(report["stopped"]["stop"], "signal", "try {i}");
        let events = std::fs::read_to_string(dir.join("events.jsonl")).unwrap();
        assert!(
            events.lines().last().unwrap().contains("\"run-end\""),
            "try {i}: the event log ends with run-end"
        );
    }
}

#[test]
fn two_signals_sent_10_ms_apart_are_one_and_the_run_stops_cleanly() {
    let dir = common::scratch("signals-copies");
    let report = dir.join("report");
    let mut child = common::robotd(common::repo(), &dir.join("state"))
        .args([
            "run",
            "--robot",
            "mybot-ksr",
            "--task",
            "wave",
            "--duration",
            "600",
        ])
        .arg("--report")
        .arg(&report)
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1000));
    let pid = child.id() as i32;
    for _ in 0..2 {
        // SAFETY: kill with the child's pid and a valid signal.
        unsafe { libc::kill(pid, libc::SIGINT) };
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(child.wait().unwrap().code(), Some(130));
    assert!(report.join("report.json").is_file());
    assert!(report.join("events.jsonl").is_file());
}
