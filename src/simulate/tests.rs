//! The simulation's tests: determinism, ray casting, timing, drift, and the log it writes.

use super::*;
use crate::codec::ros2::{
    LaserScan, Message, Odometry, Point, Pose, PoseStamped, PoseWithCovarianceStamped, Quaternion,
};
use std::f64::consts::{PI, TAU};

impl SimMessage {
    /// The message as ROS 2 CDR.
    fn cdr(&self) -> Vec<u8> {
        self.encode(Encoder::Ros2)
    }
}
use crate::core::detect::{detect, BeamGeometry, DetectParams};
use crate::core::geometry::yaw_from_quaternion;

fn small(scans: usize) -> SimulateOptions {
    SimulateOptions {
        scans,
        ..SimulateOptions::default()
    }
}

fn state_of(p: &Pose) -> State {
    let q = p.orientation;
    State {
        x: p.position.x,
        y: p.position.y,
        th: yaw_from_quaternion(q.x, q.y, q.z, q.w),
    }
}

fn of(log: &SimLog, channel: SimChannel) -> Vec<&SimMessage> {
    log.messages
        .iter()
        .filter(|m| m.channel == channel)
        .collect()
}

#[test]
fn same_seed_same_messages_other_seed_other_messages() {
    let a = simulate(&small(30));
    let b = simulate(&small(30));
    assert_eq!(a, b);
    let c = simulate(&SimulateOptions {
        seed: 2,
        ..small(30)
    });
    assert_ne!(a.landmarks, c.landmarks);
    assert_ne!(a.messages, c.messages);
    // the laser noise stream does not move the route or the landmarks
    let d = simulate(&SimulateOptions {
        range_noise: 0.0,
        ..small(30)
    });
    assert_eq!(a.landmarks, d.landmarks);
    assert_eq!(
        of(&a, SimChannel::GroundTruth),
        of(&d, SimChannel::GroundTruth)
    );
    assert_ne!(of(&a, SimChannel::Scan), of(&d, SimChannel::Scan));
}

#[test]
fn rays_hit_one_wall_and_one_cylinder() {
    let wall = [Segment {
        a: [5.0, -10.0],
        b: [5.0, 10.0],
    }];
    let cyl = [Circle {
        c: [3.0, 0.0],
        r: 0.5,
    }];
    // along +x: the cylinder's front at 2.5 m, in front of the wall at 5 m
    assert!((cast_ray([0.0, 0.0], [1.0, 0.0], &wall, &cyl) - 2.5).abs() < 1e-12);
    assert!((cast_ray([0.0, 0.0], [1.0, 0.0], &wall, &[]) - 5.0).abs() < 1e-12);
    // passing above the cylinder (y = 1): the wall
    assert!((cast_ray([0.0, 1.0], [1.0, 0.0], &wall, &cyl) - 5.0).abs() < 1e-12);
    // grazing chord at y = 0.3: 3 - sqrt(0.25 - 0.09) = 2.6
    assert!((cast_ray([0.0, 0.3], [1.0, 0.0], &wall, &cyl) - 2.6).abs() < 1e-12);
    // diagonal to the wall: 45°, x = 5 at distance 5·√2
    let u = [0.5f64.sqrt(), 0.5f64.sqrt()];
    assert!((cast_ray([0.0, 0.0], u, &wall, &[]) - 50f64.sqrt()).abs() < 1e-12);
    // away from both, and past the wall's end
    assert_eq!(
        cast_ray([0.0, 0.0], [-1.0, 0.0], &wall, &cyl),
        f64::INFINITY
    );
    assert_eq!(
        cast_ray([0.0, 20.0], [1.0, 0.0], &wall, &cyl),
        f64::INFINITY
    );
}

#[test]
fn message_counts_and_log_order() {
    let log = simulate(&small(7));
    assert_eq!(of(&log, SimChannel::Scan).len(), 7);
    assert_eq!(of(&log, SimChannel::GroundTruth).len(), 7);
    assert_eq!(of(&log, SimChannel::Odom).len(), 35);
    assert_eq!(of(&log, SimChannel::InitialPose).len(), 1);
    assert_eq!(of(&log, SimChannel::TfStatic).len(), 1);
    assert_eq!(log.messages.len(), 51);
    assert_eq!(log.messages[0].channel, SimChannel::InitialPose);
    assert!(log
        .messages
        .windows(2)
        .all(|w| w[0].log_time <= w[1].log_time));
    for ch in SimChannel::ALL {
        let seqs: Vec<u32> = of(&log, ch).iter().map(|m| m.sequence).collect();
        assert_eq!(seqs, (1..=seqs.len() as u32).collect::<Vec<_>>());
    }
    assert_eq!(
        (log.stats.scans, log.stats.odometry, log.stats.ground_truth),
        (7, 35, 7)
    );
}

#[test]
fn stamps_are_staggered_and_logged_late() {
    let log = simulate(&small(50));
    let t0 = DEFAULT_EPOCH_NS;
    let odom: Vec<u64> = of(&log, SimChannel::Odom).iter().map(|m| m.stamp).collect();
    assert_eq!(odom[0], t0);
    assert!(odom.windows(2).all(|w| w[1] - w[0] == ODOM_PERIOD_NS));
    for (k, m) in of(&log, SimChannel::Scan).iter().enumerate() {
        assert_eq!(m.stamp, t0 + k as u64 * SCAN_PERIOD_NS + SCAN_OFFSET_NS);
        assert_ne!((m.stamp - t0) % ODOM_PERIOD_NS, 0);
        assert!((2_000_000..=8_000_000).contains(&(m.log_time - m.stamp)));
        let scan = LaserScan::decode(&m.cdr()).unwrap();
        assert_eq!(scan.header.stamp.to_nanos(), Some(m.stamp));
    }
    for m in &log.messages {
        assert!(m.log_time >= m.stamp);
        if !matches!(m.channel, SimChannel::InitialPose | SimChannel::TfStatic) {
            assert!(m.log_time > m.stamp);
        }
    }
}

#[test]
fn every_message_decodes() {
    let o = small(3);
    let log = simulate(&o);
    let scan = LaserScan::decode(&of(&log, SimChannel::Scan)[0].cdr()).unwrap();
    assert_eq!(scan.header.frame_id, FRAME_LASER);
    assert_eq!(scan.ranges.len(), 360);
    assert_eq!(scan.angle_min, -PI as f32);
    assert!((f64::from(scan.angle_increment) - TAU / 360.0).abs() < 1e-7);
    assert_eq!((scan.range_min, scan.range_max), (0.05, 12.0));
    assert!(scan
        .ranges
        .iter()
        .all(|r| r.is_infinite() || (0.05..=12.0).contains(r)));
    let odom = Odometry::decode(&of(&log, SimChannel::Odom)[0].cdr()).unwrap();
    assert_eq!(
        (odom.header.frame_id.as_str(), odom.child_frame_id.as_str()),
        (FRAME_ODOM, FRAME_BASE)
    );
    assert_eq!(
        odom.pose.pose,
        Pose {
            position: Point::default(),
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0
            },
        }
    );
    let gt = PoseStamped::decode(&of(&log, SimChannel::GroundTruth)[0].cdr()).unwrap();
    assert_eq!(gt.header.frame_id, FRAME_MAP);
    let init =
        PoseWithCovarianceStamped::decode(&of(&log, SimChannel::InitialPose)[0].cdr()).unwrap();
    assert_eq!(init.header.frame_id, FRAME_MAP);
    assert_eq!(init.header.stamp.to_nanos(), Some(DEFAULT_EPOCH_NS));
    let (p, s) = (state_of(&init.pose.pose), state_of(&gt.pose));
    // 13 ms after a standing start: nearly the same pose
    assert!((p.x - s.x).hypot(p.y - s.y) < 1e-3);
    // the landmarks lie inside the arena, and are the ones attached
    assert_eq!(log.landmarks.landmarks.len(), 8);
    assert_eq!(landmark_map(&o).unwrap(), log.landmarks);
    for l in &log.landmarks.landmarks {
        assert!((0.18..=0.21).contains(&l.diameter));
        assert!(l.x > 0.3 && l.x < 7.7 && l.y > 0.3 && l.y < 5.7, "{l:?}");
    }
}

/// Odometry pose composed with the constant true motion up to the scan stamp.
fn odom_at_scans(log: &SimLog) -> Vec<State> {
    let odom: Vec<Odometry> = of(log, SimChannel::Odom)
        .iter()
        .map(|m| Odometry::decode(&m.cdr()).unwrap())
        .collect();
    let tau = SCAN_OFFSET_NS as f64 * 1e-9;
    (0..log.stats.scans as usize)
        .map(|k| {
            let base = &odom[k * ODOM_PER_SCAN as usize];
            let next = &odom[k * ODOM_PER_SCAN as usize + 1].twist.twist;
            arc(
                state_of(&base.pose.pose),
                next.linear.x * tau,
                next.angular.z * tau,
            )
        })
        .collect()
}

#[test]
fn exact_odometry_without_drift_and_plausible_drift_with_it() {
    let exact = simulate(&SimulateOptions {
        drift: OdomDrift::none(),
        ..small(300)
    });
    let init =
        PoseWithCovarianceStamped::decode(&of(&exact, SimChannel::InitialPose)[0].cdr()).unwrap();
    let start = state_of(&init.pose.pose);
    let truth: Vec<State> = of(&exact, SimChannel::GroundTruth)
        .iter()
        .map(|m| state_of(&PoseStamped::decode(&m.cdr()).unwrap().pose))
        .collect();
    for (o, t) in odom_at_scans(&exact).iter().zip(&truth) {
        let implied = compose(start, *o);
        assert!(
            (implied.x - t.x).abs() < 1e-9 && (implied.y - t.y).abs() < 1e-9,
            "{implied:?} {t:?}"
        );
        assert!(wrap(implied.th - t.th).abs() < 1e-9);
    }
    assert!(exact.stats.final_position_error_m < 1e-9);
    assert!(exact.stats.distance_m > 10.0, "{:?}", exact.stats);

    // 30 s, ~12 m with the default drift: a clear but plausible error
    let drifting = simulate(&small(300));
    assert_eq!(drifting.landmarks, exact.landmarks);
    let s = drifting.stats;
    assert!(
        s.final_position_error_m > 0.05 && s.final_position_error_m < 5.0,
        "{s:?}"
    );
    assert!(
        s.final_heading_error_rad.abs() > 0.05 && s.final_heading_error_rad.abs() < 1.5,
        "{s:?}"
    );
    // the truth is the same, only the odometry differs
    assert_eq!(
        of(&drifting, SimChannel::GroundTruth),
        of(&exact, SimChannel::GroundTruth)
    );
}

#[test]
fn the_robot_keeps_clear_of_the_cylinders_and_walls() {
    for seed in 1..6 {
        let log = simulate(&SimulateOptions {
            seed,
            beams: 2, // only the motion matters here
            ..small(1500)
        });
        for m in of(&log, SimChannel::GroundTruth) {
            let p = PoseStamped::decode(&m.cdr()).unwrap().pose.position;
            for l in &log.landmarks.landmarks {
                let d = (p.x - l.x).hypot(p.y - l.y) - l.diameter / 2.0;
                assert!(d >= 0.5, "seed {seed}: {d} m from cylinder {l:?} at {p:?}");
            }
            assert!(p.x > 0.8 && p.x < 7.2 && p.y > 0.8 && p.y < 5.2, "{p:?}");
        }
        // speed in range
        let d = log.stats.distance_m / log.stats.duration_s;
        assert!((0.3..=0.5).contains(&d), "mean speed {d}");
    }
}

#[test]
fn detector_sees_the_cylinders() {
    let log = simulate(&SimulateOptions {
        range_noise: 0.0,
        dropout: 0.0,
        ..small(400)
    });
    let lms = &log.landmarks.landmarks;
    let (mut errors, mut radial) = (Vec::new(), Vec::new());
    let truths = of(&log, SimChannel::GroundTruth);
    for (m, g) in of(&log, SimChannel::Scan).iter().zip(truths) {
        let scan = LaserScan::decode(&m.cdr()).unwrap();
        let pose = state_of(&PoseStamped::decode(&g.cdr()).unwrap().pose);
        let beams = BeamGeometry {
            angle_min: f64::from(scan.angle_min),
            angle_increment: f64::from(scan.angle_increment),
            range_min: f64::from(scan.range_min),
            range_max: f64::from(scan.range_max),
        };
        for c in detect(&scan.ranges, &beams, &DetectParams::default()) {
            let q = compose(
                pose,
                State {
                    x: c.cyl_laser.x,
                    y: c.cyl_laser.y,
                    th: 0.0,
                },
            );
            let (e, l) = lms.iter().map(|l| ((q.x - l.x).hypot(q.y - l.y), l)).fold(
                (f64::INFINITY, &lms[0]),
                |a, b| if b.0 < a.0 { b } else { a },
            );
            let range = (l.x - pose.x).hypot(l.y - pose.y);
            if (1.0..=4.0).contains(&range) && e < 0.3 {
                errors.push(e);
                radial.push(c.depth + DetectParams::default().cylinder_offset - range);
            }
        }
    }
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    assert!(
        errors.len() > 400 * 3,
        "{} detections at 1–4 m in 400 scans",
        errors.len()
    );
    assert!(median < 0.015, "median centre error {median} m");
    // the default offset suits the default diameters: no bias along the beam
    let bias = radial.iter().sum::<f64>() / radial.len() as f64;
    assert!(bias.abs() < 0.006, "mean radial error {bias} m");
}

#[test]
fn options_are_checked() {
    assert!(SimulateOptions::default().validate().is_ok());
    assert!(Simulation::new(&small(0)).is_err());
    assert!(Simulation::new(&SimulateOptions {
        landmarks: 200,
        ..small(1)
    })
    .is_err());
    assert!(Simulation::new(&SimulateOptions {
        epoch_ns: 2_200_000_000_000_000_000,
        ..small(1)
    })
    .is_err());
    assert!(Simulation::new(&SimulateOptions {
        fov: 7.0,
        ..small(1)
    })
    .is_err());
    let narrow = simulate(&SimulateOptions {
        fov: PI,
        beams: 181,
        ..small(1)
    });
    let scan = LaserScan::decode(&of(&narrow, SimChannel::Scan)[0].cdr()).unwrap();
    assert_eq!((scan.angle_min, scan.ranges.len()), (-PI as f32 / 2.0, 181));
    assert!((f64::from(scan.angle_max) - PI / 2.0).abs() < 1e-5);
}

#[test]
fn writes_a_readable_mcap() {
    let dir = std::env::temp_dir().join(format!("posefix-simulate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("sim.mcap");
    let o = small(20);
    let report = write_simulation(&o, &out).unwrap();
    assert_eq!(report.written.messages, 20 * 7 + 2);
    assert_eq!(report.written.attachments, 1);
    let bytes = std::fs::read(&out).unwrap();
    let log = simulate(&o);
    let read: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    assert_eq!(read.len(), log.messages.len());
    for (r, m) in read.iter().zip(&log.messages) {
        assert_eq!(
            (r.channel.topic.as_str(), r.log_time, &r.data[..]),
            (m.topic, m.log_time, &m.cdr()[..])
        );
    }
    let again = dir.join("again.mcap");
    write_simulation(&o, &again).unwrap();
    assert_eq!(
        std::fs::read(&again).unwrap(),
        bytes,
        "same options, same bytes"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `cargo test --release --lib simulate::tests::timing -- --ignored --nocapture`
#[test]
#[ignore]
fn timing() {
    let dir = std::env::temp_dir().join(format!("posefix-simulate-timing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("sim.mcap");
    let o = small(20_000);
    let start = std::time::Instant::now();
    let n = Simulation::new(&o).unwrap().count();
    let generate = start.elapsed();
    let start = std::time::Instant::now();
    let report = write_simulation(&o, &out).unwrap();
    let write = start.elapsed();
    let size = std::fs::metadata(&out).unwrap().len();
    println!(
        "20000 scans: {n} messages generated in {generate:?}, written in {write:?}, {size} bytes; {:?}",
        report.stats
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// FNV-1a over every message's channel, sequence, times and ROS 2 bytes, but the laser's
/// mount on `/tf_static` (added after these fingerprints, one message that changes no other).
fn fingerprint(log: &SimLog) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for m in log
        .messages
        .iter()
        .filter(|m| m.channel != SimChannel::TfStatic)
    {
        eat(m.topic.as_bytes());
        eat(&m.sequence.to_le_bytes());
        eat(&m.stamp.to_le_bytes());
        eat(&m.log_time.to_le_bytes());
        eat(&m.cdr());
    }
    eat(crate::landmarks::to_json(&log.landmarks).as_bytes());
    h
}

#[test]
fn default_output_is_unchanged() {
    // the values of the generator before the hard cases (people, clutter, jumps, slips,
    // kidnap) were added: with them off, not a bit may change
    let cases = [
        (small(60), 0x3b3c_5273_baad_09fe),
        (
            SimulateOptions {
                seed: 4,
                beams: 660,
                fov: 4.18879,
                landmarks: 12,
                ..small(40)
            },
            0xec6e_35af_8602_263b,
        ),
    ];
    for (o, want) in cases {
        assert_eq!(fingerprint(&simulate(&o)), want, "{o:?}");
    }
}

// ---- the hard cases ----

fn truths(log: &SimLog) -> Vec<State> {
    of(log, SimChannel::GroundTruth)
        .iter()
        .map(|m| state_of(&PoseStamped::decode(&m.cdr()).unwrap().pose))
        .collect()
}

/// The odometry messages: stamp, pose, and the velocity (forward, turn).
fn odometry(log: &SimLog) -> Vec<(u64, State, (f64, f64))> {
    of(log, SimChannel::Odom)
        .iter()
        .map(|m| {
            let o = Odometry::decode(&m.cdr()).unwrap();
            let t = &o.twist.twist;
            (m.stamp, state_of(&o.pose.pose), (t.linear.x, t.angular.z))
        })
        .collect()
}

/// Every detection of every scan, in the map frame by the true pose, with the scan's beam
/// geometry and ranges.
fn detections(log: &SimLog) -> Vec<Vec<([f64; 2], crate::core::detect::Cylinder)>> {
    let truths = truths(log);
    of(log, SimChannel::Scan)
        .iter()
        .zip(truths)
        .map(|(m, pose)| {
            let scan = LaserScan::decode(&m.cdr()).unwrap();
            let beams = BeamGeometry {
                angle_min: f64::from(scan.angle_min),
                angle_increment: f64::from(scan.angle_increment),
                range_min: f64::from(scan.range_min),
                range_max: f64::from(scan.range_max),
            };
            detect(&scan.ranges, &beams, &DetectParams::default())
                .into_iter()
                .map(|c| {
                    let at = State {
                        x: c.cyl_laser.x,
                        y: c.cyl_laser.y,
                        th: 0.0,
                    };
                    let q = compose(pose, at);
                    ([q.x, q.y], c)
                })
                .collect()
        })
        .collect()
}

fn near(p: [f64; 2], x: f64, y: f64, within: f64) -> bool {
    (p[0] - x).hypot(p[1] - y) < within
}

#[test]
fn people_walk_occlude_and_keep_clear_of_the_robot() {
    let o = SimulateOptions {
        people: 4,
        range_noise: 0.0,
        dropout: 0.0,
        ..small(400)
    };
    let mut sim = Simulation::new(&o).unwrap();
    let mut seen = Vec::new();
    for _ in 0..o.scans {
        sim.generate_period();
        seen.push(sim.crowd.as_ref().unwrap().seen.clone());
    }
    let log = SimLog {
        landmarks: sim.landmarks().clone(),
        clutter: Vec::new(),
        messages: sim.by_ref().collect(),
        stats: sim.stats(),
        events: Vec::new(),
    };
    assert_eq!(log.stats.people, 4);
    let without = simulate(&SimulateOptions {
        people: 0,
        ..o.clone()
    });
    // the robot does not see them coming: its motion and odometry are the same
    assert_eq!(log.landmarks, without.landmarks);
    assert_eq!(
        of(&log, SimChannel::GroundTruth),
        of(&without, SimChannel::GroundTruth)
    );
    assert_eq!(of(&log, SimChannel::Odom), of(&without, SimChannel::Odom));
    assert_ne!(of(&log, SimChannel::Scan), of(&without, SimChannel::Scan));

    let truth = truths(&log);
    let mut walked = [0.0; 4];
    for (k, people) in seen.iter().enumerate() {
        assert_eq!(people.len(), 4);
        for (i, p) in people.iter().enumerate() {
            assert!((0.35..=0.45).contains(&(2.0 * p.r)), "{p:?}");
            assert!(
                p.c[0] > p.r && p.c[0] < 8.0 - p.r && p.c[1] > p.r && p.c[1] < 6.0 - p.r,
                "{p:?}"
            );
            let gap = (p.c[0] - truth[k].x).hypot(p.c[1] - truth[k].y) - p.r;
            assert!(gap > 0.49, "scan {k}: person {i} {gap} m from the robot");
            if k > 0 {
                let q = seen[k - 1][i];
                let step = (p.c[0] - q.c[0]).hypot(p.c[1] - q.c[1]);
                // at most 1.2 m/s, or pushed by the robot at 0.45 m/s
                assert!(step < 0.17, "scan {k}: person {i} moved {step} m");
                walked[i] += step;
            }
        }
    }
    // 40 s of walking, pauses and waits included
    assert!(walked.iter().all(|&w| w > 5.0), "{walked:?}");

    // the detector finds them, off the map, moving about
    let lms = &log.landmarks.landmarks;
    let mut on_people = Vec::new();
    let mut off_map = 0;
    for (k, found) in detections(&log).iter().enumerate() {
        for (q, _) in found {
            if lms.iter().any(|l| near(*q, l.x, l.y, 0.3)) {
                continue;
            }
            off_map += 1;
            if seen[k].iter().any(|p| near(*q, p.c[0], p.c[1], 0.3)) {
                on_people.push(*q);
            }
        }
    }
    let spurious_without: usize = detections(&without)
        .iter()
        .flatten()
        .filter(|(q, _)| !lms.iter().any(|l| near(*q, l.x, l.y, 0.3)))
        .count();
    assert!(
        on_people.len() > 200,
        "{} detections of people",
        on_people.len()
    );
    assert!(
        off_map > 10 * (spurious_without + 1),
        "{off_map} vs {spurious_without}"
    );
    let span = |f: fn(&[f64; 2]) -> f64| {
        let v: Vec<f64> = on_people.iter().map(f).collect();
        v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - v.iter().copied().fold(f64::INFINITY, f64::min)
    };
    assert!(span(|q| q[0]) > 3.0 && span(|q| q[1]) > 2.0);
}

#[test]
fn clutter_stands_clear_and_is_told_apart_by_its_diameter() {
    let o = SimulateOptions {
        clutter: 10,
        beams: 660,
        fov: 4.18879,
        range_noise: 0.0,
        dropout: 0.0,
        ..small(300)
    };
    let log = simulate(&o);
    let without = simulate(&SimulateOptions {
        clutter: 0,
        ..o.clone()
    });
    assert_eq!(log.landmarks, without.landmarks);
    assert_eq!(
        of(&log, SimChannel::GroundTruth),
        of(&without, SimChannel::GroundTruth)
    );
    assert_eq!((log.clutter.len(), log.stats.clutter), (10, 10));
    let route = Route::new(8.0, 6.0);
    let lms = &log.landmarks.landmarks;
    let all: Vec<_> = lms.iter().chain(&log.clutter).collect();
    for c in &log.clutter {
        let r = c.diameter / 2.0;
        let (thin, thick) = (0.06..=0.12, 0.30..=0.50);
        assert!(
            thin.contains(&c.diameter) || thick.contains(&c.diameter),
            "{c:?}"
        );
        assert!(
            c.x.min(c.y).min(8.0 - c.x).min(6.0 - c.y) >= r + 0.3,
            "{c:?}"
        );
        assert!(!route.within([c.x, c.y], r + 0.65), "{c:?}");
        for l in &all {
            if std::ptr::eq(*l, c) {
                continue;
            }
            let gap = (l.x - c.x).hypot(l.y - c.y) - r - l.diameter / 2.0;
            assert!(gap >= 0.6 - 1e-9, "{c:?} {l:?}");
        }
    }
    assert!(log.clutter.iter().any(|c| c.diameter < 0.15));
    assert!(log.clutter.iter().any(|c| c.diameter > 0.25));

    // the apparent width of each detection (its run of beams at about its depth) tells a
    // landmark from a thin pole and a thick column
    let increment = 4.18879 / 659.0;
    let scans: Vec<LaserScan> = of(&log, SimChannel::Scan)
        .iter()
        .map(|m| LaserScan::decode(&m.cdr()).unwrap())
        .collect();
    let truth = truths(&log);
    let (mut landmark, mut thin, mut thick) = (Vec::new(), Vec::new(), Vec::new());
    for (k, found) in detections(&log).iter().enumerate() {
        for (q, c) in found {
            let Some(l) = all.iter().find(|l| near(*q, l.x, l.y, 0.25)) else {
                continue;
            };
            let range = (l.x - truth[k].x).hypot(l.y - truth[k].y);
            if !(1.0..=3.0).contains(&range) {
                continue;
            }
            let ranges = &scans[k].ranges;
            let close = |i: usize| (f64::from(ranges[i]) - c.depth).abs() < 0.28;
            let mid = c.beam.round() as usize;
            if !close(mid) {
                continue;
            }
            let (mut a, mut b) = (mid, mid);
            while a > 0 && close(a - 1) {
                a -= 1;
            }
            while b + 1 < ranges.len() && close(b + 1) {
                b += 1;
            }
            let width = (b - a + 1) as f64 * increment * c.depth;
            if lms.iter().any(|m| std::ptr::eq(m, *l)) {
                landmark.push(width);
            } else if l.diameter < 0.15 {
                thin.push(width);
            } else {
                thick.push(width);
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        assert!(v.len() > 50, "{} detections", v.len());
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (l, s, t) = (median(&mut landmark), median(&mut thin), median(&mut thick));
    assert!(
        s < 0.14 && (0.15..0.24).contains(&l) && t > 0.26,
        "{s} {l} {t}"
    );
}

#[test]
fn heading_jumps_turn_the_odometry_not_the_robot() {
    let o = SimulateOptions {
        heading_jump_rate: 0.5,
        drift: OdomDrift::none(),
        ..small(600)
    };
    let log = simulate(&o);
    let exact = simulate(&SimulateOptions {
        heading_jump_rate: 0.0,
        ..o.clone()
    });
    assert_eq!(
        of(&log, SimChannel::GroundTruth),
        of(&exact, SimChannel::GroundTruth)
    );
    // 60 s at 0.5 per second: 30 expected, σ ≈ 5.5
    let n = log.stats.heading_jumps;
    assert!((15..=50).contains(&n), "{n} jumps");
    assert_eq!(log.events.len() as u64, n);
    let (a, b) = (odometry(&log), odometry(&exact));
    let mut jumps = 0;
    for j in 1..a.len() {
        let before = wrap(a[j - 1].1.th - b[j - 1].1.th);
        let after = wrap(a[j].1.th - b[j].1.th);
        let change = wrap(after - before);
        let events: f64 = log
            .events
            .iter()
            .filter(|e| e.stamp == a[j].0)
            .map(|e| match e.kind {
                SimEventKind::HeadingJump(d) => {
                    assert!(d.abs() <= 0.25);
                    d
                }
                other => panic!("{other:?}"),
            })
            .sum();
        assert!(
            (change - events).abs() < 1e-9,
            "at {j}: {change} vs {events}"
        );
        if change.abs() > 1e-9 {
            jumps += 1;
        }
        // the twist does not show them
        assert_eq!(a[j].2, b[j].2);
    }
    // two in one period count as one change
    assert!(jumps as u64 <= n && jumps as u64 + 2 >= n, "{jumps} of {n}");
    // against the truth at the scans: the heading error steps by at most the largest jump
    // per event, and ends at the sum of the jumps
    let start = truths(&log)[0];
    let errors: Vec<f64> = odom_at_scans(&log)
        .iter()
        .zip(truths(&log))
        .map(|(o, t)| wrap(compose(start, *o).th - t.th))
        .collect();
    let steps = errors
        .windows(2)
        .filter(|w| wrap(w[1] - w[0]).abs() > 1e-6)
        .count();
    assert!(steps as u64 <= n && steps as u64 + 3 >= n, "{steps} of {n}");
    let total: f64 = log
        .events
        .iter()
        .map(|e| match e.kind {
            SimEventKind::HeadingJump(d) => d,
            _ => 0.0,
        })
        .sum();
    assert!((wrap(log.stats.final_heading_error_rad - total)).abs() < 1e-3);
}

#[test]
fn slips_lengthen_or_shorten_one_period_of_odometry() {
    let o = SimulateOptions {
        slip_rate: 0.5,
        slip_max: 0.3,
        drift: OdomDrift::none(),
        ..small(600)
    };
    let log = simulate(&o);
    let n = log.stats.slips;
    assert!((15..=50).contains(&n), "{n} slips");
    let exact = simulate(&SimulateOptions {
        slip_rate: 0.0,
        ..o.clone()
    });
    assert_eq!(
        of(&log, SimChannel::GroundTruth),
        of(&exact, SimChannel::GroundTruth)
    );
    let dt = ODOM_PERIOD_NS as f64 * 1e-9;
    let odom = odometry(&log);
    let mut seen = 0;
    for j in 1..odom.len() {
        let (prev, (stamp, now, (v, w))) = (odom[j - 1].1, odom[j]);
        let expected = arc(prev, v * dt, w * dt);
        let off = (now.x - expected.x).hypot(now.y - expected.y);
        let slip: f64 = log
            .events
            .iter()
            .filter(|e| e.stamp == stamp)
            .map(|e| match e.kind {
                SimEventKind::Slip(s) => {
                    assert!(s.abs() <= 0.3);
                    s
                }
                other => panic!("{other:?}"),
            })
            .sum();
        // along the period's chord, so at most |slip|, and the heading is untouched
        assert!(off <= slip.abs() + 1e-9, "at {j}: {off} m, slip {slip}");
        assert!(
            off >= slip.abs() * 0.99 - 1e-9,
            "at {j}: {off} m, slip {slip}"
        );
        assert!(wrap(now.th - expected.th).abs() < 1e-9);
        if off > 1e-9 {
            seen += 1;
        }
    }
    assert!(seen as u64 + 2 >= n && seen as u64 <= n, "{seen} of {n}");
    assert!(log.stats.final_heading_error_rad.abs() < 1e-6);
    assert!(log.stats.final_position_error_m > 0.05);
}

#[test]
fn a_kidnap_carries_the_robot_along_its_route_and_the_odometry_goes_on() {
    let o = SimulateOptions {
        kidnap_at: Some(200),
        drift: OdomDrift::none(),
        ..small(400)
    };
    let log = simulate(&o);
    let calm = simulate(&SimulateOptions {
        kidnap_at: None,
        ..o.clone()
    });
    let t0 = DEFAULT_EPOCH_NS;
    assert_eq!(log.stats.kidnap_ns, Some(t0 + 200 * SCAN_PERIOD_NS));
    let gt = of(&log, SimChannel::GroundTruth);
    assert_eq!(gt[200].stamp, log.stats.kidnap_ns.unwrap() + SCAN_OFFSET_NS);
    assert_eq!(gt[..200], of(&calm, SimChannel::GroundTruth)[..200]);

    let truth = truths(&log);
    for k in 1..truth.len() {
        let step = (truth[k].x - truth[k - 1].x).hypot(truth[k].y - truth[k - 1].y);
        if k != 200 {
            assert!(step < 0.06, "scan {k}: {step} m");
        }
    }
    // the jump: a third of the route ahead (from the nearest route points, plus 100 ms of
    // driving), heading along the route
    let route = &Simulation::new(&o).unwrap().driver.route;
    let nearest = |s: State| {
        (0..route.len())
            .min_by(|&a, &b| {
                let d = |i: usize| (route.at(i)[0] - s.x).hypot(route.at(i)[1] - s.y);
                d(a).total_cmp(&d(b))
            })
            .unwrap()
    };
    let (from, to) = (nearest(truth[199]), nearest(truth[200]));
    let along: f64 = (0..(to + route.len() - from) % route.len())
        .map(|i| {
            let (p, q) = (route.at(from + i), route.at(from + i + 1));
            (q[0] - p[0]).hypot(q[1] - p[1])
        })
        .sum();
    let third = route.length() / 3.0;
    assert!(
        (along - third - 0.045).abs() < 0.05,
        "{along} m along, a third is {third}"
    );
    assert!(wrap(truth[200].th - route.heading(to)).abs() < 0.1);
    match log.events[..] {
        [SimEvent {
            stamp,
            kind: SimEventKind::Kidnap { from, to },
        }] => {
            assert_eq!(stamp, t0 + 200 * SCAN_PERIOD_NS);
            assert!((from.x - to.x).hypot(from.y - to.y) > 0.5);
        }
        ref other => panic!("{other:?}"),
    }

    // the odometry does not notice: the same until the kidnap, no jump after it
    let (a, b) = (odometry(&log), odometry(&calm));
    assert_eq!(a[..1001], b[..1001]);
    for j in 1..a.len() {
        let step = (a[j].1.x - a[j - 1].1.x).hypot(a[j].1.y - a[j - 1].1.y);
        assert!(step <= 0.45 * 0.02 + 1e-9, "odometry {j}: {step} m");
    }
    assert!(log.stats.final_position_error_m > 0.5);
}

#[test]
fn the_hard_cases_are_deterministic_and_leave_the_map_alone() {
    let hard = SimulateOptions {
        people: 3,
        clutter: 6,
        heading_jump_rate: 0.2,
        slip_rate: 0.2,
        kidnap_at: Some(40),
        kidnap_fraction: 0.5,
        beams: 660,
        fov: 4.18879,
        landmarks: 12,
        ..small(80)
    };
    let dir = std::env::temp_dir().join(format!("posefix-simulate-hard-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (a, b) = (dir.join("a.mcap"), dir.join("b.mcap"));
    let report = write_simulation(&hard, &a).unwrap();
    write_simulation(&hard, &b).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(report.stats.people, 3);
    assert_eq!(report.stats.clutter, 6);
    assert!(report.stats.kidnap_ns.is_some());
    std::fs::remove_dir_all(&dir).unwrap();

    let log = simulate(&hard);
    assert_eq!(log, simulate(&hard));
    let other = simulate(&SimulateOptions {
        seed: 2,
        ..hard.clone()
    });
    assert_ne!(log.clutter, other.clutter);
    assert_ne!(log.events, other.events);
    // none of them moves the landmarks
    let plain = SimulateOptions {
        people: 0,
        clutter: 0,
        heading_jump_rate: 0.0,
        slip_rate: 0.0,
        kidnap_at: None,
        ..hard.clone()
    };
    assert_eq!(log.landmarks, landmark_map(&plain).unwrap());
    assert_eq!(landmark_map(&hard).unwrap(), log.landmarks);
}

#[test]
fn hard_case_options_are_checked() {
    let bad = [
        SimulateOptions {
            people: 51,
            ..small(10)
        },
        SimulateOptions {
            heading_jump_rate: -1.0,
            ..small(10)
        },
        SimulateOptions {
            slip_rate: f64::NAN,
            ..small(10)
        },
        SimulateOptions {
            heading_jump_max: 4.0,
            ..small(10)
        },
        SimulateOptions {
            slip_max: -0.1,
            ..small(10)
        },
        SimulateOptions {
            kidnap_at: Some(0),
            ..small(10)
        },
        SimulateOptions {
            kidnap_at: Some(10),
            ..small(10)
        },
        SimulateOptions {
            kidnap_at: Some(5),
            kidnap_fraction: 1.0,
            ..small(10)
        },
        // no room for so much clutter
        SimulateOptions {
            clutter: 150,
            ..small(10)
        },
    ];
    for o in bad {
        assert!(Simulation::new(&o).is_err(), "{o:?}");
    }
    assert!(Simulation::new(&SimulateOptions {
        kidnap_at: Some(9),
        ..small(10)
    })
    .is_ok());
}
