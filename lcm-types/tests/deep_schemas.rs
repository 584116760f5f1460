//! Schemas nested absurdly deep (a 30 000-type chain, a 30 000-type cycle, a 30 000-part
//! package) are refused with an error naming the file, instead of overflowing the stack of
//! the resolver, the code generator or the dynamic codec; the deepest allowed chain works.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use lcm_types::codegen::{emit_rust, EmitOptions, TypeSet, MAX_TYPE_DEPTH};
use lcm_types::dynamic::TypeRegistry;
use serde_json::{json, Value};

/// `deep.t0_t { deep.t1_t next; }` ... down to `t{n-1}_t { int32_t x; }`.
fn chain(n: usize) -> String {
    let mut s = String::from("package deep;\n");
    for i in 0..n - 1 {
        s += &format!("struct t{i}_t {{ t{}_t next; }}\n", i + 1);
    }
    s += &format!("struct t{}_t {{ int32_t x; }}\n", n - 1);
    s
}

/// `n` types in one cycle, each holding the next in a variable-length array (legal LCM).
fn cycle(n: usize) -> String {
    let mut s = String::from("package deep;\n");
    for i in 0..n {
        s += &format!(
            "struct c{i}_t {{ int32_t n; c{}_t next[n]; }}\n",
            (i + 1) % n
        );
    }
    s
}

/// Runs `f` on a thread with a small (256 KiB) stack: deep recursion would overflow it.
fn small_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(256 * 1024)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap()
}

#[test]
fn a_30000_deep_chain_is_refused_naming_the_file() {
    let text = chain(30_000);
    let e = small_stack(move || {
        TypeSet::from_sources(&[("chain.lcm", &text)])
            .unwrap_err()
            .to_string()
    });
    assert!(e.starts_with("chain.lcm:2:"), "{e}");
    assert!(
        e.contains("deep.t0_t nests struct members 30000 types deep"),
        "{e}"
    );
    assert!(e.contains(&format!("at most {MAX_TYPE_DEPTH}")), "{e}");
    // The dynamic registry (`--types` of `shoal log info`, `spy`, `echo`) says the same.
    let text = chain(30_000);
    let e = small_stack(move || {
        let mut r = TypeRegistry::new();
        r.add_source("chain.lcm", &text).unwrap_err().to_string()
    });
    assert!(
        e.contains("chain.lcm:2:") && e.contains("types deep"),
        "{e}"
    );
}

#[test]
fn a_30000_type_cycle_is_refused_too() {
    let text = cycle(30_000);
    let e = small_stack(move || {
        TypeSet::from_sources(&[("cycle.lcm", &text)])
            .unwrap_err()
            .to_string()
    });
    assert!(
        e.starts_with("cycle.lcm:") && e.contains("30000 types deep"),
        "{e}"
    );
}

#[test]
fn a_30000_part_package_is_refused() {
    let text = format!(
        "package {};\nstruct a_t {{ int32_t x; }}\n",
        vec!["p"; 30_000].join(".")
    );
    let e = small_stack(move || {
        TypeSet::from_sources(&[("pkg.lcm", &text)])
            .unwrap_err()
            .to_string()
    });
    assert!(
        e.starts_with("pkg.lcm:1:") && e.contains("dotted parts"),
        "{e}"
    );
}

#[test]
fn the_deepest_allowed_chain_resolves_emits_and_round_trips() {
    let text = chain(MAX_TYPE_DEPTH + 1);
    let e = TypeSet::from_sources(&[("chain.lcm", &text)]).unwrap_err();
    assert!(e.to_string().contains("types deep"), "{e}");
    let text = chain(MAX_TYPE_DEPTH);
    // On a default-sized (2 MiB) test thread, as `shoal` decodes on its main thread (8 MiB).
    let ts = TypeSet::from_sources(&[("chain.lcm", &text)]).unwrap();
    let code = emit_rust(&ts, &EmitOptions::default()).unwrap();
    assert!(
        code.contains("T255T") || code.contains("t255"),
        "generated code for every type"
    );
    let mut r = TypeRegistry::new();
    r.add_source("chain.lcm", &text).unwrap();
    let mut v = json!({ "x": 7 });
    for _ in 0..MAX_TYPE_DEPTH - 1 {
        v = json!({ "next": v });
    }
    let bytes = r.encode("deep.t0_t", &v).unwrap();
    let (name, back): (String, Value) = r.decode(&bytes).unwrap();
    assert_eq!(name, "deep.t0_t");
    assert_eq!(back, v);
}
