//! Output files that appear whole or not at all: each is written to `<path>.partial`
//! and renamed into place by [`AtomicFile::commit`]; dropped uncommitted, the partial
//! file is removed.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::error::BenchError;

/// A file being written; see the module documentation.
pub struct AtomicFile {
    path: PathBuf,
    partial: PathBuf,
    writer: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Starts writing `path` (its directory must exist).
    pub fn create(path: &Path) -> Result<Self, BenchError> {
        let mut partial = path.as_os_str().to_owned();
        partial.push(".partial");
        let partial = PathBuf::from(partial);
        let file = File::create(&partial)
            .map_err(|e| BenchError::output(path, format!("cannot create: {e}")))?;
        Ok(Self {
            path: path.to_path_buf(),
            partial,
            writer: Some(BufWriter::new(file)),
        })
    }

    /// A file holding `bytes`, not yet in place.
    pub fn write_all(path: &Path, bytes: &[u8]) -> Result<Self, BenchError> {
        let mut file = Self::create(path)?;
        file.write(bytes)?;
        Ok(file)
    }

    /// Appends `bytes`.
    pub fn write(&mut self, bytes: &[u8]) -> Result<(), BenchError> {
        let Some(w) = self.writer.as_mut() else {
            return Ok(());
        };
        w.write_all(bytes)
            .map_err(|e| BenchError::output(&self.path, format!("cannot write: {e}")))
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Flushes and renames the file into place.
    pub fn commit(mut self) -> Result<PathBuf, BenchError> {
        let fail = |e: std::io::Error| BenchError::output(&self.path, format!("cannot write: {e}"));
        if let Some(w) = self.writer.take() {
            let file = w.into_inner().map_err(|e| fail(e.into_error()))?;
            file.sync_all().map_err(fail)?;
        }
        if let Err(e) = std::fs::rename(&self.partial, &self.path) {
            let _ = std::fs::remove_file(&self.partial);
            return Err(fail(e));
        }
        Ok(self.path.clone())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}
