//! A controller running as its own process, in any language, in lock-step with the loop over
//! its stdin and stdout: external protocol version 1 (docs/protocol.md).
//!
//! The law is the process's own: `tau = f(t, q, qd, q_ref, qd_ref, qdd_ref)`, one answer per
//! control period, held on the plant for that period like any controller's torque.
//!
//! - Start: the program runs in the scenario's folder; the tool writes one JSON line,
//!   `{"protocol": "cobot-track/1", "joints": [...], "n": N, "control_period": DT}`, and
//!   reads one back, `{"ok": true}` or `{"ok": false, "error": "..."}`.
//! - Every control period: `1 + 5 N` little-endian f64 out (t, q, qd, q_ref, qd_ref,
//!   qdd_ref), `N` little-endian f64 back (tau).
//! - End: the tool closes the process's stdin; the process exits with status 0.
//!
//! Every wait has a deadline; a process that hangs, dies, exits early or answers with a
//! frame of the wrong size or a torque that is not finite ends the run with an error naming
//! the controller, the time and what happened. The process is always reaped (also when the
//! controller is dropped mid-run).

mod process;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use self::process::{
    describe_status, die_with_parent, read_frame, read_line, relay_stderr, wait_deadline, ReadError,
};
use super::{Controller, FeedbackGains, Sample};
use crate::util::error::{Error, Result};

/// The protocol this side speaks.
pub const PROTOCOL: &str = "cobot-track/1";
/// Default longest wait for one frame's answer [s].
pub(crate) const DEFAULT_TIMEOUT: f64 = 1.0;
/// Default longest wait for the handshake's answer, start-up included [s].
pub(crate) const DEFAULT_START_TIMEOUT: f64 = 30.0;
/// How much of the process's stderr an error message quotes (its end) [bytes].
const STDERR_TAIL: usize = 2000;
/// Longest handshake answer read [bytes].
const MAX_LINE: usize = 64 * 1024;

/// What an external controller is: its command, where it runs and how long it may take.
#[derive(Debug, Clone)]
pub struct ExternalSpec {
    pub name: String,
    /// Program and arguments (a relative program path with a '/' is taken from `dir`).
    pub command: Vec<String>,
    /// The folder it runs in (the scenario's).
    pub dir: PathBuf,
    /// The joint names sent in the handshake.
    pub joints: Vec<String>,
    pub timeout: Duration,
    pub start_timeout: Duration,
}

/// A live process.
struct Running {
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: ChildStdout,
    stderr: Arc<Mutex<Vec<u8>>>,
    relay: Option<std::thread::JoinHandle<()>>,
}

/// The controller of a `type = "external"` declaration.
pub struct External {
    spec: ExternalSpec,
    proc: Option<Running>,
    /// The outgoing frame (1 + 5 N f64) and the incoming one (N f64, with room to notice a
    /// longer answer).
    frame_out: Vec<u8>,
    frame_in: Vec<u8>,
}

impl External {
    /// Checks the declaration; the process starts with each run ([`Controller::start`]).
    pub fn new(spec: ExternalSpec) -> Result<Self> {
        let key = format!("controller {}", spec.name);
        if spec.command.is_empty() || spec.command[0].is_empty() {
            return Err(Error::Config(format!(
                "{key}: command = [...] must name a program, e.g. command = [\"python3\", \"my_controller.py\"]"
            )));
        }
        for (k, v) in [
            ("timeout", spec.timeout),
            ("start_timeout", spec.start_timeout),
        ] {
            if v.is_zero() {
                return Err(Error::Config(format!("{key}: {k} must be > 0 s")));
            }
        }
        let n = spec.joints.len();
        Ok(External {
            spec,
            proc: None,
            frame_out: vec![0; 8 * (1 + 5 * n)],
            frame_in: vec![0; 8 * n + 1],
        })
    }

    /// The command line as a user wrote it, for messages.
    fn shown(&self) -> String {
        crate::util::error::clip(&self.spec.command.join(" "), 200)
    }

    fn fail(&self, message: String) -> Error {
        Error::Controller {
            name: self.spec.name.clone(),
            message,
        }
    }

    /// The end of what the process wrote to stderr, for messages (empty: nothing).
    fn stderr_tail(&mut self) -> String {
        let Some(p) = self.proc.as_mut() else {
            return String::new();
        };
        if let Some(h) = p.relay.take() {
            // The process is gone: its stderr closes and the relay ends (unless a child of
            // its own still holds it: then the tail is what came so far).
            let until = Instant::now() + Duration::from_millis(200);
            while !h.is_finished() && Instant::now() < until {
                std::thread::sleep(Duration::from_millis(1));
            }
            if h.is_finished() {
                let _ = h.join();
            }
        }
        let tail = p.stderr.lock().map(|b| b.clone()).unwrap_or_default();
        let text = String::from_utf8_lossy(&tail).trim().to_string();
        if text.is_empty() {
            String::new()
        } else {
            format!("; its stderr ended with: {text}")
        }
    }

    /// Kills (if still running) and reaps the process; its exit status, if it had one.
    fn reap(&mut self) -> Option<std::process::ExitStatus> {
        let p = self.proc.as_mut()?;
        p.stdin.take();
        match p.child.try_wait() {
            Ok(Some(s)) => Some(s),
            _ => {
                // Killed here: its status says nothing of its own.
                let _ = p.child.kill();
                let _ = p.child.wait();
                None
            }
        }
    }

    /// The process died or misbehaved: reap it, and the error saying so.
    fn abort(&mut self, what: String) -> Error {
        // A process that just closed its stdout may need a moment to be waitable.
        if let Some(p) = self.proc.as_mut() {
            let _ = wait_deadline(&mut p.child, Instant::now() + Duration::from_millis(200));
        }
        let status = self.reap();
        let tail = self.stderr_tail();
        self.proc = None;
        let how = match status {
            Some(s) => format!(" ({})", describe_status(s)),
            None => String::new(),
        };
        self.fail(format!("`{}` {what}{how}{tail}", self.shown()))
    }

    fn spawn(&mut self) -> Result<()> {
        let prog = &self.spec.command[0];
        // The folder made absolute: a relative program path joined to a relative folder
        // would otherwise be taken from that folder twice (the child starts in it).
        let dir = std::path::absolute(&self.spec.dir).unwrap_or_else(|_| self.spec.dir.clone());
        let mut program = PathBuf::from(prog);
        if program.is_relative() && prog.contains('/') {
            program = dir.join(program);
        }
        let mut cmd = Command::new(&program);
        cmd.args(&self.spec.command[1..])
            .current_dir(&dir)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        die_with_parent(&mut cmd);
        let mut child = cmd.spawn().map_err(|e| {
            self.fail(format!(
                "cannot start `{}` in {}: {e} (command = [...] names a program on PATH, or \
                     a path relative to the scenario's folder)",
                self.shown(),
                self.spec.dir.display()
            ))
        })?;
        let (stdin, stdout) = (child.stdin.take(), child.stdout.take());
        let stderr = Arc::new(Mutex::new(Vec::new()));
        let relay = child.stderr.take().map(|e| relay_stderr(e, stderr.clone()));
        let (Some(stdin), Some(stdout)) = (stdin, stdout) else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(self.fail("cannot open the process's stdin and stdout".into()));
        };
        self.proc = Some(Running {
            child,
            stdin: Some(stdin),
            stdout,
            stderr,
            relay,
        });
        Ok(())
    }

    /// Sends the handshake and checks the answer.
    fn handshake(&mut self, period: f64) -> Result<()> {
        let hello = serde_json::json!({
            "protocol": PROTOCOL,
            "joints": self.spec.joints,
            "n": self.spec.joints.len(),
            "control_period": period,
        });
        let line = format!("{hello}\n");
        let deadline = Instant::now() + self.spec.start_timeout;
        let answer = {
            let p = self.proc.as_mut().expect("spawned");
            let sent = p
                .stdin
                .as_mut()
                .map(|s| s.write_all(line.as_bytes()).and(s.flush()));
            match sent {
                Some(Ok(())) => read_line(&mut p.stdout, deadline),
                _ => Err(ReadError::Closed(0)),
            }
        };
        let text = match answer {
            Ok(t) => t,
            Err(ReadError::Timeout(_)) => {
                let s = self.spec.start_timeout.as_secs_f64();
                return Err(self.abort(format!(
                    "did not answer the handshake within {s} s (start_timeout)"
                )));
            }
            Err(ReadError::Closed(_)) => {
                return Err(self.abort("exited before answering the handshake".into()))
            }
            Err(ReadError::Io(e)) => return Err(self.abort(format!("handshake failed: {e}"))),
            Err(ReadError::TooLong) => {
                return Err(self.abort("answered the handshake with more than one line".into()))
            }
        };
        let parsed: Option<serde_json::Value> = serde_json::from_str(&text).ok();
        let ok = parsed
            .as_ref()
            .and_then(|v| v.get("ok"))
            .and_then(|v| v.as_bool());
        match ok {
            Some(true) => Ok(()),
            Some(false) => {
                let why = parsed
                    .as_ref()
                    .and_then(|v| v.get("error"))
                    .and_then(|v| v.as_str())
                    .unwrap_or("no reason given")
                    .to_string();
                Err(self.abort(format!("refused the handshake: {why}")))
            }
            None => Err(self.abort(format!(
                "answered the handshake with {:?}; expected one JSON line {{\"ok\": true}} \
                 (docs/protocol.md)",
                crate::util::error::clip(&text, 120)
            ))),
        }
    }

    /// One lock-step exchange: the sample out, the torques back.
    fn exchange(&mut self, x: &Sample, tau: &mut [f64]) -> Result<()> {
        let n = tau.len();
        let mut w = 0;
        let mut put = |v: f64| {
            self.frame_out[w..w + 8].copy_from_slice(&v.to_le_bytes());
            w += 8;
        };
        put(x.t);
        for sig in [&x.q, &x.qd, &x.q_ref, &x.qd_ref, &x.qdd_ref] {
            sig.iter().for_each(|&v| put(v));
        }
        let deadline = Instant::now() + self.spec.timeout;
        let Some(p) = self.proc.as_mut() else {
            return Err(self.fail("is not running (the run was not started)".into()));
        };
        let sent = match p.stdin.as_mut() {
            Some(s) => s.write_all(&self.frame_out),
            None => Err(std::io::ErrorKind::BrokenPipe.into()),
        };
        let t = show_time(x.t);
        if sent.is_err() {
            return Err(self.abort(format!("exited early, at t = {t} s")));
        }
        let want = 8 * n;
        match read_frame(&mut p.stdout, &mut self.frame_in, want, deadline) {
            Ok(()) => {}
            Err(ReadError::Timeout(got)) => {
                let s = self.spec.timeout.as_secs_f64();
                return Err(self.abort(format!(
                    "did not answer within {s} s at t = {t} s (timeout): it sent {got} of the \
                     {want} bytes of a frame ({n} f64)"
                )));
            }
            Err(ReadError::Closed(got)) => {
                let part = if got > 0 {
                    format!(" after {got} of the {want} bytes of a frame")
                } else {
                    String::new()
                };
                return Err(self.abort(format!("exited early, at t = {t} s{part}")));
            }
            Err(ReadError::TooLong) => {
                return Err(self.abort(format!(
                    "answered at t = {t} s with more than {want} bytes: a frame of the wrong \
                     size (one frame is {n} little-endian f64, the torques)"
                )))
            }
            Err(ReadError::Io(e)) => {
                return Err(self.abort(format!("read failed at t = {t} s: {e}")))
            }
        }
        for (j, o) in tau.iter_mut().enumerate() {
            let b: [u8; 8] = self.frame_in[8 * j..8 * j + 8].try_into().expect("8 bytes");
            *o = f64::from_le_bytes(b);
        }
        if let Some(j) = tau.iter().position(|v| !v.is_finite()) {
            let v = tau[j];
            let t = show_time(x.t);
            return Err(self.abort(format!(
                "sent a torque that is not finite at t = {t} s: joint {} = {v}",
                j + 1
            )));
        }
        Ok(())
    }
}

impl Controller for External {
    fn torque(&mut self, x: &Sample, tau: &mut [f64]) {
        if self.try_torque(x, tau).is_err() {
            tau.iter_mut().for_each(|t| *t = f64::NAN);
        }
    }

    fn try_torque(&mut self, x: &Sample, tau: &mut [f64]) -> Result<()> {
        self.exchange(x, tau)
    }

    fn start(&mut self, period: f64) -> Result<()> {
        if self.proc.is_some() {
            self.reap();
            self.proc = None;
        }
        self.spawn()?;
        self.handshake(period)
    }

    fn finish(&mut self) -> Result<()> {
        let Some(p) = self.proc.as_mut() else {
            return Ok(());
        };
        p.stdin.take();
        let deadline = Instant::now() + self.spec.timeout;
        let extra = matches!(
            read_frame(&mut p.stdout, &mut self.frame_in, 0, deadline),
            Err(ReadError::TooLong)
        );
        let status = wait_deadline(&mut p.child, deadline);
        match status {
            Some(s) if s.success() && !extra => {
                self.stderr_tail();
                self.proc = None;
                Ok(())
            }
            Some(s) if s.success() => {
                Err(self.abort("wrote more bytes after its last frame".into()))
            }
            Some(s) => {
                let tail = self.stderr_tail();
                self.proc = None;
                Err(self.fail(format!(
                    "`{}` {} at the end of the run{tail}",
                    self.shown(),
                    describe_status(s)
                )))
            }
            None => {
                let s = self.spec.timeout.as_secs_f64();
                Err(self.abort(format!(
                    "did not exit within {s} s after its stdin was closed (killed)"
                )))
            }
        }
    }

    fn gains(&self) -> FeedbackGains {
        FeedbackGains {
            kp: Vec::new(),
            kd: Vec::new(),
        }
    }

    fn set_gains(&mut self, _g: FeedbackGains) -> Result<()> {
        Err(self.fail("an external controller has no gains the tool can set".into()))
    }
}

impl Drop for External {
    fn drop(&mut self) {
        self.reap();
        self.proc = None;
    }
}

/// A time for messages: at most 6 decimals, without trailing zeros (`0.051`, not
/// `0.051000000000000004`).
pub fn show_time(t: f64) -> String {
    let s = format!("{t:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// The spec of a declaration, with the defaults filled in.
pub fn spec(
    name: &str,
    command: &[String],
    timeout: Option<f64>,
    start_timeout: Option<f64>,
    dir: &Path,
    joints: Vec<String>,
) -> Result<ExternalSpec> {
    let key = format!("controller {name}");
    let secs = |k: &str, v: Option<f64>, d: f64| -> Result<Duration> {
        let v = v.unwrap_or(d);
        if !(v.is_finite() && v > 0.0 && v <= 86400.0) {
            return Err(Error::Config(format!(
                "{key}.{k} = {}: must be a time > 0 s and at most a day",
                crate::util::validate::show(v)
            )));
        }
        Ok(Duration::from_secs_f64(v))
    };
    Ok(ExternalSpec {
        name: name.to_string(),
        command: command.to_vec(),
        dir: dir.to_path_buf(),
        joints,
        timeout: secs("timeout", timeout, DEFAULT_TIMEOUT)?,
        start_timeout: secs("start_timeout", start_timeout, DEFAULT_START_TIMEOUT)?,
    })
}
