//! Positions in a source text: where a recipe statement, a value or a list item is, for
//! diagnostics on the exact characters. The recipe's syntax tree is made of [`Spanned`] nodes, and
//! so are the list values of the parameter table (`params::Value`), which sits below the recipe
//! language; both take these types from here.

/// Where something is in the recipe: 1-based line and columns (in characters, `end_col`
/// exclusive), and byte offsets into the whole text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Span {
    pub line: usize,
    pub col: usize,
    pub end_col: usize,
    pub start: usize,
    pub end: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Spanned<T> {
    pub node: T,
    pub span: Span,
}
