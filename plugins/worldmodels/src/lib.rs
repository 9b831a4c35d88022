//! # rlrt-worldmodels
//!
//! World Models (Ha & Schmidhuber 2018) as rlrt components.
pub mod cmaes;
pub mod eigen;
pub mod lstm;
pub mod mdn;
pub mod rng;
pub mod rnn;
pub mod train;
