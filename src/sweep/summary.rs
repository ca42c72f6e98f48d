//! The summary of a sweep: statistics of each metric per controller.

use std::collections::BTreeMap;

use serde::Serialize;

use super::csv::DIVERGED_AT;
use super::SampleRow;

/// Summary statistics of one metric.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub(crate) struct Stats {
    pub mean: f64,
    pub median: f64,
    pub p95: f64,
    pub max: f64,
}

pub(super) fn stats(v: &mut [f64]) -> Option<Stats> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        // Linear interpolation between order statistics (numpy's default).
        let x = p * (v.len() - 1) as f64;
        let (i, f) = (x.floor() as usize, x.fract());
        if i + 1 < v.len() {
            v[i] + f * (v[i + 1] - v[i])
        } else {
            v[i]
        }
    };
    Some(Stats {
        mean: v.iter().sum::<f64>() / v.len() as f64,
        median: q(0.5),
        p95: q(0.95),
        max: v[v.len() - 1],
    })
}

/// Per controller: statistics of each metric over the samples that did not diverge, and the
/// fraction that diverged. Deterministic: rows are taken in (sample, controller) order.
pub fn summary(rows: &[SampleRow]) -> serde_json::Value {
    let mut by: BTreeMap<&str, Vec<&SampleRow>> = BTreeMap::new();
    for r in rows {
        by.entry(r.controller.as_str()).or_default().push(r);
    }
    let mut out = serde_json::Map::new();
    for (name, mut rs) in by {
        rs.sort_by_key(|r| r.sample);
        let ok: Vec<&&SampleRow> = rs.iter().filter(|r| !r.diverged).collect();
        let joints = rs.first().map(|r| r.ss_max_abs_deg.len()).unwrap_or(0);
        let mut m = serde_json::Map::new();
        for j in 0..joints {
            let mut v: Vec<f64> = ok.iter().map(|r| r.ss_max_abs_deg[j]).collect();
            m.insert(
                format!("ss_max_abs_deg_{}", j + 1),
                serde_json::json!(stats(&mut v)),
            );
            let mut v: Vec<f64> = ok.iter().map(|r| r.rmse_deg[j]).collect();
            m.insert(
                format!("rmse_deg_{}", j + 1),
                serde_json::json!(stats(&mut v)),
            );
        }
        let mut v: Vec<f64> = ok.iter().map(|r| r.effort).collect();
        m.insert("effort".into(), serde_json::json!(stats(&mut v)));
        // The divergence times of the samples that diverged (null when none did).
        let mut v: Vec<f64> = rs.iter().filter_map(|r| r.diverged_at_s).collect();
        m.insert(DIVERGED_AT.into(), serde_json::json!(stats(&mut v)));
        m.insert("samples".into(), serde_json::json!(rs.len()));
        m.insert(
            "fraction_diverged".into(),
            serde_json::json!(
                rs.iter().filter(|r| r.diverged).count() as f64 / rs.len().max(1) as f64
            ),
        );
        out.insert(name.to_string(), serde_json::Value::Object(m));
    }
    serde_json::json!({ "controllers": out })
}
