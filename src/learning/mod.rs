//! Iteration-by-iteration gain learning on a scenario (the paper's PDRF): each iteration
//! resets the plant, tracks the reference for the scenario's duration (t_f) with the gains
//! held, and feeds the cost to the extremum seeker.

mod checkpoint;
mod cost;
mod learner;
mod report;
mod stop;

pub use crate::config::learning::GainsFile;
pub use crate::config::learning::LearningConfig;
pub(crate) use checkpoint::{checkpoint_path, CostSettings};
pub use checkpoint::{parse_checkpoint, read_checkpoint, write_checkpoint, Checkpoint, LearnRow};
pub use cost::{CostObserver, EffortPrice};
pub(crate) use cost::{Evaluation, PlantScore};
pub(crate) use learner::LearnPlant;
pub use learner::{build_tuner, Learner};

pub(crate) use stop::stop_rule_holds;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::learning::{Risk, StopRule};

    #[test]
    fn the_stop_rule_holds_on_a_settled_cost_and_not_on_a_falling_one() {
        let rule = StopRule {
            window: 4,
            rel_tol: 1e-3,
        };
        // Falls geometrically, then settles at 1 with a dither-like wobble the median (of
        // an even window: the mean of the middle two) removes.
        let settled: Vec<f64> = (0..60)
            .map(|i| {
                if i < 30 {
                    2f64.powi(30 - i)
                } else {
                    1.0 + if i % 2 == 0 { 0.05 } else { -0.05 }
                }
            })
            .collect();
        assert!(stop_rule_holds(&settled, &rule));
        assert!(!stop_rule_holds(&settled[..35], &rule), "still falling");
        // Falling by 1 % per iteration never settles.
        let falling: Vec<f64> = (0..200).map(|i| 0.99f64.powi(i)).collect();
        assert!(!stop_rule_holds(&falling, &rule));
        // Too short a history, and infinite costs, never count.
        assert!(!stop_rule_holds(&[1.0; 7], &rule));
        assert!(stop_rule_holds(&[1.0; 8], &rule));
        let mut inf = vec![1.0; 20];
        inf[17] = f64::INFINITY;
        inf[18] = f64::INFINITY;
        inf[19] = f64::INFINITY;
        assert!(!stop_rule_holds(&inf, &rule));
    }

    #[test]
    fn cvar_is_the_mean_of_the_worst_share() {
        let c = [1.0, 4.0, 2.0, 3.0];
        assert_eq!(Risk::default().combine(&c), 2.5);
        let cvar = |a| Risk::Cvar(crate::config::learning::Cvar { cvar: a });
        assert_eq!(cvar(0.25).combine(&c), 4.0);
        assert_eq!(cvar(0.5).combine(&c), 3.5);
        assert_eq!(cvar(0.3).combine(&c), 3.5, "ceil(0.3 * 4) = 2 plants");
        assert_eq!(cvar(1.0).combine(&c), 2.5);
        assert_eq!(cvar(0.2).combine(&[7.0]), 7.0);
    }
}
