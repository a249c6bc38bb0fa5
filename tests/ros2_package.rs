//! The ament package `ros2/posefix_msgs`, checked without a ROS 2 installation: its message
//! files are the definitions posefix embeds and writes into its output (one text, no drift), it
//! defines every posefix_msgs type posefix writes, its field and constant names are valid to
//! rosidl, package.xml is well-formed format-3 XML with what an interface package needs, and
//! CMakeLists.txt generates every message with its dependencies. Building it takes colcon and
//! a sourced ROS 2 (see README.md); the XML is parsed by Python's standard library, so the
//! package.xml test skips without python3 (CI sets POSEFIX_REQUIRE_PYTHON=1).

mod support;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use support::{posefix_ok, s, scratch};

fn package() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("ros2/posefix_msgs")
}

/// The package's message files: (type `posefix_msgs/msg/X`, text).
fn msg_files() -> Vec<(String, String)> {
    let mut files: Vec<(String, String)> = std::fs::read_dir(package().join("msg"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "msg"))
        .map(|p| {
            let stem = p.file_stem().unwrap().to_string_lossy().into_owned();
            (
                format!("posefix_msgs/msg/{stem}"),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    files.sort();
    files
}

/// The field lines of a `.msg` text: (type, name), constants and comments left out.
fn fields(text: &str) -> Vec<(String, String)> {
    text.lines()
        .map(|l| l.split('#').next().unwrap().trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .map(|l| {
            let mut parts = l.split_whitespace();
            (
                parts.next().unwrap().to_owned(),
                parts.next().unwrap().to_owned(),
            )
        })
        .collect()
}

/// The packages other than posefix_msgs whose types the message files use.
fn dependencies() -> BTreeSet<String> {
    msg_files()
        .iter()
        .flat_map(|(_, text)| fields(text))
        .filter_map(|(ty, _)| {
            let base = ty.split('[').next().unwrap().to_owned();
            base.split_once('/').map(|(pkg, _)| pkg.to_owned())
        })
        .filter(|pkg| pkg != "posefix_msgs")
        .collect()
}

#[test]
fn the_package_messages_are_the_definitions_posefix_embeds_and_writes() {
    let files = msg_files();
    let ours: BTreeSet<&str> = posefix::codec::ros2::known_types()
        .filter(|t| t.starts_with("posefix_msgs/"))
        .collect();
    assert_eq!(
        files
            .iter()
            .map(|(t, _)| t.as_str())
            .collect::<BTreeSet<_>>(),
        ours,
        "the package defines exactly the posefix_msgs types posefix knows"
    );
    for (ty, text) in &files {
        assert_eq!(
            posefix::codec::ros2::msg_text(ty),
            Some(text.as_str()),
            "{ty}: the embedded text is the package's file"
        );
    }

    // and an output's Schema record of /posefix/alignment holds that text, then its dependencies
    let dir = scratch("ros2_package", "schema");
    let (input, output) = (dir.join("in.mcap"), dir.join("out.mcap"));
    posefix_ok(&["simulate", "--scans", "20", "-o", s(&input)]);
    posefix_ok(&["run", s(&input), "-o", s(&output), "-q"]);
    let bytes = std::fs::read(&output).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let channel = summary
        .channels
        .values()
        .find(|c| c.topic == "/posefix/alignment")
        .expect("an alignment channel");
    let schema = channel.schema.as_ref().unwrap();
    assert_eq!(schema.name, "posefix_msgs/msg/Alignment");
    assert_eq!(schema.encoding, "ros2msg");
    let data = std::str::from_utf8(&schema.data).unwrap();
    let own = &files
        .iter()
        .find(|(t, _)| t == "posefix_msgs/msg/Alignment")
        .unwrap()
        .1;
    assert!(
        data.starts_with(own.as_str()),
        "the schema starts with the package's msg file"
    );
    assert!(data.contains("\nMSG: std_msgs/Header\n"), "{data}");
}

#[test]
fn field_and_constant_names_are_valid_to_rosidl() {
    // rosidl_adapter's rules: field names lower case, letters, digits and single underscores,
    // not ending in one; constants upper case; types primitive or pkg/Type
    let primitive = [
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
        "uint32", "int64", "uint64", "string", "wstring",
    ];
    let field_name = |n: &str| {
        n.starts_with(|c: char| c.is_ascii_lowercase())
            && n.chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
            && !n.contains("__")
            && !n.ends_with('_')
    };
    for (ty, text) in msg_files() {
        let fields = fields(&text);
        assert!(!fields.is_empty(), "{ty} has fields");
        for (t, n) in &fields {
            let base = t.split('[').next().unwrap();
            assert!(
                primitive.contains(&base)
                    || base.split('/').count() == 2
                        && posefix::codec::ros2::msg_text(base).is_some(),
                "{ty}: type {t} of {n}"
            );
            assert!(field_name(n), "{ty}: field name {n}");
        }
        for l in text.lines().map(|l| l.split('#').next().unwrap().trim()) {
            if let Some((decl, value)) = l.split_once('=') {
                let mut parts = decl.split_whitespace();
                let (t, n) = (parts.next().unwrap(), parts.next().unwrap());
                assert!(primitive.contains(&t), "{ty}: constant type {t}");
                assert!(
                    n.starts_with(|c: char| c.is_ascii_uppercase())
                        && n.chars()
                            .all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_'),
                    "{ty}: constant name {n}"
                );
                assert!(value.trim().parse::<i64>().is_ok(), "{ty}: {n} = {value}");
            }
        }
    }
    assert_eq!(
        dependencies(),
        BTreeSet::from(["std_msgs".to_owned()]),
        "the packages the messages use"
    );
}

#[test]
fn cmakelists_generates_every_message_with_its_dependencies() {
    let text = std::fs::read_to_string(package().join("CMakeLists.txt")).unwrap();
    // the commands, comments left out and whitespace collapsed
    let code: String = text
        .lines()
        .map(|l| l.split('#').next().unwrap())
        .collect::<Vec<_>>()
        .join(" ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    for needed in [
        "cmake_minimum_required(VERSION",
        "project(posefix_msgs)",
        "find_package(ament_cmake REQUIRED)",
        "find_package(rosidl_default_generators REQUIRED)",
        "ament_export_dependencies(rosidl_default_runtime)",
        "ament_package()",
    ] {
        assert!(code.contains(needed), "CMakeLists.txt: {needed}");
    }
    let generate = code
        .split("rosidl_generate_interfaces(")
        .nth(1)
        .expect("rosidl_generate_interfaces")
        .split(')')
        .next()
        .unwrap();
    let (files, deps) = generate.split_once("DEPENDENCIES").expect("DEPENDENCIES");
    let listed: BTreeSet<String> = files
        .split_whitespace()
        .skip(1) // ${PROJECT_NAME}
        .map(|f| f.trim_matches('"').to_owned())
        .collect();
    let expected: BTreeSet<String> = msg_files()
        .iter()
        .map(|(t, _)| format!("msg/{}.msg", t.rsplit('/').next().unwrap()))
        .collect();
    assert_eq!(listed, expected, "every message file, and only those");
    assert!(generate.trim_start().starts_with("${PROJECT_NAME}"));
    let deps: BTreeSet<String> = deps.split_whitespace().map(str::to_owned).collect();
    assert_eq!(deps, dependencies(), "DEPENDENCIES");
    for dep in &deps {
        assert!(
            code.contains(&format!("find_package({dep} REQUIRED)")),
            "find_package({dep})"
        );
    }
}

#[test]
fn package_xml_is_a_format_3_interface_package() {
    if !support::python_imports(
        "xml.etree.ElementTree",
        "POSEFIX_REQUIRE_PYTHON",
        "install python3",
    ) {
        return;
    }
    // every element's tag, attributes and text, as JSON, from Python's XML parser
    let script = r#"
import json, sys, xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
def el(e):
    return {"tag": e.tag, "attrib": e.attrib, "text": (e.text or "").strip(),
            "children": [el(c) for c in e]}
print(json.dumps(el(root)))
"#;
    let xml = package().join("package.xml");
    let root = support::python_json(&["-c", script, s(&xml)]);
    assert_eq!(root["tag"], "package");
    assert_eq!(root["attrib"]["format"], "3");
    let children = root["children"].as_array().unwrap();
    let texts = |tag: &str| -> Vec<String> {
        children
            .iter()
            .filter(|c| c["tag"] == tag)
            .map(|c| c["text"].as_str().unwrap().to_owned())
            .collect()
    };
    assert_eq!(texts("name"), ["posefix_msgs"]);
    let version = &texts("version")[0];
    assert_eq!(version.split('.').count(), 3, "version {version}");
    assert!(version.split('.').all(|n| n.parse::<u32>().is_ok()));
    assert!(!texts("description")[0].is_empty());
    assert!(!texts("license").is_empty());
    let maintainer = children.iter().find(|c| c["tag"] == "maintainer").unwrap();
    assert!(maintainer["attrib"]["email"]
        .as_str()
        .is_some_and(|e| e.contains('@')));
    // format 3 wants name, version, description, maintainer, license first, in this order
    let order: Vec<&str> = children
        .iter()
        .map(|c| c["tag"].as_str().unwrap())
        .take(5)
        .collect();
    assert_eq!(
        order,
        ["name", "version", "description", "maintainer", "license"]
    );

    let buildtool = texts("buildtool_depend");
    assert!(buildtool.contains(&"ament_cmake".to_owned()));
    assert!(buildtool.contains(&"rosidl_default_generators".to_owned()));
    assert!(texts("exec_depend").contains(&"rosidl_default_runtime".to_owned()));
    assert_eq!(texts("member_of_group"), ["rosidl_interface_packages"]);
    for dep in dependencies() {
        let build = texts("depend").contains(&dep) || texts("build_depend").contains(&dep);
        let exec = texts("depend").contains(&dep) || texts("exec_depend").contains(&dep);
        assert!(build && exec, "{dep}: a build and exec dependency");
    }
    let export = children.iter().find(|c| c["tag"] == "export").unwrap();
    assert_eq!(export["children"][0]["tag"], "build_type");
    assert_eq!(export["children"][0]["text"], "ament_cmake");

    // the package's version is posefix's
    assert_eq!(version, env!("CARGO_PKG_VERSION"));
}
