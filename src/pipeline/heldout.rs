//! `study heldout-plant`: one row of a reproduction's `heldout/*.csv` as a stand-alone
//! scenario. Plant `INDEX` of a held-out set (the set file's `[plant]` with sample `INDEX` of
//! its `[sweep]` and the plant seed of that row) is put into a scenario of the user's choice
//! (the paper's step, sine or learning scenario) and written with every default filled in
//! and absolute paths, so `cobot-track run FILE` reruns it from anywhere.

use super::LoadOptions;
use std::path::Path;

use super::Outcome;
use crate::study::verdicts::HeldOutSet;
use crate::util::error::{Context, Error, Result};

/// Plant `index` of the held-out set in `set_file`, in the scenario `on`, written to `out`
/// (never over an existing file).
pub fn write_held_out_plant(
    set_file: &Path,
    index: usize,
    on: &Path,
    out: &Path,
    load: &LoadOptions,
) -> Result<Outcome> {
    if index >= crate::sweep::MAX_SAMPLES_PER_RUN {
        return Err(Error::Usage(format!(
            "plant index {index}: at most {} (the held-out sets number their plants from 0)",
            crate::sweep::MAX_SAMPLES_PER_RUN - 1
        )));
    }
    if std::fs::symlink_metadata(out).is_ok() {
        return Err(Error::Usage(format!(
            "{} exists: give a new file name (this command never replaces a file)",
            out.display()
        )));
    }
    if index >= crate::study::verdicts::HELD_OUT_PLANTS {
        errln!(
            "note: plant {index} is beyond the {} plants `cobot-track study` judges (its CSVs \
             number them 0 to {}): it is the set's sweep sample {index}, in no CSV row",
            crate::study::verdicts::HELD_OUT_PLANTS,
            crate::study::verdicts::HELD_OUT_PLANTS - 1
        );
    }
    let set = HeldOutSet::load("held-out", set_file, load)?;
    let (cfg, dir) =
        super::run::load_config(on, load).with_context(|| format!("loading {}", on.display()))?;
    let values = set.sweep.draw(index);
    let c = set.on_plant(&cfg, index, &values)?;
    let sc = c
        .build(&dir)
        .with_context(|| format!("building {} on held-out plant {index}", on.display()))?;
    // Paths go into a comment: shown escaped, so no character of theirs ends the line.
    let shown = |p: &Path| format!("{:?}", p.display().to_string());
    let header = format!(
        "# Held-out plant {index} of {} (seed {}), in {}: row index = {index} of the\n\
         # reproduction's heldout CSV for that set. Rerun: cobot-track run THIS_FILE --out DIR\n",
        shown(set_file),
        c.plant.seed,
        shown(on)
    );
    let text = header + &sc.resolved_toml()?;
    let inputs = [set_file, on];
    crate::util::fsguard::write_file_atomic(out, text.as_bytes(), false, &inputs)?;
    outln!("wrote {}", out.display());
    Ok(Outcome::Done)
}

/// Bootstrap resamples of each median difference.
const RESAMPLES: usize = 2000;

/// The seed of every bootstrap stream of the paired statistics.
const BOOTSTRAP_SEED: u64 = 2026;

/// The metrics compared pair by pair: (CSV metric after the controller name, what it is).
const PAIRED_METRICS: [(&str, &str); 11] = [
    (
        "sine_{}_j1_ss_max_abs_deg",
        "sine, joint 1, steady-state max |e| [deg]",
    ),
    (
        "sine_{}_j2_ss_max_abs_deg",
        "sine, joint 2, steady-state max |e| [deg]",
    ),
    (
        "sine_{}_j1_ss_mean_abs_deg",
        "sine, joint 1, steady-state mean |e| [deg]",
    ),
    (
        "sine_{}_j2_ss_mean_abs_deg",
        "sine, joint 2, steady-state mean |e| [deg]",
    ),
    (
        "step_{}_j1_ss_mean_abs_deg",
        "step, joint 1, steady-state mean |e| [deg]",
    ),
    (
        "step_{}_j2_ss_mean_abs_deg",
        "step, joint 2, steady-state mean |e| [deg]",
    ),
    ("sine_{}_effort", "sine, effort [N^2 m^2 s]"),
    (
        "multisine_{}_j1_rmse_deg",
        "held-out multi-sine, joint 1, RMSE [deg]",
    ),
    (
        "multisine_{}_j2_rmse_deg",
        "held-out multi-sine, joint 2, RMSE [deg]",
    ),
    (
        "quintic_{}_j1_ss_max_abs_deg",
        "held-out quintic move, joint 1, steady-state max |e| [deg]",
    ),
    (
        "quintic_{}_j2_ss_max_abs_deg",
        "held-out quintic move, joint 2, steady-state max |e| [deg]",
    ),
];

/// The pairs of controllers compared: (a, b), differences a - b.
const PAIRS: [(&str, &str); 5] = [
    ("PDRF", "PDR"),
    ("PDRF", "PD"),
    ("PDRF", "PDR_corner"),
    ("PDRF", "PDR_matched"),
    ("PDRF", "CT_matched"),
];

/// One metric of one pair over one set's plants.
#[derive(Debug, Clone, serde::Serialize)]
pub(crate) struct PairedRow {
    pub set: String,
    pub a: String,
    pub b: String,
    pub metric: String,
    /// Plants on which both runs finished (the metric finite for both).
    pub n: usize,
    /// The median of `a - b` over those plants.
    pub median_difference: f64,
    /// Its 95 % percentile-bootstrap interval.
    pub ci95: [f64; 2],
    /// The two-sided Wilcoxon signed-rank test of `a - b` (`None`: every difference zero).
    pub wilcoxon: Option<crate::util::stats::Wilcoxon>,
}

/// Paired statistics of every pair and metric over a set's plants (docs/metrics.md); a
/// pair and metric that no plant records (a controller or reference the set does not run)
/// gives no row.
pub(crate) fn paired_rows(
    set: &str,
    records: &[crate::study::verdicts::PlantRecord],
) -> Vec<PairedRow> {
    let get = |r: &crate::study::verdicts::PlantRecord, key: &str| {
        r.metrics.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    };
    let mut out = Vec::new();
    for (a, b) in PAIRS {
        for (pattern, what) in PAIRED_METRICS {
            let (ka, kb) = (pattern.replace("{}", a), pattern.replace("{}", b));
            let d: Vec<f64> = records
                .iter()
                .filter_map(|r| Some(get(r, &ka)? - get(r, &kb)?))
                .filter(|v| v.is_finite())
                .collect();
            let recorded = records
                .first()
                .is_some_and(|r| get(r, &ka).and(get(r, &kb)).is_some());
            if !recorded {
                continue;
            }
            out.push(PairedRow {
                set: set.into(),
                a: a.into(),
                b: b.into(),
                metric: what.into(),
                n: d.len(),
                median_difference: crate::util::stats::median(&d),
                ci95: crate::util::stats::bootstrap_median_ci(&d, RESAMPLES, BOOTSTRAP_SEED),
                wilcoxon: crate::util::stats::wilcoxon(&d),
            });
        }
    }
    out
}

/// The paired statistics as a Markdown table.
pub(crate) fn paired_markdown(rows: &[PairedRow]) -> String {
    use crate::study::claims::sig3;
    let mut s = String::from(
        "Paired over each set's plants (the same plant for both controllers): the median of \
         a - b with its 95 % percentile-bootstrap interval, and the two-sided Wilcoxon \
         signed-rank p-value (normal approximation). With 200 plants whose differences all \
         have one sign, p is 1.44e-34, the smallest the test can give: the p-value then says \
         only that the sign never changes; the median difference says by how much.\n\n\
         | set | a - b | metric | plants | median difference (95 % bootstrap CI) | Wilcoxon p |\n|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let p = r
            .wilcoxon
            .as_ref()
            .map_or("-".to_string(), |w| format!("{:.3e}", w.p_value));
        s.push_str(&format!(
            "| {} | {} - {} | {} | {} | {} ({} to {}) | {p} |\n",
            r.set.replace('_', " "),
            r.a,
            r.b,
            r.metric.replace('|', "\\|"),
            r.n,
            sig3(r.median_difference),
            sig3(r.ci95[0]),
            sig3(r.ci95[1])
        ));
    }
    s
}
