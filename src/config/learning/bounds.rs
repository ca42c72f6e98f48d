//! `[learning] min`, `max` (and `[learning.es] min`, `max`): bounds as numbers or factors
//! of the start gains, and the box of the gains they make, checked.

use serde::{Deserialize, Serialize};

use super::LearningConfig;
use crate::config::locate;
use crate::util::error::Result;
use crate::util::validate;

/// One bound of `[learning] min` or `max`: an absolute gain or a factor of the start gain.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum GainBound {
    Value(f64),
    /// `"xF"`: F times the start gain (F a finite number > 0).
    Factor(String),
}

/// `[learning] min` or `max` (or `[learning.es] min`, `max`): one factor for every gain, or
/// one bound per gain.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum GainBounds {
    All(String),
    Each(Vec<GainBound>),
}

/// The forms a gain bound takes, for messages.
const BOUND_FORMS: &str = "a list of numbers (one per gain), a factor \"xF\" of the start gains \
                           (\"x0.1\"), or a list mixing numbers and factors";

impl GainBound {
    fn from_value(v: toml::Value) -> std::result::Result<Self, toml::Value> {
        match v {
            toml::Value::Integer(i) => Ok(GainBound::Value(i as f64)),
            toml::Value::Float(f) => Ok(GainBound::Value(f)),
            toml::Value::String(s) => Ok(GainBound::Factor(s)),
            other => Err(other),
        }
    }
}

impl<'de> Deserialize<'de> for GainBound {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        locate::one_of(d, "a number or a factor \"xF\" of the start gain", |v| {
            GainBound::from_value(v)
        })
    }
}

impl<'de> Deserialize<'de> for GainBounds {
    /// A string (one factor for all) or a list of numbers and factors; anything else is
    /// refused naming the forms, not serde's "did not match any variant".
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error as _;
        let v = toml::Value::deserialize(d)?;
        let got = locate::quoted(&v);
        let fail = |what: String| D::Error::custom(format!("got {what}; give {BOUND_FORMS}"));
        match v {
            toml::Value::String(s) => Ok(GainBounds::All(s)),
            toml::Value::Array(a) => a
                .into_iter()
                .enumerate()
                .map(|(i, x)| {
                    GainBound::from_value(x)
                        .map_err(|x| fail(format!("{} in entry {}", locate::quoted(&x), i + 1)))
                })
                .collect::<std::result::Result<Vec<_>, _>>()
                .map(GainBounds::Each),
            _ => Err(fail(got)),
        }
    }
}

impl From<Vec<f64>> for GainBounds {
    fn from(v: Vec<f64>) -> Self {
        GainBounds::Each(v.into_iter().map(GainBound::Value).collect())
    }
}

/// The name of flat gain `i` (kp1, kd1, kp2, ...), as in the learning history.
fn gain_name(i: usize) -> String {
    format!(
        "{}{}",
        if i.is_multiple_of(2) { "kp" } else { "kd" },
        i / 2 + 1
    )
}

/// The factor of `"xF"`: `x` immediately followed by a finite number > 0, nothing around
/// it (no spaces), so that a typo is refused instead of read as something else.
fn factor(key: &str, s: &str) -> Result<f64> {
    let f = s
        .strip_prefix('x')
        .filter(|f| f.starts_with(|c: char| c.is_ascii_digit() || c == '.'))
        .and_then(|f| f.parse::<f64>().ok());
    match f {
        Some(f) if f.is_finite() && f > 0.0 => Ok(f),
        _ => Err(validate::config(format!(
            "{key} = \"{}\": a bound is a number or a factor of the start gain such as \"x0.1\" (x immediately followed by a finite number > 0, no spaces)",
            crate::util::fsguard::clip(s, 40)
        ))),
    }
}

/// `F` times the start gain `k` of gain `i`, refused when it is not finite (an overflow).
fn scaled(key: &str, i: usize, s: &str, k: f64) -> Result<f64> {
    let f = factor(key, s)?;
    let b = k * f;
    if b.is_finite() {
        return Ok(b);
    }
    Err(validate::config(format!(
        "{key}, gain {} = \"{}\": the factor times the start gain {} is not finite; give a smaller factor",
        gain_name(i),
        crate::util::fsguard::clip(s, 40),
        validate::show(k)
    )))
}

impl GainBounds {
    /// The absolute bounds for the start gains `nominal` (flat kp1, kd1, ...); `key` names
    /// the list in messages. A list must hold one entry per gain.
    pub fn values(&self, key: &str, nominal: &[f64]) -> Result<Vec<f64>> {
        match self {
            GainBounds::All(s) => nominal
                .iter()
                .enumerate()
                .map(|(i, k)| scaled(key, i, s, *k))
                .collect(),
            GainBounds::Each(v) => {
                if v.len() != nominal.len() {
                    return Err(validate::config(format!(
                        "{key} has {} entries but there are {} gains (kp and kd of {} joints)",
                        v.len(),
                        nominal.len(),
                        nominal.len() / 2
                    )));
                }
                v.iter()
                    .zip(nominal)
                    .enumerate()
                    .map(|(i, (b, k))| match b {
                        GainBound::Value(x) => Ok(*x),
                        GainBound::Factor(s) => scaled(&format!("{key}[{i}]"), i, s, *k),
                    })
                    .collect()
            }
        }
    }

    /// Whether any bound is a factor of the start gain.
    pub fn is_relative(&self) -> bool {
        match self {
            GainBounds::All(_) => true,
            GainBounds::Each(v) => v.iter().any(|b| matches!(b, GainBound::Factor(_))),
        }
    }
}

impl LearningConfig {
    /// `[learning] min` and `max` (and `[learning.es] min`, `max`) with every factor of the
    /// start gains `nominal` replaced by its absolute value, for the resolved scenario;
    /// unchanged when the bounds are wrong (the box's checks report them).
    pub(crate) fn absolute_bounds(&mut self, nominal: &[f64]) {
        for (key, b) in [
            ("learning.min", &mut self.min),
            ("learning.max", &mut self.max),
        ] {
            if let Some(v) = b.as_ref().filter(|v| v.is_relative()) {
                if let Ok(x) = v.values(key, nominal) {
                    *b = Some(x.into());
                }
            }
        }
        let es = &mut self.es;
        for (key, given, abs) in [
            ("learning.es.min", &mut es.given_min, &mut es.min),
            ("learning.es.max", &mut es.given_max, &mut es.max),
        ] {
            if !abs.is_empty() {
                *given = None;
            } else if let Some(x) = given.as_ref().and_then(|v| v.values(key, nominal).ok()) {
                *abs = x;
                *given = None;
            }
        }
    }

    /// `[learning.es] min`, `max` in absolute numbers: as set by the program or a
    /// resolution, else as the file gives them (numbers or factors); `None` when neither is.
    fn es_box(&self, nominal: &[f64]) -> Result<Option<(Vec<f64>, Vec<f64>)>> {
        // Numbers the program set (or a resolution wrote) take the place of the file's.
        let side = |key: &str, given: &Option<GainBounds>, abs: &Vec<f64>| match given {
            _ if !abs.is_empty() => Ok(Some(abs.clone())),
            Some(g) => g.values(key, nominal).map(Some),
            None => Ok(None),
        };
        let es = &self.es;
        match (
            side("learning.es.min", &es.given_min, &es.min)?,
            side("learning.es.max", &es.given_max, &es.max)?,
        ) {
            (Some(lo), Some(hi)) => Ok(Some((lo, hi))),
            (None, None) => Ok(None),
            _ => Err(validate::config(
                "learning.es.min and learning.es.max: give both or neither",
            )),
        }
    }

    /// The box `[min, max]` of the gains, checked: one entry per gain, finite, `0 < min <
    /// max`, the start gains inside. Given as `[learning] min, max` or `[learning.es] min,
    /// max`; neither: a tenth to ten times the start gains.
    pub fn gain_box(&self, nominal: &[f64], names: &[String]) -> Result<(Vec<f64>, Vec<f64>)> {
        let es_box = self.es_box(nominal)?;
        let (key, lo, hi) =
            match (&self.min, &self.max, es_box) {
                (None, None, Some((lo, hi))) => ("learning.es", lo, hi),
                (None, None, None) => (
                    "learning",
                    nominal.iter().map(|k| k / 10.0).collect(),
                    nominal.iter().map(|k| k * 10.0).collect(),
                ),
                (Some(a), Some(b), None) => (
                    "learning",
                    a.values("learning.min", nominal)?,
                    b.values("learning.max", nominal)?,
                ),
                (Some(_), Some(_), Some(_)) => return Err(validate::config(
                    "learning.min, max and learning.es.min, max: the box is given twice; keep one",
                )),
                (Some(a), None, _) | (None, Some(a), _) => {
                    // A malformed bound is named first: it is the error to fix.
                    let key = if self.min.is_some() {
                        "learning.min"
                    } else {
                        "learning.max"
                    };
                    a.values(key, nominal)?;
                    return Err(validate::config(
                        "learning.min and learning.max: give both or neither",
                    ));
                }
            };
        check_box(key, (&lo, &hi), nominal, names)?;
        Ok((lo, hi))
    }
}

/// Checks a box of absolute bounds: one entry per gain, each finite and > 0, min below max
/// and the start gain inside; numbers print as [`validate::show`] does.
fn check_box(
    key: &str,
    (lo, hi): (&[f64], &[f64]),
    nominal: &[f64],
    names: &[String],
) -> Result<()> {
    let n = nominal.len();
    let name = |i: usize| names.get(i).cloned().unwrap_or_else(|| gain_name(i));
    for (k, v) in [("min", lo), ("max", hi)] {
        if v.len() != n {
            return Err(validate::config(format!(
                "{key}.{k} has {} entries but there are {n} gains (kp and kd of {} joints)",
                v.len(),
                n / 2
            )));
        }
        if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x > 0.0)) {
            return Err(validate::config(format!(
                "{key}.{k}, gain {} = {}: must be a finite number > 0",
                name(i),
                validate::show(v[i])
            )));
        }
    }
    let show = validate::show;
    for i in 0..n {
        if lo[i] >= hi[i] {
            return Err(validate::config(format!(
                "{key}: the box of {} is empty or a point (min = {} >= max = {}): min must be below max",
                name(i), show(lo[i]), show(hi[i])
            )));
        }
        if !(lo[i] <= nominal[i] && nominal[i] <= hi[i]) {
            return Err(validate::config(format!(
                "{key}: the start gain {} = {} lies outside [min, max] = [{}, {}]",
                name(i),
                show(nominal[i]),
                show(lo[i]),
                show(hi[i])
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod bound_tests {
    use super::*;

    fn learning(min: &str, max: &str) -> LearningConfig {
        let text = format!(
            "controller = \"PDR\"\niterations = 1\nc1 = [1.0]\nc2 = [1.0]\nmin = {min}\nmax = {max}\n"
        );
        toml::from_str(&text).unwrap()
    }

    #[test]
    fn bounds_may_be_factors_of_the_start_gains() {
        let names: Vec<String> = ["kp1", "kd1"].map(String::from).to_vec();
        let nominal = [10.0, 4.0];
        let l = learning("\"x0.1\"", "[\"x10\", 100.0]");
        let (lo, hi) = l.gain_box(&nominal, &names).unwrap();
        assert_eq!(lo, [1.0, 0.4]);
        assert_eq!(hi, [100.0, 100.0]);
        // The resolved scenario records the numbers.
        let mut r = l.clone();
        r.absolute_bounds(&nominal);
        assert_eq!(r.min, Some(vec![1.0, 0.4].into()));
        assert_eq!(r.max, Some(vec![100.0, 100.0].into()));
        assert_eq!(r.gain_box(&nominal, &names).unwrap(), (lo, hi));
        for (min, needle) in [
            (
                "\"0.1\"",
                "learning.min = \"0.1\": a bound is a number or a factor",
            ),
            ("[\"x0.1\", \"x-2\"]", "learning.min[1] = \"x-2\""),
            ("[\"x0\", 1.0]", "learning.min[0] = \"x0\""),
            ("\"x2\"", "the start gain kp1 = 10 lies outside"),
        ] {
            let e = learning(min, "\"x10\"")
                .gain_box(&nominal, &names)
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{e}");
        }
    }

    fn es_learning(min: &str, max: &str) -> LearningConfig {
        let text = format!(
            "controller = \"PDR\"\niterations = 1\nc1 = [1.0]\nc2 = [1.0]\n[es]\nmin = {min}\nmax = {max}\n"
        );
        toml::from_str(&text).unwrap()
    }

    #[test]
    fn a_factor_is_x_then_a_finite_positive_number_and_nothing_else() {
        for ok in ["x0.1", "x10", "x.5", "x1e-3", "x2E2"] {
            assert!(factor("k", ok).is_ok(), "{ok}");
        }
        for bad in [
            "x 0.1", " x0.1", "x0.1 ", "X0.1", "x", "x-1", "x+1", "x0", "xinf", "xnan", "x1e999",
            "0.1x", "x0.1x",
        ] {
            let e = factor("k", bad).unwrap_err().to_string();
            assert!(e.contains("no spaces"), "{bad}: {e}");
        }
    }

    #[test]
    fn bound_messages_count_gains_and_name_an_overflowing_one() {
        let names: Vec<String> = ["kp1", "kd1", "kp2", "kd2"].map(String::from).to_vec();
        let nominal = [10.0, 5.0, 10.0, 5.0];
        let e = learning("[\"x0.1\", \"x0.1\"]", "\"x10\"")
            .gain_box(&nominal, &names)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("learning.min has 2 entries but there are 4 gains (kp and kd of 2 joints)"),
            "{e}"
        );
        let e = learning("\"x0.1\"", "\"x1e308\"")
            .gain_box(&nominal, &names)
            .unwrap_err()
            .to_string();
        assert!(e.contains("learning.max, gain kp1 = \"x1e308\": the factor times the start gain 10 is not finite"), "{e}");
        let e = learning("\"x20\"", "\"x1e6\"")
            .gain_box(&nominal, &names)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("kp1 = 10 lies outside [min, max] = [200, 1e7]"),
            "{e}"
        );
    }

    #[test]
    fn a_bound_of_a_wrong_type_lists_the_forms() {
        let text = "controller = \"PDR\"\niterations = 1\nc1 = [1.0]\nc2 = [1.0]\nmin = true\nmax = \"x10\"\n";
        let e = toml::from_str::<LearningConfig>(text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("got true; give a list of numbers"), "{e}");
        assert!(!e.contains("did not match"), "{e}");
    }

    #[test]
    fn es_bounds_take_factors_and_resolve_to_numbers() {
        let names: Vec<String> = ["kp1", "kd1"].map(String::from).to_vec();
        let nominal = [10.0, 4.0];
        let l = es_learning("\"x0.1\"", "[\"x10\", 100.0]");
        let (lo, hi) = l.gain_box(&nominal, &names).unwrap();
        assert_eq!(lo, [1.0, 0.4]);
        assert_eq!(hi, [100.0, 100.0]);
        let mut r = l.clone();
        r.absolute_bounds(&nominal);
        assert_eq!(
            (r.es.min.clone(), r.es.max.clone()),
            (lo.clone(), hi.clone())
        );
        assert!(r.es.given_min.is_none() && r.es.given_max.is_none());
        // Written back as numbers under [es], and read again to the same box.
        let text = toml::to_string(&r).unwrap();
        let back: LearningConfig = toml::from_str(&text).unwrap();
        assert_eq!(back.gain_box(&nominal, &names).unwrap(), (lo, hi));
        let e = es_learning("\"x0.1\"", "[\"x10\"]")
            .gain_box(&nominal, &names)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("learning.es.max has 1 entries but there are 2 gains"),
            "{e}"
        );
    }
}
