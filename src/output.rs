//! Output files that are either complete or absent.
//!
//! Every file edgelit writes (meshes, SVG, G-code, reports) goes through [`write_atomic`]: the bytes
//! go to a temporary file in the destination's folder, which is synced and renamed over the
//! destination only when everything was written. A failure part-way leaves no file that could pass
//! for a finished one.

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes `path` atomically: `fill` writes the content into a buffered temporary file in the same
/// folder, which is then flushed, fsynced and renamed to `path`. On any error the temporary file
/// is removed and `path` is left as it was. Errors are [`crate::error::ErrorKind::Input`] when the
/// path cannot be created (a missing folder, no permission), naming the path.
pub fn write_atomic<F>(path: &Path, fill: F) -> Result<()>
where
    F: FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
{
    let tmp = temp_path(path);
    let file =
        File::create(&tmp).map_err(|e| Error::input(format!("{}: cannot create output file: {e}", path.display())))?;
    let mut writer = BufWriter::with_capacity(1 << 20, file);
    let written = fill(&mut writer).and_then(|()| writer.flush()).and_then(|()| writer.get_ref().sync_all());
    drop(writer);
    let renamed = written.and_then(|()| std::fs::rename(&tmp, path));
    if let Err(e) = renamed {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::other(format!("{}: writing failed: {e}", path.display())));
    }
    Ok(())
}

/// A hidden sibling of `path` unique to this process: `.NAME.tmp-PID`.
fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp_name = format!(".{name}.tmp-{}", std::process::id());
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.join(tmp_name),
        _ => PathBuf::from(tmp_name),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_fill_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("job.gcode");
        let err = write_atomic(&out, |w| {
            w.write_all(b"G21\n")?;
            Err(std::io::Error::other("disk full"))
        });
        assert!(err.is_err());
        assert!(!out.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0, "temporary file left behind");
    }

    #[test]
    fn unwritable_folder_is_an_input_error_naming_the_path() {
        let err = write_atomic(Path::new("/nonexistent-dir/x.stl"), |_| Ok(())).unwrap_err();
        assert_eq!(err.exit_code(), 2);
        assert!(err.message.contains("/nonexistent-dir/x.stl"), "{}", err.message);
    }

    #[test]
    fn complete_write_replaces_destination() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("a.txt");
        std::fs::write(&out, b"old").unwrap();
        write_atomic(&out, |w| w.write_all(b"new")).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"new");
    }
}
