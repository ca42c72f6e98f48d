//! `study heldout-plant`: one row of a reproduction's `heldout/*.csv` as a stand-alone
//! scenario. Plant `INDEX` of a held-out set (the set file's `[plant]` with sample `INDEX` of
//! its `[sweep]` and the plant seed of that row) is put into a scenario of the user's choice
//! (the paper's step, sine or learning scenario) and written with every default filled in
//! and absolute paths, so `cobot-track run FILE` reruns it from anywhere.

use std::path::Path;

use super::Outcome;
use crate::config::scenario::ScenarioConfig;
use crate::error::{Context, Error, Result};
use crate::verdicts::HeldOutSet;

/// Plant `index` of the held-out set in `set_file`, in the scenario `on`, written to `out`
/// (never over an existing file).
pub fn write_held_out_plant(
    set_file: &Path,
    index: usize,
    on: &Path,
    out: &Path,
) -> Result<Outcome> {
    if index >= crate::sweep::MAX_SAMPLES_PER_RUN {
        return Err(Error::Usage(format!(
            "plant index {index}: at most {} (the held-out sets number their plants from 0)",
            crate::sweep::MAX_SAMPLES_PER_RUN - 1
        )));
    }
    if std::fs::symlink_metadata(out).is_ok() {
        return Err(Error::Usage(format!(
            "{} exists: give a new file name (this command never replaces a file)",
            out.display()
        )));
    }
    let set = HeldOutSet::load("held-out", set_file)?;
    let (cfg, dir) =
        ScenarioConfig::load(on).with_context(|| format!("loading {}", on.display()))?;
    let values = set.sweep.draw(index);
    let c = set.on_plant(&cfg, index, &values)?;
    let sc = c
        .build(&dir)
        .with_context(|| format!("building {} on held-out plant {index}", on.display()))?;
    let header = format!(
        "# Held-out plant {index} of {} (seed {}), in {}: row index = {index} of the\n\
         # reproduction's heldout CSV for that set. Rerun: cobot-track run THIS_FILE --out DIR\n",
        set_file.display(),
        c.plant.seed,
        on.display()
    );
    let text = header + &sc.resolved_toml()?;
    let inputs = [set_file, on];
    crate::fsguard::write_file_atomic(out, text.as_bytes(), false, &inputs)?;
    println!("wrote {}", out.display());
    Ok(Outcome::Done)
}
