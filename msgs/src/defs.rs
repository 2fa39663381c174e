//! The one table of `.msg` texts every definition is generated from, and the generator of the
//! MCAP `ros2msg` form (top-level text, then each nested type once, depth-first in order of
//! first use, after a line of 80 `=` and `MSG: pkg/Type`), as rosbag2 and `rosbags` write it.
//!
//! Standard messages are stored in the normalised form (constants first as `type NAME=value`,
//! then `type name` fields, no comments or defaults); swan_msgs (`msg/*.msg`, the
//! package's source of truth) and the vendored people_msgs are read from their `.msg` files
//! and normalised the same way, so nothing is typed twice.

use std::collections::HashSet;

/// A definition could not be generated: a table entry is missing or a line does not parse.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DefinitionError {
    /// A type (top-level or nested) has no entry in the table.
    #[error("no .msg text for `{type_name}` (needed by `{needed_by}`)")]
    UnknownType {
        type_name: String,
        needed_by: String,
    },
    /// A line of a `.msg` text is neither a field nor a constant.
    #[error("{type_name} line {line}: cannot parse `{text}`")]
    BadLine {
        type_name: String,
        line: usize,
        text: String,
    },
}

/// Separator between the top-level text and each nested definition.
pub const SEPARATOR: &str =
    "================================================================================";

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// `(pkg/Type, .msg text)` for every message this crate mirrors.
const TABLE: &[(&str, &str)] = &[
    ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n"),
    ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec\n"),
    (
        "std_msgs/Header",
        "builtin_interfaces/Time stamp\nstring frame_id\n",
    ),
    (
        "std_msgs/ColorRGBA",
        "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    ),
    (
        "sensor_msgs/LaserScan",
        "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n\
         float32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\n\
         float32[] ranges\nfloat32[] intensities\n",
    ),
    (
        "sensor_msgs/CompressedImage",
        "std_msgs/Header header\nstring format\nuint8[] data\n",
    ),
    ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n"),
    ("geometry_msgs/Point32", "float32 x\nfloat32 y\nfloat32 z\n"),
    ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n"),
    (
        "geometry_msgs/Quaternion",
        "float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n",
    ),
    (
        "geometry_msgs/Pose",
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    ),
    (
        "geometry_msgs/PoseStamped",
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
    ),
    (
        "geometry_msgs/PoseArray",
        "std_msgs/Header header\ngeometry_msgs/Pose[] poses\n",
    ),
    (
        "geometry_msgs/PoseWithCovariance",
        "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
    ),
    (
        "geometry_msgs/Twist",
        "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    ),
    (
        "geometry_msgs/TwistStamped",
        "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
    ),
    (
        "geometry_msgs/TwistWithCovariance",
        "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    ),
    (
        "geometry_msgs/Transform",
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    ),
    (
        "geometry_msgs/TransformStamped",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
    ),
    ("geometry_msgs/Polygon", "geometry_msgs/Point32[] points\n"),
    (
        "geometry_msgs/PolygonStamped",
        "std_msgs/Header header\ngeometry_msgs/Polygon polygon\n",
    ),
    (
        "geometry_msgs/Accel",
        "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    ),
    (
        "nav_msgs/Odometry",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n\
         geometry_msgs/TwistWithCovariance twist\n",
    ),
    (
        "nav_msgs/Path",
        "std_msgs/Header header\ngeometry_msgs/PoseStamped[] poses\n",
    ),
    (
        "nav_msgs/MapMetaData",
        "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\n\
         geometry_msgs/Pose origin\n",
    ),
    (
        "nav_msgs/OccupancyGrid",
        "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data\n",
    ),
    (
        "tf2_msgs/TFMessage",
        "geometry_msgs/TransformStamped[] transforms\n",
    ),
    ("rosgraph_msgs/Clock", "builtin_interfaces/Time clock\n"),
    // The wg-perception people_msgs (ROS 2 port), vendored as .msg files.
    (
        "people_msgs/Person",
        include_str!("../vendor/people_msgs/msg/Person.msg"),
    ),
    (
        "people_msgs/People",
        include_str!("../vendor/people_msgs/msg/People.msg"),
    ),
    ("visualization_msgs/UVCoordinate", "float32 u\nfloat32 v\n"),
    (
        "visualization_msgs/MeshFile",
        "string filename\nuint8[] data\n",
    ),
    (
        "visualization_msgs/Marker",
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n\
         int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n\
         int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n\
         int32 ARROW_STRIP=12\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n\
         std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n\
         geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n\
         builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n\
         std_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\n\
         visualization_msgs/UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n\
         visualization_msgs/MeshFile mesh_file\nbool mesh_use_embedded_materials\n",
    ),
    (
        "visualization_msgs/MarkerArray",
        "visualization_msgs/Marker[] markers\n",
    ),
    (
        "swan_msgs/PlannerWeights",
        include_str!("../msg/PlannerWeights.msg"),
    ),
    ("swan_msgs/PolyPiece", include_str!("../msg/PolyPiece.msg")),
    (
        "swan_msgs/PolyTrajectory",
        include_str!("../msg/PolyTrajectory.msg"),
    ),
    (
        "swan_msgs/PlannerStatus",
        include_str!("../msg/PlannerStatus.msg"),
    ),
    (
        "swan_msgs/EpisodeEvent",
        include_str!("../msg/EpisodeEvent.msg"),
    ),
    (
        "swan_msgs/EpisodeMetrics",
        include_str!("../msg/EpisodeMetrics.msg"),
    ),
];

/// Every `pkg/Type` in the table, in table order.
pub fn all_types() -> impl Iterator<Item = &'static str> {
    TABLE.iter().map(|(name, _)| *name)
}

/// The raw `.msg` text stored for `pkg/Type` (for swan_msgs: the file, comments included).
pub fn raw_text(type_name: &str) -> Option<&'static str> {
    TABLE
        .iter()
        .find(|(name, _)| *name == type_name)
        .map(|(_, text)| *text)
}

/// One normalised line: a constant or a field, with its type resolved to `pkg/Type` form.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Line {
    text: String,
    /// `pkg/Type` of a nested message field (arrays included), `None` for primitives/constants.
    nested: Option<String>,
    is_constant: bool,
}

/// Strips a type down to its element type: `pkg/T[<=3]` -> `pkg/T`, `string<=5` -> `string`.
fn element_type(ty: &str) -> &str {
    let base = ty.split('[').next().unwrap_or(ty);
    base.split("<=").next().unwrap_or(base)
}

/// Resolves a field type as rosidl does: `pkg/msg/T` and `pkg/T` are the same, an unqualified
/// non-primitive type is in the same package.
fn resolve_type(package: &str, ty: &str) -> (String, Option<String>) {
    let (base, suffix) = match ty.find('[') {
        Some(i) => ty.split_at(i),
        None => (ty, ""),
    };
    if PRIMITIVES.contains(&element_type(base)) {
        return (ty.to_string(), None);
    }
    let qualified = match base.split('/').collect::<Vec<_>>().as_slice() {
        [name] => format!("{package}/{name}"),
        [pkg, "msg", name] => format!("{pkg}/{name}"),
        _ => base.to_string(),
    };
    (format!("{qualified}{suffix}"), Some(qualified))
}

fn parse(type_name: &str, raw: &str) -> Result<Vec<Line>, DefinitionError> {
    let package = type_name.split('/').next().unwrap_or_default();
    let mut lines = Vec::new();
    for (index, source) in raw.lines().enumerate() {
        let bad = || DefinitionError::BadLine {
            type_name: type_name.to_string(),
            line: index + 1,
            text: source.to_string(),
        };
        let trimmed = source.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let (ty, rest) = trimmed.split_once(char::is_whitespace).ok_or_else(bad)?;
        let rest = rest.trim_start();
        // A string constant's value runs to the end of the line, `#` included (rosidl rule).
        let is_string = element_type(ty) == "string" || element_type(ty) == "wstring";
        if let Some((name, value)) = rest.split_once('=') {
            let name = name.trim();
            if !name.is_empty() && !name.contains(char::is_whitespace) {
                let value = if is_string {
                    value.trim()
                } else {
                    value.split('#').next().unwrap_or_default().trim()
                };
                if value.is_empty() {
                    return Err(bad());
                }
                lines.push(Line {
                    text: format!("{ty} {name}={value}"),
                    nested: None,
                    is_constant: true,
                });
                continue;
            }
        }
        let rest = rest.split('#').next().unwrap_or_default();
        let name = rest.split_whitespace().next().ok_or_else(bad)?;
        let (resolved, nested) = resolve_type(package, ty);
        lines.push(Line {
            text: format!("{resolved} {name}"),
            nested,
            is_constant: false,
        });
    }
    // The normalised form lists constants before fields, as rosbags and rosidl's parser do.
    lines.sort_by_key(|line| !line.is_constant);
    Ok(lines)
}

fn lookup(type_name: &str, needed_by: &str) -> Result<Vec<Line>, DefinitionError> {
    let raw = raw_text(type_name).ok_or_else(|| DefinitionError::UnknownType {
        type_name: type_name.to_string(),
        needed_by: needed_by.to_string(),
    })?;
    parse(type_name, raw)
}

/// The normalised text of one type alone (no nested definitions), each line ending in `\n`.
pub fn own_text(type_name: &str) -> Result<String, DefinitionError> {
    Ok(render(&lookup(type_name, type_name)?))
}

fn render(lines: &[Line]) -> String {
    let mut out = String::new();
    for line in lines {
        out.push_str(&line.text);
        out.push('\n');
    }
    out
}

/// The full `ros2msg` definition of `pkg/Type`, nested types included.
pub fn full_definition(type_name: &str) -> Result<String, DefinitionError> {
    let top = lookup(type_name, type_name)?;
    let mut out = render(&top);
    let mut seen = HashSet::from([type_name.to_string()]);
    append_nested(type_name, &top, &mut seen, &mut out)?;
    Ok(out)
}

/// Depth-first, pre-order: a nested type is written when first met, then its own nested types.
fn append_nested(
    parent: &str,
    lines: &[Line],
    seen: &mut HashSet<String>,
    out: &mut String,
) -> Result<(), DefinitionError> {
    for nested in lines.iter().filter_map(|line| line.nested.as_deref()) {
        if !seen.insert(nested.to_string()) {
            continue;
        }
        let nested_lines = lookup(nested, parent)?;
        out.push_str(SEPARATOR);
        out.push_str("\nMSG: ");
        out.push_str(nested);
        out.push('\n');
        out.push_str(&render(&nested_lines));
        append_nested(nested, &nested_lines, seen, out)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_table_entry_generates_a_definition() {
        for name in all_types() {
            let def = full_definition(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(def.ends_with('\n'), "{name}");
        }
    }

    #[test]
    fn comments_defaults_and_whitespace_are_normalised_constants_come_first() {
        let lines = parse(
            "pkg/T",
            "# head\nfloat64  x   1.5 # default\n\nuint8 A = 3 # note\nOther[] o\nstring S=a # b\n",
        )
        .expect("parses");
        assert_eq!(
            render(&lines),
            "uint8 A=3\nstring S=a # b\nfloat64 x\npkg/Other[] o\n"
        );
    }

    #[test]
    fn a_line_without_a_name_is_an_error_naming_the_line() {
        let err = parse("pkg/T", "float64 x\nfloat64\n").expect_err("must fail");
        assert_eq!(
            err,
            DefinitionError::BadLine {
                type_name: "pkg/T".into(),
                line: 2,
                text: "float64".into()
            }
        );
    }

    #[test]
    fn nested_types_are_written_once_depth_first() {
        let def = full_definition("nav_msgs/Odometry").expect("known");
        let order: Vec<&str> = def
            .lines()
            .filter_map(|l| l.strip_prefix("MSG: "))
            .collect();
        assert_eq!(
            order,
            [
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/PoseWithCovariance",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion",
                "geometry_msgs/TwistWithCovariance",
                "geometry_msgs/Twist",
                "geometry_msgs/Vector3",
            ]
        );
    }

    #[test]
    fn unknown_type_is_an_error() {
        assert!(matches!(
            full_definition("nope/Nope"),
            Err(DefinitionError::UnknownType { .. })
        ));
    }
}
