//! The main job end to end: `reproduce` writes the claims on the nominal plant, the paper's
//! figures, the report and the render of the PDRF sine run; `study` adds every study (held-out
//! plants and references, baselines, sensitivity, margins) to the same files.

use crate::common::{assert_clean_failure, root, run, run_in};

/// A claim's verdict recomputed from its measured values, for the claims whose criterion
/// reads only them (3: sine ordering and bound; 4: effort ratio from 0.5 s on; 5: step
/// threshold).
fn recomputed(c: &serde_json::Value) -> Option<bool> {
    let m = &c["measured"];
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    match c["id"].as_u64()? {
        3 => Some(m.as_array()?.iter().all(|j| {
            let e = &j["ss_max_abs_deg"];
            let (pd, pdr, pdrf) = (f(&e["PD"]), f(&e["PDR"]), f(&e["PDRF"]));
            pdrf < pdr && pdr < pd && pdrf <= 0.05
        })),
        4 => {
            let r = f(&m["sine_PDRF_over_PDR"]["after_0_5_s"]);
            Some(r > 1.0 && r <= 1.5)
        }
        5 => {
            let e = &m["ss_max_abs_deg"];
            Some(f(&e["PDR"]) < 0.025 && f(&e["PDRF"]) < 0.025 && f(&e["PD"]) > 0.025)
        }
        _ => None,
    }
}

/// Checks one claim of claims.json: verdict consistent with what was measured, the held-out
/// fraction with its interval, and the sensitivity list.
fn check_claim(c: &serde_json::Value, variants: usize) {
    let id = c["id"].as_u64().unwrap();
    assert!(!c["measured"].is_null(), "claim {id} measured nothing");
    assert!(
        c["summary"].as_str().unwrap().len() > 20,
        "claim {id}: {}",
        c["summary"]
    );
    if let Some(v) = recomputed(c) {
        assert_eq!(
            c["holds"].as_bool().unwrap(),
            v,
            "claim {id}: {}",
            c["measured"]
        );
    }
    if variants == 0 {
        // The main job: the nominal plant only, the studies named where they are.
        assert!(
            c["held_out"].is_null() && c["held_out_ood"].is_null(),
            "claim {id}"
        );
        assert!(c["sensitivity"].as_array().unwrap().is_empty());
        return;
    }
    let h = &c["held_out"];
    let (frac, n) = (h["fraction"].as_f64().unwrap(), h["n"].as_u64().unwrap());
    let (lo, hi) = (
        h["ci95"][0].as_f64().unwrap(),
        h["ci95"][1].as_f64().unwrap(),
    );
    assert!(n >= 200, "claim {id}: {n} held-out plants");
    assert_eq!(h["holds"].as_u64().unwrap() as f64 / n as f64, frac);
    assert!(
        0.0 <= lo && lo <= frac && frac <= hi && hi <= 1.0,
        "claim {id}: {h}"
    );
    check_readings(c);
    let s = c["sensitivity"].as_array().unwrap();
    assert_eq!(s.len(), variants, "claim {id}");
    assert!(s
        .iter()
        .all(|v| v["holds"].is_boolean() && v["variant"].is_string()));
}

#[test]
fn reproduce_writes_claims_figures_report_and_render() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper");
    let r = run(&["reproduce", "--out", out.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let claims: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("claims.json")).unwrap()).unwrap();
    let claims = claims.as_array().unwrap();
    assert_eq!(claims.len(), 5);
    for (i, c) in claims.iter().enumerate() {
        assert_eq!(c["id"].as_u64().unwrap(), i as u64 + 1);
        check_claim(c, 0);
    }
    // Claim 1 is the learning acceptance: the cost falls below a fifth of the first.
    let m1 = &claims[0]["measured"];
    assert!(m1["last_over_first"].as_f64().unwrap() <= 0.2, "{m1}");
    for f in [
        "fig01_learning_cost",
        "fig02_step_joint1",
        "fig03_step_joint2",
        "fig04_sine_joint1",
        "fig05_sine_joint2",
        "fig09_sine_panels_joint1",
        "fig10_sine_panels_joint2",
        "gains_vs_iteration",
        "lyapunov_sine",
    ] {
        assert!(
            out.join(format!("figures/{f}.png")).is_file(),
            "missing {f}"
        );
        assert!(
            out.join(format!("figures/{f}.svg")).is_file(),
            "missing {f}"
        );
    }
    let gif = std::fs::read(out.join("render/animation.gif")).unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
    assert!(out.join("render/frames/frame_00000.png").is_file());
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("The paper&#39;s claims") || html.contains("The paper's claims"));
    assert!(html.matches("data:image/png;base64,").count() >= 9);
    assert!(
        !html.contains("{\"") && !html.contains("{&quot;"),
        "raw JSON in the report"
    );
    assert!(html.contains("<figcaption>Fig. 2: 10-degree step response of joint 1"));
    // The studies are named, and not run.
    assert!(html.contains("cobot-track study --out DIR"), "{html}");
    for sub in [
        "learn/gains.toml",
        "learn/learning.csv",
        "step/metrics.json",
        "sine/PDRF.csv",
        "sine/report.html",
        "sine_limited/metrics.json",
    ] {
        assert!(out.join(sub).is_file(), "missing {sub}");
    }
    for absent in ["sensitivity.json", "heldout", "margins", "baselines"] {
        assert!(!out.join(absent).exists(), "{absent} in the main job");
    }
    assert!(!dir.path().join("paper.checkpoint.json").exists());
    // Nothing written names the staging folder the run was built in (gone once the output
    // is in place): the comparisons' resolved scenarios find the learned gains beside them,
    // and one of them re-runs to the same metrics.
    for sub in ["report.md", "sine/report.md", "sine/scenario.resolved.toml"] {
        let text = std::fs::read_to_string(out.join(sub)).unwrap();
        assert!(
            !text.contains(".partial-"),
            "{sub} names the staging folder"
        );
    }
    let resolved = std::fs::read_to_string(out.join("sine/scenario.resolved.toml")).unwrap();
    assert!(
        resolved.contains("gains = \"../learn/gains.toml\""),
        "{resolved}"
    );
    let again = dir.path().join("again");
    let r = run(&[
        "run",
        out.join("sine/scenario.resolved.toml").to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    assert_eq!(
        std::fs::read(again.join("metrics.json")).unwrap(),
        std::fs::read(out.join("sine/metrics.json")).unwrap(),
        "the resolved scenario re-runs to other metrics"
    );
    check_layout_in_chromium(&out.join("report.html"));
}

/// The Chromium binary on PATH, if any.
fn chromium() -> Option<std::path::PathBuf> {
    let path = std::env::var_os("PATH")?;
    ["chromium", "chromium-browser"].iter().find_map(|name| {
        std::env::split_paths(&path)
            .map(|d| d.join(name))
            .find(|p| p.is_file())
    })
}

/// Lays `html` out in headless Chromium at 1366 x 768: (page width, window width, images,
/// images that did not decode). `None` without Chromium.
fn layout(html: &str) -> Option<[u64; 4]> {
    let bin = chromium()?;
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("page.html");
    // The marker is built at run time, so the script's own text never matches it.
    let probe = "<script>window.addEventListener('load',()=>{const im=[...document.images];\
        const bad=im.filter(i=>!(i.complete&&i.naturalWidth>0)).length;\
        const p=document.createElement('pre');p.textContent='LAY'+'OUT '+\
        document.documentElement.scrollWidth+' '+window.innerWidth+' '+im.length+' '+bad+\
        ' END';document.body.appendChild(p);});</script></body>";
    std::fs::write(&page, html.replace("</body>", probe)).unwrap();
    let out = std::process::Command::new(bin)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--window-size=1366,768",
            "--virtual-time-budget=20000",
            "--dump-dom",
        ])
        .arg(format!("file://{}", page.display()))
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&out.stdout);
    let line = dom
        .split("LAYOUT ")
        .nth(1)
        .and_then(|s| s.split(" END").next())
        .unwrap_or_else(|| {
            panic!(
                "no layout line; stderr: {}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    let v: Vec<u64> = line
        .split_whitespace()
        .map(|x| x.parse().unwrap())
        .collect();
    Some([v[0], v[1], v[2], v[3]])
}

/// Checks `report` is no wider than a 1366 px window and every image decodes; skipped,
/// with a message, without Chromium.
fn check_layout_in_chromium(report: &std::path::Path) {
    let Some([width, window, images, broken]) = layout(&std::fs::read_to_string(report).unwrap())
    else {
        eprintln!(
            "SKIPPED: the report layout check needs `chromium` on PATH (scripts/setup.sh installs it)"
        );
        return;
    };
    assert!(
        width <= window,
        "the page is {width} px wide in a {window} px window"
    );
    assert!(images >= 9, "{images} images");
    assert_eq!(broken, 0, "{broken} of {images} images did not load");
}

#[test]
fn the_layout_check_catches_a_wide_page_and_a_broken_image() {
    let page = "<!DOCTYPE html><html><body><div style=\"width:3000px\">wide</div>\
        <img src=\"data:image/png;base64,AAAA\"></body></html>";
    let Some([width, window, images, broken]) = layout(page) else {
        eprintln!("SKIPPED: the layout check needs `chromium` on PATH");
        return;
    };
    assert!(width > window, "{width} <= {window}");
    assert_eq!((images, broken), (1, 1));
}

/// A claim's readings: at least 2 for claims 1 and 3, 3 for claim 4, each with both held-out
/// sets (claim 1's "converged" is not judged there and says so).
fn check_readings(c: &serde_json::Value) {
    let id = c["id"].as_u64().unwrap();
    let r = c["readings"].as_array().unwrap();
    let least = match id {
        1 | 3 => 2,
        4 => 3,
        _ => 1,
    };
    assert!(r.len() >= least, "claim {id}: {} readings", r.len());
    assert!(
        c["held_out_ood"]["n"].as_u64().unwrap() >= 200,
        "claim {id}"
    );
    for (k, x) in r.iter().enumerate() {
        assert!(
            x["reading"].is_string() && x["holds"].is_boolean(),
            "claim {id}: {x}"
        );
        if id == 1 && k == 1 {
            assert!(x["held_out"].is_null() && x["held_out_test"].is_string());
        } else {
            assert!(
                x["held_out"]["n"].as_u64().unwrap() >= 200,
                "claim {id}: {x}"
            );
            assert!(
                x["held_out_ood"]["n"].as_u64().unwrap() >= 200,
                "claim {id}: {x}"
            );
        }
    }
}

/// The held-out CSVs: at least 200 rows each with a seed below 2^63 and the drawn
/// parameters, and the fractions in claims.json recount from their verdict columns.
fn check_held_out_csvs(out: &std::path::Path, claims: &serde_json::Value) {
    for (file, key) in [
        ("in_distribution.csv", "held_out"),
        ("out_of_distribution.csv", "held_out_ood"),
    ] {
        let text = std::fs::read_to_string(out.join("heldout").join(file)).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert!(rows.len() >= 200, "{file}: {} rows", rows.len());
        assert_eq!(header[1], "seed");
        assert!(header.contains(&"body.link2.mass_scale"), "{file}");
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
        for r in &rows {
            assert_eq!(r.len(), header.len(), "{file}");
            assert!(r[1].parse::<i64>().is_ok(), "{file}: seed {}", r[1]);
        }
        for c in claims.as_array().unwrap() {
            let id = c["id"].as_u64().unwrap();
            let k = col(&format!("claim{id}"));
            let holds = rows.iter().filter(|r| r[k] == "1").count() as u64;
            assert_eq!(
                holds,
                c[key]["holds"].as_u64().unwrap(),
                "{file}: claim {id}"
            );
            for (m, reading) in c["readings"].as_array().unwrap().iter().enumerate() {
                if reading[key].is_null() {
                    continue;
                }
                let k = col(&format!("claim{id}_reading{}", m + 1));
                let holds = rows.iter().filter(|r| r[k] == "1").count() as u64;
                assert_eq!(
                    holds,
                    reading[key]["holds"].as_u64().unwrap(),
                    "{file}: claim {id} reading {m}"
                );
            }
        }
    }
}

#[test]
#[ignore = "slow tier: run by .ci/run (cargo test --release -- --ignored)"]
fn study_writes_every_study_beside_the_reproduction() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("study");
    let r = run(&["study", "--out", out.to_str().unwrap()]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let claims: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("claims.json")).unwrap()).unwrap();
    let variants = cobot_track::study::verdicts::variants().len();
    for c in claims.as_array().unwrap() {
        check_claim(c, variants);
    }
    // The nominal verdicts are the main job's: the studies add, they change nothing.
    let changed = claims.as_array().unwrap().iter().any(|c| {
        c["sensitivity"]
            .as_array()
            .unwrap()
            .iter()
            .any(|v| v["holds"] != c["holds"])
    });
    assert!(changed, "no variant changes any verdict");
    check_held_out_csvs(&out, &claims);
    let md = std::fs::read_to_string(out.join("claims.md")).unwrap();
    assert!(md.contains("| variant | claim 1 |"), "{md}");
    let sens_rows = md
        .lines()
        .skip_while(|l| !l.starts_with("| variant"))
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .count();
    assert_eq!(sens_rows, variants + 1, "{md}");
    check_baselines(&out);
    check_references(&out);
    let margins: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("margins/margins.json")).unwrap())
            .unwrap();
    for c in ["PD", "PDR", "PDRF", "CT"] {
        let m = &margins[c];
        assert!(
            m.get("max_stable_period_s").is_some() && m.get("max_stable_delay_s").is_some(),
            "{c}: {m}"
        );
    }
    let u: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("uncertainty/uncertainty.json")).unwrap(),
    )
    .unwrap();
    assert!(u.to_string().contains("in_range") && u.to_string().contains("out_of_range"));
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    for link in [
        "heldout/paired.md",
        "baselines/baselines.md",
        "references/references.md",
        "margins/margins.md",
        "sensitivity.json",
        "uncertainty/uncertainty.md",
    ] {
        assert!(report.contains(link), "the report does not link {link}");
        assert!(out.join(link).is_file(), "missing {link}");
    }
}

/// baselines.json: three baselines, claims 2 to 5 under every reading, each judged on the
/// nominal plant and on both held-out sets (200 plants each), and the matched bandwidth
/// recomputes from the per-joint figures.
fn check_baselines(out: &std::path::Path) {
    let b: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("baselines/baselines.json")).unwrap(),
    )
    .unwrap();
    let rows = b["verdicts"].as_array().unwrap();
    for name in ["PDR_corner", "PDR_matched", "CT_matched"] {
        let mine: Vec<_> = rows.iter().filter(|r| r["baseline"] == name).collect();
        let claims: std::collections::BTreeSet<u64> =
            mine.iter().map(|r| r["claim"].as_u64().unwrap()).collect();
        assert_eq!(claims, [2, 3, 4, 5].into(), "{name}");
        for r in mine {
            assert!(r["holds"].is_boolean(), "{r}");
            assert!(r["held_out"]["n"].as_u64().unwrap() >= 200, "{r}");
            assert!(r["held_out_ood"]["n"].as_u64().unwrap() >= 200, "{r}");
        }
    }
    let per: Vec<f64> = b["matched"]["per_joint_bandwidth_damping_ratio"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p[0].as_f64().unwrap())
        .collect();
    let w = b["matched"]["bandwidth_rad_s"].as_f64().unwrap();
    assert!(
        (w - (per[0] * per[1]).sqrt()).abs() < 1e-9 * w,
        "{w} vs {per:?}"
    );
    // The corner is the learning box's upper corner (paper_learn.toml).
    assert_eq!(b["corner"]["kp"], serde_json::json!([2000.0, 500.0]));
    let paired: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("heldout/paired.json")).unwrap())
            .unwrap();
    for base in ["PDR_corner", "PDR_matched", "CT_matched"] {
        assert!(
            paired.as_array().unwrap().iter().any(|r| r["b"] == base
                && r["set"] == "out_of_distribution"
                && r["n"].as_u64().unwrap() > 0),
            "no paired rows against {base}"
        );
    }
}

/// references.json: both held-out references on the nominal plant, every controller of
/// their scenarios, finite metrics; their per-plant metrics in the in-distribution CSV.
fn check_references(out: &std::path::Path) {
    let r: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("references/references.json")).unwrap(),
    )
    .unwrap();
    for reference in ["multisine", "quintic"] {
        let runs: Vec<_> = r
            .as_array()
            .unwrap()
            .iter()
            .filter(|x| x["reference"] == reference)
            .collect();
        let names: Vec<&str> = runs
            .iter()
            .map(|x| x["controller"].as_str().unwrap())
            .collect();
        // The scenario's four controllers and the three baselines.
        assert_eq!(
            names,
            [
                "PD",
                "PDR",
                "CT",
                "PDRF",
                "PDR_corner",
                "PDR_matched",
                "CT_matched"
            ],
            "{reference}"
        );
        for x in runs {
            let j = x["joints"].as_array().unwrap();
            assert_eq!(j.len(), 2);
            assert!(j
                .iter()
                .all(|m| m["rmse_deg"].as_f64().unwrap().is_finite()));
        }
    }
    let csv = std::fs::read_to_string(out.join("heldout/in_distribution.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "multisine_PDRF_j1_rmse_deg",
        "quintic_CT_matched_j2_ss_max_abs_deg",
    ] {
        assert!(header.split(',').any(|h| h == col), "no column {col}");
    }
}

#[test]
fn render_command_writes_frames_and_a_gif() {
    let dir = tempfile::tempdir().unwrap();
    let sc = root("scenarios/ci/ci_step.toml");
    let r = run_in(
        dir.path(),
        &[
            "render",
            sc.to_str().unwrap(),
            "--controller",
            "PDRF",
            "--out",
            "v",
            "--fps",
            "4",
            "--width",
            "160",
            "--height",
            "120",
        ],
    );
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert!(r.stdout.contains("rendered 8 frames"), "{}", r.stdout);
    assert_eq!(
        &std::fs::read(dir.path().join("v/animation.gif")).unwrap()[..6],
        b"GIF89a"
    );
    let r = run_in(
        dir.path(),
        &[
            "render",
            sc.to_str().unwrap(),
            "--controller",
            "XX",
            "--out",
            "w",
        ],
    );
    assert_clean_failure(&r, "--controller XX: the scenario has PD, PDR, CT, PDRF");
    assert!(!dir.path().join("w").exists());
    let r = run_in(
        dir.path(),
        &[
            "render",
            sc.to_str().unwrap(),
            "--controller",
            "PD",
            "--out",
            "w",
            "--width",
            "5000",
        ],
    );
    assert_clean_failure(&r, "exceeds the offscreen buffer");
    assert!(!dir.path().join("w").exists());
}
