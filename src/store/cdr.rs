//! ROS 2 messages in CDR (XCDR1, as ROS 2 writes them): a 4-byte encapsulation header (`00 01`
//! little-endian, `00 00` big-endian), then the fields, each aligned to its size relative to the
//! end of the header; strings are a u32 length (counting the terminating NUL) and the bytes;
//! sequences a u32 count and the elements; nested messages are their fields in order.
//!
//! Decoding: `sensor_msgs/msg/JointState` (either byte order). Encoding ([`CdrWriter`], little
//! endian): `sensor_msgs/msg/JointState`, `geometry_msgs/msg/PoseStamped`,
//! `tf2_msgs/msg/TFMessage` and `std_msgs/msg/String`, with their `ros2msg` definitions
//! ([`definition`]) as rosbag2 stores them in a bag's schema records.

use crate::store::schema::{Header, JointState, Pose, RosTime};

struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> Cursor<'a> {
    fn align(&mut self, n: usize) {
        let rel = self.pos - 4;
        self.pos += (n - rel % n) % n;
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|e| *e <= self.data.len())
            .ok_or_else(|| format!("truncated at byte {} reading {what}", self.pos))?;
        let s = &self.data[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn u32(&mut self, what: &str) -> Result<u32, String> {
        self.align(4);
        let b: [u8; 4] = self
            .take(4, what)?
            .try_into()
            .map_err(|_| format!("bad {what}"))?;
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    fn f64(&mut self, what: &str) -> Result<f64, String> {
        self.align(8);
        let b: [u8; 8] = self
            .take(8, what)?
            .try_into()
            .map_err(|_| format!("bad {what}"))?;
        Ok(if self.little {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    fn string(&mut self, what: &str) -> Result<String, String> {
        let n = self.u32(what)? as usize;
        let bytes = self.take(n, what)?;
        let bytes = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        String::from_utf8(bytes.to_vec()).map_err(|_| format!("{what} is not UTF-8"))
    }

    fn count(&mut self, what: &str, elem: usize) -> Result<usize, String> {
        let n = self.u32(what)? as usize;
        // A count that cannot fit in the rest of the message is damage, not a huge allocation.
        if n.saturating_mul(elem) > self.data.len().saturating_sub(self.pos) {
            return Err(format!("{what}: count {n} exceeds the message"));
        }
        Ok(n)
    }

    fn doubles(&mut self, what: &str) -> Result<Vec<f64>, String> {
        let n = self.count(what, 8)?;
        (0..n).map(|_| self.f64(what)).collect()
    }
}

/// Decodes a CDR-serialised `sensor_msgs/msg/JointState`; the error says what was being read.
pub fn decode_joint_state(data: &[u8]) -> Result<JointState, String> {
    if data.len() < 4 {
        return Err("shorter than the CDR encapsulation header".into());
    }
    let little = match (data[0], data[1]) {
        (0, 1) | (0, 3) => true,
        (0, 0) | (0, 2) => false,
        (a, b) => return Err(format!("unknown CDR encapsulation {a:02x} {b:02x}")),
    };
    let mut c = Cursor {
        data,
        pos: 4,
        little,
    };
    let sec = c.u32("header.stamp.sec")? as i32;
    let nanosec = c.u32("header.stamp.nanosec")?;
    let frame_id = c.string("header.frame_id")?;
    let n = c.count("name", 4)?;
    let name = (0..n)
        .map(|_| c.string("name"))
        .collect::<Result<Vec<_>, _>>()?;
    let position = c.doubles("position")?;
    let velocity = c.doubles("velocity")?;
    let effort = c.doubles("effort")?;
    Ok(JointState {
        header: Header {
            stamp: RosTime {
                sec: i64::from(sec),
                nanosec,
            },
            frame_id,
        },
        name,
        position,
        velocity,
        effort,
    })
}

/// A CDR message being written, little endian (encapsulation `00 01 00 00`).
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self {
            buf: vec![0, 1, 0, 0],
        }
    }
}

impl CdrWriter {
    /// Pads with zeros to a multiple of `n` bytes after the encapsulation header.
    fn align(&mut self, n: usize) {
        let rel = self.buf.len() - 4;
        self.buf.resize(self.buf.len() + (n - rel % n) % n, 0);
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    fn doubles(&mut self, v: &[f64]) {
        self.u32(v.len() as u32);
        for x in v {
            self.f64(*x);
        }
    }

    /// `std_msgs/msg/Header`: `builtin_interfaces/Time stamp` (`int32 sec`, `uint32 nanosec`)
    /// and `string frame_id`.
    fn header(&mut self, stamp: Stamp, frame_id: &str) {
        self.i32(stamp.sec);
        self.u32(stamp.nanosec);
        self.string(frame_id);
    }

    /// `geometry_msgs/msg/Vector3` or `Point` (`x y z`) then `Quaternion` (`x y z w`).
    fn pose(&mut self, p: &Pose) {
        for v in [p.position.x, p.position.y, p.position.z] {
            self.f64(v);
        }
        let q = &p.orientation;
        for v in [q.x, q.y, q.z, q.w] {
            self.f64(v);
        }
    }

    /// The message's bytes.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// A ROS 2 time stamp (`builtin_interfaces/msg/Time`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, below 1e9.
    pub nanosec: u32,
}

impl Stamp {
    /// `ns` nanoseconds, or `None` past `int32` seconds (2038 for times since 1970).
    pub fn from_nanos(ns: u64) -> Option<Self> {
        Some(Self {
            sec: i32::try_from(ns / 1_000_000_000).ok()?,
            nanosec: (ns % 1_000_000_000) as u32,
        })
    }
}

/// A `sensor_msgs/msg/JointState` stamped `stamp` (the frame, names, positions, velocities and
/// efforts of `js`).
pub fn encode_joint_state(stamp: Stamp, js: &JointState) -> Vec<u8> {
    let mut w = CdrWriter::default();
    w.header(stamp, &js.header.frame_id);
    w.u32(js.name.len() as u32);
    for n in &js.name {
        w.string(n);
    }
    w.doubles(&js.position);
    w.doubles(&js.velocity);
    w.doubles(&js.effort);
    w.finish()
}

/// A `geometry_msgs/msg/PoseStamped`.
pub fn encode_pose_stamped(stamp: Stamp, frame_id: &str, pose: &Pose) -> Vec<u8> {
    let mut w = CdrWriter::default();
    w.header(stamp, frame_id);
    w.pose(pose);
    w.finish()
}

/// One `geometry_msgs/msg/TransformStamped` of a [`encode_tf_message`].
#[derive(Debug, Clone, PartialEq)]
pub struct Transform<'a> {
    /// Stamp.
    pub stamp: Stamp,
    /// Parent frame.
    pub parent: &'a str,
    /// Child frame.
    pub child: &'a str,
    /// The child's pose in the parent (translation, rotation).
    pub pose: Pose,
}

/// A `tf2_msgs/msg/TFMessage` of `transforms`.
pub fn encode_tf_message(transforms: &[Transform<'_>]) -> Vec<u8> {
    let mut w = CdrWriter::default();
    w.u32(transforms.len() as u32);
    for t in transforms {
        w.header(t.stamp, t.parent);
        w.string(t.child);
        w.pose(&t.pose);
    }
    w.finish()
}

/// A `std_msgs/msg/String`.
pub fn encode_string(data: &str) -> Vec<u8> {
    let mut w = CdrWriter::default();
    w.string(data);
    w.finish()
}

/// The message types [`definition`] knows.
pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";
/// `geometry_msgs/msg/PoseStamped`.
pub const POSE_STAMPED: &str = "geometry_msgs/msg/PoseStamped";
/// `tf2_msgs/msg/TFMessage`.
pub const TF_MESSAGE: &str = "tf2_msgs/msg/TFMessage";
/// `std_msgs/msg/String`.
pub const STRING: &str = "std_msgs/msg/String";

/// The fields of each message type involved (ROS 2 Humble's `.msg` files without comments).
const FIELDS: [(&str, &str); 12] = [
    (
        "sensor_msgs/msg/JointState",
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort",
    ),
    (
        "geometry_msgs/msg/PoseStamped",
        "std_msgs/Header header\ngeometry_msgs/Pose pose",
    ),
    (
        "tf2_msgs/msg/TFMessage",
        "geometry_msgs/TransformStamped[] transforms",
    ),
    ("std_msgs/msg/String", "string data"),
    (
        "std_msgs/msg/Header",
        "builtin_interfaces/Time stamp\nstring frame_id",
    ),
    ("builtin_interfaces/msg/Time", "int32 sec\nuint32 nanosec"),
    (
        "geometry_msgs/msg/Pose",
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation",
    ),
    ("geometry_msgs/msg/Point", "float64 x\nfloat64 y\nfloat64 z"),
    (
        "geometry_msgs/msg/Quaternion",
        "float64 x\nfloat64 y\nfloat64 z\nfloat64 w",
    ),
    (
        "geometry_msgs/msg/TransformStamped",
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform",
    ),
    (
        "geometry_msgs/msg/Transform",
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation",
    ),
    (
        "geometry_msgs/msg/Vector3",
        "float64 x\nfloat64 y\nfloat64 z",
    ),
];

/// The fields of `name` (`pkg/msg/Type`), if known.
fn fields(name: &str) -> Option<&'static str> {
    FIELDS.iter().find(|(n, _)| *n == name).map(|(_, f)| *f)
}

/// The full name (`pkg/msg/Type`) of a field's type as the `.msg` files write it
/// (`pkg/Type`, possibly with `[]`), or `None` for a primitive.
fn nested(field: &str) -> Option<String> {
    let ty = field.split_whitespace().next()?.trim_end_matches("[]");
    let (pkg, t) = ty.split_once('/')?;
    Some(format!("{pkg}/msg/{t}"))
}

/// The `ros2msg` definition of `name` as rosbag2 writes it into a schema record: its fields,
/// then each type it uses (depth first, each once) after a line of 80 `=` and
/// `MSG: pkg/Type`. `None` for a type not in the list above.
pub fn definition(name: &str) -> Option<String> {
    let mut out = fields(name)?.to_string();
    let mut seen = vec![name.to_string()];
    let mut stack: Vec<String> = fields(name)?.lines().rev().filter_map(nested).collect();
    while let Some(dep) = stack.pop() {
        if seen.contains(&dep) {
            continue;
        }
        let f = fields(&dep)?;
        out.push('\n');
        out.push_str(&"=".repeat(80));
        out.push_str(&format!("\nMSG: {}\n{f}", dep.replacen("/msg/", "/", 1)));
        stack.extend(f.lines().rev().filter_map(nested));
        seen.push(dep);
    }
    out.push('\n');
    Some(out)
}
