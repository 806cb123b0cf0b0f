//! Which reductions the right-hand side accumulates inside a loop over the same elements instead of
//! in a pass of their own: the plan that the Rust emitter and the JIT both follow.
//!
//! The chain's sprocket torques are sums of the tooth forces (`S_MG = sum(i in 1..n, F_MG[i])`)
//! that the chain's own loop computes anyway for each element's acceleration. Computed in that loop,
//! each force is computed once, the elements are read once, and the sum is made of exactly the
//! forces the chain feels. A sum qualifies when only the scalar derivatives read it: a loop that
//! read it would need it before it is complete.

use std::collections::HashSet;

use crate::expr::ExprId;
use crate::ir::FlatModel;
use crate::sparsity::{loop_offsets, LoopRows, Structure};

/// For each loop of `st` (in its order), the sums accumulated in it, in increasing order: those the
/// scalar derivatives read and no loop does (directly or through another sum), over the loop's
/// range, whose bodies read no offset beyond the loop's peeled rows, and that no other sum reads
/// (that one would be computed before the loop).
pub fn rhs_fusion(model: &FlatModel, st: &Structure) -> Vec<Vec<u32>> {
    let arena = &model.arena;
    let roots: Vec<ExprId> = model.equations.iter().map(|e| e.rhs).collect();
    let loop_roots: Vec<ExprId> =
        model.loops.iter().flat_map(|l| l.equations.iter().map(|e| e.rhs)).collect();
    let in_loops: HashSet<u32> = arena.sums_needed(&loop_roots).into_iter().collect();
    let needed = arena.sums_needed(&roots);
    let bodies: Vec<ExprId> = needed.iter().map(|&k| arena.sum_info(k).body).collect();
    let read_by_sums: HashSet<u32> = arena.sums_needed(&bodies).into_iter().collect();
    let mut plan: Vec<Vec<u32>> = st.loops.iter().map(|_| Vec::new()).collect();
    for k in needed {
        let info = arena.sum_info(k);
        if in_loops.contains(&k) || read_by_sums.contains(&k) {
            continue;
        }
        let mut offsets = (0, 0);
        loop_offsets(arena, info.body, &mut offsets);
        let fits = |lr: &LoopRows| {
            let (kmin, kmax) = if lr.cyclic { (lr.kmin.min(0), lr.kmax.max(0)) } else { (0, 0) };
            lr.size == info.size && offsets.0 >= kmin && offsets.1 <= kmax
        };
        if let Some(l) = st.loops.iter().position(fits) {
            plan[l].push(k);
        }
    }
    plan
}

/// The sums the right-hand side computes before its loops, given the plan `fused` of
/// [`rhs_fusion`], in evaluation order: those the scalar and loop equations need and those the fused
/// sums' bodies read, less the fused ones (which the loops accumulate).
pub fn sums_before_loops(model: &FlatModel, fused: &[Vec<u32>]) -> Vec<u32> {
    let arena = &model.arena;
    let fused_set: HashSet<u32> = fused.iter().flatten().copied().collect();
    let roots: Vec<ExprId> = model
        .equations
        .iter()
        .chain(model.loops.iter().flat_map(|l| l.equations.iter()))
        .map(|e| e.rhs)
        .chain(fused.iter().flatten().map(|&k| arena.sum_info(k).body))
        .collect();
    arena.sums_needed(&roots).into_iter().filter(|k| !fused_set.contains(k)).collect()
}
