//! A newcomer's first run, as the README gives it: `robotd run --robot mybot-ksr --task pour`
//! from the project's directory, on a machine where robotd has never kept anything (`HOME`,
//! `XDG_STATE_HOME` and `ROBOTD_STATE` empty temporary directories). The robot arrives taught:
//! the run learns every task's demonstration first, says so in one line, and pours. The README's
//! test command builds the release profile, so the binary run here is the release binary
//! `./run.sh` builds.
//!
//! Also: a state directory that cannot be written (the run still learns, for itself, says why
//! nothing was kept, and pours); a memory already there that does not load (refused, its file
//! named, nothing written over it); a demonstration missing or malformed (exit 2, naming the
//! task and the file, and nothing written half-way).

mod common;

use std::path::Path;
use std::process::Command;

/// The README's first command, from the project's directory, with `home`, `xdg` and `state`
/// as the newcomer's empty directories, and `extra` arguments: (exit code, stdout, stderr).
fn first_run(home: &Path, xdg: &Path, state: &Path, extra: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_robotd"))
        .current_dir(common::repo())
        .env_remove("ROBOTD_DATA")
        .env_remove("RUST_LOG")
        .env("HOME", home)
        .env("XDG_STATE_HOME", xdg)
        .env("ROBOTD_STATE", state)
        .args(["run", "--robot", "mybot-ksr", "--task", "pour"])
        .args(extra)
        .output()
        .expect("robotd runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The `--json` report on the last line of `stdout`.
fn report(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.lines().last().unwrap_or_default())
        .unwrap_or_else(|e| panic!("no JSON report ({e}):\n{stdout}"))
}

fn assert_poured(code: i32, stdout: &str, stderr: &str) {
    assert_eq!(code, 0, "stdout:\n{stdout}\nstderr:\n{stderr}");
    let r = report(stdout);
    assert_eq!(r["success"], true, "{stdout}");
    assert_eq!(r["task"], "pour");
    let criteria = r["criteria"].as_array().unwrap();
    assert!(criteria.len() >= 4, "{criteria:?}");
    for c in criteria {
        assert_eq!(c["passed"], true, "{c}");
    }
}

#[test]
fn the_readmes_first_command_pours_on_a_machine_where_robotd_has_kept_nothing() {
    let root = common::scratch("first-run");
    let (home, xdg, state) = (root.join("home"), root.join("xdg"), root.join("state"));
    for d in [&home, &xdg, &state] {
        std::fs::create_dir_all(d).unwrap();
    }
    let (code, stdout, stderr) = first_run(&home, &xdg, &state, &["--json"]);
    assert_poured(code, &stdout, &stderr);
    // It said, in one line, which tasks it learned and where it kept them.
    let memory = state.join("memory/procedural.json");
    let said: Vec<&str> = stdout
        .lines()
        .filter(|l| l.contains("learned no task here"))
        .collect();
    assert_eq!(said.len(), 1, "{stdout}");
    for t in ["pour", "toast", "water-flowers"] {
        assert!(said[0].contains(t), "{}", said[0]);
    }
    assert!(
        said[0].contains(&memory.display().to_string()),
        "{}",
        said[0]
    );
    assert!(memory.is_file());
    // Nothing went to the home directory or the platform's state directory.
    for d in [&home, &xdg] {
        assert_eq!(std::fs::read_dir(d).unwrap().count(), 0, "{}", d.display());
    }
    // Taught once: the second run recalls what the first learned, and says nothing of it.
    let before = std::fs::read(&memory).unwrap();
    let (code, stdout, stderr) = first_run(&home, &xdg, &state, &["--json", "--seed", "2"]);
    assert_poured(code, &stdout, &stderr);
    assert!(!stdout.contains("learned no task here"), "{stdout}");
    assert_eq!(std::fs::read(&memory).unwrap(), before);
}

#[test]
fn a_state_directory_that_cannot_be_written_is_taught_for_the_run_and_the_pour_is_done() {
    let root = common::scratch("first-run-unwritable");
    let (home, xdg) = (root.join("home"), root.join("xdg"));
    for d in [&home, &xdg] {
        std::fs::create_dir_all(d).unwrap();
    }
    // A directory under a regular file cannot be made, whoever runs the test (root too).
    std::fs::write(root.join("a-file"), b"").unwrap();
    let state = root.join("a-file/state");
    let (code, stdout, stderr) = first_run(&home, &xdg, &state, &["--json"]);
    assert_poured(code, &stdout, &stderr);
    let said = stdout
        .lines()
        .find(|l| l.contains("learned no task here"))
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(
        said.contains("nothing could be saved") && said.contains("a-file"),
        "{said}"
    );
}

#[test]
fn a_memory_there_that_does_not_load_is_refused_naming_it_and_is_never_written_over() {
    let root = common::scratch("first-run-corrupt");
    let (home, xdg, state) = (root.join("home"), root.join("xdg"), root.join("state"));
    for d in [&home, &xdg] {
        std::fs::create_dir_all(d).unwrap();
    }
    let memory = state.join("memory/procedural.json");
    std::fs::create_dir_all(memory.parent().unwrap()).unwrap();
    std::fs::write(&memory, b"{\"format\": \"robotd-procedural-memory\", \"ver").unwrap();
    let (code, stdout, stderr) = first_run(&home, &xdg, &state, &[]);
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert!(
        stderr.contains(&memory.display().to_string()),
        "the error names the file: {stderr}"
    );
    assert!(!stdout.contains("learned no task here"), "{stdout}");
    assert_eq!(
        std::fs::read(&memory).unwrap(),
        b"{\"format\": \"robotd-procedural-memory\", \"ver"
    );
}

#[test]
fn a_missing_or_malformed_demonstration_on_the_first_run_names_it_and_writes_nothing() {
    let root = common::scratch("first-run-demo");
    let (home, xdg, state) = (root.join("home"), root.join("xdg"), root.join("state"));
    for d in [&home, &xdg] {
        std::fs::create_dir_all(d).unwrap();
    }
    // The project's data with toast's demonstration broken (the pour's is fine).
    let data = root.join("data");
    std::fs::create_dir_all(data.join("tasks/demos")).unwrap();
    for d in ["robots", "pipelines", "models", "config"] {
        std::os::unix::fs::symlink(common::repo().join(d), data.join(d)).unwrap();
    }
    for e in std::fs::read_dir(common::repo().join("tasks")).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_owned();
        if name != "demos" {
            std::os::unix::fs::symlink(&p, data.join("tasks").join(name)).unwrap();
        }
    }
    for e in std::fs::read_dir(common::repo().join("tasks/demos")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, data.join("tasks/demos").join(p.file_name().unwrap())).unwrap();
    }
    let toast = data.join("tasks/demos/toast.csv");
    let mut text = std::fs::read_to_string(&toast).unwrap();
    text.push_str("99,bread,toaster,0,0,not-a-number,0,0,0,grasp\n");
    std::fs::write(&toast, &text).unwrap();
    let lines = text.lines().count();
    let run = || {
        let out = Command::new(env!("CARGO_BIN_EXE_robotd"))
            .current_dir(&data)
            .env_remove("ROBOTD_DATA")
            .env("HOME", &home)
            .env("XDG_STATE_HOME", &xdg)
            .env("ROBOTD_STATE", &state)
            .args(["run", "--robot", "mybot-ksr", "--task", "pour"])
            .output()
            .unwrap();
        (
            out.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let (code, stderr) = run();
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("task 'toast'") && stderr.contains(&format!("toast.csv:{lines}")),
        "{stderr}"
    );
    assert!(!state.join("memory/procedural.json").exists());
    std::fs::remove_file(&toast).unwrap();
    let (code, stderr) = run();
    assert_eq!(code, 2, "{stderr}");
    assert!(
        stderr.contains("task 'toast'") && stderr.contains("toast.csv"),
        "{stderr}"
    );
    assert!(!state.join("memory/procedural.json").exists());
}
