//! Writing outputs so that a failed run never leaves half a file.
//!
//! Every file the CLI writes (echo logs, PNG maps, JSON reports) goes
//! through [`write_atomically`]: the content is written to a temporary file
//! in the destination's folder and renamed over the destination only when
//! the writer succeeded. A rename within one folder is atomic, so readers see
//! either the old file or the whole new one. (No `fsync`: the guarantee is
//! against failed runs and errors, not against power loss.)
//!
//! Missing folders are errors, not created silently, because a typo in
//! `-o reslts/map.png` should not scatter folders about; commands that take
//! an output *folder* (`--out DIR`) create it explicitly with
//! [`prepare_out_dir`].
//!
//! Use:
//! ```ignore
//! use crate::output::{write_atomically, write_bytes_atomically, prepare_out_dir};
//! let dir = prepare_out_dir(Path::new("results"))?;            // creates it
//! write_bytes_atomically(&dir.join("report.json"), &json)?;   // all or nothing
//! write_atomically(&dir.join("map.png"), |f| {                 // streaming
//!     image.write_to(&mut std::io::BufWriter::new(f), ImageFormat::Png)?;
//!     Ok(())
//! })?;
//! ```

// A helper library for every subcommand: some items are used only by
// commands still being written, which must not make the build warn.
#![allow(dead_code)]

use anyhow::{bail, Context};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Where a command's single output goes: a file, or standard output (given
/// as `-`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// Standard output.
    Stdout,
    /// A file, written atomically.
    File(PathBuf),
}

impl Target {
    /// `-` means standard output; anything else is a file path.
    pub fn parse(arg: &Path) -> Target {
        if arg.as_os_str() == "-" {
            Target::Stdout
        } else {
            Target::File(arg.to_path_buf())
        }
    }

    /// How to name the target in messages (`standard output` or the path).
    pub fn describe(&self) -> String {
        match self {
            Target::Stdout => "standard output".to_string(),
            Target::File(p) => format!("'{}'", p.display()),
        }
    }
}

/// Writes to `target`: to a file through [`write_atomically`], or to
/// standard output (buffered, flushed before returning; output already sent
/// to a pipe cannot be taken back, so a failure there is only reported).
pub fn write_target(
    target: &Target,
    f: impl FnOnce(&mut dyn Write) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    match target {
        Target::File(path) => write_atomically(path, |file| {
            let mut w = std::io::BufWriter::new(file);
            f(&mut w)?;
            w.flush()
                .with_context(|| format!("cannot write '{}'", path.display()))?;
            Ok(())
        }),
        Target::Stdout => {
            let stdout = std::io::stdout();
            let mut w = std::io::BufWriter::new(stdout.lock());
            f(&mut w).context("cannot write to standard output")?;
            w.flush().context("cannot write to standard output")?;
            Ok(())
        }
    }
}

/// The folder `path` will be written in (`.` for a bare file name).
fn parent_folder(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Writes the file at `path` all or nothing.
///
/// `f` writes the content into a temporary file in the same folder (wrap it
/// in a `BufWriter` for many small writes); if `f` returns an error, the
/// temporary file is removed and `path` is untouched; otherwise it is renamed
/// over `path`. The new file has the usual permissions (0666 less the umask).
///
/// Errors (as one line each): the folder does not exist ("output folder 'x'
/// does not exist"), `path` is a folder, the folder is not writable, or `f`
/// failed (its error, with the path as context).
pub fn write_atomically(
    path: &Path,
    f: impl FnOnce(&mut std::fs::File) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    check_output_path(path)?;
    let folder = parent_folder(path);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_string());
    let prefix = format!(".{name}.");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder
        .tempfile_in(folder)
        .with_context(|| format!("cannot write '{}'", path.display()))?;
    // On error `tmp` is dropped here, which deletes it.
    f(tmp.as_file_mut()).with_context(|| format!("cannot write '{}'", path.display()))?;
    tmp.persist(path)
        .map_err(|e| e.error)
        .with_context(|| format!("cannot write '{}'", path.display()))?;
    Ok(())
}

/// Checks, before any long work, that a file could be written at `path`:
/// its folder exists and `path` is not a folder. [`write_atomically`] checks
/// the same; call this first to fail fast with the same message.
pub fn check_output_path(path: &Path) -> anyhow::Result<()> {
    let folder = parent_folder(path);
    if !folder.is_dir() {
        if folder.exists() {
            bail!("output folder '{}' is not a folder", folder.display());
        }
        bail!("output folder '{}' does not exist", folder.display());
    }
    if path.is_dir() {
        bail!("output path '{}' is a folder, not a file", path.display());
    }
    Ok(())
}

/// Writes `bytes` to `path` with [`write_atomically`].
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_atomically(path, |f| {
        f.write_all(bytes)?;
        Ok(())
    })
}

/// Makes sure the output folder of a `--out DIR` command exists, creating
/// it (and its parents) if needed. Returns the folder for joining file
/// names. A file in the way is an error.
pub fn prepare_out_dir(dir: &Path) -> anyhow::Result<PathBuf> {
    if dir.exists() && !dir.is_dir() {
        bail!("output folder '{}' is a file, not a folder", dir.display());
    }
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output folder '{}'", dir.display()))?;
    Ok(dir.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names_in(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn success_writes_the_whole_file_and_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        write_bytes_atomically(&p, b"hello").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"hello");
        assert_eq!(names_in(dir.path()), vec!["a.bin"]);
    }

    #[test]
    fn failure_leaves_no_file_and_keeps_the_old_one() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        let e = write_atomically(&p, |f| {
            f.write_all(b"half")?;
            bail!("boom")
        })
        .unwrap_err();
        assert!(format!("{e:#}").contains("boom"));
        assert!(names_in(dir.path()).is_empty());

        std::fs::write(&p, b"old").unwrap();
        let _ = write_atomically(&p, |_| bail!("boom"));
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(names_in(dir.path()), vec!["a.bin"]);
    }

    #[test]
    fn missing_folder_is_a_clear_error_and_is_not_created() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope");
        let e = write_bytes_atomically(&missing.join("a.bin"), b"x").unwrap_err();
        assert_eq!(
            format!("{e:#}"),
            format!("output folder '{}' does not exist", missing.display())
        );
        assert!(!missing.exists());
    }

    #[test]
    fn a_folder_as_output_path_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let e = write_bytes_atomically(dir.path(), b"x").unwrap_err();
        assert!(format!("{e:#}").contains("is a folder"));
    }

    #[test]
    fn out_dir_is_created_but_a_file_in_the_way_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("x/y");
        assert_eq!(prepare_out_dir(&d).unwrap(), d);
        assert!(d.is_dir());
        let f = dir.path().join("f");
        std::fs::write(&f, b"").unwrap();
        assert!(prepare_out_dir(&f).is_err());
    }

    #[test]
    fn target_parses_dash_as_stdout() {
        assert_eq!(Target::parse(Path::new("-")), Target::Stdout);
        assert_eq!(
            Target::parse(Path::new("a.mcap")),
            Target::File(PathBuf::from("a.mcap"))
        );
    }
}
