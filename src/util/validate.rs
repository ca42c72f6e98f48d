//! One set of checks for the numbers and vectors a user gives (scenario keys, command-line
//! states, files read back). Every message names the key, the entry (counted from 1, like
//! the joints) and the value, and says what is allowed.

use crate::util::core_error::{CoreError, Entry, Layer};
use crate::util::error::{Error, Result};

/// What sign a value must have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sign {
    /// Any finite number.
    Any,
    /// Finite and `>= 0`.
    NonNegative,
    /// Finite and `> 0`.
    Positive,
}

impl Sign {
    fn admits(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Sign::Any => true,
                Sign::NonNegative => v >= 0.0,
                Sign::Positive => v > 0.0,
            }
    }
}

/// Which error a failed check becomes: a configuration key or a state given at run time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Config,
    State,
}

impl From<Kind> for Layer {
    fn from(k: Kind) -> Self {
        match k {
            Kind::Config => Layer::Config,
            Kind::State => Layer::State,
        }
    }
}

/// The error a failed check becomes: the typed error itself, as `Error::Core` (callers that
/// put a key or a file name before a configuration message do so through
/// [`Error::map_config`]).
fn fail(e: CoreError) -> Error {
    Error::Core(e)
}

/// How far [rad or m] a start pose may lie outside a joint's range and still be accepted:
/// round-off only (a range written in degrees and converted, say), never a real excursion.
pub(crate) const START_RANGE_TOLERANCE: f64 = 1e-9;

/// A value as it appears in a message, an inventory or a report: plain between 1e-4 and
/// 1e6, in exponent form beyond (`1e308`, not 309 digits; `2.5e-7`, not a row of zeros).
/// The one helper every user-facing number goes through.
pub fn show(v: f64) -> String {
    let a = v.abs();
    if v.is_finite() && (a >= 1e6 || (a != 0.0 && a < 1e-4)) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

/// [`show`] with `digits` decimals in plain form (`0.500000`), for tables that line
/// numbers up; beyond 1e6 or below 1e-4 the same exponent form with `digits` decimals.
pub(crate) fn show_fixed(v: f64, digits: usize) -> String {
    let a = v.abs();
    if v.is_finite() && (a >= 1e6 || (a != 0.0 && a < 1e-4)) {
        format!("{v:.digits$e}")
    } else {
        format!("{v:.digits$}")
    }
}

/// A configuration error.
pub fn config(msg: impl Into<String>) -> Error {
    Error::Config(msg.into())
}

/// Checks one number: `key = v: must be ...`.
pub fn number(key: &str, v: f64, sign: Sign) -> Result<f64> {
    if sign.admits(v) {
        Ok(v)
    } else {
        Err(fail(CoreError::not_admitted(
            Layer::Config,
            key,
            None,
            v,
            sign,
        )))
    }
}

/// Checks `v` is finite and `>= min` (or `> min` when `strict`).
pub(crate) fn at_least(key: &str, v: f64, min: f64, strict: bool) -> Result<()> {
    let ok = v.is_finite() && if strict { v > min } else { v >= min };
    if ok {
        Ok(())
    } else {
        Err(fail(CoreError::BelowMinimum {
            layer: Layer::Config,
            key: key.to_string(),
            value: v,
            min,
            strict,
        }))
    }
}

/// Checks a per-joint vector: `n` entries (when `n` is given), each admitted by `sign`.
pub fn vector(key: &str, v: &[f64], n: Option<usize>, sign: Sign, kind: Kind) -> Result<()> {
    if let Some(n) = n {
        if v.is_empty() && n > 0 {
            return Err(fail(CoreError::Missing {
                layer: kind.into(),
                what: key.to_string(),
                expected: n,
            }));
        }
        if v.len() != n {
            return Err(fail(CoreError::DimensionMismatch {
                layer: kind.into(),
                what: key.to_string(),
                expected: n,
                got: v.len(),
            }));
        }
    }
    if let Some(i) = v.iter().position(|x| !sign.admits(*x)) {
        // Joints count from 1 in every message, as in the CSV headers and the metrics.
        let at = if n.is_some() {
            Entry::Joint(i + 1)
        } else {
            Entry::Item(i + 1)
        };
        return Err(fail(CoreError::not_admitted(
            kind.into(),
            key,
            Some(at),
            v[i],
            sign,
        )));
    }
    Ok(())
}

/// A per-joint configuration vector of `n` entries admitted by `sign`, copied.
pub fn joints(key: &str, v: &[f64], n: usize, sign: Sign) -> Result<Vec<f64>> {
    vector(key, v, Some(n), sign, Kind::Config)?;
    Ok(v.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_key_entry_and_value() {
        let e = vector("kp", &[1.0, -2.0], Some(2), Sign::Positive, Kind::Config).unwrap_err();
        assert!(e.to_string().contains("kp, joint 2 = -2"), "{e}");
        let e = vector("q", &[1.0], Some(2), Sign::Any, Kind::State).unwrap_err();
        assert!(
            e.to_string().contains("has 1 entries but the arm has 2"),
            "{e}"
        );
        assert!(vector("q", &[f64::NAN], None, Sign::Any, Kind::State).is_err());
        assert!(number("x", 0.0, Sign::NonNegative).is_ok());
        assert!(number("x", 0.0, Sign::Positive).is_err());
        let e = number("x", -1e308, Sign::Positive).unwrap_err().to_string();
        assert!(e.len() < 80, "{e}");
    }

    #[test]
    fn numbers_beyond_a_million_or_below_1e_4_are_in_exponent_form() {
        assert_eq!(show(0.5), "0.5");
        assert_eq!(show(-3.0), "-3");
        assert_eq!(show(999999.0), "999999");
        assert_eq!(show(1e6), "1e6");
        assert_eq!(show(1e308), "1e308");
        assert_eq!(show(-2.5e-7), "-2.5e-7");
        assert_eq!(show(0.0), "0");
        assert_eq!(show(f64::INFINITY), "inf");
        assert_eq!(show_fixed(0.5, 6), "0.500000");
        assert_eq!(show_fixed(1e308, 3), "1.000e308");
    }
}
