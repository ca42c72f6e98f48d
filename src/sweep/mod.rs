//! Monte-Carlo robustness sweeps: every controller of a scenario on many sampled plants.
//!
//! `[sweep]` in a scenario declares perturbation ranges; sample i draws its values from a
//! random stream seeded by (sweep seed, i) alone, and its plant's own random streams
//! (noise disturbances, sensor noise) from a seed derived the same way. Samples are
//! independent, so results are identical for any thread count and any sharding: shard I of K
//! runs the samples with `index % K == I`, and `merge` puts shards back together.

mod csv;
mod sample;
mod summary;

use serde::{Deserialize, Serialize};

pub use crate::config::sweep::{Distribution, Shard, SweepConfig, SweepParameter};
pub use csv::{check_rows, from_csv_checked, to_csv, RowsSpec};

#[cfg(test)]
use csv::from_csv;
pub use sample::sample_config;
pub(crate) use sample::{apply_sample, run_samples, sweep_uncertainty};
pub use summary::summary;

/// Most samples one `sweep` run (one shard) does; larger sweeps are split into shards.
pub const MAX_SAMPLES_PER_RUN: usize = 10_000_000;

/// One sample's metrics for one controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleRow {
    pub sample: usize,
    pub controller: String,
    /// Drawn parameter values, in declaration order.
    pub values: Vec<f64>,
    pub diverged: bool,
    /// When it diverged, the divergence time [s]; `None` exactly when it did not.
    pub diverged_at_s: Option<f64>,
    /// Per joint: steady-state max |e| [deg], RMSE [deg]; then total effort.
    pub ss_max_abs_deg: Vec<f64>,
    pub rmse_deg: Vec<f64>,
    pub effort: f64,
}

#[cfg(test)]
mod tests {
    use super::summary::stats;
    use super::*;

    #[test]
    fn stats_match_numpy_conventions() {
        let mut v = vec![4.0, 1.0, 3.0, 2.0, 5.0];
        let s = stats(&mut v).unwrap();
        assert_eq!((s.mean, s.median, s.max), (3.0, 3.0, 5.0));
        assert!((s.p95 - 4.8).abs() < 1e-12);
    }

    #[test]
    fn shards_partition_the_samples() {
        let s: Vec<Vec<usize>> = (0..3)
            .map(|i| Shard { index: i, count: 3 }.samples(8))
            .collect();
        let mut all: Vec<usize> = s.concat();
        all.sort();
        assert_eq!(all, (0..8).collect::<Vec<_>>());
        assert!(Shard::parse("3/3").is_err() && Shard::parse("x").is_err());
        assert_eq!(Shard::parse("1/4").unwrap(), Shard { index: 1, count: 4 });
    }

    #[test]
    fn csv_round_trips_exactly() {
        let sw = SweepConfig {
            seed: 1,
            parameters: vec![SweepParameter {
                target: "payload.mass".into(),
                distribution: Distribution::Uniform,
                low: Some(0.0),
                high: Some(1.0),
                mean: None,
                std: None,
                min: None,
                max: None,
            }],
        };
        let rows = vec![SampleRow {
            sample: 3,
            controller: "PD".into(),
            values: vec![0.1 + 0.2],
            diverged: false,
            diverged_at_s: None,
            ss_max_abs_deg: vec![1.0 / 3.0, 2.0f64.sqrt()],
            rmse_deg: vec![1e-300, 7.0],
            effort: std::f64::consts::PI,
        }];
        assert_eq!(from_csv(&to_csv(&sw, 2, &rows), 1, 2).unwrap(), rows);
        // A diverged sample's partial metrics may be NaN or infinite; they survive too.
        let odd = vec![SampleRow {
            ss_max_abs_deg: vec![f64::NAN, f64::INFINITY],
            diverged: true,
            diverged_at_s: Some(0.1 + 0.7),
            ..rows[0].clone()
        }];
        let text = to_csv(&sw, 2, &odd);
        assert!(text.starts_with("sample,controller,payload.mass,diverged,diverged_at_s,"));
        let back = from_csv(&text, 1, 2).unwrap();
        assert!(back[0].ss_max_abs_deg[0].is_nan() && back[0].ss_max_abs_deg[1] == f64::INFINITY);
        assert_eq!(back[0].diverged_at_s, Some(0.1 + 0.7));
        let s = summary(&back);
        assert_eq!(s["controllers"]["PD"]["diverged_at_s"]["max"], 0.1 + 0.7);
        assert!(summary(&rows)["controllers"]["PD"]["diverged_at_s"].is_null());
        // The time and the flag must agree.
        let no_time = text.replace(&format!(",1,{},", 0.1 + 0.7), ",1,,");
        assert_ne!(no_time, text);
        assert!(from_csv(&no_time, 1, 2).is_err());
        let stray = to_csv(&sw, 2, &rows).replace(",0,,", ",0,0.5,");
        let e = from_csv(&stray, 1, 2).unwrap_err().to_string();
        assert!(e.contains("did not diverge"), "{e}");
        // A file from before the column existed is refused with the reason.
        let old = to_csv(&sw, 2, &rows).replacen(",diverged_at_s", "", 1);
        let e = from_csv_checked(&old, &sw, 2).unwrap_err().to_string();
        assert!(e.contains("no `diverged_at_s` column"), "{e}");
    }
}
