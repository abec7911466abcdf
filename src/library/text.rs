//! The offline text representation behind Φ_text (paper eq. 10): words lower-cased, a plural
//! "s" dropped, stop words removed, every word of a synonym group (`rules/synonyms.toml`) counted
//! as the group's first word, then weighted by inverse document frequency over the catalog and
//! normalised. Φ_text = (1 + cos) / 2. Multi-word synonyms ("roof window") match as phrases.
//! CLIP is not available offline; this is deterministic, explainable and needs no model file.

use std::collections::BTreeMap;

use super::Asset;
use crate::num::Clamp;

const SYNONYMS: &str = include_str!("../../rules/synonyms.toml");
const STOP: &[&str] = &[
    "a", "an", "the", "of", "and", "with", "in", "on", "for", "to", "or", "by", "its", "it", "under", "over", "into",
    "as", "at",
];

#[derive(Debug, Clone, Default)]
pub struct TextModel {
    /// Phrase (as words) → canonical word, longest phrases first.
    phrases: Vec<(Vec<String>, String)>,
    idf: BTreeMap<String, f64>,
    /// The embedding of every asset's text, by catalog index.
    pub assets: Vec<Vec<(String, f64)>>,
    /// Dense embeddings from a model (the opt-in alternative, `docs/llm.md`): when set, texts it
    /// holds are compared by their dense vectors instead.
    pub dense: Option<std::sync::Arc<Dense>>,
}

/// Dense text embeddings (unit length) of every asset's text and of the role texts queried.
#[derive(Debug, Clone, PartialEq)]
pub struct Dense {
    /// The embedding model, for the slot keys.
    pub model: String,
    pub assets: Vec<Vec<f64>>,
    pub texts: BTreeMap<String, Vec<f64>>,
}

/// A role's text T_i as the scoring model sees it.
#[derive(Debug, Clone, PartialEq)]
pub enum Query {
    /// Weighted words (the lexical model).
    Words(Vec<(String, f64)>),
    /// A dense embedding (unit length).
    Dense(Vec<f64>),
}

impl Query {
    /// The query as text with exact bits (part of a slot's key for incremental builds).
    pub fn key(&self) -> String {
        match self {
            Query::Words(w) => w.iter().map(|(t, x)| format!("{t}:{:x},", x.to_bits())).collect(),
            Query::Dense(v) => v.iter().map(|x| format!("{:x},", x.to_bits())).collect(),
        }
    }
}

/// A vector scaled to unit length (unchanged when zero).
pub fn unit(v: &[f64]) -> Vec<f64> {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if n > 0.0 { v.iter().map(|x| x / n).collect() } else { v.to_vec() }
}

fn stem(w: &str) -> String {
    let w = w.trim_matches('\'');
    if w.len() > 3 && w.ends_with('s') && !w.ends_with("ss") && !w.ends_with("us") && !w.ends_with("is") {
        w[..w.len() - 1].to_string()
    } else {
        w.to_string()
    }
}

fn raw_words(text: &str) -> Vec<String> {
    text.to_lowercase().split(|c: char| !c.is_alphanumeric() && c != '\'').filter(|w| !w.is_empty()).map(stem).collect()
}

impl TextModel {
    pub fn new(assets: &[Asset]) -> TextModel {
        let groups: Vec<Vec<String>> = toml::from_str::<BTreeMap<String, Vec<Vec<String>>>>(SYNONYMS)
            .ok()
            .and_then(|mut t| t.remove("groups"))
            .unwrap_or_default();
        let mut phrases = Vec::new();
        for g in &groups {
            let Some(head) = g.first().map(|h| raw_words(h).join("_")) else { continue };
            for w in g {
                phrases.push((raw_words(w), head.clone()));
            }
        }
        phrases.sort_by(|a, b| b.0.len().cmp(&a.0.len()).then(a.0.cmp(&b.0)));
        let mut m = TextModel { phrases, idf: BTreeMap::new(), assets: Vec::new(), dense: None };
        let docs: Vec<Vec<String>> = assets.iter().map(|a| m.tokens(&a.text)).collect();
        let n = docs.len().max(1) as f64;
        let mut df: BTreeMap<String, usize> = BTreeMap::new();
        for d in &docs {
            let mut seen: Vec<&String> = d.iter().collect();
            seen.sort();
            seen.dedup();
            for w in seen {
                *df.entry(w.clone()).or_default() += 1;
            }
        }
        m.idf = df.into_iter().map(|(w, c)| (w, (1.0 + n / c as f64).ln())).collect();
        m.assets = docs.iter().map(|d| m.weigh(d)).collect();
        m
    }

    /// Canonical tokens of a text.
    pub fn tokens(&self, text: &str) -> Vec<String> {
        let w: Vec<String> = raw_words(text);
        let mut out = Vec::new();
        let mut i = 0;
        'outer: while i < w.len() {
            for (p, head) in &self.phrases {
                if !p.is_empty() && w.len() - i >= p.len() && w[i..i + p.len()] == p[..] {
                    out.push(head.clone());
                    i += p.len();
                    continue 'outer;
                }
            }
            if !STOP.contains(&w[i].as_str()) {
                out.push(w[i].clone());
            }
            i += 1;
        }
        out
    }

    fn weigh(&self, tokens: &[String]) -> Vec<(String, f64)> {
        let mut tf: BTreeMap<&str, f64> = BTreeMap::new();
        for t in tokens {
            *tf.entry(t).or_default() += 1.0;
        }
        // A word no asset uses still counts (it lowers the cosine with every asset alike).
        let unseen = (1.0 + self.assets.len().max(1) as f64).ln();
        let mut v: Vec<(String, f64)> = tf
            .into_iter()
            .map(|(t, c)| (t.to_string(), c.sqrt() * self.idf.get(t).copied().unwrap_or(unseen)))
            .collect();
        let norm = v.iter().map(|(_, x)| x * x).sum::<f64>().sqrt();
        if norm > 0.0 {
            v.iter_mut().for_each(|(_, x)| *x /= norm);
        }
        v
    }

    /// The query of a text: its dense embedding when the dense table holds it, else its words.
    pub fn embed(&self, text: &str) -> Query {
        if let Some(v) = self.dense.as_ref().and_then(|d| d.texts.get(text)) {
            return Query::Dense(v.clone());
        }
        Query::Words(self.weigh(&self.tokens(text)))
    }

    /// Φ_text between a query and asset `i`: (1 + cos) / 2 (eq. 10).
    pub fn phi(&self, query: &Query, asset: usize) -> f64 {
        let query = match query {
            Query::Words(w) => w,
            Query::Dense(v) => {
                let Some(a) = self.dense.as_ref().and_then(|d| d.assets.get(asset)) else { return 0.5 };
                let dot: f64 = v.iter().zip(a).map(|(x, y)| x * y).sum();
                return (1.0 + dot.clamped(-1.0, 1.0)) / 2.0;
            }
        };
        let Some(a) = self.assets.get(asset) else { return 0.5 };
        let (mut i, mut j, mut dot) = (0, 0, 0.0);
        while i < query.len() && j < a.len() {
            match query[i].0.cmp(&a[j].0) {
                std::cmp::Ordering::Less => i += 1,
                std::cmp::Ordering::Greater => j += 1,
                std::cmp::Ordering::Equal => {
                    dot += query[i].1 * a[j].1;
                    i += 1;
                    j += 1;
                }
            }
        }
        (1.0 + dot) / 2.0
    }
}

#[cfg(test)]
mod tests {
    use crate::library::Library;
    use crate::params::ParamTable;
    use crate::roles::RoleTable;

    #[test]
    fn synonyms_and_phrases_meet() {
        let l = Library::shipped(&RoleTable::shipped(), &ParamTable::shipped()).unwrap();
        let t = &l.text;
        assert_eq!(t.tokens("Balustrades of stone"), t.tokens("railing masonry"));
        assert_eq!(t.tokens("a roof window"), vec!["skylight".to_string()]);
        // A paraphrase finds the right asset among the railings.
        let q = t.embed("classical balustrade with turned balusters");
        let best = l.for_role("railing").max_by(|a, b| t.phi(&q, a.0).total_cmp(&t.phi(&q, b.0))).unwrap();
        assert_eq!(best.1.id, "rail_balusters_stone");
        let q = t.embed("japanese shoji");
        let best = l.for_role("window").max_by(|a, b| t.phi(&q, a.0).total_cmp(&t.phi(&q, b.0))).unwrap();
        assert_eq!(best.1.id, "win_shoji");
        let phi = t.phi(&q, best.0);
        assert!(phi > 0.5 && phi <= 1.0, "{phi}");
    }
}
