//! Loading one node's parameters from ROS 2 parameter files and `-p` overrides.
//!
//! Files use the ROS 2 layout:
//! ```yaml
//! /**:                      # every node
//!   ros__parameters:
//!     use_sim_time: true
//! st_planner:               # or /st_planner, /ns/st_planner, /**/st_planner
//!   ros__parameters:
//!     v_th_mps: 1.0
//!     solver:               # nested maps are dotted names: solver.max_iterations
//!       max_iterations: 200
//! ```
//! Each node's params are one plain struct (`serde`, `deny_unknown_fields`, `Default`). The
//! loader starts from the defaults, applies the matching sections of each file in order, then
//! the `-p` overrides, and reports the first problem with the file, key, value and what is
//! allowed. `use_sim_time` is accepted by every node and returned beside the struct.

use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_yaml_ng::{Mapping, Value};
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

/// Where a parameter's value came from, for error messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ParamSource {
    Default,
    File(PathBuf),
    CommandLine,
}

impl fmt::Display for ParamSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ParamSource::Default => write!(f, "the defaults"),
            ParamSource::File(p) => write!(f, "{}", p.display()),
            ParamSource::CommandLine => write!(f, "the command line (-p)"),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ParamError {
    #[error("cannot read parameter file {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not valid YAML: {message}")]
    Yaml { path: PathBuf, message: String },
    #[error("{path}: section `{section}` must hold a `ros__parameters` map")]
    Layout { path: PathBuf, section: String },
    #[error("{source_}: unknown parameter `{key}` for node `{node}`{hint}")]
    UnknownKey {
        source_: ParamSource,
        node: String,
        key: String,
        hint: String,
    },
    #[error("{source_}: parameter `{key}` = {value} has the wrong type: expected {expected}")]
    WrongType {
        source_: ParamSource,
        key: String,
        value: String,
        expected: String,
    },
    #[error("{source_}: parameter `{key}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        source_: ParamSource,
        key: String,
        value: String,
        allowed: String,
    },
    #[error("{source_}: value `{value}` for `{key}` cannot be parsed: {message}")]
    BadOverride {
        source_: ParamSource,
        key: String,
        value: String,
        message: String,
    },
    #[error("parameters of node `{node}` do not fit their struct: {message}")]
    Structure { node: String, message: String },
}

/// A violated constraint found by [`NodeParams::validate`]; the loader adds where the value came from.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    pub key: String,
    pub value: String,
    pub allowed: String,
}

impl Violation {
    pub fn new(
        key: impl Into<String>,
        value: impl fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        Self {
            key: key.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}

/// Checks `lo <= value <= hi` (and finiteness) for a float parameter.
pub fn check_range(key: &str, value: f64, lo: f64, hi: f64) -> Result<(), Violation> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(Violation::new(key, value, format!("[{lo}, {hi}]")))
    }
}

/// Checks `value > 0` (and finiteness).
pub fn check_positive(key: &str, value: f64) -> Result<(), Violation> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Violation::new(key, value, "a finite value > 0"))
    }
}

/// Checks `lo <= value <= hi` for an integer parameter.
pub fn check_range_int(key: &str, value: i64, lo: i64, hi: i64) -> Result<(), Violation> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(Violation::new(key, value, format!("[{lo}, {hi}]")))
    }
}

/// One node's parameter struct.
pub trait NodeParams: Serialize + DeserializeOwned + Default {
    /// Checks ranges and relations between fields, naming the dotted key of the first problem.
    fn validate(&self) -> Result<(), Violation>;
}

/// The result of loading: the struct, the runtime's own settings, and where each key came from.
#[derive(Debug, Clone)]
pub struct Loaded<P> {
    pub params: P,
    pub use_sim_time: bool,
    pub sources: BTreeMap<String, ParamSource>,
}

/// Keys every node accepts besides its own struct's.
pub const RUNTIME_KEYS: &[&str] = &["use_sim_time"];

fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, Value>) {
    match v {
        Value::Mapping(m) if !m.is_empty() => {
            for (k, v) in m {
                let k = match k {
                    Value::String(s) => s.clone(),
                    other => serde_yaml_ng::to_string(other)
                        .unwrap_or_default()
                        .trim()
                        .to_string(),
                };
                let key = if prefix.is_empty() {
                    k
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&key, v, out);
            }
        }
        Value::Tagged(t) => flatten(prefix, &t.value, out),
        // A struct without fields: nothing to record (an empty key would reject every file).
        Value::Mapping(_) if prefix.is_empty() => {}
        _ => {
            out.insert(prefix.to_string(), v.clone());
        }
    }
}

fn unflatten(flat: &BTreeMap<String, Value>) -> Value {
    let mut root = Mapping::new();
    for (key, v) in flat {
        let mut node = &mut root;
        let parts: Vec<&str> = key.split('.').collect();
        for part in &parts[..parts.len() - 1] {
            let entry = node
                .entry(Value::String((*part).to_string()))
                .or_insert_with(|| Value::Mapping(Mapping::new()));
            if !entry.is_mapping() {
                *entry = Value::Mapping(Mapping::new());
            }
            node = match entry {
                Value::Mapping(m) => m,
                _ => unreachable!("just made a mapping"),
            };
        }
        node.insert(Value::String(parts[parts.len() - 1].to_string()), v.clone());
    }
    Value::Mapping(root)
}

fn describe(v: &Value) -> String {
    serde_yaml_ng::to_string(v)
        .map(|s| s.trim().replace('\n', " "))
        .unwrap_or_else(|_| format!("{v:?}"))
}

fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a bool",
        Value::Number(n) if n.is_f64() => "a number",
        Value::Number(_) => "an integer",
        Value::String(_) => "a string",
        Value::Sequence(_) => "a list",
        Value::Mapping(_) => "a map",
        Value::Tagged(_) => "a tagged value",
    }
}

/// Whether `given` may replace `default` (an integer where a float is expected is fine, as in ROS 2).
fn compatible(default: &Value, given: &Value) -> bool {
    match (default, given) {
        // `None` options and open maps accept anything; the struct check decides.
        (Value::Null, _) | (Value::Mapping(_), _) => true,
        (Value::Number(d), Value::Number(g)) => d.is_f64() || !g.is_f64(),
        (Value::Bool(_), Value::Bool(_)) => true,
        (Value::String(_), Value::String(_)) => true,
        (Value::Sequence(_), Value::Sequence(_)) => true,
        _ => false,
    }
}

/// Names in a file that select node `node` (fully qualified `fq`) in the ROS 2 layout.
fn section_matches(section: &str, node: &str, fq: &str) -> Option<u8> {
    // Returned rank orders application: wildcards first, then the node's own sections.
    match section {
        "/**" => Some(0),
        s if s == format!("/**/{node}") => Some(1),
        s if s == node
            || s == format!("/{node}")
            || s == fq
            || s.trim_start_matches('/') == fq.trim_start_matches('/') =>
        {
            Some(2)
        }
        _ => None,
    }
}

fn read_sections(
    path: &Path,
    node: &str,
    fq: &str,
) -> Result<Vec<BTreeMap<String, Value>>, ParamError> {
    let text = std::fs::read_to_string(path).map_err(|source| ParamError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let doc: Value = serde_yaml_ng::from_str(&text).map_err(|e| ParamError::Yaml {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let Value::Mapping(top) = doc else {
        if doc.is_null() {
            return Ok(Vec::new());
        }
        return Err(ParamError::Yaml {
            path: path.to_path_buf(),
            message: "the top level must be a map of node names".into(),
        });
    };
    let mut found: Vec<(u8, BTreeMap<String, Value>)> = Vec::new();
    for (k, v) in &top {
        let Some(section) = k.as_str() else { continue };
        let Some(rank) = section_matches(section, node, fq) else {
            continue;
        };
        let params = v
            .as_mapping()
            .and_then(|m| m.get("ros__parameters"))
            .ok_or_else(|| ParamError::Layout {
                path: path.to_path_buf(),
                section: section.to_string(),
            })?;
        let mut flat = BTreeMap::new();
        if !params.is_null() {
            if !params.is_mapping() {
                return Err(ParamError::Layout {
                    path: path.to_path_buf(),
                    section: section.to_string(),
                });
            }
            flatten("", params, &mut flat);
        }
        found.push((rank, flat));
    }
    found.sort_by_key(|(r, _)| *r);
    Ok(found.into_iter().map(|(_, m)| m).collect())
}

fn closest<'a>(key: &str, known: impl Iterator<Item = &'a String>) -> String {
    fn dist(a: &str, b: &str) -> usize {
        let b: Vec<char> = b.chars().collect();
        let mut prev: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut cur = vec![i + 1];
            for (j, cb) in b.iter().enumerate() {
                let sub = prev[j] + usize::from(ca != *cb);
                cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
            }
            prev = cur;
        }
        prev[b.len()]
    }
    let best = known.map(|k| (dist(key, k), k)).min_by_key(|(d, _)| *d);
    match best {
        Some((d, k)) if d <= key.len().max(3) / 2 => format!(" (did you mean `{k}`?)"),
        _ => String::new(),
    }
}

/// Loads node `node` (in namespace `namespace`, `/` for none) from `files` then `overrides`.
pub fn load<P: NodeParams>(
    node: &str,
    namespace: &str,
    files: &[PathBuf],
    overrides: &[(String, String)],
) -> Result<Loaded<P>, ParamError> {
    let fq = super::ros_args::absolutise(namespace, node);
    let default_value =
        serde_yaml_ng::to_value(P::default()).map_err(|e| ParamError::Structure {
            node: node.to_string(),
            message: e.to_string(),
        })?;
    let mut defaults = BTreeMap::new();
    flatten("", &default_value, &mut defaults);
    let mut merged = defaults.clone();
    let mut sources: BTreeMap<String, ParamSource> = defaults
        .keys()
        .map(|k| (k.clone(), ParamSource::Default))
        .collect();
    let mut use_sim_time = false;

    let mut layers: Vec<(ParamSource, BTreeMap<String, Value>)> = Vec::new();
    for f in files {
        for section in read_sections(f, node, &fq)? {
            layers.push((ParamSource::File(f.clone()), section));
        }
    }
    let mut cli = BTreeMap::new();
    for (key, raw) in overrides {
        let v: Value = serde_yaml_ng::from_str(raw).map_err(|e| ParamError::BadOverride {
            source_: ParamSource::CommandLine,
            key: key.clone(),
            value: raw.clone(),
            message: e.to_string(),
        })?;
        let mut flat = BTreeMap::new();
        flatten(key, &v, &mut flat);
        cli.extend(flat);
    }
    layers.push((ParamSource::CommandLine, cli));

    for (source, layer) in layers {
        for (key, v) in layer {
            if key == "use_sim_time" {
                use_sim_time = match v {
                    Value::Bool(b) => b,
                    other => {
                        return Err(ParamError::WrongType {
                            source_: source,
                            key,
                            value: describe(&other),
                            expected: "a bool".into(),
                        });
                    }
                };
                continue;
            }
            // A key is known if it is a leaf of the defaults, or lies under an open (empty) map.
            let known = match defaults.get(&key) {
                Some(d) => Some(d),
                None => defaults.iter().find_map(|(k, d)| {
                    (d.as_mapping().is_some_and(|m| m.is_empty())
                        && key.starts_with(&format!("{k}.")))
                    .then_some(d)
                }),
            };
            let Some(default) = known else {
                // Strict everywhere, `/**` sections included: a typo must never pass silently.
                let runtime: Vec<String> = RUNTIME_KEYS.iter().map(|s| s.to_string()).collect();
                let hint = closest(&key, defaults.keys().chain(runtime.iter()));
                return Err(ParamError::UnknownKey {
                    source_: source,
                    node: node.to_string(),
                    key,
                    hint,
                });
            };
            if !compatible(default, &v) {
                return Err(ParamError::WrongType {
                    source_: source,
                    expected: kind(default).to_string(),
                    key,
                    value: describe(&v),
                });
            }
            sources.insert(key.clone(), source.clone());
            merged.insert(key, v);
        }
    }

    let params: P =
        serde_yaml_ng::from_value(unflatten(&merged)).map_err(|e| ParamError::Structure {
            node: node.to_string(),
            message: e.to_string(),
        })?;
    if let Err(v) = params.validate() {
        return Err(ParamError::OutOfRange {
            source_: sources.get(&v.key).cloned().unwrap_or(ParamSource::Default),
            key: v.key,
            value: v.value,
            allowed: v.allowed,
        });
    }
    Ok(Loaded {
        params,
        use_sim_time,
        sources,
    })
}

/// The defaults of `P` as a ROS 2 parameter file for node `node` (for `--dump-params`).
pub fn dump_yaml<P: NodeParams>(node: &str, params: &P) -> Result<String, ParamError> {
    let v = serde_yaml_ng::to_value(params).map_err(|e| ParamError::Structure {
        node: node.to_string(),
        message: e.to_string(),
    })?;
    let mut inner = Mapping::new();
    inner.insert(Value::String("ros__parameters".into()), v);
    let mut top = Mapping::new();
    top.insert(Value::String(node.to_string()), Value::Mapping(inner));
    serde_yaml_ng::to_string(&Value::Mapping(top)).map_err(|e| ParamError::Structure {
        node: node.to_string(),
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct Solver {
        max_iterations: i64,
        tolerance: f64,
    }
    impl Default for Solver {
        fn default() -> Self {
            Self {
                max_iterations: 100,
                tolerance: 1e-6,
            }
        }
    }

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields, default)]
    struct TestParams {
        rate_hz: f64,
        frame: String,
        enabled: bool,
        limits: Vec<f64>,
        solver: Solver,
    }
    impl Default for TestParams {
        fn default() -> Self {
            Self {
                rate_hz: 10.0,
                frame: "odom".into(),
                enabled: true,
                limits: vec![1.0, 2.0],
                solver: Solver::default(),
            }
        }
    }
    impl NodeParams for TestParams {
        fn validate(&self) -> Result<(), Violation> {
            check_range("rate_hz", self.rate_hz, 0.1, 100.0)?;
            check_range_int(
                "solver.max_iterations",
                self.solver.max_iterations,
                1,
                10_000,
            )
        }
    }

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).expect("write");
        p
    }

    fn tmpdir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("swan-params-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("mkdir");
        d
    }

    #[test]
    fn layers_apply_in_order() {
        let d = tmpdir("layers");
        let f = write(
            &d,
            "a.yaml",
            "/**:\n  ros__parameters:\n    use_sim_time: true\nother_node:\n  ros__parameters:\n    whatever: 3\n/ns/tester:\n  ros__parameters:\n    rate_hz: 20\n    solver:\n      tolerance: 0.001\n",
        );
        let l = load::<TestParams>(
            "tester",
            "/ns",
            std::slice::from_ref(&f),
            &[("solver.max_iterations".into(), "7".into())],
        )
        .expect("load");
        assert!(l.use_sim_time);
        assert_eq!(l.params.rate_hz, 20.0);
        assert_eq!(l.params.solver.tolerance, 0.001);
        assert_eq!(l.params.solver.max_iterations, 7);
        assert_eq!(l.params.frame, "odom");
        assert_eq!(l.sources["rate_hz"], ParamSource::File(f));
        assert_eq!(l.sources["solver.max_iterations"], ParamSource::CommandLine);
        assert_eq!(l.sources["frame"], ParamSource::Default);
    }

    #[test]
    fn unknown_key_names_file_and_suggests() {
        let d = tmpdir("unknown");
        let f = write(
            &d,
            "b.yaml",
            "tester:\n  ros__parameters:\n    rate_hzz: 20\n",
        );
        let e = load::<TestParams>("tester", "/", &[f], &[]).expect_err("must fail");
        let msg = e.to_string();
        assert!(
            msg.contains("b.yaml")
                && msg.contains("rate_hzz")
                && msg.contains("did you mean `rate_hz`"),
            "{msg}"
        );
    }

    #[test]
    fn out_of_range_names_source_key_value_and_range() {
        let d = tmpdir("range");
        let f = write(
            &d,
            "c.yaml",
            "/tester:\n  ros__parameters:\n    rate_hz: 1000.0\n",
        );
        let msg = load::<TestParams>("tester", "/", &[f], &[])
            .expect_err("must fail")
            .to_string();
        assert!(
            msg.contains("c.yaml")
                && msg.contains("rate_hz")
                && msg.contains("1000")
                && msg.contains("[0.1, 100]"),
            "{msg}"
        );
        let msg = load::<TestParams>(
            "tester",
            "/",
            &[],
            &[("solver.max_iterations".into(), "0".into())],
        )
        .expect_err("must fail")
        .to_string();
        assert!(
            msg.contains("command line") && msg.contains("[1, 10000]"),
            "{msg}"
        );
    }

    #[test]
    fn wrong_types_and_layouts_are_errors() {
        let msg = load::<TestParams>("tester", "/", &[], &[("enabled".into(), "3".into())])
            .expect_err("must fail")
            .to_string();
        assert!(msg.contains("expected a bool"), "{msg}");
        // An integer where a float is expected is fine; a float where an integer is expected is not.
        assert!(load::<TestParams>("tester", "/", &[], &[("rate_hz".into(), "5".into())]).is_ok());
        assert!(
            load::<TestParams>(
                "tester",
                "/",
                &[],
                &[("solver.max_iterations".into(), "5.5".into())]
            )
            .is_err()
        );
        let d = tmpdir("layout");
        let f = write(&d, "d.yaml", "tester:\n  rate_hz: 3\n");
        assert!(matches!(
            load::<TestParams>("tester", "/", &[f], &[]),
            Err(ParamError::Layout { .. })
        ));
        let f = write(&d, "e.yaml", "tester: [1, 2\n");
        assert!(matches!(
            load::<TestParams>("tester", "/", &[f], &[]),
            Err(ParamError::Yaml { .. })
        ));
        let missing = d.join("missing.yaml");
        assert!(matches!(
            load::<TestParams>("tester", "/", &[missing], &[]),
            Err(ParamError::Io { .. })
        ));
    }

    #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct NoParams {}
    impl NodeParams for NoParams {
        fn validate(&self) -> Result<(), Violation> {
            Ok(())
        }
    }

    #[test]
    fn regression_struct_without_fields_loads() {
        let d = tmpdir("empty");
        let f = write(
            &d,
            "empty.yaml",
            "/**:\n  ros__parameters:\n    use_sim_time: true\n",
        );
        let l = load::<NoParams>("none", "/", &[f], &[]).expect("an empty struct loads");
        assert!(l.use_sim_time);
        let e =
            load::<NoParams>("none", "/", &[], &[("x".into(), "1".into())]).expect_err("unknown");
        assert!(e.to_string().contains("unknown parameter `x`"), "{e}");
    }

    #[test]
    fn list_values_and_dump_round_trip() {
        let l = load::<TestParams>(
            "tester",
            "/",
            &[],
            &[("limits".into(), "[0.5, 1.5, 2.5]".into())],
        )
        .expect("load");
        assert_eq!(l.params.limits, vec![0.5, 1.5, 2.5]);
        let d = tmpdir("dump");
        let text = dump_yaml("tester", &l.params).expect("dump");
        let f = write(&d, "dump.yaml", &text);
        let back = load::<TestParams>("tester", "/", &[f], &[]).expect("reload");
        assert_eq!(back.params, l.params);
    }
}
