//! The recipe checker: diagnostics with stable codes (`docs/diagnostics.md`), a severity and a
//! span. Pure: the caller loads the shell and passes what the checks need (its face and edge
//! counts, or the load error), so the checker never reads a file.

use std::collections::BTreeMap;
use std::path::{Component, Path, PathBuf};

use serde::Serialize;

use super::{IdItem, ParseError, Partition, Recipe, SlotKind, Span, Spanned, Stmt, UpAxis, Which};
use crate::dataset::partition::{PartitionOptions, Partitioned};
use crate::params::{ParamTable, ValueError, nearest};
use crate::roles::RoleTable;
use crate::shell::Shell;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    Error,
    Warning,
    /// What proxybuild assumed or did on the user's behalf (e.g. the walls it subdivided).
    Info,
}

impl Severity {
    pub fn name(self) -> &'static str {
        match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
            Severity::Info => "info",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnostic {
    pub code: &'static str,
    pub severity: Severity,
    pub span: Span,
    pub message: String,
}

impl Diagnostic {
    fn error(code: &'static str, span: Span, message: impl Into<String>) -> Diagnostic {
        Diagnostic { code, severity: Severity::Error, span, message: message.into() }
    }
    fn warning(code: &'static str, span: Span, message: impl Into<String>) -> Diagnostic {
        Diagnostic { code, severity: Severity::Warning, span, message: message.into() }
    }

    /// `file:line:col: error[code]: message`, as compilers print.
    pub fn render(&self, file: &str) -> String {
        let sev = self.severity.name();
        format!("{file}:{}:{}: {sev}[{}]: {}", self.span.line, self.span.col, self.code, self.message)
    }
}

/// Every code the checker can give, for docs and tests.
pub const CODES: &[&str] = &[
    "parse-error",
    "missing-shell",
    "shell-not-found",
    "shell-unreadable",
    "unknown-object",
    "unknown-slot",
    "role-kind-mismatch",
    "unknown-role",
    "unknown-param",
    "unknown-metric",
    "bad-value",
    "param-out-of-range",
    "duplicate",
    "output-outside-workspace",
    "unknown-asset",
    "asset-role-mismatch",
    "style-unmatched",
    "include-not-found",
    "include-cycle",
    "include-outside-workspace",
];

/// Per-slot metrics a `where` selector may test (metres, degrees).
pub const METRICS: &[&str] = &["z", "z_min", "z_max", "area", "width", "height", "length", "slope"];

/// The header of a recipe: the last of each statement wins.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Header {
    pub shell: Option<Spanned<String>>,
    pub object: Option<Spanned<String>>,
    pub style: Option<Spanned<String>>,
    pub output: Option<Spanned<String>>,
    pub seed: Option<Spanned<u64>>,
    pub partition: Option<Spanned<Partition>>,
    pub up: Option<Spanned<UpAxis>>,
    pub scale: Option<Spanned<f64>>,
    pub height: Option<Spanned<f64>>,
    pub detail: Option<Spanned<crate::library::mesh::Detail>>,
}

/// A header statement given again: a warning on the new one, which wins.
fn already_set(what: &str, at: Span, prev: Span) -> Diagnostic {
    Diagnostic::warning("duplicate", at, format!("{what} is already set on line {}; this one wins", prev.line))
}

/// The scales (shell units in metres) and heights (metres) `scale` and `height` take.
pub const SCALE_RANGE: (f64, f64) = (1e-4, 1e4);
pub const HEIGHT_RANGE_M: (f64, f64) = (0.5, 1000.0);

impl Header {
    /// The shell the proxy sees: scaled as `scale` or `height` say, then cut where `partition`
    /// cuts, `base` giving the sizes the recipe does not (the style's facade rhythm; the engine
    /// and `check` both go through here, so slot ids agree).
    pub fn prepare(&self, mut shell: Shell, base: PartitionOptions) -> (Shell, Partitioned) {
        let (lo, hi) = shell.bounds();
        shell.scale(self.scale_factor(hi.z - lo.z));
        crate::dataset::partition::subdivide(shell, self.partition_options(base))
    }

    /// The factor the shell's coordinates are multiplied by: `height` (the shell's height span
    /// scaled to it) wins over `scale`; 1 without either.
    pub fn scale_factor(&self, shell_height: f64) -> f64 {
        match (&self.height, &self.scale) {
            (Some(h), _) if shell_height > 1e-9 => h.node / shell_height,
            (_, Some(s)) => s.node,
            _ => 1.0,
        }
    }

    /// The facade subdivision the recipe asks for: `None` for `partition off`, else the sizes
    /// (`base`'s where the recipe gives none, or gives one out of range).
    pub fn partition_options(&self, base: PartitionOptions) -> Option<PartitionOptions> {
        let mut o = base;
        match self.partition.as_ref().map(|p| &p.node) {
            Some(Partition::Off) => return None,
            None | Some(Partition::Auto) => {}
            Some(Partition::Sizes { storey, bay }) => {
                let within = |v: &Option<Spanned<f64>>, (lo, hi): (f64, f64)| {
                    v.as_ref().map(|v| v.node).filter(|x| (lo..=hi).contains(x))
                };
                if let Some(h) = within(storey, STOREY_RANGE_M) {
                    // The recipe's storey height wins over a storey count from the style text.
                    o.storey = h;
                    o.storeys = None;
                }
                o.bay = within(bay, BAY_RANGE_M).unwrap_or(o.bay);
            }
        }
        Some(o)
    }
}

/// The storey heights and bay widths `partition` takes (metres), as `proxybuild partition` does.
pub const STOREY_RANGE_M: (f64, f64) = (2.0, 10.0);
pub const BAY_RANGE_M: (f64, f64) = (1.0, 20.0);

/// A pin for duplicates: its slot (none for a role pin), role and parameter.
type PinKey = (Option<(SlotKind, u32)>, String, String);

/// Checks that need only the recipe, the role table and the parameter table. `dir` is the
/// recipe's folder and `workspace` the folder outputs must stay in.
pub fn check_recipe(
    recipe: &Recipe,
    parse_errors: &[ParseError],
    roles: &RoleTable,
    params: &ParamTable,
    dir: &Path,
    workspace: &Path,
) -> (Header, Vec<Diagnostic>) {
    let mut out: Vec<Diagnostic> =
        parse_errors.iter().map(|e| Diagnostic::error("parse-error", e.span, e.message.clone())).collect();
    let mut h = Header::default();
    let set = |slot: &mut Option<Spanned<String>>, v: &Spanned<String>, what: &str, out: &mut Vec<Diagnostic>| {
        if let Some(prev) = slot {
            out.push(already_set(what, v.span, prev.span));
        }
        *slot = Some(v.clone());
    };
    // Role assignments and pins seen, for duplicates: key → line.
    let mut assigned: BTreeMap<(SlotKind, u32), usize> = BTreeMap::new();
    let mut pinned: BTreeMap<PinKey, usize> = BTreeMap::new();
    for st in &recipe.statements {
        match &st.stmt {
            Stmt::Shell(s) => set(&mut h.shell, s, "shell", &mut out),
            Stmt::Object(s) => set(&mut h.object, s, "object", &mut out),
            Stmt::Style(s) => set(&mut h.style, s, "style", &mut out),
            Stmt::Output(s) => {
                set(&mut h.output, s, "output", &mut out);
                if !inside(workspace, &dir.join(&s.node)) {
                    out.push(Diagnostic::error(
                        "output-outside-workspace",
                        s.span,
                        format!(
                            "'{}' is outside the workspace {}; write it inside, e.g. \"out/building.glb\"",
                            s.node,
                            workspace.display()
                        ),
                    ));
                }
            }
            Stmt::Seed(n) => {
                if let Some(prev) = &h.seed {
                    out.push(already_set("seed", n.span, prev.span));
                }
                h.seed = Some(n.clone());
            }
            // Expanded before checking (`recipe::include`); one left here could not be read.
            Stmt::Include(_) => {}
            Stmt::Detail(d) => {
                if let Some(prev) = &h.detail {
                    out.push(already_set("detail", d.span, prev.span));
                }
                h.detail = Some(d.clone());
            }
            Stmt::Up(a) => {
                if let Some(prev) = h.up.as_ref().filter(|p| p.node != a.node) {
                    out.push(already_set("the up axis", a.span, prev.span));
                }
                h.up = Some(a.clone());
            }
            Stmt::Scale(x) | Stmt::Height(x) => {
                let (what, slot) = match &st.stmt {
                    Stmt::Scale(_) => ("scale", &mut h.scale),
                    _ => ("height", &mut h.height),
                };
                if let Some(prev) = slot.as_ref() {
                    out.push(already_set(what, x.span, prev.span));
                }
                let (lo, hi) = if what == "scale" { SCALE_RANGE } else { HEIGHT_RANGE_M };
                if (lo..=hi).contains(&x.node) {
                    *slot = Some(x.clone());
                } else {
                    out.push(Diagnostic::warning(
                        "bad-value",
                        x.span,
                        format!("{what} {} is outside {lo}..{hi}; it is ignored and the shell keeps its size", x.node),
                    ));
                }
            }
            Stmt::Partition(p) => {
                if let Some(prev) = &h.partition {
                    out.push(already_set("partition", p.span, prev.span));
                }
                if let Partition::Sizes { storey, bay } = &p.node {
                    for (what, v, (lo, hi)) in [("storey", storey, STOREY_RANGE_M), ("bay", bay, BAY_RANGE_M)] {
                        if let Some(v) = v.as_ref().filter(|v| !(lo..=hi).contains(&v.node)) {
                            out.push(Diagnostic::error(
                                "param-out-of-range",
                                v.span,
                                format!("partition {what} {} m is outside {lo}..{hi} m", v.node),
                            ));
                        }
                    }
                }
                h.partition = Some(p.clone());
            }
            Stmt::Role { selector, role } => {
                check_where(&selector.node.which, &mut out);
                let Some(kind) = role_kind(roles, &role.node) else {
                    out.push(unknown_role(roles, role, Some(selector.node.kind)));
                    continue;
                };
                if kind != selector.node.kind {
                    out.push(Diagnostic::error(
                        "role-kind-mismatch",
                        role.span,
                        format!(
                            "'{}' is an {} role; a {} takes one of {}",
                            role.node,
                            kind.name(),
                            selector.node.kind.name(),
                            role_names(roles, selector.node.kind)
                        ),
                    ));
                    continue;
                }
                for id in ids(&selector.node.which) {
                    if let Some(line) = assigned.insert((selector.node.kind, id), st.span.line) {
                        out.push(Diagnostic::warning(
                            "duplicate",
                            selector.span,
                            format!(
                                "{} {id} already has a role from line {line}; this one wins",
                                selector.node.kind.name()
                            ),
                        ));
                        break;
                    }
                }
            }
            Stmt::Asset { selector, .. } => check_where(&selector.node.which, &mut out),
            Stmt::Pin { selector, role, param, value } => {
                if let Some(s) = selector {
                    check_where(&s.node.which, &mut out);
                }
                let Some(kind) = role_kind(roles, &role.node) else {
                    out.push(unknown_role(roles, role, selector.as_ref().map(|s| s.node.kind)));
                    continue;
                };
                if let Some(s) = selector.as_ref().filter(|s| s.node.kind != kind) {
                    out.push(Diagnostic::error(
                        "role-kind-mismatch",
                        role.span,
                        format!("'{}' is an {} role, pinned on a {}", role.node, kind.name(), s.node.kind.name()),
                    ));
                    continue;
                }
                let Some(p) = params.get(&role.node, &param.node) else {
                    let names: Vec<&str> = params
                        .roles
                        .get(&role.node)
                        .map(|m| m.keys().map(String::as_str).collect())
                        .unwrap_or_default();
                    let hint = nearest(&param.node, names.iter().copied())
                        .map(|n| format!("; did you mean '{n}'?"))
                        .unwrap_or_else(|| {
                            if names.is_empty() {
                                format!("; {} has no parameters", role.node)
                            } else {
                                format!("; {} has {}", role.node, names.join(", "))
                            }
                        });
                    out.push(Diagnostic::error(
                        "unknown-param",
                        param.span,
                        format!("'{}' is not a parameter of {}{hint}", param.node, role.node),
                    ));
                    continue;
                };
                match p.check(&value.node) {
                    Ok(_) => {}
                    Err(ValueError::Bad(m)) => out.push(Diagnostic::error(
                        "bad-value",
                        value.span,
                        format!("{}.{}: {m}", role.node, param.node),
                    )),
                    Err(ValueError::OutOfRange(m)) => out.push(Diagnostic::error(
                        "param-out-of-range",
                        value.span,
                        format!("{}.{}: {m}", role.node, param.node),
                    )),
                }
                let keys: Vec<Option<(SlotKind, u32)>> = match selector {
                    None => vec![None],
                    Some(s) => ids(&s.node.which).into_iter().map(|i| Some((s.node.kind, i))).collect(),
                };
                for k in keys {
                    if let Some(line) = pinned.insert((k, role.node.clone(), param.node.clone()), st.span.line) {
                        out.push(Diagnostic::warning(
                            "duplicate",
                            param.span,
                            format!(
                                "{}.{} is already pinned here on line {line}; this one wins",
                                role.node, param.node
                            ),
                        ));
                        break;
                    }
                }
            }
        }
    }
    if h.shell.is_none() {
        out.push(Diagnostic::error(
            "missing-shell",
            Span { line: 1, col: 1, end_col: 1, start: 0, end: 0 },
            "the recipe names no shell: add `shell \"path/to/shell.obj\"`",
        ));
    }
    (h, out)
}

/// Checks against the loaded shell: every slot id must exist.
pub fn check_slots(recipe: &Recipe, faces: usize, edges: usize) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    for st in &recipe.statements {
        let sel = match &st.stmt {
            Stmt::Role { selector, .. } | Stmt::Asset { selector, .. } => selector,
            Stmt::Pin { selector: Some(s), .. } => s,
            _ => continue,
        };
        let Which::Ids(items) = &sel.node.which else { continue };
        let n = if sel.node.kind == SlotKind::Face { faces } else { edges };
        for it in items {
            let last = match it.node {
                IdItem::One(i) | IdItem::Range(_, i) => i,
            };
            if last as usize >= n {
                let kind = sel.node.kind.name();
                let have = if n == 0 {
                    format!("the shell has no {kind}s")
                } else {
                    format!("the shell has {n} {kind}s, ids 0..{}", n - 1)
                };
                out.push(Diagnostic::error("unknown-slot", it.span, format!("there is no {kind} {last}: {have}")));
            }
        }
    }
    out
}

/// A shell file with several buildings and no `object` saying which.
pub fn several_buildings(shell: &Spanned<String>, count: usize, first: Option<&str>) -> Diagnostic {
    Diagnostic::error(
        "unknown-object",
        shell.span,
        format!(
            "{} holds {count} buildings: name one with `object \"ID\"` (the first is {})",
            shell.node,
            first.unwrap_or("unnamed")
        ),
    )
}

/// The diagnostic for a shell that could not be loaded, on the statement that named it.
pub fn shell_error(err: &crate::LoadError, header: &Header) -> Diagnostic {
    use crate::LoadErrorKind as K;
    let shell_span = header.shell.as_ref().map(|s| s.span).unwrap_or_default();
    match &err.kind {
        K::Io(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Diagnostic::error("shell-not-found", shell_span, format!("{}: no such file", err.path.display()))
        }
        K::UnknownObject { .. } => {
            Diagnostic::error("unknown-object", header.object.as_ref().map_or(shell_span, |o| o.span), err.to_string())
        }
        _ => Diagnostic::error("shell-unreadable", shell_span, err.to_string()),
    }
}

fn check_where(w: &Which, out: &mut Vec<Diagnostic>) {
    if let Which::Where(conds) = w {
        for c in conds {
            if !METRICS.contains(&c.metric.node.as_str()) {
                let hint = nearest(&c.metric.node, METRICS.iter().copied())
                    .map(|n| format!("did you mean '{n}'? "))
                    .unwrap_or_default();
                out.push(Diagnostic::error(
                    "unknown-metric",
                    c.metric.span,
                    format!("'{}' is not a slot metric; {hint}metrics: {}", c.metric.node, METRICS.join(", ")),
                ));
            }
        }
    }
}

fn ids(w: &Which) -> Vec<u32> {
    let mut v = Vec::new();
    if let Which::Ids(items) = w {
        for it in items {
            match it.node {
                IdItem::One(i) => v.push(i),
                // Long ranges are checked for duplicates by their ends only.
                IdItem::Range(a, b) if b - a > 100_000 => v.extend([a, b]),
                IdItem::Range(a, b) => v.extend(a..=b),
            }
        }
    }
    v
}

fn role_kind(roles: &RoleTable, name: &str) -> Option<SlotKind> {
    if roles.face_index(name).is_some() {
        Some(SlotKind::Face)
    } else if roles.edge_index(name).is_some() {
        Some(SlotKind::Edge)
    } else {
        None
    }
}

fn role_names(roles: &RoleTable, kind: SlotKind) -> String {
    let list = if kind == SlotKind::Face { &roles.face } else { &roles.edge };
    list.iter().map(|r| r.name.as_str()).collect::<Vec<_>>().join(", ")
}

fn unknown_role(roles: &RoleTable, role: &Spanned<String>, kind: Option<SlotKind>) -> Diagnostic {
    let names: Vec<&str> = match kind {
        Some(SlotKind::Face) => roles.face.iter().map(|r| r.name.as_str()).collect(),
        Some(SlotKind::Edge) => roles.edge.iter().map(|r| r.name.as_str()).collect(),
        None => roles.face.iter().chain(&roles.edge).map(|r| r.name.as_str()).collect(),
    };
    let hint = nearest(&role.node, names.iter().copied())
        .map(|n| format!("; did you mean '{n}'?"))
        .unwrap_or_else(|| format!("; roles: {}", names.join(", ")));
    Diagnostic::error("unknown-role", role.span, format!("'{}' is not a role{hint}", role.node))
}

/// Whether `p` stays inside `root`, by path components (no file access; `..` is resolved
/// lexically).
pub fn inside(root: &Path, p: &Path) -> bool {
    let norm = |p: &Path| -> Option<PathBuf> {
        let mut out = PathBuf::new();
        for c in p.components() {
            match c {
                Component::ParentDir => {
                    if !out.pop() {
                        return None;
                    }
                }
                Component::CurDir => {}
                other => out.push(other),
            }
        }
        Some(out)
    };
    match (norm(root), norm(p)) {
        (Some(r), Some(q)) => q.starts_with(&r),
        _ => false,
    }
}

/// The style text's words the rules did not understand (`unmatched`), on the `style` line.
pub fn style_unmatched(style: &Spanned<String>, unmatched: &[String]) -> Option<Diagnostic> {
    if unmatched.is_empty() {
        return None;
    }
    let list: Vec<String> = unmatched.iter().map(|w| format!("'{w}'")).collect();
    Some(Diagnostic {
        code: "style-unmatched",
        severity: Severity::Info,
        span: style.span,
        message: format!(
            "{} matched nothing in the style rules (docs/styles.md lists the styles and words they know)",
            list.join(", ")
        ),
    })
}

/// `asset` statements against the asset library: the id exists (with a suggestion when it is a
/// typo) and serves a role of the selected kind (faces or edges).
pub fn check_assets(recipe: &Recipe, lib: &crate::library::Library, roles: &RoleTable) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    for st in &recipe.statements {
        let Stmt::Asset { selector, asset } = &st.stmt else { continue };
        match lib.get(&asset.node) {
            None => {
                let hint = crate::params::nearest(&asset.node, lib.assets.iter().map(|a| a.id.as_str()))
                    .map(|n| format!("; did you mean '{n}'?"))
                    .unwrap_or_default();
                out.push(Diagnostic::error(
                    "unknown-asset",
                    asset.span,
                    format!("no asset '{}' in the library{hint}", asset.node),
                ));
            }
            Some(a) => {
                let kind_ok = a.roles.iter().any(|r| match selector.node.kind {
                    crate::recipe::SlotKind::Face => roles.face_index(r).is_some(),
                    crate::recipe::SlotKind::Edge => roles.edge_index(r).is_some(),
                });
                if !kind_ok {
                    out.push(Diagnostic::error(
                        "asset-role-mismatch",
                        asset.span,
                        format!(
                            "asset '{}' serves {} but the selector picks {}s",
                            a.id,
                            a.roles.join(", "),
                            selector.node.kind.name()
                        ),
                    ));
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::recipe::parse;

    fn diags(text: &str) -> Vec<Diagnostic> {
        let (r, e) = parse(text);
        let (_, mut d) = check_recipe(
            &r,
            &e,
            &RoleTable::shipped(),
            &ParamTable::shipped(),
            Path::new("/ws/recipes"),
            Path::new("/ws"),
        );
        d.extend(check_slots(&r, 10, 20));
        d
    }

    /// The one diagnostic of `text` (after a valid shell line): its code, line, column and message.
    fn one(text: &str) -> Diagnostic {
        let d = diags(&format!("shell \"a.obj\"\n{text}"));
        assert_eq!(d.len(), 1, "{d:?}");
        d[0].clone()
    }

    fn at(d: &Diagnostic) -> (&'static str, usize, usize, usize) {
        (d.code, d.span.line, d.span.col, d.span.end_col)
    }

    #[test]
    fn one_test_per_code() {
        let d = one("face 3 = windo");
        assert_eq!(at(&d), ("unknown-role", 2, 10, 15));
        assert!(d.message.contains("did you mean 'window'"), "{}", d.message);
        let d = one("edge 3 = window");
        assert_eq!(at(&d), ("role-kind-mismatch", 2, 10, 16));
        let d = one("window.recess_dept_m = 0.1");
        assert_eq!(at(&d), ("unknown-param", 2, 8, 21));
        assert!(d.message.contains("did you mean 'recess_depth_m'"), "{}", d.message);
        let d = one("window.head_profile = round");
        assert_eq!(at(&d), ("bad-value", 2, 23, 28));
        let d = one("window.recess_depth_m = 0.9");
        assert_eq!(at(&d), ("param-out-of-range", 2, 25, 28));
        assert!(d.message.contains("0.05..0.4"), "{}", d.message);
        let d = one("face 12 = window");
        assert_eq!(at(&d), ("unknown-slot", 2, 6, 8));
        assert!(d.message.contains("10 faces, ids 0..9"), "{}", d.message);
        let d = one("edges 5..25 = beam");
        assert_eq!(at(&d), ("unknown-slot", 2, 7, 12));
        let d = one("faces where hieght > 3 = flat_roof");
        assert_eq!(at(&d), ("unknown-metric", 2, 13, 19));
        assert!(d.message.contains("did you mean 'height'"), "{}", d.message);
        let d = one("output \"../../elsewhere/x.glb\"");
        assert_eq!(at(&d), ("output-outside-workspace", 2, 8, 31));
        let d = one("fase 3 = window");
        assert_eq!(at(&d), ("parse-error", 2, 1, 5));
        let d = diags("seed 1\n");
        assert_eq!(at(&d[0]), ("missing-shell", 1, 1, 1));
        let d = one("face 3 = window\nface 3 = opening");
        assert_eq!((d.code, d.severity, d.span.line), ("duplicate", Severity::Warning, 3));
        assert!(d.message.contains("line 2"), "{}", d.message);
        let d = one("window.shutters = true\nwindow.shutters = false");
        assert_eq!((d.code, d.span.line), ("duplicate", 3));
    }

    #[test]
    fn a_good_recipe_is_clean() {
        let d = diags(
            "shell \"a.obj\"\nstyle \"gothic\"\noutput \"out/a.glb\"\nface 3 = window\nfaces 4..6 window.mullion_grid = [2, 3]\nedge 2 = pillar\npillar.cross_section = circular\nfaces where z_min > 3 = flat_roof\n",
        );
        assert!(d.is_empty(), "{d:?}");
    }

    #[test]
    fn paths_stay_inside_by_components() {
        assert!(inside(Path::new("/ws"), Path::new("/ws/recipes/../out/a.glb")));
        assert!(!inside(Path::new("/ws"), Path::new("/ws/recipes/../../x.glb")));
        assert!(!inside(Path::new("/ws"), Path::new("/wsx/a.glb")));
        assert!(!inside(Path::new("/ws"), Path::new("/etc/passwd")));
    }
}
