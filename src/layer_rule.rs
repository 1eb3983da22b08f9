//! The layer rule of ARCHITECTURE.md, checked on the source: the modules of the runner's crates
//! sit in the crate their layer says, import only their own layer and those below, and neither
//! they nor the engine's top-level modules import each other in a circle.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The paths through which code names a top-level module: its own crate's, and the crates of
/// the runner by name.
const PREFIXES: [&str; 4] = [
    "crate::",
    "polydem_draw::",
    "polydem_model::",
    "polydem_runner::",
];

/// The runner's crates: source folder (from the workspace root), the files of its root that are
/// no module of a layer, and the layers its modules may sit in.
const CRATES: [(&str, &[&str], &[u32]); 4] = [
    ("crates/draw/src", &["lib"], &[0]),
    ("crates/model/src", &["lib"], &[0, 1]),
    ("crates/runner/src", &["lib"], &[2]),
    ("src", &["lib", "main", "layer_rule"], &[3]),
];

/// Top-level module → the top-level modules its code names through [`PREFIXES`] paths.
type Graph = BTreeMap<String, BTreeSet<String>>;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .expect("the source folder")
        .flatten()
        .map(|e| e.path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The top-level modules named by [`PREFIXES`] paths in `code`, comments left out (an
/// intra-doc link is not an import).
fn named_modules(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in code.lines() {
        let line = match line.find("//") {
            Some(i) => &line[..i],
            None => line,
        };
        for prefix in PREFIXES {
            named_after(line, prefix, &mut out);
        }
    }
    out
}

/// The top-level modules named by `prefix` paths in one line of code.
fn named_after(line: &str, prefix: &str, out: &mut BTreeSet<String>) {
    {
        let mut rest = line;
        while let Some(i) = rest.find(prefix) {
            if rest[..i].ends_with(|c: char| c.is_alphanumeric() || c == '_') {
                rest = &rest[i + prefix.len()..];
                continue;
            }
            rest = &rest[i + prefix.len()..];
            if let Some(group) = rest.strip_prefix('{') {
                let mut depth = 0usize;
                let mut at_item = true;
                let mut name = String::new();
                for c in group.chars() {
                    match c {
                        '{' => depth += 1,
                        '}' if depth == 0 => break,
                        '}' => depth -= 1,
                        ',' if depth == 0 => at_item = true,
                        c if at_item && (c.is_alphanumeric() || c == '_') => name.push(c),
                        _ if at_item && !name.is_empty() => {
                            out.insert(std::mem::take(&mut name));
                            at_item = false;
                        }
                        _ => {}
                    }
                }
                if !name.is_empty() {
                    out.insert(name);
                }
            } else {
                let name: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() {
                    out.insert(name);
                }
            }
        }
    }
}

/// A `use crate::{a, b::{c, d}}` spanning lines: join every statement onto one line first.
fn joined_uses(code: &str) -> String {
    let mut out = String::with_capacity(code.len());
    let mut in_use = false;
    for line in code.lines() {
        let code_part = line.split("//").next().unwrap_or("");
        in_use |= PREFIXES
            .iter()
            .any(|p| code_part.contains(&format!("use {p}{{")));
        out.push_str(code_part);
        if in_use && !code_part.contains(';') {
            out.push(' ');
        } else {
            in_use = false;
            out.push('\n');
        }
    }
    out
}

/// The import graph of the top-level modules of the crate whose source root is `src`, with the
/// crate root files left out.
fn graph(src: &Path, skip: &[&str]) -> Graph {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut g = Graph::new();
    for file in files {
        let rel = file.strip_prefix(src).expect("under src");
        let first = rel
            .components()
            .next()
            .and_then(|c| c.as_os_str().to_str())
            .expect("a file name");
        let top = first.trim_end_matches(".rs").to_owned();
        if skip.contains(&top.as_str()) {
            continue;
        }
        let code = std::fs::read_to_string(&file).expect("a source file");
        let names = named_modules(&joined_uses(&code));
        let entry = g.entry(top.clone()).or_default();
        entry.extend(names.into_iter().filter(|n| *n != top));
    }
    g
}

/// For each folder of `src`, the import graph of its files other than `mod.rs`: file → the
/// sibling files it names, as `super::sibling` or by its whole `crate::folder::sibling` path.
fn sibling_graphs(src: &Path) -> Vec<(PathBuf, Graph)> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let mut folders: BTreeMap<PathBuf, Vec<PathBuf>> = BTreeMap::new();
    for f in files {
        if f.file_name().is_some_and(|n| n != "mod.rs") {
            if let Some(dir) = f.parent() {
                folders.entry(dir.to_owned()).or_default().push(f);
            }
        }
    }
    let mut out = Vec::new();
    for (dir, files) in folders {
        let stem = |f: &Path| {
            f.file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or_default()
                .to_owned()
        };
        let names: BTreeSet<String> = files.iter().map(|f| stem(f)).collect();
        let path = dir
            .strip_prefix(src)
            .ok()
            .map(|r| {
                r.components()
                    .filter_map(|c| c.as_os_str().to_str())
                    .collect::<Vec<_>>()
                    .join("::")
            })
            .unwrap_or_default();
        let mut g = Graph::new();
        for f in &files {
            let code = std::fs::read_to_string(f).expect("a source file");
            let code = joined_uses(&code);
            let me = stem(f);
            let mut named = BTreeSet::new();
            for line in code.lines() {
                let line = line.split("//").next().unwrap_or("");
                let whole = (!path.is_empty()).then(|| format!("crate::{path}::"));
                for prefix in std::iter::once("super::".to_owned()).chain(whole) {
                    let mut rest = line;
                    while let Some(i) = rest.find(prefix.as_str()) {
                        rest = &rest[i + prefix.len()..];
                        let word: String = rest
                            .chars()
                            .take_while(|c| c.is_alphanumeric() || *c == '_')
                            .collect();
                        if names.contains(&word) && word != me {
                            named.insert(word);
                        }
                    }
                }
            }
            g.insert(me, named);
        }
        out.push((dir, g));
    }
    out
}

/// A circle of modules, if the graph has one (depth-first search, in name order).
fn circle(g: &Graph) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        g: &Graph,
        done: &mut BTreeSet<String>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == n) {
            let mut c = path[i..].to_vec();
            c.push(n.to_owned());
            return Some(c);
        }
        if done.contains(n) {
            return None;
        }
        path.push(n.to_owned());
        for m in g.get(n).into_iter().flatten() {
            if g.contains_key(m) {
                if let Some(c) = visit(m, g, done, path) {
                    return Some(c);
                }
            }
        }
        path.pop();
        done.insert(n.to_owned());
        None
    }
    let mut done = BTreeSet::new();
    g.keys()
        .find_map(|n| visit(n, g, &mut done, &mut Vec::new()))
}

/// The layers of ARCHITECTURE.md, the lines `layer N name: modules…`: module → layer number.
fn layers(architecture: &str) -> BTreeMap<String, u32> {
    let mut out = BTreeMap::new();
    for line in architecture.lines() {
        let Some((number, rest)) = line.strip_prefix("layer ").and_then(|r| r.split_once(' '))
        else {
            continue;
        };
        let (Ok(layer), Some((_, modules))) = (number.parse::<u32>(), rest.split_once(':')) else {
            continue;
        };
        for m in modules.split_whitespace() {
            assert!(
                out.insert(m.to_owned(), layer).is_none(),
                "ARCHITECTURE.md puts {m} in two layers"
            );
        }
    }
    out
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn runner_imports_point_down_the_layers() {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let layer = layers(&text);
    assert!(
        layer.len() > 10,
        "the layer block of ARCHITECTURE.md was not found"
    );
    let mut g = Graph::new();
    let mut wrong = Vec::new();
    for (src, skip, allowed) in CRATES {
        let own = graph(&root().join(src), skip);
        for module in own.keys() {
            match layer.get(module) {
                None => wrong.push(format!("{src}/{module} is in no layer of ARCHITECTURE.md")),
                Some(l) if !allowed.contains(l) => wrong.push(format!(
                    "{src}/{module} is in layer {l}, which is not a layer of that crate"
                )),
                Some(_) => {}
            }
        }
        g.extend(own);
    }
    for (module, imports) in &g {
        let Some(&own) = layer.get(module) else {
            continue;
        };
        for m in imports {
            match layer.get(m) {
                Some(&l) if l > own => wrong.push(format!(
                    "{module} (layer {own}) imports {m} (layer {l}): imports point down only"
                )),
                _ => {}
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    assert_eq!(
        circle(&g),
        None,
        "the runner's modules import each other in a circle"
    );
}

#[test]
fn no_two_files_of_one_folder_import_each_other_in_a_circle() {
    let crates = CRATES.iter().map(|(src, _, _)| *src);
    for root in crates
        .chain(["crates/engine/src"])
        .map(|src| root().join(src))
    {
        for (dir, g) in sibling_graphs(&root) {
            assert_eq!(
                circle(&g),
                None,
                "the files of {} import each other in a circle",
                dir.display()
            );
        }
    }
}

#[test]
fn the_engines_modules_form_no_circle() {
    let g = graph(&root().join("crates/engine/src"), &["lib"]);
    assert!(g.contains_key("world") && g.contains_key("boundary"));
    assert_eq!(
        circle(&g),
        None,
        "the engine's modules import each other in a circle"
    );
}

#[test]
fn the_rule_sees_imports_and_circles() {
    let code = "use crate::{job::Spec, store::{Store, Row}};\nuse crate::worker;\n// crate::cli\nlet x = polydem_draw::plot::draw();\nuse polydem_model::{\n    quantity,\n};\n";
    let names = named_modules(&joined_uses(code));
    let want: BTreeSet<String> = ["job", "store", "worker", "plot", "quantity"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    assert_eq!(names, want);
    let multi = "use crate::{\n    job::Spec,\n    store::{Store, Row},\n};\n";
    assert_eq!(
        named_modules(&joined_uses(multi)),
        ["job", "store"].iter().map(|s| s.to_string()).collect()
    );
    let mut g = Graph::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("c".into());
    g.entry("c".into()).or_default();
    assert_eq!(circle(&g), None);
    g.entry("c".into()).or_default().insert("a".into());
    assert_eq!(
        circle(&g),
        Some(vec!["a".into(), "b".into(), "c".into(), "a".into()])
    );
}
