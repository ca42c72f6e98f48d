//! What a comparison reports: the table of what moved and the JUnit XML.

use super::compare::{fmt, Comparison};

/// A table of what moved (every failing value, and passing ones that changed at all).
pub fn table(rows: &[Comparison]) -> String {
    let moved: Vec<&Comparison> = rows
        .iter()
        .filter(|r| !r.passed || matches!((r.golden, r.now), (Some(a), Some(b)) if a != b))
        .collect();
    let mut s = format!(
        "{:<14} {:<10} {:<26} {:>14} {:>14} {:>11} {:>11}  {}\n",
        "scenario", "controller", "metric", "golden", "now", "|delta|", "allowed", "status"
    );
    for r in &moved {
        let delta = match (r.golden, r.now) {
            (Some(a), Some(b)) => format!("{:.3e}", (b - a).abs()),
            _ => "-".into(),
        };
        s.push_str(&format!(
            "{:<14} {:<10} {:<26} {:>14} {:>14} {:>11} {:>11.3e}  {}{}\n",
            r.scenario,
            r.controller,
            r.metric,
            fmt(r.golden),
            fmt(r.now),
            delta,
            r.allowed,
            if r.passed { "ok" } else { "FAIL" },
            if r.note.is_empty() {
                String::new()
            } else {
                format!(" ({})", r.note)
            }
        ));
    }
    let failed = rows.iter().filter(|r| !r.passed).count();
    s.push_str(&format!(
        "{} values compared, {} moved, {} outside tolerance\n",
        rows.len(),
        moved.len(),
        failed
    ));
    s
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// How every JUnit report of [`junit`] begins: an existing file that begins so was written
/// by `check` and may be replaced by the next one.
pub(crate) const JUNIT_HEAD: &str = "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites>\n  <testsuite name=\"cobot-track check\" ";

/// JUnit XML: one test case per compared value.
pub fn junit(rows: &[Comparison]) -> String {
    let failures = rows.iter().filter(|r| !r.passed).count();
    let mut s = format!(
        "{JUNIT_HEAD}tests=\"{}\" failures=\"{failures}\" errors=\"0\">\n",
        rows.len()
    );
    for r in rows {
        let class = xml_escape(&format!("{}.{}", r.scenario, r.controller));
        let name = xml_escape(&r.metric);
        if r.passed {
            s.push_str(&format!(
                "    <testcase classname=\"{class}\" name=\"{name}\"/>\n"
            ));
        } else {
            let msg = xml_escape(&format!(
                "golden {} now {} allowed {:.3e} {}",
                fmt(r.golden),
                fmt(r.now),
                r.allowed,
                r.note
            ));
            s.push_str(&format!(
                "    <testcase classname=\"{class}\" name=\"{name}\">\n      <failure message=\"{msg}\"/>\n    </testcase>\n"
            ));
        }
    }
    s.push_str("  </testsuite>\n</testsuites>\n");
    s
}
