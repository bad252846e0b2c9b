//! Value iteration: discounted reward, minimum expected cost to a target (stochastic
//! shortest path, after graph analysis) and maximum reach probability.

use std::ops::Range;
use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::error::SolveError;
use crate::graph::{backward, forward, prob1};
use crate::mdp::{Folded, Mdp, Pattern, Transitions};
use crate::plan::{extract, Plan};
use crate::stop::{collect, copied, filled, in_blocks, Interrupted, Poller, POLL_EVERY};

/// Most worker threads a solve accepts (`Options::n_threads`).
pub const MAX_THREADS: usize = 1024;

/// The paper's discount factor (objective [`Objective::Paper`]).
pub const PAPER_GAMMA: f64 = 0.99;
/// The paper's reward on entering a target state.
pub const PAPER_GOAL_REWARD: f64 = 100.0;
/// The paper's reward on entering any other state (a step that is neither goal nor failure).
pub const PAPER_STAY_REWARD: f64 = -1.0;
/// The paper's reward on entering an avoid state.
pub const PAPER_FAIL_REWARD: f64 = -100.0;
/// The paper's tolerance (max |dV| of a sweep).
pub const PAPER_TOL: f64 = 1e-4;
/// The paper's sweep cap.
pub const PAPER_MAX_SWEEPS: u64 = 50;
/// The largest `f64` below 1: what a probability that is not proven to be 1 (by the graph
/// analysis) but rounds to 1 is reported as.
pub(crate) const BELOW_ONE: f64 = 1.0 - f64::EPSILON / 2.0;
/// Default tolerance of every other objective.
pub const DEFAULT_TOL: f64 = 1e-10;
/// Default sweep cap of every other objective.
pub const DEFAULT_MAX_SWEEPS: u64 = 1_000_000;

/// What to optimise.
#[derive(Debug, Clone, Copy)]
pub enum Objective<'a> {
    /// Minimise the expected total row cost until a target state (costs must be > 0; one
    /// per row when the MDP has none). States that cannot reach the target with
    /// probability 1 get `+inf`; with [`Options::lexicographic`] they still get a policy
    /// (maximal probability first, then fewest expected steps: see [`Solution::probability`]).
    MinCost,
    /// Maximise the probability of reaching a target state.
    MaxProb,
    /// Maximise the expected discounted reward
    /// `Q(s, a) = row_reward[a] + sum_s' p(s'|s,a) (arrival_reward[s'] + gamma V(s'))`;
    /// terminal states (target and avoid) keep value 0 and are never updated.
    Discounted {
        /// Discount factor in (0, 1].
        gamma: f64,
        /// Per-row reward (default 0).
        row_reward: Option<&'a [f64]>,
        /// Reward on arriving in each state (default 0).
        arrival_reward: Option<&'a [f64]>,
    },
    /// The paper's discounted reward, computed from the masks: [`Objective::Discounted`]
    /// with gamma [`PAPER_GAMMA`], no row reward and arrival rewards
    /// [`PAPER_GOAL_REWARD`] on target states, [`PAPER_FAIL_REWARD`] on avoid states and
    /// [`PAPER_STAY_REWARD`] elsewhere; [`Order::Auto`] means BFS from the start (index
    /// order without one). Use it with [`Options::for_objective`] (tolerance
    /// [`PAPER_TOL`], at most [`PAPER_MAX_SWEEPS`] sweeps, Gauss-Seidel from V0 = 0).
    ///
    /// ```
    /// use apmdp_core::{solve, Mdp, Objective, ObjectiveKind, Options, Problem};
    /// let mdp = Mdp::from_successors(1, &[1, 2, 2], None).unwrap();
    /// let target = [false, false, true];
    /// let problem = Problem { target: Some(&target), avoid: None, start: Some(0) };
    /// let opts = Options::for_objective(ObjectiveKind::Paper);
    /// let sol = solve(&mdp, Objective::Paper, &problem, &opts, &|| false).unwrap();
    /// assert_eq!(sol.values[1], 100.0);
    /// assert_eq!(sol.values[0], -1.0 + 0.99 * 100.0);
    /// ```
    Paper,
}

impl Objective<'_> {
    /// Its name in the one vocabulary of every layer (see [`ObjectiveKind`]).
    pub fn name(&self) -> &'static str {
        self.kind().name()
    }

    /// Which objective this is, without its arrays.
    pub fn kind(&self) -> ObjectiveKind {
        match self {
            Objective::MinCost => ObjectiveKind::Steps,
            Objective::MaxProb => ObjectiveKind::Reach,
            Objective::Discounted { .. } => ObjectiveKind::Discounted,
            Objective::Paper => ObjectiveKind::Paper,
        }
    }
}

/// The objectives by name: the one vocabulary shared by the core, the binding,
/// `apmdp.solve` and the planners (which take [`ObjectiveKind::PLANNER`]).
///
/// ```
/// use apmdp_core::ObjectiveKind;
/// assert_eq!(ObjectiveKind::from_name("paper"), Some(ObjectiveKind::Paper));
/// assert_eq!(ObjectiveKind::Steps.name(), "steps");
/// assert_eq!(ObjectiveKind::from_name("min-cost"), None);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObjectiveKind {
    /// [`Objective::MinCost`]: minimum expected number of actions (or cost).
    Steps,
    /// [`Objective::MaxProb`]: maximum probability of reaching the target.
    Reach,
    /// [`Objective::Discounted`]: expected discounted reward with given rewards.
    Discounted,
    /// [`Objective::Paper`]: the paper's discounted reward and settings.
    Paper,
}

impl ObjectiveKind {
    /// Every objective, in documentation order.
    pub const ALL: [ObjectiveKind; 4] = [
        ObjectiveKind::Steps,
        ObjectiveKind::Reach,
        ObjectiveKind::Discounted,
        ObjectiveKind::Paper,
    ];
    /// The objectives the planners take (their rewards need no per-state input).
    pub const PLANNER: [ObjectiveKind; 2] = [ObjectiveKind::Steps, ObjectiveKind::Paper];

    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            ObjectiveKind::Steps => "steps",
            ObjectiveKind::Reach => "reach",
            ObjectiveKind::Discounted => "discounted",
            ObjectiveKind::Paper => "paper",
        }
    }

    /// The objective of a name, `None` for an unknown one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The objective itself, for the kinds that need no arrays (`None` for
    /// [`ObjectiveKind::Discounted`], whose rewards the caller gives).
    pub fn objective(self) -> Option<Objective<'static>> {
        match self {
            ObjectiveKind::Steps => Some(Objective::MinCost),
            ObjectiveKind::Reach => Some(Objective::MaxProb),
            ObjectiveKind::Discounted => None,
            ObjectiveKind::Paper => Some(Objective::Paper),
        }
    }
}

/// Gauss-Seidel (in place) or Jacobi (from the previous sweep's values) updates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// In-place updates in sweep order (the paper's reference).
    GaussSeidel,
    /// Every state from the previous sweep's values; parallel above the size threshold.
    Jacobi,
}

/// The order in which a sweep visits the states it updates.
#[derive(Debug, Clone, Copy)]
pub enum Order<'a> {
    /// The objective's best: reverse BFS from the target when there is one, else BFS from
    /// the start when there is one, else index order.
    Auto,
    /// Ascending state index.
    Index,
    /// Breadth-first discovery order from the start state (needs a start).
    Bfs,
    /// Backward breadth-first order from the target (nearest first, ties by index); states the search
    /// does not reach follow in index order.
    ReverseBfs,
    /// An explicit list of distinct states; updated states missing from it follow in
    /// index order.
    Explicit(&'a [i64]),
}

/// Initial values of the updated states.
#[derive(Debug, Clone, Copy)]
pub enum Init<'a> {
    /// The objective's best: for min-cost without row costs, the length of the shortest
    /// positive-probability path to the target (a lower bound `V0 <= T V0`, exact in
    /// deterministic worlds); 0 otherwise.
    Auto,
    /// The same value everywhere.
    Const(f64),
    /// One value per state.
    Array(&'a [f64]),
}

/// Masks and the start state of one solve.
#[derive(Debug, Clone, Copy, Default)]
pub struct Problem<'a> {
    /// Target states (absorbing goals).
    pub target: Option<&'a [bool]>,
    /// Avoid states (absorbing failures).
    pub avoid: Option<&'a [bool]>,
    /// When given, the solve is restricted to the states reachable from it through
    /// non-terminal states, and a plan from it is extracted.
    pub start: Option<usize>,
}

/// Solver settings.
#[derive(Debug, Clone, Copy)]
pub struct Options<'a> {
    /// Stop when a sweep changes no value by more than this.
    pub tol: f64,
    /// Stop after this many sweeps.
    pub max_sweeps: u64,
    /// Update rule.
    pub method: Method,
    /// Sweep order.
    pub order: Order<'a>,
    /// Initial values.
    pub init: Init<'a>,
    /// Worker threads for parallel (Jacobi) sweeps; 0 = rayon's global pool (all cores).
    /// At most [`MAX_THREADS`]; a pool never gets more threads than the machine's
    /// available parallelism or than there are blocks of 4096 updated states.
    pub n_threads: usize,
    /// Jacobi sweeps run in parallel when they update at least this many states.
    pub parallel_threshold: usize,
    /// Wall-clock budget, counted from the call; checked before and inside every sweep
    /// (the graph analyses before the sweeps are not cut short). Past it the solve stops
    /// with [`Status::Interrupted`].
    pub time_limit: Option<Duration>,
    /// Step cap of the extracted plan (effectively at most the number of states: see
    /// [`extract_plan`](crate::extract_plan)).
    pub max_plan_steps: usize,
    /// Gauss-Seidel over at least this many states in an order other than ascending index
    /// runs on a copy of the model renumbered in sweep order (same arithmetic, same
    /// results, sequential memory access).
    pub reorder_threshold: usize,
    /// [`Objective::MinCost`] only: also solve the states that reach the target with a
    /// probability strictly between 0 and 1, lexicographically: maximise the probability of
    /// reaching the target first, then minimise the expected cost until the run ends (at a
    /// target, an avoid state or a state with probability 0). Fills
    /// [`Solution::probability`] and [`Solution::steps_to_end`]; `values` keep their
    /// meaning (`+inf` off the probability-1 states). No effect on deterministic models
    /// (every state reaching the target does so with probability 1).
    pub lexicographic: bool,
}

impl Default for Options<'_> {
    fn default() -> Self {
        Options {
            tol: DEFAULT_TOL,
            max_sweeps: DEFAULT_MAX_SWEEPS,
            method: Method::GaussSeidel,
            order: Order::Auto,
            init: Init::Auto,
            n_threads: 0,
            parallel_threshold: 100_000,
            time_limit: None,
            max_plan_steps: 100,
            reorder_threshold: 1 << 16,
            lexicographic: false,
        }
    }
}

impl Options<'_> {
    /// The defaults of an objective (those of `apmdp.solve`): [`Options::default`], with the
    /// paper's tolerance and sweep cap for [`ObjectiveKind::Paper`].
    ///
    /// ```
    /// use apmdp_core::{ObjectiveKind, Options, PAPER_MAX_SWEEPS};
    /// assert_eq!(Options::for_objective(ObjectiveKind::Paper).max_sweeps, PAPER_MAX_SWEEPS);
    /// assert_eq!(Options::for_objective(ObjectiveKind::Steps).tol, 1e-10);
    /// ```
    pub fn for_objective(kind: ObjectiveKind) -> Self {
        match kind {
            ObjectiveKind::Paper => Options {
                tol: PAPER_TOL,
                max_sweeps: PAPER_MAX_SWEEPS,
                ..Options::default()
            },
            _ => Options::default(),
        }
    }

    /// The planners' options: [`Options::for_objective`], with plans never capped below the
    /// model's size (a plan never needs more steps than there are states) and, for
    /// [`ObjectiveKind::Steps`], the [`lexicographic`](Options::lexicographic) objective.
    ///
    /// ```
    /// use apmdp_core::{ObjectiveKind, Options};
    /// assert!(Options::planner(ObjectiveKind::Steps).lexicographic);
    /// assert!(!Options::planner(ObjectiveKind::Paper).lexicographic);
    /// assert!(!Options::for_objective(ObjectiveKind::Steps).lexicographic);
    /// ```
    pub fn planner(kind: ObjectiveKind) -> Self {
        Options {
            max_plan_steps: usize::MAX,
            lexicographic: kind == ObjectiveKind::Steps,
            ..Options::for_objective(kind)
        }
    }
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The last sweep changed no value by more than the tolerance.
    Converged,
    /// The sweep cap was reached first.
    SweepCap,
    /// The time limit passed (the stop flag instead fails the solve with
    /// [`SolveError::Interrupted`]).
    Interrupted,
}

/// The result of [`solve`].
#[derive(Debug, Clone)]
pub struct Solution {
    /// Value of every state; `NaN` outside the considered states (not reachable from the
    /// start), `+inf` for min-cost states that cannot reach the target with probability 1.
    pub values: Vec<f64>,
    /// Chosen action (index among the state's rows) per state; -1 for terminal, unsolvable
    /// and unconsidered states.
    pub policy: Vec<i32>,
    /// Sweeps run (the last one partly, when the time limit cut a Gauss-Seidel sweep);
    /// a [`lexicographic`](Options::lexicographic) solve adds those of its two further
    /// value iterations (probabilities, then steps, over the states of probability
    /// strictly between 0 and 1; none when there are no such states).
    pub sweeps: u64,
    /// Bellman updates of single states performed (`sweeps * n_updated`, unless the time
    /// limit cut the last sweep or a lexicographic solve added its further phases).
    pub backups: u64,
    /// The paper-compatible count: sweeps x considered states (terminals included).
    pub backups_paper: u64,
    /// Largest value change in the last sweep (of any phase).
    pub residual: f64,
    /// How the solve ended (the worst of its phases: interrupted, sweep cap, converged).
    pub status: Status,
    /// States considered (reachable from the start, or all).
    pub n_considered: usize,
    /// States updated per sweep (of the first phase: the probability-1 states for
    /// min-cost).
    pub n_updated: usize,
    /// The most likely execution from the start, when a start was given. With
    /// [`Options::lexicographic`] it moves only to successors of positive probability, and it
    /// reaches the target whenever the start's probability is positive: if the most likely
    /// walk closes a cycle (a policy that waits for a slip), the plan is the policy's
    /// shortest path to the target, a step on it that is not its action's most likely
    /// outcome reporting the action of which it is (the move that happened).
    pub plan: Option<Plan>,
    /// [`Options::lexicographic`] min-cost solves only: per state the maximal probability of
    /// reaching the target (exactly 1 on the probability-1 states found by graph analysis
    /// and on targets, exactly 0 where no path reaches the target and on avoid states,
    /// value iteration in between); `NaN` outside the considered states.
    pub probability: Option<Vec<f64>>,
    /// [`Options::lexicographic`] min-cost solves only: per state the expected cost until
    /// the run ends (at a target, an avoid state or a state of probability 0) under
    /// `policy`, which among the rows keeping the maximal probability minimises it:
    /// `values` on the probability-1 states, 0 on targets and avoid states, `+inf` on the
    /// other states of probability 0 (they have no action); `NaN` outside the considered
    /// states.
    pub steps_to_end: Option<Vec<f64>>,
}

// ---------------------------------------------------------------- kernels

/// Row access of a transition structure.
///
/// Invariant relied on by the kernels (unchecked value reads): every successor index that
/// `expect` passes to `f` is smaller than the length of the value array of the solve. All
/// implementations are built from validated models (successors < n_states) or from
/// [`Local::new`] (successors < the local value count), and every solve passes value arrays
/// of exactly that length.
trait Tr: Sync {
    fn rows(&self, s: usize) -> Range<usize>;
    fn expect(&self, row: usize, f: impl Fn(usize) -> f64) -> f64;
    /// The factor of a row's cost ([`FoldTr`]: `1 / (1 - p_self)`; min-cost only).
    #[inline(always)]
    fn cost_scale(&self, _row: usize) -> f64 {
        1.0
    }
    /// A row's Q-value in the model's own terms from the one the backup computed and the
    /// state's value `vs` ([`FoldTr`] unfolds the self-loop; others return `q`).
    #[inline(always)]
    fn unfold(&self, _row: usize, q: f64, _vs: f64) -> f64 {
        q
    }
}

/// A state pointer stored as `usize` (the model's) or `u32` (a renumbered copy's).
trait Ix: Copy + Sync {
    fn ix(self) -> usize;
}
impl Ix for usize {
    #[inline(always)]
    fn ix(self) -> usize {
        self
    }
}
impl Ix for u32 {
    #[inline(always)]
    fn ix(self) -> usize {
        self as usize
    }
}

/// Rows with their self-loops folded in ([`Folded`]): for [`MinCostB`] (its backup scales
/// the row cost by [`Tr::cost_scale`]) and [`MaxProbB`] (the folded expectation is the
/// row's fixed point), never for discounted backups. `rp`, `col` and `pat` are the model's
/// (`sp` its state pointers) or a renumbered copy's; the patterns are the model's.
struct FoldTr<'a, P: Ix> {
    sp: &'a [P],
    rp: &'a [u32],
    col: &'a [u32],
    pat: &'a [u16],
    f: &'a Folded,
}

impl<P: Ix> FoldTr<'_, P> {
    /// Row `row`'s pattern.
    #[inline(always)]
    fn pattern(&self, row: usize) -> &Pattern {
        debug_assert!(row < self.pat.len());
        // SAFETY: `row` is a row of a state of the model or copy (`rows`), so it indexes
        // `pat`, and every pattern id indexes `pats` (built together by `Folded::new`).
        unsafe {
            self.f
                .pats
                .get_unchecked(*self.pat.get_unchecked(row) as usize)
        }
    }

    /// `sum p_t v[t]` over the `pat.len` entries of a row from entry `e` on.
    #[inline(always)]
    fn dot(&self, pat: &Pattern, e: usize, v: &[f64]) -> f64 {
        let (off, len) = (pat.off as usize, pat.len as usize);
        debug_assert!(e + len <= self.col.len() && off + len <= self.f.probs.len());
        // SAFETY: a row's entries `rp[row]..rp[row + 1]` number `pat.len` and lie in
        // `col`, and `pat.off + pat.len <= probs.len()` (`Folded::new`, `Local::new`);
        // successors index `v` (the invariant of `Tr`).
        unsafe {
            let c = |j: usize| *self.col.get_unchecked(e + j) as usize;
            let p = |j: usize| *self.f.probs.get_unchecked(off + j);
            // The short rows of grid worlds unrolled (same order of additions as the loop).
            match len {
                1 => p(0) * at(v, c(0)),
                2 => p(0) * at(v, c(0)) + p(1) * at(v, c(1)),
                3 => p(0) * at(v, c(0)) + p(1) * at(v, c(1)) + p(2) * at(v, c(2)),
                _ => {
                    let mut acc = 0.0;
                    for j in 0..len {
                        acc += p(j) * at(v, c(j));
                    }
                    acc
                }
            }
        }
    }

    /// A Gauss-Seidel pass of min-cost backups over `order` ([`sweep_gs`] for these rows:
    /// each state's entries read in one run, no per-row pointers).
    fn sweep_min_cost(&self, cost: Option<&[f64]>, order: &[u32], v: &mut [f64]) -> f64 {
        let mut res: f64 = 0.0;
        for &s in order {
            let s = s as usize;
            let mut best = f64::INFINITY;
            for row in self.rows(s) {
                let pat = self.pattern(row);
                let c = match cost {
                    None => 1.0,
                    Some(c) => c[row],
                };
                // Each row's first entry from `rp` (not a running sum of the rows' lengths:
                // that would chain every row's reads to the previous row's pattern).
                // SAFETY: `row` is a row, so `row < rp.len()`.
                let e = unsafe { *self.rp.get_unchecked(row) } as usize;
                let q = c * pat.scale + self.dot(pat, e, v);
                if q < best {
                    best = q;
                }
            }
            let d = (best - v[s]).abs();
            if d > res {
                res = d;
            }
            v[s] = best;
        }
        res
    }
}

impl<P: Ix> Tr for FoldTr<'_, P> {
    #[inline(always)]
    fn rows(&self, s: usize) -> Range<usize> {
        self.sp[s].ix()..self.sp[s + 1].ix()
    }
    #[inline(always)]
    fn expect(&self, row: usize, f: impl Fn(usize) -> f64) -> f64 {
        let pat = self.pattern(row);
        let (off, len) = (pat.off as usize, pat.len as usize);
        let e = self.rp[row] as usize;
        let mut acc = 0.0;
        for (&c, &p) in self.col[e..e + len]
            .iter()
            .zip(&self.f.probs[off..off + len])
        {
            acc += p * f(c as usize);
        }
        acc
    }
    #[inline(always)]
    fn cost_scale(&self, row: usize) -> f64 {
        self.pattern(row).scale
    }
    #[inline(always)]
    fn unfold(&self, row: usize, q: f64, vs: f64) -> f64 {
        let pat = self.pattern(row);
        if pat.self_p == 0.0 || pat.scale.is_infinite() {
            q
        } else {
            // q = (c + sum p_t V(t)) / (1 - p): the row's own Q is c + p V(s) + sum p_t V(t).
            (1.0 - pat.self_p) * q + pat.self_p * vs
        }
    }
}

struct DetTr<'a> {
    k: usize,
    succ: &'a [u32],
}

impl Tr for DetTr<'_> {
    #[inline(always)]
    fn rows(&self, s: usize) -> Range<usize> {
        s * self.k..(s + 1) * self.k
    }
    #[inline(always)]
    fn expect(&self, row: usize, f: impl Fn(usize) -> f64) -> f64 {
        f(self.succ[row] as usize)
    }
}

struct SpTr<'a> {
    sp: &'a [usize],
    rp: &'a [usize],
    col: &'a [u32],
    prob: &'a [f64],
}

impl Tr for SpTr<'_> {
    #[inline(always)]
    fn rows(&self, s: usize) -> Range<usize> {
        self.sp[s]..self.sp[s + 1]
    }
    #[inline(always)]
    fn expect(&self, row: usize, f: impl Fn(usize) -> f64) -> f64 {
        let mut acc = 0.0;
        for e in self.rp[row]..self.rp[row + 1] {
            acc += self.prob[e] * f(self.col[e] as usize);
        }
        acc
    }
}

/// CSR with 32-bit pointers and probabilities as 16-bit indices into a table of distinct
/// values: about half the bytes per sweep of [`SpTr`] (sweeps of large models are memory
/// bound). Built only by [`Local::new`], which guarantees every index is in range.
struct PackedTr<'a> {
    sp: &'a [u32],
    rp: &'a [u32],
    col: &'a [u32],
    pidx: &'a [u16],
    table: &'a [f64],
}

impl Tr for PackedTr<'_> {
    #[inline(always)]
    fn rows(&self, s: usize) -> Range<usize> {
        self.sp[s] as usize..self.sp[s + 1] as usize
    }
    #[inline(always)]
    fn expect(&self, row: usize, f: impl Fn(usize) -> f64) -> f64 {
        let (a, b) = (self.rp[row] as usize, self.rp[row + 1] as usize);
        let (col, pidx) = (&self.col[a..b], &self.pidx[a..b]);
        let mut acc = 0.0;
        for (&c, &i) in col.iter().zip(pidx) {
            acc += at(self.table, i as usize) * f(c as usize);
        }
        acc
    }
}

/// `v[t]` without a bounds check (see the invariant of [`Tr`]).
#[inline(always)]
fn at(v: &[f64], t: usize) -> f64 {
    debug_assert!(t < v.len());
    // SAFETY: successor indices are below the value array's length (invariant of `Tr`).
    unsafe { *v.get_unchecked(t) }
}

/// One objective's Q-value of a row and its optimisation direction.
trait Backup: Sync {
    const MAXIMISE: bool;
    fn q<T: Tr>(&self, tr: &T, row: usize, v: &[f64]) -> f64;
}

struct MinCostB<'a> {
    cost: Option<&'a [f64]>,
}
impl Backup for MinCostB<'_> {
    const MAXIMISE: bool = false;
    #[inline(always)]
    fn q<T: Tr>(&self, tr: &T, row: usize, v: &[f64]) -> f64 {
        let c = match self.cost {
            None => 1.0,
            Some(c) => c[row],
        };
        c * tr.cost_scale(row) + tr.expect(row, |t| at(v, t))
    }
}

struct MaxProbB;
impl Backup for MaxProbB {
    const MAXIMISE: bool = true;
    #[inline(always)]
    fn q<T: Tr>(&self, tr: &T, row: usize, v: &[f64]) -> f64 {
        tr.expect(row, |t| at(v, t))
    }
}

struct DiscB<'a> {
    gamma: f64,
    row_reward: Option<&'a [f64]>,
    arrival: Option<&'a [f64]>,
}
impl Backup for DiscB<'_> {
    const MAXIMISE: bool = true;
    #[inline(always)]
    fn q<T: Tr>(&self, tr: &T, row: usize, v: &[f64]) -> f64 {
        let r = match self.row_reward {
            None => 0.0,
            Some(r) => r[row],
        };
        let g = self.gamma;
        match self.arrival {
            None => r + tr.expect(row, |t| g * at(v, t)),
            Some(a) => r + tr.expect(row, |t| at(a, t) + g * at(v, t)),
        }
    }
}

#[inline(always)]
fn best_q<T: Tr, B: Backup>(tr: &T, b: &B, s: usize, v: &[f64]) -> f64 {
    let mut best = if B::MAXIMISE {
        f64::NEG_INFINITY
    } else {
        f64::INFINITY
    };
    for row in tr.rows(s) {
        let q = b.q(tr, row, v);
        if (B::MAXIMISE && q > best) || (!B::MAXIMISE && q < best) {
            best = q;
        }
    }
    best
}

/// Lowest action index whose Q is within a relative 1e-12 of the best.
fn greedy<T: Tr, B: Backup>(tr: &T, b: &B, s: usize, v: &[f64]) -> i32 {
    let vs = v[s];
    let q_of = |row: usize| tr.unfold(row, b.q(tr, row, v), vs);
    let mut best = if B::MAXIMISE {
        f64::NEG_INFINITY
    } else {
        f64::INFINITY
    };
    for row in tr.rows(s) {
        let q = q_of(row);
        if (B::MAXIMISE && q > best) || (!B::MAXIMISE && q < best) {
            best = q;
        }
    }
    let eps = 1e-12 * best.abs().max(1.0);
    for (i, row) in tr.rows(s).enumerate() {
        let q = q_of(row);
        let ok = if B::MAXIMISE {
            q >= best - eps
        } else {
            q <= best + eps
        };
        if ok {
            return i as i32;
        }
    }
    -1
}

fn sweep_gs<T: Tr, B: Backup>(tr: &T, b: &B, order: &[u32], v: &mut [f64]) -> f64 {
    let mut res: f64 = 0.0;
    for &s in order {
        let s = s as usize;
        let new = best_q(tr, b, s, v);
        let d = (new - v[s]).abs();
        if d > res {
            res = d;
        }
        v[s] = new;
    }
    res
}

const CHUNK: usize = 4096;

/// Sweeps run over blocks of this many states, polling the stop flag and the time limit
/// between blocks (parallel Jacobi sweeps: 8 times as many).
const SWEEP_BLOCK: usize = POLL_EVERY;

/// Where parallel Jacobi sweeps run.
enum Par {
    /// Sequentially, on the calling thread.
    Off,
    /// On rayon's global pool.
    Global,
    /// On a pool of its own size.
    Pool(rayon::ThreadPool),
}

/// One block of a Jacobi sweep: new values of `order`'s states from `old`, into `out`.
fn jacobi_block<T: Tr, B: Backup>(
    tr: &T,
    b: &B,
    order: &[u32],
    old: &[f64],
    out: &mut [f64],
    par: &Par,
) -> f64 {
    let work = |(nc, oc): (&mut [f64], &[u32])| -> f64 {
        let mut r: f64 = 0.0;
        for (x, &s) in nc.iter_mut().zip(oc) {
            let s = s as usize;
            let new = best_q(tr, b, s, old);
            let d = (new - old[s]).abs();
            if d > r {
                r = d;
            }
            *x = new;
        }
        r
    };
    let parallel = |out: &mut [f64]| {
        out.par_chunks_mut(CHUNK)
            .zip(order.par_chunks(CHUNK))
            .map(&work)
            .reduce(|| 0.0, f64::max)
    };
    match par {
        Par::Off => work((out, order)),
        Par::Global => parallel(out),
        Par::Pool(p) => p.install(|| parallel(out)),
    }
}

struct Control<'a, 'p> {
    tol: f64,
    max_sweeps: u64,
    method: Method,
    par: &'a Par,
    poll: &'a Poller<'p>,
    deadline: Option<Instant>,
}

impl Control<'_, '_> {
    fn past_deadline(&self) -> bool {
        self.deadline.is_some_and(|d| Instant::now() >= d)
    }
}

struct Run {
    sweeps: u64,
    backups: u64,
    residual: f64,
    status: Status,
    /// Greedy action of each state of the order, aligned with it.
    policy: Vec<i32>,
}

fn iterate<T: Tr, B: Backup>(
    tr: &T,
    b: &B,
    order: &[u32],
    values: &mut [f64],
    ctl: &Control<'_, '_>,
) -> Result<Run, Interrupted> {
    iterate_with(tr, b, order, values, ctl, |o, v| sweep_gs(tr, b, o, v))
}

/// [`iterate`] with `gs` as the Gauss-Seidel pass over a block of the order (a kernel of
/// its own for [`FoldTr`]: [`FoldTr::sweep_min_cost`]).
fn iterate_with<T: Tr, B: Backup>(
    tr: &T,
    b: &B,
    order: &[u32],
    values: &mut [f64],
    ctl: &Control<'_, '_>,
    gs: impl Fn(&[u32], &mut [f64]) -> f64,
) -> Result<Run, Interrupted> {
    let m = order.len();
    let mut sweeps = 0u64;
    let mut backups = 0u64;
    // As the reference, at least one sweep runs (even when every state is terminal).
    let mut residual = f64::INFINITY;
    let jacobi = ctl.method == Method::Jacobi;
    let mut buf = if jacobi {
        filled(m, 0.0, ctl.poll)?
    } else {
        Vec::new()
    };
    let block = match ctl.par {
        Par::Off => SWEEP_BLOCK,
        _ => SWEEP_BLOCK * 8,
    };
    let status = 'sweeps: loop {
        if residual <= ctl.tol {
            break Status::Converged;
        }
        if sweeps >= ctl.max_sweeps {
            break Status::SweepCap;
        }
        if ctl.past_deadline() {
            break Status::Interrupted;
        }
        let mut res: f64 = 0.0;
        let mut a = 0;
        while a < m {
            let e = (a + block).min(m);
            ctl.poll.tick(e - a)?;
            if a > 0 && ctl.past_deadline() {
                if !jacobi {
                    // Gauss-Seidel updated a prefix of the order in place: keep it.
                    sweeps += 1;
                    backups += a as u64;
                }
                break 'sweeps Status::Interrupted;
            }
            let r = if jacobi {
                jacobi_block(tr, b, &order[a..e], values, &mut buf[a..e], ctl.par)
            } else {
                gs(&order[a..e], values)
            };
            res = res.max(r);
            a = e;
        }
        if jacobi {
            for (i, (&x, &s)) in buf.iter().zip(order).enumerate() {
                ctl.poll.at(i)?;
                values[s as usize] = x;
            }
        }
        residual = res;
        sweeps += 1;
        backups += m as u64;
    };
    let policy = collect(m, ctl.poll, |i| greedy(tr, b, order[i] as usize, values))?;
    Ok(Run {
        sweeps,
        backups,
        residual,
        status,
        policy,
    })
}

enum LocalTrans {
    Det {
        k: usize,
        succ: Vec<u32>,
    },
    Sparse {
        sp: Vec<usize>,
        rp: Vec<usize>,
        col: Vec<u32>,
        prob: Vec<f64>,
    },
    Packed {
        sp: Vec<u32>,
        rp: Vec<u32>,
        col: Vec<u32>,
        pidx: Vec<u16>,
        table: Vec<f64>,
    },
    /// The model's [`Folded`] rows renumbered (patterns stay the model's).
    Folded {
        sp: Vec<u32>,
        rp: Vec<u32>,
        col: Vec<u32>,
        pat: Vec<u16>,
    },
}

/// A copy of the updated part of an MDP renumbered in sweep order: local state `i < m` is
/// `order[i]`; states that are only successors (fixed values) follow.
struct Local {
    trans: LocalTrans,
    cost: Option<Vec<f64>>,
    row_reward: Option<Vec<f64>>,
    arrival: Option<Vec<f64>>,
    values: Vec<f64>,
}

impl Local {
    #[allow(clippy::too_many_arguments)]
    fn new(
        mdp: &Mdp,
        folded: Option<&Folded>,
        order: &[u32],
        values: &[f64],
        cost: Option<&[f64]>,
        row_reward: Option<&[f64]>,
        arrival: Option<&[f64]>,
        poll: &Poller<'_>,
    ) -> Result<Self, Interrupted> {
        let n = mdp.n_states();
        let m = order.len();
        // Local ids: the updated states in sweep order, then every other state.
        let mut local_of = filled(n, u32::MAX, poll)?;
        for (i, &s) in order.iter().enumerate() {
            poll.at(i)?;
            local_of[s as usize] = i as u32;
        }
        let mut orig: Vec<u32> = Vec::with_capacity(n);
        in_blocks(m, POLL_EVERY, poll, |a, b| {
            orig.extend_from_slice(&order[a..b])
        })?;
        for (s, l) in local_of.iter_mut().enumerate() {
            poll.at(s)?;
            if *l == u32::MAX {
                *l = orig.len() as u32;
                orig.push(s as u32);
            }
        }
        // Local row ranges (prefix sums).
        let mut sp = Vec::with_capacity(m + 1);
        sp.push(0usize);
        for (i, &s) in order.iter().enumerate() {
            poll.at(i)?;
            sp.push(sp[i] + mdp.rows(s as usize).len());
        }
        // A per-row array in local row order.
        let gather = |src: &[f64]| -> Result<Vec<f64>, Interrupted> {
            let mut out = Vec::with_capacity(sp[m]);
            for (i, &s) in order.iter().enumerate() {
                poll.at(i)?;
                out.extend_from_slice(&src[mdp.rows(s as usize)]);
            }
            Ok(out)
        };
        let lcost = cost.map(gather).transpose()?;
        let lrr = row_reward.map(gather).transpose()?;
        let trans = match (folded, mdp.transitions()) {
            (Some(f), Transitions::Sparse { state_ptr, .. }) => {
                // Scattered writes from a sequential pass over the model (random reads of
                // the model's rows in sweep order would miss the cache once per state).
                let entries = |s: usize| (f.rp[state_ptr[s + 1]] - f.rp[state_ptr[s]]) as usize;
                let count = collect(n, poll, |s| entries(s) as u32)?;
                let mut ep = Vec::with_capacity(m + 1);
                ep.push(0usize);
                for (i, &s) in order.iter().enumerate() {
                    poll.at(i)?;
                    ep.push(ep[i] + count[s as usize] as usize);
                }
                drop(count);
                let n_local_rows = sp[m];
                let mut rp = filled(n_local_rows + 1, 0u32, poll)?;
                let mut col = filled(ep[m], 0u32, poll)?;
                let mut pat = filled(n_local_rows, 0u16, poll)?;
                for s in 0..n {
                    poll.at(s)?;
                    let i = local_of[s] as usize;
                    if i >= m {
                        continue;
                    }
                    let (r0, r1) = (state_ptr[s], state_ptr[s + 1]);
                    let (e0, e1) = (f.rp[r0] as usize, f.rp[r1] as usize);
                    let (rd, ed) = (sp[i], ep[i]);
                    pat[rd..rd + r1 - r0].copy_from_slice(&f.pat[r0..r1]);
                    for (j, r) in (r0..r1).enumerate() {
                        rp[rd + j + 1] = (ed + f.rp[r + 1] as usize - e0) as u32;
                    }
                    for (d, &t) in col[ed..ed + e1 - e0].iter_mut().zip(&f.col[e0..e1]) {
                        *d = local_of[t as usize];
                    }
                }
                LocalTrans::Folded {
                    sp: collect(sp.len(), poll, |i| sp[i] as u32)?,
                    rp,
                    col,
                    pat,
                }
            }
            (Some(_), Transitions::Deterministic { .. }) => {
                unreachable!("only sparse models are folded")
            }
            (None, Transitions::Deterministic { n_actions, succ }) => {
                // Local row i * k + a is global row order[i] * k + a.
                let k = *n_actions;
                let mut lsucc = filled(m * k, 0u32, poll)?;
                let per = (PAR_BLOCK / k).max(1);
                in_blocks(m, per, poll, |a, b| {
                    lsucc[a * k..b * k]
                        .par_chunks_mut(k)
                        .zip(order[a..b].par_iter())
                        .for_each(|(dst, &s)| {
                            let g = s as usize * k;
                            for (d, &t) in dst.iter_mut().zip(&succ[g..g + k]) {
                                *d = local_of[t as usize];
                            }
                        })
                })?;
                LocalTrans::Det { k, succ: lsucc }
            }
            (
                None,
                Transitions::Sparse {
                    state_ptr,
                    row_ptr,
                    col,
                    prob,
                },
            ) => {
                // Per local state: its first row and first entry in the local arrays (one
                // random read of the global pointers per state, none per row).
                let mut ebase = Vec::with_capacity(m + 1);
                ebase.push(0usize);
                for (i, &s) in order.iter().enumerate() {
                    poll.at(i)?;
                    let s = s as usize;
                    let e = row_ptr[state_ptr[s + 1]] - row_ptr[state_ptr[s]];
                    ebase.push(ebase[ebase.len() - 1] + e);
                }
                let total = ebase[m];
                let n_local_rows = sp[m];
                let packed = mdp
                    .packed_probs(poll)?
                    .filter(|_| total <= u32::MAX as usize);
                let mut lcol = filled(total, 0u32, poll)?;
                let mut lrp = filled(n_local_rows + 1, 0usize, poll)?;
                lrp[n_local_rows] = total;
                let mut lpidx = filled(if packed.is_some() { total } else { 0 }, 0u16, poll)?;
                let mut lprob = filled(if packed.is_some() { 0 } else { total }, 0f64, poll)?;
                // Blocks of states, each writing its own disjoint slices.
                const BLOCK: usize = 1 << 12;
                let bounds: Vec<(usize, usize)> = (0..m)
                    .step_by(BLOCK)
                    .map(|a| (a, (a + BLOCK).min(m)))
                    .collect();
                fn split<'x, T>(mut v: &'x mut [T], cuts: &[usize]) -> Vec<&'x mut [T]> {
                    let mut out = Vec::with_capacity(cuts.len());
                    let mut prev = 0;
                    for &c in cuts {
                        let (h, t) = v.split_at_mut(c - prev);
                        out.push(h);
                        v = t;
                        prev = c;
                    }
                    out
                }
                let ecuts: Vec<usize> = bounds.iter().map(|&(_, b)| ebase[b]).collect();
                let rcuts: Vec<usize> = bounds.iter().map(|&(_, b)| sp[b]).collect();
                let col_parts = split(&mut lcol, &ecuts);
                let rp_parts = split(&mut lrp[..n_local_rows], &rcuts);
                let pidx_parts = if packed.is_some() {
                    split(&mut lpidx, &ecuts)
                } else {
                    bounds.iter().map(|_| <&mut [u16]>::default()).collect()
                };
                let prob_parts = if packed.is_some() {
                    bounds.iter().map(|_| <&mut [f64]>::default()).collect()
                } else {
                    split(&mut lprob, &ecuts)
                };
                let mut jobs: Vec<_> = col_parts
                    .into_iter()
                    .zip(rp_parts)
                    .zip(pidx_parts)
                    .zip(prob_parts)
                    .zip(bounds.iter().copied())
                    .collect();
                // Groups of blocks run in parallel, with a poll between groups.
                let per_group = (PAR_BLOCK / BLOCK).max(1);
                let n_jobs = jobs.len();
                in_blocks(n_jobs, per_group, poll, |ga, gb| {
                    jobs[ga..gb]
                        .par_iter_mut()
                        .for_each(|((((cp, rpp), pp), qp), (a, b))| {
                            let (a, b) = (*a, *b);
                            let (e0, r0) = (ebase[a], sp[a]);
                            for i in a..b {
                                let s = order[i] as usize;
                                let (g0, g1) = (row_ptr[state_ptr[s]], row_ptr[state_ptr[s + 1]]);
                                let dst = ebase[i] - e0;
                                for (d, &c) in cp[dst..dst + g1 - g0].iter_mut().zip(&col[g0..g1]) {
                                    *d = local_of[c as usize];
                                }
                                match packed {
                                    Some(pk) => {
                                        pp[dst..dst + g1 - g0].copy_from_slice(&pk.idx[g0..g1])
                                    }
                                    None => qp[dst..dst + g1 - g0].copy_from_slice(&prob[g0..g1]),
                                }
                                for (j, r) in (state_ptr[s]..state_ptr[s + 1]).enumerate() {
                                    rpp[sp[i] - r0 + j] = ebase[i] + row_ptr[r] - g0;
                                }
                            }
                        })
                })?;
                drop(jobs);
                match packed {
                    Some(pk) => LocalTrans::Packed {
                        sp: collect(sp.len(), poll, |i| sp[i] as u32)?,
                        rp: collect(lrp.len(), poll, |i| lrp[i] as u32)?,
                        col: lcol,
                        pidx: lpidx,
                        table: pk.table.clone(),
                    },
                    None => LocalTrans::Sparse {
                        sp,
                        rp: lrp,
                        col: lcol,
                        prob: lprob,
                    },
                }
            }
        };
        let lvalues = collect(orig.len(), poll, |i| values[orig[i] as usize])?;
        let larr = arrival
            .map(|a| collect(orig.len(), poll, |i| a[orig[i] as usize]))
            .transpose()?;
        Ok(Local {
            trans,
            cost: lcost,
            row_reward: lrr,
            arrival: larr,
            values: lvalues,
        })
    }
}

/// Parallel copies run over blocks of this many items, with a poll between blocks.
const PAR_BLOCK: usize = 1 << 20;

// ---------------------------------------------------------------- solve

fn check_len<T>(field: &'static str, a: Option<&[T]>, n: usize) -> Result<(), SolveError> {
    if let Some(a) = a {
        if a.len() != n {
            return Err(SolveError::Length {
                field,
                got: a.len(),
                expected: n,
            });
        }
    }
    Ok(())
}

fn check_finite(field: &'static str, a: Option<&[f64]>) -> Result<(), SolveError> {
    if let Some(a) = a {
        if let Some((i, &x)) = a.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(SolveError::NotFinite {
                field,
                index: i,
                value: x,
            });
        }
    }
    Ok(())
}

/// Checks an explicit sweep order: every entry a state, no state twice.
fn check_explicit(list: &[i64], n: usize, poll: &Poller<'_>) -> Result<(), SolveError> {
    let mut pos = filled(n, usize::MAX, poll)?;
    for (i, &s) in list.iter().enumerate() {
        poll.at(i)?;
        if s < 0 || s as usize >= n {
            return Err(SolveError::OutOfRange {
                field: format!("order[{i}]"),
                value: s,
                bound: n,
            });
        }
        let su = s as usize;
        if pos[su] != usize::MAX {
            return Err(SolveError::DuplicateInOrder {
                state: su,
                first: pos[su],
                second: i,
            });
        }
        pos[su] = i;
    }
    Ok(())
}

fn build_order(
    order: Order<'_>,
    update: &[bool],
    n_update: usize,
    start_order: Option<&[u32]>,
    back_order: Option<&[u32]>,
    poll: &Poller<'_>,
) -> Result<Vec<u32>, SolveError> {
    let n = update.len();
    let mut out = Vec::with_capacity(n_update);
    let mut taken = filled(n, false, poll)?;
    let mut take_list =
        |list: &mut dyn Iterator<Item = u32>, out: &mut Vec<u32>| -> Result<(), Interrupted> {
            for (i, s) in list.enumerate() {
                poll.at(i)?;
                let su = s as usize;
                if update[su] && !taken[su] {
                    taken[su] = true;
                    out.push(s);
                }
            }
            Ok(())
        };
    match order {
        Order::Index | Order::Auto => {
            let list = match order {
                Order::Auto => back_order.or(start_order),
                _ => None,
            };
            if let Some(l) = list {
                take_list(&mut l.iter().copied(), &mut out)?;
            }
        }
        Order::Bfs => take_list(
            &mut start_order
                .ok_or(SolveError::OrderNeedsStart)?
                .iter()
                .copied(),
            &mut out,
        )?,
        Order::ReverseBfs => {
            if let Some(l) = back_order {
                take_list(&mut l.iter().copied(), &mut out)?
            }
        }
        Order::Explicit(list) => {
            check_explicit(list, n, poll)?;
            take_list(&mut list.iter().map(|&s| s as u32), &mut out)?;
        }
    }
    for s in 0..n {
        poll.at(s)?;
        if update[s] && !taken[s] {
            taken[s] = true;
            out.push(s as u32);
        }
    }
    Ok(out)
}

/// The updated states in ascending order (Jacobi's order: its results do not depend on
/// the order, and ascending index reads memory sequentially). The requested order is only
/// checked.
fn jacobi_order(
    order: Order<'_>,
    update: &[bool],
    n_update: usize,
    start_order: Option<&[u32]>,
    poll: &Poller<'_>,
) -> Result<Vec<u32>, SolveError> {
    match order {
        Order::Bfs if start_order.is_none() => return Err(SolveError::OrderNeedsStart),
        Order::Explicit(list) => check_explicit(list, update.len(), poll)?,
        _ => {}
    }
    let mut out = Vec::with_capacity(n_update);
    for (s, &u) in update.iter().enumerate() {
        poll.at(s)?;
        if u {
            out.push(s as u32);
        }
    }
    Ok(out)
}

/// Solves `mdp` for `objective` on `problem` with `opts`.
///
/// `stop` is the caller's stop flag, polled by every phase (graph analyses, reordering,
/// sweeps, policy and plan extraction) as [`crate::stop`] describes: once it returns true
/// the solve fails with [`SolveError::Interrupted`]. The time limit instead ends the sweeps
/// with [`Status::Interrupted`] and returns what was computed.
///
/// ```
/// use apmdp_core::{solve, Mdp, Objective, Options, Problem, Status};
/// // A chain 0 -> 1 -> 2 (action 0) with a self-loop (action 1); state 2 is the target.
/// let mdp = Mdp::from_successors(2, &[1, 0, 2, 1, 2, 2], None).unwrap();
/// let target = [false, false, true];
/// let problem = Problem { target: Some(&target), avoid: None, start: Some(0) };
/// let sol = solve(&mdp, Objective::MinCost, &problem, &Options::default(), &|| false).unwrap();
/// assert_eq!(sol.values, vec![2.0, 1.0, 0.0]);
/// assert_eq!(sol.policy, vec![0, 0, -1]);
/// assert_eq!(sol.status, Status::Converged);
/// assert_eq!(sol.plan.unwrap().actions, vec![0, 0]);
/// ```
pub fn solve(
    mdp: &Mdp,
    objective: Objective<'_>,
    problem: &Problem<'_>,
    opts: &Options<'_>,
    stop: &dyn Fn() -> bool,
) -> Result<Solution, SolveError> {
    solve_polled(mdp, objective, problem, opts, &Poller::new(stop))
}

/// The paper's arrival rewards of `n` states from the masks (target over avoid).
fn paper_arrival(
    target: Option<&[bool]>,
    avoid: Option<&[bool]>,
    n: usize,
    poll: &Poller<'_>,
) -> Result<Vec<f64>, Interrupted> {
    collect(n, poll, |s| {
        if target.is_some_and(|t| t[s]) {
            PAPER_GOAL_REWARD
        } else if avoid.is_some_and(|a| a[s]) {
            PAPER_FAIL_REWARD
        } else {
            PAPER_STAY_REWARD
        }
    })
}

/// [`solve`] with the call's poller.
pub(crate) fn solve_polled(
    mdp: &Mdp,
    objective: Objective<'_>,
    problem: &Problem<'_>,
    opts: &Options<'_>,
    poll: &Poller<'_>,
) -> Result<Solution, SolveError> {
    let n = mdp.n_states();
    check_len("target", problem.target, n)?;
    check_len("avoid", problem.avoid, n)?;
    if let Objective::Paper = objective {
        let arrival = paper_arrival(problem.target, problem.avoid, n, poll)?;
        let order = match opts.order {
            Order::Auto if problem.start.is_some() => Order::Bfs,
            Order::Auto => Order::Index,
            other => other,
        };
        let disc = Objective::Discounted {
            gamma: PAPER_GAMMA,
            row_reward: None,
            arrival_reward: Some(&arrival),
        };
        return solve_polled(mdp, disc, problem, &Options { order, ..*opts }, poll);
    }
    let t0 = Instant::now();
    if let Some(s) = problem.start {
        if s >= n {
            return Err(SolveError::OutOfRange {
                field: "start".into(),
                value: s as i64,
                bound: n,
            });
        }
    }
    if !(opts.tol >= 0.0 && opts.tol.is_finite()) {
        return Err(SolveError::BadScalar {
            field: "tol",
            value: opts.tol.to_string(),
            expected: "expected a finite number >= 0".into(),
        });
    }
    if opts.n_threads > MAX_THREADS {
        return Err(SolveError::BadScalar {
            field: "n_threads",
            value: opts.n_threads.to_string(),
            expected: format!("expected at most {MAX_THREADS} (0: all cores)"),
        });
    }
    match opts.init {
        Init::Const(x) if !x.is_finite() => {
            return Err(SolveError::BadScalar {
                field: "v0",
                value: x.to_string(),
                expected: "expected a finite number".into(),
            })
        }
        Init::Array(a) => {
            check_len("v0", Some(a), n)?;
            check_finite("v0", Some(a))?;
        }
        _ => {}
    }
    let hop_init = matches!(opts.init, Init::Auto)
        && matches!(objective, Objective::MinCost)
        && mdp.cost().is_none();
    let init = |s: usize, dist: &[u32]| match opts.init {
        Init::Auto if hop_init => dist[s] as f64,
        Init::Auto => 0.0,
        Init::Const(x) => x,
        Init::Array(a) => a[s],
    };
    let needs_target = !matches!(objective, Objective::Discounted { .. });
    let target: Vec<bool> = match problem.target {
        Some(t) => copied(t, poll)?,
        None => filled(n, false, poll)?,
    };
    let has_target = target.iter().any(|&b| b);
    if needs_target && !has_target {
        return Err(SolveError::MissingTarget {
            objective: objective.name(),
        });
    }
    let mut terminal = copied(&target, poll)?;
    if let Some(a) = problem.avoid {
        for (t, &x) in terminal.iter_mut().zip(a) {
            *t |= x;
        }
    }
    match objective {
        Objective::MinCost => {
            if let Some(c) = mdp.cost() {
                if let Some((i, &x)) = c.iter().enumerate().find(|(_, &x)| x <= 0.0) {
                    return Err(SolveError::NonPositiveCost { row: i, value: x });
                }
            }
        }
        Objective::Discounted {
            gamma,
            row_reward,
            arrival_reward,
        } => {
            if !(gamma > 0.0 && gamma <= 1.0) {
                return Err(SolveError::BadScalar {
                    field: "gamma",
                    value: gamma.to_string(),
                    expected: "expected a number in (0, 1]".into(),
                });
            }
            check_len("row_reward", row_reward, mdp.n_rows())?;
            check_finite("row_reward", row_reward)?;
            check_len("arrival_reward", arrival_reward, n)?;
            check_finite("arrival_reward", arrival_reward)?;
        }
        // (Paper was resolved to Discounted above.)
        Objective::MaxProb | Objective::Paper => {}
    }

    // Scope: reachable from the start through non-terminal states, or everything.
    let (scope, start_order) = match problem.start {
        Some(s0) => {
            let (m, o) = forward(mdp, s0, &terminal, poll)?;
            (m, Some(o))
        }
        None => (filled(n, true, poll)?, None),
    };
    let n_considered = start_order.as_ref().map_or(n, |o| o.len());

    let mut values = filled(n, f64::NAN, poll)?;
    let mut update = filled(n, false, poll)?;
    let mut back_order: Option<Vec<u32>> = None;
    let mut attractor: Option<Vec<u32>> = None;
    // The lexicographic solve's graph facts: (reaches the target, with probability 1).
    let mut lex: Option<(Vec<bool>, Vec<bool>)> = None;
    match objective {
        Objective::Discounted { .. } | Objective::Paper => {
            for s in 0..n {
                poll.at(s)?;
                if scope[s] {
                    if terminal[s] {
                        values[s] = 0.0;
                    } else {
                        values[s] = init(s, &[]);
                        update[s] = true;
                    }
                }
            }
            if has_target {
                let allowed = collect(n, poll, |s| scope[s] && !terminal[s])?;
                back_order = Some(backward(mdp, &target, &allowed, poll)?.order);
            }
        }
        Objective::MinCost | Objective::MaxProb => {
            let allowed = collect(n, poll, |s| scope[s] && !terminal[s])?;
            let b = backward(mdp, &target, &allowed, poll)?;
            let p1_strat = prob1(mdp, &target, &b.seen, &b.via, poll)?;
            let p1: &[bool] = match &p1_strat {
                Some((p1, _)) => p1,
                None => &b.seen,
            };
            let (reach, dist) = (&b.seen, &b.dist);
            let min_cost = matches!(objective, Objective::MinCost);
            for s in 0..n {
                poll.at(s)?;
                if !scope[s] {
                    continue;
                }
                if target[s] {
                    values[s] = if min_cost { 0.0 } else { 1.0 };
                } else if min_cost {
                    if p1[s] {
                        values[s] = init(s, dist);
                        update[s] = true;
                    } else {
                        values[s] = f64::INFINITY;
                    }
                } else if p1[s] {
                    values[s] = 1.0;
                } else if reach[s] {
                    values[s] = init(s, dist);
                    update[s] = true;
                } else {
                    values[s] = 0.0;
                }
            }
            if !min_cost {
                attractor = Some(match p1_strat {
                    Some((_, strat)) => strat,
                    None => b.via,
                });
            } else if opts.lexicographic {
                let p1 = match p1_strat {
                    Some((p1, _)) => p1,
                    None => copied(&b.seen, poll)?,
                };
                lex = Some((b.seen, p1));
            }
            back_order = Some(b.order);
        }
    }
    let n_updated = update.iter().filter(|&&b| b).count();
    let order = match opts.method {
        Method::GaussSeidel => build_order(
            opts.order,
            &update,
            n_updated,
            start_order.as_deref(),
            back_order.as_deref(),
            poll,
        )?,
        Method::Jacobi => {
            jacobi_order(opts.order, &update, n_updated, start_order.as_deref(), poll)?
        }
    };
    let par = if opts.method == Method::Jacobi && n_updated >= opts.parallel_threshold {
        parallelism(opts.n_threads, n_updated)
    } else {
        Par::Off
    };
    let ctl = Control {
        tol: opts.tol,
        max_sweeps: opts.max_sweeps,
        method: opts.method,
        par: &par,
        poll,
        // A limit too large for the clock is no limit.
        deadline: opts.time_limit.and_then(|l| t0.checked_add(l)),
    };
    let run = run_sweeps(mdp, objective, &order, &mut values, opts, &ctl, poll)?;
    let (mut sweeps, mut residual, mut status) = (run.sweeps, run.residual, run.status);
    let mut backups = run.backups;
    let mut policy = filled(n, -1i32, poll)?;
    for (i, &s) in order.iter().enumerate() {
        poll.at(i)?;
        policy[s as usize] = run.policy[i];
    }
    let (mut probability, mut steps_to_end) = (None, None);
    if let Some((reach, p1)) = lex {
        let graph = LexGraph {
            scope: &scope,
            terminal: &terminal,
            reach: &reach,
            p1: &p1,
            back_order: back_order.as_deref().unwrap_or(&[]),
        };
        let l = lexicographic(mdp, &graph, &values, &mut policy, opts, &ctl, poll)?;
        for run in [&l.prob_run, &l.steps_run].into_iter().flatten() {
            sweeps += run.sweeps;
            backups += run.backups;
            residual = residual.max(run.residual);
            status = worse(status, run.status);
        }
        probability = Some(l.probability);
        steps_to_end = Some(l.steps_to_end);
    }
    if let Some(strat) = attractor {
        reach_policy(
            mdp,
            &values,
            &target,
            &update,
            &strat,
            &mut policy,
            opts.tol,
            poll,
        )?;
    }
    let plan = match problem.start {
        Some(s0) => Some(extract(
            mdp,
            &policy,
            s0,
            &terminal,
            opts.max_plan_steps,
            probability.as_deref(),
            poll,
        )?),
        None => None,
    };
    Ok(Solution {
        values,
        policy,
        sweeps,
        backups,
        backups_paper: sweeps.saturating_mul(n_considered as u64),
        residual,
        status,
        n_considered,
        n_updated,
        plan,
        probability,
        steps_to_end,
    })
}

/// The worse of two statuses (interrupted, then sweep cap, then converged).
fn worse(a: Status, b: Status) -> Status {
    let rank = |s: Status| match s {
        Status::Converged => 0,
        Status::SweepCap => 1,
        Status::Interrupted => 2,
    };
    if rank(b) > rank(a) {
        b
    } else {
        a
    }
}

/// The slack under which a row's value counts as optimal when a policy is read off
/// maximal probabilities ([`reach_policy`], [`lexicographic`]): ten times the tolerance,
/// at least 1e-12 (rounding in the sums of a row).
fn value_slack(tol: f64) -> f64 {
    (10.0 * tol).max(1e-12)
}

/// The graph facts of a min-cost solve that a [`lexicographic`] solve builds on, per state.
struct LexGraph<'a> {
    /// Considered (reachable from the start through non-terminal states, or all).
    scope: &'a [bool],
    /// Target or avoid.
    terminal: &'a [bool],
    /// Reaches the target with positive probability (targets included).
    reach: &'a [bool],
    /// Reaches the target with probability 1 (targets included).
    p1: &'a [bool],
    /// Backward breadth-first order from the target.
    back_order: &'a [u32],
}

/// What [`lexicographic`] adds to a min-cost solve.
struct Lex {
    probability: Vec<f64>,
    steps_to_end: Vec<f64>,
    /// The maximal-probability value iteration (none when no state needs it).
    prob_run: Option<Run>,
    /// The expected-steps value iteration over the probability-keeping rows.
    steps_run: Option<Run>,
}

/// Rows of a model restricted to a subset: state `s` has the rows `row[ptr[s]..ptr[s + 1]]`
/// of `inner` (a row's index here is its position in `row`).
struct KeptTr<'a, T: Tr> {
    ptr: &'a [u32],
    row: &'a [u32],
    inner: &'a T,
}

impl<T: Tr> Tr for KeptTr<'_, T> {
    #[inline(always)]
    fn rows(&self, s: usize) -> Range<usize> {
        self.ptr[s] as usize..self.ptr[s + 1] as usize
    }
    #[inline(always)]
    fn expect(&self, k: usize, f: impl Fn(usize) -> f64) -> f64 {
        self.inner.expect(self.row[k] as usize, f)
    }
    #[inline(always)]
    fn cost_scale(&self, k: usize) -> f64 {
        self.inner.cost_scale(self.row[k] as usize)
    }
    #[inline(always)]
    fn unfold(&self, k: usize, q: f64, vs: f64) -> f64 {
        self.inner.unfold(self.row[k] as usize, q, vs)
    }
}

/// The lexicographic part of a min-cost solve ([`Options::lexicographic`]): the states
/// that reach the target with a probability strictly between 0 and 1 ("middle" states).
///
/// 1. `P`: exactly 1 on the probability-1 states `p1` (and targets), exactly 0 off
///    `reach` and on avoid states; on the middle states maximal-probability value iteration
///    from 0 (Gauss-Seidel from below: monotone, so every value is a lower bound).
/// 2. The rows of a middle state `s` with `P(s) > 0` that keep its probability:
///    `sum_t p(t) P(t) >= P(s) - value_slack(tol)`. Every set `C` of such states then has a
///    kept row leaving it: the first update that raised a state of `C` to `max_C P` used a
///    row leaving `C` (a row inside `C` averages values below that maximum), and its value
///    only grew since. So the backward search over kept rows from where the run ends covers
///    them, and a policy over kept rows ends almost surely. Under such a policy `P` is a
///    supermartingale up to the slack: its probability of reaching the target is at least
///    `P(s) - slack * (expected steps)`.
/// 3. Minimum expected cost until the run ends (target, avoid, a state of probability 0,
///    or the probability-1 states, which then add their own `values`) over the kept rows:
///    value iteration from below (the hop distance of step 2's search without row costs,
///    else 0) in that search's order, self-loops folded in for Gauss-Seidel. Its greedy
///    row is the policy of the middle states.
///
/// The probability-1 states keep the min-cost policy (rows inside `p1`: the graph-exact
/// way to keep probability 1). A middle state the search of step 2 misses (none, by the
/// argument above, unless rounding defeats the slack) takes its maximal-probability row
/// and steps `+inf`.
fn lexicographic(
    mdp: &Mdp,
    g: &LexGraph<'_>,
    values: &[f64],
    policy: &mut [i32],
    opts: &Options<'_>,
    ctl: &Control<'_, '_>,
    poll: &Poller<'_>,
) -> Result<Lex, SolveError> {
    let n = mdp.n_states();
    let middle = collect(n, poll, |s| g.scope[s] && g.reach[s] && !g.p1[s])?;
    let n_middle = middle.iter().filter(|&&m| m).count();
    let mut prob = collect(n, poll, |s| {
        if !g.scope[s] {
            f64::NAN
        } else if g.p1[s] {
            1.0
        } else {
            0.0
        }
    })?;
    let end_steps = |s: usize| {
        if !g.scope[s] {
            f64::NAN
        } else if g.terminal[s] {
            0.0
        } else if g.p1[s] {
            values[s]
        } else {
            f64::INFINITY
        }
    };
    if n_middle == 0 {
        return Ok(Lex {
            probability: prob,
            steps_to_end: collect(n, poll, end_steps)?,
            prob_run: None,
            steps_run: None,
        });
    }
    // 1. Maximal probabilities of the middle states.
    let order_a = phase_order(&middle, n_middle, g.back_order, opts.method, poll)?;
    let run_a = run_sweeps(
        mdp,
        Objective::MaxProb,
        &order_a,
        &mut prob,
        opts,
        ctl,
        poll,
    )?;
    // Exactly 1 only where the graph analysis proves it (rounding can reach 1.0).
    for (i, &s) in order_a.iter().enumerate() {
        poll.at(i)?;
        let p = &mut prob[s as usize];
        *p = p.min(BELOW_ONE);
    }
    // 2. The rows keeping the probability, and where runs end next to them.
    let slack = value_slack(opts.tol);
    let alive = collect(n, poll, |s| middle[s] && prob[s] > 0.0)?;
    let mut keep = filled(mdp.n_rows(), false, poll)?;
    let mut seeds = filled(n, false, poll)?;
    for (i, &s) in order_a.iter().enumerate() {
        poll.at(i)?;
        let s = s as usize;
        if !alive[s] {
            continue;
        }
        for r in mdp.rows(s) {
            let mut q = 0.0;
            mdp.for_each_successor(r, |t, p| q += p * prob[t]);
            if q >= prob[s] - slack {
                keep[r] = true;
                mdp.for_each_successor(r, |t, _| seeds[t] |= !alive[t]);
            }
        }
    }
    let found = crate::graph::backward_rows(mdp, &seeds, &alive, Some(&keep), poll)?;
    drop(seeds);
    let covered = collect(n, poll, |s| alive[s] && found.seen[s])?;
    let n_covered = covered.iter().filter(|&&c| c).count();
    // 3. Expected steps to the end over the kept rows of the covered states.
    let mut ptr = Vec::with_capacity(n + 1);
    ptr.push(0u32);
    let mut row: Vec<u32> = Vec::new();
    for (s, &c) in covered.iter().enumerate() {
        poll.at(s)?;
        if c {
            row.extend(mdp.rows(s).filter(|&r| keep[r]).map(|r| r as u32));
        }
        ptr.push(row.len() as u32);
    }
    drop(keep);
    let cost: Option<Vec<f64>> = match mdp.cost() {
        Some(c) => Some(collect(row.len(), poll, |k| c[row[k] as usize])?),
        None => None,
    };
    // From below: the hop distance to where the run ends (without costs), else 0.
    let unit = mdp.cost().is_none();
    let mut steps = collect(n, poll, |s| {
        if covered[s] {
            if unit {
                found.dist[s] as f64
            } else {
                0.0
            }
        } else if alive[s] {
            f64::INFINITY
        } else if g.p1[s] && !g.terminal[s] {
            values[s]
        } else {
            0.0
        }
    })?;
    let order_b: Vec<u32> = match opts.method {
        Method::GaussSeidel => found
            .order
            .iter()
            .copied()
            .filter(|&s| covered[s as usize])
            .collect(),
        Method::Jacobi => jacobi_order(Order::Index, &covered, n_covered, None, poll)?,
    };
    let b = MinCostB {
        cost: cost.as_deref(),
    };
    let folded = match opts.method {
        Method::GaussSeidel => mdp.folded(poll)?,
        Method::Jacobi => None,
    };
    macro_rules! kept {
        ($inner:expr) => {{
            let inner = $inner;
            let tr = KeptTr {
                ptr: &ptr,
                row: &row,
                inner: &inner,
            };
            iterate(&tr, &b, &order_b, &mut steps, ctl)?
        }};
    }
    let run_b = match (folded, mdp.transitions()) {
        (Some(f), Transitions::Sparse { state_ptr, .. }) => kept!(FoldTr {
            sp: state_ptr,
            rp: &f.rp,
            col: &f.col,
            pat: &f.pat,
            f,
        }),
        (_, Transitions::Deterministic { n_actions, succ }) => kept!(DetTr {
            k: *n_actions,
            succ,
        }),
        (
            None,
            Transitions::Sparse {
                state_ptr,
                row_ptr,
                col,
                prob,
            },
        ) => kept!(SpTr {
            sp: state_ptr,
            rp: row_ptr,
            col,
            prob,
        }),
    };
    for (i, &s) in order_b.iter().enumerate() {
        poll.at(i)?;
        let s = s as usize;
        let k = run_b.policy[i];
        if k >= 0 {
            let r = row[ptr[s] as usize + k as usize] as usize;
            policy[s] = (r - mdp.rows(s).start) as i32;
        }
    }
    for (i, &s) in order_a.iter().enumerate() {
        poll.at(i)?;
        let s = s as usize;
        if alive[s] && !covered[s] {
            policy[s] = run_a.policy[i];
        }
    }
    let steps_to_end = collect(n, poll, |s| {
        if middle[s] {
            if covered[s] {
                steps[s]
            } else {
                f64::INFINITY
            }
        } else {
            end_steps(s)
        }
    })?;
    Ok(Lex {
        probability: prob,
        steps_to_end,
        prob_run: Some(run_a),
        steps_run: Some(run_b),
    })
}

/// The sweep order of a phase of [`lexicographic`] over the states of `update`: the
/// backward order from the target (then index order) for Gauss-Seidel, index order for
/// Jacobi.
fn phase_order(
    update: &[bool],
    n_update: usize,
    back_order: &[u32],
    method: Method,
    poll: &Poller<'_>,
) -> Result<Vec<u32>, SolveError> {
    match method {
        Method::GaussSeidel => build_order(
            Order::ReverseBfs,
            update,
            n_update,
            None,
            Some(back_order),
            poll,
        ),
        Method::Jacobi => jacobi_order(Order::Index, update, n_update, None, poll),
    }
}

/// Gauss-Seidel sweeps of folded rows: min-cost with its own kernel, max-prob with the
/// folded expectations (a row's fixed point with its self-loop solved for, as for min-cost:
/// the same Bellman solution; a row that only loops counts 0).
fn folded_run<P: Ix>(
    tr: &FoldTr<'_, P>,
    objective: Objective<'_>,
    cost: Option<&[f64]>,
    order: &[u32],
    values: &mut [f64],
    ctl: &Control<'_, '_>,
) -> Result<Run, Interrupted> {
    match objective {
        Objective::MinCost => {
            let gs = |o: &[u32], v: &mut [f64]| tr.sweep_min_cost(cost, o, v);
            iterate_with(tr, &MinCostB { cost }, order, values, ctl, gs)
        }
        Objective::MaxProb => iterate(tr, &MaxProbB, order, values, ctl),
        _ => unreachable!("only min-cost and max-prob sweep folded rows"),
    }
}

/// Sweeps `order` (the updated states) of `mdp` for `objective` from `values` until `ctl`
/// stops them: on a copy renumbered in sweep order when Gauss-Seidel visits enough states
/// out of index order, with the self-loops folded in for min-cost and max-prob
/// Gauss-Seidel.
fn run_sweeps(
    mdp: &Mdp,
    objective: Objective<'_>,
    order: &[u32],
    values: &mut [f64],
    opts: &Options<'_>,
    ctl: &Control<'_, '_>,
    poll: &Poller<'_>,
) -> Result<Run, Interrupted> {
    let (row_reward, arrival) = match objective {
        Objective::Discounted {
            row_reward,
            arrival_reward,
            ..
        } => (row_reward, arrival_reward),
        _ => (None, None),
    };
    let gamma = match objective {
        Objective::Discounted { gamma, .. } => gamma,
        _ => 1.0,
    };
    macro_rules! dispatch {
        ($tr:expr, $cost:expr, $rr:expr, $arr:expr, $order:expr, $values:expr) => {{
            let tr = &$tr;
            match objective {
                Objective::MinCost => iterate(tr, &MinCostB { cost: $cost }, $order, $values, ctl),
                Objective::MaxProb => iterate(tr, &MaxProbB, $order, $values, ctl),
                Objective::Discounted { .. } | Objective::Paper => iterate(
                    tr,
                    &DiscB {
                        gamma,
                        row_reward: $rr,
                        arrival: $arr,
                    },
                    $order,
                    $values,
                    ctl,
                ),
            }
        }};
    }
    // Min-cost and max-prob Gauss-Seidel on a sparse model sweep its rows with the
    // self-loops folded in.
    let folded = match (objective, opts.method) {
        (Objective::MinCost | Objective::MaxProb, Method::GaussSeidel) => mdp.folded(poll)?,
        _ => None,
    };
    let sorted = order.windows(2).all(|w| w[0] < w[1]);
    let use_local =
        opts.method == Method::GaussSeidel && order.len() >= opts.reorder_threshold && !sorted;
    let run = if use_local {
        // Gauss-Seidel in a scattered order: solve a copy renumbered in sweep order, so that
        // every sweep streams through memory (and neighbours in the order sit close).
        let mut local = Local::new(
            mdp,
            folded,
            order,
            values,
            mdp.cost(),
            row_reward,
            arrival,
            poll,
        )?;
        let ident: Vec<u32> = collect(order.len(), poll, |i| i as u32)?;
        let run = {
            let (cost, rr, arr) = (
                local.cost.as_deref(),
                local.row_reward.as_deref(),
                local.arrival.as_deref(),
            );
            match &local.trans {
                LocalTrans::Folded { sp, rp, col, pat } => {
                    let f = folded.expect("a folded copy is made from the folded rows");
                    let tr = FoldTr {
                        sp,
                        rp,
                        col,
                        pat,
                        f,
                    };
                    folded_run(&tr, objective, cost, &ident, &mut local.values, ctl)
                }
                LocalTrans::Det { k, succ } => {
                    dispatch!(
                        DetTr { k: *k, succ },
                        cost,
                        rr,
                        arr,
                        &ident,
                        &mut local.values
                    )
                }
                LocalTrans::Sparse { sp, rp, col, prob } => dispatch!(
                    SpTr { sp, rp, col, prob },
                    cost,
                    rr,
                    arr,
                    &ident,
                    &mut local.values
                ),
                LocalTrans::Packed {
                    sp,
                    rp,
                    col,
                    pidx,
                    table,
                } => dispatch!(
                    PackedTr {
                        sp,
                        rp,
                        col,
                        pidx,
                        table
                    },
                    cost,
                    rr,
                    arr,
                    &ident,
                    &mut local.values
                ),
            }
        };
        let run = run?;
        for (i, &s) in order.iter().enumerate() {
            poll.at(i)?;
            values[s as usize] = local.values[i];
        }
        run
    } else if let (Some(f), Transitions::Sparse { state_ptr, .. }) = (folded, mdp.transitions()) {
        let tr = FoldTr {
            sp: state_ptr,
            rp: &f.rp,
            col: &f.col,
            pat: &f.pat,
            f,
        };
        folded_run(&tr, objective, mdp.cost(), order, values, ctl)?
    } else {
        match mdp.transitions() {
            Transitions::Deterministic { n_actions, succ } => dispatch!(
                DetTr {
                    k: *n_actions,
                    succ
                },
                mdp.cost(),
                row_reward,
                arrival,
                order,
                values
            ),
            Transitions::Sparse {
                state_ptr,
                row_ptr,
                col,
                prob,
            } => dispatch!(
                SpTr {
                    sp: state_ptr,
                    rp: row_ptr,
                    col,
                    prob
                },
                mdp.cost(),
                row_reward,
                arrival,
                order,
                values
            ),
        }?
    };
    Ok(run)
}

/// A policy reaching the target with maximal probability: the attractor strategy on the
/// probability-1 states; elsewhere a backward search from those states over value-optimal
/// rows (so that no state loops among equally valued states forever).
#[allow(clippy::too_many_arguments)]
fn reach_policy(
    mdp: &Mdp,
    values: &[f64],
    target: &[bool],
    update: &[bool],
    strat: &[u32],
    policy: &mut [i32],
    tol: f64,
    poll: &Poller<'_>,
) -> Result<(), Interrupted> {
    let n = mdp.n_states();
    let local = |s: usize, r: usize| (r - mdp.rows(s).start) as i32;
    let mut done = filled(n, false, poll)?;
    let mut queue = Vec::new();
    for s in 0..n {
        poll.at(s)?;
        if strat[s] != u32::MAX {
            policy[s] = local(s, strat[s] as usize);
        }
        if target[s] || strat[s] != u32::MAX {
            done[s] = true;
            queue.push(s as u32);
        }
    }
    let q = |r: usize| {
        let mut acc = 0.0;
        mdp.for_each_successor(r, |t, p| acc += p * values[t]);
        acc
    };
    let eps = value_slack(tol);
    let pred = mdp.predecessors(poll)?;
    let mut head = 0;
    while head < queue.len() {
        poll.tick(1)?;
        let t = queue[head] as usize;
        head += 1;
        for &r in &pred.rows[pred.ptr[t]..pred.ptr[t + 1]] {
            let s = mdp.row_state(pred, r as usize);
            if done[s] || !update[s] || values[s].is_nan() || values[s] <= 0.0 {
                continue;
            }
            if q(r as usize) >= values[s] - eps {
                done[s] = true;
                policy[s] = local(s, r as usize);
                queue.push(s as u32);
            }
        }
    }
    Ok(())
}

/// Where the parallel sweeps of a Jacobi solve over `n_updated` states run: rayon's
/// global pool for `n_threads = 0`, else a pool of `n_threads` capped by the machine's
/// available parallelism and by the number of [`CHUNK`]-state blocks; sequentially when
/// one thread (or one block) is all there is, or when no pool can be made.
fn parallelism(n_threads: usize, n_updated: usize) -> Par {
    let chunks = n_updated.div_ceil(CHUNK);
    if chunks <= 1 || n_threads == 1 {
        return Par::Off;
    }
    if n_threads == 0 {
        return Par::Global;
    }
    let avail = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = n_threads.min(avail).min(chunks);
    if threads <= 1 {
        return Par::Off;
    }
    match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(p) => Par::Pool(p),
        Err(_) => Par::Off,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(n: usize, slip: f64) -> Mdp {
        // action 0: forward w.p. 1-slip, stay w.p. slip; action 1: back.
        let mut sp = vec![0i64];
        let mut rp = vec![0i64];
        let (mut col, mut prob) = (vec![], vec![]);
        for s in 0..n {
            for (t, p) in [((s + 1) % n, 1.0 - slip), (s, slip)] {
                col.push(t as i64);
                prob.push(p);
            }
            rp.push(col.len() as i64);
            col.push(((s + n - 1) % n) as i64);
            prob.push(1.0);
            rp.push(col.len() as i64);
            sp.push(rp.len() as i64 - 1);
        }
        Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap()
    }

    #[test]
    fn ring_expected_steps() {
        let m = ring(10, 0.5);
        let mut target = vec![false; 10];
        target[0] = true;
        let p = Problem {
            target: Some(&target),
            avoid: None,
            start: None,
        };
        let sol = solve(&m, Objective::MinCost, &p, &Options::default(), &|| false).unwrap();
        // state 9: forward costs 2 expected steps; state 1: back costs 1.
        assert!((sol.values[9] - 2.0).abs() < 1e-8);
        assert!((sol.values[1] - 1.0).abs() < 1e-12);
        assert_eq!(sol.policy[9], 0);
        assert_eq!(sol.policy[1], 1);
        // The forward action's self-loop is folded in (cost 1 / (1 - 1/2) = 2, no waiting
        // on the state's own old value): exact in 3 sweeps (unfolded, every sweep would
        // only halve the error left by the self-loop: some 35 sweeps to 1e-10).
        assert_eq!(sol.values[9], 2.0);
        assert_eq!(sol.sweeps, 3);
        let jac = Options {
            method: Method::Jacobi,
            parallel_threshold: 1,
            n_threads: 2,
            ..Options::default()
        };
        let sj = solve(&m, Objective::MinCost, &p, &jac, &|| false).unwrap();
        for s in 0..10 {
            assert!((sj.values[s] - sol.values[s]).abs() < 1e-8);
        }
    }

    #[test]
    fn stop_flag_interrupts() {
        let m = ring(50, 0.9);
        let mut target = vec![false; 50];
        target[0] = true;
        let p = Problem {
            target: Some(&target),
            avoid: None,
            start: None,
        };
        let err = solve(&m, Objective::MinCost, &p, &Options::default(), &|| true).unwrap_err();
        assert_eq!(err, SolveError::Interrupted);
    }

    /// Solves `problem` on `m` once with a flag that is never raised (counting its polls),
    /// then raises the flag at several polls spread over the whole call: the solve must
    /// fail with `Interrupted` right at that poll.
    fn interrupts_at_every_poll(m: &Mdp, obj: Objective<'_>, p: &Problem<'_>, o: &Options<'_>) {
        // A first solve builds the model's lazily made structures (predecessor lists);
        // later solves poll the same number of times.
        solve(m, obj, p, o, &|| false).unwrap();
        let calls = std::cell::Cell::new(0u64);
        let count = || {
            calls.set(calls.get() + 1);
            false
        };
        let full = solve(m, obj, p, o, &count).unwrap();
        let total = calls.get();
        assert!(total >= 4, "only {total} polls");
        for k in [1, 2, total / 3, total / 2, total - 1, total] {
            let k = k.max(1);
            calls.set(0);
            let raise_at_k = || {
                calls.set(calls.get() + 1);
                calls.get() >= k
            };
            let err = solve(m, obj, p, o, &raise_at_k).err();
            assert_eq!(err, Some(SolveError::Interrupted), "poll {k} of {total}");
            assert_eq!(
                calls.get(),
                k,
                "the solve went on polling after the flag rose"
            );
        }
        // The same model solves again, identically.
        let again = solve(m, obj, p, o, &|| false).unwrap();
        assert_eq!(again.values.len(), full.values.len());
        assert_eq!(again.sweeps, full.sweeps);
    }

    #[test]
    fn stop_flag_is_polled_through_every_phase() {
        let n = 200_000;
        let m = ring(n, 0.5);
        let mut target = vec![false; n];
        target[0] = true;
        let p = Problem {
            target: Some(&target),
            avoid: None,
            start: Some(n / 2),
        };
        let few = Options {
            max_sweeps: 3,
            ..Options::default()
        };
        // Gauss-Seidel on the renumbered copy (reverse-BFS order), max-prob (attractor
        // policy), parallel Jacobi, and the paper's discounted objective.
        interrupts_at_every_poll(&m, Objective::MinCost, &p, &few);
        interrupts_at_every_poll(&m, Objective::MaxProb, &p, &few);
        let jac = Options {
            method: Method::Jacobi,
            parallel_threshold: 1,
            n_threads: 2,
            ..few
        };
        interrupts_at_every_poll(&m, Objective::MinCost, &p, &jac);
        let arrival: Vec<f64> = (0..n).map(|s| if s == 0 { 100.0 } else { -1.0 }).collect();
        let disc = Objective::Discounted {
            gamma: 0.99,
            row_reward: None,
            arrival_reward: Some(&arrival),
        };
        interrupts_at_every_poll(&m, disc, &p, &few);
        // The lexicographic phases: every move risks the sink (avoid) state n.
        let risky = risky_ring(n);
        let mut target = vec![false; n + 1];
        target[0] = true;
        let mut avoid = vec![false; n + 1];
        avoid[n] = true;
        let p = Problem {
            target: Some(&target),
            avoid: Some(&avoid),
            start: Some(n / 2),
        };
        let lex = Options {
            lexicographic: true,
            ..few
        };
        interrupts_at_every_poll(&risky, Objective::MinCost, &p, &lex);
    }

    /// A ring of `n` states plus a sink `n`: forward or back w.p. 0.9, the sink w.p. 0.1.
    fn risky_ring(n: usize) -> Mdp {
        let mut sp = vec![0i64];
        let mut rp = vec![0i64];
        let (mut col, mut prob) = (vec![], vec![]);
        for s in 0..n {
            for t in [(s + 1) % n, (s + n - 1) % n] {
                col.extend([t as i64, n as i64]);
                prob.extend([0.9, 0.1]);
                rp.push(col.len() as i64);
            }
            sp.push(rp.len() as i64 - 1);
        }
        col.push(n as i64);
        prob.push(1.0);
        rp.push(col.len() as i64);
        sp.push(rp.len() as i64 - 1);
        Mdp::from_csr(&sp, &rp, &col, &prob, None).unwrap()
    }

    #[test]
    fn lexicographic_ring_goes_the_short_way() {
        let n = 10;
        let m = risky_ring(n);
        let mut target = vec![false; n + 1];
        target[0] = true;
        let mut avoid = vec![false; n + 1];
        avoid[n] = true;
        let p = Problem {
            target: Some(&target),
            avoid: Some(&avoid),
            start: Some(3),
        };
        let opts = Options::planner(ObjectiveKind::Steps);
        let sol = solve(&m, Objective::MinCost, &p, &opts, &|| false).unwrap();
        let pr = sol.probability.as_ref().unwrap();
        let steps = sol.steps_to_end.as_ref().unwrap();
        for s in 1..n {
            let d = s.min(n - s);
            assert!((pr[s] - 0.9f64.powi(d as i32)).abs() < 1e-12, "state {s}");
            // Expected moves until the target or the sink: sum of 0.9^k, k < d.
            let e: f64 = (0..d).map(|k| 0.9f64.powi(k as i32)).sum();
            assert!(
                (steps[s] - e).abs() < 1e-9,
                "state {s}: {} vs {e}",
                steps[s]
            );
            // Back (action 1) below the middle; at the middle, a tie: the lowest index.
            assert_eq!(sol.policy[s], if s < n / 2 { 1 } else { 0 }, "state {s}");
            assert_eq!(sol.values[s], f64::INFINITY);
        }
        assert_eq!((pr[n], steps[n]), (0.0, 0.0));
        let plan = sol.plan.unwrap();
        assert_eq!((plan.states, plan.reached), (vec![3, 2, 1, 0], true));
    }

    #[test]
    fn time_limit_cuts_a_sweep_and_huge_limits_are_none() {
        let n = 300_000;
        let m = ring(n, 0.5);
        let mut target = vec![false; n];
        target[0] = true;
        let p = Problem {
            target: Some(&target),
            avoid: None,
            start: None,
        };
        let cut = Options {
            tol: 0.0,
            time_limit: Some(Duration::ZERO),
            ..Options::default()
        };
        let sol = solve(&m, Objective::MinCost, &p, &cut, &|| false).unwrap();
        assert_eq!(sol.status, Status::Interrupted);
        assert_eq!(sol.sweeps, 0);
        let huge = Options {
            max_sweeps: 2,
            time_limit: Some(Duration::MAX),
            ..Options::default()
        };
        let sol = solve(&m, Objective::MinCost, &p, &huge, &|| false).unwrap();
        assert_eq!(sol.status, Status::SweepCap);
        assert_eq!(sol.backups, 2 * sol.n_updated as u64);
    }

    #[test]
    fn thread_counts_are_checked_and_capped() {
        let m = ring(4, 0.0);
        let target = [true, false, false, false];
        let p = Problem {
            target: Some(&target),
            avoid: None,
            start: Some(2),
        };
        let many = Options {
            method: Method::Jacobi,
            parallel_threshold: 0,
            n_threads: MAX_THREADS + 1,
            ..Options::default()
        };
        let err = solve(&m, Objective::MinCost, &p, &many, &|| false).unwrap_err();
        assert!(err.to_string().contains("n_threads is 1025"), "{err}");
        // 1024 threads asked for 4 states: one block of states, so no pool at all.
        assert!(matches!(parallelism(MAX_THREADS, 4), Par::Off));
        let ok = Options {
            n_threads: MAX_THREADS,
            ..many
        };
        let sol = solve(&m, Objective::MinCost, &p, &ok, &|| false).unwrap();
        assert_eq!(sol.values[2], 2.0);
    }

    #[test]
    fn plan_cap_is_bounded_by_the_states() {
        // A ring the policy walks forever: any cap gives a plan of n_states steps.
        let m = ring(5, 0.0);
        let arrival = vec![-1.0; 5];
        let p = Problem {
            target: None,
            avoid: None,
            start: Some(0),
        };
        let obj = Objective::Discounted {
            gamma: 0.5,
            row_reward: None,
            arrival_reward: Some(&arrival),
        };
        let opts = Options {
            max_plan_steps: usize::MAX,
            ..Options::default()
        };
        let plan = solve(&m, obj, &p, &opts, &|| false).unwrap().plan.unwrap();
        assert_eq!(plan.actions.len(), 5);
        assert!(!plan.reached);
    }

    #[test]
    fn sweep_cap_and_paper_count() {
        let m = ring(20, 0.0);
        let mut target = vec![false; 20];
        target[10] = true;
        let arrival: Vec<f64> = (0..20)
            .map(|s| if s == 10 { 100.0 } else { -1.0 })
            .collect();
        let p = Problem {
            target: Some(&target),
            avoid: None,
            start: Some(0),
        };
        let obj = Objective::Discounted {
            gamma: 0.99,
            row_reward: None,
            arrival_reward: Some(&arrival),
        };
        let opts = Options {
            tol: 1e-4,
            max_sweeps: 3,
            order: Order::Index,
            ..Options::default()
        };
        let sol = solve(&m, obj, &p, &opts, &|| false).unwrap();
        assert_eq!(sol.status, Status::SweepCap);
        assert_eq!(sol.sweeps, 3);
        assert_eq!(sol.n_considered, 20);
        assert_eq!(sol.backups_paper, 60);
        assert_eq!(sol.backups, 57);
    }

    #[test]
    fn max_prob_policy_leaves_loops() {
        // 0 <-> 1 loop (action 0), 1 -> 2 target (action 1), 0 -> 3 trap half the time (action 1).
        let m = Mdp::from_csr(
            &[0, 2, 4, 5, 6],
            &[0, 1, 3, 4, 5, 6, 7],
            &[1, 3, 2, 0, 2, 2, 3],
            &[1.0, 0.5, 0.5, 1.0, 1.0, 1.0, 1.0],
            None,
        )
        .unwrap();
        let target = [false, false, true, false];
        let p = Problem {
            target: Some(&target),
            avoid: None,
            start: Some(0),
        };
        let sol = solve(&m, Objective::MaxProb, &p, &Options::default(), &|| false).unwrap();
        assert_eq!(sol.values[0], 1.0);
        assert_eq!(sol.values[3], 0.0);
        assert_eq!(sol.policy[1], 1);
        assert_eq!(sol.policy[0], 0);
        assert!(sol.plan.unwrap().reached);
    }
}
