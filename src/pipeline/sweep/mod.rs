//! `sweep` and `sweep-merge`: Monte-Carlo robustness sweeps, in parallel and in shards, with
//! their checkpoint and merge formats.
//!
//! A shard's folder holds samples.csv (one row per sample and controller), summary.json,
//! shard.json ([`SweepMeta`]: which sweep and which shard), sweep.toml (the `[sweep]` table),
//! timing.json (throughput; not deterministic) and a figure. Merging the shards of one
//! sweep gives byte-identical samples.csv and summary.json to the unsharded sweep.

use super::LoadOptions;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::learn::resumable_output;
use super::{
    install_interrupt_handler, interrupted, progress_bar, write_figures, Graceful, Outcome,
};
use crate::bail;
use crate::config::scenario::ScenarioConfig;
use crate::config::sweep::{Shard, SweepConfig};
use crate::present::figures;
use crate::present::tables;
use crate::scenario::{combined_print, describe_change, input_prints, InputPrint};
use crate::sim::Plant;
use crate::sweep::{self as mc, RowsSpec, SampleRow, MAX_SAMPLES_PER_RUN};
use crate::util::error::{Context, Error, Result};
use crate::util::fsguard::{self, MAX_SAMPLES, MAX_SMALL_STATE_BYTES, MAX_STATE_BYTES};
use crate::util::opt::Opt;
use crate::util::output::{write_atomic, Staging};

mod merge;

pub use merge::merge;

/// What a sweep shard records beside its samples, for merging and resuming.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SweepMeta {
    pub scenario: String,
    /// Of the scenario's settings and of the content of every file it reads.
    pub fingerprint: String,
    pub samples: usize,
    pub shard: Shard,
    pub parameters: usize,
    pub joints: usize,
    /// The parts of the fingerprint, to say which input changed.
    #[serde(default)]
    pub inputs: Vec<InputPrint>,
}

impl SweepMeta {
    /// Checks a record read back from a file.
    fn check(&self) -> Result<()> {
        let max = MAX_SAMPLES as usize;
        if self.samples == 0 || self.samples > max {
            bail!("samples = {}: must be in 1..={max}", self.samples);
        }
        if self.shard.count == 0 || self.shard.index >= self.shard.count {
            bail!(
                "shard = {}/{}: expected I/K with 0 <= I < K",
                self.shard.index,
                self.shard.count
            );
        }
        if self.joints == 0 || self.joints > 1000 {
            bail!("joints = {}: must be in 1..=1000", self.joints);
        }
        if self.fingerprint.len() != 16 || !self.fingerprint.bytes().all(|b| b.is_ascii_hexdigit())
        {
            bail!(
                "fingerprint = '{}': not a fingerprint (16 hexadecimal digits)",
                fsguard::clip(&self.fingerprint, 40)
            );
        }
        Ok(())
    }

    /// What differs between this record (written earlier) and `now`, in words: the inputs
    /// or settings that changed, and the counts that differ (`samples 400, now 300`);
    /// empty when the two are of the same shard of the same sweep.
    fn differences(&self, now: &SweepMeta) -> String {
        let mut v = Vec::new();
        if self.fingerprint != now.fingerprint {
            v.push(describe_change(&self.inputs, &now.inputs));
        }
        let shard = |s: &Shard| format!("{}/{}", s.index, s.count);
        for (what, was, is) in [
            ("samples", self.samples.to_string(), now.samples.to_string()),
            ("shard", shard(&self.shard), shard(&now.shard)),
            (
                "parameters",
                self.parameters.to_string(),
                now.parameters.to_string(),
            ),
            ("joints", self.joints.to_string(), now.joints.to_string()),
            ("scenario", self.scenario.clone(), now.scenario.clone()),
        ] {
            if was != is {
                v.push(format!(
                    "{what} {}, now {}",
                    fsguard::clip(&was, 60),
                    fsguard::clip(&is, 60)
                ));
            }
        }
        v.join("; ")
    }
}

/// The finished samples travel as samples.csv text, which keeps NaN and infinities exactly
/// (JSON cannot).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SweepCheckpoint {
    pub meta: SweepMeta,
    pub samples_csv: String,
}

/// Options of a sweep run.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Sampled plants over all shards.
    pub samples: usize,
    /// Worker threads (`None`: one per core), at most [`MAX_THREADS`].
    pub threads: Option<usize>,
    pub shard: Shard,
    pub force: bool,
    pub resume: bool,
    /// For a resubmitted job: leave an output that already holds this very shard of this
    /// very sweep, and recompute (saying so) one that holds a shard of a changed sweep,
    /// its checkpoint included.
    pub keep_current: bool,
}

/// What `--keep-current` found in the output folder.
enum Existing {
    /// Nothing finished there (or the flag not given): run as asked.
    Run,
    /// The same shard of the same sweep is complete: nothing to do.
    Current,
}

/// `--keep-current`: compares a finished shard (`OUT/shard.json`) and a checkpoint with the
/// plan, and clears what is stale, saying which shard and what changed.
fn keep_current(out: &Path, p: &Plan, opts: &mut SweepOptions) -> Result<Existing> {
    if !opts.keep_current {
        return Ok(Existing::Run);
    }
    let same = |m: &SweepMeta| m.differences(&p.meta).is_empty();
    let what = |m: &SweepMeta| m.differences(&p.meta);
    let shard = format!("shard {}/{}", p.meta.shard.index, p.meta.shard.count);
    let record = out.join("shard.json");
    if record.is_file() {
        let text = fsguard::read_input_text(&record, "shard record", MAX_SMALL_STATE_BYTES)?;
        match serde_json::from_str::<SweepMeta>(&text) {
            Ok(m) if same(&m) => {
                outln!(
                    "{shard} in {} is complete for this sweep; kept",
                    out.display()
                );
                return Ok(Existing::Current);
            }
            Ok(m) => errln!(
                "{shard} in {} is stale ({}): recomputing it",
                out.display(),
                what(&m)
            ),
            Err(_) => errln!(
                "{shard}: {} is not a shard record: recomputing the shard",
                record.display()
            ),
        }
        opts.force = true;
        opts.resume = false;
        return Ok(Existing::Run);
    }
    let checkpoint = crate::learning::checkpoint_path(out);
    if checkpoint.is_file() {
        let text = fsguard::read_input_text(&checkpoint, "sweep checkpoint", MAX_STATE_BYTES)?;
        let meta = fsguard::unseal(&checkpoint, &text, "sweep checkpoint")
            .ok()
            .and_then(|v| serde_json::from_value::<SweepCheckpoint>(v).ok())
            .map(|cp| cp.meta);
        if let Some(m) = meta.filter(|m| !same(m)) {
            errln!(
                "the checkpoint {} of {shard} is stale ({}): recomputing the shard",
                checkpoint.display(),
                what(&m)
            );
            opts.force = true;
            opts.resume = false;
        } else {
            // A checkpoint of this very shard (or one that will not read: resuming says why).
            opts.resume = true;
        }
    }
    Ok(Existing::Run)
}

fn write_sweep(
    staging: &Staging,
    meta: &SweepMeta,
    sw: &SweepConfig,
    rows: &[SampleRow],
) -> Result<()> {
    staging.write("samples.csv", mc::to_csv(sw, meta.joints, rows))?;
    staging.write(
        "summary.json",
        serde_json::to_string_pretty(&mc::summary(rows))? + "\n",
    )?;
    staging.write("shard.json", serde_json::to_string_pretty(meta)? + "\n")?;
    staging.write("sweep.toml", toml::to_string(sw)?)?;
    write_figures(
        staging,
        "",
        vec![("sweep_ss_error".into(), figures::sweep_ss_error(rows))],
    )?;
    Ok(())
}

/// The sweep of a scenario file, checked, and what its shard records.
struct Plan {
    cfg: ScenarioConfig,
    dir: PathBuf,
    sw: SweepConfig,
    meta: SweepMeta,
    steps_per_sample: usize,
    /// The scenario's controllers, in order.
    controllers: Vec<String>,
    /// Every file the sweep reads.
    inputs: Vec<PathBuf>,
}

fn plan(scenario: &Path, opts: &SweepOptions, load: &LoadOptions) -> Result<Plan> {
    if let Some(t) = opts.threads {
        fsguard::cap_threads(t)?;
    }
    if opts.samples == 0 {
        bail!(
            "{opt_samples} 0: at least one sample is needed",
            opt_samples = Opt::Samples
        );
    }
    fsguard::cap_count(&Opt::Samples.to_string(), opts.samples as u64, MAX_SAMPLES)?;
    let (cfg, dir) = super::run::load_config(scenario, load).context("loading the scenario")?;
    let sw = cfg
        .sweep
        .clone()
        .context("the scenario has no [sweep] table")?;
    sw.check(&cfg.plant).context("checking [sweep]")?;
    // Build once up front: a scenario that does not build fails here, not in a worker.
    let probe = cfg.build(&dir).context("loading the scenario")?;
    // Every end of every range too: a bad end is refused here, not at a sample mid-sweep.
    sw.check_ends(&cfg, &dir).context("checking [sweep]")?;
    let shard = opts.shard;
    let per_shard = opts
        .samples
        .saturating_sub(shard.index)
        .div_ceil(shard.count);
    if per_shard > MAX_SAMPLES_PER_RUN {
        bail!(
            "{opt_samples} {}: this run would do {per_shard} samples; at most {MAX_SAMPLES_PER_RUN} per run (split the sweep with {opt_shard} I/K)",
            opts.samples,
            opt_samples = Opt::Samples,
            opt_shard = Opt::Shard
        );
    }
    let prints = input_prints(&cfg, &dir)?;
    let meta = SweepMeta {
        scenario: cfg.name.clone(),
        fingerprint: combined_print(&prints),
        samples: opts.samples,
        shard,
        parameters: sw.parameters.len(),
        joints: probe.plant.dof(),
        inputs: prints,
    };
    let steps_per_sample = probe.steps() * probe.plant.substeps() * probe.controllers.len();
    let controllers = probe.controllers.iter().map(|(n, _)| n.clone()).collect();
    let inputs = super::scenario_inputs(scenario, &cfg, &dir);
    Ok(Plan {
        cfg,
        dir,
        sw,
        meta,
        steps_per_sample,
        controllers,
        inputs,
    })
}

/// The rows of an interrupted sweep of the same plan, checked.
fn resume_rows(checkpoint: &Path, p: &Plan) -> Result<Vec<SampleRow>> {
    let meta = &p.meta;
    let text = fsguard::read_input_text(checkpoint, "sweep checkpoint", MAX_STATE_BYTES)?;
    let v = fsguard::unseal(checkpoint, &text, "sweep checkpoint").map_err(Error::msg)?;
    let cp: SweepCheckpoint = serde_json::from_value(v)
        .map_err(|e| Error::msg(fsguard::clip(&e.to_string(), 200)))
        .with_context(|| format!("{} is not a sweep checkpoint", checkpoint.display()))?;
    let why = cp.meta.differences(meta);
    if !why.is_empty() {
        bail!(
            "the checkpoint {} belongs to another sweep: {why} (pass {opt_force} to start over)",
            checkpoint.display(),
            opt_force = Opt::Force
        );
    }
    let spec = RowsSpec {
        sweep: &p.sw,
        samples: meta.samples,
        shard: meta.shard,
        controllers: Some(&p.controllers),
        complete: false,
    };
    let rows = mc::from_csv_checked(&cp.samples_csv, &p.sw, meta.joints)
        .and_then(|rows| mc::check_rows(&rows, &spec).map(|()| rows))
        .with_context(|| format!("reading {}", checkpoint.display()))?;
    let done: BTreeSet<usize> = rows.iter().map(|r| r.sample).collect();
    errln!("resuming with {} samples done", done.len());
    Ok(rows)
}

/// `cobot-track sweep`: every controller on sampled plants, in parallel, into `out`.
pub fn sweep(
    scenario: &Path,
    out: &Path,
    opts: &SweepOptions,
    load: &LoadOptions,
) -> Result<Outcome> {
    let p = plan(scenario, opts, load)?;
    let mut opts = opts.clone();
    if let Existing::Current = keep_current(out, &p, &mut opts)? {
        return Ok(Outcome::Done);
    }
    let opts = &opts;
    let (checkpoint, staging) = resumable_output(out, opts.resume, opts.force, "sweep", &p.inputs)?;
    let mut rows = if opts.resume {
        resume_rows(&checkpoint, &p)?
    } else {
        Vec::new()
    };
    let done: BTreeSet<usize> = rows.iter().map(|r| r.sample).collect();
    let todo: Vec<usize> = p
        .meta
        .shard
        .samples(opts.samples)
        .into_iter()
        .filter(|i| !done.contains(i))
        .collect();
    install_interrupt_handler();
    let graceful = Graceful::begin();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .map_err(|e| Error::msg(format!("starting the worker threads: {e}")))?;
    let bar = progress_bar(todo.len() as u64, "sweep {pos}/{len} [{bar:30}] eta {eta}");
    let t0 = std::time::Instant::now();
    let results = pool.install(|| {
        mc::run_samples(&p.cfg, &p.dir, &p.sw, &todo, &super::INTERRUPTED, &|| {
            bar.inc(1)
        })
    })?;
    bar.finish_and_clear();
    let elapsed = t0.elapsed().as_secs_f64();
    let ran = results.iter().filter(|r| r.is_some()).count();
    rows.extend(results.into_iter().flatten().flatten());
    rows.sort_by_key(|r| r.sample);
    if interrupted() {
        let cp = SweepCheckpoint {
            samples_csv: mc::to_csv(&p.sw, p.meta.joints, &rows),
            meta: p.meta,
        };
        write_atomic(
            &checkpoint,
            fsguard::seal(serde_json::to_value(&cp)?).as_bytes(),
        )?;
        errln!(
            "interrupted; checkpoint written to {} (continue with {opt_resume})",
            checkpoint.display(),
            opt_resume = Opt::Resume
        );
        return Ok(Outcome::Interrupted);
    }
    drop(graceful);
    write_sweep(&staging, &p.meta, &p.sw, &rows)?;
    let simulated = ran * p.steps_per_sample;
    let rate = simulated as f64 / elapsed.max(1e-9);
    let timing = serde_json::json!({"samples_run": ran, "seconds": elapsed, "threads": pool.current_num_threads(),
        "simulated_steps": simulated, "msteps_per_s": rate / 1e6});
    staging.write("timing.json", serde_json::to_string_pretty(&timing)? + "\n")?;
    let dir = staging.commit()?;
    let _ = std::fs::remove_file(&checkpoint);
    out!("{}", tables::sweep_summary(&rows));
    outln!(
        "{ran} samples in {elapsed:.2} s on {} threads: {:.3} M simulated steps/s; wrote {}",
        pool.current_num_threads(),
        rate / 1e6,
        dir.display()
    );
    Ok(Outcome::Done)
}
