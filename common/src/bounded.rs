//! Reading a user-named text file with a size limit, so a file like `/dev/zero` or a huge layout is
//! refused in one line instead of being read until memory runs out.

use std::io::{self, Read};
use std::path::Path;

/// Largest configuration file (`--config`, a run's `config.toml`): a few KiB in practice.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;
/// Largest layout file: room for every mine of the largest grid, as JSON.
pub const MAX_LAYOUT_BYTES: u64 = 16 << 20;

/// The file's text, or an error if it holds more than `limit` bytes (the most a `what` may hold), or
/// is not UTF-8.
pub fn read_to_string(path: &Path, limit: u64, what: &str) -> io::Result<String> {
    let mut text = String::new();
    std::fs::File::open(path)?.take(limit + 1).read_to_string(&mut text)?;
    if text.len() as u64 > limit {
        let size = if limit >= 1 << 20 { format!("{} MiB", limit >> 20) } else { format!("{} KiB", limit >> 10) };
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("larger than {size}, the most a {what} may hold"),
        ));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    #[test]
    fn an_endless_file_is_refused() {
        let e = super::read_to_string(std::path::Path::new("/dev/zero"), 1024, "test file").unwrap_err();
        assert_eq!(e.to_string(), "larger than 1 KiB, the most a test file may hold");
    }
}
