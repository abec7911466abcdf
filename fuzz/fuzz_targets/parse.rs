//! The recipe parser and checker on arbitrary text: never a panic, and every span lies inside
//! the text, on its own line, with columns that match its bytes.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use proxybuild::params::ParamTable;
use proxybuild::recipe::{self, check, Span};
use proxybuild::roles::RoleTable;

fn span_ok(text: &str, s: &Span) {
    assert!(s.start <= s.end && s.end <= text.len(), "{s:?} outside the text ({} bytes)", text.len());
    assert!(text.is_char_boundary(s.start) && text.is_char_boundary(s.end), "{s:?} splits a character");
    let line_start = text[..s.start].rfind('\n').map_or(0, |i| i + 1);
    assert_eq!(text[..line_start].matches('\n').count() + 1, s.line, "{s:?} line");
    assert_eq!(text[line_start..s.start].chars().count() + 1, s.col, "{s:?} column");
    assert_eq!(s.col + text[s.start..s.end].chars().count(), s.end_col, "{s:?} end column");
}

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let (recipe, errors) = recipe::parse(&text);
    for e in &errors {
        span_ok(&text, &e.span);
    }
    for st in &recipe.statements {
        span_ok(&text, &st.span);
    }
    let roles = RoleTable::shipped();
    let params = ParamTable::shipped();
    let (_, diags) = check::check_recipe(&recipe, &errors, &roles, &params, Path::new("/ws/r"), Path::new("/ws"));
    for d in diags.iter().filter(|d| d.code != "missing-shell") {
        span_ok(&text, &d.span);
    }
    let _ = check::check_slots(&recipe, 10, 20);
});
