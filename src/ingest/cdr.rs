//! Decoding `sensor_msgs/msg/JointState` from CDR (XCDR1, as ROS 2 writes it): a 4-byte
//! encapsulation header (`00 01` little-endian, `00 00` big-endian), then the fields, each
//! aligned to its size relative to the end of the header; strings are a u32 length (counting
//! the terminating NUL) and the bytes; sequences a u32 count and the elements.

use crate::store::schema::{Header, JointState, RosTime};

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
