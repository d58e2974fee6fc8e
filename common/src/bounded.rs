//! Reading a file with a size limit, so a file like `/dev/zero` or a huge layout is refused in one
//! line instead of being read until memory runs out; the files of a run folder are read only when they
//! are regular files reached without a link (a FIFO would hang a reader, a link lead it elsewhere).

use std::io::{self, Read};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;

/// Largest configuration file (`--config`, a run's `config.toml`): a few KiB in practice.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;
/// Largest layout file: room for every mine of the largest grid, as JSON.
pub const MAX_LAYOUT_BYTES: u64 = 16 << 20;
/// Largest `summary.json`: a few KiB in practice.
pub const MAX_SUMMARY_BYTES: u64 = 1 << 20;
/// Largest record file of a run (`episodes.csv`, a traffic log), as stored and once decompressed: a
/// 30-tank run of 100 000 episodes writes a few hundred MiB.
pub const MAX_RECORD_BYTES: u64 = 4 << 30;

fn size_text(limit: u64) -> String {
    match limit {
        l if l >= 1 << 30 => format!("{} GiB", l >> 30),
        l if l >= 1 << 20 => format!("{} MiB", l >> 20),
        l if l >= 1 << 10 => format!("{} KiB", l >> 10),
        l => format!("{l} bytes"),
    }
}

/// The error of a file that holds more than `limit` bytes, the most a `what` may hold.
pub fn too_large(limit: u64, what: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, format!("larger than {}, the most a {what} may hold", size_text(limit)))
}

/// A run folder's file `path`, created (or truncated) to write without following a link at its last
/// component: a link planted where a record goes would take the write elsewhere (issue 21).
pub fn create_file(path: &Path) -> io::Result<std::fs::File> {
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
        .map_err(|e| match e.raw_os_error() {
            Some(libc::ELOOP) => {
                io::Error::new(io::ErrorKind::InvalidInput, "a symbolic link stands where the file goes")
            }
            _ => e,
        })
}

/// [`create_file`] holding `bytes`.
pub fn write_file(path: &Path, bytes: impl AsRef<[u8]>) -> io::Result<()> {
    use std::io::Write;
    create_file(path)?.write_all(bytes.as_ref())
}

/// `bytes` as `path`, written to `tmp` beside it and renamed over it, so a reader never sees half a
/// file and a link planted at `path` is replaced, not followed; `tmp` is removed when that fails.
pub fn replace_file(path: &Path, tmp: &Path, bytes: impl AsRef<[u8]>) -> io::Result<()> {
    let written = write_file(tmp, bytes).and_then(|_| std::fs::rename(tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(tmp);
    }
    written
}

/// `dir`, made with mode 0700 if it is not there, as a private folder of this user: a folder (not a
/// link) of this uid that no one else can write. Otherwise what stands there instead, e.g.
/// `it is a symbolic link of uid 1002, mode 777`.
pub fn private_dir(dir: &Path) -> Result<(), String> {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt};
    let _ = std::fs::DirBuilder::new().mode(0o700).create(dir);
    let meta = std::fs::symlink_metadata(dir).map_err(|e| e.to_string())?;
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    if meta.is_dir() && meta.uid() == me && meta.mode() & 0o022 == 0 {
        return Ok(());
    }
    let what = match () {
        _ if meta.file_type().is_symlink() => "a symbolic link",
        _ if meta.is_dir() => "a folder",
        _ => "a file",
    };
    Err(format!("it is {what} of uid {}, mode {:o}", meta.uid(), meta.mode() & 0o7777))
}

/// [`write_file`] for a secret (a private key): readable and writable by this user alone, whatever
/// mode a file already there had, before a byte is written.
pub fn write_private(path: &Path, bytes: impl AsRef<[u8]>) -> io::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::PermissionsExt;
    let mut file = create_file(path)?;
    file.set_permissions(std::fs::Permissions::from_mode(0o600))?;
    file.write_all(bytes.as_ref())
}

/// A run folder's file `path`, opened to read without following a link at its last component and
/// without blocking (a FIFO), and only if it is a regular file.
pub fn open_regular(path: &Path) -> io::Result<std::fs::File> {
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| match e.raw_os_error() {
            Some(libc::ELOOP) => io::Error::new(io::ErrorKind::InvalidData, "a symbolic link, not a file of the run"),
            _ => e,
        })?;
    let kind = file.metadata()?.file_type();
    if !kind.is_file() {
        let is = match () {
            _ if kind.is_fifo() => "a FIFO",
            _ if kind.is_char_device() || kind.is_block_device() => "a device",
            _ if kind.is_dir() => "a folder",
            _ => "not a regular file",
        };
        return Err(io::Error::new(io::ErrorKind::InvalidData, format!("{is}, not a file of the run")));
    }
    Ok(file)
}

/// The bytes of a run folder's file `path` ([`open_regular`]), at most `limit` of them.
pub fn read_regular(path: &Path, limit: u64, what: &str) -> io::Result<Vec<u8>> {
    let file = open_regular(path)?;
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large(limit, what));
    }
    Ok(bytes)
}

/// The file's text, or an error if it holds more than `limit` bytes (the most a `what` may hold), or
/// is not UTF-8.
pub fn read_to_string(path: &Path, limit: u64, what: &str) -> io::Result<String> {
    let mut text = String::new();
    std::fs::File::open(path)?.take(limit + 1).read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        return Err(too_large(limit, what));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    /// A link planted where a record goes is refused, and what it points to is left as it was.
    #[test]
    fn a_record_is_never_written_through_a_link() {
        let dir = std::env::temp_dir().join(format!("s2es-bounded-write-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let victim = dir.join("victim");
        std::fs::write(&victim, "mine").unwrap();
        let planted = dir.join("episodes.csv");
        let _ = std::fs::remove_file(&planted);
        std::os::unix::fs::symlink(&victim, &planted).unwrap();
        let e = super::write_file(&planted, "episode\n").unwrap_err();
        assert_eq!(e.to_string(), "a symbolic link stands where the file goes");
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "mine");
        let plain = dir.join("summary.json");
        super::write_file(&plain, "{}").unwrap();
        super::write_file(&plain, "[]").unwrap();
        assert_eq!(std::fs::read_to_string(&plain).unwrap(), "[]", "a file of the run is truncated and rewritten");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn an_endless_file_is_refused() {
        let e = super::read_to_string(std::path::Path::new("/dev/zero"), 1024, "test file").unwrap_err();
        assert_eq!(e.to_string(), "larger than 1 KiB, the most a test file may hold");
    }

    #[test]
    fn a_run_file_must_be_a_regular_file_reached_without_a_link() {
        use super::read_regular;
        let dir = std::env::temp_dir().join(format!("s2es-bounded-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let plain = dir.join("episodes.csv");
        std::fs::write(&plain, "episode\n0\n").unwrap();
        assert_eq!(read_regular(&plain, 100, "record file").unwrap(), b"episode\n0\n");
        let e = read_regular(&plain, 4, "record file").unwrap_err().to_string();
        assert_eq!(e, "larger than 4 bytes, the most a record file may hold");
        let link = dir.join("link.csv");
        std::os::unix::fs::symlink("/dev/zero", &link).unwrap();
        assert_eq!(
            read_regular(&link, 100, "record file").unwrap_err().to_string(),
            "a symbolic link, not a file of the run"
        );
        let fifo = dir.join("fifo.csv");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: mkfifo reads the path only.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        assert_eq!(read_regular(&fifo, 100, "record file").unwrap_err().to_string(), "a FIFO, not a file of the run");
        assert_eq!(
            read_regular(std::path::Path::new("/dev/zero"), 100, "record file").unwrap_err().to_string(),
            "a device, not a file of the run"
        );
        std::fs::remove_dir_all(&dir).ok();
    }
}
