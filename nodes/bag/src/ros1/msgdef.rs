//! ROS 1 message definitions, as a bag's connection records carry them (`message_definition`:
//! the type's `.msg` text, then each type it uses after a line of `=` and `MSG: pkg/Type`),
//! parsed into the layout the converter walks, with the ROS 2 mapping `rosbags-convert` uses:
//!
//! - `Header` / `std_msgs/Header` loses its leading `uint32 seq` (ROS 2's is stamp + frame_id);
//! - `time` / `duration` become `builtin_interfaces/Time` / `Duration` (`int32 sec`,
//!   `uint32 nanosec`: the same 8 bytes);
//! - `byte` is `int8`, `char` is `uint8` (ROS 1's aliases);
//! - a type without fields gets ROS 2's `uint8 structure_needs_at_least_one_member`.
//!
//! Constants are kept in the ROS 2 text (they take no bytes), comments are dropped.

use std::collections::{HashMap, HashSet};

use swan_msgs::defs::SEPARATOR;

/// How deep types may nest; deeper (or recursive) definitions are rejected.
const MAX_DEPTH: usize = 64;

/// A primitive ROS 1 type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Prim {
    Bool,
    Int8,
    UInt8,
    Int16,
    UInt16,
    Int32,
    UInt32,
    Int64,
    UInt64,
    Float32,
    Float64,
    String,
    Time,
    Duration,
}

impl Prim {
    fn from_ros1(name: &str) -> Option<Self> {
        Some(match name {
            "bool" => Self::Bool,
            "int8" | "byte" => Self::Int8,
            "uint8" | "char" => Self::UInt8,
            "int16" => Self::Int16,
            "uint16" => Self::UInt16,
            "int32" => Self::Int32,
            "uint32" => Self::UInt32,
            "int64" => Self::Int64,
            "uint64" => Self::UInt64,
            "float32" => Self::Float32,
            "float64" => Self::Float64,
            "string" => Self::String,
            "time" => Self::Time,
            "duration" => Self::Duration,
            _ => return None,
        })
    }

    /// Bytes of one value, the same in ROS 1 and CDR; 0 for strings (variable).
    pub fn size(self) -> usize {
        match self {
            Self::Bool | Self::Int8 | Self::UInt8 => 1,
            Self::Int16 | Self::UInt16 => 2,
            Self::Int32 | Self::UInt32 | Self::Float32 => 4,
            Self::Int64 | Self::UInt64 | Self::Float64 | Self::Time | Self::Duration => 8,
            Self::String => 0,
        }
    }

    /// CDR alignment of one value (time and duration are structs of two 4-byte fields).
    pub fn align(self) -> usize {
        match self {
            Self::Time | Self::Duration | Self::String => 4,
            p => p.size(),
        }
    }

    fn ros2(self) -> &'static str {
        match self {
            Self::Bool => "bool",
            Self::Int8 => "int8",
            Self::UInt8 => "uint8",
            Self::Int16 => "int16",
            Self::UInt16 => "uint16",
            Self::Int32 => "int32",
            Self::UInt32 => "uint32",
            Self::Int64 => "int64",
            Self::UInt64 => "uint64",
            Self::Float32 => "float32",
            Self::Float64 => "float64",
            Self::String => "string",
            Self::Time => "builtin_interfaces/Time",
            Self::Duration => "builtin_interfaces/Duration",
        }
    }
}

/// What a field holds: a primitive, or the type at this index of [`Schema::types`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Elem {
    Prim(Prim),
    Msg(usize),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Count {
    One,
    Fixed(usize),
    /// A variable-length array: `u32` count, then the elements.
    Seq,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Field {
    pub name: String,
    pub elem: Elem,
    pub count: Count,
    /// Read from ROS 1 data but not written to CDR (`std_msgs/Header`'s `seq`).
    pub dropped: bool,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct MsgType {
    /// `pkg/Type`.
    pub name: String,
    pub fields: Vec<Field>,
    /// ROS 2 constant lines, `type NAME=value`.
    pub constants: Vec<String>,
}

impl MsgType {
    /// Whether CDR gets a placeholder byte for it (no field survives the mapping).
    pub fn is_empty(&self) -> bool {
        self.fields.iter().all(|f| f.dropped)
    }
}

/// A compiled definition: the top-level type first, then each type it uses, in order of
/// first use (depth first).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Schema {
    pub types: Vec<MsgType>,
}

/// `pkg/Type` (ROS 1) as `pkg/msg/Type` (ROS 2).
pub(crate) fn ros2_type_name(ros1: &str) -> String {
    match ros1.split_once('/') {
        Some((pkg, name)) if !name.contains('/') => format!("{pkg}/msg/{name}"),
        _ => ros1.to_owned(),
    }
}

enum Line<'a> {
    Field {
        ty: &'a str,
        name: &'a str,
    },
    Constant {
        ty: &'a str,
        name: &'a str,
        value: &'a str,
    },
}

struct Section<'a> {
    name: String,
    lines: Vec<(usize, &'a str)>,
}

fn is_separator(line: &str) -> bool {
    let t = line.trim();
    t.len() >= 3 && t.bytes().all(|b| b == b'=')
}

fn sections<'a>(top: &str, text: &'a str) -> Result<Vec<Section<'a>>, String> {
    let mut out = vec![Section {
        name: top.to_owned(),
        lines: Vec::new(),
    }];
    let mut expect_name = false;
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        if is_separator(line) {
            expect_name = true;
            continue;
        }
        if expect_name {
            let t = line.trim();
            if t.is_empty() {
                continue;
            }
            let name = t
                .strip_prefix("MSG:")
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .ok_or_else(|| {
                    format!("line {n}: `{t}` after a separator, expected `MSG: pkg/Type`")
                })?;
            out.push(Section {
                name: name.to_owned(),
                lines: Vec::new(),
            });
            expect_name = false;
            continue;
        }
        if let Some(s) = out.last_mut() {
            s.lines.push((n, line));
        }
    }
    Ok(out)
}

fn parse_line(line: &str) -> Result<Option<Line<'_>>, String> {
    let t = line.trim();
    if t.is_empty() || t.starts_with('#') {
        return Ok(None);
    }
    let (ty, rest) = t
        .split_once(char::is_whitespace)
        .ok_or("a type without a name")?;
    let rest = rest.trim_start();
    // A string constant's value runs to the end of the line, `#` included.
    if ty == "string"
        && let Some((name, value)) = rest.split_once('=')
    {
        return Ok(Some(Line::Constant {
            ty,
            name: name.trim(),
            value: value.trim(),
        }));
    }
    let rest = rest.split('#').next().unwrap_or_default();
    if let Some((name, value)) = rest.split_once('=') {
        return Ok(Some(Line::Constant {
            ty,
            name: name.trim(),
            value: value.trim(),
        }));
    }
    let name = rest.trim();
    if name.is_empty() || !name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_') {
        return Err("expected `type name`".into());
    }
    Ok(Some(Line::Field { ty, name }))
}

/// `base[N]`, `base[]` or `base`.
fn split_array(ty: &str) -> Result<(&str, Count), String> {
    let Some(open) = ty.find('[') else {
        return Ok((ty, Count::One));
    };
    let inner = ty[open + 1..]
        .strip_suffix(']')
        .ok_or_else(|| format!("bad array type `{ty}`"))?;
    let count = if inner.is_empty() {
        Count::Seq
    } else {
        Count::Fixed(
            inner
                .parse::<u32>()
                .map_err(|_| format!("bad array length in `{ty}`"))? as usize,
        )
    };
    Ok((&ty[..open], count))
}

fn valid_base(base: &str) -> bool {
    !base.is_empty()
        && base
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'/')
}

struct Compiler<'a> {
    sections: Vec<Section<'a>>,
    by_name: HashMap<String, usize>,
    done: HashMap<String, usize>,
    types: Vec<MsgType>,
    stack: Vec<String>,
}

impl Compiler<'_> {
    /// The section defining `base` as used in package `pkg`, and its full name.
    fn find(&self, base: &str, pkg: &str) -> Option<(usize, String)> {
        let full = if base == "Header" {
            "std_msgs/Header".to_owned()
        } else if base.contains('/') {
            base.to_owned()
        } else {
            format!("{pkg}/{base}")
        };
        if let Some(&i) = self.by_name.get(&full) {
            return Some((i, full));
        }
        // Some writers qualify differently: fall back to a unique match of the short name.
        let short = full.rsplit('/').next().unwrap_or_default();
        let mut hits = self
            .sections
            .iter()
            .enumerate()
            .skip(1)
            .filter(|(_, s)| s.name.rsplit('/').next() == Some(short));
        match (hits.next(), hits.next()) {
            (Some((i, s)), None) => Some((i, s.name.clone())),
            _ => None,
        }
    }

    fn compile(&mut self, section: usize, full: &str) -> Result<usize, String> {
        if self.stack.iter().any(|s| s == full) {
            return Err(format!("{full} contains itself"));
        }
        if let Some(&i) = self.done.get(full) {
            return Ok(i);
        }
        if self.stack.len() >= MAX_DEPTH {
            return Err(format!("types nest more than {MAX_DEPTH} deep"));
        }
        let index = self.types.len();
        self.types.push(MsgType {
            name: full.to_owned(),
            fields: Vec::new(),
            constants: Vec::new(),
        });
        self.done.insert(full.to_owned(), index);
        self.stack.push(full.to_owned());
        let pkg = full.split_once('/').map_or("", |(p, _)| p).to_owned();
        let mut fields = Vec::new();
        let mut constants = Vec::new();
        let lines = self.sections[section].lines.clone();
        for (n, text) in lines {
            let bad = |why: String| format!("{full} line {n} `{}`: {why}", text.trim());
            match parse_line(text).map_err(bad)? {
                None => {}
                Some(Line::Constant { ty, name, value }) => {
                    let p = Prim::from_ros1(ty)
                        .filter(|p| !matches!(p, Prim::Time | Prim::Duration))
                        .ok_or_else(|| bad(format!("constant of type {ty}")))?;
                    constants.push(format!("{} {name}={value}", p.ros2()));
                }
                Some(Line::Field { ty, name }) => {
                    let (base, count) = split_array(ty).map_err(bad)?;
                    if !valid_base(base) {
                        return Err(bad(format!("bad type `{base}`")));
                    }
                    let elem = match Prim::from_ros1(base) {
                        Some(p) => Elem::Prim(p),
                        None => {
                            let (sec, nested) = self.find(base, &pkg).ok_or_else(|| {
                                format!(
                                    "{full}: type {base} of field {name} is not in the definition"
                                )
                            })?;
                            Elem::Msg(self.compile(sec, &nested)?)
                        }
                    };
                    fields.push(Field {
                        name: name.to_owned(),
                        elem,
                        count,
                        dropped: false,
                    });
                }
            }
        }
        if full == "std_msgs/Header"
            && let Some(f) = fields.first_mut()
            && f.name == "seq"
            && f.elem == Elem::Prim(Prim::UInt32)
            && f.count == Count::One
        {
            f.dropped = true;
        }
        self.stack.pop();
        let t = &mut self.types[index];
        t.fields = fields;
        t.constants = constants;
        Ok(index)
    }
}

/// Parses the definition of ROS 1 type `type_name` (`pkg/Type`).
pub(crate) fn parse(type_name: &str, text: &str) -> Result<Schema, String> {
    let sections = sections(type_name, text)?;
    let by_name = sections
        .iter()
        .enumerate()
        .skip(1)
        .map(|(i, s)| (s.name.clone(), i))
        .collect();
    let mut c = Compiler {
        sections,
        by_name,
        done: HashMap::new(),
        types: Vec::new(),
        stack: Vec::new(),
    };
    c.compile(0, type_name)?;
    Ok(Schema { types: c.types })
}

impl Schema {
    fn field_type(&self, f: &Field) -> String {
        let base = match f.elem {
            Elem::Prim(p) => p.ros2(),
            Elem::Msg(i) => self.types[i].name.as_str(),
        };
        match f.count {
            Count::One => base.to_owned(),
            Count::Fixed(n) => format!("{base}[{n}]"),
            Count::Seq => format!("{base}[]"),
        }
    }

    fn own_text(&self, i: usize) -> String {
        let t = &self.types[i];
        let mut out = String::new();
        for c in &t.constants {
            out.push_str(c);
            out.push('\n');
        }
        for f in t.fields.iter().filter(|f| !f.dropped) {
            out.push_str(&self.field_type(f));
            out.push(' ');
            out.push_str(&f.name);
            out.push('\n');
        }
        if t.is_empty() {
            out.push_str("uint8 structure_needs_at_least_one_member\n");
        }
        out
    }

    fn append_nested(&self, i: usize, seen: &mut HashSet<String>, out: &mut String) {
        for f in self.types[i].fields.iter().filter(|f| !f.dropped) {
            let (name, text, next) = match f.elem {
                Elem::Msg(j) => (self.types[j].name.clone(), self.own_text(j), Some(j)),
                Elem::Prim(p @ (Prim::Time | Prim::Duration)) => (
                    p.ros2().to_owned(),
                    "int32 sec\nuint32 nanosec\n".to_owned(),
                    None,
                ),
                Elem::Prim(_) => continue,
            };
            if !seen.insert(name.clone()) {
                continue;
            }
            out.push_str(SEPARATOR);
            out.push_str("\nMSG: ");
            out.push_str(&name);
            out.push('\n');
            out.push_str(&text);
            if let Some(j) = next {
                self.append_nested(j, seen, out);
            }
        }
    }

    /// The ROS 2 (`ros2msg`) definition of the converted type, in the layout MCAP schemas
    /// use: the type's fields, then each nested type once after a separator and `MSG:`.
    pub fn ros2_definition(&self) -> String {
        let mut out = self.own_text(0);
        let mut seen = HashSet::from([self.types[0].name.clone()]);
        self.append_nested(0, &mut seen, &mut out);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const POSE_ARRAY: &str = "# An array of poses\n\nHeader header\n\nPose[] poses\n\n\
        ================================================================================\n\
        MSG: std_msgs/Header\n# seq\nuint32 seq\ntime stamp\n#Frame\nstring frame_id\n\n\
        ================================================================================\n\
        MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n\n\
        ================================================================================\n\
        MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n\n\
        ================================================================================\n\
        MSG: geometry_msgs/Quaternion\n\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n";

    #[test]
    fn resolves_nested_types_and_drops_header_seq() {
        let s = parse("geometry_msgs/PoseArray", POSE_ARRAY).expect("parse");
        let names: Vec<_> = s.types.iter().map(|t| t.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "geometry_msgs/PoseArray",
                "std_msgs/Header",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion"
            ]
        );
        assert!(s.types[1].fields[0].dropped);
        assert_eq!(s.types[0].fields[1].count, Count::Seq);
        let def = s.ros2_definition();
        assert!(
            def.starts_with("std_msgs/Header header\ngeometry_msgs/Pose[] poses\n"),
            "{def}"
        );
        assert!(
            def.contains("MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n")
        );
        assert!(def.contains("MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"));
        assert!(!def.contains("seq"));
        assert_eq!(def.matches("MSG: ").count(), 5, "{def}");
    }

    #[test]
    fn constants_comments_and_aliases() {
        let s = parse(
            "pkg/T",
            "byte A=1 # one\nstring S=a # not a comment\nchar c  # a char\nbyte[4] b\n\
             duration d\n",
        )
        .expect("parse");
        assert_eq!(
            s.types[0].constants,
            ["int8 A=1", "string S=a # not a comment"]
        );
        let f = &s.types[0].fields;
        assert_eq!(f[0].elem, Elem::Prim(Prim::UInt8));
        assert_eq!(f[1].count, Count::Fixed(4));
        assert_eq!(f[2].elem, Elem::Prim(Prim::Duration));
    }

    #[test]
    fn empty_type_gets_a_placeholder_member() {
        let s = parse("std_msgs/Empty", "# nothing\n").expect("parse");
        assert_eq!(
            s.ros2_definition(),
            "uint8 structure_needs_at_least_one_member\n"
        );
    }

    #[test]
    fn bad_definitions_are_errors() {
        for text in [
            "Missing thing\n",
            "uint8\n",
            "uint8 a b\n",
            "uint8[x] a\n",
            "float64[ a\n",
            "A a\n===\nMSG: pkg/A\nA again\n",
            "int32 x\n===\nnot a msg line\n",
            "time T=3\n",
            "uint8 a-b\n",
            "we!rd a\n",
        ] {
            assert!(parse("pkg/T", text).is_err(), "{text:?}");
        }
    }

    #[test]
    fn type_names_gain_the_msg_namespace() {
        assert_eq!(
            ros2_type_name("sensor_msgs/LaserScan"),
            "sensor_msgs/msg/LaserScan"
        );
        assert_eq!(ros2_type_name("odd"), "odd");
    }
}
