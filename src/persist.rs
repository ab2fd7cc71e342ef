//! Writing files so that a crash never leaves a half-written one: write a temporary file beside
//! the target, flush it to disk, then rename it over the target (atomic on POSIX filesystems).

use std::io::Write;
use std::path::Path;

/// The largest text file robotd reads (pipelines, tasks, configs): 16 MiB.
pub const MAX_TEXT_BYTES: u64 = 16 << 20;

/// The largest binary file robotd reads (state files, ONNX models, images, sounds): 256 MiB.
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// Checks that `path` is a regular file of at most `max` bytes, before anything opens it: a
/// FIFO would block the reader forever, a device (`/dev/zero`) would never end.
pub fn check_regular(path: &Path, max: u64) -> std::io::Result<u64> {
    use std::io::{Error, ErrorKind};
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(Error::new(ErrorKind::InvalidInput, "not a regular file"));
    }
    if meta.len() > max {
        return Err(Error::new(
            ErrorKind::InvalidInput,
            format!("{} bytes, more than the {max} robotd reads", meta.len()),
        ));
    }
    Ok(meta.len())
}

/// Reads the text file at `path`, refusing what is not a regular file and anything larger
/// than [`MAX_TEXT_BYTES`] ([`check_regular`]).
pub fn read_text(path: &Path) -> std::io::Result<String> {
    use std::io::Read;
    check_regular(path, MAX_TEXT_BYTES)?;
    let mut s = String::new();
    std::fs::File::open(path)?
        .take(MAX_TEXT_BYTES + 1)
        .read_to_string(&mut s)?;
    Ok(s)
}

/// Reads the file at `path` whole, refusing what is not a regular file and anything larger
/// than [`MAX_FILE_BYTES`].
pub fn read_bytes(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    check_regular(path, MAX_FILE_BYTES)?;
    let mut b = Vec::new();
    std::fs::File::open(path)?
        .take(MAX_FILE_BYTES + 1)
        .read_to_end(&mut b)?;
    Ok(b)
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::new(std::io::ErrorKind::InvalidInput, "no file name"))?;
    let prefix = format!(".{}.tmp-", name.to_string_lossy());
    remove_stale_temporaries(dir, &prefix);
    let tmp = dir.join(format!("{prefix}{}", std::process::id()));
    {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path)?;
    // Persist the rename itself.
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// An exclusive hold on a directory, for as long as it lives: a command holds its state
/// directory while it reads, changes and writes back what is learned there, so that a second
/// robotd on the same directory waits instead of losing the first one's update (the lock is
/// the advisory `flock` on `DIR/.lock`, released when the holder exits, however it exits).
#[derive(Debug)]
pub struct DirLock {
    _file: std::fs::File,
}

/// How [`DirLock`] treats a directory another process holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WhenHeld {
    /// Wait for it (saying so once, on the log).
    Wait,
    /// Refuse at once (`ErrorKind::WouldBlock`).
    Refuse,
}

impl DirLock {
    /// Holds `dir` (created if missing).
    pub fn hold(dir: &Path, when_held: WhenHeld) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(dir.join(".lock"))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => match when_held {
                WhenHeld::Wait => {
                    tracing::info!(
                        "waiting for another robotd using {} to finish",
                        dir.display()
                    );
                    file.lock()?;
                }
                WhenHeld::Refuse => {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::WouldBlock,
                        "another robotd is writing there",
                    ));
                }
            },
            Err(std::fs::TryLockError::Error(e)) => return Err(e),
        }
        Ok(Self { _file: file })
    }
}

/// Removes the temporary files `prefix<PID>` in `dir` that a killed or failed write left: those
/// whose process is gone. A live writer's temporary is left alone.
fn remove_stale_temporaries(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name
            .to_str()
            .and_then(|n| n.strip_prefix(prefix))
            .and_then(|p| p.parse::<i32>().ok())
        else {
            continue;
        };
        if pid as u32 != std::process::id() && !process_alive(pid) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// Whether process `pid` exists (signal 0 checks without sending anything).
fn process_alive(pid: i32) -> bool {
    // SAFETY: kill with signal 0 sends nothing; it only asks whether the process exists.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_whole_file_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("robotd-persist-{}", std::process::id()));
        let p = dir.join("state.json");
        write_atomic(&p, b"first version, long").unwrap();
        write_atomic(&p, b"second").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"second");
        let leftovers = std::fs::read_dir(&dir)
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .contains(".tmp-")
            })
            .count();
        assert_eq!(leftovers, 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_dead_writers_temporary_is_cleaned_up_and_a_live_ones_kept() {
        let dir = std::env::temp_dir().join(format!("robotd-persist-tmp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // A process that has exited: its pid is free (and not reused this soon).
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = dir.join(format!(".state.json.tmp-{dead}"));
        let live = dir.join(".state.json.tmp-1"); // init never exits
        let other = dir.join(format!(".other.json.tmp-{dead}"));
        for p in [&stale, &live, &other] {
            std::fs::write(p, b"half").unwrap();
        }
        write_atomic(&dir.join("state.json"), b"whole").unwrap();
        assert!(!stale.exists());
        assert!(live.exists());
        // Another file's temporaries are that file's writes' business.
        assert!(other.exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn what_is_not_a_regular_file_or_too_large_is_refused_before_it_is_read() {
        let e = read_text(Path::new("/dev/zero")).unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let dir = std::env::temp_dir().join(format!("robotd-persist-fifo-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("task.toml");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo on a valid C string.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        // A FIFO would block an open() forever; it is refused first.
        let e = read_bytes(&fifo).unwrap_err();
        assert!(e.to_string().contains("not a regular file"), "{e}");
        let ten = dir.join("ten.txt");
        std::fs::write(&ten, b"0123456789").unwrap();
        let e = check_regular(&ten, 1).unwrap_err();
        assert!(
            e.to_string().contains("more than the 1 robotd reads"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
