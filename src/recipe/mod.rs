//! The `.proxy` recipe language: the syntax tree with spans and its parser (grammar in
//! `grammar/proxy.pest`). Parsing never fails outright: every line is parsed on its own, so the
//! result is the tree of every line that parsed plus an error with its span for every line that
//! did not. Pure: text in, tree and errors out.

pub mod check;
pub mod include;

use pest::Parser;
use pest_derive::Parser;

#[derive(Parser)]
#[grammar = "../grammar/proxy.pest"]
struct ProxyParser;

pub use crate::params::Value;
pub use crate::shell::UpAxis;
pub use crate::span::{Span, Spanned};

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SlotKind {
    Face,
    Edge,
}

impl SlotKind {
    pub fn name(self) -> &'static str {
        match self {
            SlotKind::Face => "face",
            SlotKind::Edge => "edge",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IdItem {
    One(u32),
    /// Inclusive at both ends, as written (`10..14` is five slots).
    Range(u32, u32),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cmp {
    Gt,
    Ge,
    Lt,
    Le,
    Eq,
}

impl Cmp {
    pub fn holds(self, a: f64, b: f64) -> bool {
        match self {
            Cmp::Gt => a > b,
            Cmp::Ge => a >= b,
            Cmp::Lt => a < b,
            Cmp::Le => a <= b,
            Cmp::Eq => (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    pub metric: Spanned<String>,
    pub cmp: Cmp,
    pub value: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Which {
    Ids(Vec<Spanned<IdItem>>),
    Where(Vec<Condition>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Selector {
    pub kind: SlotKind,
    pub which: Which,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Stmt {
    Shell(Spanned<String>),
    Object(Spanned<String>),
    Style(Spanned<String>),
    Output(Spanned<String>),
    Seed(Spanned<u64>),
    Include(Spanned<String>),
    Partition(Spanned<Partition>),
    /// `up y` / `up z` (also `shell "x.obj" up y`): the shell's up axis (OBJ and glTF files).
    Up(Spanned<UpAxis>),
    /// `scale 0.01`: the shell's units in metres.
    Scale(Spanned<f64>),
    /// `height 18`: the shell scaled to this height (metres).
    Height(Spanned<f64>),
    /// `detail high`: how much of each component is drawn.
    Detail(Spanned<crate::library::mesh::Detail>),
    /// `face 42 = window`
    Role {
        selector: Spanned<Selector>,
        role: Spanned<String>,
    },
    /// `face 42 asset = "name"`
    Asset {
        selector: Spanned<Selector>,
        asset: Spanned<String>,
    },
    /// `window.recess_depth_m = 0.15` (every slot of the role) or `face 42 window.… = …`.
    Pin {
        selector: Option<Spanned<Selector>>,
        role: Spanned<String>,
        param: Spanned<String>,
        value: Spanned<Value>,
    },
}

/// `partition …`: whether and how the coarse walls of the shell are cut into storeys and bays
/// with window and door cells before the proxy is predicted.
#[derive(Debug, Clone, PartialEq)]
pub enum Partition {
    /// Cut a coarse shell (no openings of its own), leave a detailed one alone (the default).
    Auto,
    /// Never cut.
    Off,
    /// As `Auto`, with these sizes (metres) instead of the defaults.
    Sizes { storey: Option<Spanned<f64>>, bay: Option<Spanned<f64>> },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Statement {
    pub stmt: Stmt,
    pub span: Span,
}

/// A parsed recipe: the statements of every line that parsed, in order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recipe {
    pub statements: Vec<Statement>,
}

/// A syntax error on one line.
#[derive(Debug, Clone, PartialEq)]
pub struct ParseError {
    pub span: Span,
    pub message: String,
}

/// Parse a whole recipe; never fails. Lines are separated by `\n` (a `\r` before it is ignored).
pub fn parse(text: &str) -> (Recipe, Vec<ParseError>) {
    let mut recipe = Recipe::default();
    let mut errors = Vec::new();
    let mut offset = 0;
    for (i, raw) in text.split('\n').enumerate() {
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        let ctx = LineCtx { text: line, line: i + 1, offset };
        match ProxyParser::parse(Rule::line, line) {
            Ok(mut pairs) => {
                let inner = pairs.next().map(|p| p.into_inner());
                if let Some(stmt) = inner.and_then(|mut it| it.find(|p| p.as_rule() != Rule::EOI)) {
                    // `shell "x.obj" up y` is two statements: the shell and its up axis.
                    let up = (stmt.as_rule() == Rule::shell)
                        .then(|| stmt.clone().into_inner().find(|p| p.as_rule() == Rule::up))
                        .flatten();
                    match ctx.statement(stmt) {
                        Ok(s) => recipe.statements.push(s),
                        Err(e) => errors.push(e),
                    }
                    if let Some(up) = up {
                        match ctx.statement(up) {
                            Ok(s) => recipe.statements.push(s),
                            Err(e) => errors.push(e),
                        }
                    }
                }
            }
            Err(e) => errors.push(ctx.error(&e)),
        }
        offset += raw.len() + 1;
    }
    (recipe, errors)
}

struct LineCtx<'a> {
    text: &'a str,
    line: usize,
    offset: usize,
}

type Pair<'a> = pest::iterators::Pair<'a, Rule>;

impl LineCtx<'_> {
    fn span_of(&self, start: usize, end: usize) -> Span {
        let col = self.text[..start].chars().count() + 1;
        let end_col = col + self.text[start..end].chars().count();
        Span { line: self.line, col, end_col, start: self.offset + start, end: self.offset + end }
    }

    fn span(&self, p: &Pair) -> Span {
        self.span_of(p.as_span().start(), p.as_span().end())
    }

    fn spanned<T>(&self, p: &Pair, node: T) -> Spanned<T> {
        Spanned { node, span: self.span(p) }
    }

    fn bad(&self, p: &Pair, message: impl Into<String>) -> ParseError {
        ParseError { span: self.span(p), message: message.into() }
    }

    fn error(&self, e: &pest::error::Error<Rule>) -> ParseError {
        let at = match e.location {
            pest::error::InputLocation::Pos(p) => p,
            pest::error::InputLocation::Span((s, _)) => s,
        };
        let at = at.min(self.text.len());
        // Underline the word the parser stopped at (at least one character).
        let rest = &self.text[at..];
        let word = rest
            .find(|c: char| c.is_whitespace())
            .unwrap_or(rest.len())
            .max(rest.chars().next().map_or(0, char::len_utf8));
        let message = match &e.variant {
            pest::error::ErrorVariant::ParsingError { positives, .. } => {
                let mut want: Vec<&str> = positives.iter().filter_map(|r| describe(*r)).collect();
                want.sort_unstable();
                want.dedup();
                let found = if rest.trim().is_empty() {
                    "the end of the line".to_string()
                } else {
                    format!("'{}'", &rest[..word])
                };
                if at == 0 || self.text[..at].trim().is_empty() {
                    format!(
                        "unknown statement {found}: expected shell, object, style, output, seed, include, partition, up, scale, height, detail, face/faces/edge/edges, or ROLE.PARAM = VALUE"
                    )
                } else if want.is_empty() {
                    format!("unexpected {found}")
                } else {
                    format!("expected {}, found {found}", want.join(" or "))
                }
            }
            pest::error::ErrorVariant::CustomError { message } => message.clone(),
        };
        ParseError { span: self.span_of(at, at + word), message }
    }

    fn string(&self, p: Pair) -> Result<Spanned<String>, ParseError> {
        let span = self.span(&p);
        let inner = p.clone().into_inner().next().map(|i| i.as_str()).unwrap_or("");
        let mut out = String::with_capacity(inner.len());
        let mut chars = inner.chars();
        while let Some(c) = chars.next() {
            if c != '\\' {
                out.push(c);
                continue;
            }
            match chars.next() {
                Some('n') => out.push('\n'),
                Some('t') => out.push('\t'),
                Some('"') => out.push('"'),
                Some('\\') => out.push('\\'),
                Some('u') => {
                    let hex: String = chars.by_ref().skip(1).take_while(|&c| c != '}').collect();
                    match u32::from_str_radix(&hex, 16).ok().and_then(char::from_u32) {
                        Some(c) => out.push(c),
                        None => return Err(self.bad(&p, format!("\\u{{{hex}}} is not a character"))),
                    }
                }
                _ => return Err(self.bad(&p, "unknown escape in string")),
            }
        }
        Ok(Spanned { node: out, span })
    }

    fn ident(&self, p: Pair) -> Spanned<String> {
        self.spanned(&p, p.as_str().to_string())
    }

    fn integer(&self, p: &Pair) -> Result<u64, ParseError> {
        p.as_str().parse().map_err(|_| self.bad(p, format!("{} is too large", p.as_str())))
    }

    fn id(&self, p: &Pair) -> Result<u32, ParseError> {
        let v = self.integer(p)?;
        u32::try_from(v).map_err(|_| self.bad(p, format!("{v} is not a slot id")))
    }

    fn value(&self, p: Pair) -> Result<Spanned<Value>, ParseError> {
        let span = self.span(&p);
        let Some(v) = p.into_inner().next() else { return Err(ParseError { span, message: "missing value".into() }) };
        let node = match v.as_rule() {
            Rule::number => Value::Number(v.as_str().parse().map_err(|_| self.bad(&v, "not a number"))?),
            Rule::string => Value::Str(self.string(v)?.node),
            Rule::boolean => Value::Bool(v.as_str() == "true"),
            Rule::ident => Value::Ident(v.as_str().to_string()),
            Rule::list => Value::List(v.into_inner().map(|x| self.value(x)).collect::<Result<_, _>>()?),
            _ => return Err(self.bad(&v, "unexpected value")),
        };
        Ok(Spanned { node, span })
    }

    fn selector(&self, p: Pair) -> Result<Spanned<Selector>, ParseError> {
        let span = self.span(&p);
        let mut it = p.into_inner();
        let (Some(kind), Some(which)) = (it.next(), it.next()) else {
            return Err(ParseError { span, message: "incomplete selector".into() });
        };
        let kind = if kind.as_str().starts_with("face") { SlotKind::Face } else { SlotKind::Edge };
        let which = match which.as_rule() {
            Rule::ids => {
                let mut items = Vec::new();
                for item in which.into_inner() {
                    let Some(x) = item.clone().into_inner().next() else { continue };
                    let node = if x.as_rule() == Rule::range {
                        let mut r = x.clone().into_inner();
                        let (Some(a), Some(b)) = (r.next(), r.next()) else { continue };
                        let (a, b) = (self.id(&a)?, self.id(&b)?);
                        if b < a {
                            return Err(
                                self.bad(&x, format!("the range {a}..{b} is empty: write the smaller id first"))
                            );
                        }
                        IdItem::Range(a, b)
                    } else {
                        IdItem::One(self.id(&x)?)
                    };
                    items.push(self.spanned(&item, node));
                }
                Which::Ids(items)
            }
            _ => {
                let mut conds = Vec::new();
                for c in which.into_inner().filter(|c| c.as_rule() == Rule::condition) {
                    let mut ci = c.into_inner();
                    let (Some(m), Some(op), Some(v)) = (ci.next(), ci.next(), ci.next()) else { continue };
                    let cmp = match op.as_str() {
                        ">" => Cmp::Gt,
                        ">=" => Cmp::Ge,
                        "<" => Cmp::Lt,
                        "<=" => Cmp::Le,
                        _ => Cmp::Eq,
                    };
                    let value = v.as_str().parse().map_err(|_| self.bad(&v, "not a number"))?;
                    conds.push(Condition { metric: self.ident(m), cmp, value });
                }
                Which::Where(conds)
            }
        };
        Ok(Spanned { node: Selector { kind, which }, span })
    }

    fn statement(&self, p: Pair) -> Result<Statement, ParseError> {
        // To the end of its last part: an optional part left out (`shell "x" up y` without its
        // `up y`) must not stretch the statement over the spaces before a comment.
        let end = p.clone().into_inner().last().map_or(p.as_span().end(), |c| c.as_span().end());
        let span = self.span_of(p.as_span().start(), end);
        let rule = p.as_rule();
        let mut it = p.into_inner();
        let mut next = || it.next().ok_or_else(|| ParseError { span, message: "incomplete statement".into() });
        let stmt = match rule {
            Rule::shell | Rule::object | Rule::style | Rule::output | Rule::include => {
                let _kw = next()?;
                let s = self.string(next()?)?;
                match rule {
                    Rule::shell => Stmt::Shell(s),
                    Rule::object => Stmt::Object(s),
                    Rule::style => Stmt::Style(s),
                    Rule::output => Stmt::Output(s),
                    _ => Stmt::Include(s),
                }
            }
            Rule::up => {
                let _kw = next()?;
                let a = next()?;
                let axis = match a.as_str() {
                    "y" => UpAxis::Y,
                    "z" => UpAxis::Z,
                    _ => UpAxis::Auto,
                };
                Stmt::Up(self.spanned(&a, axis))
            }
            Rule::detail => {
                let _kw = next()?;
                let d = next()?;
                let level = crate::library::mesh::Detail::parse(d.as_str()).unwrap_or_default();
                Stmt::Detail(self.spanned(&d, level))
            }
            Rule::scale | Rule::height => {
                let _kw = next()?;
                let n = next()?;
                let x = self.spanned(&n, n.as_str().parse().map_err(|_| self.bad(&n, "not a number"))?);
                if rule == Rule::scale { Stmt::Scale(x) } else { Stmt::Height(x) }
            }
            Rule::partition => {
                let _kw = next()?;
                let first = next()?;
                let at = self.span(&first);
                let node = if first.as_rule() == Rule::partition_mode {
                    if first.as_str().starts_with("off") { Partition::Off } else { Partition::Auto }
                } else {
                    let (mut storey, mut bay) = (None, None);
                    for size in std::iter::once(first).chain(it) {
                        let mut parts = size.clone().into_inner();
                        let (Some(kw), Some(n)) = (parts.next(), parts.next()) else { continue };
                        let value = n.as_str().parse().map_err(|_| self.bad(&n, "not a number"))?;
                        let slot = if kw.as_rule() == Rule::kw_storey { &mut storey } else { &mut bay };
                        if slot.is_some() {
                            return Err(self.bad(&size, format!("{} is given twice", kw.as_str())));
                        }
                        *slot = Some(self.spanned(&n, value));
                    }
                    Partition::Sizes { storey, bay }
                };
                Stmt::Partition(Spanned { node, span: Span { col: at.col, start: at.start, ..span } })
            }
            Rule::seed => {
                let _kw = next()?;
                let n = next()?;
                Stmt::Seed(self.spanned(&n, self.integer(&n)?))
            }
            Rule::role_pin => {
                let (role, param, value) = (next()?, next()?, next()?);
                Stmt::Pin {
                    selector: None,
                    role: self.ident(role),
                    param: self.ident(param),
                    value: self.value(value)?,
                }
            }
            Rule::slot_statement => {
                let selector = self.selector(next()?)?;
                let what = next()?;
                let rule = what.as_rule();
                let mut w = what.into_inner();
                match rule {
                    Rule::role_set => {
                        let r = w.next().ok_or_else(|| ParseError { span, message: "missing role".into() })?;
                        Stmt::Role { selector, role: self.ident(r) }
                    }
                    Rule::asset_pin => {
                        let s = w
                            .find(|x| x.as_rule() == Rule::string)
                            .ok_or_else(|| ParseError { span, message: "missing asset name".into() })?;
                        Stmt::Asset { selector, asset: self.string(s)? }
                    }
                    _ => {
                        let (Some(role), Some(param), Some(value)) = (w.next(), w.next(), w.next()) else {
                            return Err(ParseError { span, message: "incomplete pin".into() });
                        };
                        Stmt::Pin {
                            selector: Some(selector),
                            role: self.ident(role),
                            param: self.ident(param),
                            value: self.value(value)?,
                        }
                    }
                }
            }
            _ => return Err(ParseError { span, message: "unknown statement".into() }),
        };
        Ok(Statement { stmt, span })
    }
}

/// Words for the grammar's rules in "expected …" messages; `None` for rules not worth naming.
fn describe(r: Rule) -> Option<&'static str> {
    Some(match r {
        Rule::string => "a string in double quotes",
        Rule::integer => "a whole number",
        Rule::number => "a number",
        Rule::ident => "a name",
        Rule::value => "a value",
        Rule::id_item | Rule::ids => "a slot id or range",
        Rule::role_set => "'= ROLE'",
        Rule::asset_pin => "'asset = \"NAME\"'",
        Rule::slot_pin => "'ROLE.PARAM = VALUE'",
        Rule::comparison => "a comparison (> >= < <= ==)",
        Rule::condition => "a condition",
        Rule::kw_where => "'where'",
        Rule::partition_mode => "'auto' or 'off'",
        Rule::axis => "'y' or 'z'",
        Rule::up => "'up y' or 'up z'",
        Rule::detail_level => "'low', 'medium' or 'high'",
        Rule::partition_size => "'storey M' or 'bay M'",
        Rule::EOI => "the end of the line",
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = r#"# A medieval house.
shell "shells/house.obj"            # relative to this file
object "NL.IMBAG.Pand.0503100000032914-0"
style "a medieval house with \"classic\" half-timbered walls\u{21}"
output "out/house.glb"
seed 7

face 42 = window
faces 10..14, 20 = opening
edge 17 = pillar

window.head_profile = arched
window.recess_depth_m = 0.15
face 42 window.mullion_grid = [2, 3]
face 42 asset = "timber_mullioned_casement"
faces where z_min > 10 and area >= 2.5 = flat_roof
"#;

    #[test]
    fn the_example_parses_with_spans() {
        let (r, errors) = parse(EXAMPLE);
        assert!(errors.is_empty(), "{errors:?}");
        assert_eq!(r.statements.len(), 13);
        match &r.statements[2].stmt {
            Stmt::Style(s) => {
                assert_eq!(s.node, "a medieval house with \"classic\" half-timbered walls!");
                assert_eq!((s.span.line, s.span.col), (4, 7));
            }
            other => panic!("{other:?}"),
        }
        match &r.statements[6].stmt {
            Stmt::Role { selector, role } => {
                assert_eq!(role.node, "opening");
                assert_eq!((role.span.line, role.span.col, role.span.end_col), (9, 20, 27));
                let Which::Ids(ids) = &selector.node.which else { panic!() };
                assert_eq!(
                    ids.iter().map(|i| i.node).collect::<Vec<_>>(),
                    vec![IdItem::Range(10, 14), IdItem::One(20)]
                );
                assert_eq!(selector.node.kind, SlotKind::Face);
            }
            other => panic!("{other:?}"),
        }
        match &r.statements[10].stmt {
            Stmt::Pin { selector: Some(s), role, param, value } => {
                assert_eq!((role.node.as_str(), param.node.as_str()), ("window", "mullion_grid"));
                assert!(matches!(&value.node, Value::List(v) if v.len() == 2));
                assert!(matches!(s.node.which, Which::Ids(_)));
            }
            other => panic!("{other:?}"),
        }
        let Stmt::Pin { selector: None, value, .. } = &r.statements[9].stmt else { panic!() };
        assert_eq!(value.node, Value::Number(0.15));
        let Stmt::Role { selector, .. } = &r.statements[12].stmt else { panic!() };
        let Which::Where(c) = &selector.node.which else { panic!() };
        assert_eq!((c.len(), c[1].metric.node.as_str(), c[1].cmp, c[1].value), (2, "area", Cmp::Ge, 2.5));
    }

    #[test]
    fn every_bad_line_is_reported_and_the_rest_still_parses() {
        let text = "shell \"a.obj\"\nfase 3 = window\nface 3 = \nseed x\nstyle \"unterminated\nface 4 = window\nfaces 9..2 = opening\n";
        let (r, errors) = parse(text);
        assert_eq!(r.statements.len(), 2, "{:?}", r.statements);
        assert_eq!(errors.len(), 5, "{errors:?}");
        assert_eq!((errors[0].span.line, errors[0].span.col, errors[0].span.end_col), (2, 1, 5));
        assert!(errors[0].message.contains("unknown statement 'fase'"), "{}", errors[0].message);
        assert_eq!(errors[1].span.line, 3);
        assert!(errors[1].message.contains("expected"), "{}", errors[1].message);
        assert_eq!((errors[2].span.line, errors[2].span.col), (4, 6));
        assert!(errors[2].message.contains("a whole number"), "{}", errors[2].message);
        assert_eq!(errors[3].span.line, 5);
        assert!(errors[4].message.contains("empty"), "{}", errors[4].message);
        // Byte offsets point into the whole text.
        assert_eq!(&text[errors[0].span.start..errors[0].span.end], "fase");
    }

    #[test]
    fn partition_statements() {
        let (r, e) = parse("partition auto\npartition off\npartition storey 3.2 bay 3.5\npartition bay 4\n");
        assert!(e.is_empty(), "{e:?}");
        let p: Vec<&Partition> = r
            .statements
            .iter()
            .map(|s| match &s.stmt {
                Stmt::Partition(p) => &p.node,
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!((p[0], p[1]), (&Partition::Auto, &Partition::Off));
        let Partition::Sizes { storey: Some(st), bay: Some(b) } = p[2] else { panic!("{:?}", p[2]) };
        assert_eq!((st.node, b.node, st.span.col, b.span.col), (3.2, 3.5, 18, 26));
        assert!(matches!(p[3], Partition::Sizes { storey: None, bay: Some(_) }));
        // Bad ones: no mode or size, a size without a number, a size twice, an unknown word.
        let (r, e) = parse("partition\npartition storey\npartition bay 3 bay 4\npartition sometimes\n");
        assert!(r.statements.is_empty(), "{r:?}");
        assert_eq!(e.iter().map(|e| e.span.line).collect::<Vec<_>>(), [1, 2, 3, 4], "{e:?}");
        assert!(e[2].message.contains("bay is given twice"), "{}", e[2].message);
        assert!(e[3].message.contains("'auto' or 'off'"), "{}", e[3].message);
    }

    #[test]
    fn up_scale_and_height() {
        let (r, e) = parse("shell \"x.obj\" up y\nup z\nscale 0.01\nheight 18\n");
        assert!(e.is_empty(), "{e:?}");
        let s: Vec<&Stmt> = r.statements.iter().map(|s| &s.stmt).collect();
        assert!(matches!(s[0], Stmt::Shell(p) if p.node == "x.obj"), "{s:?}");
        assert!(matches!(s[1], Stmt::Up(a) if a.node == UpAxis::Y && a.span.line == 1 && a.span.col == 18), "{s:?}");
        assert!(matches!(s[2], Stmt::Up(a) if a.node == UpAxis::Z), "{s:?}");
        assert!(matches!(s[3], Stmt::Scale(x) if x.node == 0.01), "{s:?}");
        assert!(matches!(s[4], Stmt::Height(x) if x.node == 18.0), "{s:?}");
        let (r, e) = parse("up x\nscale\nshell \"x.obj\" up\n");
        assert!(r.statements.is_empty() && e.len() == 3, "{r:?} {e:?}");
        assert!(e[0].message.contains("'y' or 'z'"), "{}", e[0].message);
    }

    #[test]
    fn detail_levels() {
        let (r, e) = parse("detail high\ndetail low # for the tile\n");
        assert!(e.is_empty(), "{e:?}");
        use crate::library::mesh::Detail;
        let d: Vec<Detail> = r
            .statements
            .iter()
            .filter_map(|s| if let Stmt::Detail(d) = &s.stmt { Some(d.node) } else { None })
            .collect();
        assert_eq!(d, [Detail::High, Detail::Low]);
        let (r, e) = parse("detail ultra\ndetail\n");
        assert!(r.statements.is_empty() && e.len() == 2, "{r:?} {e:?}");
        assert!(e[0].message.contains("'low', 'medium' or 'high'"), "{}", e[0].message);
    }

    #[test]
    fn crlf_comments_and_blank_lines() {
        let (r, e) = parse("# only a comment\r\n\r\n   \r\nseed 3 # trailing\r\n");
        assert!(e.is_empty(), "{e:?}");
        assert_eq!(r.statements.len(), 1);
        assert!(matches!(r.statements[0].stmt, Stmt::Seed(Spanned { node: 3, .. })));
    }
}
