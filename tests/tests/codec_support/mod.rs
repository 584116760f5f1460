//! Shared by the `codec_*` interop tests: the schema sets, random JSON values per LCM type
//! (proptest), a strict NaN-aware comparison, and the Python peer (`tests/py/roundtrip.py`).
//!
//! Values follow the dynamic codec's JSON convention: a struct is an object keyed by member
//! name, arrays are nested lists, integers/booleans/strings are JSON scalars, `byte` is a
//! 0..=255 number, and non-finite floats are the strings `"NaN"`, `"Infinity"`, `"-Infinity"`.

#![allow(dead_code)] // each test binary uses a different part

use std::cell::RefCell;
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::Arc;

use lcm_types::codegen::{Dim, Primitive, StructDef, TypeRef, TypeSet};
use proptest::prelude::*;
use serde_json::{json, Map, Number, Value};
use shoal_tests::peers::{self, LineProcess, PeerError, TempDir};

/// Longest variable-length array (and string, in characters) the strategies generate.
pub const MAX_LEN: i64 = 3;
/// Nesting depth from which arrays of structs are left empty (bounds recursive types).
pub const MAX_DEPTH: usize = 3;

/// shoal's schemas, parsed by lcm-types' own parser.
pub fn shoal_types() -> TypeSet {
    TypeSet::from_dir(peers::shoal_schema_dir()).unwrap_or_else(|e| panic!("shoal schemas: {e}"))
}

/// Every type name of a set, sorted.
pub fn type_names(ts: &TypeSet) -> Vec<String> {
    let mut v: Vec<String> = ts.structs().iter().map(StructDef::full_name).collect();
    v.sort();
    v
}

// ---- JSON scalars ------------------------------------------------------------------------------

/// A float as the dynamic codec writes it.
pub fn float_json(x: f64) -> Value {
    if x.is_nan() {
        json!("NaN")
    } else if x == f64::INFINITY {
        json!("Infinity")
    } else if x == f64::NEG_INFINITY {
        json!("-Infinity")
    } else {
        Value::Number(Number::from_f64(x).expect("finite"))
    }
}

fn int_strategy(min: i64, max: i64) -> BoxedStrategy<Value> {
    prop_oneof![
        4 => (min..=max).prop_map(Value::from),
        1 => Just(Value::from(min)),
        1 => Just(Value::from(max)),
        1 => Just(Value::from(0)),
        1 => Just(Value::from(-1i64.max(min))),
    ]
    .boxed()
}

fn f64_strategy() -> BoxedStrategy<Value> {
    use proptest::num::f64 as pf;
    prop_oneof![
        6 => (pf::NORMAL | pf::SUBNORMAL | pf::ZERO | pf::POSITIVE | pf::NEGATIVE).prop_map(float_json),
        1 => Just(float_json(f64::NAN)),
        1 => Just(float_json(f64::INFINITY)),
        1 => Just(float_json(f64::NEG_INFINITY)),
        1 => Just(float_json(-0.0)),
        1 => Just(float_json(f64::MAX)),
        1 => Just(float_json(f64::MIN_POSITIVE)),
        1 => Just(float_json(5e-324)),
    ]
    .boxed()
}

fn f32_strategy() -> BoxedStrategy<Value> {
    use proptest::num::f32 as pf;
    let f = |x: f32| float_json(f64::from(x));
    prop_oneof![
        6 => (pf::NORMAL | pf::SUBNORMAL | pf::ZERO | pf::POSITIVE | pf::NEGATIVE).prop_map(f),
        1 => Just(f(f32::NAN)),
        1 => Just(f(f32::INFINITY)),
        1 => Just(f(f32::NEG_INFINITY)),
        1 => Just(f(-0.0)),
        1 => Just(f(f32::MAX)),
        1 => Just(f(f32::MIN_POSITIVE)),
        1 => Just(f(f32::from_bits(1))),
    ]
    .boxed()
}

fn string_strategy() -> BoxedStrategy<Value> {
    prop_oneof![
        1 => Just(String::new()),
        2 => "[ -~]{1,8}",
        2 => "[^\\x00]{1,6}",
        1 => Just("é中🐟\u{7f}\u{10ffff}".to_string()),
    ]
    .prop_map(Value::String)
    .boxed()
}

/// Strategies are built once per thread and cloned: proptest compiles a regex strategy when
/// it is built, and nested strategies would otherwise be rebuilt for every generated value.
fn primitive_strategy(p: Primitive) -> BoxedStrategy<Value> {
    thread_local! {
        static CACHE: RefCell<HashMap<&'static str, BoxedStrategy<Value>>> =
            RefCell::new(HashMap::new());
    }
    CACHE.with(|c| {
        c.borrow_mut()
            .entry(p.lcm_name())
            .or_insert_with(|| build_primitive_strategy(p))
            .clone()
    })
}

fn build_primitive_strategy(p: Primitive) -> BoxedStrategy<Value> {
    match p {
        Primitive::Int8 | Primitive::Int16 | Primitive::Int32 | Primitive::Int64 => {
            let (lo, hi) = p.int_range().expect("integer");
            int_strategy(lo, hi)
        }
        Primitive::Byte => any::<u8>().prop_map(Value::from).boxed(),
        Primitive::Boolean => any::<bool>().prop_map(Value::from).boxed(),
        Primitive::Float => f32_strategy(),
        Primitive::Double => f64_strategy(),
        Primitive::String => string_strategy(),
    }
}

// ---- struct values -----------------------------------------------------------------------------

/// Random values of `type_name` (proptest, shrinking): lengths first, then every member.
pub fn value_strategy(ts: &Arc<TypeSet>, type_name: &str) -> BoxedStrategy<Value> {
    struct_strategy(ts, type_name, 0)
}

fn struct_strategy(ts: &Arc<TypeSet>, type_name: &str, depth: usize) -> BoxedStrategy<Value> {
    type Key = (usize, String, usize);
    thread_local! {
        static CACHE: RefCell<HashMap<Key, BoxedStrategy<Value>>> = RefCell::new(HashMap::new());
    }
    // The set is kept alive by the strategies that hold it, so its address identifies it.
    let key = (Arc::as_ptr(ts) as usize, type_name.to_string(), depth);
    if let Some(hit) = CACHE.with(|c| c.borrow().get(&key).cloned()) {
        return hit;
    }
    let built = build_struct_strategy(ts, type_name, depth);
    CACHE.with(|c| c.borrow_mut().insert(key, built.clone()));
    built
}

fn build_struct_strategy(ts: &Arc<TypeSet>, type_name: &str, depth: usize) -> BoxedStrategy<Value> {
    let s = ts
        .get(type_name)
        .unwrap_or_else(|| panic!("unknown type {type_name}"))
        .clone();
    // The members used as variable dimensions, and whether each sizes an array of structs.
    let mut len_members: Vec<(String, bool)> = Vec::new();
    for m in &s.members {
        for d in &m.dims {
            if let Dim::Var { member, .. } = d {
                let of_structs = matches!(m.ty, TypeRef::Struct(_));
                match len_members.iter_mut().find(|(n, _)| n == member) {
                    Some(entry) => entry.1 |= of_structs,
                    None => len_members.push((member.clone(), of_structs)),
                }
            }
        }
    }
    let len_strategies: Vec<BoxedStrategy<i64>> = len_members
        .iter()
        .map(|(_, of_structs)| {
            if *of_structs && depth >= MAX_DEPTH {
                Just(0i64).boxed()
            } else {
                (0..=MAX_LEN).boxed()
            }
        })
        .collect();
    let ts = Arc::clone(ts);
    len_strategies
        .prop_flat_map(move |lens| {
            let lens: HashMap<&str, i64> = len_members
                .iter()
                .map(|(n, _)| n.as_str())
                .zip(lens.iter().copied())
                .collect();
            let names: Vec<String> = s.members.iter().map(|m| m.name.clone()).collect();
            let members: Vec<BoxedStrategy<Value>> = s
                .members
                .iter()
                .map(|m| match lens.get(m.name.as_str()) {
                    Some(&n) => Just(Value::from(n)).boxed(),
                    None => {
                        let sizes: Vec<usize> = m
                            .dims
                            .iter()
                            .map(|d| match d {
                                Dim::Fixed { size, .. } => *size,
                                Dim::Var { member, .. } => {
                                    usize::try_from(lens[member.as_str()]).expect("small length")
                                }
                            })
                            .collect();
                        array_strategy(&ts, &m.ty, &sizes, depth)
                    }
                })
                .collect();
            members.prop_map(move |values| {
                Value::Object(names.iter().cloned().zip(values).collect::<Map<_, _>>())
            })
        })
        .boxed()
}

/// A (possibly multi-dimensional) array of `ty`; element strategies are only built when some
/// element exists, so recursion through empty arrays terminates.
fn array_strategy(
    ts: &Arc<TypeSet>,
    ty: &TypeRef,
    sizes: &[usize],
    depth: usize,
) -> BoxedStrategy<Value> {
    match sizes.split_first() {
        None => match ty {
            TypeRef::Primitive(p) => primitive_strategy(*p),
            TypeRef::Struct(name) => struct_strategy(ts, name, depth + 1),
        },
        Some((0, _)) => Just(json!([])).boxed(),
        Some((&n, rest)) => proptest::collection::vec(array_strategy(ts, ty, rest, depth), n)
            .prop_map(Value::Array)
            .boxed(),
    }
}

/// Expected number of scalars in a value of `type_name` as the strategies generate it (a
/// variable array holds `MAX_LEN / 2` elements on average), to scale case counts so that big
/// types do not dominate a test's run time.
pub fn expected_leaves(ts: &TypeSet, type_name: &str) -> f64 {
    fn go(ts: &TypeSet, name: &str, depth: usize) -> f64 {
        let Some(s) = ts.get(name) else { return 1.0 };
        s.members
            .iter()
            .map(|m| {
                let is_struct = matches!(m.ty, TypeRef::Struct(_));
                let count: f64 = m
                    .dims
                    .iter()
                    .map(|d| match d {
                        Dim::Fixed { size, .. } => *size as f64,
                        Dim::Var { .. } if is_struct && depth >= MAX_DEPTH => 0.0,
                        Dim::Var { .. } => MAX_LEN as f64 / 2.0,
                    })
                    .product();
                let each = match &m.ty {
                    TypeRef::Primitive(_) => 1.0,
                    TypeRef::Struct(n) if count > 0.0 => go(ts, n, depth + 1),
                    TypeRef::Struct(_) => 0.0,
                };
                count * each
            })
            .sum::<f64>()
            .max(1.0)
    }
    go(ts, type_name, 0)
}

/// `base` cases for a type of up to `leaves_budget` scalars, fewer for bigger ones (at least
/// `min`).
pub fn scaled_cases(ts: &TypeSet, type_name: &str, base: u32, leaves_budget: f64, min: u32) -> u32 {
    let leaves = expected_leaves(ts, type_name);
    let scaled = (f64::from(base) * leaves_budget / leaves).floor() as u32;
    scaled.clamp(min, base)
}

// ---- comparison --------------------------------------------------------------------------------

/// Strict equality of two JSON values: floats must have the same bits (so `-0.0 != 0.0`), an
/// integer never equals a float, and `"NaN"` equals `"NaN"`. On mismatch, names the path.
pub fn same_value(expected: &Value, actual: &Value) -> Result<(), String> {
    fn go(path: &mut String, e: &Value, a: &Value) -> Result<(), String> {
        let here = |path: &str| {
            format!(
                "at `{}`: expected {e}, got {a}",
                if path.is_empty() { "." } else { path }
            )
        };
        match (e, a) {
            (Value::Number(x), Value::Number(y)) => {
                let same = match (x.as_i64(), y.as_i64(), x.as_u64(), y.as_u64()) {
                    (Some(p), Some(q), _, _) => p == q,
                    (_, _, Some(p), Some(q)) => p == q,
                    _ if x.is_f64() && y.is_f64() => {
                        x.as_f64().map(f64::to_bits) == y.as_f64().map(f64::to_bits)
                    }
                    _ => false,
                };
                if same {
                    Ok(())
                } else {
                    Err(here(path))
                }
            }
            (Value::Array(xs), Value::Array(ys)) => {
                if xs.len() != ys.len() {
                    return Err(here(path));
                }
                for (i, (x, y)) in xs.iter().zip(ys).enumerate() {
                    let len = path.len();
                    path.push_str(&format!("[{i}]"));
                    go(path, x, y)?;
                    path.truncate(len);
                }
                Ok(())
            }
            (Value::Object(xs), Value::Object(ys)) => {
                if xs.len() != ys.len() || xs.keys().any(|k| !ys.contains_key(k)) {
                    return Err(here(path));
                }
                for (k, x) in xs {
                    let len = path.len();
                    path.push('.');
                    path.push_str(k);
                    go(path, x, &ys[k])?;
                    path.truncate(len);
                }
                Ok(())
            }
            _ if e == a => Ok(()),
            _ => Err(here(path)),
        }
    }
    go(&mut String::new(), expected, actual)
}

// ---- hex ---------------------------------------------------------------------------------------

pub fn to_hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

pub fn from_hex(s: &str) -> Result<Vec<u8>, String> {
    if s.len() % 2 != 0 {
        return Err(format!("odd-length hex {s:?}"));
    }
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).map_err(|e| format!("bad hex {s:?}: {e}")))
        .collect()
}

// ---- the Python peer ---------------------------------------------------------------------------

/// The schema description `roundtrip.py` needs to build nested objects.
fn py_schema(sets: &[&TypeSet]) -> Value {
    let mut types = Map::new();
    for ts in sets {
        for s in ts.structs() {
            let fields: Vec<Value> = s
                .members
                .iter()
                .map(|m| {
                    let ty = match &m.ty {
                        TypeRef::Primitive(p) => p.lcm_name().to_string(),
                        TypeRef::Struct(name) => name.clone(),
                    };
                    let dims: Vec<Value> = m
                        .dims
                        .iter()
                        .map(|d| match d {
                            Dim::Fixed { size, .. } => json!(size),
                            Dim::Var { member, .. } => json!(member),
                        })
                        .collect();
                    json!([m.name, ty, dims])
                })
                .collect();
            types.insert(s.full_name(), Value::Array(fields));
        }
    }
    json!({"op": "schema", "types": types})
}

/// One long-lived `roundtrip.py` over `lcm-gen --python` classes of some schema files.
pub struct PyPeer {
    process: LineProcess,
    _generated: TempDir,
}

/// What Python made of one `check` request.
pub struct PyCheck {
    /// Python's encoding of the value.
    pub encoded: Vec<u8>,
    /// Python's decoding of the bytes.
    pub decoded: Value,
    /// Bytes Python's decoder left unread.
    pub trailing: u64,
}

impl PyPeer {
    /// Generates Python classes for `schemas` and starts the peer, telling it the types of
    /// `sets`. Panics with the peer's own message (e.g. "run scripts/setup.sh") on failure.
    pub fn start(schemas: &[PathBuf], sets: &[&TypeSet]) -> Self {
        let started = (|| -> Result<(LineProcess, TempDir), PeerError> {
            let generated = peers::scratch_dir("py")?;
            peers::lcm_gen_python(schemas, generated.path())?;
            let script = peers::py_script("roundtrip.py");
            let process = LineProcess::python(&script, &[generated.path().as_os_str()])?;
            Ok((process, generated))
        })();
        let (process, generated) = started.unwrap_or_else(|e| panic!("{e}"));
        let mut peer = Self {
            process,
            _generated: generated,
        };
        peer.call(&py_schema(sets))
            .unwrap_or_else(|e| panic!("python peer rejected the schema: {e}"));
        peer
    }

    fn parse_ok(&mut self, reply: &str) -> Result<Value, String> {
        let v: Value =
            serde_json::from_str(reply).map_err(|e| format!("bad reply {reply:?}: {e}"))?;
        if v["ok"] == json!(true) {
            Ok(v)
        } else {
            Err(format!("python: {}", v["error"].as_str().unwrap_or(reply)))
        }
    }

    fn call(&mut self, req: &Value) -> Result<Value, String> {
        let reply = self
            .process
            .request(&req.to_string())
            .unwrap_or_else(|e| panic!("{e}"));
        self.parse_ok(&reply)
    }

    /// `_get_packed_fingerprint()` of each type's class.
    pub fn fingerprints(&mut self, types: &[String]) -> Result<BTreeMap<String, u64>, String> {
        let v = self.call(&json!({"op": "fingerprints", "types": types}))?;
        let map = v["fingerprints"].as_object().ok_or("no fingerprints")?;
        map.iter()
            .map(|(k, x)| {
                let s = x.as_str().ok_or("fingerprint not a string")?;
                let hex = s.trim_start_matches("0x");
                u64::from_str_radix(hex, 16)
                    .map(|f| (k.clone(), f))
                    .map_err(|e| format!("bad fingerprint {s}: {e}"))
            })
            .collect()
    }

    /// Python's encoding of `value`.
    pub fn encode(&mut self, type_name: &str, value: &Value) -> Result<Vec<u8>, String> {
        let v = self.call(&json!({"op": "encode", "type": type_name, "value": value}))?;
        from_hex(v["hex"].as_str().ok_or("no hex")?)
    }

    /// Python's decoding of `bytes` and how many bytes it left unread.
    pub fn decode(&mut self, type_name: &str, bytes: &[u8]) -> Result<(Value, u64), String> {
        let v = self.call(&json!({"op": "decode", "type": type_name, "hex": to_hex(bytes)}))?;
        Ok((
            v["value"].clone(),
            v["trailing"].as_u64().ok_or("no trailing")?,
        ))
    }

    /// Encode `value` and decode `bytes` in one round trip.
    pub fn check(
        &mut self,
        type_name: &str,
        value: &Value,
        bytes: &[u8],
    ) -> Result<PyCheck, String> {
        let v = self.call(
            &json!({"op": "check", "type": type_name, "value": value, "hex": to_hex(bytes)}),
        )?;
        Ok(PyCheck {
            encoded: from_hex(v["encoded"].as_str().ok_or("no encoded")?)?,
            decoded: v["decoded"].clone(),
            trailing: v["trailing"].as_u64().ok_or("no trailing")?,
        })
    }
}

// ---- the generated Rust types ------------------------------------------------------------------

/// One generated Rust type, type-erased so tests can loop over all of them.
pub struct Generated {
    pub name: &'static str,
    pub fingerprint: u64,
    /// `T::default().encode()`.
    pub default_bytes: fn() -> Vec<u8>,
    /// `T::decode(bytes)` then `encode()` of the result.
    pub reencode: fn(&[u8]) -> Result<Vec<u8>, lcm_types::DecodeError>,
}

fn default_bytes<T: Message>() -> Vec<u8> {
    T::default()
        .encode()
        .unwrap_or_else(|e| panic!("default {} does not encode: {e}", T::TYPE_NAME))
}

fn reencode<T: Message>(bytes: &[u8]) -> Result<Vec<u8>, lcm_types::DecodeError> {
    let msg = T::decode(bytes)?;
    Ok(msg
        .encode()
        .unwrap_or_else(|e| panic!("decoded {} does not re-encode: {e}", T::TYPE_NAME)))
}

impl Generated {
    fn of<T: Message>() -> Self {
        Self {
            name: T::TYPE_NAME,
            fingerprint: T::FINGERPRINT,
            default_bytes: default_bytes::<T>,
            reencode: reencode::<T>,
        }
    }
}

use lcm_types::Message;

/// Every generated `lcm_types::shoal` type.
pub fn generated_shoal() -> Vec<Generated> {
    use lcm_types::shoal::*;
    vec![
        Generated::of::<Collision>(),
        Generated::of::<FormationState>(),
        Generated::of::<Goal>(),
        Generated::of::<ImuSample>(),
        Generated::of::<ObstacleList>(),
        Generated::of::<ObstacleReport>(),
        Generated::of::<Path>(),
        Generated::of::<Pose>(),
        Generated::of::<RobotStatus>(),
        Generated::of::<RobotTruth>(),
        Generated::of::<RunInfo>(),
        Generated::of::<ServoCommand>(),
        Generated::of::<Setpoint>(),
        Generated::of::<SimClock>(),
        Generated::of::<SimTruth>(),
        Generated::of::<ThrusterCommand>(),
    ]
}

/// Every generated `lcm_types::corpus` type.
pub fn generated_corpus() -> Vec<Generated> {
    use lcm_types::corpus::{lcmtest, lcmtest2, tricky, Nopkg};
    vec![
        Generated::of::<Nopkg>(),
        Generated::of::<lcmtest::Bools>(),
        Generated::of::<lcmtest::ByteArray>(),
        Generated::of::<lcmtest::Comments>(),
        Generated::of::<lcmtest::Exampleconst>(),
        Generated::of::<lcmtest::MultidimArray>(),
        Generated::of::<lcmtest::Node>(),
        Generated::of::<lcmtest::PrimitivesArray>(),
        Generated::of::<lcmtest::PrimitivesList>(),
        Generated::of::<lcmtest::Primitives>(),
        Generated::of::<lcmtest2::AnotherType>(),
        Generated::of::<lcmtest2::CrossPackage>(),
        Generated::of::<tricky::Empty>(),
        Generated::of::<tricky::HoldsEmpty>(),
        Generated::of::<tricky::EveryPrim>(),
        Generated::of::<tricky::Keywords>(),
        Generated::of::<tricky::MixedDims>(),
        Generated::of::<tricky::TreeA>(),
        Generated::of::<tricky::TreeB>(),
        Generated::of::<tricky::UsesShoal>(),
        Generated::of::<tricky::UsesSub>(),
        Generated::of::<tricky::sub::Leaf>(),
    ]
}

/// Checks the table covers exactly the types of `names` (so a new schema cannot be missed).
pub fn assert_covers(table: &[Generated], names: &[String]) {
    let mut listed: Vec<&str> = table.iter().map(|g| g.name).collect();
    listed.sort_unstable();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    assert_eq!(
        listed, names,
        "the generated-type table in tests/tests/codec_support/mod.rs is out of date"
    );
}

/// A test set: its schema files, its types (shoal's are included in the corpus set, which
/// references them) and the generated Rust types of the names it owns.
pub struct TestSet {
    pub schemas: Vec<PathBuf>,
    pub types: Arc<TypeSet>,
    /// The types this set tests (the corpus set does not re-test shoal's).
    pub names: Vec<String>,
    pub generated: Vec<Generated>,
    pub registry: lcm_types::dynamic::TypeRegistry,
}

impl TestSet {
    pub fn shoal() -> Self {
        let types = shoal_types();
        let names = type_names(&types);
        let generated = generated_shoal();
        assert_covers(&generated, &names);
        Self {
            schemas: peers::shoal_schemas().unwrap_or_else(|e| panic!("{e}")),
            types: Arc::new(types),
            names,
            generated,
            registry: lcm_types::dynamic::TypeRegistry::shoal(),
        }
    }

    pub fn corpus() -> Self {
        let corpus_files = peers::corpus_schemas().unwrap_or_else(|e| panic!("{e}"));
        let mut structs = Vec::new();
        for f in &corpus_files {
            structs.extend(
                lcm_types::codegen::parse_file(f).unwrap_or_else(|e| panic!("corpus schema: {e}")),
            );
        }
        let mut names: Vec<String> = structs.iter().map(StructDef::full_name).collect();
        names.sort();
        let types = shoal_types()
            .with(structs)
            .unwrap_or_else(|e| panic!("corpus schemas: {e}"));
        let generated = generated_corpus();
        assert_covers(&generated, &names);
        let mut registry = lcm_types::dynamic::TypeRegistry::shoal();
        registry
            .add_dir(peers::corpus_schema_dir())
            .unwrap_or_else(|e| panic!("dynamic registry rejects the corpus: {e}"));
        let mut schemas = peers::shoal_schemas().unwrap_or_else(|e| panic!("{e}"));
        schemas.extend(corpus_files);
        Self {
            schemas,
            types: Arc::new(types),
            names,
            generated,
            registry,
        }
    }

    pub fn generated(&self, name: &str) -> &Generated {
        self.generated
            .iter()
            .find(|g| g.name == name)
            .unwrap_or_else(|| panic!("no generated type {name}"))
    }
}
