//! Staging names and markers: where an output is staged, and whether staging left behind was
//! abandoned by a process that is gone (only then is it removed).

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::input::kind_of;
use super::limits::MAX_NAME_BYTES;
use super::{clip, read_input_text};

/// The staging path of output `target`: `.NAME.partial-PID` beside it, NAME cut so that the
/// whole name fits in 255 bytes (a long valid target name still works).
pub(crate) fn staging_path_for(target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let suffix = format!(".partial-{}", std::process::id());
    // Room for the leading dot and for `.old`, the name of the results a forced replacement
    // moves aside.
    let room = MAX_NAME_BYTES - 1 - suffix.len() - ".old".len();
    let mut cut = name.len().min(room);
    while !name.is_char_boundary(cut) {
        cut -= 1;
    }
    target.with_file_name(format!(".{}{suffix}", &name[..cut]))
}

/// The process id a staging name carries (`….partial-PID`, `….partial-PID.old`,
/// `.cobot-track-PID-N.tmp`).
pub(crate) fn staging_pid(name: &str) -> Option<u32> {
    if let Some(i) = name.rfind(".partial-") {
        let rest = &name[i + ".partial-".len()..];
        let rest = rest.strip_suffix(".old").unwrap_or(rest);
        return rest.parse().ok();
    }
    let rest = name.strip_prefix(".cobot-track-")?.strip_suffix(".tmp")?;
    rest.split_once('-')?.0.parse().ok()
}

/// Every staging-named entry of `dir` (see [`staging_pid`]) with its state, sorted by
/// name. Entries of other names are never looked at.
pub(crate) fn staging_entries(dir: &Path) -> Vec<(PathBuf, StagingState)> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<(PathBuf, StagingState)> = rd
        .flatten()
        .filter(|e| staging_pid(&e.file_name().to_string_lossy()).is_some())
        .map(|e| {
            let p = e.path();
            let st = staging_state(&p);
            (p, st)
        })
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// Staging entries in `dir` whose marker proves them abandoned ([`staging_state`]), to
/// remove before writing a new output there. A folder without a valid marker is never
/// among them, whatever its name.
#[cfg(test)]
pub(crate) fn stale_staging(dir: &Path) -> Vec<PathBuf> {
    staging_entries(dir)
        .into_iter()
        .filter(|(_, st)| matches!(st, StagingState::Abandoned(_)))
        .map(|(p, _)| p)
        .collect()
}

/// Removes the staging folder `p` if its marker still proves it abandoned.
pub(crate) fn remove_abandoned(p: &Path) -> bool {
    matches!(staging_state(p), StagingState::Abandoned(_)) && std::fs::remove_dir_all(p).is_ok()
}

/// Name of the marker file the tool writes into every staging folder it creates.
pub(crate) const STAGING_MARKER_NAME: &str = ".cobot-track-staging";
/// The `format` field of a staging marker.
pub(crate) const STAGING_MARKER_FORMAT: &str = "cobot-track-staging/1";
/// Most bytes of a staging marker the tool reads back.
const MAX_MARKER_BYTES: u64 = 4096;

/// What the marker of a staging folder records: who created it, so that a later run can
/// prove the folder abandoned (its process is gone) before removing it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct StagingMarker {
    /// Always [`STAGING_MARKER_FORMAT`].
    pub format: String,
    /// A random id of the run (one per process), 16 hexadecimal digits.
    pub run_id: String,
    /// The host name (`/proc/sys/kernel/hostname`).
    pub host: String,
    /// The boot id (`/proc/sys/kernel/random/boot_id`): tells apart hosts of one name and
    /// boots of one host.
    pub boot_id: String,
    /// The pid namespace (`/proc/self/ns/pid`, e.g. `pid:[4026531836]`).
    pub pid_ns: String,
    /// The process id in that namespace.
    pub pid: u32,
    /// When the process started, in clock ticks since boot (`/proc/PID/stat`, field 22):
    /// a later process that reuses the pid has another one.
    pub proc_start: u64,
    /// When the folder was created [s since 1970].
    pub created_unix_s: u64,
}

fn read_small(p: &str) -> Option<String> {
    let s = std::fs::read_to_string(p).ok()?;
    let s = s.trim().to_string();
    (!s.is_empty()).then_some(s)
}

/// Field 22 (starttime) of `/proc/PID/stat`, read after the command name, which may hold
/// spaces and parentheses.
fn proc_start_time(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &stat[stat.rfind(')')? + 1..];
    // After ")" come field 3 (state) onwards: starttime is the 20th of them.
    rest.split_whitespace().nth(19)?.parse().ok()
}

/// Who this process is, as a marker records it; `None` when it cannot be told (no /proc):
/// then no staging is ever judged abandoned.
pub(super) fn this_process() -> Option<&'static StagingMarker> {
    static ME: std::sync::OnceLock<Option<StagingMarker>> = std::sync::OnceLock::new();
    ME.get_or_init(|| {
        let pid = std::process::id();
        Some(StagingMarker {
            format: STAGING_MARKER_FORMAT.into(),
            run_id: format!("{:016x}", rand::random::<u64>()),
            host: read_small("/proc/sys/kernel/hostname")?,
            boot_id: read_small("/proc/sys/kernel/random/boot_id")?,
            pid_ns: std::fs::read_link("/proc/self/ns/pid")
                .ok()?
                .to_string_lossy()
                .into_owned(),
            pid,
            proc_start: proc_start_time(pid)?,
            created_unix_s: 0,
        })
    })
    .as_ref()
}

/// Creates the staging folder `dir` (its parent must exist) with the marker of this
/// process inside. Without /proc the folder gets no marker: it is never removed as stale.
pub(crate) fn create_staging_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir(dir)?;
    let Some(me) = this_process() else {
        return Ok(());
    };
    let mut m = me.clone();
    m.created_unix_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let text = serde_json::to_string_pretty(&m).expect("a marker serialises") + "\n";
    let written = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(dir.join(STAGING_MARKER_NAME))
        .and_then(|mut f| f.write_all(text.as_bytes()));
    if let Err(e) = written {
        let _ = std::fs::remove_dir_all(dir);
        return Err(e);
    }
    Ok(())
}

/// Records that the tool has just written into the staging folder `dir`: the marker's
/// modification time becomes now. Cleanup never removes a folder holding anything newer than
/// its marker ([`staging_state`]), so a file the user puts into abandoned staging survives.
pub(crate) fn touch_staging_marker(dir: &Path) {
    if let Ok(f) = std::fs::OpenOptions::new()
        .write(true)
        .open(dir.join(STAGING_MARKER_NAME))
    {
        let _ = f.set_modified(std::time::SystemTime::now());
    }
}

/// Entries of a staging folder looked at before it may be removed.
const MAX_STAGING_ENTRIES: usize = 1_000_000;

/// The first entry below `dir` (the marker aside) modified after `since`, or a reason the
/// folder cannot be judged (too many entries, unreadable); `Ok(None)`: nothing newer.
fn newer_than(dir: &Path, since: std::time::SystemTime) -> Result<Option<PathBuf>, String> {
    let mut stack = vec![dir.to_path_buf()];
    let mut seen = 0usize;
    while let Some(d) = stack.pop() {
        let rd =
            std::fs::read_dir(&d).map_err(|e| format!("{} cannot be read: {e}", d.display()))?;
        for e in rd.flatten() {
            seen += 1;
            if seen > MAX_STAGING_ENTRIES {
                return Err(format!("it holds more than {MAX_STAGING_ENTRIES} entries"));
            }
            let p = e.path();
            if d == dir && e.file_name() == STAGING_MARKER_NAME {
                continue;
            }
            let md = std::fs::symlink_metadata(&p).map_err(|e| format!("{}: {e}", p.display()))?;
            if md.modified().map_or(true, |t| t > since) {
                return Ok(Some(p));
            }
            if md.is_dir() {
                stack.push(p);
            }
        }
    }
    Ok(None)
}

/// What a staging-named entry is, judged by its marker.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum StagingState {
    /// Its marker proves it the tool's and its process gone: it may be removed.
    Abandoned(StagingMarker),
    /// Its marker names a process that is still running (this one included).
    Live,
    /// It cannot be proved abandoned (the reason says why): it is left alone.
    Unproved(String),
}

/// Reads the marker of `dir`: a real folder (not a symbolic link) holding a regular file
/// [`STAGING_MARKER_NAME`] (not a symbolic link) that parses as a marker of this format.
pub(crate) fn read_staging_marker(dir: &Path) -> Result<StagingMarker, String> {
    let md = std::fs::symlink_metadata(dir).map_err(|e| e.to_string())?;
    if !md.file_type().is_dir() {
        return Err(format!("it is {}", kind_of(&md.file_type())));
    }
    let p = dir.join(STAGING_MARKER_NAME);
    let md = std::fs::symlink_metadata(&p).map_err(|_| "it has no staging marker".to_string())?;
    if !md.file_type().is_file() {
        return Err(format!("its marker is {}", kind_of(&md.file_type())));
    }
    let text =
        read_input_text(&p, "staging marker", MAX_MARKER_BYTES).map_err(|e| e.to_string())?;
    let m: StagingMarker = serde_json::from_str(&text)
        .map_err(|_| "its marker is not a staging marker".to_string())?;
    if m.format != STAGING_MARKER_FORMAT {
        return Err("its marker is of another format".into());
    }
    Ok(m)
}

/// Judges the staging entry `path` by its marker: abandoned only when it was written on
/// this host and boot, in this pid namespace, by a process that is gone (or whose pid now
/// belongs to a process started at another time).
pub(crate) fn staging_state(path: &Path) -> StagingState {
    let m = match read_staging_marker(path) {
        Ok(m) => m,
        Err(why) => return StagingState::Unproved(why),
    };
    let Some(me) = this_process() else {
        return StagingState::Unproved("this system has no /proc to tell".into());
    };
    if m.host != me.host || m.boot_id != me.boot_id {
        return StagingState::Unproved(format!("it belongs to host {}", clip(&m.host, 60)));
    }
    if m.pid_ns != me.pid_ns {
        return StagingState::Unproved(format!(
            "it belongs to another pid namespace ({})",
            clip(&m.pid_ns, 40)
        ));
    }
    let alive = if m.pid == me.pid {
        Some(me.proc_start)
    } else if Path::new(&format!("/proc/{}", m.pid)).exists() {
        // Alive, unless it ended between the two reads.
        proc_start_time(m.pid).or(Some(m.proc_start))
    } else {
        None
    };
    if let Some(start) = alive {
        if start == m.proc_start {
            return StagingState::Live;
        }
    }
    // The tool touches the marker after each of its writes: anything newer is not its own.
    let since =
        std::fs::symlink_metadata(path.join(STAGING_MARKER_NAME)).and_then(|md| md.modified());
    match since
        .map_err(|e| e.to_string())
        .and_then(|t| newer_than(path, t))
    {
        Ok(None) => StagingState::Abandoned(m),
        Ok(Some(p)) => StagingState::Unproved(format!(
            "it holds {}, written after the tool's last write there",
            p.strip_prefix(path).unwrap_or(&p).display()
        )),
        Err(why) => StagingState::Unproved(why),
    }
}
