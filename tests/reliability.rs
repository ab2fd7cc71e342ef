//! Reliability: what a careless or unlucky user does to robotd (a closed or full stdout, ...)
//! ends in a clear message and a defined exit code, never a panic, a hang or a false success.

use std::process::{Command, Stdio};

fn robotd() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_robotd"));
    c.env("ROBOTD_DATA", env!("CARGO_MANIFEST_DIR"))
        .env_remove("RUST_LOG")
        .arg("--log-level")
        .arg("error");
    c
}

/// Commands that print more than a line, in text and in JSON.
const PRINTING: &[&[&str]] = &[
    &["tasks"],
    &["robots"],
    &["robots", "--json"],
    &["graph", "--pipeline", "ioa"],
    &["graph", "--pipeline", "ioa", "--dot"],
    &["doc-mot", "--densities", "0.3,0.4", "--values", "0.5,0.9"],
];

#[test]
fn a_closed_stdout_ends_quietly() {
    for args in PRINTING {
        let mut child = robotd()
            .args(*args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // The reader goes away before robotd writes (as `robotd tasks | head -c 0` would).
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
        assert!(stderr.is_empty(), "{args:?}: {stderr}");
    }
}

#[test]
fn a_full_stdout_is_an_error_that_says_so() {
    for args in PRINTING {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let out = robotd()
            .args(*args)
            .stdout(Stdio::from(full))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(
            stderr.contains("error: writing to standard output")
                && stderr.contains("No space left on device")
                && !stderr.contains("panicked"),
            "{args:?}: {stderr}"
        );
    }
}
