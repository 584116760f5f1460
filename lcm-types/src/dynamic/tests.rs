use super::*;
use crate::shoal::{Pose, RobotTruth, SimTruth};
use crate::Message;
use serde_json::json;

fn truth() -> SimTruth {
    SimTruth {
        utime: 7,
        num_robots: 3,
        robots: (0..3)
            .map(|i| RobotTruth {
                robot_id: i,
                heading_rad: f64::from(i) * 0.5,
                propulsion_failed: i == 1,
                ..RobotTruth::default()
            })
            .collect(),
        current_in_world_m_s: [0.25, -0.5],
        ..SimTruth::default()
    }
}

fn encode_err(reg: &TypeRegistry, ty: &str, v: &Value) -> String {
    reg.encode(ty, v).unwrap_err().to_string()
}

#[test]
fn shoal_registry_knows_every_type() {
    let reg = TypeRegistry::shoal();
    assert_eq!(reg.type_names().len(), 16);
    assert!(reg.type_names().contains(&"shoal.pose_t"));
    assert_eq!(reg.by_name("shoal.pose_t").unwrap().name, "pose_t");
    assert_eq!(
        reg.by_fingerprint(Pose::FINGERPRINT).unwrap().full_name(),
        "shoal.pose_t"
    );
    assert!(reg.by_fingerprint(1).is_none());
}

#[test]
fn decodes_generated_bytes_in_schema_order() {
    let reg = TypeRegistry::shoal();
    let bytes = truth().encode().unwrap();
    let (name, v) = reg.decode(&bytes).unwrap();
    assert_eq!(name, "shoal.sim_truth_t");
    let text = v.to_string();
    assert!(
        text.starts_with(r#"{"utime":7,"num_robots":3,"robots":[{"robot_id":0,"position_in_world_m":[0.0,0.0,0.0],"#),
        "{text}"
    );
    assert_eq!(v["robots"][1]["propulsion_failed"], json!(true));
    assert_eq!(v["current_in_world_m_s"], json!([0.25, -0.5]));
    // And back: the same bytes as the generated encoder.
    assert_eq!(reg.encode("shoal.sim_truth_t", &v).unwrap(), bytes);
    assert_eq!(reg.decode_as("shoal.sim_truth_t", &bytes).unwrap(), v);
}

#[test]
fn encode_errors_carry_json_paths() {
    let reg = TypeRegistry::shoal();
    let good = reg.decode(&truth().encode().unwrap()).unwrap().1;

    let mut v = good.clone();
    v["robots"][2]["heading_rad"] = json!("x");
    assert_eq!(
        encode_err(&reg, "shoal.sim_truth_t", &v),
        "robots[2].heading_rad: expected a number (or \"NaN\", \"Infinity\", \"-Infinity\"), found \"x\""
    );

    let mut v = good.clone();
    v.as_object_mut().unwrap().remove("utime");
    assert_eq!(
        encode_err(&reg, "shoal.sim_truth_t", &v),
        "utime: missing member of shoal.sim_truth_t"
    );

    let mut v = good.clone();
    v["current_in_world_m_s"] = json!([1.0]);
    assert_eq!(
        encode_err(&reg, "shoal.sim_truth_t", &v),
        "current_in_world_m_s: expected an array of 2 elements, found 1"
    );

    let mut v = good.clone();
    v["num_robots"] = json!(2);
    assert_eq!(
        encode_err(&reg, "shoal.sim_truth_t", &v),
        "robots: has 3 elements but its length member `num_robots` says 2"
    );

    let mut v = good.clone();
    v["num_robots"] = json!(-1);
    assert_eq!(
        encode_err(&reg, "shoal.sim_truth_t", &v),
        "robots: length member `num_robots` is negative (-1)"
    );

    let mut v = good.clone();
    v["robots"][0]["extra"] = json!(1);
    assert_eq!(
        encode_err(&reg, "shoal.sim_truth_t", &v),
        "robots[0]: unknown member `extra` for shoal.robot_truth_t"
    );

    let mut v = good.clone();
    v["robots"][1]["propulsion_failed"] = json!(1);
    assert_eq!(
        encode_err(&reg, "shoal.sim_truth_t", &v),
        "robots[1].propulsion_failed: expected true or false, found 1"
    );

    let mut v = good;
    v["robots"] = json!({});
    assert_eq!(
        encode_err(&reg, "shoal.sim_truth_t", &v),
        "robots: expected an array, found an object"
    );
    assert_eq!(
        encode_err(&reg, "shoal.sim_truth_t", &json!([])),
        "(top level): expected an object (shoal.sim_truth_t), found an array of 0 elements"
    );
}

#[test]
fn integer_ranges_bytes_strings_and_floats() {
    let mut reg = TypeRegistry::new();
    reg.add_source(
        "t.lcm",
        "package t; struct x_t { int8_t a; int64_t b; byte c; float f; double d; string s; }",
    )
    .unwrap();
    let v = |a: Value, b: Value, c: Value, f: Value, d: Value, s: Value| json!({"a": a, "b": b, "c": c, "f": f, "d": d, "s": s});
    let ok = v(
        json!(-128),
        json!(i64::MIN),
        json!(255),
        json!("Infinity"),
        json!("NaN"),
        json!("héllo"),
    );
    let bytes = reg.encode("t.x_t", &ok).unwrap();
    assert_eq!(reg.decode_as("t.x_t", &bytes).unwrap(), ok);
    let big = v(
        json!(127),
        json!(i64::MAX),
        json!(0),
        json!(-1.5),
        json!("-Infinity"),
        json!(""),
    );
    let bytes = reg.encode("t.x_t", &big).unwrap();
    assert_eq!(reg.decode_as("t.x_t", &bytes).unwrap(), big);
    // Integral floats are accepted as integers.
    let integral = v(
        json!(3.0),
        json!(0),
        json!(0),
        json!(0),
        json!(0),
        json!(""),
    );
    assert_eq!(
        reg.decode_as("t.x_t", &reg.encode("t.x_t", &integral).unwrap())
            .unwrap()["a"],
        json!(3)
    );

    let bad = |a, b, c, f, s| encode_err(&reg, "t.x_t", &v(a, b, c, f, json!(0), s));
    assert_eq!(
        bad(json!(128), json!(0), json!(0), json!(0), json!("")),
        "a: 128 is out of range for int8_t (-128..=127)"
    );
    assert_eq!(
        bad(json!(0), json!(u64::MAX), json!(0), json!(0), json!("")),
        "b: 18446744073709551615 is out of range for int64_t (-9223372036854775808..=9223372036854775807)"
    );
    assert_eq!(
        bad(json!(0.5), json!(0), json!(0), json!(0), json!("")),
        "a: expected an integer, found 0.5"
    );
    assert_eq!(
        bad(json!(0), json!(0), json!(256), json!(0), json!("")),
        "c: 256 is out of range for byte (0..=255)"
    );
    assert_eq!(
        bad(json!(0), json!(0), json!(0), json!(1e39), json!("")),
        "f: 1e+39 is out of range for float"
    );
    assert_eq!(
        bad(json!(0), json!(0), json!(0), json!(0), json!("a\u{0}b")),
        "s: string contains a NUL byte"
    );
    assert_eq!(
        bad(json!(0), json!(0), json!(0), json!(0), json!(5)),
        "s: expected a string, found 5"
    );
}

#[test]
fn byte_and_multidim_arrays_nest_like_the_schema() {
    let mut reg = TypeRegistry::new();
    reg.add_source(
        "t.lcm",
        "package t; struct m_t { int8_t n; byte raw[n]; int16_t g[2][n]; double w[n][2]; }",
    )
    .unwrap();
    let v = json!({"n": 2, "raw": [0, 255], "g": [[1, 2], [3, 4]], "w": [[0.5, 1.5], [2.5, 3.5]]});
    let bytes = reg.encode("t.m_t", &v).unwrap();
    assert_eq!(bytes.len(), 8 + 1 + 2 + 8 + 32);
    assert_eq!(&bytes[9..11], &[0, 255]);
    assert_eq!(reg.decode_as("t.m_t", &bytes).unwrap(), v);
    let wrong = json!({"n": 2, "raw": [0, 255], "g": [[1, 2], [3]], "w": [[0.5, 1.5], [2.5, 3.5]]});
    assert_eq!(
        encode_err(&reg, "t.m_t", &wrong),
        "g[1]: has 1 elements but its length member `n` says 2"
    );
}

#[test]
fn decode_errors_mirror_decode_error() {
    let reg = TypeRegistry::shoal();
    let bytes = truth().encode().unwrap();
    assert_eq!(
        reg.decode(&bytes[..4]),
        Err(Error::Decode(DecodeError::Truncated {
            offset: 0,
            needed: 8,
            available: 4
        }))
    );
    assert_eq!(reg.decode(&[0u8; 8]), Err(Error::UnknownFingerprint(0)));
    assert_eq!(
        reg.decode_as("shoal.pose_t", &bytes),
        Err(Error::Decode(DecodeError::WrongFingerprint {
            type_name: "shoal.pose_t",
            expected: Pose::FINGERPRINT,
            found: SimTruth::FINGERPRINT
        }))
    );
    assert_eq!(
        reg.decode(&bytes[..bytes.len() - 1]),
        Err(Error::Decode(
            SimTruth::decode(&bytes[..bytes.len() - 1]).unwrap_err()
        ))
    );
    let mut extra = bytes.clone();
    extra.push(9);
    assert!(matches!(
        reg.decode(&extra),
        Err(Error::Decode(DecodeError::TrailingBytes { extra: 1, .. }))
    ));
    assert_eq!(
        reg.decode_as("shoal.nope_t", &bytes),
        Err(Error::UnknownType("shoal.nope_t".into()))
    );
}

#[test]
fn sources_reference_each_other_and_errors_leave_the_registry_unchanged() {
    let mut reg = TypeRegistry::shoal();
    reg.add_source(
        "mine.lcm",
        "package mine; struct wrap_t { shoal.pose_t pose; int8_t n; tag_t tags[n]; } struct tag_t { string s; }",
    )
    .unwrap();
    assert_eq!(reg.type_names().len(), 18);
    let e = reg
        .add_source("bad.lcm", "package mine;\nstruct oops_t { missing_t m; }")
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "bad.lcm:2:17: error: unknown type `mine.missing_t` (member `m` of mine.oops_t)"
    );
    assert_eq!(reg.type_names().len(), 18);
    let v = json!({"pose": reg.decode(&Pose::default().encode().unwrap()).unwrap().1, "n": 1, "tags": [{"s": "a"}]});
    let bytes = reg.encode("mine.wrap_t", &v).unwrap();
    assert_eq!(reg.decode(&bytes).unwrap(), ("mine.wrap_t".to_string(), v));
}

#[test]
fn add_dir_reads_the_corpus() {
    let mut reg = TypeRegistry::shoal();
    reg.add_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/lcm"))
        .unwrap();
    assert!(reg.by_name("tricky.sub.leaf_t").is_some());
    assert!(reg.by_name("lcmtest.node_t").is_some());
    let e = TypeRegistry::new().add_dir("/nonexistent/dir").unwrap_err();
    assert!(e.to_string().contains("cannot read directory"), "{e}");
}

#[test]
fn deep_recursion_is_refused_not_overflowed() {
    let mut reg = TypeRegistry::new();
    reg.add_source(
        "n.lcm",
        "package n; struct node_t { int32_t k; node_t c[k]; }",
    )
    .unwrap();
    // 300 nested nodes, each with one child: 4 bytes per level.
    let mut bytes = reg
        .types()
        .fingerprint("n.node_t")
        .unwrap()
        .to_be_bytes()
        .to_vec();
    for _ in 0..300 {
        bytes.extend_from_slice(&1i32.to_be_bytes());
    }
    bytes.extend_from_slice(&0i32.to_be_bytes());
    assert!(matches!(
        reg.decode(&bytes),
        Err(Error::Decode(DecodeError::NestingTooDeep { .. }))
    ));
    let mut v = json!({"k": 0, "c": []});
    for _ in 0..300 {
        v = json!({"k": 1, "c": [v]});
    }
    assert!(encode_err(&reg, "n.node_t", &v).contains("nested too deep"));
}

/// Fuzz finding `lcm_parser` #1: a fixed-size array of zero-size rows (empty structs, or rows
/// whose variable dimension is 0) took no input, so `empty_t x[2147483647]` made the decoder
/// build 2^31 JSON values (a 2.4 GB allocation) from an 8-byte message.
#[test]
fn fixed_arrays_of_zero_size_rows_are_bounded() {
    let mut reg = TypeRegistry::new();
    reg.add_source(
        "z.lcm",
        "package z; struct e_t { }
         struct big_t { e_t x[2147483647]; }
         struct rows_t { int8_t n; int8_t x[1000000][n]; }
         struct small_t { e_t three[3]; int8_t n; double d[4][n]; }
         struct many_t { int32_t n; e_t v[n]; e_t three[3]; }",
    )
    .unwrap();
    let fp = |name: &str| {
        reg.types()
            .fingerprint(name)
            .unwrap()
            .to_be_bytes()
            .to_vec()
    };
    assert!(matches!(
        reg.decode(&fp("z.big_t")),
        Err(Error::Decode(DecodeError::ImpossibleLength { .. }))
    ));
    let mut rows = fp("z.rows_t");
    rows.push(0);
    assert!(matches!(
        reg.decode(&rows),
        Err(Error::Decode(DecodeError::ImpossibleLength { .. }))
    ));
    let mut small = fp("z.small_t");
    small.push(0);
    let (_, v) = reg.decode(&small).unwrap();
    assert_eq!(
        v,
        json!({"three": [{}, {}, {}], "n": 0, "d": [[], [], [], []]})
    );
    assert_eq!(reg.encode("z.small_t", &v).unwrap(), small);
    // Fixed rows have a budget of their own: a full variable budget still decodes.
    let mut many = fp("z.many_t");
    many.extend_from_slice(&(crate::runtime::ZERO_SIZE_ELEMENTS as i32).to_be_bytes());
    let (_, v) = reg.decode(&many).unwrap();
    assert_eq!(v["three"], json!([{}, {}, {}]));
}

#[test]
fn add_dir_lenient_keeps_the_good_files_and_names_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let w = |name: &str, text: &str| std::fs::write(dir.path().join(name), text).unwrap();
    w("good.lcm", "package lab; struct good_t { int32_t a; }");
    w("broken.lcm", "package lab; struct broken_t { int32_t a }");
    w(
        "needs_broken.lcm",
        "package lab; struct user_t { broken_t b; }",
    );
    w(
        "uses_good.lcm",
        "package lab; struct wrap_t { good_t g; double x; }",
    );
    let mut reg = TypeRegistry::shoal();
    let skipped = reg.add_dir_lenient(dir.path()).unwrap();
    assert!(reg.by_name("lab.good_t").is_some());
    assert!(reg.by_name("lab.wrap_t").is_some());
    assert!(reg.by_name("shoal.pose_t").is_some());
    let names: Vec<String> = skipped
        .iter()
        .map(|s| s.path.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["broken.lcm", "needs_broken.lcm"], "{skipped:?}");
    assert!(
        skipped[0].reason.contains("broken.lcm:1:"),
        "{}",
        skipped[0].reason
    );
    assert!(
        skipped[1].reason.contains("broken_t"),
        "{}",
        skipped[1].reason
    );
    assert!(TypeRegistry::new()
        .add_dir_lenient("/nonexistent/dir")
        .is_err());
}
