//! The joint retrieval score (paper eq. 7, 10–12):
//! `Score(a, i) = (ω₁Φ_text + ω₂Φ_geom + ω₃Φ_param) / (ω₁ + ω₂ + ω₃)`.
//!
//! - Φ_text = (1 + cos(E(T_i), E(m_a))) / 2 with the offline text model of [`crate::library::text`];
//!   T_i is the role's family, materials and style tags from θ_r.
//! - Φ_geom = exp(−max(0, ln(max s*/min s*) − ln κ_max) / τ_g) with s* = d_i ⊘ d_a over the axes
//!   the slot fixes: width × height for windows and doors, section × height for pillars, the
//!   section for swept members (their length is swept, not stretched), unit length × height for
//!   railings; surfaces keep the slot's outline exactly, so nothing is stretched (Φ_geom = 1).
//! - Φ_param = exp(−‖D⁻¹(θ_{i,a} − θ_i)‖²) over the role's parameters, D the parameter's range
//!   (numbers, per entry for lists) or 1 (a differing enum or bool counts 1).

use std::borrow::Cow;
use std::collections::BTreeMap;

use serde::Serialize;

use crate::library::{Asset, Support};
use crate::params::{Param, ParamKind, ParamTable, ParamValue};

#[derive(Debug, Clone, Copy)]
pub struct Weights {
    pub text: f64,
    pub geom: f64,
    pub param: f64,
    pub kappa_max: f64,
    pub tau_g: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights { text: 1.5, geom: 1.2, param: 0.8, kappa_max: 1.5, tau_g: 0.5 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scored {
    pub score: f64,
    pub phi_text: f64,
    pub phi_geom: f64,
    pub phi_param: f64,
}

/// Φ_geom for slot dimensions `d_i` and asset dimensions `d_a` (same axes).
pub fn phi_geom(d_i: &[f64], d_a: &[f64], w: &Weights) -> f64 {
    let s: Vec<f64> = d_i.iter().zip(d_a).map(|(i, a)| i.max(1e-6) / a.max(1e-6)).collect();
    if s.is_empty() {
        return 1.0;
    }
    let (lo, hi) = s.iter().fold((f64::MAX, f64::MIN), |(lo, hi), x| (lo.min(*x), hi.max(*x)));
    let d = ((hi / lo).ln() - w.kappa_max.ln()).max(0.0);
    (-d / w.tau_g).exp()
}

/// θ_{i,a}: per role parameter, the value the asset provides closest to θ_i.
pub fn provided(
    asset: &Asset,
    role: &str,
    theta_i: &BTreeMap<String, ParamValue>,
    params: &ParamTable,
) -> BTreeMap<String, ParamValue> {
    let mut out = theta_i.clone();
    let Some(table) = params.roles.get(role) else { return out };
    for (name, p) in table {
        out.insert(name.clone(), provided_value(asset, name, p, theta_i));
    }
    out
}

/// The value of parameter `name` (of spec `p`) the asset provides closest to θ_i's.
fn provided_value(asset: &Asset, name: &str, p: &Param, theta_i: &BTreeMap<String, ParamValue>) -> ParamValue {
    let want = theta_i.get(name).unwrap_or(&p.default);
    offered_value(asset.params.get(name), asset.is_procedural(), p, want).into_owned()
}

/// What an asset offers for a parameter of spec `p` asked as `want`, given its support for it
/// (`None`: it names none), borrowed where it is `want`, the default or one of the asset's values.
fn offered_value<'a>(
    support: Option<&'a Support>,
    procedural: bool,
    p: &'a Param,
    want: &'a ParamValue,
) -> Cow<'a, ParamValue> {
    // A colour is paint on whatever the asset is made of: every asset provides it.
    // So is what proxybuild adds to whatever asset is chosen (a roof's chimneys).
    if p.kind == ParamKind::Colour || p.added {
        return Cow::Borrowed(want);
    }
    match support {
        Some(s) => s.closest_borrowed(want),
        None if procedural => Cow::Borrowed(want),
        None => Cow::Borrowed(&p.default),
    }
}

/// Φ_param between θ_i and what the asset provides.
pub fn phi_param(
    role: &str,
    theta_i: &BTreeMap<String, ParamValue>,
    theta_ia: &BTreeMap<String, ParamValue>,
    params: &ParamTable,
) -> f64 {
    let Some(table) = params.roles.get(role) else { return 1.0 };
    let mut sum = 0.0;
    for (name, p) in table {
        let (Some(a), Some(b)) = (theta_i.get(name), theta_ia.get(name)) else { continue };
        sum += param_distance(p, a, b);
    }
    (-sum).exp()
}

/// [`phi_param`] between θ_i and [`provided`]`(asset, …)`, without making the map: the same sum
/// in the same order, for ranking every asset of a role when only the Top-K keep their θ_{i,a}.
/// The role's table, θ_i and the asset's parameters are all in name order, so they are read side
/// by side rather than looked up, and the values are borrowed where [`provided_value`] would
/// clone them (this ran for every asset of every slot's role: string compares and clones were
/// most of a build's retrieval time).
pub fn phi_param_provided(
    asset: &Asset,
    role: &str,
    theta_i: &BTreeMap<String, ParamValue>,
    params: &ParamTable,
) -> f64 {
    let Some(table) = params.roles.get(role) else { return 1.0 };
    let procedural = asset.is_procedural();
    let (mut wanted, mut offered) = (theta_i.iter().peekable(), asset.params.iter().peekable());
    let mut sum = 0.0;
    for (name, p) in table {
        let Some(a) = seek(&mut wanted, name) else { continue };
        // Colours and added parameters never read the asset's: its reader stays where it is
        // (the next name asked for is greater), as `provided_value` never looks them up.
        let support = if p.kind == ParamKind::Colour || p.added { None } else { seek(&mut offered, name) };
        sum += param_distance(p, a, &offered_value(support, procedural, p, a));
    }
    (-sum).exp()
}

/// The value of `name` in a name-ordered map read in order, `it` left past it: the names asked
/// for come in increasing order.
fn seek<'a, V>(
    it: &mut std::iter::Peekable<std::collections::btree_map::Iter<'a, String, V>>,
    name: &str,
) -> Option<&'a V> {
    while let Some((k, _)) = it.peek() {
        match k.as_str().cmp(name) {
            std::cmp::Ordering::Less => {
                it.next();
            }
            std::cmp::Ordering::Equal => return it.next().map(|(_, v)| v),
            std::cmp::Ordering::Greater => return None,
        }
    }
    None
}

/// One parameter's term of Φ_param's exponent.
fn param_distance(p: &Param, a: &ParamValue, b: &ParamValue) -> f64 {
    match (&p.kind, a, b) {
        (ParamKind::Number { min, max }, _, _) => {
            let (x, y) = (num(a), num(b));
            ((x - y) / (max - min).max(1e-9)).powi(2)
        }
        (ParamKind::Int { min, max }, _, _) => ((num(a) - num(b)) / ((max - min) as f64).max(1.0)).powi(2),
        (ParamKind::IntList { min, max, .. }, ParamValue::IntList(x), ParamValue::IntList(y)) => {
            x.iter().zip(y).map(|(x, y)| ((x - y) as f64 / ((max - min) as f64).max(1.0)).powi(2)).sum()
        }
        _ => f64::from(u8::from(a != b)),
    }
}

fn num(v: &ParamValue) -> f64 {
    crate::params::num(Some(v)).unwrap_or(0.0)
}

pub fn combine(phi_text: f64, phi_geom: f64, phi_param: f64, w: &Weights) -> Scored {
    let score = (w.text * phi_text + w.geom * phi_geom + w.param * phi_param) / (w.text + w.geom + w.param);
    Scored { score, phi_text, phi_geom, phi_param }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_term_follows_eq_11() {
        let w = Weights::default();
        // Uniform scaling costs nothing, nor anisotropy up to κ_max.
        assert!((phi_geom(&[2.4, 3.0], &[1.2, 1.5], &w) - 1.0).abs() < 1e-12);
        assert!((phi_geom(&[1.5, 1.0], &[1.0, 1.0], &w) - 1.0).abs() < 1e-12);
        // Ratio 3: exp(−(ln 3 − ln 1.5)/0.5) = exp(−2 ln 2) = 1/4.
        assert!((phi_geom(&[3.0, 1.0], &[1.0, 1.0], &w) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn the_side_by_side_sum_is_phi_param_of_the_provided_map() {
        let params = ParamTable::shipped();
        let roles = crate::roles::RoleTable::shipped();
        let lib = crate::library::Library::shipped(&roles, &params).unwrap();
        let mut checked = 0;
        for role in params.roles.keys() {
            let mut want = params.defaults(role);
            // Off the defaults: numbers past their ranges, another enum value.
            for (k, v) in want.iter_mut() {
                match v {
                    ParamValue::Number(x) => *x = *x * 3.7 + 0.9,
                    ParamValue::Int(x) => *x += 5,
                    ParamValue::Text(t) if k.contains("profile") => *t = "pointed".into(),
                    _ => {}
                }
            }
            want.remove(want.keys().next().cloned().unwrap_or_default().as_str());
            for (_, a) in lib.for_role(role) {
                let fast = phi_param_provided(a, role, &want, &params);
                let slow = phi_param(role, &want, &provided(a, role, &want, &params), &params);
                assert_eq!(fast.to_bits(), slow.to_bits(), "{role} {}", a.id);
                checked += 1;
            }
        }
        assert!(checked > 50, "{checked} assets checked");
    }

    #[test]
    fn parameter_term_follows_eq_12() {
        let params = ParamTable::shipped();
        let mut want = params.defaults("window");
        want.insert("recess_depth_m".into(), ParamValue::Number(0.4));
        let mut got = want.clone();
        assert!((phi_param("window", &want, &got, &params) - 1.0).abs() < 1e-12);
        // recess range 0.05..0.4: a difference of 0.35 is one full range → exp(−1).
        got.insert("recess_depth_m".into(), ParamValue::Number(0.05));
        assert!((phi_param("window", &want, &got, &params) - (-1.0f64).exp()).abs() < 1e-9);
        got.insert("head_profile".into(), ParamValue::Text("pointed".into()));
        assert!((phi_param("window", &want, &got, &params) - (-2.0f64).exp()).abs() < 1e-9);
    }
}
