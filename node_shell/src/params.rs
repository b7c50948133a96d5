//! Typed, validated node parameters from ROS 2 parameter files
//! (`node_name: ros__parameters: ...`) and `-p name:=value`.
//!
//! Order of precedence as in ROS 2: declared default, then each `--params-file` in order
//! (`/**` entries first, then the entries naming this node), then `-p` in order. A value
//! of the wrong type, out of its range, or a name this node does not declare is an error
//! naming the parameter; mains turn it into exit code 2.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// A parameter value, as ROS 2's parameter types.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// bool
    Bool(bool),
    /// int64
    Integer(i64),
    /// float64
    Double(f64),
    /// string
    String(String),
    /// bool[]
    BoolArray(Vec<bool>),
    /// int64[]
    IntegerArray(Vec<i64>),
    /// float64[]
    DoubleArray(Vec<f64>),
    /// string[]
    StringArray(Vec<String>),
}

impl ParamValue {
    /// The ROS 2 type name, for messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Self::Bool(_) => "bool",
            Self::Integer(_) => "integer",
            Self::Double(_) => "double",
            Self::String(_) => "string",
            Self::BoolArray(_) => "bool array",
            Self::IntegerArray(_) => "integer array",
            Self::DoubleArray(_) => "double array",
            Self::StringArray(_) => "string array",
        }
    }

    /// Parses `-p` text the way ROS 2 does: as a YAML value.
    pub fn parse_cli(text: &str) -> Self {
        match serde_yaml::from_str::<serde_yaml::Value>(text) {
            Ok(v) => Self::from_yaml(&v).unwrap_or_else(|| Self::String(text.to_owned())),
            Err(_) => Self::String(text.to_owned()),
        }
    }

    fn from_yaml(v: &serde_yaml::Value) -> Option<Self> {
        use serde_yaml::Value as Y;
        Some(match v {
            Y::Bool(b) => Self::Bool(*b),
            Y::Number(n) if n.is_i64() => Self::Integer(n.as_i64()?),
            Y::Number(n) => Self::Double(n.as_f64()?),
            Y::String(s) => Self::String(s.clone()),
            Y::Sequence(items) => {
                let parsed: Option<Vec<Self>> = items.iter().map(Self::from_yaml).collect();
                let parsed = parsed?;
                if parsed.iter().all(|p| matches!(p, Self::Bool(_))) && !parsed.is_empty() {
                    Self::BoolArray(
                        parsed
                            .iter()
                            .filter_map(|p| {
                                if let Self::Bool(b) = p {
                                    Some(*b)
                                } else {
                                    None
                                }
                            })
                            .collect(),
                    )
                } else if parsed.iter().all(|p| matches!(p, Self::Integer(_))) && !parsed.is_empty()
                {
                    Self::IntegerArray(
                        parsed
                            .iter()
                            .filter_map(|p| {
                                if let Self::Integer(i) = p {
                                    Some(*i)
                                } else {
                                    None
                                }
                            })
                            .collect(),
                    )
                } else if parsed
                    .iter()
                    .all(|p| matches!(p, Self::Integer(_) | Self::Double(_)))
                {
                    Self::DoubleArray(
                        parsed
                            .iter()
                            .filter_map(|p| match p {
                                Self::Integer(i) => Some(*i as f64),
                                Self::Double(d) => Some(*d),
                                _ => None,
                            })
                            .collect(),
                    )
                } else if parsed.iter().all(|p| matches!(p, Self::String(_))) {
                    Self::StringArray(
                        parsed
                            .iter()
                            .filter_map(|p| {
                                if let Self::String(s) = p {
                                    Some(s.clone())
                                } else {
                                    None
                                }
                            })
                            .collect(),
                    )
                } else {
                    return None;
                }
            }
            _ => return None,
        })
    }

    /// Converts `self` to the declared type of `like`, allowing integer -> double
    /// (so `-p rate_hz:=30` works for a double) and an empty list for any array type.
    fn coerce_to(self, like: &ParamValue) -> Option<ParamValue> {
        use ParamValue as P;
        match (self, like) {
            (P::Bool(b), P::Bool(_)) => Some(P::Bool(b)),
            (P::Integer(i), P::Integer(_)) => Some(P::Integer(i)),
            (P::Integer(i), P::Double(_)) => Some(P::Double(i as f64)),
            (P::Double(d), P::Double(_)) => Some(P::Double(d)),
            (P::String(s), P::String(_)) => Some(P::String(s)),
            (P::BoolArray(v), P::BoolArray(_)) => Some(P::BoolArray(v)),
            (P::IntegerArray(v), P::IntegerArray(_)) => Some(P::IntegerArray(v)),
            (P::IntegerArray(v), P::DoubleArray(_)) => {
                Some(P::DoubleArray(v.into_iter().map(|i| i as f64).collect()))
            }
            (P::DoubleArray(v), P::DoubleArray(_)) => Some(P::DoubleArray(v)),
            (P::DoubleArray(v), P::BoolArray(_)) if v.is_empty() => Some(P::BoolArray(vec![])),
            (P::DoubleArray(v), P::IntegerArray(_)) if v.is_empty() => {
                Some(P::IntegerArray(vec![]))
            }
            (P::DoubleArray(v), P::StringArray(_)) if v.is_empty() => Some(P::StringArray(vec![])),
            (P::StringArray(v), P::StringArray(_)) => Some(P::StringArray(v)),
            _ => None,
        }
    }
}

impl fmt::Display for ParamValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Bool(b) => write!(f, "{b}"),
            Self::Integer(i) => write!(f, "{i}"),
            Self::Double(d) => write!(f, "{d}"),
            Self::String(s) => write!(f, "{s:?}"),
            Self::BoolArray(v) => write!(f, "{v:?}"),
            Self::IntegerArray(v) => write!(f, "{v:?}"),
            Self::DoubleArray(v) => write!(f, "{v:?}"),
            Self::StringArray(v) => write!(f, "{v:?}"),
        }
    }
}

/// One declared parameter: its name, default (which fixes its type), description and range.
#[derive(Debug, Clone)]
pub struct ParamDecl {
    /// Name, `a.b` for nested YAML keys.
    pub name: &'static str,
    /// Default value; its variant is the parameter's type.
    pub default: ParamValue,
    /// One line for `--help` and errors.
    pub description: &'static str,
    /// Inclusive numeric range, for integers and doubles (and each element of their arrays).
    pub range: Option<(f64, f64)>,
    /// Whether the node applies a new value while it runs (set through the parameter
    /// services); the others are read-only once the node started, as ROS 2's descriptor says.
    pub dynamic: bool,
    /// The values a string parameter may take (compared ignoring ASCII case); `None`: any.
    pub choices: Option<&'static [&'static str]>,
    /// A secret (a token): the parameter services never give its value out.
    pub secret: bool,
}

impl ParamDecl {
    /// A parameter with no range.
    pub fn new(name: &'static str, default: ParamValue, description: &'static str) -> Self {
        Self {
            name,
            default,
            description,
            range: None,
            dynamic: false,
            choices: None,
            secret: false,
        }
    }

    /// Marks the parameter as a secret (see [`ParamDecl::secret`]).
    pub fn secret(mut self) -> Self {
        self.secret = true;
        self
    }

    /// Limits a string parameter to `choices` (compared ignoring ASCII case).
    pub fn choices(mut self, choices: &'static [&'static str]) -> Self {
        self.choices = Some(choices);
        self
    }

    /// Marks the parameter as applied at run time (see [`ParamDecl::dynamic`]).
    pub fn dynamic(mut self) -> Self {
        self.dynamic = true;
        self
    }

    /// Adds an inclusive numeric range.
    pub fn range(mut self, min: f64, max: f64) -> Self {
        self.range = Some((min, max));
        self
    }
}

/// Where a value came from, for error messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// `-p` on the command line.
    CommandLine,
    /// A parameter file.
    File(PathBuf),
    /// A `set_parameters` request to the running node.
    Service,
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::CommandLine => write!(f, "command line"),
            Self::File(p) => write!(f, "{}", p.display()),
            Self::Service => write!(f, "set_parameters"),
        }
    }
}

/// What was wrong with a parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// A value of another type than declared.
    #[error("parameter '{name}' ({origin}): expected {expected}, got {got} {value}")]
    WrongType {
        /// Parameter name.
        name: String,
        /// Declared type.
        expected: &'static str,
        /// Given type.
        got: &'static str,
        /// Given value.
        value: String,
        /// Where it came from.
        origin: Origin,
    },
    /// A number outside the declared range (or not finite).
    #[error("parameter '{name}' ({origin}): {value} is outside [{min}, {max}]")]
    OutOfRange {
        /// Parameter name.
        name: String,
        /// Given value.
        value: String,
        /// Range.
        min: f64,
        /// Range.
        max: f64,
        /// Where it came from.
        origin: Origin,
    },
    /// A name this node does not declare.
    #[error("parameter '{name}' ({origin}) is not a parameter of this node; known: {known}")]
    Unknown {
        /// Parameter name.
        name: String,
        /// Where it came from.
        origin: Origin,
        /// The declared names.
        known: String,
    },
    /// A parameter file that cannot be read or is not in the ROS 2 format.
    #[error("parameter file {}: {reason}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
    /// A value of the right type that the node cannot use (an unknown name, ...).
    #[error("parameter '{name}': {why}")]
    Invalid {
        /// Parameter name.
        name: String,
        /// What is wrong with the value.
        why: String,
    },
    /// A parameter the node reads only at start, set while it runs.
    #[error("parameter '{0}' is read-only while the node runs: set it in the parameter file or with -p, and restart the node")]
    ReadOnly(String),
    /// Code asked for a parameter it did not declare, or as another type (a bug).
    #[error("parameter '{0}' is not declared with that type (a bug in the node)")]
    Undeclared(String),
}

/// The resolved parameters of one node.
#[derive(Debug, Clone)]
pub struct Params {
    values: BTreeMap<String, ParamValue>,
    decls: Vec<ParamDecl>,
}

impl Params {
    /// Resolves the parameters of the node `namespace`/`node_name`.
    pub fn resolve(
        namespace: &str,
        node_name: &str,
        decls: &[ParamDecl],
        files: &[PathBuf],
        cli: &[(String, String)],
    ) -> Result<Self, ParamError> {
        let mut values: BTreeMap<String, ParamValue> = decls
            .iter()
            .map(|d| (d.name.to_owned(), d.default.clone()))
            .collect();
        let fqn = if namespace == "/" || namespace.is_empty() {
            format!("/{node_name}")
        } else {
            format!("{}/{node_name}", namespace.trim_end_matches('/'))
        };
        for path in files {
            for (key, value, for_this_node) in read_file(path, &fqn, node_name)? {
                let origin = Origin::File(path.clone());
                match decls.iter().find(|d| d.name == key) {
                    Some(d) => {
                        values.insert(key, check(d, value, origin)?);
                    }
                    // Entries for `/**` may be meant for other nodes.
                    None if !for_this_node => {}
                    None => return Err(unknown(&key, origin, decls)),
                }
            }
        }
        for (name, text) in cli {
            let d = decls
                .iter()
                .find(|d| d.name == name)
                .ok_or_else(|| unknown(name, Origin::CommandLine, decls))?;
            values.insert(
                name.clone(),
                check(d, ParamValue::parse_cli(text), Origin::CommandLine)?,
            );
        }
        Ok(Self {
            values,
            decls: decls.to_vec(),
        })
    }

    /// The declarations the values were checked against.
    pub fn decls(&self) -> &[ParamDecl] {
        &self.decls
    }

    /// Sets `name` to `value` while the node runs: the name must be declared, the parameter
    /// dynamic, the value of its type and in its range. Nothing changes on an error.
    pub fn set(&mut self, name: &str, value: ParamValue) -> Result<(), ParamError> {
        let d = self
            .decls
            .iter()
            .find(|d| d.name == name)
            .ok_or_else(|| unknown(name, Origin::Service, &self.decls))?;
        if !d.dynamic {
            return Err(ParamError::ReadOnly(name.to_owned()));
        }
        let v = check(d, value, Origin::Service)?;
        self.values.insert(name.to_owned(), v);
        Ok(())
    }

    /// Every resolved value, by name.
    pub fn all(&self) -> &BTreeMap<String, ParamValue> {
        &self.values
    }

    /// A double parameter.
    pub fn f64(&self, name: &str) -> Result<f64, ParamError> {
        match self.values.get(name) {
            Some(ParamValue::Double(d)) => Ok(*d),
            _ => Err(ParamError::Undeclared(name.to_owned())),
        }
    }

    /// An integer parameter.
    pub fn i64(&self, name: &str) -> Result<i64, ParamError> {
        match self.values.get(name) {
            Some(ParamValue::Integer(i)) => Ok(*i),
            _ => Err(ParamError::Undeclared(name.to_owned())),
        }
    }

    /// A bool parameter.
    pub fn bool(&self, name: &str) -> Result<bool, ParamError> {
        match self.values.get(name) {
            Some(ParamValue::Bool(b)) => Ok(*b),
            _ => Err(ParamError::Undeclared(name.to_owned())),
        }
    }

    /// A string parameter.
    pub fn string(&self, name: &str) -> Result<String, ParamError> {
        match self.values.get(name) {
            Some(ParamValue::String(s)) => Ok(s.clone()),
            _ => Err(ParamError::Undeclared(name.to_owned())),
        }
    }

    /// A string array parameter.
    pub fn strings(&self, name: &str) -> Result<Vec<String>, ParamError> {
        match self.values.get(name) {
            Some(ParamValue::StringArray(s)) => Ok(s.clone()),
            _ => Err(ParamError::Undeclared(name.to_owned())),
        }
    }

    /// A double array parameter.
    pub fn f64s(&self, name: &str) -> Result<Vec<f64>, ParamError> {
        match self.values.get(name) {
            Some(ParamValue::DoubleArray(v)) => Ok(v.clone()),
            _ => Err(ParamError::Undeclared(name.to_owned())),
        }
    }
}

fn unknown(name: &str, origin: Origin, decls: &[ParamDecl]) -> ParamError {
    let known: Vec<&str> = decls.iter().map(|d| d.name).collect();
    ParamError::Unknown {
        name: name.to_owned(),
        origin,
        known: known.join(", "),
    }
}

fn check(d: &ParamDecl, value: ParamValue, origin: Origin) -> Result<ParamValue, ParamError> {
    let got = value.type_name();
    let shown = value.to_string();
    let v = value
        .coerce_to(&d.default)
        .ok_or_else(|| ParamError::WrongType {
            name: d.name.to_owned(),
            expected: d.default.type_name(),
            got,
            value: shown.clone(),
            origin: origin.clone(),
        })?;
    let numbers: Vec<f64> = match &v {
        ParamValue::Integer(i) => vec![*i as f64],
        ParamValue::Double(x) => vec![*x],
        ParamValue::IntegerArray(a) => a.iter().map(|i| *i as f64).collect(),
        ParamValue::DoubleArray(a) => a.clone(),
        _ => vec![],
    };
    if let (Some(choices), ParamValue::String(s)) = (d.choices, &v) {
        if !choices.iter().any(|c| c.eq_ignore_ascii_case(s)) {
            return Err(ParamError::Invalid {
                name: d.name.to_owned(),
                why: format!("{s:?} ({origin}) is not one of {}", choices.join(", ")),
            });
        }
    }
    let (min, max) = d.range.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    if numbers
        .iter()
        .any(|x| !x.is_finite() || *x < min || *x > max)
    {
        return Err(ParamError::OutOfRange {
            name: d.name.to_owned(),
            value: shown,
            min,
            max,
            origin,
        });
    }
    Ok(v)
}

/// Reads `(name, value, entry names this node)` from a ROS 2 parameter file.
fn read_file(
    path: &Path,
    fqn: &str,
    node_name: &str,
) -> Result<Vec<(String, ParamValue, bool)>, ParamError> {
    let err = |reason: String| ParamError::File {
        path: path.to_owned(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let doc: serde_yaml::Value =
        serde_yaml::from_str(&text).map_err(|e| err(format!("not YAML: {e}")))?;
    let serde_yaml::Value::Mapping(top) = doc else {
        return Err(err(
            "expected a mapping of node names to `ros__parameters`".into()
        ));
    };
    let mut wildcard = Vec::new();
    let mut own = Vec::new();
    for (k, v) in &top {
        let Some(key) = k.as_str() else {
            return Err(err(format!("node name {k:?} is not a string")));
        };
        let this_node = key == fqn || key == node_name || key == format!("/**/{node_name}");
        let wild = key == "/**";
        if !this_node && !wild {
            continue;
        }
        let params = v
            .get("ros__parameters")
            .ok_or_else(|| err(format!("entry '{key}' has no 'ros__parameters'")))?;
        let mut flat = Vec::new();
        flatten("", params, &mut flat).map_err(|e| err(format!("entry '{key}': {e}")))?;
        for (name, value) in flat {
            if this_node {
                own.push((name, value, true));
            } else {
                wildcard.push((name, value, false));
            }
        }
    }
    wildcard.extend(own);
    Ok(wildcard)
}

fn flatten(
    prefix: &str,
    v: &serde_yaml::Value,
    out: &mut Vec<(String, ParamValue)>,
) -> Result<(), String> {
    let serde_yaml::Value::Mapping(m) = v else {
        return Err("'ros__parameters' must be a mapping".into());
    };
    for (k, val) in m {
        let name = k
            .as_str()
            .ok_or_else(|| format!("parameter name {k:?} is not a string"))?;
        let full = if prefix.is_empty() {
            name.to_owned()
        } else {
            format!("{prefix}.{name}")
        };
        if matches!(val, serde_yaml::Value::Mapping(_)) {
            flatten(&full, val, out)?;
        } else {
            let pv = ParamValue::from_yaml(val)
                .ok_or_else(|| format!("parameter '{full}': unsupported value {val:?}"))?;
            out.push((full, pv));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn decls() -> Vec<ParamDecl> {
        vec![
            ParamDecl::new("rate_hz", ParamValue::Double(0.0), "rate").range(0.0, 1000.0),
            ParamDecl::new("topic", ParamValue::String("/a".into()), "topic"),
            ParamDecl::new("depth", ParamValue::Integer(10), "depth").range(1.0, 100.0),
            ParamDecl::new("limits.force", ParamValue::DoubleArray(vec![1.0]), "f"),
        ]
    }

    #[test]
    fn file_then_command_line() {
        let mut f = tempfile::NamedTempFile::new().unwrap();
        writeln!(
            f,
            "/**:\n  ros__parameters:\n    depth: 3\n    other_nodes_param: 1\ncamera:\n  ros__parameters:\n    rate_hz: 15\n    limits:\n      force: [4, 22.5]\nother:\n  ros__parameters:\n    nonsense: 1\n"
        )
        .unwrap();
        let p = Params::resolve(
            "/",
            "camera",
            &decls(),
            &[f.path().to_owned()],
            &[("topic".into(), "/b".into())],
        )
        .unwrap();
        assert_eq!(p.f64("rate_hz").unwrap(), 15.0);
        assert_eq!(p.i64("depth").unwrap(), 3);
        assert_eq!(p.string("topic").unwrap(), "/b");
        assert_eq!(p.f64s("limits.force").unwrap(), vec![4.0, 22.5]);
    }

    #[test]
    fn errors_name_the_parameter() {
        let e = Params::resolve(
            "/",
            "c",
            &decls(),
            &[],
            &[("rate_hz".into(), "fast".into())],
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("'rate_hz'") && e.to_string().contains("expected double"),
            "{e}"
        );
        let e = Params::resolve("/", "c", &decls(), &[], &[("depth".into(), "1000".into())])
            .unwrap_err();
        assert!(matches!(e, ParamError::OutOfRange { .. }), "{e}");
        let e = Params::resolve(
            "/",
            "c",
            &decls(),
            &[],
            &[("rate_hz".into(), ".nan".into())],
        )
        .unwrap_err();
        assert!(matches!(e, ParamError::OutOfRange { .. }), "{e}");
        let e =
            Params::resolve("/", "c", &decls(), &[], &[("rat_hz".into(), "1".into())]).unwrap_err();
        assert!(
            e.to_string().contains("rat_hz") && e.to_string().contains("rate_hz"),
            "{e}"
        );
        let e = Params::resolve(
            "/",
            "c",
            &decls(),
            &[PathBuf::from("/nonexistent.yaml")],
            &[],
        )
        .unwrap_err();
        assert!(matches!(e, ParamError::File { .. }), "{e}");
    }

    #[test]
    fn malformed_files_are_errors() {
        for text in [
            "- a\n- b\n",
            "c:\n  params:\n    x: 1\n",
            "c:\n  ros__parameters: 5\n",
            "c: [\n",
        ] {
            let mut f = tempfile::NamedTempFile::new().unwrap();
            write!(f, "{text}").unwrap();
            let e = Params::resolve("/", "c", &decls(), &[f.path().to_owned()], &[]).unwrap_err();
            assert!(matches!(e, ParamError::File { .. }), "{text}: {e}");
        }
    }
}
