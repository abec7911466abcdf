//! The semantic fallback of the style text: words the lexicon did not take are compared, by a
//! static embedding table, with every style's and modifier's phrases, and a word (or two
//! adjacent words) close enough to one gets its style or its modifier ("a timberframe inn" →
//! the timber-frame modifier, nearest "timber frame" at 0.92).
//!
//! The table (`rules/semantic/`, model2vec format, read by `model2vec-rs`) is distilled from
//! all-MiniLM-L6-v2 (Apache-2.0) by `tools/distill_static.py`: 30,522 word pieces × 128 float16.
//! A text's vector is the normalised mean of its pieces' rows, so it is offline, deterministic
//! and takes microseconds; it is compiled into the binary. Pure (the table is read once).
//!
//! Where a static table is weak: a single word is close to every phrase that contains it
//! ("roof" to "green roof" at 0.83), so a phrase sharing a word with the candidate is never its
//! nearest (the lexicon saw that phrase and it did not match), and the parts' own names
//! ("walls", "roof") are not candidates. The thresholds were set on 104 words none of the rules
//! holds (`tests` in `rules.rs`, `the_semantic_fallback_is_right_where_it_answers`): a style
//! needs 0.70 (at 0.65 "skyscraper" became scottish baronial, nearest "tower house"), a
//! modifier 0.68 (at 0.62 "shop" gave shop-front bays), and a style is only taken when no style
//! phrase matched.

use std::sync::OnceLock;

use model2vec_rs::model::StaticModel;

/// The least cosine at which a word gets a style (when no style phrase matched).
pub const STYLE_MIN: f32 = 0.70;
/// The least cosine at which a word gets a modifier.
pub const MODIFIER_MIN: f32 = 0.68;

/// What an anchor phrase stands for: a style or a modifier (indices into the rule book's lists).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Target {
    Style(usize),
    Modifier(usize),
}

/// One phrase of the rules with its vector.
#[derive(Debug, Clone)]
struct Anchor {
    target: Target,
    phrase: String,
    words: Vec<String>,
}

/// The rule book's phrases embedded, in one row-major buffer.
#[derive(Debug, Clone, Default)]
pub struct Anchors {
    anchors: Vec<Anchor>,
    vectors: Vec<f32>,
    dim: usize,
}

/// A word or two of the text that the fallback gave to a style or modifier.
#[derive(Debug, Clone, PartialEq)]
pub struct Nearest {
    /// Word positions `start..end` in [`super::rules::words`]'s list.
    pub start: usize,
    pub end: usize,
    pub words: String,
    pub target: Target,
    /// The anchor phrase it is nearest to, and the cosine.
    pub phrase: String,
    pub score: f32,
}

impl Nearest {
    /// How the evidence says it: `"timberframe" (nearest: "timber frame", 0.92)`.
    pub fn evidence(&self) -> String {
        format!("\"{}\" (nearest: \"{}\", {:.2})", self.words, self.phrase, self.score)
    }
}

/// The shipped table, read on first use; `None` (and a warning) if it does not load, in which
/// case the rules work without the fallback.
fn model() -> Option<&'static StaticModel> {
    static MODEL: OnceLock<Option<StaticModel>> = OnceLock::new();
    MODEL
        .get_or_init(|| {
            match StaticModel::from_bytes(
                include_bytes!("../../rules/semantic/tokenizer.json").as_slice(),
                include_bytes!("../../rules/semantic/model.safetensors").as_slice(),
                include_bytes!("../../rules/semantic/config.json").as_slice(),
                Some(true),
            ) {
                Ok(m) => Some(m),
                Err(e) => {
                    tracing::warn!("the semantic table (rules/semantic) did not load: {e}; no fallback");
                    None
                }
            }
        })
        .as_ref()
}

/// The unit vector of a text, or `None` without a table (or for a text of no word pieces).
pub fn embed(text: &str) -> Option<Vec<f32>> {
    let v = model()?.encode_single(text);
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    (n > 0.0).then(|| v.into_iter().map(|x| x / n).collect())
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Whether two words are the same but for a plural or past ending ("tile"/"tiles",
/// "terrace"/"terraced").
fn same_word(a: &str, b: &str) -> bool {
    let (short, long) = if a.len() <= b.len() { (a, b) } else { (b, a) };
    long == short || ["s", "es", "d", "ed"].iter().any(|end| long.strip_suffix(end) == Some(short))
}

impl Anchors {
    /// Embeds the phrases (`(target, phrase, its words)`); empty without a table.
    pub fn new(phrases: Vec<(Target, String, Vec<String>)>) -> Anchors {
        let mut out = Anchors::default();
        for (target, phrase, words) in phrases {
            let Some(v) = embed(&phrase) else { continue };
            out.dim = v.len();
            out.vectors.extend(v);
            out.anchors.push(Anchor { target, phrase, words });
        }
        out
    }

    /// The nearest style and the nearest modifier phrase of `text` (whose words are `words`),
    /// leaving out phrases that share one of its words.
    fn nearest(&self, text: &str, words: &[String]) -> [Option<(usize, f32)>; 2] {
        let mut best = [None::<(usize, f32)>; 2];
        let Some(v) = embed(text) else { return best };
        if v.len() != self.dim {
            return best;
        }
        for (i, a) in self.anchors.iter().enumerate() {
            if a.words.iter().any(|x| words.iter().any(|y| same_word(x, y))) {
                continue;
            }
            let s = dot(&v, &self.vectors[i * self.dim..(i + 1) * self.dim]);
            let k = matches!(a.target, Target::Modifier(_)) as usize;
            if best[k].is_none_or(|(_, b)| s > b) {
                best[k] = Some((i, s));
            }
        }
        best
    }

    /// The candidates' hits: every word at a `candidate` position alone, and every two adjacent
    /// ones together, nearest a style at ≥ [`STYLE_MIN`] or a modifier at ≥ [`MODIFIER_MIN`];
    /// where they overlap, the closer one. In text order.
    pub fn hits(&self, w: &[String], candidate: &[bool]) -> Vec<Nearest> {
        let mut found: Vec<Nearest> = Vec::new();
        for start in 0..w.len() {
            for len in 1..=2 {
                let end = start + len;
                if end > w.len() || !candidate[start..end].iter().all(|&c| c) {
                    continue;
                }
                let text = w[start..end].join(" ");
                for (i, s) in self.nearest(&text, &w[start..end]).into_iter().flatten() {
                    let a = &self.anchors[i];
                    let min = if matches!(a.target, Target::Style(_)) { STYLE_MIN } else { MODIFIER_MIN };
                    if s >= min {
                        let words = text.clone();
                        found.push(Nearest { start, end, words, target: a.target, phrase: a.phrase.clone(), score: s });
                    }
                }
            }
        }
        // Closest first (ties: earlier, shorter), then keep those that overlap none kept before.
        found.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.start.cmp(&b.start)).then(a.end.cmp(&b.end)));
        let mut kept: Vec<Nearest> = Vec::new();
        for n in found {
            if kept.iter().all(|k| n.end <= k.start || k.end <= n.start) {
                kept.push(n);
            }
        }
        kept.sort_by_key(|n| n.start);
        kept
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cos(a: &str, b: &str) -> f32 {
        dot(&embed(a).unwrap(), &embed(b).unwrap())
    }

    #[test]
    fn the_shipped_table_loads_and_related_words_are_closer_than_unrelated_ones() {
        let v = embed("brickwork").expect("the shipped table loads");
        assert_eq!(v.len(), 128);
        assert!(cos("brickwork", "brick") > 0.75, "{}", cos("brickwork", "brick"));
        assert!(cos("brickwork", "brick") > cos("brickwork", "thatch") + 0.2);
        assert!(cos("timberframe", "timber frame") > cos("timberframe", "glass facade"));
        // Same text, same vector (the table is read once; no randomness).
        assert_eq!(embed("a gothic chapel"), embed("a gothic chapel"));
    }

    #[test]
    fn plurals_and_past_forms_are_the_same_word() {
        assert!(same_word("tile", "tiles"));
        assert!(same_word("terraced", "terrace"));
        assert!(same_word("arches", "arch"));
        assert!(!same_word("rustic", "rusticated"));
        assert!(!same_word("brick", "brickwork"));
    }

    #[test]
    fn a_phrase_sharing_the_word_is_never_its_nearest() {
        let w = |s: &str| s.split(' ').map(str::to_string).collect::<Vec<_>>();
        let a = Anchors::new(vec![
            (Target::Modifier(0), "green roof".into(), w("green roof")),
            (Target::Modifier(1), "brick".into(), w("brick")),
        ]);
        let text = w("roof brickwork");
        let hits = a.hits(&text, &[true, true]);
        assert!(hits.iter().all(|h| h.phrase != "green roof"), "{hits:?}");
        assert!(hits.iter().any(|h| h.words == "brickwork" && h.phrase == "brick"), "{hits:?}");
    }
}
