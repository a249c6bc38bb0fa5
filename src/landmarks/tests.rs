//! The parsers and the JSON writer against literal maps, and [`super::from_path`] on files.

use super::*;

/// The content of the lecture's `robot_arena_landmarks.txt` (tabs, CRLF, no final newline).
const LECTURE: &str = "L C 1291.0\t1881.0\t55.0\r\nL C 482.0\t682.0\t55.0\r\nL C 1191.0\t747.0\t55.0\r\n\
                       L C 1693.0\t1043.0\t55.0\r\nL C 383.0\t1458.0\t55.0\r\nL C 1805.0\t190.0\t55.0";

fn lm(id: u32, x: f64, y: f64, diameter: f64) -> Landmark {
    Landmark { id, x, y, diameter }
}

fn at(e: &ParseError) -> (usize, usize) {
    (e.line, e.column)
}

#[test]
fn lecture_file_gives_six_landmarks_in_metres() {
    let m = parse_lecture(LECTURE, "robot_arena_landmarks.txt").unwrap();
    assert_eq!(m.frame_id, "map");
    assert_eq!(m.landmarks.len(), 6);
    assert_eq!(m.landmarks[0], lm(0, 1.291, 1.881, 0.055));
    assert_eq!(m.landmarks[5], lm(5, 1.805, 0.190, 0.055));
    assert_eq!(parse_auto(LECTURE, "x").unwrap(), m);
}

#[test]
fn lecture_errors() {
    let e = parse_lecture("L C 1 2 3\n\nL C 1291.0 1881.0\n", "lm.txt").unwrap_err();
    assert_eq!(at(&e), (3, 18), "{e}");
    assert!(
        e.message.contains("expected 5 fields") && e.message.contains("found 4"),
        "{e}"
    );
    let e = parse_lecture("L C 1 2 3 4\n", "lm.txt").unwrap_err();
    assert_eq!(at(&e), (1, 11), "{e}");
    let e = parse_lecture("L C 1 2x 3\n", "lm.txt").unwrap_err();
    assert_eq!(at(&e), (1, 7), "{e}");
    assert_eq!(e.to_string(), "lm.txt:1:7: expected y in mm, found \"2x\"");
    let e = parse_lecture("L X 1 2 3\n", "lm.txt").unwrap_err();
    assert_eq!(at(&e), (1, 3), "{e}");
    let e = parse_lecture("  P C 1 2 3\n", "lm.txt").unwrap_err();
    assert_eq!(at(&e), (1, 3), "{e}");
    let e = parse_lecture("L C 1 2 -3\n", "lm.txt").unwrap_err();
    assert_eq!(at(&e), (1, 9), "{e}");
    assert!(e.message.contains("diameter >= 0"), "{e}");
    let e = parse_lecture("L C nan 2 3\n", "lm.txt").unwrap_err();
    assert_eq!(at(&e), (1, 5), "{e}");
    let e = parse_lecture("# nothing\n\n", "lm.txt").unwrap_err();
    assert_eq!(
        e.to_string(),
        "lm.txt: expected at least one landmark, found none"
    );
}

#[test]
fn json_with_defaults() {
    let text =
        r#"{"landmarks": [{"x": 1, "y": 2}, {"id": 7, "x": -0.5, "y": 3.25, "diameter": 0.1}]}"#;
    let m = parse_json(text, "lm.json").unwrap();
    assert_eq!(m.frame_id, "map");
    assert_eq!(
        m.landmarks,
        vec![lm(0, 1.0, 2.0, 0.0), lm(7, -0.5, 3.25, 0.1)]
    );
    let m = parse_auto(
        "\n  {\"frame_id\": \"world\", \"landmarks\": [{\"x\": 1, \"y\": 2}]}",
        "s",
    )
    .unwrap();
    assert_eq!(m.frame_id, "world");
}

#[test]
fn json_errors_keep_line_and_column() {
    let text = "{\n  \"landmarks\": [\n    {\"id\": 0, \"x\": 1, \"y\": 2},\n    {\"id\": 1, \"y\": 2}\n  ]\n}\n";
    let e = parse_json(text, "lm.json").unwrap_err();
    assert_eq!(e.line, 4, "{e}");
    assert!(e.message.contains("missing field `x`"), "{e}");
    assert!(!e.message.contains("at line"), "{e}");
    assert_eq!(
        e.to_string(),
        format!(
            "lm.json:4:{}: invalid landmark JSON: missing field `x`",
            e.column
        )
    );

    let text = "{\"landmarks\": [\n{\"x\": 1, \"y\": 2, \"z\": 3}]}";
    let e = parse_json(text, "lm.json").unwrap_err();
    assert_eq!(e.line, 2, "{e}");
    assert!(e.message.contains("unknown field `z`"), "{e}");

    let text = "{\"landmarks\": [{\"x\": 1, \"y\": 2}], \"units\": \"m\"}";
    let e = parse_json(text, "lm.json").unwrap_err();
    assert!(e.message.contains("unknown field `units`"), "{e}");

    let text = "{\"landmarks\": [\n{\"x\": 1, \"y\": \"2\"}]}";
    let e = parse_json(text, "lm.json").unwrap_err();
    assert_eq!(e.line, 2, "{e}");
    assert!(e.message.contains("expected f64"), "{e}");

    let text = "{\"landmarks\": [\n  {\"id\": 3, \"x\": 1, \"y\": 2},\n  {\"id\": 3, \"x\": 5, \"y\": 6}\n]}";
    let e = parse_json(text, "lm.json").unwrap_err();
    assert_eq!(e.line, 3, "{e}");
    assert!(e.message.contains("duplicate id 3"), "{e}");

    let text = "{\"landmarks\": [\n  {\"x\": 1, \"y\": 2, \"diameter\": -1}\n]}";
    let e = parse_json(text, "lm.json").unwrap_err();
    assert_eq!(e.line, 2, "{e}");
    assert!(e.message.contains("diameter >= 0"), "{e}");

    let e = parse_json("{\"landmarks\": []}", "lm.json").unwrap_err();
    assert!(e.message.contains("at least one landmark"), "{e}");
    let e = parse_json(
        "{\"frame_id\": \"\", \"landmarks\": [{\"x\": 1, \"y\": 2}]}",
        "lm.json",
    )
    .unwrap_err();
    assert!(e.message.contains("non-empty frame_id"), "{e}");
}

#[test]
fn csv_any_column_order() {
    let text = "# my map\n\ny, x ,diameter,id\n1.881,1.291,0.055,4\n\n# second\n2,1,,\n";
    let m = parse_csv(text, "lm.csv").unwrap();
    assert_eq!(
        m.landmarks,
        vec![lm(4, 1.291, 1.881, 0.055), lm(1, 1.0, 2.0, 0.0)]
    );
    let m = parse_auto("x,y\n1,2\r\n3,4\r\n", "s").unwrap();
    assert_eq!(
        m.landmarks,
        vec![lm(0, 1.0, 2.0, 0.0), lm(1, 3.0, 4.0, 0.0)]
    );
}

/// What a spreadsheet exports (Excel's "CSV UTF-8", LibreOffice with "quote all text cells"):
/// a byte-order mark, quoted fields, CRLF line ends.
#[test]
fn csv_as_a_spreadsheet_exports_it() {
    let text = "\u{feff}\"id\",\"x\",\"y\",\"diameter\"\r\n\"4\",\"1.291\",\"1.881\",\"0.055\"\r\n1,2.5,\" 3 \",\r\n\r\n";
    let m = parse_csv(text, "lm.csv").unwrap();
    assert_eq!(
        m.landmarks,
        vec![lm(4, 1.291, 1.881, 0.055), lm(1, 2.5, 3.0, 0.0)]
    );
    // by content too (no extension), and a comma or quote inside a quoted field does not split
    let text = "\u{feff}x,y,id\r\n1,2,0\r\n";
    assert_eq!(
        parse_auto(text, "s").unwrap().landmarks,
        vec![lm(0, 1.0, 2.0, 0.0)]
    );
    let e = parse_csv("\u{feff}x,y\r\n\"1,5\",2\r\n", "lm.csv").unwrap_err();
    assert_eq!(
        e.to_string(),
        "lm.csv:2:1: expected x in metres, found \"1,5\""
    );
    // errors still name the line and the column, after quoted fields and CRLF
    let e = parse_csv("\"x\",\"y\"\r\n\"1\",\"2\"\r\n\"3\",\"abc\"\r\n", "lm.csv").unwrap_err();
    assert_eq!(at(&e), (3, 5), "{e}");
    assert!(e.message.contains("\"abc\""), "{e}");
    let e = parse_csv("# map\r\n\r\nx,y\r\n1\r\n", "lm.csv").unwrap_err();
    assert_eq!(at(&e), (4, 2), "{e}");
}

#[test]
fn json_with_a_byte_order_mark_and_crlf() {
    let text = "\u{feff}{\r\n  \"landmarks\": [{\"id\": 2, \"x\": 1, \"y\": 2}]\r\n}\r\n";
    assert_eq!(
        parse_json(text, "lm.json").unwrap().landmarks,
        vec![lm(2, 1.0, 2.0, 0.0)]
    );
    assert_eq!(
        parse_auto(text, "s").unwrap().landmarks,
        vec![lm(2, 1.0, 2.0, 0.0)]
    );
    let e = parse_json("\u{feff}{\"landmarks\": [{\"x\": \"a\"}]}", "lm.json").unwrap_err();
    assert_eq!(e.line, 1, "{e}");
}

#[test]
fn csv_errors() {
    let e = parse_csv("id,x,y\n0,1.0,2.0\n1, 1.5a,2\n", "lm.csv").unwrap_err();
    assert_eq!(
        e.to_string(),
        "lm.csv:3:4: expected x in metres, found \"1.5a\""
    );
    let e = parse_csv("id,x,y\n0,1.0\n", "lm.csv").unwrap_err();
    assert_eq!(at(&e), (2, 6), "{e}");
    assert!(
        e.message.contains("expected 3") && e.message.contains("found 2"),
        "{e}"
    );
    let e = parse_csv("id,x,y\n0,1.0,2,9\n", "lm.csv").unwrap_err();
    assert_eq!(at(&e), (2, 9), "{e}");
    let e = parse_csv("id,x,z\n", "lm.csv").unwrap_err();
    assert_eq!(at(&e), (1, 6), "{e}");
    let e = parse_csv("id,x\n", "lm.csv").unwrap_err();
    assert!(e.message.contains("no column \"y\""), "{e}");
    let e = parse_csv("x,y,id\n1,2,5\n3,4,5\n", "lm.csv").unwrap_err();
    assert_eq!(at(&e), (3, 5), "{e}");
    assert!(e.message.contains("duplicate id 5"), "{e}");
    let e = parse_csv("x,y,id\n1,2,-1\n", "lm.csv").unwrap_err();
    assert_eq!(at(&e), (2, 5), "{e}");
    let e = parse_csv("x,y,diameter\n1,2,-0.1\n", "lm.csv").unwrap_err();
    assert_eq!(at(&e), (2, 5), "{e}");
    let e = parse_csv("x,y\n", "lm.csv").unwrap_err();
    assert!(e.message.contains("at least one landmark"), "{e}");
    let e = parse_csv("", "lm.csv").unwrap_err();
    assert_eq!(e.line, 0, "{e}");
}

#[test]
fn to_json_round_trips_and_is_stable() {
    let m = LandmarkMap {
        frame_id: "map \"a\"".to_string(),
        landmarks: vec![
            lm(0, 1.291, 1.881, 0.055),
            lm(9, -0.1, 1e-7, 0.0),
            lm(2, 1.0 / 3.0, 12345.678, 0.5),
        ],
    };
    let j = to_json(&m);
    assert_eq!(j, to_json(&m.clone()));
    let back = parse_json(&j, "landmarks.json").unwrap();
    assert_eq!(back, m);
    assert_eq!(to_json(&back), j);
    assert_eq!(parse_auto(&j, "s").unwrap(), m);
    let lecture = parse_lecture(LECTURE, "l").unwrap();
    let j = to_json(&lecture);
    assert!(j.starts_with("{\n  \"frame_id\": \"map\",\n  \"landmarks\": [\n    {\"id\": 0, \"x\": 1.291, \"y\": 1.881, \"diameter\": 0.055},\n"), "{j}");
    assert!(j.ends_with("\n  ]\n}\n"), "{j}");
    assert_eq!(parse_json(&j, "l").unwrap(), lecture);
}

#[test]
fn from_path_picks_by_extension_and_names_the_path() {
    let dir = std::env::temp_dir().join(format!("posefix-landmarks-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("map.csv");
    std::fs::write(&csv, "x,y\n1,2\n").unwrap();
    assert_eq!(
        from_path(&csv).unwrap().landmarks,
        vec![lm(0, 1.0, 2.0, 0.0)]
    );
    let txt = dir.join("map.txt");
    std::fs::write(&txt, "x,y\n1,2\n").unwrap();
    let e = from_path(&txt).unwrap_err();
    assert!(
        matches!(&e, LandmarksError::Parse(p) if p.source == txt.display().to_string() && p.line == 1),
        "{e}"
    );
    let other = dir.join("map.landmarks");
    std::fs::write(&other, LECTURE).unwrap();
    assert_eq!(from_path(&other).unwrap().landmarks.len(), 6);
    let missing = dir.join("nope.json");
    let e = from_path(&missing).unwrap_err();
    assert!(matches!(e, LandmarksError::Io { .. }));
    assert!(e.to_string().contains("nope.json"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
