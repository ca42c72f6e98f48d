//! Typed errors of the core: what a check of a number, a vector or a body found, as data a
//! caller can match on, with the same one-line message the tool has always printed. The
//! application's [`Error`](crate::util::error::Error) wraps them as `Error::Core`.

use std::fmt;

use crate::util::validate::{show, Sign};

/// What a failed check is reported as: the word before its message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layer {
    /// `invalid configuration: ...`, a key of a scenario or a settings file.
    Config,
    /// `invalid state: ...`, a state given at run time.
    State,
    /// `invalid model: ...`, a robot model.
    Model,
}

impl fmt::Display for Layer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Layer::Config => "invalid configuration",
            Layer::State => "invalid state",
            Layer::Model => "invalid model",
        })
    }
}

/// Which entry of a vector a message names, counted from 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entry {
    /// A per-joint vector's entry (`kp, joint 2`).
    Joint(usize),
    /// Another list's entry (`weights, entry 3`).
    Item(usize),
}

impl fmt::Display for Entry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Entry::Joint(i) => write!(f, "joint {i}"),
            Entry::Item(i) => write!(f, "entry {i}"),
        }
    }
}

/// `key` or `key, joint 2` in a message.
struct At<'a>(&'a str, Option<Entry>);

impl fmt::Display for At<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.1 {
            Some(e) => write!(f, "{}, {e}", self.0),
            None => f.write_str(self.0),
        }
    }
}

/// What is wrong with a rotational inertia (MuJoCo refuses all three).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InertiaProblem {
    /// An entry is NaN or infinite.
    NonFinite,
    /// The smallest principal moment [kg m^2] is negative.
    NegativeMoment(f64),
    /// The principal moments [kg m^2], ascending, break A + B >= C.
    Triangle([f64; 3]),
}

impl fmt::Display for InertiaProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InertiaProblem::NonFinite => f.write_str("inertia has a non-finite entry"),
            InertiaProblem::NegativeMoment(m) => {
                write!(f, "inertia has a negative principal moment {m:.6e} kg m^2")
            }
            InertiaProblem::Triangle([a, b, c]) => write!(
                f,
                "principal moments {a:.6e}, {b:.6e}, {c:.6e} kg m^2 break the triangle \
                 inequality (A + B >= C)"
            ),
        }
    }
}

/// A failed check of the core, with the layer it is reported as. Its message is the one of
/// the `Error::Config` / `Error::State` / `Error::Model` string the check used to build.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoreError {
    /// A per-joint vector left empty: `key is missing: give one number per joint (n)`.
    #[error("{layer}: {what} is missing: give one number per joint ({expected})")]
    Missing {
        layer: Layer,
        what: String,
        expected: usize,
    },

    /// A per-joint vector of the wrong length.
    #[error("{layer}: {what} has {got} entries but the arm has {expected} joints")]
    DimensionMismatch {
        layer: Layer,
        what: String,
        expected: usize,
        got: usize,
    },

    /// A value (or a vector's `index`-th entry) that must be a finite number is not.
    #[error("{layer}: {} = {}: must be a finite number", At(key, *index), show(*value))]
    NotFinite {
        layer: Layer,
        key: String,
        index: Option<Entry>,
        value: f64,
    },

    /// A value that must be finite and `>= 0` is not.
    #[error("{layer}: {} = {}: must be a finite number >= 0", At(key, *index), show(*value))]
    Negative {
        layer: Layer,
        key: String,
        index: Option<Entry>,
        value: f64,
    },

    /// A value that must be finite and `> 0` is not.
    #[error("{layer}: {} = {}: must be a finite number > 0", At(key, *index), show(*value))]
    NotPositive {
        layer: Layer,
        key: String,
        index: Option<Entry>,
        value: f64,
    },

    /// A value below its minimum (`>= min`, or `> min` when `strict`), or not finite.
    #[error(
        "{layer}: {key} = {}: must be a finite number {} {}",
        show(*value),
        if *strict { ">" } else { ">=" },
        show(*min)
    )]
    BelowMinimum {
        layer: Layer,
        key: String,
        value: f64,
        min: f64,
        strict: bool,
    },

    /// A body's rotational inertia that MuJoCo would refuse; `body` names it as the
    /// message does (`link 'wrist'`, `payload.inertia`).
    #[error("{layer}: {body}: {reason}")]
    BadInertia {
        layer: Layer,
        body: String,
        reason: InertiaProblem,
    },
}

impl CoreError {
    /// The value at `key` (its `index`-th entry when given) not admitted by `sign`.
    pub(crate) fn not_admitted(
        layer: Layer,
        key: &str,
        index: Option<Entry>,
        value: f64,
        sign: Sign,
    ) -> Self {
        let key = key.to_string();
        match sign {
            Sign::Any => CoreError::NotFinite {
                layer,
                key,
                index,
                value,
            },
            Sign::NonNegative => CoreError::Negative {
                layer,
                key,
                index,
                value,
            },
            Sign::Positive => CoreError::NotPositive {
                layer,
                key,
                index,
                value,
            },
        }
    }

    /// A bad inertia of `body` (named as in the message: `link 'wrist'`, `body 'b1'`).
    pub(crate) fn bad_inertia(
        layer: Layer,
        body: impl Into<String>,
        reason: InertiaProblem,
    ) -> Self {
        CoreError::BadInertia {
            layer,
            body: body.into(),
            reason,
        }
    }

    /// The layer the error is reported as.
    pub fn layer(&self) -> Layer {
        match self {
            CoreError::Missing { layer, .. }
            | CoreError::DimensionMismatch { layer, .. }
            | CoreError::NotFinite { layer, .. }
            | CoreError::Negative { layer, .. }
            | CoreError::NotPositive { layer, .. }
            | CoreError::BelowMinimum { layer, .. }
            | CoreError::BadInertia { layer, .. } => *layer,
        }
    }

    /// The message without the layer's words (`kp, joint 2 = -2: must be ...`), the string
    /// an `Error::Config` / `Error::State` / `Error::Model` of it holds.
    pub fn message(&self) -> String {
        let full = self.to_string();
        let head = format!("{}: ", self.layer());
        full.strip_prefix(&head).unwrap_or(&full).to_string()
    }
}

/// Why a simulation stopped early: the `reason` of `Error::Diverged` and, as its message,
/// of a run's divergence record.
#[derive(Debug, Clone, PartialEq)]
pub enum DivergenceReason {
    /// The plant's position or velocity became NaN or infinite.
    NonFiniteState,
    /// MuJoCo raised one of the warnings that end a run (what it means, in words).
    MujocoWarning(&'static str),
    /// The controller commanded a non-finite torque on `joint` (counted from 1).
    NonFiniteTorque { joint: usize },
    /// Joint `joint` (counted from 1) reached `position`, beyond `limit` [rad or m].
    AngleLimit {
        joint: usize,
        position: f64,
        limit: f64,
    },
    /// The reference is NaN or infinite; `keys` are the settings to check.
    NonFiniteReference { keys: &'static str },
}

impl fmt::Display for DivergenceReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DivergenceReason::NonFiniteState => f.write_str("non-finite state"),
            DivergenceReason::MujocoWarning(what) => write!(f, "MuJoCo warning: {what}"),
            DivergenceReason::NonFiniteTorque { joint } => write!(
                f,
                "the controller commanded a non-finite torque on joint {joint}"
            ),
            DivergenceReason::AngleLimit {
                joint,
                position,
                limit,
            } => write!(
                f,
                "joint {joint} reached {} (beyond the angle limit {})",
                crate::util::validate::show_fixed(*position, 3),
                show(*limit)
            ),
            DivergenceReason::NonFiniteReference { keys } => {
                write!(f, "the reference is not finite here (check {keys})")
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_are_the_strings_the_checks_built() {
        let e = CoreError::not_admitted(
            Layer::Config,
            "kp",
            Some(Entry::Joint(2)),
            -2.0,
            Sign::Positive,
        );
        assert_eq!(
            e.to_string(),
            "invalid configuration: kp, joint 2 = -2: must be a finite number > 0"
        );
        assert_eq!(e.message(), "kp, joint 2 = -2: must be a finite number > 0");
        let e = CoreError::BelowMinimum {
            layer: Layer::State,
            key: "x".into(),
            value: f64::NAN,
            min: 1e-7,
            strict: true,
        };
        assert_eq!(
            e.to_string(),
            "invalid state: x = NaN: must be a finite number > 1e-7"
        );
        let e = CoreError::bad_inertia(
            Layer::Model,
            "link 'a'",
            InertiaProblem::Triangle([1.0, 1.0, 3.0]),
        );
        assert_eq!(
            e.to_string(),
            "invalid model: link 'a': principal moments 1.000000e0, 1.000000e0, 3.000000e0 \
             kg m^2 break the triangle inequality (A + B >= C)"
        );
    }
}
