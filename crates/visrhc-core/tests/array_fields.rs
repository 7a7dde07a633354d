//! The property test of the typed array reader, generated from the schema's types: for
//! every fixed-length array field of every shipped scenario (`exact::array_fields`, which
//! asks the types, not a list kept here), a list too long, one too short, a bool, a NaN
//! and a string each give the one-line error naming that field.
//!
//! `cargo test` runs a seeded share; `make fuzz` sets `VISRHC_FUZZ_CASES` for more.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use visrhc_core::scenario::exact::{array_fields, ArrayField};
use visrhc_core::scenario::Scenario;

fn cases(default: u32) -> u32 {
    std::env::var("VISRHC_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The shipped scenarios, by name.
fn shipped() -> Vec<(String, String)> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios");
    let mut out: Vec<(String, String)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| {
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&p).unwrap())
        })
        // A MuJoCo scenario (a `[plant]` table) is completed by the Python package, its pixel
        // camera taken from the compiled model, before the core reads it.
        .filter(|(_, text)| !text.parse::<toml::Table>().unwrap().contains_key("plant"))
        .collect();
    out.sort();
    out
}

/// Every scenario's spec as it is read (the defaults filled in) and its array fields.
fn fields() -> Vec<(String, toml::Value, Vec<ArrayField>)> {
    shipped()
        .into_iter()
        .map(|(name, text)| {
            let s = Scenario::from_toml_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
            let json = serde_json::to_value(&s.spec).unwrap();
            let fields = array_fields(&json);
            (name, toml::Value::try_from(&json).unwrap(), fields)
        })
        .collect()
}

/// The value at `path` (`a.b[2].c`) of `v`.
fn at<'a>(v: &'a mut toml::Value, path: &str) -> &'a mut toml::Value {
    let mut v = v;
    for part in path.split('.') {
        let (key, idx) = match part.split_once('[') {
            Some((k, rest)) => (
                k,
                Some(rest.trim_end_matches(']').parse::<usize>().unwrap()),
            ),
            None => (part, None),
        };
        v = v.get_mut(key).unwrap();
        if let Some(i) = idx {
            v = v.get_mut(i).unwrap();
        }
    }
    v
}

/// A bad value for a field of `len` entries, the path suffix its error names and a
/// piece its reason contains.
#[derive(Debug, Clone)]
enum Bad {
    Long(usize),
    Short(usize),
    Bool,
    BoolEntry(usize),
    NanEntry(usize),
    Inf,
    Text,
    TextEntry(usize),
}

fn bad(len: usize) -> impl Strategy<Value = Bad> {
    prop_oneof![
        (1..5usize).prop_map(Bad::Long),
        (0..len).prop_map(Bad::Short),
        Just(Bad::Bool),
        (0..len).prop_map(Bad::BoolEntry),
        (0..len).prop_map(Bad::NanEntry),
        Just(Bad::Inf),
        Just(Bad::Text),
        (0..len).prop_map(Bad::TextEntry),
    ]
}

fn list(n: usize) -> toml::Value {
    toml::Value::Array((0..n).map(|i| toml::Value::Float(0.1 * i as f64)).collect())
}

fn with_entry(len: usize, i: usize, v: toml::Value) -> toml::Value {
    let mut l = list(len);
    l.as_array_mut().unwrap()[i] = v;
    l
}

#[test]
fn the_array_fields_come_from_the_types() {
    let all = fields();
    let paths = |name: &str| -> Vec<(String, usize)> {
        all.iter()
            .find(|(n, _, _)| n == name)
            .unwrap()
            .2
            .iter()
            .map(|f| (f.path.clone(), f.len))
            .collect()
    };
    // Fields the reader is known to take as fixed-length lists, found by the probe.
    let ur5e = paths("ur5e_seed");
    for (p, n) in [
        ("robot.hand_eye.position", 3),
        ("robot.hand_eye.rotation_vector", 3),
        ("robot.target_in_base.position", 3),
        ("robot.target_in_base.rotation_vector", 3),
        ("initial.position", 3),
        ("goal.rotation_vector", 3),
        ("target.points[0]", 3),
    ] {
        assert!(
            ur5e.contains(&(p.to_string(), n)),
            "{p} not found: {ur5e:?}"
        );
    }
    let seed = paths("seed");
    assert!(seed.contains(&("camera.fov_x".to_string(), 2)));
    assert!(seed.contains(&("cost.r".to_string(), 12)));
    // A plain number or a variable-length list is not one of them.
    assert!(!seed
        .iter()
        .any(|(p, _)| p == "camera.focal_length" || p == "simulation.period"));
    assert!(!paths("panda_seed")
        .iter()
        .any(|(p, _)| p.starts_with("robot.ik_seed")));
}

#[test]
fn every_array_field_refuses_a_wrong_length_a_bool_a_nan_and_a_string() {
    let all = fields();
    let mut rng = TestRunner::new_with_rng(
        Config {
            cases: cases(16),
            failure_persistence: None,
            ..Config::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[11; 32]),
    );
    let mut tried = 0usize;
    for (name, spec, fields) in &all {
        for f in fields {
            rng.run(&bad(f.len), |b| {
                let mut v = spec.clone();
                let (value, suffix, reason) = match b {
                    Bad::Long(k) => (
                        list(f.len + k),
                        String::new(),
                        format!("must have exactly {} numbers, got {}", f.len, f.len + k),
                    ),
                    Bad::Short(k) => (
                        list(k),
                        String::new(),
                        format!("must have exactly {} numbers, got {k}", f.len),
                    ),
                    Bad::Bool => (toml::Value::Boolean(true), String::new(), "true".into()),
                    Bad::BoolEntry(i) => (
                        with_entry(f.len, i, toml::Value::Boolean(false)),
                        format!("[{i}]"),
                        "must be a finite number, got false".into(),
                    ),
                    Bad::NanEntry(i) => (
                        with_entry(f.len, i, toml::Value::Float(f64::NAN)),
                        format!("[{i}]"),
                        "must be a finite number, got NaN".into(),
                    ),
                    // One number standing for all of them is refused the same way.
                    Bad::Inf if f.scalar_ok => (
                        toml::Value::Float(f64::INFINITY),
                        String::new(),
                        "must be a finite number, got inf".into(),
                    ),
                    Bad::Inf => (
                        toml::Value::Float(f64::INFINITY),
                        String::new(),
                        format!("a list of exactly {} numbers", f.len),
                    ),
                    Bad::Text => (
                        toml::Value::String("0.1".into()),
                        String::new(),
                        "string".into(),
                    ),
                    Bad::TextEntry(i) => (
                        with_entry(f.len, i, toml::Value::String("1".into())),
                        format!("[{i}]"),
                        "must be a finite number, got string".into(),
                    ),
                };
                *at(&mut v, &f.path) = value;
                let text = toml::to_string(&v).unwrap();
                let e = match Scenario::from_toml_str(&text) {
                    Ok(_) => {
                        return Err(TestCaseError::fail(format!("{name}: {} accepted", f.path)))
                    }
                    Err(e) => e,
                };
                let want = format!("{}{suffix}", f.path);
                prop_assert_eq!(&e.path, &want, "{}: {}", name, e);
                prop_assert!(
                    e.reason.contains(&reason),
                    "{}: {} (want {:?})",
                    name,
                    e,
                    reason
                );
                prop_assert!(!e.to_string().contains('\n'), "multi-line: {}", e);
                Ok(())
            })
            .unwrap();
            tried += 1;
        }
    }
    assert!(
        tried >= 50,
        "only {tried} array fields over the shipped scenarios"
    );
}
