//! A small JSON tree for validation, with JSON paths.
//!
//! `serde_json::Value` forgets key order and silently keeps the last of two
//! duplicate keys. For validating user files we want the opposite: objects
//! keep document order (so the first problem in the file is the one
//! reported) and a duplicate key is an error naming its path. The tree is
//! built by a [`DeserializeSeed`] driven by `serde_json`, so syntax errors
//! still carry serde_json's line and column, and its recursion limit
//! protects the stack.

use std::cell::RefCell;
use std::collections::BTreeSet;
use std::fmt;

use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Visitor};

/// A parsed JSON value; objects keep document order.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Json {
    Null,
    Bool(bool),
    Num(Num),
    Str(String),
    Arr(Vec<Json>),
    Obj(Vec<(String, Json)>),
}

/// A JSON number as serde_json reported it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Num {
    U(u64),
    I(i64),
    F(f64),
}

impl Num {
    pub(crate) fn as_f64(self) -> f64 {
        match self {
            Num::U(u) => u as f64,
            Num::I(i) => i as f64,
            Num::F(f) => f,
        }
    }

    /// The value when the number was written as an integer.
    pub(crate) fn as_i128(self) -> Option<i128> {
        match self {
            Num::U(u) => Some(i128::from(u)),
            Num::I(i) => Some(i128::from(i)),
            Num::F(_) => None,
        }
    }
}

impl Json {
    /// A short description for "expected X, found Y" messages.
    pub(crate) fn describe(&self) -> String {
        match self {
            Json::Null => "null".into(),
            Json::Bool(b) => format!("boolean {b}"),
            Json::Num(n) => match n {
                Num::U(u) => format!("number {u}"),
                Num::I(i) => format!("number {i}"),
                Num::F(f) => format!("number {f:?}"),
            },
            Json::Str(s) => {
                let shown: String = s.chars().take(40).collect();
                let more = if shown.len() < s.len() { "…" } else { "" };
                format!("string {}{more}", quote(&shown))
            }
            Json::Arr(_) => "an array".into(),
            Json::Obj(_) => "an object".into(),
        }
    }
}

/// `s` as a JSON string literal.
pub(crate) fn quote(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_else(|_| format!("\"{s}\""))
}

/// The path of member `key` of the object at `parent` (`""` is the root):
/// `a.b` for plain keys, `a["odd key"]` otherwise.
pub(crate) fn key_path(parent: &str, key: &str) -> String {
    let plain = !key.is_empty()
        && key
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    match (parent.is_empty(), plain) {
        (true, true) => key.to_string(),
        (false, true) => format!("{parent}.{key}"),
        (_, false) => format!("{parent}[{}]", quote(key)),
    }
}

/// The path of element `i` of the array at `parent`.
pub(crate) fn index_path(parent: &str, i: usize) -> String {
    format!("{parent}[{i}]")
}

/// How parsing failed.
#[derive(Debug)]
pub(crate) enum ParseError {
    /// Malformed JSON; the message has line and column.
    Syntax(String),
    /// A key appears twice in one object.
    Duplicate { path: String, message: String },
}

/// Parses `text` into a [`Json`] tree (document order, duplicates refused).
pub(crate) fn parse(text: &str) -> Result<Json, ParseError> {
    let duplicate = RefCell::new(None);
    let mut de = serde_json::Deserializer::from_str(text);
    let result = Seed {
        at: None,
        duplicate: &duplicate,
    }
    .deserialize(&mut de)
    .and_then(|v| de.end().map(|()| v));
    result.map_err(|e| match duplicate.into_inner() {
        Some(path) => ParseError::Duplicate {
            path,
            message: e.to_string(),
        },
        None => ParseError::Syntax(e.to_string()),
    })
}

/// Where a value sits, as a chain of steps up to the root. Built on the
/// stack while parsing and turned into a string only for an error.
struct Step<'a> {
    parent: Option<&'a Step<'a>>,
    part: Part<'a>,
}

enum Part<'a> {
    Key(&'a str),
    Index(usize),
}

fn render(at: Option<&Step<'_>>) -> String {
    match at {
        None => String::new(),
        Some(step) => {
            let parent = render(step.parent);
            match step.part {
                Part::Key(k) => key_path(&parent, k),
                Part::Index(i) => index_path(&parent, i),
            }
        }
    }
}

struct Seed<'a> {
    at: Option<&'a Step<'a>>,
    duplicate: &'a RefCell<Option<String>>,
}

impl<'de> DeserializeSeed<'de> for Seed<'_> {
    type Value = Json;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Json, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Seed<'_> {
    type Value = Json;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_unit<E>(self) -> Result<Json, E> {
        Ok(Json::Null)
    }

    fn visit_none<E>(self) -> Result<Json, E> {
        Ok(Json::Null)
    }

    fn visit_bool<E>(self, v: bool) -> Result<Json, E> {
        Ok(Json::Bool(v))
    }

    fn visit_u64<E>(self, v: u64) -> Result<Json, E> {
        Ok(Json::Num(Num::U(v)))
    }

    fn visit_i64<E>(self, v: i64) -> Result<Json, E> {
        Ok(Json::Num(Num::I(v)))
    }

    fn visit_f64<E>(self, v: f64) -> Result<Json, E> {
        Ok(Json::Num(Num::F(v)))
    }

    fn visit_str<E>(self, v: &str) -> Result<Json, E> {
        Ok(Json::Str(v.to_string()))
    }

    fn visit_string<E>(self, v: String) -> Result<Json, E> {
        Ok(Json::Str(v))
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Json, A::Error> {
        let mut items = Vec::new();
        loop {
            let step = Step {
                parent: self.at,
                part: Part::Index(items.len()),
            };
            let seed = Seed {
                at: Some(&step),
                duplicate: self.duplicate,
            };
            match seq.next_element_seed(seed)? {
                Some(v) => items.push(v),
                None => return Ok(Json::Arr(items)),
            }
        }
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Json, A::Error> {
        let mut members = Vec::new();
        let mut seen = BTreeSet::new();
        while let Some(key) = map.next_key::<String>()? {
            let step = Step {
                parent: self.at,
                part: Part::Key(&key),
            };
            if seen.contains(&key) {
                *self.duplicate.borrow_mut() = Some(render(Some(&step)));
                return Err(de::Error::custom(format_args!("duplicate field `{key}`")));
            }
            let value = map.next_value_seed(Seed {
                at: Some(&step),
                duplicate: self.duplicate,
            })?;
            seen.insert(key.clone());
            members.push((key, value));
        }
        Ok(Json::Obj(members))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn keeps_order_and_kinds() {
        let j = parse(r#"{"b": 1, "a": [-2, 2.5, "x", null, true]}"#).unwrap();
        let Json::Obj(m) = j else {
            panic!("not an object")
        };
        assert_eq!(m[0].0, "b");
        assert_eq!(m[0].1, Json::Num(Num::U(1)));
        assert_eq!(
            m[1].1,
            Json::Arr(vec![
                Json::Num(Num::I(-2)),
                Json::Num(Num::F(2.5)),
                Json::Str("x".into()),
                Json::Null,
                Json::Bool(true)
            ])
        );
    }

    #[test]
    fn duplicate_key_names_nested_path() {
        let e = parse("{\"a\": [{}, {\"k\": 1,\n \"k\": 2}]}").unwrap_err();
        match e {
            ParseError::Duplicate { path, message } => {
                assert_eq!(path, "a[1].k");
                assert!(message.contains("line 2"), "{message}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn trailing_garbage_is_syntax_error() {
        assert!(matches!(parse("{} x"), Err(ParseError::Syntax(_))));
        assert!(matches!(parse("{\"a\": }"), Err(ParseError::Syntax(m)) if m.contains("column")));
    }

    #[test]
    fn paths() {
        assert_eq!(key_path("", "a"), "a");
        assert_eq!(key_path("a", "b-c_1"), "a.b-c_1");
        assert_eq!(key_path("a", "x.y"), "a[\"x.y\"]");
        assert_eq!(index_path("k", 3), "k[3]");
    }
}
