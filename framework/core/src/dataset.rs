//! Datasets of observations written by `Collect` stages (`frames.rlds`) and read by abstractions.
//!
//! Format: a 64-byte little-endian header — magic `RLRTDSET`, format version (u32), element type
//! (u8: 0 = u8, 1 = f32), number of dimensions (u8, ≤ 4), two reserved bytes, frame count (u64),
//! four dimensions (u64 each, unused ones 0), zero padding — then the frames, contiguous and
//! row-major. Frames are read by random access (`pread`), so a dataset larger than memory is fine.

use crate::obs::{Obs, ObsData};
use crate::space::{DType, Space};
use crate::Result;
use anyhow::{bail, ensure, Context};
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"RLRTDSET";
const VERSION: u32 = 1;
const HEADER: u64 = 64;

/// Writes frames one at a time; [`Writer::finish`] records the count.
pub struct Writer {
    path: PathBuf,
    out: BufWriter<File>,
    shape: Vec<usize>,
    dtype: DType,
    count: u64,
}

fn header(dtype: DType, shape: &[usize], count: u64) -> [u8; HEADER as usize] {
    let mut h = [0u8; HEADER as usize];
    h[..8].copy_from_slice(MAGIC);
    h[8..12].copy_from_slice(&VERSION.to_le_bytes());
    h[12] = match dtype {
        DType::U8 => 0,
        DType::F32 => 1,
    };
    h[13] = shape.len() as u8;
    h[16..24].copy_from_slice(&count.to_le_bytes());
    for (i, d) in shape.iter().enumerate() {
        h[24 + 8 * i..32 + 8 * i].copy_from_slice(&(*d as u64).to_le_bytes());
    }
    h
}

impl Writer {
    /// Creates `path` for observations of `space` (a `Box` of at most 4 dimensions).
    pub fn create(path: &Path, space: &Space, capacity_hint: u64) -> Result<Writer> {
        let Space::Box { dtype, shape, .. } = space else {
            bail!("datasets hold Box observations, got {space:?}")
        };
        ensure!(
            shape.len() <= 4,
            "datasets hold at most 4-dimensional observations, got {shape:?}"
        );
        crate::files::refuse_symlink(path)?;
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut out = BufWriter::with_capacity(1 << 20, file);
        out.write_all(&header(*dtype, shape, 0))
            .with_context(|| format!("writing dataset {}", path.display()))?;
        let _ = capacity_hint;
        Ok(Writer {
            path: path.to_path_buf(),
            out,
            shape: shape.clone(),
            dtype: *dtype,
            count: 0,
        })
    }

    /// Appends one observation.
    pub fn push(&mut self, obs: &Obs) -> Result<()> {
        ensure!(
            obs.shape == self.shape && obs.dtype() == self.dtype,
            "dataset {}: frame of shape {:?} in a dataset of {:?}",
            self.path.display(),
            obs.shape,
            self.shape
        );
        let written = match &obs.data {
            ObsData::U8(v) => self.out.write_all(v),
            ObsData::F32(v) => v
                .iter()
                .try_for_each(|x| self.out.write_all(&x.to_le_bytes())),
        };
        written.with_context(|| format!("writing dataset {}", self.path.display()))?;
        self.count += 1;
        Ok(())
    }

    /// Writes the final count and syncs the file.
    pub fn finish(self) -> Result<u64> {
        let path = self.path.clone();
        let (dtype, shape, count) = (self.dtype, self.shape.clone(), self.count);
        let finish = move || -> std::io::Result<()> {
            let mut out = self.out;
            out.flush()?;
            let mut file = out.into_inner().map_err(|e| e.into_error())?;
            file.seek(SeekFrom::Start(0))?;
            file.write_all(&header(dtype, &shape, count))?;
            file.sync_all()
        };
        finish().with_context(|| format!("writing dataset {}", path.display()))?;
        Ok(count)
    }
}

/// Random access to a dataset's frames.
pub struct Reader {
    file: File,
    shape: Vec<usize>,
    dtype: DType,
    count: u64,
}

impl Reader {
    /// Opens `path`, checking its header.
    pub fn open(path: &Path) -> Result<Reader> {
        let file =
            File::open(path).with_context(|| format!("opening dataset {}", path.display()))?;
        let mut h = [0u8; HEADER as usize];
        file.read_exact_at(&mut h, 0)
            .with_context(|| format!("{} is too short to be a dataset", path.display()))?;
        ensure!(
            &h[..8] == MAGIC,
            "{} is not an rlrt dataset (bad magic)",
            path.display()
        );
        let version = u32::from_le_bytes(h[8..12].try_into().unwrap());
        ensure!(
            version == VERSION,
            "{}: dataset format version {version}, this rlrt reads {VERSION}",
            path.display()
        );
        let dtype = match h[12] {
            0 => DType::U8,
            1 => DType::F32,
            t => bail!("{}: unknown element type {t}", path.display()),
        };
        let ndim = h[13] as usize;
        ensure!(ndim <= 4, "{}: damaged header", path.display());
        let count = u64::from_le_bytes(h[16..24].try_into().unwrap());
        let shape: Vec<usize> = (0..ndim)
            .map(|i| u64::from_le_bytes(h[24 + 8 * i..32 + 8 * i].try_into().unwrap()) as usize)
            .collect();
        let reader = Reader {
            file,
            shape,
            dtype,
            count,
        };
        let want = HEADER + count * reader.frame_bytes() as u64;
        let have = reader.file.metadata()?.len();
        ensure!(
            have >= want,
            "{}: truncated ({have} bytes, header promises {want}); collect it again",
            path.display()
        );
        Ok(reader)
    }

    /// Number of frames.
    pub fn len(&self) -> u64 {
        self.count
    }

    /// True when there are no frames.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Shape of one frame.
    pub fn shape(&self) -> &[usize] {
        &self.shape
    }

    /// Element type.
    pub fn dtype(&self) -> DType {
        self.dtype
    }

    fn frame_bytes(&self) -> usize {
        let n: usize = self.shape.iter().product();
        n * match self.dtype {
            DType::U8 => 1,
            DType::F32 => 4,
        }
    }

    /// Reads the raw bytes of frame `index` into `buf` (resized to fit).
    pub fn read_bytes(&self, index: u64, buf: &mut Vec<u8>) -> Result<()> {
        ensure!(
            index < self.count,
            "frame {index} out of range (dataset has {})",
            self.count
        );
        let n = self.frame_bytes();
        buf.resize(n, 0);
        self.file.read_exact_at(buf, HEADER + index * n as u64)?;
        Ok(())
    }

    /// Frame `index` as an observation.
    pub fn get(&self, index: u64) -> Result<Obs> {
        let mut buf = Vec::new();
        self.read_bytes(index, &mut buf)?;
        Ok(match self.dtype {
            DType::U8 => Obs::u8(&self.shape, buf),
            DType::F32 => Obs::f32(
                &self.shape,
                buf.chunks_exact(4)
                    .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                    .collect(),
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn a_full_disk_is_an_error_that_names_the_dataset() {
        // Every write to /dev/full fails with "No space left on device".
        let space = Space::pixels(&[2]);
        let path = Path::new("/dev/full");
        let mut w = Writer::create(path, &space, 1).unwrap();
        w.push(&Obs::u8(&[2], vec![1, 2])).unwrap();
        let e = format!("{:#}", w.finish().unwrap_err());
        assert!(e.contains("writing dataset /dev/full"), "{e}");
        assert!(e.contains("No space left on device"), "{e}");
    }

    #[test]
    fn round_trip_and_damage_is_detected() {
        let dir = std::env::temp_dir().join(format!("rlrt-ds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("d.rlds");
        let mut w = Writer::create(&path, &Space::pixels(&[2, 3]), 2).unwrap();
        w.push(&Obs::u8(&[2, 3], vec![1, 2, 3, 4, 5, 6])).unwrap();
        w.push(&Obs::u8(&[2, 3], vec![7; 6])).unwrap();
        assert!(w.push(&Obs::u8(&[3, 2], vec![0; 6])).is_err());
        assert_eq!(w.finish().unwrap(), 2);
        let r = Reader::open(&path).unwrap();
        assert_eq!((r.len(), r.shape()), (2, &[2usize, 3][..]));
        assert_eq!(r.get(1).unwrap(), Obs::u8(&[2, 3], vec![7; 6]));
        assert!(r.get(2).is_err());
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 1]).unwrap();
        assert!(Reader::open(&path).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
