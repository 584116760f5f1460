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
        check_infinite_recursion(&structs, &edges)?;
        let scc = tarjan(&edges);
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

    pub fn get(&self, full_name: &str) -> Option<&StructDef> {
        self.index.get(full_name).map(|&i| &self.structs[i])
    }

    pub fn info(&self, full_name: &str) -> Option<TypeInfo> {
        self.index.get(full_name).map(|&i| self.info[i])
    }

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

/// Strongly connected components (Tarjan); returns the component id of each node.
fn tarjan(edges: &[Vec<(usize, bool, Pos)>]) -> Vec<usize> {
    struct St<'a> {
        edges: &'a [Vec<(usize, bool, Pos)>],
        index: Vec<Option<usize>>,
        low: Vec<usize>,
        on: Vec<bool>,
        stack: Vec<usize>,
        next: usize,
        comp: Vec<usize>,
        ncomp: usize,
    }
    fn strong(st: &mut St<'_>, v: usize) {
        st.index[v] = Some(st.next);
        st.low[v] = st.next;
        st.next += 1;
        st.stack.push(v);
        st.on[v] = true;
        for k in 0..st.edges[v].len() {
            let w = st.edges[v][k].0;
            match st.index[w] {
                None => {
                    strong(st, w);
                    st.low[v] = st.low[v].min(st.low[w]);
                }
                Some(iw) if st.on[w] => st.low[v] = st.low[v].min(iw),
                Some(_) => {}
            }
        }
        if Some(st.low[v]) == st.index[v] {
            while let Some(w) = st.stack.pop() {
                st.on[w] = false;
                st.comp[w] = st.ncomp;
                if w == v {
                    break;
                }
            }
            st.ncomp += 1;
        }
    }
    let n = edges.len();
    let mut st = St {
        edges,
        index: vec![None; n],
        low: vec![0; n],
        on: vec![false; n],
        stack: Vec::new(),
        next: 0,
        comp: vec![0; n],
        ncomp: 0,
    };
    for v in 0..n {
        if st.index[v].is_none() {
            strong(&mut st, v);
        }
    }
    st.comp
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
