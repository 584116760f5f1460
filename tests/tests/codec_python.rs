//! Bytes of shoal's LCM codec against the Python classes `lcm-gen --python` emits, in both
//! directions, for every shoal and corpus type (property tests).
//!
//! Per random value (JSON, see `codec_support`): the dynamic codec encodes it; the generated
//! Rust type decodes those bytes and encodes itself again, which must give the same bytes; one
//! long-lived Python process (`tests/py/roundtrip.py`) builds the same message from the JSON
//! and encodes it, which must give the same bytes again, and decodes the Rust bytes, which
//! must give back the input (floats compared bit for bit, NaN-aware). Finally the
//! Python-encoded bytes are decoded by the generated type and by the dynamic codec.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod codec_support;

use std::cell::RefCell;

use codec_support::{same_value, scaled_cases, value_strategy, PyPeer, TestSet};
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};

/// Cases per type (fewer for big types, see `scaled_cases`): enough to hit every special
/// value of every member a few times while the file stays well under a minute in debug.
const CASES: u32 = 128;

fn check_type(set: &TestSet, py: &RefCell<PyPeer>, name: &str) {
    let generated = set.generated(name);
    let strategy = value_strategy(&set.types, name);
    let config = Config {
        cases: scaled_cases(&set.types, name, CASES, 32.0, 16),
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    let result = runner.run(&strategy, |value| {
        let fail = |what: String| TestCaseError::fail(format!("{name}: {what}\nvalue: {value}"));

        // Rust encodes: dynamic codec, then the generated type re-encodes its decoding.
        let rust = set
            .registry
            .encode(name, &value)
            .map_err(|e| fail(format!("dynamic encode failed: {e}")))?;
        let generated_bytes = (generated.reencode)(&rust)
            .map_err(|e| fail(format!("generated decode of dynamic bytes failed: {e}")))?;
        if generated_bytes != rust {
            return Err(fail(format!(
                "generated re-encoding differs from the dynamic encoding\n dynamic:   {}\n generated: {}",
                codec_support::to_hex(&rust),
                codec_support::to_hex(&generated_bytes)
            )));
        }

        // Python encodes the same JSON and decodes the Rust bytes.
        let check = py
            .borrow_mut()
            .check(name, &value, &rust)
            .map_err(&fail)?;
        if check.encoded != rust {
            return Err(fail(format!(
                "Python bytes differ from Rust bytes\n rust:   {}\n python: {}",
                codec_support::to_hex(&rust),
                codec_support::to_hex(&check.encoded)
            )));
        }
        if check.trailing != 0 {
            return Err(fail(format!("Python left {} bytes unread", check.trailing)));
        }
        same_value(&value, &check.decoded)
            .map_err(|e| fail(format!("Python decoded the Rust bytes differently: {e}")))?;

        // Rust decodes the Python bytes.
        let (found, decoded) = set
            .registry
            .decode(&check.encoded)
            .map_err(|e| fail(format!("dynamic decode of Python bytes failed: {e}")))?;
        if found != name {
            return Err(fail(format!("dynamic decode found type {found}")));
        }
        same_value(&value, &decoded)
            .map_err(|e| fail(format!("dynamic decode of Python bytes differs: {e}")))?;
        let again = (generated.reencode)(&check.encoded)
            .map_err(|e| fail(format!("generated decode of Python bytes failed: {e}")))?;
        if again != check.encoded {
            return Err(fail("generated decode/encode of Python bytes changed them".into()));
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
}

fn check_all(set: &TestSet) {
    let py = RefCell::new(PyPeer::start(&set.schemas, &[&set.types]));
    for name in &set.names {
        check_type(set, &py, name);
    }
}

#[test]
fn shoal_types_round_trip_through_python() {
    check_all(&TestSet::shoal());
}

#[test]
fn corpus_types_round_trip_through_python() {
    check_all(&TestSet::corpus());
}

/// A deliberately wrong expectation must fail: guards against a comparison that accepts all.
#[test]
fn comparison_catches_sign_of_zero_and_nan() {
    use serde_json::json;
    assert!(same_value(&json!({"x": -0.0}), &json!({"x": 0.0})).is_err());
    assert!(same_value(&json!({"x": 1}), &json!({"x": 1.0})).is_err());
    assert!(same_value(&json!(["NaN"]), &json!(["NaN"])).is_ok());
    assert!(same_value(&json!([1.5, 2]), &json!([1.5, 2])).is_ok());
    assert!(same_value(&json!({"a": [1]}), &json!({"a": [1, 2]})).is_err());
}
