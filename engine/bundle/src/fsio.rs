//! Reading files of a bundle safely: every path stays inside the bundle (no `..`, no absolute
//! paths, no symlink pointing outside), directories and oversized or binary files become
//! diagnostics, never panics or hangs.

use crate::diag::{Diagnostic, Pos, codes};
use std::fs;
use std::path::{Component, Path, PathBuf};

/// Largest config or template file bumble reads (a 50 MB YAML is a mistake, not a config).
pub const MAX_TEXT_BYTES: u64 = 4 * 1024 * 1024;

/// The bundle root, canonicalised once.
#[derive(Debug, Clone)]
pub struct Root {
    /// As given.
    pub path: PathBuf,
    /// Canonical form, for containment checks.
    pub canonical: PathBuf,
}

impl Root {
    /// Opens a bundle root.
    pub fn open(path: &Path) -> Result<Root, String> {
        let canonical = fs::canonicalize(path)
            .map_err(|e| format!("cannot open bundle `{}`: {e}", path.display()))?;
        if !canonical.is_dir() {
            return Err(format!("bundle `{}` is not a directory", path.display()));
        }
        Ok(Root {
            path: path.to_path_buf(),
            canonical,
        })
    }

    /// `rel` as a display string with `/` separators.
    pub fn display(rel: &Path) -> String {
        rel.components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect::<Vec<_>>()
            .join("/")
    }

    /// Checks that `rel` (relative to the root) stays inside the bundle, following symlinks.
    /// Returns the absolute path, or why not.
    pub fn contain(&self, rel: &Path) -> Result<PathBuf, String> {
        let abs = self.canonical.join(rel);
        match fs::symlink_metadata(&abs) {
            Ok(_) => match fs::canonicalize(&abs) {
                Ok(c) if c.starts_with(&self.canonical) => Ok(abs),
                Ok(c) => Err(format!("resolves to `{}`, outside the bundle", c.display())),
                Err(e) => Err(format!(
                    "cannot be resolved ({e}); a symlink loop or a dangling link?"
                )),
            },
            Err(e) => Err(format!("cannot be read: {e}")),
        }
    }
}

/// Joins a path written in a config file to the folder of that file, refusing absolute paths
/// and `..` that leaves the bundle. Returns the path relative to the bundle root.
pub fn join_config_path(base_rel: &Path, written: &str) -> Result<PathBuf, String> {
    let p = Path::new(written);
    if written.is_empty() {
        return Err("the path is empty".into());
    }
    if p.is_absolute() || written.starts_with('/') || written.starts_with('\\') {
        return Err(format!(
            "`{written}` is an absolute path; bundle paths must be relative"
        ));
    }
    let mut out = PathBuf::new();
    for c in base_rel.join(p).components() {
        match c {
            Component::Normal(s) => out.push(s),
            Component::CurDir => {}
            Component::ParentDir => {
                if !out.pop() {
                    return Err(format!("`{written}` leaves the bundle through `..`"));
                }
            }
            Component::RootDir | Component::Prefix(_) => {
                return Err(format!(
                    "`{written}` is an absolute path; bundle paths must be relative"
                ));
            }
        }
    }
    Ok(out)
}

/// Why `shown` (a path as the bundle names it, or `folder x`) cannot be used: `m` is what
/// [`Root::contain`] said. A path that leads outside the bundle is E070 with how to fix it, any
/// other (a broken link, a loop) is unreadable: the one wording of both.
pub fn contain_error(shown: &str, m: &str) -> Diagnostic {
    if m.contains("outside") {
        Diagnostic::error(
            codes::PATH_ESCAPES,
            shown,
            Pos::FILE,
            format!("`{shown}` {m}"),
        )
        .hint("copy the file into the bundle instead of linking to it")
    } else {
        Diagnostic::error(
            codes::UNREADABLE,
            shown,
            Pos::FILE,
            format!("`{shown}` {m}"),
        )
        .hint("fix or remove the link")
    }
}

/// A file or folder a config folder holds but bumble does not read (`is not a .yaml file`): a
/// warning (W004) with `hint`, so a misnamed config is not lost silently.
pub fn ignored(rel: &Path, what_it_is_not: &str, hint: &str) -> Diagnostic {
    let shown = Root::display(rel);
    Diagnostic::warning(
        codes::IGNORED_FILE,
        &shown,
        Pos::FILE,
        format!("`{shown}` is not {what_it_is_not} and is ignored"),
    )
    .hint(hint)
}

/// Reads a text file of the bundle, or says why it cannot be read.
pub fn read_text(root: &Root, rel: &Path) -> Result<String, Diagnostic> {
    let shown = Root::display(rel);
    let err = |msg: String, hint: &str| {
        Diagnostic::error(codes::UNREADABLE, shown.clone(), Pos::FILE, msg).hint(hint.to_string())
    };
    let abs = root.contain(rel).map_err(|m| contain_error(&shown, &m))?;
    let meta = fs::metadata(&abs).map_err(|e| {
        err(
            format!("cannot read `{shown}`: {e}"),
            "check the file's permissions",
        )
    })?;
    if meta.is_dir() {
        return Err(err(
            format!("`{shown}` is a directory, but a file is expected here"),
            "rename or move the directory",
        ));
    }
    if !meta.is_file() {
        return Err(err(
            format!("`{shown}` is not a regular file (a device, socket or pipe)"),
            "replace it with a text file",
        ));
    }
    if meta.len() > MAX_TEXT_BYTES {
        return Err(err(
            format!(
                "`{shown}` is {} bytes, larger than the {} byte limit for config files",
                meta.len(),
                MAX_TEXT_BYTES
            ),
            "config files are small text files; is this the right file?",
        ));
    }
    let bytes = fs::read(&abs).map_err(|e| {
        err(
            format!("cannot read `{shown}`: {e}"),
            "check the file's permissions",
        )
    })?;
    if bytes.contains(&0) {
        return Err(err(
            format!("`{shown}` contains NUL bytes: it is binary, not YAML or Jinja text"),
            "replace it with a text file",
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        err(
            format!(
                "`{shown}` is not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            ),
            "save the file as UTF-8",
        )
    })
}

/// Lists the entries of a bundle folder (sorted) but the hidden ones (a name starting with
/// `.`), with diagnostics for entries that cannot be read. Returns relative paths, each with
/// its file name.
pub fn list_dir(root: &Root, rel: &Path, diags: &mut Vec<Diagnostic>) -> Vec<(PathBuf, String)> {
    let shown = Root::display(rel);
    let abs = match root.contain(rel) {
        Ok(a) => a,
        Err(m) => {
            diags.push(contain_error(&shown, &m));
            return Vec::new();
        }
    };
    let rd = match fs::read_dir(&abs) {
        Ok(rd) => rd,
        Err(e) => {
            diags.push(Diagnostic::error(
                codes::UNREADABLE,
                shown.clone(),
                Pos::FILE,
                format!("cannot list `{shown}`: {e}"),
            ));
            return Vec::new();
        }
    };
    let mut out: Vec<(PathBuf, String)> = rd
        .filter_map(|e| e.ok())
        .map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            (rel.join(e.file_name()), name)
        })
        .filter(|(_, name)| !name.starts_with('.'))
        .collect();
    out.sort();
    out
}

/// Whether a bundle path exists and is a directory (after containment).
pub fn is_dir(root: &Root, rel: &Path) -> bool {
    root.contain(rel).map(|a| a.is_dir()).unwrap_or(false)
}

/// Whether a bundle path exists (as anything, even a broken link).
pub fn exists(root: &Root, rel: &Path) -> bool {
    fs::symlink_metadata(root.canonical.join(rel)).is_ok()
}
