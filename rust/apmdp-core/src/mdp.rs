//! Sparse MDPs: CSR (state -> action rows -> successors) or a deterministic successor table.

use std::ops::Range;
use std::sync::OnceLock;

use crate::error::ModelError;
use crate::stop::{copied, filled, Interrupted, Poller};

/// Largest supported number of states, rows or entries (ids are stored as `u32`).
pub const MAX_IDS: usize = u32::MAX as usize - 1;

/// Probabilities of a row must sum to 1 within this tolerance.
pub const ROW_SUM_TOL: f64 = 1e-9;

/// Block length of scans that poll the stop flag once per block.
const POLL_BLOCK: usize = crate::stop::POLL_EVERY;

/// The transition structure of an [`Mdp`].
#[derive(Debug, Clone)]
pub enum Transitions {
    /// Every state has `n_actions` rows; row `s * n_actions + a` goes to `succ[row]` with
    /// probability 1.
    Deterministic {
        /// Actions per state.
        n_actions: usize,
        /// Successor of every row.
        succ: Vec<u32>,
    },
    /// CSR: rows of state `s` are `state_ptr[s]..state_ptr[s+1]`; entries of row `r` are
    /// `row_ptr[r]..row_ptr[r+1]` in `col` (successor) and `prob`.
    Sparse {
        /// Row range of each state (length `n_states + 1`).
        state_ptr: Vec<usize>,
        /// Entry range of each row (length `n_rows + 1`).
        row_ptr: Vec<usize>,
        /// Successor of each entry.
        col: Vec<u32>,
        /// Probability of each entry (zero-probability entries are dropped on construction).
        prob: Vec<f64>,
    },
}

/// Predecessor lists, built once on first use: for each state the rows leading to it.
#[derive(Debug)]
pub(crate) struct Predecessors {
    /// `rows[ptr[t]..ptr[t+1]]` are the rows with `t` among their successors.
    pub ptr: Vec<usize>,
    /// Row ids.
    pub rows: Vec<u32>,
    /// The state of each row (sparse models only; empty for deterministic ones).
    pub row_state: Vec<u32>,
    /// The state of each row of `rows`, aligned with it (sparse models only: a backward
    /// search reads them in sequence instead of looking each row up in `row_state`).
    pub states: Vec<u32>,
}

/// Entry probabilities as indices into a table of their distinct values.
#[derive(Debug)]
pub(crate) struct PackedProbs {
    /// Distinct probabilities.
    pub table: Vec<f64>,
    /// Index of each entry's probability in `table`.
    pub idx: Vec<u16>,
}

impl PackedProbs {
    /// `Ok(None)` when there are more than 65536 distinct values.
    fn new(prob: &[f64], poll: &Poller<'_>) -> Result<Option<Self>, Interrupted> {
        let mut index: rustc_hash::FxHashMap<u64, u16> = rustc_hash::FxHashMap::default();
        let mut table = Vec::new();
        let mut idx = Vec::with_capacity(prob.len());
        let mut recent = [(u64::MAX, 0u16); 4];
        for &p in prob {
            poll.tick(1)?;
            let bits = p.to_bits();
            if let Some(&(_, i)) = recent.iter().find(|(b, _)| *b == bits) {
                idx.push(i);
                continue;
            }
            let i = match index.get(&bits) {
                Some(&i) => i,
                None => {
                    if table.len() > u16::MAX as usize {
                        return Ok(None);
                    }
                    let i = table.len() as u16;
                    index.insert(bits, i);
                    table.push(p);
                    i
                }
            };
            recent.rotate_right(1);
            recent[0] = (bits, i);
            idx.push(i);
        }
        Ok(Some(PackedProbs { table, idx }))
    }
}

/// Hints the CPU to fetch `s[i]` into the cache (nothing when `i` is out of bounds or on
/// other architectures): for searches whose next reads are known some steps ahead.
#[inline(always)]
pub(crate) fn prefetch<T>(s: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if i < s.len() {
        // SAFETY: the pointer is in bounds, and a prefetch only loads a cache line (it
        // reads nothing into the program and cannot fault).
        unsafe {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            _mm_prefetch::<_MM_HINT_T0>(s.as_ptr().add(i) as *const i8);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (s, i);
}

/// A sparse model's rows with their self-loops folded in, for min-cost Gauss-Seidel.
///
/// A row `r` of state `s` with cost `c`, self-loop probability `p = sum of p(s|s,r)` and
/// other entries `p_t` has the Q-value `c + p V(s) + sum_t p_t V(t)`; its fixed point in
/// `V(s)` is `(c + sum_t p_t V(t)) / (1 - p)`. With every row so folded the Bellman
/// equation has the same solution (a row is optimal at the fixed point iff its folded
/// value is), and a Gauss-Seidel sweep no longer waits a sweep for the state's own old
/// value. A row's probabilities (the self-loop dropped, the others divided by `1 - p`) are
/// a *pattern* shared by every row with the same probabilities: per row only a 16-bit
/// pattern id, per entry only the successor.
#[derive(Debug)]
pub(crate) struct Folded {
    /// Entry range of each row in `col` (length `n_rows + 1`).
    pub rp: Vec<u32>,
    /// Successors other than the row's own state.
    pub col: Vec<u32>,
    /// Pattern of each row.
    pub pat: Vec<u16>,
    /// The patterns.
    pub pats: Vec<Pattern>,
    /// Per pattern, contiguous: the other entries' probabilities divided by `1 - p`.
    pub probs: Vec<f64>,
}

/// The probabilities of folded rows (see [`Folded`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pattern {
    /// Its first probability in [`Folded::probs`].
    pub off: u32,
    /// Its number of entries (the self-loop dropped).
    pub len: u32,
    /// `1 / (1 - p)` (`+inf` for a row that only loops).
    pub scale: f64,
    /// The self-loop probability `p`.
    pub self_p: f64,
}

/// Most patterns a [`Folded`] model holds (ids are 16-bit).
const MAX_PATTERNS: usize = 1 << 16;

impl Folded {
    /// `Ok(None)` when the model is too large for 32-bit entry ids, has more than
    /// [`MAX_PATTERNS`] patterns, or has a row whose self-loop leaves no probability to
    /// fold with (`1 - p <= 0` with other entries: rounding in an almost pure self-loop).
    fn new(
        state_ptr: &[usize],
        row_ptr: &[usize],
        col: &[u32],
        prob: &[f64],
        poll: &Poller<'_>,
    ) -> Result<Option<Self>, Interrupted> {
        let n_rows = row_ptr.len() - 1;
        if col.len() >= u32::MAX as usize {
            return Ok(None);
        }
        let mut index: rustc_hash::FxHashMap<Box<[u64]>, u16> = Default::default();
        let (mut pats, mut probs) = (Vec::new(), Vec::new());
        let mut rp = Vec::with_capacity(n_rows + 1);
        let mut out_col = Vec::with_capacity(col.len());
        let mut pat = Vec::with_capacity(n_rows);
        rp.push(0u32);
        // The key of a row: its self-loop probability, then the other probabilities.
        let mut key: Vec<u64> = Vec::new();
        let mut recent: [(usize, u16); 4] = [(usize::MAX, 0); 4];
        let mut keys: Vec<Box<[u64]>> = Vec::new();
        for s in 0..state_ptr.len() - 1 {
            poll.tick(state_ptr[s + 1] - state_ptr[s])?;
            for r in state_ptr[s]..state_ptr[s + 1] {
                let mut p_self = 0.0;
                key.clear();
                key.push(0);
                for e in row_ptr[r]..row_ptr[r + 1] {
                    if col[e] as usize == s {
                        p_self += prob[e];
                    } else {
                        out_col.push(col[e]);
                        key.push(prob[e].to_bits());
                    }
                }
                key[0] = p_self.to_bits();
                rp.push(out_col.len() as u32);
                let hit = recent
                    .iter()
                    .find(|(k, _)| *k != usize::MAX && *keys[*k] == *key)
                    .map(|&(_, i)| i);
                let id = match hit.or_else(|| index.get(&key[..]).copied()) {
                    Some(i) => i,
                    None => {
                        let rest = 1.0 - p_self;
                        let dead = key.len() == 1;
                        if !(rest > 0.0 || dead) || pats.len() >= MAX_PATTERNS {
                            return Ok(None);
                        }
                        let i = pats.len() as u16;
                        pats.push(Pattern {
                            off: probs.len() as u32,
                            len: (key.len() - 1) as u32,
                            scale: if rest > 0.0 {
                                1.0 / rest
                            } else {
                                f64::INFINITY
                            },
                            self_p: p_self,
                        });
                        probs.extend(key[1..].iter().map(|&b| f64::from_bits(b) / rest));
                        index.insert(key.clone().into_boxed_slice(), i);
                        keys.push(key.clone().into_boxed_slice());
                        i
                    }
                };
                if hit.is_none() {
                    recent.rotate_right(1);
                    recent[0] = (id as usize, id);
                }
                pat.push(id);
            }
        }
        Ok(Some(Folded {
            rp,
            col: out_col,
            pat,
            pats,
            probs,
        }))
    }
}

/// A finite MDP with per-row costs, validated on construction.
///
/// ```
/// use apmdp_core::Mdp;
/// // Two states; state 0 has two actions: stay, or move to state 1.
/// let mdp = Mdp::from_successors(2, &[0, 1, 1, 1], None).unwrap();
/// assert_eq!(mdp.n_states(), 2);
/// assert_eq!(mdp.n_rows(), 4);
/// assert!(Mdp::from_successors(2, &[0, 2, 1, 1], None).is_err());
/// ```
#[derive(Debug)]
pub struct Mdp {
    n_states: usize,
    trans: Transitions,
    cost: Option<Vec<f64>>,
    preds: OnceLock<Predecessors>,
    packed: OnceLock<Option<PackedProbs>>,
    folded: OnceLock<Option<Folded>>,
}

fn to_ptr(
    field: &'static str,
    v: &[i64],
    of: &'static str,
    end: usize,
    poll: &Poller<'_>,
) -> Result<Vec<usize>, ModelError> {
    if v[0] != 0 {
        return Err(ModelError::PointerStart { field, got: v[0] });
    }
    for i in 1..v.len() {
        poll.tick(1)?;
        if v[i] < v[i - 1] {
            return Err(ModelError::NotMonotone {
                field,
                index: i,
                prev: v[i - 1],
                next: v[i],
            });
        }
    }
    let last = v[v.len() - 1];
    if last != end as i64 {
        return Err(ModelError::PointerEnd {
            field,
            got: last,
            expected: end,
            of,
        });
    }
    Ok(v.iter().map(|&x| x as usize).collect())
}

fn check_cost(
    cost: Option<&[f64]>,
    n_rows: usize,
    poll: &Poller<'_>,
) -> Result<Option<Vec<f64>>, ModelError> {
    match cost {
        None => Ok(None),
        Some(c) => {
            if c.len() != n_rows {
                return Err(ModelError::Length {
                    field: "cost",
                    got: c.len(),
                    expected: n_rows,
                });
            }
            for (block, part) in c.chunks(POLL_BLOCK).enumerate() {
                poll.tick(part.len())?;
                if let Some((i, &x)) = part.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                    return Err(ModelError::BadNumber {
                        field: "cost",
                        index: block * POLL_BLOCK + i,
                        value: x,
                        expected: "expected a finite number",
                    });
                }
            }
            Ok(Some(c.to_vec()))
        }
    }
}

impl Mdp {
    /// Builds an MDP from CSR arrays, validating every rule.
    ///
    /// * `state_ptr` (length `n_states + 1`): rows of state `s` are `state_ptr[s]..state_ptr[s+1]`;
    ///   starts at 0, monotone, every state has at least one row, ends at `n_rows`.
    /// * `row_ptr` (length `n_rows + 1`): entries of row `r`; starts at 0, monotone, every row
    ///   has at least one entry, ends at `col.len()`.
    /// * `col`: successor states in `[0, n_states)`; `prob`: finite, in `[0, 1]`, each row
    ///   summing to 1 within [`ROW_SUM_TOL`].
    /// * `cost` (optional, length `n_rows`): finite per-row cost (default 1 per row).
    ///
    /// ```
    /// use apmdp_core::Mdp;
    /// // State 0: one action reaching 0 or 1 with probability 1/2 each; state 1: a self-loop.
    /// let mdp = Mdp::from_csr(&[0, 1, 2], &[0, 2, 3], &[0, 1, 1], &[0.5, 0.5, 1.0], None).unwrap();
    /// assert_eq!(mdp.n_rows(), 2);
    /// let err = Mdp::from_csr(&[0, 1, 2], &[0, 2, 3], &[0, 1, 1], &[0.5, 0.4, 1.0], None);
    /// assert!(err.unwrap_err().to_string().contains("row 0"));
    /// ```
    pub fn from_csr(
        state_ptr: &[i64],
        row_ptr: &[i64],
        col: &[i64],
        prob: &[f64],
        cost: Option<&[f64]>,
    ) -> Result<Self, ModelError> {
        Self::from_csr_with_stop(state_ptr, row_ptr, col, prob, cost, &|| false)
    }

    /// [`Mdp::from_csr`], polling `stop` (see [`crate::stop`]): fails with
    /// [`ModelError::Interrupted`] once it returns true.
    pub fn from_csr_with_stop(
        state_ptr: &[i64],
        row_ptr: &[i64],
        col: &[i64],
        prob: &[f64],
        cost: Option<&[f64]>,
        stop: &dyn Fn() -> bool,
    ) -> Result<Self, ModelError> {
        let poll = Poller::new(stop);
        if state_ptr.len() < 2 {
            return Err(ModelError::Empty { field: "state_ptr" });
        }
        if row_ptr.is_empty() {
            return Err(ModelError::Empty { field: "row_ptr" });
        }
        let n_states = state_ptr.len() - 1;
        let n_rows = row_ptr.len() - 1;
        for (field, v) in [
            ("n_states", n_states),
            ("n_rows", n_rows),
            ("n_entries", col.len()),
        ] {
            if v > MAX_IDS {
                return Err(ModelError::TooLarge {
                    field,
                    value: v,
                    max: MAX_IDS,
                });
            }
        }
        if prob.len() != col.len() {
            return Err(ModelError::Length {
                field: "prob",
                got: prob.len(),
                expected: col.len(),
            });
        }
        let sp = to_ptr(
            "state_ptr",
            state_ptr,
            "row_ptr - 1 (the number of rows)",
            n_rows,
            &poll,
        )?;
        for s in 0..n_states {
            poll.tick(1)?;
            if sp[s + 1] == sp[s] {
                return Err(ModelError::NoActions {
                    state: s,
                    next: s + 1,
                    value: state_ptr[s],
                });
            }
        }
        let rp = to_ptr("row_ptr", row_ptr, "col", col.len(), &poll)?;
        let mut new_rp = Vec::with_capacity(rp.len());
        let mut new_col = Vec::with_capacity(col.len());
        let mut new_prob = Vec::with_capacity(prob.len());
        new_rp.push(0usize);
        for r in 0..n_rows {
            poll.tick(rp[r + 1] - rp[r] + 1)?;
            if rp[r + 1] == rp[r] {
                return Err(ModelError::NoSuccessors {
                    row: r,
                    next: r + 1,
                    value: row_ptr[r],
                });
            }
            let mut sum = 0.0;
            for e in rp[r]..rp[r + 1] {
                let c = col[e];
                if c < 0 || c as usize >= n_states {
                    return Err(ModelError::SuccessorOutOfRange {
                        row: r,
                        entry: e,
                        value: c,
                        n_states,
                    });
                }
                let p = prob[e];
                if !p.is_finite() || !(0.0..=1.0).contains(&p) {
                    return Err(ModelError::BadProbability {
                        row: r,
                        entry: e,
                        value: p,
                    });
                }
                sum += p;
                if p > 0.0 {
                    new_col.push(c as u32);
                    new_prob.push(p);
                }
            }
            if (sum - 1.0).abs() > ROW_SUM_TOL {
                return Err(ModelError::BadRowSum { row: r, sum });
            }
            new_rp.push(new_col.len());
        }
        let cost = check_cost(cost, n_rows, &poll)?;
        Ok(Mdp {
            n_states,
            trans: Transitions::Sparse {
                state_ptr: sp,
                row_ptr: new_rp,
                col: new_col,
                prob: new_prob,
            },
            cost,
            preds: OnceLock::new(),
            packed: OnceLock::new(),
            folded: OnceLock::new(),
        })
    }

    /// Builds a deterministic MDP from a successor table in row-major order: row
    /// `s * n_actions + a` moves to `succ[row]` with probability 1.
    pub fn from_successors<I: Copy + Into<i64>>(
        n_actions: usize,
        succ: &[I],
        cost: Option<&[f64]>,
    ) -> Result<Self, ModelError> {
        Self::from_successors_with_stop(n_actions, succ, cost, &|| false)
    }

    /// [`Mdp::from_successors`], polling `stop` (see [`crate::stop`]): fails with
    /// [`ModelError::Interrupted`] once it returns true. The table may hold any integer
    /// type that widens to `i64` (a 32-bit table is read in place).
    pub fn from_successors_with_stop<I: Copy + Into<i64>>(
        n_actions: usize,
        succ: &[I],
        cost: Option<&[f64]>,
        stop: &dyn Fn() -> bool,
    ) -> Result<Self, ModelError> {
        let poll = Poller::new(stop);
        if n_actions == 0 {
            return Err(ModelError::BadScalar {
                field: "n_actions",
                value: "0".into(),
                expected: "expected at least 1".into(),
            });
        }
        if succ.is_empty() {
            return Err(ModelError::Empty { field: "succ" });
        }
        if succ.len() % n_actions != 0 {
            return Err(ModelError::BadScalar {
                field: "len(succ)",
                value: succ.len().to_string(),
                expected: format!("expected a multiple of n_actions = {n_actions}"),
            });
        }
        let n_states = succ.len() / n_actions;
        if succ.len() > MAX_IDS {
            return Err(ModelError::TooLarge {
                field: "n_rows",
                value: succ.len(),
                max: MAX_IDS,
            });
        }
        let mut out = Vec::with_capacity(succ.len());
        for (i, &t) in succ.iter().enumerate() {
            poll.tick(1)?;
            let t: i64 = t.into();
            if t < 0 || t as usize >= n_states {
                return Err(ModelError::SuccessorOutOfRange {
                    row: i,
                    entry: i,
                    value: t,
                    n_states,
                });
            }
            out.push(t as u32);
        }
        let cost = check_cost(cost, succ.len(), &poll)?;
        Ok(Mdp {
            n_states,
            trans: Transitions::Deterministic {
                n_actions,
                succ: out,
            },
            cost,
            preds: OnceLock::new(),
            packed: OnceLock::new(),
            folded: OnceLock::new(),
        })
    }

    /// Builds from already validated parts (used by the product construction).
    pub(crate) fn from_parts(n_states: usize, trans: Transitions, cost: Option<Vec<f64>>) -> Self {
        Mdp {
            n_states,
            trans,
            cost,
            preds: OnceLock::new(),
            packed: OnceLock::new(),
            folded: OnceLock::new(),
        }
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// Number of state-action rows.
    pub fn n_rows(&self) -> usize {
        match &self.trans {
            Transitions::Deterministic { succ, .. } => succ.len(),
            Transitions::Sparse { row_ptr, .. } => row_ptr.len() - 1,
        }
    }

    /// Number of stored successor entries (after dropping zero probabilities).
    pub fn n_entries(&self) -> usize {
        match &self.trans {
            Transitions::Deterministic { succ, .. } => succ.len(),
            Transitions::Sparse { col, .. } => col.len(),
        }
    }

    /// Whether every row has a single successor stored as a table.
    pub fn is_deterministic(&self) -> bool {
        matches!(self.trans, Transitions::Deterministic { .. })
    }

    /// The transition structure.
    pub fn transitions(&self) -> &Transitions {
        &self.trans
    }

    /// Per-row costs, if given (`None` means 1 per row).
    pub fn cost(&self) -> Option<&[f64]> {
        self.cost.as_deref()
    }

    /// Cost of row `row` (1 when no costs were given).
    #[inline(always)]
    pub fn row_cost(&self, row: usize) -> f64 {
        match &self.cost {
            None => 1.0,
            Some(c) => c[row],
        }
    }

    /// The rows of state `s`.
    #[inline(always)]
    pub fn rows(&self, s: usize) -> Range<usize> {
        match &self.trans {
            Transitions::Deterministic { n_actions, .. } => s * n_actions..(s + 1) * n_actions,
            Transitions::Sparse { state_ptr, .. } => state_ptr[s]..state_ptr[s + 1],
        }
    }

    /// Calls `f(successor, probability)` for every entry of `row`.
    #[inline(always)]
    pub fn for_each_successor(&self, row: usize, mut f: impl FnMut(usize, f64)) {
        match &self.trans {
            Transitions::Deterministic { succ, .. } => f(succ[row] as usize, 1.0),
            Transitions::Sparse {
                row_ptr, col, prob, ..
            } => {
                for e in row_ptr[row]..row_ptr[row + 1] {
                    f(col[e] as usize, prob[e]);
                }
            }
        }
    }

    /// The most likely successor of `row` (the first listed among equally likely ones).
    pub fn most_likely_successor(&self, row: usize) -> usize {
        let mut best = (usize::MAX, -1.0);
        self.for_each_successor(row, |t, p| {
            if p > best.1 {
                best = (t, p);
            }
        });
        best.0
    }

    /// The probabilities of a sparse model as 16-bit indices into a table of distinct
    /// values, built once on first use; `None` for deterministic models and when there are
    /// more than 65536 distinct probabilities.
    pub(crate) fn packed_probs(
        &self,
        poll: &Poller<'_>,
    ) -> Result<Option<&PackedProbs>, Interrupted> {
        if let Some(p) = self.packed.get() {
            return Ok(p.as_ref());
        }
        let built = match &self.trans {
            Transitions::Sparse { prob, .. } => PackedProbs::new(prob, poll)?,
            Transitions::Deterministic { .. } => None,
        };
        Ok(self.packed.get_or_init(|| built).as_ref())
    }

    /// The rows with their self-loops folded in ([`Folded`]), built once on first use;
    /// `None` for deterministic models and for those [`Folded`] cannot hold.
    pub(crate) fn folded(&self, poll: &Poller<'_>) -> Result<Option<&Folded>, Interrupted> {
        if let Some(f) = self.folded.get() {
            return Ok(f.as_ref());
        }
        let built = match &self.trans {
            Transitions::Sparse {
                state_ptr,
                row_ptr,
                col,
                prob,
            } => Folded::new(state_ptr, row_ptr, col, prob, poll)?,
            Transitions::Deterministic { .. } => None,
        };
        Ok(self.folded.get_or_init(|| built).as_ref())
    }

    /// The predecessor lists, built on first use (polling the stop flag).
    pub(crate) fn predecessors(&self, poll: &Poller<'_>) -> Result<&Predecessors, Interrupted> {
        if let Some(p) = self.preds.get() {
            return Ok(p);
        }
        let built = self.build_predecessors(poll)?;
        Ok(self.preds.get_or_init(|| built))
    }

    /// The state owning `row`; for sparse models [`Mdp::predecessors`] must have been
    /// built.
    #[inline(always)]
    pub(crate) fn row_state(&self, pred: &Predecessors, row: usize) -> usize {
        match &self.trans {
            Transitions::Deterministic { n_actions, .. } => row / n_actions,
            Transitions::Sparse { .. } => pred.row_state[row] as usize,
        }
    }

    /// The state of predecessor entry `k` (the row `pred.rows[k]`'s state).
    #[inline(always)]
    pub(crate) fn pred_state(&self, pred: &Predecessors, k: usize) -> usize {
        match &self.trans {
            Transitions::Deterministic { n_actions, .. } => pred.rows[k] as usize / n_actions,
            Transitions::Sparse { .. } => pred.states[k] as usize,
        }
    }

    fn build_predecessors(&self, poll: &Poller<'_>) -> Result<Predecessors, Interrupted> {
        let n = self.n_states;
        let n_rows = self.n_rows();
        let mut count = filled(n + 1, 0usize, poll)?;
        let mut row_state = Vec::new();
        if let Transitions::Sparse { state_ptr, .. } = &self.trans {
            row_state = filled(n_rows, 0u32, poll)?;
            for s in 0..n {
                poll.tick(1)?;
                row_state[state_ptr[s]..state_ptr[s + 1]].fill(s as u32);
            }
        }
        for r in 0..n_rows {
            poll.tick(1)?;
            self.for_each_successor(r, |t, _| count[t + 1] += 1);
        }
        for t in 0..n {
            poll.at(t)?;
            count[t + 1] += count[t];
        }
        let mut fill = copied(&count, poll)?;
        let mut rows = filled(count[n], 0u32, poll)?;
        let sparse = !row_state.is_empty();
        let mut states = filled(if sparse { count[n] } else { 0 }, 0u32, poll)?;
        for r in 0..n_rows {
            poll.tick(1)?;
            let s = row_state.get(r).copied().unwrap_or(0);
            self.for_each_successor(r, |t, _| {
                rows[fill[t]] = r as u32;
                if sparse {
                    states[fill[t]] = s;
                }
                fill[t] += 1;
            });
        }
        Ok(Predecessors {
            ptr: count,
            rows,
            row_state,
            states,
        })
    }
}
