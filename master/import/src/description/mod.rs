//! modelDescription.xml: typed structures ([`model`]), parsing ([`mod@parse`]) and
//! validation ([`mod@validate`]) with file, line and column in every message.

pub mod model;
pub mod parse;
pub mod validate;

pub use model::*;
pub use parse::{ParseError, parse, parse_file};
pub use validate::{Problem, Severity, validate};
