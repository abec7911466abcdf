//! Colours: the names, shades and part words of `rules/colours.toml` (compiled in), the sRGB hex
//! a colour parameter holds, and the tint a material takes from it. Pure.
//!
//! A colour parameter (`window.shutter_colour`, `empty_wall.colour`, …) holds `"#rrggbb"` or
//! `none` (the material keeps its own colour). The style text sets them ("blue shutters"), a
//! style file's `[colours]` table gives its defaults, a recipe pins them by name or hex.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use crate::num::Clamp;
use serde::Deserialize;

/// The value of a colour parameter that leaves the material's own colour.
pub const NONE: &str = "none";

/// What separates a material's name from the tint it carries in a mesh (`brick_red~8b3a2e`).
pub const TINT_MARK: char = '~';

#[derive(Debug, Clone, Deserialize)]
struct Shade {
    towards: String,
    amount: f64,
}

#[derive(Debug, Deserialize)]
struct RawLexicon {
    names: BTreeMap<String, String>,
    shades: BTreeMap<String, Shade>,
    parts: BTreeMap<String, Vec<String>>,
    #[serde(default)]
    infill: BTreeMap<String, Vec<String>>,
}

/// A phrase as the lexicon keys it: its words joined by single spaces.
fn phrase_key(k: &str) -> String {
    k.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The colour words of the style text.
#[derive(Debug, Clone)]
pub struct Lexicon {
    /// Colour name (its words joined by one space) → sRGB.
    pub names: BTreeMap<String, [u8; 3]>,
    /// Shade word → (the colour it moves towards, how far).
    pub shades: BTreeMap<String, ([u8; 3], f64)>,
    /// Part phrase → the `ROLE.PARAM` colour parameters it names.
    pub parts: BTreeMap<String, Vec<String>>,
    /// Part phrase (a frame with an infill) → the parameters the last of two or more colours
    /// joined by "and" gives: "black and white timber framing" is black timbers, white infill.
    pub infill: BTreeMap<String, Vec<String>>,
    /// The most words in a name or part phrase.
    longest: usize,
}

#[derive(Debug, thiserror::Error)]
#[error("rules/colours.toml: {0}")]
pub struct LexiconError(String);

impl Lexicon {
    pub fn from_toml(text: &str) -> Result<Lexicon, LexiconError> {
        let raw: RawLexicon = toml::from_str(text).map_err(|e| LexiconError(e.to_string()))?;
        let mut names = BTreeMap::new();
        for (k, v) in raw.names {
            let rgb = parse_hex(&v).ok_or_else(|| LexiconError(format!("{k}: '{v}' is not #rrggbb")))?;
            names.insert(phrase_key(&k), rgb);
        }
        let mut shades = BTreeMap::new();
        for (k, s) in raw.shades {
            let rgb = parse_hex(&s.towards).ok_or_else(|| LexiconError(format!("shade {k}: bad 'towards'")))?;
            if !(0.0..=1.0).contains(&s.amount) {
                return Err(LexiconError(format!("shade {k}: amount {} is outside 0..1", s.amount)));
            }
            shades.insert(k, (rgb, s.amount));
        }
        let params_ok = |v: &[String]| !v.is_empty() && v.iter().all(|p| p.contains('.'));
        let mut parts = BTreeMap::new();
        for (k, v) in raw.parts {
            if !params_ok(&v) {
                return Err(LexiconError(format!("part '{k}': every entry is ROLE.PARAM")));
            }
            parts.insert(phrase_key(&k), v);
        }
        let mut infill = BTreeMap::new();
        for (k, v) in raw.infill {
            let k = phrase_key(&k);
            if !parts.contains_key(&k) || !params_ok(&v) {
                return Err(LexiconError(format!("infill '{k}': a part phrase, and every entry is ROLE.PARAM")));
            }
            infill.insert(k, v);
        }
        let longest = names.keys().chain(parts.keys()).map(|k| k.split(' ').count()).max().unwrap_or(1);
        Ok(Lexicon { names, shades, parts, infill, longest })
    }

    /// The compiled-in lexicon (tested to parse; an error here is a build defect).
    pub fn shipped() -> &'static Lexicon {
        static L: OnceLock<Lexicon> = OnceLock::new();
        L.get_or_init(|| {
            Lexicon::from_toml(include_str!("../rules/colours.toml")).unwrap_or(Lexicon {
                names: BTreeMap::new(),
                shades: BTreeMap::new(),
                parts: BTreeMap::new(),
                infill: BTreeMap::new(),
                longest: 1,
            })
        })
    }

    /// The colour spelled by `words[i..]`: a hex token, or an optional shade and the longest
    /// name. Returns the colour and how many words it took.
    pub fn colour_at(&self, words: &[String], i: usize) -> Option<([u8; 3], usize)> {
        let first = words.get(i)?;
        if first.starts_with('#') {
            return parse_hex(first).map(|c| (c, 1));
        }
        if let Some(hit) = self.name_at(words, i) {
            return Some(hit);
        }
        let (towards, amount) = *self.shades.get(first.as_str())?;
        let (c, n) = self.name_at(words, i + 1)?;
        Some((mix(c, towards, amount), n + 1))
    }

    fn name_at(&self, words: &[String], i: usize) -> Option<([u8; 3], usize)> {
        (1..=self.longest.min(words.len().saturating_sub(i)))
            .rev()
            .find_map(|n| self.names.get(&words[i..i + n].join(" ")).map(|c| (*c, n)))
    }

    /// The longest part phrase at `words[i..]`, with its parameters and length.
    pub fn part_at(&self, words: &[String], i: usize) -> Option<(&[String], usize)> {
        (1..=self.longest.min(words.len().saturating_sub(i)))
            .rev()
            .find_map(|n| self.parts.get(&words[i..i + n].join(" ")).map(|p| (p.as_slice(), n)))
    }

    /// A recipe's or style file's colour value: a name (words separated by spaces or `_`, e.g.
    /// `navy_blue`), `#rgb`/`#rrggbb`, or `none`. Returns the value as stored (`#rrggbb` or
    /// `none`).
    pub fn value(&self, text: &str) -> Option<String> {
        let t = text.trim().to_lowercase();
        if t == NONE {
            return Some(NONE.into());
        }
        if t.starts_with('#') {
            return parse_hex(&t).map(to_hex);
        }
        let w: Vec<String> = t.split([' ', '_', '-']).filter(|x| !x.is_empty()).map(str::to_string).collect();
        match self.colour_at(&w, 0) {
            Some((c, n)) if n == w.len() => Some(to_hex(c)),
            _ => None,
        }
    }
}

/// `#rgb` or `#rrggbb` (any case) as sRGB.
pub fn parse_hex(s: &str) -> Option<[u8; 3]> {
    let h = s.strip_prefix('#')?;
    if !h.bytes().all(|b| b.is_ascii_hexdigit()) {
        return None;
    }
    let d = |i: usize, n: usize| u8::from_str_radix(&h[i..i + n], 16).ok();
    match h.len() {
        6 => Some([d(0, 2)?, d(2, 2)?, d(4, 2)?]),
        3 => Some([d(0, 1)? * 17, d(1, 1)? * 17, d(2, 1)? * 17]),
        _ => None,
    }
}

pub fn to_hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// `c` moved `t` of the way towards `towards`, in sRGB.
pub fn mix(c: [u8; 3], towards: [u8; 3], t: f64) -> [u8; 3] {
    let m = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * t).round().clamped(0.0, 255.0) as u8;
    [m(c[0], towards[0]), m(c[1], towards[1]), m(c[2], towards[2])]
}

/// sRGB → the linear factors glTF's `baseColorFactor` takes.
pub fn linear(c: [u8; 3]) -> [f64; 3] {
    let l = |x: u8| {
        let s = f64::from(x) / 255.0;
        if s <= 0.04045 { s / 12.92 } else { ((s + 0.055) / 1.055).powf(2.4) }
    };
    [l(c[0]), l(c[1]), l(c[2])]
}

/// A linear 0–1 value → its sRGB byte: [`linear`]'s inverse, for baked texture maps.
pub fn srgb(v: f64) -> u8 {
    let v = v.clamped(0.0, 1.0);
    let s = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0).round() as u8
}

/// A material name with a tint (`brick_red~8b3a2e`); `colour` is a colour parameter's value, so
/// `none` leaves the name as it is.
pub fn tinted(material: &str, colour: &str) -> String {
    match parse_hex(colour) {
        Some(c) => format!("{material}{TINT_MARK}{}", &to_hex(c)[1..]),
        None => material.to_string(),
    }
}

/// A mesh material's name split into the library material and its tint, if any.
pub fn split_tint(name: &str) -> (&str, Option<[u8; 3]>) {
    match name.split_once(TINT_MARK) {
        Some((m, hex)) => match parse_hex(&format!("#{hex}")) {
            Some(c) => (m, Some(c)),
            None => (name, None),
        },
        None => (name, None),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn w(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn the_shipped_lexicon_reads_names_shades_and_hex() {
        let l = Lexicon::from_toml(include_str!("../rules/colours.toml")).unwrap();
        assert!(l.names.len() >= 60, "{} colour names", l.names.len());
        assert_eq!(l.colour_at(&w("navy blue shutters"), 0), Some((parse_hex("#1f2f4f").unwrap(), 2)));
        // "dark grey" is its own name; "dark blue" is blue darkened.
        assert_eq!(l.colour_at(&w("dark grey frames"), 0).map(|c| c.1), Some(2));
        let (dark_blue, n) = l.colour_at(&w("dark blue door"), 0).unwrap();
        assert_eq!(n, 2);
        let blue = l.names["blue"];
        assert!(dark_blue.iter().zip(blue).all(|(d, b)| *d < b), "{dark_blue:?} is darker than {blue:?}");
        assert_eq!(l.colour_at(&w("#2a4b8d walls"), 0), Some(([0x2a, 0x4b, 0x8d], 1)));
        assert_eq!(l.colour_at(&w("#zzz"), 0), None);
        assert_eq!(l.colour_at(&w("dark"), 0), None, "a shade alone is no colour");
        assert_eq!(l.part_at(&w("window frames"), 0).map(|p| p.1), Some(2));
        assert_eq!(l.part_at(&w("shutters"), 0).map(|p| p.0.to_vec()), Some(vec!["window.shutter_colour".to_string()]));
    }

    #[test]
    fn values_are_names_hex_or_none() {
        let l = Lexicon::shipped();
        assert_eq!(l.value("#2A4B8D").as_deref(), Some("#2a4b8d"));
        assert_eq!(l.value("#fff").as_deref(), Some("#ffffff"));
        assert_eq!(l.value("navy_blue").as_deref(), Some("#1f2f4f"));
        assert_eq!(l.value("none").as_deref(), Some("none"));
        assert_eq!(l.value("blurple"), None);
        assert_eq!(l.value("red door"), None, "the whole value must be a colour");
        assert_eq!(tinted("brick_red", "#8B3A2E"), "brick_red~8b3a2e");
        assert_eq!(tinted("brick_red", "none"), "brick_red");
        assert_eq!(split_tint("brick_red~8b3a2e"), ("brick_red", Some([0x8b, 0x3a, 0x2e])));
        assert_eq!(split_tint("glass"), ("glass", None));
        let lin = linear([255, 128, 0]);
        assert!((lin[0] - 1.0).abs() < 1e-9 && (lin[1] - 0.2158).abs() < 1e-3 && lin[2] == 0.0);
    }
}
