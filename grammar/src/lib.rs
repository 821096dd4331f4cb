//! The dem case language: grammar, syntax tree, parser and formatter.
//!
//! `parse` turns source text into an [`ast::File`] with spans on every node; [`format()`]
//! prints a file canonically, keeping its comments. Meaning (names, units, types) is the
//! compiler's business, not this crate's.

pub mod ast;
pub mod diag;
pub mod fmt;
pub mod parse;

pub use diag::{Diagnostic, Label, Severity};
pub use fmt::format;
pub use parse::{decode, parse, parse_bytes, parse_expr};
