//! apmdp-core: sparse MDPs, value iteration, plan extraction and product construction for
//! planning with state abstractions.
//!
//! Pure Rust (no Python); the bindings live in the `apmdp-py` crate. The core takes flat
//! arrays and knows nothing about LTL or names. Every call that can run long takes the
//! caller's stop flag (`&dyn Fn() -> bool`, `&|| false` for none) and polls it often
//! enough to end within milliseconds at any moment (see [`stop`]).
//!
//! ```
//! use apmdp_core::{solve, Mdp, Objective, Options, Problem};
//! // A corridor of 4 cells, actions left/right; reach cell 3 from cell 0.
//! let succ: Vec<i64> = (0..4i64).flat_map(|s| [(s - 1).max(0), (s + 1).min(3)]).collect();
//! let mdp = Mdp::from_successors(2, &succ, None).unwrap();
//! let target = [false, false, false, true];
//! let problem = Problem { target: Some(&target), avoid: None, start: Some(0) };
//! let sol = solve(&mdp, Objective::MinCost, &problem, &Options::default(), &|| false).unwrap();
//! assert_eq!(sol.values[0], 3.0);
//! assert_eq!(sol.plan.unwrap().states, vec![0, 1, 2, 3]);
//! ```

pub mod chain;
pub mod error;
pub mod evaluate;
pub mod graph;
pub mod mdp;
pub mod option_model;
pub mod plan;
pub mod product;
pub mod slip;
pub mod smdp;
pub mod stop;
pub mod vi;

pub use chain::{solve_chain, ChainEnd, ChainSolution, Hop};
pub use error::{ModelError, SolveError};
pub use evaluate::{evaluate_policy, policy_chain, EvaluateError, Evaluation, PolicyChain};
pub use graph::completable;
pub use mdp::{Mdp, Transitions};
pub use option_model::{option_models, OptionError, OptionModel};
pub use plan::{extract_plan, extract_plan_with_stop, Plan};
pub use product::{build_product, Automaton, Product, DEFAULT_MAX_PRODUCT_STATES};
pub use slip::{slip_csr, SlipCsr, SlipError};
pub use smdp::{semi_mdp, SemiMdpError, SemiMdpSpec};
pub use stop::{collect_with_stop, Interrupted, POLL_EVERY};
pub use vi::{
    solve, Init, Method, Objective, ObjectiveKind, Options, Order, Problem, Solution, Status,
    DEFAULT_MAX_SWEEPS, DEFAULT_TOL, MAX_THREADS, PAPER_FAIL_REWARD, PAPER_GAMMA,
    PAPER_GOAL_REWARD, PAPER_MAX_SWEEPS, PAPER_STAY_REWARD, PAPER_TOL,
};

/// The crate version.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
