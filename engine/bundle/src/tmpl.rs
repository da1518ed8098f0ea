//! What a template names besides variables: filters, tests, included / imported templates and
//! macros, read from minijinja's own tokenizer (so text that merely says "include" is not an
//! include), and whether the engine's template environment knows each filter and test.
//!
//! minijinja resolves filters, tests and includes only when it renders, so a template that
//! compiles can still abort a trial at step 3; lint uses this module to find those first.

use crate::registry;
use minijinja::machinery::{Token, tokenize};
use minijinja::syntax::SyntaxConfig;

/// A name with where it is written (1-based line and column).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Named {
    /// The name.
    pub name: String,
    /// 1-based line.
    pub line: u64,
    /// 1-based column.
    pub column: u64,
}

/// How a template refers to another template.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefKind {
    /// `{% include "x" %}`.
    Include,
    /// `{% import "x" as m %}`.
    Import,
    /// `{% from "x" import a, b %}`.
    From,
    /// `{% extends "x" %}`.
    Extends,
}

/// A reference to another template.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TemplateRef {
    /// How.
    pub kind: RefKind,
    /// The template named, and where.
    pub target: Named,
    /// The names a `from` import takes (empty otherwise).
    pub names: Vec<Named>,
}

/// A macro defined in a template, with the names it calls in its body.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MacroDef {
    /// The macro's name, and where.
    pub name: Named,
    /// Names called (`name(`) inside its body.
    pub calls: Vec<Named>,
    /// The calls made on every run of the body: outside any `{% if %}` / `{% for %}` and
    /// outside an expression with `if` (a macro calling itself there never ends).
    pub unconditional_calls: Vec<Named>,
}

/// Everything a template names besides variables.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Names {
    /// `x | NAME` and `{% filter NAME %}`.
    pub filters: Vec<Named>,
    /// `x is NAME`, `x is not NAME`.
    pub tests: Vec<Named>,
    /// Includes, imports, extends.
    pub refs: Vec<TemplateRef>,
    /// Macro definitions.
    pub macros: Vec<MacroDef>,
}

fn named(name: &str, line: u16, col: u16) -> Named {
    Named {
        name: name.to_string(),
        line: u64::from(line),
        column: u64::from(col) + 1,
    }
}

/// Reads the names of a template; `None` when it does not tokenize (lint reports that as a
/// syntax error already).
pub fn names(source: &str) -> Option<Names> {
    let mut toks = Vec::new();
    for t in tokenize(source, false, SyntaxConfig::default()) {
        toks.push(t.ok()?);
    }
    let mut out = Names::default();
    // open macro definitions, each with the depth of `if` / `for` blocks open inside it
    let mut open_macros: Vec<(usize, usize)> = Vec::new();
    // whether the current `{{ … }}` or `{% … %}` holds an `if`
    let mut expr_has_if = Vec::with_capacity(toks.len());
    let mut has_if = false;
    for (i, (t, _)) in toks.iter().enumerate() {
        match t {
            Token::VariableStart | Token::BlockStart => {
                has_if = toks[i + 1..]
                    .iter()
                    .take_while(|(t, _)| !matches!(t, Token::VariableEnd | Token::BlockEnd))
                    .any(|(t, _)| matches!(t, Token::Ident("if")));
            }
            Token::VariableEnd | Token::BlockEnd => has_if = false,
            _ => {}
        }
        expr_has_if.push(has_if);
    }
    let ident = |i: usize| match toks.get(i) {
        Some((Token::Ident(s), span)) => Some((*s, *span)),
        _ => None,
    };
    let string = |i: usize| match toks.get(i) {
        Some((Token::Str(s), span)) => Some((s.to_string(), *span)),
        Some((Token::String(s), span)) => Some((s.to_string(), *span)),
        _ => None,
    };
    for i in 0..toks.len() {
        let (tok, _) = &toks[i];
        match tok {
            Token::Pipe => {
                if let Some((f, sp)) = ident(i + 1) {
                    out.filters.push(named(f, sp.start_line, sp.start_col));
                }
            }
            Token::Ident("is") => {
                let j = if ident(i + 1).is_some_and(|(n, _)| n == "not") {
                    i + 2
                } else {
                    i + 1
                };
                if let Some((t, sp)) = ident(j) {
                    out.tests.push(named(t, sp.start_line, sp.start_col));
                }
            }
            Token::Ident(kw) if i > 0 && matches!(toks[i - 1].0, Token::BlockStart) => {
                match *kw {
                    "filter" => {
                        if let Some((f, sp)) = ident(i + 1) {
                            out.filters.push(named(f, sp.start_line, sp.start_col));
                        }
                    }
                    "include" | "import" | "extends" | "from" => {
                        let kind = match *kw {
                            "include" => RefKind::Include,
                            "import" => RefKind::Import,
                            "extends" => RefKind::Extends,
                            _ => RefKind::From,
                        };
                        if let Some((target, sp)) = string(i + 1) {
                            let mut names = Vec::new();
                            if kind == RefKind::From {
                                // from "x" import a, b as c
                                let mut j = i + 2;
                                if ident(j).is_some_and(|(n, _)| n == "import") {
                                    j += 1;
                                    while let Some((n, nsp)) = ident(j) {
                                        names.push(named(n, nsp.start_line, nsp.start_col));
                                        j += 1;
                                        if ident(j).is_some_and(|(n, _)| n == "as") {
                                            j += 2;
                                        }
                                        if matches!(toks.get(j), Some((Token::Comma, _))) {
                                            j += 1;
                                        } else {
                                            break;
                                        }
                                    }
                                }
                            }
                            out.refs.push(TemplateRef {
                                kind,
                                target: named(&target, sp.start_line, sp.start_col),
                                names,
                            });
                        }
                    }
                    "macro" => {
                        if let Some((m, sp)) = ident(i + 1) {
                            out.macros.push(MacroDef {
                                name: named(m, sp.start_line, sp.start_col),
                                calls: Vec::new(),
                                unconditional_calls: Vec::new(),
                            });
                            open_macros.push((out.macros.len() - 1, 0));
                        }
                    }
                    "endmacro" => {
                        open_macros.pop();
                    }
                    "if" | "for" => {
                        if let Some(m) = open_macros.last_mut() {
                            m.1 += 1;
                        }
                    }
                    "endif" | "endfor" => {
                        if let Some(m) = open_macros.last_mut() {
                            m.1 = m.1.saturating_sub(1);
                        }
                    }
                    _ => {}
                }
            }
            Token::Ident(n) if matches!(toks.get(i + 1), Some((Token::ParenOpen, _))) => {
                // a call `n(`; not a method call `x.n(`
                let method = i > 0 && matches!(toks[i - 1].0, Token::Dot);
                let defining = i > 0 && matches!(toks[i - 1].0, Token::Ident("macro"));
                if !method
                    && !defining
                    && let Some(&(m, depth)) = open_macros.last()
                {
                    let sp = toks[i].1;
                    let call = named(n, sp.start_line, sp.start_col);
                    if depth == 0 && !expr_has_if[i] {
                        out.macros[m].unconditional_calls.push(call.clone());
                    }
                    out.macros[m].calls.push(call);
                }
            }
            _ => {}
        }
    }
    Some(out)
}

/// Whether the engine's template environment has a filter of that name.
pub fn filter_exists(name: &str) -> bool {
    probe(
        &format!("{{{{ none | {name} }}}}"),
        minijinja::ErrorKind::UnknownFilter,
    )
}

/// Whether the engine's template environment has a test of that name.
pub fn test_exists(name: &str) -> bool {
    probe(
        &format!("{{{{ none is {name} }}}}"),
        minijinja::ErrorKind::UnknownTest,
    )
}

/// True unless rendering `src` fails with `missing` (any other outcome means the name exists:
/// the filter or test ran, perhaps on a value it does not take).
fn probe(src: &str, missing: minijinja::ErrorKind) -> bool {
    let env = registry::template_env();
    match env.render_str(src, ()) {
        Ok(_) => true,
        Err(e) => e.kind() != missing,
    }
}

/// The filters of minijinja's built-in set that the engine's environment has, for hints.
pub fn known_filters() -> Vec<&'static str> {
    BUILTIN_FILTERS
        .iter()
        .copied()
        .filter(|f| filter_exists(f))
        .collect()
}

/// The tests of minijinja's built-in set that the engine's environment has, for hints.
pub fn known_tests() -> Vec<&'static str> {
    BUILTIN_TESTS
        .iter()
        .copied()
        .filter(|t| test_exists(t))
        .collect()
}

const BUILTIN_FILTERS: &[&str] = &[
    "abs",
    "attr",
    "batch",
    "bool",
    "capitalize",
    "chain",
    "count",
    "d",
    "default",
    "dictsort",
    "e",
    "escape",
    "first",
    "float",
    "format",
    "groupby",
    "indent",
    "int",
    "items",
    "join",
    "last",
    "length",
    "lines",
    "list",
    "lower",
    "map",
    "max",
    "min",
    "pprint",
    "reject",
    "rejectattr",
    "replace",
    "reverse",
    "round",
    "safe",
    "select",
    "selectattr",
    "slice",
    "sort",
    "split",
    "string",
    "sum",
    "title",
    "trim",
    "unique",
    "upper",
    "zip",
];

const BUILTIN_TESTS: &[&str] = &[
    "boolean",
    "defined",
    "divisibleby",
    "endingwith",
    "eq",
    "equalto",
    "escaped",
    "even",
    "false",
    "filter",
    "float",
    "ge",
    "gt",
    "in",
    "integer",
    "iterable",
    "le",
    "lower",
    "lt",
    "mapping",
    "ne",
    "none",
    "number",
    "odd",
    "safe",
    "sameas",
    "sequence",
    "startingwith",
    "string",
    "test",
    "true",
    "undefined",
    "upper",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_filters_tests_includes_and_macros() {
        let src = "The robot must include \"x\".\n{{ a | upper }}{% if b is not none %}{% endif %}\n\
                   {% include \"partials/x.j2\" %}{% from \"m.j2\" import one, two as t %}\n\
                   {% macro m(x) %}{{ x.upper() }}{{ m(x) }}{{ other(1) }}{% endmacro %}";
        let n = names(src).expect("tokenizes");
        assert_eq!(
            n.filters
                .iter()
                .map(|f| f.name.as_str())
                .collect::<Vec<_>>(),
            ["upper"]
        );
        assert_eq!(n.filters[0].line, 2);
        assert_eq!(n.filters[0].column, 8);
        assert_eq!(
            n.tests.iter().map(|f| f.name.as_str()).collect::<Vec<_>>(),
            ["none"]
        );
        let targets: Vec<&str> = n.refs.iter().map(|r| r.target.name.as_str()).collect();
        assert_eq!(targets, ["partials/x.j2", "m.j2"]);
        assert_eq!(
            n.refs[1]
                .names
                .iter()
                .map(|f| f.name.as_str())
                .collect::<Vec<_>>(),
            ["one", "two"]
        );
        assert_eq!(n.macros.len(), 1);
        assert_eq!(
            n.macros[0]
                .calls
                .iter()
                .map(|f| f.name.as_str())
                .collect::<Vec<_>>(),
            ["m", "other"]
        );
    }

    #[test]
    fn only_a_macro_that_always_calls_itself_fails_at_run_time() {
        // the claim behind lint's E033 for self-calling macros: a guarded recursion is fine
        let env = registry::template_env();
        let guarded = "{% macro countdown(n) %}{{ n }}{% if n > 0 %}{{ countdown(n - 1) }}{% endif %}{% endmacro %}{{ countdown(2) }}";
        assert_eq!(env.render_str(guarded, ()).ok().as_deref(), Some("210"));
        let n = names(guarded).expect("tokenizes");
        assert!(n.macros[0].unconditional_calls.is_empty());
        let inline = "{% macro c(n) %}{{ c(n - 1) if n > 0 else n }}{% endmacro %}";
        assert!(
            names(inline).expect("tokenizes").macros[0]
                .unconditional_calls
                .is_empty()
        );
        let endless = "{% macro echo(x) %}{{ echo(x) }}{% endmacro %}{{ echo(1) }}";
        assert!(env.render_str(endless, ()).is_err());
        let n = names(endless).expect("tokenizes");
        assert_eq!(n.macros[0].unconditional_calls.len(), 1);
    }

    #[test]
    fn probes_tell_known_from_unknown() {
        assert!(filter_exists("upper"));
        assert!(filter_exists("round"));
        assert!(!filter_exists("ordinal"));
        assert!(test_exists("none"));
        assert!(!test_exists("null"));
        // the hint lists are true of the engine's environment
        let absent: Vec<&&str> = BUILTIN_FILTERS
            .iter()
            .filter(|f| !filter_exists(f))
            .collect();
        assert!(
            absent.is_empty(),
            "listed filters the engine lacks: {absent:?}"
        );
        let absent: Vec<&&str> = BUILTIN_TESTS.iter().filter(|t| !test_exists(t)).collect();
        assert!(
            absent.is_empty(),
            "listed tests the engine lacks: {absent:?}"
        );
    }
}
