//! Errors shown as one `error:` line each, their length capped.

use std::process::ExitCode;

use cobot_track::util::fsguard;
use cobot_track::util::opt::Opt;

/// Most characters of an error line; longer ones are cut (the cut is marked).
const MAX_MESSAGE: usize = 400;

/// `text` with every quoted value ('...' or "...") longer than `max` characters clipped:
/// a 100 KB command-line value is not echoed whole.
fn clip_quoted(text: &str, max: usize) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(i) = rest.find(['\'', '"']) {
        let q = rest[i..].chars().next().unwrap_or('\'');
        out.push_str(&rest[..=i]);
        let after = &rest[i + 1..];
        match after.find(q) {
            Some(j) => {
                out.push_str(&fsguard::clip(&after[..j], max));
                out.push(q);
                rest = &after[j + 1..];
            }
            None => {
                out.push_str(&fsguard::clip(after, max));
                rest = "";
            }
        }
    }
    out.push_str(rest);
    out
}

/// One line for a clap error, like every other error of the tool.
pub(crate) fn usage_error(e: &clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    if matches!(
        e.kind(),
        ErrorKind::MissingSubcommand | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        cobot_track::errln!("error: a command is required (see cobot-track --help)");
        return ExitCode::from(2);
    }
    let text = e.to_string();
    let para: Vec<&str> = text
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect();
    let first = clip_quoted(&para.join(" "), 60);
    cobot_track::errln!(
        "error: {} (see cobot-track --help)",
        fsguard::clip(first.trim_start_matches("error: "), MAX_MESSAGE)
    );
    ExitCode::from(2)
}

/// How the library's messages name an option on the command line: as its flag
/// (`Opt::JointMap` -> `--joint-map`), so a hint says what to type.
pub(crate) fn flag(o: Opt) -> String {
    format!("--{}", o.name().replace('_', "-"))
}

/// Prints one `error:` line, its length capped.
pub(crate) fn print_error(msg: &str) {
    let one_line = msg.lines().map(str::trim).collect::<Vec<_>>().join(" ");
    cobot_track::errln!("error: {}", fsguard::clip(&one_line, MAX_MESSAGE));
}

/// A panic (a bug: user input is refused with an error, never a panic) is reported as one
/// line, whatever `RUST_BACKTRACE` says: where and what, not a multi-line backtrace.
pub(crate) fn one_line_panics() {
    std::panic::set_hook(Box::new(|info| {
        let what = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into());
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        // "panicked", as the default hook says it, so that tests looking for panics find it.
        print_error(&format!(
            "internal error (a bug, please report it): panicked{at}: {what}"
        ));
    }));
}

/// `first, second, ... and N more`.
pub(crate) fn listed(names: &[String]) -> String {
    const SHOWN: usize = 10;
    let mut s = names
        .iter()
        .take(SHOWN)
        .map(|n| fsguard::clip(n, 80))
        .collect::<Vec<_>>()
        .join(", ");
    if names.len() > SHOWN {
        s.push_str(&format!(" and {} more", names.len() - SHOWN));
    }
    s
}
