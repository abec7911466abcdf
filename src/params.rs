//! The procedural parameters of every role (θ_r, paper appendix B), read from
//! `rules/params.toml` (compiled in): their types, ranges, defaults, and the check that turns a
//! recipe value into a parameter value or says why it cannot.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::span::Spanned;

/// A parameter value as written — in a recipe, a style file or an LLM answer — before
/// [`Param::check`] turns it into a [`ParamValue`]. List items keep their spans for diagnostics.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Number(f64),
    Str(String),
    Bool(bool),
    Ident(String),
    List(Vec<Spanned<Value>>),
}

impl Value {
    /// What kind of value this is, for messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Number(_) => "a number",
            Value::Str(_) => "a string",
            Value::Bool(_) => "true/false",
            Value::Ident(_) => "a name",
            Value::List(_) => "a list",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum ParamKind {
    Enum(Vec<String>),
    Number {
        min: f64,
        max: f64,
    },
    Int {
        min: i64,
        max: i64,
    },
    IntList {
        len: usize,
        min: i64,
        max: i64,
    },
    Bool,
    /// A colour: `"#rrggbb"` or `none` (the material's own), given as a name or hex.
    Colour,
}

/// A parameter's value, as θ carries it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ParamValue {
    Bool(bool),
    Int(i64),
    Number(f64),
    IntList(Vec<i64>),
    Text(String),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub kind: ParamKind,
    pub default: ParamValue,
    pub description: String,
    /// For an enum, the material each value means (`thatch` → "reed thatch").
    pub materials: BTreeMap<String, String>,
    /// Something proxybuild adds to whatever asset is chosen (a roof's chimneys): every asset
    /// provides it, so it plays no part in retrieval.
    pub added: bool,
}

/// Parameters per role, in name order.
#[derive(Debug, Clone, Default)]
pub struct ParamTable {
    pub roles: BTreeMap<String, BTreeMap<String, Param>>,
}

#[derive(Debug, thiserror::Error)]
pub enum ParamTableError {
    #[error("rules/params.toml: {0}")]
    Toml(String),
    #[error("rules/params.toml: {role}.{param}: {message}")]
    Bad { role: String, param: String, message: String },
}

/// Why a value does not fit a parameter.
#[derive(Debug, Clone, PartialEq)]
pub enum ValueError {
    /// Wrong type, or an enum value that does not exist (with the nearest one, if close).
    Bad(String),
    /// The right type, outside the allowed range.
    OutOfRange(String),
}

#[derive(Deserialize)]
struct RawParam {
    #[serde(rename = "type")]
    kind: String,
    values: Option<Vec<String>>,
    min: Option<f64>,
    max: Option<f64>,
    len: Option<usize>,
    default: toml::Value,
    #[serde(default)]
    description: String,
    #[serde(default)]
    materials: BTreeMap<String, String>,
    #[serde(default)]
    added: bool,
}

fn fmt_num(x: f64) -> String {
    let s = format!("{x}");
    if s.contains('.') || s.contains('e') { s } else { format!("{s}.0") }
}

impl ParamTable {
    pub fn shipped() -> ParamTable {
        // The shipped file is tested to parse; an error here is a build defect, not input.
        ParamTable::from_toml(include_str!("../rules/params.toml")).unwrap_or_default()
    }

    pub fn from_toml(text: &str) -> Result<ParamTable, ParamTableError> {
        let raw: BTreeMap<String, BTreeMap<String, RawParam>> =
            toml::from_str(text).map_err(|e| ParamTableError::Toml(e.to_string()))?;
        let mut roles = BTreeMap::new();
        for (role, params) in raw {
            let mut out = BTreeMap::new();
            for (name, p) in params {
                let bad = |message: String| ParamTableError::Bad { role: role.clone(), param: name.clone(), message };
                let range = || -> Result<(f64, f64), ParamTableError> {
                    match (p.min, p.max) {
                        (Some(a), Some(b)) if a <= b => Ok((a, b)),
                        _ => Err(bad("needs min <= max".into())),
                    }
                };
                let kind = match p.kind.as_str() {
                    "enum" => ParamKind::Enum(
                        p.values.clone().filter(|v| !v.is_empty()).ok_or_else(|| bad("an enum needs values".into()))?,
                    ),
                    "number" => {
                        let (min, max) = range()?;
                        ParamKind::Number { min, max }
                    }
                    "int" => {
                        let (min, max) = range()?;
                        ParamKind::Int { min: min as i64, max: max as i64 }
                    }
                    "int_list" => {
                        let (min, max) = range()?;
                        ParamKind::IntList {
                            len: p.len.ok_or_else(|| bad("an int_list needs len".into()))?,
                            min: min as i64,
                            max: max as i64,
                        }
                    }
                    "bool" => ParamKind::Bool,
                    "colour" => ParamKind::Colour,
                    other => return Err(bad(format!("unknown type '{other}'"))),
                };
                let default = toml_to_value(&p.default).ok_or_else(|| bad("default is not a plain value".into()))?;
                let values: &[String] = if let ParamKind::Enum(vs) = &kind { vs } else { &[] };
                if let Some(k) = p.materials.keys().find(|k| !values.contains(k)) {
                    return Err(bad(format!("materials names '{k}', which is not one of the values")));
                }
                let param = Param {
                    kind,
                    default: ParamValue::Bool(false),
                    description: p.description,
                    materials: p.materials,
                    added: p.added,
                };
                let default = param.check(&default).map_err(|e| {
                    bad(format!(
                        "default: {}",
                        match e {
                            ValueError::Bad(m) | ValueError::OutOfRange(m) => m,
                        }
                    ))
                })?;
                out.insert(name, Param { default, ..param });
            }
            roles.insert(role, out);
        }
        Ok(ParamTable { roles })
    }

    pub fn get(&self, role: &str, param: &str) -> Option<&Param> {
        self.roles.get(role)?.get(param)
    }

    /// Every parameter of a role at its default.
    pub fn defaults(&self, role: &str) -> BTreeMap<String, ParamValue> {
        self.roles
            .get(role)
            .map(|ps| ps.iter().map(|(n, p)| (n.clone(), p.default.clone())).collect())
            .unwrap_or_default()
    }
}

/// A value of a rules file as a recipe value, so both are checked by [`Param::check`].
pub fn toml_to_value(v: &toml::Value) -> Option<Value> {
    Some(match v {
        toml::Value::String(s) => Value::Ident(s.clone()),
        toml::Value::Integer(i) => Value::Number(*i as f64),
        toml::Value::Float(f) => Value::Number(*f),
        toml::Value::Boolean(b) => Value::Bool(*b),
        toml::Value::Array(a) => Value::List(
            a.iter()
                .map(|x| toml_to_value(x).map(|node| Spanned { node, span: Default::default() }))
                .collect::<Option<_>>()?,
        ),
        _ => return None,
    })
}

/// The nearest of `names` to `wanted`, when it is close enough to be a typo.
pub fn nearest<'a>(wanted: &str, names: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    names
        .into_iter()
        .map(|n| (strsim::levenshtein(wanted, n), n))
        .filter(|(d, n)| *d <= (wanted.len().max(n.len()) / 3).max(1) || n.starts_with(wanted) || wanted.starts_with(n))
        .min_by_key(|(d, _)| *d)
        .map(|(_, n)| n)
}

impl Param {
    /// A recipe value as this parameter's value.
    pub fn check(&self, v: &Value) -> Result<ParamValue, ValueError> {
        let wrong = |want: &str| ValueError::Bad(format!("expected {want}, found {}", v.kind()));
        let int = |x: f64| -> Option<i64> { (x.fract() == 0.0 && x.abs() < 1e15).then_some(x as i64) };
        match (&self.kind, v) {
            (ParamKind::Enum(values), Value::Ident(s) | Value::Str(s)) => {
                if values.iter().any(|x| x == s) {
                    Ok(ParamValue::Text(s.clone()))
                } else {
                    let hint = nearest(s, values.iter().map(String::as_str))
                        .map(|n| format!("; did you mean '{n}'?"))
                        .unwrap_or_default();
                    Err(ValueError::Bad(format!("'{s}' is not one of {}{hint}", values.join(", "))))
                }
            }
            (ParamKind::Enum(values), _) => Err(wrong(&format!("one of {}", values.join(", ")))),
            (ParamKind::Number { min, max }, Value::Number(x)) => {
                if (*min..=*max).contains(x) {
                    Ok(ParamValue::Number(*x))
                } else {
                    Err(ValueError::OutOfRange(format!("{x} is outside {}..{}", fmt_num(*min), fmt_num(*max))))
                }
            }
            (ParamKind::Number { .. }, _) => Err(wrong("a number")),
            (ParamKind::Int { min, max }, Value::Number(x)) => {
                let i = int(*x).ok_or_else(|| ValueError::Bad(format!("expected a whole number, found {x}")))?;
                if (*min..=*max).contains(&i) {
                    Ok(ParamValue::Int(i))
                } else {
                    Err(ValueError::OutOfRange(format!("{i} is outside {min}..{max}")))
                }
            }
            (ParamKind::Int { .. }, _) => Err(wrong("a whole number")),
            (ParamKind::IntList { len, min, max }, Value::List(items)) => {
                if items.len() != *len {
                    return Err(ValueError::Bad(format!(
                        "expected a list of {len} whole numbers, found {} entries",
                        items.len()
                    )));
                }
                let mut out = Vec::with_capacity(*len);
                for it in items {
                    let Value::Number(x) = it.node else {
                        return Err(ValueError::Bad(format!(
                            "expected whole numbers in the list, found {}",
                            it.node.kind()
                        )));
                    };
                    let i = int(x)
                        .ok_or_else(|| ValueError::Bad(format!("expected whole numbers in the list, found {x}")))?;
                    if !(*min..=*max).contains(&i) {
                        return Err(ValueError::OutOfRange(format!("{i} is outside {min}..{max}")));
                    }
                    out.push(i);
                }
                Ok(ParamValue::IntList(out))
            }
            (ParamKind::IntList { len, .. }, _) => Err(wrong(&format!("a list of {len} whole numbers"))),
            (ParamKind::Bool, Value::Bool(b)) => Ok(ParamValue::Bool(*b)),
            (ParamKind::Bool, _) => Err(wrong("true or false")),
            (ParamKind::Colour, Value::Ident(s) | Value::Str(s)) => {
                crate::colour::Lexicon::shipped().value(s).map(ParamValue::Text).ok_or_else(|| {
                    ValueError::Bad(format!("'{s}' is not a colour (a name such as navy_blue, \"#rrggbb\" or none)"))
                })
            }
            (ParamKind::Colour, _) => Err(wrong("a colour (a name, \"#rrggbb\" or none)")),
        }
    }

    /// The allowed values, for hovers and messages.
    pub fn describe(&self) -> String {
        match &self.kind {
            ParamKind::Enum(v) => v.join(" | "),
            ParamKind::Number { min, max } => format!("number {}..{}", fmt_num(*min), fmt_num(*max)),
            ParamKind::Int { min, max } => format!("whole number {min}..{max}"),
            ParamKind::IntList { len, min, max } => format!("{len} whole numbers, each {min}..{max}"),
            ParamKind::Bool => "true | false".into(),
            ParamKind::Colour => "a colour name, \"#rrggbb\" or none".into(),
        }
    }
}

/// A parameter value as a plain number, when it is one.
pub fn num(v: Option<&ParamValue>) -> Option<f64> {
    match v? {
        ParamValue::Number(x) => Some(*x),
        ParamValue::Int(i) => Some(*i as f64),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::roles::RoleTable;

    #[test]
    fn the_shipped_table_covers_every_role_but_null() {
        let t = ParamTable::from_toml(include_str!("../rules/params.toml")).unwrap();
        let roles = RoleTable::shipped();
        for r in roles.face.iter().chain(&roles.edge) {
            if r.name != "null" {
                assert!(t.roles.get(&r.name).is_some_and(|p| !p.is_empty()), "{} has parameters", r.name);
            }
        }
        for name in t.roles.keys() {
            assert!(roles.face_index(name).is_some() || roles.edge_index(name).is_some(), "{name} is a role");
        }
        let w = t.get("window", "recess_depth_m").unwrap();
        assert_eq!(w.default, ParamValue::Number(0.12));
        assert_eq!(t.get("window", "mullion_grid").unwrap().default, ParamValue::IntList(vec![1, 1]));
    }

    #[test]
    fn values_are_checked_by_type_and_range() {
        let t = ParamTable::shipped();
        let head = t.get("window", "head_profile").unwrap();
        assert_eq!(head.check(&Value::Ident("arched".into())), Ok(ParamValue::Text("arched".into())));
        match head.check(&Value::Ident("arced".into())) {
            Err(ValueError::Bad(m)) => assert!(m.contains("did you mean 'arched'"), "{m}"),
            other => panic!("{other:?}"),
        }
        let depth = t.get("window", "recess_depth_m").unwrap();
        assert!(matches!(depth.check(&Value::Number(0.9)), Err(ValueError::OutOfRange(m)) if m.contains("0.05..0.4")));
        assert!(matches!(depth.check(&Value::Str("deep".into())), Err(ValueError::Bad(_))));
        let grid = t.get("window", "mullion_grid").unwrap();
        let list = |xs: &[f64]| {
            Value::List(xs.iter().map(|&x| Spanned { node: Value::Number(x), span: Default::default() }).collect())
        };
        assert_eq!(grid.check(&list(&[2.0, 3.0])), Ok(ParamValue::IntList(vec![2, 3])));
        assert!(matches!(grid.check(&list(&[2.0])), Err(ValueError::Bad(_))));
        assert!(matches!(grid.check(&list(&[2.0, 30.0])), Err(ValueError::OutOfRange(_))));
        assert!(matches!(grid.check(&list(&[2.5, 3.0])), Err(ValueError::Bad(_))));
        assert!(
            ParamTable::from_toml("[window.x]\ntype = \"number\"\nmin = 1\nmax = 2\ndefault = 3\n").is_err(),
            "defaults are checked"
        );
    }
}
