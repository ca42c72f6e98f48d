//! A scenario file: one plant, one nominal model, one reference, and the controllers compared
//! on them. TOML, unknown keys rejected, paths relative to the scenario file. Declarations
//! only; the scenario module checks and builds them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::controller::ControllerConfig;
use super::plant::PlantConfig;
use super::reference::ReferenceConfig;
use crate::util::error::{Error, Result};
use crate::util::fsguard;

/// Which implementation of the nominal dynamics the controllers use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum NominalKind {
    /// A [`TreeModel`](crate::dynamics::TreeModel): any kinematic tree of revolute and
    /// prismatic joints (O(n) recursive algorithms). Its key stays `chain`.
    #[default]
    #[serde(rename = "chain")]
    Tree,
    /// The closed-form planar 2-link model (the URDF must be such an arm).
    ClosedForm,
}

/// The controller's model of the arm.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NominalConfig {
    /// The model file, relative to the scenario file: `.xml` is read as MJCF (compiled by
    /// MuJoCo, unperturbed), `.urdf` as URDF. The key `urdf` is accepted too.
    #[serde(rename = "model", alias = "urdf")]
    pub model: PathBuf,
    #[serde(default)]
    pub dynamics: NominalKind,
    /// Rotor inertia of each joint [kg m^2 or kg], on H's diagonal; default the file's (an
    /// MJCF's `armature`, none for a URDF, which has no field for it). Replaces the file's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub armature: Vec<f64>,
    /// Viscous damping of each joint [N m s/rad or N s/m], replacing the file's (an MJCF's
    /// `damping`, a URDF's `<dynamics damping>`); default the file's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub damping: Option<Vec<f64>>,
}

/// `[arm]`: which joints of the plant the controllers drive, and how the nominal model's
/// joints are named in the plant file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmConfig {
    /// The controlled joints, named as in the plant file, from the root outwards; default:
    /// every moving joint, when they form one chain. The others are held (their actuators
    /// stay on) and fixed in the nominal model at their initial position.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joints: Vec<String>,
    /// Nominal joint name -> plant joint name; default: equal names, else by position.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub joint_map: BTreeMap<String, String>,
    /// How each nominal joint was paired; written into the resolved scenario, ignored on
    /// input.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pairing: Vec<JointPair>,
}

impl ArmConfig {
    /// Nothing given (the resolved scenario omits the table then).
    pub fn is_empty(&self) -> bool {
        self.joints.is_empty() && self.joint_map.is_empty() && self.pairing.is_empty()
    }
}

/// One row of the joint pairing: a nominal joint, its plant joint and how they were matched
/// (`map`, `name`, `position`; `fixed` for a nominal joint not controlled).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointPair {
    pub nominal: String,
    /// Empty when the nominal joint has no plant joint.
    pub plant: String,
    pub matched: String,
    /// Whether the controllers drive it (else it is fixed in the nominal model at `value`).
    pub controlled: bool,
    /// The position an uncontrolled joint is fixed at [rad or m].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
}

/// Initial state; default: at rest at the reference's start.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialConfig {
    /// Joint positions; or give `keyframe`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub q: Vec<f64>,
    #[serde(default)]
    pub qd: Vec<f64>,
    /// Start at a keyframe of the plant's model file (e.g. "home") instead of `q`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub keyframe: Option<String>,
}

/// Metric settings.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsConfig {
    /// Length of the final window for steady-state errors [s]; default 20 % of the duration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steady_state_window: Option<f64>,
}

/// Provenance written into the resolved scenario.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    pub crate_version: String,
    pub mujoco_version: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub git_commit: Option<String>,
    pub seed: u64,
}

/// A scenario file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioConfig {
    #[serde(default)]
    pub name: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Simulated time of each run [s].
    pub duration: f64,
    /// A joint beyond this magnitude [rad or m] counts as divergence; default 3 pi.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_limit: Option<f64>,
    pub nominal: NominalConfig,
    pub plant: PlantConfig,
    #[serde(default, skip_serializing_if = "ArmConfig::is_empty")]
    pub arm: ArmConfig,
    pub reference: ReferenceConfig,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<InitialConfig>,
    #[serde(default)]
    pub metrics: MetricsConfig,
    pub controllers: Vec<ControllerConfig>,
    /// Monte-Carlo ranges (`cobot-track sweep`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweep: Option<super::sweep::SweepConfig>,
    /// Declared uncertainty ranges (`bound = "derived"`, docs/control.md#derived-bound).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<super::uncertainty::UncertaintyConfig>,
    /// Gain learning (`cobot-track learn`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learning: Option<super::learning::LearningConfig>,
    /// Filled in by `resolved()`; ignored on input.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
    /// How its model files are loaded (given by the caller, never read from the file).
    #[serde(skip)]
    pub load: super::load::LoadOptions,
}

impl ScenarioConfig {
    /// A fingerprint of the settings (FNV-1a of the TOML without provenance), to refuse
    /// resuming or merging work of a different scenario.
    pub fn fingerprint(&self) -> String {
        let mut c = self.clone();
        c.provenance = None;
        let text = toml::to_string(&c).unwrap_or_default();
        let mut h: u64 = 0xcbf29ce484222325;
        for b in text.bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x100000001b3);
        }
        format!("{h:016x}")
    }

    /// The files the scenario reads besides itself, resolved against its folder `dir`: the
    /// nominal URDF, the plant model and the gains files of PDRF controllers.
    pub(crate) fn input_files(&self, dir: &Path) -> Vec<PathBuf> {
        let mut v = vec![dir.join(&self.nominal.model), self.plant.model_path(dir)];
        for c in &self.controllers {
            if let ControllerConfig::Pdrf { gains, .. } = c {
                v.push(dir.join(gains));
            }
        }
        v
    }

    /// Reads a scenario file (a regular file of at most
    /// [`crate::util::fsguard::MAX_SCENARIO_BYTES`]). Returns the configuration and the folder it
    /// lives in.
    pub fn load(path: &Path) -> Result<(Self, PathBuf)> {
        let text = fsguard::read_input_text(path, "scenario", fsguard::MAX_SCENARIO_BYTES)?;
        let mut c = Self::parse(path, &text)?;
        if c.name.is_empty() {
            c.name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
        }
        // Paths resolve relative to the scenario file itself: through a symbolic link, the
        // folder of the file it points to (not the link's, which may hold other models).
        let real = match std::fs::symlink_metadata(path) {
            Ok(m) if m.file_type().is_symlink() => {
                std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
            }
            _ => path.to_path_buf(),
        };
        let dir = real.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok((c, dir))
    }
}

impl ScenarioConfig {
    /// Parses scenario text; `path` names it in messages (no file is read).
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        let mut c: Self = toml::from_str(text).map_err(|e| {
            if let Some(located) = super::locate::located::<Self>(path, text, &e) {
                return super::locate::plain(located);
            }
            let key = culprit_key(text, &e);
            super::locate::plain(Error::from_toml_with_key(path, text, &e, key.as_deref()))
        })?;
        if let Some(l) = c.learning.as_mut() {
            l.es.settle_bounds();
        }
        Ok(c)
    }
}

/// How serde names a TOML value in "invalid type" and "invalid value" messages.
fn unexpected(v: &toml::Value) -> Option<String> {
    Some(match v {
        toml::Value::String(s) => format!("string {s:?}"),
        toml::Value::Integer(i) => format!("integer `{i}`"),
        toml::Value::Float(f) => {
            let t = f.to_string();
            if t.contains(['.', 'e', 'E', 'N', 'i']) {
                format!("floating point `{t}`")
            } else {
                format!("floating point `{t}.0`")
            }
        }
        toml::Value::Boolean(b) => format!("boolean `{b}`"),
        _ => return None,
    })
}

/// Whether `v`, or an entry of it, is what the message `m` complains about.
fn blamed(v: &toml::Value, m: &str) -> bool {
    match v {
        toml::Value::Array(a) => a.iter().any(|x| blamed(x, m)),
        toml::Value::Table(_) => false,
        _ => unexpected(v).is_some_and(|u| {
            m.contains(&format!("invalid type: {u}"))
                || m.contains(&format!("invalid value: {u}"))
                || matches!(v, toml::Value::String(s) if m.contains(&format!("unknown variant `{s}`")))
        }),
    }
}

/// The table and key at fault (`controllers[1].kappa`) in an error that points at a
/// table's header: serde reads internally tagged tables (`[[controllers]]` by `type`) as a
/// whole, and the error then points at the header of the first table of the array and names
/// no key. Found as the one key, among the tables of that array, whose value the message
/// names.
fn culprit_key(text: &str, e: &toml::de::Error) -> Option<String> {
    let span = e.span()?;
    let (table, key) = crate::util::error::toml_location(text, span.start);
    if key.is_some() {
        return None;
    }
    let doc: toml::Table = text.parse().ok()?;
    let table = table?;
    let parts: Vec<&str> = table.split('.').collect();
    let mut cur = &doc;
    let mut prefix = Vec::new();
    for (k, part) in parts.iter().enumerate() {
        let (name, index) = match part.split_once('[') {
            Some((n, i)) => (n, Some(i.trim_end_matches(']').parse::<usize>().ok()?)),
            None => (*part, None),
        };
        let last = k + 1 == parts.len();
        match (cur.get(name)?, index) {
            (toml::Value::Table(t), None) => cur = t,
            (toml::Value::Array(a), Some(_)) if last => {
                // Every table of the array.
                let m = e.message();
                let hits: Vec<String> = a
                    .iter()
                    .enumerate()
                    .filter_map(|(i, v)| Some((i, v.as_table()?)))
                    .flat_map(|(i, t)| {
                        t.iter()
                            .filter(|(_, v)| blamed(v, m))
                            .map(move |(key, _)| format!("{name}[{i}].{key}"))
                    })
                    .collect();
                return match hits.as_slice() {
                    [one] => Some(prefixed(&prefix, one)),
                    _ => None,
                };
            }
            (toml::Value::Array(a), Some(i)) => cur = a.get(i)?.as_table()?,
            _ => return None,
        }
        prefix.push(*part);
    }
    let m = e.message();
    let hits: Vec<&String> = cur
        .iter()
        .filter(|(_, v)| blamed(v, m))
        .map(|(k, _)| k)
        .collect();
    match hits.as_slice() {
        [one] => Some(prefixed(&prefix, one)),
        _ => None,
    }
}

fn prefixed(prefix: &[&str], rest: &str) -> String {
    if prefix.is_empty() {
        rest.to_string()
    } else {
        format!("{}.{rest}", prefix.join("."))
    }
}
