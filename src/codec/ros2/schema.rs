//! ROS 2 message definitions (`ros2msg`): the embedded `.msg` files under `schemas/ros2/` (and
//! posefix's own, `ros2/posefix_msgs/msg/Alignment.msg` of the ament package), the
//! concatenated full text rosbag2 stores in MCAP Schema records, and checks that an input's
//! definition of a type matches the standard one.

use std::collections::HashSet;

/// `builtin_interfaces/msg/Time`
pub const TIME: &str = "builtin_interfaces/msg/Time";
/// `std_msgs/msg/Header`
pub const HEADER: &str = "std_msgs/msg/Header";
/// `geometry_msgs/msg/Point`
pub const POINT: &str = "geometry_msgs/msg/Point";
/// `geometry_msgs/msg/Quaternion`
pub const QUATERNION: &str = "geometry_msgs/msg/Quaternion";
/// `geometry_msgs/msg/Pose`
pub const POSE: &str = "geometry_msgs/msg/Pose";
/// `geometry_msgs/msg/PoseWithCovariance`
pub const POSE_WITH_COVARIANCE: &str = "geometry_msgs/msg/PoseWithCovariance";
/// `geometry_msgs/msg/PoseWithCovarianceStamped`
pub const POSE_WITH_COVARIANCE_STAMPED: &str = "geometry_msgs/msg/PoseWithCovarianceStamped";
/// `geometry_msgs/msg/PoseStamped`
pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
/// `geometry_msgs/msg/PointStamped`
pub const POINT_STAMPED: &str = "geometry_msgs/msg/PointStamped";
/// `geometry_msgs/msg/Vector3`
pub const VECTOR3: &str = "geometry_msgs/msg/Vector3";
/// `geometry_msgs/msg/Transform`
pub const TRANSFORM: &str = "geometry_msgs/msg/Transform";
/// `geometry_msgs/msg/TransformStamped`
pub const TRANSFORM_STAMPED: &str = "geometry_msgs/msg/TransformStamped";
/// `geometry_msgs/msg/Twist`
pub const TWIST: &str = "geometry_msgs/msg/Twist";
/// `geometry_msgs/msg/TwistWithCovariance`
pub const TWIST_WITH_COVARIANCE: &str = "geometry_msgs/msg/TwistWithCovariance";
/// `sensor_msgs/msg/LaserScan`
pub const LASER_SCAN: &str = "sensor_msgs/msg/LaserScan";
/// `sensor_msgs/msg/JointState`
pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
/// `nav_msgs/msg/Odometry`
pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";
/// `tf2_msgs/msg/TFMessage`
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
/// `posefix_msgs/msg/Alignment`
pub const ALIGNMENT: &str = "posefix_msgs/msg/Alignment";
/// `builtin_interfaces/msg/Duration`
pub const DURATION: &str = "builtin_interfaces/msg/Duration";
/// `std_msgs/msg/ColorRGBA`
pub const COLOR_RGBA: &str = "std_msgs/msg/ColorRGBA";
/// `visualization_msgs/msg/Marker` (the Humble definition)
pub const MARKER: &str = "visualization_msgs/msg/Marker";
/// `visualization_msgs/msg/MarkerArray`
pub const MARKER_ARRAY: &str = "visualization_msgs/msg/MarkerArray";

/// Schema encoding of the text returned by [`definition`] (MCAP Schema record `encoding`).
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// MCAP channel `message_encoding` for CDR payloads.
pub const MESSAGE_ENCODING: &str = "cdr";

macro_rules! msg_file {
    ($pkg:literal, $ty:literal) => {
        (
            concat!($pkg, "/msg/", $ty),
            include_str!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/schemas/ros2/",
                $pkg,
                "/msg/",
                $ty,
                ".msg"
            )),
        )
    };
}

/// Every embedded definition: (`pkg/msg/Type`, text of the `.msg` file).
const MSG_FILES: &[(&str, &str)] = &[
    msg_file!("builtin_interfaces", "Time"),
    msg_file!("std_msgs", "Header"),
    msg_file!("geometry_msgs", "Point"),
    msg_file!("geometry_msgs", "Quaternion"),
    msg_file!("geometry_msgs", "Pose"),
    msg_file!("geometry_msgs", "PoseWithCovariance"),
    msg_file!("geometry_msgs", "PoseWithCovarianceStamped"),
    msg_file!("geometry_msgs", "PoseStamped"),
    msg_file!("geometry_msgs", "PointStamped"),
    msg_file!("geometry_msgs", "Vector3"),
    msg_file!("geometry_msgs", "Transform"),
    msg_file!("geometry_msgs", "TransformStamped"),
    msg_file!("geometry_msgs", "Twist"),
    msg_file!("geometry_msgs", "TwistWithCovariance"),
    msg_file!("sensor_msgs", "LaserScan"),
    msg_file!("sensor_msgs", "JointState"),
    msg_file!("nav_msgs", "Odometry"),
    msg_file!("tf2_msgs", "TFMessage"),
    // posefix's own type: the message file of the ament package ros2/posefix_msgs itself, so
    // that the type a ROS 2 workspace builds and the definition in posefix's logs are one text
    (
        ALIGNMENT,
        include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/ros2/posefix_msgs/msg/Alignment.msg"
        )),
    ),
    msg_file!("builtin_interfaces", "Duration"),
    msg_file!("std_msgs", "ColorRGBA"),
    msg_file!("visualization_msgs", "Marker"),
    msg_file!("visualization_msgs", "MarkerArray"),
];

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
];

/// Names of all types this module has a definition for, as `pkg/msg/Type`.
pub fn known_types() -> impl Iterator<Item = &'static str> {
    MSG_FILES.iter().map(|(name, _)| *name)
}

/// `pkg/Type` or `pkg/msg/Type` → `pkg/msg/Type`; anything else is returned unchanged.
pub fn normalize_type_name(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, ty] => format!("{pkg}/msg/{ty}"),
        _ => name.to_string(),
    }
}

/// `pkg/msg/Type` or `pkg/Type` → `pkg/Type` (the spelling used in fields and `MSG:` lines).
fn short_type_name(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

/// The embedded `.msg` text of one type (either spelling), without dependencies.
pub fn msg_text(type_name: &str) -> Option<&'static str> {
    let full = normalize_type_name(type_name);
    MSG_FILES
        .iter()
        .find(|(name, _)| *name == full)
        .map(|(_, text)| *text)
}

/// The complete `ros2msg` definition of a type, as rosbag2 writes it into MCAP Schema records:
/// the root type's text, then for each dependency (transitively, each once) a newline, a line of
/// 80 `=`, a line `MSG: pkg/Type` and that type's text.
///
/// Dependencies are visited depth first; the direct dependencies of each type are taken in
/// sorted order of their `pkg/Type` name, which is what rosbag2 does (it keeps them in a
/// `std::set`). Returns `None` if the type or one of its dependencies is unknown.
pub fn definition(type_name: &str) -> Option<String> {
    let root = short_type_name(type_name);
    let mut out = String::new();
    let mut seen = HashSet::from([root.clone()]);
    append_definition(&root, &mut out, &mut seen)?;
    Some(out)
}

fn append_definition(short: &str, out: &mut String, seen: &mut HashSet<String>) -> Option<()> {
    let text = msg_text(short)?;
    if !out.is_empty() {
        out.push('\n');
        out.push_str(&"=".repeat(80));
        out.push_str("\nMSG: ");
        out.push_str(short);
        out.push('\n');
    }
    out.push_str(text);
    let package = short.split('/').next().unwrap_or_default();
    for dep in dependencies(text, package) {
        if seen.insert(dep.clone()) {
            append_definition(&dep, out, seen)?;
        }
    }
    Some(())
}

/// Non-primitive field types of one `.msg` text as sorted, de-duplicated `pkg/Type` names.
fn dependencies(text: &str, package: &str) -> Vec<String> {
    let mut deps: Vec<String> = parse_fields(text)
        .into_iter()
        .map(|(ty, _)| base_type(&ty).to_string())
        .filter(|base| !PRIMITIVES.contains(&base.as_str()))
        .map(|base| {
            if base.contains('/') {
                base
            } else {
                format!("{package}/{base}")
            }
        })
        .collect();
    deps.sort();
    deps.dedup();
    deps
}

/// `geometry_msgs/Point[3]` → `geometry_msgs/Point`; `string<=10` → `string`.
fn base_type(ty: &str) -> &str {
    let end = ty.find(['[', '<']).unwrap_or(ty.len());
    &ty[..end]
}

/// The fields of the root (first) section of a `ros2msg` definition, as (type, name) pairs.
///
/// Comments, blank lines and constants (`TYPE NAME=VALUE`) are skipped, default values are
/// dropped and `pkg/msg/Type` is normalised to `pkg/Type`. Bare same-package types are left
/// bare (the caller knows the package).
pub fn fields_of_root(schema_text: &str) -> Vec<(String, String)> {
    let root = schema_text
        .split('\n')
        .take_while(|line| !is_separator(line))
        .collect::<Vec<_>>()
        .join("\n");
    parse_fields(&root)
}

fn is_separator(line: &str) -> bool {
    let line = line.trim();
    line.len() >= 3 && line.chars().all(|c| c == '=')
}

fn parse_fields(text: &str) -> Vec<(String, String)> {
    let mut fields = Vec::new();
    for line in text.lines() {
        let line = match line.find('#') {
            Some(i) => &line[..i],
            None => line,
        };
        let mut words = line.split_whitespace();
        let (Some(ty), Some(name)) = (words.next(), words.next()) else {
            continue;
        };
        // Constants: `uint8 A=1` or `uint8 A = 1`.
        if name.contains('=') || words.next().is_some_and(|w| w.starts_with('=')) {
            continue;
        }
        fields.push((short_type_name_in_field(ty), name.to_string()));
    }
    fields
}

/// Normalises `pkg/msg/Type[]` to `pkg/Type[]`, keeping any array suffix.
fn short_type_name_in_field(ty: &str) -> String {
    let base = base_type(ty);
    format!("{}{}", short_type_name(base), &ty[base.len()..])
}

/// Checks that `schema_text` (an input's definition of `type_name`) has the same root fields as
/// ours: same types, names and order. Same-package bare types and `pkg/Type` / `pkg/msg/Type`
/// spellings are all accepted. The error names the first difference.
pub fn check_standard(type_name: &str, schema_text: &str) -> Result<(), String> {
    check_standard_from(type_name, schema_text, &[])
}

/// Fields of `posefix_msgs/msg/Alignment` before `inliers` and `outliers` were appended to it:
/// logs of an older posefix have this definition, and are still read (the two counts as 0).
pub const ALIGNMENT_FIELDS_BEFORE_COUNTS: usize = 11;

/// Fields of `posefix_msgs/msg/Alignment` before `landmarks` was appended to it (after
/// `outliers`): logs of an older posefix have this definition, and are still read (without
/// the landmarks).
pub const ALIGNMENT_FIELDS_BEFORE_LANDMARKS: usize = 13;

/// The older definitions of `posefix_msgs/msg/Alignment` still read, by their field counts.
pub const ALIGNMENT_OLDER_FIELDS: &[usize] = &[
    ALIGNMENT_FIELDS_BEFORE_COUNTS,
    ALIGNMENT_FIELDS_BEFORE_LANDMARKS,
];

/// [`check_standard`], accepting besides ours a definition of exactly the first `n` of its
/// fields for any `n` of `older_fields`: an older definition that fields were appended to
/// since.
pub fn check_standard_or_older(
    type_name: &str,
    schema_text: &str,
    older_fields: &[usize],
) -> Result<(), String> {
    check_standard_from(type_name, schema_text, older_fields)
}

fn check_standard_from(
    type_name: &str,
    schema_text: &str,
    older_fields: &[usize],
) -> Result<(), String> {
    let full = normalize_type_name(type_name);
    let ours = msg_text(&full).ok_or_else(|| format!("no standard definition known for {full}"))?;
    let package = full.split('/').next().unwrap_or_default();
    let qualify = |fields: Vec<(String, String)>| -> Vec<(String, String)> {
        fields
            .into_iter()
            .map(|(ty, name)| (qualify_type(&ty, package), name))
            .collect()
    };
    let mut expected = qualify(parse_fields(ours));
    let found = qualify(fields_of_root(schema_text));
    if let Some(&n) = older_fields
        .iter()
        .find(|&&n| found.len() == n && n < expected.len())
    {
        expected.truncate(n);
    }
    for (i, exp) in expected.iter().enumerate() {
        match found.get(i) {
            Some(f) if f == exp => {}
            Some(f) => {
                return Err(format!(
                    "{full}: expected `{} {}` at field {}, found `{} {}`",
                    exp.0,
                    exp.1,
                    i + 1,
                    f.0,
                    f.1
                ))
            }
            None => {
                return Err(format!(
                    "{full}: expected `{} {}` at field {}, found end of definition ({} fields)",
                    exp.0,
                    exp.1,
                    i + 1,
                    found.len()
                ))
            }
        }
    }
    if let Some(extra) = found.get(expected.len()) {
        return Err(format!(
            "{full}: expected {} fields, found extra field `{} {}` at field {}",
            expected.len(),
            extra.0,
            extra.1,
            expected.len() + 1
        ));
    }
    Ok(())
}

/// Bare non-primitive types get the package prefix: `Pose[]` → `geometry_msgs/Pose[]`.
fn qualify_type(ty: &str, package: &str) -> String {
    let base = base_type(ty);
    if base.contains('/') || PRIMITIVES.contains(&base) {
        ty.to_string()
    } else {
        format!("{package}/{ty}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sep(name: &str) -> String {
        format!("\n{}\nMSG: {name}\n", "=".repeat(80))
    }

    /// Splits a full definition into (name, text) sections the way Foxglove's parser does: on
    /// lines of `=`, reading the `MSG: ` line of each later section.
    fn sections(full: &str) -> Vec<(String, String)> {
        let mut out = vec![(String::from("<root>"), String::new())];
        let mut lines = full.split('\n').peekable();
        while let Some(line) = lines.next() {
            if is_separator(line) {
                let msg = lines.next().expect("MSG line after separator");
                let name = msg.strip_prefix("MSG: ").expect("MSG: prefix");
                out.push((name.to_string(), String::new()));
            } else {
                let text = &mut out.last_mut().unwrap().1;
                text.push_str(line);
                text.push('\n');
            }
        }
        out
    }

    #[test]
    fn every_embedded_file_is_found_and_resolves() {
        for name in known_types() {
            let full = definition(name).unwrap_or_else(|| panic!("{name} does not resolve"));
            assert!(full.starts_with(msg_text(name).unwrap()));
            assert!(
                !full.contains("/msg/"),
                "{name}: MSG lines must not spell /msg/"
            );
        }
        assert_eq!(definition("sensor_msgs/LaserScan"), definition(LASER_SCAN));
        assert!(definition("sensor_msgs/msg/Nope").is_none());
    }

    #[test]
    fn laser_scan_definition_has_header_and_time_once() {
        let full = definition(LASER_SCAN).unwrap();
        let expected = format!(
            "{}{}{}{}{}",
            msg_text(LASER_SCAN).unwrap(),
            sep("std_msgs/Header"),
            msg_text(HEADER).unwrap(),
            sep("builtin_interfaces/Time"),
            msg_text(TIME).unwrap()
        );
        assert_eq!(full, expected);
        assert_eq!(full.matches("MSG: ").count(), 2);
        assert!(full.contains(&format!(
            "float32[] intensities\n\n{}\nMSG: std_msgs/Header\n",
            "=".repeat(80)
        )));
        let names: Vec<_> = sections(&full).into_iter().map(|(n, _)| n).collect();
        assert_eq!(
            names,
            ["<root>", "std_msgs/Header", "builtin_interfaces/Time"]
        );
    }

    #[test]
    fn odometry_definition_includes_every_nested_type_once() {
        let full = definition(ODOMETRY).unwrap();
        let names: Vec<_> = sections(&full).into_iter().map(|(n, _)| n).collect();
        assert_eq!(
            names,
            [
                "<root>",
                "geometry_msgs/PoseWithCovariance",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion",
                "geometry_msgs/TwistWithCovariance",
                "geometry_msgs/Twist",
                "geometry_msgs/Vector3",
                "std_msgs/Header",
                "builtin_interfaces/Time",
            ]
        );
        for (name, text) in sections(&full).into_iter().skip(1) {
            assert_eq!(
                text.trim_end(),
                msg_text(&name).unwrap().trim_end(),
                "{name}"
            );
        }
    }

    #[test]
    fn tf_message_definition() {
        let names: Vec<_> = sections(&definition(TF_MESSAGE).unwrap())
            .into_iter()
            .map(|(n, _)| n)
            .collect();
        assert_eq!(
            names,
            [
                "<root>",
                "geometry_msgs/TransformStamped",
                "geometry_msgs/Transform",
                "geometry_msgs/Quaternion",
                "geometry_msgs/Vector3",
                "std_msgs/Header",
                "builtin_interfaces/Time",
            ]
        );
    }

    #[test]
    fn fields_of_root_skips_comments_constants_defaults() {
        let text = "# c\n\nuint8 A=1\nint32 B = 2 # x\nfloat64 w 1\ngeometry_msgs/msg/Pose[] poses  # p\nstring<=5 s\n\
                    ================================================================================\nMSG: x/Y\nint8 hidden\n";
        assert_eq!(
            fields_of_root(text),
            [
                ("float64".to_string(), "w".to_string()),
                ("geometry_msgs/Pose[]".to_string(), "poses".to_string()),
                ("string<=5".to_string(), "s".to_string()),
            ]
        );
        let alignment: Vec<_> = fields_of_root(msg_text(ALIGNMENT).unwrap());
        assert_eq!(alignment.len(), 14);
        assert_eq!(alignment[0], ("std_msgs/Header".into(), "header".into()));
        assert_eq!(alignment[12], ("uint32".into(), "outliers".into()));
        assert_eq!(alignment[13], ("int32[]".into(), "landmarks".into()));
        // the status constants, with their comments, are not fields
        let text = msg_text(ALIGNMENT).unwrap();
        for (name, code) in [
            ("STATUS_PREDICTED", 3),
            ("STATUS_LOST", 4),
            ("STATUS_RELOCALIZED", 5),
        ] {
            assert!(text.contains(&format!("uint8 {name}={code}\n")), "{name}");
        }
    }

    #[test]
    fn the_older_alignment_definitions_are_still_accepted() {
        let ours = definition(ALIGNMENT).unwrap();
        let without = |names: &[&str]| {
            ours.lines()
                .filter(|l| !names.iter().any(|n| l.contains(n)))
                .collect::<Vec<_>>()
                .join("\n")
        };
        let before_landmarks = without(&["landmarks"]);
        let older = without(&["inliers", "outliers", "landmarks"]);
        let older_fields = ALIGNMENT_OLDER_FIELDS;
        assert_eq!(fields_of_root(&older).len(), ALIGNMENT_FIELDS_BEFORE_COUNTS);
        assert_eq!(
            fields_of_root(&before_landmarks).len(),
            ALIGNMENT_FIELDS_BEFORE_LANDMARKS
        );
        check_standard_or_older(ALIGNMENT, &ours, older_fields).unwrap();
        check_standard_or_older(ALIGNMENT, &older, older_fields).unwrap();
        check_standard_or_older(ALIGNMENT, &before_landmarks, older_fields).unwrap();
        // only with the allowance, and only those exact prefixes
        assert!(check_standard(ALIGNMENT, &older).is_err());
        assert!(check_standard(ALIGNMENT, &before_landmarks).is_err());
        let cut = older.replace("float64 residual_rms\n", "");
        let err = check_standard_or_older(ALIGNMENT, &cut, older_fields).unwrap_err();
        assert!(err.contains("residual_rms"), "{err}");
        let one_more = older.replace(
            "float64 residual_rms\n",
            "float64 residual_rms\nuint32 inliers\n",
        );
        assert_eq!(
            fields_of_root(&one_more).len(),
            ALIGNMENT_FIELDS_BEFORE_COUNTS + 1
        );
        assert!(check_standard_or_older(ALIGNMENT, &one_more, older_fields).is_err());
        // the landmarks with another type are not the older definition
        let retyped = ours.replace("int32[] landmarks", "uint32[] landmarks");
        let err = check_standard_or_older(ALIGNMENT, &retyped, older_fields).unwrap_err();
        assert!(err.contains("landmarks"), "{err}");
    }

    #[test]
    fn check_standard_accepts_ours_and_msg_spelling() {
        for name in known_types() {
            check_standard(name, &definition(name).unwrap()).unwrap();
        }
        let spelled = definition(LASER_SCAN)
            .unwrap()
            .replace("std_msgs/Header header", "std_msgs/msg/Header header");
        check_standard("sensor_msgs/LaserScan", &spelled).unwrap();
        let qualified = msg_text(ODOMETRY)
            .unwrap()
            .replace("geometry_msgs/", "geometry_msgs/msg/");
        check_standard(ODOMETRY, &qualified).unwrap();
        // Same-package types spelled fully qualified are the same type.
        check_standard(
            POSE_STAMPED,
            "std_msgs/Header header\ngeometry_msgs/msg/Pose pose\n",
        )
        .unwrap();
    }

    #[test]
    fn check_standard_rejects_changes() {
        let ours = msg_text(LASER_SCAN).unwrap();
        let added = format!("{ours}float32 extra\n");
        let err = check_standard(LASER_SCAN, &added).unwrap_err();
        assert!(err.contains("extra"), "{err}");
        let reordered = ours.replace(
            "float32 range_min\nfloat32 range_max",
            "float32 range_max\nfloat32 range_min",
        );
        let err = check_standard(LASER_SCAN, &reordered).unwrap_err();
        assert!(
            err.contains("expected `float32 range_min` at field 7, found `float32 range_max`"),
            "{err}"
        );
        let retyped = ours.replace("float32[] ranges", "float64[] ranges");
        assert!(check_standard(LASER_SCAN, &retyped).is_err());
        let short = ours.replace("float32[] intensities\n", "");
        let err = check_standard(LASER_SCAN, &short).unwrap_err();
        assert!(err.contains("end of definition"), "{err}");
        assert!(check_standard("foo_msgs/msg/Bar", "int8 a").is_err());
    }

    #[test]
    fn type_name_spellings() {
        assert_eq!(normalize_type_name("sensor_msgs/LaserScan"), LASER_SCAN);
        assert_eq!(normalize_type_name(LASER_SCAN), LASER_SCAN);
        assert_eq!(short_type_name(LASER_SCAN), "sensor_msgs/LaserScan");
    }
}
