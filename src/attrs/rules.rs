//! The offline attribute source: declarative style files (`rules/styles/*.toml`) chosen by the
//! phrases of the style text, then modifier phrases (`rules/modifiers.toml`, with negation such
//! as "without balconies") that set parameters whatever the style. Deterministic.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::OnceLock;

use serde::Deserialize;

use super::proportions::{Ask, CountTarget};
use super::semantic::{Anchors, Nearest, Target};
use super::{RoleAttributes, SemanticAttributes};
use crate::colour::{Lexicon, to_hex};
use crate::num::Clamp;
use crate::params::{ParamTable, ParamValue, toml_to_value};

#[derive(Debug, Clone, Deserialize)]
pub struct StyleFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    #[serde(default)]
    pub phrases: Vec<String>,
    #[serde(default)]
    pub roles: BTreeMap<String, StyleRole>,
    /// The style's facade rhythm, for the facade subdivision of coarse walls.
    #[serde(default)]
    pub facade: Rhythm,
    /// The style's colours: role (or `shutters`) → a colour name or `#rrggbb`.
    #[serde(default)]
    pub colours: BTreeMap<String, String>,
}

/// The colour parameter a style file's `[colours]` key sets.
fn colour_param(key: &str) -> (&str, &str) {
    match key {
        "shutters" => ("window", "shutter_colour"),
        role => (role, "colour"),
    }
}

/// Storey height, bay width and window proportions (metres, share of the bay) a style or a
/// phrase gives the facade subdivision (`partition auto`): what it leaves out, it leaves as it was.
#[derive(Debug, Clone, Copy, Default, PartialEq, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Rhythm {
    pub storey_m: Option<f64>,
    pub bay_m: Option<f64>,
    pub window_share: Option<f64>,
    pub window_height_m: Option<f64>,
    /// A number of storeys ("three-storey"): the storey height follows from the eaves height.
    pub storeys: Option<u32>,
}

impl Rhythm {
    /// `other`'s values over these.
    fn over(self, other: Rhythm) -> Rhythm {
        Rhythm {
            storey_m: other.storey_m.or(self.storey_m),
            bay_m: other.bay_m.or(self.bay_m),
            window_share: other.window_share.or(self.window_share),
            window_height_m: other.window_height_m.or(self.window_height_m),
            storeys: other.storeys.or(self.storeys),
        }
    }

    /// These values times the factors (a value not given is the partitioner's default first),
    /// kept inside the ranges [`Rhythm::check`] allows.
    fn scaled(self, f: super::proportions::FacadeScale) -> Rhythm {
        let d = crate::dataset::partition::PartitionOptions::default();
        let storey = self.storey_m.unwrap_or(d.storey);
        let default_window = crate::dataset::partition::PartitionOptions { storey, ..d }.window_height();
        let by = |v: Option<f64>, base: f64, f: Option<f64>, (lo, hi): (f64, f64)| match f {
            Some(f) => Some(crate::geom::round6((v.unwrap_or(base) * f).clamped(lo, hi))),
            None => v,
        };
        Rhythm {
            storey_m: by(self.storey_m, d.storey, f.storey_m, (2.0, 10.0)),
            bay_m: by(self.bay_m, d.bay, f.bay_m, (1.0, 20.0)),
            window_share: by(self.window_share, d.window_share, f.window_share, (0.15, 0.95)),
            window_height_m: by(self.window_height_m, default_window, f.window_height_m, (0.6, 8.0)),
            storeys: self.storeys,
        }
    }

    /// Whether every value is in the range the partitioner takes.
    fn check(&self) -> Result<(), String> {
        let within = |v: Option<f64>, (lo, hi): (f64, f64), what: &str| match v {
            Some(x) if !(lo..=hi).contains(&x) => Err(format!("facade {what} {x} is outside {lo}..{hi}")),
            _ => Ok(()),
        };
        within(self.storey_m, (2.0, 10.0), "storey_m")?;
        within(self.bay_m, (1.0, 20.0), "bay_m")?;
        within(self.window_share, (0.15, 0.95), "window_share")?;
        within(self.window_height_m, (0.6, 8.0), "window_height_m")?;
        match self.storeys {
            Some(n) if !(1..=60).contains(&n) => Err(format!("facade storeys {n} is outside 1..60")),
            _ => Ok(()),
        }
    }

    /// The partition options with these values over `base`.
    pub fn apply(
        &self,
        base: crate::dataset::partition::PartitionOptions,
    ) -> crate::dataset::partition::PartitionOptions {
        crate::dataset::partition::PartitionOptions {
            storey: self.storey_m.unwrap_or(base.storey),
            bay: self.bay_m.unwrap_or(base.bay),
            window_share: self.window_share.unwrap_or(base.window_share),
            window_height: self.window_height_m.or(base.window_height),
            storeys: self.storeys.or(base.storeys),
            ..base
        }
    }
}

#[derive(Debug, Clone, Deserialize, Default)]
pub struct StyleRole {
    #[serde(default)]
    pub family: String,
    #[serde(default)]
    pub materials: Vec<String>,
    #[serde(default)]
    pub style_tags: Vec<String>,
    #[serde(default)]
    pub params: BTreeMap<String, toml::Value>,
    pub active: Option<bool>,
}

#[derive(Debug, Clone, Deserialize)]
struct ModifierFile {
    #[serde(default)]
    modifier: Vec<Modifier>,
}

#[derive(Debug, Clone, Deserialize)]
pub struct Modifier {
    pub phrases: Vec<String>,
    #[serde(default)]
    pub set: BTreeMap<String, toml::Value>,
    #[serde(default)]
    pub negated: BTreeMap<String, toml::Value>,
    /// The facade rhythm the phrase asks for ("tall narrow windows", "wide shop fronts").
    #[serde(default)]
    pub facade: Rhythm,
}

#[derive(Debug, thiserror::Error)]
pub enum RulesError {
    #[error("{file}: {message}")]
    Bad { file: String, message: String },
    #[error("{0}: cannot read: {1}")]
    Io(String, std::io::Error),
}

/// One style text as the rules read it ([`RuleBook::read`]): computed once per text and shared
/// by choosing the style, the attributes, the facade rhythm and the unmatched words.
#[derive(Debug, Clone)]
pub struct Reading {
    /// The text's words ([`words`]).
    pub w: Vec<String>,
    /// Which words a style, modifier, colour or proportion phrase takes.
    pub taken: Vec<bool>,
    /// The semantic fallback's hits among the other words.
    pub nearest: Vec<Nearest>,
}

/// The styles and modifiers, validated against the role and parameter tables.
#[derive(Debug, Clone)]
pub struct RuleBook {
    /// In name order; `default` is used when no phrase matches.
    pub styles: Vec<StyleFile>,
    pub modifiers: Vec<Modifier>,
    /// Adjectives on parts and counts (`rules/proportions.toml`).
    pub proportions: super::proportions::Proportions,
    /// The styles' and modifiers' phrases embedded for the semantic fallback, on first use.
    anchors: OnceLock<Anchors>,
}

const SHIPPED_STYLES: &[(&str, &str)] = &[
    ("adobe_pueblo.toml", include_str!("../../rules/styles/adobe_pueblo.toml")),
    ("alpine_chalet.toml", include_str!("../../rules/styles/alpine_chalet.toml")),
    ("amsterdam_school.toml", include_str!("../../rules/styles/amsterdam_school.toml")),
    ("art_deco.toml", include_str!("../../rules/styles/art_deco.toml")),
    ("art_nouveau.toml", include_str!("../../rules/styles/art_nouveau.toml")),
    ("baroque.toml", include_str!("../../rules/styles/baroque.toml")),
    ("bauhaus.toml", include_str!("../../rules/styles/bauhaus.toml")),
    ("brutalist.toml", include_str!("../../rules/styles/brutalist.toml")),
    ("byzantine.toml", include_str!("../../rules/styles/byzantine.toml")),
    ("cape_cod.toml", include_str!("../../rules/styles/cape_cod.toml")),
    ("chinese.toml", include_str!("../../rules/styles/chinese.toml")),
    ("classical.toml", include_str!("../../rules/styles/classical.toml")),
    ("colonial.toml", include_str!("../../rules/styles/colonial.toml")),
    ("craftsman.toml", include_str!("../../rules/styles/craftsman.toml")),
    ("deconstructivist.toml", include_str!("../../rules/styles/deconstructivist.toml")),
    ("default.toml", include_str!("../../rules/styles/default.toml")),
    ("dutch_canal_house.toml", include_str!("../../rules/styles/dutch_canal_house.toml")),
    ("edwardian.toml", include_str!("../../rules/styles/edwardian.toml")),
    ("farmhouse.toml", include_str!("../../rules/styles/farmhouse.toml")),
    ("georgian.toml", include_str!("../../rules/styles/georgian.toml")),
    ("gothic.toml", include_str!("../../rules/styles/gothic.toml")),
    ("gothic_revival.toml", include_str!("../../rules/styles/gothic_revival.toml")),
    ("haussmann.toml", include_str!("../../rules/styles/haussmann.toml")),
    ("high_tech.toml", include_str!("../../rules/styles/high_tech.toml")),
    ("industrial.toml", include_str!("../../rules/styles/industrial.toml")),
    ("japanese.toml", include_str!("../../rules/styles/japanese.toml")),
    ("korean_hanok.toml", include_str!("../../rules/styles/korean_hanok.toml")),
    ("log_cabin.toml", include_str!("../../rules/styles/log_cabin.toml")),
    ("medieval.toml", include_str!("../../rules/styles/medieval.toml")),
    ("mediterranean.toml", include_str!("../../rules/styles/mediterranean.toml")),
    ("mid_century_modern.toml", include_str!("../../rules/styles/mid_century_modern.toml")),
    ("modern.toml", include_str!("../../rules/styles/modern.toml")),
    ("moorish.toml", include_str!("../../rules/styles/moorish.toml")),
    ("neoclassical.toml", include_str!("../../rules/styles/neoclassical.toml")),
    ("postmodern.toml", include_str!("../../rules/styles/postmodern.toml")),
    ("renaissance.toml", include_str!("../../rules/styles/renaissance.toml")),
    ("romanesque.toml", include_str!("../../rules/styles/romanesque.toml")),
    ("scandinavian.toml", include_str!("../../rules/styles/scandinavian.toml")),
    ("scottish_baronial.toml", include_str!("../../rules/styles/scottish_baronial.toml")),
    ("swahili.toml", include_str!("../../rules/styles/swahili.toml")),
    ("thatched_cottage.toml", include_str!("../../rules/styles/thatched_cottage.toml")),
    ("tropical.toml", include_str!("../../rules/styles/tropical.toml")),
    ("tudor.toml", include_str!("../../rules/styles/tudor.toml")),
    ("victorian.toml", include_str!("../../rules/styles/victorian.toml")),
];

/// Words that negate a phrase that follows within three words.
const NEGATIONS: &[&str] = &["no", "without", "not", "never", "non"];

/// Lowercase words, hyphens read as spaces; a clause break (`,` `;` `.` `:` `!` `?` `(` `)`)
/// becomes the token "|", which no phrase matches and which ends a negation's reach.
pub fn words(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for clause in text.to_lowercase().split([',', ';', '.', ':', '!', '?', '(', ')']) {
        if !out.is_empty() {
            out.push("|".to_string());
        }
        out.extend(
            clause
                .split(|c: char| !c.is_alphanumeric() && c != '\'' && c != '#')
                .filter(|w| !w.is_empty())
                .map(str::to_string),
        );
    }
    out
}

/// Words that say nothing about a style: articles, prepositions, and what the building is (its
/// shape comes from the shell).
const SMALL_WORDS: &[&str] = &[
    "a",
    "an",
    "the",
    "of",
    "in",
    "on",
    "at",
    "for",
    "to",
    "by",
    "from",
    "into",
    "onto",
    "as",
    "or",
    "its",
    "their",
    "his",
    "her",
    "our",
    "my",
    "it",
    "is",
    "are",
    "be",
    "has",
    "have",
    "that",
    "this",
    "which",
    "very",
    "some",
    "all",
    "each",
    "every",
    "one",
    "style",
    "styled",
    "like",
    "kind",
    "type",
    "sort",
    "inspired",
    "look",
    "looking",
    "house",
    "houses",
    "building",
    "buildings",
    "home",
    "homes",
    "block",
    "tower",
    "hall",
    "structure",
    "place",
    "dwelling",
    "property",
    // How a material is put on, which says nothing without the material ("clad in slate").
    "clad",
    "covered",
    "faced",
    "finished",
    "built",
    "made",
    "constructed",
];

/// Kinds of building that some styles answer to but that name no style of their own: when the
/// text also names a style ("a moorish palace"), the style's name decides.
const BUILDING_TYPES: &[&str] = &[
    "church",
    "chapel",
    "cathedral",
    "temple",
    "palace",
    "abbey",
    "monastery",
    "basilica",
    "townhouse",
    "cottage",
    "villa",
    "bungalow",
    "cabin",
    "barn",
    "warehouse",
    "loft",
    "office",
    "shop",
    "inn",
    "pub",
    "castle",
    "manor",
    "mansion",
    "terrace",
    "terraced house",
    "row house",
    "apartment",
    "apartments",
    "factory",
    "school",
];

/// A word that says nothing by itself: a small word, a negation, a clause break or a number.
fn small_word(x: &str) -> bool {
    SMALL_WORDS.contains(&x) || NEGATIONS.contains(&x) || BREAKS.contains(&x) || x.chars().all(|c| c.is_ascii_digit())
}

/// Words after which a negation no longer reaches ("without balconies, with shutters").
pub(super) const BREAKS: &[&str] = &["|", "with", "and", "but", "yet"];

/// Every occurrence of `phrase` in `w`: its first word's position, the position after its last
/// word, and whether it is negated. Colours may stand between the phrase's words ("a flat green
/// roof" holds "flat roof"; the colour is the roof's).
fn occurrences(w: &[String], phrase: &str) -> Vec<(usize, usize, bool)> {
    let p = words(phrase);
    let lex = Lexicon::shipped();
    let end_of = |i: usize| {
        let mut j = i;
        for (k, x) in p.iter().enumerate() {
            while k > 0 && w.get(j) != Some(x) {
                j += lex.colour_at(w, j)?.1;
            }
            (w.get(j) == Some(x)).then_some(())?;
            j += 1;
        }
        Some(j)
    };
    if p.is_empty() {
        return vec![];
    }
    (0..w.len()).filter_map(|i| end_of(i).map(|e| (i, e, negated_at(w, i)))).collect()
}

impl RuleBook {
    pub fn shipped(params: &ParamTable) -> Result<RuleBook, RulesError> {
        let styles = SHIPPED_STYLES.iter().map(|(f, t)| (f.to_string(), t.to_string())).collect();
        RuleBook::from_texts(styles, include_str!("../../rules/modifiers.toml"), params)
    }

    /// The shipped rules plus every `*.toml` style in `dir` (a file with a shipped name replaces it).
    pub fn with_dir(dir: &Path, params: &ParamTable) -> Result<RuleBook, RulesError> {
        // The shipped files first, then the folder's in name order: a later file with the same
        // style name replaces an earlier one, so the user's wins (a map keyed by path sorted an
        // absolute path before `brutalist.toml`, and the shipped style won).
        let mut styles: Vec<(String, String)> =
            SHIPPED_STYLES.iter().map(|(f, t)| (f.to_string(), t.to_string())).collect();
        let rd = std::fs::read_dir(dir).map_err(|e| RulesError::Io(dir.display().to_string(), e))?;
        let mut paths: Vec<std::path::PathBuf> =
            rd.flatten().map(|e| e.path()).filter(|p| p.extension().is_some_and(|x| x == "toml")).collect();
        paths.sort();
        for p in paths {
            let t = std::fs::read_to_string(&p).map_err(|e| RulesError::Io(p.display().to_string(), e))?;
            styles.push((p.display().to_string(), t));
        }
        RuleBook::from_texts(styles, include_str!("../../rules/modifiers.toml"), params)
    }

    pub fn from_texts(
        styles: Vec<(String, String)>,
        modifiers: &str,
        params: &ParamTable,
    ) -> Result<RuleBook, RulesError> {
        let mut out = Vec::new();
        for (file, text) in styles {
            let s: StyleFile =
                toml::from_str(&text).map_err(|e| RulesError::Bad { file: file.clone(), message: e.to_string() })?;
            s.facade.check().map_err(|message| RulesError::Bad { file: file.clone(), message })?;
            for (key, c) in &s.colours {
                let (role, param) = colour_param(key);
                check_key(params, role, param, &toml::Value::String(c.clone())).map_err(|message| RulesError::Bad {
                    file: file.clone(),
                    message: format!("[colours] {message}"),
                })?;
            }
            for (role, r) in &s.roles {
                for (k, v) in &r.params {
                    check_key(params, role, k, v).map_err(|message| RulesError::Bad { file: file.clone(), message })?;
                }
                if !params.roles.contains_key(role) {
                    return Err(RulesError::Bad {
                        file: file.clone(),
                        message: format!("'{role}' is not a role with parameters"),
                    });
                }
            }
            out.push(s);
        }
        // A user's file with the same style name replaces the shipped one.
        let mut by_name: BTreeMap<String, StyleFile> = BTreeMap::new();
        for s in out {
            by_name.insert(s.name.clone(), s);
        }
        if by_name.is_empty() {
            return Err(RulesError::Bad { file: "rules/styles".into(), message: "no style files".into() });
        }
        let m: ModifierFile = toml::from_str(modifiers)
            .map_err(|e| RulesError::Bad { file: "rules/modifiers.toml".into(), message: e.to_string() })?;
        for md in &m.modifier {
            md.facade.check().map_err(|message| RulesError::Bad { file: "rules/modifiers.toml".into(), message })?;
            for (k, v) in md.set.iter().chain(&md.negated) {
                let (role, param) = k.split_once('.').ok_or_else(|| RulesError::Bad {
                    file: "rules/modifiers.toml".into(),
                    message: format!("'{k}' is not ROLE.PARAM"),
                })?;
                check_key(params, role, param, v)
                    .map_err(|message| RulesError::Bad { file: "rules/modifiers.toml".into(), message })?;
            }
        }
        let proportions = super::proportions::Proportions::shipped(params)
            .map_err(|message| RulesError::Bad { file: "rules/proportions.toml".into(), message })?;
        Ok(RuleBook {
            styles: by_name.into_values().collect(),
            modifiers: m.modifier,
            proportions,
            anchors: OnceLock::new(),
        })
    }

    /// The style the text selects: most phrase matches (not negated), ties by name; else the
    /// style a word of the text is nearest to (the semantic fallback); else `default`. Returns
    /// it with the evidence: the phrases that matched, quoted, or the word and its nearest
    /// phrase.
    pub fn choose(&self, text: &str) -> (&StyleFile, Vec<String>) {
        self.choose_in(&self.read(text))
    }

    /// Read a style text once: its words, which of them the phrases take, and the semantic
    /// fallback's hits among the rest. [`RuleBook::choose`], [`RuleBook::facade`],
    /// [`RuleBook::attributes`] and [`RuleBook::unmatched`] all start from it.
    pub fn read(&self, text: &str) -> Reading {
        let w = words(text);
        let taken = self.taken(&w);
        let nearest = self.nearest(&w, &taken);
        Reading { w, taken, nearest }
    }

    fn choose_in(&self, r: &Reading) -> (&StyleFile, Vec<String>) {
        let w = &r.w;
        if let Some((s, hits)) = self.choose_by_phrases(w) {
            return (s, hits.iter().map(|h| format!("\"{h}\"")).collect());
        }
        let by_meaning = r
            .nearest
            .iter()
            .filter(|n| !negated_at(w, n.start))
            .filter_map(|n| match n.target {
                Target::Style(i) => self.styles.get(i).map(|s| (s, n)),
                Target::Modifier(_) => None,
            })
            .max_by(|a, b| a.1.score.total_cmp(&b.1.score).then(b.1.start.cmp(&a.1.start)));
        if let Some((s, n)) = by_meaning {
            return (s, vec![n.evidence()]);
        }
        (self.styles.iter().find(|s| s.name == "default").unwrap_or(&self.styles[0]), vec![])
    }

    /// The style with the most phrase matches (see [`RuleBook::choose`]), with those phrases.
    fn choose_by_phrases(&self, w: &[String]) -> Option<(&StyleFile, Vec<String>)> {
        let mut best: Option<(&StyleFile, Vec<String>)> = None;
        for s in &self.styles {
            let hits: Vec<String> =
                s.phrases.iter().filter(|p| occurrences(w, p).iter().any(|(.., neg)| !neg)).cloned().collect();
            // More phrases win, a phrase that is also a part's modifier ("thatched", "flat roof")
            // or a kind of building ("church", "palace") counting only after the others ("a
            // victorian terrace with a thatched roof" is victorian, "a romanesque church"
            // romanesque); between as many, longer ones (more specific: "gothic revival" over
            // "gothic"); then the first in file order.
            let part = |p: &String| {
                BUILDING_TYPES.contains(&p.as_str()) || self.modifiers.iter().any(|m| m.phrases.contains(p))
            };
            let words = |h: &mut dyn Iterator<Item = &String>| h.map(|p| p.split_whitespace().count()).sum::<usize>();
            let score = |h: &[String]| {
                (
                    h.iter().filter(|p| !part(p)).count(),
                    words(&mut h.iter().filter(|p| !part(p))),
                    h.len(),
                    words(&mut h.iter()),
                )
            };
            if !hits.is_empty() && best.as_ref().is_none_or(|(_, b)| score(&hits) > score(b)) {
                best = Some((s, hits));
            }
        }
        best
    }

    /// The semantic fallback's modifier hits, with their modifiers.
    fn nearest_modifiers<'a>(&'a self, r: &'a Reading) -> impl Iterator<Item = (&'a Nearest, &'a Modifier)> {
        r.nearest.iter().filter_map(|n| match n.target {
            Target::Modifier(i) => self.modifiers.get(i).map(|m| (n, m)),
            Target::Style(_) => None,
        })
    }

    /// The proportions and counts of the text whose adjective no modifier phrase already holds
    /// ("tall windows" is a modifier's; "large arched windows" a proportion's).
    fn proportion_hits(&self, w: &[String]) -> Vec<super::proportions::Hit> {
        let spans: Vec<(usize, usize)> = self
            .modifiers
            .iter()
            .flat_map(|m| &m.phrases)
            .flat_map(|p| occurrences(w, p).into_iter().map(|(at, end, _)| (at, end)))
            .collect();
        // The adjective inside a modifier's phrase: that phrase says it ("tall windows"); a
        // modifier on the part alone ("columns") does not.
        self.proportions
            .hits(w)
            .into_iter()
            .filter(|h| spans.iter().all(|&(a, b)| !(a..b).contains(&h.start)))
            .collect()
    }

    /// Every modifier phrase in `w`: its start, whether it is negated, the modifier and the
    /// phrase quoted. A phrase inside a longer one that also matched and sets some of the same
    /// things is left out: "pointed arched windows" is the pointed modifier's, not also the
    /// arched one's "arched windows"; "many small windows" (a facade rhythm) still gets the small
    /// panes of "small windows".
    fn modifier_hits(&self, w: &[String]) -> Vec<(usize, bool, &Modifier, String)> {
        let mut hits: Vec<(usize, usize, bool, &Modifier, &str)> = Vec::new();
        for m in &self.modifiers {
            for p in &m.phrases {
                hits.extend(occurrences(w, p).into_iter().map(|(at, end, neg)| (at, end, neg, m, p.as_str())));
            }
        }
        // What each hit's modifier sets, once per hit.
        let sets: Vec<std::collections::BTreeSet<&str>> = hits
            .iter()
            .map(|h| {
                let facade = (h.3.facade != Rhythm::default()).then_some("facade");
                h.3.set.keys().chain(h.3.negated.keys()).map(String::as_str).chain(facade).collect()
            })
            .collect();
        let inside = |i: usize| {
            let x = &hits[i];
            hits.iter()
                .zip(&sets)
                .any(|(h, s)| h.0 <= x.0 && x.1 <= h.1 && h.1 - h.0 > x.1 - x.0 && !s.is_disjoint(&sets[i]))
        };
        (0..hits.len())
            .filter(|&i| !inside(i))
            .map(|i| {
                let (at, _, neg, m, p) = hits[i];
                (at, neg, m, format!("\"{p}\""))
            })
            .collect()
    }

    /// The words of the text that no style, modifier or colour phrase took (and that are not
    /// small words or the building's own name, such as "a", "with", "house"), in text order,
    /// each once: what the rules did not understand ("cosy").
    pub fn unmatched(&self, text: &str) -> Vec<String> {
        let Reading { w, taken: mut used, nearest } = self.read(text);
        for n in &nearest {
            used[n.start..n.end].iter_mut().for_each(|u| *u = true);
        }
        let mut out: Vec<String> = Vec::new();
        for (i, x) in w.iter().enumerate() {
            if !used[i] && !small_word(x) && !out.contains(x) {
                out.push(x.clone());
            }
        }
        out
    }

    /// Which words of `w` a style, modifier, colour or proportion phrase takes.
    fn taken(&self, w: &[String]) -> Vec<bool> {
        let mut used = vec![false; w.len()];
        let mut mark = |at: usize, len: usize| used[at..(at + len).min(w.len())].iter_mut().for_each(|u| *u = true);
        let phrases = self.styles.iter().flat_map(|s| &s.phrases).chain(self.modifiers.iter().flat_map(|m| &m.phrases));
        for p in phrases {
            for (at, end, _) in occurrences(w, p) {
                mark(at, end - at);
            }
        }
        for h in colour_phrases(w) {
            mark(h.start, h.end - h.start);
        }
        for h in self.proportions.hits(w) {
            mark(h.start, h.end - h.start);
        }
        used
    }

    /// The semantic fallback's hits: the words no phrase took (`used`), other than small words
    /// and the parts' own names ("walls"), nearest a style or modifier phrase (see
    /// [`super::semantic`]).
    fn nearest(&self, w: &[String], used: &[bool]) -> Vec<Nearest> {
        let lex = Lexicon::shipped();
        let candidate: Vec<bool> = (0..w.len())
            .map(|i| !used[i] && !small_word(&w[i]) && lex.part_at(w, i).is_none_or(|(_, n)| n != 1))
            .collect();
        if !candidate.contains(&true) {
            return vec![];
        }
        self.anchors
            .get_or_init(|| {
                let styles =
                    self.styles.iter().enumerate().flat_map(|(i, s)| {
                        std::iter::once(&s.name).chain(&s.phrases).map(move |p| (Target::Style(i), p))
                    });
                let modifiers = self
                    .modifiers
                    .iter()
                    .enumerate()
                    .flat_map(|(i, m)| m.phrases.iter().map(move |p| (Target::Modifier(i), p)));
                let mut seen = std::collections::BTreeSet::new();
                Anchors::new(
                    styles
                        .chain(modifiers)
                        .filter(|(t, p)| seen.insert((*t, p.to_lowercase())))
                        .map(|(t, p)| (t, p.to_lowercase(), words(p)))
                        .collect(),
                )
            })
            .hits(w, &candidate)
    }

    /// The facade rhythm the style text asks for: the chosen style's, under the phrases' (later
    /// phrases win; a negated phrase gives none), with the evidence for each.
    pub fn facade(&self, text: &str) -> (Rhythm, Vec<String>) {
        let reading = self.read(text);
        let (style, _) = self.choose_in(&reading);
        let mut r = style.facade;
        let mut evidence = Vec::new();
        if r != Rhythm::default() {
            evidence.push(format!("style '{}'", style.name));
        }
        let w = &reading.w;
        let mut applied: Vec<(usize, &Modifier, String)> = self
            .modifier_hits(w)
            .into_iter()
            .filter(|(_, neg, m, _)| !neg && m.facade != Rhythm::default())
            .map(|(at, _, m, phrase)| (at, m, phrase))
            .collect();
        applied.extend(
            self.nearest_modifiers(&reading)
                .filter(|(n, m)| m.facade != Rhythm::default() && !negated_at(w, n.start))
                .map(|(n, m)| (n.start, m, n.evidence())),
        );
        applied.sort_by_key(|(at, ..)| *at);
        for (_, m, phrase) in applied {
            r = r.over(m.facade);
            evidence.push(phrase);
        }
        // Proportions ("tall windows", "wide bays") scale the result; counts set the storeys.
        for h in self.proportion_hits(w) {
            match h.ask {
                Ask::Scale { rule } => {
                    let f = self.proportions.proportions[rule].facade;
                    if f != Default::default() {
                        r = r.scaled(f);
                        evidence.push(format!("\"{}\"", h.phrase));
                    }
                }
                Ask::Count { count, value } if self.proportions.counts[count].target == CountTarget::Storeys => {
                    r.storeys = Some(value.clamped(1, 60) as u32);
                    evidence.push(format!("\"{}\"", h.phrase));
                }
                Ask::Count { .. } => {}
            }
        }
        (r, evidence)
    }

    /// θ_r of every role with parameters, from the style text.
    pub fn attributes(&self, text: &str, params: &ParamTable) -> BTreeMap<String, RoleAttributes> {
        let reading = self.read(text);
        let (style, hits) = self.choose_in(&reading);
        let mut out = BTreeMap::new();
        for role in params.roles.keys() {
            let sr = style.roles.get(role).cloned().unwrap_or_default();
            let mut theta = params.defaults(role);
            for (k, v) in &sr.params {
                if let Some(pv) = toml_to_value(v).and_then(|v| params.get(role, k).and_then(|p| p.check(&v).ok())) {
                    theta.insert(k.clone(), pv);
                }
            }
            let mut evidence: Vec<String> = hits.iter().map(|h| format!("style '{}' from {h}", style.name)).collect();
            let mut style_colours = std::collections::BTreeSet::new();
            for (key, c) in &style.colours {
                let (r, param) = colour_param(key);
                if r != role {
                    continue;
                }
                if let Some(v) = params.get(r, param).and_then(|p| p.check(&crate::params::Value::Str(c.clone())).ok())
                {
                    theta.insert(param.to_string(), v);
                    style_colours.insert(param.to_string());
                    evidence.push(format!("{r}.{param} from style '{}'", style.name));
                }
            }
            out.insert(
                role.clone(),
                RoleAttributes {
                    role: role.clone(),
                    style: style.name.clone(),
                    semantic_attributes: SemanticAttributes {
                        family: sr.family.clone(),
                        materials: sr.materials.clone(),
                        style_tags: sr.style_tags.clone(),
                    },
                    procedural_params_theta_r: theta,
                    active: sr.active.unwrap_or(true),
                    evidence,
                    style_colours,
                },
            );
        }
        let before: BTreeMap<String, BTreeMap<String, ParamValue>> =
            out.iter().map(|(r, a)| (r.clone(), a.procedural_params_theta_r.clone())).collect();
        // Modifiers, in the order their phrases appear in the text (later wins).
        let w = &reading.w;
        let mut applied = self.modifier_hits(w);
        applied
            .extend(self.nearest_modifiers(&reading).map(|(n, m)| (n.start, negated_at(w, n.start), m, n.evidence())));
        applied.sort_by_key(|(at, ..)| *at);
        for (_, neg, m, phrase) in applied {
            let set = if neg { &m.negated } else { &m.set };
            for (k, v) in set {
                let Some((role, param)) = k.split_once('.') else { continue };
                let Some(ra) = out.get_mut(role) else { continue };
                if param == "active" {
                    if let toml::Value::Boolean(b) = v {
                        ra.active = *b;
                    }
                } else if let Some(pv) =
                    toml_to_value(v).and_then(|v| params.get(role, param).and_then(|p| p.check(&v).ok()))
                {
                    ra.procedural_params_theta_r.insert(param.to_string(), pv);
                }
                let verb = if neg { "negated " } else { "" };
                ra.evidence.push(format!("{k} from {verb}{phrase}"));
            }
        }
        for (role, ra) in out.iter_mut() {
            ra.materials_follow(&before[role], params);
        }
        // Proportions scale the values so far ("deep reveals"); counts set list entries ("two
        // mullions"); both within the parameter's range.
        for h in self.proportion_hits(w) {
            let sets: Vec<(String, Change)> = match &h.ask {
                Ask::Scale { rule } => self.proportions.proportions[*rule]
                    .scale
                    .iter()
                    .map(|(k, f)| (k.clone(), Change::Times(*f)))
                    .collect(),
                Ask::Count { count, value } => match &self.proportions.counts[*count].target {
                    CountTarget::ListEntry { role, param, index } => {
                        vec![(format!("{role}.{param}"), Change::Entry(*index, *value))]
                    }
                    CountTarget::Int { role, param } => vec![(format!("{role}.{param}"), Change::Set(*value))],
                    CountTarget::Storeys => vec![],
                },
            };
            for (k, change) in sets {
                let Some((role, param)) = k.split_once('.') else { continue };
                let (Some(ra), Some(p)) = (out.get_mut(role), params.get(role, param)) else { continue };
                let theta = &mut ra.procedural_params_theta_r;
                let new = match (change, &p.kind, theta.get(param)) {
                    (Change::Times(f), crate::params::ParamKind::Number { min, max }, Some(v)) => {
                        // Growing nothing ("wide eaves" on a style without eaves) starts from a
                        // tenth of the range.
                        let x = crate::params::num(Some(v))
                            .map(|x| if x <= *min && f > 1.0 { min + (max - min) / 10.0 } else { x });
                        x.map(|x| ParamValue::Number(crate::geom::round6((x * f).clamped(*min, *max))))
                    }
                    (
                        Change::Entry(i, n),
                        crate::params::ParamKind::IntList { min, max, .. },
                        Some(ParamValue::IntList(xs)),
                    ) => {
                        let mut xs = xs.clone();
                        if let Some(x) = xs.get_mut(i) {
                            *x = n.clamped(*min, *max);
                        }
                        Some(ParamValue::IntList(xs))
                    }
                    (Change::Set(n), crate::params::ParamKind::Int { min, max }, _) => {
                        Some(ParamValue::Int(n.clamped(*min, *max)))
                    }
                    _ => None,
                };
                if let Some(v) = new {
                    theta.insert(param.to_string(), v);
                    let how = match change {
                        Change::Times(f) => format!("×{f}"),
                        Change::Entry(i, n) => format!("[{i}] = {n}"),
                        Change::Set(n) => format!("= {n}"),
                    };
                    ra.evidence.push(format!("{k} {how} from \"{}\"", h.phrase));
                }
            }
        }
        // Colours the text gives parts ("blue shutters", "walls painted white"), over the style's.
        for hit in colour_phrases(w) {
            if hit.negated {
                continue;
            }
            for k in &hit.params {
                let Some((role, param)) = k.split_once('.') else { continue };
                let (Some(ra), Some(_)) = (out.get_mut(role), params.get(role, param)) else { continue };
                ra.procedural_params_theta_r.insert(param.to_string(), ParamValue::Text(hit.hex.clone()));
                ra.style_colours.remove(param);
                ra.evidence.push(format!("{k} = {} from \"{}\"", hit.hex, hit.phrase));
            }
        }
        out
    }
}

/// How a proportion or count changes a parameter.
#[derive(Debug, Clone, Copy)]
enum Change {
    Times(f64),
    Entry(usize, i64),
    Set(i64),
}

/// A colour the text gives a part: where it is (word positions `start..end`, colour and part),
/// the parameters it sets, the colour and the words.
#[derive(Debug, Clone, PartialEq)]
pub struct ColourHit {
    pub start: usize,
    pub end: usize,
    pub params: Vec<String>,
    pub hex: String,
    pub phrase: String,
    pub negated: bool,
}

/// Words that may stand between a part and its colour after it ("walls painted white").
const COLOUR_LINKS: &[&str] = &["in", "painted", "are", "is", "of", "coloured", "colored", "were", "a", "an", "all"];

/// Whether a phrase starting at word `i` is negated (a negation within three words before it,
/// with no break between).
pub(super) fn negated_at(w: &[String], i: usize) -> bool {
    let before = &w[i.saturating_sub(3)..i];
    let reach = before.iter().rposition(|x| BREAKS.contains(&x.as_str())).map_or(before, |k| &before[k + 1..]);
    reach.iter().any(|x| NEGATIONS.contains(&x.as_str()))
}

/// Every colour in `w` with the part it is for: the part after it (up to two words between,
/// "red painted door", "red brick walls"), else the part before it joined by linking words
/// ("shutters painted in blue"); "blue and white shutters" gives both colours to the shutters.
/// A colour with no part is left out (and reported as unmatched).
pub fn colour_phrases(w: &[String]) -> Vec<ColourHit> {
    let lex = Lexicon::shipped();
    let mut out: Vec<ColourHit> = Vec::new();
    // Colours waiting for the part of a later colour they are joined to by "and"/"or".
    let mut pending: Vec<(usize, usize, [u8; 3])> = Vec::new();
    let mut i = 0;
    while i < w.len() {
        let Some((c, n)) = lex.colour_at(w, i) else {
            i += 1;
            continue;
        };
        let after = i + n;
        let forward = (0..=2).find_map(|gap| {
            let k = after + gap;
            let skipped = &w[after..k.min(w.len())];
            if skipped.iter().any(|x| BREAKS.contains(&x.as_str()) || x == "or") {
                return None;
            }
            lex.part_at(w, k).map(|(p, m)| (p.to_vec(), k + m, lex.infill.get(&w[k..k + m].join(" "))))
        });
        let backward = || {
            (i.saturating_sub(5)..i).rev().find_map(|p| {
                let (parts, m) = lex.part_at(w, p)?;
                let links = &w[(p + m).min(i)..i];
                (p + m <= i && links.iter().all(|x| COLOUR_LINKS.contains(&x.as_str()))).then(|| (parts.to_vec(), p))
            })
        };
        let hit = |start: usize, end: usize, params: Vec<String>, c: [u8; 3]| ColourHit {
            start,
            end,
            params,
            hex: to_hex(c),
            phrase: w[start..end].join(" "),
            negated: negated_at(w, start),
        };
        if let Some((params, end, infill)) = forward {
            // The last of joined colours goes to the part's infill where it has one.
            let last = match infill.filter(|_| !pending.is_empty()) {
                Some(inf) => inf.clone(),
                None => params.clone(),
            };
            for (s, e, pc) in pending.drain(..) {
                out.push(ColourHit {
                    phrase: format!("{} {}", w[s..e].join(" "), w[after..end].join(" ")),
                    ..hit(s, end, params.clone(), pc)
                });
            }
            out.push(hit(i, end, last, c));
            i = end;
            continue;
        }
        if matches!(w.get(after).map(String::as_str), Some("and" | "or")) && lex.colour_at(w, after + 1).is_some() {
            pending.push((i, after, c));
        } else if let Some((params, start)) = backward() {
            pending.clear();
            out.push(hit(start, after, params, c));
        } else {
            pending.clear();
        }
        i = after;
    }
    out
}

fn check_key(params: &ParamTable, role: &str, param: &str, v: &toml::Value) -> Result<(), String> {
    if param == "active" {
        return if matches!(v, toml::Value::Boolean(_)) {
            Ok(())
        } else {
            Err(format!("{role}.active must be true or false"))
        };
    }
    let p = params.get(role, param).ok_or_else(|| format!("{role}.{param} is not a parameter (rules/params.toml)"))?;
    let val = toml_to_value(v).ok_or_else(|| format!("{role}.{param}: not a plain value"))?;
    p.check(&val).map(|_| ()).map_err(|e| match e {
        crate::params::ValueError::Bad(m) | crate::params::ValueError::OutOfRange(m) => format!("{role}.{param}: {m}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Materials said the way people say them: "a wooden house", "clad in corrugated metal"; a
    /// word of how a material is put on ("clad") says nothing by itself.
    #[test]
    fn wall_materials_in_plain_words() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        let finish = |text: &str| {
            let a = book.attributes(text, &params);
            (
                a["empty_wall"].procedural_params_theta_r["finish"].clone(),
                a["empty_wall"].semantic_attributes.materials.clone(),
            )
        };
        assert_eq!(finish("a wooden house").0, ParamValue::Text("timber".into()));
        assert_eq!(finish("a garage of precast concrete").0, ParamValue::Text("concrete".into()));
        let (f, m) = finish("a shed clad in corrugated metal");
        assert_eq!(f, ParamValue::Text("metal".into()));
        assert_eq!(m, ["metal cladding"]);
        assert_eq!(book.unmatched("a shed clad in corrugated metal"), ["shed"]);
        assert_ne!(finish("a house clad in slate").0, ParamValue::Text("metal".into()));
        // A material said of the windows or doors is theirs, not the walls'.
        for text in ["a brick house with steel windows", "an industrial warehouse in brick with steel doors"] {
            assert_eq!(finish(text).0, ParamValue::Text("brick".into()), "{text}");
        }
        let a = book.attributes("a brick house with steel windows", &params);
        assert_eq!(a["window"].procedural_params_theta_r["colour"], ParamValue::Text("#2e2e2e".into()));
        assert_eq!(a["window"].procedural_params_theta_r["frame_thickness_m"], ParamValue::Number(0.04));
    }

    /// 107 words no rule holds, with what would be right for each ("" = nothing: the fallback must
    /// stay silent), nearest a style or modifier by the semantic table.
    #[test]
    fn the_semantic_fallback_is_right_where_it_answers() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        let cases = [
            ("skyscraper", "high|modern|glass"),
            ("mosque", "moorish"),
            ("minaret", "moorish"),
            ("pagodas", "chinese|japanese"),
            ("hacienda", "adobe|colonial|mediterranean"),
            ("villa", "mediterranean"),
            ("shrine", "japanese"),
            ("manor", "tudor|georgian"),
            ("brownstone", "victorian"),
            ("chateau", "renaissance|baroque"),
            ("fortress", "medieval|baronial"),
            ("turret", "baronial"),
            ("turrets", "baronial"),
            ("spires", "gothic"),
            ("spire", "gothic"),
            ("dome", "byzantine|moorish"),
            ("domes", "byzantine|moorish"),
            ("timberframe", "beam|timber"),
            ("halftimbered", "medieval|tudor"),
            ("ornate", "baroque|ornate"),
            ("opulent", "baroque"),
            ("futurist", "deconstructivist|high"),
            ("minimalistic", "minimalist"),
            ("glasshouse", "glass"),
            ("stonework", "stone"),
            ("masonry", "stone|brick"),
            ("plastered", "plaster"),
            ("whitewash", "plaster"),
            ("terracota", "tile|terracotta"),
            ("thatching", "thatch"),
            ("colonnaded", "pillar"),
            ("porticoed", "pillar"),
            ("verandah", "tropical|railing|pillar"),
            ("ironwork", "railing"),
            ("gables", "gable|dutch"),
            ("artdeco", "art deco"),
            ("nouveau", "art nouveau"),
            ("chalets", "chalet"),
            ("igloo", ""),
            ("bank", ""),
            ("library", ""),
            ("cinema", ""),
            ("office", ""),
            ("shop", ""),
            ("inn", ""),
            ("tea", ""),
            ("cedar", "timber"),
            ("carved", ""),
            ("front", ""),
            ("dark", ""),
            ("lovely", ""),
            ("little", ""),
            ("grandmother", ""),
            ("cosy", "cottage"),
            ("quaint", ""),
            ("grand", ""),
            ("modest", ""),
            ("tiny", ""),
            ("huge", ""),
            ("beautiful", ""),
            ("nice", ""),
            ("old", ""),
            ("new", ""),
            ("city", ""),
            ("street", ""),
            ("corner", ""),
            ("sunny", ""),
            ("expensive", ""),
            ("cheap", ""),
            ("family", ""),
            ("school", ""),
            ("hospital", ""),
            ("hotel", ""),
            ("museum", ""),
            ("station", ""),
            ("garage", ""),
            ("kitchen", ""),
            ("garden", ""),
            ("river", ""),
            ("hill", ""),
            ("seaside", "mediterranean|coastal|cape"),
            ("beach", "tropical|cape|mediterranean"),
            ("mountain", "chalet|alpine"),
            ("forest", "log|chalet"),
            ("desert", "adobe"),
            ("tropics", "tropical"),
            ("countryside", "farmhouse|cottage"),
            ("paris", "haussmann"),
            ("tokyo", "japanese"),
            ("beijing", "chinese"),
            ("seoul", "hanok"),
            ("marrakech", "moorish"),
            ("istanbul", "byzantine|moorish"),
            ("venice", "gothic|renaissance"),
            ("florence", "renaissance"),
            ("london", "georgian|victorian"),
            ("edinburgh", "baronial|georgian"),
            ("kyoto", "japanese"),
            ("santorini", "mediterranean"),
            ("bavaria", "chalet"),
            ("norway", "scandinavian"),
            ("sweden", "scandinavian"),
            ("mexico", "adobe|colonial"),
            ("apartment", ""),
            ("terrace", "victorian|georgian"),
            ("siding", "timber"),
            ("palazzo", "renaissance"),
        ];
        let (mut fired, mut wrong, mut held) = (0, Vec::new(), Vec::new());
        for (word, want) in cases {
            let nearest = book.read(word).nearest;
            if book.unmatched(word).len() + nearest.len() != 1 {
                held.push(word);
                continue;
            }
            for n in nearest {
                let label = match n.target {
                    Target::Style(i) => format!("style:{} {}", book.styles[i].name, n.phrase),
                    Target::Modifier(i) => {
                        let keys: Vec<&String> = book.modifiers[i].set.keys().collect();
                        format!("modifier:{keys:?} {}", n.phrase)
                    }
                }
                .to_lowercase();
                fired += 1;
                eprintln!("{word} -> {label} ({:.2})", n.score);
                if want.is_empty() || !want.split('|').any(|t| label.contains(t)) {
                    wrong.push(format!("{word} -> {label} ({:.2})", n.score));
                }
            }
        }
        eprintln!("{fired} of {} words answered, wrong: {wrong:?}", cases.len());
        assert!(held.is_empty(), "held by a rule, not a test of the fallback: {held:?}");
        assert!(fired >= 10, "only {fired} answered");
        assert!(wrong.len() * 10 <= fired, "{wrong:?}");
        // What the fallback says, and that it keeps what the text negates.
        let (s, ev) = book.choose("a minimalistic house");
        assert_eq!(s.name, "modern minimalist");
        assert_eq!(ev, ["\"minimalistic\" (nearest: \"minimalist\", 0.79)"]);
        assert_eq!(book.choose("not minimalistic").0.name, "default");
        assert!(book.unmatched("a minimalistic house").is_empty());
        let a = book.attributes("an inn with timberframe walls", &params);
        assert!(a["beam"].active, "timberframe turns the beams on");
        assert!(
            a["beam"].evidence.iter().any(|e| e.starts_with("beam.active from \"timberframe\" (nearest")),
            "{:?}",
            a["beam"].evidence
        );
        let b = book.attributes("an inn without timberframe", &params);
        assert!(b["beam"].evidence.iter().any(|e| e.contains("negated \"timberframe\"")), "{:?}", b["beam"].evidence);
    }

    #[test]
    fn descriptions_people_write_pick_their_style() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        assert!(book.styles.len() >= 40, "{} styles", book.styles.len());
        for (text, want) in [
            ("an art deco cinema with a stepped facade", "art deco"),
            ("a victorian townhouse with bay windows", "victorian"),
            ("a cosy english cottage", "thatched cottage"),
            ("a victorian gothic revival church", "gothic revival"),
            ("a gothic cathedral", "gothic"),
            ("a tudor inn", "tudor"),
            ("a bauhaus school in white render", "bauhaus"),
            ("a georgian terrace with a fanlight", "georgian"),
            ("a neoclassical bank with a portico", "neoclassical"),
            ("a swiss chalet", "alpine chalet"),
            ("a haussmann apartment block in paris", "haussmann"),
            ("an adobe pueblo house", "adobe pueblo"),
            ("a dutch canal house", "dutch gabled canal house"),
            ("a moorish riad", "moorish"),
            ("a korean hanok", "hanok"),
            ("a plain shed", "default"),
        ] {
            assert_eq!(book.choose(text).0.name, want, "{text}");
        }
    }

    fn colour_of(a: &BTreeMap<String, RoleAttributes>, role: &str, param: &str) -> String {
        match &a[role].procedural_params_theta_r[param] {
            ParamValue::Text(t) => t.clone(),
            other => panic!("{role}.{param} is {other:?}"),
        }
    }

    #[test]
    fn colours_go_to_the_parts_they_name() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        let a = book.attributes("a house with blue shutters, a red door and dark grey window frames", &params);
        assert_eq!(colour_of(&a, "window", "shutter_colour"), "#2f5d8a");
        assert_eq!(colour_of(&a, "opening", "colour"), "#a8322c");
        assert_eq!(colour_of(&a, "window", "colour"), "#4a4d50");
        assert_eq!(colour_of(&a, "empty_wall", "colour"), "none", "no colour was asked of the walls");
        assert!(a["window"].evidence.iter().any(|e| e.contains("\"blue shutters\"")), "{:?}", a["window"].evidence);
        // After the part, joined by linking words; hex; roofs take both roof roles.
        let b = book.attributes("walls painted in #2A4B8D, shutters in sage green, a black roof", &params);
        assert_eq!(colour_of(&b, "empty_wall", "colour"), "#2a4b8d");
        assert_eq!(colour_of(&b, "sloped_roof", "colour"), "#1c1c1c");
        assert_eq!(colour_of(&b, "flat_roof", "colour"), "#1c1c1c");
        assert_eq!(colour_of(&b, "window", "shutter_colour"), "#9aa88a", "sage green");
        // Negated colours are not applied; a colour naming no part sets nothing.
        let c = book.attributes("no red door, a teal mood", &params);
        assert_eq!(colour_of(&c, "opening", "colour"), "none");
        assert!(params.roles.keys().all(|r| colour_of(&c, r, "colour") == "none"));
        // A shade makes its own colour; the later phrase for a part wins.
        let d = book.attributes("pale blue shutters", &params);
        let pale = crate::colour::parse_hex(&colour_of(&d, "window", "shutter_colour")).unwrap();
        assert!(pale.iter().zip([0x2f, 0x5d, 0x8a]).all(|(p, b)| *p > b), "{pale:?} is lighter than blue");
    }

    #[test]
    fn a_two_coloured_frame_has_its_timbers_in_the_first_colour_and_its_infill_in_the_last() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        let a = book.attributes("a house with black and white timber framing", &params);
        assert_eq!(a["beam"].style, "medieval half-timbered", "timber framing is half-timbering");
        assert_eq!(colour_of(&a, "beam", "colour"), "#1c1c1c");
        assert_eq!(colour_of(&a, "diagonal_brace", "colour"), "#1c1c1c");
        assert_eq!(colour_of(&a, "empty_wall", "colour"), "#f4f3ee", "the infill is white");
        // One colour is the frame's; joined colours before a part without an infill all go to it.
        let b = book.attributes("dark oak timber framing", &params);
        assert_ne!(colour_of(&b, "beam", "colour"), "none");
        assert_eq!(colour_of(&b, "empty_wall", "colour"), "none");
        let c = book.attributes("blue and white shutters", &params);
        assert_eq!(colour_of(&c, "window", "shutter_colour"), "#f4f3ee");
        assert_eq!(colour_of(&c, "empty_wall", "colour"), "none");
        // The lexicon refuses an infill for a phrase that is not a part.
        let bad = "[names]\nred = \"#ff0000\"\n[shades]\n[parts]\nwall = [\"empty_wall.colour\"]\n[infill]\nframe = [\"empty_wall.colour\"]\n";
        assert!(crate::colour::Lexicon::from_toml(bad).is_err());
    }

    #[test]
    fn style_colours_hold_until_the_material_changes() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        // Victorian red brick has its brick colour; asked for plaster, the walls lose it.
        let a = book.attributes("a victorian terrace", &params);
        assert_eq!(colour_of(&a, "empty_wall", "colour"), "#8b3a2e");
        assert_eq!(colour_of(&a, "sloped_roof", "colour"), "#3e4550");
        let b = book.attributes("a victorian terrace with a thatched roof", &params);
        assert_eq!(b["sloped_roof"].procedural_params_theta_r["covering"], ParamValue::Text("thatch".into()));
        assert_eq!(b["sloped_roof"].semantic_attributes.materials, vec!["reed thatch".to_string()]);
        assert_eq!(colour_of(&b, "sloped_roof", "colour"), "none", "slate grey is not a thatch colour");
        // A colour the text asks for stays, whatever the material.
        let c = book.attributes("a victorian terrace with a thatched roof, a brown roof", &params);
        assert_eq!(colour_of(&c, "sloped_roof", "colour"), "#6b4a32");
        // Every shipped style's colours are valid colours of real roles (checked when read).
        assert!(book.styles.iter().filter(|s| !s.colours.is_empty()).count() >= 30);
        let bad = vec![("x.toml".to_string(), "name = \"x\"\n[colours]\nwindow = \"blurple\"\n".to_string())];
        let e = RuleBook::from_texts(bad, "", &params).unwrap_err().to_string();
        assert!(e.contains("x.toml") && e.contains("blurple"), "{e}");
    }

    #[test]
    fn proportions_scale_the_styles_values_within_their_ranges() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        let num = |a: &BTreeMap<String, RoleAttributes>, r: &str, p: &str| {
            crate::params::num(a[r].procedural_params_theta_r.get(p)).unwrap()
        };
        let plain = book.attributes("a victorian townhouse", &params);
        let a = book.attributes("a victorian townhouse with slender columns, thick walls and heavy beams", &params);
        let (slim, was) = (num(&a, "pillar", "radius_or_width_m"), num(&plain, "pillar", "radius_or_width_m"));
        assert!((slim - was * 0.7).abs() < 1e-6, "{slim} against {was}: {:?}", a["pillar"].evidence);
        assert!(num(&a, "empty_wall", "thickness_m") > num(&plain, "empty_wall", "thickness_m"));
        assert!(num(&a, "beam", "depth_m") > num(&plain, "beam", "depth_m"));
        // Kept inside the range: 0.35 m walls × 1.6 × 1.6 stop at the 0.8 m maximum.
        let b = book.attributes("thick walls, massive walls", &params);
        assert!(num(&b, "empty_wall", "thickness_m") <= 0.8);
        // Counts set list entries; a negated proportion does nothing.
        let c = book.attributes("a house with two mullions and one transom", &params);
        assert_eq!(c["window"].procedural_params_theta_r["mullion_grid"], ParamValue::IntList(vec![3, 2]));
        let d = book.attributes("a victorian townhouse without slender columns", &params);
        assert_eq!(num(&d, "pillar", "radius_or_width_m"), num(&plain, "pillar", "radius_or_width_m"));
        // The facade: a storey count, and window sizes scaled from the style's.
        let (r, ev) = book.facade("a three-storey victorian townhouse with large arched windows");
        let (v, _) = book.facade("a victorian townhouse");
        assert_eq!(r.storeys, Some(3));
        assert!(r.window_share.unwrap() > v.window_share.unwrap(), "{r:?} {v:?}");
        assert!(ev.iter().any(|e| e.contains("large arched windows")), "{ev:?}");
        // A phrase a modifier already says is the modifier's alone (not scaled again).
        let (t, _) = book.facade("a house with tall windows");
        assert_eq!(t.window_height_m, Some(2.2));
    }

    /// A phrase inside a longer phrase of another modifier is the longer one's: "pointed arched
    /// windows" are pointed (the arched modifier's "arched windows" sits inside it), while
    /// "arched windows" alone stay arched.
    #[test]
    fn a_longer_phrase_wins_over_the_phrase_inside_it() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        let head =
            |text: &str| book.attributes(text, &params)["window"].procedural_params_theta_r["head_profile"].clone();
        assert_eq!(head("a gothic hall in limestone with pointed arched windows"), ParamValue::Text("pointed".into()));
        assert_eq!(head("a victorian house with pointed arched windows"), ParamValue::Text("pointed".into()));
        assert_eq!(head("a victorian house with arched windows"), ParamValue::Text("arched".into()));
        // Two phrases side by side both apply, the later winning.
        assert_eq!(head("lancet windows, then arched windows"), ParamValue::Text("arched".into()));
        // A longer phrase that sets other things leaves the inner one be: "many small windows"
        // (a facade rhythm) has the small panes of "small windows".
        let a = book.attributes("a modern block with many small windows", &params);
        assert_eq!(a["window"].procedural_params_theta_r["mullion_grid"], ParamValue::IntList(vec![3, 3]));
    }

    #[test]
    fn words_that_matched_nothing_are_reported() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        assert_eq!(book.unmatched("a cosy english cottage"), vec!["cosy".to_string()]);
        assert_eq!(book.unmatched("a victorian house with blue shutters and no balconies"), Vec::<String>::new());
        assert_eq!(book.unmatched("a wibbly house, teal, wibbly"), vec!["wibbly".to_string(), "teal".to_string()]);
        // A colour inside a phrase leaves the phrase whole.
        assert!(book.unmatched("a modern house with white rendered walls and a flat green roof").is_empty());
    }

    #[test]
    fn a_colour_between_a_phrases_words_leaves_the_phrase_whole() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        let head = |t: &str| match &book.attributes(t, &params)["window"].procedural_params_theta_r["head_profile"] {
            ParamValue::Text(s) => s.clone(),
            v => panic!("{v:?}"),
        };
        assert_eq!(head("a baroque house"), "arched");
        assert_eq!(head("a baroque house with square windows"), "flat");
        assert_eq!(head("a baroque house with square white windows"), "flat");
        assert_eq!(head("a baroque house with square dark green windows"), "flat");
        // The colour is still the windows'; other words still break the phrase.
        let a = book.attributes("a baroque house with square white windows", &params);
        assert_eq!(colour_of(&a, "window", "colour"), "#f4f3ee");
        assert_eq!(head("a baroque house with square and tall windows"), "arched");
    }

    #[test]
    fn a_folder_style_with_a_shipped_name_replaces_the_shipped_one() {
        let params = ParamTable::shipped();
        let dir = tempfile::tempdir().unwrap();
        // The shipped "medieval half-timbered" answers to "fachwerk"; this one only to "wattle".
        std::fs::write(dir.path().join("medieval.toml"), "name = \"medieval half-timbered\"\nphrases = [\"wattle\"]\n")
            .unwrap();
        std::fs::write(dir.path().join("zz.toml"), "name = \"zz\"\nphrases = [\"fachwerk\"]\n").unwrap();
        let book = RuleBook::with_dir(dir.path(), &params).unwrap();
        assert_eq!(book.choose("a fachwerk inn").0.name, "zz", "the shipped 'fachwerk' phrase is gone");
        assert_eq!(book.choose("wattle and daub").0.name, "medieval half-timbered");
        let shipped = RuleBook::shipped(&params).unwrap();
        assert_eq!(shipped.choose("a fachwerk inn").0.name, "medieval half-timbered");
    }
}
