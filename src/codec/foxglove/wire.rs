//! The protobuf wire format of the messages posefix reads most, read directly: foxglove.LaserScan
//! and foxglove.PoseInFrame, for schemas laid out exactly as posefix's own (field names,
//! numbers, types). The general decoder builds a dynamic message of every field, a value per
//! range; this reads the ranges straight into their list.
//!
//! It answers `None` for anything out of the ordinary (an unknown field, another wire type, a
//! message field given twice, a truncation, text that is not UTF-8, a stamp out of range), and
//! the general decoder then decodes the message or names its fault: the two give the same
//! result on every message this one decodes.

use super::{LaserScan, Pose, PoseInFrame, Quaternion, Timestamp, Vector3};

/// Wire types.
const VARINT: u8 = 0;
const FIXED64: u8 = 1;
const LEN: u8 = 2;

struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn varint(&mut self) -> Option<u64> {
        let mut v = 0u64;
        for (i, &b) in self.0.iter().enumerate().take(10) {
            if i == 9 && b > 1 {
                return None; // more than 64 bits
            }
            v |= u64::from(b & 0x7f) << (7 * i);
            if b & 0x80 == 0 {
                self.0 = &self.0[i + 1..];
                return Some(v);
            }
        }
        None
    }

    /// The next field's number and wire type, `None` at the end too.
    fn key(&mut self) -> Option<(u64, u8)> {
        if self.0.is_empty() {
            return None;
        }
        let k = self.varint()?;
        Some((k >> 3, (k & 7) as u8))
    }

    fn f64(&mut self) -> Option<f64> {
        let (head, rest) = self.0.split_first_chunk::<8>()?;
        self.0 = rest;
        Some(f64::from_le_bytes(*head))
    }

    fn bytes(&mut self) -> Option<&'a [u8]> {
        let n = usize::try_from(self.varint()?).ok()?;
        if n > self.0.len() {
            return None;
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Some(head)
    }

    /// Every field as `(number, wire type)`; `f` reads its value, `None` ends the message as
    /// not decoded here. `Some(())` when the whole buffer was read.
    fn fields(mut self, mut f: impl FnMut(&mut Self, u64, u8) -> Option<()>) -> Option<()> {
        while !self.0.is_empty() {
            let (number, wire) = self.key()?;
            f(&mut self, number, wire)?;
        }
        Some(())
    }
}

/// A message field may come once here (twice, protobuf merges them: the general decoder's
/// business).
fn once(seen: &mut u8, bit: u8) -> Option<()> {
    let fresh = *seen & (1 << bit) == 0;
    *seen |= 1 << bit;
    fresh.then_some(())
}

fn double(r: &mut Reader<'_>, wire: u8) -> Option<f64> {
    (wire == FIXED64).then(|| r.f64())?
}

/// A repeated double, packed or not, appended to `out`.
fn doubles(r: &mut Reader<'_>, wire: u8, out: &mut Vec<f64>) -> Option<()> {
    match wire {
        FIXED64 => out.push(r.f64()?),
        LEN => {
            let b = r.bytes()?;
            if b.len() % 8 != 0 {
                return None;
            }
            out.extend(
                b.chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))),
            );
        }
        _ => return None,
    }
    Some(())
}

fn string(r: &mut Reader<'_>, wire: u8) -> Option<String> {
    if wire != LEN {
        return None;
    }
    String::from_utf8(r.bytes()?.to_vec()).ok()
}

fn message<'a>(r: &mut Reader<'a>, wire: u8) -> Option<Reader<'a>> {
    (wire == LEN).then(|| r.bytes().map(Reader))?
}

/// google.protobuf.Timestamp as posefix takes it: seconds (int64) and nanoseconds (int32) not
/// negative, seconds up to `u32::MAX`. (A varint above `i32::MAX` for the int32 is negative or
/// cut to 32 bits in protobuf: the general decoder's business.)
fn timestamp(r: Reader<'_>) -> Option<Timestamp> {
    let (mut sec, mut nsec) = (0u64, 0u64);
    r.fields(|r, number, wire| {
        let v = match wire {
            VARINT => r.varint()?,
            _ => return None,
        };
        match number {
            1 => sec = v,
            2 => nsec = v,
            _ => return None,
        }
        Some(())
    })?;
    if nsec > i32::MAX as u64 {
        return None;
    }
    Some(Timestamp {
        sec: u32::try_from(sec).ok()?,
        nsec: nsec as u32,
    })
}

/// A message of `N` doubles, fields 1 to `N`, the missing ones 0 (Vector3, Quaternion).
fn components<const N: usize>(r: Reader<'_>) -> Option<[f64; N]> {
    let mut v = [0.0; N];
    r.fields(|r, number, wire| {
        let x = double(r, wire)?;
        *v.get_mut(usize::try_from(number).ok()?.checked_sub(1)?)? = x;
        Some(())
    })?;
    Some(v)
}

fn vector3(r: Reader<'_>) -> Option<Vector3> {
    let [x, y, z] = components(r)?;
    Some(Vector3 { x, y, z })
}

/// A Quaternion that is there: its missing components are 0, as in protobuf.
fn quaternion(r: Reader<'_>) -> Option<Quaternion> {
    let [x, y, z, w] = components(r)?;
    Some(Quaternion { x, y, z, w })
}

/// A Pose that is there: a missing position is the origin, a missing orientation the identity.
fn pose(r: Reader<'_>) -> Option<Pose> {
    let (mut p, mut seen) = (Pose::default(), 0u8);
    r.fields(|r, number, wire| {
        let m = message(r, wire)?;
        match number {
            1 => {
                once(&mut seen, 1)?;
                p.position = vector3(m)?;
            }
            2 => {
                once(&mut seen, 2)?;
                p.orientation = quaternion(m)?;
            }
            _ => return None,
        }
        Some(())
    })?;
    Some(p)
}

/// The fields LaserScan and PoseInFrame begin with: timestamp (1), frame_id (2), pose (3).
#[derive(Default)]
struct Stamped {
    timestamp: Timestamp,
    frame_id: String,
    pose: Pose,
    seen: u8,
}

impl Stamped {
    /// Reads field `number` if it is one of the three: `Some(true)`; `Some(false)` for another.
    fn field(&mut self, r: &mut Reader<'_>, number: u64, wire: u8) -> Option<bool> {
        match number {
            1 => {
                once(&mut self.seen, 1)?;
                self.timestamp = timestamp(message(r, wire)?)?;
            }
            2 => self.frame_id = string(r, wire)?,
            3 => {
                once(&mut self.seen, 3)?;
                self.pose = pose(message(r, wire)?)?;
            }
            _ => return Some(false),
        }
        Some(true)
    }
}

/// A foxglove.LaserScan, or `None` for the general decoder.
pub fn laser_scan(bytes: &[u8]) -> Option<LaserScan> {
    let (mut head, mut s) = (Stamped::default(), LaserScan::default());
    Reader(bytes).fields(|r, number, wire| {
        if head.field(r, number, wire)? {
            return Some(());
        }
        match number {
            4 => s.start_angle = double(r, wire)?,
            5 => s.end_angle = double(r, wire)?,
            6 => doubles(r, wire, &mut s.ranges)?,
            7 => doubles(r, wire, &mut s.intensities)?,
            _ => return None,
        }
        Some(())
    })?;
    (s.timestamp, s.frame_id, s.pose) = (head.timestamp, head.frame_id, head.pose);
    Some(s)
}

/// A foxglove.PoseInFrame, or `None` for the general decoder.
pub fn pose_in_frame(bytes: &[u8]) -> Option<PoseInFrame> {
    let mut head = Stamped::default();
    Reader(bytes).fields(|r, number, wire| head.field(r, number, wire)?.then_some(()))?;
    Some(PoseInFrame {
        timestamp: head.timestamp,
        frame_id: head.frame_id,
        pose: head.pose,
    })
}

#[cfg(test)]
mod tests {
    use super::super::proto::{self, ProtoDecoder};
    use super::super::{Message, LASER_SCAN, POSE_IN_FRAME};
    use super::*;
    use proptest::prelude::*;

    fn varint(out: &mut Vec<u8>, mut v: u64) {
        while v >= 0x80 {
            out.push(v as u8 | 0x80);
            v >>= 7;
        }
        out.push(v as u8);
    }

    fn key(out: &mut Vec<u8>, number: u64, wire: u8) {
        varint(out, number << 3 | u64::from(wire));
    }

    fn len(out: &mut Vec<u8>, number: u64, body: &[u8]) {
        key(out, number, LEN);
        varint(out, body.len() as u64);
        out.extend_from_slice(body);
    }

    /// Doubles that compare equal to themselves (no NaN), the odd ones included.
    fn any_double() -> impl Strategy<Value = f64> {
        prop_oneof![
            Just(0.0),
            Just(-0.0),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(1e300),
            -10.0f64..10.0,
        ]
    }

    fn any_varint() -> impl Strategy<Value = u64> {
        prop_oneof![
            Just(0u64),
            Just(i32::MAX as u64),
            Just(i32::MAX as u64 + 1),
            Just(u32::MAX as u64),
            Just(u32::MAX as u64 + 1),
            Just(u64::MAX),
            0u64..2_000_000_000,
        ]
    }

    /// The fields of a Vector3 or Quaternion (numbers 1 to `n`), some missing, some twice, one
    /// of another wire type or unknown now and then.
    fn doubles_message(n: u64) -> impl Strategy<Value = Vec<u8>> {
        proptest::collection::vec((0..n + 2, any_double(), 0..10u8), 0..6).prop_map(|fields| {
            let mut out = Vec::new();
            for (number, x, odd) in fields {
                if odd == 0 {
                    key(&mut out, number, VARINT);
                    varint(&mut out, 1);
                } else {
                    key(&mut out, number, FIXED64);
                    out.extend_from_slice(&x.to_le_bytes());
                }
            }
            out
        })
    }

    fn pose_message() -> impl Strategy<Value = Vec<u8>> {
        proptest::collection::vec((1..4u64, doubles_message(4)), 0..4).prop_map(|fields| {
            let mut out = Vec::new();
            for (number, body) in fields {
                len(&mut out, number, &body);
            }
            out
        })
    }

    /// One field of a LaserScan or PoseInFrame, well formed or not.
    fn any_field() -> impl Strategy<Value = Vec<u8>> {
        prop_oneof![
            (any_varint(), any_varint(), 0..4u8).prop_map(|(s, n, which)| {
                let mut t = Vec::new();
                if which & 1 == 1 {
                    key(&mut t, 1, VARINT);
                    varint(&mut t, s);
                }
                if which & 2 == 2 {
                    key(&mut t, 2, VARINT);
                    varint(&mut t, n);
                }
                let mut out = Vec::new();
                len(&mut out, 1, &t);
                out
            }),
            prop_oneof![
                Just(b"laser".to_vec()),
                Just(vec![0xff, 0xfe]),
                Just(Vec::new())
            ]
            .prop_map(|s| {
                let mut out = Vec::new();
                len(&mut out, 2, &s);
                out
            }),
            pose_message().prop_map(|p| {
                let mut out = Vec::new();
                len(&mut out, 3, &p);
                out
            }),
            (4..6u64, any_double()).prop_map(|(number, x)| {
                let mut out = Vec::new();
                key(&mut out, number, FIXED64);
                out.extend_from_slice(&x.to_le_bytes());
                out
            }),
            (
                6..8u64,
                proptest::collection::vec(any_double(), 0..5),
                any::<bool>(),
                0..3usize
            )
                .prop_map(|(number, xs, packed, cut)| {
                    let mut out = Vec::new();
                    let bytes: Vec<u8> = xs.iter().flat_map(|x| x.to_le_bytes()).collect();
                    if packed {
                        len(&mut out, number, &bytes[..bytes.len().saturating_sub(cut)]);
                    } else {
                        for x in xs {
                            key(&mut out, number, FIXED64);
                            out.extend_from_slice(&x.to_le_bytes());
                        }
                    }
                    out
                }),
            (0..12u64, 0..6u8).prop_map(|(number, wire)| {
                let mut out = Vec::new();
                key(&mut out, number, wire);
                varint(&mut out, 3);
                out
            }),
        ]
    }

    fn message_bytes() -> impl Strategy<Value = Vec<u8>> {
        (proptest::collection::vec(any_field(), 0..8), 0..4usize).prop_map(|(fields, cut)| {
            let mut out = fields.concat();
            if cut == 3 && !out.is_empty() {
                out.pop(); // cut short
            }
            out
        })
    }

    /// Two answers as their debug text: equal exactly when every field is, NaN included
    /// (`NaN != NaN` would fail a fair comparison of two NaN angles).
    fn same<T: std::fmt::Debug>(a: &T, b: &T) -> (String, String) {
        (format!("{a:?}"), format!("{b:?}"))
    }

    proptest! {
        /// Whatever the wire reader decodes, the general decoder decodes the same.
        #[test]
        fn the_wire_reader_agrees_with_the_general_decoder(bytes in message_bytes()) {
            let scans = ProtoDecoder::builtin(LASER_SCAN).unwrap();
            if let Some(s) = laser_scan(&bytes) {
                let (a, b) = same(&scans.decode_dynamic(&bytes), &Ok(Message::LaserScan(s)));
                prop_assert_eq!(a, b);
            }
            let poses = ProtoDecoder::builtin(POSE_IN_FRAME).unwrap();
            if let Some(p) = pose_in_frame(&bytes) {
                let (a, b) = same(&poses.decode_dynamic(&bytes), &Ok(Message::PoseInFrame(p)));
                prop_assert_eq!(a, b);
            }
            // and the decoders' answer is the general one's in any case
            let (a, b) = same(&scans.decode(&bytes), &scans.decode_dynamic(&bytes));
            prop_assert_eq!(a, b);
            let (a, b) = same(&poses.decode(&bytes), &poses.decode_dynamic(&bytes));
            prop_assert_eq!(a, b);
        }
    }

    /// posefix's own encoding is read by the wire reader, not handed on.
    #[test]
    fn the_wire_reader_reads_what_posefix_writes() {
        let scan = LaserScan {
            timestamp: Timestamp { sec: 7, nsec: 9 },
            frame_id: "laser".into(),
            pose: Pose {
                position: Vector3 {
                    x: 1.0,
                    y: 2.0,
                    z: 0.0,
                },
                orientation: Quaternion::from_yaw(0.5),
            },
            start_angle: -1.0,
            end_angle: 1.0,
            ranges: vec![1.0, f64::INFINITY, 2.5],
            intensities: vec![],
        };
        assert_eq!(
            laser_scan(&proto::encode_laser_scan(&scan)),
            Some(scan.clone())
        );
        let p = PoseInFrame {
            timestamp: scan.timestamp,
            frame_id: "odom".into(),
            pose: scan.pose,
        };
        assert_eq!(pose_in_frame(&proto::encode_pose_in_frame(&p)), Some(p));
    }
}
