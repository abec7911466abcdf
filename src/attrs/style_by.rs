//! Style text from a building's attributes (`batch --style-by RULES.toml`): a city's data says
//! when a building was built and what it is for, and that says what it looks like. Pure.
//!
//! ```toml
//! default = "a plain brick house"        # when no rule matches (optional)
//!
//! [[rule]]                                # every rule that matches adds its style, in file order
//! attribute = "oorspronkelijkbouwjaar"    # a CityObject attribute (its parents' count too)
//! below = 1930                            # numbers: from ≤ x < below (either bound optional)
//! style = "dutch brick, classical, slate roof"
//!
//! [[rule]]
//! attribute = "b3_dak_type"
//! equals = "slanted"                      # text, number or boolean; `in = [...]` for several
//! style = "with dormers"
//! ```
//!
//! A rule whose attribute the building lacks does not match. The style is the matching rules'
//! texts joined with ", ", or `default`.

use serde::Deserialize;
use serde_json::{Map, Value};

/// The rules of one file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StyleRules {
    #[serde(default)]
    pub default: Option<String>,
    #[serde(default, rename = "rule")]
    pub rules: Vec<Rule>,
}

/// One rule: a condition on one attribute, and the style text it adds.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rule {
    pub attribute: String,
    pub style: String,
    #[serde(default)]
    pub equals: Option<toml::Value>,
    #[serde(default, rename = "in")]
    pub one_of: Option<Vec<toml::Value>>,
    #[serde(default)]
    pub from: Option<f64>,
    #[serde(default)]
    pub below: Option<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum StyleRulesError {
    #[error("{0}")]
    Toml(String),
    #[error("rule {index} (attribute '{attribute}'): {message}")]
    Invalid { index: usize, attribute: String, message: String },
}

impl StyleRules {
    /// Parses a rules file's text; a TOML error names its line.
    pub fn parse(text: &str) -> Result<StyleRules, StyleRulesError> {
        let rules: StyleRules = toml::from_str(text).map_err(|e| {
            let at = e
                .span()
                .map(|s| format!("line {}: ", text[..s.start.min(text.len())].matches('\n').count() + 1))
                .unwrap_or_default();
            StyleRulesError::Toml(format!("{at}{}", e.message()))
        })?;
        for (k, r) in rules.rules.iter().enumerate() {
            let invalid = |message: &str| StyleRulesError::Invalid {
                index: k + 1,
                attribute: r.attribute.clone(),
                message: message.into(),
            };
            let numeric = r.from.is_some() || r.below.is_some();
            let kinds = [r.equals.is_some(), r.one_of.is_some(), numeric].iter().filter(|b| **b).count();
            if kinds != 1 {
                return Err(invalid("give exactly one of `equals`, `in`, or `from`/`below`"));
            }
            if [r.from, r.below].iter().flatten().any(|x| !x.is_finite()) {
                return Err(invalid("`from` and `below` must be finite numbers"));
            }
            if r.style.trim().is_empty() {
                return Err(invalid("`style` is empty"));
            }
        }
        Ok(rules)
    }

    /// The style text for a building with these attributes, and the rules (1-based) that made
    /// it; `None` when no rule matches and there is no default.
    pub fn style_for(&self, attributes: &Map<String, Value>) -> Option<(String, Vec<usize>)> {
        let hits: Vec<usize> =
            self.rules.iter().enumerate().filter(|(_, r)| r.matches(attributes)).map(|(k, _)| k + 1).collect();
        if hits.is_empty() {
            return self.default.clone().map(|d| (d, hits));
        }
        let text: Vec<&str> = hits.iter().map(|&k| self.rules[k - 1].style.as_str()).collect();
        Some((text.join(", "), hits))
    }
}

impl Rule {
    fn matches(&self, attributes: &Map<String, Value>) -> bool {
        let Some(v) = attributes.get(&self.attribute) else { return false };
        if let Some(e) = &self.equals {
            return same(v, e);
        }
        if let Some(list) = &self.one_of {
            return list.iter().any(|e| same(v, e));
        }
        // Numbers, or numbers written as text ("1930").
        let x = match v {
            Value::Number(n) => n.as_f64(),
            Value::String(s) => s.trim().parse::<f64>().ok(),
            _ => None,
        };
        let Some(x) = x.filter(|x| x.is_finite()) else { return false };
        self.from.is_none_or(|lo| x >= lo) && self.below.is_none_or(|hi| x < hi)
    }
}

/// A JSON attribute against a TOML value: text to text (trimmed, case-insensitive), numbers by
/// value (also a number written as text), booleans to booleans.
fn same(v: &Value, e: &toml::Value) -> bool {
    let num = |v: &Value| match v {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => s.trim().parse::<f64>().ok(),
        _ => None,
    };
    match e {
        toml::Value::String(t) => match v {
            Value::String(s) => s.trim().eq_ignore_ascii_case(t.trim()),
            Value::Number(n) => n.to_string() == t.trim(),
            Value::Bool(b) => b.to_string() == t.trim(),
            _ => false,
        },
        toml::Value::Integer(i) => num(v) == Some(*i as f64),
        toml::Value::Float(f) => num(v) == Some(*f),
        toml::Value::Boolean(b) => v.as_bool() == Some(*b),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BAG: &str = r#"
default = "a plain brick house"
[[rule]]
attribute = "oorspronkelijkbouwjaar"
below = 1930
style = "dutch brick, classical, slate roof"
[[rule]]
attribute = "oorspronkelijkbouwjaar"
from = 1930
below = 1970
style = "post-war brick, flat roof"
[[rule]]
attribute = "dak_type"
in = ["slanted", "multiple horizontal"]
style = "with dormers"
[[rule]]
attribute = "kas_warenhuis"
equals = true
style = "a glass greenhouse"
"#;

    fn attrs(v: Value) -> Map<String, Value> {
        v.as_object().unwrap().clone()
    }

    #[test]
    fn matching_rules_add_their_styles_in_file_order() {
        let r = StyleRules::parse(BAG).unwrap();
        let old = attrs(serde_json::json!({"oorspronkelijkbouwjaar": 1905, "dak_type": "slanted"}));
        assert_eq!(r.style_for(&old), Some(("dutch brick, classical, slate roof, with dormers".into(), vec![1, 3])));
        // The bounds: from ≤ x < below; a year written as text counts.
        let y1930 = attrs(serde_json::json!({"oorspronkelijkbouwjaar": "1930", "dak_type": "horizontal"}));
        assert_eq!(r.style_for(&y1930).unwrap().0, "post-war brick, flat roof");
        let glass = attrs(serde_json::json!({"oorspronkelijkbouwjaar": 1990, "kas_warenhuis": true}));
        assert_eq!(r.style_for(&glass).unwrap().0, "a glass greenhouse");
        // Nothing matches (no year, another roof): the default.
        assert_eq!(
            r.style_for(&attrs(serde_json::json!({"dak_type": "x"}))),
            Some(("a plain brick house".into(), vec![]))
        );
    }

    #[test]
    fn bad_rules_name_the_line_or_the_rule() {
        let e = StyleRules::parse("[[rule]]\nattribute = 3\n").unwrap_err().to_string();
        assert!(e.starts_with("line 2"), "{e}");
        let e = StyleRules::parse("[[rule]]\nattribute = \"a\"\nstyle = \"s\"\n").unwrap_err().to_string();
        assert!(e.contains("rule 1 (attribute 'a')") && e.contains("exactly one"), "{e}");
        let e = StyleRules::parse("[[rule]]\nattribute = \"a\"\nstyle = \"s\"\nequals = 1\nbelow = 3\n").unwrap_err();
        assert!(e.to_string().contains("exactly one"), "{e}");
        assert!(StyleRules::parse("[[rule]]\nattribute = \"a\"\nstyle = \"s\"\nequal = 1\n").is_err(), "unknown key");
    }
}
