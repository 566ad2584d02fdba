//! A small `.npz` reader: numbered arrays by name, converted to f64 or i64 in C order.

use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::path::{Path, PathBuf};

use npyz::{DType, NpyFile, Order, TypeChar};

use super::BodyError;

/// An array read from an archive: its shape and its values in C (row-major) order.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Array<T> {
    pub shape: Vec<usize>,
    pub data: Vec<T>,
}

/// An open `.npz` archive (a zip of `.npy` files, stored or deflated).
pub(crate) struct Npz<R: Read + Seek> {
    /// The file, or a label for an archive in memory, for messages.
    path: PathBuf,
    archive: zip::ZipArchive<R>,
}

impl Npz<BufReader<File>> {
    pub fn open(path: &Path) -> Result<Self, BodyError> {
        let file = File::open(path).map_err(|e| BodyError::Io {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Self::new(path, BufReader::new(file))
    }
}

impl<R: Read + Seek> Npz<R> {
    pub fn new(path: &Path, reader: R) -> Result<Self, BodyError> {
        let archive = zip::ZipArchive::new(reader).map_err(|e| BodyError::NotNpz {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(Self {
            path: path.to_path_buf(),
            archive,
        })
    }

    fn bad(&self, key: &str, message: impl Into<String>) -> BodyError {
        BodyError::BadArray {
            path: self.path.clone(),
            key: key.to_string(),
            message: message.into(),
        }
    }

    fn open_array(
        &mut self,
        key: &str,
    ) -> Result<Option<NpyFile<std::io::Cursor<Vec<u8>>>>, BodyError> {
        let entry = format!("{key}.npy");
        let read = match self.archive.by_name(&entry) {
            Ok(mut file) => {
                let mut bytes = Vec::with_capacity(file.size() as usize);
                file.read_to_end(&mut bytes)
                    .map(|_| bytes)
                    .map_err(|e| format!("cannot decompress: {e}"))
            }
            Err(zip::result::ZipError::FileNotFound) => return Ok(None),
            Err(e) => Err(e.to_string()),
        };
        let bytes = read.map_err(|m| self.bad(key, m))?;
        let npy = NpyFile::new(std::io::Cursor::new(bytes))
            .map_err(|e| self.bad(key, format!("not a .npy array: {e}")))?;
        if npy.uses_pickled_array() {
            return Err(self.bad(
                key,
                "is a pickled object array, which cannot be read without Python",
            ));
        }
        Ok(Some(npy))
    }

    /// A floating-point (or integer) array as f64, or `None` if the key is absent.
    pub fn f64(&mut self, key: &str) -> Result<Option<Array<f64>>, BodyError> {
        let Some(npy) = self.open_array(key)? else {
            return Ok(None);
        };
        let (shape, order, dtype) = (to_usize(npy.shape()), npy.order(), npy.dtype());
        let data: Vec<f64> = match scalar(&dtype) {
            Some((TypeChar::Float, 4)) => {
                read::<f32, _>(npy).map(|v| v.into_iter().map(f64::from).collect())
            }
            Some((TypeChar::Float, 8)) => read::<f64, _>(npy),
            Some((TypeChar::Int | TypeChar::Uint, _)) => {
                return self.i64_from(key, npy).map(|a| {
                    Some(Array {
                        shape: a.shape,
                        data: a.data.into_iter().map(|v| v as f64).collect(),
                    })
                })
            }
            _ => {
                return Err(self.bad(
                    key,
                    format!("has dtype {dtype:?}; expected float32 or float64"),
                ))
            }
        }
        .map_err(|e| self.bad(key, format!("cannot read values: {e}")))?;
        Ok(Some(to_c_order(shape, order, data)))
    }

    /// An integer array as i64 (uint32 and uint64 values kept as unsigned), or `None` if absent.
    pub fn i64(&mut self, key: &str) -> Result<Option<Array<i64>>, BodyError> {
        match self.open_array(key)? {
            None => Ok(None),
            Some(npy) => self.i64_from(key, npy).map(Some),
        }
    }

    fn i64_from<T: Read>(&self, key: &str, npy: NpyFile<T>) -> Result<Array<i64>, BodyError> {
        let (shape, order, dtype) = (to_usize(npy.shape()), npy.order(), npy.dtype());
        let data: Result<Vec<i64>, _> = match scalar(&dtype) {
            Some((TypeChar::Int, 4)) => {
                read::<i32, _>(npy).map(|v| v.into_iter().map(i64::from).collect())
            }
            Some((TypeChar::Int, 8)) => read::<i64, _>(npy),
            Some((TypeChar::Uint, 4)) => {
                read::<u32, _>(npy).map(|v| v.into_iter().map(i64::from).collect())
            }
            Some((TypeChar::Uint, 8)) => {
                read::<u64, _>(npy).map(|v| v.into_iter().map(|x| x as i64).collect())
            }
            _ => {
                return Err(self.bad(
                    key,
                    format!("has dtype {dtype:?}; expected int32, int64, uint32 or uint64"),
                ))
            }
        };
        let data = data.map_err(|e| self.bad(key, format!("cannot read values: {e}")))?;
        Ok(to_c_order(shape, order, data))
    }
}

fn to_usize(shape: &[u64]) -> Vec<usize> {
    shape.iter().map(|&d| d as usize).collect()
}

fn scalar(dtype: &DType) -> Option<(TypeChar, u64)> {
    match dtype {
        DType::Plain(t) => Some((t.type_char(), t.size_field())),
        _ => None,
    }
}

fn read<T: npyz::Deserialize, R: Read>(npy: NpyFile<R>) -> std::io::Result<Vec<T>> {
    npy.into_vec::<T>()
}

/// Reorders Fortran-order data into C order.
fn to_c_order<T: Copy>(shape: Vec<usize>, order: Order, data: Vec<T>) -> Array<T> {
    if order == Order::C || shape.len() < 2 {
        return Array { shape, data };
    }
    let n = data.len();
    let mut out = Vec::with_capacity(n);
    // C index → Fortran offset, by counting in C order.
    let mut index = vec![0usize; shape.len()];
    let mut f_strides = vec![1usize; shape.len()];
    for d in 1..shape.len() {
        f_strides[d] = f_strides[d - 1] * shape[d - 1];
    }
    for _ in 0..n {
        let offset: usize = index.iter().zip(&f_strides).map(|(i, s)| i * s).sum();
        out.push(data[offset]);
        for d in (0..shape.len()).rev() {
            index[d] += 1;
            if index[d] < shape[d] {
                break;
            }
            index[d] = 0;
        }
    }
    Array { shape, data: out }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fortran_order_becomes_c_order() {
        // [[1, 2, 3], [4, 5, 6]] stored column-major is 1 4 2 5 3 6.
        let a = to_c_order(vec![2, 3], Order::Fortran, vec![1, 4, 2, 5, 3, 6]);
        assert_eq!(a.data, vec![1, 2, 3, 4, 5, 6]);
    }
}
