//! Retrieval (paper eq. 7, 10–12): the joint score of an asset for a slot — text against the
//! role's T_i, geometry d_a against the slot's d_i on the axes its role fixes, parameters θ_{i,a}
//! against θ_i — and the slot's Top-K candidates, best first.

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use super::Context;
use super::placement::Ctx;
use super::score::{self, Scored};
use crate::attrs::{Attributes, SlotAttributes};
use crate::library::mesh::number;
use crate::library::text::Query;
use crate::library::{Asset, Library};
use crate::params::ParamValue;
use crate::recipe::SlotKind;

/// The joint score of asset `i` for a slot of `role` with θ_i and dimensions d_i (θ_{i,a} taken
/// parameter by parameter, not kept: ranking every asset of a role needs the score alone, and
/// only the Top-K make their θ_{i,a} with [`score::provided`]).
pub(super) fn joint_score(
    cx: &Context,
    role: &str,
    theta_i: &BTreeMap<String, ParamValue>,
    d_i: &[f64],
    query: &Query,
    i: usize,
) -> Scored {
    let Context { lib, params, opts, .. } = *cx;
    let w = &opts.weights;
    let a = &lib.assets[i];
    let pg = score::phi_geom(d_i, &asset_dims(a, role), w);
    let pp = score::phi_param_provided(a, role, theta_i, params);
    score::combine(lib.text.phi(query, i), pg, pp, w)
}

/// A ranked asset for a slot: its catalog index, joint score and θ_{i,a}.
pub(super) type Ranked = (usize, Scored, Arc<BTreeMap<String, ParamValue>>);

/// The slots' Top-K candidates of one build. Of the joint score, Φ_text depends on the role
/// alone and Φ_param on the role and θ_i, which most slots of a role share (the style's θ_r):
/// both are computed once per role, pin and θ_i, with the θ_{i,a} of the assets that make a
/// Top-K; only Φ_geom is the slot's own (its dimensions d_i). A building of 400 slots ranked
/// each slot's catalog from scratch: a fifth of its build time, most of it the parameter table's
/// string lookups. The scores are the same sums in the same order as [`joint_score`]'s.
#[derive(Default)]
pub(super) struct Ranker {
    kept: HashMap<String, Vec<Kept>>,
}

/// What a role's slots with one pin and one θ_i share.
struct Kept {
    pin: Option<String>,
    theta_i: BTreeMap<String, ParamValue>,
    /// Per asset of the role (catalog order, the pin's filter applied): its index, Φ_text, Φ_param.
    scores: Vec<(usize, f64, f64)>,
    /// θ_{i,a} of the assets asked for so far.
    provided: HashMap<usize, Arc<BTreeMap<String, ParamValue>>>,
}

/// At most this many θ_i kept per role (a recipe's `set` per slot can give every slot its own).
const KEEP_PER_ROLE: usize = 32;

impl Ranker {
    /// The Top-K candidates of a slot with dimensions `d_i` ([`slot_dims`]), best first (ties by
    /// catalog order), each with θ_{i,a}.
    pub(super) fn candidates(
        &mut self,
        cx: &Context,
        slot: &SlotAttributes,
        d_i: &[f64],
        query: &Query,
    ) -> Vec<Ranked> {
        let w = &cx.opts.weights;
        let kept = self.kept_for(cx, slot, query);
        let mut ranked: Vec<(usize, Scored)> = kept
            .scores
            .iter()
            .map(|&(i, pt, pp)| {
                let pg = score::phi_geom(d_i, &asset_dims(&cx.lib.assets[i], &slot.role), w);
                (i, score::combine(pt, pg, pp, w))
            })
            .collect();
        ranked.sort_by(|a, b| b.1.score.total_cmp(&a.1.score).then(a.0.cmp(&b.0)));
        ranked.truncate(cx.opts.top_k.max(1));
        ranked.into_iter().map(|(i, sc)| (i, sc, kept.provided(cx, slot, i))).collect()
    }

    /// Asset `i` (any asset, the role's default among them) ranked for the slot.
    pub(super) fn scored(
        &mut self,
        cx: &Context,
        slot: &SlotAttributes,
        d_i: &[f64],
        query: &Query,
        i: usize,
    ) -> Ranked {
        let kept = self.kept_for(cx, slot, query);
        let sc = match kept.scores.iter().find(|(a, ..)| *a == i) {
            Some(&(_, pt, pp)) => {
                let w = &cx.opts.weights;
                score::combine(pt, score::phi_geom(d_i, &asset_dims(&cx.lib.assets[i], &slot.role), w), pp, w)
            }
            None => joint_score(cx, &slot.role, &slot.theta_i, d_i, query, i),
        };
        (i, sc, kept.provided(cx, slot, i))
    }

    fn kept_for(&mut self, cx: &Context, slot: &SlotAttributes, query: &Query) -> &mut Kept {
        let list = self.kept.entry(slot.role.clone()).or_default();
        let at = list.iter().position(|k| k.pin == slot.asset && same_theta(&k.theta_i, &slot.theta_i));
        let at = match at {
            Some(at) => at,
            None => {
                if list.len() >= KEEP_PER_ROLE {
                    list.clear();
                }
                let scores = cx
                    .lib
                    .for_role(&slot.role)
                    .filter(|(_, a)| slot.asset.as_ref().is_none_or(|pin| &a.id == pin))
                    .map(|(i, a)| {
                        (
                            i,
                            cx.lib.text.phi(query, i),
                            score::phi_param_provided(a, &slot.role, &slot.theta_i, cx.params),
                        )
                    })
                    .collect();
                list.push(Kept {
                    pin: slot.asset.clone(),
                    theta_i: slot.theta_i.clone(),
                    scores,
                    provided: HashMap::new(),
                });
                list.len() - 1
            }
        };
        &mut list[at]
    }
}

impl Kept {
    fn provided(&mut self, cx: &Context, slot: &SlotAttributes, i: usize) -> Arc<BTreeMap<String, ParamValue>> {
        self.provided
            .entry(i)
            .or_insert_with(|| Arc::new(score::provided(&cx.lib.assets[i], &slot.role, &slot.theta_i, cx.params)))
            .clone()
    }
}

/// Whether two θ_i are the same bits (`==` takes 0.0 for −0.0, which θ_{i,a} would keep).
fn same_theta(a: &BTreeMap<String, ParamValue>, b: &BTreeMap<String, ParamValue>) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|((ka, va), (kb, vb))| {
            ka == kb
                && match (va, vb) {
                    (ParamValue::Number(x), ParamValue::Number(y)) => x.to_bits() == y.to_bits(),
                    _ => va == vb,
                }
        })
}

/// d_i: the slot's dimensions on the axes its role fixes (see `score`).
pub(super) fn slot_dims(ctx: &Ctx, s: &SlotAttributes) -> Vec<f64> {
    let t = &s.theta_i;
    match (s.kind, s.role.as_str()) {
        (SlotKind::Face, "window" | "opening") => vec![ctx.g.faces[s.id].width_u, ctx.g.faces[s.id].height_v],
        (SlotKind::Face, _) => vec![],
        (_, "pillar") => {
            let r = number(t, "radius_or_width_m", 0.15);
            let side = if matches!(t.get("cross_section"), Some(ParamValue::Text(x)) if x == "circular") {
                2.0 * r
            } else {
                r
            };
            vec![side, ctx.g.edges[s.id].length]
        }
        (_, "beam") => vec![number(t, "width_m", 0.15), number(t, "depth_m", 0.2)],
        (_, "diagonal_brace") => vec![number(t, "width_m", 0.15); 2],
        (_, "pipe") => vec![2.0 * number(t, "radius_m", 0.05); 2],
        (_, "railing") => vec![number(t, "post_spacing_m", 1.2), number(t, "height_m", 1.0)],
        _ => vec![],
    }
}

/// d_a on the same axes as [`slot_dims`]: a railing's unit replaces its width.
fn asset_dims(a: &Asset, role: &str) -> Vec<f64> {
    match role {
        "empty_wall" | "floor" | "flat_roof" | "sloped_roof" => vec![],
        "railing" => vec![a.unit_length_m.unwrap_or(a.size[0]), a.size[1]],
        _ => vec![a.size[0], a.size[1]],
    }
}

/// The role's text T_i: family, materials and style tags from θ_r.
pub fn role_text(attrs: &Attributes, role: &str) -> String {
    attrs
        .theta_r
        .get(role)
        .map(|r| {
            let s = &r.semantic_attributes;
            format!("{} {} {}", s.family, s.materials.join(" "), s.style_tags.join(" "))
        })
        .unwrap_or_default()
}

pub(super) fn role_query(lib: &Library, attrs: &Attributes, role: &str) -> Query {
    lib.text.embed(&role_text(attrs, role))
}
