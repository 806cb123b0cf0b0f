//! Linear algebra for the implicit integrator: LU factorisation of `c I - J`, where `J` is a
//! model's Jacobian given as values on its CSR pattern ([`crate::system::System::jacobian_pattern`]).
//!
//! The models of this project have Jacobians of one shape: a long chain whose states couple only
//! to their neighbours (a band, closed into a cycle by the loop), a few states that every chain
//! state depends on or that depend on every chain state (the sprocket angles and speeds, whose rows
//! read `sum()` reductions over the chain), and small dense blocks (the drives). [`Lu`] exploits
//! that shape without being told about it, from the pattern alone:
//!
//! 1. **Border.** States whose row and column have many entries (more than
//!    [`border_threshold`]) are put in a border. Without them, the rest of the graph is a cycle
//!    plus small components.
//! 2. **Band.** The remaining states are ordered by reverse Cuthill-McKee on the symmetrised
//!    pattern. On a cycle RCM walks both ways from its start, so the cyclic corner ends up inside
//!    a narrow band without any low-rank correction.
//! 3. **Factorisation.** With the permuted matrix `[B C; D E]` (B banded, the border last), `B` is
//!    factored by a banded LU with partial pivoting (as LAPACK's `dgbtf2`), `Z = B^-1 C` is
//!    computed column by column and the Schur complement `S = E - D Z` is factored densely with
//!    partial pivoting. A solve is then two banded solves' worth of work plus `O(m n)` for the
//!    border of size `m`.
//!
//! A column of `C` is nonzero only near the states its border state acts on, and `B^-1` spreads it
//! with a geometric decay; the tail would be subnormal numbers, which made the arithmetic of the
//! solves about a hundred times slower. Values far below the rounding error are therefore set to
//! zero ([`TINY`], [`Z_REL`]) and the border columns are only visited over their nonzero range.
//!
//! The symbolic part (border, ordering, band widths, where every pattern entry goes) is computed
//! once by [`Lu::analyse`]; [`Lu::factor`] only fills in values and factors. When the pattern has
//! no useful structure (small systems, or a band that would be wider than a quarter of the
//! matrix) the whole matrix is factored densely with partial pivoting instead.

// Index loops over several arrays at once read more clearly than zipped iterators here.
#![allow(clippy::needless_range_loop)]

use std::collections::VecDeque;

/// Values of at most this magnitude are set to zero in the banded solves \[decision\]. A solve with a
/// right-hand side that is nonzero only in a few places (a border column) produces values that
/// decay geometrically along the band and end up subnormal, and arithmetic on subnormal numbers is
/// about a hundred times slower than on normal ones (it made the conveyor's solves take most of a
/// run's time). No physical quantity in SI units comes near 1e-200, and multipliers below 1e-100
/// would be needed to make a subnormal out of a value above it.
pub const TINY: f64 = 1e-200;

/// Entries of `Z = B^-1 C` smaller than this times their column's largest entry are set to zero.
pub const Z_REL: f64 = 1e-30;

/// Systems up to this size are always factored densely.
pub const DENSE_MAX: usize = 48;

/// The entry count (off-diagonal entries of a state's row plus its column) above which a state
/// goes into the border: three times the median count plus four, but at most `4 sqrt(n)` and at
/// least 16. A chain state has about ten, a state read by or reading a `sum()` over the chain one
/// per chain element.
pub fn border_threshold(counts: &[usize]) -> usize {
    let n = counts.len();
    let mut sorted = counts.to_vec();
    sorted.sort_unstable();
    let median = sorted.get(n / 2).copied().unwrap_or(0);
    let cap = (4.0 * (n as f64).sqrt()) as usize;
    (3 * median + 4).min(cap).max(16)
}

/// Where one entry of the CSR pattern goes in the factored storage.
#[derive(Clone, Copy, Debug)]
enum Slot {
    /// Index into the band storage.
    Band(usize),
    /// Border columns `C`: index into `z` (column-major, `nb` rows).
    C(usize),
    /// Border rows `D`: index into `d_vals`.
    D(usize),
    /// Border block `E`: index into `s` (row-major, `m` x `m`).
    E(usize),
    /// Dense storage: index into `dense` (row-major).
    Dense(usize),
}

/// A reusable LU factorisation of `c I - J` on a fixed sparsity pattern.
#[derive(Clone, Debug)]
pub struct Lu {
    n: usize,
    /// Where each CSR entry goes.
    slots: Vec<Slot>,
    /// Where each diagonal element goes (the diagonal is always stored, even if not in the pattern).
    diag_slots: Vec<Slot>,
    kind: Kind,
}

#[derive(Clone, Debug)]
enum Kind {
    Dense { a: Vec<f64>, piv: Vec<usize> },
    Bordered(Box<Bordered>),
}

#[derive(Clone, Debug)]
struct Bordered {
    /// `perm[new] = old`: band states first (RCM order), then the border.
    perm: Vec<usize>,
    /// Band size and border size.
    nb: usize,
    m: usize,
    kl: usize,
    ku: usize,
    /// Leading dimension of the band storage, `2 kl + ku + 1`.
    ldab: usize,
    ab: Vec<f64>,
    ipiv: Vec<usize>,
    /// `C`, then after factorisation `Z = B^-1 C`, column-major with `nb` rows.
    z: Vec<f64>,
    /// The border rows `D` in CSR form over the band columns (new indices).
    d_ptr: Vec<usize>,
    d_col: Vec<usize>,
    d_vals: Vec<f64>,
    /// The rows `z_lo[k] .. z_hi[k]` outside which column `k` of `Z` is zero (after flushing).
    z_lo: Vec<usize>,
    z_hi: Vec<usize>,
    /// `E`, then after factorisation the LU of `S = E - D Z`, row-major `m` x `m`.
    s: Vec<f64>,
    s_piv: Vec<usize>,
    /// Work vectors.
    w1: Vec<f64>,
    w2: Vec<f64>,
}

impl Bordered {
    /// The band storage index of `(i, j)`, new indices, `j - ku - kl <= i <= j + kl`.
    #[inline]
    fn bidx(&self, i: usize, j: usize) -> usize {
        j * self.ldab + self.kl + self.ku + i - j
    }
}

/// Why a factorisation failed.
#[derive(Clone, Debug, PartialEq)]
pub struct Singular;

impl Lu {
    /// The symbolic analysis of the pattern (`row_ptr`, sorted `col_idx`) of an `n` x `n` matrix.
    pub fn analyse(n: usize, row_ptr: &[usize], col_idx: &[usize]) -> Lu {
        Lu::analyse_with(n, row_ptr, col_idx, DENSE_MAX)
    }

    /// As [`Lu::analyse`], factoring densely only up to `dense_max` states (for tests of the
    /// structured path on small systems).
    pub fn analyse_with(n: usize, row_ptr: &[usize], col_idx: &[usize], dense_max: usize) -> Lu {
        assert_eq!(row_ptr.len(), n + 1, "the CSR row pointer must have n + 1 entries");
        if n <= dense_max {
            return Lu::dense(n, row_ptr, col_idx);
        }
        // Symmetrised adjacency without the diagonal, and entry counts per row and column.
        let mut count = vec![0usize; n];
        for r in 0..n {
            for &c in &col_idx[row_ptr[r]..row_ptr[r + 1]] {
                if c != r {
                    count[r] += 1;
                    count[c] += 1;
                }
            }
        }
        let thr = border_threshold(&count);
        let in_border: Vec<bool> = count.iter().map(|&c| c > thr).collect();
        let mut lay = layout(n, row_ptr, col_idx, &in_border);
        // A cycle (the chain loop) gets a band twice as wide as a path from RCM, which walks it both
        // ways. It is cut by moving the second breadth-first level around the largest component's
        // start node into the border (a level separates the levels before it from those after it,
        // so what remains of a cycle is a path and a small piece). The cut is kept when it lowers
        // the estimated work of one factorisation and its solves.
        if let Some(s0) = lay.start {
            let mut cut = in_border.clone();
            let mut seen = in_border.clone();
            seen[s0] = true;
            let mut level = vec![s0];
            for _ in 0..2 {
                let mut next = Vec::new();
                for &v in &level {
                    for &w in &lay.adj[v] {
                        if !seen[w] {
                            seen[w] = true;
                            next.push(w);
                        }
                    }
                }
                level = next;
            }
            for &w in &level {
                cut[w] = true;
            }
            let trial = layout(n, row_ptr, col_idx, &cut);
            if trial.cost() < lay.cost() {
                lay = trial;
            }
        }
        let Layout { perm, inv, nb, m, kl, ku, .. } = lay;
        let ldab = 2 * kl + ku + 1;
        // A band wider than a quarter of the matrix, or a large border, is not worth the structure.
        if ldab * 4 > nb || m * m > n * 4 {
            return Lu::dense(n, row_ptr, col_idx);
        }
        // The border rows D in CSR over band columns.
        let mut d_ptr = vec![0usize; m + 1];
        let mut d_col = Vec::new();
        let mut d_pos = vec![usize::MAX; row_ptr[n]];
        for bi in 0..m {
            let r = perm[nb + bi];
            let mut cols: Vec<(usize, usize)> = (row_ptr[r]..row_ptr[r + 1])
                .filter(|&p| inv[col_idx[p]] < nb)
                .map(|p| (inv[col_idx[p]], p))
                .collect();
            cols.sort_unstable();
            for (j, p) in cols {
                d_pos[p] = d_col.len();
                d_col.push(j);
            }
            d_ptr[bi + 1] = d_col.len();
        }
        let b = Bordered {
            perm,
            nb,
            m,
            kl,
            ku,
            ldab,
            ab: vec![0.0; ldab * nb],
            ipiv: vec![0; nb],
            z: vec![0.0; nb * m],
            z_lo: vec![0; m],
            z_hi: vec![nb; m],
            d_vals: vec![0.0; d_col.len()],
            d_ptr,
            d_col,
            s: vec![0.0; m * m],
            s_piv: vec![0; m],
            w1: vec![0.0; nb],
            w2: vec![0.0; m],
        };
        let slot = |r: usize, c: usize, p: Option<usize>| -> Slot {
            let (i, j) = (inv[r], inv[c]);
            match (i < nb, j < nb) {
                (true, true) => Slot::Band(b.bidx(i, j)),
                (true, false) => Slot::C((j - nb) * nb + i),
                (false, true) => Slot::D(d_pos[p.expect("a D entry comes from the pattern")]),
                (false, false) => Slot::E((i - nb) * m + (j - nb)),
            }
        };
        let mut slots = Vec::with_capacity(row_ptr[n]);
        for r in 0..n {
            for p in row_ptr[r]..row_ptr[r + 1] {
                slots.push(slot(r, col_idx[p], Some(p)));
            }
        }
        let diag_slots = (0..n).map(|i| slot(i, i, None)).collect();
        Lu { n, slots, diag_slots, kind: Kind::Bordered(Box::new(b)) }
    }

    fn dense(n: usize, row_ptr: &[usize], col_idx: &[usize]) -> Lu {
        let mut slots = Vec::with_capacity(row_ptr[n]);
        for r in 0..n {
            for &c in &col_idx[row_ptr[r]..row_ptr[r + 1]] {
                slots.push(Slot::Dense(r * n + c));
            }
        }
        let diag_slots = (0..n).map(|i| Slot::Dense(i * n + i)).collect();
        Lu { n, slots, diag_slots, kind: Kind::Dense { a: vec![0.0; n * n], piv: vec![0; n] } }
    }

    /// The number of unknowns.
    pub fn n(&self) -> usize {
        self.n
    }

    /// A description of the structure found: `dense n` or `band n_b (kl, ku) + border m`.
    pub fn describe(&self) -> String {
        match &self.kind {
            Kind::Dense { .. } => format!("dense {}", self.n),
            Kind::Bordered(b) => format!("band {} (kl {}, ku {}) + border {}", b.nb, b.kl, b.ku, b.m),
        }
    }

    /// Factors `c I - J`, with `jac` the Jacobian's values on the pattern given to [`Lu::analyse`].
    pub fn factor(&mut self, c: f64, jac: &[f64]) -> Result<(), Singular> {
        assert_eq!(jac.len(), self.slots.len(), "the Jacobian values must match the pattern");
        match &mut self.kind {
            Kind::Dense { a, piv } => {
                a.iter_mut().for_each(|v| *v = 0.0);
                for (s, &v) in self.slots.iter().zip(jac) {
                    if let Slot::Dense(k) = s {
                        a[*k] -= v;
                    }
                }
                for s in &self.diag_slots {
                    if let Slot::Dense(k) = s {
                        a[*k] += c;
                    }
                }
                dense_lu(self.n, a, piv)
            }
            Kind::Bordered(b) => {
                b.ab.iter_mut().for_each(|v| *v = 0.0);
                // Z is zero outside its columns' ranges; until the factorisation has found the new
                // ranges, they are the whole columns (so that a failed one leaves nothing behind).
                let nb = b.nb;
                for k in 0..b.m {
                    let (lo, hi) = (b.z_lo[k], b.z_hi[k]);
                    b.z[k * nb + lo..k * nb + hi].iter_mut().for_each(|v| *v = 0.0);
                    b.z_lo[k] = 0;
                    b.z_hi[k] = nb;
                }
                b.s.iter_mut().for_each(|v| *v = 0.0);
                let put = |b: &mut Bordered, s: Slot, v: f64| match s {
                    Slot::Band(k) => b.ab[k] += v,
                    Slot::C(k) => b.z[k] += v,
                    Slot::D(k) => b.d_vals[k] = v,
                    Slot::E(k) => b.s[k] += v,
                    Slot::Dense(_) => unreachable!("no dense slots in a bordered factorisation"),
                };
                for (&s, &v) in self.slots.iter().zip(jac) {
                    put(b, s, -v);
                }
                for &s in &self.diag_slots {
                    put(b, s, c);
                }
                b.factor()
            }
        }
    }

    /// Solves `(c I - J) x = rhs` in place with the last factorisation.
    pub fn solve(&mut self, rhs: &mut [f64]) {
        assert_eq!(rhs.len(), self.n);
        match &mut self.kind {
            Kind::Dense { a, piv } => dense_solve(self.n, a, piv, rhs),
            Kind::Bordered(b) => b.solve(rhs),
        }
    }
}

impl Bordered {
    fn factor(&mut self) -> Result<(), Singular> {
        let (n, kl, ku) = (self.nb, self.kl, self.ku);
        let kv = kl + ku;
        // Banded LU with partial pivoting (LAPACK dgbtf2); `ju` is the last column that row
        // interchanges so far can have filled.
        let mut ju = 0usize;
        for j in 0..n {
            let km = kl.min(n - 1 - j);
            let mut jp = 0;
            let mut best = self.ab[self.bidx(j, j)].abs();
            for i in 1..=km {
                let v = self.ab[self.bidx(j + i, j)].abs();
                if v > best {
                    best = v;
                    jp = i;
                }
            }
            self.ipiv[j] = j + jp;
            if best == 0.0 || !best.is_finite() {
                return Err(Singular);
            }
            ju = ju.max((j + ku + jp).min(n - 1));
            if jp != 0 {
                for c in j..=ju {
                    let (p, q) = (self.bidx(j, c), self.bidx(j + jp, c));
                    self.ab.swap(p, q);
                }
            }
            let ldab = self.ldab;
            let piv = self.ab[j * ldab + kv];
            let inv = 1.0 / piv;
            // Column j's multipliers: rows j+1 ..= j+km, stored contiguously after the diagonal.
            let (head, tail) = self.ab.split_at_mut((j + 1) * ldab);
            let lcol = &mut head[j * ldab + kv + 1..j * ldab + kv + 1 + km];
            lcol.iter_mut().for_each(|v| *v *= inv);
            if km > 0 {
                for c in j + 1..=ju {
                    // Column c's rows j ..= j+km start at c*ldab + kv - (c - j).
                    let off = (c - j - 1) * ldab + kv - (c - j);
                    let ujc = tail[off];
                    if ujc != 0.0 {
                        for (t, l) in tail[off + 1..off + 1 + km].iter_mut().zip(lcol.iter()) {
                            *t -= l * ujc;
                        }
                    }
                }
            }
        }
        let m = self.m;
        if m == 0 {
            return Ok(());
        }
        // Z = B^-1 C, column by column. A column of C is nonzero only near the states its border
        // state acts on (a sprocket's wrap), and B^-1 spreads it with a geometric decay along the
        // chain, so most of the column would end in subnormal numbers, on which the arithmetic of
        // the later solves is a hundred times slower. [`Bordered::z_solve`] sets entries below
        // `Z_REL` times the column's largest to zero (far below the rounding error of the
        // factorisation, which is relative to that largest entry) and stops where the rest of the
        // column is zero; the solves and the Schur complement only visit the nonzero range.
        let mut col = std::mem::take(&mut self.w1);
        for k in 0..m {
            col.copy_from_slice(&self.z[k * n..(k + 1) * n]);
            let (lo, hi) = self.z_solve(&mut col);
            self.z_lo[k] = lo;
            self.z_hi[k] = hi;
            self.z[k * n..(k + 1) * n].copy_from_slice(&col);
        }
        self.w1 = col;
        // S = E - D Z, each row of D (sorted columns) restricted to the nonzero range of Z's column.
        for bi in 0..m {
            let (cols, vals) = (
                &self.d_col[self.d_ptr[bi]..self.d_ptr[bi + 1]],
                &self.d_vals[self.d_ptr[bi]..self.d_ptr[bi + 1]],
            );
            for k in 0..m {
                let (lo, hi) = (self.z_lo[k], self.z_hi[k]);
                let (a, b) = (cols.partition_point(|&j| j < lo), cols.partition_point(|&j| j < hi));
                let zc = &self.z[k * n..(k + 1) * n];
                let dot: f64 = cols[a..b].iter().zip(&vals[a..b]).map(|(&j, &dv)| dv * zc[j]).sum();
                self.s[bi * m + k] -= dot;
            }
        }
        dense_lu(m, &mut self.s, &mut self.s_piv)
    }

    /// As [`Bordered::band_solve`], for a right-hand side that is nonzero only in a range (a
    /// column of `C`): the forward pass starts just before the range, values below `Z_REL` times
    /// the largest so far are set to zero, and the backward pass stops once a stretch of `kl + ku`
    /// zeros lies before the range. Returns the range `lo..hi` outside which the result is zero.
    fn z_solve(&self, b: &mut [f64]) -> (usize, usize) {
        let (n, kl, kv, ldab) = (self.nb, self.kl, self.kl + self.ku, self.ldab);
        let Some(c_lo) = b.iter().position(|v| *v != 0.0) else { return (0, 0) };
        let j0 = c_lo.saturating_sub(kl);
        let mut big = 0.0f64;
        for j in j0..n {
            let l = self.ipiv[j];
            if l != j {
                b.swap(l, j);
            }
            let bj = b[j];
            big = big.max(bj.abs());
            if bj.abs() <= (Z_REL * big).max(TINY) {
                b[j] = 0.0;
            } else {
                let lm = kl.min(n - 1 - j);
                let lcol = &self.ab[j * ldab + kv + 1..j * ldab + kv + 1 + lm];
                for (t, l) in b[j + 1..j + 1 + lm].iter_mut().zip(lcol) {
                    *t -= l * bj;
                }
            }
        }
        // Rows before j0 are zero after the forward pass; the backward pass reaches row j only
        // from rows j+1 ..= j+kv.
        let (mut lo, mut hi) = (n, 0);
        big = 0.0;
        for j in (0..n).rev() {
            if j < j0 && lo > j + kv {
                break;
            }
            let col = &self.ab[j * ldab..j * ldab + kv + 1];
            b[j] /= col[kv];
            let bj = b[j];
            big = big.max(bj.abs());
            if bj.abs() <= (Z_REL * big).max(TINY) {
                b[j] = 0.0;
            } else {
                lo = j;
                hi = hi.max(j + 1);
                let up = kv.min(j);
                for (t, u) in b[j - up..j].iter_mut().zip(&col[kv - up..kv]) {
                    *t -= u * bj;
                }
            }
        }
        if hi == 0 {
            (0, 0)
        } else {
            (lo, hi)
        }
    }

    fn band_solve(&self, b: &mut [f64]) {
        let (n, kl, kv, ldab) = (self.nb, self.kl, self.kl + self.ku, self.ldab);
        for j in 0..n {
            let l = self.ipiv[j];
            if l != j {
                b.swap(l, j);
            }
            let bj = b[j];
            if bj.abs() <= TINY {
                // See [`TINY`]: a decaying tail is cut before it becomes subnormal.
                b[j] = 0.0;
            } else {
                let lm = kl.min(n - 1 - j);
                let lcol = &self.ab[j * ldab + kv + 1..j * ldab + kv + 1 + lm];
                for (t, l) in b[j + 1..j + 1 + lm].iter_mut().zip(lcol) {
                    *t -= l * bj;
                }
            }
        }
        for j in (0..n).rev() {
            let col = &self.ab[j * ldab..j * ldab + kv + 1];
            b[j] /= col[kv];
            let bj = b[j];
            if bj.abs() <= TINY {
                b[j] = 0.0;
            } else {
                // Rows j-up ..= j-1 of column j are stored just above the diagonal.
                let up = kv.min(j);
                for (t, u) in b[j - up..j].iter_mut().zip(&col[kv - up..kv]) {
                    *t -= u * bj;
                }
            }
        }
    }

    fn solve(&mut self, rhs: &mut [f64]) {
        let (nb, m) = (self.nb, self.m);
        let mut y = std::mem::take(&mut self.w1);
        let mut x2 = std::mem::take(&mut self.w2);
        for i in 0..nb {
            y[i] = rhs[self.perm[i]];
        }
        self.band_solve(&mut y);
        if m > 0 {
            for bi in 0..m {
                let mut v = rhs[self.perm[nb + bi]];
                for p in self.d_ptr[bi]..self.d_ptr[bi + 1] {
                    v -= self.d_vals[p] * y[self.d_col[p]];
                }
                x2[bi] = v;
            }
            dense_solve(m, &self.s, &self.s_piv, &mut x2);
            for k in 0..m {
                let xk = x2[k];
                let (lo, hi) = (self.z_lo[k], self.z_hi[k]);
                if xk != 0.0 && lo < hi {
                    let zc = &self.z[k * nb + lo..k * nb + hi];
                    for (t, z) in y[lo..hi].iter_mut().zip(zc) {
                        *t -= z * xk;
                    }
                }
            }
            for bi in 0..m {
                rhs[self.perm[nb + bi]] = x2[bi];
            }
        }
        for i in 0..nb {
            rhs[self.perm[i]] = y[i];
        }
        self.w1 = y;
        self.w2 = x2;
    }
}

/// An ordering: the band states in RCM order, then the border, with the band widths.
struct Layout {
    perm: Vec<usize>,
    inv: Vec<usize>,
    nb: usize,
    m: usize,
    kl: usize,
    ku: usize,
    /// The symmetrised adjacency of the band states.
    adj: Vec<Vec<usize>>,
    /// The start node of the largest component.
    start: Option<usize>,
}

impl Layout {
    /// The estimated operation count of one factorisation with its border columns and six solves
    /// (one Rosenbrock step).
    fn cost(&self) -> f64 {
        let (nb, m, kl, ku) = (self.nb as f64, self.m as f64, self.kl as f64, self.ku as f64);
        nb * kl * (2.0 * kl + ku) + (m + 6.0) * nb * (3.0 * kl + ku) + m * m * nb
    }
}

fn layout(n: usize, row_ptr: &[usize], col_idx: &[usize], in_border: &[bool]) -> Layout {
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n];
    for r in 0..n {
        for &c in &col_idx[row_ptr[r]..row_ptr[r + 1]] {
            if c != r && !in_border[r] && !in_border[c] {
                adj[r].push(c);
                adj[c].push(r);
            }
        }
    }
    for a in adj.iter_mut() {
        a.sort_unstable();
        a.dedup();
    }
    let (order, start) = rcm(&adj, in_border);
    let nb = order.len();
    let mut perm = order;
    perm.extend((0..n).filter(|&i| in_border[i]));
    let mut inv = vec![0usize; n];
    for (new, &old) in perm.iter().enumerate() {
        inv[old] = new;
    }
    let (mut kl, mut ku) = (0usize, 0usize);
    for r in 0..n {
        for &c in &col_idx[row_ptr[r]..row_ptr[r + 1]] {
            let (i, j) = (inv[r], inv[c]);
            if i < nb && j < nb {
                if i > j {
                    kl = kl.max(i - j);
                } else {
                    ku = ku.max(j - i);
                }
            }
        }
    }
    Layout { perm, inv, nb, m: n - nb, kl, ku, adj, start }
}

/// Reverse Cuthill-McKee order of the nodes not in the border, component by component, each
/// started from a pseudo-peripheral node of lowest degree; and the start of the largest component.
fn rcm(adj: &[Vec<usize>], in_border: &[bool]) -> (Vec<usize>, Option<usize>) {
    let n = adj.len();
    let mut visited: Vec<bool> = in_border.to_vec();
    let mut order = Vec::with_capacity(n);
    let mut queue = VecDeque::new();
    let mut nodes: Vec<usize> = (0..n).filter(|&i| !in_border[i]).collect();
    nodes.sort_by_key(|&i| adj[i].len());
    let mut largest = (0usize, None);
    for &seed in &nodes {
        if visited[seed] {
            continue;
        }
        let start = pseudo_peripheral(adj, &visited, seed);
        let first = order.len();
        let size_before = order.len();
        visited[start] = true;
        queue.push_back(start);
        while let Some(v) = queue.pop_front() {
            order.push(v);
            let mut next: Vec<usize> = adj[v].iter().copied().filter(|&w| !visited[w]).collect();
            next.sort_by_key(|&w| adj[w].len());
            for w in next {
                visited[w] = true;
                queue.push_back(w);
            }
        }
        order[first..].reverse();
        if order.len() - size_before > largest.0 {
            largest = (order.len() - size_before, Some(start));
        }
    }
    (order, largest.1)
}

/// A node far from `seed` in its component (George and Liu's heuristic: repeated breadth-first
/// searches from the last level's lowest-degree node while the eccentricity grows).
fn pseudo_peripheral(adj: &[Vec<usize>], blocked: &[bool], seed: usize) -> usize {
    let mut start = seed;
    let mut ecc = 0usize;
    for _ in 0..8 {
        let (levels, last) = bfs_levels(adj, blocked, start);
        if levels <= ecc {
            break;
        }
        ecc = levels;
        start = last;
    }
    start
}

/// The number of levels of a breadth-first search from `start` and the lowest-degree node of the
/// last level.
fn bfs_levels(adj: &[Vec<usize>], blocked: &[bool], start: usize) -> (usize, usize) {
    let mut seen = blocked.to_vec();
    let mut level = vec![start];
    seen[start] = true;
    let mut count = 0;
    loop {
        count += 1;
        let mut next = Vec::new();
        for &v in &level {
            for &w in &adj[v] {
                if !seen[w] {
                    seen[w] = true;
                    next.push(w);
                }
            }
        }
        if next.is_empty() {
            let best = *level.iter().min_by_key(|&&v| adj[v].len()).unwrap_or(&start);
            return (count, best);
        }
        level = next;
    }
}

/// LU with partial pivoting of the row-major `n` x `n` matrix `a`, in place.
fn dense_lu(n: usize, a: &mut [f64], piv: &mut [usize]) -> Result<(), Singular> {
    for k in 0..n {
        let mut p = k;
        let mut best = a[k * n + k].abs();
        for i in k + 1..n {
            let v = a[i * n + k].abs();
            if v > best {
                best = v;
                p = i;
            }
        }
        piv[k] = p;
        if best == 0.0 || !best.is_finite() {
            return Err(Singular);
        }
        // Only the columns from k on are swapped (as LINPACK's dgefa), so that the solve can apply
        // each interchange just before its elimination step.
        if p != k {
            for j in k..n {
                a.swap(k * n + j, p * n + j);
            }
        }
        let inv = 1.0 / a[k * n + k];
        for i in k + 1..n {
            let l = a[i * n + k] * inv;
            a[i * n + k] = l;
            if l != 0.0 {
                for j in k + 1..n {
                    a[i * n + j] -= l * a[k * n + j];
                }
            }
        }
    }
    Ok(())
}

fn dense_solve(n: usize, a: &[f64], piv: &[usize], b: &mut [f64]) {
    for k in 0..n {
        b.swap(k, piv[k]);
        let bk = b[k];
        for i in k + 1..n {
            b[i] -= a[i * n + k] * bk;
        }
    }
    for k in (0..n).rev() {
        let mut v = b[k];
        for j in k + 1..n {
            v -= a[k * n + j] * b[j];
        }
        b[k] = v / a[k * n + k];
    }
}
