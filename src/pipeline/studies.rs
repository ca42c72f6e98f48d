//! The studies beyond the paper's own experiment, run by `cobot-track study --out DIR` on
//! top of the reproduction (docs/results.md): the two held-out sets, the held-out
//! references, the baselines, the sensitivity variants (here), then the sampled-data margins
//! and the bound from declared uncertainty (written by their own modules into the same
//! folder).

use super::LoadOptions;
use std::path::{Path, PathBuf};

use crate::config::controller::FeedbackGains;
use crate::config::scenario::ScenarioConfig;
use crate::dynamics::Dynamics;
use crate::learning::Learner;
use crate::present::report::Block;
use crate::scenario::ControllerRun;
use crate::sim::Plant;
use crate::study::baselines::{self, BaselineVerdict, Baselines};
use crate::study::claims::{self, Claim, VariantVerdict};
use crate::study::verdicts::{self, Extras, PaperConfigs, VariantOutcome};
use crate::util::error::{Context, Result};
use crate::util::output::Staging;

/// The held-out sets: (name, scenario file in the scenarios folder, what they are).
const HELD_OUT_SETS: [(&str, &str, &str); 2] = [
    (
        "in_distribution",
        "paper_sweep.toml",
        "the ranges of paper_sweep.toml's [sweep], centred on the learning plant",
    ),
    (
        "out_of_distribution",
        "paper_heldout_ood.toml",
        "ranges at least twice as wide, off the learning plant, with a payload, friction and a noise disturbance",
    ),
];

/// The held-out references: (name, scenario file). They run on the nominal plant and on the
/// in-distribution set's plants.
const REFERENCES: [(&str, &str); 2] = [
    ("multisine", "paper_multisine.toml"),
    ("quintic", "paper_quintic.toml"),
];

/// Plants per set of the declared-uncertainty study (inside and outside the ranges).
const UNCERTAINTY_PLANTS: usize = 100;

/// What the study judges beyond the nominal plant.
pub(crate) struct Beyond {
    cfgs: PaperConfigs,
    sets: Vec<verdicts::HeldOutSet>,
    variants: Vec<verdicts::Variant>,
    references: Vec<(String, ScenarioConfig, PathBuf)>,
}

/// One held-out set's plants, judged.
type Judged = Vec<verdicts::PlantRecord>;

impl Beyond {
    /// Loads what it needs and checks, before any work, that no held-out plant that draws
    /// from its seed shares that seed with a learning run.
    pub(crate) fn plan(scenarios: &Path, load: &LoadOptions) -> Result<Self> {
        let mut cfgs = PaperConfigs::load(scenarios)?;
        for c in [&mut cfgs.learn, &mut cfgs.step, &mut cfgs.sine] {
            c.0.load = load.clone();
        }
        let sets = HELD_OUT_SETS
            .iter()
            .map(|(name, file, _)| verdicts::HeldOutSet::load(name, &scenarios.join(file), load))
            .collect::<Result<Vec<_>>>()?;
        let variants = verdicts::variants();
        let mut learning = verdicts::learning_seeds(&cfgs.learn.0);
        for v in &variants {
            let mut c = cfgs.clone();
            verdicts::apply(&mut c, &v.edit)?;
            learning.extend(verdicts::learning_seeds(&c.learn.0));
        }
        let n = verdicts::HELD_OUT_PLANTS;
        for set in sets.iter().filter(|s| s.has_random_stream()) {
            verdicts::check_disjoint(&verdicts::held_out_seeds(&set.sweep, n), &learning)
                .with_context(|| format!("held-out set {}", set.file.display()))?;
        }
        let references = REFERENCES
            .iter()
            .map(|(name, file)| {
                let path = scenarios.join(file);
                let (cfg, dir) = super::run::load_config(&path, load)
                    .with_context(|| format!("loading {}", path.display()))?;
                // Built once now, so a bad reference fails before the learning starts.
                cfg.build(&dir)
                    .with_context(|| format!("building {}", path.display()))?;
                Ok((name.to_string(), cfg, dir))
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Beyond {
            cfgs,
            sets,
            variants,
            references,
        })
    }

    /// The files the study reads besides the paper scenarios.
    pub fn inputs(scenarios: &Path) -> Vec<PathBuf> {
        let sets = HELD_OUT_SETS.iter().map(|(_, f, _)| scenarios.join(f));
        sets.chain(REFERENCES.iter().map(|(_, f)| scenarios.join(f)))
            .collect()
    }

    /// The variants that learn from scratch, in their order.
    pub fn early(&self) -> Vec<verdicts::Variant> {
        let starts = |v: &&verdicts::Variant| verdicts::starts_from_baseline(&self.cfgs, v);
        self.variants
            .iter()
            .filter(|v| !starts(v))
            .cloned()
            .collect()
    }

    /// The sensitivity variants' configurations.
    pub fn cfgs(&self) -> &PaperConfigs {
        &self.cfgs
    }

    /// The baselines of `learner`'s result, from the sine scenario's nominal inertia at its
    /// start pose.
    fn baselines(&self, learner: &Learner) -> Result<Baselines> {
        let (cfg, dir) = &self.cfgs.sine;
        let sc = cfg.build(dir).context("building the sine scenario")?;
        let q0 = nalgebra::DVector::from_column_slice(&sc.options.q0);
        let h = sc.nominal.mass_matrix(&q0);
        let m: Vec<f64> = (0..sc.plant.dof()).map(|i| h[(i, i)]).collect();
        let learned = learner.gains_file().final_gains;
        baselines::baselines(&learned, learner.gain_box().1, &m, cfg)
    }

    /// Every held-out set, judged with `gains` and `extras` (the references on the first
    /// set only), in the sets' order.
    fn held_out(&self, gains: &FeedbackGains, extras: &Extras) -> Result<Vec<Judged>> {
        let n = verdicts::HELD_OUT_PLANTS;
        let without_references = Extras {
            baselines: extras.baselines.clone(),
            references: Vec::new(),
        };
        self.sets
            .iter()
            .enumerate()
            .map(|(k, set)| {
                let e = if k == 0 { extras } else { &without_references };
                verdicts::held_out(&self.cfgs, set, gains, n, e)
            })
            .collect()
    }

    /// The held-out evaluation beside the variants that start from the learning's result;
    /// fills the claims' held-out fractions and `sensitivity`, writes heldout/, baselines/
    /// and references/, and returns every variant's outcome in the variants' order
    /// (`early`: those of [`Self::early`]).
    pub fn judge(
        &self,
        learner: &Learner,
        early: Vec<VariantOutcome>,
        claims: &mut [Claim],
        staging: &Staging,
    ) -> Result<Vec<VariantOutcome>> {
        let late: Vec<verdicts::Variant> = self
            .variants
            .iter()
            .filter(|v| verdicts::starts_from_baseline(&self.cfgs, v))
            .cloned()
            .collect();
        self.announce(late.len());
        let t = std::time::Instant::now();
        let learned = learner.gains_file().final_gains;
        let base = self.baselines(learner)?;
        let extras = Extras {
            baselines: base.controllers.clone(),
            references: self.references.clone(),
        };
        let checkpoint = learner.checkpoint();
        let (held, late) = rayon::join(
            || self.held_out(&learned, &extras),
            || verdicts::sensitivity(&self.cfgs, &late, Some(&checkpoint), &|| false),
        );
        outln!("   {:.1} s", t.elapsed().as_secs_f64());
        let held = held?;
        self.write_held_out(&held, staging)?;
        fill_held_out(claims, &held);
        let nominal = self.nominal_evidence(&learned, &extras)?;
        write_baselines(&base, &nominal.0, &held, claims, staging)?;
        write_references(&nominal.1, staging)?;
        let (mut early, mut late) = (early.into_iter(), late?.into_iter());
        let outcomes: Vec<VariantOutcome> = self
            .variants
            .iter()
            .filter_map(|v| match verdicts::starts_from_baseline(&self.cfgs, v) {
                true => late.next(),
                false => early.next(),
            })
            .collect();
        outln!(
            "== sensitivity: {} variants re-learned and re-judged",
            outcomes.len()
        );
        for (k, c) in claims.iter_mut().enumerate() {
            c.sensitivity = outcomes
                .iter()
                .map(|o| VariantVerdict {
                    variant: o.name.clone(),
                    holds: o.verdicts[k],
                })
                .collect();
        }
        Ok(outcomes)
    }

    /// heldout/: each set's CSV and the paired statistics.
    fn write_held_out(&self, held: &[Judged], staging: &Staging) -> Result<()> {
        let mut paired = Vec::new();
        for (set, records) in self.sets.iter().zip(held) {
            staging.write(
                &format!("heldout/{}.csv", set.name),
                verdicts::held_out_csv(set, records, &baselines::NAMES),
            )?;
            paired.extend(super::heldout::paired_rows(&set.name, records));
        }
        staging.write(
            "heldout/paired.json",
            serde_json::to_string_pretty(&paired)? + "\n",
        )?;
        staging.write(
            "heldout/paired.md",
            super::heldout::paired_markdown(&paired),
        )
    }

    /// On the nominal plant: each baseline's verdicts (PDRF's place, claims 2 to 5 with
    /// their readings) and every reference's runs.
    #[allow(clippy::type_complexity)]
    fn nominal_evidence(
        &self,
        gains: &FeedbackGains,
        extras: &Extras,
    ) -> Result<(Vec<Vec<Vec<bool>>>, Vec<(String, Vec<ControllerRun>)>)> {
        let run = |cfg: &ScenarioConfig, dir: &Path, keep: &[&str], what: &str| {
            let c = verdicts::with_extras(cfg, gains, keep, &extras.baselines);
            let mut sc = c
                .build(dir)
                .with_context(|| format!("building the {what}"))?;
            sc.run_all()
        };
        let keep = verdicts::JUDGED;
        let mut step = run(&self.cfgs.step.0, &self.cfgs.step.1, &keep, "step")?;
        let mut sine = run(&self.cfgs.sine.0, &self.cfgs.sine.1, &keep, "sine")?;
        let judge = verdicts::judge_runs;
        let verdicts = extras
            .baselines
            .iter()
            .map(|b| baselines::as_pdrf(&mut step, &mut sine, b.name(), judge))
            .collect();
        let mut refs = Vec::new();
        for (name, cfg, dir) in &self.references {
            let runs = run(cfg, dir, &[], name)?;
            refs.push((name.clone(), runs));
        }
        Ok((verdicts, refs))
    }

    /// Says what the held-out stage runs.
    fn announce(&self, late: usize) {
        let n = verdicts::HELD_OUT_PLANTS;
        for (set, (_, _, what)) in self.sets.iter().zip(HELD_OUT_SETS) {
            let seeds = if set.has_random_stream() {
                "seeds disjoint from every learning seed"
            } else {
                "no random stream, so seed disjointness does not apply"
            };
            outln!(
                "== {n} held-out plants, {} ({}: {what}; sweep seed {}; {seeds})",
                set.name,
                set.file.file_name().unwrap_or_default().to_string_lossy(),
                set.sweep.seed
            );
        }
        let names: Vec<&str> = REFERENCES.iter().map(|r| r.0).collect();
        outln!(
            "   with the baselines {} beside PDRF, and the held-out references {} on the first set",
            baselines::NAMES.join(", "),
            names.join(", ")
        );
        if late > 0 {
            outln!("   alongside: the {late} sensitivity variants that continue the learning");
        }
    }
}

/// Puts each set's fractions into the claims: the first set's into `held_out`, the
/// second's into `held_out_ood`, for the verdict and each reading. Claim 1's "converged"
/// reading is not judged on held-out plants (no learning runs there).
fn fill_held_out(claims: &mut [Claim], held: &[Judged]) {
    let f: Vec<_> = held.iter().map(|r| verdicts::fractions(r)).collect();
    let at = |s: usize, c: usize, k: usize| {
        f.get(s)
            .and_then(|x| x.get(c))
            .and_then(|x| x.get(k).cloned().flatten())
    };
    for (c, claim) in claims.iter_mut().enumerate() {
        claim.held_out = at(0, c, 0);
        claim.held_out_ood = at(1, c, 0);
        for (k, r) in claim.readings.iter_mut().enumerate() {
            let judged = !verdicts::NOT_JUDGED.contains(&(c, k + 1));
            r.held_out = at(0, c, k + 1).filter(|_| judged);
            r.held_out_ood = at(1, c, k + 1).filter(|_| judged);
            if !judged {
                r.held_out_test = Some(claims::NOT_JUDGED_HELD_OUT.into());
            }
        }
    }
}

/// baselines/baselines.json and .md: the baselines' gains and their verdicts in PDRF's
/// place on claims 2 to 5 (claim 1 is about the learning and does not apply).
fn write_baselines(
    base: &Baselines,
    nominal: &[Vec<Vec<bool>>],
    held: &[Judged],
    claims: &[Claim],
    staging: &Staging,
) -> Result<()> {
    let mut rows = Vec::new();
    for (b, name) in baselines::NAMES.iter().enumerate() {
        let f: Vec<_> = held
            .iter()
            .map(|r| verdicts::baseline_fractions(r, b))
            .collect();
        for (c, claim) in claims.iter().enumerate().skip(1) {
            let names = claim.readings.iter().map(|r| r.reading.as_str());
            for (k, reading) in std::iter::once("verdict").chain(names).enumerate() {
                let at = |s: usize| f.get(s).and_then(|x| x.get(c)?.get(k).cloned().flatten());
                rows.push(BaselineVerdict {
                    baseline: name.to_string(),
                    claim: claim.id,
                    reading: reading.into(),
                    holds: nominal[b][c][k],
                    held_out: at(0),
                    held_out_ood: at(1),
                });
            }
        }
    }
    let doc = serde_json::json!({
        "corner": base.corner,
        "matched": {"bandwidth_rad_s": base.bandwidth, "damping_ratio": base.damping_ratio,
                    "per_joint_bandwidth_damping_ratio": base.per_joint,
                    "PDR_matched": base.matched_pdr, "CT_matched": base.matched_ct},
        "controllers": base.controllers,
        "verdicts": rows,
    });
    staging.write(
        "baselines/baselines.json",
        serde_json::to_string_pretty(&doc)? + "\n",
    )?;
    staging.write(
        "baselines/baselines.md",
        crate::present::tables::baselines_markdown(base, &rows),
    )
}

/// references/references.json and .md: each held-out reference's metrics on the nominal
/// plant, per controller and joint.
fn write_references(refs: &[(String, Vec<ControllerRun>)], staging: &Staging) -> Result<()> {
    let doc: Vec<serde_json::Value> = refs
        .iter()
        .flat_map(|(name, runs)| {
            runs.iter().map(move |r| {
                serde_json::json!({"reference": name, "controller": r.name,
                    "diverged_at_s": r.diverged.as_ref().map(|d| d.time),
                    "joints": r.metrics})
            })
        })
        .collect();
    staging.write(
        "references/references.json",
        serde_json::to_string_pretty(&doc)? + "\n",
    )?;
    staging.write(
        "references/references.md",
        crate::present::tables::references_markdown(refs),
    )
}

/// `sensitivity.json`: per variant, the learned gains and the verdicts.
pub(crate) fn sensitivity_document(outcomes: &[VariantOutcome]) -> serde_json::Value {
    serde_json::Value::Array(
        outcomes
            .iter()
            .map(|o| {
                serde_json::json!({"variant": o.name, "kp": o.gains.kp, "kd": o.gains.kd,
                    "holds": o.verdicts})
            })
            .collect(),
    )
}

/// The studies that need no learned gains, into the same folder: the sampled-data margins
/// (the full grid) and the bound from declared uncertainty; the report's blocks that link
/// every study's files.
pub(crate) fn sampled_and_uncertainty(
    scenarios: &Path,
    staging: &Staging,
    load: &LoadOptions,
) -> Result<Vec<Block>> {
    outln!("== sampled-data margins (docs/sampled_data.md)");
    let grid = crate::study::margins::Grid::new(false);
    super::margins::write_margins(staging, scenarios, &grid, None, load)?;
    outln!("== the derived bound on plants inside and outside the declared uncertainty");
    let sine = scenarios.join("paper_sine.toml");
    super::uncertainty::uncertainty_study_with(
        staging,
        "uncertainty/",
        &sine,
        UNCERTAINTY_PLANTS,
        load,
    )?;
    let png = std::fs::read(staging.path().join("margins/margins.png"))
        .map_err(|e| crate::util::error::Error::io(staging.path(), e))?;
    let link = |title: &str, file: &str, what: &str| {
        [
            Block::Heading(2, title.into()),
            Block::Para(format!("{what} See {file}.")),
        ]
    };
    let mut out = Vec::new();
    out.extend(link(
        "Held-out plants",
        "heldout/in_distribution.csv, heldout/out_of_distribution.csv and heldout/paired.md",
        "One row per plant: the drawn parameters, every metric and every verdict; paired \
         statistics (Wilcoxon signed-rank, bootstrap interval of the median difference) of \
         PDRF against PDR, PD and each baseline.",
    ));
    out.extend(link(
        "Baselines",
        "baselines/baselines.md",
        "PDR at the learning box's corner, and PDR and computed torque at the learned gains' \
         bandwidth, judged in PDRF's place.",
    ));
    out.extend(link(
        "Held-out references",
        "references/references.md",
        "A multi-sine and a quintic point-to-point move the learning never saw, on the \
         nominal plant (and on the in-distribution plants, in heldout/in_distribution.csv).",
    ));
    out.extend(link(
        "Sensitivity",
        "sensitivity.json",
        "Each variant re-learns with one open choice changed; the claims table shows its \
         verdicts.",
    ));
    out.extend(link(
        "Sampled-data margins",
        "margins/margins.md",
        "The largest control period and computation delay each controller survives.",
    ));
    out.extend(link(
        "A bound from declared uncertainty",
        "uncertainty/uncertainty.md",
        "PDR's derived bound (paper Eq. 19) built from paper_sine.toml's declared \
         [uncertainty] ranges, on plants drawn inside them and outside them.",
    ));
    out.push(Block::Image {
        caption: "Steady-state error against control period and delay".into(),
        path: "margins/margins.png".into(),
        png,
    });
    Ok(out)
}
