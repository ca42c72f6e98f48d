//! What a learning run writes: the gains file, `learning.json` and `learning.csv`.

use serde::Serialize;

use crate::config::learning::{GainPosition, Risk, StopRule, Stopped};
use crate::control::FeedbackGains;
use crate::dynamics::Dynamics;
use crate::sim::Plant;
use crate::tune::TunerReport;

use super::{EffortPrice, GainsFile, LearnPlant, Learner};

/// `learning.json`: how the tuner was set up (scheme, automatic frequencies and their
/// separation, SPSA's sequences) and where the learning stands.
#[derive(Debug, Clone, Serialize)]
pub struct LearningReport {
    pub scenario: String,
    pub iterations: u64,
    pub first_cost: Option<f64>,
    pub last_cost: Option<f64>,
    pub best_cost: Option<f64>,
    pub tuner: TunerReport,
    pub effort_weight: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub effort_price: Option<EffortPrice>,
    pub risk: Risk,
    /// The plants scored (empty: the scenario's own plant).
    pub plants: Vec<LearnPlant>,
    /// The stopping rule (`active`: it stops learning; otherwise it only judges the run).
    pub stop: StopRule,
    pub stop_active: bool,
    pub stopped: Stopped,
    pub converged: bool,
    pub position: Vec<GainPosition>,
}

impl Learner {
    /// The gains file for what has been learned so far.
    pub fn gains_file(&self) -> GainsFile {
        let st = self.es.state();
        let best = st.best_gains.clone().unwrap_or_else(|| self.es.estimate());
        GainsFile {
            joints: self.sc.nominal.joint_names(),
            scenario: self.sc.config.name.clone(),
            iterations: st.iteration,
            first_cost: st.first_cost.unwrap_or(f64::NAN),
            last_cost: self.rows.last().map(|r| r.cost).unwrap_or(f64::NAN),
            final_gains: FeedbackGains::from_flat(&self.es.estimate()),
            best: FeedbackGains::from_flat(&best),
            best_cost: st.best_cost.unwrap_or(f64::NAN),
            stopped: Some(self.stopped()),
            converged: Some(self.converged()),
            effort_weight: Some(self.cfg.effort_weight),
            plants: Some(self.cfg.plants),
            position: self.positions(),
        }
    }

    /// `learning.json`.
    pub fn report(&self) -> LearningReport {
        let st = self.es.state();
        LearningReport {
            scenario: self.sc.config.name.clone(),
            iterations: st.iteration,
            first_cost: st.first_cost,
            last_cost: self.rows.last().map(|r| r.cost).filter(|c| c.is_finite()),
            best_cost: st.best_cost,
            tuner: self.es.report(),
            effort_weight: self.cfg.effort_weight,
            effort_price: self.price.clone(),
            risk: self.cfg.risk,
            plants: self.drawn.clone(),
            stop: self.stop_rule(),
            stop_active: self.cfg.stop.is_some(),
            stopped: self.stopped(),
            converged: self.converged(),
            position: self.positions(),
        }
    }

    /// `learning.csv`.
    pub fn csv(&self) -> String {
        let n = self.sc.plant.dof();
        let mut cols = vec!["iteration".to_string(), "cost".into(), "diverged".into()];
        for j in 1..=n {
            cols.push(format!("kp{j}"));
            cols.push(format!("kd{j}"));
        }
        cols.push("es_signal".into());
        cols.push("es_highpass".into());
        for j in 1..=n {
            cols.push(format!("theta_kp{j}"));
            cols.push(format!("theta_kd{j}"));
        }
        cols.push("tracking".into());
        cols.push("effort".into());
        for j in 1..=n {
            cols.push(format!("grad_kp{j}"));
            cols.push(format!("grad_kd{j}"));
        }
        let opt = |v: Option<f64>| v.map_or_else(String::new, |x| x.to_string());
        let mut out = cols.join(",") + "\n";
        for r in &self.rows {
            let mut row = vec![
                r.iteration.to_string(),
                r.cost.to_string(),
                (r.diverged as u8).to_string(),
            ];
            row.extend(r.gains.iter().map(|v| v.to_string()));
            row.push(r.signal.to_string());
            row.push(r.highpass.to_string());
            row.extend(r.theta.iter().map(|v| v.to_string()));
            row.push(opt(r.tracking));
            row.push(opt(r.effort));
            row.extend(r.gradient.iter().map(|v| v.to_string()));
            out.push_str(&row.join(","));
            out.push('\n');
        }
        out
    }
}
