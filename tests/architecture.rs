//! The layout stays as documented: the module graph of `src/` is acyclic and layered, only
//! the plant and the renderer touch MuJoCo, no function grows past 120 lines, no file past
//! 500, no library message names a command-line flag, and the public API only shrinks.
//! (Read from the source text, so a change that breaks a rule fails here.)

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every `.rs` file under `dir`.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out.sort();
    out
}

/// The top-level module a file belongs to (`src/sim/plant/step.rs` -> `sim`).
fn module_of(file: &Path) -> String {
    let rel = file.strip_prefix(src()).unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_string()
}

/// Code lines of a file: comments and the inline test module (`#[cfg(test)] mod tests`) left
/// out.
fn code_lines(text: &str) -> Vec<&str> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, line) in lines.iter().enumerate() {
        let t = line.trim_start();
        let next = lines.get(i + 1).map(|l| l.trim_start()).unwrap_or("");
        if t == "#[cfg(test)]" && next.starts_with("mod tests") {
            break;
        }
        if !t.starts_with("//") {
            out.push(*line);
        }
    }
    out
}

/// The top-level modules a line names through `crate::`, including grouped imports
/// (`crate::{a::X, b}`).
fn named_modules(line: &str) -> Vec<String> {
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect()
    };
    let mut out = Vec::new();
    for (i, _) in line.match_indices("crate::") {
        let rest = &line[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0;
            let mut start = true;
            for (k, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        start = true;
                        continue;
                    }
                    _ => {}
                }
                if start && depth == 0 && !c.is_whitespace() {
                    out.push(ident(&group[k..]));
                    start = false;
                }
            }
        } else {
            out.push(ident(rest));
        }
    }
    out
}

/// Top-level module -> the top-level modules it names through `crate::`.
fn module_graph() -> BTreeMap<String, BTreeSet<String>> {
    let files = rust_files(&src());
    let modules: BTreeSet<String> = files
        .iter()
        .map(|f| module_of(f))
        .filter(|m| m != "lib" && m != "main" && m != "bin")
        .collect();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &files {
        let m = module_of(f);
        if m == "lib" || m == "main" || m == "bin" {
            continue;
        }
        let text = std::fs::read_to_string(f).unwrap();
        let deps = graph.entry(m.clone()).or_default();
        for line in code_lines(&text) {
            for name in named_modules(line) {
                if modules.contains(&name) && name != m {
                    deps.insert(name);
                }
            }
        }
    }
    graph
}

fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        match state.get(n) {
            Some(2) => return None,
            Some(1) => {
                let start = path.iter().position(|p| p == n).unwrap();
                let mut cycle = path[start..].to_vec();
                cycle.push(n.to_string());
                return Some(cycle);
            }
            _ => {}
        }
        state.insert(n.to_string(), 1);
        path.push(n.to_string());
        for d in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(d, g, state, path) {
                return Some(c);
            }
        }
        path.pop();
        state.insert(n.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if let Some(c) = visit(n, graph, &mut state, &mut Vec::new()) {
            return Some(c);
        }
    }
    None
}

#[test]
fn the_module_graph_is_acyclic() {
    let g = module_graph();
    for (m, deps) in &g {
        println!(
            "{m} -> {}",
            deps.iter().cloned().collect::<Vec<_>>().join(", ")
        );
    }
    assert!(g.len() >= 10, "the graph was not read: {g:?}");
    if let Some(c) = find_cycle(&g) {
        panic!("import cycle between top-level modules: {}", c.join(" -> "));
    }
}

#[test]
fn grouped_imports_and_early_cfg_test_lines_are_read() {
    assert_eq!(
        named_modules("use crate::{scenario::Scenario, run::{A, B}, plant};"),
        ["scenario", "run", "plant"]
    );
    assert_eq!(
        named_modules("let x = crate::util::seeds::rng(1, 2);"),
        ["util"]
    );
    let text = "#[cfg(test)]\nuse x;\nuse crate::scenario::S;\n#[cfg(test)]\nmod tests {\nuse crate::study::claims;\n";
    let lines = code_lines(text);
    assert!(lines.iter().any(|l| l.contains("crate::scenario")));
    assert!(!lines.iter().any(|l| l.contains("crate::study::claims")));
}

#[test]
fn a_cycle_is_found_when_there_is_one() {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("c".into());
    g.entry("c".into()).or_default().insert("a".into());
    assert_eq!(find_cycle(&g).unwrap(), ["a", "b", "c", "a"]);
    g.get_mut("c").unwrap().clear();
    assert!(find_cycle(&g).is_none());
}

/// The layers, bottom up: each top-level folder of `src/` belongs to one, and a folder may
/// use only folders of its own layer or below (within a layer the graph is acyclic, above).
/// A file's layer is read from its path; a new folder fails here until it is placed.
const LAYERS: [(&str, &[&str]); 8] = [
    ("foundation", &["util"]),
    ("configuration", &["config"]),
    (
        "core (builds without MuJoCo)",
        &["dynamics", "reference", "control", "closed_loop", "tune"],
    ),
    ("model files", &["io"]),
    ("simulator (MuJoCo)", &["sim"]),
    ("domain", &["scenario", "learning", "sweep", "study"]),
    ("presentation", &["present"]),
    ("pipeline", &["pipeline"]),
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|(_, ms)| ms.contains(&module))
}

/// The top-level folders of `src/` (the binary's folder aside).
fn folders() -> Vec<String> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(src()).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if p.is_dir() && name != "bin" {
            out.push(name);
        }
    }
    out.sort();
    out
}

#[test]
fn the_folders_are_the_layers() {
    // Only the facade and the binary live at the top; everything else is in a layer's folder.
    for f in rust_files(&src()) {
        let rel = f.strip_prefix(src()).unwrap();
        if rel.components().count() == 1 {
            let name = rel.display().to_string();
            assert!(
                name == "lib.rs" || name == "main.rs",
                "{name} sits at the top of src/; put it in its layer's folder"
            );
        }
    }
    for m in folders() {
        assert!(
            layer_of(&m).is_some(),
            "src/{m}/ is in no layer: add it to LAYERS"
        );
    }
    let g = module_graph();
    for (m, deps) in &g {
        let lm = layer_of(m).unwrap_or_else(|| panic!("{m} is in no layer"));
        for d in deps {
            let ld = layer_of(d).unwrap_or_else(|| panic!("{d} is in no layer"));
            assert!(
                ld <= lm,
                "{m} ({}) uses {d} ({}), a layer above it",
                LAYERS[lm].0,
                LAYERS[ld].0
            );
        }
    }
    assert!(g["pipeline"].contains("scenario"));
    // The core and below use nothing that needs MuJoCo.
    for f in rust_files(&src()) {
        let m = module_of(&f);
        if layer_of(&m).is_none_or(|l| l > 2) {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        for l in code_lines(&text) {
            for gated in ["MujocoPlant", "MujocoReference", "mujoco_rs", "crate::sim"] {
                assert!(
                    !l.contains(gated),
                    "{} (core) uses {gated}: {l}",
                    f.display()
                );
            }
        }
    }
}

#[test]
fn the_lib_doc_shows_every_folder() {
    let lib = std::fs::read_to_string(src().join("lib.rs")).unwrap();
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    for m in folders() {
        let entry = format!("{m}/");
        assert!(lib.contains(&entry), "the lib.rs doc does not show {entry}");
        assert!(
            readme.contains(&entry),
            "the README's map does not show {entry}"
        );
    }
}

#[test]
fn only_the_simulator_touches_mujoco() {
    let mut touching = Vec::new();
    for f in rust_files(&src()) {
        let text = std::fs::read_to_string(&f).unwrap();
        if code_lines(&text).iter().any(|l| l.contains("mujoco_rs")) {
            touching.push(f.strip_prefix(src()).unwrap().display().to_string());
        }
    }
    assert!(!touching.is_empty());
    for f in &touching {
        assert!(
            f.starts_with("sim/"),
            "{f} imports mujoco_rs (only src/sim/ may)"
        );
    }
}

/// (file, first line, length) of every function longer than `max` lines.
fn long_functions(max: usize) -> Vec<(String, usize, usize)> {
    let mut out = Vec::new();
    for f in rust_files(&src()) {
        let text = std::fs::read_to_string(&f).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            let t = line.trim_start();
            let is_fn = t.split("fn ").next().is_some_and(|head| {
                t.contains("fn ")
                    && head.split_whitespace().all(|w| {
                        [
                            "pub",
                            "pub(crate)",
                            "pub(super)",
                            "const",
                            "unsafe",
                            "async",
                            "extern",
                        ]
                        .contains(&w)
                    })
            });
            if !is_fn || t.ends_with(';') {
                continue;
            }
            // rustfmt closes a function body at the indentation of its `fn` line.
            let indent = &line[..line.len() - t.len()];
            let close = format!("{indent}}}");
            if let Some(end) = lines[i + 1..].iter().position(|l| *l == close) {
                let len = end + 2;
                if len > max {
                    let name = f.strip_prefix(src()).unwrap().display().to_string();
                    out.push((name, i + 1, len));
                }
            }
        }
    }
    out
}

#[test]
fn no_function_is_longer_than_120_lines() {
    let long = long_functions(120);
    assert!(long.is_empty(), "functions over 120 lines: {long:?}");
    // The measure itself works: some functions are longer than 40 lines.
    assert!(!long_functions(40).is_empty());
}

/// Source lines of a file, the inline test module (`#[cfg(test)] mod tests`) left out.
fn lines_without_tests(text: &str) -> usize {
    let lines: Vec<&str> = text.lines().collect();
    for (i, line) in lines.iter().enumerate() {
        let next = lines.get(i + 1).map(|l| l.trim_start()).unwrap_or("");
        if line.trim_start() == "#[cfg(test)]" && next.starts_with("mod tests") {
            return i;
        }
    }
    lines.len()
}

/// Every source file of the library and the binary is at most 500 lines, its test module
/// aside: a file that grows past it is split by concern.
#[test]
fn no_source_file_is_longer_than_500_lines() {
    let mut long = Vec::new();
    let mut counted = 0;
    for f in rust_files(&src()) {
        let name = f.strip_prefix(src()).unwrap().display().to_string();
        let n = lines_without_tests(&std::fs::read_to_string(&f).unwrap());
        counted += 1;
        if n > 500 {
            long.push(format!("{name}: {n} lines"));
        }
    }
    assert!(counted > 100, "only {counted} files read under src/");
    assert!(long.is_empty(), "split by concern: {long:?}");
}

/// The string literals of a Rust source text, each with its line: comments, char literals
/// and lifetimes skipped, escapes kept as written, raw strings (`r#"..."#`) read whole.
fn string_literals(text: &str) -> Vec<(usize, String)> {
    let c: Vec<char> = text.chars().collect();
    let mut out = Vec::new();
    let (mut i, mut line) = (0, 1);
    while i < c.len() {
        match c[i] {
            '\n' => line += 1,
            '/' if c.get(i + 1) == Some(&'/') => {
                while i < c.len() && c[i] != '\n' {
                    i += 1;
                }
                continue;
            }
            '/' if c.get(i + 1) == Some(&'*') => {
                while i + 1 < c.len() && !(c[i] == '*' && c[i + 1] == '/') {
                    line += usize::from(c[i] == '\n');
                    i += 1;
                }
                i += 2;
                continue;
            }
            '\'' if c.get(i + 1) == Some(&'\\') => {
                i += 2;
                while i < c.len() && c[i] != '\'' {
                    i += 1;
                }
            }
            '\'' if c.get(i + 2) == Some(&'\'') => i += 2,
            'r' if (c.get(i + 1) == Some(&'"') || c.get(i + 1) == Some(&'#'))
                && (i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_')) =>
            {
                let mut j = i + 1;
                let mut hashes = 0;
                while c.get(j) == Some(&'#') {
                    hashes += 1;
                    j += 1;
                }
                if c.get(j) == Some(&'"') {
                    let close: String = std::iter::once('"')
                        .chain(std::iter::repeat_n('#', hashes))
                        .collect();
                    let rest: String = c[j + 1..].iter().collect();
                    let end = rest.find(&close).unwrap_or(rest.len());
                    let body = rest[..end].to_string();
                    let start = line;
                    line += body.matches('\n').count();
                    i = j + 1 + body.chars().count() + close.chars().count();
                    out.push((start, body));
                    continue;
                }
            }
            '"' => {
                let start = line;
                let mut body = String::new();
                i += 1;
                while i < c.len() && c[i] != '"' {
                    if c[i] == '\\' && i + 1 < c.len() {
                        body.push(c[i]);
                        i += 1;
                    }
                    line += usize::from(c[i] == '\n');
                    body.push(c[i]);
                    i += 1;
                }
                out.push((start, body));
            }
            _ => {}
        }
        i += 1;
    }
    out
}

/// Whether a text holds a command-line flag: `--` and a lowercase letter.
fn names_a_flag(s: &str) -> Option<String> {
    let b = s.as_bytes();
    (0..b.len().saturating_sub(2))
        .find(|&k| b[k] == b'-' && b[k + 1] == b'-' && b[k + 2].is_ascii_lowercase())
        .map(|k| {
            s[k..]
                .chars()
                .take_while(|ch| *ch == '-' || ch.is_ascii_alphanumeric())
                .collect()
        })
}

/// Literals under `src/` (the binary aside) that may hold `--x` although it is no message:
/// (file, the flag, why).
const FLAG_TEXT_ALLOWED: [(&str, &str, &str); 7] = [
    (
        "pipeline/bench.rs",
        "--no-video",
        "the benchmark runs the binary as a child process: its arguments",
    ),
    ("pipeline/bench.rs", "--force", "ditto"),
    ("pipeline/bench.rs", "--out", "ditto"),
    ("pipeline/bench.rs", "--scenarios", "ditto"),
    (
        "pipeline/heldout.rs",
        "--out",
        "a whole command line of the tool (`cobot-track run THIS_FILE --out DIR`) in the header \
         of a written scenario file: the program's usage, part of the reproduction's outputs",
    ),
    (
        "pipeline/reproduce.rs",
        "--out",
        "a whole command line (`cobot-track study --out DIR`) in the reproduction's report",
    ),
    (
        "present/tables.rs",
        "--out",
        "a whole command line (`cobot-track study --out DIR`) in the report's tables",
    ),
];

/// The text of a file before its first `#[cfg(test)]` module (tests may name flags).
fn without_test_modules(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let end = (0..lines.len())
        .find(|&i| {
            let next = lines.get(i + 1).map(|l| l.trim_start()).unwrap_or("");
            lines[i].trim_start() == "#[cfg(test)]"
                && (next.starts_with("mod ") || next.starts_with("pub(crate) mod "))
        })
        .unwrap_or(lines.len());
    lines[..end].join("\n")
}

#[test]
fn library_messages_name_no_command_line_flag() {
    let mut found = Vec::new();
    for f in rust_files(&src()) {
        let name = f.strip_prefix(src()).unwrap().display().to_string();
        if name.starts_with("bin/") || name.ends_with("tests.rs") || name.contains("/tests/") {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let code = without_test_modules(&text);
        for (line, lit) in string_literals(&code) {
            if let Some(flag) = names_a_flag(&lit) {
                if !FLAG_TEXT_ALLOWED
                    .iter()
                    .any(|(p, fl, _)| *p == name && *fl == flag)
                {
                    found.push(format!("{name}:{line}: {flag} in \"{lit}\""));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "library strings name command-line flags (name the option with util::opt::Opt; the \
         binary spells it): {found:#?}"
    );
    // The reading works: a flag in a string is found, one in a comment or a char is not.
    let sample =
        "// pass --force\nlet c = '\"'; let s = \"pass --force\"; let r = r#\"a --resume\"#;";
    let lits: Vec<String> = string_literals(sample)
        .into_iter()
        .map(|(_, s)| s)
        .collect();
    assert_eq!(lits, ["pass --force", "a --resume"]);
    assert_eq!(
        names_a_flag("x --joint-map y").as_deref(),
        Some("--joint-map")
    );
    assert_eq!(names_a_flag("a -- b --{} --1"), None);
}

/// The library's `pub` declarations (functions, types, traits, constants, modules; not
/// fields or re-exports), each as (file under src/, name). The binary is not the library.
fn public_declarations() -> Vec<(String, String)> {
    const KINDS: [&str; 9] = [
        "const fn ",
        "unsafe fn ",
        "fn ",
        "struct ",
        "enum ",
        "trait ",
        "const ",
        "type ",
        "mod ",
    ];
    let mut out = Vec::new();
    for f in rust_files(&src()) {
        let name = f.strip_prefix(src()).unwrap().display().to_string();
        if name.starts_with("bin/") {
            continue;
        }
        for line in std::fs::read_to_string(&f).unwrap().lines() {
            let Some(rest) = line.trim_start().strip_prefix("pub ") else {
                continue;
            };
            if let Some(k) = KINDS.iter().find(|k| rest.starts_with(*k)) {
                let ident: String = rest[k.len()..]
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                out.push((name.clone(), ident));
            }
        }
    }
    out
}

/// Every word of what uses the library from outside: the tests, the examples, the binary,
/// the Python front, the README and docs/.
fn words_used_outside() -> BTreeSet<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files: Vec<PathBuf> = ["tests", "examples", "src/bin", "python/src"]
        .iter()
        .flat_map(|d| rust_files(&root.join(d)))
        .collect();
    files.push(root.join("README.md"));
    for e in std::fs::read_dir(root.join("docs")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "md") {
            files.push(p);
        }
    }
    let mut words = BTreeSet::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for w in text.split(|c: char| !(c.is_alphanumeric() || c == '_')) {
            if !w.is_empty() {
                words.insert(w.to_string());
            }
        }
    }
    words
}

/// The public declarations no test, example, binary, Python front or doc names: kept public
/// because a public item's signature shows them (a config struct's field types, a trait's
/// argument types). The number may only fall: a new public item is one a user needs, named
/// by a test or a doc; anything else is `pub(crate)`.
const PUBLIC_BUT_UNNAMED: usize = 101;
/// All public declarations of the library; may only fall.
const PUBLIC_DECLARATIONS: usize = 720;

#[test]
fn the_public_api_is_what_users_name() {
    let decls = public_declarations();
    let words = words_used_outside();
    let unnamed: Vec<String> = decls
        .iter()
        .filter(|(_, n)| !words.contains(n))
        .map(|(f, n)| format!("{f}: {n}"))
        .collect();
    println!(
        "{} public declarations, {} not named outside src/",
        decls.len(),
        unnamed.len()
    );
    assert!(decls.len() > 100, "the scan found only {}", decls.len());
    assert!(
        decls.len() <= PUBLIC_DECLARATIONS,
        "{} public declarations, at most {PUBLIC_DECLARATIONS}: make what users need not \
         pub(crate)",
        decls.len()
    );
    assert!(
        unnamed.len() <= PUBLIC_BUT_UNNAMED,
        "{} public declarations nothing outside the library names (at most \
         {PUBLIC_BUT_UNNAMED}); make them pub(crate): {unnamed:?}",
        unnamed.len()
    );
}
