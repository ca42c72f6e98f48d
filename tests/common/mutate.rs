//! The fuzz mutator of the model and state-file suites: edits of a document's text (a nasty
//! value for a number, a deleted, duplicated or swapped line, a replaced byte, a renamed
//! attribute, a cut), drawn by proptest from a fixed seed, so that every run tries the same
//! documents. Each suite says what its edits draw from ([`Mutator`]).

use std::cell::RefCell;

use proptest::prelude::*;
use proptest::strategy::BoxedStrategy;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

/// One edit of a document's text.
#[derive(Debug, Clone)]
pub enum Mutation {
    /// Replace the n-th number with a nasty value.
    Number(usize, &'static str),
    /// Delete the n-th line.
    DeleteLine(usize),
    /// Duplicate the n-th line.
    DuplicateLine(usize),
    /// Replace the byte at a position with a character.
    Byte(usize, char),
    /// Rename the n-th attribute (XML).
    Attribute(usize, &'static str),
    /// Swap two lines.
    Swap(usize, usize),
    /// Cut the text at a position.
    Truncate(usize),
}

/// What a suite's edits draw from.
pub struct Mutator {
    /// The values a number is replaced with.
    pub nasty: &'static [&'static str],
    /// Numbers are drawn below this index (modulo the count in the text).
    pub numbers_below: usize,
    /// Lines and attributes are drawn below this index (modulo the count).
    pub lines_below: usize,
    /// Byte and cut positions are drawn below this position (modulo the length).
    pub bytes_below: usize,
    /// The characters a byte is replaced with.
    pub bytes: &'static [char],
    /// The names an attribute is renamed to; empty: no attribute edits.
    pub attributes: &'static [&'static str],
    /// The byte ranges of the numbers of a text.
    pub numbers: fn(&str) -> Vec<(usize, usize)>,
    /// Whether a text edited by lines ends with a newline.
    pub final_newline: bool,
}

impl Mutator {
    /// The strategy of one edit.
    pub fn mutation(&self) -> BoxedStrategy<Mutation> {
        let (lines, bytes) = (self.lines_below, self.bytes_below);
        let number = (
            0..self.numbers_below,
            prop::sample::select(self.nasty.to_vec()),
        )
            .prop_map(|(i, v)| Mutation::Number(i, v));
        let delete = (0..lines).prop_map(Mutation::DeleteLine);
        let duplicate = (0..lines).prop_map(Mutation::DuplicateLine);
        let byte = (0..bytes, prop::sample::select(self.bytes.to_vec()))
            .prop_map(|(i, c)| Mutation::Byte(i, c));
        let swap = (0..lines, 0..lines).prop_map(|(a, b)| Mutation::Swap(a, b));
        let truncate = (0..bytes).prop_map(Mutation::Truncate);
        if self.attributes.is_empty() {
            prop_oneof![number, delete, duplicate, byte, swap, truncate].boxed()
        } else {
            let attribute = (0..lines, prop::sample::select(self.attributes.to_vec()))
                .prop_map(|(i, a)| Mutation::Attribute(i, a));
            prop_oneof![number, delete, duplicate, byte, attribute, swap, truncate].boxed()
        }
    }

    /// `text` with the edit `m` applied.
    pub fn apply(&self, text: &str, m: &Mutation) -> String {
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        if lines.is_empty() {
            return text.to_string();
        }
        let n = lines.len();
        match m {
            Mutation::Number(i, v) => {
                let nums = (self.numbers)(text);
                if nums.is_empty() {
                    return text.to_string();
                }
                let (a, b) = nums[i % nums.len()];
                return format!("{}{v}{}", &text[..a], &text[b..]);
            }
            Mutation::DeleteLine(i) => {
                lines.remove(i % n);
            }
            Mutation::DuplicateLine(i) => {
                let l = lines[i % n].clone();
                lines.insert(i % n, l);
            }
            Mutation::Byte(i, c) => {
                let mut s = text.to_string();
                let pos = char_floor(&s, i % s.len().max(1));
                let len = s[pos..].chars().next().map_or(0, char::len_utf8);
                s.replace_range(pos..pos + len, &c.to_string());
                return s;
            }
            Mutation::Attribute(i, a) => {
                let at: Vec<(usize, usize)> = lines
                    .iter()
                    .enumerate()
                    .flat_map(|(k, l)| l.match_indices("=\"").map(move |(j, _)| (k, j)))
                    .collect();
                if !at.is_empty() {
                    let (k, j) = at[i % at.len()];
                    let l = &lines[k];
                    let start = l[..j].rfind(' ').map(|s| s + 1).unwrap_or(0);
                    lines[k] = format!("{}{a}{}", &l[..start], &l[j..]);
                }
            }
            Mutation::Swap(a, b) => lines.swap(a % n, b % n),
            Mutation::Truncate(i) => {
                let cut = char_floor(text, i % text.len().max(1));
                return text[..cut].to_string();
            }
        }
        if self.final_newline {
            lines.join("\n") + "\n"
        } else {
            lines.join("\n")
        }
    }

    /// Calls `f` on `cases` mutated versions of `text` (one to three edits each), the same
    /// documents on every run (a fixed seed, no failure persistence).
    pub fn for_each_mutant(&self, text: &str, cases: u32, f: impl FnMut(&str)) {
        let mut runner = TestRunner::new_with_rng(
            Config {
                cases,
                failure_persistence: None,
                ..Config::default()
            },
            TestRng::deterministic_rng(RngAlgorithm::ChaCha),
        );
        // The runner takes a `Fn`; the documents are handed over one after the other.
        let f = RefCell::new(f);
        runner
            .run(&prop::collection::vec(self.mutation(), 1..4), |muts| {
                let mut t = text.to_string();
                for m in &muts {
                    t = self.apply(&t, m);
                }
                (f.borrow_mut())(&t);
                Ok(())
            })
            .unwrap();
    }
}

/// The byte ranges of the numbers inside attribute values (XML: after `"` or a space).
pub fn attribute_numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = (b[i].is_ascii_digit() || b[i] == b'-')
            && i > 0
            && (b[i - 1] == b'"' || b[i - 1] == b' ');
        if starts {
            let j = (i + 1..b.len())
                .find(|&j| !(b[j].is_ascii_digit() || b".eE-+".contains(&b[j])))
                .unwrap_or(b.len());
            out.push((i, j));
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// The byte ranges of the numbers of a JSON, TOML or CSV text.
pub fn value_numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let num = |c: u8| c.is_ascii_digit() || b".eE-+".contains(&c);
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let delimited = i == 0 || b" ,[:=\n".contains(&b[i - 1]);
        if delimited && (b[i].is_ascii_digit() || b[i] == b'-') {
            let j = (i + 1..b.len()).find(|&j| !num(b[j])).unwrap_or(b.len());
            if text[i..j].parse::<f64>().is_ok() {
                out.push((i, j));
            }
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

/// The largest char boundary of `s` at or below `i`.
pub fn char_floor(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}
