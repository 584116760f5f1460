//! Replays every regression artifact (`regressions/<target>/*`) and the committed corpus
//! (`corpus/<target>/*`) through the fuzz targets' checks, without libFuzzer:
//! `cargo test --manifest-path fuzz/Cargo.toml`.

#[global_allocator]
static A: shoal_fuzz::alloc::Counting = shoal_fuzz::alloc::Counting;

use std::path::{Path, PathBuf};

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    out.retain(|p| p.is_file() && p.file_name().is_some_and(|n| n != ".gitkeep"));
    out.sort();
    out
}

fn replay(kind: &str, min_files: usize) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join(kind);
    let mut total = 0;
    for (name, run) in shoal_fuzz::TARGETS {
        for f in files(&root.join(name)) {
            let data = std::fs::read(&f).unwrap();
            let r = std::panic::catch_unwind(|| run(&data));
            assert!(r.is_ok(), "{name}: {} fails", f.display());
            total += 1;
        }
    }
    assert!(total >= min_files, "only {total} {kind} files found");
}

#[test]
fn regressions_stay_fixed() {
    replay("regressions", 1);
}

#[test]
fn corpus_passes_every_oracle() {
    replay("corpus", shoal_fuzz::TARGETS.len());
}
