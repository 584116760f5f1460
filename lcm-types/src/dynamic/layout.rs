//! Precompiled layouts: a [`TypeSet`] flattened into index-based records the codec walks fast.

use crate::codegen::{Dim, Primitive, TypeRef, TypeSet};
use std::collections::HashSet;
use std::sync::{Mutex, OnceLock};

/// Interns a name for the `&'static str` fields of [`crate::DecodeError`]. Each distinct name
/// is stored once per process, so repeated registries do not grow memory.
pub(crate) fn intern(s: &str) -> &'static str {
    static NAMES: OnceLock<Mutex<HashSet<&'static str>>> = OnceLock::new();
    let mut names = NAMES
        .get_or_init(|| Mutex::new(HashSet::new()))
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some(&n) = names.get(s) {
        return n;
    }
    let leaked: &'static str = Box::leak(s.to_string().into_boxed_str());
    names.insert(leaked);
    leaked
}

#[derive(Debug, Clone)]
pub(crate) enum ElemL {
    Prim(Primitive),
    /// Index of the struct's layout and its minimum encoded size.
    Struct {
        index: usize,
        min_size: usize,
    },
}

#[derive(Debug, Clone, Copy)]
pub(crate) enum DimL {
    Fixed(usize),
    /// Index of the length member within the struct.
    Var(usize),
}

#[derive(Debug, Clone)]
pub(crate) struct MemberL {
    pub name: String,
    /// `type_t.member`, as generated code names it in errors.
    pub err: &'static str,
    pub elem: ElemL,
    pub dims: Vec<DimL>,
}

impl MemberL {
    /// Encoded size of a fixed-size primitive element.
    pub fn elem_size(&self) -> Option<usize> {
        match self.elem {
            ElemL::Prim(p) => p.wire_size(),
            ElemL::Struct { .. } => None,
        }
    }

    pub fn elem_min(&self) -> usize {
        match self.elem {
            ElemL::Prim(p) => p.min_wire_size(),
            ElemL::Struct { min_size, .. } => min_size,
        }
    }

    /// Level `j` is copied in bulk (as generated code does): fixed-size primitive elements
    /// and every inner dimension fixed.
    pub fn bulk(&self, j: usize) -> bool {
        j < self.dims.len()
            && self.elem_size().is_some()
            && self.dims[j + 1..]
                .iter()
                .all(|d| matches!(d, DimL::Fixed(_)))
    }

    /// Number of scalars below one element of level `j` when all inner dims are fixed.
    pub fn inner_fixed(&self, j: usize) -> usize {
        self.dims[j + 1..].iter().fold(1usize, |acc, d| match d {
            DimL::Fixed(n) => acc.saturating_mul(*n),
            DimL::Var(_) => acc,
        })
    }

    /// Minimum encoded size of one element of level `j`, given the length values decoded so
    /// far (the same figure generated code passes to `check_count`).
    pub fn row_bytes(&self, j: usize, ints: &[i64]) -> usize {
        let mut fixed = self.elem_min();
        let mut vars = Vec::new();
        for d in &self.dims[j + 1..] {
            match d {
                DimL::Fixed(n) => fixed = fixed.saturating_mul(*n),
                DimL::Var(i) => vars.push(ints.get(*i).copied().unwrap_or(0)),
            }
        }
        crate::runtime::row_size(&vars, fixed)
    }
}

#[derive(Debug, Clone)]
pub(crate) struct Layout {
    pub type_name: &'static str,
    pub fingerprint: u64,
    pub recursive: bool,
    pub members: Vec<MemberL>,
}

/// Compiles every type of `ts` (layouts are indexed like `ts.structs()`).
pub(crate) fn compile(ts: &TypeSet) -> Vec<Layout> {
    let positions: std::collections::HashMap<String, usize> = ts
        .structs()
        .iter()
        .enumerate()
        .map(|(i, s)| (s.full_name(), i))
        .collect();
    let index = |name: &str| positions.get(name).copied();
    ts.structs()
        .iter()
        .map(|s| {
            let info = ts.info(&s.full_name());
            let members = s
                .members
                .iter()
                .map(|m| {
                    let elem = match &m.ty {
                        TypeRef::Primitive(p) => ElemL::Prim(*p),
                        TypeRef::Struct(t) => ElemL::Struct {
                            // A resolved TypeSet has every referenced type.
                            index: index(t).unwrap_or(0),
                            min_size: ts.info(t).map_or(0, |i| i.min_wire_size),
                        },
                    };
                    let dims = m
                        .dims
                        .iter()
                        .map(|d| match d {
                            Dim::Fixed { size, .. } => DimL::Fixed(*size),
                            Dim::Var { member, .. } => DimL::Var(
                                s.members
                                    .iter()
                                    .position(|e| &e.name == member)
                                    .unwrap_or(0),
                            ),
                        })
                        .collect();
                    MemberL {
                        name: m.name.clone(),
                        err: intern(&format!("{}.{}", s.name, m.name)),
                        elem,
                        dims,
                    }
                })
                .collect();
            Layout {
                type_name: intern(&s.full_name()),
                fingerprint: info.map_or(0, |i| i.fingerprint),
                recursive: info.is_some_and(|i| i.recursive),
                members,
            }
        })
        .collect()
}
