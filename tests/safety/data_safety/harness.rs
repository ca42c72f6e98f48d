//! The data-safety harness: running the binary under limits, snapshots of the case's
//! folder, the cases and their judgement, and the fixtures the classes share.

use std::collections::BTreeMap;
use std::io::Read;
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::common::root;

/// Address-space limit of every run of the binary [KiB].
pub const MEMORY_LIMIT_KIB: u64 = 4 * 1024 * 1024;
/// Default time limit of one run of the binary.
pub const LIMIT: Duration = Duration::from_secs(20);
/// A PID above the kernel's PID_MAX_LIMIT (2^22): no process can ever have it.
pub const DEAD_PID: u32 = 4_194_999;
/// "The message states a limit".
pub const LIMITED: &[&str] = &["at most", "limit", "max"];
/// "The message says the file is too large".
pub const TOO_LARGE: &[&str] = &["large", "MiB", "bytes", "size"];
/// "The message says the path is a device".
pub const A_DEVICE: &[&str] = &["device", "not a regular file", "not a file", "special file"];
/// "The message says the path is a FIFO".
pub const A_FIFO: &[&str] = &["FIFO", "fifo", "pipe", "not a regular file", "not a file"];
/// "The message says the path is a folder".
pub const A_FOLDER: &[&str] = &["director", "folder", "not a regular file", "not a file"];

// ---------------------------------------------------------------------------------------
// Running the binary
// ---------------------------------------------------------------------------------------

/// How one run of the binary ended.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub code: Option<i32>,
    pub signal: Option<i32>,
    pub stdout: String,
    pub stderr: String,
    pub secs: f64,
    pub timed_out: bool,
}

/// A running binary whose output is collected in the background.
pub struct Running {
    pub child: Child,
    pub out: Option<JoinHandle<Vec<u8>>>,
    pub err: Option<JoinHandle<Vec<u8>>>,
    pub t0: Instant,
}

pub fn spawn(dir: &Path, args: &[String]) -> Running {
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
    pub fn exited(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(Some(_)))
    }

    pub fn signal(&self, sig: &str) {
        let _ = Command::new("kill")
            .arg(format!("-{sig}"))
            .arg(self.child.id().to_string())
            .status();
    }

    /// Waits for the end, killing the process when `limit` passes.
    pub fn wait(mut self, limit: Duration) -> Outcome {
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

pub fn run_tool(dir: &Path, args: &[String], limit: Duration) -> Outcome {
    spawn(dir, args).wait(limit)
}

pub fn strings(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// Set-up: the 8-sample sweep of `w.toml` on one thread, complete, into `full/`.
pub fn sweep_full(dir: &Path) -> Result<(), String> {
    tool_ok(
        dir,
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
}

/// A set-up step that runs the binary and needs it to succeed.
pub fn tool_ok(dir: &Path, args: &[&str]) -> Result<(), String> {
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
pub fn interrupt_when(
    r: Running,
    dir: &Path,
    sig: &str,
    ready: &dyn Fn(&Path) -> bool,
    delay: Duration,
) -> Result<Outcome, String> {
    interrupt_repeatedly(r, dir, sig, ready, delay, &[])
}

/// [`interrupt_when`], then each of `repeats` (a signal after its pause).
pub fn interrupt_repeatedly(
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

pub fn clip(s: &str) -> String {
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
pub enum Entry {
    Dir,
    File { len: u64, hash: u64 },
    Link(PathBuf),
    Special(&'static str),
}

/// FNV-1a of a file's content.
pub fn hash_file(p: &Path) -> u64 {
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

pub fn snapshot(dir: &Path) -> BTreeMap<String, Entry> {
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
pub fn damage(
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

pub type Prep = Box<dyn Fn(&Path) -> Result<(), String>>;
pub type ArgsFn = Box<dyn Fn(&Path) -> Vec<String>>;
pub type CheckFn = Box<dyn Fn(&Path, &Outcome) -> Result<(), String>>;

pub enum Expect {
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

pub struct Interrupt {
    pub signal: &'static str,
    pub ready: Box<dyn Fn(&Path) -> bool>,
    pub delay: Duration,
    /// Further signals sent after the first, each after its pause.
    pub repeats: Vec<(&'static str, Duration)>,
}

pub struct Case {
    pub what: String,
    pub prep: Vec<Prep>,
    pub args: ArgsFn,
    pub interrupt: Option<Interrupt>,
    pub expect: Expect,
    /// Paths (relative to the case's folder) the command may create, change or remove.
    pub outputs: Vec<String>,
    pub limit: Duration,
    /// The case fails when the run takes longer than this.
    pub quick: Option<f64>,
}

impl Case {
    pub fn new(what: &str, args: &[&str]) -> Self {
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
    pub fn args_from(mut self, f: impl Fn(&Path) -> Vec<String> + 'static) -> Self {
        self.args = Box::new(f);
        self
    }

    pub fn prep(mut self, f: impl Fn(&Path) -> Result<(), String> + 'static) -> Self {
        self.prep.push(Box::new(f));
        self
    }

    /// The standard project (models, gains, s.toml, l.toml, w.toml) in the case's folder.
    pub fn in_project(self) -> Self {
        self.prep(|d| project(d, ""))
    }

    pub fn file(self, rel: &'static str, text: impl Into<Vec<u8>>) -> Self {
        let text = text.into();
        self.prep(move |d| put(d, rel, &text))
    }

    pub fn fails(mut self, groups: &[&[&str]]) -> Self {
        self.expect = Expect::Fail {
            needles: groups.iter().map(|g| strings(g)).collect(),
            one_line: true,
            short: false,
        };
        self
    }

    pub fn fails_with(mut self, groups: Vec<Vec<String>>) -> Self {
        self.expect = Expect::Fail {
            needles: groups,
            one_line: true,
            short: false,
        };
        self
    }

    pub fn fails_short(mut self, groups: &[&[&str]]) -> Self {
        self.expect = Expect::Fail {
            needles: groups.iter().map(|g| strings(g)).collect(),
            one_line: true,
            short: true,
        };
        self
    }

    pub fn succeeds(mut self) -> Self {
        self.expect = Expect::Succeed;
        self
    }

    pub fn check(mut self, f: impl Fn(&Path, &Outcome) -> Result<(), String> + 'static) -> Self {
        self.expect = Expect::Check(Box::new(f));
        self
    }

    pub fn outputs(mut self, o: &[&str]) -> Self {
        self.outputs = strings(o);
        self
    }

    pub fn limit(mut self, secs: u64) -> Self {
        self.limit = Duration::from_secs(secs);
        self
    }

    pub fn quick(mut self, secs: f64) -> Self {
        self.quick = Some(secs);
        self
    }

    pub fn interrupt(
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
    pub fn then_signal(mut self, sig: &'static str, pause_ms: u64) -> Self {
        if let Some(i) = &mut self.interrupt {
            i.repeats.push((sig, Duration::from_millis(pause_ms)));
        }
        self
    }
}

pub fn digit_run(s: &str) -> usize {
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

pub fn judge(c: &Case, dir: &Path, o: &Outcome) -> Result<(), String> {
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

pub fn try_case(c: &Case) -> Result<(), String> {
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

pub fn run_class(class: u8, title: &str, cases: Vec<Case>) {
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

pub fn put(dir: &Path, rel: &str, contents: &[u8]) -> Result<(), String> {
    let p = dir.join(rel);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    }
    std::fs::write(&p, contents).map_err(|e| format!("{}: {e}", p.display()))
}

pub fn read(dir: &Path, rel: &str) -> Result<String, String> {
    std::fs::read_to_string(dir.join(rel)).map_err(|e| format!("{rel}: {e}"))
}

pub fn symlink(dir: &Path, link: &str, target: &str) -> Result<(), String> {
    std::os::unix::fs::symlink(target, dir.join(link)).map_err(|e| format!("{link}: {e}"))
}

pub fn fifo(dir: &Path, rel: &str) -> Result<(), String> {
    let st = Command::new("mkfifo")
        .arg(dir.join(rel))
        .status()
        .map_err(|e| e.to_string())?;
    st.success()
        .then_some(())
        .ok_or_else(|| format!("mkfifo {rel} failed"))
}

pub fn mkdir(dir: &Path, rel: &str) -> Result<(), String> {
    std::fs::create_dir_all(dir.join(rel)).map_err(|e| format!("{rel}: {e}"))
}

pub fn rename(dir: &Path, from: &str, to: &str) -> Result<(), String> {
    std::fs::rename(dir.join(from), dir.join(to)).map_err(|e| format!("{from} -> {to}: {e}"))
}

pub fn repo_text(rel: &str) -> String {
    std::fs::read_to_string(root(rel)).expect("a file of the repository")
}

pub fn rep(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "edit does not apply: {from}");
    text.replacen(from, to, 1)
}

/// The valid scenario of the suite (tests/scenarios/suite_base.toml, as in
/// tests/cli/bad_inputs.rs), with its models and gains in the scenario's own folder.
pub fn base() -> String {
    include_str!("../../scenarios/suite_base.toml").to_string()
}

pub fn edit(from: &str, to: &str) -> String {
    rep(&base(), from, to)
}

/// The paper's learning scenario: models beside it, 1 s iterations, 2 of them, a checkpoint
/// every 2.
pub fn learn_text() -> String {
    let t = repo_text("scenarios/paper_learn.toml").replace("../models/", "");
    let t = rep(&t, "duration = 4.0 ", "duration = 1.0 ");
    let t = rep(&t, "steady_state_window = 1.0", "steady_state_window = 0.5");
    let t = rep(&t, "iterations = 500 ", "iterations = 2 ");
    rep(&t, "checkpoint_every = 50", "checkpoint_every = 2")
}

/// The paper's sweep scenario: models and gains beside it, 1 s runs.
pub fn sweep_text() -> String {
    let t = repo_text("scenarios/paper_sweep.toml").replace("../models/", "");
    let t = rep(&t, "\"paper_gains.toml\"", "\"gains.toml\"");
    let t = rep(&t, "duration = 10.0 ", "duration = 1.0 ");
    rep(&t, "steady_state_window = 2.0", "steady_state_window = 0.5")
}

/// The paper scenarios for `reproduce`, 1 s runs and 2 learning iterations, with the models
/// in the parent folder.
pub fn paper_text(name: &str) -> String {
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
pub fn project(dir: &Path, sub: &str) -> Result<(), String> {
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
pub fn paper_folder(dir: &Path, sub: &str) -> Result<(), String> {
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
pub fn user_folder(dir: &Path, rel: &str) -> Result<(), String> {
    put(dir, &format!("{rel}/notes.txt"), b"my notes\n")?;
    put(dir, &format!("{rel}/data/measured.csv"), b"t,q\n0,0\n")
}

/// The golden files of s.toml in `golden/`.
pub fn golden(dir: &Path) -> Result<(), String> {
    tool_ok(
        dir,
        &["check", "s.toml", "--baseline", "golden", "--update"],
    )
}

/// Edits golden/base.json.
pub fn edit_golden(dir: &Path, f: impl Fn(&mut serde_json::Value)) -> Result<(), String> {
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
pub fn change_model(dir: &Path, rel: &str) -> Result<(), String> {
    let t = read(dir, rel)?;
    put(
        dir,
        rel,
        rep(&t, "mass=\"0.7134\"", "mass=\"0.9\"").as_bytes(),
    )
}

/// Interrupts `learn SCENARIO --out OUT` once it has written a checkpoint; returns the
/// checkpoint's iteration.
pub fn learn_checkpoint(dir: &Path, scenario: &str, out: &str) -> Result<u64, String> {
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

pub fn checkpoint_iteration(dir: &Path, cp: &str) -> Result<u64, String> {
    let v: serde_json::Value = serde_json::from_str(&read(dir, cp)?).map_err(|e| e.to_string())?;
    v["state"]["iteration"]
        .as_u64()
        .ok_or_else(|| "checkpoint without state.iteration".into())
}

pub fn edit_json(dir: &Path, rel: &str, f: impl Fn(&mut serde_json::Value)) -> Result<(), String> {
    let mut v: serde_json::Value =
        serde_json::from_str(&read(dir, rel)?).map_err(|e| format!("{rel}: {e}"))?;
    f(&mut v);
    put(dir, rel, serde_json::to_string(&v).unwrap().as_bytes())
}

/// Resumes `learn` up to `extra` iterations past the checkpoint `OUT.checkpoint.json`.
pub fn resume_args(scenario: &'static str, out: &'static str, extra: i64) -> ArgsFn {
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
pub fn sweep_checkpoint(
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
pub fn edit_sealed(
    dir: &Path,
    rel: &str,
    f: impl Fn(&mut serde_json::Value),
) -> Result<(), String> {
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
pub fn edit_text(dir: &Path, rel: &str, from: &str, to: &str) -> Result<(), String> {
    let t = read(dir, rel)?;
    if !t.contains(from) {
        return Err(format!("{rel} holds no {from}"));
    }
    put(dir, rel, t.replacen(from, to, 1).as_bytes())
}

pub fn sample_of(line: &str) -> usize {
    line.split(',')
        .next()
        .and_then(|s| s.parse().ok())
        .unwrap_or(usize::MAX)
}

/// Two shards s0, s1 of a 4-sample sweep.
pub fn shards(dir: &Path) -> Result<(), String> {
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
pub fn has_entry(dir: &Path, prefix: &str) -> Option<PathBuf> {
    std::fs::read_dir(dir).ok()?.flatten().find_map(|e| {
        e.file_name()
            .to_string_lossy()
            .starts_with(prefix)
            .then(|| e.path())
    })
}

pub fn metrics(dir: &Path, out: &str) -> Result<serde_json::Value, String> {
    serde_json::from_str(&read(dir, &format!("{out}/metrics.json"))?).map_err(|e| e.to_string())
}

/// A gravity-free copy of the arm.
pub fn weightless(dir: &Path) -> Result<(), String> {
    let t = repo_text("models/two_link.xml");
    put(
        dir,
        "nograv.xml",
        rep(&t, "gravity=\"0 0 -9.81\"", "gravity=\"0 0 0\"").as_bytes(),
    )
}

/// PD with an absurd gain on the gravity-free arm; the reference steps at `step` s.
pub fn absurd_pd(step: f64) -> String {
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

pub fn nested(prefix: &str, text: &str) -> String {
    text.replace("\"two_link.", &format!("\"{prefix}two_link."))
        .replace("\"gains.toml\"", &format!("\"{prefix}gains.toml\""))
}

pub fn staging_exists(d: &Path) -> bool {
    has_entry(d, ".res.partial").is_some()
}

pub fn frames_written(d: &Path) -> bool {
    has_entry(d, ".res.partial")
        .map(|s| s.join("frames/frame_00002.png").exists())
        .unwrap_or(false)
}

/// Text edits (from, to), each applied once.
pub type Edits = Vec<(String, String)>;

pub fn edits(e: &[(&str, &str)]) -> Edits {
    e.iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect()
}

/// A test model of the repository copied into the case's `models/` folder, edited.
pub fn test_model(name: &'static str, e: Edits) -> Prep {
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
pub fn test_scenario(name: &'static str, e: Edits) -> Prep {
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
pub fn arm_case(what: &str, name: &str, preps: Vec<Prep>) -> Case {
    let mut c = Case::new(what, &["run", &format!("s/{name}"), "--out", "out"]);
    c.prep = preps;
    c
}

/// The arm7 scenario's reference table, before which an `[initial]` table is put.
pub const ARM7_REFERENCE: &str = "[reference]\ntype = \"sine\"\n";
