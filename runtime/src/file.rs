//! Reading a file a user named (a source file, an `#import`, a texture): only regular files, never more
//! than a size limit, and never waiting.
//!
//! A path can name anything: `/dev/zero` never ends, opening a FIFO waits until some process opens it
//! for writing, a folder has no bytes. So [`open_regular`] opens with `O_NONBLOCK` (opening a FIFO then
//! returns at once instead of waiting for a writer), accepts the file only when the metadata of the
//! *opened* file (not of the path, which may name something else by now) says it is a regular file no
//! larger than the limit, and the reader it returns refuses to read past `limit + 1` bytes, so a file
//! that grows after the check (or a `/proc` file, whose size says 0) still cannot make the caller hold
//! more than that. [`read_regular`] reads such a file whole.
//!
//! This is the one place the rule is written: the CLI reads sources and imports with it, the texture
//! loader reads image files with it.

use std::fmt;
use std::fs::{File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom};
use std::path::Path;

/// Why a file was not read. The messages do not repeat the path: every caller names the file.
#[derive(Debug)]
pub enum ReadError {
    /// Nothing exists at the path.
    NotFound,
    /// Something exists but is not a regular file.
    NotRegular {
        /// What it is instead ("a folder", "a FIFO", ...).
        what: &'static str,
    },
    /// The file holds more than `limit` bytes.
    TooLarge {
        /// Its size, when the metadata told it; `None` when reading found more than `limit` bytes.
        size: Option<u64>,
        /// The limit, in bytes.
        limit: u64,
    },
    /// The read would have waited (the file is not a regular file after all).
    WouldBlock,
    /// Any other failure of the open or the read.
    Io(io::Error),
}

/// `1 MiB`-style text for a limit that is a whole number of MiB, bytes otherwise.
fn amount(bytes: u64) -> String {
    const MIB: u64 = 1024 * 1024;
    if bytes >= MIB && bytes.is_multiple_of(MIB) {
        format!("{} MiB", bytes / MIB)
    } else {
        format!("{bytes} bytes")
    }
}

impl fmt::Display for ReadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ReadError::NotFound => f.write_str("no such file"),
            ReadError::NotRegular { what } => write!(f, "not a regular file (it is {what})"),
            ReadError::TooLarge {
                size: Some(size),
                limit,
            } => write!(
                f,
                "file is too large ({size} bytes; the limit is {})",
                amount(*limit)
            ),
            ReadError::TooLarge { size: None, limit } => {
                write!(f, "file is larger than the limit of {}", amount(*limit))
            }
            ReadError::WouldBlock => f.write_str("reading it would block"),
            ReadError::Io(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ReadError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ReadError::Io(e) => Some(e),
            _ => None,
        }
    }
}

impl From<io::Error> for ReadError {
    fn from(e: io::Error) -> Self {
        match e.kind() {
            io::ErrorKind::NotFound => ReadError::NotFound,
            io::ErrorKind::WouldBlock => ReadError::WouldBlock,
            io::ErrorKind::IsADirectory => ReadError::NotRegular { what: "a folder" },
            // A `ReadError` that went through an `io::Error` (from `RegularFile::read`) comes back as it was.
            _ => e.downcast::<ReadError>().unwrap_or_else(ReadError::Io),
        }
    }
}

impl From<ReadError> for io::Error {
    fn from(e: ReadError) -> Self {
        match e {
            ReadError::Io(e) => e,
            other => io::Error::other(other),
        }
    }
}

fn describe(file_type: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if file_type.is_fifo() {
            return "a FIFO";
        }
        if file_type.is_char_device() {
            return "a character device";
        }
        if file_type.is_block_device() {
            return "a block device";
        }
        if file_type.is_socket() {
            return "a socket";
        }
    }
    if file_type.is_dir() {
        "a folder"
    } else {
        "neither a file nor a folder"
    }
}

/// An open regular file that yields at most `limit` bytes: reading at or past offset `limit + 1`, or a
/// read that reaches it, fails with [`ReadError::TooLarge`] (inside an `io::Error`; `ReadError::from`
/// gets it back).
#[derive(Debug)]
pub struct RegularFile {
    file: File,
    /// The offset of the next read.
    pos: u64,
    limit: u64,
    len_at_open: u64,
}

impl RegularFile {
    /// The size the file's metadata gave when it was opened (at most the limit).
    pub fn len_at_open(&self) -> u64 {
        self.len_at_open
    }
}

impl Read for RegularFile {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let too_large = || {
            io::Error::from(ReadError::TooLarge {
                size: None,
                limit: self.limit,
            })
        };
        // One byte past the limit may be read: that is how a file that grew is told from one that
        // ends there.
        let room = self.limit.saturating_add(1).saturating_sub(self.pos);
        if room == 0 {
            return Err(too_large());
        }
        let take = buf.len().min(usize::try_from(room).unwrap_or(usize::MAX));
        let n = self.file.read(&mut buf[..take])?;
        self.pos += n as u64;
        if self.pos > self.limit {
            return Err(too_large());
        }
        Ok(n)
    }
}

impl Seek for RegularFile {
    fn seek(&mut self, to: SeekFrom) -> io::Result<u64> {
        self.pos = self.file.seek(to)?;
        Ok(self.pos)
    }
}

/// Opens `path` for reading if it is a regular file of at most `limit` bytes, without ever waiting.
pub fn open_regular(path: &Path, limit: u64) -> Result<RegularFile, ReadError> {
    let mut options = OpenOptions::new();
    options.read(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        // Without it, opening a FIFO waits for a writer, possibly forever.
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path)?;
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(ReadError::NotRegular {
            what: describe(&meta.file_type()),
        });
    }
    if meta.len() > limit {
        return Err(ReadError::TooLarge {
            size: Some(meta.len()),
            limit,
        });
    }
    Ok(RegularFile {
        file,
        pos: 0,
        limit,
        len_at_open: meta.len(),
    })
}

/// The bytes of `path` if it is a regular file of at most `limit` bytes (see [`open_regular`]).
pub fn read_regular(path: &Path, limit: u64) -> Result<Vec<u8>, ReadError> {
    let mut file = open_regular(path, limit)?;
    let mut bytes = Vec::with_capacity(usize::try_from(file.len_at_open()).unwrap_or(0));
    file.read_to_end(&mut bytes)?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("metasl-runtime-file-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_regular_file_within_the_limit_is_read_whole() {
        let dir = scratch("whole");
        let path = dir.join("a.txt");
        std::fs::write(&path, b"0123456789").unwrap();
        assert_eq!(read_regular(&path, 10).unwrap(), b"0123456789");
        assert!(matches!(
            read_regular(&path, 9),
            Err(ReadError::TooLarge {
                size: Some(10),
                limit: 9
            })
        ));
        std::fs::remove_dir_all(dir).unwrap();
    }

    /// The size in the metadata is not trusted: a `/proc` file says 0 bytes and holds more, and the
    /// reader stops one byte past the limit.
    #[cfg(target_os = "linux")]
    #[test]
    fn the_reader_stops_past_the_limit_whatever_the_metadata_says() {
        let path = Path::new("/proc/self/maps");
        assert_eq!(std::fs::metadata(path).unwrap().len(), 0);
        match read_regular(path, 16) {
            Err(e @ ReadError::TooLarge { size: None, .. }) => {
                assert_eq!(e.to_string(), "file is larger than the limit of 16 bytes")
            }
            other => panic!("expected TooLarge, got {other:?}"),
        }
        // Through `Read` and `Seek` as a decoder uses it: nothing past the limit comes back.
        let mut file = open_regular(path, 16).unwrap();
        let mut buf = [0u8; 64];
        let mut got = 0;
        let err = loop {
            match file.read(&mut buf[got..]) {
                Ok(0) => panic!("the file ended before the limit"),
                Ok(n) => got += n,
                Err(e) => break e,
            }
        };
        assert!(got <= 16, "read {got} bytes");
        assert!(matches!(
            ReadError::from(err),
            ReadError::TooLarge { size: None, .. }
        ));
        file.seek(SeekFrom::Start(100)).unwrap();
        assert!(file.read(&mut buf).is_err());
    }

    #[test]
    fn what_is_not_a_regular_file_is_refused_without_reading() {
        let dir = scratch("kinds");
        assert!(matches!(
            read_regular(&dir, 1 << 20),
            Err(ReadError::NotRegular { what: "a folder" })
        ));
        assert!(matches!(
            read_regular(&dir.join("missing"), 1 << 20),
            Err(ReadError::NotFound)
        ));
        #[cfg(unix)]
        {
            let e = read_regular(Path::new("/dev/zero"), 1 << 20).unwrap_err();
            assert_eq!(
                e.to_string(),
                "not a regular file (it is a character device)"
            );
            let fifo = dir.join("fifo");
            let made = std::process::Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .unwrap();
            assert!(made.success());
            // Without O_NONBLOCK this open would wait for a writer forever.
            let e = read_regular(&fifo, 1 << 20).unwrap_err();
            assert_eq!(e.to_string(), "not a regular file (it is a FIFO)");
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
