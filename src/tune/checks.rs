//! The checks both extremum-seeking schemes share, and the sinusoidal scheme's dither set.

use crate::util::error::{Error, Result};

use super::dither;
use super::{auto_frequencies, check_dither_set, fold, washout_corner};
use super::{DitherFrequencies, EsConfig};

pub(super) fn check_vec(key: &str, v: &[f64], n: usize, positive: bool) -> Result<()> {
    if v.len() != n {
        return Err(Error::Config(format!(
            "{key} has {} entries but {n} gains are tuned",
            v.len()
        )));
    }
    if let Some(i) = v
        .iter()
        .position(|x| !x.is_finite() || (positive && *x <= 0.0))
    {
        let need = if positive { " > 0" } else { "" };
        return Err(Error::Config(format!(
            "{key}[{i}] = {}: must be a finite number{need}",
            crate::util::validate::show(v[i])
        )));
    }
    Ok(())
}

pub(super) const K: &str = "learning.es";

/// Settings both schemes share: bounds, the penalty, the separation.
pub(super) fn check_common(cfg: &EsConfig, nominal: &[f64], names: &[String]) -> Result<()> {
    let n = nominal.len();
    check_vec(&format!("{K}.min"), &cfg.min, n, true)?;
    check_vec(&format!("{K}.max"), &cfg.max, n, true)?;
    for i in 0..n {
        if !(cfg.min[i] <= nominal[i] && nominal[i] <= cfg.max[i]) {
            return Err(Error::Config(format!(
                "{K}: the nominal gain {} = {} lies outside [min, max] = [{}, {}]",
                names[i],
                crate::util::validate::show(nominal[i]),
                crate::util::validate::show(cfg.min[i]),
                crate::util::validate::show(cfg.max[i])
            )));
        }
    }
    if !(cfg.divergence_penalty.is_finite() && cfg.divergence_penalty >= 1.0) {
        return Err(Error::Config(format!(
            "{K}.divergence_penalty = {}: must be a finite number >= 1",
            cfg.divergence_penalty
        )));
    }
    let sep = cfg.min_separation;
    if !(sep.is_finite() && sep > 0.0 && sep <= std::f64::consts::FRAC_PI_4) {
        return Err(Error::Config(format!(
            "{K}.min_separation = {}: must be in (0, pi/4]",
            crate::util::validate::show(sep)
        )));
    }
    Ok(())
}

/// The per-iteration frequencies of a sinusoidal scheme: the list (converted from rad/s with
/// `seconds_per_iteration`) or the automatic set, refused when it cannot keep
/// `min_separation`.
pub(super) fn dither_set(cfg: &EsConfig, n: usize, names: &[String]) -> Result<(Vec<f64>, bool)> {
    let list = match &cfg.frequencies {
        Some(DitherFrequencies::List(v)) => v,
        None | Some(DitherFrequencies::Auto(_)) => {
            if cfg.seconds_per_iteration.is_some() {
                return Err(Error::Config(format!(
                    "{K}.seconds_per_iteration converts listed frequencies from rad/s; \
                     automatic frequencies are per iteration already"
                )));
            }
            let need = auto_threshold(cfg);
            // Refused at once when no set can keep the separation, without searching.
            let foreseen = dither::separation_bound(n) < need;
            let (w, s) = if foreseen {
                (Vec::new(), dither::separation_bound(n))
            } else {
                auto_frequencies(n)
            };
            if s < need {
                let spsa = "scheme = \"spsa\" (simultaneous perturbation: two runs per \
                            gradient estimate, whatever the number of gains)";
                let why = match cfg.washout {
                    Some(h) if washout_corner(h) > cfg.min_separation => format!(
                        "below the -3 dB corner of washout = {h} ({:.4} rad/iteration): the \
                         washout would attenuate the lowest dither. Reduce washout, or \
                         use {spsa}",
                        washout_corner(h)
                    ),
                    _ => format!(
                        "below min_separation = {}: the cross-talk of that many dithers would \
                         beat with a period of about {:.0} iterations. Use {spsa}",
                        cfg.min_separation,
                        std::f64::consts::TAU / s.max(1e-9)
                    ),
                };
                let found = if foreseen {
                    "no non-resonant dither set can keep its frequencies and 0 and pi more \
                     than pi / (n + 1) ="
                } else {
                    "the best non-resonant dither set found keeps its frequencies, their \
                     doubles, sums and differences and 0 and pi only"
                };
                return Err(Error::Config(format!(
                    "{K}.frequencies = \"auto\": for {n} gains {found} {s:.4} rad/iteration \
                     apart, {why}"
                )));
            }
            return Ok((w, true));
        }
    };
    check_vec(&format!("{K}.frequencies"), list, n, true)?;
    let w: Vec<f64> = match cfg.seconds_per_iteration {
        Some(dt) => {
            if !(dt.is_finite() && dt > 0.0) {
                return Err(Error::Config(format!(
                    "{K}.seconds_per_iteration = {dt}: must be > 0"
                )));
            }
            list.iter().map(|w| fold(w * dt)).collect()
        }
        None => list.clone(),
    };
    check_dither_set(&w, names, cfg.min_separation)?;
    Ok((w, false))
}

/// The separation an automatic dither set must reach: `min_separation`, and with a washout
/// its -3 dB corner ([`washout_corner`]). The automatic set's lowest frequency lies one
/// separation above 0, and the washout scales that channel's average gradient by
/// `Re HP(e^jw)`, about `w^2 / (w^2 + corner^2)` for a small h: one half at the corner
/// (0.42 for h = 0.3), a fifth at half of it.
/// (The paper scenario's listed set has its lowest frequency at 1.5 times the corner of its
/// washout 0.3, where the factor is 0.65.)
pub(crate) fn auto_threshold(cfg: &EsConfig) -> f64 {
    let w = cfg.washout.map_or(0.0, washout_corner);
    cfg.min_separation.max(w)
}
