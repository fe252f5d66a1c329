//! A text file that a run appends to line by line and whose length is kept, so that a
//! checkpoint can record it and a resumed run cut the file back to it (timeseries.csv,
//! steps.csv).

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::io;
use crate::error::Result;

pub(crate) struct AppendFile {
    path: PathBuf,
    file: File,
    bytes: u64,
}

impl AppendFile {
    /// A new file that starts with `header` (a line, without its newline).
    pub(crate) fn create(path: &Path, header: &str) -> Result<Self> {
        let mut file = io(path, File::create(path))?;
        let header = format!("{header}\n");
        io(path, file.write_all(header.as_bytes()))?;
        Ok(AppendFile {
            path: path.to_path_buf(),
            file,
            bytes: header.len() as u64,
        })
    }

    /// An existing file cut back to `bytes` (its length at a checkpoint), to append to.
    pub fn resume(path: &Path, bytes: u64) -> Result<Self> {
        let f = io(path, OpenOptions::new().write(true).open(path))?;
        io(path, f.set_len(bytes))?;
        drop(f);
        let file = io(path, OpenOptions::new().append(true).open(path))?;
        Ok(AppendFile {
            path: path.to_path_buf(),
            file,
            bytes,
        })
    }

    /// Append a line (without its newline; not yet flushed).
    pub fn line(&mut self, text: &str) -> Result<()> {
        let line = format!("{text}\n");
        io(&self.path, self.file.write_all(line.as_bytes()))?;
        self.bytes += line.len() as u64;
        Ok(())
    }

    pub fn flush(&mut self) -> Result<()> {
        io(&self.path, self.file.flush())
    }

    /// Flush to the disk (before a checkpoint records the length).
    pub fn sync(&mut self) -> Result<()> {
        io(&self.path, self.file.sync_data())
    }

    /// The file's length so far, bytes.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }
}
