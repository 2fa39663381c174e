//! The ROS 2 command-line conventions, parsed without a ROS installation:
//! `--ros-args --params-file FILE -p name:=value -r from:=to -r __node:=name -r __ns:=/ns`.
//!
//! Everything before `--ros-args` (and after a closing `--`) belongs to the program itself.

use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RosArgsError {
    #[error("`{flag}` needs a value after it")]
    MissingValue { flag: String },
    #[error("`{arg}` after `{flag}` is not of the form `name:=value`")]
    NotAssignment { flag: String, arg: String },
    #[error(
        "unknown ROS argument `{arg}` (known: --params-file, -p/--param, -r/--remap, --log-level, -e/--enclave, --disable-rosout-logs, --disable-stdout-logs, --disable-external-lib-logs)"
    )]
    Unknown { arg: String },
    #[error(
        "invalid node name `{name}`: use letters, digits and underscores, not starting with a digit"
    )]
    BadNodeName { name: String },
    #[error(
        "invalid namespace `{ns}`: must start with `/` and contain letters, digits, underscores and `/`"
    )]
    BadNamespace { ns: String },
}

/// A topic or service remap rule, optionally limited to one node (`node:from:=to`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

/// What the ROS part of a command line said.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RosArgs {
    pub params_files: Vec<PathBuf>,
    /// `-p name:=value` overrides in order; values are YAML scalars or flow sequences, as in ROS 2.
    pub params: Vec<(String, String)>,
    pub remaps: Vec<Remap>,
    pub node_name: Option<String>,
    pub namespace: Option<String>,
    pub log_level: Option<String>,
    /// The program's own arguments (everything outside `--ros-args ... [--]`), program name excluded.
    pub program_args: Vec<String>,
}

fn split_assignment(flag: &str, arg: &str) -> Result<(String, String), RosArgsError> {
    match arg.split_once(":=") {
        Some((a, b)) if !a.is_empty() => Ok((a.to_string(), b.to_string())),
        _ => Err(RosArgsError::NotAssignment {
            flag: flag.to_string(),
            arg: arg.to_string(),
        }),
    }
}

fn valid_name(name: &str) -> bool {
    let mut chars = name.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn valid_namespace(ns: &str) -> bool {
    ns.starts_with('/') && (ns == "/" || ns[1..].trim_end_matches('/').split('/').all(valid_name))
}

impl RosArgs {
    /// Parses `args` without the program name (`std::env::args().skip(1)`).
    pub fn parse<I, S>(args: I) -> Result<Self, RosArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut out = RosArgs::default();
        let mut it = args.into_iter().map(Into::into);
        let mut in_ros = false;
        while let Some(arg) = it.next() {
            if arg == "--ros-args" {
                in_ros = true;
                continue;
            }
            if !in_ros {
                out.program_args.push(arg);
                continue;
            }
            let mut value = |flag: &str| {
                it.next().ok_or_else(|| RosArgsError::MissingValue {
                    flag: flag.to_string(),
                })
            };
            match arg.as_str() {
                "--" => in_ros = false,
                "--params-file" => out.params_files.push(PathBuf::from(value(&arg)?)),
                "-p" | "--param" => {
                    let v = value(&arg)?;
                    out.params.push(split_assignment(&arg, &v)?);
                }
                "-r" | "--remap" => {
                    let v = value(&arg)?;
                    let (from, to) = split_assignment(&arg, &v)?;
                    out.add_remap(from, to)?;
                }
                "--log-level" => out.log_level = Some(value(&arg)?),
                "-e" | "--enclave" => {
                    value(&arg)?;
                }
                "--disable-rosout-logs"
                | "--disable-stdout-logs"
                | "--disable-external-lib-logs"
                | "--enable-rosout-logs"
                | "--enable-stdout-logs" => {}
                _ => return Err(RosArgsError::Unknown { arg }),
            }
        }
        Ok(out)
    }

    fn add_remap(&mut self, from: String, to: String) -> Result<(), RosArgsError> {
        // `node:from` limits a rule to one node; `__node`/`__ns` may be limited the same way.
        let (node, from) = match from.split_once(':') {
            Some((n, f)) if !n.is_empty() && !n.starts_with('/') => {
                (Some(n.to_string()), f.to_string())
            }
            _ => (None, from),
        };
        match from.as_str() {
            "__node" | "__name" => {
                if !valid_name(&to) {
                    return Err(RosArgsError::BadNodeName { name: to });
                }
                self.node_name = Some(to);
            }
            "__ns" => {
                if !valid_namespace(&to) {
                    return Err(RosArgsError::BadNamespace { ns: to });
                }
                self.namespace = Some(to);
            }
            _ => self.remaps.push(Remap { node, from, to }),
        }
        Ok(())
    }

    /// The name a topic resolves to for node `node_name` after the remap rules (first match wins,
    /// as in rcl). Relative names are resolved against the namespace first.
    pub fn resolve_topic(&self, node_name: &str, topic: &str) -> String {
        let ns = self.namespace.as_deref().unwrap_or("/");
        let absolute = absolutise(ns, topic);
        for r in &self.remaps {
            if r.node.as_deref().is_some_and(|n| n != node_name) {
                continue;
            }
            if absolutise(ns, &r.from) == absolute {
                return absolutise(ns, &r.to);
            }
        }
        absolute
    }
}

/// Turns `name` into an absolute name under namespace `ns` (`~` is not supported: no private topics).
pub fn absolutise(ns: &str, name: &str) -> String {
    if name.starts_with('/') {
        name.to_string()
    } else if ns == "/" || ns.is_empty() {
        format!("/{name}")
    } else {
        format!("{}/{name}", ns.trim_end_matches('/'))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_ros_conventions() {
        let a = RosArgs::parse([
            "--scene",
            "x",
            "--ros-args",
            "--params-file",
            "a.yaml",
            "-p",
            "rate_hz:=20",
            "-r",
            "scan:=/scan_front",
            "-r",
            "__node:=tracker",
            "-r",
            "__ns:=/robot1",
            "--log-level",
            "debug",
            "--",
            "--runs",
            "3",
        ])
        .expect("parse");
        assert_eq!(a.params_files, vec![PathBuf::from("a.yaml")]);
        assert_eq!(a.params, vec![("rate_hz".to_string(), "20".to_string())]);
        assert_eq!(a.node_name.as_deref(), Some("tracker"));
        assert_eq!(a.namespace.as_deref(), Some("/robot1"));
        assert_eq!(a.program_args, vec!["--scene", "x", "--runs", "3"]);
        assert_eq!(a.resolve_topic("tracker", "scan"), "/scan_front");
        assert_eq!(a.resolve_topic("tracker", "odom"), "/robot1/odom");
        assert_eq!(a.resolve_topic("tracker", "/odom"), "/odom");
    }

    #[test]
    fn node_specific_remaps_apply_to_that_node_only() {
        let a = RosArgs::parse(["--ros-args", "-r", "planner:/goal:=/goal2"]).expect("parse");
        assert_eq!(a.resolve_topic("planner", "/goal"), "/goal2");
        assert_eq!(a.resolve_topic("other", "/goal"), "/goal");
    }

    #[test]
    fn errors_name_the_offender() {
        assert_eq!(
            RosArgs::parse(["--ros-args", "-p"]),
            Err(RosArgsError::MissingValue { flag: "-p".into() })
        );
        assert_eq!(
            RosArgs::parse(["--ros-args", "-p", "novalue"]),
            Err(RosArgsError::NotAssignment {
                flag: "-p".into(),
                arg: "novalue".into()
            })
        );
        assert_eq!(
            RosArgs::parse(["--ros-args", "--bogus"]),
            Err(RosArgsError::Unknown {
                arg: "--bogus".into()
            })
        );
        assert!(matches!(
            RosArgs::parse(["--ros-args", "-r", "__node:=9bad"]),
            Err(RosArgsError::BadNodeName { .. })
        ));
        assert!(matches!(
            RosArgs::parse(["--ros-args", "-r", "__ns:=relative"]),
            Err(RosArgsError::BadNamespace { .. })
        ));
    }
}
