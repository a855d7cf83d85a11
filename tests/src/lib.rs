//! Integration tests live in tests/tests/.
//!
//! The README's Rust example runs as a doc test of this crate (its other code
//! blocks, marked sh, python or text, are left to tests/python/test_readme.py).

#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
pub struct ReadmeRustExample;
