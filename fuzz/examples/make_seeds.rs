//! Writes seed inputs for every fuzz target into `corpus/<target>/seed-*` (run once before
//! the first fuzzing session; `cargo fuzz cmin` keeps the ones that add coverage):
//! `cargo run --manifest-path fuzz/Cargo.toml --example make_seeds`.

use bus::eventlog::LogEvent;
use lcm_types::codegen::{Dim, Primitive, TypeRef};
use lcm_types::dynamic::TypeRegistry;
use serde_json::{Map, Value};
use serial_protocol::frame::encode_frame;
use serial_protocol::protocol::payload_len;
use shoal_fuzz::generated_decode::TYPES;
use shoal_fuzz::lcmlog_reader::encode_event;
use std::path::{Path, PathBuf};

fn main() {
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR"));
    let repo = fuzz.parent().expect("fuzz/ sits in the repository");
    let corpus = fuzz.join("corpus");
    let mut n = 0;
    let mut put = |target: &str, name: &str, bytes: &[u8]| {
        let dir = corpus.join(target);
        std::fs::create_dir_all(&dir).expect("corpus dir");
        std::fs::write(dir.join(format!("seed-{name}")), bytes).expect("write seed");
        n += 1;
    };

    // lcm_parser: every schema and fixture, good and bad.
    let mut schemas: Vec<PathBuf> = Vec::new();
    for dir in [
        "lcm-types/lcm/shoal",
        "lcm-types/tests/fixtures/lcm",
        "lcm-types/tests/fixtures/bad",
    ] {
        collect(&repo.join(dir), &mut schemas);
    }
    for (i, p) in schemas.iter().enumerate() {
        let text = std::fs::read(p).expect("read schema");
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        put("lcm_parser", &format!("{i:02}-{stem}"), &text);
    }

    // Messages: each shoal type, default and populated (every variable array of length 2).
    let reg = TypeRegistry::shoal();
    let mut messages: Vec<(usize, String, Vec<u8>, Value)> = Vec::new();
    for (k, e) in TYPES.iter().enumerate() {
        for populated in [false, true] {
            let json = sample(&reg, e.name, populated);
            let bytes = reg.encode(e.name, &json).expect("sample encodes");
            messages.push((k, e.name.to_string(), bytes, json));
        }
    }
    for (i, (k, name, bytes, json)) in messages.iter().enumerate() {
        let short = name.trim_start_matches("shoal.");
        let body = &bytes[8..];
        put(
            "generated_decode",
            &format!("{i:02}-{short}"),
            &[&[*k as u8][..], body].concat(),
        );
        put(
            "dynamic_codec",
            &format!("{i:02}-raw-{short}"),
            &[&[0u8][..], bytes].concat(),
        );
        put(
            "dynamic_codec",
            &format!("{i:02}-body-{short}"),
            &[&[1u8, *k as u8][..], body].concat(),
        );
        let text = serde_json::to_vec(json).expect("json");
        let names = reg.type_names();
        let sel = names.iter().position(|n| n == name).expect("registered") as u8;
        put(
            "dynamic_codec",
            &format!("{i:02}-json-{short}"),
            &[&[3u8, sel][..], &text].concat(),
        );
    }

    // lcmlog_reader: a clean log of those messages, one with garbage and a cut-off tail.
    let events: Vec<LogEvent> = messages
        .iter()
        .enumerate()
        .map(|(i, (_, name, bytes, _))| LogEvent {
            eventnum: i as i64,
            utime: 1_000 * i as i64,
            // channel-literal: seed names made from the type (SHOAL_POSE_T), not shoal channels
            channel: format!("SHOAL_{}", name.trim_start_matches("shoal.").to_uppercase()),
            data: bytes.clone(),
        })
        .collect();
    let clean: Vec<u8> = events.iter().take(6).flat_map(encode_event).collect();
    put("lcmlog_reader", "clean", &clean);
    let mut dirty = Vec::new();
    for (i, e) in events.iter().take(6).enumerate() {
        dirty.extend_from_slice(&encode_event(e));
        dirty.extend(std::iter::repeat_n(0xA5u8, i));
    }
    dirty.truncate(dirty.len() - 7);
    put("lcmlog_reader", "dirty", &dirty);

    // serial_frame: one frame of every message type, then line noise.
    let mut stream = vec![0x00];
    for code in 0..=255u8 {
        if let Some(len) = payload_len(code) {
            let mut body = vec![code, code, 0];
            body.extend((0..len).map(|j| (j as u8).wrapping_mul(37)));
            encode_frame(&body, &mut stream).expect("frame");
        }
    }
    put(
        "serial_frame",
        "all-types",
        &[&[0u8, 16][..], &stream].concat(),
    );
    let mut noisy = stream.clone();
    noisy.splice(40..40, [0x55, 0x13, 0x37]);
    noisy[100] ^= 0x40;
    put("serial_frame", "noisy", &[&[5u8, 200][..], &noisy].concat());

    // scenario_toml: the repository's TOML files under each loader, and the defaults.
    let sim_default = sim_backend::SimConfig::default()
        .to_toml_string()
        .expect("toml");
    put(
        "scenario_toml",
        "sim-default",
        &[b"\x00", sim_default.as_bytes()].concat(),
    );
    let formation = toml::to_string(&formation::config::FormationConfig::default()).expect("toml");
    put(
        "scenario_toml",
        "formation-default",
        &[b"\x02", formation.as_bytes()].concat(),
    );
    for (sel, file) in [
        (0u8, "sim-backend/tests/fixtures/tank.toml"),
        (0, "sim-backend/tests/fixtures/bad_fault_robot.toml"),
        (0, "scenarios/tank.toml"),
        (1, "planner/tests/fixtures/planner.toml"),
        (3, "planner/tests/fixtures/world.toml"),
        (2, "scenarios/three-robots.toml"),
    ] {
        let text = std::fs::read(repo.join(file)).expect("read toml");
        let stem = Path::new(file)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned());
        put(
            "scenario_toml",
            &format!("{sel}-{}", stem.unwrap_or_default()),
            &[&[sel][..], &text].concat(),
        );
    }
    println!("wrote {n} seeds under {}", corpus.display());
}

fn collect(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            collect(&p, out);
        } else if p.extension().is_some_and(|e| e == "lcm") {
            out.push(p);
        }
    }
}

/// A JSON value of `type_name`; `populated` gives every variable array two elements.
fn sample(reg: &TypeRegistry, type_name: &str, populated: bool) -> Value {
    let s = reg.by_name(type_name).expect("known type");
    let lengths: Vec<&str> = s
        .members
        .iter()
        .flat_map(|m| m.dims.iter())
        .filter_map(|d| match d {
            Dim::Var { member, .. } => Some(member.as_str()),
            Dim::Fixed { .. } => None,
        })
        .collect();
    let n = if populated { 2 } else { 0 };
    let mut map = Map::new();
    for (i, m) in s.members.iter().enumerate() {
        let v = if lengths.contains(&m.name.as_str()) {
            Value::from(n)
        } else {
            dims(reg, &m.ty, &m.dims, n, i, populated)
        };
        map.insert(m.name.clone(), v);
    }
    Value::Object(map)
}

fn dims(reg: &TypeRegistry, ty: &TypeRef, d: &[Dim], n: usize, i: usize, populated: bool) -> Value {
    match d.split_first() {
        None => match ty {
            TypeRef::Primitive(p) => prim(*p, i),
            TypeRef::Struct(t) => sample(reg, t, populated),
        },
        Some((first, rest)) => {
            let len = match first {
                Dim::Fixed { size, .. } => *size,
                Dim::Var { .. } => n,
            };
            Value::Array(
                (0..len)
                    .map(|_| dims(reg, ty, rest, n, i, populated))
                    .collect(),
            )
        }
    }
}

fn prim(p: Primitive, i: usize) -> Value {
    match p {
        Primitive::Int8
        | Primitive::Int16
        | Primitive::Int32
        | Primitive::Int64
        | Primitive::Byte => Value::from(i as i64 + 1),
        Primitive::Float | Primitive::Double => Value::from(0.5 + i as f64),
        Primitive::String => Value::from("sim"),
        Primitive::Boolean => Value::from(i % 2 == 1),
    }
}
