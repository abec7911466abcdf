//! What a style text says, read once per engine: the rules' θ_r, the words they did not
//! understand and the facade rhythm with its evidence. Reading a text is word matching over
//! every style's and modifier's phrases (~1.4 ms a building in `batch`, 8% of its time), and a
//! batch builds hundreds of buildings from one text, an editor rebuilds one recipe on every
//! save: the same text gives the same reading, so it is kept. The book and the parameter table
//! are the engine's own, so the memo holds while they do; [`Engine::set_book`] clears it.
//!
//! [`Engine::set_book`]: super::Engine::set_book

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use crate::attrs::rules::{Rhythm, RuleBook};
use crate::attrs::{AttributeSource, RoleAttributes};
use crate::params::ParamTable;

/// One style text, read.
#[derive(Debug)]
pub struct StyleReading {
    /// θ_r of every role with parameters.
    pub theta_r: BTreeMap<String, RoleAttributes>,
    /// The words no rule took ([`RuleBook::unmatched`]).
    pub unmatched: Vec<String>,
    /// The facade rhythm and what asked for it ([`RuleBook::facade`]).
    pub rhythm: Rhythm,
    pub evidence: Vec<String>,
}

/// The readings of the texts seen lately (at most [`StyleMemo::KEEP`]: a `--style-by` batch
/// has a text per rule, an editor one per recipe).
#[derive(Debug, Default)]
pub struct StyleMemo {
    readings: HashMap<String, Arc<StyleReading>>,
}

impl StyleMemo {
    const KEEP: usize = 64;

    /// The reading of `text` by `book` with `params`, read now if it is not kept.
    pub fn reading(&mut self, text: &str, book: &RuleBook, params: &ParamTable) -> Arc<StyleReading> {
        if let Some(r) = self.readings.get(text) {
            return r.clone();
        }
        let (rhythm, evidence) = book.facade(text);
        let r = Arc::new(StyleReading {
            theta_r: book.role_attributes(text, params),
            unmatched: book.unmatched(text),
            rhythm,
            evidence,
        });
        if self.readings.len() >= Self::KEEP {
            self.readings.clear();
        }
        self.readings.insert(text.to_string(), r.clone());
        r
    }

    pub fn clear(&mut self) {
        self.readings.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kept_reading_is_the_books_reading() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        let mut memo = StyleMemo::default();
        let text = "a cosy gothic chapel with tall windows and a slate roof";
        let first = memo.reading(text, &book, &params);
        let again = memo.reading(text, &book, &params);
        assert!(Arc::ptr_eq(&first, &again), "the second reading is the kept one");
        assert_eq!(again.theta_r, book.role_attributes(text, &params));
        assert_eq!(again.unmatched, book.unmatched(text));
        assert!(again.unmatched.contains(&"cosy".to_string()), "{:?}", again.unmatched);
        assert_eq!((again.rhythm, again.evidence.clone()), book.facade(text));
        let other = memo.reading("a bauhaus villa", &book, &params);
        assert_ne!(other.theta_r, first.theta_r, "another text, another reading");
    }

    #[test]
    fn it_keeps_a_bounded_number_of_texts() {
        let params = ParamTable::shipped();
        let book = RuleBook::shipped(&params).unwrap();
        let mut memo = StyleMemo::default();
        for i in 0..(StyleMemo::KEEP * 2 + 3) {
            memo.reading(&format!("a brick house number {i}"), &book, &params);
            assert!(memo.readings.len() <= StyleMemo::KEEP);
        }
    }
}
