//! `ros2msg` schema text for MCAP, as rosbag2 writes it: the type's own definition, then
//! every type it depends on, each after a line of 80 `=` and `MSG: pkg/Name`.

use std::collections::BTreeSet;

use crate::definitions::message_definition;
use crate::msgdef::{parse_msg, MsgParseError, TypeRef};

/// Why no schema text could be made.
#[derive(Debug, thiserror::Error)]
pub enum SchemaError {
    /// The type (or one it depends on) has no definition in this crate.
    #[error("no message definition known for {0}")]
    Unknown(String),
    /// A definition did not parse (a bug in the vendored files).
    #[error("definition of {type_name} does not parse: {source}")]
    Parse {
        /// The type whose text failed.
        type_name: String,
        /// What was wrong.
        source: MsgParseError,
    },
}

/// Strips the vendoring comment lines at the top of a definition.
fn body(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        if line.trim_start().starts_with('#') {
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// The full `ros2msg` schema text of `type_name` (`pkg/msg/Name`).
pub fn ros2msg_schema(type_name: &str) -> Result<String, SchemaError> {
    let root = TypeRef::parse(type_name).ok_or_else(|| SchemaError::Unknown(type_name.into()))?;
    let root_text =
        message_definition(type_name).ok_or_else(|| SchemaError::Unknown(type_name.into()))?;
    let mut out = body(root_text);
    let mut seen: BTreeSet<TypeRef> = BTreeSet::new();
    seen.insert(root.clone());
    let mut queue = deps_of(&root, root_text)?;
    while !queue.is_empty() {
        let dep = queue.remove(0);
        if !seen.insert(dep.clone()) {
            continue;
        }
        let text = message_definition(&dep.full_name())
            .ok_or_else(|| SchemaError::Unknown(dep.full_name()))?;
        out.push_str(&"=".repeat(80));
        out.push('\n');
        out.push_str(&format!("MSG: {}\n", dep.short_name()));
        out.push_str(&body(text));
        queue.extend(deps_of(&dep, text)?);
    }
    Ok(out)
}

fn deps_of(t: &TypeRef, text: &str) -> Result<Vec<TypeRef>, SchemaError> {
    parse_msg(text, &t.package)
        .map(|s| s.dependencies())
        .map_err(|source| SchemaError::Parse {
            type_name: t.full_name(),
            source,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_known_type_has_schema_text() {
        for (name, _) in crate::definitions::MESSAGE_DEFINITIONS {
            let text = ros2msg_schema(name).unwrap();
            assert!(!text.is_empty());
        }
        let rgbd = ros2msg_schema("feeding_msgs/msg/RgbdFrame").unwrap();
        for dep in [
            "MSG: std_msgs/Header",
            "MSG: builtin_interfaces/Time",
            "MSG: sensor_msgs/RegionOfInterest",
        ] {
            assert_eq!(rgbd.matches(dep).count(), 1, "{dep} once in {rgbd}");
        }
    }

    #[test]
    fn unknown_type_is_an_error() {
        assert!(matches!(
            ros2msg_schema("foo_msgs/msg/Bar"),
            Err(SchemaError::Unknown(_))
        ));
        assert!(matches!(
            ros2msg_schema("nonsense"),
            Err(SchemaError::Unknown(_))
        ));
    }
}
