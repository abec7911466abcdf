//! Tidy test (in the spirit of rust-analyzer's): the library's modules form the layers written down
//! in ARCHITECTURE.md ("Layers"), and no module reaches up. Every `crate::…` path in the code of
//! `src/` (in `use` lines, grouped `use crate::{…}` and inline paths; comments and strings are not
//! code) names a module; it must be the file's own module or one in a lower layer. Also: `anyhow`
//! only in the binary (`src/main.rs`, `src/cli/`), and the LSP types only in `src/lsp/`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The layers from ARCHITECTURE.md: the fenced block after the "## Layers" heading, one layer a
/// line, lowest first, module names separated by spaces.
fn layers() -> BTreeMap<String, usize> {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let section = text.split("\n## Layers").nth(1).expect("ARCHITECTURE.md has a '## Layers' section");
    let block = section.split("```").nth(1).expect("a fenced block in the Layers section");
    let mut out = BTreeMap::new();
    for (rank, line) in block.lines().filter(|l| !l.trim().is_empty()).enumerate() {
        for m in line.split_whitespace() {
            assert!(out.insert(m.to_string(), rank).is_none(), "{m} is in two layers");
        }
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).expect("read src") {
        let p = e.expect("dir entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out.sort();
}

/// The text with comments and string and character literals blanked (newlines kept), so only code
/// is searched.
fn code_only(src: &str) -> String {
    let c: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    let blank = |out: &mut String, ch: char| out.push(if ch == '\n' { '\n' } else { ' ' });
    while i < c.len() {
        let next = c.get(i + 1).copied();
        if c[i] == '/' && next == Some('/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c[i] == '/' && next == Some('*') {
            let mut depth = 0;
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    blank(&mut out, c[i]);
                    i += 1;
                }
            }
        } else if c[i] == 'r'
            && (next == Some('"') || next == Some('#'))
            && (i == 0 || !(c[i - 1].is_alphanumeric() || c[i - 1] == '_'))
        {
            // A raw string: r"…", r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while c.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if c.get(j) != Some(&'"') {
                out.push(c[i]);
                i += 1;
                continue;
            }
            j += 1;
            while j < c.len() && !(c[j] == '"' && (0..hashes).all(|k| c.get(j + 1 + k) == Some(&'#'))) {
                blank(&mut out, c[j]);
                j += 1;
            }
            i = j + 1 + hashes;
        } else if c[i] == '"' {
            i += 1;
            while i < c.len() && c[i] != '"' {
                if c[i] == '\\' {
                    i += 1;
                }
                if let Some(&ch) = c.get(i) {
                    blank(&mut out, ch);
                }
                i += 1;
            }
            i += 1;
        } else if c[i] == '\'' && (next == Some('\\') || c.get(i + 2) == Some(&'\'')) {
            // A character literal (a lifetime has no closing quote after one character).
            i += 1;
            while i < c.len() && c[i] != '\'' {
                if c[i] == '\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// The top-level modules a piece of code names through `crate::`.
fn crate_paths(code: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let bytes = code.as_bytes();
    let mut at = 0;
    while let Some(k) = code[at..].find("crate::") {
        let start = at + k;
        at = start + "crate::".len();
        if start > 0 && (bytes[start - 1].is_ascii_alphanumeric() || bytes[start - 1] == b'_') {
            continue; // `$crate::`, `some_crate::`
        }
        let line = code[..start].matches('\n').count() + 1;
        let rest = &code[at..];
        if let Some(group) = rest.strip_prefix('{') {
            // `crate::{a, b::c, d::{e, f}}`: the names at depth 1 that start an item.
            let mut depth = 1;
            let mut item_start = true;
            let mut name = String::new();
            for ch in group.chars() {
                match ch {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                    }
                    c if depth == 1 && item_start && (c.is_ascii_alphanumeric() || c == '_') => name.push(c),
                    c if depth == 1 => {
                        if !name.is_empty() {
                            out.push((line, std::mem::take(&mut name)));
                            item_start = false;
                        }
                        if c == ',' {
                            item_start = true;
                        }
                    }
                    _ => {}
                }
            }
            if !name.is_empty() {
                out.push((line, name));
            }
        } else {
            let name: String = rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            if !name.is_empty() {
                out.push((line, name));
            }
        }
    }
    out
}

/// The top-level module of a file under `src/` (`src/shell/obj.rs` → `shell`), or `None` for the
/// crate roots and the binary's own modules.
fn module_of(rel: &Path) -> Option<String> {
    let first = rel.components().next()?.as_os_str().to_str()?.to_string();
    match first.as_str() {
        "lib.rs" | "main.rs" | "cli" => None,
        f => Some(f.trim_end_matches(".rs").to_string()),
    }
}

#[test]
fn no_module_imports_one_above_it() {
    let layers = layers();
    let src = root().join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    // Every module the library declares has a layer.
    let lib = std::fs::read_to_string(src.join("lib.rs")).expect("lib.rs");
    for line in lib.lines() {
        if let Some(m) = line.trim().strip_prefix("pub mod ").and_then(|m| m.strip_suffix(';')) {
            assert!(layers.contains_key(m), "module `{m}` (src/lib.rs) is in no layer of ARCHITECTURE.md's Layers");
        }
    }
    let mut violations = Vec::new();
    let mut checked = 0;
    for f in &files {
        let rel = f.strip_prefix(&src).expect("under src");
        let Some(me) = module_of(rel) else { continue };
        let my_rank =
            *layers.get(&me).unwrap_or_else(|| panic!("src/{} belongs to `{me}`, which is in no layer", rel.display()));
        let code = code_only(&std::fs::read_to_string(f).expect("read source"));
        for (line, target) in crate_paths(&code) {
            checked += 1;
            if target == me || target == "self" || target == "super" {
                continue;
            }
            match layers.get(&target) {
                // Items re-exported at the crate root (`crate::LoadError`) belong to `error`.
                None if target.starts_with(|c: char| c.is_ascii_uppercase()) => {
                    if layers["error"] > my_rank {
                        violations.push(format!("src/{}:{line}: `{me}` uses crate::{target} from `error`, a higher layer", rel.display()));
                    }
                }
                None => violations.push(format!("src/{}:{line}: crate::{target} is no module with a layer", rel.display())),
                Some(&r) if r >= my_rank => violations.push(format!(
                    "src/{}:{line}: `{me}` (layer {my_rank}) uses `{target}` (layer {r}): a module may use only modules in lower layers",
                    rel.display()
                )),
                Some(_) => {}
            }
        }
    }
    assert!(checked > 100, "only {checked} crate:: paths found: the scan is broken");
    assert!(violations.is_empty(), "imports against the layers:\n{}", violations.join("\n"));
}

#[test]
fn the_scan_finds_use_lines_groups_and_inline_paths_but_not_comments() {
    let code = code_only(
        "use crate::shell::Shell;\nuse crate::{graph, proxy::{Model, x}, roles};\n// crate::daemon in a comment\nlet s = \"crate::lsp\";\nlet x = crate::geom::round6(1.0);\nlet c = '\"'; let y = crate::io::normalize(p);\n",
    );
    let names: Vec<String> = crate_paths(&code).into_iter().map(|(_, n)| n).collect();
    assert_eq!(names, ["shell", "graph", "proxy", "roles", "geom", "io"]);
}

#[test]
fn anyhow_only_in_the_binary_and_lsp_types_only_in_the_lsp_module() {
    let src = root().join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut bad = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(&src).expect("under src");
        let code = code_only(&std::fs::read_to_string(f).expect("read source"));
        let in_bin = module_of(rel).is_none() && rel != Path::new("lib.rs");
        if !in_bin && code.contains("anyhow") {
            bad.push(format!(
                "src/{}: anyhow in the library (typed errors there; anyhow only in the binary)",
                rel.display()
            ));
        }
        if module_of(rel).as_deref() != Some("lsp") && (code.contains("tower_lsp_server") || code.contains("lsp_types"))
        {
            bad.push(format!("src/{}: LSP types outside src/lsp", rel.display()));
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn the_code_map_names_every_source_file() {
    let map = std::fs::read_to_string(root().join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let src = root().join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut missing = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(root()).expect("under the root");
        let full = rel.to_string_lossy().replace('\\', "/");
        let named = map.contains(&format!("`{full}`")) || {
            // Within a folder's entry (`src/instantiate/`): the file (`placement.rs`) or, for a
            // command, its name (`inspect`).
            let dir = rel.parent().map(|d| format!("`{}/`", d.to_string_lossy())).unwrap_or_default();
            let name = rel.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let stem = name.trim_end_matches(".rs");
            map.contains(&dir) && (map.contains(&format!("`{name}`")) || map.contains(&format!("`{stem}`")))
        };
        if !named {
            missing.push(full);
        }
    }
    assert!(missing.is_empty(), "ARCHITECTURE.md's code map does not name: {}", missing.join(", "));
}
