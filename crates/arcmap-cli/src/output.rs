//! Writing outputs that are whole or absent, even when the process is killed.
//!
//! **One file** (`simulate -o FILE`, through [`write_atomically`]): the
//! content goes to a temporary file in the destination's folder, renamed
//! over the destination once complete. A rename within one folder is
//! atomic, so a reader sees the old file or the whole new one. A FIFO or a
//! character device (`-o /dev/null`) is written through instead, since
//! renaming over it would replace the device with a file; anything else that
//! is not a regular file (a folder, a socket) is refused.
//!
//! **A set of files** (`process --out DIR`, `reproduce --out DIR`, through
//! [`OutputSet`]): the files go to a temporary folder beside DIR, the
//! `report.json` that lists them (name, size, SHA-256) last; the folder then
//! takes DIR's place in one step. Linux's `rename(2)` cannot replace a
//! non-empty folder, so the step is `renameat2(RENAME_EXCHANGE)` (macOS:
//! `renamex_np(RENAME_SWAP)`), which swaps the two names atomically: at
//! every moment DIR is the whole old set or the whole new set. The old set,
//! now under the temporary name, is deleted after the swap. Where the
//! filesystem cannot swap (some network filesystems, other systems), the old
//! set is renamed aside first and the new one into place, so for a moment DIR
//! is absent while the old set waits aside, never mixed. The manifest in
//! `report.json` lets any reader check that a folder is one whole set.
//!
//! An existing DIR is replaced only when it is empty or holds exactly the
//! files its own `report.json` lists (a set arcmap wrote), so that
//! `--out ~` cannot delete a home folder.
//!
//! **Temporaries** are named `.arcmap-tmp-<pid>-<random>-<name>`. Every
//! write first removes, in the folder it writes to, the temporaries whose
//! process is gone (left by a killed run), and nothing else. (No `fsync`:
//! the guarantee is against kills and errors, not against power loss.)
//!
//! **Test hook**: `ARCMAP_TEST_KILL_AT=N` makes the process send itself
//! SIGKILL at its Nth output step (see [`step`]), so that a test can stop a
//! run at every point of its writing, deterministically. It is for tests
//! only; nothing else sets it.
//!
//! Missing parent folders are errors, not created silently, because a typo
//! in `-o reslts/map.png` should not scatter folders about.

// A helper library for every subcommand: some items are used only by
// commands still being written, which must not make the build warn.
#![allow(dead_code)]

use anyhow::{bail, Context};
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The start of the name of every temporary file or folder arcmap makes.
pub const TEMP_PREFIX: &str = ".arcmap-tmp-";

/// The environment variable of the test hook (see the module docs).
pub const KILL_AT_VAR: &str = "ARCMAP_TEST_KILL_AT";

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
        Target::File(path) => write_atomically(path, f),
        Target::Stdout => {
            let stdout = std::io::stdout();
            let mut w = std::io::BufWriter::new(stdout.lock());
            f(&mut w).context("cannot write to standard output")?;
            w.flush().context("cannot write to standard output")?;
            Ok(())
        }
    }
}

/// One output step: the test hook's counter (see the module docs). Called
/// before and after each change an output makes on disk, and once in the
/// middle of each file's content.
pub fn step() {
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::sync::OnceLock;
    static KILL_AT: OnceLock<Option<u64>> = OnceLock::new();
    static DONE: AtomicU64 = AtomicU64::new(0);
    let Some(at) = *KILL_AT.get_or_init(|| std::env::var(KILL_AT_VAR).ok()?.parse().ok()) else {
        return;
    };
    if DONE.fetch_add(1, Ordering::SeqCst) + 1 == at {
        kill_self();
    }
}

#[cfg(unix)]
fn kill_self() {
    use rustix::process::{getpid, kill_process, Signal};
    let _ = kill_process(getpid(), Signal::KILL);
}

#[cfg(not(unix))]
fn kill_self() {
    // No SIGKILL: abort runs no destructors either.
    std::process::abort();
}

/// The folder `path` will be written in (`.` for a bare file name).
fn parent_folder(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// How a single-file output is written.
enum Destination {
    /// A regular file, or nothing yet: replaced atomically at this path
    /// (symbolic links resolved, so the link stays and its target changes).
    Replace(PathBuf),
    /// A FIFO or a character device: written through.
    WriteThrough,
}

fn destination(path: &Path) -> anyhow::Result<Destination> {
    let folder = parent_folder(path);
    if !folder.is_dir() {
        if folder.exists() {
            bail!("output folder '{}' is not a folder", folder.display());
        }
        bail!("output folder '{}' does not exist", folder.display());
    }
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok(Destination::Replace(path.to_path_buf()))
        }
        Err(e) => return Err(e).with_context(|| format!("cannot write '{}'", path.display())),
    };
    if meta.is_dir() {
        bail!("output path '{}' is a folder, not a file", path.display());
    }
    if meta.is_file() {
        let real = std::fs::canonicalize(path)
            .with_context(|| format!("cannot write '{}'", path.display()))?;
        return Ok(Destination::Replace(real));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if meta.file_type().is_fifo() || meta.file_type().is_char_device() {
            return Ok(Destination::WriteThrough);
        }
    }
    bail!(
        "output path '{}' is not a regular file; refusing to replace it",
        path.display()
    )
}

/// Writes the file at `path` all or nothing (or through, for a FIFO or a
/// character device).
///
/// `f` writes the content (buffered) into a temporary file in the same
/// folder; if `f` returns an error, the temporary file is removed and `path`
/// is untouched; otherwise it is renamed over `path`. The new file has the
/// usual permissions (0666 less the umask).
///
/// Errors (as one line each): the folder does not exist ("output folder 'x'
/// does not exist"), `path` is a folder or another thing that is not a
/// regular file, the folder is not writable, or `f` failed (its error, with
/// the path as context).
pub fn write_atomically(
    path: &Path,
    f: impl FnOnce(&mut dyn Write) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let context = || format!("cannot write '{}'", path.display());
    let dest = match destination(path)? {
        Destination::WriteThrough => {
            let file = std::fs::OpenOptions::new()
                .write(true)
                .open(path)
                .with_context(context)?;
            let mut w = std::io::BufWriter::new(file);
            f(&mut w).with_context(context)?;
            return w.flush().with_context(context);
        }
        Destination::Replace(dest) => dest,
    };
    let folder = parent_folder(&dest);
    remove_stale_temporaries(folder);
    step();
    let mut tmp =
        make_temp(&dest, false, |b, folder| b.tempfile_in(folder)).with_context(context)?;
    // On error `tmp` is dropped, which deletes it.
    {
        let mut w = std::io::BufWriter::new(StepAfterFirstWrite {
            inner: tmp.as_file_mut(),
            stepped: false,
        });
        f(&mut w).with_context(context)?;
        w.flush().with_context(context)?;
    }
    step();
    tmp.persist(&dest)
        .map_err(|e| e.error)
        .with_context(context)?;
    step();
    Ok(())
}

/// A writer that takes one [`step`] once its first bytes are down, so that
/// the test hook can stop a run with half a temporary file.
struct StepAfterFirstWrite<W> {
    inner: W,
    stepped: bool,
}

impl<W: Write> Write for StepAfterFirstWrite<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        if !self.stepped {
            self.stepped = true;
            step();
        }
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Checks, before any long work, that a file could be written at `path`:
/// its folder exists and `path` is a regular file, a FIFO, a character
/// device or nothing. [`write_atomically`] checks the same; call this first
/// to fail fast with the same message.
pub fn check_output_path(path: &Path) -> anyhow::Result<()> {
    destination(path).map(|_| ())
}

/// Writes `bytes` to `path` with [`write_atomically`].
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_atomically(path, |f| {
        f.write_all(bytes)?;
        Ok(())
    })
}

/// Makes a temporary beside `dest` with `make`: named
/// `.arcmap-tmp-<pid>-<random>-<name>`, 0666 (files) or 0777 (folders) less
/// the umask, as a plain file or folder has.
fn make_temp<T>(
    dest: &Path,
    folder: bool,
    make: impl FnOnce(&tempfile::Builder, &Path) -> std::io::Result<T>,
) -> std::io::Result<T> {
    let name = dest
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_string());
    let prefix = format!("{TEMP_PREFIX}{}-", std::process::id());
    let suffix = format!("-{name}");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(&suffix).rand_bytes(6);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // The umask then applies, as to `File::create` and `create_dir`.
        let mode = if folder { 0o777 } else { 0o666 };
        builder.permissions(std::fs::Permissions::from_mode(mode));
    }
    #[cfg(not(unix))]
    let _ = folder;
    make(&builder, parent_folder(dest))
}

/// The process id in a temporary's name, if `name` is one of arcmap's.
fn temp_owner(name: &str) -> Option<u32> {
    let rest = name.strip_prefix(TEMP_PREFIX)?;
    let (pid, _) = rest.split_once('-')?;
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Whether no process `pid` runs (so its temporaries are stale). A process
/// of another user (`EPERM`) counts as running.
#[cfg(unix)]
fn process_is_gone(pid: u32) -> bool {
    let Some(pid) = i32::try_from(pid)
        .ok()
        .and_then(rustix::process::Pid::from_raw)
    else {
        return false;
    };
    rustix::process::test_kill_process(pid) == Err(rustix::io::Errno::SRCH)
}

/// Without `kill(pid, 0)` a process cannot be told gone: keep everything.
#[cfg(not(unix))]
fn process_is_gone(_pid: u32) -> bool {
    false
}

/// Removes from `folder` the temporaries of arcmap runs that are no longer
/// running (killed mid-write), and nothing else. Best effort: what cannot
/// be removed now is left for the next run.
pub fn remove_stale_temporaries(folder: &Path) {
    let Ok(entries) = std::fs::read_dir(folder) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(temp_owner) else {
            continue;
        };
        if pid == std::process::id() || !process_is_gone(pid) {
            continue;
        }
        let path = entry.path();
        // `file_type` does not follow links: a link is removed, never its target.
        let _ = match entry.file_type() {
            Ok(t) if t.is_dir() => std::fs::remove_dir_all(&path),
            _ => std::fs::remove_file(&path),
        };
    }
}

/// One file of an output set, as `report.json` lists it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SetFile {
    /// File name within the output folder.
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of the content, lowercase hex.
    pub sha256: String,
}

impl SetFile {
    fn of(name: &str, content: &[u8]) -> SetFile {
        use sha2::Digest;
        let digest = sha2::Sha256::digest(content);
        SetFile {
            name: name.to_string(),
            bytes: content.len() as u64,
            sha256: digest.iter().map(|b| format!("{b:02x}")).collect(),
        }
    }
}

/// The name of the manifest of an output set.
pub const MANIFEST: &str = "report.json";

/// Checks, before any long work, that `dir` can receive an output set: its
/// parent exists, and `dir` is absent, an empty folder or a set arcmap
/// wrote. Returns the path to swap (symbolic links resolved). [`OutputSet::begin`]
/// checks the same.
pub fn check_out_dir(dir: &Path) -> anyhow::Result<PathBuf> {
    if dir.file_name().is_none() {
        bail!(
            "output folder '{}' must end in a folder name (not '.' or '..')",
            dir.display()
        );
    }
    let parent = parent_folder(dir);
    if !parent.is_dir() {
        bail!(
            "cannot create output folder '{}': its parent '{}' does not exist",
            dir.display(),
            parent.display()
        );
    }
    match std::fs::metadata(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(dir.to_path_buf()),
        Err(e) => return Err(e).with_context(|| format!("cannot read '{}'", dir.display())),
        Ok(m) if !m.is_dir() => {
            bail!("output path '{}' exists and is not a folder", dir.display())
        }
        Ok(_) => {}
    }
    if let Some(stranger) = unlisted_entry(dir)? {
        bail!(
            "output folder '{}' holds '{stranger}', which is not part of an arcmap output set; \
             refusing to replace it (give a new or empty folder)",
            dir.display()
        );
    }
    std::fs::canonicalize(dir).with_context(|| format!("cannot read '{}'", dir.display()))
}

/// The first entry of `dir` that its manifest does not list (every entry
/// when there is no readable manifest), if any.
fn unlisted_entry(dir: &Path) -> anyhow::Result<Option<String>> {
    let listed: Vec<String> = std::fs::read(dir.join(MANIFEST))
        .ok()
        .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
        .and_then(|v| {
            v.get("files")?
                .as_array()?
                .iter()
                .map(|f| Some(f.get("name")?.as_str()?.to_string()))
                .collect()
        })
        .unwrap_or_default();
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("cannot read '{}'", dir.display()))?;
    let mut names: Vec<String> = entries
        .map(|e| e.map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect::<Result<_, _>>()
        .with_context(|| format!("cannot read '{}'", dir.display()))?;
    names.sort();
    Ok(names
        .into_iter()
        .find(|n| n != MANIFEST && !listed.contains(n)))
}

/// A set of output files written into a temporary folder beside the target
/// folder and put in its place whole by [`OutputSet::commit`] (see the
/// module docs). Dropped without a commit, it removes its folder.
pub struct OutputSet {
    /// The folder the set will replace.
    target: PathBuf,
    /// The temporary folder beside it.
    tmp: tempfile::TempDir,
    /// The files written so far, in order.
    files: Vec<SetFile>,
}

impl OutputSet {
    /// Starts a set that will replace the folder `dir`: checks it as
    /// [`check_out_dir`] does, removes stale temporaries beside it and makes
    /// the temporary folder.
    pub fn begin(dir: &Path) -> anyhow::Result<OutputSet> {
        let target = check_out_dir(dir)?;
        let parent = parent_folder(&target);
        remove_stale_temporaries(parent);
        step();
        let tmp = make_temp(&target, true, |b, parent| b.tempdir_in(parent))
            .with_context(|| format!("cannot create output folder '{}'", dir.display()))?;
        step();
        Ok(OutputSet {
            target,
            tmp,
            files: Vec::new(),
        })
    }

    /// Writes one file of the set.
    pub fn add(&mut self, name: &str, content: &[u8]) -> anyhow::Result<()> {
        let path = self.tmp.path().join(name);
        let context = || format!("cannot write '{}'", self.target.join(name).display());
        let mut file = std::fs::File::create(&path).with_context(context)?;
        let half = content.len() / 2;
        file.write_all(&content[..half]).with_context(context)?;
        step();
        file.write_all(&content[half..]).with_context(context)?;
        self.files.push(SetFile::of(name, content));
        Ok(())
    }

    /// The files written so far, sorted by name: the manifest to put in
    /// `report.json`.
    pub fn manifest(&self) -> Vec<SetFile> {
        let mut files = self.files.clone();
        files.sort_by(|a, b| a.name.cmp(&b.name));
        files
    }

    /// Writes the manifest file ([`MANIFEST`], last) and puts the set in
    /// place of the target folder.
    pub fn commit(mut self, manifest: &[u8]) -> anyhow::Result<()> {
        self.add(MANIFEST, manifest)?;
        step();
        let context = || {
            format!(
                "cannot put output folder '{}' in place",
                self.target.display()
            )
        };
        let old = match std::fs::symlink_metadata(&self.target) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                // Nothing to keep: one rename.
                std::fs::rename(self.tmp.path(), &self.target).with_context(context)?;
                let _ = self.tmp.keep();
                step();
                return Ok(());
            }
            Err(e) => return Err(e).with_context(context),
            Ok(_) => match exchange(self.tmp.path(), &self.target) {
                // The old set now has the temporary name; dropping `tmp` removes it.
                Ok(()) => self.tmp,
                Err(_) => swap_by_renames(self.tmp, &self.target).with_context(context)?,
            },
        };
        step();
        drop(old);
        step();
        Ok(())
    }
}

/// Puts the folder `new` in place of the folder `target` where the
/// filesystem cannot exchange them: `target` aside first, under a temporary
/// name (so that the next run removes it if this one is killed), then `new`
/// in. Returns the old set, removed when dropped.
fn swap_by_renames(new: tempfile::TempDir, target: &Path) -> std::io::Result<tempfile::TempDir> {
    let aside = make_temp(target, true, |b, parent| b.tempdir_in(parent))?;
    std::fs::rename(target, aside.path())?;
    step();
    if let Err(e) = std::fs::rename(new.path(), target) {
        // Put the old set back rather than lose it with `aside`.
        let _ = std::fs::rename(aside.keep(), target);
        return Err(e);
    }
    let _ = new.keep();
    Ok(aside)
}

/// Swaps the names `a` and `b` atomically.
#[cfg(any(target_os = "linux", target_os = "android", target_vendor = "apple"))]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use rustix::fs::{renameat_with, RenameFlags, CWD};
    renameat_with(CWD, a, CWD, b, RenameFlags::EXCHANGE).map_err(std::io::Error::from)
}

#[cfg(not(any(target_os = "linux", target_os = "android", target_vendor = "apple")))]
fn exchange(_a: &Path, _b: &Path) -> std::io::Result<()> {
    Err(std::io::ErrorKind::Unsupported.into())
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
    fn target_parses_dash_as_stdout() {
        assert_eq!(Target::parse(Path::new("-")), Target::Stdout);
        assert_eq!(
            Target::parse(Path::new("a.mcap")),
            Target::File(PathBuf::from("a.mcap"))
        );
    }

    /// The pid of a process that has ended.
    #[cfg(unix)]
    fn dead_pid() -> u32 {
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        pid
    }

    #[test]
    fn temporaries_are_told_by_name() {
        assert_eq!(temp_owner(".arcmap-tmp-123-AbC123-out"), Some(123));
        assert_eq!(temp_owner(".arcmap-tmp-x1-AbC123-out"), None);
        assert_eq!(temp_owner(".arcmap-tmp--AbC123-out"), None);
        assert_eq!(temp_owner(".out.AbC123.tmp"), None);
        assert_eq!(temp_owner("arcmap-tmp-123-a-out"), None);
    }

    #[cfg(unix)]
    #[test]
    fn only_stale_temporaries_of_arcmap_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let dead = dead_pid();
        let me = std::process::id();
        let parent = std::os::unix::process::parent_id();
        for name in [
            format!(".arcmap-tmp-{dead}-aaaaaa-log.mcap"),
            format!(".arcmap-tmp-{me}-bbbbbb-log.mcap"),
            format!(".arcmap-tmp-{parent}-cccccc-log.mcap"),
            format!(".arcmap-tmp-x{dead}-dddddd-log.mcap"),
            format!(".log.mcap.{dead}.tmp"),
            "notes.txt".to_string(),
        ] {
            std::fs::write(dir.path().join(name), b"x").unwrap();
        }
        let stale_dir = dir.path().join(format!(".arcmap-tmp-{dead}-eeeeee-out"));
        std::fs::create_dir(&stale_dir).unwrap();
        std::fs::write(stale_dir.join("report.json"), b"{}").unwrap();
        // A stale link goes, never what it points to.
        let kept = dir.path().join("kept");
        std::fs::create_dir(&kept).unwrap();
        std::fs::write(kept.join("f"), b"x").unwrap();
        std::os::unix::fs::symlink(
            &kept,
            dir.path().join(format!(".arcmap-tmp-{dead}-ffffff-l")),
        )
        .unwrap();

        remove_stale_temporaries(dir.path());
        let mut expected = vec![
            format!(".arcmap-tmp-{me}-bbbbbb-log.mcap"),
            format!(".arcmap-tmp-{parent}-cccccc-log.mcap"),
            format!(".arcmap-tmp-x{dead}-dddddd-log.mcap"),
            format!(".log.mcap.{dead}.tmp"),
            "kept".to_string(),
            "notes.txt".to_string(),
        ];
        expected.sort();
        assert_eq!(names_in(dir.path()), expected);
        assert_eq!(names_in(&kept), vec!["f"]);
    }

    #[test]
    fn a_set_replaces_the_old_set_whole_and_lists_its_files() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out");
        let write = |files: &[(&str, &[u8])]| {
            let mut set = OutputSet::begin(&target).unwrap();
            for (name, content) in files {
                set.add(name, content).unwrap();
            }
            let manifest = serde_json::to_vec(&serde_json::json!({ "files": set.manifest() }));
            set.commit(&manifest.unwrap()).unwrap();
        };
        write(&[("b.png", b"old b"), ("a.png", b"old a")]);
        assert_eq!(names_in(&target), vec!["a.png", "b.png", "report.json"]);
        write(&[("c.png", b"new")]);
        assert_eq!(names_in(&target), vec!["c.png", "report.json"]);
        assert_eq!(names_in(dir.path()), vec!["out"]);
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(target.join("report.json")).unwrap()).unwrap();
        assert_eq!(
            report["files"],
            serde_json::json!([{
                "name": "c.png",
                "bytes": 3,
                // printf new | sha256sum
                "sha256": "11507a0e2f5e69d5dfa40a62a1bd7b6ee57e6bcd85c67c9b8431b36fff21c437",
            }])
        );
    }

    #[test]
    fn without_exchange_the_old_set_goes_aside_then_the_new_one_in() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("old.png"), b"old").unwrap();
        let new = make_temp(&target, true, |b, parent| b.tempdir_in(parent)).unwrap();
        std::fs::write(new.path().join("new.png"), b"new").unwrap();
        let old = swap_by_renames(new, &target).unwrap();
        assert_eq!(names_in(&target), vec!["new.png"]);
        assert_eq!(names_in(old.path()), vec!["old.png"]);
        assert!(temp_owner(&old.path().file_name().unwrap().to_string_lossy()).is_some());
        drop(old);
        assert_eq!(names_in(dir.path()), vec!["out"]);
    }

    #[test]
    fn a_set_never_replaces_a_folder_it_did_not_write() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("notes.txt"), b"mine").unwrap();
        let e = OutputSet::begin(dir.path()).err().unwrap();
        assert!(format!("{e:#}").contains("holds 'notes.txt'"), "{e:#}");
        // Nor one whose report lists other files.
        std::fs::write(
            dir.path().join("report.json"),
            br#"{"files": [{"name": "a.png"}]}"#,
        )
        .unwrap();
        assert!(check_out_dir(dir.path()).is_err());
        std::fs::remove_file(dir.path().join("notes.txt")).unwrap();
        std::fs::write(dir.path().join("a.png"), b"").unwrap();
        assert!(check_out_dir(dir.path()).is_ok());
        assert_eq!(names_in(dir.path()), vec!["a.png", "report.json"]);
        assert!(check_out_dir(Path::new(".")).is_err());
        let file = dir.path().join("a.png");
        assert!(format!("{:#}", check_out_dir(&file).unwrap_err()).contains("is not a folder"));
    }

    #[test]
    fn a_set_dropped_unfinished_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let mut set = OutputSet::begin(&dir.path().join("out")).unwrap();
        set.add("a.png", b"x").unwrap();
        drop(set);
        assert!(names_in(dir.path()).is_empty());
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_written_through_not_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("fifo");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || std::fs::read(fifo).unwrap())
        };
        write_bytes_atomically(&fifo, b"through").unwrap();
        assert_eq!(reader.join().unwrap(), b"through");
        use std::os::unix::fs::FileTypeExt;
        assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo());
        assert_eq!(names_in(dir.path()), vec!["fifo"]);
    }

    #[cfg(unix)]
    #[test]
    fn a_link_to_a_file_stays_a_link() {
        let dir = tempfile::tempdir().unwrap();
        let real = dir.path().join("real.mcap");
        std::fs::write(&real, b"old").unwrap();
        let link = dir.path().join("link.mcap");
        std::os::unix::fs::symlink(&real, &link).unwrap();
        write_bytes_atomically(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read(&real).unwrap(), b"new");
    }
}
