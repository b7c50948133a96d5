//! A parser for ROS 2 `.msg` and `.action` files (the rosidl text format).
//!
//! Used to check the hand-written Rust types against the interface files, and to build
//! the `ros2msg` schema text that MCAP files carry. It never panics on bad text: every
//! problem is a [`MsgParseError`] naming the line.

use std::fmt;

/// A ROS 2 type name split into package and short name, e.g. `sensor_msgs` / `Image`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct TypeRef {
    /// The package, e.g. `sensor_msgs`.
    pub package: String,
    /// The short type name, e.g. `Image`.
    pub name: String,
}

impl TypeRef {
    /// Parses `pkg/Name` or `pkg/msg/Name`.
    pub fn parse(full: &str) -> Option<Self> {
        let parts: Vec<&str> = full.split('/').collect();
        let (package, name) = match parts.as_slice() {
            [p, n] => (*p, *n),
            [p, "msg", n] => (*p, *n),
            _ => return None,
        };
        if package.is_empty() || name.is_empty() {
            return None;
        }
        Some(Self {
            package: package.to_owned(),
            name: name.to_owned(),
        })
    }

    /// `pkg/msg/Name`, the form rosbag2 and `ros2 topic` use.
    pub fn full_name(&self) -> String {
        format!("{}/msg/{}", self.package, self.name)
    }

    /// `pkg/Name`, the form dependent definitions use in schema text.
    pub fn short_name(&self) -> String {
        format!("{}/{}", self.package, self.name)
    }
}

impl fmt::Display for TypeRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.full_name())
    }
}

/// The element type of a field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseType {
    /// A primitive: `bool`, `byte`, `char`, `int8`..`uint64`, `float32`, `float64`.
    Primitive(String),
    /// `string` or `string<=N`.
    String,
    /// `wstring`.
    WString,
    /// Another message type.
    Message(TypeRef),
}

/// How many elements a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arity {
    /// One value.
    Single,
    /// `T[N]`.
    Fixed(usize),
    /// `T[]`.
    Unbounded,
    /// `T[<=N]`.
    Bounded(usize),
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Field name.
    pub name: String,
    /// Element type.
    pub base: BaseType,
    /// Array kind.
    pub arity: Arity,
}

/// One constant of a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Constant {
    /// Constant name.
    pub name: String,
    /// Its primitive type.
    pub type_name: String,
    /// Its value as written.
    pub value: String,
}

/// A parsed message definition.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MsgSpec {
    /// Fields in declaration order.
    pub fields: Vec<Field>,
    /// Constants in declaration order.
    pub constants: Vec<Constant>,
}

impl MsgSpec {
    /// The message types this one refers to directly.
    pub fn dependencies(&self) -> Vec<TypeRef> {
        let mut deps = Vec::new();
        for f in &self.fields {
            if let BaseType::Message(t) = &f.base {
                if !deps.contains(t) {
                    deps.push(t.clone());
                }
            }
        }
        deps
    }
}

/// A parsed `.action` file: goal, result and feedback.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ActionSpec {
    /// The goal part.
    pub goal: MsgSpec,
    /// The result part.
    pub result: MsgSpec,
    /// The feedback part.
    pub feedback: MsgSpec,
}

/// What was wrong with a definition, and on which line (1-based).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MsgParseError {
    /// A line that is neither a field nor a constant.
    #[error("line {line}: expected `TYPE NAME` or `TYPE NAME=VALUE`, found {text:?}")]
    Malformed {
        /// 1-based line number.
        line: usize,
        /// The offending text.
        text: String,
    },
    /// A type that is not a primitive and not `pkg/Name`.
    #[error("line {line}: unknown or malformed type {type_name:?}")]
    BadType {
        /// 1-based line number.
        line: usize,
        /// The type text.
        type_name: String,
    },
    /// A field or constant name that is not a valid identifier.
    #[error("line {line}: invalid name {name:?}")]
    BadName {
        /// 1-based line number.
        line: usize,
        /// The name text.
        name: String,
    },
    /// The same name twice.
    #[error("line {line}: duplicate name {name:?}")]
    Duplicate {
        /// 1-based line number.
        line: usize,
        /// The repeated name.
        name: String,
    },
    /// An action file without exactly two `---` separators.
    #[error("an action needs exactly 3 parts separated by `---`, found {parts}")]
    ActionParts {
        /// How many parts were found.
        parts: usize,
    },
    /// A service file without exactly one `---` separator.
    #[error("a service needs exactly 2 parts separated by `---`, found {parts}")]
    ServiceParts {
        /// How many parts were found.
        parts: usize,
    },
}

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "float32", "float64",
];

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn parse_base(type_text: &str, own_package: &str, line: usize) -> Result<BaseType, MsgParseError> {
    let bad = || MsgParseError::BadType {
        line,
        type_name: type_text.to_owned(),
    };
    if PRIMITIVES.contains(&type_text) {
        return Ok(BaseType::Primitive(type_text.to_owned()));
    }
    if type_text == "string" {
        return Ok(BaseType::String);
    }
    if type_text == "wstring" {
        return Ok(BaseType::WString);
    }
    if let Some(bound) = type_text.strip_prefix("string<=") {
        return bound
            .parse::<usize>()
            .map(|_| BaseType::String)
            .map_err(|_| bad());
    }
    if let Some(bound) = type_text.strip_prefix("wstring<=") {
        return bound
            .parse::<usize>()
            .map(|_| BaseType::WString)
            .map_err(|_| bad());
    }
    // ROS 1 style builtins that rosidl still maps.
    if type_text == "time" {
        return Ok(BaseType::Message(TypeRef {
            package: "builtin_interfaces".into(),
            name: "Time".into(),
        }));
    }
    if type_text == "duration" {
        return Ok(BaseType::Message(TypeRef {
            package: "builtin_interfaces".into(),
            name: "Duration".into(),
        }));
    }
    if type_text.contains('/') {
        let t = TypeRef::parse(type_text).ok_or_else(bad)?;
        if !is_identifier(&t.package) || !is_identifier(&t.name) {
            return Err(bad());
        }
        return Ok(BaseType::Message(t));
    }
    if is_identifier(type_text) && type_text.starts_with(|c: char| c.is_ascii_uppercase()) {
        return Ok(BaseType::Message(TypeRef {
            package: own_package.to_owned(),
            name: type_text.to_owned(),
        }));
    }
    Err(bad())
}

fn parse_type(
    type_text: &str,
    own_package: &str,
    line: usize,
) -> Result<(BaseType, Arity), MsgParseError> {
    let bad = || MsgParseError::BadType {
        line,
        type_name: type_text.to_owned(),
    };
    if let Some(open) = type_text.find('[') {
        let inner = type_text[open + 1..].strip_suffix(']').ok_or_else(bad)?;
        let arity = if inner.is_empty() {
            Arity::Unbounded
        } else if let Some(b) = inner.strip_prefix("<=") {
            Arity::Bounded(b.parse().map_err(|_| bad())?)
        } else {
            Arity::Fixed(inner.parse().map_err(|_| bad())?)
        };
        Ok((parse_base(&type_text[..open], own_package, line)?, arity))
    } else {
        Ok((parse_base(type_text, own_package, line)?, Arity::Single))
    }
}

/// Parses the text of a `.msg` file. `own_package` resolves unqualified type names.
pub fn parse_msg(text: &str, own_package: &str) -> Result<MsgSpec, MsgParseError> {
    parse_msg_from_line(text, own_package, 1)
}

fn parse_msg_from_line(
    text: &str,
    own_package: &str,
    first_line: usize,
) -> Result<MsgSpec, MsgParseError> {
    let mut spec = MsgSpec::default();
    let mut names: Vec<String> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = first_line + i;
        let content = raw.split('#').next().unwrap_or("").trim();
        if content.is_empty() {
            continue;
        }
        let (type_text, rest) =
            content
                .split_once(char::is_whitespace)
                .ok_or_else(|| MsgParseError::Malformed {
                    line,
                    text: raw.to_owned(),
                })?;
        let rest = rest.trim();
        if let Some((name, value)) = rest.split_once('=') {
            let name = name.trim();
            if !is_identifier(name) {
                return Err(MsgParseError::BadName {
                    line,
                    name: name.to_owned(),
                });
            }
            let (base, arity) = parse_type(type_text, own_package, line)?;
            if !matches!(base, BaseType::Primitive(_) | BaseType::String) || arity != Arity::Single
            {
                return Err(MsgParseError::BadType {
                    line,
                    type_name: type_text.to_owned(),
                });
            }
            if names.iter().any(|n| n == name) {
                return Err(MsgParseError::Duplicate {
                    line,
                    name: name.to_owned(),
                });
            }
            names.push(name.to_owned());
            spec.constants.push(Constant {
                name: name.to_owned(),
                type_name: type_text.to_owned(),
                value: value.trim().to_owned(),
            });
        } else {
            // `TYPE NAME [DEFAULT]`
            let name = rest.split_whitespace().next().unwrap_or("");
            if !is_identifier(name) {
                return Err(MsgParseError::BadName {
                    line,
                    name: name.to_owned(),
                });
            }
            let (base, arity) = parse_type(type_text, own_package, line)?;
            if names.iter().any(|n| n == name) {
                return Err(MsgParseError::Duplicate {
                    line,
                    name: name.to_owned(),
                });
            }
            names.push(name.to_owned());
            spec.fields.push(Field {
                name: name.to_owned(),
                base,
                arity,
            });
        }
    }
    Ok(spec)
}

/// Parses the text of a `.action` file.
pub fn parse_action(text: &str, own_package: &str) -> Result<ActionSpec, MsgParseError> {
    let parts = split_parts(text);
    if parts.len() != 3 {
        return Err(MsgParseError::ActionParts { parts: parts.len() });
    }
    let parse = |(first, body): &(usize, String)| parse_msg_from_line(body, own_package, *first);
    Ok(ActionSpec {
        goal: parse(&parts[0])?,
        result: parse(&parts[1])?,
        feedback: parse(&parts[2])?,
    })
}

/// The `---`-separated parts of a `.srv` or `.action` file, each with its first line number.
fn split_parts(text: &str) -> Vec<(usize, String)> {
    let mut parts: Vec<(usize, String)> = vec![(1, String::new())];
    for (i, line) in text.lines().enumerate() {
        if line.trim() == "---" {
            parts.push((i + 2, String::new()));
        } else if let Some((_, current)) = parts.last_mut() {
            current.push_str(line);
            current.push('\n');
        }
    }
    parts
}

/// A parsed `.srv` file.
#[derive(Debug, Clone, PartialEq)]
pub struct ServiceSpec {
    /// `Name_Request`.
    pub request: MsgSpec,
    /// `Name_Response`.
    pub response: MsgSpec,
}

/// Parses a `.srv` file: request and response separated by `---`.
pub fn parse_service(text: &str, own_package: &str) -> Result<ServiceSpec, MsgParseError> {
    let parts = split_parts(text);
    if parts.len() != 2 {
        return Err(MsgParseError::ServiceParts { parts: parts.len() });
    }
    let parse = |(first, body): &(usize, String)| parse_msg_from_line(body, own_package, *first);
    Ok(ServiceSpec {
        request: parse(&parts[0])?,
        response: parse(&parts[1])?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_fields_constants_and_arrays() {
        let spec = parse_msg(
            "uint8 A=1 # comment\nstring s\nfloat32[3] p\nFoo[] items\ngeometry_msgs/Point[<=2] q\nint32 d 5\n",
            "pkg",
        )
        .unwrap();
        assert_eq!(spec.constants[0].name, "A");
        assert_eq!(spec.fields.len(), 5);
        assert_eq!(spec.fields[1].arity, Arity::Fixed(3));
        assert_eq!(
            spec.fields[2].base,
            BaseType::Message(TypeRef {
                package: "pkg".into(),
                name: "Foo".into()
            })
        );
        assert_eq!(spec.fields[3].arity, Arity::Bounded(2));
        assert_eq!(spec.fields[4].name, "d");
    }

    #[test]
    fn reports_the_line_of_a_bad_type() {
        let err = parse_msg("string ok\nfloat99 x\n", "pkg").unwrap_err();
        assert_eq!(
            err,
            MsgParseError::BadType {
                line: 2,
                type_name: "float99".into()
            }
        );
        assert!(matches!(
            parse_msg("int32\n", "p"),
            Err(MsgParseError::Malformed { line: 1, .. })
        ));
        assert!(matches!(
            parse_msg("int32 a\nint32 a\n", "p"),
            Err(MsgParseError::Duplicate { .. })
        ));
        assert!(matches!(
            parse_msg("int32[x] a\n", "p"),
            Err(MsgParseError::BadType { .. })
        ));
        assert!(matches!(
            parse_msg("int32 9a\n", "p"),
            Err(MsgParseError::BadName { .. })
        ));
    }

    #[test]
    fn action_needs_three_parts() {
        assert!(matches!(
            parse_action("int32 a\n", "p"),
            Err(MsgParseError::ActionParts { parts: 1 })
        ));
        assert!(matches!(
            parse_service("int32 a\n---\n---\n", "p"),
            Err(MsgParseError::ServiceParts { parts: 3 })
        ));
        let srv = parse_service("string q\n---\nbool ok\n", "p").unwrap();
        assert_eq!(
            (
                srv.request.fields.len(),
                srv.response.fields[0].name.as_str()
            ),
            (1, "ok")
        );
        let a = parse_action("int32 a\n---\nint32 b\n---\nint32 c\n", "p").unwrap();
        assert_eq!(a.feedback.fields[0].name, "c");
    }
}
