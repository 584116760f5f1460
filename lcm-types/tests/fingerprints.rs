//! Fingerprints against lcm-gen: the oracle file is produced by lcm-gen's own generated code
//! (`tests/fixtures/lcm_gen_fingerprints.sh`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use lcm_types::codegen::TypeSet;
use lcm_types::Message;
use std::collections::BTreeMap;
use std::path::Path;

fn oracle() -> BTreeMap<String, u64> {
    let text = include_str!("fixtures/lcm_gen_fingerprints.txt");
    text.lines()
        .map(|l| {
            let (name, hex) = l.split_once(' ').expect("`name 0x...` lines");
            let v = u64::from_str_radix(hex.trim_start_matches("0x"), 16).expect("hex");
            (name.to_string(), v)
        })
        .collect()
}

fn all_types() -> TypeSet {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = lcm_types::codegen::find_schema_files(root.join("lcm/shoal")).unwrap();
    files.extend(lcm_types::codegen::find_schema_files(root.join("tests/fixtures/lcm")).unwrap());
    TypeSet::from_files(&files).unwrap()
}

#[test]
fn every_type_matches_lcm_gen() {
    let oracle = oracle();
    let ts = all_types();
    assert_eq!(ts.structs().len(), oracle.len(), "oracle covers every type");
    for s in ts.structs() {
        let name = s.full_name();
        let want = oracle
            .get(&name)
            .unwrap_or_else(|| panic!("{name} missing from oracle"));
        assert_eq!(ts.fingerprint(&name), Some(*want), "{name}");
    }
}

#[test]
fn known_values_from_lcm_test_suite() {
    let ts = all_types();
    assert_eq!(
        ts.fingerprint("lcmtest.primitives_t"),
        Some(0x84e6_2b31_229e_6d55)
    );
    assert_eq!(
        ts.fingerprint("lcmtest.multidim_array_t"),
        Some(0x3c02_48e7_bd69_9f76)
    );
    assert_eq!(
        ts.fingerprint("lcmtest.node_t"),
        Some(0x31fe_946c_75d6_e4e7)
    );
    assert_eq!(
        ts.fingerprint("lcmtest2.cross_package_t"),
        Some(0xc9e1_a25f_099e_3eb3)
    );
}

#[test]
fn generated_constants_match_the_oracle() {
    let o = oracle();
    assert_eq!(lcm_types::shoal::Pose::FINGERPRINT, o["shoal.pose_t"]);
    assert_eq!(
        lcm_types::shoal::SimTruth::FINGERPRINT,
        o["shoal.sim_truth_t"]
    );
    assert_eq!(
        lcm_types::shoal::RobotStatus::FINGERPRINT,
        o["shoal.robot_status_t"]
    );
    assert_eq!(
        lcm_types::corpus::lcmtest::Node::FINGERPRINT,
        o["lcmtest.node_t"]
    );
    assert_eq!(
        lcm_types::corpus::tricky::TreeB::FINGERPRINT,
        o["tricky.tree_b_t"]
    );
    assert_eq!(
        lcm_types::corpus::tricky::sub::Leaf::FINGERPRINT,
        o["tricky.sub.leaf_t"]
    );
    assert_eq!(lcm_types::corpus::Nopkg::FINGERPRINT, o["nopkg_t"]);
    assert_eq!(lcm_types::corpus::Nopkg::TYPE_NAME, "nopkg_t");
}
