//! NumPy `.npz` archives (what `np.savez` writes: a ZIP of `.npy` members, stored), with the
//! `.npy` v1.0 format: magic, header dict, little-endian C-order data. Enough of the format for
//! MuscleMimic / LocoMuJoCo trajectories: f4, f8, i4, i8 and fixed-width unicode (`<U`).

use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::path::Path;

use super::IoError;

/// An array's values.
#[derive(Debug, Clone, PartialEq)]
pub enum NpyData {
    F32(Vec<f32>),
    F64(Vec<f64>),
    I32(Vec<i32>),
    I64(Vec<i64>),
    Str(Vec<String>),
}

/// An n-dimensional array (shape `[]` is a scalar).
#[derive(Debug, Clone, PartialEq)]
pub struct NpyArray {
    pub shape: Vec<usize>,
    pub data: NpyData,
}

impl NpyArray {
    pub fn scalar_f64(v: f64) -> NpyArray {
        NpyArray {
            shape: vec![],
            data: NpyData::F64(vec![v]),
        }
    }
    pub fn scalar_i64(v: i64) -> NpyArray {
        NpyArray {
            shape: vec![],
            data: NpyData::I64(vec![v]),
        }
    }
    pub fn strings(v: Vec<String>) -> NpyArray {
        NpyArray {
            shape: vec![v.len()],
            data: NpyData::Str(v),
        }
    }

    /// Numeric values as f64 (None for strings).
    pub fn to_f64(&self) -> Option<Vec<f64>> {
        match &self.data {
            NpyData::F32(v) => Some(v.iter().map(|&x| x as f64).collect()),
            NpyData::F64(v) => Some(v.clone()),
            NpyData::I32(v) => Some(v.iter().map(|&x| x as f64).collect()),
            NpyData::I64(v) => Some(v.iter().map(|&x| x as f64).collect()),
            NpyData::Str(_) => None,
        }
    }
    /// The strings of a `<U` array.
    pub fn as_strings(&self) -> Option<&[String]> {
        match &self.data {
            NpyData::Str(v) => Some(v),
            _ => None,
        }
    }

    fn descr(&self) -> String {
        match &self.data {
            NpyData::F32(_) => "<f4".into(),
            NpyData::F64(_) => "<f8".into(),
            NpyData::I32(_) => "<i4".into(),
            NpyData::I64(_) => "<i8".into(),
            NpyData::Str(v) => format!(
                "<U{}",
                v.iter()
                    .map(|s| s.chars().count())
                    .max()
                    .unwrap_or(0)
                    .max(1)
            ),
        }
    }

    /// The `.npy` bytes.
    pub fn to_npy(&self) -> Vec<u8> {
        let shape = match self.shape.len() {
            0 => "()".to_owned(),
            1 => format!("({},)", self.shape[0]),
            _ => format!(
                "({})",
                self.shape
                    .iter()
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        };
        let descr = self.descr();
        let mut header =
            format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
        // Magic (6) + version (2) + length (2) + header, padded with spaces and a newline to 64.
        let total = 10 + header.len() + 1;
        header.push_str(&" ".repeat((64 - total % 64) % 64));
        header.push('\n');
        let mut out = b"\x93NUMPY\x01\x00".to_vec();
        out.extend_from_slice(&(header.len() as u16).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        match &self.data {
            NpyData::F32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            NpyData::F64(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            NpyData::I32(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            NpyData::I64(v) => v
                .iter()
                .for_each(|x| out.extend_from_slice(&x.to_le_bytes())),
            NpyData::Str(v) => {
                let width: usize = descr[2..].parse().expect("width");
                for s in v {
                    let mut n = 0;
                    for c in s.chars() {
                        out.extend_from_slice(&(c as u32).to_le_bytes());
                        n += 1;
                    }
                    out.extend(std::iter::repeat_n(0u8, 4 * (width - n)));
                }
            }
        }
        out
    }

    /// Parses `.npy` bytes; `what` names the member in errors.
    pub fn from_npy(bytes: &[u8], what: &str) -> Result<NpyArray, String> {
        if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
            return Err(format!("{what}: not a .npy array"));
        }
        let (hlen, start) = match bytes[6] {
            1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
            2 | 3 => (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            ),
            v => return Err(format!("{what}: .npy version {v} is not supported")),
        };
        let header = std::str::from_utf8(
            bytes
                .get(start..start + hlen)
                .ok_or(format!("{what}: truncated header"))?,
        )
        .map_err(|e| format!("{what}: {e}"))?;
        let field = |key: &str| -> Result<&str, String> {
            let i = header
                .find(&format!("'{key}':"))
                .ok_or(format!("{what}: header lacks `{key}`"))?;
            Ok(header[i + key.len() + 3..].trim_start())
        };
        let descr = field("descr")?
            .trim_start_matches('\'')
            .split('\'')
            .next()
            .unwrap_or_default()
            .to_owned();
        if field("fortran_order")?.starts_with("True") {
            return Err(format!("{what}: Fortran order is not supported"));
        }
        let s = field("shape")?;
        let s = &s[1..s.find(')').ok_or(format!("{what}: malformed shape"))?];
        let shape: Vec<usize> = s
            .split(',')
            .map(str::trim)
            .filter(|x| !x.is_empty())
            .map(|x| x.parse().map_err(|_| format!("{what}: malformed shape")))
            .collect::<Result<_, _>>()?;
        let count: usize = shape.iter().product();
        let body = &bytes[start + hlen..];
        let need = |size: usize| {
            if body.len() < count * size {
                Err(format!(
                    "{what}: {} bytes of data, {} needed",
                    body.len(),
                    count * size
                ))
            } else {
                Ok(())
            }
        };
        let data = match descr.as_str() {
            "<f4" => {
                need(4)?;
                NpyData::F32(
                    body.chunks_exact(4)
                        .take(count)
                        .map(|c| f32::from_le_bytes(c.try_into().expect("4")))
                        .collect(),
                )
            }
            "<f8" => {
                need(8)?;
                NpyData::F64(
                    body.chunks_exact(8)
                        .take(count)
                        .map(|c| f64::from_le_bytes(c.try_into().expect("8")))
                        .collect(),
                )
            }
            "<i4" => {
                need(4)?;
                NpyData::I32(
                    body.chunks_exact(4)
                        .take(count)
                        .map(|c| i32::from_le_bytes(c.try_into().expect("4")))
                        .collect(),
                )
            }
            "<i8" => {
                need(8)?;
                NpyData::I64(
                    body.chunks_exact(8)
                        .take(count)
                        .map(|c| i64::from_le_bytes(c.try_into().expect("8")))
                        .collect(),
                )
            }
            d if d.starts_with("<U") => {
                let width: usize = d[2..].parse().map_err(|_| format!("{what}: dtype {d}"))?;
                need(4 * width)?;
                NpyData::Str(
                    body.chunks_exact(4 * width.max(1))
                        .take(count)
                        .map(|c| {
                            c.chunks_exact(4)
                                .map(|u| u32::from_le_bytes(u.try_into().expect("4")))
                                .take_while(|&u| u != 0)
                                .filter_map(char::from_u32)
                                .collect()
                        })
                        .collect(),
                )
            }
            other => return Err(format!("{what}: dtype {other} is not supported")),
        };
        Ok(NpyArray { shape, data })
    }
}

/// A trajectory's frame rate (`frequency`, Hz) and its clips as frame ranges (`split_points`:
/// each clip's first frame, then the total; one clip when absent), for `frames` frames.
pub fn trajectory_clips(
    arrays: &BTreeMap<String, NpyArray>,
    frames: usize,
) -> Result<(f64, Vec<std::ops::Range<usize>>), String> {
    let fps = arrays
        .get("frequency")
        .ok_or("no `frequency` array (not a trajectory .npz)")?
        .to_f64()
        .and_then(|v| v.first().copied())
        .unwrap_or(f64::NAN);
    if !(fps.is_finite() && fps > 0.0) {
        return Err(format!("frequency {fps} is not a rate in Hz"));
    }
    let splits: Vec<usize> = match arrays.get("split_points") {
        Some(s) => s
            .to_f64()
            .ok_or("`split_points` is not numeric")?
            .iter()
            .map(|&x| x as usize)
            .collect(),
        None => vec![0, frames],
    };
    if splits.len() < 2
        || splits.windows(2).any(|w| w[0] >= w[1])
        || splits[splits.len() - 1] > frames
    {
        return Err(format!(
            "split_points {splits:?} do not cut {frames} frames into clips"
        ));
    }
    Ok((fps, splits.windows(2).map(|w| w[0]..w[1]).collect()))
}

/// Writes an `.npz` (stored members `NAME.npy`, as `np.savez`) atomically.
pub fn write(path: &Path, arrays: &[(&str, NpyArray)], overwrite: bool) -> Result<(), IoError> {
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut zip = zip::ZipWriter::new(&mut buf);
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Stored)
            .last_modified_time(zip::DateTime::default());
        for (name, a) in arrays {
            let io = |e: std::io::Error| IoError::Io {
                path: path.to_path_buf(),
                source: e,
            };
            zip.start_file(format!("{name}.npy"), options)
                .map_err(|e| io(std::io::Error::other(e)))?;
            zip.write_all(&a.to_npy()).map_err(io)?;
        }
        zip.finish().map_err(|e| IoError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(e),
        })?;
    }
    super::write_atomic(path, buf.get_ref(), overwrite)
}

/// Reads every array of an `.npz`.
pub fn read(path: &Path) -> Result<BTreeMap<String, NpyArray>, IoError> {
    let parse = |message: String| IoError::Parse {
        path: path.to_path_buf(),
        line: 0,
        message,
    };
    let file = std::fs::File::open(path).map_err(|e| IoError::Io {
        path: path.to_path_buf(),
        source: e,
    })?;
    let mut zip = zip::ZipArchive::new(file).map_err(|e| parse(e.to_string()))?;
    let mut out = BTreeMap::new();
    for i in 0..zip.len() {
        let mut f = zip.by_index(i).map_err(|e| parse(e.to_string()))?;
        let name = f
            .name()
            .map_err(|e| parse(e.to_string()))?
            .trim_end_matches(".npy")
            .to_owned();
        let mut bytes = Vec::new();
        f.read_to_end(&mut bytes).map_err(|e| IoError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
        out.insert(
            name.clone(),
            NpyArray::from_npy(&bytes, &name).map_err(parse)?,
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_numpys_layout() {
        // np.save of np.zeros((2, 3), '<f8') starts with this 128-byte-aligned header in NumPy 1.x.
        let a = NpyArray {
            shape: vec![2, 3],
            data: NpyData::F64(vec![0.0; 6]),
        };
        let b = a.to_npy();
        assert_eq!(&b[..8], b"\x93NUMPY\x01\x00");
        let hlen = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hlen) % 64, 0);
        let header = std::str::from_utf8(&b[10..10 + hlen]).unwrap();
        assert!(header.starts_with("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }"));
        assert!(header.ends_with('\n'));
        assert_eq!(b.len(), 10 + hlen + 48);
    }

    #[test]
    fn arrays_round_trip() {
        for a in [
            NpyArray {
                shape: vec![2, 2],
                data: NpyData::F32(vec![1.0, -2.5, 3.25, 0.0]),
            },
            NpyArray::scalar_f64(100.0),
            NpyArray::scalar_i64(-7),
            NpyArray {
                shape: vec![3],
                data: NpyData::I32(vec![0, 5, 9]),
            },
            NpyArray::strings(vec!["root".into(), "knee_angle_r".into(), "é".into()]),
        ] {
            assert_eq!(NpyArray::from_npy(&a.to_npy(), "t").unwrap(), a);
        }
    }
}
