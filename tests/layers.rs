//! The library's layers, checked from its source: a module may import only from the layers
//! listed before its own (ARCHITECTURE.md gives the reasons). A change that adds an arrow back
//! up (eval -> newton, sweep -> results, render -> sweep, ...) fails here, with the file and
//! the import named.

use std::path::{Path, PathBuf};

/// The top-level modules of `src/`, lowest first. Modules of one row are peers: they may import
/// from each other's rows before them, never from a row after them.
const LAYERS: &[&[&str]] = &[
    &["error", "observe", "bytes"],
    &["params"],
    &["linalg"],
    &["model"],
    &["hbm"],
    &["eval"],
    &["newton"],
    &["solver"],
    &["analytic"],
    &["ode"],
    &["stability"],
    &["sweep"],
    &["results"],
    &["integrate"],
    &["render"],
    &["case"],
    &["reproduce"],
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|row| row.contains(&module))
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The code of a file without its comments and without its `#[cfg(test)]` modules (tests may
/// use anything).
fn code_of(text: &str) -> String {
    let body = match text.find("#[cfg(test)]\nmod tests") {
        Some(i) => &text[..i],
        None => text,
    };
    body.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The top-level modules that `code` names as `crate::NAME`, also inside `use crate::{...}`.
fn imports(code: &str) -> Vec<String> {
    let mut found = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // use crate::{a::b, c, d::{e, f}}: the names at the group's top level.
            let mut depth = 1;
            let mut name = String::new();
            let mut at_start = true;
            for ch in group.chars() {
                match ch {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    ',' if depth == 1 => {
                        if !name.is_empty() {
                            found.push(std::mem::take(&mut name));
                        }
                        at_start = true;
                    }
                    c if depth == 1 && at_start && (c.is_alphanumeric() || c == '_') => {
                        name.push(c)
                    }
                    _ if depth == 1 && at_start && !name.is_empty() => {
                        found.push(std::mem::take(&mut name));
                        at_start = false;
                    }
                    _ => {}
                }
            }
            if !name.is_empty() {
                found.push(name);
            }
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            found.push(name);
        }
    }
    found
}

#[test]
fn no_module_imports_from_a_layer_above_its_own() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut wrong = Vec::new();
    let mut unknown = Vec::new();
    for file in &files {
        let rel = file.strip_prefix(&src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if top == "lib" || top == "main" || top == "cli" {
            continue; // the crate root and the command line sit above every layer
        }
        if top == "error" {
            // The crate's error type lifts the typed errors of the modules (`#[from]`), as
            // every layer returns it: naming them is its job, not an arrow of the data flow.
            continue;
        }
        let Some(own) = layer_of(&top) else {
            unknown.push(top);
            continue;
        };
        let code = code_of(&std::fs::read_to_string(file).unwrap());
        for imported in imports(&code) {
            if imported == top || imported == "self" || imported == "super" {
                continue;
            }
            // Re-exports of the crate root (crate::Error, crate::Result) are error's.
            if imported.chars().next().is_some_and(|c| c.is_uppercase()) {
                continue;
            }
            match layer_of(&imported) {
                Some(l) if l <= own => {}
                Some(_) => wrong.push(format!("{} imports crate::{imported}", rel.display())),
                None => unknown.push(format!("{} imports crate::{imported}", rel.display())),
            }
        }
    }
    unknown.sort();
    unknown.dedup();
    assert!(
        unknown.is_empty(),
        "modules not placed in a layer: {unknown:?}"
    );
    assert!(
        wrong.is_empty(),
        "imports from a higher layer:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn the_import_reader_finds_grouped_and_plain_imports() {
    let code = "use crate::a::{x, y};\nuse crate::{b::z, c, d::{e, f}};\nlet q = crate::g::h();";
    assert_eq!(imports(code), ["a", "b", "c", "d", "g"]);
}
