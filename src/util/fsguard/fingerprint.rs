//! Content hashes: fingerprints of input files, and sealed state files whose edits are
//! seen.

use std::path::Path;

use super::{clip, read_input, GuardError, MAX_STATE_BYTES};
use crate::util::opt::Opt;

/// 64-bit FNV-1a, a simple stable hash for fingerprints (not for security).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Fnv64(u64);

impl Default for Fnv64 {
    fn default() -> Self {
        Fnv64(0xcbf2_9ce4_8422_2325)
    }
}

impl Fnv64 {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }

    #[cfg(test)]
    pub fn finish(&self) -> u64 {
        self.0
    }

    /// The hash as 16 hexadecimal digits.
    pub(crate) fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// A fingerprint of the contents of `files`, in the order given (each file's length, then
/// its bytes), as 16 hexadecimal digits. Paths do not enter it: moving a project keeps its
/// fingerprint, editing any byte of any file changes it. Each file is read through
/// [`read_input`] with the [`MAX_STATE_BYTES`] cap.
pub(crate) fn fingerprint_files(files: &[&Path]) -> Result<String, GuardError> {
    let mut h = Fnv64::new();
    for f in files {
        let bytes = read_input(f, "input", MAX_STATE_BYTES)?;
        h.write(&(bytes.len() as u64).to_le_bytes());
        h.write(&bytes);
    }
    Ok(h.hex())
}

/// The key of a state file's integrity hash.
pub const INTEGRITY_KEY: &str = "integrity";

/// The integrity hash of a state file's content: `fnv1a64:` and 16 hexadecimal digits over
/// the compact JSON of `v` (object keys in the order written).
fn integrity_of(v: &serde_json::Value) -> String {
    let mut h = Fnv64::new();
    h.write(serde_json::to_string(v).unwrap_or_default().as_bytes());
    format!("fnv1a64:{}", h.hex())
}

/// The JSON text of a state file the tool will read back (a checkpoint): `v` with an
/// [`INTEGRITY_KEY`] over the rest, so that [`unseal`] can tell an edited file from the one
/// written. `v` must be a JSON object.
pub fn seal(v: serde_json::Value) -> String {
    let mut v = v;
    let hash = integrity_of(&v);
    if let serde_json::Value::Object(m) = &mut v {
        m.insert(INTEGRITY_KEY.into(), serde_json::Value::String(hash));
    }
    serde_json::to_string(&v).unwrap_or_default()
}

/// The content of a sealed state file `path` (`what` names it: "learning checkpoint"),
/// the integrity key removed; refused, saying why, when it is not JSON, has no integrity
/// hash (an older version's file, or one not written by the tool) or was edited after the
/// tool wrote it. Layout alone (re-indenting) is not an edit.
pub(crate) fn unseal(path: &Path, text: &str, what: &str) -> Result<serde_json::Value, String> {
    let start_over = format!("pass {} to start over", Opt::Force);
    let mut v: serde_json::Value = serde_json::from_str(text).map_err(|e| {
        format!(
            "{}: not a {what}: {}",
            path.display(),
            clip(&e.to_string(), 200)
        )
    })?;
    let Some(m) = v.as_object_mut() else {
        return Err(format!(
            "{}: not a {what}: not a JSON object",
            path.display()
        ));
    };
    let recorded = match m.remove(INTEGRITY_KEY) {
        Some(serde_json::Value::String(s)) => s,
        Some(_) => {
            return Err(format!(
                "{}: the {what}'s {INTEGRITY_KEY} is not a string; {start_over}",
                path.display()
            ))
        }
        None => {
            return Err(format!(
                "{}: the {what} has no {INTEGRITY_KEY} hash (written by an older version of the \
                 tool, or not by it), so it cannot be checked; {start_over}",
                path.display()
            ))
        }
    };
    if integrity_of(&v) != recorded {
        return Err(format!(
            "{}: the {what} was edited since the tool wrote it (its {INTEGRITY_KEY} hash no \
             longer matches its content); {start_over}",
            path.display()
        ));
    }
    Ok(v)
}

#[cfg(test)]
mod seal_tests {
    use super::*;

    #[test]
    fn a_sealed_file_reads_back_and_an_edited_or_unsealed_one_is_refused_saying_why() {
        let p = Path::new("res.checkpoint.json");
        let v = serde_json::json!({"state": {"iteration": 6, "theta": [1.5, -2e300]}});
        let text = seal(v.clone());
        assert_eq!(unseal(p, &text, "learning checkpoint").unwrap(), v);
        // Layout is not content.
        let pretty = serde_json::to_string_pretty(
            &serde_json::from_str::<serde_json::Value>(&text).unwrap(),
        )
        .unwrap();
        assert_eq!(unseal(p, &pretty, "learning checkpoint").unwrap(), v);
        let edited = text.replace("\"iteration\":6", "\"iteration\":7");
        let e = unseal(p, &edited, "learning checkpoint").unwrap_err();
        assert!(
            e.contains(
                "res.checkpoint.json: the learning checkpoint was edited since the tool wrote it"
            ),
            "{e}"
        );
        crate::util::opt::spell_as_flags_in_tests();
        let e = unseal(p, &serde_json::to_string(&v).unwrap(), "sweep checkpoint").unwrap_err();
        assert!(
            e.contains("has no integrity hash") && e.contains("--force"),
            "{e}"
        );
        assert!(unseal(p, "[1, 2]", "sweep checkpoint")
            .unwrap_err()
            .contains("not a JSON object"));
    }
}
