//! `sweep-merge`: the shards of one sweep read back and merged.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::bail;
use crate::config::sweep::{Shard, SweepConfig};
use crate::pipeline::refs;
use crate::present::tables;
use crate::sweep::{self as mc, RowsSpec, SampleRow};
use crate::util::error::{Context, Error, Result};
use crate::util::fsguard::{self, MAX_SMALL_STATE_BYTES, MAX_STATE_BYTES};
use crate::util::opt::Opt;
use crate::util::output::Staging;

use super::{write_sweep, SweepMeta};

/// One shard's folder, read back.
struct ShardDir {
    meta: SweepMeta,
    sweep: SweepConfig,
    rows: Vec<SampleRow>,
}

fn read_shard(d: &Path) -> Result<ShardDir> {
    let read = |name: &str, max: u64| {
        let p = d.join(name);
        fsguard::read_input_text(&p, "shard file", max).map_err(Error::from)
    };
    let meta: SweepMeta = serde_json::from_str(&read("shard.json", MAX_SMALL_STATE_BYTES)?)
        .map_err(|e| Error::msg(fsguard::clip(&e.to_string(), 200)))
        .and_then(|m: SweepMeta| m.check().map(|()| m))
        .with_context(|| {
            format!(
                "{} is not a sweep shard record",
                d.join("shard.json").display()
            )
        })?;
    let sweep: SweepConfig = toml::from_str(&read("sweep.toml", MAX_SMALL_STATE_BYTES)?)
        .map_err(|e| Error::msg(fsguard::clip(&e.message().replace('\n', " "), 200)))
        .with_context(|| format!("{} is not a sweep table", d.join("sweep.toml").display()))?;
    if sweep.parameters.len() != meta.parameters {
        bail!(
            "{}: {} parameters where shard.json says {}",
            d.join("sweep.toml").display(),
            sweep.parameters.len(),
            meta.parameters
        );
    }
    let spec = RowsSpec {
        sweep: &sweep,
        samples: meta.samples,
        shard: meta.shard,
        controllers: None,
        complete: true,
    };
    let rows = mc::from_csv_checked(&read("samples.csv", MAX_STATE_BYTES)?, &sweep, meta.joints)
        .and_then(|rows| mc::check_rows(&rows, &spec).map(|()| rows))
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
        if let Some((m0, sw0)) = &first {
            if m0.fingerprint != s.meta.fingerprint
                || m0.samples != s.meta.samples
                || m0.shard.count != s.meta.shard.count
                || m0.joints != s.meta.joints
                || sw0 != &s.sweep
            {
                let mut why = m0.differences(&s.meta);
                // Shards of one sweep differ in their index alone.
                why = why
                    .split("; ")
                    .filter(|w| !(w.starts_with("shard ") && m0.shard.count == s.meta.shard.count))
                    .collect::<Vec<_>>()
                    .join("; ");
                if why.is_empty() {
                    why = "the sweep tables differ".into();
                }
                bail!(
                    "{} belongs to another sweep than {} ({why}): rerun the stale shards \
                     (sweep {opt_keep_current} recomputes them)",
                    d.display(),
                    shards[0].display(),
                    opt_keep_current = Opt::KeepCurrent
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
    let first_sample = rows.first().map(|r| r.sample);
    let controllers: Vec<String> = rows
        .iter()
        .take_while(|r| Some(r.sample) == first_sample)
        .map(|r| r.controller.clone())
        .collect();
    let spec = RowsSpec {
        sweep: &sw,
        samples: meta.samples,
        shard: Shard { index: 0, count: 1 },
        controllers: Some(&controllers),
        complete: true,
    };
    mc::check_rows(&rows, &spec).context("merging the shards")?;
    let staging = Staging::create(out, force, "sweep-merge", &refs(shards))?;
    let merged = SweepMeta {
        shard: Shard { index: 0, count: 1 },
        ..meta
    };
    write_sweep(&staging, &merged, &sw, &rows)?;
    let dir = staging.commit()?;
    out!("{}", tables::sweep_summary(&rows));
    outln!("merged {} shards into {}", seen.len(), dir.display());
    Ok(dir)
}
