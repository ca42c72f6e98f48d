//! The data-safety suite (issue 14): nothing of the user's is ever lost.
//!
//! Every case drives the binary in a fresh temporary folder. The harness records every entry
//! of that folder (path, type, and a hash of each file's content; symbolic links by their
//! target, never followed) before and after the case, and fails the case when a file that
//! was there before changed or vanished, or when anything new appeared, outside the paths
//! the case declares as the tool's intended output. A refused command therefore must leave
//! the folder exactly as it found it, staging folders included.
//!
//! Every run of the binary has a time limit (the case fails when it is hit; the process is
//! killed) and runs under a 4 GiB address-space limit, so that a hang or a runaway allocation
//! fails the case instead of stalling or exhausting the machine.
//!
//! The cases are grouped by the classes of the issue, one `#[test]` per class; each prints
//! `data safety: N cases tried, M passed` (run with `--nocapture` to see the counts).
#![cfg(feature = "mujoco")]

mod common;

use std::collections::BTreeMap;
use std::io::Read;
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use common::root;

/// Address-space limit of every run of the binary [KiB].
const MEMORY_LIMIT_KIB: u64 = 4 * 1024 * 1024;
/// Default time limit of one run of the binary.
const LIMIT: Duration = Duration::from_secs(20);
/// A PID above the kernel's PID_MAX_LIMIT (2^22): no process can ever have it.
const DEAD_PID: u32 = 4_194_999;
/// "The message states a limit".
const LIMITED: &[&str] = &["at most", "limit", "max"];
/// "The message says the file is too large".
const TOO_LARGE: &[&str] = &["large", "MiB", "bytes", "size"];
/// "The message says the path is a device".
const A_DEVICE: &[&str] = &["device", "not a regular file", "not a file", "special file"];
/// "The message says the path is a FIFO".
const A_FIFO: &[&str] = &["FIFO", "fifo", "pipe", "not a regular file", "not a file"];
/// "The message says the path is a folder".
const A_FOLDER: &[&str] = &["director", "folder", "not a regular file", "not a file"];

// ---------------------------------------------------------------------------------------
// Running the binary
// ---------------------------------------------------------------------------------------

/// How one run of the binary ended.
#[derive(Debug, Clone)]
struct Outcome {
    code: Option<i32>,
    signal: Option<i32>,
    stdout: String,
    stderr: String,
    secs: f64,
    timed_out: bool,
}

/// A running binary whose output is collected in the background.
struct Running {
    child: Child,
    out: Option<JoinHandle<Vec<u8>>>,
    err: Option<JoinHandle<Vec<u8>>>,
    t0: Instant,
}

fn spawn(dir: &Path, args: &[String]) -> Running {
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {MEMORY_LIMIT_KIB}; exec \"$0\" \"$@\""))
        .arg(env!("CARGO_BIN_EXE_cobot-track"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    let reader = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut v = Vec::new();
            let _ = r.read_to_end(&mut v);
            v
        })
    };
    let out = reader(Box::new(child.stdout.take().expect("piped")));
    let err = reader(Box::new(child.stderr.take().expect("piped")));
    Running {
        child,
        out: Some(out),
        err: Some(err),
        t0: Instant::now(),
    }
}

impl Running {
    fn exited(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(Some(_)))
    }

    fn signal(&self, sig: &str) {
        let _ = Command::new("kill")
            .arg(format!("-{sig}"))
            .arg(self.child.id().to_string())
            .status();
    }

    /// Waits for the end, killing the process when `limit` passes.
    fn wait(mut self, limit: Duration) -> Outcome {
        use std::os::unix::process::ExitStatusExt;
        let deadline = Instant::now() + limit;
        let mut timed_out = false;
        let status = loop {
            if let Ok(Some(st)) = self.child.try_wait() {
                break st;
            }
            if Instant::now() >= deadline {
                timed_out = true;
                let _ = self.child.kill();
                break self.child.wait().expect("the killed child is reaped");
            }
            std::thread::sleep(Duration::from_millis(10));
        };
        let secs = self.t0.elapsed().as_secs_f64();
        let text = |h: Option<JoinHandle<Vec<u8>>>| {
            String::from_utf8_lossy(&h.map(|h| h.join().unwrap_or_default()).unwrap_or_default())
                .into_owned()
        };
        Outcome {
            code: status.code(),
            signal: status.signal(),
            stdout: text(self.out.take()),
            stderr: text(self.err.take()),
            secs,
            timed_out,
        }
    }
}

fn run_tool(dir: &Path, args: &[String], limit: Duration) -> Outcome {
    spawn(dir, args).wait(limit)
}

fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// A set-up step that runs the binary and needs it to succeed.
fn tool_ok(dir: &Path, args: &[&str]) -> Result<(), String> {
    let o = run_tool(dir, &strings(args), Duration::from_secs(120));
    if o.code != Some(0) {
        return Err(format!(
            "set-up `{}` failed ({:?}): {}",
            args.join(" "),
            o.code,
            clip(&o.stderr)
        ));
    }
    Ok(())
}

/// Waits until `ready` holds (or the process ends, or 60 s pass), then sends `sig`.
fn interrupt_when(
    r: Running,
    dir: &Path,
    sig: &str,
    ready: &dyn Fn(&Path) -> bool,
    delay: Duration,
) -> Result<Outcome, String> {
    interrupt_repeatedly(r, dir, sig, ready, delay, &[])
}

/// [`interrupt_when`], then each of `repeats` (a signal after its pause).
fn interrupt_repeatedly(
    mut r: Running,
    dir: &Path,
    sig: &str,
    ready: &dyn Fn(&Path) -> bool,
    delay: Duration,
    repeats: &[(&'static str, Duration)],
) -> Result<Outcome, String> {
    let t0 = Instant::now();
    while !ready(dir) {
        if r.exited() {
            let o = r.wait(LIMIT);
            return Err(format!(
                "the run ended before it could be interrupted ({:?}): {}",
                o.code,
                clip(&o.stderr)
            ));
        }
        if t0.elapsed() > Duration::from_secs(60) {
            let _ = r.wait(Duration::ZERO);
            return Err("the point of interruption was never reached".into());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(delay);
    r.signal(sig);
    for (s, pause) in repeats {
        std::thread::sleep(*pause);
        r.signal(s);
    }
    Ok(r.wait(LIMIT))
}

fn clip(s: &str) -> String {
    let s = s.trim();
    if s.chars().count() > 300 {
        format!(
            "{}... [{} chars]",
            s.chars().take(300).collect::<String>(),
            s.len()
        )
    } else {
        s.to_string()
    }
}

// ---------------------------------------------------------------------------------------
// Recording the folder
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, PartialEq)]
enum Entry {
    Dir,
    File { len: u64, hash: u64 },
    Link(PathBuf),
    Special(&'static str),
}

/// FNV-1a of a file's content.
fn hash_file(p: &Path) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    if let Ok(mut f) = std::fs::File::open(p) {
        let mut buf = vec![0u8; 1 << 16];
        while let Ok(n) = f.read(&mut buf) {
            if n == 0 {
                break;
            }
            for b in &buf[..n] {
                h ^= u64::from(*b);
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
        }
    }
    h
}

fn snapshot(dir: &Path) -> BTreeMap<String, Entry> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeMap<String, Entry>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            let rel = p
                .strip_prefix(base)
                .expect("inside")
                .to_string_lossy()
                .into_owned();
            let Ok(md) = std::fs::symlink_metadata(&p) else {
                continue;
            };
            let ft = md.file_type();
            let entry = if ft.is_symlink() {
                Entry::Link(std::fs::read_link(&p).unwrap_or_default())
            } else if ft.is_dir() {
                walk(base, &p, out);
                Entry::Dir
            } else if ft.is_file() {
                Entry::File {
                    len: md.len(),
                    hash: hash_file(&p),
                }
            } else if ft.is_fifo() {
                Entry::Special("fifo")
            } else if ft.is_socket() {
                Entry::Special("socket")
            } else {
                Entry::Special("device")
            };
            out.insert(rel, entry);
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// What changed outside the declared outputs.
fn damage(
    before: &BTreeMap<String, Entry>,
    after: &BTreeMap<String, Entry>,
    outputs: &[String],
) -> Vec<String> {
    let declared = |rel: &str| {
        outputs
            .iter()
            .any(|o| rel == o || rel.starts_with(&format!("{o}/")))
    };
    let mut v = Vec::new();
    for (k, e) in before {
        if declared(k) {
            continue;
        }
        match after.get(k) {
            None => v.push(format!("{k} vanished")),
            Some(a) if a != e => v.push(format!("{k} changed ({e:?} -> {a:?})")),
            _ => {}
        }
    }
    for k in after.keys() {
        if !before.contains_key(k) && !declared(k) {
            v.push(format!("{k} appeared"));
        }
    }
    v
}

// ---------------------------------------------------------------------------------------
// Cases
// ---------------------------------------------------------------------------------------

type Prep = Box<dyn Fn(&Path) -> Result<(), String>>;
type ArgsFn = Box<dyn Fn(&Path) -> Vec<String>>;
type CheckFn = Box<dyn Fn(&Path, &Outcome) -> Result<(), String>>;

enum Expect {
    /// A non-zero exit (not a crash) with an `error:` line that holds, for every group, at
    /// least one of its needles.
    Fail {
        needles: Vec<Vec<String>>,
        /// The `error:` line is the only line on stderr.
        one_line: bool,
        /// The line is shorter than 500 characters and has no run of more than 40 digits.
        short: bool,
    },
    /// Exit 0.
    Succeed,
    /// Anything else.
    Check(CheckFn),
}

struct Interrupt {
    signal: &'static str,
    ready: Box<dyn Fn(&Path) -> bool>,
    delay: Duration,
    /// Further signals sent after the first, each after its pause.
    repeats: Vec<(&'static str, Duration)>,
}

struct Case {
    what: String,
    prep: Vec<Prep>,
    args: ArgsFn,
    interrupt: Option<Interrupt>,
    expect: Expect,
    /// Paths (relative to the case's folder) the command may create, change or remove.
    outputs: Vec<String>,
    limit: Duration,
    /// The case fails when the run takes longer than this.
    quick: Option<f64>,
}

impl Case {
    fn new(what: &str, args: &[&str]) -> Self {
        let a = strings(args);
        Case {
            what: what.to_string(),
            prep: Vec::new(),
            args: Box::new(move |_| a.clone()),
            interrupt: None,
            expect: Expect::Succeed,
            outputs: Vec::new(),
            limit: LIMIT,
            quick: None,
        }
    }

    /// Arguments computed once the set-up is done.
    fn args_from(mut self, f: impl Fn(&Path) -> Vec<String> + 'static) -> Self {
        self.args = Box::new(f);
        self
    }

    fn prep(mut self, f: impl Fn(&Path) -> Result<(), String> + 'static) -> Self {
        self.prep.push(Box::new(f));
        self
    }

    /// The standard project (models, gains, s.toml, l.toml, w.toml) in the case's folder.
    fn in_project(self) -> Self {
        self.prep(|d| project(d, ""))
    }

    fn file(self, rel: &'static str, text: impl Into<Vec<u8>>) -> Self {
        let text = text.into();
        self.prep(move |d| put(d, rel, &text))
    }

    fn fails(mut self, groups: &[&[&str]]) -> Self {
        self.expect = Expect::Fail {
            needles: groups.iter().map(|g| strings(g)).collect(),
            one_line: true,
            short: false,
        };
        self
    }

    fn fails_with(mut self, groups: Vec<Vec<String>>) -> Self {
        self.expect = Expect::Fail {
            needles: groups,
            one_line: true,
            short: false,
        };
        self
    }

    fn fails_short(mut self, groups: &[&[&str]]) -> Self {
        self.expect = Expect::Fail {
            needles: groups.iter().map(|g| strings(g)).collect(),
            one_line: true,
            short: true,
        };
        self
    }

    fn succeeds(mut self) -> Self {
        self.expect = Expect::Succeed;
        self
    }

    fn check(mut self, f: impl Fn(&Path, &Outcome) -> Result<(), String> + 'static) -> Self {
        self.expect = Expect::Check(Box::new(f));
        self
    }

    fn outputs(mut self, o: &[&str]) -> Self {
        self.outputs = strings(o);
        self
    }

    fn limit(mut self, secs: u64) -> Self {
        self.limit = Duration::from_secs(secs);
        self
    }

    fn quick(mut self, secs: f64) -> Self {
        self.quick = Some(secs);
        self
    }

    fn interrupt(
        mut self,
        signal: &'static str,
        ready: impl Fn(&Path) -> bool + 'static,
        delay_ms: u64,
    ) -> Self {
        self.interrupt = Some(Interrupt {
            signal,
            ready: Box::new(ready),
            delay: Duration::from_millis(delay_ms),
            repeats: Vec::new(),
        });
        self
    }

    /// After the interrupt's first signal, `sig` again after `pause_ms`.
    fn then_signal(mut self, sig: &'static str, pause_ms: u64) -> Self {
        if let Some(i) = &mut self.interrupt {
            i.repeats.push((sig, Duration::from_millis(pause_ms)));
        }
        self
    }
}

fn digit_run(s: &str) -> usize {
    let (mut best, mut cur) = (0, 0);
    for c in s.chars() {
        if c.is_ascii_digit() {
            cur += 1;
            best = best.max(cur);
        } else {
            cur = 0;
        }
    }
    best
}

fn judge(c: &Case, dir: &Path, o: &Outcome) -> Result<(), String> {
    if o.timed_out {
        return Err(format!(
            "no answer within {} s (killed); stderr: {}",
            c.limit.as_secs(),
            clip(&o.stderr)
        ));
    }
    if o.stderr.contains("panicked") {
        return Err(format!("panicked: {}", clip(&o.stderr)));
    }
    if let Some(q) = c.quick {
        if o.secs > q {
            return Err(format!("took {:.1} s (at most {q} s)", o.secs));
        }
    }
    match &c.expect {
        Expect::Succeed => {
            if o.code != Some(0) {
                return Err(format!(
                    "expected success, got {:?} (signal {:?}): {}",
                    o.code,
                    o.signal,
                    clip(&o.stderr)
                ));
            }
        }
        Expect::Fail {
            needles,
            one_line,
            short,
        } => {
            match o.code {
                Some(0) => return Err(format!("exited 0; stdout: {}", clip(&o.stdout))),
                None => {
                    return Err(format!(
                        "killed by signal {:?}; stderr: {}",
                        o.signal,
                        clip(&o.stderr)
                    ))
                }
                _ => {}
            }
            let lines: Vec<&str> = o.stderr.lines().filter(|l| !l.trim().is_empty()).collect();
            if *one_line && lines.len() != 1 {
                return Err(format!(
                    "not one error line ({} lines): {}",
                    lines.len(),
                    clip(&o.stderr)
                ));
            }
            let Some(err) = lines.iter().rev().find(|l| l.starts_with("error: ")) else {
                return Err(format!("no `error:` line: {}", clip(&o.stderr)));
            };
            for g in needles {
                if !g.iter().any(|n| err.contains(n.as_str())) {
                    return Err(format!("message lacks any of {g:?}: {}", clip(err)));
                }
            }
            if *short && (err.len() >= 500 || digit_run(err) > 40) {
                return Err(format!(
                    "message of {} chars with a run of {} digits: {}",
                    err.len(),
                    digit_run(err),
                    clip(err)
                ));
            }
        }
        Expect::Check(f) => f(dir, o)?,
    }
    Ok(())
}

fn try_case(c: &Case) -> Result<(), String> {
    let tmp = tempfile::tempdir().map_err(|e| e.to_string())?;
    let dir = tmp.path();
    for p in &c.prep {
        p(dir).map_err(|e| format!("set-up: {e}"))?;
    }
    let args = (c.args)(dir);
    let before = snapshot(dir);
    let o = match &c.interrupt {
        None => run_tool(dir, &args, c.limit),
        Some(i) => interrupt_repeatedly(
            spawn(dir, &args),
            dir,
            i.signal,
            &*i.ready,
            i.delay,
            &i.repeats,
        )?,
    };
    let after = snapshot(dir);
    let verdict = judge(c, dir, &o);
    let lost = damage(&before, &after, &c.outputs);
    match (verdict, lost.is_empty()) {
        (Ok(()), true) => Ok(()),
        (Ok(()), false) => Err(format!("user files touched: {}", lost.join("; "))),
        (Err(e), true) => Err(e),
        (Err(e), false) => Err(format!("{e}; and user files touched: {}", lost.join("; "))),
    }
}

fn run_class(class: u8, title: &str, cases: Vec<Case>) {
    let mut failures = Vec::new();
    let mut report = Vec::new();
    for c in &cases {
        match try_case(c) {
            Ok(()) => report.push(format!("  PASS [{class}] {}", c.what)),
            Err(e) => {
                report.push(format!("  FAIL [{class}] {}: {e}", c.what));
                failures.push(format!("{}: {e}", c.what));
            }
        }
    }
    println!(
        "data safety: {} cases tried, {} passed (class {class}: {title})\n{}",
        cases.len(),
        cases.len() - failures.len(),
        report.join("\n")
    );
    assert!(!cases.is_empty());
    assert!(
        failures.is_empty(),
        "class {class} ({title}): {} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

// ---------------------------------------------------------------------------------------
// Files of a case
// ---------------------------------------------------------------------------------------

fn put(dir: &Path, rel: &str, contents: &[u8]) -> Result<(), String> {
    let p = dir.join(rel);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    }
    std::fs::write(&p, contents).map_err(|e| format!("{}: {e}", p.display()))
}

fn read(dir: &Path, rel: &str) -> Result<String, String> {
    std::fs::read_to_string(dir.join(rel)).map_err(|e| format!("{rel}: {e}"))
}

fn symlink(dir: &Path, link: &str, target: &str) -> Result<(), String> {
    std::os::unix::fs::symlink(target, dir.join(link)).map_err(|e| format!("{link}: {e}"))
}

fn fifo(dir: &Path, rel: &str) -> Result<(), String> {
    let st = Command::new("mkfifo")
        .arg(dir.join(rel))
        .status()
        .map_err(|e| e.to_string())?;
    st.success()
        .then_some(())
        .ok_or_else(|| format!("mkfifo {rel} failed"))
}

fn mkdir(dir: &Path, rel: &str) -> Result<(), String> {
    std::fs::create_dir_all(dir.join(rel)).map_err(|e| format!("{rel}: {e}"))
}

fn rename(dir: &Path, from: &str, to: &str) -> Result<(), String> {
    std::fs::rename(dir.join(from), dir.join(to)).map_err(|e| format!("{from} -> {to}: {e}"))
}

fn repo_text(rel: &str) -> String {
    std::fs::read_to_string(root(rel)).expect("a file of the repository")
}

fn rep(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "edit does not apply: {from}");
    text.replacen(from, to, 1)
}

/// The valid scenario of the suite (as in bad_inputs.rs), with its models and gains in the
/// scenario's own folder.
fn base() -> String {
    r#"name = "base"
duration = 1.0
[metrics]
steady_state_window = 0.5
[nominal]
urdf = "two_link.urdf"
dynamics = "closed_form"
[plant]
model = "two_link.xml"
seed = 3
timestep = 0.001
integrator = "rk4"
control_period = 0.002
[[plant.perturbation.bodies]]
body = "link2"
mass_scale = 1.3
[[plant.perturbation.joints]]
joint = "joint1"
damping = 0.4
[plant.perturbation.payload]
mass = 0.2
offset = [0.278, 0.0, 0.0]
[[plant.perturbation.disturbance]]
kind = "sine"
joint = "joint1"
amplitude = 0.3
frequency = 3.0
[plant.perturbation.sensor_noise]
q_std = [0.0001, 0.0001]
qd_std = [0.001, 0.001]
[reference]
type = "waypoints"
points = [{ time = 0.0, q = [0.0, 0.0] }, { time = 0.5, q = [0.2, -0.1] }]
[initial]
q = [0.0, 0.0]
[[controllers]]
name = "PD"
type = "pd"
kp = [10.0, 10.0]
kd = [5.0, 5.0]
[[controllers]]
name = "PDR"
type = "pdr"
kp = [10.0, 10.0]
kd = [5.0, 5.0]
s = [5.0, 5.0]
kappa = 0.5
bound = { d0 = 1.0, d1 = 0.5 }
[[controllers]]
name = "PDRF"
type = "pdrf"
gains = "gains.toml"
s = [5.0, 5.0]
kappa = 0.5
bound = { d0 = 1.0 }
"#
    .to_string()
}

fn edit(from: &str, to: &str) -> String {
    rep(&base(), from, to)
}

/// The paper's learning scenario: models beside it, 1 s iterations, 2 of them, a checkpoint
/// every 2.
fn learn_text() -> String {
    let t = repo_text("scenarios/paper_learn.toml").replace("../models/", "");
    let t = rep(&t, "duration = 4.0 ", "duration = 1.0 ");
    let t = rep(&t, "steady_state_window = 1.0", "steady_state_window = 0.5");
    let t = rep(&t, "iterations = 500 ", "iterations = 2 ");
    rep(&t, "checkpoint_every = 50", "checkpoint_every = 2")
}

/// The paper's sweep scenario: models and gains beside it, 1 s runs.
fn sweep_text() -> String {
    let t = repo_text("scenarios/paper_sweep.toml").replace("../models/", "");
    let t = rep(&t, "\"paper_gains.toml\"", "\"gains.toml\"");
    let t = rep(&t, "duration = 10.0 ", "duration = 1.0 ");
    rep(&t, "steady_state_window = 2.0", "steady_state_window = 0.5")
}

/// The paper scenarios for `reproduce`, 1 s runs and 2 learning iterations, with the models
/// in the parent folder.
fn paper_text(name: &str) -> String {
    repo_text(&format!("scenarios/{name}.toml"))
        .replace("../models/", "../")
        .lines()
        .map(|l| {
            if l.starts_with("duration = ") {
                "duration = 1.0".to_string()
            } else if l.starts_with("steady_state_window = ") {
                "steady_state_window = 0.5".to_string()
            } else if l.starts_with("iterations = 500") {
                "iterations = 2".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
        + "\n"
}

/// Models, gains and the three scenarios (s.toml, l.toml, w.toml) in `dir/sub`.
fn project(dir: &Path, sub: &str) -> Result<(), String> {
    let at = |f: &str| {
        if sub.is_empty() {
            f.to_string()
        } else {
            format!("{sub}/{f}")
        }
    };
    put(
        dir,
        &at("two_link.urdf"),
        repo_text("models/two_link.urdf").as_bytes(),
    )?;
    put(
        dir,
        &at("two_link.xml"),
        repo_text("models/two_link.xml").as_bytes(),
    )?;
    put(
        dir,
        &at("gains.toml"),
        repo_text("scenarios/paper_gains.toml").as_bytes(),
    )?;
    put(dir, &at("s.toml"), base().as_bytes())?;
    put(dir, &at("l.toml"), learn_text().as_bytes())?;
    put(dir, &at("w.toml"), sweep_text().as_bytes())
}

/// The scenarios folder of `reproduce` at `dir/sub`; the models must be in its parent.
fn paper_folder(dir: &Path, sub: &str) -> Result<(), String> {
    for n in ["paper_learn", "paper_step", "paper_sine"] {
        put(dir, &format!("{sub}/{n}.toml"), paper_text(n).as_bytes())?;
    }
    put(
        dir,
        &format!("{sub}/paper_gains.toml"),
        repo_text("scenarios/paper_gains.toml").as_bytes(),
    )
}

/// A folder of the user's own files.
fn user_folder(dir: &Path, rel: &str) -> Result<(), String> {
    put(dir, &format!("{rel}/notes.txt"), b"my notes\n")?;
    put(dir, &format!("{rel}/data/measured.csv"), b"t,q\n0,0\n")
}

/// The golden files of s.toml in `golden/`.
fn golden(dir: &Path) -> Result<(), String> {
    tool_ok(
        dir,
        &["check", "s.toml", "--baseline", "golden", "--update"],
    )
}

/// Edits golden/base.json.
fn edit_golden(dir: &Path, f: impl Fn(&mut serde_json::Value)) -> Result<(), String> {
    let mut v: serde_json::Value =
        serde_json::from_str(&read(dir, "golden/base.json")?).map_err(|e| e.to_string())?;
    f(&mut v);
    put(
        dir,
        "golden/base.json",
        serde_json::to_string_pretty(&v).unwrap().as_bytes(),
    )
}

/// Makes the model file describe another plant (a heavier forearm).
fn change_model(dir: &Path, rel: &str) -> Result<(), String> {
    let t = read(dir, rel)?;
    put(
        dir,
        rel,
        rep(&t, "mass=\"0.7134\"", "mass=\"0.9\"").as_bytes(),
    )
}

/// Interrupts `learn SCENARIO --out OUT` once it has written a checkpoint; returns the
/// checkpoint's iteration.
fn learn_checkpoint(dir: &Path, scenario: &str, out: &str) -> Result<u64, String> {
    let cp = format!("{out}.checkpoint.json");
    let args = strings(&["learn", scenario, "--out", out, "--iterations", "20000"]);
    let cp2 = cp.clone();
    let o = interrupt_when(
        spawn(dir, &args),
        dir,
        "INT",
        &move |d: &Path| d.join(&cp2).exists(),
        Duration::from_millis(50),
    )?;
    if o.code != Some(130) {
        return Err(format!(
            "interrupted learn ended with {:?}: {}",
            o.code,
            clip(&o.stderr)
        ));
    }
    checkpoint_iteration(dir, &cp)
}

fn checkpoint_iteration(dir: &Path, cp: &str) -> Result<u64, String> {
    let v: serde_json::Value = serde_json::from_str(&read(dir, cp)?).map_err(|e| e.to_string())?;
    v["state"]["iteration"]
        .as_u64()
        .ok_or_else(|| "checkpoint without state.iteration".into())
}

fn edit_json(dir: &Path, rel: &str, f: impl Fn(&mut serde_json::Value)) -> Result<(), String> {
    let mut v: serde_json::Value =
        serde_json::from_str(&read(dir, rel)?).map_err(|e| format!("{rel}: {e}"))?;
    f(&mut v);
    put(dir, rel, serde_json::to_string(&v).unwrap().as_bytes())
}

/// Resumes `learn` up to `extra` iterations past the checkpoint `OUT.checkpoint.json`.
fn resume_args(scenario: &'static str, out: &'static str, extra: i64) -> ArgsFn {
    Box::new(move |d: &Path| {
        let it = checkpoint_iteration(d, &format!("{out}.checkpoint.json")).unwrap_or(2) as i64;
        strings(&[
            "learn",
            scenario,
            "--out",
            out,
            "--resume",
            "--iterations",
            &(it + extra).max(1).to_string(),
        ])
    })
}

/// A sweep checkpoint `OUT.checkpoint.json` made from a finished sweep's folder `full`,
/// holding the samples.csv rows that `keep` returns (header first).
fn sweep_checkpoint(
    dir: &Path,
    full: &str,
    out: &str,
    keep: impl Fn(Vec<String>) -> Vec<String>,
) -> Result<(), String> {
    let meta: serde_json::Value = serde_json::from_str(&read(dir, &format!("{full}/shard.json"))?)
        .map_err(|e| e.to_string())?;
    let csv = read(dir, &format!("{full}/samples.csv"))?;
    let rows = keep(csv.lines().map(str::to_string).collect());
    let cp = serde_json::json!({"meta": meta, "samples_csv": rows.join("\n") + "\n"});
    // Sealed as the tool seals its own: the cases test the checks behind the seal.
    put(
        dir,
        &format!("{out}.checkpoint.json"),
        cobot_track::util::fsguard::seal(cp).as_bytes(),
    )
}

/// [`edit_json`] of a sealed state file, sealed again afterwards as the tool would, so that
/// the field-by-field checks behind the integrity hash are what a case meets.
fn edit_sealed(dir: &Path, rel: &str, f: impl Fn(&mut serde_json::Value)) -> Result<(), String> {
    edit_json(dir, rel, |v| {
        if let Some(m) = v.as_object_mut() {
            m.remove(cobot_track::util::fsguard::INTEGRITY_KEY);
        }
        f(v)
    })?;
    let v: serde_json::Value =
        serde_json::from_str(&read(dir, rel)?).map_err(|e| format!("{rel}: {e}"))?;
    put(dir, rel, cobot_track::util::fsguard::seal(v).as_bytes())
}

/// Replaces the first `from` in the text of `rel` by `to`, as an editor would (no reseal).
fn edit_text(dir: &Path, rel: &str, from: &str, to: &str) -> Result<(), String> {
    let t = read(dir, rel)?;
    if !t.contains(from) {
        return Err(format!("{rel} holds no {from}"));
    }
    put(dir, rel, t.replacen(from, to, 1).as_bytes())
}

fn sample_of(line: &str) -> usize {
    line.split(',')
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or(usize::MAX)
}

/// Two shards s0, s1 of a 4-sample sweep.
fn shards(dir: &Path) -> Result<(), String> {
    for i in 0..2 {
        tool_ok(
            dir,
            &[
                "sweep",
                "w.toml",
                "--samples",
                "4",
                "--shard",
                &format!("{i}/2"),
                "--out",
                &format!("s{i}"),
                "--threads",
                "1",
            ],
        )?;
    }
    Ok(())
}

/// Any entry of `dir` whose name starts with `prefix`.
fn has_entry(dir: &Path, prefix: &str) -> Option<PathBuf> {
    std::fs::read_dir(dir).ok()?.flatten().find_map(|e| {
        e.file_name()
            .to_string_lossy()
            .starts_with(prefix)
            .then(|| e.path())
    })
}

fn metrics(dir: &Path, out: &str) -> Result<serde_json::Value, String> {
    serde_json::from_str(&read(dir, &format!("{out}/metrics.json"))?).map_err(|e| e.to_string())
}

/// A gravity-free copy of the arm.
fn weightless(dir: &Path) -> Result<(), String> {
    let t = repo_text("models/two_link.xml");
    put(
        dir,
        "nograv.xml",
        rep(&t, "gravity=\"0 0 -9.81\"", "gravity=\"0 0 0\"").as_bytes(),
    )
}

/// PD with an absurd gain on the gravity-free arm; the reference steps at `step` s.
fn absurd_pd(step: f64) -> String {
    format!(
        r#"name = "div"
duration = 1.0
[nominal]
urdf = "two_link.urdf"
[plant]
model = "nograv.xml"
timestep = 0.001
integrator = "rk4"
[reference]
type = "step"
amplitude = [0.2, 0.2]
time = {step}
[[controllers]]
name = "PD"
type = "pd"
kp = [1e12, 1e12]
kd = [1e9, 1e9]
"#
    )
}

fn nested(prefix: &str, text: &str) -> String {
    text.replace("\"two_link.", &format!("\"{prefix}two_link."))
        .replace("\"gains.toml\"", &format!("\"{prefix}gains.toml\""))
}

// ---------------------------------------------------------------------------------------
// Class 1: an output that is, holds, or lies inside an input
// ---------------------------------------------------------------------------------------

fn class1() -> Vec<Case> {
    let golden_prep = |d: &Path| golden(d);
    vec![
        Case::new(
            "run --out the folder that holds the scenario and the models",
            &["run", "proj/s.toml", "--out", "proj", "--force"],
        )
        .prep(|d| project(d, "proj"))
        .fails(&[&["s.toml", "inside", "contains", "input"]]),
        Case::new(
            "run --out the models folder",
            &["run", "s.toml", "--out", "models", "--force"],
        )
        .prep(|d| project(d, "models"))
        .prep(|d| put(d, "s.toml", nested("models/", &base()).as_bytes()))
        .fails(&[&["two_link", "inside", "contains", "input"]]),
        Case::new(
            "run --out the scenario file itself",
            &["run", "s.toml", "--out", "s.toml", "--force"],
        )
        .in_project()
        .fails(&[&["s.toml"]]),
        Case::new(
            "run through a symlinked folder --out the real folder",
            &["run", "lnk/s.toml", "--out", "proj", "--force"],
        )
        .prep(|d| project(d, "proj"))
        .prep(|d| symlink(d, "lnk", "proj"))
        .fails(&[&["s.toml", "inside", "contains", "input"]]),
        Case::new(
            "run --out a symlink to the folder of the inputs",
            &["run", "proj/s.toml", "--out", "lnk", "--force"],
        )
        .prep(|d| project(d, "proj"))
        .prep(|d| symlink(d, "lnk", "proj"))
        .fails(&[&["s.toml", "inside", "contains", "input", "lnk"]]),
        Case::new(
            "run --out the folder of the gains file",
            &["run", "s.toml", "--out", "g", "--force"],
        )
        .in_project()
        .prep(|d| rename(d, "gains.toml", "g.toml"))
        .prep(|d| put(d, "g/gains.toml", read(d, "g.toml")?.as_bytes()))
        .prep(|d| std::fs::remove_file(d.join("g.toml")).map_err(|e| e.to_string()))
        .prep(|d| {
            put(
                d,
                "s.toml",
                edit("\"gains.toml\"", "\"g/gains.toml\"").as_bytes(),
            )
        })
        .fails(&[&["gains.toml", "inside", "contains", "input"]]),
        Case::new(
            "learn --out the folder of its scenario",
            &["learn", "proj/l.toml", "--out", "proj", "--force"],
        )
        .prep(|d| project(d, "proj"))
        .fails(&[&["l.toml", "inside", "contains", "input"]]),
        Case::new(
            "sweep --out the folder of its scenario",
            &[
                "sweep",
                "proj/w.toml",
                "--samples",
                "2",
                "--out",
                "proj",
                "--force",
            ],
        )
        .prep(|d| project(d, "proj"))
        .fails(&[&["w.toml", "inside", "contains", "input"]]),
        Case::new(
            "render --out the folder of its scenario",
            &[
                "render",
                "proj/s.toml",
                "--controller",
                "PD",
                "--out",
                "proj",
                "--force",
                "--width",
                "64",
                "--height",
                "48",
            ],
        )
        .prep(|d| project(d, "proj"))
        .fails(&[&["s.toml", "inside", "contains", "input"]]),
        Case::new(
            "check --junit onto the golden file it compares with",
            &[
                "check",
                "s.toml",
                "--baseline",
                "golden",
                "--junit",
                "golden/base.json",
            ],
        )
        .in_project()
        .prep(golden_prep)
        .fails(&[&["base.json", "inside", "input"]]),
        Case::new(
            "check --junit onto the baseline folder",
            &[
                "check",
                "s.toml",
                "--baseline",
                "golden",
                "--junit",
                "golden",
            ],
        )
        .in_project()
        .prep(golden_prep)
        .fails(&[&["golden"]]),
        Case::new(
            "sweep-merge --out one of its shards",
            &["sweep-merge", "s0", "s1", "--out", "s0", "--force"],
        )
        .in_project()
        .prep(shards)
        .fails(&[&["s0", "inside", "contains", "input"]]),
        Case::new(
            "reproduce --out its scenarios folder",
            &[
                "reproduce",
                "--scenarios",
                "sc",
                "--out",
                "sc",
                "--force",
                "--no-video",
            ],
        )
        .in_project()
        .prep(|d| paper_folder(d, "sc"))
        .fails(&[&["paper_", "inside", "contains", "input"]]),
        Case::new(
            "reproduce --out the folder holding its scenarios folder and the models",
            &[
                "reproduce",
                "--scenarios",
                "proj/sc",
                "--out",
                "proj",
                "--force",
                "--no-video",
            ],
        )
        .prep(|d| project(d, "proj"))
        .prep(|d| paper_folder(d, "proj/sc"))
        .fails(&[&["paper_", "two_link", "inside", "contains", "input"]]),
        Case::new(
            "run --out a new folder inside the folder of the inputs (allowed)",
            &["run", "proj/s.toml", "--out", "proj/res"],
        )
        .prep(|d| project(d, "proj"))
        .succeeds()
        .outputs(&["proj/res"]),
        Case::new(
            "sweep-merge --out a new folder inside a shard (allowed)",
            &["sweep-merge", "s0", "s1", "--out", "s0/merged"],
        )
        .in_project()
        .prep(shards)
        .succeeds()
        .outputs(&["s0/merged"]),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 2: single-file outputs
// ---------------------------------------------------------------------------------------

fn class2() -> Vec<Case> {
    let with_pdrf_from_gdir = || {
        rep(
            &learn_text(),
            "[learning]",
            "[[controllers]]\nname = \"Fixed\"\ntype = \"pdrf\"\ngains = \"gdir/gains.toml\"\n\
             s = [5.0, 5.0]\nkappa = 0.5\nbound = { d0 = 1.0 }\n\n[learning]",
        )
    };
    vec![
        Case::new(
            "inventory --out the scenario",
            &["inventory", "s.toml", "--out", "s.toml"],
        )
        .in_project()
        .fails(&[&["s.toml"]]),
        Case::new(
            "inventory --out the model",
            &["inventory", "s.toml", "--out", "two_link.xml"],
        )
        .in_project()
        .fails(&[&["two_link.xml"]]),
        Case::new(
            "inventory --out an existing file without --force",
            &["inventory", "s.toml", "--out", "notes.json"],
        )
        .in_project()
        .file("notes.json", "{\"mine\": true}\n")
        .fails(&[&["notes.json"], &["exists", "--force"]]),
        Case::new(
            "inventory --out the scenario even with --force",
            &["inventory", "s.toml", "--out", "s.toml", "--force"],
        )
        .in_project()
        .fails(&[&["s.toml"]]),
        Case::new(
            "inventory --out a new file (allowed)",
            &["inventory", "s.toml", "--out", "inv.json"],
        )
        .in_project()
        .check(|d, o| {
            if o.code != Some(0) {
                return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
            }
            serde_json::from_str::<serde_json::Value>(&read(d, "inv.json")?)
                .map(|_| ())
                .map_err(|e| format!("inv.json is not JSON: {e}"))
        })
        .outputs(&["inv.json"]),
        Case::new(
            "check --junit over an existing file without --force",
            &[
                "check",
                "s.toml",
                "--baseline",
                "golden",
                "--junit",
                "report.xml",
            ],
        )
        .in_project()
        .prep(golden)
        .file("report.xml", "<mine/>\n")
        .fails(&[&["report.xml"], &["exists", "--force"]]),
        Case::new(
            "check --junit onto the scenario even with --force",
            &[
                "check",
                "s.toml",
                "--baseline",
                "golden",
                "--junit",
                "s.toml",
                "--force",
            ],
        )
        .in_project()
        .prep(golden)
        .fails(&[&["s.toml"]]),
        Case::new(
            "check --junit onto the nominal URDF",
            &[
                "check",
                "s.toml",
                "--baseline",
                "golden",
                "--junit",
                "two_link.urdf",
            ],
        )
        .in_project()
        .prep(golden)
        .fails(&[&["two_link.urdf"]]),
        Case::new(
            "check --update onto the scenario file (a scenario named like its golden file)",
            &[
                "check",
                "golden/base.json",
                "--baseline",
                "golden",
                "--update",
            ],
        )
        .in_project()
        .prep(|d| put(d, "golden/base.json", nested("../", &base()).as_bytes()))
        .fails(&[&["base.json"], &["inside", "input", "scenario"]]),
        Case::new(
            "learn --force writing gains.toml over a gains file it reads",
            &["learn", "l2.toml", "--out", "gdir", "--force"],
        )
        .in_project()
        .prep(move |d| put(d, "l2.toml", with_pdrf_from_gdir().as_bytes()))
        .prep(|d| {
            put(
                d,
                "gdir/gains.toml",
                repo_text("scenarios/paper_gains.toml").as_bytes(),
            )
        })
        .fails(&[&["gains.toml", "inside", "contains", "input"]]),
        Case::new(
            "learn --out a folder holding the user's gains.toml, without --force",
            &["learn", "l.toml", "--out", "res"],
        )
        .in_project()
        .file("res/gains.toml", "# mine\n")
        .fails(&[&["res"]]),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 3: --force over a folder of the user's own files
// ---------------------------------------------------------------------------------------

fn class3() -> Vec<Case> {
    let user = |d: &Path| user_folder(d, "res");
    vec![
        Case::new(
            "run --force over the user's folder",
            &["run", "s.toml", "--out", "res", "--force"],
        )
        .in_project()
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "run --force over a folder holding only a hidden file",
            &["run", "s.toml", "--out", "res", "--force"],
        )
        .in_project()
        .file("res/.keep", "")
        .fails(&[&["res"]]),
        Case::new(
            "learn --force over the user's folder",
            &["learn", "l.toml", "--out", "res", "--force"],
        )
        .in_project()
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "sweep --force over the user's folder",
            &[
                "sweep",
                "w.toml",
                "--samples",
                "2",
                "--out",
                "res",
                "--force",
            ],
        )
        .in_project()
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "render --force over the user's folder",
            &[
                "render",
                "s.toml",
                "--controller",
                "PD",
                "--out",
                "res",
                "--force",
                "--width",
                "64",
                "--height",
                "48",
            ],
        )
        .in_project()
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "reproduce --force over the user's folder",
            &[
                "reproduce",
                "--scenarios",
                "sc",
                "--out",
                "res",
                "--force",
                "--no-video",
            ],
        )
        .in_project()
        .prep(|d| paper_folder(d, "sc"))
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "sweep-merge --force over the user's folder",
            &["sweep-merge", "s0", "s1", "--out", "res", "--force"],
        )
        .in_project()
        .prep(shards)
        .prep(user)
        .fails(&[&["res"]]),
        Case::new(
            "run --force over the folder an earlier run wrote (allowed)",
            &["run", "s.toml", "--out", "res", "--force"],
        )
        .in_project()
        .prep(|d| tool_ok(d, &["run", "s.toml", "--out", "res"]))
        .succeeds()
        .outputs(&["res"]),
        Case::new(
            "learn --force over the folder an earlier learn wrote (allowed)",
            &["learn", "l.toml", "--out", "res", "--force"],
        )
        .in_project()
        .prep(|d| tool_ok(d, &["learn", "l.toml", "--out", "res"]))
        .succeeds()
        .outputs(&["res"]),
        Case::new(
            "run --force into an empty folder (allowed)",
            &["run", "s.toml", "--out", "res", "--force"],
        )
        .in_project()
        .prep(|d| mkdir(d, "res"))
        .succeeds()
        .outputs(&["res"]),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 4: counts the user gives are capped
// ---------------------------------------------------------------------------------------

fn class4() -> Vec<Case> {
    vec![
        Case::new(
            "sweep --threads 100000",
            &[
                "sweep",
                "w.toml",
                "--samples",
                "2",
                "--threads",
                "100000",
                "--out",
                "res",
            ],
        )
        .in_project()
        .fails(&[&["--threads"], LIMITED])
        .quick(10.0),
        Case::new(
            "sweep --samples 100000000000",
            &[
                "sweep",
                "w.toml",
                "--samples",
                "100000000000",
                "--out",
                "res",
            ],
        )
        .in_project()
        .fails(&[&["--samples"], LIMITED]),
        Case::new(
            "render --fps 1e9",
            &[
                "render",
                "s.toml",
                "--controller",
                "PD",
                "--out",
                "res",
                "--fps",
                "1e9",
            ],
        )
        .in_project()
        .fails(&[&["fps"], LIMITED]),
        Case::new(
            "render --width 100000 --height 100000",
            &[
                "render",
                "s.toml",
                "--controller",
                "PD",
                "--out",
                "res",
                "--width",
                "100000",
                "--height",
                "100000",
            ],
        )
        .in_project()
        .fails(&[&["width", "height", "size"], LIMITED]),
        Case::new(
            "render --fps 2000, above the control rate",
            &[
                "render",
                "s.toml",
                "--controller",
                "PD",
                "--out",
                "res",
                "--fps",
                "2000",
            ],
        )
        .in_project()
        .fails(&[&["fps"], LIMITED]),
        Case::new(
            "learn --iterations 1000000000000",
            &[
                "learn",
                "l.toml",
                "--out",
                "res",
                "--iterations",
                "1000000000000",
            ],
        )
        .in_project()
        .fails(&[&["--iterations"], LIMITED]),
        Case::new(
            "learning.iterations = 1000000000000 in the scenario",
            &["learn", "l.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| {
            put(
                d,
                "l.toml",
                rep(
                    &learn_text(),
                    "iterations = 2 ",
                    "iterations = 1000000000000 ",
                )
                .as_bytes(),
            )
        })
        .fails(&[&["iterations"], LIMITED]),
        Case::new(
            "bench --repeat 1000000000",
            &[
                "bench",
                "--scenarios",
                "sc",
                "--repeat",
                "1000000000",
                "--no-reproduce",
            ],
        )
        .in_project()
        .prep(|d| paper_folder(d, "sc"))
        .fails(&[&["--repeat"], LIMITED]),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 5: inputs of any size or kind
// ---------------------------------------------------------------------------------------

fn class5() -> Vec<Case> {
    let scenario_cap = cobot_track::util::fsguard::MAX_SCENARIO_BYTES;
    let model_cap = cobot_track::util::fsguard::MAX_MODEL_BYTES;
    let with_model = |m: &str| edit("model = \"two_link.xml\"", &format!("model = \"{m}\""));
    let m_zero = with_model("/dev/zero");
    let m_arm = with_model("arm.xml");
    let m_arm2 = m_arm.clone();
    let m_arm3 = m_arm.clone();
    // A guarded read answers in milliseconds; reading /dev/zero until memory runs out (4 GiB
    // here) takes seconds.
    let quick = 3.0;
    vec![
        Case::new("run /dev/zero", &["run", "/dev/zero", "--out", "res"])
            .fails(&[&["/dev/zero"], A_DEVICE])
            .limit(10)
            .quick(quick),
        Case::new("a FIFO as scenario", &["run", "s.toml", "--out", "res"])
            .prep(|d| project(d, ""))
            .prep(|d| std::fs::remove_file(d.join("s.toml")).map_err(|e| e.to_string()))
            .prep(|d| fifo(d, "s.toml"))
            .fails(&[&["s.toml"], A_FIFO])
            .limit(10)
            .quick(quick),
        Case::new(
            "a symlink to a folder as scenario",
            &["run", "s.toml", "--out", "res"],
        )
        .prep(|d| mkdir(d, "dir"))
        .prep(|d| symlink(d, "s.toml", "dir"))
        .fails(&[&["s.toml"], A_FOLDER])
        .limit(10)
        .quick(quick),
        Case::new(
            "a scenario larger than the cap",
            &["run", "big.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| {
            let mut t = base().into_bytes();
            t.extend_from_slice(b"# ");
            t.resize(scenario_cap as usize + 4096, b'x');
            t.push(b'\n');
            put(d, "big.toml", &t)
        })
        .fails(&[&["big.toml"], TOO_LARGE])
        .limit(10)
        .quick(quick),
        Case::new("/dev/zero as model", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(move |d| put(d, "s.toml", m_zero.as_bytes()))
            .fails(&[&["/dev/zero"], A_DEVICE])
            .limit(10)
            .quick(quick),
        Case::new("a FIFO as model", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(move |d| put(d, "s.toml", m_arm.as_bytes()))
            .prep(|d| fifo(d, "arm.xml"))
            .fails(&[&["arm.xml"], A_FIFO])
            .limit(10)
            .quick(quick),
        Case::new("a folder as model", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(move |d| put(d, "s.toml", m_arm2.as_bytes()))
            .prep(|d| mkdir(d, "arm.xml"))
            .fails(&[&["arm.xml"], A_FOLDER])
            .limit(10)
            .quick(quick),
        Case::new(
            "a model larger than the cap",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", m_arm3.as_bytes()))
        .prep(move |d| {
            let xml = repo_text("models/two_link.xml");
            let mut t = rep(&xml, "<mujoco model", "<!-- ").into_bytes();
            t.resize(model_cap as usize + 4096, b'x');
            t.extend_from_slice(b" -->\n<mujoco model");
            t.extend_from_slice(xml.split_once("<mujoco model").unwrap().1.as_bytes());
            put(d, "arm.xml", &t)
        })
        .fails(&[&["arm.xml"], TOO_LARGE])
        .limit(10)
        .quick(quick),
        Case::new(
            "/dev/zero as the nominal URDF",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| {
            put(
                d,
                "s.toml",
                edit("urdf = \"two_link.urdf\"", "urdf = \"/dev/zero\"").as_bytes(),
            )
        })
        .fails(&[&["/dev/zero"], A_DEVICE])
        .limit(10)
        .quick(quick),
        Case::new("a FIFO as gains file", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(|d| {
                put(
                    d,
                    "s.toml",
                    edit("\"gains.toml\"", "\"pipe_gains.toml\"").as_bytes(),
                )
            })
            .prep(|d| fifo(d, "pipe_gains.toml"))
            .fails(&[&["pipe_gains.toml"], A_FIFO])
            .limit(10)
            .quick(quick),
        Case::new(
            "a FIFO as tolerances.toml of check",
            &["check", "s.toml", "--baseline", "golden"],
        )
        .in_project()
        .prep(golden)
        .prep(|d| fifo(d, "golden/tolerances.toml"))
        .fails(&[&["tolerances.toml"], A_FIFO])
        .limit(10)
        .quick(quick),
        Case::new(
            "/dev/zero as the learning checkpoint",
            &["learn", "l.toml", "--out", "res", "--resume"],
        )
        .in_project()
        .prep(|d| symlink(d, "res.checkpoint.json", "/dev/zero"))
        .fails(&[&["checkpoint"], A_DEVICE])
        .limit(10)
        .quick(quick),
        Case::new(
            "model --urdf /dev/zero",
            &["model", "--urdf", "/dev/zero", "--q", "0,0", "--qd", "0,0"],
        )
        .fails(&[&["/dev/zero"], A_DEVICE])
        .limit(10)
        .quick(quick),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 6: interrupted commands leave no staging; stale staging is handled
// ---------------------------------------------------------------------------------------

fn staging_exists(d: &Path) -> bool {
    has_entry(d, ".res.partial").is_some()
}

fn frames_written(d: &Path) -> bool {
    has_entry(d, ".res.partial")
        .map(|s| s.join("frames/frame_00002.png").exists())
        .unwrap_or(false)
}

fn class6() -> Vec<Case> {
    let long = edit("duration = 1.0", "duration = 30.0");
    let long2 = long.clone();
    let render_long = edit("duration = 1.0", "duration = 20.0");
    let render_long2 = render_long.clone();
    let render_args = [
        "render",
        "s.toml",
        "--controller",
        "PD",
        "--out",
        "res",
        "--width",
        "320",
        "--height",
        "240",
    ];
    let ended = |_: &Path, o: &Outcome| {
        if o.stderr.contains("panicked") {
            return Err(format!("panicked: {}", clip(&o.stderr)));
        }
        Ok(())
    };
    let long_name = "A".repeat(300);
    vec![
        Case::new("run stopped by SIGINT", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(move |d| put(d, "s.toml", long.as_bytes()))
            .interrupt("INT", staging_exists, 300)
            .check(ended),
        Case::new("run stopped by SIGTERM", &["run", "s.toml", "--out", "res"])
            .in_project()
            .prep(move |d| put(d, "s.toml", long2.as_bytes()))
            .interrupt("TERM", staging_exists, 300)
            .check(ended),
        Case::new(
            "render stopped by SIGINT while writing frames",
            &render_args,
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", render_long.as_bytes()))
        .interrupt("INT", frames_written, 50)
        .check(ended),
        Case::new(
            "render stopped by SIGTERM while writing frames",
            &render_args,
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", render_long2.as_bytes()))
        .interrupt("TERM", frames_written, 50)
        .check(ended),
        Case::new(
            "learn stopped by SIGINT leaves only its checkpoint",
            &["learn", "l.toml", "--out", "res", "--iterations", "20000"],
        )
        .in_project()
        .interrupt("INT", |d| d.join("res.checkpoint.json").exists(), 50)
        .check(|d, o| {
            if o.code != Some(130) || !d.join("res.checkpoint.json").is_file() {
                return Err(format!("exit {:?}, {}", o.code, clip(&o.stderr)));
            }
            Ok(())
        })
        .outputs(&["res.checkpoint.json"]),
        Case::new(
            "sweep stopped by SIGTERM leaves only its checkpoint",
            &[
                "sweep",
                "w.toml",
                "--samples",
                "160",
                "--threads",
                "1",
                "--out",
                "res",
            ],
        )
        .in_project()
        .interrupt("TERM", staging_exists, 700)
        .check(|d, o| {
            if o.code != Some(130) || !d.join("res.checkpoint.json").is_file() {
                return Err(format!("exit {:?}, {}", o.code, clip(&o.stderr)));
            }
            Ok(())
        })
        .outputs(&["res.checkpoint.json"]),
        Case::new(
            "a run that fails while writing leaves no staging",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| {
            put(
                d,
                "s.toml",
                edit("name = \"PD\"", &format!("name = \"{long_name}\"")).as_bytes(),
            )
        })
        .check(|_, o| {
            if o.code == Some(0) || o.code.is_none() {
                return Err(format!("exit {:?}", o.code));
            }
            Ok(())
        }),
        Case::new(
            "staging of a dead process is removed or named",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| put(d, &format!(".res.partial-{DEAD_PID}/metrics.json"), b"{}\n"))
        .check(|d, o| {
            if o.code != Some(0) {
                return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
            }
            let name = format!(".res.partial-{DEAD_PID}");
            let said = o.stdout.contains(&name) || o.stderr.contains(&name);
            if d.join(&name).exists() && !said {
                return Err(format!("{name} is neither removed nor named"));
            }
            Ok(())
        })
        .outputs(&["res", &format!(".res.partial-{DEAD_PID}")]),
        Case::new(
            "staging of a live process is left alone",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| put(d, ".res.partial-1/metrics.json", b"{}\n"))
        .succeeds()
        .outputs(&["res"]),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 7: resuming after an input changed
// ---------------------------------------------------------------------------------------

fn class7() -> Vec<Case> {
    let sweep_full = |d: &Path| {
        tool_ok(
            d,
            &[
                "sweep",
                "w.toml",
                "--samples",
                "8",
                "--threads",
                "1",
                "--out",
                "full",
            ],
        )
    };
    let first_half = |rows: Vec<String>| {
        let mut v = vec![rows[0].clone()];
        v.extend(rows[1..].iter().filter(|l| sample_of(l) < 4).cloned());
        v
    };
    let changed = &["two_link.xml", "changed", "model"];
    let shard0 = [
        "sweep",
        "w.toml",
        "--samples",
        "4",
        "--shard",
        "0/2",
        "--out",
        "s0",
        "--threads",
        "1",
        "--keep-current",
    ];
    vec![
        Case::new(
            "sweep --keep-current keeps a shard of this very sweep",
            &shard0,
        )
        .in_project()
        .prep(shards)
        .check(|_, o| {
            if o.code == Some(0) && o.stdout.contains("complete for this sweep; kept") {
                Ok(())
            } else {
                Err(format!("code {:?}: {}{}", o.code, o.stdout, o.stderr))
            }
        }),
        Case::new(
            "sweep --keep-current recomputes a shard of a changed sweep, saying so",
            &shard0,
        )
        .in_project()
        .prep(shards)
        .prep(|d| change_model(d, "two_link.xml"))
        .check(|_, o| {
            let said = o.stderr.contains("shard 0/2 in s0 is stale")
                && o.stderr.contains("two_link.xml")
                && o.stderr.contains("recomputing");
            if o.code == Some(0) && said {
                Ok(())
            } else {
                Err(format!("code {:?}: {}", o.code, o.stderr))
            }
        })
        .outputs(&["s0"]),
        Case::new(
            "sweep-merge of a stale and a fresh shard names the change",
            &["sweep-merge", "s0", "s1", "--out", "m"],
        )
        .in_project()
        .prep(shards)
        .prep(|d| change_model(d, "two_link.xml"))
        .prep(|d| {
            tool_ok(
                d,
                &[
                    "sweep",
                    "w.toml",
                    "--samples",
                    "4",
                    "--shard",
                    "1/2",
                    "--out",
                    "s1",
                    "--threads",
                    "1",
                    "--force",
                ],
            )
        })
        .fails(&[&["s1 belongs to another sweep than s0"], &["two_link.xml"]]),
        Case::new("learn --resume after the model file changed", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| change_model(d, "two_link.xml"))
            .args_from(resume_args("l.toml", "res", 2))
            .fails(&[changed]),
        Case::new("learn --resume after the nominal URDF changed", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| {
                let t = read(d, "two_link.urdf")?;
                put(
                    d,
                    "two_link.urdf",
                    rep(&t, "<mass value=\"0.7134\"/>", "<mass value=\"0.9\"/>").as_bytes(),
                )
            })
            .args_from(resume_args("l.toml", "res", 2))
            .fails(&[&["two_link.urdf", "changed", "model"]]),
        Case::new("learn --resume --iterations below the checkpoint's", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .args_from(|_| {
                strings(&[
                    "learn",
                    "l.toml",
                    "--out",
                    "res",
                    "--resume",
                    "--iterations",
                    "1",
                ])
            })
            .fails(&[&["--iterations"]]),
        Case::new(
            "learn --resume after moving the whole folder (allowed)",
            &[],
        )
        .prep(|d| project(d, "a"))
        .prep(|d| learn_checkpoint(d, "a/l.toml", "a/res").map(|_| ()))
        .prep(|d| rename(d, "a", "b"))
        .args_from(resume_args("b/l.toml", "b/res", 2))
        .succeeds()
        .outputs(&["b/res", "b/res.checkpoint.json"]),
        Case::new(
            "sweep --resume after the model file changed",
            &[
                "sweep",
                "w.toml",
                "--samples",
                "8",
                "--threads",
                "1",
                "--out",
                "res",
                "--resume",
            ],
        )
        .in_project()
        .prep(sweep_full)
        .prep(move |d| sweep_checkpoint(d, "full", "res", first_half))
        .prep(|d| change_model(d, "two_link.xml"))
        .fails(&[changed]),
        Case::new(
            "sweep --resume after moving the whole folder (allowed)",
            &[
                "sweep",
                "b/w.toml",
                "--samples",
                "8",
                "--threads",
                "1",
                "--out",
                "b/res",
                "--resume",
            ],
        )
        .prep(|d| project(d, "a"))
        .prep(|d| {
            tool_ok(
                d,
                &[
                    "sweep",
                    "a/w.toml",
                    "--samples",
                    "8",
                    "--threads",
                    "1",
                    "--out",
                    "a/full",
                ],
            )
        })
        .prep(move |d| sweep_checkpoint(d, "a/full", "a/res", first_half))
        .prep(|d| rename(d, "a", "b"))
        .succeeds()
        .outputs(&["b/res", "b/res.checkpoint.json"]),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 8: state files are validated
// ---------------------------------------------------------------------------------------

fn class8() -> Vec<Case> {
    let tamper =
        |f: fn(&mut serde_json::Value)| move |d: &Path| edit_sealed(d, "res.checkpoint.json", f);
    let sweep_full = |d: &Path| {
        tool_ok(
            d,
            &[
                "sweep",
                "w.toml",
                "--samples",
                "8",
                "--threads",
                "1",
                "--out",
                "full",
            ],
        )
    };
    let resume_sweep = [
        "sweep",
        "w.toml",
        "--samples",
        "8",
        "--threads",
        "1",
        "--out",
        "res",
        "--resume",
    ];
    vec![
        Case::new("learning checkpoint edited by hand (integrity hash)", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| {
                edit_text(
                    d,
                    "res.checkpoint.json",
                    "\"iteration\":",
                    "\"iteration\":1",
                )
            })
            .args_from(resume_args("l.toml", "res", 0))
            .fails(&[
                &["res.checkpoint.json"],
                &["edited since the tool wrote it"],
            ]),
        Case::new("learning checkpoint without an integrity hash", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| {
                edit_json(d, "res.checkpoint.json", |v| {
                    v.as_object_mut().unwrap().remove("integrity");
                })
            })
            .args_from(resume_args("l.toml", "res", 0))
            .fails(&[&["no integrity hash"], &["--force"]]),
        Case::new(
            "sweep checkpoint edited by hand (integrity hash)",
            &resume_sweep,
        )
        .in_project()
        .prep(sweep_full)
        .prep(|d| sweep_checkpoint(d, "full", "res", |rows| rows[..3].to_vec()))
        .prep(|d| edit_text(d, "res.checkpoint.json", "\"samples\":8", "\"samples\":9"))
        .fails(&[&["sweep checkpoint was edited since the tool wrote it"]]),
        Case::new(
            "learning checkpoint with best_gains = [-5, 1e300, 10, 5]",
            &[],
        )
        .in_project()
        .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
        .prep(tamper(|v| {
            v["state"]["best_gains"] = serde_json::json!([-5.0, 1e300, 10.0, 5.0])
        }))
        .args_from(resume_args("l.toml", "res", 0))
        .fails(&[&["best_gains"]]),
        Case::new("learning checkpoint with best_gains = [-5, 1e300]", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(tamper(|v| {
                v["state"]["best_gains"] = serde_json::json!([-5.0, 1e300])
            }))
            .args_from(resume_args("l.toml", "res", 0))
            .fails(&[&["best_gains"]]),
        Case::new("learning checkpoint with theta = [1e300, 0, 0, 0]", &[])
            .in_project()
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(tamper(|v| {
                v["state"]["theta"] = serde_json::json!([1e300, 0.0, 0.0, 0.0])
            }))
            .args_from(resume_args("l.toml", "res", 0))
            .fails(&[&["theta"]]),
        Case::new("sweep checkpoint with a duplicated row", &resume_sweep)
            .in_project()
            .prep(sweep_full)
            .prep(|d| {
                sweep_checkpoint(d, "full", "res", |mut rows| {
                    let dup = rows[1].clone();
                    rows.insert(2, dup);
                    rows
                })
            })
            .fails(&[&["duplicat", "twice"]]),
        Case::new(
            "sweep checkpoint with a sample beyond --samples",
            &resume_sweep,
        )
        .in_project()
        .prep(sweep_full)
        .prep(|d| {
            sweep_checkpoint(d, "full", "res", |mut rows| {
                let extra = rows[1].replacen(&format!("{},", sample_of(&rows[1])), "777777,", 1);
                rows.push(extra);
                rows
            })
        })
        .fails(&[&["777777"]]),
        Case::new(
            "sweep-merge of a shard with a duplicated row",
            &["sweep-merge", "s0", "s1", "--out", "m"],
        )
        .in_project()
        .prep(shards)
        .prep(|d| {
            let csv = read(d, "s0/samples.csv")?;
            let lines: Vec<&str> = csv.lines().collect();
            let mut out: Vec<&str> = lines.clone();
            out.insert(2, lines[1]);
            put(d, "s0/samples.csv", (out.join("\n") + "\n").as_bytes())
        })
        .fails(&[&["duplicat", "twice"]]),
        Case::new(
            "gains file with best_cost = nan",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| {
            let t = read(d, "gains.toml")?;
            let i = t.find("best_cost = ").ok_or("no best_cost")?;
            let end = i + t[i..].find('\n').unwrap_or(t.len() - i);
            put(
                d,
                "gains.toml",
                format!("{}best_cost = nan{}", &t[..i], &t[end..]).as_bytes(),
            )
        })
        .fails(&[&["best_cost"]]),
        Case::new(
            "gains file with a negative best kp",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| {
            let t = read(d, "gains.toml")?;
            put(
                d,
                "gains.toml",
                rep(&t, "kp = [2000.0,", "kp = [-2000.0,").as_bytes(),
            )
        })
        .fails(&[&["best"]]),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 9: the regression gate compares everything
// ---------------------------------------------------------------------------------------

fn class9() -> Vec<Case> {
    let check = ["check", "s.toml", "--baseline", "golden"];
    let tol =
        |text: &'static str| move |d: &Path| put(d, "golden/tolerances.toml", text.as_bytes());
    vec![
        Case::new("golden file lacking a metric", &check)
            .in_project()
            .prep(golden)
            .prep(|d| {
                edit_golden(d, |v| {
                    v["controllers"]["PD"]["joints"][0]
                        .as_object_mut()
                        .unwrap()
                        .remove("rmse_deg");
                })
            })
            .fails(&[&["rmse_deg"]]),
        Case::new("golden file with every metric removed", &check)
            .in_project()
            .prep(golden)
            .prep(|d| {
                edit_golden(d, |v| {
                    for (_, c) in v["controllers"].as_object_mut().unwrap() {
                        for j in c["joints"].as_array_mut().unwrap() {
                            *j = serde_json::json!({});
                        }
                    }
                })
            })
            .fails(&[&["rmse_deg", "metric", "missing"]]),
        Case::new("golden file with an extra metric", &check)
            .in_project()
            .prep(golden)
            .prep(|d| {
                edit_golden(d, |v| {
                    v["controllers"]["PD"]["joints"][0]["wobble_deg"] = serde_json::json!(1.0);
                })
            })
            .fails(&[&["wobble_deg"]]),
        Case::new("negative relative tolerance", &check)
            .in_project()
            .prep(golden)
            .prep(tol(
                "[default]\nrel = 0.01\nabs = 1e-9\n[metrics.rmse_deg]\nrel = -0.5\nabs = 0.0\n",
            ))
            .fails(&[&["tolerances.toml"], &["rel", "rmse_deg"]]),
        Case::new("negative default tolerance", &check)
            .in_project()
            .prep(golden)
            .prep(tol("[default]\nrel = 0.01\nabs = -1.0\n"))
            .fails(&[&["tolerances.toml"], &["abs", "default"]]),
        Case::new("NaN tolerance", &check)
            .in_project()
            .prep(golden)
            .prep(tol("[default]\nrel = nan\nabs = 1e-9\n"))
            .fails(&[&["tolerances.toml"], &["rel", "NaN", "nan"]]),
        Case::new("infinite tolerance", &check)
            .in_project()
            .prep(golden)
            .prep(tol(
                "[default]\nrel = 0.01\nabs = 1e-9\n[metrics.effort]\nrel = inf\nabs = 0.0\n",
            ))
            .fails(&[&["tolerances.toml"], &["effort", "inf"]]),
        Case::new("tolerance naming an unknown metric", &check)
            .in_project()
            .prep(golden)
            .prep(tol(
                "[default]\nrel = 0.01\nabs = 1e-9\n[metrics.rmse_dge]\nrel = 0.1\nabs = 0.0\n",
            ))
            .fails(&[&["rmse_dge"]]),
        Case::new("unchanged golden files pass (control)", &check)
            .in_project()
            .prep(golden)
            .succeeds(),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 10: NaN is never agreement
// ---------------------------------------------------------------------------------------

fn class10() -> Vec<Case> {
    let model = |q: &str, qd: &str, mujoco: bool| {
        let mut a = vec!["model", "--urdf", "two_link.urdf", "--q", q, "--qd", qd];
        if mujoco {
            a.push("--mujoco");
        }
        Case::new(
            &format!(
                "model --q {q} --qd {qd}{}",
                if mujoco { " --mujoco" } else { "" }
            ),
            &a,
        )
        .in_project()
        .fails(&[&["finite", "NaN"]])
    };
    // (q = 1e308 rad alone is an angle the tree model evaluates finitely, and MuJoCo agrees;
    // velocities of 1e200 overflow the bias on both sides.)
    vec![
        model("1e308,1e308", "1e200,1e200", true),
        model("1e308,1e308", "1e308,1e308", false),
        model("0,0", "1e300,1e300", true),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 11: divergence time
// ---------------------------------------------------------------------------------------

fn class11() -> Vec<Case> {
    let diverged_time = |d: &Path| -> Result<f64, String> {
        let m = metrics(d, "res")?;
        m["controllers"]["PD"]["diverged"]["time"]
            .as_f64()
            .ok_or_else(|| "PD did not diverge".to_string())
    };
    vec![
        Case::new(
            "PD with an absurd gain, step at 0.5 s: diverged.time >= 0.5",
            &["run", "div.toml", "--out", "res"],
        )
        .in_project()
        .prep(weightless)
        .file("div.toml", absurd_pd(0.5))
        .check(move |d, _| {
            let t = diverged_time(d)?;
            if t < 0.5 {
                return Err(format!("diverged.time = {t} s, before the step at 0.5 s"));
            }
            Ok(())
        })
        .outputs(&["res"]),
        Case::new(
            "divergence time not before the last logged step (step at 0.3 s)",
            &["run", "div.toml", "--out", "res"],
        )
        .in_project()
        .prep(weightless)
        .file("div.toml", absurd_pd(0.3))
        .check(move |d, _| {
            let t = diverged_time(d)?;
            let csv = read(d, "res/PD.csv")?;
            let last: f64 = csv
                .lines()
                .last()
                .and_then(|l| l.split(',').next())
                .and_then(|s| s.parse().ok())
                .unwrap_or(0.0);
            if t < last {
                return Err(format!(
                    "diverged.time = {t} s but the log runs to {last} s"
                ));
            }
            Ok(())
        })
        .outputs(&["res"]),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 12: physically meaningless inputs
// ---------------------------------------------------------------------------------------

fn class12() -> Vec<Case> {
    let noise = edit(
        "kind = \"sine\"\njoint = \"joint1\"\namplitude = 0.3\nfrequency = 3.0",
        "kind = \"noise\"\njoint = \"joint1\"\nstd = 0.3\ncutoff_hz = 100000.0",
    );
    let name_case = |len: usize| {
        let t = rep(
            &edit("duration = 1.0", "duration = 20.0"),
            "name = \"PD\"",
            &format!("name = \"{}\"", "A".repeat(len)),
        );
        Case::new(
            &format!("a controller name of {len} characters is refused before simulating"),
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", t.as_bytes()))
        .fails(&[&["controllers[0]"]])
        .quick(3.0)
    };
    vec![
        Case::new(
            "noise cutoff far above the control rate",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", noise.as_bytes()))
        .check(|_, o| {
            if o.code == Some(0) {
                let all = format!("{}{}", o.stdout, o.stderr).to_lowercase();
                if all.contains("warn") && all.contains("cutoff") {
                    return Ok(());
                }
                return Err("accepted silently".into());
            }
            let err = o
                .stderr
                .lines()
                .find(|l| l.starts_with("error: "))
                .unwrap_or("");
            if err.contains("cutoff_hz") {
                Ok(())
            } else {
                Err(format!(
                    "refused without naming cutoff_hz: {}",
                    clip(&o.stderr)
                ))
            }
        })
        .outputs(&["res"]),
        name_case(300),
        name_case(252),
    ]
    .into_iter()
    .chain(real_arms_class12())
    .collect()
}

/// Wildcards and lists of bodies and joints, factor bounds and inertia floors: an absurd
/// list, an absurd factor or floor is refused before anything is written; a wildcard run
/// writes its folder only.
fn real_arms_class12() -> Vec<Case> {
    let many = format!("bodies = [{}]", vec!["\"link1\""; 100_000].join(", "));
    let many = edit("body = \"link2\"", &many);
    let wild = edit("body = \"link2\"", "body = \"*\"");
    let floor = rep(
        &edit(
            "kp = [10.0, 10.0]\nkd = [5.0, 5.0]\n[[controllers]]\nname = \"PDR\"",
            "gains = { bandwidth = 5.0, damping_ratio = 1.0, inertia_floor = { inertia = 1e300 } }\n[[controllers]]\nname = \"PDR\"",
        ),
        "duration = 1.0",
        "duration = 20.0",
    );
    let learn = rep(
        &learn_text(),
        "[learning]\n",
        "[learning]\nmin = \"x1e400\"\nmax = \"x10\"\n",
    );
    let learn = rep(&learn, "\nmin = [1.0, 0.5, 1.0, 0.5]", "");
    let learn = rep(&learn, "\nmax = [2000.0, 200.0, 500.0, 50.0]", "");
    vec![
        Case::new(
            "a list of 100000 bodies is refused at the first repeat",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", many.as_bytes()))
        .fails(&[&["bodies[0].bodies[1]"], &["listed twice"]])
        .quick(3.0),
        Case::new(
            "an inertia floor of 1e300 is refused before simulating",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", floor.as_bytes()))
        .fails(&[&["inertia_floor.inertia = 1e300"]])
        .quick(3.0),
        Case::new(
            "a learning factor beyond the numbers is refused",
            &["learn", "l.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "l.toml", learn.as_bytes()))
        .fails(&[&["learning.min = \"x1e400\""]])
        .quick(3.0),
        Case::new(
            "a wildcard body writes the run's folder only",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", wild.as_bytes()))
        .succeeds()
        .outputs(&["res"]),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 13: messages
// ---------------------------------------------------------------------------------------

fn class13() -> Vec<Case> {
    let kappa = {
        let b = base();
        // The second [[controllers]] table's kappa.
        let i = b.find("kappa = 0.5").unwrap();
        format!(
            "{}kappa = \"big\"{}",
            &b[..i],
            &b[i + "kappa = 0.5".len()..]
        )
    };
    let second_body = edit(
        "[[plant.perturbation.joints]]",
        "[[plant.perturbation.bodies]]\nbody = \"link1\"\nmass_scale = \"heavy\"\n[[plant.perturbation.joints]]",
    );
    let long_line = edit(
        "duration = 1.0",
        &format!("duration = \"{}\"", "x".repeat(400 * 1024)),
    );
    let long_key = edit(
        "duration = 1.0",
        &format!("duration = 1.0\n{} = 1", "k".repeat(400 * 1024)),
    );
    let digits = edit(
        "steady_state_window = 0.5",
        &format!("steady_state_window = 1{}.0", "0".repeat(308)),
    );
    let mjcf = repo_text("models/two_link.xml");
    let geom_line = mjcf
        .lines()
        .position(|l| l.contains("<geom name=\"link1\""))
        .unwrap()
        + 1;
    let bad_attr = rep(
        &mjcf,
        "<geom name=\"link1\" type=\"capsule\"",
        "<geom name=\"link1\" bogusattribute_with_a_long_name=\"1\" type=\"capsule\"",
    );
    let torque = r#"name = "jt"
duration = 0.5
[nominal]
urdf = "two_link.urdf"
[plant]
model = "two_link.xml"
[reference]
type = "step"
amplitude = [10.0, 0.0]
[[controllers]]
name = "PD"
type = "pd"
kp = [1e308, 10.0]
kd = [5.0, 5.0]
"#;
    let long_out = "o".repeat(250);
    let long_q = "a".repeat(100 * 1024);
    vec![
        Case::new(
            "type error in the 2nd [[controllers]] names kappa and the table",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", kappa.as_bytes()))
        .fails(&[&["kappa"], &["controllers[1]", "controllers #2", "2nd"]]),
        Case::new(
            "type error in the 2nd [[plant.perturbation.bodies]] names the key and the table",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", second_body.as_bytes()))
        .fails(&[&["mass_scale"], &["bodies[1]", "bodies #2", "2nd"]]),
        Case::new(
            "a 400 KB source line is not echoed whole",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", long_line.as_bytes()))
        .fails_short(&[&["duration"]]),
        Case::new(
            "a 400 KB key is not echoed whole",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", long_key.as_bytes()))
        .fails_short(&[&["unknown"]]),
        Case::new(
            "a 309-digit number is not echoed whole",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| put(d, "s.toml", digits.as_bytes()))
        .fails_short(&[&["steady_state_window"]]),
        Case::new("a 100 KB command-line value is not echoed whole", &[])
            .in_project()
            .args_from(move |_| {
                strings(&[
                    "model",
                    "--urdf",
                    "two_link.urdf",
                    "--q",
                    &long_q,
                    "--qd",
                    "0,0",
                ])
            })
            .fails_short(&[&["--q"]]),
        Case::new(
            "MuJoCo's load error is read in full",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .file("arm.xml", bad_attr)
        .prep(|d| {
            put(
                d,
                "s.toml",
                edit("model = \"two_link.xml\"", "model = \"arm.xml\"").as_bytes(),
            )
        })
        .fails_with(vec![
            vec!["bogusattribute_with_a_long_name".to_string()],
            vec![format!("line {geom_line}")],
        ]),
        Case::new("no arguments", &[]).fails(&[&["command"]]),
        Case::new(
            "--out through a regular file",
            &["run", "s.toml", "--out", "f.txt/res"],
        )
        .in_project()
        .file("f.txt", "mine\n")
        .fails(&[
            &["f.txt"],
            &["not a folder", "not a directory", "is a file"],
        ]),
        Case::new("a long but valid --out name", &[])
            .in_project()
            .args_from({
                let o = long_out.clone();
                move |_| strings(&["run", "s.toml", "--out", &o])
            })
            .succeeds()
            .outputs(&[&long_out]),
        Case::new(
            "joints are numbered from 1 in a divergence reason",
            &["run", "jt.toml", "--out", "res"],
        )
        .in_project()
        .file("jt.toml", torque)
        .check(|d, _| {
            let m = metrics(d, "res")?;
            let why = m["controllers"]["PD"]["diverged"]["reason"]
                .as_str()
                .ok_or("PD did not diverge")?
                .to_string();
            if why.contains("joint 1") && !why.contains("joint 0") {
                Ok(())
            } else {
                Err(format!("reason: {why}"))
            }
        })
        .outputs(&["res"]),
    ]
}

// ---------------------------------------------------------------------------------------
// The tests
// ---------------------------------------------------------------------------------------

fn all_classes() -> Vec<(u8, &'static str, Vec<Case>)> {
    vec![
        (1, "outputs that are, hold or lie inside an input", class1()),
        (2, "single-file outputs", class2()),
        (3, "--force over the user's folders", class3()),
        (
            4,
            "counts are capped",
            [class4(), model_size_cases()]
                .into_iter()
                .flatten()
                .collect(),
        ),
        (
            5,
            "inputs of any size or kind",
            [class5(), model_file_cases()]
                .into_iter()
                .flatten()
                .collect(),
        ),
        (6, "staging on interruption", class6()),
        (
            7,
            "resume after an input changed",
            [class7(), model_file_resume_cases()]
                .into_iter()
                .flatten()
                .collect(),
        ),
        (8, "state files are validated", class8()),
        (9, "the regression gate compares everything", class9()),
        (10, "NaN is never agreement", class10()),
        (11, "divergence time", class11()),
        (12, "physically meaningless inputs", class12()),
        (13, "messages", class13()),
        (14, "staging proved abandoned by its marker", class14()),
        (15, "repeated signals keep the checkpoint", class15()),
        (16, "--force and edited or added files", class16()),
    ]
}

fn class(k: u8) {
    let (n, title, cases) = all_classes()
        .into_iter()
        .find(|(n, _, _)| *n == k)
        .expect("a class");
    run_class(n, title, cases);
}

#[test]
fn every_class_has_cases() {
    let classes = all_classes();
    let total: usize = classes.iter().map(|(_, _, c)| c.len()).sum();
    for (k, title, c) in &classes {
        assert!(!c.is_empty(), "class {k} ({title}) has no case");
    }
    let mut names: Vec<&str> = classes
        .iter()
        .flat_map(|(_, _, c)| c.iter().map(|c| c.what.as_str()))
        .collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), total, "two cases share a name");
    println!(
        "data safety: {total} cases defined over {} classes",
        classes.len()
    );
    assert!(total >= 45, "{total} cases");
}

/// `n` as docs/safety.md writes it: thousands separators from 10,000 on.
fn grouped(n: u64) -> String {
    let s = n.to_string();
    if n < 10_000 {
        return s;
    }
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

#[test]
fn docs_safety_states_every_cap() {
    use cobot_track::util::fsguard as g;
    let doc = repo_text("docs/safety.md");
    let mib = |b: u64| format!("{} MiB", b >> 20);
    let mut stated = vec![
        mib(g::MAX_SCENARIO_BYTES),
        mib(g::MAX_MODEL_BYTES),
        mib(g::MAX_SMALL_STATE_BYTES),
        format!("{} GiB", g::MAX_STATE_BYTES >> 30),
        format!("{} bytes", g::MAX_NAME_LEN),
        format!("{}", g::MAX_FPS),
    ];
    for n in [
        g::MAX_THREADS,
        g::MAX_SAMPLES,
        g::MAX_ITERATIONS,
        g::MAX_IMAGE_SIDE,
        g::MAX_FRAMES,
        g::MAX_REPEAT,
        cobot_track::sweep::MAX_SAMPLES_PER_RUN as u64,
        cobot_track::scenario::MAX_CONTROL_STEPS,
        cobot_track::scenario::MAX_PHYSICS_STEPS,
    ] {
        stated.push(grouped(n));
    }
    stated.push(g::MANIFEST_NAME.to_string());
    for s in &stated {
        assert!(
            doc.contains(s.as_str()),
            "docs/safety.md does not state {s}"
        );
    }
}

#[test]
fn class01_outputs_never_hit_inputs() {
    class(1);
}

#[test]
fn class02_single_file_outputs() {
    class(2);
}

#[test]
fn class03_force_replaces_only_the_tools_folders() {
    class(3);
}

#[test]
fn class04_counts_are_capped() {
    class(4);
}

#[test]
fn class05_inputs_of_any_size_or_kind() {
    class(5);
}

#[test]
fn class06_no_staging_left_behind() {
    class(6);
}

#[test]
fn class07_resume_checks_the_inputs() {
    class(7);
}

#[test]
fn class08_state_files_are_validated() {
    class(8);
}

#[test]
fn class09_check_compares_everything() {
    class(9);
}

#[test]
fn class10_nan_is_never_agreement() {
    class(10);
}

#[test]
fn class11_divergence_time() {
    class(11);
}

#[test]
fn class12_meaningless_inputs() {
    class(12);
}

#[test]
fn class13_messages() {
    class(13);
}

// ---------------------------------------------------------------------------------------
// Class 14: staging is removed only when its marker proves it abandoned (issue 20)
// ---------------------------------------------------------------------------------------

fn proc_text(p: &str) -> String {
    std::fs::read_to_string(p)
        .unwrap_or_default()
        .trim()
        .to_string()
}

/// Field 22 (starttime) of `/proc/PID/stat`.
fn proc_start(pid: u32) -> u64 {
    let stat = proc_text(&format!("/proc/{pid}/stat"));
    let rest = &stat[stat.rfind(')').map_or(0, |i| i + 1)..];
    rest.split_whitespace()
        .nth(19)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0)
}

/// A staging marker as the tool writes it, with this machine's host, boot and pid
/// namespace unless `host` or `ns` replace them.
fn marker(host: Option<&str>, ns: Option<&str>, pid: u32, start: u64) -> String {
    let ns_here = std::fs::read_link("/proc/self/ns/pid")
        .map(|p| p.to_string_lossy().into_owned())
        .unwrap_or_default();
    serde_json::json!({
        "format": "cobot-track-staging/1",
        "run_id": "0123456789abcdef",
        "host": host.map_or_else(|| proc_text("/proc/sys/kernel/hostname"), str::to_string),
        "boot_id": proc_text("/proc/sys/kernel/random/boot_id"),
        "pid_ns": ns.map_or(ns_here, str::to_string),
        "pid": pid,
        "proc_start": start,
        "created_unix_s": 1_700_000_000u64,
    })
    .to_string()
}

/// A staging-named folder `name` holding a results file and, when given, `marker` as its
/// marker.
fn staging_folder(name: &str, marker_text: Option<String>) -> impl Fn(&Path) -> Result<(), String> {
    let name = name.to_string();
    move |d: &Path| {
        put(d, &format!("{name}/metrics.json"), b"{\"mine\": true}\n")?;
        if let Some(m) = &marker_text {
            put(d, &format!("{name}/.cobot-track-staging"), m.as_bytes())?;
        }
        Ok(())
    }
}

/// `run s.toml --out res` succeeds and leaves `.res.partial-DEAD` exactly as it was (the
/// harness checks it is unchanged: only `res` is a declared output).
fn kept(what: &str, marker_text: Option<String>) -> Case {
    Case::new(what, &["run", "s.toml", "--out", "res"])
        .in_project()
        .prep(staging_folder(
            &format!(".res.partial-{DEAD_PID}"),
            marker_text,
        ))
        .succeeds()
        .outputs(&["res"])
}

/// `run s.toml --out res` succeeds and removes `name`.
fn removed(what: &str, name: String, marker_text: String) -> Case {
    let n2 = name.clone();
    Case::new(what, &["run", "s.toml", "--out", "res"])
        .in_project()
        .prep(staging_folder(&name, Some(marker_text)))
        .check(move |d, o| {
            if o.code != Some(0) {
                return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
            }
            if d.join(&n2).exists() {
                return Err(format!("{n2} was proved abandoned but is still there"));
            }
            Ok(())
        })
        .outputs(&["res", &name])
}

fn class14() -> Vec<Case> {
    let dead = |host: Option<&str>, ns: Option<&str>| Some(marker(host, ns, DEAD_PID, 12345));
    let name = format!(".res.partial-{DEAD_PID}");
    let valid = marker(None, None, DEAD_PID, 12345);
    let name2 = name.clone();
    let valid2 = valid.clone();
    vec![
        kept(
            "a user folder named like staging, without a marker, stays",
            None,
        ),
        kept(
            "staging of a dead pid on another host stays",
            dead(Some("another-host.example"), None),
        ),
        kept(
            "staging of a dead pid in another pid namespace stays",
            dead(None, Some("pid:[1]")),
        ),
        // A live process writing the same output: the staging stays and the second
        // writer is refused before it writes anything.
        Case::new(
            "staging of a live process (same pid and start time) stays, and a second writer of its output is refused",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(staging_folder(
            &format!(".res.partial-{DEAD_PID}"),
            Some(marker(None, None, 1, proc_start(1))),
        ))
        .fails(&[&["another run (process 1 on"], &["is writing it now"]]),
        kept(
            "staging with a corrupted marker stays",
            Some("{\"format\": \"cobot-track-staging/1\", \"pid\": 4".into()),
        ),
        kept(
            "staging with a marker of another format stays",
            Some(valid.replace("cobot-track-staging/1", "cobot-track-staging/9")),
        ),
        kept(
            "staging with a marker holding an unknown field stays",
            Some(valid.replace("\"boot_id\"", "\"x\":1,\"boot_id\"")),
        ),
        kept("staging whose marker is empty stays", Some(String::new())),
        Case::new(
            "staging whose marker is a symbolic link stays",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .file("valid-marker.json", valid.clone())
        .prep(staging_folder(&name, None))
        .prep({
            let n = name.clone();
            move |d| {
                symlink(
                    d,
                    &format!("{n}/.cobot-track-staging"),
                    "../valid-marker.json",
                )
            }
        })
        .succeeds()
        .outputs(&["res"]),
        Case::new(
            "a staging name that is a symbolic link to a marked folder stays",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(staging_folder("marked", Some(valid.clone())))
        .prep({
            let n = name.clone();
            move |d| symlink(d, &n, "marked")
        })
        .succeeds()
        .outputs(&["res"]),
        Case::new(
            "a user file named like the tool's temporary file stays",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(|d| put(d, &format!(".cobot-track-{DEAD_PID}-0.tmp"), b"mine\n"))
        .succeeds()
        .outputs(&["res"]),
        Case::new(
            "a user file put into abandoned staging after the tool's last write stays, and so does the folder",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(staging_folder(&name, Some(valid.clone())))
        .prep({
            let n = name.clone();
            move |d| {
                // Later than the marker's time by more than any clock tick.
                std::thread::sleep(std::time::Duration::from_millis(50));
                put(d, &format!("{n}/my_notes.txt"), b"mine\n")
            }
        })
        .succeeds()
        .outputs(&["res"]),
        removed(
            "staging proved abandoned (same host and namespace, dead pid) is removed",
            name.clone(),
            valid.clone(),
        ),
        removed(
            "staging of a reused pid (alive, another start time) is removed",
            ".res.partial-1".into(),
            marker(None, None, 1, proc_start(1) + 1),
        ),
        Case::new(
            "results moved aside by a dead forced replacement are restored",
            &["run", "s.toml", "--out", "res"],
        )
        .in_project()
        .prep(move |d| {
            // The old results first, then the marker: as the tool moves them aside (their
            // files are older than its last touch of the marker).
            let aside = format!("{name2}.old");
            put(
                d,
                &format!("{aside}/previous/metrics.json"),
                b"{\"old\": 1}\n",
            )?;
            put(
                d,
                &format!("{aside}/.cobot-track-staging"),
                valid2.as_bytes(),
            )
        })
        .check(|d, o| {
            // The target was missing, so the old results are put back first; the run then
            // refuses to replace them without --force.
            let old = read(d, "res/metrics.json")?;
            if old != "{\"old\": 1}\n" || o.code == Some(0) {
                return Err(format!(
                    "res/metrics.json = {old:?}, exit {:?}: {}",
                    o.code,
                    clip(&o.stderr)
                ));
            }
            Ok(())
        })
        .outputs(&["res", &format!(".res.partial-{DEAD_PID}.old")]),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 15: repeated signals never lose the checkpoint (issue 20)
// ---------------------------------------------------------------------------------------

/// Exit 130, a checkpoint `res.checkpoint.json` that parses, and the tool saying so.
fn checkpointed(_: &Path, o: &Outcome) -> Result<(), String> {
    if o.code != Some(130) || !o.stderr.contains("checkpoint written") {
        return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
    }
    Ok(())
}

fn checkpoint_parses(d: &Path) -> Result<(), String> {
    serde_json::from_str::<serde_json::Value>(&read(d, "res.checkpoint.json")?)
        .map(|_| ())
        .map_err(|e| format!("the checkpoint does not parse: {e}"))
}

fn class15() -> Vec<Case> {
    let sweep = [
        "sweep",
        "w.toml",
        "--samples",
        "160",
        "--threads",
        "1",
        "--out",
        "res",
    ];
    let only_on_stop = rep(
        &learn_text(),
        "checkpoint_every = 2",
        "checkpoint_every = 0",
    );
    let only_on_stop2 = only_on_stop.clone();
    let learn = ["learn", "l.toml", "--out", "res", "--iterations", "20000"];
    let both = |d: &Path, o: &Outcome| {
        checkpointed(d, o)?;
        checkpoint_parses(d)
    };
    vec![
        Case::new("sweep: two SIGTERMs 5 ms apart keep the checkpoint", &sweep)
            .in_project()
            .interrupt("TERM", staging_exists, 700)
            .then_signal("TERM", 5)
            .check(both)
            .outputs(&["res.checkpoint.json"]),
        Case::new(
            "sweep: SIGTERM, SIGINT and SIGTERM keep the checkpoint",
            &sweep,
        )
        .in_project()
        .interrupt("TERM", staging_exists, 700)
        .then_signal("INT", 1)
        .then_signal("TERM", 30)
        .check(both)
        .outputs(&["res.checkpoint.json"]),
        Case::new("learn: two SIGINTs keep the only checkpoint", &learn)
            .in_project()
            .prep(move |d| put(d, "l.toml", only_on_stop.as_bytes()))
            .interrupt("INT", staging_exists, 300)
            .then_signal("INT", 2)
            .check(both)
            .outputs(&["res.checkpoint.json"]),
        Case::new(
            "learn: a burst of five SIGTERMs keeps the checkpoint",
            &learn,
        )
        .in_project()
        .prep(move |d| put(d, "l.toml", only_on_stop2.as_bytes()))
        .interrupt("TERM", staging_exists, 300)
        .then_signal("TERM", 0)
        .then_signal("TERM", 0)
        .then_signal("INT", 10)
        .then_signal("TERM", 50)
        .check(both)
        .outputs(&["res.checkpoint.json"]),
    ]
}

// ---------------------------------------------------------------------------------------
// Class 16: --force never replaces an edited or added file (issue 20)
// ---------------------------------------------------------------------------------------

/// A folder `res` the tool wrote (`run s.toml --out res`), then `change` applied to it.
fn written_then(change: impl Fn(&Path) -> Result<(), String> + 'static) -> Case {
    Case::new("", &["run", "s.toml", "--out", "res", "--force"])
        .in_project()
        .prep(|d| tool_ok(d, &["run", "s.toml", "--out", "res"]))
        .prep(change)
}

fn named(mut c: Case, what: &str) -> Case {
    c.what = what.to_string();
    c
}

fn class16() -> Vec<Case> {
    vec![
        named(
            written_then(|d| put(d, "res/metrics.json", b"{\"edited\": true}\n")),
            "--force refuses a folder with an edited file, naming it",
        )
        .fails(&[&["metrics.json"], &["changed"]]),
        named(
            written_then(|d| {
                let t = read(d, "res/report.md")? + "my notes\n";
                put(d, "res/report.md", t.as_bytes())
            }),
            "--force refuses a folder with an appended-to file",
        )
        .fails(&[&["report.md"]]),
        named(
            written_then(|d| {
                let p = d.join("res/figures/lyapunov.png");
                let mut b = std::fs::read(&p).map_err(|e| e.to_string())?;
                b[100] ^= 1;
                std::fs::write(&p, b).map_err(|e| e.to_string())
            }),
            "--force refuses a folder with one bit flipped in a figure",
        )
        .fails(&[&["figures/lyapunov.png"]]),
        named(
            written_then(|d| put(d, "res/figures/mine.svg", b"<svg/>")),
            "--force refuses a folder with an added file, naming it",
        )
        .fails(&[&["figures/mine.svg"], &["added"]]),
        named(
            written_then(|d| {
                std::fs::remove_file(d.join("res/metrics.json")).map_err(|e| e.to_string())?;
                symlink(d, "res/metrics.json", "../s.toml")
            }),
            "--force refuses a folder where a file became a symbolic link",
        )
        .fails(&[&["metrics.json"]]),
        named(
            written_then(|d| {
                std::fs::remove_file(d.join("res/report.md")).map_err(|e| e.to_string())
            }),
            "--force replaces a folder from which a file was removed",
        )
        .check(|d, o| {
            if o.code != Some(0) || !d.join("res/report.md").is_file() {
                return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
            }
            Ok(())
        })
        .outputs(&["res"]),
        named(
            written_then(|d| {
                edit_json(d, "res/.cobot-track-output", |v| {
                    v.as_object_mut().map(|m| m.remove("hashes"));
                })
            }),
            "--force refuses a folder of an older version (a manifest without hashes)",
        )
        .fails(&[&["older"], &["move it away", "delete it"]]),
        named(
            written_then(|d| {
                edit_json(d, "res/.cobot-track-output", |v| {
                    v["hashes"]["metrics.json"] = "fnv1a64:0000000000000000".into();
                })
            }),
            "--force refuses a folder whose manifest hash was edited",
        )
        .fails(&[&["metrics.json"]]),
        named(
            written_then(|d| put(d, "res/metrics.json", b"{\"edited\": true}\n")),
            "without --force an edited tool folder is refused too",
        )
        .args_from(|_| strings(&["run", "s.toml", "--out", "res"]))
        .fails(&[&["metrics.json"]]),
    ]
}

#[test]
fn class14_staging_markers() {
    class(14);
}

#[test]
fn class15_repeated_signals() {
    class(15);
}

#[test]
fn class16_force_checks_content_hashes() {
    class(16);
}

/// Runs `deploy/slurm/sweep.sbatch` as Slurm would run array task 0 of 1 (without Slurm),
/// in its own process group, from `dir`.
fn sbatch_step(dir: &Path, samples: &str) -> Child {
    use std::os::unix::process::CommandExt;
    Command::new("bash")
        .arg(root("deploy/slurm/sweep.sbatch"))
        .current_dir(dir)
        .env("COBOT_TRACK_BIN", env!("CARGO_BIN_EXE_cobot-track"))
        .env("SCENARIO", "w.toml")
        .env("SAMPLES", samples)
        .env("SHARDS", "1")
        .env("THREADS", "1")
        .env("OUT", "shards")
        .env("SLURM_ARRAY_TASK_ID", "0")
        .env("SLURM_JOB_ID", "1")
        .env_remove("SLURM_RESTART_COUNT")
        .process_group(0)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("bash runs the job script")
}

fn step_output(c: Child) -> (Option<i32>, String) {
    let o = c.wait_with_output().expect("the step ends");
    let text =
        String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr);
    (o.status.code(), text)
}

/// Issue 20: SIGTERM to the whole process group of a running sweep.sbatch step reaches
/// cobot-track once; it writes its checkpoint, and the resumed shard is bit-identical to an
/// uninterrupted one.
#[test]
fn sweep_step_survives_sigterm_to_its_process_group() {
    let samples = "60";
    let full = tempfile::tempdir().unwrap();
    let cut = tempfile::tempdir().unwrap();
    for d in [full.path(), cut.path()] {
        project(d, "").unwrap();
    }
    let (code, text) = step_output(sbatch_step(full.path(), samples));
    assert_eq!(code, Some(0), "{text}");

    let child = sbatch_step(cut.path(), samples);
    let pgid = child.id();
    let t0 = Instant::now();
    while has_entry(&cut.path().join("shards"), ".0.partial").is_none() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the step never started"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(700));
    let st = Command::new("kill")
        .args(["-TERM", "--", &format!("-{pgid}")])
        .status()
        .unwrap();
    assert!(st.success());
    let (code, text) = step_output(child);
    assert_eq!(code, Some(130), "{text}");
    assert!(text.contains("checkpoint written"), "{text}");
    // Exactly one signal reached the tool: it never reports a repeat.
    assert!(!text.contains("already stopping"), "{text}");
    let shards = cut.path().join("shards");
    assert!(shards.join("0.checkpoint.json").is_file(), "{text}");
    assert!(!shards.join("0/shard.json").exists());

    let (code, text) = step_output(sbatch_step(cut.path(), samples));
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("continuing from"), "{text}");
    for f in ["samples.csv", "shard.json"] {
        let a = std::fs::read(full.path().join("shards/0").join(f)).unwrap();
        let b = std::fs::read(shards.join("0").join(f)).unwrap();
        assert!(a == b, "{f} differs after the resume");
    }
    assert!(!shards.join("0.checkpoint.json").exists());
}

#[test]
fn a_second_run_into_an_output_another_run_is_writing_is_refused() {
    // Two writers of one output would share its checkpoint and race to move their results
    // into place: the second is refused while the first's staging is live.
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("learned");
    let learn = root("scenarios/paper_learn.toml");
    let args = |o: &Path| {
        vec![
            "learn".to_string(),
            learn.display().to_string(),
            "--out".into(),
            o.display().to_string(),
            "--iterations".into(),
            "150".into(),
        ]
    };
    let mut first = Command::new(env!("CARGO_BIN_EXE_cobot-track"))
        .args(args(&out))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    let staging = || {
        std::fs::read_dir(tmp.path()).unwrap().flatten().any(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".learned.partial-")
        })
    };
    while !staging() && started.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(staging(), "the first run made no staging folder");
    let second = common::run_in(
        tmp.path(),
        &args(&out).iter().map(String::as_str).collect::<Vec<_>>(),
    );
    let first_done = first.wait().unwrap();
    assert_ne!(second.code, 0, "{}", second.stdout);
    assert!(
        second.stderr.contains("another run (process")
            && second.stderr.contains("is writing it now"),
        "{}",
        second.stderr
    );
    // The first run is untouched by the refusal and finishes its output.
    assert!(first_done.success());
    assert!(out.join("gains.toml").is_file());
}

// ---------------------------------------------------------------------------------------
// Start poses outside the joint ranges (initial q, keyframes) are refused before any run
// ---------------------------------------------------------------------------------------

/// Text edits (from, to), each applied once.
type Edits = Vec<(String, String)>;

fn edits(e: &[(&str, &str)]) -> Edits {
    e.iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

/// A test model of the repository copied into the case's `models/` folder, edited.
fn test_model(name: &'static str, e: Edits) -> Prep {
    Box::new(move |d: &Path| {
        let mut t = repo_text(&format!("tests/models/{name}"));
        for (from, to) in &e {
            t = rep(&t, from, to);
        }
        put(d, &format!("models/{name}"), t.as_bytes())
    })
}

/// A test scenario of the repository in the case's `s/` folder (its models in `models/`),
/// run for 0.2 s, edited.
fn test_scenario(name: &'static str, e: Edits) -> Prep {
    Box::new(move |d: &Path| {
        let mut t = repo_text(&format!("tests/scenarios/{name}"));
        for long in ["\nduration = 4.0\n", "\nduration = 3.0\n"] {
            t = t.replacen(long, "\nduration = 0.2\n", 1);
        }
        for (from, to) in &e {
            t = rep(&t, from, to);
        }
        put(d, &format!("s/{name}"), t.as_bytes())
    })
}

/// `cobot-track run s/NAME --out out` after the given set-ups.
fn arm_case(what: &str, name: &str, preps: Vec<Prep>) -> Case {
    let mut c = Case::new(what, &["run", &format!("s/{name}"), "--out", "out"]);
    c.prep = preps;
    c
}

/// The arm7 scenario's reference table, before which an `[initial]` table is put.
const ARM7_REFERENCE: &str = "[reference]\ntype = \"sine\"\n";

/// arm7_sine.toml starting at `[initial] lines`.
fn arm7_start(lines: &str) -> Prep {
    test_scenario(
        "arm7_sine.toml",
        vec![(
            ARM7_REFERENCE.to_string(),
            format!("[initial]\n{lines}\n\n{ARM7_REFERENCE}"),
        )],
    )
}

fn start_range_cases() -> Vec<Case> {
    let arm7 = |model: Edits, start: &str| {
        vec![
            test_model("arm7.xml", model),
            test_model("arm7.urdf", Vec::new()),
            arm7_start(start),
        ]
    };
    let home = (
        "qpos=\"0 0.5 0 -1.2 0 0.8 0\"",
        "qpos=\"0 2.6 0 -1.2 0 0.8 0\"",
    );
    let fingers = (
        "0 0.5 0 -1.2 0 0.8 0 0.02 0.02\"",
        "0 0.5 0 -1.2 0 0.8 0 0.05 0.02\"",
    );
    vec![
        arm_case(
            "arm7 [initial] q with joint2 = 2.5 (range +-2.094)",
            "arm7_sine.toml",
            arm7(Vec::new(), "q = [0.0, 2.5, 0.0, -1.2, 0.0, 0.8, 0.0]"),
        )
        .fails(&[
            &["initial.q"],
            &["joint 2 (joint2)"],
            &["2.5"],
            &["[-2.094, 2.094]"],
        ]),
        arm_case(
            "arm7 [initial] q with joint7 = -3.06 (range +-3.054)",
            "arm7_sine.toml",
            arm7(Vec::new(), "q = [0.0, 0.5, 0.0, -1.2, 0.0, 0.8, -3.06]"),
        )
        .fails(&[
            &["initial.q"],
            &["joint 7 (joint7)"],
            &["-3.06"],
            &["[-3.054, 3.054]"],
        ]),
        arm_case(
            "arm7 [initial] keyframe with joint2 = 2.6 in the MJCF",
            "arm7_sine.toml",
            arm7(edits(&[home]), "keyframe = \"home\""),
        )
        .fails(&[
            &["initial.keyframe = \"home\""],
            &["joint 2 (joint2)"],
            &["2.6"],
            &["[-2.094, 2.094]"],
        ]),
        arm_case(
            "gripper keyframe holding finger_left at 0.05 (range [0, 0.04])",
            "arm7_gripper_sine.toml",
            vec![
                test_model("arm7_gripper.xml", edits(&[fingers])),
                test_model("arm7_gripper.urdf", Vec::new()),
                test_scenario("arm7_gripper_sine.toml", Vec::new()),
            ],
        )
        .fails(&[
            &["initial.keyframe = \"home\""],
            &["finger_left"],
            &["0.05"],
            &["[0, 0.04]"],
        ]),
        arm_case(
            "arm7 [initial] q at the end of joint2's range (2.094) runs",
            "arm7_sine.toml",
            arm7(Vec::new(), "q = [0.0, 2.094, 0.0, -1.2, 0.0, 0.8, 0.0]"),
        )
        .outputs(&["out"])
        .limit(120)
        .succeeds(),
        arm_case(
            "arm7 [initial] q 1e-12 past joint2's range (round-off) runs",
            "arm7_sine.toml",
            arm7(
                Vec::new(),
                "q = [0.0, 2.094000000001, 0.0, -1.2, 0.0, 0.8, 0.0]",
            ),
        )
        .outputs(&["out"])
        .limit(120)
        .succeeds(),
    ]
}

#[test]
fn start_poses_outside_joint_ranges_are_refused() {
    run_class(
        17,
        "start poses outside the joint ranges",
        start_range_cases(),
    );
}

// ---------------------------------------------------------------------------------------
// A URDF is refused as xacro only when it uses xacro, not for declaring its namespace
// ---------------------------------------------------------------------------------------

/// models/two_link.urdf with the xacro namespace declared on `<robot>` (as Drake's URDFs
/// do), then `extra` put at the start of link1.
fn xacro_urdf(extra: &str) -> String {
    let t = rep(
        &repo_text("models/two_link.urdf"),
        "<robot name=\"two_link\">",
        "<robot name=\"two_link\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\">",
    );
    rep(
        &t,
        "<link name=\"link1\">",
        &format!("<link name=\"link1\">{extra}"),
    )
}

/// The line of `needle` in `text`, from 1.
fn line_of(text: &str, needle: &str) -> usize {
    1 + text[..text.find(needle).expect("present")]
        .matches('\n')
        .count()
}

fn xacro_cases() -> Vec<Case> {
    let model = |nominal: &str, plant: &str| {
        strings(&[
            "model",
            "--nominal",
            nominal,
            "--q",
            "0.3,0.5",
            "--qd",
            "0,0",
            "--plant",
            plant,
        ])
    };
    let ns_only = xacro_urdf("<!-- ${not a substitution: a comment} -->");
    let element = xacro_urdf("\n<xacro:property name=\"m\" value=\"1\"/>");
    let sub = rep(
        &xacro_urdf(""),
        "<mass value=\"",
        "<mass value=\"${m}\" other=\"",
    );
    let element_line = line_of(&element, "<xacro:property");
    let sub_line = line_of(&sub, "${m}");
    let scenario_ns = base().replace("two_link.urdf", "ns.urdf");
    vec![
        Case::new(
            "namespace only, as the plant and the nominal of `model`",
            &[],
        )
        .file("ns.urdf", ns_only.clone())
        .file("two_link.urdf", repo_text("models/two_link.urdf"))
        .args_from(move |_| model("ns.urdf", "ns.urdf"))
        .succeeds(),
        Case::new(
            "namespace only, as a scenario's nominal",
            &["run", "ns.toml", "--out", "out"],
        )
        .in_project()
        .file("ns.urdf", ns_only)
        .file("ns.toml", scenario_ns)
        .outputs(&["out"])
        .limit(120)
        .succeeds(),
        Case::new("an <xacro:property> element, as the plant", &[])
            .file("x.urdf", element.clone())
            .file("two_link.urdf", repo_text("models/two_link.urdf"))
            .args_from(move |_| model("two_link.urdf", "x.urdf"))
            .fails_with(vec![
                strings(&["x.urdf"]),
                strings(&["<xacro:property>"]),
                vec![format!("line {element_line}")],
                strings(&["expand it"]),
            ]),
        Case::new("an <xacro:property> element, as the nominal", &[])
            .file("x.urdf", element)
            .file("two_link.xml", repo_text("models/two_link.xml"))
            .args_from(move |_| model("x.urdf", "two_link.xml"))
            .fails_with(vec![
                strings(&["x.urdf"]),
                strings(&["<xacro:property>"]),
                vec![format!("line {element_line}")],
            ]),
        Case::new("a ${m} substitution in an attribute, as the plant", &[])
            .file("x.urdf", sub)
            .file("two_link.urdf", repo_text("models/two_link.urdf"))
            .args_from(move |_| model("two_link.urdf", "x.urdf"))
            .fails_with(vec![
                strings(&["x.urdf"]),
                strings(&["${m}"]),
                vec![format!("line {sub_line}")],
            ]),
    ]
}

#[test]
fn a_urdf_is_xacro_only_when_it_uses_xacro() {
    run_class(18, "xacro namespace alone is accepted", xacro_cases());
}

// ---------------------------------------------------------------------------------------
// A payload or a body perturbation on a body welded to a moving one is accepted
// ---------------------------------------------------------------------------------------

/// arm7_sine.toml with `table` put before its reference.
fn arm7_with(table: &str) -> Vec<Prep> {
    vec![
        test_model("arm7.xml", Vec::new()),
        test_model("arm7.urdf", Vec::new()),
        test_scenario(
            "arm7_sine.toml",
            vec![(
                ARM7_REFERENCE.to_string(),
                format!("{table}\n\n{ARM7_REFERENCE}"),
            )],
        ),
    ]
}

fn welded_cases() -> Vec<Case> {
    let payload = |body: &str| {
        format!(
            "[plant.perturbation.payload]\nbody = \"{body}\"\nmass = 1.5\noffset = [0.0, 0.0, 0.05]"
        )
    };
    let bodies =
        |body: &str| format!("[[plant.perturbation.bodies]]\nbody = \"{body}\"\nmass_scale = 1.4");
    vec![
        arm_case(
            "a payload on the tool (welded to link7) runs, the note naming link7",
            "arm7_sine.toml",
            arm7_with(&payload("tool")),
        )
        .outputs(&["out"])
        .limit(120)
        .check(|d, o| {
            if o.code != Some(0) {
                return Err(format!("exit {:?}: {}", o.code, clip(&o.stderr)));
            }
            if !(o.stderr.contains("'tool'") && o.stderr.contains("'link7'")) {
                return Err(format!(
                    "no note naming the moving body: {}",
                    clip(&o.stderr)
                ));
            }
            read(d, "out/metrics.json").map(|_| ())
        }),
        arm_case(
            "a body perturbation on the tool (welded to link7) runs",
            "arm7_sine.toml",
            arm7_with(&bodies("tool")),
        )
        .outputs(&["out"])
        .limit(120)
        .succeeds(),
        arm_case(
            "a payload on the base (welded to the world) is refused",
            "arm7_sine.toml",
            arm7_with(&payload("base")),
        )
        .fails(&[
            &["plant.perturbation.payload.body"],
            &["'base'"],
            &["world"],
        ]),
        arm_case(
            "a body perturbation on the base (welded to the world) is refused",
            "arm7_sine.toml",
            arm7_with(&bodies("base")),
        )
        .fails(&[
            &["plant.perturbation.bodies[1].body"],
            &["'base'"],
            &["world"],
        ]),
    ]
}

#[test]
fn a_payload_on_a_welded_body_rides_on_the_body_it_is_welded_to() {
    run_class(
        19,
        "payloads and perturbations on welded bodies",
        welded_cases(),
    );
}

// ---------------------------------------------------------------------------------------
// Every end of every sweep range is checked before sample 0
// ---------------------------------------------------------------------------------------

fn sweep_end_cases() -> Vec<Case> {
    let sweep = |from: &str, to: &str| rep(&sweep_text(), from, to);
    let args = &["sweep", "w.toml", "--samples", "40", "--out", "res"];
    vec![
        Case::new("a uniform mass_scale on [-0.05, 1.5]", args)
            .in_project()
            .file(
                "w.toml",
                sweep("low = 1.0\nhigh = 1.6", "low = -0.05\nhigh = 1.5"),
            )
            .quick(15.0)
            .fails(&[
                &["sweep.parameters[0]"],
                &["body.link2.mass_scale"],
                &["low end -0.05"],
            ]),
        Case::new("a uniform joint damping on [-0.1, 0.8]", args)
            .in_project()
            .file(
                "w.toml",
                sweep("low = 0.1\nhigh = 0.8", "low = -0.1\nhigh = 0.8"),
            )
            .quick(15.0)
            .fails(&[
                &["sweep.parameters[2]"],
                &["joint.joint1.damping"],
                &["low end -0.1"],
            ]),
        Case::new("a clipped normal whose min is 0 on a mass_scale", args)
            .in_project()
            .file("w.toml", sweep("min = 0.9\n", "min = 0.0\n"))
            .quick(15.0)
            .fails(&[&["sweep.parameters[1]"], &["min end 0"]]),
        Case::new("a normal without min on a mass_scale", args)
            .in_project()
            .file("w.toml", sweep("min = 0.9\nmax = 1.2\n", ""))
            .quick(15.0)
            .fails(&[
                &["sweep.parameters[1]"],
                &["body.link1.mass_scale"],
                &["without min"],
            ]),
    ]
}

#[test]
fn every_end_of_every_sweep_range_is_checked_before_sample_0() {
    run_class(20, "sweep range ends", sweep_end_cases());
}

// ---------------------------------------------------------------------------------------
// Every file a model makes MuJoCo open, and the caps on a model's size (classes 4, 5, 7)
// ---------------------------------------------------------------------------------------

/// A binary STL tetrahedron with legs of `size` [m] (MuJoCo reads binary STL).
fn stl(size: f32) -> Vec<u8> {
    let v = [
        [0.0, 0.0, 0.0],
        [size, 0.0, 0.0],
        [0.0, size, 0.0],
        [0.0, 0.0, size],
    ];
    let faces = [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let mut b = vec![0u8; 80];
    b.extend_from_slice(&(faces.len() as u32).to_le_bytes());
    for f in faces {
        b.extend_from_slice(&[0u8; 12]);
        for i in f {
            for c in v[i] {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&[0u8; 2]);
    }
    b
}

/// The two-link MJCF as `arm.xml`, its actuators in `parts.xml` (an include), a mesh
/// `m.stl` on link2 (visual only) and, with `texture`, a texture file of that name.
fn arm_model(dir: &Path, include: &str, texture: Option<&str>) -> Result<(), String> {
    let xml = repo_text("models/two_link.xml");
    let (head, rest) = xml.split_once("  <actuator>").unwrap();
    let (actuators, tail) = rest.split_once("</actuator>").unwrap();
    let mut asset = "<asset>\n    <mesh name=\"m\" file=\"m.stl\"/>".to_string();
    if let Some(t) = texture {
        asset += &format!("\n    <texture name=\"t\" type=\"2d\" file=\"{t}\"/>");
    }
    let text = format!("{head}  <include file=\"{include}\"/>{tail}");
    let text = rep(&text, "<asset>", &asset);
    let text = rep(
        &text,
        "<site name=\"tip\"",
        "<geom type=\"mesh\" mesh=\"m\" group=\"3\"/>\n          <site name=\"tip\"",
    );
    put(dir, "arm.xml", text.as_bytes())?;
    put(
        dir,
        "parts.xml",
        format!("<mujocoinclude>\n  <actuator>{actuators}</actuator>\n</mujocoinclude>\n")
            .as_bytes(),
    )?;
    put(dir, "m.stl", &stl(0.01))
}

/// The two-link URDF as `arm.urdf` with a visual mesh `m.stl` on link2.
fn arm_urdf(dir: &Path) -> Result<(), String> {
    let t = rep(
        &repo_text("models/two_link.urdf"),
        "<link name=\"link2\">",
        "<link name=\"link2\">\n    <visual><geometry><mesh filename=\"m.stl\"/></geometry></visual>",
    );
    put(dir, "arm.urdf", t.as_bytes())
}

fn remove(dir: &Path, rel: &str) -> Result<(), String> {
    std::fs::remove_file(dir.join(rel)).map_err(|e| format!("{rel}: {e}"))
}

/// `model` comparing the nominal URDF with the MuJoCo model `plant`.
fn model_on(plant: &str) -> Vec<String> {
    strings(&[
        "model",
        "--urdf",
        "two_link.urdf",
        "--q",
        "0,0",
        "--qd",
        "0,0",
        "--plant",
        plant,
    ])
}

/// A URDF serial chain of `n` links after the base.
fn chain_urdf(n: usize) -> String {
    let mut t =
        String::from("<?xml version=\"1.0\"?>\n<robot name=\"big\">\n<link name=\"l0\"/>\n");
    for i in 1..=n {
        t += &format!(
            "<link name=\"l{i}\"><inertial><mass value=\"1\"/><inertia ixx=\"0.01\" iyy=\"0.01\" \
             izz=\"0.01\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/></inertial></link>\n<joint name=\"j{i}\" \
             type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{i}\"/><axis xyz=\"0 0 1\"/>\
             <limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n",
            i - 1
        );
    }
    t + "</robot>\n"
}

/// Class 5: the files a model makes MuJoCo open are checked before MuJoCo opens them.
fn model_file_cases() -> Vec<Case> {
    let quick = 3.0;
    let total = cobot_track::util::fsguard::MAX_MODEL_TOTAL_BYTES;
    let arm = |c: Case| {
        c.prep(|d| project(d, ""))
            .args_from(|_| model_on("arm.xml"))
    };
    vec![
        arm(Case::new("an MJCF include that is a FIFO", &[]))
            .prep(|d| arm_model(d, "parts.xml", None))
            .prep(|d| remove(d, "parts.xml"))
            .prep(|d| fifo(d, "parts.xml"))
            .fails(&[&["parts.xml"], A_FIFO])
            .limit(10)
            .quick(quick),
        arm(Case::new("an MJCF mesh that is a FIFO", &[]))
            .prep(|d| arm_model(d, "parts.xml", None))
            .prep(|d| remove(d, "m.stl"))
            .prep(|d| fifo(d, "m.stl"))
            .fails(&[&["m.stl"], A_FIFO])
            .limit(10)
            .quick(quick),
        Case::new("a URDF mesh that is a FIFO", &[])
            .prep(|d| project(d, ""))
            .prep(arm_urdf)
            .prep(|d| fifo(d, "m.stl"))
            .args_from(|_| model_on("arm.urdf"))
            .fails(&[&["m.stl"], A_FIFO])
            .limit(10)
            .quick(quick),
        Case::new("a URDF mesh that is a folder", &[])
            .prep(|d| project(d, ""))
            .prep(arm_urdf)
            .prep(|d| mkdir(d, "m.stl"))
            .args_from(|_| model_on("arm.urdf"))
            .fails(&[&["m.stl"], A_FOLDER])
            .limit(10)
            .quick(quick),
        arm(Case::new("an MJCF texture that is a folder", &[]))
            .prep(|d| arm_model(d, "parts.xml", Some("tex.png")))
            .prep(|d| mkdir(d, "tex.png"))
            .fails(&[&["tex.png"], A_FOLDER])
            .limit(10)
            .quick(quick),
        arm(Case::new("an MJCF include of /dev/zero", &[]))
            .prep(|d| arm_model(d, "/dev/zero", None))
            .fails(&[&["/dev/zero"], A_DEVICE])
            .limit(10)
            .quick(quick),
        arm(Case::new("an MJCF include cycle", &[]))
            .prep(|d| arm_model(d, "parts.xml", None))
            .prep(|d| {
                put(
                    d,
                    "parts.xml",
                    b"<mujocoinclude><include file=\"arm.xml\"/></mujocoinclude>\n",
                )
            })
            .fails(&[&["arm.xml"], &["included twice"]])
            .limit(10)
            .quick(quick),
        arm(Case::new("MJCF files together over the size cap", &[]))
            .prep(|d| arm_model(d, "parts.xml", None))
            .prep(move |d| {
                // Sparse: the size is what counts, and it is known from the metadata.
                let f = std::fs::File::create(d.join("m.stl")).map_err(|e| e.to_string())?;
                f.set_len(total - 1000).map_err(|e| e.to_string())
            })
            .fails(&[&["arm.xml"], TOO_LARGE])
            .limit(20)
            .quick(quick),
    ]
}

/// Class 4: a model's bodies, joints and geoms and `--states` are capped before anything
/// big is allocated.
fn model_size_cases() -> Vec<Case> {
    let replicate = |n: usize, inner: &str| {
        format!(
            "<mujoco><worldbody><replicate count=\"{n}\" offset=\"0.1 0 0\">{inner}</replicate>\
             </worldbody></mujoco>\n"
        )
    };
    let bodies = replicate(2000, "<body><geom size=\".01\"/></body>");
    let geoms = replicate(101, &"<geom size=\".01\"/>".repeat(100));
    let mut states = String::from("[");
    for i in 0..=cobot_track::pipeline::model::MAX_STATES {
        if i > 0 {
            states.push(',');
        }
        states += "{\"q\":[0,0],\"qd\":[0,0]}";
    }
    states.push(']');
    vec![
        // 5,000 joints took 4.6 GB before the cap.
        Case::new(
            "a URDF with 5,000 joints",
            &["model", "--urdf", "big.urdf", "--q", "0", "--qd", "0"],
        )
        .file("big.urdf", chain_urdf(5000))
        .fails(&[&["big.urdf"], &["joints", "links"], LIMITED])
        .limit(10)
        .quick(2.0),
        Case::new("an MJCF with 2,000 replicated bodies", &[])
            .prep(|d| project(d, ""))
            .file("rep.xml", bodies)
            .args_from(|_| model_on("rep.xml"))
            .fails(&[&["rep.xml"], &["2000 bodies"], LIMITED])
            .limit(10)
            .quick(2.0),
        Case::new("an MJCF with 10,100 geoms", &[])
            .prep(|d| project(d, ""))
            .file("geoms.xml", geoms)
            .args_from(|_| model_on("geoms.xml"))
            .fails(&[&["geoms.xml"], &["10100 geoms"], LIMITED])
            .limit(10)
            .quick(2.0),
        Case::new(
            "model --states over the cap",
            &[
                "model",
                "--urdf",
                "two_link.urdf",
                "--states",
                "states.json",
            ],
        )
        .prep(|d| project(d, ""))
        .file("states.json", states)
        .fails(&[&["states.json"], &["states"], LIMITED])
        .limit(10)
        .quick(3.0),
    ]
}

/// The project with `l.toml` simulating `arm.xml` (an include and a mesh).
fn arm_project(d: &Path) -> Result<(), String> {
    project(d, "")?;
    arm_model(d, "parts.xml", None)?;
    put(
        d,
        "l.toml",
        rep(
            &learn_text(),
            "model = \"two_link.xml\"",
            "model = \"arm.xml\"",
        )
        .as_bytes(),
    )
}

/// Class 7: resuming after a file the model opens changed is refused, naming it.
fn model_file_resume_cases() -> Vec<Case> {
    vec![
        Case::new("learn --resume after an included file changed", &[])
            .prep(arm_project)
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| {
                let t = read(d, "parts.xml")?;
                put(d, "parts.xml", format!("{t}<!-- edited -->\n").as_bytes())
            })
            .args_from(resume_args("l.toml", "res", 2))
            .fails(&[&["parts.xml"], &["changed"]]),
        Case::new("learn --resume after a mesh changed", &[])
            .prep(arm_project)
            .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
            .prep(|d| put(d, "m.stl", &stl(0.02)))
            .args_from(resume_args("l.toml", "res", 2))
            .fails(&[&["m.stl"], &["changed"]]),
        Case::new(
            "learn --resume with the include and mesh unchanged (allowed)",
            &[],
        )
        .prep(arm_project)
        .prep(|d| learn_checkpoint(d, "l.toml", "res").map(|_| ()))
        .args_from(resume_args("l.toml", "res", 2))
        .succeeds()
        .outputs(&["res", "res.checkpoint.json"]),
    ]
}

/// The caps docs/safety.md lists, each on its table row: the row naming `label` states the
/// constant's value.
#[test]
fn docs_safety_lists_the_model_caps() {
    use cobot_track::util::fsguard as g;
    let doc = repo_text("docs/safety.md");
    let row = |label: &str| -> String {
        doc.lines()
            .find(|l| l.starts_with('|') && l.contains(label))
            .unwrap_or_else(|| panic!("docs/safety.md has no table row for {label}"))
            .to_string()
    };
    let caps = [
        ("joints of a model", grouped(g::MAX_JOINTS)),
        ("bodies of a model", grouped(g::MAX_BODIES)),
        ("geoms of an MJCF", grouped(g::MAX_GEOMS)),
        (
            "include nesting",
            cobot_track::io::mjcf_files::MAX_INCLUDE_DEPTH.to_string(),
        ),
        (
            "files one model names",
            grouped(cobot_track::io::mjcf_files::MAX_MODEL_FILES as u64),
        ),
        (
            "states of one `model --states`",
            grouped(cobot_track::pipeline::model::MAX_STATES as u64),
        ),
        ("states x joints x joints", "5,000,000".to_string()),
        (
            "a model with every file it names",
            format!("{} MiB", g::MAX_MODEL_TOTAL_BYTES >> 20),
        ),
        (
            "bytes of one run's log",
            format!("{} MiB", cobot_track::scenario::MAX_LOG_BYTES >> 20),
        ),
    ];
    assert_eq!(
        cobot_track::pipeline::model::MAX_STATE_ENTRIES,
        5_000_000,
        "update the row of states x joints x joints"
    );
    for (label, value) in caps {
        let r = row(label);
        let cells: Vec<&str> = r.split('|').map(str::trim).collect();
        assert!(
            cells.iter().skip(2).any(|c| c.starts_with(value.as_str())),
            "docs/safety.md row for {label} does not state {value}: {r}"
        );
    }
}
