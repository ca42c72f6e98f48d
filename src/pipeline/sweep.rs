//! `sweep` and `sweep-merge`: Monte-Carlo robustness sweeps, in parallel and in shards, with
//! their checkpoint and merge formats.
//!
//! A shard's folder holds samples.csv (one row per sample and controller), summary.json,
//! shard.json ([`SweepMeta`]: which sweep and which shard), sweep.toml (the `[sweep]` table),
//! timing.json (throughput; not deterministic) and a figure. Merging the shards of one
//! sweep gives byte-identical samples.csv and summary.json to the unsharded sweep.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::learn::resumable_output;
use super::{install_interrupt_handler, interrupted, progress_bar, write_figures, Outcome};
use crate::bail;
use crate::config::scenario::ScenarioConfig;
use crate::config::sweep::{Shard, SweepConfig};
use crate::error::{Context, Error, Result};
use crate::figures;
use crate::output::{write_atomic, Staging};
use crate::plant::Plant;
use crate::sweep::{self as mc, SampleRow, MAX_SAMPLES_PER_RUN};
use crate::tables;

/// What a sweep shard records beside its samples, for merging and resuming.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepMeta {
    pub scenario: String,
    pub fingerprint: String,
    pub samples: usize,
    pub shard: Shard,
    pub parameters: usize,
    pub joints: usize,
}

/// The finished samples travel as samples.csv text, which keeps NaN and infinities exactly
/// (JSON cannot).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepCheckpoint {
    pub meta: SweepMeta,
    pub samples_csv: String,
}

/// Options of a sweep run.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Sampled plants over all shards.
    pub samples: usize,
    /// Worker threads (`None`: one per core).
    pub threads: Option<usize>,
    pub shard: Shard,
    pub force: bool,
    pub resume: bool,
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
}

fn plan(scenario: &Path, opts: &SweepOptions) -> Result<Plan> {
    let (cfg, dir) = ScenarioConfig::load(scenario).context("loading the scenario")?;
    let sw = cfg
        .sweep
        .clone()
        .context("the scenario has no [sweep] table")?;
    sw.check(&cfg.plant).context("checking [sweep]")?;
    if opts.samples == 0 {
        bail!("--samples 0: at least one sample is needed");
    }
    // Build once up front: a scenario that does not build fails here, not in a worker.
    let probe = cfg.build(&dir).context("loading the scenario")?;
    let shard = opts.shard;
    let per_shard = opts
        .samples
        .saturating_sub(shard.index)
        .div_ceil(shard.count);
    if per_shard > MAX_SAMPLES_PER_RUN {
        bail!(
            "--samples {}: this run would do {per_shard} samples; at most {MAX_SAMPLES_PER_RUN} per run (split the sweep with --shard I/K)",
            opts.samples
        );
    }
    let meta = SweepMeta {
        scenario: cfg.name.clone(),
        fingerprint: cfg.fingerprint(),
        samples: opts.samples,
        shard,
        parameters: sw.parameters.len(),
        joints: probe.plant.dof(),
    };
    let steps_per_sample = probe.steps() * probe.plant.substeps() * probe.controllers.len();
    Ok(Plan {
        cfg,
        dir,
        sw,
        meta,
        steps_per_sample,
    })
}

/// The rows of an interrupted sweep of the same plan.
fn resume_rows(checkpoint: &Path, meta: &SweepMeta) -> Result<Vec<SampleRow>> {
    let text = std::fs::read_to_string(checkpoint).map_err(|e| Error::io(checkpoint, e))?;
    let cp: SweepCheckpoint = serde_json::from_str(&text)
        .map_err(Error::from)
        .with_context(|| format!("{} is not a sweep checkpoint", checkpoint.display()))?;
    if cp.meta.fingerprint != meta.fingerprint
        || cp.meta.samples != meta.samples
        || cp.meta.shard != meta.shard
    {
        bail!(
            "the checkpoint {} belongs to another sweep (scenario, samples or shard differ)",
            checkpoint.display()
        );
    }
    let rows = mc::from_csv(&cp.samples_csv, cp.meta.parameters, cp.meta.joints)
        .with_context(|| format!("reading {}", checkpoint.display()))?;
    let done: BTreeSet<usize> = rows.iter().map(|r| r.sample).collect();
    eprintln!("resuming with {} samples done", done.len());
    Ok(rows)
}

/// `cobot-track sweep`: every controller on sampled plants, in parallel, into `out`.
pub fn sweep(scenario: &Path, out: &Path, opts: &SweepOptions) -> Result<Outcome> {
    let p = plan(scenario, opts)?;
    let (checkpoint, staging) = resumable_output(out, opts.resume, opts.force)?;
    let mut rows = if opts.resume {
        resume_rows(&checkpoint, &p.meta)?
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
        write_atomic(&checkpoint, serde_json::to_string(&cp)?.as_bytes())?;
        eprintln!(
            "interrupted; checkpoint written to {} (continue with --resume)",
            checkpoint.display()
        );
        return Ok(Outcome::Interrupted);
    }
    write_sweep(&staging, &p.meta, &p.sw, &rows)?;
    let simulated = ran * p.steps_per_sample;
    let rate = simulated as f64 / elapsed.max(1e-9);
    let timing = serde_json::json!({"samples_run": ran, "seconds": elapsed, "threads": pool.current_num_threads(),
        "simulated_steps": simulated, "msteps_per_s": rate / 1e6});
    staging.write("timing.json", serde_json::to_string_pretty(&timing)? + "\n")?;
    let dir = staging.commit()?;
    let _ = std::fs::remove_file(&checkpoint);
    print!("{}", tables::sweep_summary(&rows));
    println!(
        "{ran} samples in {elapsed:.2} s on {} threads: {:.3} M simulated steps/s; wrote {}",
        pool.current_num_threads(),
        rate / 1e6,
        dir.display()
    );
    Ok(Outcome::Done)
}

/// One shard's folder, read back.
struct ShardDir {
    meta: SweepMeta,
    sweep: SweepConfig,
    rows: Vec<SampleRow>,
}

fn read_shard(d: &Path) -> Result<ShardDir> {
    let read = |name: &str| {
        let p = d.join(name);
        std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))
    };
    let meta: SweepMeta = serde_json::from_str(&read("shard.json")?)
        .map_err(Error::from)
        .with_context(|| {
            format!(
                "{} is not a sweep shard record",
                d.join("shard.json").display()
            )
        })?;
    let sweep: SweepConfig = toml::from_str(&read("sweep.toml")?)
        .map_err(|e| Error::msg(e.to_string()))
        .with_context(|| format!("{} is not a sweep table", d.join("sweep.toml").display()))?;
    let rows = mc::from_csv(&read("samples.csv")?, meta.parameters, meta.joints)
        .with_context(|| format!("reading {}", d.join("samples.csv").display()))?;
    Ok(ShardDir { meta, sweep, rows })
}

/// `cobot-track sweep-merge`: combines the shard folders of one sweep into `out`.
pub fn merge(shards: &[PathBuf], out: &Path, force: bool) -> Result<PathBuf> {
    let mut first: Option<(SweepMeta, SweepConfig)> = None;
    let mut rows = Vec::new();
    let mut seen = BTreeSet::new();
    for d in shards {
        let s = read_shard(d)?;
        if let Some((m0, _)) = &first {
            if m0.fingerprint != s.meta.fingerprint
                || m0.samples != s.meta.samples
                || m0.shard.count != s.meta.shard.count
            {
                bail!(
                    "{} belongs to another sweep than {}",
                    d.display(),
                    shards[0].display()
                );
            }
        }
        if !seen.insert(s.meta.shard.index) {
            bail!(
                "shard {}/{} given twice",
                s.meta.shard.index,
                s.meta.shard.count
            );
        }
        rows.extend(s.rows);
        if first.is_none() {
            first = Some((s.meta, s.sweep));
        }
    }
    let (meta, sw) = first.context("no shard given")?;
    if seen.len() != meta.shard.count {
        let missing: Vec<String> = (0..meta.shard.count)
            .filter(|i| !seen.contains(i))
            .map(|i| format!("{i}/{}", meta.shard.count))
            .collect();
        bail!("shards missing: {}", missing.join(", "));
    }
    rows.sort_by_key(|r| r.sample);
    let staging = Staging::new(out, force)?;
    let merged = SweepMeta {
        shard: Shard { index: 0, count: 1 },
        ..meta
    };
    write_sweep(&staging, &merged, &sw, &rows)?;
    let dir = staging.commit()?;
    print!("{}", tables::sweep_summary(&rows));
    println!("merged {} shards into {}", seen.len(), dir.display());
    Ok(dir)
}
