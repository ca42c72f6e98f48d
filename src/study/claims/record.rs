//! What a claim carries: its readings, its held-out fractions (with their Wilson interval)
//! and its verdicts under the variants.

use std::collections::BTreeMap;

use serde::Serialize;

/// The fraction of held-out plants on which a claim holds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeldOut {
    pub fraction: f64,
    /// 95 % Wilson score interval of the fraction.
    pub ci95: [f64; 2],
    /// Plants on which the claim holds.
    pub holds: usize,
    /// Plants evaluated.
    pub n: usize,
}

impl HeldOut {
    /// `k` of `n` plants; `None` for no plants.
    pub(crate) fn from_counts(k: usize, n: usize) -> Option<HeldOut> {
        (n > 0).then(|| HeldOut {
            fraction: k as f64 / n as f64,
            ci95: wilson(k, n),
            holds: k,
            n,
        })
    }
}

/// One variant's verdict on a claim.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantVerdict {
    pub variant: String,
    pub holds: bool,
}

/// The 95 % Wilson score interval of `k` successes in `n > 0` trials (z = 1.96).
pub fn wilson(k: usize, n: usize) -> [f64; 2] {
    const Z: f64 = 1.959963984540054;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z * Z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = Z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// `x` with three significant digits (no exponent for the magnitudes of this report).
pub fn sig3(x: f64) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "n/a".into()
        } else {
            "inf".into()
        };
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    let decimals = 2 - mag;
    if decimals >= 0 {
        format!("{x:.*}", decimals as usize)
    } else {
        let unit = 10f64.powi(-decimals);
        format!("{:.0}", (x / unit).round() * unit)
    }
}

/// One reading of a claim: the paper's sentence read one way, judged on the nominal plant and
/// on both held-out sets.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reading {
    pub reading: String,
    /// The verdict on the nominal plant under this reading.
    pub holds: bool,
    /// On the in-distribution held-out plants; `None` when not evaluated there.
    pub held_out: Option<HeldOut>,
    /// On the out-of-distribution held-out plants; `None` when not evaluated there.
    pub held_out_ood: Option<HeldOut>,
    /// The test the held-out plants use, where it differs from the nominal plant's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub held_out_test: Option<String>,
}

/// One claim and what was measured.
#[derive(Debug, Clone, Serialize)]
pub struct Claim {
    pub id: u8,
    /// The paper's statement, paraphrased, with where the paper makes it.
    pub paper: String,
    /// How this project decides whether it holds.
    pub criterion: String,
    /// What was measured, as a short sentence with the comparison the criterion makes.
    pub summary: String,
    pub measured: serde_json::Value,
    /// The verdict on the nominal plant (in sample: the plant the gains were learned on).
    pub holds: bool,
    /// The verdict on the in-distribution held-out plants (out of sample); `None` when not
    /// evaluated.
    pub held_out: Option<HeldOut>,
    /// The verdict on the out-of-distribution held-out plants; `None` when not evaluated.
    pub held_out_ood: Option<HeldOut>,
    /// The claim under each reading of its sentence, side by side (the first is the one
    /// `holds` states, except for claim 1, whose `holds` needs both).
    pub readings: Vec<Reading>,
    /// The verdict under each variant of the open choices; empty when not evaluated.
    pub sensitivity: Vec<VariantVerdict>,
    /// Where a run the claim judges diverged: per comparison (`step`, `sine`), per
    /// controller, the divergence time [s]. Such a claim does not hold under any reading.
    /// Left out of the JSON when no judged run diverged.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub diverged_at_s: BTreeMap<String, BTreeMap<String, f64>>,
}
