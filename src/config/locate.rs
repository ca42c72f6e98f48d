//! Where in a TOML file a deserialisation error lies, when the parser cannot say.
//!
//! serde reads an internally tagged table (`[[controllers]]` chosen by `type`, a disturbance
//! by `kind`, `[reference]` by `type`) by buffering it whole; an error inside it then carries
//! the span of the first table of the array and no key. The entry and key at fault are found
//! here by deserialising edited copies of the document: the first prefix of the array that
//! reproduces the error names the entry, and the one key whose removal makes the error go away
//! names the key. The line reported is then that key's (or, failing that, the entry's header).

use std::path::Path;

use serde::de::DeserializeOwned;

use crate::util::error::{clip, toml_location, Error, Result};

/// Keys that choose a variant of an internally tagged table: removing one changes any error,
/// so they are blamed only when no other key is.
const TAGS: [&str; 2] = ["type", "kind"];

/// Most edited copies tried while locating one error (an array's entries plus one entry's
/// keys), so that a huge file cannot make an error slow to report.
const MAX_TRIES: usize = 512;

/// Deserialises `text` (read from `path`) as a `T`; an error names the file, line, table and
/// key at fault, the array entry included.
pub fn parse<T: DeserializeOwned>(path: &Path, text: &str) -> Result<T> {
    toml::from_str(text).map_err(|e| {
        plain(located::<T>(path, text, &e).unwrap_or_else(|| Error::from_toml(path, text, &e)))
    })
}

/// A path step: a table's key, and the entry when it holds an array of tables.
type Step = (String, Option<usize>);

/// The error `e` with its entry, key and line found, when the parser pointed at a table's
/// header without a key (`None`: the parser's location stands, or nothing better was found).
pub(crate) fn located<T: DeserializeOwned>(
    path: &Path,
    text: &str,
    e: &toml::de::Error,
) -> Option<Error> {
    let span = e.span()?;
    let (table, key) = toml_location(text, span.start);
    let mut parents = split_path(&table?)?;
    let doc: toml::Table = text.parse().ok()?;
    if let Some(k) = &key {
        // A key whose value is an inline array of tables: look inside it.
        parents.push((k.clone(), None));
    }
    let (name, _) = parents.pop()?;
    let target = e.message().to_string();
    if message_of::<T>(&doc).as_deref() != Some(target.as_str()) {
        return None;
    }
    let (doc, index) = match resolve(&doc, &parents)?.get(&name)? {
        toml::Value::Array(a) if a.iter().all(toml::Value::is_table) => {
            let (d, i) = first_failing::<T>(&doc, &parents, &name, a.len(), &target)?;
            (d, Some(i))
        }
        toml::Value::Table(_) if key.is_none() => (doc, None),
        _ => return None,
    };
    let key = culprit::<T>(&doc, &parents, &name, index, &target)?;
    let at = at_name(&parents, &name, index, key.as_deref());
    let (line, snippet) = line_of(text, &at_name(&parents, &name, index, None), key.as_deref())
        .unwrap_or_else(|| line_at(text, span.start));
    let mut message = format!(
        "{}: {}",
        clip(&at, 60),
        clip(target.replace('\n', " ").trim(), 160)
    );
    if !snippet.is_empty() {
        message = format!("{message} (at `{}`)", clip(&snippet, 60));
    }
    Some(Error::Parse {
        path: path.to_path_buf(),
        line,
        column: 1,
        message,
    })
}

/// `a.b[2].c` as `[("a", None), ("b", Some(2)), ("c", None)]`.
fn split_path(table: &str) -> Option<Vec<Step>> {
    table
        .split('.')
        .map(|part| match part.split_once('[') {
            Some((n, i)) => Some((n.to_string(), Some(i.trim_end_matches(']').parse().ok()?))),
            None => Some((part.to_string(), None)),
        })
        .collect()
}

/// The table the path leads to.
fn resolve<'a>(doc: &'a toml::Table, path: &[Step]) -> Option<&'a toml::Table> {
    let mut cur = doc;
    for (name, index) in path {
        cur = match (cur.get(name)?, index) {
            (toml::Value::Table(t), None) => t,
            (toml::Value::Array(a), Some(i)) => a.get(*i)?.as_table()?,
            _ => return None,
        };
    }
    Some(cur)
}

fn resolve_mut<'a>(doc: &'a mut toml::Table, path: &[Step]) -> Option<&'a mut toml::Table> {
    let mut cur = doc;
    for (name, index) in path {
        cur = match (cur.get_mut(name)?, index) {
            (toml::Value::Table(t), None) => t,
            (toml::Value::Array(a), Some(i)) => a.get_mut(*i)?.as_table_mut()?,
            _ => return None,
        };
    }
    Some(cur)
}

/// The document cut to the shortest prefix of the array `name` that still gives the error
/// `target`, and the index of that prefix's last entry: serde reads the entries in order and
/// stops at the first bad one.
fn first_failing<T: DeserializeOwned>(
    doc: &toml::Table,
    parents: &[Step],
    name: &str,
    len: usize,
    target: &str,
) -> Option<(toml::Table, usize)> {
    for n in 1..=len.min(MAX_TRIES) {
        let mut d = doc.clone();
        match resolve_mut(&mut d, parents)?.get_mut(name)? {
            toml::Value::Array(a) => a.truncate(n),
            _ => return None,
        }
        if message_of::<T>(&d).as_deref() == Some(target) {
            return Some((d, n - 1));
        }
    }
    None
}

/// The table at fault: entry `index` of the array `name`, or the table `name`.
fn entry_mut<'a>(
    doc: &'a mut toml::Table,
    parents: &[Step],
    name: &str,
    index: Option<usize>,
) -> Option<&'a mut toml::Table> {
    match (resolve_mut(doc, parents)?.get_mut(name)?, index) {
        (toml::Value::Array(a), Some(i)) => a.get_mut(i)?.as_table_mut(),
        (toml::Value::Table(t), None) => Some(t),
        _ => None,
    }
}

/// The one key of the table at fault whose removal makes the error `target` go away
/// (`Some(None)`: the table is at fault as a whole, a missing key say, or no one key is).
fn culprit<T: DeserializeOwned>(
    doc: &toml::Table,
    parents: &[Step],
    name: &str,
    index: Option<usize>,
    target: &str,
) -> Option<Option<String>> {
    if target.starts_with("missing field") {
        return Some(None);
    }
    let mut d = doc.clone();
    let keys: Vec<String> = entry_mut(&mut d, parents, name, index)?
        .keys()
        .take(MAX_TRIES)
        .cloned()
        .collect();
    let mut hits = Vec::new();
    for k in keys {
        let mut d = doc.clone();
        entry_mut(&mut d, parents, name, index)?.remove(&k);
        if message_of::<T>(&d).as_deref() != Some(target) {
            hits.push(k);
        }
    }
    if hits.len() > 1 {
        hits.retain(|k| !TAGS.contains(&k.as_str()));
    }
    Some(match hits.as_slice() {
        [one] => Some(one.clone()),
        _ => None,
    })
}

/// The message deserialising `doc` as a `T` gives (`None`: it deserialises).
fn message_of<T: DeserializeOwned>(doc: &toml::Table) -> Option<String> {
    toml::Value::Table(doc.clone())
        .try_into::<T>()
        .err()
        .map(|e| e.message().to_string())
}

/// `controllers[1].bound`.
fn at_name(parents: &[Step], name: &str, index: Option<usize>, key: Option<&str>) -> String {
    let mut s: Vec<String> = parents
        .iter()
        .chain(std::iter::once(&(name.to_string(), index)))
        .map(|(n, i)| match i {
            Some(i) => format!("{n}[{i}]"),
            None => n.clone(),
        })
        .collect();
    if let Some(k) = key {
        s.push(k.to_string());
    }
    s.join(".")
}

/// The line (from 1) and code of byte `at`.
fn line_at(text: &str, at: usize) -> (usize, String) {
    let at = at.min(text.len());
    let n = text.as_bytes()[..at]
        .iter()
        .filter(|b| **b == b'\n')
        .count();
    (n + 1, code(text.lines().nth(n).unwrap_or("")))
}

fn code(line: &str) -> String {
    line.split('#').next().unwrap_or("").trim().to_string()
}

/// The line of `key` in the table `want` (`controllers[1]`), of its sub-table `[want.key]`,
/// or of the table's header: one walk over the headers, counting arrays of tables as
/// [`toml_location`] does.
fn line_of(text: &str, want: &str, key: Option<&str>) -> Option<(usize, String)> {
    let mut counts: std::collections::BTreeMap<String, usize> = Default::default();
    let mut table = String::new();
    let mut header = None;
    let sub = key.map(|k| format!("{want}.{k}"));
    for (n, l) in text.lines().enumerate() {
        if let Some((name, array)) = crate::util::error::toml_header(l) {
            table = if array {
                let c = counts.entry(name.clone()).or_insert(0);
                *c += 1;
                format!("{name}[{}]", *c - 1)
            } else {
                name
            };
            if table == want && header.is_none() {
                header = Some((n + 1, code(l)));
                if key.is_none() {
                    return header;
                }
            } else if header.is_some() && Some(&table) == sub.as_ref() {
                return Some((n + 1, code(l)));
            }
            continue;
        }
        let (Some(key), true) = (key, table == want) else {
            continue;
        };
        if let Some((k, _)) = l.split_once('=') {
            let k = k.trim().trim_matches('"');
            if k == key || k.starts_with(&format!("{key}.")) {
                return Some((n + 1, code(l)));
            }
        }
    }
    header
}

/// A value as a message quotes it: `5`, `"hom"`, `a table`, clipped.
pub(crate) fn quoted(v: &toml::Value) -> String {
    match v {
        toml::Value::Table(_) => "a table".to_string(),
        toml::Value::Array(a) if a.len() > 8 => format!("a list of {}", a.len()),
        other => clip(&other.to_string(), 40),
    }
}

/// Reads a value that may take several forms (an untagged enum): the first form `pick`
/// accepts, else an error quoting the value and listing the accepted `forms`, in place of
/// serde's "data did not match any variant of untagged enum" (the key is added by
/// [`located`] or by the parser).
pub(crate) fn one_of<'de, D, T>(
    d: D,
    forms: &str,
    pick: impl FnOnce(toml::Value) -> std::result::Result<T, toml::Value>,
) -> std::result::Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
{
    use serde::de::Error as _;
    use serde::Deserialize as _;
    let v = toml::Value::deserialize(d)?;
    pick(v).map_err(|v| D::Error::custom(format!("got {}; give {forms}", quoted(&v))))
}

/// serde's words for Rust types in a message (`expected struct GainRule`, `expected f64`)
/// replaced by the TOML a user writes.
pub(crate) fn plain(e: Error) -> Error {
    let Error::Parse {
        path,
        line,
        column,
        message,
    } = e
    else {
        return e;
    };
    let mut m = message;
    while let Some(i) = m.find("expected struct ") {
        let rest = &m[i + "expected struct ".len()..];
        let end = rest
            .find(|c: char| !c.is_ascii_alphanumeric() && c != '_')
            .unwrap_or(rest.len());
        m = format!("{}expected a table{}", &m[..i], &rest[end..]);
    }
    for (rust, toml) in [
        ("expected f64", "expected a number"),
        ("expected f32", "expected a number"),
        ("expected usize", "expected a whole number >= 0"),
        ("expected u64", "expected a whole number >= 0"),
        ("expected u32", "expected a whole number >= 0"),
        ("expected a sequence", "expected a list"),
        ("expected a boolean", "expected true or false"),
    ] {
        m = m.replace(rust, toml);
    }
    Error::Parse {
        path,
        line,
        column,
        message: m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Doc {
        #[allow(dead_code)]
        items: Vec<Item>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
    enum Item {
        A {
            #[allow(dead_code)]
            x: f64,
        },
        B {
            #[allow(dead_code)]
            y: Vec<f64>,
        },
    }

    fn message(text: &str) -> String {
        parse::<Doc>(Path::new("d.toml"), text)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn errors_inside_tagged_array_entries_name_the_entry_key_and_line() {
        let ok = "[[items]]\ntype = \"a\"\nx = 1.0\n";
        let e = message(&format!("{ok}[[items]]\ntype = \"b\"\n# note\ny = 5\n"));
        assert!(
            e.starts_with("d.toml:7:1: items[1].y: invalid type: integer `5`, expected a list"),
            "{e}"
        );
        let e = message(&format!(
            "{ok}{ok}[[items]]\ntype = \"a\"\nx = 1.0\nz = 2\n"
        ));
        assert!(
            e.starts_with("d.toml:10:1: items[2].z: unknown field `z`"),
            "{e}"
        );
        let e = message(&format!("{ok}[[items]]\ntype = \"b\"\n"));
        assert!(
            e.starts_with("d.toml:4:1: items[1]: missing field `y`"),
            "{e}"
        );
    }
}
