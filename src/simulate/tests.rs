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
    assert_eq!(log.messages.len(), 50);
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
        if m.channel != SimChannel::InitialPose {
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
    assert_eq!(report.written.messages, 20 * 7 + 1);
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

/// FNV-1a over every message's channel, sequence, times and ROS 2 bytes.
fn fingerprint(log: &SimLog) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for m in &log.messages {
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
