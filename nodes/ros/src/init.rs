//! The one call a node binary makes first: command line, params, logging, `--check-params`.

use crate::node::{Node, NodeBuilder, RosError};
use std::io::Write;
use swan_common::params::{self, NodeParams, ParamError};
use swan_common::ros_args::{RosArgs, RosArgsError};

/// Program flag: validate the params, print `OK` or the error, exit 0 or 2; no network.
pub const CHECK_PARAMS: &str = "--check-params";
/// Program flag: print the effective params as a ROS 2 params file, exit 0; no network.
pub const DUMP_PARAMS: &str = "--dump-params";

/// Program flag: print the node's usage (its ROS arguments and every parameter), exit 0.
pub const HELP: &[&str] = &["--help", "-h"];

/// Exit status of `--check-params`/`--dump-params` when the params are invalid.
pub const EXIT_BAD_PARAMS: i32 = 2;

#[derive(Debug, thiserror::Error)]
pub enum InitError {
    #[error("bad ROS arguments: {0}")]
    Args(#[from] RosArgsError),
    #[error("node `{node}`: {source}")]
    Params {
        node: String,
        #[source]
        source: Box<ParamError>,
    },
    #[error(transparent)]
    LogLevel(#[from] crate::logger::LogLevelError),
}

/// Who the node is and how it was started, before it touches the network.
#[derive(Debug, Clone)]
pub struct NodeContext {
    /// Node name after `-r __node:=`.
    pub name: String,
    /// Namespace after `-r __ns:=`, `/` for none.
    pub namespace: String,
    pub use_sim_time: bool,
    /// The parsed ROS arguments (remaps apply to every topic the node names).
    pub ros_args: RosArgs,
}

/// What [`init_from`] decided.
#[derive(Debug)]
// Made once per process; boxing the common variant would buy nothing.
#[allow(clippy::large_enum_variant)]
pub enum Startup<P> {
    /// Go on: the node's context and its validated params.
    Run(NodeContext, P),
    /// `--check-params` or `--dump-params` was handled: exit with this status.
    Exit(i32),
}

impl NodeContext {
    /// The program's own arguments (outside `--ros-args`), `--check-params`/`--dump-params` removed.
    pub fn program_args(&self) -> &[String] {
        &self.ros_args.program_args
    }

    /// For a node that takes no arguments of its own: an error naming the first one given.
    pub fn no_program_args(&self) -> anyhow::Result<()> {
        match self.program_args().first() {
            Some(extra) => anyhow::bail!(
                "unexpected argument `{extra}` (settings are params: --ros-args -p name:=value; --help lists them)"
            ),
            None => Ok(()),
        }
    }

    /// A builder for this node: name, namespace, remaps, `use_sim_time`, signal handling; the
    /// DDS domain and interfaces come from the environment.
    pub fn node_builder(&self) -> NodeBuilder {
        Node::builder(&self.name)
            .args(self.ros_args.clone())
            .namespace(&self.namespace)
            .use_sim_time(self.use_sim_time)
            .handle_signals(true)
    }

    /// Joins the DDS network. Must run inside a tokio runtime.
    pub fn start(&self) -> Result<Node, RosError> {
        self.node_builder().build()
    }

    /// Runs `body` with the started node on a tokio runtime and returns when it does. The node
    /// (and what `body` made from it) is dropped before this returns, so peers see it leave.
    pub fn run<F, Fut>(self, body: F) -> anyhow::Result<()>
    where
        F: FnOnce(Node) -> Fut,
        Fut: std::future::Future<Output = anyhow::Result<()>>,
    {
        use anyhow::Context as _;
        // Two workers: one node loop busy computing leaves the other for DDS and /clock.
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .context("cannot start the tokio runtime")?;
        let result = rt.block_on(async {
            let node = self
                .start()
                .with_context(|| format!("cannot start node {}", self.fully_qualified_name()))?;
            body(node).await
        });
        // A task stuck in a blocking call must not hold the process after the node is done.
        rt.shutdown_timeout(std::time::Duration::from_secs(2));
        result
    }

    pub fn fully_qualified_name(&self) -> String {
        swan_common::ros_args::absolutise(&self.namespace, &self.name)
    }
}

/// Parses `args` (without the program name), handles `--check-params`/`--dump-params` (writing
/// to `out`/`err`), loads and validates `P` for node `default_name` (or `__node`), and sets up
/// logging. Touches no network.
pub fn init_from<P: NodeParams>(
    default_name: &str,
    about: &str,
    args: impl IntoIterator<Item = String>,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> Result<Startup<P>, InitError> {
    let args: Vec<String> = args.into_iter().collect();
    // `--help` before `--ros-args` only: after it, arguments are the ROS ones.
    let own = args.iter().take_while(|a| *a != "--ros-args");
    if own.into_iter().any(|a| HELP.contains(&a.as_str())) {
        let _ = write!(out, "{}", usage::<P>(default_name, about));
        return Ok(Startup::Exit(0));
    }
    let check = args.iter().any(|a| a == CHECK_PARAMS);
    let dump = args.iter().any(|a| a == DUMP_PARAMS);
    let quiet_exit = check || dump;
    let ros_args = match RosArgs::parse(args) {
        Ok(mut a) => {
            a.program_args
                .retain(|x| x != CHECK_PARAMS && x != DUMP_PARAMS);
            a
        }
        Err(e) if quiet_exit => {
            let _ = writeln!(err, "bad ROS arguments: {e}");
            return Ok(Startup::Exit(EXIT_BAD_PARAMS));
        }
        Err(e) => return Err(e.into()),
    };
    let name = ros_args
        .node_name
        .clone()
        .unwrap_or_else(|| default_name.to_string());
    let namespace = ros_args.namespace.clone().unwrap_or_else(|| "/".into());
    let level = match crate::logger::parse_level(ros_args.log_level.as_deref(), &name) {
        Ok(l) => l,
        Err(e) if quiet_exit => {
            let _ = writeln!(err, "bad ROS arguments: {e}");
            return Ok(Startup::Exit(EXIT_BAD_PARAMS));
        }
        Err(e) => return Err(e.into()),
    };
    let loaded = params::load::<P>(&name, &namespace, &ros_args.params_files, &ros_args.params);
    let fq = swan_common::ros_args::absolutise(&namespace, &name);
    if quiet_exit {
        let loaded = match loaded {
            Ok(l) => l,
            Err(e) => {
                let _ = writeln!(err, "node {fq}: {e}");
                return Ok(Startup::Exit(EXIT_BAD_PARAMS));
            }
        };
        if dump {
            match dump_with_runtime_keys(&name, &loaded.params, loaded.use_sim_time) {
                Ok(text) => {
                    let _ = write!(out, "{text}");
                }
                Err(e) => {
                    let _ = writeln!(err, "node {fq}: {e}");
                    return Ok(Startup::Exit(EXIT_BAD_PARAMS));
                }
            }
        } else {
            let _ = writeln!(out, "OK: parameters of node {fq} are valid");
        }
        return Ok(Startup::Exit(0));
    }
    let loaded = loaded.map_err(|source| InitError::Params {
        node: fq,
        source: Box::new(source),
    })?;
    crate::logger::init(&name, level);
    Ok(Startup::Run(
        NodeContext {
            name,
            namespace,
            use_sim_time: loaded.use_sim_time,
            ros_args,
        },
        loaded.params,
    ))
}

/// [`init_from`] on the process's own arguments and stdout/stderr. For `--help`,
/// `--check-params` and `--dump-params` it exits the process (0, or 2 for invalid params).
pub fn init<P: NodeParams>(default_name: &str, about: &str) -> Result<(NodeContext, P), InitError> {
    init_args(default_name, about, std::env::args().skip(1).collect())
}

/// [`init`] on the arguments given (a command run by the `swan` front door: what follows its
/// name).
pub fn init_args<P: NodeParams>(
    default_name: &str,
    about: &str,
    args: Vec<String>,
) -> Result<(NodeContext, P), InitError> {
    let mut out = std::io::stdout();
    let mut err = std::io::stderr();
    match init_from::<P>(default_name, about, args, &mut out, &mut err)? {
        Startup::Run(ctx, p) => Ok((ctx, p)),
        Startup::Exit(code) => {
            let _ = out.flush();
            std::process::exit(code)
        }
    }
}

/// `--help`: what the node is, the ROS 2 command line it takes, and every parameter with its
/// default (meanings and units: the node's page in docs/nodes/).
pub fn usage<P: NodeParams>(name: &str, about: &str) -> String {
    let mut text = format!(
        "{name}: {about}

usage: {name} [--help] [--check-params | --dump-params] [--ros-args ARG... [--]]

ROS arguments (after --ros-args):
  --params-file FILE   parameters from a ROS 2 params file (repeatable; later files win)
  -p NAME:=VALUE       one parameter (wins over the files); nested keys are dotted
  -r FROM:=TO          remap a topic; -r __node:=NAME renames the node, -r __ns:=/NS sets its namespace
  --log-level LEVEL    debug, info, warn or error (also NAME:=LEVEL for one logger)
Swan's own flags:
  --check-params       validate the parameters and exit: 0 valid, 2 with the error
  --dump-params        print every parameter with its effective value as a params file
Environment: ROS_DOMAIN_ID, SWAN_DDS_INTERFACES (interfaces DDS uses), ROS_LOCALHOST_ONLY=1.

Parameters (name: default; `use_sim_time: false` too):
"
    );
    match serde_yaml_ng::to_value(P::default()) {
        Ok(v) => {
            let mut lines = Vec::new();
            flat_keys("", &v, &mut lines);
            for l in lines {
                text += "  ";
                text += &l;
                text += "\n";
            }
        }
        Err(e) => text += &format!("  (cannot list them: {e})\n"),
    }
    text
}

fn flat_keys(prefix: &str, v: &serde_yaml_ng::Value, out: &mut Vec<String>) {
    match v {
        serde_yaml_ng::Value::Mapping(m) if !m.is_empty() => {
            for (k, v) in m {
                let k = k
                    .as_str()
                    .map(str::to_string)
                    .unwrap_or_else(|| format!("{k:?}"));
                let key = if prefix.is_empty() {
                    k
                } else {
                    format!("{prefix}.{k}")
                };
                flat_keys(&key, v, out);
            }
        }
        other => {
            let value = serde_yaml_ng::to_string(other)
                .map(|s| s.trim().replace('\n', " "))
                .unwrap_or_default();
            out.push(format!("{prefix}: {value}"));
        }
    }
}

/// The body of a binary's `main`, with errors for people: one line `name: what went wrong:
/// why` on stderr and exit status 1, not a debug dump (`RUST_BACKTRACE` does not change it).
pub fn main(name: &str, body: impl FnOnce() -> anyhow::Result<()>) -> std::process::ExitCode {
    match body() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e:#}");
            std::process::ExitCode::from(1)
        }
    }
}

/// The params file for `node`, with `use_sim_time` (which every node accepts) beside the struct's keys.
fn dump_with_runtime_keys<P: NodeParams>(
    node: &str,
    p: &P,
    use_sim_time: bool,
) -> Result<String, ParamError> {
    let text = params::dump_yaml(node, p)?;
    let mut doc: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(&text).map_err(|e| ParamError::Structure {
            node: node.to_string(),
            message: e.to_string(),
        })?;
    if let Some(m) = doc
        .get_mut(node)
        .and_then(|n| n.get_mut("ros__parameters"))
        .and_then(|p| p.as_mapping_mut())
    {
        m.insert("use_sim_time".into(), use_sim_time.into());
    }
    serde_yaml_ng::to_string(&doc).map_err(|e| ParamError::Structure {
        node: node.to_string(),
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::{Deserialize, Serialize};
    use swan_common::params::{Violation, check_range};

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct P {
        rate_hz: f64,
        frame: String,
    }

    impl Default for P {
        fn default() -> Self {
            Self {
                rate_hz: 10.0,
                frame: "odom".into(),
            }
        }
    }

    impl NodeParams for P {
        fn validate(&self) -> Result<(), Violation> {
            check_range("rate_hz", self.rate_hz, 0.1, 100.0)
        }
    }

    fn run(args: &[&str]) -> (Result<Startup<P>, InitError>, String, String) {
        let (mut out, mut err) = (Vec::new(), Vec::new());
        let r = init_from::<P>(
            "tester",
            "a node for tests",
            args.iter().map(|s| s.to_string()),
            &mut out,
            &mut err,
        );
        (
            r,
            String::from_utf8_lossy(&out).into_owned(),
            String::from_utf8_lossy(&err).into_owned(),
        )
    }

    #[test]
    fn help_prints_the_usage_and_every_parameter() {
        for flag in ["--help", "-h"] {
            let (r, out, err) = run(&[flag]);
            assert!(matches!(r, Ok(Startup::Exit(0))), "{flag}");
            assert!(err.is_empty(), "{err}");
            assert!(out.starts_with("tester: a node for tests"), "{out}");
            assert!(out.contains("--params-file FILE") && out.contains("--check-params"));
            assert!(
                out.contains("  rate_hz: 10.0\n") && out.contains("  frame: odom\n"),
                "{out}"
            );
        }
        // After --ros-args, `-h` is not the program's.
        let (r, _, _) = run(&["--ros-args", "-p", "frame:=-h"]);
        assert!(matches!(r, Ok(Startup::Run(..))));
    }

    #[test]
    fn check_params_reports_ok_or_the_offender_and_exit_code() {
        let (r, out, _) = run(&["--check-params"]);
        assert!(matches!(r, Ok(Startup::Exit(0))));
        assert!(out.contains("OK") && out.contains("/tester"), "{out}");
        let (r, _, err) = run(&["--check-params", "--ros-args", "-p", "rate_hz:=500"]);
        assert!(matches!(r, Ok(Startup::Exit(EXIT_BAD_PARAMS))));
        assert!(
            err.contains("rate_hz") && err.contains("500") && err.contains("[0.1, 100]"),
            "{err}"
        );
        let (r, _, err) = run(&["--check-params", "--ros-args", "--bogus"]);
        assert!(matches!(r, Ok(Startup::Exit(EXIT_BAD_PARAMS))));
        assert!(err.contains("--bogus"), "{err}");
        let (r, _, err) = run(&["--check-params", "--ros-args", "--log-level", "loud"]);
        assert!(matches!(r, Ok(Startup::Exit(EXIT_BAD_PARAMS))));
        assert!(err.contains("loud"), "{err}");
    }

    #[test]
    fn dump_params_is_a_params_file_that_loads_back() {
        let (r, out, _) = run(&[
            "--dump-params",
            "--ros-args",
            "-p",
            "rate_hz:=20",
            "-p",
            "use_sim_time:=true",
        ]);
        assert!(matches!(r, Ok(Startup::Exit(0))));
        assert!(
            out.contains("tester:") && out.contains("ros__parameters:"),
            "{out}"
        );
        let dir = std::env::temp_dir().join(format!("swan-ros-dump-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("mkdir");
        let file = dir.join("dump.yaml");
        std::fs::write(&file, &out).expect("write");
        let (r, _, _) = run(&["--ros-args", "--params-file", &file.to_string_lossy()]);
        let Ok(Startup::Run(ctx, p)) = r else {
            panic!("the dump must load: {out}");
        };
        assert_eq!(p.rate_hz, 20.0);
        assert!(ctx.use_sim_time);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn names_remaps_and_program_args_come_through() {
        let (r, _, _) = run(&[
            "--scene",
            "x",
            "--ros-args",
            "-r",
            "__node:=renamed",
            "-r",
            "__ns:=/robot",
            "-r",
            "scan:=/scan_front",
        ]);
        let Ok(Startup::Run(ctx, p)) = r else {
            panic!("must run");
        };
        assert_eq!(ctx.name, "renamed");
        assert_eq!(ctx.namespace, "/robot");
        assert_eq!(ctx.fully_qualified_name(), "/robot/renamed");
        assert_eq!(ctx.program_args(), ["--scene", "x"]);
        assert_eq!(ctx.ros_args.resolve_topic("renamed", "scan"), "/scan_front");
        assert_eq!(ctx.ros_args.resolve_topic("renamed", "odom"), "/robot/odom");
        assert_eq!(p, P::default());
        assert!(!ctx.use_sim_time);
    }

    #[test]
    fn invalid_params_without_check_are_errors_naming_node_and_key() {
        let (r, _, _) = run(&["--ros-args", "-p", "frame_typo:=x"]);
        let e = match r {
            Err(e) => e.to_string(),
            Ok(_) => panic!("must fail"),
        };
        assert!(e.contains("/tester") && e.contains("frame_typo"), "{e}");
        let (r, _, _) = run(&["--ros-args", "--log-level", "chatty"]);
        assert!(matches!(r, Err(InitError::LogLevel(_))));
    }
}
