//! A resolved set of LCM types: every reference found, recursion checked, fingerprints computed.

use super::ast::{Pos, StructDef, TypeRef};
use super::fingerprint;
use super::{Error, Result};
use std::collections::{BTreeSet, HashMap};
use std::path::Path;

/// Facts about one type, computed over the whole set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TypeInfo {
    /// The fingerprint lcm-gen computes (what goes on the wire).
    pub fingerprint: u64,
    /// Smallest possible encoded body (variable arrays empty, strings empty), saturating.
    pub min_wire_size: usize,
    /// True when the type can (indirectly) contain itself; decoders guard its nesting depth.
    pub recursive: bool,
}

/// All parsed types with references resolved.
#[derive(Debug, Clone, Default)]
pub struct TypeSet {
    structs: Vec<StructDef>,
    index: HashMap<String, usize>,
    info: Vec<TypeInfo>,
}

impl TypeSet {
    /// Resolves `structs`: no duplicate type names, every referenced type present, no type that
    /// contains itself except through a variable-length array.
    pub fn new(structs: Vec<StructDef>) -> Result<Self> {
        let mut index = HashMap::new();
        for (i, s) in structs.iter().enumerate() {
            if let Some(&j) = index.get(&s.full_name()) {
                let first: &StructDef = &structs[j];
                return Err(Error::at(
                    &s.file,
                    s.pos,
                    format!(
                        "duplicate type {} (first declared at {}:{})",
                        s.full_name(),
                        first.file,
                        first.pos
                    ),
                ));
            }
            index.insert(s.full_name(), i);
        }
        // Edges: (from, to, through a variable dim, member position).
        let mut edges: Vec<Vec<(usize, bool, Pos)>> = vec![Vec::new(); structs.len()];
        for (i, s) in structs.iter().enumerate() {
            for m in &s.members {
                if let TypeRef::Struct(name) = &m.ty {
                    let Some(&j) = index.get(name) else {
                        return Err(Error::at(
                            &s.file,
                            m.ty_pos,
                            format!(
                                "unknown type `{name}` (member `{}` of {})",
                                m.name,
                                s.full_name()
                            ),
                        ));
                    };
                    edges[i].push((j, m.dims.iter().any(|d| d.is_var()), m.pos));
                }
            }
        }
        // First, iteratively: every later pass (and the dynamic codec) recurses along members.
        let scc = tarjan(&edges);
        check_nesting_depth(&structs, &edges, &scc)?;
        check_infinite_recursion(&structs, &edges)?;
        let mut set = Self {
            structs,
            index,
            info: Vec::new(),
        };
        let mut min_memo = HashMap::new();
        let mut fp_memo = HashMap::new();
        for i in 0..set.structs.len() {
            let recursive = scc.iter().filter(|&&c| c == scc[i]).count() > 1
                || edges[i].iter().any(|&(j, _, _)| j == i);
            let fp = set.fingerprint_rec(i, &mut Vec::new(), &scc, &mut fp_memo);
            let min = set.min_size(i, &mut min_memo);
            set.info.push(TypeInfo {
                fingerprint: fp,
                min_wire_size: min,
                recursive,
            });
        }
        Ok(set)
    }

    /// Parses and resolves `(file name, text)` pairs.
    pub fn from_sources(sources: &[(&str, &str)]) -> Result<Self> {
        let mut all = Vec::new();
        for (name, text) in sources {
            all.extend(super::parse_str(name, text)?);
        }
        Self::new(all)
    }

    /// Parses and resolves schema files.
    pub fn from_files<P: AsRef<Path>>(paths: &[P]) -> Result<Self> {
        let mut all = Vec::new();
        for p in paths {
            all.extend(super::parse_file(p)?);
        }
        Self::new(all)
    }

    /// Parses and resolves every `*.lcm` under `dir` (recursively).
    pub fn from_dir(dir: impl AsRef<Path>) -> Result<Self> {
        Self::from_files(&super::find_schema_files(dir)?)
    }

    /// A new set with `more` types added (this one is unchanged on error).
    pub fn with(&self, more: Vec<StructDef>) -> Result<Self> {
        let mut all = self.structs.clone();
        all.extend(more);
        Self::new(all)
    }

    /// Types in the order they were given.
    pub fn structs(&self) -> &[StructDef] {
        &self.structs
    }

    /// The type called `full_name` (`package.name_t`, or `name_t` without a package).
    pub fn get(&self, full_name: &str) -> Option<&StructDef> {
        self.index.get(full_name).map(|&i| &self.structs[i])
    }

    /// Fingerprint, smallest encoded size and recursion of the type called `full_name`.
    pub fn info(&self, full_name: &str) -> Option<TypeInfo> {
        self.index.get(full_name).map(|&i| self.info[i])
    }

    /// The fingerprint lcm-gen computes for the type called `full_name` (the 8 bytes that
    /// start its encoded messages).
    pub fn fingerprint(&self, full_name: &str) -> Option<u64> {
        self.info(full_name).map(|i| i.fingerprint)
    }

    /// Every package that has at least one type (`""` for types without a package).
    pub fn packages(&self) -> BTreeSet<String> {
        self.structs.iter().map(|s| s.package.clone()).collect()
    }

    fn fingerprint_rec(
        &self,
        i: usize,
        path: &mut Vec<usize>,
        scc: &[usize],
        memo: &mut HashMap<(usize, Vec<usize>), u64>,
    ) -> u64 {
        if path.contains(&i) {
            return 0;
        }
        // Only ancestors in the same strongly connected component can be reached again.
        let mut key_path: Vec<usize> = path.iter().copied().filter(|&p| scc[p] == scc[i]).collect();
        key_path.sort_unstable();
        let key = (i, key_path);
        if let Some(&v) = memo.get(&key) {
            return v;
        }
        let s = &self.structs[i];
        let base = fingerprint::base_hash(s);
        path.push(i);
        let mut nested = Vec::new();
        for m in &s.members {
            if let TypeRef::Struct(name) = &m.ty {
                if let Some(&j) = self.index.get(name) {
                    nested.push(self.fingerprint_rec(j, path, scc, memo));
                }
            }
        }
        path.pop();
        let v = fingerprint::finish(base, nested);
        memo.insert(key, v);
        v
    }

    fn min_size(&self, i: usize, memo: &mut HashMap<usize, usize>) -> usize {
        if let Some(&v) = memo.get(&i) {
            return v;
        }
        let mut total: usize = 0;
        for m in &self.structs[i].members {
            if m.dims.iter().any(|d| d.is_var()) {
                continue;
            }
            let count = m.dims.iter().fold(1usize, |acc, d| match d {
                super::ast::Dim::Fixed { size, .. } => acc.saturating_mul(*size),
                super::ast::Dim::Var { .. } => 0,
            });
            let elem = match &m.ty {
                TypeRef::Primitive(p) => p.min_wire_size(),
                // Non-variable struct members never form cycles (checked in `new`).
                TypeRef::Struct(name) => match self.index.get(name) {
                    Some(&j) => self.min_size(j, memo),
                    None => 0,
                },
            };
            total = total.saturating_add(count.saturating_mul(elem));
        }
        memo.insert(i, total);
        total
    }
}

/// The deepest chain of struct members a schema may have. The resolver's passes, the
/// generated code and the dynamic codec recurse once per level, so a deeper chain (a
/// 30 000-type chain in a `--types` directory) would overflow the stack; lcm-gen has no such
/// limit, but no real message nests anywhere near this deep.
pub const MAX_TYPE_DEPTH: usize = 256;

/// Fails when a chain of struct members may be longer than [`MAX_TYPE_DEPTH`] types. The bound
/// is the longest path through the strongly connected components, each counted by its size:
/// no simple path through the types (what every recursive pass follows) is longer. Iterative,
/// so it cannot overflow itself.
fn check_nesting_depth(
    structs: &[StructDef],
    edges: &[Vec<(usize, bool, Pos)>],
    scc: &[usize],
) -> Result<()> {
    let ncomp = scc.iter().max().map_or(0, |&c| c + 1);
    let mut size = vec![0usize; ncomp];
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); ncomp];
    for (v, &c) in scc.iter().enumerate() {
        size[c] += 1;
        members[c].push(v);
    }
    // Tarjan numbers a component after every component it reaches: edges go to lower ids.
    let mut depth = vec![0usize; ncomp];
    // The component reached next on the deepest chain (for the message).
    let mut via: Vec<Option<usize>> = vec![None; ncomp];
    for c in 0..ncomp {
        let mut best = 0;
        for &v in &members[c] {
            for &(w, _, _) in &edges[v] {
                let d = scc[w];
                if d != c && depth[d] > best {
                    best = depth[d];
                    via[c] = Some(d);
                }
            }
        }
        depth[c] = size[c].saturating_add(best);
    }
    let Some((c, &d)) = depth.iter().enumerate().max_by_key(|&(_, d)| *d) else {
        return Ok(());
    };
    if d <= MAX_TYPE_DEPTH {
        return Ok(());
    }
    let Some(s) = members.get(c).and_then(|m| m.first()).map(|&v| &structs[v]) else {
        return Ok(());
    };
    let next = via[c]
        .and_then(|n| members[n].first())
        .map(|&v| format!(" (through {}, ...)", structs[v].full_name()))
        .unwrap_or_default();
    Err(Error::at(
        &s.file,
        s.pos,
        format!(
            "{} nests struct members {d} types deep{next}; at most {MAX_TYPE_DEPTH} levels are supported",
            s.full_name()
        ),
    ))
}

/// A cycle made only of members without a variable dimension would have infinite size.
fn check_infinite_recursion(
    structs: &[StructDef],
    edges: &[Vec<(usize, bool, Pos)>],
) -> Result<()> {
    // 0 = unvisited, 1 = on the stack, 2 = done. `stack` holds (node, edge index taken).
    fn visit(
        i: usize,
        edges: &[Vec<(usize, bool, Pos)>],
        state: &mut [u8],
        stack: &mut Vec<(usize, usize)>,
    ) -> Option<Vec<(usize, usize)>> {
        state[i] = 1;
        for (k, &(j, var, _)) in edges[i].iter().enumerate() {
            if var {
                continue;
            }
            stack.push((i, k));
            if state[j] == 1 {
                let from = stack.iter().position(|&(n, _)| n == j).unwrap_or(0);
                return Some(stack[from..].to_vec());
            }
            if state[j] == 0 {
                if let Some(cycle) = visit(j, edges, state, stack) {
                    return Some(cycle);
                }
            }
            stack.pop();
        }
        state[i] = 2;
        None
    }
    let mut state = vec![0u8; structs.len()];
    for i in 0..structs.len() {
        if state[i] != 0 {
            continue;
        }
        let Some(cycle) = visit(i, edges, &mut state, &mut Vec::new()) else {
            continue;
        };
        let (start, first_edge) = cycle[0];
        let s = &structs[start];
        let via: Vec<String> = cycle
            .iter()
            .map(|&(n, k)| {
                let target = edges[n][k].0;
                let member = structs[n]
                    .members
                    .iter()
                    .filter(|m| matches!(m.ty, TypeRef::Struct(_)))
                    .nth(k)
                    .map_or("?", |m| m.name.as_str());
                format!("{member} ({})", structs[target].full_name())
            })
            .collect();
        return Err(Error::at(
            &s.file,
            edges[start][first_edge].2,
            format!(
                "{} contains itself via {} without a variable-length array, so it would have infinite size",
                s.full_name(),
                via.join(" -> ")
            ),
        ));
    }
    Ok(())
}

/// Strongly connected components (Tarjan, with an explicit stack so that no schema can
/// overflow the call stack); returns the component id of each node. A component gets its id
/// after every component it reaches, so edges between components go to lower ids.
fn tarjan(edges: &[Vec<(usize, bool, Pos)>]) -> Vec<usize> {
    const NONE: usize = usize::MAX;
    let n = edges.len();
    let mut index = vec![NONE; n];
    let mut low = vec![0usize; n];
    let mut on = vec![false; n];
    let mut stack: Vec<usize> = Vec::new();
    let mut comp = vec![0usize; n];
    let (mut next, mut ncomp) = (0usize, 0usize);
    // The DFS path: (node, index of the next edge to follow).
    let mut call: Vec<(usize, usize)> = Vec::new();
    for root in 0..n {
        if index[root] != NONE {
            continue;
        }
        index[root] = next;
        low[root] = next;
        next += 1;
        stack.push(root);
        on[root] = true;
        call.push((root, 0));
        while let Some(top) = call.last_mut() {
            let v = top.0;
            if let Some(&(w, _, _)) = edges[v].get(top.1) {
                top.1 += 1;
                if index[w] == NONE {
                    index[w] = next;
                    low[w] = next;
                    next += 1;
                    stack.push(w);
                    on[w] = true;
                    call.push((w, 0));
                } else if on[w] {
                    low[v] = low[v].min(index[w]);
                }
                continue;
            }
            call.pop();
            if low[v] == index[v] {
                while let Some(w) = stack.pop() {
                    on[w] = false;
                    comp[w] = ncomp;
                    if w == v {
                        break;
                    }
                }
                ncomp += 1;
            }
            if let Some(&(u, _)) = call.last() {
                low[u] = low[u].min(low[v]);
            }
        }
    }
    comp
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(text: &str) -> Result<TypeSet> {
        TypeSet::from_sources(&[("t.lcm", text)])
    }

    #[test]
    fn unknown_and_duplicate_types() {
        let e = set("package p;\nstruct x_t {\n  q.y_t a;\n}").unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.lcm:3:3: error: unknown type `q.y_t` (member `a` of p.x_t)"
        );
        let e = set("package p; struct x_t { int8_t a; }\nstruct x_t { int8_t a; }").unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.lcm:2:8: error: duplicate type p.x_t (first declared at t.lcm:1:19)"
        );
    }

    #[test]
    fn recursion_needs_a_variable_dimension() {
        assert!(set("package p; struct n_t { int32_t k; n_t c[k]; }").is_ok());
        assert!(set("package p; struct n_t { int32_t k; n_t c[k][2]; }").is_ok());
        assert!(set("package p; struct n_t { int32_t k; n_t c[2][k]; }").is_ok());
        let e = set("package p; struct n_t { int32_t k; n_t c; }").unwrap_err();
        assert!(e.message.contains("infinite size"), "{e}");
        assert_eq!((e.line, e.col), (1, 40));
        let e = set("package p; struct a_t { b_t b[3]; } struct b_t { a_t a; }").unwrap_err();
        assert!(e.message.contains("infinite size"), "{e}");
        let ts =
            set("package p; struct a_t { int8_t n; b_t b[n]; } struct b_t { a_t a; }").unwrap();
        assert!(ts.info("p.a_t").unwrap().recursive);
        assert!(ts.info("p.b_t").unwrap().recursive);
    }

    #[test]
    fn min_wire_sizes() {
        let ts = set(
            "package p; struct a_t { int8_t n; double d[n]; string s; boolean b[2][3]; } struct b_t { a_t a[2]; int64_t x; }",
        )
        .unwrap();
        assert_eq!(ts.info("p.a_t").unwrap().min_wire_size, 1 + 5 + 6);
        assert_eq!(ts.info("p.b_t").unwrap().min_wire_size, 2 * 12 + 8);
        assert!(!ts.info("p.b_t").unwrap().recursive);
    }
}
