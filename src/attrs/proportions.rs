//! Proportions and counts in the style text (`rules/proportions.toml`, compiled in): an
//! adjective before a part scales the style's number parameters ("deep reveals", "slender
//! columns") or the facade rhythm ("tall windows", "wide bays"); a number before a noun sets a
//! count ("three-storey", "two mullions"). Pure.

use std::collections::BTreeMap;

use serde::Deserialize;

use super::rules::{BREAKS, negated_at, words};
use crate::params::{ParamKind, ParamTable};

/// Factors on the facade rhythm (storey height, bay width, window share and height).
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FacadeScale {
    pub storey_m: Option<f64>,
    pub bay_m: Option<f64>,
    pub window_share: Option<f64>,
    pub window_height_m: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Proportion {
    /// Each phrase as its words (tokenised once, when the file is read).
    #[serde(deserialize_with = "phrases")]
    pub adjectives: Vec<Vec<String>>,
    #[serde(deserialize_with = "phrases")]
    pub parts: Vec<Vec<String>>,
    /// `ROLE.PARAM` → factor on the number parameter.
    #[serde(default)]
    pub scale: BTreeMap<String, f64>,
    #[serde(default)]
    pub facade: FacadeScale,
}

/// Phrases as their words, empty ones left out.
fn phrases<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<Vec<String>>, D::Error> {
    let v: Vec<String> = Deserialize::deserialize(d)?;
    Ok(v.iter().map(|p| words(p)).filter(|p| !p.is_empty()).collect())
}

/// What a count sets (`sets` in the file: `facade.storeys` or `ROLE.PARAM.INDEX`).
#[derive(Debug, Clone, PartialEq)]
pub enum CountTarget {
    /// The number of storeys coarse walls are cut into.
    Storeys,
    /// Entry `index` of an int-list parameter (`window.mullion_grid.0`).
    ListEntry { role: String, param: String, index: usize },
    /// An int parameter (`sloped_roof.chimneys`).
    Int { role: String, param: String },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCount {
    #[serde(deserialize_with = "phrases")]
    words: Vec<Vec<String>>,
    sets: String,
    #[serde(default)]
    offset: i64,
}

#[derive(Debug, Clone)]
pub struct Count {
    pub words: Vec<Vec<String>>,
    pub target: CountTarget,
    pub offset: i64,
}

#[derive(Debug, Deserialize)]
struct RawFile {
    #[serde(default)]
    proportion: Vec<Proportion>,
    #[serde(default)]
    count: Vec<RawCount>,
}

/// The proportion and count rules.
#[derive(Debug, Clone, Default)]
pub struct Proportions {
    pub proportions: Vec<Proportion>,
    pub counts: Vec<Count>,
}

/// One proportion or count the text asks for, at word positions `start..end`.
#[derive(Debug, Clone, PartialEq)]
pub enum Ask {
    Scale { rule: usize },
    Count { count: usize, value: i64 },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Hit {
    pub start: usize,
    pub end: usize,
    pub ask: Ask,
    pub phrase: String,
}

const NUMBER_WORDS: &[&str] = &[
    "zero",
    "one",
    "two",
    "three",
    "four",
    "five",
    "six",
    "seven",
    "eight",
    "nine",
    "ten",
    "eleven",
    "twelve",
    "thirteen",
    "fourteen",
    "fifteen",
    "sixteen",
    "seventeen",
    "eighteen",
    "nineteen",
    "twenty",
];

/// A number word or digits ("three", "3", "single", "double").
fn number(w: &str) -> Option<i64> {
    match w {
        "single" => Some(1),
        "double" => Some(2),
        "triple" => Some(3),
        _ => NUMBER_WORDS
            .iter()
            .position(|n| *n == w)
            .map(|i| i as i64)
            .or_else(|| (w.len() <= 3 && w.bytes().all(|b| b.is_ascii_digit())).then(|| w.parse().ok()).flatten()),
    }
}

/// The longest of `phrases` (each as words) at `w[i..]`: its length.
fn phrase_at(w: &[String], i: usize, phrases: &[Vec<String>]) -> Option<usize> {
    phrases.iter().filter(|p| w.get(i..i + p.len()) == Some(&p[..])).map(Vec::len).max()
}

impl Proportions {
    /// The shipped rules, checked against the parameter table.
    pub fn shipped(params: &ParamTable) -> Result<Proportions, String> {
        Proportions::from_toml(include_str!("../../rules/proportions.toml"), params)
    }

    pub fn from_toml(text: &str, params: &ParamTable) -> Result<Proportions, String> {
        let raw: RawFile = toml::from_str(text).map_err(|e| format!("rules/proportions.toml: {e}"))?;
        for p in &raw.proportion {
            for (k, f) in &p.scale {
                let (role, param) = k.split_once('.').ok_or_else(|| format!("'{k}' is not ROLE.PARAM"))?;
                match params.get(role, param).map(|p| &p.kind) {
                    Some(ParamKind::Number { .. }) => {}
                    _ => return Err(format!("rules/proportions.toml: '{k}' is not a number parameter")),
                }
                if !(*f > 0.0 && *f <= 10.0) {
                    return Err(format!("rules/proportions.toml: '{k}' factor {f} is outside 0..10"));
                }
            }
            let fs = p.facade;
            if [fs.storey_m, fs.bay_m, fs.window_share, fs.window_height_m]
                .iter()
                .flatten()
                .any(|f| !(*f > 0.0 && *f <= 10.0))
            {
                return Err("rules/proportions.toml: a facade factor is outside 0..10".into());
            }
            if p.adjectives.is_empty() || p.parts.is_empty() {
                return Err("rules/proportions.toml: a proportion needs adjectives and parts".into());
            }
        }
        let mut counts = Vec::new();
        for c in raw.count {
            let target = match c.sets.as_str() {
                "facade.storeys" => CountTarget::Storeys,
                sets => {
                    let mut it = sets.split('.');
                    let (role, param, index) = (it.next(), it.next(), it.next().and_then(|i| i.parse::<usize>().ok()));
                    match (role, param, index) {
                        (Some(r), Some(p), Some(i)) if matches!(params.get(r, p).map(|p| &p.kind), Some(ParamKind::IntList { len, .. }) if i < *len) => {
                            CountTarget::ListEntry { role: r.to_string(), param: p.to_string(), index: i }
                        }
                        (Some(r), Some(p), None)
                            if it.next().is_none()
                                && matches!(params.get(r, p).map(|p| &p.kind), Some(ParamKind::Int { .. })) =>
                        {
                            CountTarget::Int { role: r.to_string(), param: p.to_string() }
                        }
                        _ => {
                            return Err(format!(
                                "rules/proportions.toml: count sets '{sets}', not facade.storeys, ROLE.PARAM of an int or ROLE.PARAM.INDEX of an int list"
                            ));
                        }
                    }
                }
            };
            counts.push(Count { words: c.words, target, offset: c.offset });
        }
        Ok(Proportions { proportions: raw.proportion, counts })
    }

    /// Every proportion and count in `w` that is not negated, in text order.
    pub fn hits(&self, w: &[String]) -> Vec<Hit> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < w.len() {
            if let Some(h) = self.count_at(w, i).or_else(|| self.proportion_at(w, i)) {
                i = h.end;
                if !negated_at(w, h.start) {
                    out.push(h);
                }
                continue;
            }
            i += 1;
        }
        out
    }

    fn count_at(&self, w: &[String], i: usize) -> Option<Hit> {
        let value = number(&w[i])?;
        self.counts.iter().enumerate().find_map(|(k, c)| {
            let n = phrase_at(w, i + 1, &c.words)?;
            let end = i + 1 + n;
            Some(Hit {
                start: i,
                end,
                ask: Ask::Count { count: k, value: value + c.offset },
                phrase: w[i..end].join(" "),
            })
        })
    }

    fn proportion_at(&self, w: &[String], i: usize) -> Option<Hit> {
        // The adjective, then its part within two more words (not across a break): the first
        // rule in file order whose adjective and part both match.
        self.proportions.iter().enumerate().find_map(|(k, p)| {
            let a = phrase_at(w, i, &p.adjectives)?;
            (0..=2).find_map(|gap| {
                let at = i + a + gap;
                if w.get(i + a..at.min(w.len()))?.iter().any(|x| BREAKS.contains(&x.as_str())) {
                    return None;
                }
                let n = phrase_at(w, at, &p.parts)?;
                Some(Hit { start: i, end: at + n, ask: Ask::Scale { rule: k }, phrase: w[i..at + n].join(" ") })
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adjectives_find_their_parts_and_numbers_their_nouns() {
        let params = ParamTable::shipped();
        let p = Proportions::shipped(&params).unwrap();
        let hits = |t: &str| p.hits(&words(t));
        let h = hits("a three-storey house with large arched windows and slender columns");
        assert_eq!(h.len(), 3, "{h:?}");
        assert_eq!(h[0].phrase, "three storey");
        assert!(matches!(h[0].ask, Ask::Count { value: 3, .. }));
        assert_eq!(h[1].phrase, "large arched windows");
        assert_eq!(h[2].phrase, "slender columns");
        let h = hits("two mullions, 4 storeys");
        assert!(matches!(h[0].ask, Ask::Count { value: 3, .. }), "two mullions: three panes across");
        assert!(matches!(h[1].ask, Ask::Count { value: 4, .. }));
        assert!(hits("not deep reveals").is_empty(), "negated");
        assert!(hits("tall, windows").is_empty(), "a break between");
        let bad = "[[proportion]]\nadjectives = [\"x\"]\nparts = [\"y\"]\nscale = { \"window.head_profile\" = 2.0 }\n";
        assert!(Proportions::from_toml(bad, &params).unwrap_err().contains("not a number parameter"));
    }
}
