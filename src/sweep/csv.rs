//! `samples.csv`: written, read back and checked against the sweep.

use std::collections::BTreeMap;

use crate::config::sweep::{Shard, SweepConfig};
use crate::util::error::Result;

use super::sample::err;
use super::SampleRow;

/// `samples.csv`: one row per sample and controller. `diverged_at_s` is the divergence
/// time, empty for a run that did not diverge.
pub fn to_csv(sweep: &SweepConfig, joints: usize, rows: &[SampleRow]) -> String {
    let mut cols = vec!["sample".to_string(), "controller".into()];
    cols.extend(sweep.parameters.iter().map(|p| p.target.clone()));
    cols.push("diverged".into());
    cols.push(DIVERGED_AT.into());
    for j in 1..=joints {
        cols.push(format!("ss_max_abs_deg_{j}"));
    }
    for j in 1..=joints {
        cols.push(format!("rmse_deg_{j}"));
    }
    cols.push("effort".into());
    let mut s = cols.join(",") + "\n";
    for r in rows {
        let mut v = vec![r.sample.to_string(), r.controller.clone()];
        v.extend(r.values.iter().map(|x| x.to_string()));
        v.push((r.diverged as u8).to_string());
        v.push(r.diverged_at_s.map(|t| t.to_string()).unwrap_or_default());
        v.extend(r.ss_max_abs_deg.iter().map(|x| x.to_string()));
        v.extend(r.rmse_deg.iter().map(|x| x.to_string()));
        v.push(r.effort.to_string());
        s.push_str(&v.join(","));
        s.push('\n');
    }
    s
}

/// The column of the divergence time in `samples.csv`.
pub(super) const DIVERGED_AT: &str = "diverged_at_s";

/// The header line of `samples.csv`.
fn csv_header(sweep: &SweepConfig, joints: usize) -> String {
    to_csv(sweep, joints, &[]).trim_end().to_string()
}

/// Parses a `samples.csv` written by [`to_csv`] for `sweep`: the header must be the one
/// [`to_csv`] writes.
pub fn from_csv_checked(text: &str, sweep: &SweepConfig, joints: usize) -> Result<Vec<SampleRow>> {
    let header = text.lines().next().unwrap_or("");
    let want = csv_header(sweep, joints);
    if header == want.replace(&format!(",{DIVERGED_AT}"), "") {
        // Written before the divergence time was recorded: that time cannot be made up.
        return Err(err(format!(
            "samples.csv line 1: the header has no `{DIVERGED_AT}` column (written by an older \
             cobot-track, before sweeps recorded divergence times); run that sweep or shard \
             again"
        )));
    }
    if header != want {
        return Err(err(format!(
            "samples.csv line 1: the header is not `{}`",
            crate::util::fsguard::clip(&want, 120)
        )));
    }
    from_csv(text, sweep.parameters.len(), joints)
}

/// What the rows of a `samples.csv` read back must agree with.
#[derive(Debug, Clone)]
pub struct RowsSpec<'a> {
    pub sweep: &'a SweepConfig,
    /// Samples of the whole sweep.
    pub samples: usize,
    pub shard: Shard,
    /// The controllers every sample has, in order; `None`: those of the first sample.
    pub controllers: Option<&'a [String]>,
    /// Every sample of the shard must be there (a finished shard; a checkpoint may lack some).
    pub complete: bool,
}

/// Checks rows read back against the sweep they claim to belong to, as strictly as a
/// scenario: each sample one of the shard's and below the sample count, each (sample,
/// controller) once, every sample with the same controllers, the drawn values exactly the
/// sweep's draw for that sample, metrics >= 0 (NaN or infinite only for a diverged
/// controller).
pub fn check_rows(rows: &[SampleRow], spec: &RowsSpec) -> Result<()> {
    let mut by: BTreeMap<usize, Vec<&SampleRow>> = BTreeMap::new();
    for r in rows {
        let s = r.sample;
        if s >= spec.samples || s % spec.shard.count != spec.shard.index {
            return Err(err(format!(
                "samples.csv: sample {s} is not one of shard {}/{} of a sweep of {} samples",
                spec.shard.index, spec.shard.count, spec.samples
            )));
        }
        let list = by.entry(s).or_default();
        if list.iter().any(|o| o.controller == r.controller) {
            return Err(err(format!(
                "samples.csv: sample {s} of controller {} appears twice (a duplicated row)",
                crate::util::fsguard::clip(&r.controller, 60)
            )));
        }
        list.push(r);
        check_row_values(r, spec.sweep)?;
    }
    let first: Vec<String> = match (spec.controllers, by.values().next()) {
        (Some(c), _) => c.to_vec(),
        (None, Some(l)) => l.iter().map(|r| r.controller.clone()).collect(),
        (None, None) => Vec::new(),
    };
    for (s, list) in &by {
        let names: Vec<&str> = list.iter().map(|r| r.controller.as_str()).collect();
        if names != first.iter().map(String::as_str).collect::<Vec<_>>() {
            return Err(err(format!(
                "samples.csv: sample {s} has controllers {} where the sweep has {}",
                crate::util::fsguard::clip(&names.join(", "), 120),
                crate::util::fsguard::clip(&first.join(", "), 120)
            )));
        }
    }
    let expected = spec.shard.samples(spec.samples).len();
    if spec.complete && by.len() != expected {
        return Err(err(format!(
            "samples.csv: {} samples where shard {}/{} of {} has {expected}",
            by.len(),
            spec.shard.index,
            spec.shard.count,
            spec.samples
        )));
    }
    Ok(())
}

fn check_row_values(r: &SampleRow, sweep: &SweepConfig) -> Result<()> {
    let drawn = sweep.draw(r.sample);
    if r.values.len() != drawn.len()
        || r.values
            .iter()
            .zip(&drawn)
            .any(|(a, b)| a.to_bits() != b.to_bits())
    {
        return Err(err(format!(
            "samples.csv: sample {} has values other than the sweep draws for it",
            r.sample
        )));
    }
    let metrics = r
        .ss_max_abs_deg
        .iter()
        .chain(&r.rmse_deg)
        .chain(std::iter::once(&r.effort));
    for v in metrics {
        let ok = if r.diverged {
            v.is_nan() || *v >= 0.0
        } else {
            v.is_finite() && *v >= 0.0
        };
        if !ok {
            return Err(err(format!(
                "samples.csv: sample {}, controller {}: metric {} is not a number >= 0{}",
                r.sample,
                crate::util::fsguard::clip(&r.controller, 60),
                crate::util::validate::show(*v),
                if r.diverged {
                    ""
                } else {
                    " (finite for a run that did not diverge)"
                }
            )));
        }
    }
    Ok(())
}

/// Parses a `samples.csv` written by [`to_csv`].
pub(crate) fn from_csv(text: &str, params: usize, joints: usize) -> Result<Vec<SampleRow>> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let want = 2 + params + 2 + 2 * joints + 1;
        if f.len() != want {
            return Err(err(format!(
                "samples.csv line {}: {} fields, expected {want}",
                n + 1,
                f.len()
            )));
        }
        let num = |s: &str| -> Result<f64> {
            s.parse::<f64>().map_err(|_| {
                err(format!(
                    "samples.csv line {}: '{}' is not a number",
                    n + 1,
                    crate::util::fsguard::clip(s, 40)
                ))
            })
        };
        let nums =
            |a: usize, b: usize| -> Result<Vec<f64>> { f[a..b].iter().map(|s| num(s)).collect() };
        let diverged = match f[2 + params] {
            "1" => true,
            "0" => false,
            other => {
                return Err(err(format!(
                    "samples.csv line {}: diverged = '{}': must be 0 or 1",
                    n + 1,
                    crate::util::fsguard::clip(other, 40)
                )))
            }
        };
        let at = f[3 + params];
        let diverged_at_s = match (diverged, at) {
            (false, "") => None,
            (true, t) => match num(t)? {
                t if t.is_finite() && t >= 0.0 => Some(t),
                t => {
                    return Err(err(format!(
                        "samples.csv line {}: {DIVERGED_AT} = {}: must be a time >= 0",
                        n + 1,
                        crate::util::validate::show(t)
                    )))
                }
            },
            (false, t) => {
                return Err(err(format!(
                    "samples.csv line {}: {DIVERGED_AT} = '{}' for a run that did not diverge \
                     (must be empty)",
                    n + 1,
                    crate::util::fsguard::clip(t, 40)
                )))
            }
        };
        out.push(SampleRow {
            sample: f[0]
                .parse()
                .map_err(|_| err(format!("samples.csv line {}: bad sample index", n + 1)))?,
            controller: f[1].to_string(),
            values: nums(2, 2 + params)?,
            diverged,
            diverged_at_s,
            ss_max_abs_deg: nums(4 + params, 4 + params + joints)?,
            rmse_deg: nums(4 + params + joints, 4 + params + 2 * joints)?,
            effort: num(f[want - 1])?,
        });
    }
    Ok(out)
}
