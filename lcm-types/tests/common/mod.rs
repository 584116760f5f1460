//! Shared by the black-box tests: every generated type as a table entry, and a random JSON
//! value generator driven by the schemas.

#![allow(dead_code)]

use lcm_types::codegen::{Dim, Primitive, TypeRef, TypeSet};
use lcm_types::dynamic::TypeRegistry;
use lcm_types::{corpus, shoal, DecodeError, Message};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Map, Value};

/// One generated type, type-erased.
pub struct Entry {
    pub name: &'static str,
    pub fingerprint: u64,
    /// Generated decode, then generated encode of the result.
    pub decode_encode: fn(&[u8]) -> Result<Vec<u8>, DecodeError>,
    /// Generated encode of the default value.
    pub default_bytes: fn() -> Vec<u8>,
}

fn entry<T: Message>() -> Entry {
    Entry {
        name: T::TYPE_NAME,
        fingerprint: T::FINGERPRINT,
        decode_encode: |b| T::decode(b).map(|m| m.encode().expect("a decoded value re-encodes")),
        default_bytes: || T::default().encode().expect("defaults encode"),
    }
}

/// Every generated type: shoal's and the corpus's.
pub fn entries() -> Vec<Entry> {
    use corpus::{lcmtest, lcmtest2, tricky};
    vec![
        entry::<shoal::Collision>(),
        entry::<shoal::FormationState>(),
        entry::<shoal::Goal>(),
        entry::<shoal::ImuSample>(),
        entry::<shoal::ObstacleList>(),
        entry::<shoal::ObstacleReport>(),
        entry::<shoal::Path>(),
        entry::<shoal::Pose>(),
        entry::<shoal::RobotStatus>(),
        entry::<shoal::RobotTruth>(),
        entry::<shoal::RunInfo>(),
        entry::<shoal::ServoCommand>(),
        entry::<shoal::Setpoint>(),
        entry::<shoal::SimClock>(),
        entry::<shoal::SimTruth>(),
        entry::<shoal::ThrusterCommand>(),
        entry::<lcmtest::Bools>(),
        entry::<lcmtest::ByteArray>(),
        entry::<lcmtest::Comments>(),
        entry::<lcmtest::Exampleconst>(),
        entry::<lcmtest::MultidimArray>(),
        entry::<lcmtest::Node>(),
        entry::<lcmtest::PrimitivesArray>(),
        entry::<lcmtest::PrimitivesList>(),
        entry::<lcmtest::Primitives>(),
        entry::<lcmtest2::AnotherType>(),
        entry::<lcmtest2::CrossPackage>(),
        entry::<corpus::Nopkg>(),
        entry::<tricky::Empty>(),
        entry::<tricky::EveryPrim>(),
        entry::<tricky::HoldsEmpty>(),
        entry::<tricky::Keywords>(),
        entry::<tricky::MixedDims>(),
        entry::<tricky::sub::Leaf>(),
        entry::<tricky::TreeA>(),
        entry::<tricky::TreeB>(),
        entry::<tricky::UsesShoal>(),
        entry::<tricky::UsesSub>(),
    ]
}

/// A registry of shoal's schemas plus the corpus (built once).
pub fn registry() -> &'static TypeRegistry {
    static REG: std::sync::OnceLock<TypeRegistry> = std::sync::OnceLock::new();
    REG.get_or_init(|| {
        let mut reg = TypeRegistry::shoal();
        reg.add_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/lcm"))
            .expect("corpus parses");
        reg
    })
}

pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn random_f64(rng: &mut ChaCha8Rng, single: bool) -> Value {
    let special = [
        json!("NaN"),
        json!("Infinity"),
        json!("-Infinity"),
        json!(0.0),
        json!(-0.0),
        json!(1.0),
    ];
    if rng.gen_bool(0.15) {
        return special[rng.gen_range(0..special.len())].clone();
    }
    loop {
        let v = if single {
            f64::from(f32::from_bits(rng.gen()))
        } else {
            f64::from_bits(rng.gen())
        };
        if v.is_finite() {
            return json!(v);
        }
    }
}

fn random_string(rng: &mut ChaCha8Rng) -> String {
    const CHARS: &[char] = &[
        'a', 'Z', '0', ' ', '_', '"', '\\', '\n', 'é', '漢', '🐟', '\u{7f}',
    ];
    let n = rng.gen_range(0..6);
    (0..n)
        .map(|_| CHARS[rng.gen_range(0..CHARS.len())])
        .collect()
}

fn random_prim(p: Primitive, rng: &mut ChaCha8Rng) -> Value {
    match p {
        Primitive::Int8 => json!(rng.gen::<i8>()),
        Primitive::Int16 => json!(rng.gen::<i16>()),
        Primitive::Int32 => json!(rng.gen::<i32>()),
        Primitive::Int64 => json!(rng.gen::<i64>()),
        Primitive::Byte => json!(rng.gen::<u8>()),
        Primitive::Float => random_f64(rng, true),
        Primitive::Double => random_f64(rng, false),
        Primitive::String => json!(random_string(rng)),
        Primitive::Boolean => json!(rng.gen::<bool>()),
    }
}

/// A random JSON value of type `name` that fits its schema (lengths consistent, nesting of
/// recursive types bounded by `depth`).
pub fn random_value(ts: &TypeSet, name: &str, rng: &mut ChaCha8Rng, depth: u32) -> Value {
    let s = ts.get(name).expect("known type");
    let len_members: Vec<&str> = s
        .members
        .iter()
        .flat_map(|m| m.dims.iter())
        .filter_map(|d| match d {
            Dim::Var { member, .. } => Some(member.as_str()),
            Dim::Fixed { .. } => None,
        })
        .collect();
    let mut obj = Map::new();
    let mut lens = std::collections::HashMap::new();
    for m in &s.members {
        if len_members.contains(&m.name.as_str()) {
            let n: i64 = if depth >= 3 { 0 } else { rng.gen_range(0..=3) };
            lens.insert(m.name.clone(), n);
            obj.insert(m.name.clone(), json!(n));
            continue;
        }
        let v = random_dims(ts, &m.ty, &m.dims, &lens, rng, depth);
        obj.insert(m.name.clone(), v);
    }
    Value::Object(obj)
}

fn random_dims(
    ts: &TypeSet,
    ty: &TypeRef,
    dims: &[Dim],
    lens: &std::collections::HashMap<String, i64>,
    rng: &mut ChaCha8Rng,
    depth: u32,
) -> Value {
    let Some((first, rest)) = dims.split_first() else {
        return match ty {
            TypeRef::Primitive(p) => random_prim(*p, rng),
            TypeRef::Struct(t) => random_value(ts, t, rng, depth + 1),
        };
    };
    let n = match first {
        Dim::Fixed { size, .. } => *size,
        Dim::Var { member, .. } => lens[member] as usize,
    };
    Value::Array(
        (0..n)
            .map(|_| random_dims(ts, ty, rest, lens, rng, depth))
            .collect(),
    )
}
