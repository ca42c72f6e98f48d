//! Fixed-length lists of numbers in the file formats, read whole. serde reads a `[f64; N]`
//! from the first N entries of a TOML list and drops the rest unread; these read the whole
//! list and refuse one of another length, so `offset = [0.1, 0, 0, 99]` is an error, not an
//! offset of `[0.1, 0, 0]`.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer};

/// Exactly `N` numbers (for `#[serde(deserialize_with = "...")]`).
pub(crate) fn exactly<'de, D: Deserializer<'de>, const N: usize>(
    d: D,
) -> Result<[f64; N], D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    <[f64; N]>::try_from(v.as_slice())
        .map_err(|_| D::Error::custom(format!("give {N} numbers; got {} numbers", v.len())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize)]
    struct T {
        #[serde(deserialize_with = "exactly")]
        v: [f64; 3],
    }

    #[test]
    fn a_list_of_another_length_is_refused_whole() {
        let ok: T = toml::from_str("v = [1, 2.5, 3]").unwrap();
        assert_eq!(ok.v, [1.0, 2.5, 3.0]);
        for (text, want) in [
            ("v = [1, 2, 3, 4]", "give 3 numbers; got 4 numbers"),
            ("v = [1, 2]", "give 3 numbers; got 2 numbers"),
            ("v = [1, 2, 3, \"x\"]", "invalid type"),
        ] {
            let e = toml::from_str::<T>(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
