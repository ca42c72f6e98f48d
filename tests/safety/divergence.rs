//! Divergence is never a pass: a diverged run inside `check` or the claims is reported as
//! diverged, with its time, and never counts as passed or as holding.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::Path;

use crate::common::{root, run_in};
use cobot_track::scenario::Scenario;
use cobot_track::study::claims::{self, Evidence};

/// ci_sine (3 s of paper_sine) at a 10 ms control period, where PDRF diverges within 0.1 s
/// and PD, PDR and CT do not; written as `dir/dv.toml`, with the inputs it reads named by
/// absolute path.
fn diverging_scenario(dir: &Path) {
    let text = std::fs::read_to_string(root("scenarios/ci/ci_sine.toml"))
        .unwrap()
        .replace("../../models/", &format!("{}/", root("models").display()))
        .replace(
            "\"../paper_gains.toml\"",
            &format!("\"{}\"", root("scenarios/paper_gains.toml").display()),
        )
        .replacen("control_period = 0.001 ", "control_period = 0.01 ", 1);
    assert!(text.contains("control_period = 0.01 "));
    std::fs::write(dir.join("dv.toml"), text).unwrap();
}

/// FNV-1a of a file's content.
fn hash_file(p: &Path) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut bytes = Vec::new();
    std::fs::File::open(p)
        .unwrap()
        .read_to_end(&mut bytes)
        .unwrap();
    for b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Every file under `dir` (relative path) with the hash of its content.
fn hashes(dir: &Path) -> BTreeMap<String, u64> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeMap<String, u64>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(base, &p, out);
            } else {
                let rel = p.strip_prefix(base).unwrap().to_string_lossy().into_owned();
                out.insert(rel, hash_file(&p));
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// `after` holds every file of `before`, unchanged, and besides them exactly `new`.
fn only_new_files(before: &BTreeMap<String, u64>, after: &BTreeMap<String, u64>, new: &[&str]) {
    for (k, h) in before {
        assert_eq!(after.get(k), Some(h), "{k} changed or went away");
    }
    let added: Vec<&str> = after
        .keys()
        .filter(|k| !before.contains_key(*k))
        .map(String::as_str)
        .collect();
    assert_eq!(added, new, "files written");
}

/// The line of a check's table for `controller`'s `diverged` row.
fn diverged_row<'a>(stdout: &'a str, controller: &str) -> &'a str {
    stdout
        .lines()
        .find(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            f.len() > 3 && f[0] == "ci_sine" && f[1] == controller && f[2] == "diverged"
        })
        .unwrap_or_else(|| panic!("no diverged row for {controller}:\n{stdout}"))
}

#[test]
fn the_claims_on_a_diverging_run_do_not_hold_and_give_the_time() {
    let tmp = tempfile::tempdir().unwrap();
    diverging_scenario(tmp.path());
    let mut sc = Scenario::from_file(&tmp.path().join("dv.toml")).unwrap();
    let runs = sc.run_all().unwrap();
    let pdrf = runs.iter().find(|r| r.name == "PDRF").unwrap();
    let t = pdrf.diverged.as_ref().expect("PDRF diverges at 10 ms").time;
    assert!(t > 0.0 && t < 0.5, "{t}");
    for other in ["PD", "PDR"] {
        let r = runs.iter().find(|r| r.name == other).unwrap();
        assert!(r.diverged.is_none(), "{other} diverged too");
    }
    // The same runs stand for the step and the sine comparison, as in the reproduction.
    let found = claims::evaluate(&Evidence {
        learning: &[],
        step: &runs,
        sine: &runs,
        sine_limited: Some((&runs[..], &[1.0, 1.0][..])),
    });
    let when = format!("PDRF DIVERGED at t = {t:.4} s");
    for c in &found[1..] {
        assert!(
            !c.holds,
            "claim {} holds on a diverged run: {}",
            c.id, c.summary
        );
        assert!(c.readings.iter().all(|r| !r.holds), "claim {}", c.id);
        assert!(
            c.summary.starts_with(&when),
            "claim {}: {}",
            c.id,
            c.summary
        );
        let json = serde_json::to_value(c).unwrap();
        let comparison = if matches!(c.id, 2 | 5) {
            "step"
        } else {
            "sine"
        };
        assert_eq!(
            json["diverged_at_s"][comparison]["PDRF"].as_f64(),
            Some(t),
            "claim {}: {json}",
            c.id
        );
        // The keys claims.json had before stay as they were.
        for k in [
            "id",
            "paper",
            "criterion",
            "summary",
            "measured",
            "holds",
            "readings",
        ] {
            assert!(json.get(k).is_some(), "claim {}: no {k}", c.id);
        }
    }
    // Claim 5 never reads a diverged run's missing steady state as a zero error.
    assert!(
        !found[4].summary.contains("PDRF 0 deg"),
        "{}",
        found[4].summary
    );
    let md = cobot_track::present::tables::claims_markdown(&found);
    for id in 2..=5 {
        let row = md
            .lines()
            .find(|l| l.starts_with(&format!("| {id} |")))
            .unwrap_or_else(|| panic!("no row for claim {id}:\n{md}"));
        assert!(row.contains(&when), "claim {id}: {row}");
        assert!(row.contains(" | no | "), "claim {id}: {row}");
    }
}

/// `check dv.toml --baseline golden EXTRA..` in `d`.
fn check(d: &Path, extra: &[&str]) -> crate::common::Run {
    let mut args = vec!["check", "dv.toml", "--baseline", "golden"];
    args.extend_from_slice(extra);
    run_in(d, &args)
}

#[test]
fn check_fails_on_a_diverged_run_against_a_golden_that_did_not_diverge() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    diverging_scenario(d);
    std::fs::create_dir(d.join("golden")).unwrap();
    std::fs::copy(
        root("scenarios/ci/golden/ci_sine.json"),
        d.join("golden/ci_sine.json"),
    )
    .unwrap();
    let before = hashes(d);
    let r = check(d, &["--junit", "j.xml"]);
    assert_ne!(r.code, 0, "{}", r.stdout);
    assert!(!r.stdout.contains("check passed"), "{}", r.stdout);
    let row = diverged_row(&r.stdout, "PDRF");
    assert!(row.contains("FAIL"), "{row}");
    assert!(
        row.contains("PDRF DIVERGED at t = 0.") && row.contains("the golden run did not"),
        "{row}"
    );
    assert!(r.stderr.contains("ci_sine/PDRF/diverged"), "{}", r.stderr);
    let x = std::fs::read_to_string(d.join("j.xml")).unwrap();
    assert!(
        x.contains("<testcase classname=\"ci_sine.PDRF\" name=\"diverged\">\n      <failure"),
        "{x}"
    );
    // The check wrote its JUnit report and nothing else.
    only_new_files(&before, &hashes(d), &["j.xml"]);
}

#[test]
fn check_fails_on_a_diverged_run_also_against_a_golden_updated_from_it() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    diverging_scenario(d);
    // The update records the diverged run, says so and ends non-zero.
    let before = hashes(d);
    let r = check(d, &["--update", "--junit", "u.xml"]);
    assert_ne!(r.code, 0, "{}", r.stdout);
    assert!(r.stdout.contains("updated "), "{}", r.stdout);
    assert!(
        r.stdout.contains("ci_sine PDRF: DIVERGED at t = 0."),
        "{}",
        r.stdout
    );
    assert!(r.stderr.contains("diverged: ci_sine/PDRF"), "{}", r.stderr);
    only_new_files(&before, &hashes(d), &["golden/ci_sine.json", "u.xml"]);
    let golden: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("golden/ci_sine.json")).unwrap())
            .unwrap();
    let t = golden["controllers"]["PDRF"]["diverged"]["time"]
        .as_f64()
        .expect("the golden file records the divergence");
    assert!(golden["controllers"]["PDR"]["diverged"].is_null());
    let u = std::fs::read_to_string(d.join("u.xml")).unwrap();
    assert!(u.contains("failures=\"1\""), "{u}");
    // The same run against the golden file made from it: still a failure, with both times.
    let before = hashes(d);
    let r = check(d, &["--junit", "j.xml"]);
    assert_ne!(r.code, 0, "{}", r.stdout);
    assert!(!r.stdout.contains("check passed"), "{}", r.stdout);
    let row = diverged_row(&r.stdout, "PDRF");
    let want = format!("PDRF DIVERGED at t = {t:.4} s; the golden run too, at t = {t:.4} s");
    assert!(row.contains("FAIL") && row.contains(&want), "{row}");
    assert!(r.stdout.contains(", 1 outside tolerance"), "{}", r.stdout);
    let x = std::fs::read_to_string(d.join("j.xml")).unwrap();
    assert!(x.contains("failures=\"1\""), "{x}");
    assert!(x.contains(&want), "{x}");
    // The check changed nothing but its JUnit report, which it replaced.
    only_new_files(&before, &hashes(d), &["j.xml"]);
}
