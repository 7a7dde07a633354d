//! Property-based fuzzing of the scenario reader and its checks: any text, and
//! any mutation of the seed file's values, gives either a checked scenario or one clear
//! error (one line, naming a field), never a panic or a hang.
//!
//! `cargo test` runs a seeded share (a few hundred cases); `make fuzz` sets
//! `VISRHC_FUZZ_CASES` (≥ 100 000) for the large share.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use visrhc_core::scenario::Scenario;

const SEED: &str = include_str!("../../../scenarios/seed.toml");

fn cases(default: u32) -> u32 {
    std::env::var("VISRHC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A deterministic runner: the same cases on every `cargo test`.
fn runner(n: u32) -> TestRunner {
    TestRunner::new_with_rng(
        Config {
            cases: n,
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    )
}

/// The outcome is a checked scenario or a one-line error with a field path.
fn check(text: &str) -> Result<(), TestCaseError> {
    match Scenario::from_toml_str(text) {
        Ok(s) => {
            prop_assert!(s.num_steps() >= 1);
            // A checked scenario writes back to a file that reads the same.
            let again = Scenario::from_toml_str(&s.to_toml_string());
            prop_assert!(again.is_ok(), "{:?}", again.err());
        }
        Err(e) => {
            prop_assert!(!e.path.is_empty(), "no field path: {e}");
            prop_assert!(!e.to_string().contains('\n'), "multi-line: {e}");
            prop_assert!(e.to_string().len() < 600, "too long: {e}");
            prop_assert!(!e.reason.contains("0000000000"), "a long number: {e}");
        }
    }
    Ok(())
}

/// Replacement values: numbers at the edges, wrong types, wrong lengths.
fn value() -> impl Strategy<Value = String> {
    let num = prop_oneof![
        Just(0.0f64),
        Just(-0.0),
        Just(1e308),
        Just(-1e308),
        Just(1e-308),
        Just(f64::MIN_POSITIVE),
        -10.0..10.0f64,
        -1e6..1e6f64,
    ]
    .prop_map(|v| format!("{v:e}"));
    prop_oneof![
        num.clone(),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("true".to_string()),
        Just("\"text\"".to_string()),
        Just("-1".to_string()),
        Just("9223372036854775807".to_string()),
        Just("[]".to_string()),
        Just("{}".to_string()),
        prop::collection::vec(num, 0..8).prop_map(|v| format!("[{}]", v.join(", "))),
    ]
}

/// The seed file with up to three values (right of `=`) replaced, or lines dropped.
fn mutated_seed() -> impl Strategy<Value = String> {
    let lines: Vec<String> = SEED.lines().map(str::to_string).collect();
    let n = lines.len();
    prop::collection::vec((0..n, value(), any::<bool>()), 1..4).prop_map(move |edits| {
        let mut l = lines.clone();
        for (i, v, drop) in edits {
            if let Some((key, _)) = l[i].split_once(" = ") {
                l[i] = if drop {
                    String::new()
                } else {
                    format!("{key} = {v}")
                };
            }
        }
        l.join("\n")
    })
}

#[test]
fn mutated_seed_files_give_a_scenario_or_one_clear_error() {
    runner(cases(300))
        .run(&mutated_seed(), |t| check(&t))
        .unwrap();
}

#[test]
fn arbitrary_text_gives_one_clear_error() {
    let text = prop_oneof![".{0,200}", "[a-z_\\[\\]\\. =0-9\"\n]{0,300}",];
    runner(cases(300)).run(&text, |t| check(&t)).unwrap();
}
