//! An XML document as a tree of namespaced elements that remember their line and
//! column, read with quick-xml's namespace-aware reader. The SSP files are small
//! (kilobytes), so a tree is simpler than streaming and lets the reader and the
//! schema checks look anywhere.

use std::path::{Path, PathBuf};

use quick_xml::NsReader;
use quick_xml::events::{BytesStart, Event};
use quick_xml::name::ResolveResult;

use crate::SspError;
use cosim_fmi::description::parse::LineIndex;

pub const SSD: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
pub const SSC: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
pub const SSV: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";
pub const SSM: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping";
pub const SSB: &str = "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary";

/// The short prefix messages use for a namespace (`ssd:System`).
pub fn prefix_of(ns: &str) -> &str {
    match ns {
        SSD => "ssd",
        SSC => "ssc",
        SSV => "ssv",
        SSM => "ssm",
        SSB => "ssb",
        _ => ns,
    }
}

/// One element: namespace URI (empty when unbound), local name, attributes
/// (unprefixed ones with an empty namespace), text, children, position.
#[derive(Debug, Clone)]
pub struct Element {
    pub ns: String,
    pub name: String,
    pub attributes: Vec<Attribute>,
    pub children: Vec<Element>,
    pub text: String,
    pub line: usize,
    pub column: usize,
    /// Where its text starts (1-based), for messages about the text's content.
    pub text_at: (usize, usize),
}

#[derive(Debug, Clone)]
pub struct Attribute {
    pub ns: String,
    pub name: String,
    pub value: String,
}

impl Element {
    /// `ssd:Name` (or `{ns}Name` for a foreign namespace), for messages.
    pub fn qname(&self) -> String {
        if self.ns.is_empty() {
            self.name.clone()
        } else {
            format!("{}:{}", prefix_of(&self.ns), self.name)
        }
    }

    pub fn is(&self, ns: &str, name: &str) -> bool {
        self.ns == ns && self.name == name
    }

    /// An unprefixed attribute.
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|a| a.ns.is_empty() && a.name == name)
            .map(|a| a.value.as_str())
    }

    pub fn child(&self, ns: &str, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.is(ns, name))
    }

    pub fn children<'a>(&'a self, ns: &'a str, name: &'a str) -> impl Iterator<Item = &'a Element> {
        self.children.iter().filter(move |c| c.is(ns, name))
    }
}

/// A parsed document: its root and the file messages name.
#[derive(Debug, Clone)]
pub struct Document {
    pub file: PathBuf,
    pub root: Element,
}

impl Document {
    /// An error at `element`'s position in this document.
    pub fn error(&self, element: &Element, message: impl Into<String>) -> SspError {
        SspError::at(&self.file, element.line, element.column, message)
    }
}

/// Line and column of a byte offset given as quick-xml gives it.
fn at(lines: &LineIndex<'_>, offset: u64) -> (usize, usize) {
    lines.line_column(usize::try_from(offset).unwrap_or(usize::MAX))
}

/// The deepest nesting read: the checks and the reader walk the tree
/// recursively, and a deeper document would only be an attack on the stack.
const MAX_DEPTH: usize = 256;

/// Reads and parses `path`.
pub fn read_file(path: &Path) -> Result<Document, SspError> {
    let bytes = std::fs::read(path).map_err(|e| {
        SspError::file(
            path,
            format!("cannot read it: {e}; check the path and its permissions"),
        )
    })?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let prefix = std::str::from_utf8(valid).unwrap_or_default();
        let (line, column) = LineIndex::new(prefix).line_column(prefix.len());
        SspError::at(
            path,
            line,
            column,
            "the file is not valid UTF-8; SSP files are UTF-8 encoded XML",
        )
    })?;
    parse(&text, path)
}

/// Parses XML text; `file` names it in messages.
pub fn parse(text: &str, file: &Path) -> Result<Document, SspError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let lines = LineIndex::new(text);
    let fail = |offset: u64, message: String| {
        let (line, column) = at(&lines, offset);
        SspError::at(file, line, column, message)
    };
    let mut reader = NsReader::from_str(text);
    let mut stack: Vec<Element> = Vec::new();
    let mut root: Option<Element> = None;
    loop {
        let position = reader.buffer_position();
        let (_, event) = match reader.read_resolved_event() {
            Ok(x) => x,
            Err(e) => {
                return Err(fail(
                    reader.error_position(),
                    format!("not well-formed XML: {e}"),
                ));
            }
        };
        let done = match event {
            Event::Start(start) => {
                if stack.len() >= MAX_DEPTH {
                    return Err(fail(
                        position,
                        format!(
                            "elements nested more than {MAX_DEPTH} deep; no SSP file needs that many (is the \
                             file what it should be?)"
                        ),
                    ));
                }
                let (line, column) = at(&lines, position);
                stack.push(element(&reader, &start, line, column).map_err(|m| fail(position, m))?);
                None
            }
            Event::Empty(start) => {
                let (line, column) = at(&lines, position);
                Some(element(&reader, &start, line, column).map_err(|m| fail(position, m))?)
            }
            Event::End(_) => stack.pop(),
            Event::Text(t) => {
                let t = t
                    .unescape()
                    .map_err(|e| fail(position, format!("bad text: {e}")))?;
                match stack.last_mut() {
                    Some(open) => {
                        if open.text.is_empty() {
                            open.text_at = at(&lines, position);
                        }
                        open.text.push_str(&t)
                    }
                    None if !t.trim().is_empty() => {
                        return Err(fail(position, "text outside the root element".into()));
                    }
                    None => {}
                }
                None
            }
            Event::CData(c) => {
                if let Some(open) = stack.last_mut() {
                    open.text.push_str(&String::from_utf8_lossy(&c));
                }
                None
            }
            Event::Eof => {
                if let Some(open) = stack.last() {
                    return Err(fail(
                        position,
                        format!(
                            "unexpected end of file: <{}> opened at line {}, column {} is never closed",
                            open.qname(),
                            open.line,
                            open.column
                        ),
                    ));
                }
                break;
            }
            _ => None,
        };
        if let Some(done) = done {
            match stack.last_mut() {
                Some(parent) => parent.children.push(done),
                None if root.is_some() => {
                    return Err(fail(
                        position,
                        format!("a second root element <{}>", done.qname()),
                    ));
                }
                None => root = Some(done),
            }
        }
    }
    let root = root.ok_or_else(|| fail(0, "the document has no root element".into()))?;
    Ok(Document {
        file: file.to_path_buf(),
        root,
    })
}

fn namespace(result: ResolveResult<'_>, what: &str) -> Result<String, String> {
    match result {
        ResolveResult::Bound(ns) => Ok(String::from_utf8_lossy(ns.as_ref()).into_owned()),
        ResolveResult::Unbound => Ok(String::new()),
        ResolveResult::Unknown(prefix) => Err(format!(
            "{what} uses the prefix \"{}\", which no xmlns declaration binds; declare it (e.g. xmlns:ssd=\"{SSD}\")",
            String::from_utf8_lossy(&prefix)
        )),
    }
}

fn element(
    reader: &NsReader<&[u8]>,
    start: &BytesStart<'_>,
    line: usize,
    column: usize,
) -> Result<Element, String> {
    let raw = String::from_utf8_lossy(start.name().as_ref()).into_owned();
    let (ns, local) = reader.resolve_element(start.name());
    let ns = namespace(ns, &format!("<{raw}>"))?;
    let name = String::from_utf8_lossy(local.as_ref()).into_owned();
    let mut attributes = Vec::new();
    for a in start.attributes() {
        let a = a.map_err(|e| format!("in <{raw}>: {e}"))?;
        let key = a.key.as_ref();
        if key == b"xmlns" || key.starts_with(b"xmlns:") {
            continue;
        }
        let raw_key = String::from_utf8_lossy(key).into_owned();
        let (ans, alocal) = reader.resolve_attribute(a.key);
        let ans = namespace(ans, &format!("attribute {raw_key} of <{raw}>"))?;
        let value = a
            .unescape_value()
            .map_err(|e| format!("in <{raw}>, attribute {raw_key}: {e}"))?
            .into_owned();
        attributes.push(Attribute {
            ns: ans,
            name: String::from_utf8_lossy(alocal.as_ref()).into_owned(),
            value,
        });
    }
    Ok(Element {
        ns,
        name,
        attributes,
        children: Vec::new(),
        text: String::new(),
        line,
        column,
        text_at: (line, column),
    })
}

/// Text for an attribute value, escaped (`&`, `<`, `"`, and the whitespace
/// characters an attribute value would otherwise lose to normalisation).
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\n' => out.push_str("&#10;"),
            '\r' => out.push_str("&#13;"),
            '\t' => out.push_str("&#9;"),
            c => out.push(c),
        }
    }
    out
}
