//! The controller process's side: its death with the tool, its exit status in words, and
//! the deadline-bound reads of its stdout and stderr.

use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::process::{Child, ChildStdout, Command};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::{MAX_LINE, STDERR_TAIL};

/// Has the process killed when cobot-track ends without reaping it (a signal's cleanup
/// ends the tool with `_exit`, so no destructor runs; a kill of the tool itself), so no
/// controller outlives the run. Linux: the parent-death signal, SIGKILL.
#[cfg(target_os = "linux")]
pub(super) fn die_with_parent(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    let parent = std::process::id() as libc::pid_t;
    // SAFETY: the closure runs in the child between fork and exec and calls only
    // async-signal-safe functions (prctl, getppid, _exit).
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The parent may have ended before the prctl took effect.
            if libc::getppid() != parent {
                libc::_exit(1);
            }
            Ok(())
        });
    }
}

#[cfg(not(target_os = "linux"))]
pub(super) fn die_with_parent(_cmd: &mut Command) {}

pub(super) fn describe_status(s: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (s.code(), s.signal()) {
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(sig)) => format!("was killed by signal {sig}"),
        _ => format!("ended: {s}"),
    }
}

/// Waits for the process to exit until `deadline`; its status, or `None` if still running.
pub(super) fn wait_deadline(
    child: &mut Child,
    deadline: Instant,
) -> Option<std::process::ExitStatus> {
    loop {
        match child.try_wait() {
            Ok(Some(s)) => return Some(s),
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(1)),
            _ => return None,
        }
    }
}

/// Copies the process's stderr to ours as it comes, keeping its last bytes for messages.
pub(super) fn relay_stderr(
    mut from: std::process::ChildStderr,
    tail: Arc<Mutex<Vec<u8>>>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let mut buf = [0u8; 4096];
        while let Ok(k) = from.read(&mut buf) {
            if k == 0 {
                break;
            }
            let _ = std::io::stderr().write_all(&buf[..k]);
            if let Ok(mut t) = tail.lock() {
                t.extend_from_slice(&buf[..k]);
                let cut = t.len().saturating_sub(STDERR_TAIL);
                t.drain(..cut);
            }
        }
    })
}

pub(super) enum ReadError {
    /// Deadline passed; bytes read so far.
    Timeout(usize),
    /// End of file; bytes read so far.
    Closed(usize),
    /// More than expected.
    TooLong,
    Io(std::io::Error),
}

/// Waits until `fd` is readable or `deadline` passes (`false`).
pub(super) fn wait_readable(fd: &impl AsRawFd, deadline: Instant) -> std::io::Result<bool> {
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let ms = left.as_millis().min(i32::MAX as u128) as i32;
        let mut p = libc::pollfd {
            fd: fd.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: `p` is one valid pollfd for the duration of the call, and the count is 1.
        let r = unsafe { libc::poll(&mut p, 1, ms) };
        if r > 0 {
            return Ok(true);
        }
        if r == 0 {
            return Ok(false);
        }
        let e = std::io::Error::last_os_error();
        if e.kind() != std::io::ErrorKind::Interrupted {
            return Err(e);
        }
    }
}

/// Reads exactly `want` bytes into `buf` (which has room for at least one more, to notice
/// an answer that is too long) before `deadline`.
pub(super) fn read_frame(
    r: &mut ChildStdout,
    buf: &mut [u8],
    want: usize,
    deadline: Instant,
) -> std::result::Result<(), ReadError> {
    let mut got = 0;
    while got < want || want == 0 {
        if !wait_readable(r, deadline).map_err(ReadError::Io)? {
            return if want == 0 {
                Ok(())
            } else {
                Err(ReadError::Timeout(got))
            };
        }
        match r.read(&mut buf[got..]) {
            Ok(0) if want == 0 => return Ok(()),
            Ok(0) => return Err(ReadError::Closed(got)),
            Ok(k) => got += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(ReadError::Io(e)),
        }
        if got > want {
            return Err(ReadError::TooLong);
        }
    }
    Ok(())
}

/// Reads one line (without its newline) before `deadline`; nothing may follow it.
pub(super) fn read_line(
    r: &mut ChildStdout,
    deadline: Instant,
) -> std::result::Result<String, ReadError> {
    let mut line = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        if !wait_readable(r, deadline).map_err(ReadError::Io)? {
            return Err(ReadError::Timeout(line.len()));
        }
        let k = match r.read(&mut buf) {
            Ok(0) => return Err(ReadError::Closed(line.len())),
            Ok(k) => k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(ReadError::Io(e)),
        };
        line.extend_from_slice(&buf[..k]);
        if let Some(i) = line.iter().position(|&b| b == b'\n') {
            if i + 1 != line.len() {
                return Err(ReadError::TooLong);
            }
            line.truncate(i);
            return Ok(String::from_utf8_lossy(&line).trim().to_string());
        }
        if line.len() > MAX_LINE {
            return Err(ReadError::TooLong);
        }
    }
}
