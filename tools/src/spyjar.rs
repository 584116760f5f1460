//! Builds the Java types jar that lets Debian's real `lcm-spy` decode shoal's messages, and
//! launches lcm-spy with it.
//!
//! The jar is made by the real tools: `lcm-gen -j` over the schemas, `javac` against
//! `/usr/share/java/lcm.jar`, then `jar cf`. It is cached under
//! `$XDG_CACHE_HOME/shoal/lcm-spy/<content hash>/types.jar` (or `~/.cache/...`), keyed by the
//! schema texts, so a second launch with the same schemas builds nothing.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{bail, Context, Result};
use sha2::{Digest, Sha256};

/// Where Debian's liblcm-java puts the LCM runtime jar.
pub const LCM_JAR: &str = "/usr/share/java/lcm.jar";
/// lcm-spy's chart library (package libjchart2d-java).
pub const JCHART2D_JAR: &str = "/usr/share/java/jchart2d.jar";

/// One schema: a display name (for error messages) and its text.
#[derive(Debug, Clone)]
pub struct Schema {
    /// `shoal/<file>.lcm` for shoal's own schemas, the file's path for `--types` ones.
    pub name: String,
    /// The schema source (LCM's IDL).
    pub text: String,
}

/// shoal's own schemas plus every `*.lcm` below each of `extra_dirs`.
pub fn collect_schemas(extra_dirs: &[PathBuf]) -> Result<Vec<Schema>> {
    let mut out: Vec<Schema> = lcm_types::SHOAL_SCHEMAS
        .iter()
        .map(|(name, text)| Schema {
            name: format!("shoal/{name}"),
            text: (*text).to_string(),
        })
        .collect();
    for dir in extra_dirs {
        let mut files = Vec::new();
        find_lcm_files(dir, &mut files)
            .with_context(|| format!("reading --types directory {}", dir.display()))?;
        if files.is_empty() {
            bail!("--types {}: no .lcm files found", dir.display());
        }
        for f in files {
            let text =
                std::fs::read_to_string(&f).with_context(|| format!("reading {}", f.display()))?;
            out.push(Schema {
                name: f.display().to_string(),
                text,
            });
        }
    }
    Ok(out)
}

fn find_lcm_files(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)?.collect::<std::io::Result<Vec<_>>>()?;
    entries.sort_by_key(|e| e.path());
    for e in entries {
        let p = e.path();
        if p.is_dir() {
            find_lcm_files(&p, out)?;
        } else if p.extension().is_some_and(|x| x == "lcm") {
            out.push(p);
        }
    }
    Ok(())
}

/// Hex SHA-256 over the schema texts (order-independent: sorted by text).
pub fn content_hash(schemas: &[Schema]) -> String {
    let mut texts: Vec<&str> = schemas.iter().map(|s| s.text.as_str()).collect();
    texts.sort_unstable();
    let mut h = Sha256::new();
    for t in texts {
        h.update((t.len() as u64).to_be_bytes());
        h.update(t.as_bytes());
    }
    h.finalize()
        .iter()
        .take(12)
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The default cache root: `$XDG_CACHE_HOME/shoal/lcm-spy`, else `$HOME/.cache/shoal/lcm-spy`.
pub fn default_cache_root() -> PathBuf {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("shoal").join("lcm-spy")
}

/// Result of [`build_types_jar`].
#[derive(Debug, Clone)]
pub struct TypesJar {
    /// The jar: `<cache root>/<content hash>/types.jar`.
    pub path: PathBuf,
    /// False when the jar came from the cache.
    pub built: bool,
}

/// Builds (or finds in the cache) the types jar for `schemas`.
pub fn build_types_jar(schemas: &[Schema], cache_root: &Path) -> Result<TypesJar> {
    let dir = cache_root.join(content_hash(schemas));
    let jar = dir.join("types.jar");
    if jar.is_file() {
        return Ok(TypesJar {
            path: jar,
            built: false,
        });
    }
    if !Path::new(LCM_JAR).is_file() {
        bail!("{LCM_JAR} not found: install Debian's liblcm-java (scripts/setup.sh does)");
    }
    let work = tempfile::Builder::new()
        .prefix("shoal-spyjar-")
        .tempdir()
        .context("creating a temporary directory")?;
    let src = work.path().join("lcm");
    let java = work.path().join("java");
    let classes = work.path().join("classes");
    for d in [&src, &java, &classes] {
        std::fs::create_dir_all(d).with_context(|| format!("creating {}", d.display()))?;
    }
    let mut lcm_files = Vec::new();
    for (i, s) in schemas.iter().enumerate() {
        // Keep the schema's own file name so lcm-gen's errors point somewhere recognisable.
        let base = Path::new(&s.name)
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "schema.lcm".into());
        let f = src.join(format!("{i:04}-{base}"));
        std::fs::write(&f, &s.text).with_context(|| format!("writing {}", f.display()))?;
        lcm_files.push(f);
    }
    run(
        Command::new("lcm-gen")
            .arg("-j")
            .arg("--jpath")
            .arg(&java)
            .args(&lcm_files),
        "lcm-gen -j (package liblcm-bin)",
    )?;
    let mut java_files = Vec::new();
    collect_ext(&java, "java", &mut java_files)?;
    if java_files.is_empty() {
        bail!("lcm-gen -j produced no Java sources");
    }
    run(
        Command::new("javac")
            .arg("-nowarn")
            .arg("-encoding")
            .arg("UTF-8")
            .arg("-cp")
            .arg(LCM_JAR)
            .arg("-d")
            .arg(&classes)
            .args(&java_files),
        "javac (a JDK, e.g. default-jdk-headless)",
    )?;
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    // Build into a temporary name and rename, so a concurrent or interrupted build never leaves
    // a half-written jar in the cache.
    let partial = dir.join(format!("types.jar.partial-{}", std::process::id()));
    run(
        Command::new("jar")
            .arg("cf")
            .arg(&partial)
            .arg("-C")
            .arg(&classes)
            .arg("."),
        "jar (a JDK)",
    )?;
    std::fs::rename(&partial, &jar).with_context(|| format!("moving jar to {}", jar.display()))?;
    Ok(TypesJar {
        path: jar,
        built: true,
    })
}

fn collect_ext(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) -> Result<()> {
    for e in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let p = e?.path();
        if p.is_dir() {
            collect_ext(&p, ext, out)?;
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
    out.sort();
    Ok(())
}

fn run(cmd: &mut Command, what: &str) -> Result<()> {
    let out = cmd
        .output()
        .with_context(|| format!("could not start {what}: is it installed?"))?;
    if !out.status.success() {
        bail!(
            "{what} failed ({}):\n{}{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(())
}

/// The command that starts Debian's lcm-spy with `jar` on its type path.
///
/// `/usr/bin/lcm-spy` passes `-Xincgc`, which Java 17 rejects, so shoal starts `lcm.spy.Spy`
/// itself; lcm-spy finds message types through the `CLASSPATH` environment variable.
pub fn lcm_spy_command(jar: &Path, lcm_url: Option<&str>) -> Command {
    let mut cmd = Command::new("java");
    cmd.env("CLASSPATH", jar)
        .arg("-Djava.net.preferIPv4Stack=true")
        .arg("-cp")
        .arg(format!("{LCM_JAR}:{JCHART2D_JAR}"))
        .arg("lcm.spy.Spy");
    if let Some(url) = lcm_url {
        cmd.arg(format!("--lcm-url={url}"));
    }
    cmd
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_depends_on_content_not_order() {
        let a = Schema {
            name: "a".into(),
            text: "struct a_t { int8_t x; }".into(),
        };
        let b = Schema {
            name: "b".into(),
            text: "struct b_t { int8_t y; }".into(),
        };
        assert_eq!(
            content_hash(&[a.clone(), b.clone()]),
            content_hash(&[b.clone(), a.clone()])
        );
        let c = Schema {
            name: "b".into(),
            text: "struct b_t { int16_t y; }".into(),
        };
        assert_ne!(content_hash(&[a.clone(), b]), content_hash(&[a, c]));
    }
}
