//! Key expressions: Zenoh's addressing, validated and in canonical form.
//!
//! A key expression is a `/`-separated list of non-empty chunks. `*` stands for exactly one
//! chunk, `**` for zero or more chunks, and `$*` inside a chunk for any (possibly empty) run of
//! characters within that chunk (`robot$*` matches `robot`, `robot1`, `robot_b`). A chunk that
//! starts with `@` is *verbatim*: no wildcard ever matches it, only the identical chunk does —
//! that is what keeps admin spaces such as `@router/**` out of a subscriber's `**`.
//!
//! Every [`KeyExpr`] is valid and canonical (the form Zenoh's `autocanonize` produces), so two
//! expressions that mean the same set of keys are equal strings: `a/**/**` is `a/**`,
//! `a/**/*` is `a/*/**`, `$*$*` is `$*` and a chunk that is only `$*` is `*`.
//! [`KeyExpr::intersects`] and [`KeyExpr::includes`] agree with Zenoh 1.10 on the conformance
//! file `crates/bus/tests/data/keyexpr-cases.json` (see `tests/keyexpr_conformance.rs`).

use std::fmt;
use std::sync::Arc;

/// Longest key expression accepted, in bytes: keys are addresses, not payloads.
pub const MAX_KEY_LEN: usize = 2048;

/// Why a string is not a key expression. Every variant names the key and the spot.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KeyExprError {
    #[error("empty key expression")]
    Empty,
    #[error("key expression `{key}` is {len} bytes long, the limit is {MAX_KEY_LEN}")]
    TooLong { key: String, len: usize },
    #[error("key expression `{key}` has an empty chunk at chunk {index} (leading, trailing or doubled `/`)")]
    EmptyChunk { key: String, index: usize },
    #[error("key expression `{key}`: character {ch:?} is not allowed (chunk `{chunk}`)")]
    ForbiddenChar {
        key: String,
        chunk: String,
        ch: char,
    },
    #[error("key expression `{key}`: `*` must be a whole chunk (`*` or `**`) or part of `$*`, not `{chunk}`")]
    StrayStar { key: String, chunk: String },
    #[error("key expression `{key}`: `$` must be followed by `*` (in chunk `{chunk}`)")]
    StrayDollar { key: String, chunk: String },
    #[error("key expression `{key}`: verbatim chunk `{chunk}` (starting with `@`) cannot hold wildcards")]
    WildVerbatim { key: String, chunk: String },
    #[error("key expression `{key}` is not canonical; its canonical form is `{canonical}`")]
    NotCanonical { key: String, canonical: String },
    #[error("`{key}` is a key expression with wildcards where a concrete key is needed")]
    NotConcrete { key: String },
}

/// A valid, canonical key expression. Cheap to clone.
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct KeyExpr(Arc<str>);

impl KeyExpr {
    /// Accepts `s` only if it is valid and already canonical.
    pub fn new(s: &str) -> Result<KeyExpr, KeyExprError> {
        let canonical = canonize(s)?;
        if canonical != s {
            return Err(KeyExprError::NotCanonical {
                key: s.to_string(),
                canonical,
            });
        }
        Ok(KeyExpr(canonical.into()))
    }

    /// Accepts any valid key expression and returns its canonical form.
    pub fn autocanonize(s: &str) -> Result<KeyExpr, KeyExprError> {
        Ok(KeyExpr(canonize(s)?.into()))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The chunks between the `/`s.
    pub fn chunks(&self) -> impl Iterator<Item = &str> {
        self.0.split('/')
    }

    /// Whether this names exactly one key (no `*`, `**` or `$*`).
    pub fn is_concrete(&self) -> bool {
        !self.0.contains('*')
    }

    /// Whether some key is matched by both expressions.
    pub fn intersects(&self, other: &KeyExpr) -> bool {
        let a: Vec<&str> = self.chunks().collect();
        let b: Vec<&str> = other.chunks().collect();
        Relation::new(&a, &b, chunk_intersects, true).solve()
    }

    /// Whether every key matched by `other` is matched by `self`.
    pub fn includes(&self, other: &KeyExpr) -> bool {
        let a: Vec<&str> = self.chunks().collect();
        let b: Vec<&str> = other.chunks().collect();
        Relation::new(&a, &b, chunk_includes, false).solve()
    }

    /// `self/suffix`, validated.
    pub fn join(&self, suffix: &str) -> Result<KeyExpr, KeyExprError> {
        KeyExpr::autocanonize(&format!("{}/{suffix}", self.0))
    }
}

impl fmt::Display for KeyExpr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl fmt::Debug for KeyExpr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "KeyExpr({:?})", &*self.0)
    }
}

impl AsRef<str> for KeyExpr {
    fn as_ref(&self) -> &str {
        &self.0
    }
}

impl std::str::FromStr for KeyExpr {
    type Err = KeyExprError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        KeyExpr::autocanonize(s)
    }
}

/// Anything the session API accepts where a key expression is expected. Strings are
/// autocanonized (so `a/**/**` works and means `a/**`), as Zenoh's `autocanonize` would.
pub trait IntoKeyExpr {
    fn into_key_expr(self) -> Result<KeyExpr, KeyExprError>;
}

impl IntoKeyExpr for KeyExpr {
    fn into_key_expr(self) -> Result<KeyExpr, KeyExprError> {
        Ok(self)
    }
}
impl IntoKeyExpr for &KeyExpr {
    fn into_key_expr(self) -> Result<KeyExpr, KeyExprError> {
        Ok(self.clone())
    }
}
impl IntoKeyExpr for &str {
    fn into_key_expr(self) -> Result<KeyExpr, KeyExprError> {
        KeyExpr::autocanonize(self)
    }
}
impl IntoKeyExpr for String {
    fn into_key_expr(self) -> Result<KeyExpr, KeyExprError> {
        KeyExpr::autocanonize(&self)
    }
}
impl IntoKeyExpr for &String {
    fn into_key_expr(self) -> Result<KeyExpr, KeyExprError> {
        KeyExpr::autocanonize(self)
    }
}

/// Validates `s` and returns its canonical form.
pub fn canonize(s: &str) -> Result<String, KeyExprError> {
    if s.is_empty() {
        return Err(KeyExprError::Empty);
    }
    if s.len() > MAX_KEY_LEN {
        return Err(KeyExprError::TooLong {
            key: s.chars().take(64).collect::<String>() + "…",
            len: s.len(),
        });
    }
    let mut out: Vec<String> = Vec::new();
    // Wildcard chunks are gathered as a run and emitted as `*`… then one `**` if the run held
    // any: that is the fixpoint of Zenoh's rewrites `**/**` → `**` and `**/*` → `*/**`.
    let mut stars = 0usize;
    let mut double = false;
    let flush = |out: &mut Vec<String>, stars: &mut usize, double: &mut bool| {
        for _ in 0..*stars {
            out.push("*".to_string());
        }
        if *double {
            out.push("**".to_string());
        }
        *stars = 0;
        *double = false;
    };
    for (index, chunk) in s.split('/').enumerate() {
        let chunk = canonize_chunk(s, index, chunk)?;
        match chunk.as_str() {
            "*" => stars += 1,
            "**" => double = true,
            _ => {
                flush(&mut out, &mut stars, &mut double);
                out.push(chunk);
            }
        }
    }
    flush(&mut out, &mut stars, &mut double);
    Ok(out.join("/"))
}

fn canonize_chunk(key: &str, index: usize, chunk: &str) -> Result<String, KeyExprError> {
    if chunk.is_empty() {
        return Err(KeyExprError::EmptyChunk {
            key: key.to_string(),
            index,
        });
    }
    if chunk == "*" || chunk == "**" {
        return Ok(chunk.to_string());
    }
    let verbatim = chunk.starts_with('@');
    let mut out = String::with_capacity(chunk.len());
    let mut chars = chunk.chars().peekable();
    while let Some(ch) = chars.next() {
        match ch {
            '#' | '?' => {
                return Err(KeyExprError::ForbiddenChar {
                    key: key.to_string(),
                    chunk: chunk.to_string(),
                    ch,
                })
            }
            c if c.is_control() => {
                return Err(KeyExprError::ForbiddenChar {
                    key: key.to_string(),
                    chunk: chunk.to_string(),
                    ch: c,
                })
            }
            '*' => {
                return Err(KeyExprError::StrayStar {
                    key: key.to_string(),
                    chunk: chunk.to_string(),
                })
            }
            '$' => {
                if chars.next() != Some('*') {
                    return Err(KeyExprError::StrayDollar {
                        key: key.to_string(),
                        chunk: chunk.to_string(),
                    });
                }
                if verbatim {
                    return Err(KeyExprError::WildVerbatim {
                        key: key.to_string(),
                        chunk: chunk.to_string(),
                    });
                }
                if !out.ends_with("$*") {
                    out.push_str("$*");
                }
            }
            c => out.push(c),
        }
    }
    if out == "$*" {
        out = "*".to_string();
    }
    Ok(out)
}

/// The matching of two chunk lists, where `**` spans zero or more non-verbatim chunks.
/// `symmetric` is true for intersection (either side's `**` may absorb the other's chunks) and
/// false for inclusion (only the including side's `**` may).
struct Relation<'a> {
    a: &'a [&'a str],
    b: &'a [&'a str],
    chunk: fn(&str, &str) -> bool,
    symmetric: bool,
    // 0 = unknown, 1 = false, 2 = true; indexed by (i, j).
    memo: Vec<u8>,
}

impl<'a> Relation<'a> {
    fn new(
        a: &'a [&'a str],
        b: &'a [&'a str],
        chunk: fn(&str, &str) -> bool,
        symmetric: bool,
    ) -> Self {
        Relation {
            a,
            b,
            chunk,
            symmetric,
            memo: vec![0; (a.len() + 1) * (b.len() + 1)],
        }
    }

    fn solve(&mut self) -> bool {
        self.at(0, 0)
    }

    fn at(&mut self, i: usize, j: usize) -> bool {
        let slot = i * (self.b.len() + 1) + j;
        if self.memo[slot] != 0 {
            return self.memo[slot] == 2;
        }
        let r = self.compute(i, j);
        self.memo[slot] = if r { 2 } else { 1 };
        r
    }

    fn compute(&mut self, i: usize, j: usize) -> bool {
        let (a, b) = (self.a, self.b);
        match (a.get(i), b.get(j)) {
            (None, None) => true,
            (Some(&"**"), _) => {
                // `**` matches nothing more, or absorbs b's next (non-verbatim) chunk.
                self.at(i + 1, j) || (j < b.len() && !is_verbatim(b[j]) && self.at(i, j + 1))
            }
            (_, Some(&"**")) if self.symmetric => {
                self.at(i, j + 1) || (i < a.len() && !is_verbatim(a[i]) && self.at(i + 1, j))
            }
            (None, Some(_)) | (Some(_), None) => false,
            (Some(x), Some(y)) => (self.chunk)(x, y) && self.at(i + 1, j + 1),
        }
    }
}

fn is_verbatim(chunk: &str) -> bool {
    chunk.starts_with('@')
}

/// Whether two single chunks (neither `**`) match a common chunk.
fn chunk_intersects(a: &str, b: &str) -> bool {
    if a == b {
        return true;
    }
    if is_verbatim(a) || is_verbatim(b) || a == "**" || b == "**" {
        return false;
    }
    if a == "*" || b == "*" {
        return true;
    }
    match (a.contains("$*"), b.contains("$*")) {
        (false, false) => false,
        (true, false) => glob_matches(a, b.as_bytes()),
        (false, true) => glob_matches(b, a.as_bytes()),
        (true, true) => {
            // Two star patterns meet iff their literal heads are prefix-compatible and their
            // literal tails are suffix-compatible: the middles can always be laid side by side.
            let (ah, at) = head_tail(a);
            let (bh, bt) = head_tail(b);
            (ah.starts_with(bh) || bh.starts_with(ah)) && (at.ends_with(bt) || bt.ends_with(at))
        }
    }
}

/// Whether every chunk matched by `b` is matched by `a` (neither is `**`).
fn chunk_includes(a: &str, b: &str) -> bool {
    if a == b {
        return true;
    }
    if is_verbatim(a) || is_verbatim(b) || a == "**" || b == "**" {
        return false;
    }
    if a == "*" {
        return true;
    }
    if b == "*" || !a.contains("$*") {
        return false;
    }
    // a's stars must absorb b's stars: replace each `$*` of b by a byte no key holds (control
    // characters are refused), which no literal run of `a` can match.
    let opaque: Vec<u8> = b.replace("$*", "\0").into_bytes();
    glob_matches(a, &opaque)
}

fn head_tail(pattern: &str) -> (&str, &str) {
    let head = pattern.split("$*").next().unwrap_or("");
    let tail = pattern.rsplit("$*").next().unwrap_or("");
    (head, tail)
}

/// Whether the literal `s` matches `pattern` (whose only wildcard is `$*`).
fn glob_matches(pattern: &str, s: &[u8]) -> bool {
    let parts: Vec<&[u8]> = pattern.split("$*").map(str::as_bytes).collect();
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if parts.len() == 1 {
        return first == s;
    }
    if s.len() < first.len() + last.len() || !s.starts_with(first) || !s.ends_with(last) {
        return false;
    }
    // Middle runs, leftmost-first, between the head and the tail: greedy is optimal for `*`-only
    // patterns.
    let mut rest = &s[first.len()..s.len() - last.len()];
    for part in &parts[1..parts.len() - 1] {
        if part.is_empty() {
            continue;
        }
        match rest.windows(part.len()).position(|w| w == *part) {
            Some(at) => rest = &rest[at + part.len()..],
            None => return false,
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ke(s: &str) -> KeyExpr {
        KeyExpr::autocanonize(s).unwrap()
    }

    #[test]
    fn canonical_forms() {
        for (input, canonical) in [
            ("a/**/**/b", "a/**/b"),
            ("a/**/*/b", "a/*/**/b"),
            ("**/*/**", "*/**"),
            ("*/**/*", "*/*/**"),
            ("a/$*", "a/*"),
            ("a/b$*$*c", "a/b$*c"),
            ("umr/robot/cobot2/state", "umr/robot/cobot2/state"),
        ] {
            assert_eq!(ke(input).as_str(), canonical, "{input}");
        }
        assert!(matches!(
            KeyExpr::new("a/**/**"),
            Err(KeyExprError::NotCanonical { canonical, .. }) if canonical == "a/**"
        ));
    }

    #[test]
    fn invalid_keys_name_the_problem() {
        type Check = fn(&KeyExprError) -> bool;
        let cases: [(&str, Check); 7] = [
            ("", |e| matches!(e, KeyExprError::Empty)),
            ("a//b", |e| {
                matches!(e, KeyExprError::EmptyChunk { index: 1, .. })
            }),
            ("a/b*", |e| matches!(e, KeyExprError::StrayStar { .. })),
            ("a/$x", |e| matches!(e, KeyExprError::StrayDollar { .. })),
            ("a/#", |e| {
                matches!(e, KeyExprError::ForbiddenChar { ch: '#', .. })
            }),
            ("@a$*", |e| matches!(e, KeyExprError::WildVerbatim { .. })),
            ("a/\u{1}", |e| {
                matches!(e, KeyExprError::ForbiddenChar { .. })
            }),
        ];
        for (key, check) in cases {
            let err = KeyExpr::autocanonize(key).unwrap_err();
            assert!(check(&err), "{key:?} gave {err:?}");
            if !key.is_empty() {
                assert!(err.to_string().contains(key), "{err} does not name {key:?}");
            }
        }
        let long = "a".repeat(MAX_KEY_LEN + 1);
        assert!(matches!(
            KeyExpr::autocanonize(&long),
            Err(KeyExprError::TooLong { .. })
        ));
    }

    #[test]
    fn wildcards_do_not_cross_verbatim_chunks() {
        assert!(!ke("**").intersects(&ke("@router/keys")));
        assert!(!ke("*/keys").intersects(&ke("@router/keys")));
        assert!(ke("@router/**").intersects(&ke("@router/keys")));
        assert!(ke("@router/**").includes(&ke("@router/keys/x")));
        assert!(!ke("umr/**").includes(&ke("umr/@x")));
    }

    #[test]
    fn sub_chunk_wildcards() {
        assert!(ke("robot$*").intersects(&ke("robot")));
        assert!(ke("robot$*").intersects(&ke("robot12")));
        assert!(!ke("robot$*").intersects(&ke("rob")));
        assert!(ke("a$*").intersects(&ke("$*b")));
        assert!(!ke("a$*x").intersects(&ke("b$*")));
        assert!(ke("a$*").includes(&ke("ab$*")));
        assert!(!ke("ab$*").includes(&ke("a$*")));
        assert!(ke("a$*b$*c").includes(&ke("axbyc")));
        assert!(!ke("a$*b$*c").includes(&ke("axc")));
    }

    #[test]
    fn double_star_matches_zero_or_more() {
        assert!(ke("a/**").intersects(&ke("a")));
        assert!(ke("a/**/b").includes(&ke("a/b")));
        assert!(ke("a/**/b").includes(&ke("a/x/y/b")));
        assert!(!ke("a/*/b").includes(&ke("a/b")));
        assert!(ke("**").includes(&ke("a/**")));
        assert!(!ke("a/**").includes(&ke("**")));
    }
}
