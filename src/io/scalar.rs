//! Binary scalar types of the file formats (VTK, PLY) and their decoding.

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ty {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Ty {
    /// From a type name as VTK (XML or legacy) or PLY spell it.
    pub fn from_name(s: &str) -> Option<Ty> {
        Some(match s.to_ascii_lowercase().as_str() {
            "int8" | "char" => Ty::I8,
            "uint8" | "unsigned_char" | "uchar" => Ty::U8,
            "int16" | "short" => Ty::I16,
            "uint16" | "unsigned_short" | "ushort" => Ty::U16,
            "int32" | "int" => Ty::I32,
            "uint32" | "unsigned_int" | "uint" => Ty::U32,
            "int64" | "long" | "vtktypeint64" | "long_long" => Ty::I64,
            // VTK's legacy writer stores vtkIdType arrays as 32-bit ints.
            "vtkidtype" => Ty::I32,
            "uint64" | "unsigned_long" | "vtktypeuint64" | "unsigned_long_long" => Ty::U64,
            "float32" | "float" => Ty::F32,
            "float64" | "double" => Ty::F64,
            "vtktypeint32" => Ty::I32,
            _ => return None,
        })
    }
    pub fn size(self) -> usize {
        match self {
            Ty::I8 | Ty::U8 => 1,
            Ty::I16 | Ty::U16 => 2,
            Ty::I32 | Ty::U32 | Ty::F32 => 4,
            Ty::I64 | Ty::U64 | Ty::F64 => 8,
        }
    }
    pub fn is_float(self) -> bool {
        matches!(self, Ty::F32 | Ty::F64)
    }
    /// Decode consecutive values (little endian unless `big_endian`).
    pub fn decode(self, b: &[u8], big_endian: bool) -> Vec<f64> {
        self.words(b, big_endian).map(|a| self.float(a)).collect()
    }
    /// Decode consecutive integers exactly, without the detour through f64
    /// (which rounds past 2^53). A UInt64 above `i64::MAX` saturates there,
    /// which every index or count check refuses. Floating types are
    /// truncated toward zero: callers that need integers ask for an integer type.
    pub fn decode_int(self, b: &[u8], big_endian: bool) -> Vec<i64> {
        self.words(b, big_endian)
            .map(|a| match self.int(a) {
                Some(i) => i.clamp(i64::MIN as i128, i64::MAX as i128) as i64,
                None => self.float(a) as i64,
            })
            .collect()
    }
    /// One value of an integer type, exact (None for the floating types).
    fn int(self, a: [u8; 8]) -> Option<i128> {
        Some(match self {
            Ty::I8 => a[0] as i8 as i128,
            Ty::U8 => a[0] as i128,
            Ty::I16 => i16::from_le_bytes([a[0], a[1]]) as i128,
            Ty::U16 => u16::from_le_bytes([a[0], a[1]]) as i128,
            Ty::I32 => i32::from_le_bytes([a[0], a[1], a[2], a[3]]) as i128,
            Ty::U32 => u32::from_le_bytes([a[0], a[1], a[2], a[3]]) as i128,
            Ty::I64 => i64::from_le_bytes(a) as i128,
            Ty::U64 => u64::from_le_bytes(a) as i128,
            Ty::F32 | Ty::F64 => return None,
        })
    }
    /// One value as f64 (integers rounded to the nearest f64 past 2^53).
    fn float(self, a: [u8; 8]) -> f64 {
        match self {
            Ty::F32 => f32::from_le_bytes([a[0], a[1], a[2], a[3]]) as f64,
            Ty::F64 => f64::from_le_bytes(a),
            _ => self.int(a).map_or(f64::NAN, |i| i as f64),
        }
    }
    /// Each value's bytes, little endian, zero-padded to 8.
    fn words(self, b: &[u8], big_endian: bool) -> impl Iterator<Item = [u8; 8]> + '_ {
        let n = self.size();
        b.chunks_exact(n).map(move |c| {
            let mut a = [0u8; 8];
            a[..n].copy_from_slice(c);
            if big_endian {
                a[..n].reverse();
            }
            a
        })
    }
}
