//! `include "shared/style.proxy"`: the statements of another recipe file, as if written on the
//! include line (paths relative to the including file). Every span of an included statement is
//! the include statement's, so whatever is said about it lands on the line that brought it in;
//! syntax errors of the included file are reported there too, with their own file, line and
//! column. Includes nest (up to 8 deep); a cycle, a missing file and a file outside the
//! workspace are diagnostics. Pure: the caller passes how files are read and how paths are
//! judged.

use std::path::{Path, PathBuf};

use super::check::{Diagnostic, Severity};
use super::{Partition, Recipe, Selector, Span, Spanned, Statement, Stmt, Value, Which, parse};

/// How deep includes may nest.
pub const MAX_DEPTH: usize = 8;

/// What expansion needs from the outside world.
pub struct Files<'a> {
    /// The text of a file.
    pub read: &'a dyn Fn(&Path) -> std::io::Result<String>,
    /// Whether a file may be included (inside the workspace, by its real path).
    pub allowed: &'a dyn Fn(&Path) -> bool,
}

fn respan_sel(s: &mut Spanned<Selector>, span: Span) {
    s.span = span;
    if let Which::Ids(items) = &mut s.node.which {
        for it in items.iter_mut() {
            it.span = span;
        }
    }
    if let Which::Where(conds) = &mut s.node.which {
        for c in conds.iter_mut() {
            c.metric.span = span;
        }
    }
}

fn respan_value(v: &mut Spanned<Value>, span: Span) {
    v.span = span;
    if let Value::List(items) = &mut v.node {
        for it in items.iter_mut() {
            respan_value(it, span);
        }
    }
}

/// The statement with every span replaced by `span`.
fn respan(mut st: Statement, span: Span) -> Statement {
    st.span = span;
    match &mut st.stmt {
        Stmt::Shell(s) | Stmt::Object(s) | Stmt::Style(s) | Stmt::Output(s) | Stmt::Include(s) => s.span = span,
        Stmt::Seed(n) => n.span = span,
        Stmt::Up(a) => a.span = span,
        Stmt::Scale(x) | Stmt::Height(x) => x.span = span,
        Stmt::Detail(d) => d.span = span,
        Stmt::Partition(p) => {
            p.span = span;
            if let Partition::Sizes { storey, bay } = &mut p.node {
                for v in [storey, bay].into_iter().flatten() {
                    v.span = span;
                }
            }
        }
        Stmt::Role { selector, role } => {
            respan_sel(selector, span);
            role.span = span;
        }
        Stmt::Asset { selector, asset } => {
            respan_sel(selector, span);
            asset.span = span;
        }
        Stmt::Pin { selector, role, param, value } => {
            if let Some(s) = selector {
                respan_sel(s, span);
            }
            role.span = span;
            param.span = span;
            respan_value(value, span);
        }
    }
    st
}

/// What expansion gives: the recipe with its includes replaced by the included statements, the
/// diagnostics about the includes, and the files read (for watching).
pub struct Expanded {
    pub recipe: Recipe,
    pub diagnostics: Vec<Diagnostic>,
    pub files: Vec<PathBuf>,
}

/// Expands the includes of `recipe`, the text of the file at `path`.
pub fn expand(recipe: Recipe, path: &Path, files: &Files) -> Expanded {
    let mut x = Expansion { files, stack: vec![crate::io::normalize(path)], diags: Vec::new(), read: Vec::new() };
    let statements = x.expand_in(recipe.statements, path, None);
    Expanded { recipe: Recipe { statements }, diagnostics: x.diags, files: x.read }
}

/// One expansion under way: how files are read, the chain of files being expanded (for cycles),
/// the diagnostics so far and the files read.
struct Expansion<'a> {
    files: &'a Files<'a>,
    stack: Vec<PathBuf>,
    diags: Vec<Diagnostic>,
    read: Vec<PathBuf>,
}

impl Expansion<'_> {
    /// The statements of the file at `path` with its includes expanded; `at` is the outermost
    /// include line they stand on (none for the recipe itself).
    fn expand_in(&mut self, statements: Vec<Statement>, path: &Path, at: Option<Span>) -> Vec<Statement> {
        let mut out = Vec::new();
        for st in statements {
            let Stmt::Include(target) = &st.stmt else {
                out.push(match at {
                    Some(span) => respan(st, span),
                    None => st,
                });
                continue;
            };
            // Problems are reported on the outermost include line.
            let span = at.unwrap_or(st.span);
            let err =
                |code: &'static str, message: String| Diagnostic { code, severity: Severity::Error, span, message };
            let file = crate::io::normalize(&path.parent().unwrap_or(Path::new(".")).join(&target.node));
            if self.stack.contains(&file) {
                self.diags.push(err(
                    "include-cycle",
                    format!(
                        "{} includes itself (through {})",
                        file.display(),
                        self.stack.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(" → ")
                    ),
                ));
                continue;
            }
            if self.stack.len() > MAX_DEPTH {
                self.diags
                    .push(err("include-cycle", format!("includes nest deeper than {MAX_DEPTH} at {}", file.display())));
                continue;
            }
            if !(self.files.allowed)(&file) {
                self.diags.push(err(
                    "include-outside-workspace",
                    format!("{} is outside the workspace; include files from inside it", target.node),
                ));
                continue;
            }
            self.read.push(file.clone());
            let text = match (self.files.read)(&file) {
                Ok(t) => t,
                Err(e) => {
                    self.diags.push(err("include-not-found", format!("{}: {e}", target.node)));
                    continue;
                }
            };
            let (inner, errors) = parse(&text);
            for e in errors {
                self.diags.push(err(
                    "parse-error",
                    format!("in {}:{}:{}: {}", target.node, e.span.line, e.span.col, e.message),
                ));
            }
            self.stack.push(file.clone());
            out.extend(self.expand_in(inner.statements, &file, Some(span)));
            self.stack.pop();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn run(files: &[(&str, &str)], main: &str) -> (Recipe, Vec<Diagnostic>) {
        let e = run_files(files, main);
        (e.recipe, e.diagnostics)
    }

    fn run_files(files: &[(&str, &str)], main: &str) -> Expanded {
        let map: BTreeMap<PathBuf, String> = files.iter().map(|(p, t)| (PathBuf::from(p), t.to_string())).collect();
        let read = |p: &Path| {
            map.get(p).cloned().ok_or_else(|| std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"))
        };
        let allowed = |p: &Path| p.starts_with("/ws");
        let (r, _) = parse(main);
        expand(r, Path::new("/ws/house.proxy"), &Files { read: &read, allowed: &allowed })
    }

    #[test]
    fn included_statements_sit_on_the_include_line() {
        let (r, d) = run(
            &[
                (
                    "/ws/styles/timber.proxy",
                    "style \"half-timbered\"\nwindow.head_profile = arched\ninclude \"deeper.proxy\"\n",
                ),
                ("/ws/styles/deeper.proxy", "beam.width_m = 0.2\n"),
            ],
            "shell \"a.obj\"\ninclude \"styles/timber.proxy\"\nwindow.head_profile = flat\n",
        );
        assert!(d.is_empty(), "{d:?}");
        let lines: Vec<(usize, String)> =
            r.statements.iter().map(|s| (s.span.line, format!("{:?}", std::mem::discriminant(&s.stmt)))).collect();
        assert_eq!(lines.len(), 5);
        assert_eq!(lines.iter().map(|l| l.0).collect::<Vec<_>>(), vec![1, 2, 2, 2, 3], "in order, on the include line");
        assert!(matches!(&r.statements[1].stmt, Stmt::Style(s) if s.node == "half-timbered" && s.span.line == 2));
    }

    #[test]
    fn cycles_missing_files_outside_and_syntax_errors_are_reported() {
        let (_, d) = run(
            &[("/ws/a.proxy", "include \"b.proxy\"\n"), ("/ws/b.proxy", "include \"a.proxy\"\nfase 1 = window\n")],
            "include \"a.proxy\"\ninclude \"gone.proxy\"\ninclude \"../etc/x.proxy\"\n",
        );
        let got: Vec<(&str, usize)> = d.iter().map(|x| (x.code, x.span.line)).collect();
        assert_eq!(
            got,
            vec![("parse-error", 1), ("include-cycle", 1), ("include-not-found", 2), ("include-outside-workspace", 3)],
            "{d:?}"
        );
        assert!(d[0].message.starts_with("in b.proxy:2:1: unknown statement 'fase'"), "{}", d[0].message);
        assert_eq!((d[0].span.line, d[0].span.col), (1, 1), "on the outermost include statement");
        // A file including itself.
        let (_, d) = run(&[("/ws/house.proxy", "")], "include \"house.proxy\"\n");
        assert_eq!(d[0].code, "include-cycle");
    }
}
