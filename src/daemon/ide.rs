//! Editor features over a computed recipe: hover, completion, quick fixes, symbols, formatting
//! and the shell's location. Positions are 1-based lines and 1-based character columns (the
//! recipe's [`Span`]s); the language server converts them to the protocol's. Pure.

use std::fmt::Write;

use crate::engine::{Diag, Engine, Outcome, parse_slot};
use crate::num::Clamp;
use crate::params::{ParamKind, ParamValue};
use crate::recipe::{IdItem, SlotKind, Span, Spanned, Stmt, Value, Which};

/// A replacement of the text between two positions (line, column; end exclusive).
#[derive(Debug, Clone, PartialEq)]
pub struct Edit {
    pub from: (usize, usize),
    pub to: (usize, usize),
    pub text: String,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Fix {
    pub title: String,
    pub edits: Vec<Edit>,
    pub preferred: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ItemKind {
    Keyword,
    Role,
    Param,
    Value,
    Asset,
    Slot,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    pub label: String,
    pub kind: ItemKind,
    pub detail: String,
    /// Text inserted (the label when empty).
    pub insert: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SymbolKind {
    File,
    Object,
    Text,
    Number,
    Override,
    Asset,
    Pin,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Symbol {
    pub name: String,
    pub kind: SymbolKind,
    pub span: Span,
}

pub const KEYWORDS: &[(&str, &str)] = &[
    ("shell", "shell \"path/to/shell.obj\": the building shell (OBJ, glTF/GLB, CityJSON), relative to this file"),
    ("object", "object \"ID\": which building of a multi-building file"),
    ("style", "style \"…\": the style in words; it becomes the roles' attributes"),
    ("output", "output \"out/building.glb\": where the GLB is written (inside the workspace)"),
    ("seed", "seed N: the seed of every random choice"),
    ("up", "up y | up z (or shell \"x.obj\" up y): the shell's up axis, for OBJ files exported Y-up"),
    ("scale", "scale S: the shell's units in metres (0.01 for centimetres); the shell is scaled before anything else"),
    ("height", "height H: the shell scaled to H metres tall (for shells normalised to a unit box)"),
    (
        "detail",
        "detail low | medium | high: how much of each component is drawn (low: frames, panes and shafts for city tiles; medium, the default; high: lintels, voussoirs, tracery, panelled doors, louvred shutters, capitals by order)",
    ),
    (
        "partition",
        "partition auto | off | storey M bay M: cut coarse walls into storeys and bays with window and door faces (auto: only a shell without openings of its own); face and edge ids refer to the cut shell",
    ),
    ("face", "face N = ROLE | face N asset = \"ID\" | face N ROLE.PARAM = VALUE"),
    ("faces", "faces 10..14, 20 = ROLE | faces where z_min > 10 = ROLE"),
    ("edge", "edge N = ROLE | edge N asset = \"ID\" | edge N ROLE.PARAM = VALUE"),
    ("edges", "edges 3..9 = ROLE | edges where length > 2 = ROLE"),
];

fn keyword_doc(k: &str) -> Option<String> {
    KEYWORDS.iter().find(|w| w.0 == k).map(|w| w.1.to_string())
}

fn line_text(text: &str, line: usize) -> &str {
    let l = text.split('\n').nth(line.saturating_sub(1)).unwrap_or("");
    l.strip_suffix('\r').unwrap_or(l)
}

fn within(span: &Span, line: usize, col: usize) -> bool {
    span.line == line && span.col <= col && col <= span.end_col
}

fn kind_roles(e: &Engine, kind: SlotKind) -> Vec<&crate::roles::Role> {
    match kind {
        SlotKind::Face => e.roles.face.iter().collect(),
        SlotKind::Edge => e.roles.edge.iter().collect(),
    }
}

fn role_kind(e: &Engine, role: &str) -> Option<SlotKind> {
    if e.roles.face_index(role).is_some() {
        Some(SlotKind::Face)
    } else if e.roles.edge_index(role).is_some() {
        Some(SlotKind::Edge)
    } else {
        None
    }
}

fn fmt_value(v: &ParamValue) -> String {
    match v {
        ParamValue::Bool(b) => b.to_string(),
        ParamValue::Int(i) => i.to_string(),
        ParamValue::Number(x) => format!("{}", crate::geom::round6(*x)),
        ParamValue::IntList(l) => format!("[{}]", l.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(", ")),
        ParamValue::Text(t) => t.clone(),
    }
}

fn kind_doc(k: &ParamKind) -> String {
    match k {
        ParamKind::Enum(v) => format!("one of {}", v.join(", ")),
        ParamKind::Number { min, max } => format!("a number in [{min}, {max}]"),
        ParamKind::Int { min, max } => format!("an integer in [{min}, {max}]"),
        ParamKind::IntList { len, min, max } => format!("a list of {len} integers in [{min}, {max}]"),
        ParamKind::Bool => "true or false".into(),
        ParamKind::Colour => "a colour: a name (navy_blue), \"#rrggbb\" or none".into(),
    }
}

/// The final role of a slot in this outcome: from the attributes (active slots), else the
/// proxy's most probable role.
fn slot_role(e: &Engine, o: &Outcome, kind: SlotKind, id: usize) -> Option<String> {
    if let Some(s) = o.attrs.as_ref().and_then(|a| a.slots.iter().find(|s| s.kind == kind && s.id == id)) {
        return Some(s.role.clone());
    }
    // Not built (the recipe has an error): the last override naming the slot by id.
    let named = o.recipe.statements.iter().rev().find_map(|st| match &st.stmt {
        Stmt::Role { selector, role } if selector.node.kind == kind => match &selector.node.which {
            Which::Ids(items) => items
                .iter()
                .any(|it| match it.node {
                    IdItem::One(i) => i as usize == id,
                    IdItem::Range(a, b) => (a as usize..=b as usize).contains(&id),
                })
                .then(|| role.node.clone()),
            Which::Where(_) => None,
        },
        _ => None,
    });
    if named.is_some() {
        return named;
    }
    let l = o.loaded.as_ref()?;
    let p = match kind {
        SlotKind::Face => l.pred.face.get(id)?,
        SlotKind::Edge => l.pred.edge.get(id)?,
    };
    let i = crate::proxy::argmax(p);
    let roles = kind_roles(e, kind);
    roles.get(i).map(|r| r.name.clone())
}

/// The hover text for a slot: its predicted roles, the component built for it, θ_i and its size.
pub fn slot_doc(e: &Engine, o: &Outcome, kind: SlotKind, id: usize) -> Option<String> {
    let l = o.loaded.as_ref()?;
    let probs = match kind {
        SlotKind::Face => l.pred.face.get(id)?,
        SlotKind::Edge => l.pred.edge.get(id)?,
    };
    let roles = kind_roles(e, kind);
    let mut ranked: Vec<(usize, f32)> = probs.iter().copied().enumerate().collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let mut s = format!("**{} {id}**", kind.name());
    match kind {
        SlotKind::Face => {
            let f = &l.graph.faces[id];
            let _ = write!(
                s,
                " — {:.2} × {:.2} m, {:.2} m², normal ({:.2}, {:.2}, {:.2})",
                f.width_u, f.height_v, f.area, f.normal.x, f.normal.y, f.normal.z
            );
        }
        SlotKind::Edge => {
            let g = &l.graph.edges[id];
            let _ = write!(s, " — {:.2} m long", g.length);
        }
    }
    s += "\n\npredicted: ";
    s += &ranked
        .iter()
        .take(3)
        .filter_map(|(i, p)| roles.get(*i).map(|r| format!("{} {:.0}%", r.name, p * 100.0)))
        .collect::<Vec<_>>()
        .join(", ");
    let slot = o.attrs.as_ref().and_then(|a| a.slots.iter().find(|s| s.kind == kind && s.id == id));
    match slot {
        Some(sl) => {
            let _ = write!(s, "\n\nrole: {}{}", sl.role, if sl.overridden { " (set by the recipe)" } else { "" });
        }
        None => {
            let _ = write!(s, "\n\nrole: {} (no component)", slot_role(e, o, kind, id).unwrap_or_default());
        }
    }
    if let Some(b) = &o.building
        && let Some(rep) = b.slots.iter().find(|r| r.kind == kind && r.id == id)
    {
        let _ = write!(s, "\n\nstate: {:?}", rep.state);
        if let Some(c) = b.components.iter().find(|c| c.kind == kind && c.slot == id && c.role == rep.role) {
            let sc = &c.scored;
            let _ = write!(
                s,
                " — asset `{}`, score {:.3} (Φ_text {:.3}, Φ_geom {:.3}, Φ_param {:.3}){}",
                c.asset,
                sc.score,
                sc.phi_text,
                sc.phi_geom,
                sc.phi_param,
                if c.fallback { ", the role's fallback" } else { "" }
            );
        }
    }
    if let Some(sl) = slot {
        s += "\n\nθ_i: ";
        s += &sl.theta_i.iter().map(|(k, v)| format!("{k} = {}", fmt_value(v))).collect::<Vec<_>>().join(", ");
    }
    Some(s)
}

fn role_doc(e: &Engine, role: &str) -> Option<String> {
    let r = e.roles.face.iter().chain(&e.roles.edge).find(|r| r.name == role)?;
    let kind = role_kind(e, role)?;
    let params: Vec<String> = e.params.roles.get(role).map(|m| m.keys().cloned().collect()).unwrap_or_default();
    let assets = e.lib.for_role(role).count();
    Some(format!(
        "**{role}** ({} role, operator {:?})\n\n{}\n\nparameters: {}\n\n{assets} asset(s) serve it",
        kind.name(),
        r.operator,
        r.description,
        if params.is_empty() { "none".into() } else { params.join(", ") }
    ))
}

fn param_doc(e: &Engine, role: &str, param: &str) -> Option<String> {
    let p = e.params.get(role, param)?;
    Some(format!(
        "**{role}.{param}** — {}\n\n{}\n\ndefault: {}",
        kind_doc(&p.kind),
        p.description,
        fmt_value(&p.default)
    ))
}

fn asset_doc(e: &Engine, id: &str) -> Option<String> {
    let a = e.lib.get(id)?;
    Some(format!(
        "**{}** — {} ({})\n\n{}\n\nroles: {}; styles: {}\n\nsize {:.2} × {:.2} × {:.2} m{}",
        a.id,
        a.family,
        a.file,
        a.description,
        a.roles.join(", "),
        a.style_tags.join(", "),
        a.size[0],
        a.size[1],
        a.size[2],
        if a.default { "; the role's default" } else { "" }
    ))
}

/// The slot id under the cursor in a selector, else its first id.
fn selector_slot(sel: &Spanned<crate::recipe::Selector>, line: usize, col: usize) -> Option<(SlotKind, usize)> {
    let Which::Ids(items) = &sel.node.which else { return None };
    let pick = items.iter().find(|it| within(&it.span, line, col)).or(items.first())?;
    let id = match pick.node {
        IdItem::One(i) => i,
        IdItem::Range(a, _) => a,
    };
    Some((sel.node.kind, id as usize))
}

/// Hover at a position: the text and the span it is about.
pub fn hover(e: &Engine, o: &Outcome, line: usize, col: usize) -> Option<(Span, String)> {
    let st = o.recipe.statements.iter().find(|s| s.span.line == line && s.span.col <= col && col <= s.span.end_col)?;
    let slot_hover = |sel: &Spanned<crate::recipe::Selector>| -> Option<(Span, String)> {
        let (k, id) = selector_slot(sel, line, col)?;
        Some((sel.span, slot_doc(e, o, k, id)?))
    };
    match &st.stmt {
        Stmt::Shell(s) => {
            let l = o.loaded.as_ref();
            let counts = l
                .map(|l| {
                    let cut = match &l.partition {
                        crate::dataset::partition::Partitioned::Cut(r) => {
                            format!(" (its coarse walls cut by `partition`; {} faces in the file)", r.faces_in)
                        }
                        _ => String::new(),
                    };
                    format!(
                        "{} faces, {} edges, {} vertices{cut}",
                        l.shell.faces.len(),
                        l.shell.edges.len(),
                        l.shell.vertices.len()
                    )
                })
                .unwrap_or_else(|| "not loaded".into());
            Some((
                s.span,
                format!(
                    "**shell** `{}` — {counts}",
                    l.map(|l| l.path.display().to_string()).unwrap_or_else(|| s.node.clone())
                ),
            ))
        }
        Stmt::Style(s) => {
            let a = o.attrs.as_ref()?;
            let mut t = String::from("**style** → per role:\n");
            for (role, ra) in &a.theta_r {
                // The words that set something (style phrases, modifiers, colours), not the
                // style file's own defaults.
                let words: Vec<&str> = ra.evidence.iter().filter(|e| e.contains('"')).map(String::as_str).collect();
                let _ = write!(
                    t,
                    "\n- {role}: {} ({}){}{}",
                    ra.semantic_attributes.family,
                    ra.style,
                    if ra.active { "" } else { ", off" },
                    if words.is_empty() { String::new() } else { format!(" — {}", words.join("; ")) }
                );
            }
            if !a.unmatched.is_empty() {
                let list: Vec<String> = a.unmatched.iter().map(|w| format!("'{w}'")).collect();
                let _ = write!(t, "\n\nMatched nothing: {}", list.join(", "));
            }
            Some((s.span, t))
        }
        Stmt::Object(s) | Stmt::Output(s) | Stmt::Include(s) => Some((
            s.span,
            KEYWORDS
                .iter()
                .find(|k| st.span.col == 1 && line_text(&o.text, line).starts_with(k.0))
                .map(|k| k.1.to_string())
                .unwrap_or_default(),
        )),
        Stmt::Seed(n) => Some((n.span, "seed N: the seed of every random choice".into())),
        Stmt::Partition(p) => Some((p.span, keyword_doc("partition")?)),
        Stmt::Up(a) => Some((a.span, keyword_doc("up")?)),
        Stmt::Scale(x) => Some((x.span, keyword_doc("scale")?)),
        Stmt::Height(x) => Some((x.span, keyword_doc("height")?)),
        Stmt::Detail(d) => Some((d.span, keyword_doc("detail")?)),
        Stmt::Role { selector, role } => {
            if within(&role.span, line, col) {
                return Some((role.span, role_doc(e, &role.node)?));
            }
            slot_hover(selector)
        }
        Stmt::Asset { selector, asset } => {
            if within(&asset.span, line, col) {
                return Some((asset.span, asset_doc(e, &asset.node)?));
            }
            slot_hover(selector)
        }
        Stmt::Pin { selector, role, param, value } => {
            if within(&role.span, line, col) {
                return Some((role.span, role_doc(e, &role.node)?));
            }
            if within(&param.span, line, col) || within(&value.span, line, col) {
                let span = if within(&param.span, line, col) { param.span } else { value.span };
                return Some((span, param_doc(e, &role.node, &param.node)?));
            }
            slot_hover(selector.as_ref()?)
        }
    }
}

/// Completions for the text of a line before the cursor.
pub fn complete(e: &Engine, o: &Outcome, before: &str) -> Vec<Item> {
    let item = |label: String, kind: ItemKind, detail: String| Item { insert: label.clone(), label, kind, detail };
    let words: Vec<&str> = before.split_whitespace().collect();
    let ends_space = before.ends_with(char::is_whitespace);
    let last = if ends_space { "" } else { words.last().copied().unwrap_or("") };
    let slot_kind = |w: &str| match w {
        "face" | "faces" => Some(SlotKind::Face),
        "edge" | "edges" => Some(SlotKind::Edge),
        _ => None,
    };
    // ROLE.PARAM = |  → values
    if let Some(eq) = before.rfind('=') {
        let lhs = before[..eq].trim_end();
        let rhs = before[eq + 1..].trim_start();
        if let Some(word) = lhs.split_whitespace().last() {
            if let Some((role, param)) = word.split_once('.') {
                let Some(p) = e.params.get(role, param) else { return Vec::new() };
                let values: Vec<String> = match &p.kind {
                    ParamKind::Enum(v) => v.clone(),
                    ParamKind::Bool => vec!["true".into(), "false".into()],
                    _ => vec![fmt_value(&p.default)],
                };
                return values
                    .into_iter()
                    .map(|v| item(v, ItemKind::Value, format!("{role}.{param}: {}", kind_doc(&p.kind))))
                    .collect();
            }
            if word == "asset" {
                // Assets that can serve the slot's role (of the first id), best known first.
                let lw: Vec<&str> = lhs.split_whitespace().collect();
                let kind = lw.first().and_then(|w| slot_kind(w));
                let id = lw
                    .get(1)
                    .and_then(|w| w.split(|c: char| !c.is_ascii_digit()).next())
                    .and_then(|n| n.parse::<usize>().ok());
                let role = kind.zip(id).and_then(|(k, i)| slot_role(e, o, k, i));
                let quote = if rhs.starts_with('"') { "" } else { "\"" };
                return e
                    .lib
                    .assets
                    .iter()
                    .filter(|a| match &role {
                        Some(r) => a.roles.contains(r),
                        None => kind.is_none_or(|k| a.roles.iter().any(|r| role_kind(e, r) == Some(k))),
                    })
                    .map(|a| Item {
                        label: a.id.clone(),
                        kind: ItemKind::Asset,
                        detail: format!("{} — {}", a.roles.join(", "), a.description),
                        insert: format!("{quote}{}{quote}", a.id),
                    })
                    .collect();
            }
            if let Some(k) = lhs.split_whitespace().next().and_then(slot_kind) {
                return kind_roles(e, k)
                    .into_iter()
                    .map(|r| item(r.name.clone(), ItemKind::Role, r.description.clone()))
                    .collect();
            }
        }
        return Vec::new();
    }
    // ROLE.|  → parameters
    if let Some((role, _)) = last.split_once('.') {
        return e
            .params
            .roles
            .get(role)
            .into_iter()
            .flatten()
            .map(|(n, p)| Item {
                label: n.clone(),
                kind: ItemKind::Param,
                detail: format!("{} — {}", kind_doc(&p.kind), p.description),
                insert: n.clone(),
            })
            .collect();
    }
    let n_words = words.len() + usize::from(ends_space);
    match (words.first().copied().and_then(slot_kind), n_words) {
        // `face |` → slot ids with their predicted role.
        (Some(k), 2) => {
            let Some(l) = o.loaded.as_ref() else { return Vec::new() };
            let n = match k {
                SlotKind::Face => l.shell.faces.len(),
                SlotKind::Edge => l.shell.edges.len(),
            };
            (0..n.min(5000))
                .map(|i| {
                    item(
                        i.to_string(),
                        ItemKind::Slot,
                        format!("predicted {}", slot_role(e, o, k, i).unwrap_or_default()),
                    )
                })
                .collect()
        }
        // `face 12 |` → `=`, `asset`, pins of the slot's kind.
        (Some(k), 3) => {
            let mut v = vec![
                item("= ".into(), ItemKind::Keyword, "set the role".into()),
                item("asset = ".into(), ItemKind::Keyword, "pin an asset".into()),
            ];
            v.extend(kind_roles(e, k).into_iter().filter(|r| e.params.roles.contains_key(&r.name)).map(|r| Item {
                label: format!("{}.", r.name),
                kind: ItemKind::Role,
                detail: "pin a parameter of this slot".into(),
                insert: format!("{}.", r.name),
            }));
            v
        }
        (None, 0 | 1) => {
            let mut v: Vec<Item> =
                KEYWORDS.iter().map(|(k, d)| item(k.to_string(), ItemKind::Keyword, d.to_string())).collect();
            v.extend(e.roles.face.iter().chain(&e.roles.edge).filter(|r| e.params.roles.contains_key(&r.name)).map(
                |r| Item {
                    label: format!("{}.", r.name),
                    kind: ItemKind::Role,
                    detail: format!("pin a parameter of every {} slot", r.name),
                    insert: format!("{}.", r.name),
                },
            ));
            v
        }
        _ => Vec::new(),
    }
}

/// Quick fixes for one diagnostic of the outcome.
pub fn fixes(e: &Engine, o: &Outcome, d: &Diag) -> Vec<Fix> {
    let mut out = Vec::new();
    let span = d.span;
    let here = |text: String| Edit { from: (span.line, span.col), to: (span.line, span.end_col), text };
    let delete_line = |line: usize| Edit { from: (line, 1), to: (line + 1, 1), text: String::new() };
    // "did you mean 'X'?"
    if let Some(rest) = d.message.split("did you mean '").nth(1)
        && let Some(name) = rest.split('\'').next()
    {
        let quoted = line_text(&o.text, span.line).chars().nth(span.col - 1) == Some('"');
        out.push(Fix {
            title: format!("Change to '{name}'"),
            edits: vec![here(if quoted { format!("\"{name}\"") } else { name.to_string() })],
            preferred: true,
        });
    }
    match d.code {
        "param-out-of-range" => {
            let pin = o.recipe.statements.iter().find_map(|s| match &s.stmt {
                Stmt::Pin { role, param, value, .. } if value.span == span => {
                    Some((role.node.clone(), param.node.clone(), value.node.clone()))
                }
                _ => None,
            });
            if let Some((role, param, value)) = pin
                && let Some(text) = e.params.get(&role, &param).and_then(|p| clamp(&p.kind, &value))
            {
                out.push(Fix { title: format!("Clamp into range: {text}"), edits: vec![here(text)], preferred: true });
            }
        }
        "duplicate" => {
            if let Some(n) = d
                .message
                .split("line ")
                .nth(1)
                .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
                .and_then(|n| n.parse::<usize>().ok())
            {
                out.push(Fix {
                    title: format!("Remove the earlier statement on line {n} (this one wins)"),
                    edits: vec![delete_line(n)],
                    preferred: true,
                });
            }
            out.push(Fix {
                title: "Remove this statement".into(),
                edits: vec![delete_line(span.line)],
                preferred: false,
            });
        }
        "collision" | "infeasible-slot" | "floating-component" => {
            let Some((kind, id)) = d.slots.first().and_then(|s| parse_slot(s)) else { return out };
            let end = o.text.split('\n').count() + usize::from(!o.text.ends_with('\n'));
            let append = |line: String| {
                let sep = if o.text.is_empty() || o.text.ends_with('\n') { "" } else { "\n" };
                Edit { from: (end, 1), to: (end, 1), text: format!("{sep}{line}\n") }
            };
            let role = slot_role(e, o, kind, id).unwrap_or_default();
            if let Some(a) = e.lib.default_for(&role).map(|i| &e.lib.assets[i]) {
                out.push(Fix {
                    title: format!("Pin the fallback asset '{}' on {} {id}", a.id, kind.name()),
                    edits: vec![append(format!("{} {id} asset = \"{}\"", kind.name(), a.id))],
                    preferred: false,
                });
            }
            let none = match kind {
                SlotKind::Edge => "null",
                SlotKind::Face => "empty_wall",
            };
            out.push(Fix {
                title: format!("Set {} {id} to {none} (no component)", kind.name()),
                edits: vec![append(format!("{} {id} = {none}", kind.name()))],
                preferred: false,
            });
        }
        _ => {}
    }
    out
}

/// A value brought into a parameter's range, as recipe text.
fn clamp(kind: &ParamKind, v: &Value) -> Option<String> {
    let num = |x: f64| crate::geom::round6(x).to_string();
    match (kind, v) {
        (ParamKind::Number { min, max }, Value::Number(x)) => Some(num(x.clamped(*min, *max))),
        (ParamKind::Int { min, max }, Value::Number(x)) => Some(((x.round() as i64).clamped(*min, *max)).to_string()),
        (ParamKind::IntList { min, max, .. }, Value::List(items)) => {
            let xs: Option<Vec<String>> = items
                .iter()
                .map(|i| {
                    if let Value::Number(x) = i.node {
                        Some(((x.round() as i64).clamped(*min, *max)).to_string())
                    } else {
                        None
                    }
                })
                .collect();
            Some(format!("[{}]", xs?.join(", ")))
        }
        _ => None,
    }
}

/// One symbol per statement.
pub fn symbols(o: &Outcome) -> Vec<Symbol> {
    // The document's own statements (an `include` is one symbol, not what it brings in).
    crate::recipe::parse(&o.text)
        .0
        .statements
        .iter()
        .map(|s| {
            let kind = match &s.stmt {
                Stmt::Shell(_) | Stmt::Output(_) | Stmt::Include(_) => SymbolKind::File,
                Stmt::Object(_) => SymbolKind::Object,
                Stmt::Style(_) => SymbolKind::Text,
                Stmt::Seed(_) => SymbolKind::Number,
                Stmt::Partition(_) | Stmt::Up(_) => SymbolKind::Override,
                Stmt::Scale(_) | Stmt::Height(_) => SymbolKind::Number,
                Stmt::Detail(_) => SymbolKind::Override,
                Stmt::Role { .. } => SymbolKind::Override,
                Stmt::Asset { .. } => SymbolKind::Asset,
                Stmt::Pin { .. } => SymbolKind::Pin,
            };
            let src = o.text.get(s.span.start..s.span.end).unwrap_or("");
            Symbol { name: canonical(src), kind, span: s.span }
        })
        .collect()
}

/// The shell file a position on the `shell` line points to.
pub fn definition(o: &Outcome, line: usize) -> Option<std::path::PathBuf> {
    let sh = o.header.shell.as_ref().filter(|s| s.span.line == line)?;
    Some(crate::io::normalize(&o.path.parent().unwrap_or(std::path::Path::new(".")).join(&sh.node)))
}

/// Tokens of one statement's text: strings, words and numbers, punctuation.
fn tokens(src: &str) -> Vec<String> {
    let mut out = Vec::new();
    let cs: Vec<char> = src.chars().collect();
    let mut i = 0;
    while i < cs.len() {
        let c = cs[i];
        if c.is_whitespace() {
            i += 1;
        } else if c == '"' {
            let mut j = i + 1;
            while j < cs.len() && cs[j] != '"' {
                j += if cs[j] == '\\' { 2 } else { 1 };
            }
            let end = (j + 1).min(cs.len());
            out.push(cs[i..end].iter().collect());
            i = end;
        } else if c.is_alphanumeric() || c == '_' || (c == '-' && cs.get(i + 1).is_some_and(|d| d.is_ascii_digit())) {
            // A word, or a number (with a decimal point and an exponent).
            let number = c.is_ascii_digit() || c == '-';
            let mut j = i + 1;
            while j < cs.len() {
                let d = cs[j];
                let digit_next = cs.get(j + 1).is_some_and(|x| x.is_ascii_digit());
                let ok = d.is_alphanumeric()
                    || d == '_'
                    || (number && d == '.' && digit_next && !cs[i..j].contains(&'.'))
                    || (number && (d == '-' || d == '+') && matches!(cs[j - 1], 'e' | 'E'));
                if !ok {
                    break;
                }
                j += 1;
            }
            out.push(cs[i..j].iter().collect());
            i = j;
        } else {
            // Two-character operators first.
            let two: String = cs[i..(i + 2).min(cs.len())].iter().collect();
            if ["..", ">=", "<=", "=="].contains(&two.as_str()) {
                out.push(two);
                i += 2;
            } else {
                out.push(c.to_string());
                i += 1;
            }
        }
    }
    out
}

/// A statement's text with canonical spacing: one space between words, around `=` and
/// comparisons, after commas; none around `.` and `..`, inside brackets.
fn canonical(src: &str) -> String {
    let toks = tokens(src);
    let mut s = String::new();
    for (i, t) in toks.iter().enumerate() {
        let prev = if i > 0 { toks[i - 1].as_str() } else { "" };
        let tight = i == 0 || matches!(t.as_str(), "." | ".." | "," | "]") || matches!(prev, "." | ".." | "[");
        if !tight {
            s.push(' ');
        }
        s += t;
    }
    s
}

/// The recipe with canonical spacing: statements re-spaced (their words unchanged), comments
/// kept (two spaces before a trailing one), trailing spaces and repeated blank lines removed, one
/// final newline. Lines that do not parse are kept as they are (less trailing spaces).
pub fn format(text: &str) -> String {
    let (recipe, _) = crate::recipe::parse(text);
    let mut out: Vec<String> = Vec::new();
    for (i, raw) in text.split('\n').enumerate() {
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        let st = recipe.statements.iter().find(|s| s.span.line == i + 1);
        let formatted = match st {
            Some(st) => {
                let start = st.span.start - (text[..st.span.start].rfind('\n').map_or(0, |p| p + 1));
                let end = start + (st.span.end - st.span.start);
                let body = canonical(&line[start..end.min(line.len())]);
                let rest = line[end.min(line.len())..].trim();
                if rest.is_empty() { body } else { format!("{body}  {rest}") }
            }
            None if line.trim_start().starts_with('#') => line.trim().to_string(),
            None => line.trim_end().to_string(),
        };
        if formatted.is_empty() && out.last().is_none_or(|l| l.is_empty()) {
            continue;
        }
        out.push(formatted);
    }
    while out.last().is_some_and(|l| l.is_empty()) {
        out.pop();
    }
    if out.is_empty() {
        return String::new();
    }
    out.join("\n") + "\n"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formatting_respaces_statements_and_keeps_comments() {
        let text = "# head\n\n\nshell   \"a b.obj\"# the shell\nfaces 10 ..14 ,20=opening\nface 3 window.mullion_grid=[ 2,3 ]  \nwindow . head_profile   =   arched\nfaces where z_min>10 and area >= 2.5 = flat_roof\nedge 4 asset=\"x\"\nthis is not a statement\n\n";
        let want = "# head\n\nshell \"a b.obj\"  # the shell\nfaces 10..14, 20 = opening\nface 3 window.mullion_grid = [2, 3]\nwindow.head_profile = arched\nfaces where z_min > 10 and area >= 2.5 = flat_roof\nedge 4 asset = \"x\"\nthis is not a statement\n";
        assert_eq!(format(text), want);
        assert_eq!(format(want), want, "formatting is idempotent");
        // The formatted recipe means the same.
        assert_eq!(crate::recipe::parse(want).0.statements.len(), crate::recipe::parse(text).0.statements.len());
        assert_eq!(format("seed -1e-3\nwindow.recess_depth_m = 0.15\n"), "seed -1e-3\nwindow.recess_depth_m = 0.15\n");
    }

    #[test]
    fn clamping_keeps_values_in_range() {
        assert_eq!(clamp(&ParamKind::Number { min: 0.05, max: 0.4 }, &Value::Number(2.0)).as_deref(), Some("0.4"));
        assert_eq!(
            clamp(
                &ParamKind::IntList { len: 2, min: 1, max: 6 },
                &Value::List(vec![
                    Spanned { node: Value::Number(0.0), span: Span::default() },
                    Spanned { node: Value::Number(9.0), span: Span::default() }
                ])
            )
            .as_deref(),
            Some("[1, 6]")
        );
    }
}
