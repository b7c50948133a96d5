//! The ROS 2 command-line conventions: everything after `--ros-args` (until a lone `--`)
//! is for ROS; the rest belongs to the program.
//!
//! Supported: `-p|--param name:=value`, `--params-file FILE`, `-r|--remap from:=to`
//! (including `__ns:=/ns` and `__node:=name`, optionally prefixed `node_name:`),
//! `--log-level LEVEL`, and `-e|--enclave E` (kept for the security options).

use std::path::PathBuf;

/// What was wrong on the command line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ArgsError {
    /// A flag that needs a value came last.
    #[error("--ros-args: {flag} needs a value")]
    MissingValue {
        /// The flag.
        flag: String,
    },
    /// `-p`/`-r` without `:=`.
    #[error("--ros-args: {flag} expects NAME:=VALUE, got {got:?}")]
    NoAssignment {
        /// The flag.
        flag: String,
        /// What was given.
        got: String,
    },
    /// A flag this shell does not know.
    #[error("--ros-args: unknown argument {0:?}")]
    Unknown(String),
    /// A log level that is not debug/info/warn/error/fatal.
    #[error("--ros-args: unknown log level {0:?} (debug, info, warn, error, fatal)")]
    LogLevel(String),
}

/// The parsed ROS part of a command line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `-p name:=value`, in order (value text as given, parsed later by its declared type).
    pub params: Vec<(String, String)>,
    /// `--params-file` paths, in order.
    pub params_files: Vec<PathBuf>,
    /// `-r from:=to` for topics and services (node-prefixed ones included when they name this node).
    pub remaps: Vec<Remap>,
    /// `__ns:=` if given.
    pub namespace: Option<String>,
    /// `__node:=` if given.
    pub node_name: Option<String>,
    /// `--log-level`.
    pub log_level: Option<log::LevelFilter>,
    /// `--enclave`.
    pub enclave: Option<String>,
}

/// One remapping rule.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// Only for this node name when given as `node:from:=to`.
    pub node: Option<String>,
    /// The name as the code uses it.
    pub from: String,
    /// The name to use instead.
    pub to: String,
}

/// Splits `argv` (without the program name) into the program's own arguments and the ROS arguments.
pub fn split(argv: &[String]) -> Result<(Vec<String>, RosArgs), ArgsError> {
    let mut own = Vec::new();
    let mut ros = RosArgs::default();
    let mut i = 0;
    let mut in_ros = false;
    while i < argv.len() {
        let a = argv[i].as_str();
        if !in_ros {
            if a == "--ros-args" {
                in_ros = true;
            } else {
                own.push(a.to_owned());
            }
            i += 1;
            continue;
        }
        let value = |i: &mut usize| -> Result<String, ArgsError> {
            *i += 1;
            argv.get(*i)
                .cloned()
                .ok_or_else(|| ArgsError::MissingValue { flag: a.to_owned() })
        };
        match a {
            "--" => in_ros = false,
            "--ros-args" => {}
            "-p" | "--param" => {
                let v = value(&mut i)?;
                let (name, val) = v.split_once(":=").ok_or_else(|| ArgsError::NoAssignment {
                    flag: a.to_owned(),
                    got: v.clone(),
                })?;
                ros.params.push((name.to_owned(), val.to_owned()));
            }
            "--params-file" => ros.params_files.push(PathBuf::from(value(&mut i)?)),
            "-r" | "--remap" => {
                let v = value(&mut i)?;
                let (lhs, to) = v.split_once(":=").ok_or_else(|| ArgsError::NoAssignment {
                    flag: a.to_owned(),
                    got: v.clone(),
                })?;
                // `node:from` — a node prefix never starts with '/' or '~'.
                let (node, from) = match lhs.split_once(':') {
                    Some((n, f)) if !n.starts_with('/') && !n.starts_with('~') => {
                        (Some(n.to_owned()), f)
                    }
                    _ => (None, lhs),
                };
                match from {
                    "__ns" => ros.namespace = Some(to.to_owned()),
                    "__node" | "__name" => ros.node_name = Some(to.to_owned()),
                    _ => ros.remaps.push(Remap {
                        node,
                        from: from.to_owned(),
                        to: to.to_owned(),
                    }),
                }
            }
            "--log-level" => {
                let v = value(&mut i)?;
                // `--log-level node:=debug` sets one logger; the shell has one per process.
                let level = v.rsplit(":=").next().unwrap_or(&v).to_ascii_lowercase();
                ros.log_level = Some(match level.as_str() {
                    "debug" => log::LevelFilter::Debug,
                    "info" => log::LevelFilter::Info,
                    "warn" => log::LevelFilter::Warn,
                    "error" | "fatal" => log::LevelFilter::Error,
                    _ => return Err(ArgsError::LogLevel(v)),
                });
            }
            "-e" | "--enclave" => ros.enclave = Some(value(&mut i)?),
            "--disable-rosout-logs"
            | "--enable-rosout-logs"
            | "--disable-stdout-logs"
            | "--enable-stdout-logs"
            | "--disable-external-lib-logs"
            | "--enable-external-lib-logs" => {}
            other => return Err(ArgsError::Unknown(other.to_owned())),
        }
        i += 1;
    }
    Ok((own, ros))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_owned).collect()
    }

    #[test]
    fn splits_program_and_ros_arguments() {
        let (own, ros) = split(&v(
            "--verbose --ros-args -p rate:=5.0 --params-file a.yaml -r /in:=/out -r __ns:=/robot -r cam:__node:=c2 -r cam:/x:=/y -- tail",
        ))
        .unwrap();
        assert_eq!(own, v("--verbose tail"));
        assert_eq!(ros.params, vec![("rate".to_owned(), "5.0".to_owned())]);
        assert_eq!(ros.params_files, vec![PathBuf::from("a.yaml")]);
        assert_eq!(
            ros.remaps[0],
            Remap {
                node: None,
                from: "/in".into(),
                to: "/out".into()
            }
        );
        assert_eq!(
            ros.remaps[1],
            Remap {
                node: Some("cam".into()),
                from: "/x".into(),
                to: "/y".into()
            }
        );
        assert_eq!(ros.namespace.as_deref(), Some("/robot"));
        assert_eq!(ros.node_name.as_deref(), Some("c2"));
    }

    #[test]
    fn bad_arguments_are_named() {
        assert_eq!(
            split(&v("--ros-args -p")),
            Err(ArgsError::MissingValue { flag: "-p".into() })
        );
        assert!(matches!(
            split(&v("--ros-args -p rate=5")),
            Err(ArgsError::NoAssignment { .. })
        ));
        assert_eq!(
            split(&v("--ros-args --frobnicate")),
            Err(ArgsError::Unknown("--frobnicate".into()))
        );
        assert!(matches!(
            split(&v("--ros-args --log-level loud")),
            Err(ArgsError::LogLevel(_))
        ));
    }
}
