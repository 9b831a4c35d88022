//! The space translation's own tests. The library is a `cdylib` that links libpython, so they
//! cannot run as its unit tests on a machine without Python; `spaces.rs` needs only rlrt-core
//! and is compiled into this test on its own.

#[path = "../src/spaces.rs"]
#[allow(dead_code)]
mod spaces;
