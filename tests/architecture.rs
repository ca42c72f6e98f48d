//! The layout stays as documented: the module graph of `src/` is acyclic and layered, only
//! the plant and the renderer touch MuJoCo, and no function grows past 120 lines.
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

/// The top-level module a file belongs to (`src/plant/mujoco.rs` -> `plant`).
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
        .filter(|m| m != "lib" && m != "main")
        .collect();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &files {
        let m = module_of(f);
        if m == "lib" || m == "main" {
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
    assert_eq!(named_modules("let x = crate::seeds::rng(1, 2);"), ["seeds"]);
    let text = "#[cfg(test)]\nuse x;\nuse crate::scenario::S;\n#[cfg(test)]\nmod tests {\nuse crate::claims;\n";
    let lines = code_lines(text);
    assert!(lines.iter().any(|l| l.contains("crate::scenario")));
    assert!(!lines.iter().any(|l| l.contains("crate::claims")));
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

#[test]
fn the_layers_use_only_what_is_below_them() {
    let g = module_graph();
    let foundation = ["error", "validate", "seeds", "output", "fsguard"];
    let core = [
        "config",
        "dynamics",
        "control",
        "reference",
        "run",
        "metrics",
        "stats",
        "tune",
    ];
    for m in foundation {
        let deps = &g[m];
        assert!(
            deps.iter().all(|d| foundation.contains(&d.as_str())),
            "{m} (foundation) uses {deps:?}"
        );
    }
    let config_deps = &g["config"];
    assert!(
        config_deps.iter().all(|d| foundation.contains(&d.as_str())),
        "config uses {config_deps:?}"
    );
    // The core builds without MuJoCo: it uses the foundation, the core and the plant trait.
    for m in core {
        for d in &g[m] {
            assert!(
                foundation.contains(&d.as_str()) || core.contains(&d.as_str()) || d == "plant",
                "{m} (core) uses {d}"
            );
        }
    }
    // ...and of the plant only what builds without MuJoCo.
    for f in rust_files(&src()) {
        let m = module_of(&f);
        if !core.contains(&m.as_str()) {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        for l in code_lines(&text) {
            for gated in [
                "MujocoPlant",
                "MujocoReference",
                "plant::inventory",
                "mujoco_rs",
            ] {
                assert!(
                    !l.contains(gated),
                    "{} (core) uses {gated}: {l}",
                    f.display()
                );
            }
        }
    }
    assert!(g["pipeline"].contains("scenario"));
    for m in g.keys().filter(|m| *m != "pipeline") {
        assert!(!g[m].contains("pipeline"), "{m} uses the pipeline above it");
    }
}

#[test]
fn only_the_plant_and_the_renderer_touch_mujoco() {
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
            f.starts_with("plant/") || f == "render.rs",
            "{f} imports mujoco_rs (only the plant and the renderer may)"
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
