//! Output files at the edge. Every file a command writes:
//!
//! * is never one of its inputs: the device and inode of each (links
//!   resolved, so a hard link or a symlink of the input is caught) are
//!   compared before anything is written;
//! * never replaces an existing file unless `--force` is given;
//! * is written under a partial name beside it (`match.partial.mcap` for
//!   `match.mcap`, so the extension still tells what it is) and renamed into
//!   place once complete, so a crash never leaves half a file under the
//!   real name.
//!
//! A device or a pipe (`-o /dev/stdout`) is written as it is.
//!
//! A recording is the only copy of its match, so its partial file is kept
//! when the write fails or the process dies (the reader reads it as an
//! unfinished log); any other output can be made again, and its partial
//! file is removed on failure.

use std::os::unix::fs::MetadataExt as _;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The options whose files a command writes. Every other value on the
/// command line that names an existing file is one of its inputs, whatever
/// the option (`--calibration`, `--field`, `--strategy`, ...), so a new
/// option cannot forget to protect what it reads.
pub const OUTPUT_OPTIONS: [&str; 9] = ["output", "export", "write_config", "save", "preview", "dir", "debug_image", "check", "chart"];

/// The files named on the command line that are not outputs.
static NAMED_INPUTS: OnceLock<Vec<PathBuf>> = OnceLock::new();

/// Note every file the parsed command line names outside
/// [`OUTPUT_OPTIONS`] as an input that no output may replace. Called once,
/// before the command runs.
pub fn protect_named_inputs(matches: &clap::ArgMatches) {
    let mut m = matches;
    while let Some((_, sub)) = m.subcommand() {
        m = sub;
    }
    let mut inputs = Vec::new();
    for id in m.ids().map(|id| id.as_str()).filter(|id| !OUTPUT_OPTIONS.contains(id)) {
        let Ok(Some(values)) = m.try_get_raw(id) else { continue };
        inputs.extend(values.map(PathBuf::from).filter(|p| p.is_file()));
    }
    let _ = NAMED_INPUTS.set(inputs);
}

/// The inputs a command passes, and those its command line names.
fn every_input<'a>(inputs: &'a [&'a Path]) -> impl Iterator<Item = &'a Path> {
    inputs.iter().copied().chain(NAMED_INPUTS.get().into_iter().flatten().map(PathBuf::as_path))
}

/// `--force`, on every command that writes files.
#[derive(Clone, Copy, Debug, Default, clap::Args)]
pub struct ForceArg {
    /// Replace output files that exist (never one of the command's inputs).
    #[arg(long)]
    pub force: bool,
}

/// A file being written under its partial name; see the module.
#[must_use = "an output is only in place once committed"]
#[derive(Debug)]
pub struct Output {
    path: PathBuf,
    partial: PathBuf,
    /// Keep the partial file when the output is dropped uncommitted.
    keep_partial: bool,
    committed: bool,
}

impl Output {
    /// An output derived from the inputs: on failure, nothing is left.
    pub fn create(path: &Path, inputs: &[&Path], force: ForceArg) -> anyhow::Result<Output> {
        Output::begin(path, inputs, force, false)
    }

    /// A recording: on failure its partial file stays, holding what was
    /// recorded.
    pub fn recording(path: &Path, inputs: &[&Path], force: ForceArg) -> anyhow::Result<Output> {
        Output::begin(path, inputs, force, true)
    }

    fn begin(path: &Path, inputs: &[&Path], force: ForceArg, keep_partial: bool) -> anyhow::Result<Output> {
        // `recover NAME.partial.mcap -o NAME.mcap`: the natural recovery of
        // a killed recording writes under another partial name.
        let mut partial = partial_name(path);
        let reads_partial = every_input(inputs).any(|input| same_file(&partial, input));
        if reads_partial {
            partial = path.with_extension(format!("recovering.{}", path.extension().and_then(|e| e.to_str()).unwrap_or("tmp")));
        }
        for input in every_input(inputs) {
            for candidate in [path, partial.as_path()] {
                if same_file(candidate, input) {
                    anyhow::bail!(
                        "{}: is the input {} (the same file{}); mi20 never writes over what it reads: choose another output",
                        candidate.display(),
                        input.display(),
                        if candidate == input { "" } else { ", through a link" }
                    );
                }
            }
        }
        if let Ok(meta) = std::fs::metadata(path) {
            if meta.is_dir() {
                anyhow::bail!("{}: is a directory, not a file to write", path.display());
            }
            if !meta.is_file() {
                // A device or a pipe (`/dev/null`, `/dev/stdout`): written as it is.
                return Ok(Output { path: path.to_owned(), partial: path.to_owned(), keep_partial: true, committed: false });
            }
            if !force.force {
                anyhow::bail!("{}: exists; pass --force to replace it", path.display());
            }
        }
        if partial.exists() && !force.force {
            anyhow::bail!(
                "{}: exists: an earlier write of {} that did not finish (mi20 reads it as an unfinished log), \
                 or another mi20 writing it now; move it away, or pass --force",
                partial.display(),
                path.display()
            );
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("{}: cannot create its folder: {e}", path.display()))?;
        }
        Ok(Output { path: path.to_owned(), partial, keep_partial, committed: false })
    }

    /// Refuse now what [`Output::create`] would refuse later, before a
    /// command spends its time on work it could not write.
    pub fn check(path: &Path, inputs: &[&Path], force: ForceArg) -> anyhow::Result<()> {
        Output::create(path, inputs, force).map(drop)
    }

    /// Where the output goes once committed.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where it is written until then.
    pub fn partial(&self) -> &Path {
        &self.partial
    }

    /// Put the finished file in place (the caller has flushed and closed it).
    pub fn commit(mut self) -> anyhow::Result<PathBuf> {
        if self.partial == self.path {
            self.committed = true;
            return Ok(self.path.clone());
        }
        std::fs::rename(&self.partial, &self.path)
            .map_err(|e| anyhow::anyhow!("{}: cannot move {} into place: {e}", self.path.display(), self.partial.display()))?;
        self.committed = true;
        Ok(self.path.clone())
    }
}

impl Drop for Output {
    fn drop(&mut self) {
        if !self.committed && !self.keep_partial {
            let _ = std::fs::remove_file(&self.partial);
        }
    }
}

/// Where a report goes: standard output, or a file through an [`Output`].
pub enum Destination {
    Stdout(std::io::Stdout),
    File(std::io::BufWriter<std::fs::File>, Output),
}

impl Destination {
    /// A file at `path` (checked against `inputs`), else standard output.
    pub fn open(path: Option<&Path>, inputs: &[&Path], force: ForceArg) -> anyhow::Result<Destination> {
        let Some(path) = path else { return Ok(Destination::Stdout(std::io::stdout())) };
        let out = Output::create(path, inputs, force)?;
        let file = std::fs::File::create(out.partial()).map_err(|e| anyhow::anyhow!("{}: cannot create: {e}", out.partial().display()))?;
        Ok(Destination::File(std::io::BufWriter::new(file), out))
    }

    /// Flush, and put a file in place.
    pub fn finish(self) -> anyhow::Result<()> {
        match self {
            Destination::Stdout(mut s) => std::io::Write::flush(&mut s)?,
            Destination::File(w, out) => {
                let file = w.into_inner().map_err(|e| anyhow::anyhow!("{}: cannot write: {}", out.partial().display(), e.error()))?;
                file.sync_all().map_err(|e| anyhow::anyhow!("{}: cannot write: {e}", out.partial().display()))?;
                drop(file);
                out.commit()?;
            }
        }
        Ok(())
    }
}

impl std::io::Write for Destination {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            Destination::Stdout(s) => s.write(buf),
            Destination::File(w, _) => w.write(buf),
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Destination::Stdout(s) => s.flush(),
            Destination::File(w, _) => w.flush(),
        }
    }
}

/// What a recording leaves free on its disk by default, MB: room for the
/// log's summary and for the rest of the machine.
pub const DEFAULT_MIN_FREE_MB: f64 = 100.0;

/// A recording's watch over the free space of the disk it writes to: a
/// match that would fill the disk stops in time to finish its log. The
/// room counted is the least of what the disk says is free and what was
/// free at the start less what the recording wrote, so another program
/// freeing space meanwhile does not let the recording take it.
#[derive(Debug)]
pub struct DiskGuard {
    dir: PathBuf,
    min_free_bytes: u64,
    free_at_start: u64,
    /// The file being written, whose size counts against the room.
    file: Option<PathBuf>,
    next_check_ns: u64,
}

impl DiskGuard {
    /// How often the free space is looked at, in match time.
    const EVERY_NS: u64 = 1_000_000_000;

    /// A watch over the disk that `output` goes to; refused when it already
    /// has less free than `--min-free-mb` asks.
    pub fn new(output: &Path, args: super::DiskArgs) -> anyhow::Result<DiskGuard> {
        let mb = args.min_free_mb;
        if !(mb.is_finite() && (0.0..=1e9).contains(&mb)) {
            anyhow::bail!("--min-free-mb must be 0 to 1e9 (a petabyte), got {mb}");
        }
        let dir = match output.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
            _ => PathBuf::from("."),
        };
        // A device or a pipe (`-o /dev/null`) fills no disk of ours.
        let device = std::fs::metadata(output).is_ok_and(|m| !m.is_file() && !m.is_dir());
        let min_free_bytes = if device { 0 } else { (mb * 1e6) as u64 };
        let mut guard = DiskGuard { dir, min_free_bytes, free_at_start: u64::MAX, file: None, next_check_ns: 0 };
        if let Some(free) = guard.disk_free_bytes() {
            if free < guard.min_free_bytes {
                anyhow::bail!(
                    "{}: its disk has {:.0} MB free, under --min-free-mb {mb}: free some space, write elsewhere, or lower --min-free-mb",
                    output.display(),
                    free as f64 / 1e6
                );
            }
            guard.free_at_start = free;
        }
        Ok(guard)
    }

    /// Count what `file` (the recording's partial file) holds against the room.
    pub fn watch(&mut self, file: &Path) {
        self.file = Some(file.to_owned());
    }

    /// The bytes free to us on the disk, where the system says.
    fn disk_free_bytes(&self) -> Option<u64> {
        let stat = nix::sys::statvfs::statvfs(self.dir.as_path()).ok()?;
        Some(stat.blocks_available().saturating_mul(stat.fragment_size()))
    }

    /// The room left: see the type.
    fn room_bytes(&self) -> u64 {
        let written = self.file.as_ref().and_then(|f| std::fs::metadata(f).ok()).map_or(0, |m| m.len());
        let disk = self.disk_free_bytes().unwrap_or(u64::MAX);
        disk.min(self.free_at_start.saturating_sub(written))
    }

    /// Why the recording must stop now, at match time `log_time_ns`, if it
    /// must: a second after the last look, there is less room than asked.
    pub fn check(&mut self, log_time_ns: u64) -> Option<String> {
        if self.min_free_bytes == 0 || log_time_ns < self.next_check_ns {
            return None;
        }
        self.next_check_ns = log_time_ns + Self::EVERY_NS;
        let room = self.room_bytes();
        (room < self.min_free_bytes).then(|| {
            format!(
                "the disk holding {} has {:.0} MB free for the recording, under --min-free-mb {:.0}",
                self.dir.display(),
                room as f64 / 1e6,
                self.min_free_bytes as f64 / 1e6
            )
        })
    }
}

/// Write a whole file through an [`Output`]: `write` gets the partial path.
pub fn write_file(path: &Path, inputs: &[&Path], force: ForceArg, write: impl FnOnce(&Path) -> anyhow::Result<()>) -> anyhow::Result<()> {
    let out = Output::create(path, inputs, force)?;
    write(out.partial())?;
    out.commit()?;
    Ok(())
}

/// Write `picture` through OpenCV as [`write_file`] writes a file; `what`
/// names it in errors ("the preview"). The extension chooses the format.
pub fn write_picture(path: &Path, inputs: &[&Path], force: ForceArg, picture: &opencv::core::Mat, what: &str) -> anyhow::Result<()> {
    write_file(path, inputs, force, |partial| {
        let ok = opencv::imgcodecs::imwrite(partial.display().to_string().as_str(), picture, &opencv::core::Vector::new())
            .map_err(|e| anyhow::anyhow!("{}: cannot write {what}: {e}", path.display()))?;
        if !ok {
            anyhow::bail!("{}: OpenCV could not write {what} as {:?}; name a .png or .jpg file", path.display(), path.extension().unwrap_or_default());
        }
        Ok(())
    })
}

/// `dir/match.partial.mcap` for `dir/match.mcap`; `dir/name.partial` for a
/// name with no extension.
pub fn partial_name(path: &Path) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!("{stem}.partial.{}", ext.to_string_lossy()),
        None => format!("{stem}.partial"),
    };
    path.with_file_name(name)
}

/// Whether `a` and `b` are one file: the same device and inode, links
/// followed. A path that does not exist is no file.
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FORCE: ForceArg = ForceArg { force: true };
    const NO_FORCE: ForceArg = ForceArg { force: false };

    #[test]
    fn an_output_is_never_its_input_through_any_link() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("a.mcap");
        std::fs::write(&input, b"log").unwrap();
        let hard = dir.path().join("b.mcap");
        std::fs::hard_link(&input, &hard).unwrap();
        let soft = dir.path().join("c.mcap");
        std::os::unix::fs::symlink(&input, &soft).unwrap();
        for out in [&input, &hard, &soft] {
            let e = Output::create(out, &[&input], FORCE).unwrap_err().to_string();
            assert!(e.contains("is the input") && e.contains("a.mcap"), "{e}");
        }
        assert_eq!(std::fs::read(&input).unwrap(), b"log");
    }

    #[test]
    fn an_existing_output_needs_force_and_a_commit_puts_it_in_place() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("sub/stats.json");
        let o = Output::create(&out, &[], NO_FORCE).unwrap();
        assert_eq!(o.partial(), dir.path().join("sub/stats.partial.json"));
        std::fs::write(o.partial(), b"1").unwrap();
        o.commit().unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"1");
        let e = Output::create(&out, &[], NO_FORCE).unwrap_err().to_string();
        assert!(e.contains("exists; pass --force"), "{e}");
        // Dropped uncommitted: a derived output leaves nothing, a recording
        // keeps what it holds.
        let o = Output::create(&out, &[], FORCE).unwrap();
        std::fs::write(o.partial(), b"2").unwrap();
        drop(o);
        assert!(!dir.path().join("sub/stats.partial.json").exists());
        assert_eq!(std::fs::read(&out).unwrap(), b"1");
        let o = Output::recording(&out, &[], FORCE).unwrap();
        std::fs::write(o.partial(), b"3").unwrap();
        drop(o);
        assert_eq!(std::fs::read(dir.path().join("sub/stats.partial.json")).unwrap(), b"3");
        let e = Output::recording(&out, &[], NO_FORCE).unwrap_err().to_string();
        assert!(e.contains("exists"), "{e}");
        assert_eq!(partial_name(Path::new("x")), Path::new("x.partial"));
    }
}
