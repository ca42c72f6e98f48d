//! The prints a checkpoint or a sweep shard is tied to: the scenario's settings and the
//! content of the files it reads.

use std::path::{Path, PathBuf};

use crate::config::controller::ControllerConfig;
use crate::util::error::Result;

use serde::{Deserialize, Serialize};

use super::ScenarioConfig;
use crate::util::validate::config as cfg_err;

/// One part of what a checkpoint or a sweep shard is tied to: the scenario's settings, or
/// the content of one file it reads. Paths do not enter it, so a project moved elsewhere
/// keeps its prints; editing any input changes one.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputPrint {
    /// `settings`, or the key and the file name: `plant.model two_link.xml`.
    pub what: String,
    /// 16 hexadecimal digits.
    pub hash: String,
}

/// The prints of a scenario configuration whose paths are relative to `dir` (or absolute):
/// first its settings (the TOML without provenance and with the paths it names left out),
/// then the content of the nominal URDF, the plant model and each gains file. After each
/// model come the files it makes MuJoCo open (includes, meshes, textures, ...:
/// [`crate::io::mjcf_files::model_files`]), named relative to the model's folder.
pub fn input_prints(cfg: &ScenarioConfig, dir: &Path) -> Result<Vec<InputPrint>> {
    let mut c = cfg.clone();
    c.provenance = None;
    c.nominal.model = PathBuf::new();
    c.plant.model = PathBuf::new();
    let mut files = vec![
        ("nominal.model".to_string(), dir.join(&cfg.nominal.model)),
        ("plant.model".to_string(), cfg.plant.model_path(dir)),
    ];
    for (i, ctrl) in c.controllers.iter_mut().enumerate() {
        if let ControllerConfig::Pdrf { gains, .. } = ctrl {
            files.push((format!("controllers[{i}].gains"), dir.join(&*gains)));
            *gains = PathBuf::new();
        }
    }
    let text = toml::to_string(&c).map_err(|e| cfg_err(format!("fingerprint: {e}")))?;
    let mut h = crate::util::fsguard::Fnv64::new();
    h.write(text.as_bytes());
    let mut out = vec![InputPrint {
        what: "settings".into(),
        hash: h.hex(),
    }];
    // One print per setting too (`settings: sweep.parameters[0].high`), so that a refusal
    // can say which one changed.
    if let Ok(table) = text.parse::<toml::Table>() {
        for (key, value) in &table {
            setting_prints(key, value, 0, &mut out);
        }
    }
    for (i, (key, path)) in files.into_iter().enumerate() {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let what = format!("{key} {}", crate::util::fsguard::clip(&name, 80));
        out.push(InputPrint {
            what: what.clone(),
            hash: crate::util::fsguard::fingerprint_files(&[&path])?,
        });
        // The two models (not the gains files) with what they open.
        if i < 2 {
            out.extend(dependent_prints(&what, &path, &cfg.load)?);
        }
    }
    Ok(out)
}

/// The prints of one setting, `key = value`: a leaf (a number, a string, a list of numbers)
/// or, at most four levels down, the settings inside a table or a list of tables.
fn setting_prints(key: &str, value: &toml::Value, depth: usize, out: &mut Vec<InputPrint>) {
    const MAX_SETTING_PRINTS: usize = 10_000;
    if out.len() > MAX_SETTING_PRINTS {
        return;
    }
    match value {
        toml::Value::Table(t) if depth < 4 => {
            for (k, v) in t {
                setting_prints(&format!("{key}.{k}"), v, depth + 1, out);
            }
        }
        toml::Value::Array(a) if depth < 4 && a.iter().any(|v| v.is_table()) => {
            for (i, v) in a.iter().enumerate() {
                setting_prints(&format!("{key}[{i}]"), v, depth + 1, out);
            }
        }
        leaf => {
            let mut h = crate::util::fsguard::Fnv64::new();
            h.write(leaf.to_string().as_bytes());
            out.push(InputPrint {
                what: format!("settings: {}", crate::util::fsguard::clip(key, 120)),
                hash: h.hex(),
            });
        }
    }
}

/// Prints of the files the model at `path` opens, each named `WHAT: FILE` with FILE relative
/// to the model's folder when inside it (else its name), so that a moved project keeps them.
fn dependent_prints(
    what: &str,
    path: &Path,
    load: &crate::io::urdf_files::LoadOptions,
) -> Result<Vec<InputPrint>> {
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut out = Vec::new();
    for f in crate::io::mjcf_files::model_files(path, load)? {
        let rel = f
            .strip_prefix(dir)
            .ok()
            .or_else(|| f.file_name().map(Path::new))
            .unwrap_or(&f)
            .display()
            .to_string();
        out.push(InputPrint {
            what: format!("{what}: {}", crate::util::fsguard::clip(&rel, 120)),
            hash: crate::util::fsguard::fingerprint_files(&[&f])?,
        });
    }
    Ok(out)
}

/// One fingerprint of all the prints.
pub fn combined_print(prints: &[InputPrint]) -> String {
    let mut h = crate::util::fsguard::Fnv64::new();
    for p in prints {
        h.write(p.what.as_bytes());
        h.write(&[0]);
        h.write(p.hash.as_bytes());
        h.write(&[0]);
    }
    h.hex()
}

/// What differs between the prints a checkpoint recorded and those of the inputs now: the
/// files first (a changed model also changes the settings it fills in), then the settings.
pub fn describe_change(old: &[InputPrint], now: &[InputPrint]) -> String {
    let differs = |p: &&InputPrint| !old.iter().any(|o| o.what == p.what && o.hash == p.hash);
    let changed: Vec<&str> = now
        .iter()
        .filter(|p| p.what != "settings" && !p.what.starts_with("settings: "))
        .filter(differs)
        .map(|p| p.what.as_str())
        .collect();
    if !changed.is_empty() && !old.is_empty() {
        return format!(
            "{} changed since it was written",
            crate::util::fsguard::clip(&changed.join(", "), 200)
        );
    }
    // The settings, when the record has one print per setting: changed or added now, and
    // those that are gone.
    let setting = |p: &&InputPrint| p.what.starts_with("settings: ");
    if old.iter().any(|p| setting(&p)) {
        let mut keys: Vec<&str> = now
            .iter()
            .filter(setting)
            .filter(differs)
            .chain(
                old.iter()
                    .filter(setting)
                    .filter(|p| !now.iter().any(|o| o.what == p.what)),
            )
            .map(|p| &p.what["settings: ".len()..])
            .collect();
        keys.dedup();
        if !keys.is_empty() {
            return format!(
                "the scenario's {} changed since it was written",
                crate::util::fsguard::clip(&keys.join(", "), 200)
            );
        }
    }
    "it was written for a different scenario (its settings or inputs differ)".into()
}
