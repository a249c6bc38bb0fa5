//! The lecture's LEGO robot log (SLAM lectures, Claus Brenner): the parsers for its motor, scan
//! and reference files, reading the whole folder, and the lecture's constants in SI units.
//!
//! The files are in millimetres and milliseconds (see `shared/lego/README.md`); the constants
//! here are converted to metres and radians, with the lecture's value in the doc comment.
//! Everything is pure except [`LegoLog::read_dir`].

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use crate::error::ParseError;
use crate::landmarks::{end_column, fields, parse_finite, LandmarkMap};

/// Number of beams in a scan (the lecture's scanner gives 660 ranges).
pub const BEAM_COUNT: usize = 660;

/// Angle between neighbouring beams, rad: the lecture's `0.006135923151543` (= 2π / 1024).
pub const BEAM_ANGLE_INCREMENT: f64 = 0.006135923151543;

/// Index of the beam that would point straight ahead without the mounting offset (lecture: 330).
pub const BEAM_CENTER_INDEX: usize = 330;

/// Mounting offset of the scanner, rad: the lecture's `-0.06981317007977318` (= -4°), added to
/// every beam angle.
pub const BEAM_ANGLE_OFFSET: f64 = -0.06981317007977318;

/// Angle of beam 0 in the scanner frame (x forward, y left), rad:
/// `-330 * BEAM_ANGLE_INCREMENT + BEAM_ANGLE_OFFSET` ≈ -2.0946 rad.
pub const ANGLE_MIN: f64 = -(BEAM_CENTER_INDEX as f64) * BEAM_ANGLE_INCREMENT + BEAM_ANGLE_OFFSET;

/// Angle of beam `i` in the scanner frame, rad, computed exactly as the lecture does:
/// `(i - 330) * 0.006135923151543 - 0.06981317007977318`.
pub fn beam_angle(i: usize) -> f64 {
    (i as f64 - BEAM_CENTER_INDEX as f64) * BEAM_ANGLE_INCREMENT + BEAM_ANGLE_OFFSET
}

/// Travel of a wheel per encoder tick, mm (lecture: `ticks_to_mm = 0.349`). The NXT motors count
/// degrees, so this is the travel per degree of wheel rotation.
pub const MM_PER_TICK: f64 = 0.349;

/// Wheel radius, m, such that one degree of wheel rotation is 0.349 mm of travel:
/// `r = 0.349e-3 m / (π / 180)` = `0.349e-3 * 180 / π` ≈ 0.019996 m.
pub const WHEEL_RADIUS: f64 = MM_PER_TICK * 1e-3 * 180.0 / PI;

/// Distance between the wheels, m (lecture: `robot_width = 150.0` mm).
pub const WHEEL_BASE: f64 = 0.150;

/// Distance of the scanner ahead of the axle centre, m (lecture: `scanner_displacement = 30.0`
/// mm). The pose the lecture tracks is the scanner's.
pub const SCANNER_OFFSET: f64 = 0.030;

/// The lecture's LEGO robot: 0.349 mm of travel per encoder degree, 150 mm wheel base, scanner
/// 30 mm ahead of the axle.
pub const ROBOT: crate::core::odometry::DiffDrive = crate::core::odometry::DiffDrive {
    wheel_radius: WHEEL_RADIUS,
    wheel_base: WHEEL_BASE,
    scanner_offset: SCANNER_OFFSET,
};

/// The scanner's start pose `(x, y, heading)` in the map frame, m, m, rad (lecture:
/// `(1850.0, 1897.0, 213.0 / 180.0 * pi)` with lengths in mm; 213° = 3.717551306747922 rad).
pub const START_POSE: (f64, f64, f64) = (1.850, 1.897, 3.717551306747922);

/// Readings of this many millimetres or less are invalid (lecture: `minimum_valid_distance =
/// 20.0`).
pub const MIN_VALID_MM: i32 = 20;

/// Whether a range reading is valid (more than [`MIN_VALID_MM`]).
pub fn is_valid_range(mm: i32) -> bool {
    mm > MIN_VALID_MM
}

/// An `M` line: time and the wheels' absolute encoder counts (degrees).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MotorRecord {
    pub t_ms: i64,
    /// Field 2 of the line: the left wheel's absolute encoder count.
    pub left: i64,
    /// Field 6 of the line: the right wheel's absolute encoder count.
    pub right: i64,
}

/// An `S t n d0 .. d(n-1)` line: time and the ranges in mm (readings <= [`MIN_VALID_MM`] are
/// invalid).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScanRecord {
    pub t_ms: i64,
    pub ranges_mm: Vec<i32>,
}

/// A `P t x y` line: the robot's position from the external tracker, mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceRecord {
    pub t_ms: i64,
    pub x_mm: f64,
    pub y_mm: f64,
}

/// One line's fields, with what the messages need to point at a place.
struct Line<'a> {
    source: &'a str,
    lineno: usize,
    text: &'a str,
    fields: Vec<(usize, &'a str)>,
}

impl<'a> Line<'a> {
    fn err(&self, column: usize, message: String) -> ParseError {
        ParseError::new(self.source, self.lineno, column, message)
    }

    /// Checks the record letter and that there are at least `min` fields (`what` names them).
    fn expect(&self, letter: &str, kind: &str, min: usize, what: &str) -> Result<(), ParseError> {
        let (col, first) = self.fields[0];
        if first != letter {
            return Err(self.err(
                col,
                format!("expected a {kind} record \"{letter}\", found {first:?}"),
            ));
        }
        if self.fields.len() < min {
            return Err(self.err(
                end_column(self.text),
                format!(
                    "expected {min} fields \"{what}\", found {}",
                    self.fields.len()
                ),
            ));
        }
        Ok(())
    }

    fn int<T: std::str::FromStr>(&self, i: usize, what: &str) -> Result<T, ParseError> {
        let (col, tok) = self.fields[i];
        tok.parse()
            .map_err(|_| self.err(col, format!("expected {what}, found {tok:?}")))
    }

    fn float(&self, i: usize, what: &str) -> Result<f64, ParseError> {
        let (col, tok) = self.fields[i];
        parse_finite(tok).ok_or_else(|| self.err(col, format!("expected {what}, found {tok:?}")))
    }

    fn exactly(&self, n: usize, what: &str) -> Result<(), ParseError> {
        match self.fields.get(n) {
            Some(&(col, tok)) => Err(self.err(
                col,
                format!("expected {n} fields \"{what}\", found extra {tok:?}"),
            )),
            None => Ok(()),
        }
    }
}

/// The non-blank lines of `text`, split into fields.
fn lines<'a>(text: &'a str, source: &'a str) -> impl Iterator<Item = Line<'a>> {
    text.lines().enumerate().filter_map(move |(n, text)| {
        let fields = fields(text);
        (!fields.is_empty()).then_some(Line {
            source,
            lineno: n + 1,
            text,
            fields,
        })
    })
}

/// Parses `robot4_motors.txt`: `M t left f3 f4 f5 right f7 ...` lines (all fields integers, at
/// least 7). Blank lines are skipped.
pub fn parse_motors(text: &str, source: &str) -> Result<Vec<MotorRecord>, ParseError> {
    lines(text, source)
        .map(|l| {
            l.expect("M", "motor", 7, "M t left f3 f4 f5 right ...")?;
            for i in [3, 4, 5].into_iter().chain(7..l.fields.len()) {
                l.int::<i64>(i, &format!("an integer in field {i}"))?;
            }
            Ok(MotorRecord {
                t_ms: l.int(1, "a time in ms (integer)")?,
                left: l.int(2, "the left encoder count (integer)")?,
                right: l.int(6, "the right encoder count (integer)")?,
            })
        })
        .collect()
}

/// Parses `robot4_scan.txt`: `S t n d0 .. d(n-1)` lines, ranges as integer mm; `n` must equal
/// the number of values that follow. Blank lines are skipped.
pub fn parse_scans(text: &str, source: &str) -> Result<Vec<ScanRecord>, ParseError> {
    lines(text, source)
        .map(|l| {
            l.expect("S", "scan", 3, "S t n d0 ... d(n-1)")?;
            let t_ms = l.int(1, "a time in ms (integer)")?;
            let n: usize = l.int(2, "a range count (integer)")?;
            let found = l.fields.len() - 3;
            if found != n {
                let col = l
                    .fields
                    .get(3 + n)
                    .map_or_else(|| end_column(l.text), |f| f.0);
                return Err(l.err(
                    col,
                    format!("expected {n} ranges as the count says, found {found}"),
                ));
            }
            let ranges_mm = (3..l.fields.len())
                .map(|i| l.int::<i32>(i, "an integer range in mm"))
                .collect::<Result<_, _>>()?;
            Ok(ScanRecord { t_ms, ranges_mm })
        })
        .collect()
}

/// Parses `robot4_reference.txt`: `P t x y` lines (position in mm). Blank lines are skipped.
pub fn parse_reference(text: &str, source: &str) -> Result<Vec<ReferenceRecord>, ParseError> {
    lines(text, source)
        .map(|l| {
            l.expect("P", "reference position", 4, "P t x y")?;
            l.exactly(4, "P t x y")?;
            Ok(ReferenceRecord {
                t_ms: l.int(1, "a time in ms (integer)")?,
                x_mm: l.float(2, "x in mm")?,
                y_mm: l.float(3, "y in mm")?,
            })
        })
        .collect()
}

/// Reading the lecture's log folder failed.
#[derive(Debug, thiserror::Error)]
pub enum LegoError {
    #[error(
        "{}: missing {file}; the folder must contain {}",
        dir.display(),
        LegoLog::FILES.join(", ")
    )]
    Missing { dir: PathBuf, file: &'static str },
    #[error("cannot read {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    Parse(#[from] ParseError),
    #[error(
        "{}: the logs must have one record per step in each file (the lecture pairs them by index), \
         found {motors} motor, {scans} scan and {reference} reference records",
        dir.display()
    )]
    CountMismatch {
        dir: PathBuf,
        motors: usize,
        scans: usize,
        reference: usize,
    },
    #[error("{}: the logs contain no records", dir.display())]
    Empty { dir: PathBuf },
}

/// The whole lecture log: record `i` of each file belongs to step `i`.
#[derive(Debug, Clone, PartialEq)]
pub struct LegoLog {
    pub motors: Vec<MotorRecord>,
    pub scans: Vec<ScanRecord>,
    pub reference: Vec<ReferenceRecord>,
    pub landmarks: LandmarkMap,
}

impl LegoLog {
    /// The files [`LegoLog::read_dir`] reads.
    pub const FILES: [&'static str; 4] = [
        "robot4_motors.txt",
        "robot4_scan.txt",
        "robot4_reference.txt",
        "robot_arena_landmarks.txt",
    ];

    /// Reads the four files of the lecture's log from `dir` and checks that the motor, scan and
    /// reference logs have the same (non-zero) number of records.
    pub fn read_dir(dir: &Path) -> Result<LegoLog, LegoError> {
        let read = |file: &'static str| -> Result<(String, String), LegoError> {
            let path = dir.join(file);
            match std::fs::read_to_string(&path) {
                Ok(text) => Ok((text, path.display().to_string())),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(LegoError::Missing {
                    dir: dir.to_path_buf(),
                    file,
                }),
                Err(source) => Err(LegoError::Io { path, source }),
            }
        };
        let [m, s, r, l] = Self::FILES;
        let (text, src) = read(m)?;
        let motors = parse_motors(&text, &src)?;
        let (text, src) = read(s)?;
        let scans = parse_scans(&text, &src)?;
        let (text, src) = read(r)?;
        let reference = parse_reference(&text, &src)?;
        let (text, src) = read(l)?;
        let landmarks = crate::landmarks::parse_lecture(&text, &src)?;
        if motors.len() != scans.len() || motors.len() != reference.len() {
            return Err(LegoError::CountMismatch {
                dir: dir.to_path_buf(),
                motors: motors.len(),
                scans: scans.len(),
                reference: reference.len(),
            });
        }
        if motors.is_empty() {
            return Err(LegoError::Empty {
                dir: dir.to_path_buf(),
            });
        }
        Ok(LegoLog {
            motors,
            scans,
            reference,
            landmarks,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(e: &ParseError) -> (usize, usize) {
        (e.line, e.column)
    }

    #[test]
    fn constants() {
        assert!((beam_angle(0) - ANGLE_MIN).abs() < 1e-15);
        assert!((beam_angle(330) + 0.06981317007977318).abs() < 1e-18);
        assert!((ANGLE_MIN - (-330.0 * 0.006135923151543 - 0.06981317007977318)).abs() < 1e-15);
        // One degree of wheel rotation is 0.349 mm of travel.
        assert!((WHEEL_RADIUS * PI / 180.0 - 0.349e-3).abs() < 1e-15);
        assert!((START_POSE.2 - 213.0_f64.to_radians()).abs() < 1e-12);
        assert!(!is_valid_range(20) && is_valid_range(21));
    }

    #[test]
    fn motors() {
        let text = "M 204 20795 20795 3000 0 16067 16066 3000 0 0 0 6000 0\r\n\r\n\
                    M 524 20795 20794 3000 0 16070 16066 3000 0 0 0 6000 0\r\n";
        let m = parse_motors(text, "robot4_motors.txt").unwrap();
        assert_eq!(
            m,
            vec![
                MotorRecord {
                    t_ms: 204,
                    left: 20795,
                    right: 16067
                },
                MotorRecord {
                    t_ms: 524,
                    left: 20795,
                    right: 16070
                }
            ]
        );
        let e = parse_motors("M 1 2 3 4 5\n", "m.txt").unwrap_err();
        assert_eq!(at(&e), (1, 12), "{e}");
        assert!(
            e.message.contains("expected 7 fields") && e.message.contains("found 6"),
            "{e}"
        );
        let e = parse_motors("M 1 2 3 4 5 6\nS 1 2 3 4 5 6\n", "m.txt").unwrap_err();
        assert_eq!(
            e.to_string(),
            "m.txt:2:1: expected a motor record \"M\", found \"S\""
        );
        let e = parse_motors("M 1 2 3 4 5 6x\n", "m.txt").unwrap_err();
        assert_eq!(at(&e), (1, 13), "{e}");
        let e = parse_motors("M 1 2 3 4 5 6 7 8.5\n", "m.txt").unwrap_err();
        assert_eq!(at(&e), (1, 17), "{e}");
        assert_eq!(parse_motors("\n  \n", "m.txt").unwrap(), vec![]);
    }

    #[test]
    fn scans() {
        let s = parse_scans("S 315 3 189 0 20\n\nS 500 0\n", "s.txt").unwrap();
        assert_eq!(
            s,
            vec![
                ScanRecord {
                    t_ms: 315,
                    ranges_mm: vec![189, 0, 20]
                },
                ScanRecord {
                    t_ms: 500,
                    ranges_mm: vec![]
                }
            ]
        );
        let e = parse_scans("S 315 3 189 12a 20\n", "robot4_scan.txt").unwrap_err();
        assert_eq!(
            e.to_string(),
            "robot4_scan.txt:1:13: expected an integer range in mm, found \"12a\""
        );
        let e = parse_scans("S 315 3 189 12\n", "s.txt").unwrap_err();
        assert_eq!(at(&e), (1, 15), "{e}");
        assert!(
            e.message.contains("expected 3 ranges") && e.message.contains("found 2"),
            "{e}"
        );
        let e = parse_scans("S 315 1 189 12\n", "s.txt").unwrap_err();
        assert_eq!(at(&e), (1, 13), "{e}");
        let e = parse_scans("S 315 x 1\n", "s.txt").unwrap_err();
        assert_eq!(at(&e), (1, 7), "{e}");
        let e = parse_scans("S 315\n", "s.txt").unwrap_err();
        assert_eq!(at(&e), (1, 6), "{e}");
        let e = parse_scans("M 315 1 1\n", "s.txt").unwrap_err();
        assert_eq!(at(&e), (1, 1), "{e}");
    }

    #[test]
    fn reference() {
        let r = parse_reference("P 378 1850 1897\r\nP 494 1853.5 1897\r\n", "r.txt").unwrap();
        assert_eq!(
            r,
            vec![
                ReferenceRecord {
                    t_ms: 378,
                    x_mm: 1850.0,
                    y_mm: 1897.0
                },
                ReferenceRecord {
                    t_ms: 494,
                    x_mm: 1853.5,
                    y_mm: 1897.0
                }
            ]
        );
        let e = parse_reference("P 378 1850\n", "r.txt").unwrap_err();
        assert_eq!(at(&e), (1, 11), "{e}");
        let e = parse_reference("P 378 1850 1897 3\n", "r.txt").unwrap_err();
        assert_eq!(at(&e), (1, 17), "{e}");
        let e = parse_reference("P 37.8 1850 1897\n", "r.txt").unwrap_err();
        assert_eq!(at(&e), (1, 3), "{e}");
        let e = parse_reference("P 378 1850 y\n", "r.txt").unwrap_err();
        assert_eq!(e.to_string(), "r.txt:1:12: expected y in mm, found \"y\"");
    }

    #[test]
    fn read_dir_checks_files_and_counts() {
        let dir = std::env::temp_dir().join(format!("posefix-lego-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |f: &str, t: &str| std::fs::write(dir.join(f), t).unwrap();
        write("robot4_motors.txt", "M 1 0 0 0 0 0 0\nM 2 1 0 0 0 1 0\n");
        write("robot4_scan.txt", "S 1 2 100 200\nS 2 2 100 200\n");
        write("robot_arena_landmarks.txt", "L C 1000 2000 50\n");
        let e = LegoLog::read_dir(&dir).unwrap_err();
        assert!(
            matches!(
                e,
                LegoError::Missing {
                    file: "robot4_reference.txt",
                    ..
                }
            ),
            "{e}"
        );
        assert!(
            e.to_string()
                .contains("missing robot4_reference.txt; the folder must contain"),
            "{e}"
        );
        write("robot4_reference.txt", "P 1 1000 2000\n");
        let e = LegoLog::read_dir(&dir).unwrap_err();
        assert!(
            matches!(
                e,
                LegoError::CountMismatch {
                    motors: 2,
                    scans: 2,
                    reference: 1,
                    ..
                }
            ),
            "{e}"
        );
        write("robot4_reference.txt", "P 1 1000 2000\nP 2 1001 2000\n");
        let log = LegoLog::read_dir(&dir).unwrap();
        assert_eq!(log.motors.len(), 2);
        assert_eq!(log.landmarks.landmarks[0].x, 1.0);
        write("robot4_scan.txt", "S 1 2 100 200\nS 2 2 100 2x0\n");
        let e = LegoLog::read_dir(&dir).unwrap_err();
        assert!(
            e.to_string()
                .ends_with("robot4_scan.txt:2:11: expected an integer range in mm, found \"2x0\""),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn reads_the_lecture_log() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/lego");
        if !dir.exists() {
            println!("skipped: {} does not exist", dir.display());
            return;
        }
        let log = LegoLog::read_dir(&dir).unwrap();
        assert_eq!(log.motors.len(), 278);
        assert_eq!(log.scans.len(), 278);
        assert_eq!(log.reference.len(), 278);
        assert!(log.scans.iter().all(|s| s.ranges_mm.len() == BEAM_COUNT));
        assert_eq!(
            log.motors[0],
            MotorRecord {
                t_ms: 204,
                left: 20795,
                right: 16067
            }
        );
        assert_eq!(
            log.reference[0],
            ReferenceRecord {
                t_ms: 378,
                x_mm: 1850.0,
                y_mm: 1897.0
            }
        );
        assert_eq!(log.scans[0].t_ms, 315);
        assert_eq!(log.landmarks.landmarks.len(), 6);
        assert_eq!(log.landmarks.landmarks[0].x, 1.291);
    }
}
