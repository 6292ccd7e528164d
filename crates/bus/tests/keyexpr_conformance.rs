//! Key-expression matching against Zenoh 1.10's own answers (`tests/data/keyexpr-cases.json`,
//! kept in the repository), plus property tests.

use proptest::prelude::*;
use serde_json::Value;
use umr_bus::KeyExpr;

fn cases() -> Value {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/keyexpr-cases.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "cannot read the key-expression conformance file {} ({e}): it is part of the \
             repository (crates/bus/tests/data/keyexpr-cases.json, Zenoh 1.10's answers); \
             restore it from git",
            path.display()
        )
    });
    serde_json::from_str(&text).expect("keyexpr-cases.json is valid JSON")
}

fn s<'a>(v: &'a Value, field: &str) -> &'a str {
    v[field]
        .as_str()
        .unwrap_or_else(|| panic!("case {v} lacks string `{field}`"))
}

#[test]
fn canonical_forms_agree_with_zenoh() {
    let all = cases();
    let list = all["canonical"].as_array().expect("`canonical` is a list");
    assert!(!list.is_empty());
    for case in list {
        let got = KeyExpr::autocanonize(s(case, "key")).unwrap_or_else(|e| panic!("{case}: {e}"));
        assert_eq!(got.as_str(), s(case, "canonical"), "case {case}");
    }
}

#[test]
fn relations_agree_with_zenoh() {
    let all = cases();
    let list = all["relations"].as_array().expect("`relations` is a list");
    assert_eq!(list.len(), 3000);
    let mut wrong = Vec::new();
    for case in list {
        let a = KeyExpr::autocanonize(s(case, "a")).unwrap_or_else(|e| panic!("{case}: {e}"));
        let b = KeyExpr::autocanonize(s(case, "b")).unwrap_or_else(|e| panic!("{case}: {e}"));
        if a.as_str() != s(case, "a_canon") || b.as_str() != s(case, "b_canon") {
            wrong.push(format!("canonical forms {a} / {b} for {case}"));
        }
        let intersects = case["intersects"].as_bool().expect("intersects is a bool");
        let includes = case["includes"].as_bool().expect("includes is a bool");
        if a.intersects(&b) != intersects {
            wrong.push(format!("intersects({a}, {b}) should be {intersects}"));
        }
        if a.includes(&b) != includes {
            wrong.push(format!("includes({a}, {b}) should be {includes}"));
        }
    }
    assert!(
        wrong.is_empty(),
        "{} disagreements:\n{}",
        wrong.len(),
        wrong.join("\n")
    );
}

#[test]
fn validity_agrees_with_zenoh() {
    let all = cases();
    let list = all["validity"].as_array().expect("`validity` is a list");
    assert!(!list.is_empty());
    for case in list {
        let key = s(case, "key");
        let as_is = case["valid_as_is"].as_bool().unwrap();
        let auto = case["autocanonize_ok"].as_bool().unwrap();
        assert_eq!(KeyExpr::new(key).is_ok(), as_is, "KeyExpr::new({key:?})");
        assert_eq!(
            KeyExpr::autocanonize(key).is_ok(),
            auto,
            "autocanonize({key:?})"
        );
    }
}

// ---- property tests -------------------------------------------------------------------

fn chunk() -> impl Strategy<Value = String> {
    prop_oneof![
        Just("a".to_string()),
        Just("b".to_string()),
        Just("ab".to_string()),
        Just("@v".to_string()),
        Just("*".to_string()),
        Just("**".to_string()),
        Just("a$*".to_string()),
        Just("$*b".to_string()),
        Just("$*".to_string()),
    ]
}

fn keyexpr() -> impl Strategy<Value = KeyExpr> {
    prop::collection::vec(chunk(), 1..5).prop_map(|chunks| {
        KeyExpr::autocanonize(&chunks.join("/")).expect("generated keys are valid")
    })
}

fn concrete() -> impl Strategy<Value = KeyExpr> {
    prop::collection::vec(
        prop_oneof![Just("a"), Just("b"), Just("ab"), Just("@v"), Just("x")],
        1..5,
    )
    .prop_map(|chunks| KeyExpr::new(&chunks.join("/")).unwrap())
}

proptest! {
    #[test]
    fn intersects_is_symmetric(a in keyexpr(), b in keyexpr()) {
        prop_assert_eq!(a.intersects(&b), b.intersects(&a));
    }

    #[test]
    fn includes_implies_intersects(a in keyexpr(), b in keyexpr()) {
        if a.includes(&b) {
            prop_assert!(a.intersects(&b), "{} includes {} but does not intersect it", a, b);
        }
    }

    #[test]
    fn every_expression_includes_itself(a in keyexpr()) {
        prop_assert!(a.includes(&a));
        prop_assert!(a.intersects(&a));
    }

    #[test]
    fn canonical_form_is_a_fixpoint(a in keyexpr()) {
        prop_assert_eq!(KeyExpr::new(a.as_str()).unwrap(), a);
    }

    #[test]
    fn a_key_matching_both_proves_intersection(a in keyexpr(), b in keyexpr(), k in concrete()) {
        if a.includes(&k) && b.includes(&k) {
            prop_assert!(a.intersects(&b), "{} and {} both match {}", a, b, k);
        }
        // For a concrete key, matching is both relations at once.
        prop_assert_eq!(a.includes(&k), a.intersects(&k));
    }

    #[test]
    fn a_key_outside_disproves_inclusion(a in keyexpr(), b in keyexpr(), k in concrete()) {
        if b.includes(&k) && !a.includes(&k) {
            prop_assert!(!a.includes(&b), "{} includes {} yet misses {}", a, b, k);
        }
    }

    #[test]
    fn inclusion_is_transitive(a in keyexpr(), b in keyexpr(), c in keyexpr()) {
        if a.includes(&b) && b.includes(&c) {
            prop_assert!(a.includes(&c));
        }
    }
}
