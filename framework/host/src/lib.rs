//! # rlrt-host
//!
//! The host side of rlrt: finds, checks and loads plugin libraries ([`loader`]), parses scenarios
//! in two passes ([`scenario`]), runs their stages into a run directory ([`runner`]), and
//! estimates how long that takes from earlier runs ([`estimate`]).

pub mod builtin;
pub mod cache;
pub mod error;
pub mod estimate;
pub mod loader;
pub mod lock;
pub mod overrides;
pub mod rundir;
pub mod runner;
pub mod scenario;
pub mod seed;
pub mod session;
