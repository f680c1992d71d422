//! A structural check of a Parquet file before polars reads it.
//!
//! polars trusts the sizes and counts a Parquet file states: a damaged page header that claims
//! 2^40 values makes it reserve that many bits and abort the process, and some other damage
//! fails its assertions. So the file is walked here first, with every length checked against the
//! bytes that remain: the `PAR1` magics and the footer length; the footer's thrift-compact
//! `FileMetaData` (depth and sizes bounded); for every column chunk of every row group, its
//! pages' headers within the chunk's byte range. It must hold that
//! - the row groups' rows add up to the file's, every column chunk has as many values as its
//!   row group has rows (a flat table), and its data pages' values add up to that;
//! - no page claims more than 8 values per uncompressed byte (a bit each) or an uncompressed size
//!   above `max(1 MiB, 1024 x` its compressed size`)`; both hold for any table geomimic writes
//!   or reads (pose columns, text), and keep what polars allocates proportional to the file.
//!
//! Anything else is refused with what was wrong; what passes is then read by polars.

/// A thrift-compact value (only what the check needs is kept).
#[derive(Debug)]
enum Value {
    Int(i64),
    Struct(Vec<(i16, Value)>),
    List(Vec<Value>),
    Other,
}

impl Value {
    fn field(&self, id: i16) -> Option<&Value> {
        match self {
            Self::Struct(f) => f.iter().find(|(i, _)| *i == id).map(|(_, v)| v),
            _ => None,
        }
    }

    fn int(&self, id: i16) -> Option<i64> {
        match self.field(id)? {
            Self::Int(v) => Some(*v),
            _ => None,
        }
    }

    fn list(&self, id: i16) -> &[Value] {
        match self.field(id) {
            Some(Self::List(v)) => v,
            _ => &[],
        }
    }
}

/// A reader of thrift's compact protocol over a slice, every length bounded by what remains.
struct Thrift<'a> {
    data: &'a [u8],
    pos: usize,
}

type R<T> = std::result::Result<T, String>;

impl<'a> Thrift<'a> {
    fn byte(&mut self) -> R<u8> {
        let b = *self
            .data
            .get(self.pos)
            .ok_or_else(|| format!("thrift data ends at byte {}", self.pos))?;
        self.pos += 1;
        Ok(b)
    }

    fn varint(&mut self) -> R<u64> {
        let mut v = 0u64;
        for shift in (0..70).step_by(7) {
            let b = self.byte()?;
            if shift == 63 && b > 1 {
                return Err("a varint longer than 64 bits".into());
            }
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err("a varint longer than 64 bits".into())
    }

    fn zigzag(&mut self) -> R<i64> {
        let v = self.varint()?;
        Ok(((v >> 1) as i64) ^ -((v & 1) as i64))
    }

    fn take(&mut self, n: u64) -> R<&'a [u8]> {
        let left = (self.data.len() - self.pos) as u64;
        if n > left {
            return Err(format!("a length of {n} bytes where {left} remain"));
        }
        let s = &self.data[self.pos..self.pos + n as usize];
        self.pos += n as usize;
        Ok(s)
    }

    fn value(&mut self, kind: u8, depth: usize) -> R<Value> {
        if depth > 32 {
            return Err("thrift structures nested too deep".into());
        }
        Ok(match kind {
            1 | 2 => Value::Other,
            3 => {
                self.byte()?;
                Value::Other
            }
            4..=6 => Value::Int(self.zigzag()?),
            7 => {
                self.take(8)?;
                Value::Other
            }
            8 => {
                let n = self.varint()?;
                self.take(n)?;
                Value::Other
            }
            9 | 10 => {
                let h = self.byte()?;
                let n = match h >> 4 {
                    15 => self.varint()?,
                    n => u64::from(n),
                };
                let elem = h & 0x0f;
                // Every element takes at least a byte.
                if n > (self.data.len() - self.pos) as u64 {
                    return Err(format!("a list of {n} elements in fewer bytes"));
                }
                let mut v = Vec::with_capacity(n as usize);
                for _ in 0..n {
                    v.push(if elem == 1 || elem == 2 {
                        self.byte()?;
                        Value::Other
                    } else {
                        self.value(elem, depth + 1)?
                    });
                }
                Value::List(v)
            }
            11 => {
                let n = self.varint()?;
                if n > (self.data.len() - self.pos) as u64 {
                    return Err(format!("a map of {n} entries in fewer bytes"));
                }
                if n > 0 {
                    let kv = self.byte()?;
                    for _ in 0..n {
                        self.value(kv >> 4, depth + 1)?;
                        self.value(kv & 0x0f, depth + 1)?;
                    }
                }
                Value::Other
            }
            12 => self.structure(depth + 1)?,
            k => return Err(format!("unknown thrift type {k}")),
        })
    }

    fn structure(&mut self, depth: usize) -> R<Value> {
        let mut fields = Vec::new();
        let mut last = 0i16;
        loop {
            let h = self.byte()?;
            if h == 0 {
                return Ok(Value::Struct(fields));
            }
            let delta = h >> 4;
            let id = if delta == 0 {
                i16::try_from(self.zigzag()?).map_err(|_| "a field id out of range")?
            } else {
                last.checked_add(i16::from(delta))
                    .ok_or("a field id out of range")?
            };
            last = id;
            let v = self.value(h & 0x0f, depth)?;
            fields.push((id, v));
        }
    }
}

/// Checks `bytes` as a flat Parquet table; the error says what is wrong.
pub fn check(bytes: &[u8]) -> R<()> {
    let n = bytes.len();
    if n < 12 || &bytes[..4] != b"PAR1" || &bytes[n - 4..] != b"PAR1" {
        return Err("not a Parquet file (no PAR1 at both ends)".into());
    }
    let meta_len =
        u32::from_le_bytes([bytes[n - 8], bytes[n - 7], bytes[n - 6], bytes[n - 5]]) as usize;
    if meta_len > n - 12 {
        return Err(format!(
            "the footer claims {meta_len} bytes, the file has {n}"
        ));
    }
    let meta_start = n - 8 - meta_len;
    let meta = Thrift {
        data: &bytes[meta_start..n - 8],
        pos: 0,
    }
    .structure(0)
    .map_err(|e| format!("footer: {e}"))?;
    let rows = meta.int(3).ok_or("footer: no row count")?;
    if rows < 0 {
        return Err(format!("footer: {rows} rows"));
    }
    let mut total = 0i64;
    for (g, group) in meta.list(4).iter().enumerate() {
        let group_rows = group
            .int(3)
            .ok_or_else(|| format!("row group {g}: no row count"))?;
        if group_rows < 0 {
            return Err(format!("row group {g}: {group_rows} rows"));
        }
        total = total.saturating_add(group_rows);
        for (c, chunk) in group.list(1).iter().enumerate() {
            let at = |what: String| format!("row group {g}, column {c}: {what}");
            let m = chunk.field(3).ok_or_else(|| at("no metadata".into()))?;
            let values = m.int(5).ok_or_else(|| at("no value count".into()))?;
            if values != group_rows {
                return Err(at(format!(
                    "{values} values in a group of {group_rows} rows"
                )));
            }
            let size = m.int(7).ok_or_else(|| at("no compressed size".into()))?;
            let data_page = m.int(9).ok_or_else(|| at("no data page offset".into()))?;
            let start = match m.int(11) {
                Some(d) if d > 0 && d < data_page => d,
                _ => data_page,
            };
            if start < 4 || size < 0 || start.saturating_add(size) > meta_start as i64 {
                return Err(at(format!(
                    "pages at {start}..{} outside the data ({meta_start} bytes)",
                    start.saturating_add(size)
                )));
            }
            let (start, end) = (start as usize, (start + size) as usize);
            let mut t = Thrift {
                data: &bytes[..end],
                pos: start,
            };
            let mut counted = 0i64;
            while t.pos < end {
                let page_at = t.pos;
                let h = t
                    .structure(0)
                    .map_err(|e| at(format!("page at {page_at}: {e}")))?;
                let bad = |what: String| at(format!("page at {page_at}: {what}"));
                let plain = h.int(2).ok_or_else(|| bad("no size".into()))?;
                let packed = h.int(3).ok_or_else(|| bad("no compressed size".into()))?;
                if plain < 0 || packed < 0 {
                    return Err(bad(format!("sizes {plain} and {packed}")));
                }
                if plain > (1 << 20).max(packed.saturating_mul(1024)) {
                    return Err(bad(format!(
                        "{plain} bytes uncompressed from {packed} compressed"
                    )));
                }
                let page_values = h.field(5).or_else(|| h.field(8)).and_then(|d| d.int(1));
                if let Some(v) = page_values {
                    if v < 0 || v > plain.saturating_mul(8).saturating_add(8) {
                        return Err(bad(format!("{v} values in {plain} bytes")));
                    }
                    counted = counted.saturating_add(v);
                }
                if let Some(v) = h.field(7).and_then(|d| d.int(1))
                    && (v < 0 || v > plain.saturating_mul(8).saturating_add(8))
                {
                    return Err(bad(format!("a dictionary of {v} values in {plain} bytes")));
                }
                t.take(packed as u64)
                    .map_err(|e| bad(format!("its data: {e}")))?;
            }
            if counted != values {
                return Err(at(format!(
                    "its pages hold {counted} values, its metadata says {values}"
                )));
            }
        }
    }
    if total != rows {
        return Err(format!(
            "the row groups hold {total} rows, the footer says {rows}"
        ));
    }
    Ok(())
}
