//! From the style text to attributes (paper §3.3, appendix B): θ_r per role from an
//! [`AttributeSource`] (the offline rules by default), then θ_i per active slot from θ_r, the
//! slot's measured geometry and the recipe's overrides and pins. Pure.

pub mod llm;
pub mod proportions;
pub mod rules;
pub mod semantic;
pub mod style_by;

use std::collections::BTreeMap;

use serde::Serialize;

use crate::graph::Graph;
use crate::num::Clamp;
use crate::params::num;
use crate::params::{ParamTable, ParamValue};
use crate::proxy::Prediction;
use crate::recipe::{IdItem, Recipe, Selector, SlotKind, Stmt, Which};
use crate::roles::RoleTable;
use crate::shell::Shell;

/// The paper's `semantic_attributes`.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SemanticAttributes {
    pub family: String,
    pub materials: Vec<String>,
    pub style_tags: Vec<String>,
}

/// θ_r: the shared attributes of one role, in the paper's JSON schema (plus where they came from).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RoleAttributes {
    pub role: String,
    pub style: String,
    pub semantic_attributes: SemanticAttributes,
    pub procedural_params_theta_r: BTreeMap<String, ParamValue>,
    /// Whether slots of this role get a component (e.g. "without balconies" turns railings off).
    pub active: bool,
    /// What set what: the style's phrases, modifiers, pins.
    pub evidence: Vec<String>,
    /// The colour parameters whose value is the style file's default (not asked for): they go
    /// back to `none` when the material they were chosen for changes.
    #[serde(skip)]
    pub style_colours: std::collections::BTreeSet<String>,
}

impl RoleAttributes {
    /// After the parameters changed from `before` (by phrases or pins): an enum parameter whose
    /// values mean materials (`sloped_roof.covering = thatch`) sets the role's materials and
    /// family to its new value's, and a style colour chosen for the old material is dropped.
    pub fn materials_follow(&mut self, before: &BTreeMap<String, ParamValue>, params: &ParamTable) {
        for (name, p) in params.roles.get(&self.role).into_iter().flatten() {
            let now = self.procedural_params_theta_r.get(name);
            let (Some(ParamValue::Text(v)), false) = (now, now == before.get(name)) else { continue };
            let Some(material) = p.materials.get(v) else { continue };
            if self.semantic_attributes.materials.first() != Some(material) {
                self.semantic_attributes.materials = vec![material.clone()];
                self.semantic_attributes.family = material.clone();
                self.evidence.push(format!("materials '{material}' follow {}.{name} = {v}", self.role));
            }
            for c in std::mem::take(&mut self.style_colours) {
                self.procedural_params_theta_r.insert(c.clone(), ParamValue::Text(crate::colour::NONE.into()));
                self.evidence.push(format!("{}.{c}: the style's colour left to the new material", self.role));
            }
        }
    }
}

/// θ_i of one active slot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SlotAttributes {
    pub kind: SlotKind,
    pub id: usize,
    pub role: String,
    /// The role's probability from the proxy (1 when the recipe overrides the role).
    pub prob: f64,
    pub overridden: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub asset: Option<String>,
    pub theta_i: BTreeMap<String, ParamValue>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Attributes {
    pub style_text: String,
    pub theta_r: BTreeMap<String, RoleAttributes>,
    pub slots: Vec<SlotAttributes>,
    /// The style text's words the offline rules did not understand (empty with a language model).
    pub unmatched: Vec<String>,
}

/// Where θ_r comes from: the offline rules, or (opt-in) a language model.
pub trait AttributeSource {
    fn role_attributes(&self, style_text: &str, params: &ParamTable) -> BTreeMap<String, RoleAttributes>;
}

impl AttributeSource for rules::RuleBook {
    fn role_attributes(&self, style_text: &str, params: &ParamTable) -> BTreeMap<String, RoleAttributes> {
        self.attributes(style_text, params)
    }
}

/// A slot metric for `where` selectors (metres above the shell's lowest point, m², degrees).
pub fn metric(shell: &Shell, g: &Graph, kind: SlotKind, id: usize, name: &str) -> Option<f64> {
    let ground = g.bbox_min.z;
    match kind {
        SlotKind::Face => {
            let f = g.faces.get(id)?;
            let zs = shell.faces.get(id)?.rings.first()?.iter().map(|&v| shell.vertices[v as usize].z);
            let (lo, hi) = zs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), z| (a.min(z), b.max(z)));
            Some(match name {
                "z" => f.centre.z - ground,
                "z_min" => lo - ground,
                "z_max" => hi - ground,
                "area" => f.area,
                "width" => f.width_u,
                "height" => f.height_v,
                "slope" => f.normal.z.abs().clamped(0.0, 1.0).acos().to_degrees(),
                _ => return None,
            })
        }
        SlotKind::Edge => {
            let e = g.edges.get(id)?;
            Some(match name {
                "z" => (e.a.z + e.b.z) / 2.0 - ground,
                "z_min" => e.a.z.min(e.b.z) - ground,
                "z_max" => e.a.z.max(e.b.z) - ground,
                "length" => e.length,
                "slope" => e.direction.z.abs().clamped(0.0, 1.0).asin().to_degrees(),
                _ => return None,
            })
        }
    }
}

/// The slot ids a selector picks (ids past the end are left out; the checker reports them).
pub fn select(sel: &Selector, shell: &Shell, g: &Graph) -> Vec<usize> {
    let n = if sel.kind == SlotKind::Face { g.faces.len() } else { g.edges.len() };
    match &sel.which {
        Which::Ids(items) => {
            let mut v = Vec::new();
            for it in items {
                let (a, b) = match it.node {
                    IdItem::One(i) => (i, i),
                    IdItem::Range(a, b) => (a, b),
                };
                v.extend((a as usize..=(b as usize).min(n.saturating_sub(1))).filter(|&i| i < n));
            }
            v
        }
        Which::Where(conds) => (0..n)
            .filter(|&i| {
                conds
                    .iter()
                    .all(|c| metric(shell, g, sel.kind, i, &c.metric.node).is_some_and(|m| c.cmp.holds(m, c.value)))
            })
            .collect(),
    }
}

/// A shell with its face–edge graph and the proxy predicted on it: what a recipe's attributes
/// are resolved over.
#[derive(Clone, Copy)]
pub struct Proxied<'a> {
    pub shell: &'a Shell,
    pub graph: &'a Graph,
    pub pred: &'a Prediction,
}

/// θ_r with the recipe's role pins, then θ_i for every active slot.
pub fn resolve(
    recipe: &Recipe,
    proxied: Proxied,
    roles: &RoleTable,
    params: &ParamTable,
    mut theta_r: BTreeMap<String, RoleAttributes>,
    style_text: &str,
) -> Attributes {
    let Proxied { shell, graph: g, pred } = proxied;
    let before: BTreeMap<String, BTreeMap<String, ParamValue>> =
        theta_r.iter().map(|(r, a)| (r.clone(), a.procedural_params_theta_r.clone())).collect();
    // Slot roles: the proxy's argmax, then the recipe's overrides in order.
    let mut face_role: Vec<(usize, f64, bool)> = pred
        .face
        .iter()
        .map(|p| {
            let r = crate::proxy::argmax(p);
            (r, f64::from(p[r]), false)
        })
        .collect();
    let mut edge_role: Vec<(usize, f64, bool)> = pred
        .edge
        .iter()
        .map(|p| {
            let r = crate::proxy::argmax(p);
            (r, f64::from(p[r]), false)
        })
        .collect();
    let mut slot_pins: BTreeMap<(SlotKind, usize), BTreeMap<String, ParamValue>> = BTreeMap::new();
    let mut assets: BTreeMap<(SlotKind, usize), String> = BTreeMap::new();
    for st in &recipe.statements {
        match &st.stmt {
            Stmt::Role { selector, role } => {
                let (table, idx) = match selector.node.kind {
                    SlotKind::Face => (&mut face_role, roles.face_index(&role.node)),
                    SlotKind::Edge => (&mut edge_role, roles.edge_index(&role.node)),
                };
                let Some(r) = idx else { continue };
                for i in select(&selector.node, shell, g) {
                    if let Some(slot) = table.get_mut(i) {
                        *slot = (r, 1.0, true);
                    }
                }
            }
            Stmt::Pin { selector: None, role, param, value } => {
                let Some(v) = params.get(&role.node, &param.node).and_then(|p| p.check(&value.node).ok()) else {
                    continue;
                };
                if let Some(ra) = theta_r.get_mut(&role.node) {
                    ra.style_colours.remove(&param.node);
                    ra.procedural_params_theta_r.insert(param.node.clone(), v);
                    ra.evidence.push(format!("{}.{} pinned on line {}", role.node, param.node, st.span.line));
                }
            }
            Stmt::Pin { selector: Some(sel), role, param, value } => {
                let Some(v) = params.get(&role.node, &param.node).and_then(|p| p.check(&value.node).ok()) else {
                    continue;
                };
                for i in select(&sel.node, shell, g) {
                    slot_pins.entry((sel.node.kind, i)).or_default().insert(param.node.clone(), v.clone());
                }
            }
            Stmt::Asset { selector, asset } => {
                for i in select(&selector.node, shell, g) {
                    assets.insert((selector.node.kind, i), asset.node.clone());
                }
            }
            _ => {}
        }
    }
    for (role, ra) in theta_r.iter_mut() {
        if let Some(b) = before.get(role) {
            ra.materials_follow(b, params);
        }
    }
    let mut slots = Vec::new();
    for (kind, table, names) in [(SlotKind::Face, &face_role, &roles.face), (SlotKind::Edge, &edge_role, &roles.edge)] {
        for (id, &(r, prob, overridden)) in table.iter().enumerate() {
            let role = &names[r].name;
            let Some(ra) = theta_r.get(role) else { continue }; // null edges have no attributes
            if !ra.active && !overridden {
                continue;
            }
            let mut theta_i = derive(role, &ra.procedural_params_theta_r, &theta_r, g, kind, id);
            if let Some(p) = slot_pins.get(&(kind, id)) {
                // A slot pin for another role than the slot's is ignored (the checker warns of kinds).
                for (k, v) in p {
                    if params.get(role, k).is_some() {
                        theta_i.insert(k.clone(), v.clone());
                    }
                }
            }
            slots.push(SlotAttributes {
                kind,
                id,
                role: role.clone(),
                prob: round6(prob),
                overridden,
                asset: assets.get(&(kind, id)).cloned(),
                theta_i,
            });
        }
    }
    Attributes { style_text: style_text.to_string(), theta_r, slots, unmatched: Vec::new() }
}

use crate::geom::round6;

/// θ_i from θ_r and the slot's metrics q_i.
fn derive(
    role: &str,
    theta: &BTreeMap<String, ParamValue>,
    all: &BTreeMap<String, RoleAttributes>,
    g: &Graph,
    kind: SlotKind,
    id: usize,
) -> BTreeMap<String, ParamValue> {
    let mut t = theta.clone();
    let set = |t: &mut BTreeMap<String, ParamValue>, k: &str, v: f64| {
        t.insert(k.to_string(), ParamValue::Number(round6(v)));
    };
    match kind {
        SlotKind::Face => {
            let f = &g.faces[id];
            set(&mut t, "area_m2", f.area);
            if matches!(role, "window" | "opening") {
                let (w, h) = (f.width_u, f.height_v);
                set(&mut t, "width_m", w);
                set(&mut t, "height_m", h);
                // The recess cannot be deeper than the wall holds (5 cm kept behind it).
                let wall = num(all.get("empty_wall").and_then(|a| a.procedural_params_theta_r.get("thickness_m")))
                    .unwrap_or(0.3);
                if let Some(r) = num(t.get("recess_depth_m")) {
                    set(&mut t, "recess_depth_m", r.min((wall - 0.05).max(0.0)));
                }
                if let Some(fr) = num(t.get("frame_thickness_m")) {
                    set(&mut t, "frame_thickness_m", fr.min(0.2 * w.min(h)));
                }
                // The style's grid is for a 1.2 × 1.5 m window: keep its pane size on this one.
                if let Some(ParamValue::IntList(grid)) = t.get("mullion_grid").cloned()
                    && let [c, r] = grid[..]
                {
                    let cols = (w / (1.2 / c as f64)).round().clamped(1.0, 8.0) as i64;
                    let rows = (h / (1.5 / r as f64)).round().clamped(1.0, 8.0) as i64;
                    t.insert("mullion_grid".into(), ParamValue::IntList(vec![cols, rows]));
                }
            }
        }
        SlotKind::Edge => {
            let e = &g.edges[id];
            set(&mut t, "length_m", e.length);
            for k in ["radius_or_width_m", "width_m", "radius_m"] {
                if let Some(x) = num(t.get(k)) {
                    set(&mut t, k, x.min(e.length / 4.0));
                }
            }
            if role == "railing" {
                let spacing = num(t.get("post_spacing_m")).unwrap_or(1.2).max(0.1);
                t.insert("posts".into(), ParamValue::Int((e.length / spacing).ceil() as i64 + 1));
            }
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::rules::RuleBook;
    use super::*;

    const STYLES: [&str; 8] = [
        "a medieval house with classic half-timbered walls and small arched windows",
        "a gothic church in limestone",
        "a neoclassical bank with columns",
        "a modern minimalist villa",
        "an industrial loft in a converted warehouse",
        "a whitewashed mediterranean house",
        "a japanese machiya with shoji screens",
        "a brutalist housing block in beton brut",
    ];

    #[test]
    fn eight_styles_give_visibly_different_parameters() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        let mut seen = std::collections::BTreeSet::new();
        let mut windows = std::collections::BTreeSet::new();
        for text in STYLES {
            let a = book.attributes(text, &params);
            let w = &a["window"];
            assert_ne!(w.style, "default", "{text}");
            seen.insert(w.style.clone());
            windows.insert(format!("{:?}", w.procedural_params_theta_r));
        }
        assert_eq!(seen.len(), 8, "{seen:?}");
        assert_eq!(windows.len(), 8, "every style has its own windows: {windows:?}");
    }

    #[test]
    fn modifiers_and_negation() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        let a = book.attributes("a medieval house with classic half-timbered walls and small arched windows", &params);
        assert_eq!(a["window"].style, "medieval half-timbered");
        assert_eq!(a["window"].procedural_params_theta_r["head_profile"], ParamValue::Text("arched".into()));
        assert!(a["diagonal_brace"].active && a["beam"].active);
        let b = book.attributes("a modern house without balconies, with shutters and a green roof", &params);
        assert_eq!(b["window"].style, "modern minimalist");
        assert!(!b["railing"].active, "without balconies");
        assert_eq!(b["window"].procedural_params_theta_r["shutters"], ParamValue::Bool(true));
        assert_eq!(b["flat_roof"].procedural_params_theta_r["finish"], ParamValue::Text("green".into()));
        let c = book.attributes("a classical villa, no shutters", &params);
        assert_eq!(c["window"].procedural_params_theta_r["shutters"], ParamValue::Bool(false));
        assert!(c["window"].evidence.iter().any(|e| e.contains("negated")), "{:?}", c["window"].evidence);
        let d = book.attributes("something nobody wrote a rule for", &params);
        assert_eq!(d["window"].style, "default");
        assert_eq!(d["window"].procedural_params_theta_r, params.defaults("window"), "silence gives the defaults");
    }

    #[test]
    fn a_user_style_file_is_checked() {
        let params = ParamTable::shipped();
        let bad = vec![(
            "mine.toml".to_string(),
            "name = \"x\"\nphrases = [\"x\"]\n[roles.window]\nparams = { recess_depth_m = 3.0 }\n".to_string(),
        )];
        let e = RuleBook::from_texts(bad, "", &params).unwrap_err().to_string();
        assert!(e.contains("mine.toml") && e.contains("recess_depth_m"), "{e}");
        let good = vec![("mine.toml".to_string(), "name = \"art deco\"\nphrases = [\"art deco\"]\n[roles.window]\nfamily = \"steel casement\"\nparams = { head_profile = \"arched\" }\n".to_string())];
        let book = RuleBook::from_texts(good, "", &params).unwrap();
        let a = book.attributes("an art deco cinema", &params);
        assert_eq!(a["window"].style, "art deco");
        assert_eq!(a["window"].semantic_attributes.family, "steel casement");
    }
}
